//! The forecast protocol (docs/evaluation.md, "The forecast protocol"): every K-th sweep of a real recording goes
//! in, and each withheld sweep is predicted only from the input sweeps strictly before its stamp — the engine in
//! `forecast` mode, asked at the withheld stamp as a trigger, exactly as the node answers a camera's trigger that
//! arrives after the newest sweep. `K = 1` forecasts every real sweep from the four before it.
//!
//! Each forecast is scored as the replay protocol scores a synthetic sweep (CD, CD above the ground, F-score at
//! 0.1 m, capped CD, at full resolution), next to two baselines from the same inputs: **copy-last**, the newest
//! input sweep as it is (what a sync pipeline uses today), and **ego-only**, that sweep moved by the window's
//! ego-motion extrapolated to the stamp (rigid, nothing else assembled). `--save-sweeps DIR` writes each scored
//! forecast and ego-only sweep as `forecast_<index>.npy` and `ego_<index>.npy`.

use serde::Serialize;

use super::{median, Sequence};
use crate::cloud::{Cloud, Time};
use crate::metrics::{ground_height, sweep_score, SweepScore};
use crate::model::ModelKind;
use crate::pipeline::pose_history::pose_near;
use crate::pipeline::{Interval, OutputKind, Schedule, Upsampler, UpsamplerConfig};

/// How to run the forecast protocol.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ForecastOptions {
    /// Keep every K-th sweep (1: every sweep is an input and each is also forecast from the four before it).
    pub factor: usize,
    /// Score only the first N forecast sweeps.
    pub intervals: Option<usize>,
    /// Give the engines the recording's `/tf` pose at each forecast stamp too (an odometry faster than the
    /// LiDAR: the sensor's motion to t is known, the scene's is forecast).
    pub tf_at_stamp: bool,
}

/// The scores of one forecast sweep.
#[derive(Debug, Clone, Serialize)]
pub struct ForecastScore {
    /// Index of the forecast sweep in the recording.
    pub truth_index: usize,
    pub stamp_ns: i64,
    /// Index of the newest input sweep before it (copy-last's sweep; the window ends with it).
    pub last_index: usize,
    /// Withheld stamp − the newest input's stamp (s).
    pub horizon_s: f64,
    pub cd: f64,
    pub cd_obj: f64,
    pub f10: f64,
    pub cd_capped: f64,
    pub cd_last: f64,
    pub cd_obj_last: f64,
    pub f10_last: f64,
    pub cd_capped_last: f64,
    pub cd_ego: f64,
    pub cd_obj_ego: f64,
    pub f10_ego: f64,
    pub cd_capped_ego: f64,
    /// The forecast beats copy-last on CD.
    pub wins: bool,
    /// The forecast beats copy-last on the capped CD.
    pub wins_capped: bool,
    pub points: usize,
    pub truth_points: usize,
}

/// The result of a forecast run; serialised as the `--json` output.
#[derive(Debug, Clone, Serialize)]
pub struct ForecastReport {
    pub protocol: &'static str,
    pub factor: usize,
    pub model: String,
    pub dataset: String,
    pub intervals: usize,
    /// Withheld sweeps the engine gave no forecast for (a window that failed, or a stamp beyond the horizon).
    pub unmatched: usize,
    pub horizon_s_mean: f64,
    pub cd_mean: f64,
    pub f10_mean: f64,
    pub cd_obj_mean: f64,
    pub cd_capped_mean: f64,
    pub cd_last_mean: f64,
    pub f10_last_mean: f64,
    pub cd_obj_last_mean: f64,
    pub cd_capped_last_mean: f64,
    pub cd_ego_mean: f64,
    pub f10_ego_mean: f64,
    pub cd_obj_ego_mean: f64,
    pub cd_capped_ego_mean: f64,
    pub wins: usize,
    pub wins_capped: usize,
    pub fit_ms_median: f64,
    pub predict_ms_median: f64,
    /// Mean of forecast points / withheld points.
    pub size_ratio_mean: f64,
    /// Input sweeps that came with a `/tf` pose.
    pub input_poses: usize,
    /// Whether the `/tf` pose at each forecast stamp was given too ([`ForecastOptions::tf_at_stamp`]).
    pub tf_at_stamp: bool,
    /// The forecasts whose sensor pose at their stamp came from `/tf`.
    pub forecasts_with_poses: u64,
    pub per_interval: Vec<ForecastScore>,
}

