//! The replay protocol (docs/evaluation.md, "The replay protocol"), the product's own measure: keep every K-th sweep of a real recording as
//! input, upsample it with the engine exactly as the node and `bag` run it, and score every synthetic sweep that
//! lands on a withheld sweep's stamp against that withheld sweep at full resolution, next to the two real input
//! sweeps around it.
//!
//! Per interval: Chamfer on every point (`cd`), Chamfer above the ground (`cd_obj`), the F-score at 0.1 m (`f10`)
//! — for the synthetic sweep and for the previous and the next input sweep — and whether the synthetic sweep beats
//! both neighbours (`wins`, on CD; `wins_obj` on above-ground CD). "Best neighbour" is the better of the two real
//! neighbours per interval and per metric, chosen with hindsight. Beside them, the Chamfer distance with each point's
//! squared distance capped at 1 m² (`cd_capped`, `wins_capped`; [`crate::metrics::CD_CAP`]): the same comparison
//! without the handful of stray returns that decide the plain CD between two close sweeps.
//!
//! The engine runs with the factor-K schedule, so its synthetic stamps are the interval's K-ths; a withheld sweep
//! is matched to the synthetic sweep nearest its stamp when they are within a tenth of the input period (real
//! recordings jitter by a few milliseconds), and the offset is reported.

use serde::Serialize;

use super::{median, Sequence};
use crate::cloud::Cloud;
use crate::metrics::{ground_height, sweep_score, SweepScore};
use crate::pipeline::pose_history::pose_near;
use crate::pipeline::{OutputKind, Schedule, Upsampler, UpsamplerConfig};

/// How to run the replay protocol.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ReplayOptions {
    /// Keep every K-th sweep (2: a 10 Hz recording replayed at 5 Hz).
    pub factor: usize,
    /// Score only the first N withheld sweeps that have a synthetic partner.
    pub intervals: Option<usize>,
}

/// Where the scored synthetic sweeps go, if anywhere: `synthetic_<truth index>.npy` ([N, 3] float32) in this
/// folder, for an independent check or a look in NumPy.
pub type SaveSweeps<'a> = Option<&'a std::path::Path>;

/// The scores of one withheld sweep.
#[derive(Debug, Clone, Serialize)]
pub struct IntervalScore {
    /// Index of the withheld sweep in the recording.
    pub truth_index: usize,
    pub stamp_ns: i64,
    /// Synthetic stamp − withheld stamp (ms).
    pub stamp_offset_ms: f64,
    pub cd: f64,
    pub cd_obj: f64,
    pub f10: f64,
    pub cd_prev: f64,
    pub cd_obj_prev: f64,
    pub f10_prev: f64,
    pub cd_next: f64,
    pub cd_obj_next: f64,
    pub f10_next: f64,
    pub wins: bool,
    pub wins_obj: bool,
    /// Chamfer distance with each point's squared distance capped at [`crate::metrics::CD_CAP`] (m²).
    pub cd_capped: f64,
    pub cd_capped_prev: f64,
    pub cd_capped_next: f64,
    /// The synthetic sweep beats both neighbours on the capped Chamfer distance.
    pub wins_capped: bool,
    pub points: usize,
    pub truth_points: usize,
}

/// The result of a replay run; serialised as the `--json` output.
#[derive(Debug, Clone, Serialize)]
pub struct ReplayReport {
    pub protocol: &'static str,
    pub factor: usize,
    pub model: String,
    pub dataset: String,
    pub intervals: usize,
    /// Withheld sweeps between two inputs with no synthetic sweep near their stamp (a window that failed or was
    /// broken by a gap). Withheld sweeps after the last input lie in no interval and are not counted.
    pub unmatched: usize,
    pub cd_mean: f64,
    pub cd_prev_mean: f64,
    pub cd_next_mean: f64,
    pub cd_best_neighbour_mean: f64,
    pub wins: usize,
    pub f10_mean: f64,
    pub f10_prev_mean: f64,
    pub f10_next_mean: f64,
    pub f10_best_neighbour_mean: f64,
    pub cd_obj_mean: f64,
    pub cd_obj_best_neighbour_mean: f64,
    pub wins_obj: usize,
    pub cd_capped_mean: f64,
    pub cd_capped_prev_mean: f64,
    pub cd_capped_next_mean: f64,
    pub cd_capped_best_neighbour_mean: f64,
    pub wins_capped: usize,
    pub fit_ms_median: f64,
    pub predict_ms_median: f64,
    /// Mean of synthetic points / withheld points.
    pub size_ratio_mean: f64,
    /// Input sweeps that came with a `/tf` pose (ego-motion from `/tf` where a whole window has them).
    pub input_poses: usize,
    pub per_interval: Vec<IntervalScore>,
}

