//! A static 3-D k-d tree for exact nearest-neighbour queries on LiDAR sweeps.
//!
//! Built once from a slice of points: each node splits its points at the median of their widest coordinate (the
//! points' own bounding box, not the cell's), down to leaves of at most [`LEAF`] points; the points are stored in
//! leaf order, so a leaf is one contiguous run. A query descends to its own leaf first, then visits the far side
//! of a split only while the split plane is nearer than the best point found. Median splits bound the depth by
//! log₂ of the point count, so the query's explicit stack is fixed-size and nothing recurses.
//!
//! Why not kiddo (the dependency this replaced): on PandaSet sweeps (106k points, queries from the neighbouring
//! sweep) its `ImmutableKdTree` answered a nearest-point query in ~0.5–0.6 µs and this tree in ~0.27–0.31 µs,
//! and 2× on a 6k-point ICP target too; nearest-neighbour queries were over half of a real-time window's CPU
//! time (blend, ICP, the moving-point test, object registration). kiddo built faster (11 against 17 ms for 106k
//! points); the build here splits its two halves in parallel from [`PARALLEL_BUILD`] points up.

use std::cmp::Ordering;

/// Most points in a leaf (16 measured fastest of 6, 8, 12, 16 on PandaSet sweeps).
pub const LEAF: usize = 16;
/// Nodes with at least this many points build their two halves in parallel.
pub const PARALLEL_BUILD: usize = 16_384;
/// Deepest possible tree: every split halves the points, and indices are `u32`.
const MAX_DEPTH: usize = 40;

/// A node: `axis < 3` splits at `split` into children `a` (below) and `b` (at or above); `axis == LEAF_AXIS` is
/// a leaf holding the stored points `a..b`.
#[derive(Debug, Clone, Copy)]
struct Node {
    split: f32,
    axis: u32,
    a: u32,
    b: u32,
}

const LEAF_AXIS: u32 = 3;

/// The tree: the points in leaf order, each one's index in the slice it was built from, and the nodes (root 0).
#[derive(Debug, Clone)]
pub struct KdTree {
    points: Vec<[f32; 3]>,
    index: Vec<u32>,
    nodes: Vec<Node>,
}

fn sq_dist(a: &[f32; 3], b: &[f32; 3]) -> f32 {
    let d = [a[0] - b[0], a[1] - b[1], a[2] - b[2]];
    d[0] * d[0] + d[1] * d[1] + d[2] * d[2]
}

impl KdTree {
    /// The tree of `points` (at least one; all finite, at most `u32::MAX`).
    pub fn new(points: &[[f32; 3]]) -> Self {
        assert!(!points.is_empty() && points.len() <= u32::MAX as usize, "a k-d tree needs 1..=u32::MAX points");
        // The points move with their indices while the tree is built: the partitions read no other memory.
        let mut entries: Vec<([f32; 3], u32)> = points.iter().zip(0..).map(|(&p, i)| (p, i)).collect();
        let nodes = build(&mut entries, 0);
        let (points, index) = entries.into_iter().unzip();
        Self { points, index, nodes }
    }

    pub fn len(&self) -> usize {
        self.points.len()
    }

    pub fn is_empty(&self) -> bool {
        self.points.is_empty()
    }

    /// The nearest point to `query`: its index in the built slice and its squared distance (of equally near
    /// points, the first the search meets). A query that is not finite gets index 0 at distance +∞.
    pub fn nearest(&self, query: &[f32; 3]) -> (u32, f32) {
        if !finite(query) {
            // No split orders it: without this, an infinite coordinate would visit every leaf.
            return (0, f32::INFINITY);
        }
        let (mut best, mut best_at) = (f32::INFINITY, 0usize);
        self.search(query, |a, b| {
            for (j, p) in (a..b).zip(&self.points[a..b]) {
                let d = sq_dist(p, query);
                if d < best {
                    best = d;
                    best_at = j;
                }
            }
            best
        });
        (self.index[best_at], best)
    }

    /// The `K` nearest points to `query`, nearest first, as (index, squared distance), for a small `K` known at
    /// compile time: the candidates live in a fixed array, not a growing row (at `K` = 3 on PandaSet sweeps about
    /// 0.65 µs a query against 0.9 µs through [`KdTree::k_nearest_into`], and 0.35 µs for the nearest alone).
    /// Of equally near points, the first the search meets. Slots beyond the tree's size, and every slot of a query
    /// that is not finite, are (0, +∞).
    pub fn nearest_few<const K: usize>(&self, query: &[f32; 3]) -> [(u32, f32); K] {
        let mut found = [(0usize, f32::INFINITY); K];
        if K == 0 || !finite(query) {
            return [(0, f32::INFINITY); K];
        }
        self.search(query, |a, b| {
            for (j, p) in (a..b).zip(&self.points[a..b]) {
                let d = sq_dist(p, query);
                if d < found[K - 1].1 {
                    // Insertion into the sorted array: shift the farther ones out by one.
                    let mut at = K - 1;
                    while at > 0 && d < found[at - 1].1 {
                        found[at] = found[at - 1];
                        at -= 1;
                    }
                    found[at] = (j, d);
                }
            }
            found[K - 1].1
        });
        found.map(|(j, d)| if d.is_finite() { (self.index[j], d) } else { (0, d) })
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
        self.search(query, |a, b| {
            for (j, p) in (a..b).zip(&self.points[a..b]) {
                let item = (self.index[j], sq_dist(p, query));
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

    /// Visits the leaves in search order: `visit` gets each leaf's range of stored positions and returns the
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
/// root first; leaf ranges are offset by `offset`, the subtree's first stored position.
fn build(entries: &mut [([f32; 3], u32)], offset: usize) -> Vec<Node> {
    let n = entries.len();
    if n <= LEAF {
        return vec![Node { split: 0.0, axis: LEAF_AXIS, a: offset as u32, b: (offset + n) as u32 }];
    }
    let (mut lo, mut hi) = ([f32::INFINITY; 3], [f32::NEG_INFINITY; 3]);
    for (p, _) in entries.iter() {
        for k in 0..3 {
            lo[k] = lo[k].min(p[k]);
            hi[k] = hi[k].max(p[k]);
        }
    }
    let axis = (0..3).max_by(|&x, &y| (hi[x] - lo[x]).total_cmp(&(hi[y] - lo[y]))).expect("three axes");
    let mid = n / 2;
    entries.select_nth_unstable_by(mid, |a, b| a.0[axis].total_cmp(&b.0[axis]));
    let split = entries[mid].0[axis];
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
