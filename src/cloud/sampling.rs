//! Point sampling: seeded random subsets, voxel-grid downsampling and grouping, and farthest-point sampling.
//!
//! Every sampler returns point indices, so the caller keeps all attributes with `Cloud::select`.

use rand::seq::index;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

use super::voxel_ids::VoxelIds;
use super::voxel_key::voxel_key;
use super::Cloud;

/// `k` distinct indices out of `0..n` chosen uniformly with a seeded generator (all of them, shuffled, if
/// `k ≥ n`). The same seed always gives the same subset on every platform.
pub fn random_indices(n: usize, k: usize, seed: u64) -> Vec<usize> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    index::sample(&mut rng, n, k.min(n)).into_vec()
}

/// A seeded random subset of `k` points (the evaluation protocol's subsampling).
pub fn random_subsample(cloud: &Cloud, k: usize, seed: u64) -> Cloud {
    cloud.select(&random_indices(cloud.len(), k, seed))
}

/// One point per occupied voxel of edge `voxel` (metres): the point nearest the centroid of the voxel's
/// points, so the output holds real measured points with their attributes. Indices are in first-seen order.
pub fn voxel_indices(xyz: &[[f32; 3]], voxel: f32) -> Vec<usize> {
    assert!(voxel > 0.0, "voxel size must be positive");
    let inv = 1.0 / voxel;
    // voxel → slot; per slot: sum of coordinates and count, then the point nearest their mean.
    let mut slots = VoxelIds::with_capacity(xyz.len() / 4);
    let mut slot_of = Vec::with_capacity(xyz.len());
    let mut sums: Vec<([f64; 3], u32)> = Vec::new();
    for p in xyz {
        let slot = slots.id_or_insert(voxel_key(p, inv));
        if slot as usize == sums.len() {
            sums.push(([0.0; 3], 0));
        }
        let entry = &mut sums[slot as usize];
        for (sum, &c) in entry.0.iter_mut().zip(p) {
            *sum += c as f64;
        }
        entry.1 += 1;
        slot_of.push(slot);
    }
    let mut best: Vec<(usize, f64)> = vec![(usize::MAX, f64::INFINITY); sums.len()];
    for (i, (p, &slot)) in xyz.iter().zip(&slot_of).enumerate() {
        let (sum, count) = sums[slot as usize];
        let d: f64 = (0..3).map(|a| (p[a] as f64 - sum[a] / count as f64).powi(2)).sum();
        if d < best[slot as usize].1 {
            best[slot as usize] = (i, d);
        }
    }
    best.into_iter().map(|(i, _)| i).collect()
}

/// Points grouped by voxel: the representative point of each group, and each point's group.
#[derive(Debug, Clone, PartialEq)]
pub struct VoxelGroups {
    pub representatives: Vec<usize>,
    pub group_of: Vec<u32>,
}

/// Groups `xyz` into cubic voxels of edge `voxel` (> 0), in order of first appearance.
pub fn voxel_groups(xyz: &[[f32; 3]], voxel: f32) -> VoxelGroups {
    let inv = 1.0 / voxel;
    let mut index = VoxelIds::with_capacity(xyz.len() / 4);
    let mut representatives = Vec::new();
    let group_of = xyz
        .iter()
        .enumerate()
        .map(|(i, p)| {
            let group = index.id_or_insert(voxel_key(p, inv));
            if group as usize == representatives.len() {
                representatives.push(i);
            }
            group
        })
        .collect();
    VoxelGroups { representatives, group_of }
}

/// Voxel-grid downsampling of a cloud (see `voxel_indices`).
pub fn voxel_downsample(cloud: &Cloud, voxel: f32) -> Cloud {
    cloud.select(&voxel_indices(&cloud.xyz, voxel))
}

fn squared_distance(a: &[f32; 3], b: &[f32; 3]) -> f32 {
    let d = [a[0] - b[0], a[1] - b[1], a[2] - b[2]];
    d[0] * d[0] + d[1] * d[1] + d[2] * d[2]
}