/// Runs the replay protocol over `sequence` with the engine configured by `engine` (its schedule is replaced by
/// the factor-K one). `poses` are the sensor's poses from the recording's `/tf`, in stamp order (empty: ego-motion by
/// registration); each input sweep's pose goes into the engine with it. `progress(done, total)` is called after
/// every input sweep.
pub fn replay(
    sequence: &Sequence,
    mut engine: UpsamplerConfig,
    options: &ReplayOptions,
    poses: &[(crate::cloud::Time, nalgebra::Isometry3<f64>)],
    save: SaveSweeps,
    mut progress: impl FnMut(usize, usize),
) -> anyhow::Result<ReplayReport> {
    let k = options.factor;
    anyhow::ensure!((2..=100).contains(&k), "--factor must lie in 2..=100 for the replay protocol, got {k}");
    let frames = &sequence.frames;
    let inputs: Vec<usize> = (0..frames.len()).step_by(k).collect();
    anyhow::ensure!(
        inputs.len() >= crate::model::WINDOW_LEN,
        "{}: {} sweeps keep {} at factor {k}; a window needs {}",
        sequence.name,
        frames.len(),
        inputs.len(),
        crate::model::WINDOW_LEN
    );
    engine.schedule = Schedule::Factor(k as u32);
    engine.output.fill_edges = true;
    engine.output.publish_originals = false;
    let mut upsampler = Upsampler::new(engine);
    let model = upsampler.model_name().to_string();

    let mut synthetic: Vec<Cloud> = Vec::new();
    let (mut fit_ms, mut predict_ms) = (Vec::new(), Vec::new());
    let mut fitted = 0;
    let mut posed = 0;
    for (done, &i) in inputs.iter().enumerate() {
        if let Some((t, pose)) = pose_near(poses, frames[i].stamp) {
            upsampler.accept_pose(t, pose);
            posed += 1;
        }
        let outputs = upsampler.push_sweep(frames[i].clone())?;
        let stats = upsampler.stats();
        if stats.windows_fitted > fitted {
            fitted = stats.windows_fitted;
            fit_ms.extend(stats.last_fit.map(|d| d.as_secs_f64() * 1e3));
        }
        let produced = outputs.iter().filter(|o| o.kind == OutputKind::Synthetic).count();
        if produced > 0 {
            predict_ms.extend(stats.last_predict.map(|d| d.as_secs_f64() * 1e3));
        }
        synthetic.extend(
            outputs
                .into_iter()
                .filter(|o| o.kind == OutputKind::Synthetic)
                .map(|o| std::sync::Arc::unwrap_or_clone(o.cloud)),
        );
        progress(done + 1, inputs.len());
    }
    synthetic.extend(
        upsampler
            .finish()?
            .into_iter()
            .filter(|o| o.kind == OutputKind::Synthetic)
            .map(|o| std::sync::Arc::unwrap_or_clone(o.cloud)),
    );

    let mut per_interval = Vec::new();
    let mut unmatched = 0;
    for pair in inputs.windows(2) {
        let (prev, next) = (pair[0], pair[1]);
        let tolerance = (frames[next].stamp.as_nanos() - frames[prev].stamp.as_nanos()) / (10 * k as i64);
        for truth_index in prev + 1..next {
            if options.intervals.is_some_and(|n| per_interval.len() >= n) {
                break;
            }
            let truth = &frames[truth_index];
            let t = truth.stamp.as_nanos();
            let Some(pred) = synthetic.iter().min_by_key(|c| (c.stamp.as_nanos() - t).abs()) else {
                unmatched += 1;
                continue;
            };
            let offset = pred.stamp.as_nanos() - t;
            if offset.abs() > tolerance {
                unmatched += 1;
                continue;
            }
            if let Some(dir) = save {
                let path = dir.join(format!("synthetic_{truth_index}.npy"));
                super::npy::write_points(&path, &pred.xyz)
                    .map_err(|e| anyhow::anyhow!("writing {}: {e}", path.display()))?;
            }
            let ground = ground_height(&truth.xyz);
            let s = sweep_score(&pred.xyz, &truth.xyz, ground);
            let p = sweep_score(&frames[prev].xyz, &truth.xyz, ground);
            let n = sweep_score(&frames[next].xyz, &truth.xyz, ground);
            per_interval.push(interval_score(truth_index, t, offset, s, p, n, pred.len(), truth.len()));
        }
    }
    anyhow::ensure!(!per_interval.is_empty(), "{}: no synthetic sweep landed on a withheld sweep", sequence.name);
    let mut report = summarise(sequence, k, model, unmatched, per_interval, &fit_ms, &predict_ms);
    report.input_poses = posed;
    Ok(report)
}

