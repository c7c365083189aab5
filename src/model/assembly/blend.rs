//! Blending two real sweeps that were moved to the same time into one: every point of the nearer sweep that no
//! earlier step placed (the ground re-cast) moves towards the other sweep's surface near it, by the other sweep's
//! share of the time between them.
//!
//! At the midpoint of a static scene this averages two measurements of the same surface (the sensor's range
//! noise drops by √2, so the blend is closer to a third sweep than either real one is); on a surface that moved
//! between the sweeps it is a nearest-neighbour scene flow, interpolated linearly. Where the point moves to is the
//! inverse-square-distance mean of its [`BlendConfig::neighbors`] nearest points in the other sweep (weights
//! 1 / (d² + [`SOFTENING`]²)): one neighbour snaps the point towards a single sample of the other scan pattern,
//! three interpolate between the samples around it, so the blended point lies on the other sweep's surface
//! rather than on one of its samples. A neighbour farther than `radius` is another object (something that
//! appeared or was occluded) and takes no part; a point whose nearest neighbour is that far stays where it is.
//! The output keeps the nearer sweep's points, order and attributes: a real sensor's scan pattern and count.
//!
//! The radius (2 m) is where the replay scores stop improving: sparse far returns have their nearest neighbour a
//! metre or more away on the same surface, and a larger gate would pair distinct objects. Three neighbours score
//! better than one on every shared recording; more than three add nothing. One search per point answers both
//! cases ([`NearestNeighbors::nearest_or_few`]), cheaper than a nearest-point search followed by a few-nearest
//! one (docs/design.md, "Assembly").

use crate::cloud::NearestNeighbors;
use crate::schema::{above, count, settings, switch};

/// Softening (m) of the inverse-square weights: neighbours nearer than this weigh about the same.
pub const SOFTENING: f32 = 0.05;
/// A nearest neighbour this close (m; within the sensors' range noise) is the same sample of the surface: the
/// point moves towards it alone, and the search ends at the nearest point. Within this radius the replay scores
/// equal those of searching the neighbours of every point; wider radii lose F-score.
pub const SAME_SAMPLE: f32 = 0.03;
/// Most neighbours a blended point may move towards (`blend_towards` has one arm per count).
pub const MAX_NEIGHBORS: usize = 4;
const _: () = assert!(MAX_NEIGHBORS == 4, "blend_towards matches the counts 1..=4");

settings! {
    /// The blend towards the interval's other sweep.
    #[derive(Copy)]
    pub struct BlendConfig {
        /// Move each point (but the re-cast ground) towards the other sweep's surface by that sweep's time share
        /// (off: the nearer sweep alone, the papers' assembly).
        pub enabled: bool = true => switch(),
        /// Largest distance to a neighbour of the other sweep that is still the same surface.
        pub radius: f32 = 2.0 => above(0.0, 1000.0).unit("m"),
        /// Nearest points of the other sweep whose inverse-square-weighted mean a point moves towards.
        pub neighbors: usize = 3 => count(1, MAX_NEIGHBORS as i64),
    }
}

/// The nearer sweep's points `near` (already at the target time), each moved by `weight` (0 ≤ weight ≤ ½, the
/// other sweep's time share) towards the weighted mean of its nearest neighbours in the other sweep (those within
/// the radius; a point whose nearest is beyond it stays). A point marked in `placed` (one flag per point, when
/// given: an earlier step put it where it belongs) stays too, and costs no search. `to_other`
/// maps a moved point into the frame `other_tree` was built in, `from_other` maps the mean back: the tree is built
/// once per sweep. A neighbour count outside 1..=[`MAX_NEIGHBORS`] is clamped into it (the settings refuse one).
#[allow(clippy::too_many_arguments)]
pub fn blend_towards(
    near: &[[f32; 3]],
    placed: Option<&[bool]>,
    other_tree: &NearestNeighbors,
    other: &[[f32; 3]],
    to_other: impl Fn(&[f32; 3]) -> [f32; 3] + Sync,
    from_other: impl Fn(&[f32; 3]) -> [f32; 3] + Sync,
    weight: f32,
    reach: BlendConfig,
) -> Vec<[f32; 3]> {
    use rayon::prelude::*;
    let target = |q: &[f32; 3]| match reach.neighbors.clamp(1, MAX_NEIGHBORS) {
        1 => surface_target::<1>(other_tree, other, q, reach.radius),
        2 => surface_target::<2>(other_tree, other, q, reach.radius),
        3 => surface_target::<3>(other_tree, other, q, reach.radius),
        _ => surface_target::<4>(other_tree, other, q, reach.radius),
    };
    assert!(placed.is_none_or(|placed| placed.len() == near.len()), "one placed flag per point");
    let placed = |i: usize| placed.is_some_and(|placed| placed[i]);
    near.par_iter()
        .enumerate()
        .with_min_len(1024)
        .map(|(i, p)| match (!placed(i)).then(|| target(&to_other(p))).flatten() {
            None => *p,
            Some(t) => {
                let b = from_other(&t);
                [p[0] + weight * (b[0] - p[0]), p[1] + weight * (b[1] - p[1]), p[2] + weight * (b[2] - p[2])]
            }
        })
        .collect()
}

