//! A static 3-D k-d tree for exact nearest-neighbour queries on LiDAR sweeps.
//!
//! Built once from a slice of points: each node splits its points near the median of their widest coordinate
//! (the points' own bounding box, not the cell's; the median of a sample, see [`split_near_median`]), down to
//! leaves of at most [`LEAF`] points. A leaf is stored as one block of coordinate rows (all x, all y, all z), so
//! its distances to a query are one packed pass and the leaf is skipped at once when none of them beats the
//! best so far. A query descends to its own leaf first, then visits the far side of a split only while the split
//! plane is nearer than the best point found. Every split leaves each side at least [`MIN_SHARE`] of its points,
//! which bounds the depth, so the query's explicit stack is fixed-size and nothing recurses.
//!
//! Why not kiddo: on LiDAR sweeps its `ImmutableKdTree` answers a nearest-point query about half as fast as this
//! tree, and nearest-neighbour queries are most of a real-time window's CPU time (blend, ICP, the moving-point
//! test, object registration). kiddo builds faster; the build here splits its two halves in parallel from
//! [`PARALLEL_BUILD`] points up. Leaves as coordinate blocks answer faster than one row per point
//! (`cargo bench --bench neighbors` measures build and queries at a sweep's size).

use std::cmp::Ordering;

/// Most points in a leaf, a power of two (the fastest of 16, 32 and 64 with the blocks).
pub const LEAF: usize = 32;
/// Nodes with at least this many points build their two halves in parallel.
pub const PARALLEL_BUILD: usize = 16_384;
/// Deepest possible tree: every split leaves each side at least [`MIN_SHARE`] of its points, and indices are `u32`.
const MAX_DEPTH: usize = 40;

/// A node: `axis < 3` splits at `split` into children `a` (at or below) and `b` (at or above); `axis == LEAF_AXIS` is
/// a leaf: block `a` of the tree's blocks, holding `b` points.
#[derive(Debug, Clone, Copy)]
struct Node {
    split: f32,
    axis: u32,
    a: u32,
    b: u32,
}

const LEAF_AXIS: u32 = 3;

/// A leaf's points, coordinate by coordinate, so that its distances to a query are one vector pass; the slots
/// past the leaf's count hold +∞, which no finite query is near.
#[derive(Debug, Clone, Copy)]
#[repr(C, align(64))]
struct Block {
    x: [f32; LEAF],
    y: [f32; LEAF],
    z: [f32; LEAF],
}

const _: () = assert!(LEAF.is_power_of_two(), "`smallest` halves the block");

impl Block {
    const EMPTY: Block = Block { x: [f32::INFINITY; LEAF], y: [f32::INFINITY; LEAF], z: [f32::INFINITY; LEAF] };

    /// The squared distance from `q` to every slot (the same arithmetic as [`sq_dist`], slot by slot).
    #[inline(always)]
    fn sq_dists(&self, q: &[f32; 3]) -> [f32; LEAF] {
        // Written as one zipped pass over the three rows: so it compiles to packed arithmetic.
        let (qx, qy, qz) = (q[0], q[1], q[2]);
        let mut d = [0.0f32; LEAF];
        for (d, ((&x, &y), &z)) in d.iter_mut().zip(self.x.iter().zip(&self.y).zip(&self.z)) {
            let (dx, dy, dz) = (x - qx, y - qy, z - qz);
            *d = dx * dx + dy * dy + dz * dz;
        }
        d
    }
}

/// The smallest of a block's distances, by halving (pairwise minima vectorise; a running minimum would not).
#[inline(always)]
fn smallest(d: &[f32; LEAF]) -> f32 {
    let mut m = *d;
    let mut width = LEAF;
    while width > 1 {
        width /= 2;
        for l in 0..width {
            m[l] = if m[l + width] < m[l] { m[l + width] } else { m[l] };
        }
    }
    m[0]
}

/// The first slot at distance `m`, one of the distances.
#[inline(always)]
fn first_at(d: &[f32; LEAF], m: f32) -> usize {
    d.iter().position(|&v| v == m).unwrap_or(0)
}

