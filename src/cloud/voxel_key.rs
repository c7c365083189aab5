//! Integer voxel keys and the hash map they index: a multiplicative hash (SipHash's DoS resistance buys
//! nothing for voxel keys of our own sweeps and costs a third of a grouping pass).

use std::collections::HashMap;
use std::hash::{BuildHasherDefault, Hasher};

/// A multiplicative hash for small integer keys.
#[derive(Default)]
pub struct VoxelKeyHasher(u64);

impl Hasher for VoxelKeyHasher {
    fn finish(&self) -> u64 {
        self.0
    }

    fn write(&mut self, bytes: &[u8]) {
        for &b in bytes {
            self.write_u64(b as u64);
        }
    }

    fn write_i32(&mut self, v: i32) {
        self.write_u64(v as u32 as u64);
    }

    fn write_u64(&mut self, v: u64) {
        self.0 = (self.0.rotate_left(21) ^ v).wrapping_mul(0x9E37_79B9_7F4A_7C15);
    }
}

/// A map keyed by voxel.
pub type VoxelMap<V> = HashMap<[i32; 3], V, BuildHasherDefault<VoxelKeyHasher>>;

/// An empty [`VoxelMap`] with room for `capacity` voxels.
pub fn voxel_map<V>(capacity: usize) -> VoxelMap<V> {
    HashMap::with_capacity_and_hasher(capacity, Default::default())
}

/// The voxel of edge `1 / inverse_edge` holding `p`.
pub fn voxel_key(p: &[f32; 3], inverse_edge: f32) -> [i32; 3] {
    p.map(|v| (v * inverse_edge).floor() as i32)
}