#[allow(clippy::too_many_arguments)]
fn interval_score(
    truth_index: usize,
    stamp_ns: i64,
    offset_ns: i64,
    s: SweepScore,
    p: SweepScore,
    n: SweepScore,
    points: usize,
    truth_points: usize,
) -> IntervalScore {
    IntervalScore {
        truth_index,
        stamp_ns,
        stamp_offset_ms: offset_ns as f64 * 1e-6,
        cd: s.cd,
        cd_obj: s.cd_obj,
        f10: s.f10,
        cd_prev: p.cd,
        cd_obj_prev: p.cd_obj,
        f10_prev: p.f10,
        cd_next: n.cd,
        cd_obj_next: n.cd_obj,
        f10_next: n.f10,
        wins: s.cd < p.cd && s.cd < n.cd,
        wins_obj: s.cd_obj < p.cd_obj && s.cd_obj < n.cd_obj,
        cd_capped: s.cd_capped,
        cd_capped_prev: p.cd_capped,
        cd_capped_next: n.cd_capped,
        wins_capped: s.cd_capped < p.cd_capped && s.cd_capped < n.cd_capped,
        points,
        truth_points,
    }
}

/// The mean of the finite values (`NaN` for none).
pub(super) fn finite_mean(values: impl Iterator<Item = f64>) -> f64 {
    let (sum, n) = values.filter(|v| v.is_finite()).fold((0.0, 0usize), |(s, n), v| (s + v, n + 1));
    if n == 0 {
        f64::NAN
    } else {
        sum / n as f64
    }
}

fn summarise(
    sequence: &Sequence,
    factor: usize,
    model: String,
    unmatched: usize,
    per_interval: Vec<IntervalScore>,
    fit_ms: &[f64],
    predict_ms: &[f64],
) -> ReplayReport {
    let mean = |f: fn(&IntervalScore) -> f64| finite_mean(per_interval.iter().map(f));
    ReplayReport {
        protocol: "replay",
        factor,
        model,
        dataset: sequence.name.clone(),
        intervals: per_interval.len(),
        unmatched,
        cd_mean: mean(|s| s.cd),
        cd_prev_mean: mean(|s| s.cd_prev),
        cd_next_mean: mean(|s| s.cd_next),
        cd_best_neighbour_mean: mean(|s| s.cd_prev.min(s.cd_next)),
        wins: per_interval.iter().filter(|s| s.wins).count(),
        f10_mean: mean(|s| s.f10),
        f10_prev_mean: mean(|s| s.f10_prev),
        f10_next_mean: mean(|s| s.f10_next),
        f10_best_neighbour_mean: mean(|s| s.f10_prev.max(s.f10_next)),
        cd_obj_mean: mean(|s| s.cd_obj),
        cd_obj_best_neighbour_mean: mean(|s| s.cd_obj_prev.min(s.cd_obj_next)),
        wins_obj: per_interval.iter().filter(|s| s.wins_obj).count(),
        cd_capped_mean: mean(|s| s.cd_capped),
        cd_capped_prev_mean: mean(|s| s.cd_capped_prev),
        cd_capped_next_mean: mean(|s| s.cd_capped_next),
        cd_capped_best_neighbour_mean: mean(|s| s.cd_capped_prev.min(s.cd_capped_next)),
        wins_capped: per_interval.iter().filter(|s| s.wins_capped).count(),
        fit_ms_median: median(fit_ms),
        predict_ms_median: median(predict_ms),
        size_ratio_mean: mean(|s| s.points as f64 / s.truth_points as f64),
        input_poses: 0,
        per_interval,
    }
}