/// The tree: its leaves' points in blocks, each slot's index in the slice it was built from (`LEAF` per
/// block), and the nodes (root 0).
#[derive(Debug, Clone)]
pub struct KdTree {
    blocks: Vec<Block>,
    index: Vec<u32>,
    nodes: Vec<Node>,
    len: usize,
}

#[cfg(test)]
fn sq_dist(a: &[f32; 3], b: &[f32; 3]) -> f32 {
    let d = [a[0] - b[0], a[1] - b[1], a[2] - b[2]];
    d[0] * d[0] + d[1] * d[1] + d[2] * d[2]
}

/// Inserts slot `at` at squared distance `d` into `found` (sorted, nearest first) if it is nearer than the last
/// one; of equally near ones, the first inserted stays first.
#[inline(always)]
fn insert<const K: usize>(found: &mut [(usize, f32); K], at: usize, d: f32) {
    if d < found[K - 1].1 {
        let mut to = K - 1;
        while to > 0 && d < found[to - 1].1 {
            found[to] = found[to - 1];
            to -= 1;
        }
        found[to] = (at, d);
    }
}

impl KdTree {
    /// The tree of `points` (at least one, at most `u32::MAX`; a point that is not finite is never found by
    /// [`KdTree::nearest`] or [`KdTree::nearest_or_few`], and only fills a row of [`KdTree::k_nearest_into`] that
    /// the finite points cannot).
    pub fn new(points: &[[f32; 3]]) -> Self {
        assert!(!points.is_empty() && points.len() <= u32::MAX as usize, "a k-d tree needs 1..=u32::MAX points");
        // The points move with their indices while the tree is built: the partitions read no other memory. A
        // point that is not finite goes in at +∞, never near a query: a NaN coordinate would make a split value
        // NaN (and hide the points below it from every query) or a distance NaN (which `smallest` passes on).
        let mut entries: Vec<([f32; 3], u32)> =
            points.iter().zip(0..).map(|(&p, i)| (if finite(&p) { p } else { [f32::INFINITY; 3] }, i)).collect();
        let mut nodes = build(&mut entries, 0);
        let leaves = nodes.iter().filter(|n| n.axis == LEAF_AXIS).count();
        let (mut blocks, mut index) = (Vec::with_capacity(leaves), Vec::with_capacity(leaves * LEAF));
        for node in nodes.iter_mut().filter(|n| n.axis == LEAF_AXIS) {
            let run = &entries[node.a as usize..node.b as usize];
            let (mut block, mut ids) = (Block::EMPTY, [0u32; LEAF]);
            for (l, &(p, i)) in run.iter().enumerate() {
                (block.x[l], block.y[l], block.z[l], ids[l]) = (p[0], p[1], p[2], i);
            }
            *node = Node { a: blocks.len() as u32, b: run.len() as u32, ..*node };
            blocks.push(block);
            index.extend_from_slice(&ids);
        }
        Self { blocks, index, nodes, len: points.len() }
    }

    pub fn len(&self) -> usize {
        self.len
    }

    pub fn is_empty(&self) -> bool {
        self.len == 0
    }

    /// The nearest point to `query`: its index in the built slice and its squared distance (of equally near
    /// points, the first the search meets). A query that is not finite gets index 0 at distance +∞.
    pub fn nearest(&self, query: &[f32; 3]) -> (u32, f32) {
        if !finite(query) {
            // No split orders it: without this, an infinite coordinate would visit every leaf.
            return (0, f32::INFINITY);
        }
        let (mut best, mut best_at) = (f32::INFINITY, 0usize);
        self.search(query, |leaf, _| {
            let d = self.blocks[leaf].sq_dists(query);
            let m = smallest(&d);
            if m < best {
                (best, best_at) = (m, leaf * LEAF + first_at(&d, m));
            }
            best
        });
        (self.index[best_at], best)
    }