/// The engine `config` describes, set up to forecast at trigger stamps (its horizon kept; none filled edges).
fn forecaster(mut config: UpsamplerConfig) -> Upsampler {
    config.window.interval = Interval::Forecast;
    config.schedule = Schedule::Trigger;
    config.output.fill_edges = false;
    config.output.publish_originals = false;
    Upsampler::new(config)
}

/// The ego-only baseline: rigid ego-motion with the same registration, nothing assembled.
fn ego_only(config: &UpsamplerConfig) -> UpsamplerConfig {
    let mut c = config.clone();
    c.model.kind = ModelKind::Rigid;
    let assembly = &mut c.model.settings.assembly;
    assembly.render.enabled = false;
    assembly.blend.enabled = false;
    assembly.ground_rays.enabled = false;
    assembly.outliers.enabled = false;
    c
}

/// Runs the forecast protocol over `sequence` with the engine configured by `engine` (its interval and schedule
/// are replaced: forecast at trigger stamps). `poses` are the sensor's poses from the recording's `/tf` (empty:
/// registration). `progress(done, total)` is called after every input sweep.
pub fn forecast(
    sequence: &Sequence,
    engine: UpsamplerConfig,
    options: &ForecastOptions,
    poses: &[(Time, nalgebra::Isometry3<f64>)],
    save: super::replay::SaveSweeps,
    mut progress: impl FnMut(usize, usize),
) -> anyhow::Result<ForecastReport> {
    let k = options.factor;
    anyhow::ensure!((1..=100).contains(&k), "--factor must lie in 1..=100 for the forecast protocol, got {k}");
    let frames = &sequence.frames;
    let inputs: Vec<usize> = (0..frames.len()).step_by(k).collect();
    anyhow::ensure!(
        inputs.len() > crate::model::WINDOW_LEN,
        "{}: {} sweeps keep {} at factor {k}; a forecast needs a window of {} before it",
        sequence.name,
        frames.len(),
        inputs.len(),
        crate::model::WINDOW_LEN
    );
    let mut model = forecaster(engine.clone());
    let mut ego = forecaster(ego_only(&engine));
    let name = model.model_name().to_string();

    // The sweeps to forecast after each input: the withheld ones before the next input, or (K = 1) the next one.
    let targets = |n: usize| -> Vec<usize> {
        let i = inputs[n];
        match (k, inputs.get(n + 1)) {
            (1, Some(&next)) => vec![next],
            (1, None) => Vec::new(),
            (_, next) => (i + 1..next.copied().unwrap_or(frames.len()).min(i + k)).collect(),
        }
    };
    let (mut fit_ms, mut predict_ms) = (Vec::new(), Vec::new());
    // By withheld index: the newest input before it, the forecast and the ego-only sweep.
    let mut forecasts: std::collections::HashMap<usize, (usize, Cloud, Cloud)> = Default::default();
    let mut posed = 0;
    for (n, &i) in inputs.iter().enumerate() {
        if let Some((t, pose)) = pose_near(poses, frames[i].stamp) {
            model.accept_pose(t, pose);
            ego.accept_pose(t, pose);
            posed += 1;
        }
        let fitted = model.stats().windows_fitted;
        // What pushing a sweep makes is not scored: a forecast counts only when made before the next input.
        for engine in [&mut model, &mut ego] {
            engine.push_sweep(frames[i].clone())?;
        }
        if model.stats().windows_fitted > fitted {
            fit_ms.extend(model.stats().last_fit.map(|d| d.as_secs_f64() * 1e3));
        }
        let wanted = if n + 1 >= crate::model::WINDOW_LEN { targets(n) } else { Vec::new() };
        if wanted.is_empty() {
            progress(n + 1, inputs.len());
            continue;
        }
        let mut answers = Vec::new();
        for engine in [&mut model, &mut ego] {
            for &j in &wanted {
                if let Some((t, pose)) = options.tf_at_stamp.then(|| pose_near(poses, frames[j].stamp)).flatten() {
                    engine.accept_pose(t, pose);
                }
                engine.accept_trigger(frames[j].stamp);
            }
            // A prediction that fails leaves its sweeps without a forecast (counted as unmatched).
            answers.push(engine.run_pending().map(synthetic).unwrap_or_default());
        }
        // The model's last prediction of this input's forecasts (ego-only's are not timed).
        predict_ms.extend(model.stats().last_predict.map(|d| d.as_secs_f64() * 1e3));
        let [ours, ego_made] = [answers.remove(0), answers.remove(0)];
        for &j in &wanted {
            let at = |clouds: &[Cloud]| clouds.iter().find(|c| c.stamp == frames[j].stamp).cloned();
            if let (Some(pred), Some(ego_pred)) = (at(&ours), at(&ego_made)) {
                forecasts.insert(j, (i, pred, ego_pred));
            }
        }
        progress(n + 1, inputs.len());
    }

    let mut per_interval = Vec::new();
    let mut unmatched = 0;
    let due: Vec<(usize, usize)> = (crate::model::WINDOW_LEN - 1..inputs.len())
        .flat_map(|n| {
            let last = inputs[n];
            targets(n).into_iter().map(move |j| (j, last))
        })
        .collect();
    for (j, last) in due {
        if options.intervals.is_some_and(|limit| per_interval.len() >= limit) {
            break;
        }
        let Some((_, pred, ego_pred)) = forecasts.get(&j).filter(|f| f.0 == last) else {
            unmatched += 1;
            continue;
        };
        if let Some(dir) = save {
            for (name, cloud) in [("forecast", pred), ("ego", ego_pred)] {
                let path = dir.join(format!("{name}_{j}.npy"));
                super::npy::write_points(&path, &cloud.xyz)
                    .map_err(|e| anyhow::anyhow!("writing {}: {e}", path.display()))?;
            }
        }
        let truth = &frames[j];
        let ground = ground_height(&truth.xyz);
        let s = sweep_score(&pred.xyz, &truth.xyz, ground);
        let l = sweep_score(&frames[last].xyz, &truth.xyz, ground);
        let e = sweep_score(&ego_pred.xyz, &truth.xyz, ground);
        let horizon_s = (truth.stamp.as_nanos() - frames[last].stamp.as_nanos()) as f64 * 1e-9;
        per_interval.push(score([j, last], truth.stamp.as_nanos(), horizon_s, [s, l, e], pred.len(), truth.len()));
    }
    anyhow::ensure!(!per_interval.is_empty(), "{}: no withheld sweep was forecast", sequence.name);
    let mut report = summarise(sequence, k, name, unmatched, per_interval, &fit_ms, &predict_ms, posed);
    (report.tf_at_stamp, report.forecasts_with_poses) = (options.tf_at_stamp, model.stats().forecasts_with_poses);
    Ok(report)
}

