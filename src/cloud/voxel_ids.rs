//! Voxels numbered in the order they first appear: the table every voxel pass over a sweep builds (ICP's
//! downsampling, the moving-point test's voxels and the shared flow's, the object grouping, the occupancy grid).
//!
//! An open-addressing table of `u32` numbers, probed linearly, at most half full; the keys themselves sit in one
//! array in number order, which is also what the passes want back. A key's slot is the top bits of a
//! multiplicative hash of its three coordinates (each multiplied by its own odd constant): one probe per point
//! in the usual case, no hasher state and no per-entry allocation, which is cheaper than a `HashMap` entry on a
//! sweep's 100k points (docs/performance.md).

/// Marks a free slot.
const FREE: u32 = u32::MAX;

/// The voxels seen so far, numbered 0, 1, … in order of first appearance.
#[derive(Debug, Clone)]
pub struct VoxelIds {
    keys: Vec<[i32; 3]>,
    slots: Vec<u32>,
    /// 64 − log₂ of the slot count: a hash's top bits are its slot.
    shift: u32,
}

impl VoxelIds {
    /// An empty table with room for `voxels` before it grows.
    pub fn with_capacity(voxels: usize) -> Self {
        let slots = (2 * voxels.max(8)).next_power_of_two();
        Self { keys: Vec::with_capacity(voxels), slots: vec![FREE; slots], shift: 64 - slots.trailing_zeros() }
    }

    /// How many voxels have been numbered.
    pub fn len(&self) -> usize {
        self.keys.len()
    }

    pub fn is_empty(&self) -> bool {
        self.keys.is_empty()
    }

    /// The voxels' keys, by number.
    pub fn keys(&self) -> &[[i32; 3]] {
        &self.keys
    }

    /// The number of voxel `key`, given the next free number when it is new.
    pub fn id_or_insert(&mut self, key: [i32; 3]) -> u32 {
        let mut slot = self.slot_of(&key);
        loop {
            match self.slots[slot] {
                FREE => break,
                id if self.keys[id as usize] == key => return id,
                _ => slot = (slot + 1) & (self.slots.len() - 1),
            }
        }
        let id = u32::try_from(self.keys.len()).expect("fewer than u32::MAX voxels");
        assert!(id != FREE, "fewer than u32::MAX voxels");
        self.slots[slot] = id;
        self.keys.push(key);
        if 2 * self.keys.len() > self.slots.len() {
            self.grow();
        }
        id
    }

    /// The number of voxel `key`, if it has one.
    pub fn get(&self, key: &[i32; 3]) -> Option<u32> {
        let mut slot = self.slot_of(key);
        loop {
            match self.slots[slot] {
                FREE => return None,
                id if self.keys[id as usize] == *key => return Some(id),
                _ => slot = (slot + 1) & (self.slots.len() - 1),
            }
        }
    }

    fn slot_of(&self, key: &[i32; 3]) -> usize {
        let h = (key[0] as u32 as u64).wrapping_mul(0x9E37_79B9_7F4A_7C15)
            ^ (key[1] as u32 as u64).wrapping_mul(0xC2B2_AE3D_27D4_EB4F)
            ^ (key[2] as u32 as u64).wrapping_mul(0x1656_67B1_9E37_79F9);
        (h >> self.shift) as usize
    }

    /// Twice the slots, every key placed again under its number.
    fn grow(&mut self) {
        let slots = 2 * self.slots.len();
        self.slots = vec![FREE; slots];
        self.shift = 64 - slots.trailing_zeros();
        for (id, key) in self.keys.iter().enumerate() {
            let mut slot = self.slot_of(key);
            while self.slots[slot] != FREE {
                slot = (slot + 1) & (slots - 1);
            }
            self.slots[slot] = id as u32;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn voxels_are_numbered_in_order_of_first_appearance_and_found_again() {
        // Room for 8 at first: 20³ keys make the table grow several times.
        let mut ids = VoxelIds::with_capacity(0);
        let mut expected = Vec::new();
        for x in -10..10 {
            for y in -10..10 {
                for z in -10..10 {
                    let key = [x * 7, y, -z];
                    assert_eq!(ids.id_or_insert(key), expected.len() as u32);
                    expected.push(key);
                    // Seen again: its own number, nothing new.
                    assert_eq!(ids.id_or_insert(key), expected.len() as u32 - 1);
                }
            }
        }
        assert_eq!(ids.len(), 8000);
        assert_eq!(ids.keys(), &expected[..]);
        for (id, key) in expected.iter().enumerate() {
            assert_eq!(ids.get(key), Some(id as u32), "{key:?}");
        }
        assert_eq!(ids.get(&[1, 0, 0]), None, "x = 1 is not a multiple of 7");
        assert_eq!(ids.get(&[0, 10, 0]), None);
    }

    #[test]
    fn keys_far_apart_or_at_the_extremes_stay_distinct() {
        let keys = [
            [i32::MIN, 0, 0],
            [i32::MAX, 0, 0],
            [0, i32::MIN, 0],
            [0, 0, i32::MAX],
            [i32::MIN, i32::MIN, i32::MIN],
            [i32::MAX, i32::MAX, i32::MAX],
            [0, 0, 0],
            [1 << 21, 0, 0],
            [0, 1 << 21, 0],
        ];
        let mut ids = VoxelIds::with_capacity(2);
        let numbered: Vec<u32> = keys.iter().map(|&k| ids.id_or_insert(k)).collect();
        assert_eq!(numbered, (0..keys.len() as u32).collect::<Vec<_>>());
        assert!(keys.iter().zip(&numbered).all(|(k, &id)| ids.get(k) == Some(id)));
    }
}
