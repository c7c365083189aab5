//! The replay protocol's per-sweep scores (README, "Accuracy at full resolution"): Chamfer on every point, Chamfer above the ground, and the
//! F-score at a distance threshold, all at full resolution, computed from one pair of k-d trees.
//!
//! The F-score is the harmonic mean of precision (the share of synthetic points within the threshold of a real
//! one) and recall (the share of real points within the threshold of a synthetic one). The ground height is the
//! 5th percentile of z of the truth's points within 20 m horizontally; "above ground" means more than 0.3 m above
//! it, and the same threshold is applied to both clouds.

use rayon::prelude::*;

use crate::cloud::NearestNeighbors;

/// Radius (m, horizontal) of the truth points whose z gives the ground height.
pub const GROUND_RADIUS: f32 = 20.0;
/// Quantile of those z values taken as the ground height.
pub const GROUND_QUANTILE: f64 = 0.05;
/// A point counts as "above ground" this far (m) over the ground height.
pub const ABOVE_GROUND: f32 = 0.3;
/// The F-score threshold (m).
pub const F_THRESHOLD: f32 = 0.1;

/// Scores of one predicted sweep against the real one at its stamp.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct SweepScore {
    /// Chamfer distance on every point (m²).
    pub cd: f64,
    /// Chamfer distance on the points above the ground (m²; `NaN` when either side has none).
    pub cd_obj: f64,
    /// F-score at [`F_THRESHOLD`].
    pub f10: f64,
}

/// The ground height of a real sweep: the [`GROUND_QUANTILE`] of z of its points within [`GROUND_RADIUS`]
/// horizontally (nearest rank; `None` when no point lies that close).
pub fn ground_height(truth: &[[f32; 3]]) -> Option<f32> {
    let r2 = GROUND_RADIUS * GROUND_RADIUS;
    let mut z: Vec<f32> = truth.iter().filter(|p| p[0] * p[0] + p[1] * p[1] <= r2).map(|p| p[2]).collect();
    if z.is_empty() {
        return None;
    }
    z.sort_by(f32::total_cmp);
    let rank = (GROUND_QUANTILE * z.len() as f64).ceil().max(1.0) as usize;
    Some(z[rank.min(z.len()) - 1])
}

/// The points more than [`ABOVE_GROUND`] over `ground`.
pub fn above_ground(points: &[[f32; 3]], ground: f32) -> Vec<[f32; 3]> {
    points.iter().filter(|p| p[2] > ground + ABOVE_GROUND).copied().collect()
}

/// Chamfer distance and F-score of `pred` against `truth` from their two nearest-neighbour passes.
fn chamfer_and_f(pred: &[[f32; 3]], truth: &[[f32; 3]], threshold: f32) -> (f64, f64) {
    if pred.is_empty() || truth.is_empty() {
        return (f64::NAN, 0.0);
    }
    let (pred_tree, truth_tree) = rayon::join(|| NearestNeighbors::new(pred), || NearestNeighbors::new(truth));
    let (to_truth, to_pred) = rayon::join(|| truth_tree.nearest(pred), || pred_tree.nearest(truth));
    let t2 = threshold * threshold;
    let within = |d: &[f32]| d.par_iter().filter(|&&d2| d2 <= t2).count() as f64 / d.len() as f64;
    let (precision, recall) = (within(&to_truth.sq_dist), within(&to_pred.sq_dist));
    let f = if precision + recall > 0.0 { 2.0 * precision * recall / (precision + recall) } else { 0.0 };
    (to_truth.mean_sq_dist() + to_pred.mean_sq_dist(), f)
}

/// Scores `pred` against `truth`; `ground` is the truth's [`ground_height`].
pub fn sweep_score(pred: &[[f32; 3]], truth: &[[f32; 3]], ground: Option<f32>) -> SweepScore {
    let (cd, f10) = chamfer_and_f(pred, truth, F_THRESHOLD);
    let cd_obj = match ground {
        Some(g) => {
            let (p, t) = (above_ground(pred, g), above_ground(truth, g));
            if p.is_empty() || t.is_empty() {
                f64::NAN
            } else {
                chamfer_and_f(&p, &t, F_THRESHOLD).0
            }
        }
        None => f64::NAN,
    };
    SweepScore { cd, cd_obj, f10 }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_hand_computed_pair() {
        // Truth: four points on the ground (z = 0) and one at z = 1. Prediction: the same but the raised point
        // 0.05 m off in x, and one ground point 0.5 m off in y.
        let truth = [[1.0, 0.0, 0.0], [2.0, 0.0, 0.0], [3.0, 0.0, 0.0], [4.0, 0.0, 0.0], [5.0, 0.0, 1.0]];
        let pred = [[1.0, 0.0, 0.0], [2.0, 0.0, 0.0], [3.0, 0.0, 0.0], [4.0, 0.5, 0.0], [5.05, 0.0, 1.0]];
        let ground = ground_height(&truth);
        assert_eq!(ground, Some(0.0));
        let s = sweep_score(&pred, &truth, ground);
        // Each direction: one 0.25 (the 0.5 m point), one 0.0025 (the 0.05 m one), over 5 points.
        let one_way = (0.25 + 0.0025) / 5.0;
        assert!((s.cd - 2.0 * one_way).abs() < 1e-6, "{}", s.cd);
        // Precision = recall = 4/5 → F = 0.8.
        assert!((s.f10 - 0.8).abs() < 1e-9, "{}", s.f10);
        // Above ground: the raised point alone on each side, 0.05 m apart.
        assert!((s.cd_obj - 2.0 * 0.0025).abs() < 1e-6, "{}", s.cd_obj);
    }

    #[test]
    fn ground_height_is_the_fifth_percentile_within_twenty_metres() {
        // 100 points at z = 0..99 cm within 20 m, one far point far below (ignored).
        let mut pts: Vec<[f32; 3]> = (0..100).map(|i| [1.0, 0.0, i as f32 * 0.01]).collect();
        pts.push([30.0, 0.0, -5.0]);
        // Nearest rank: the 5th of 100 sorted values.
        assert_eq!(ground_height(&pts), Some(0.04));
        assert_eq!(ground_height(&[[30.0, 0.0, 0.0]]), None);
    }

    #[test]
    fn an_empty_prediction_scores_nan_and_zero() {
        let s = sweep_score(&[], &[[1.0, 0.0, 0.0]], Some(0.0));
        assert!(s.cd.is_nan() && s.cd_obj.is_nan());
        assert_eq!(s.f10, 0.0);
    }
}
