//! Scoring synthetic sweeps against the simulator's true sweeps at the same stamps: Chamfer distance on every
//! point (squared distances, both directions), approximate-matching EMD on a random subsample of both sweeps
//! (EMD costs O(n²): a couple of thousand points keep the demo fast), Chamfer distance on the points above the
//! ground alone, and the per-point error the picture shows.
//!
//! Why the score above the ground: on flat ground a spinning LiDAR's rings lie at fixed ranges from the sensor,
//! so a sweep copied unchanged reproduces them exactly, while a sweep moved with the ego-motion shifts them.
//! The ground holds most points, so CD on every point can favour copying even where everything that stands on
//! the ground is better placed by a motion model.

use rayon::prelude::*;

use crate::cloud::sampling::random_indices;
use crate::cloud::Cloud;
use crate::cloud::NearestNeighbors;
use crate::metrics::{chamfer, emd, FrameScore};

/// How sweeps are scored.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ScoringConfig {
    /// EMD on at most this many points of each sweep (a random subsample).
    pub emd_points: usize,
    /// Seed of the subsampling.
    pub seed: u64,
    /// Points this high above the ground (m) or higher count as above the ground.
    pub ground_clearance: f32,
}

impl Default for ScoringConfig {
    fn default() -> Self {
        Self { emd_points: 2048, seed: 0, ground_clearance: 0.3 }
    }
}

/// The scores of one synthetic sweep.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SweepScore {
    /// CD on every point, EMD on equal-size random subsamples.
    pub all: FrameScore,
    /// CD on the points above the ground (`NaN` if either sweep has none).
    pub cd_above_ground: f32,
}

/// The points at least `clearance` above flat ground `mount_height` below a level sensor.
fn above_ground(cloud: &Cloud, mount_height: f32, clearance: f32) -> Vec<[f32; 3]> {
    cloud.xyz.iter().copied().filter(|p| p[2] >= clearance - mount_height).collect()
}

/// Scores a synthetic sweep against the truth (`mount_height`: the sensor's height above the flat ground).
pub fn score_sweep(pred: &Cloud, truth: &Cloud, mount_height: f32, config: &ScoringConfig) -> SweepScore {
    let k = config.emd_points.min(pred.len()).min(truth.len());
    let subsample = |cloud: &Cloud, salt: u64| -> Vec<[f32; 3]> {
        random_indices(cloud.len(), k, config.seed ^ salt ^ cloud.stamp.as_nanos() as u64)
            .into_iter()
            .map(|i| cloud.xyz[i])
            .collect()
    };
    let ((cd, cd_above_ground), emd) = rayon::join(
        || {
            let above = |c: &Cloud| above_ground(c, mount_height, config.ground_clearance);
            (chamfer(&pred.xyz, &truth.xyz), chamfer(&above(pred), &above(truth)))
        },
        || {
            let (a, b) = (subsample(pred, 1), subsample(truth, 2));
            emd(&a, &b)
        },
    );
    SweepScore { all: FrameScore { cd, emd }, cd_above_ground }
}

/// Scores each prediction against the truth at its stamp.
pub fn score_all(pairs: &[(&Cloud, &Cloud)], mount_height: f32, config: &ScoringConfig) -> Vec<SweepScore> {
    pairs.par_iter().with_max_len(1).map(|(pred, truth)| score_sweep(pred, truth, mount_height, config)).collect()
}

/// For every point of `pred`, the distance (m) to the nearest point of `truth`.
pub fn point_errors(pred: &Cloud, truth: &Cloud) -> Vec<f32> {
    NearestNeighbors::new(&truth.xyz).nearest(&pred.xyz).sq_dist.iter().map(|d| d.sqrt()).collect()
}