/// Farthest-point sampling of `k` points starting from point `start`: each next point is the one farthest from
/// all chosen so far (ties to the lowest index). Exact, and accelerated by a uniform grid: once the farthest
/// remaining distance is `d`, choosing a point `p` can only lower the distances of points within `d` of `p`,
/// so only the grid cells inside that sphere are visited. 100k points → 8192 samples in tens of milliseconds.
pub fn farthest_point_indices(xyz: &[[f32; 3]], k: usize, start: usize) -> Vec<usize> {
    let n = xyz.len();
    let k = k.min(n);
    if k == 0 {
        return Vec::new();
    }
    let grid = CellGrid::new(xyz, 32);
    // Points reordered cell by cell; `min_d[j]` is the squared distance of `grid.points[j]` to the chosen set.
    let mut min_d = vec![f32::INFINITY; n];
    let mut cell_max = vec![(f32::NEG_INFINITY, usize::MAX); grid.cells()];
    let mut chosen = Vec::with_capacity(k);
    let mut next = start.min(n - 1);
    let mut radius2 = f32::INFINITY;
    for _ in 0..k {
        chosen.push(next);
        let p = xyz[next];
        grid.for_cells_within(&p, radius2, |cell| {
            let range = grid.cell_range(cell);
            let mut best = (f32::NEG_INFINITY, usize::MAX);
            for j in range {
                let i = grid.points[j];
                let d = min_d[j].min(squared_distance(&xyz[i], &p));
                min_d[j] = d;
                if d > best.0 || (d == best.0 && i < best.1) {
                    best = (d, i);
                }
            }
            cell_max[cell] = best;
        });
        let mut far = (f32::NEG_INFINITY, usize::MAX);
        for &(d, i) in &cell_max {
            if d > far.0 || (d == far.0 && i < far.1) {
                far = (d, i);
            }
        }
        next = far.1;
        radius2 = far.0;
    }
    chosen
}

/// Farthest-point sampling of a cloud, starting from its first point.
pub fn farthest_point_sample(cloud: &Cloud, k: usize) -> Cloud {
    cloud.select(&farthest_point_indices(&cloud.xyz, k, 0))
}

/// A uniform grid over the bounding box holding about `per_cell` points per occupied cell, with the point
/// indices sorted by cell.
struct CellGrid {
    origin: [f32; 3],
    cell: f32,
    dims: [usize; 3],
    /// Start of each cell's run in `points` (one more entry than cells).
    starts: Vec<usize>,
    points: Vec<usize>,
}

impl CellGrid {
    fn new(xyz: &[[f32; 3]], per_cell: usize) -> Self {
        let mut lo = [f32::INFINITY; 3];
        let mut hi = [f32::NEG_INFINITY; 3];
        for p in xyz {
            for a in 0..3 {
                lo[a] = lo[a].min(p[a]);
                hi[a] = hi[a].max(p[a]);
            }
        }
        let extent: Vec<f32> = (0..3).map(|a| (hi[a] - lo[a]).max(1e-6)).collect();
        let target_cells = (xyz.len() / per_cell).max(1) as f32;
        let volume: f32 = extent.iter().product();
        let cell = (volume / target_cells).cbrt().max(extent.iter().cloned().fold(0.0, f32::max) / 256.0);
        let dims = [0, 1, 2].map(|a| ((extent[a] / cell).floor() as usize + 1).min(1 << 20));
        let mut grid = Self { origin: lo, cell, dims, starts: Vec::new(), points: Vec::new() };
        let ids: Vec<usize> = xyz.iter().map(|p| grid.cell_of(p)).collect();
        let mut counts = vec![0usize; grid.cells() + 1];
        for &c in &ids {
            counts[c + 1] += 1;
        }
        for c in 0..grid.cells() {
            counts[c + 1] += counts[c];
        }
        let mut fill = counts.clone();
        let mut points = vec![0; xyz.len()];
        for (i, &c) in ids.iter().enumerate() {
            points[fill[c]] = i;
            fill[c] += 1;
        }
        grid.starts = counts;
        grid.points = points;
        grid
    }

    fn cells(&self) -> usize {
        self.dims[0] * self.dims[1] * self.dims[2]
    }

    fn coord(&self, p: &[f32; 3], a: usize) -> usize {
        (((p[a] - self.origin[a]) / self.cell).floor().max(0.0) as usize).min(self.dims[a] - 1)
    }

    fn cell_of(&self, p: &[f32; 3]) -> usize {
        (self.coord(p, 2) * self.dims[1] + self.coord(p, 1)) * self.dims[0] + self.coord(p, 0)
    }