/// The synthetic sweeps among `outputs`.
fn synthetic(outputs: Vec<crate::pipeline::Output>) -> Vec<Cloud> {
    outputs
        .into_iter()
        .filter(|o| o.kind == OutputKind::Synthetic)
        .map(|o| std::sync::Arc::unwrap_or_clone(o.cloud))
        .collect()
}

/// One forecast's scores: `[s, l, e]` are the forecast's, copy-last's and ego-only's.
fn score(
    [truth_index, last_index]: [usize; 2],
    stamp_ns: i64,
    horizon_s: f64,
    [s, l, e]: [SweepScore; 3],
    points: usize,
    truth_points: usize,
) -> ForecastScore {
    ForecastScore {
        truth_index,
        last_index,
        stamp_ns,
        horizon_s,
        cd: s.cd,
        cd_obj: s.cd_obj,
        f10: s.f10,
        cd_capped: s.cd_capped,
        cd_last: l.cd,
        cd_obj_last: l.cd_obj,
        f10_last: l.f10,
        cd_capped_last: l.cd_capped,
        cd_ego: e.cd,
        cd_obj_ego: e.cd_obj,
        f10_ego: e.f10,
        cd_capped_ego: e.cd_capped,
        wins: s.cd < l.cd,
        wins_capped: s.cd_capped < l.cd_capped,
        points,
        truth_points,
    }
}

