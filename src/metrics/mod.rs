//! Scores between point clouds with the papers' definitions (docs/evaluation.md, "The papers' protocol"): Chamfer distance on k-d tree nearest
//! neighbours (`cloud::NearestNeighbors`), the approximate-matching EMD of Fan et al., and the per-frame score the evaluation reports.

mod chamfer;
mod emd;
mod fast_exp;
mod replay_score;
mod score;

pub use chamfer::{chamfer, chamfer_gradient, chamfer_with_trees};
pub use emd::{approx_match, emd, ApproxMatch, MatchedRow};
pub use replay_score::{above_ground, ground_height, sweep_score, SweepScore, CD_CAP, F_THRESHOLD};
pub use score::{score, score_points, FrameScore};
