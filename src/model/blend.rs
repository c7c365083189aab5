//! Blending two real sweeps that were moved to the same time into one: every point of the nearer sweep moves
//! towards its nearest neighbour in the other sweep, by the other sweep's share of the time between them.
//!
//! At the midpoint of a static scene this averages two measurements of the same surface (the sensor's range
//! noise drops by √2, so the blend is closer to a third sweep than either real one is); on a surface that moved
//! between the sweeps it is a nearest-neighbour scene flow, interpolated linearly. A neighbour farther than
//! `radius` is another object (something that appeared or was occluded): such points stay where they are.
//! The output keeps the nearer sweep's points, order and attributes: a real sensor's scan pattern and count.
//!
//! The radius was measured with `tests/interpolation.rs` (PandaSet at 5 Hz, rigid ego-motion, midpoint sweeps
//! against the withheld ones, mean Chamfer m² over 19 intervals; previous neighbour 0.0865, next 0.0976):
//! off 0.0865 (closer than both neighbours in 4 of 19), 0.25 m 0.0859 (10), 0.5 m 0.0842 (10), 1 m 0.0817 (11),
//! 2 m 0.0780 (12), 10 m 0.0780 (12). Sparse far returns have their nearest neighbour a metre or more away on
//! the same surface, so small radii leave them alone; 2 m is the default, the gain beyond it is nil and
//! a larger gate would pair distinct objects.

use serde::{Deserialize, Serialize};

use crate::cloud::NearestNeighbors;

/// Settings of the blend.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct BlendConfig {
    /// Blend at all (false: the nearer sweep alone, the papers' assembly).
    pub enabled: bool,
    /// Largest distance (m) to a neighbour that is still the same surface.
    pub radius: f32,
}

impl Default for BlendConfig {
    fn default() -> Self {
        Self { enabled: true, radius: 2.0 }
    }
}

/// The nearer sweep's points `near` (already at the target time), each moved by `weight` (0 ≤ weight ≤ ½, the
/// other sweep's time share) towards its nearest neighbour in the other sweep. `to_other` maps a moved point into
/// the frame `other_tree` was built in, `from_other` maps the neighbour back: the tree is built once per sweep.
pub fn blend_towards(
    near: &[[f32; 3]],
    other_tree: &NearestNeighbors,
    other: &[[f32; 3]],
    to_other: impl Fn(&[f32; 3]) -> [f32; 3] + Sync,
    from_other: impl Fn(&[f32; 3]) -> [f32; 3] + Sync,
    weight: f32,
    radius: f32,
) -> Vec<[f32; 3]> {
    use rayon::prelude::*;
    let queries: Vec<[f32; 3]> = near.par_iter().map(&to_other).collect();
    let matches = other_tree.nearest(&queries);
    let r2 = radius * radius;
    near.par_iter()
        .zip(matches.index.par_iter().zip(&matches.sq_dist))
        .map(|(p, (&j, &d2))| {
            if d2 > r2 {
                return *p;
            }
            let b = from_other(&other[j as usize]);
            [p[0] + weight * (b[0] - p[0]), p[1] + weight * (b[1] - p[1]), p[2] + weight * (b[2] - p[2])]
        })
        .collect()
}

/// [`blend_towards`] for an `other` sweep kept in its own sensor frame, with `other_tree` built from it as it is:
/// `other_to_near` (a registered pose) maps its points into the frame the `near` points are in.
pub fn blend_towards_registered(
    near: &[[f32; 3]],
    other_tree: &NearestNeighbors,
    other: &[[f32; 3]],
    other_to_near: &nalgebra::Isometry3<f64>,
    weight: f32,
    radius: f32,
) -> Vec<[f32; 3]> {
    use crate::model::baselines::transform_point;
    let near_to_other = other_to_near.inverse();
    blend_towards(
        near,
        other_tree,
        other,
        |p| transform_point(&near_to_other, p),
        |p| transform_point(other_to_near, p),
        weight,
        radius,
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    fn same(p: &[f32; 3]) -> [f32; 3] {
        *p
    }

    #[test]
    fn points_move_by_the_weight_towards_their_neighbour_within_the_radius() {
        let near = vec![[0.0, 0.0, 0.0], [10.0, 0.0, 0.0], [20.0, 0.0, 0.0]];
        let other = vec![[0.2, 0.0, 0.0], [10.0, 0.4, 0.0], [25.0, 0.0, 0.0]];
        let tree = NearestNeighbors::new(&other);
        let out = blend_towards(&near, &tree, &other, same, same, 0.5, 0.5);
        assert_eq!(out[0], [0.1, 0.0, 0.0]);
        assert_eq!(out[1], [10.0, 0.2, 0.0]);
        // The neighbour is 5 m away: another surface, the point stays.
        assert_eq!(out[2], [20.0, 0.0, 0.0]);
        // Weight 0 is the nearer sweep itself.
        assert_eq!(blend_towards(&near, &tree, &other, same, same, 0.0, 0.5), near);
    }

    #[test]
    fn the_frame_maps_are_applied_both_ways() {
        // The other sweep is stored 100 m along x; the maps take points there and back.
        let other = vec![[100.2, 0.0, 0.0]];
        let tree = NearestNeighbors::new(&other);
        let out = blend_towards(
            &[[0.0, 0.0, 0.0]],
            &tree,
            &other,
            |p| [p[0] + 100.0, p[1], p[2]],
            |p| [p[0] - 100.0, p[1], p[2]],
            0.25,
            0.5,
        );
        assert!((out[0][0] - 0.05).abs() < 1e-5, "{:?}", out[0]);
    }
}