    /// The `K` nearest points to `query`, nearest first, as (index, squared distance), for a small `K` known at
    /// compile time: the candidates live in a fixed array, not a growing row (at `K` = 3 on PandaSet sweeps about
    /// 0.6 µs a query, and 0.25–0.3 µs for the nearest alone).
    /// Of equally near points, the first the search meets. Slots beyond the tree's size, and every slot of a query
    /// that is not finite, are (0, +∞).
    pub fn nearest_few<const K: usize>(&self, query: &[f32; 3]) -> [(u32, f32); K] {
        self.nearest_or_few::<K>(query, -1.0, f32::INFINITY)
    }

    /// [`KdTree::nearest_few`] within squared distance `reach`, in one search that stops at the nearest point
    /// when that lies within squared distance `alone`: then slot 0 is the nearest point (as [`KdTree::nearest`]
    /// finds it) and the other slots are (0, +∞). Slots beyond `reach` are (0, +∞) too. The search prunes by the
    /// `K`-th nearest so far until it has met a point within `alone`, then by the nearest: never farther than
    /// either answer needs, and without a second search for the queries that need all `K`. Meant for
    /// `alone ≤ reach`: a nearest point between `reach` and `alone` comes back empty, as beyond the reach.
    pub fn nearest_or_few<const K: usize>(&self, query: &[f32; 3], alone: f32, reach: f32) -> [(u32, f32); K] {
        const EMPTY: (u32, f32) = (0, f32::INFINITY);
        let mut found = [(0usize, f32::INFINITY); K];
        if K == 0 || !finite(query) {
            return [EMPTY; K];
        }
        self.search(query, |leaf, _| {
            let d = self.blocks[leaf].sq_dists(query);
            let m = smallest(&d);
            if found[0].1 <= alone || m <= alone {
                // The nearest alone from here on: this leaf or an earlier one holds a point within `alone`.
                if m < found[0].1 {
                    found[0] = (leaf * LEAF + first_at(&d, m), m);
                }
                found[0].1
            } else {
                if m < found[K - 1].1 {
                    for (l, &d) in d.iter().enumerate() {
                        insert(&mut found, leaf * LEAF + l, d);
                    }
                }
                found[K - 1].1.min(reach)
            }
        });
        let near = found[0].1 <= alone;
        let mut out = [EMPTY; K];
        for (slot, (o, &(at, d))) in out.iter_mut().zip(&found).enumerate() {
            if d <= reach && d.is_finite() && (slot == 0 || !near) {
                *o = (self.index[at], d);
            }
        }
        out
    }

    /// The `k` nearest points to `query` (`1 ≤ k ≤ len`), nearest first; equally near ones by index. Appended to
    /// `out` as (index, squared distance); a query that is not finite gets points 0..k at +∞.
    pub fn k_nearest_into(&self, query: &[f32; 3], k: usize, out: &mut Vec<(u32, f32)>) {
        assert!(k >= 1 && k <= self.len(), "k = {k} must lie in 1..={}", self.len());
        if !finite(query) {
            // A full row all the same (callers index rows by k): the first k points, at +∞.
            out.extend((0..k as u32).map(|i| (i, f32::INFINITY)));
            return;
        }
        let start = out.len();
        let mut worst = f32::INFINITY;
        self.search(query, |leaf, count| {
            let d = self.blocks[leaf].sq_dists(query);
            // A leaf none of whose points is as near as the k-th so far adds nothing (ties still go by index).
            if out.len() - start == k && smallest(&d) > worst {
                return worst;
            }
            for (&i, &d) in self.index[leaf * LEAF..].iter().zip(&d[..count]) {
                let item = (i, d);
                let found = &out[start..];
                if found.len() == k {
                    if !closer(&item, &found[k - 1]) {
                        continue;
                    }
                    out.pop();
                }
                let at = start + out[start..].partition_point(|e| closer(e, &item));
                out.insert(at, item);
                if out.len() - start == k {
                    worst = out[out.len() - 1].1;
                }
            }
            worst
        });
    }

