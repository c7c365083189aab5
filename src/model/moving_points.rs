//! Which points of an ego-motion-compensated window may be moving: after registration the static world lies on
//! itself from sweep to sweep, so a point far from every point of the neighbouring sweeps is on something that
//! moved (or was hidden before). The learned residual is fitted on those points and applied only to them.
//!
//! The sweeps are grouped into voxels of `voxel` (m); a voxel of sweep k is moving when its representative
//! point lies farther than `threshold` (m; and than `range_share` of its range, for the sparse far field) from
//! the nearest representative of each neighbouring sweep (k − 1 and k + 1 where they exist).

use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use super::shared_flow::voxel_groups;
use crate::cloud::NearestNeighbors;

/// Settings of the moving-point test.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct MovingPointsConfig {
    /// Fit and apply the residual only on moving points (false: every point).
    pub enabled: bool,
    pub voxel: f32,
    pub threshold: f32,
    pub range_share: f32,
}

impl Default for MovingPointsConfig {
    fn default() -> Self {
        Self { enabled: false, voxel: 0.3, threshold: 0.5, range_share: 0.02 }
    }
}

/// Per sweep: the moving flag of every point, and the moving voxels' representative points.
pub struct MovingPoints {
    pub masks: Vec<Vec<bool>>,
    pub samples: Vec<Vec<[f32; 3]>>,
}

/// Finds the moving points of `sweeps` (in one common frame).
pub fn moving_points(sweeps: &[Vec<[f32; 3]>], config: &MovingPointsConfig) -> MovingPoints {
    let groups: Vec<_> = sweeps.par_iter().map(|xyz| voxel_groups(xyz, config.voxel)).collect();
    let representatives: Vec<Vec<[f32; 3]>> =
        groups.iter().zip(sweeps).map(|(g, xyz)| g.representatives.iter().map(|&i| xyz[i]).collect()).collect();
    let trees: Vec<NearestNeighbors> = representatives.par_iter().map(|r| NearestNeighbors::new(r)).collect();
    let mut masks = Vec::with_capacity(sweeps.len());
    let mut samples = Vec::with_capacity(sweeps.len());
    for k in 0..sweeps.len() {
        let reps = &representatives[k];
        let neighbours: Vec<usize> = [k.wrapping_sub(1), k + 1].into_iter().filter(|&j| j < sweeps.len()).collect();
        let mut moving = vec![!neighbours.is_empty(); reps.len()];
        for &j in &neighbours {
            if trees[j].is_empty() {
                continue;
            }
            let nearest = trees[j].nearest(reps);
            for (v, (&d2, p)) in nearest.sq_dist.iter().zip(reps).enumerate() {
                let range = (p[0] * p[0] + p[1] * p[1] + p[2] * p[2]).sqrt();
                let limit = config.threshold.max(config.range_share * range);
                if d2 <= limit * limit {
                    moving[v] = false;
                }
            }
        }
        masks.push(groups[k].group_of.iter().map(|&g| moving[g as usize]).collect());
        samples.push(reps.iter().zip(&moving).filter(|(_, &m)| m).map(|(p, _)| *p).collect());
    }
    MovingPoints { masks, samples }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_box_that_moves_is_moving_and_the_floor_is_not() {
        // A floor (static) and a 1 m box that moves 2 m per sweep.
        let sweep = |k: usize| {
            let mut pts = Vec::new();
            for i in 0..40 {
                for j in 0..40 {
                    pts.push([i as f32 * 0.25, j as f32 * 0.25, 0.0]);
                }
            }
            for i in 0..10 {
                for j in 0..10 {
                    pts.push([2.0 * k as f32 + i as f32 * 0.1, 5.0, 1.0 + j as f32 * 0.1]);
                }
            }
            pts
        };
        let sweeps: Vec<_> = (0..4).map(sweep).collect();
        let found = moving_points(&sweeps, &MovingPointsConfig { enabled: true, ..Default::default() });
        for k in 0..4 {
            let mask = &found.masks[k];
            assert!(mask[..1600].iter().all(|&m| !m), "sweep {k}: floor flagged");
            assert!(mask[1600..].iter().all(|&m| m), "sweep {k}: box not flagged");
            assert!(!found.samples[k].is_empty());
        }
    }
}