/// Where a query (in the other sweep's frame) moves towards: its nearest point of `other` when that is within
/// [`SAME_SAMPLE`], else the inverse-square-weighted mean of those of its `K` nearest within `radius`; `None` when
/// the nearest is farther than `radius`. One search: it stops at the nearest point once it has met one within
/// [`SAME_SAMPLE`] (PandaSet: 72–83 % of the queries while the ego car stands, about a third once it drives), and
/// never looks beyond the radius.
fn surface_target<const K: usize>(
    tree: &NearestNeighbors,
    other: &[[f32; 3]],
    q: &[f32; 3],
    radius: f32,
) -> Option<[f32; 3]> {
    let (r2, same2, soft2) = (radius * radius, SAME_SAMPLE * SAME_SAMPLE, SOFTENING * SOFTENING);
    let found = tree.nearest_or_few::<K>(q, same2, r2);
    // Slot 0 is empty (at +∞) when the nearest point lies beyond the radius.
    let (i, d2) = found[0];
    if d2 > r2 {
        return None;
    }
    if K == 1 || d2 <= same2 {
        return Some(other[i as usize]);
    }
    let (mut sum, mut total) = ([0.0f32; 3], 0.0f32);
    // Only neighbours within the radius are the same surface (the nearest one is); the search leaves the slots
    // beyond it empty, at +∞.
    for &(j, d2) in found.iter().filter(|f| f.1 <= r2) {
        let w = 1.0 / (d2 + soft2);
        let o = &other[j as usize];
        sum = [sum[0] + w * o[0], sum[1] + w * o[1], sum[2] + w * o[2]];
        total += w;
    }
    Some(sum.map(|v| v / total))
}

