//! Integer voxel keys, and a multiplicative hash for small integer keys of a `HashMap` (SipHash's DoS resistance
//! buys nothing for keys of our own sweeps and costs more than the lookups' other work; the object registration's
//! cache of normals uses it).
//!
//! A key is on the hot path of every voxel pass over a 100k-point sweep (ICP's downsampling, the shared flow,
//! the moving-point test, the object grouping; numbered by [`super::voxel_ids::VoxelIds`]), so it costs one
//! multiply per coordinate and no call: the floor is an integer conversion (without SSE4.1, `f32::floor` is a
//! call into libm). The hash is one round per word.

use std::hash::Hasher;

/// A multiplicative hash for small integer keys.
#[derive(Default)]
pub struct VoxelKeyHasher(u64);

impl Hasher for VoxelKeyHasher {
    fn finish(&self) -> u64 {
        self.0
    }

    /// Four bytes per round: an array of `i32` arrives here as one slice of bytes.
    fn write(&mut self, bytes: &[u8]) {
        let mut words = bytes.chunks_exact(4);
        for word in &mut words {
            self.write_u64(u32::from_ne_bytes([word[0], word[1], word[2], word[3]]) as u64);
        }
        for &b in words.remainder() {
            self.write_u64(b as u64);
        }
    }

    fn write_usize(&mut self, v: usize) {
        self.write_u64(v as u64);
    }

    fn write_i32(&mut self, v: i32) {
        self.write_u64(v as u32 as u64);
    }

    fn write_u64(&mut self, v: u64) {
        self.0 = (self.0.rotate_left(21) ^ v).wrapping_mul(0x9E37_79B9_7F4A_7C15);
    }
}

/// The voxel of edge `1 / inverse_edge` holding `p`.
pub fn voxel_key(p: &[f32; 3], inverse_edge: f32) -> [i32; 3] {
    p.map(|v| floor_to_i32(v * inverse_edge))
}

/// `v.floor() as i32` (saturating, NaN to 0) without the call (baseline x86-64 has no rounding instruction, and
/// `floor` is a libm call there): truncate, then step down where that rounded up.
pub fn floor_to_i32(v: f32) -> i32 {
    let truncated = v as i32;
    truncated.saturating_sub(i32::from(truncated as f32 > v))
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::hash::{BuildHasher, BuildHasherDefault};

    #[test]
    fn the_floor_is_f32_floor_cast_to_i32() {
        let values = [
            0.0,
            -0.0,
            0.5,
            -0.5,
            1.0,
            -1.0,
            1.999,
            -1.999,
            2.0,
            -2.0,
            1e-30,
            -1e-30,
            123456.7,
            -123456.7,
            2.1e9,
            -2.1e9,
            3e9,
            -3e9,
            f32::MAX,
            f32::MIN,
            f32::INFINITY,
            f32::NEG_INFINITY,
            f32::NAN,
        ];
        for v in values {
            assert_eq!(floor_to_i32(v), v.floor() as i32, "{v}");
        }
        for k in -2000..2000 {
            let v = k as f32 * 0.037;
            assert_eq!(floor_to_i32(v), v.floor() as i32, "{v}");
        }
        assert_eq!(voxel_key(&[0.29, -0.01, 0.61], 1.0 / 0.3), [0, -1, 2]);
    }

    #[test]
    fn neighbouring_keys_hash_apart() {
        // Every key of a 20³ block, and each coordinate alone: no two of them hash alike.
        let build = BuildHasherDefault::<VoxelKeyHasher>::default();
        let hash = |key: [i32; 3]| build.hash_one(key);
        let mut seen = std::collections::HashSet::new();
        for x in -10..10 {
            for y in -10..10 {
                for z in -10..10 {
                    assert!(seen.insert(hash([x, y, z])), "{x} {y} {z}");
                }
            }
        }
        // A map with it: every key found again with its own value.
        let mut map: std::collections::HashMap<u32, u32, BuildHasherDefault<VoxelKeyHasher>> = Default::default();
        for k in 0..1000 {
            map.insert(k * 7919, k);
        }
        assert!((0..1000).all(|k| map[&(k * 7919)] == k));
    }
}