impl ReplayReport {
    /// A table: the synthetic sweeps next to the real neighbours and the best neighbour.
    pub fn table(&self) -> String {
        let mut out = format!(
            "{} on {} — replay protocol, factor {}, {} withheld sweeps scored at full resolution{}\n",
            self.model,
            self.dataset,
            self.factor,
            self.intervals,
            if self.unmatched > 0 { format!(" ({} without a synthetic sweep)", self.unmatched) } else { String::new() }
        );
        out += &format!("{:<16} {:>10} {:>10} {:>12} {:>12}\n", "", "CD m²", "F@0.1m", "CD above gnd", "CD cap 1 m²");
        let best_obj = self.cd_obj_best_neighbour_mean;
        let rows = [
            ("synthetic", self.cd_mean, self.f10_mean, self.cd_obj_mean, self.cd_capped_mean),
            ("previous input", self.cd_prev_mean, self.f10_prev_mean, f64::NAN, self.cd_capped_prev_mean),
            ("next input", self.cd_next_mean, self.f10_next_mean, f64::NAN, self.cd_capped_next_mean),
            (
                "best neighbour",
                self.cd_best_neighbour_mean,
                self.f10_best_neighbour_mean,
                best_obj,
                self.cd_capped_best_neighbour_mean,
            ),
        ];
        for (name, cd, f, obj, capped) in rows {
            out += &format!("{name:<16} {cd:>10.4} {f:>10.3} {obj:>12.4} {capped:>12.4}\n");
        }
        out += &format!(
            "wins (beats both neighbours): {} / {n} on CD, {} / {n} above ground, {} / {n} on CD capped at 1 m²\n",
            self.wins,
            self.wins_obj,
            self.wins_capped,
            n = self.intervals
        );
        out += &format!(
            "fit: median {:.1} ms per window; predict: median {:.1} ms per sweep; size ratio {:.3}\n",
            self.fit_ms_median, self.predict_ms_median, self.size_ratio_mean
        );
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::cloud::Time;
    use crate::eval::DatasetKind;
    use crate::model::ModelKind;
    use crate::pipeline::ModelConfig;

    /// Eight sweeps of a wall of points moving 1 m per sweep along x: factor 2 keeps 0, 2, 4, 6.
    fn wall() -> Sequence {
        let frames = (0..8)
            .map(|i| {
                let xyz = (0..50).map(|j| [10.0 + i as f32, j as f32 * 0.05, 1.0]).collect();
                Cloud::from_xyz("l", Time::from_nanos(1_000_000_000 + i * 100_000_000), xyz)
            })
            .collect();
        Sequence { name: "wall".into(), kind: DatasetKind::Lidar, frames }
    }

    #[test]
    fn copy_nearest_scores_its_earlier_neighbour() {
        let engine = UpsamplerConfig {
            model: ModelConfig { kind: ModelKind::Nearest, ..Default::default() },
            ..Default::default()
        };
        let report =
            replay(&wall(), engine, &ReplayOptions { factor: 2, intervals: None }, &[], None, |_, _| {}).unwrap();
        // Withheld 1, 3, 5 (7 is after the last input: no interval holds it).
        assert_eq!(report.intervals, 3);
        assert_eq!(report.unmatched, 0);
        assert_eq!(report.per_interval.iter().map(|s| s.truth_index).collect::<Vec<_>>(), vec![1, 3, 5]);
        for s in &report.per_interval {
            // The midpoint ties to the earlier sweep: 1 m off each way → CD = 2 m², F = 0; it equals the previous.
            assert!((s.cd - 2.0).abs() < 1e-6 && s.cd == s.cd_prev && s.cd == s.cd_next, "{s:?}");
            // Every squared distance is 1 m², at the cap: the capped CD is the same.
            assert!((s.cd_capped - 2.0).abs() < 1e-6 && !s.wins_capped, "{s:?}");
            assert_eq!(s.f10, 0.0);
            assert!(!s.wins);
            assert_eq!(s.stamp_offset_ms, 0.0);
        }
        assert_eq!(report.size_ratio_mean, 1.0);
    }
}