    /// Visits the leaves in search order: `visit` gets each leaf's block and point count and returns the
    /// squared radius that still matters; a subtree beyond it is skipped.
    fn search(&self, query: &[f32; 3], mut visit: impl FnMut(usize, usize) -> f32) {
        let mut stack = [(0u32, 0.0f32); MAX_DEPTH];
        let mut depth = 0;
        let (mut node, mut gap) = (0u32, 0.0f32);
        let mut radius = f32::INFINITY;
        loop {
            // `gap`: the squared distance from the query to the split plane this subtree lies beyond.
            if gap <= radius {
                let n = self.nodes[node as usize];
                if n.axis == LEAF_AXIS {
                    radius = visit(n.a as usize, n.b as usize);
                } else {
                    let diff = query[n.axis as usize] - n.split;
                    let (near, far) = if diff < 0.0 { (n.a, n.b) } else { (n.b, n.a) };
                    stack[depth] = (far, diff * diff);
                    depth += 1;
                    node = near;
                    gap = 0.0;
                    continue;
                }
            }
            if depth == 0 {
                return;
            }
            depth -= 1;
            (node, gap) = stack[depth];
        }
    }
}

fn finite(p: &[f32; 3]) -> bool {
    p.iter().all(|v| v.is_finite())
}

/// `a` before `b`: nearer, or as near with the smaller index.
fn closer(a: &(u32, f32), b: &(u32, f32)) -> bool {
    match a.1.total_cmp(&b.1) {
        Ordering::Less => true,
        Ordering::Equal => a.0 < b.0,
        Ordering::Greater => false,
    }
}

/// The nodes of the subtree over `entries` (points with their indices, reordered in place into leaf order), its
/// root first; a leaf holds its range `a..b` of stored positions, offset by `offset` (the subtree's first), until
/// [`KdTree::new`] packs it into a block.
fn build(entries: &mut [([f32; 3], u32)], offset: usize) -> Vec<Node> {
    let n = entries.len();
    if n <= LEAF {
        return vec![Node { split: 0.0, axis: LEAF_AXIS, a: offset as u32, b: (offset + n) as u32 }];
    }
    let (mut lo, mut hi) = ([f32::INFINITY; 3], [f32::NEG_INFINITY; 3]);
    // Plain comparisons, not `f32::min`: every entry is finite or +∞ (no NaN to handle), and they compile to
    // single min/max instructions where `min`'s NaN rule does not.
    for (p, _) in entries.iter() {
        for k in 0..3 {
            lo[k] = if p[k] < lo[k] { p[k] } else { lo[k] };
            hi[k] = if p[k] > hi[k] { p[k] } else { hi[k] };
        }
    }
    let axis = (0..3).max_by(|&x, &y| (hi[x] - lo[x]).total_cmp(&(hi[y] - lo[y]))).expect("three axes");
    let (mid, split) = split_near_median(entries, axis);
    let (below, above) = entries.split_at_mut(mid);
    let (left, right) = if n >= PARALLEL_BUILD {
        rayon::join(|| build(below, offset), || build(above, offset + mid))
    } else {
        (build(below, offset), build(above, offset + mid))
    };
    // Root, then the left subtree, then the right one: child links shift by where each subtree lands.
    let (left_at, right_at) = (1u32, 1 + left.len() as u32);
    let mut nodes = Vec::with_capacity(1 + left.len() + right.len());
    nodes.push(Node { split, axis: axis as u32, a: left_at, b: right_at });
    for (subtree, at) in [(left, left_at), (right, right_at)] {
        nodes.extend(subtree.into_iter().map(|node| {
            if node.axis == LEAF_AXIS {
                node
            } else {
                Node { a: node.a + at, b: node.b + at, ..node }
            }
        }));
    }
    nodes
}

/// Entries sampled to choose a split value.
const SPLIT_SAMPLES: usize = 63;
/// Smallest share of a node's entries either child gets: each level keeps at most 60 % (plus one), so a tree
/// of `u32::MAX` points is at most 37 splits deep (log base 5/3 of its count over [`LEAF`]).
const MIN_SHARE: f32 = 0.4;
/// Nodes this small take the exact median (a sample would be most of them).
const EXACT_BELOW: usize = 1024;