#[allow(clippy::too_many_arguments)]
fn summarise(
    sequence: &Sequence,
    factor: usize,
    model: String,
    unmatched: usize,
    per_interval: Vec<ForecastScore>,
    fit_ms: &[f64],
    predict_ms: &[f64],
    input_poses: usize,
) -> ForecastReport {
    let mean = |f: fn(&ForecastScore) -> f64| super::replay::finite_mean(per_interval.iter().map(f));
    ForecastReport {
        protocol: "forecast",
        factor,
        model,
        dataset: sequence.name.clone(),
        intervals: per_interval.len(),
        unmatched,
        horizon_s_mean: mean(|s| s.horizon_s),
        cd_mean: mean(|s| s.cd),
        f10_mean: mean(|s| s.f10),
        cd_obj_mean: mean(|s| s.cd_obj),
        cd_capped_mean: mean(|s| s.cd_capped),
        cd_last_mean: mean(|s| s.cd_last),
        f10_last_mean: mean(|s| s.f10_last),
        cd_obj_last_mean: mean(|s| s.cd_obj_last),
        cd_capped_last_mean: mean(|s| s.cd_capped_last),
        cd_ego_mean: mean(|s| s.cd_ego),
        f10_ego_mean: mean(|s| s.f10_ego),
        cd_obj_ego_mean: mean(|s| s.cd_obj_ego),
        cd_capped_ego_mean: mean(|s| s.cd_capped_ego),
        wins: per_interval.iter().filter(|s| s.wins).count(),
        wins_capped: per_interval.iter().filter(|s| s.wins_capped).count(),
        fit_ms_median: median(fit_ms),
        predict_ms_median: median(predict_ms),
        size_ratio_mean: mean(|s| s.points as f64 / s.truth_points as f64),
        input_poses,
        tf_at_stamp: false,
        forecasts_with_poses: 0,
        per_interval,
    }
}

impl ForecastReport {
    /// A table: the forecast next to copy-last and ego-only.
    pub fn table(&self) -> String {
        let mut out = format!(
            "{} on {} — forecast protocol, factor {}, {} sweeps forecast {:.3} s ahead on average{}\n",
            self.model,
            self.dataset,
            self.factor,
            self.intervals,
            self.horizon_s_mean,
            if self.unmatched > 0 { format!(" ({} without a forecast)", self.unmatched) } else { String::new() }
        );
        out += "                  CD m²     F@0.1 m   CD above ground   CD capped\n";
        for (name, cd, f, obj, capped) in [
            ("forecast", self.cd_mean, self.f10_mean, self.cd_obj_mean, self.cd_capped_mean),
            ("copy-last", self.cd_last_mean, self.f10_last_mean, self.cd_obj_last_mean, self.cd_capped_last_mean),
            ("ego-only", self.cd_ego_mean, self.f10_ego_mean, self.cd_obj_ego_mean, self.cd_capped_ego_mean),
        ] {
            out += &format!("  {name:<14} {cd:>8.4}  {f:>8.3}  {obj:>15.4}  {capped:>10.4}\n");
        }
        out += &format!(
            "  beats copy-last in {} (CD) / {} (capped CD) of {}\n",
            self.wins, self.wins_capped, self.intervals
        );
        out
    }
}
