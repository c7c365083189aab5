//! The odometry protocol: how far the engine's registration says the sensor moved between the sweeps it is fed,
//! against the recording's own poses where it has them (`/tf`) — is ego-motion working on my sensor?
//!
//! Every K-th sweep goes in, in order, through the engine's ego-motion as a sliding window sees it (each pair
//! registered once, from the constant-velocity guess; point to point where point-to-plane is blind), and each
//! registered step is reported as motion per scan: the norm of its translation over K. The `/tf` poses are not
//! used to register; they are the reference.

use serde::Serialize;

use super::Sequence;
use crate::cloud::Time;
use crate::model::ego::EgoMotion;
use crate::pipeline::pose_history::pose_near;
use crate::pipeline::UpsamplerConfig;

/// One registered pair of input sweeps.
#[derive(Debug, Clone, Serialize)]
pub struct OdometryStep {
    /// Indices of the two sweeps in the recording.
    pub from_index: usize,
    pub to_index: usize,
    /// Registered motion per scan (m): the step's translation over the factor.
    pub motion_per_scan_m: f64,
    /// The same from the recording's `/tf`, where both sweeps have a pose there.
    pub tf_motion_per_scan_m: Option<f64>,
    /// The distance between the registered and the `/tf` step's translations, per scan (m).
    pub error_per_scan_m: Option<f64>,
}

/// The `--json` report of `eval --protocol odometry`.
#[derive(Debug, Clone, Serialize)]
pub struct OdometryReport {
    pub protocol: &'static str,
    pub dataset: String,
    pub factor: usize,
    pub pairs: usize,
    /// Pairs registered point to point because point-to-plane could not see a direction.
    pub point_to_point_pairs: u64,
    pub motion_per_scan_mean: f64,
    pub tf_motion_per_scan_mean: Option<f64>,
    pub error_per_scan_mean: Option<f64>,
    pub steps: Vec<OdometryStep>,
}

fn mean(values: impl Iterator<Item = f64>) -> Option<f64> {
    let (sum, n) = values.fold((0.0, 0usize), |(s, n), v| (s + v, n + 1));
    (n > 0).then(|| sum / n as f64)
}

/// Registers every `factor`-th sweep of `sequence` with `engine`'s ego-motion settings; `poses` are the sensor's
/// poses from the recording's `/tf` in stamp order (empty: no reference).
pub fn odometry(
    sequence: &Sequence,
    engine: &UpsamplerConfig,
    factor: usize,
    poses: &[(Time, nalgebra::Isometry3<f64>)],
) -> anyhow::Result<OdometryReport> {
    anyhow::ensure!(factor >= 1, "--factor must be at least 1");
    anyhow::ensure!(
        engine.model.settings.ego_motion.enabled,
        "ego_motion.enabled is false in this config: nothing is registered"
    );
    let window_len = crate::model::WINDOW_LEN;
    let inputs: Vec<usize> = (0..sequence.frames.len()).step_by(factor).collect();
    anyhow::ensure!(
        inputs.len() >= window_len,
        "{}: {} sweeps at factor {factor} give {} inputs; a window needs {window_len}",
        sequence.name,
        sequence.frames.len(),
        inputs.len()
    );
    let clouds: Vec<std::sync::Arc<crate::cloud::Cloud>> =
        inputs.iter().map(|&i| std::sync::Arc::new(sequence.frames[i].clone())).collect();
    let mut ego = EgoMotion::new(engine.model.settings.ego_motion);
    let mut steps = Vec::new();
    for (w, window) in clouds.windows(window_len).enumerate() {
        let window_poses = ego.window_poses(window);
        let first = if w == 0 { 1 } else { window_len - 1 };
        for k in first..window_len {
            let (from, to) = (inputs[w + k - 1], inputs[w + k]);
            let step = window_poses[k - 1].inverse() * window_poses[k];
            let reference = pose_near(poses, sequence.frames[from].stamp)
                .zip(pose_near(poses, sequence.frames[to].stamp))
                .map(|((_, a), (_, b))| a.inverse() * b);
            let per_scan = |v: f64| v / factor as f64;
            steps.push(OdometryStep {
                from_index: from,
                to_index: to,
                motion_per_scan_m: per_scan(step.translation.vector.norm()),
                tf_motion_per_scan_m: reference.map(|r| per_scan(r.translation.vector.norm())),
                error_per_scan_m: reference.map(|r| per_scan((step.translation.vector - r.translation.vector).norm())),
            });
        }
    }
    Ok(OdometryReport {
        protocol: "odometry",
        dataset: sequence.name.clone(),
        factor,
        pairs: steps.len(),
        point_to_point_pairs: ego.degenerate_registrations(),
        motion_per_scan_mean: mean(steps.iter().map(|s| s.motion_per_scan_m)).unwrap_or(f64::NAN),
        tf_motion_per_scan_mean: mean(steps.iter().filter_map(|s| s.tf_motion_per_scan_m)),
        error_per_scan_mean: mean(steps.iter().filter_map(|s| s.error_per_scan_m)),
        steps,
    })
}

impl OdometryReport {
    /// The report as a short table for the terminal.
    pub fn table(&self) -> String {
        let mut out = format!(
            "registration on {} — factor {}, {} pairs ({} point to point)\n",
            self.dataset, self.factor, self.pairs, self.point_to_point_pairs
        );
        out += &format!("  motion per scan       {:.3} m\n", self.motion_per_scan_mean);
        if let (Some(tf), Some(error)) = (self.tf_motion_per_scan_mean, self.error_per_scan_mean) {
            out += &format!("  /tf motion per scan   {tf:.3} m\n  error per scan        {error:.3} m\n");
        }
        out
    }
}