/// Reorders `entries` along `axis` into those below a split value and those at or above it, and returns where
/// the second part starts and the split. The split is the median of [`SPLIT_SAMPLES`] entries spread through them,
/// and the entries are partitioned in one branch-free pass (a third of the time the exact median's selection
/// took on PandaSet sweeps); where that leaves either part with under [`MIN_SHARE`] of the entries (few distinct
/// values, or an unlucky sample), the exact median's selection is used instead, so the depth stays bounded.
fn split_near_median(entries: &mut [([f32; 3], u32)], axis: usize) -> (usize, f32) {
    let n = entries.len();
    if n < EXACT_BELOW {
        let mid = n / 2;
        entries.select_nth_unstable_by(mid, |a, b| a.0[axis].total_cmp(&b.0[axis]));
        return (mid, entries[mid].0[axis]);
    }
    let mut sample: [f32; SPLIT_SAMPLES] = std::array::from_fn(|k| entries[k * n / SPLIT_SAMPLES].0[axis]);
    sample.sort_unstable_by(f32::total_cmp);
    let pivot = sample[SPLIT_SAMPLES / 2];
    let mut below = 0;
    for i in 0..n {
        let is_below = entries[i].0[axis] < pivot;
        entries.swap(below, i);
        below += usize::from(is_below);
    }
    let least = (n as f32 * MIN_SHARE) as usize;
    if below >= least && n - below >= least {
        return (below, pivot);
    }
    let mid = n / 2;
    entries.select_nth_unstable_by(mid, |a, b| a.0[axis].total_cmp(&b.0[axis]));
    (mid, entries[mid].0[axis])
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    fn brute_nearest(points: &[[f32; 3]], q: &[f32; 3]) -> f32 {
        points.iter().map(|p| sq_dist(p, q)).fold(f32::INFINITY, f32::min)
    }

    /// Clustered points (rings on a plane, a wall, duplicates) like a sweep's, and queries near and far.
    fn scene(seed: u64, n: usize) -> (Vec<[f32; 3]>, Vec<[f32; 3]>) {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let mut points: Vec<[f32; 3]> = (0..n)
            .map(|i| match i % 3 {
                0 => {
                    let (r, a) = (rng.random_range(2.0..60.0f32), rng.random_range(0.0..std::f32::consts::TAU));
                    [r * a.cos(), r * a.sin(), -1.8]
                }
                1 => [10.0, rng.random_range(-20.0..20.0), rng.random_range(-1.8..3.0)],
                _ => std::array::from_fn(|_| rng.random_range(-80.0..80.0)),
            })
            .collect();
        points.extend(std::iter::repeat_n([0.0, 0.0, 0.0], 50));
        let queries = (0..2000)
            .map(|i| {
                if i % 2 == 0 {
                    let p = points[rng.random_range(0..points.len())];
                    p.map(|v| v + rng.random_range(-0.2..0.2))
                } else {
                    std::array::from_fn(|_| rng.random_range(-150.0..150.0))
                }
            })
            .collect();
        (points, queries)
    }

    #[test]
    fn nearest_matches_brute_force_and_names_the_point_found() {
        for (seed, n) in [(1, 5), (2, 17), (3, 1000), (4, 40_000)] {
            let (points, queries) = scene(seed, n);
            let tree = KdTree::new(&points);
            for q in &queries {
                let (i, d) = tree.nearest(q);
                assert_eq!(d, brute_nearest(&points, q), "seed {seed}, query {q:?}");
                assert_eq!(sq_dist(&points[i as usize], q), d, "the index names a point that near");
            }
        }
    }

    #[test]
    fn k_nearest_matches_a_full_sort() {
        let (points, queries) = scene(5, 3000);
        let tree = KdTree::new(&points);
        let mut out = Vec::new();
        for q in queries.iter().take(300) {
            for k in [1, 4, 10, 60] {
                out.clear();
                tree.k_nearest_into(q, k, &mut out);
                let mut all: Vec<(u32, f32)> =
                    points.iter().enumerate().map(|(i, p)| (i as u32, sq_dist(p, q))).collect();
                all.sort_by(|a, b| if closer(a, b) { Ordering::Less } else { Ordering::Greater });
                assert_eq!(out, all[..k], "k = {k}, query {q:?}");
            }
        }
    }

    #[test]
    fn nearest_few_matches_a_full_sort_in_distance_and_names_points_that_near() {
        // The scenes hold 50 duplicates at the origin: equally near points must still be three different ones.
        for (seed, n) in [(6, 10), (7, 3000), (8, 40_000)] {
            let (points, queries) = scene(seed, n);
            let tree = KdTree::new(&points);
            for q in queries.iter().take(400) {
                let mut all: Vec<f32> = points.iter().map(|p| sq_dist(p, q)).collect();
                all.sort_by(f32::total_cmp);
                let few: [(u32, f32); 3] = tree.nearest_few(q);
                for (slot, &(i, d)) in few.iter().enumerate() {
                    assert_eq!(d, all[slot], "seed {seed}, slot {slot}, query {q:?}");
                    assert_eq!(sq_dist(&points[i as usize], q), d, "the index names a point that near");
                }
                let distinct: std::collections::HashSet<u32> = few.iter().map(|f| f.0).collect();
                assert_eq!(distinct.len(), 3, "three different points");
            }
        }
        // Fewer points than slots: the real ones first (point 1 is the nearer), the rest empty at +∞.
        let tree = KdTree::new(&[[0.0, 0.0, 10.0], [0.0, 3.0, 4.0]]);
        assert_eq!(tree.nearest_few::<3>(&[0.0, 0.0, 0.0]), [(1, 25.0), (0, 100.0), (0, f32::INFINITY)]);
        assert_eq!(tree.nearest_few::<2>(&[f32::NAN, 0.0, 0.0]), [(0, f32::INFINITY); 2]);
    }

    #[test]
    fn nearest_or_few_is_the_nearest_alone_when_it_is_that_near_and_else_the_few_within_reach() {
        let (points, queries) = scene(10, 30_000);
        let tree = KdTree::new(&points);
        let (alone, reach) = (0.01f32, 0.09f32);
        let (mut near, mut few) = (0, 0);
        for q in &queries {
            let found: [(u32, f32); 3] = tree.nearest_or_few(q, alone, reach);
            let mut all: Vec<f32> = points.iter().map(|p| sq_dist(p, q)).collect();
            all.sort_by(f32::total_cmp);
            if all[0] <= alone {
                near += 1;
                // The same point `nearest` names, alone.
                assert_eq!(found[0], tree.nearest(q), "query {q:?}");
                assert_eq!(&found[1..], &[(0, f32::INFINITY); 2], "query {q:?}");
                continue;
            }
            few += usize::from(all[1] <= reach);
            for (slot, &(i, d)) in found.iter().enumerate() {
                if all[slot] <= reach {
                    assert_eq!(d, all[slot], "slot {slot}, query {q:?}");
                    assert_eq!(sq_dist(&points[i as usize], q), d, "the index names a point that near");
                } else {
                    assert_eq!((i, d), (0, f32::INFINITY), "beyond the reach: empty, slot {slot}, query {q:?}");
                }
            }
        }
        assert!(near > 50 && few > 50, "both cases met: {near} alone, {few} with more than one neighbour");
        // One slot: the nearest within the reach, whatever `alone` says.
        for q in queries.iter().take(500) {
            let (i, d) = tree.nearest(q);
            let one: [(u32, f32); 1] = tree.nearest_or_few(q, alone, reach);
            assert_eq!(one[0], if d <= reach { (i, d) } else { (0, f32::INFINITY) }, "query {q:?}");
        }
    }

    #[test]
    fn points_that_are_not_finite_are_never_found() {
        let points = vec![[f32::NAN, 0.0, 0.0], [1.0, 0.0, 0.0], [f32::INFINITY, 0.0, 0.0], [3.0, 0.0, 0.0]];
        let tree = KdTree::new(&points);
        assert_eq!(tree.nearest(&[0.0, 0.0, 0.0]), (1, 1.0));
        assert_eq!(tree.nearest_few::<3>(&[0.0, 0.0, 0.0]), [(1, 1.0), (3, 9.0), (0, f32::INFINITY)]);
        // Across many leaves: were the NaN points split on, the median would be NaN and the finite points below
        // it lost to every query.
        let mut points: Vec<[f32; 3]> = (0..400).map(|i| [i as f32, 0.0, 0.0]).collect();
        points.extend(std::iter::repeat_n([f32::NAN, 0.0, 0.0], 600));
        points.extend(std::iter::repeat_n([f32::NEG_INFINITY, 1.0, 0.0], 300));
        let tree = KdTree::new(&points);
        for x in [0.0f32, 5.0, 250.0, 398.0] {
            assert_eq!(tree.nearest(&[x, 0.0, 0.0]), (x as u32, 0.0), "query at {x}");
            assert_eq!(tree.nearest_few::<2>(&[x + 0.5, 0.0, 0.0]).map(|f| f.1), [0.25, 0.25], "query at {x} + 0.5");
        }
    }

    /// The deepest leaf's depth (splits above it).
    fn depth(tree: &KdTree) -> usize {
        let mut deepest = 0;
        let mut stack = vec![(0u32, 0usize)];
        while let Some((node, d)) = stack.pop() {
            let n = tree.nodes[node as usize];
            if n.axis == LEAF_AXIS {
                assert!(n.b as usize <= LEAF, "a leaf holds at most LEAF points");
                deepest = deepest.max(d);
            } else {
                stack.extend([(n.a, d + 1), (n.b, d + 1)]);
            }
        }
        deepest
    }

    #[test]
    fn sampled_splits_keep_the_tree_shallow_on_rings_walls_and_duplicates() {
        // A sweep-like scene, the same with a third of it one repeated point, and a line of few distinct values.
        let (mut points, _) = scene(11, 100_000);
        let bound =
            |n: usize| ((n as f64 / LEAF as f64).ln() / (1.0 / (1.0 - MIN_SHARE as f64)).ln()).ceil() as usize + 1;
        assert!(depth(&KdTree::new(&points)) <= bound(points.len()));
        points.extend(std::iter::repeat_n([5.0, 5.0, 5.0], 50_000));
        assert!(depth(&KdTree::new(&points)) <= bound(points.len()));
        let line: Vec<[f32; 3]> = (0..60_000).map(|i| [(i % 7) as f32, 0.0, 0.0]).collect();
        let tree = KdTree::new(&line);
        assert!(depth(&tree) <= bound(line.len()), "depth {}", depth(&tree));
        assert_eq!(tree.nearest(&[2.2, 0.0, 0.0]).1, sq_dist(&[2.0, 0.0, 0.0], &[2.2, 0.0, 0.0]));
        assert!(bound(u32::MAX as usize) < MAX_DEPTH, "the query stack holds the deepest possible tree");
    }

    #[test]
    fn nearest_few_of_one_is_the_nearest() {
        let (points, queries) = scene(9, 20_000);
        let tree = KdTree::new(&points);
        for q in &queries {
            assert_eq!(tree.nearest_few::<1>(q)[0].1, tree.nearest(q).1, "query {q:?}");
        }
    }

    #[test]
    fn duplicates_and_odd_queries_are_answered() {
        let mut points = vec![[1.0f32, 2.0, 3.0]; 5000];
        points.push([5.0, 5.0, 5.0]);
        let tree = KdTree::new(&points);
        assert_eq!(tree.nearest(&[5.0, 5.0, 4.0]), (5000, 1.0));
        assert_eq!(tree.nearest(&[1.0, 2.0, 3.5]).1, 0.25);
        for odd in [[f32::NAN, 0.0, 0.0], [f32::INFINITY, 1.0, 2.0], [f32::NAN; 3]] {
            assert_eq!(tree.nearest(&odd), (0, f32::INFINITY), "a query that is not finite: {odd:?}");
            let mut row = Vec::new();
            tree.k_nearest_into(&odd, 17, &mut row);
            assert_eq!(row.len(), 17, "a full row, whatever the query");
            assert!(row.iter().all(|&(i, d)| (i as usize) < points.len() && d == f32::INFINITY));
        }
        let mut out = Vec::new();
        tree.k_nearest_into(&[1.0, 2.0, 3.0], 3, &mut out);
        assert_eq!(out, vec![(0, 0.0), (1, 0.0), (2, 0.0)], "equally near: by index");
    }
}