    fn cell_range(&self, cell: usize) -> std::ops::Range<usize> {
        self.starts[cell]..self.starts[cell + 1]
    }

    /// Calls `f` for every non-empty cell whose box comes closer to `p` than `sqrt(radius2)`.
    fn for_cells_within(&self, p: &[f32; 3], radius2: f32, mut f: impl FnMut(usize)) {
        let r = radius2.sqrt();
        let span = |a: usize| {
            if r.is_finite() {
                let lo = ((p[a] - r - self.origin[a]) / self.cell).floor().max(0.0) as usize;
                let hi = (((p[a] + r - self.origin[a]) / self.cell).floor().max(0.0) as usize).min(self.dims[a] - 1);
                lo.min(self.dims[a] - 1)..=hi
            } else {
                0..=self.dims[a] - 1
            }
        };
        let (sx, sy, sz) = (span(0), span(1), span(2));
        for z in sz {
            for y in sy.clone() {
                for x in sx.clone() {
                    let cell = (z * self.dims[1] + y) * self.dims[0] + x;
                    if self.starts[cell] == self.starts[cell + 1] {
                        continue;
                    }
                    let gap = |a: usize, i: usize| {
                        let lo = self.origin[a] + i as f32 * self.cell;
                        (lo - p[a]).max(p[a] - (lo + self.cell)).max(0.0)
                    };
                    let (gx, gy, gz) = (gap(0, x), gap(1, y), gap(2, z));
                    if gx * gx + gy * gy + gz * gz < radius2 {
                        f(cell);
                    }
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::Rng;

    fn random_points(n: usize, seed: u64) -> Vec<[f32; 3]> {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        (0..n)
            .map(|_| [rng.random_range(-20.0..20.0), rng.random_range(-20.0..20.0), rng.random_range(-2.0..2.0)])
            .collect()
    }

    fn naive_fps(xyz: &[[f32; 3]], k: usize, start: usize) -> Vec<usize> {
        let mut min_d = vec![f32::INFINITY; xyz.len()];
        let mut chosen = vec![start];
        while chosen.len() < k {
            let p = xyz[*chosen.last().unwrap()];
            let mut far = (f32::NEG_INFINITY, usize::MAX);
            for (i, q) in xyz.iter().enumerate() {
                min_d[i] = min_d[i].min(squared_distance(q, &p));
                if min_d[i] > far.0 {
                    far = (min_d[i], i);
                }
            }
            chosen.push(far.1);
        }
        chosen
    }

    #[test]
    fn random_indices_are_distinct_seeded_and_bounded() {
        let a = random_indices(1000, 100, 7);
        let b = random_indices(1000, 100, 7);
        let c = random_indices(1000, 100, 8);
        assert_eq!(a, b);
        assert_ne!(a, c);
        let mut s = a.clone();
        s.sort();
        s.dedup();
        assert_eq!(s.len(), 100);
        assert!(s.iter().all(|&i| i < 1000));
        assert_eq!(random_indices(5, 10, 1).len(), 5);
    }

    #[test]
    fn farthest_point_sampling_matches_the_naive_algorithm() {
        let xyz = random_points(3000, 3);
        assert_eq!(farthest_point_indices(&xyz, 200, 0), naive_fps(&xyz, 200, 0));
        assert_eq!(farthest_point_indices(&xyz, 50, 17), naive_fps(&xyz, 50, 17));
    }

    #[test]
    fn farthest_point_sampling_picks_the_extremes_of_a_line() {
        let xyz: Vec<[f32; 3]> = (0..11).map(|i| [i as f32, 0.0, 0.0]).collect();
        // From 5, the farthest is 0 (lowest index of the tie 0/10), then 10, then the middle ones.
        assert_eq!(farthest_point_indices(&xyz, 3, 5), vec![5, 0, 10]);
    }

    #[test]
    fn voxel_downsampling_keeps_one_point_nearest_each_centroid() {
        let xyz = vec![[0.1, 0.1, 0.1], [0.5, 0.5, 0.5], [0.45, 0.45, 0.45], [1.5, 0.2, 0.2], [-0.5, 0.0, 0.0]];
        // Voxel [0,1)³ holds points 0, 1, 2 (centroid 0.35): point 2 is nearest. Others are alone.
        assert_eq!(voxel_indices(&xyz, 1.0), vec![2, 3, 4]);
    }
}
