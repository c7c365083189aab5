//! The replay protocol's per-sweep scores (docs/evaluation.md, "The replay protocol"): Chamfer on every point, Chamfer above the ground, and the
//! F-score at a distance threshold, all at full resolution, computed from one pair of k-d trees; beside them the
//! Chamfer distance with each point's squared distance capped at [`CD_CAP`].
//!
//! The capped Chamfer is a diagnostic next to the protocol's own `cd`, not a replacement: the mean CD of a full
//! sweep is carried by a handful of stray returns (on PandaSet a single return of the withheld sweep 33 m from any
//! other point of it is a third of an interval's CD), so which of two close sweeps wins on it is decided by those
//! few points. Capped, a point more than 1 m from the other cloud counts as wrong, not as how wrong.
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
/// Largest squared distance (m²) a point contributes to the capped Chamfer distance: a point more than 1 m (ten
/// times the F-score's threshold) from the other cloud is missing or extra rather than misplaced.
pub const CD_CAP: f32 = 1.0;

/// Scores of one predicted sweep against the real one at its stamp.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct SweepScore {
    /// Chamfer distance on every point (m²).
    pub cd: f64,
    /// Chamfer distance on the points above the ground (m²; `NaN` when either side has none).
    pub cd_obj: f64,
    /// F-score at [`F_THRESHOLD`].
    pub f10: f64,
    /// Chamfer distance on every point with each squared distance capped at [`CD_CAP`] (m²).
    pub cd_capped: f64,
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

/// Chamfer distance, F-score and capped Chamfer distance of one pair of clouds.
struct PairScores {
    cd: f64,
    f: f64,
    cd_capped: f64,
}

/// The mean of each squared distance capped at [`CD_CAP`], accumulated in `f64`.
fn capped_mean(sq_dist: &[f32]) -> f64 {
    sq_dist.iter().map(|&d2| d2.min(CD_CAP) as f64).sum::<f64>() / sq_dist.len() as f64
}

/// The scores of `pred` against `truth` from their two nearest-neighbour passes.
fn pair_scores(pred: &[[f32; 3]], truth: &[[f32; 3]], threshold: f32) -> PairScores {
    if pred.is_empty() || truth.is_empty() {
        return PairScores { cd: f64::NAN, f: 0.0, cd_capped: f64::NAN };
    }
    let (pred_tree, truth_tree) = rayon::join(|| NearestNeighbors::new(pred), || NearestNeighbors::new(truth));
    let (to_truth, to_pred) = rayon::join(|| truth_tree.nearest(pred), || pred_tree.nearest(truth));
    let t2 = threshold * threshold;
    let within = |d: &[f32]| d.par_iter().filter(|&&d2| d2 <= t2).count() as f64 / d.len() as f64;
    let (precision, recall) = (within(&to_truth.sq_dist), within(&to_pred.sq_dist));
    let f = if precision + recall > 0.0 { 2.0 * precision * recall / (precision + recall) } else { 0.0 };
    PairScores {
        cd: to_truth.mean_sq_dist() + to_pred.mean_sq_dist(),
        f,
        cd_capped: capped_mean(&to_truth.sq_dist) + capped_mean(&to_pred.sq_dist),
    }
}

/// Scores `pred` against `truth`; `ground` is the truth's [`ground_height`].
pub fn sweep_score(pred: &[[f32; 3]], truth: &[[f32; 3]], ground: Option<f32>) -> SweepScore {
    let all = pair_scores(pred, truth, F_THRESHOLD);
    let cd_obj = match ground {
        Some(g) => {
            let (p, t) = (above_ground(pred, g), above_ground(truth, g));
            if p.is_empty() || t.is_empty() {
                f64::NAN
            } else {
                pair_scores(&p, &t, F_THRESHOLD).cd
            }
        }
        None => f64::NAN,
    };
    SweepScore { cd: all.cd, cd_obj, f10: all.f, cd_capped: all.cd_capped }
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
        // Nothing beyond the cap: the capped CD is the CD.
        assert!((s.cd_capped - s.cd).abs() < 1e-9, "{}", s.cd_capped);
    }

    #[test]
    fn a_stray_return_counts_as_one_square_metre_in_the_capped_chamfer() {
        // The same five points on each side, and in the prediction one stray at (5, 0, 11): 10 m above the
        // nearest truth point, 100 m² where the cap counts 1.
        let truth = [[1.0, 0.0, 0.0], [2.0, 0.0, 0.0], [3.0, 0.0, 0.0], [4.0, 0.0, 0.0], [5.0, 0.0, 1.0]];
        let mut pred = truth.to_vec();
        pred.push([5.0, 0.0, 11.0]);
        let s = sweep_score(&pred, &truth, ground_height(&truth));
        // Prediction → truth: 100 m² over 6 points; truth → prediction: 0.
        assert!((s.cd - 100.0 / 6.0).abs() < 1e-5, "{}", s.cd);
        assert!((s.cd_capped - 1.0 / 6.0).abs() < 1e-7, "{}", s.cd_capped);
        // The other way round the stray is a truth point no prediction comes near: the same, from that side.
        let s = sweep_score(&truth, &pred, ground_height(&pred));
        assert!((s.cd - 100.0 / 6.0).abs() < 1e-5 && (s.cd_capped - 1.0 / 6.0).abs() < 1e-7, "{s:?}");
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
        assert!(s.cd.is_nan() && s.cd_obj.is_nan() && s.cd_capped.is_nan());
        assert_eq!(s.f10, 0.0);
    }
}