/// [`blend_towards`] for an `other` sweep kept in its own sensor frame, with `other_tree` built from it as it is:
/// `other_to_near` (a registered pose) maps its points into the frame the `near` points are in.
pub fn blend_towards_registered(
    near: &[[f32; 3]],
    placed: Option<&[bool]>,
    other_tree: &NearestNeighbors,
    other: &[[f32; 3]],
    other_to_near: &nalgebra::Isometry3<f64>,
    weight: f32,
    reach: BlendConfig,
) -> Vec<[f32; 3]> {
    use crate::model::ego::transform_point;
    let near_to_other = other_to_near.inverse();
    blend_towards(
        near,
        placed,
        other_tree,
        other,
        |p| transform_point(&near_to_other, p),
        |p| transform_point(other_to_near, p),
        weight,
        reach,
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    fn same(p: &[f32; 3]) -> [f32; 3] {
        *p
    }

    fn one(radius: f32) -> BlendConfig {
        BlendConfig { radius, neighbors: 1, enabled: true }
    }

    #[test]
    fn several_neighbours_move_the_point_towards_their_inverse_square_mean() {
        // Two samples of a line y = 1 at x = 0 and x = 0.3, and a far one; the point sits at x = 0.1.
        let other = vec![[0.0, 1.0, 0.0], [0.3, 1.0, 0.0], [0.0, 9.0, 0.0]];
        let tree = NearestNeighbors::new(&other);
        let near = [[0.1f32, 0.0, 0.0]];
        let reach = BlendConfig { radius: 1.2, neighbors: 2, enabled: true };
        let out = blend_towards(&near, None, &tree, &other, same, same, 0.5, reach);
        // Hand computed: d² = 1.01 and 1.04, weights 1 / (d² + 0.0025).
        let (wa, wb) = (1.0 / (1.01 + 0.0025), 1.0 / (1.04 + 0.0025));
        let mean_x = (wa * 0.0 + wb * 0.3) / (wa + wb);
        assert!((out[0][0] - (0.1 + 0.5 * (mean_x - 0.1))).abs() < 1e-6, "{:?}", out[0]);
        assert!((out[0][1] - 0.5).abs() < 1e-6, "halfway to the line: {:?}", out[0]);
        // A third neighbour 9 m away is another surface, beyond the radius: it takes no part ...
        let three = blend_towards(&near, None, &tree, &other, same, same, 0.5, BlendConfig { neighbors: 3, ..reach });
        assert_eq!(three, out);
        // ... and within a 10 m radius it does, with its small weight.
        let wide = blend_towards(
            &near,
            None,
            &tree,
            &other,
            same,
            same,
            0.5,
            BlendConfig { radius: 10.0, neighbors: 3, enabled: true },
        );
        let wc = 1.0 / (0.01 + 81.0 + 0.0025);
        let mean_y = (wa + wb + wc * 9.0) / (wa + wb + wc);
        assert!((wide[0][1] - 0.5 * mean_y).abs() < 1e-5 && wide[0][1] > 0.5 + 1e-4, "{:?}", wide[0]);
        // The gate is on the nearest neighbour: beyond the radius the point stays.
        let gated = blend_towards(&near, None, &tree, &other, same, same, 0.5, BlendConfig { radius: 0.9, ..reach });
        assert_eq!(gated, near);
        // A sweep of one point: the slots beyond it weigh nothing.
        let lone = NearestNeighbors::new(&other[..1]);
        let out =
            blend_towards(&near, None, &lone, &other[..1], same, same, 0.5, BlendConfig { neighbors: 4, ..reach });
        assert!((out[0][0] - 0.05).abs() < 1e-6 && (out[0][1] - 0.5).abs() < 1e-6, "{:?}", out[0]);
    }

    #[test]
    fn a_neighbour_within_the_same_sample_distance_is_taken_alone() {
        // The nearest point 2 cm away (under SAME_SAMPLE) and two more 0.2 m away: with three neighbours the point
        // still moves towards the nearest alone; 4 cm away, towards the weighted mean of all three.
        for (gap, alone) in [(0.02f32, true), (0.04, false)] {
            let other = vec![[gap, 0.0, 0.0], [0.0, 0.2, 0.0], [0.0, -0.2, 0.0]];
            let tree = NearestNeighbors::new(&other);
            let near = [[0.0f32, 0.0, 0.0]];
            let out = blend_towards(
                &near,
                None,
                &tree,
                &other,
                same,
                same,
                0.5,
                BlendConfig { radius: 2.0, neighbors: 3, enabled: true },
            );
            let (w0, w1) = (1.0 / (gap * gap + 0.0025), 1.0 / (0.04 + 0.0025));
            let x = if alone { gap } else { w0 * gap / (w0 + 2.0 * w1) };
            assert!((out[0][0] - 0.5 * x).abs() < 1e-7 && out[0][1].abs() < 1e-7, "gap {gap}: {:?}", out[0]);
        }
    }

    #[test]
    fn points_move_by_the_weight_towards_their_neighbour_within_the_radius() {
        let near = vec![[0.0, 0.0, 0.0], [10.0, 0.0, 0.0], [20.0, 0.0, 0.0]];
        let other = vec![[0.2, 0.0, 0.0], [10.0, 0.4, 0.0], [25.0, 0.0, 0.0]];
        let tree = NearestNeighbors::new(&other);
        let out = blend_towards(&near, None, &tree, &other, same, same, 0.5, one(0.5));
        assert_eq!(out[0], [0.1, 0.0, 0.0]);
        assert_eq!(out[1], [10.0, 0.2, 0.0]);
        // The neighbour is 5 m away: another surface, the point stays.
        assert_eq!(out[2], [20.0, 0.0, 0.0]);
        // Weight 0 is the nearer sweep itself.
        assert_eq!(blend_towards(&near, None, &tree, &other, same, same, 0.0, one(0.5)), near);
        // A point an earlier step placed stays; the others move as they do without the flags.
        let placed = [false, true, false];
        let out = blend_towards(&near, Some(&placed), &tree, &other, same, same, 0.5, one(0.5));
        assert_eq!(out, [[0.1, 0.0, 0.0], [10.0, 0.0, 0.0], [20.0, 0.0, 0.0]]);
    }

    #[test]
    fn the_frame_maps_are_applied_both_ways() {
        // The other sweep is stored 100 m along x; the maps take points there and back.
        let other = vec![[100.2, 0.0, 0.0]];
        let tree = NearestNeighbors::new(&other);
        let out = blend_towards(
            &[[0.0, 0.0, 0.0]],
            None,
            &tree,
            &other,
            |p| [p[0] + 100.0, p[1], p[2]],
            |p| [p[0] - 100.0, p[1], p[2]],
            0.25,
            one(0.5),
        );
        assert!((out[0][0] - 0.05).abs() < 1e-5, "{:?}", out[0]);
    }
}
