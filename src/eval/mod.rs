//! Scoring a model on real data. The papers' protocol: load a sequence (DHB `.npy` or a rosbag2 topic), walk its
//! windows, fit, predict the held-out frames, and report CD and EMD per frame and on average. The replay
//! protocol ([`replay`]): the engine itself over every K-th sweep, scored at full resolution on the rest. The
//! odometry protocol ([`odometry`]): the registered motion between the sweeps fed, against `/tf`.

pub mod cli;
pub mod forecast;
pub mod npy;
pub mod odometry;
pub mod protocol;
pub mod replay;

use std::path::Path;

use serde::Serialize;

use crate::bag::BagReader;
use crate::cloud::{decode, Cloud, Time};
use crate::metrics::{score, FrameScore};
use crate::model::SceneModel;
pub use forecast::{forecast, ForecastOptions, ForecastReport, ForecastScore};
pub use odometry::{odometry, OdometryReport, OdometryStep};
pub use protocol::{paper_windows, PaperWindow, Preparation, SkippedWindow};
pub use replay::{replay, IntervalScore, ReplayOptions, ReplayReport};

/// What kind of data a sequence holds: it decides the preprocessing and the units of the report.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum DatasetKind {
    /// Dynamic Human Bodies: small objects, scores reported ×10³.
    Dhb,
    /// Automotive LiDAR: NL-Drive's crop, CD in m².
    Lidar,
}

/// A recording as a list of timed frames.
#[derive(Debug, Clone)]
pub struct Sequence {
    pub name: String,
    pub kind: DatasetKind,
    pub frames: Vec<Cloud>,
}

/// The DHB frames carry no time: they are stamped 0.1 s apart, which makes the protocol's window times exactly
/// 0, 1/3, 2/3, 1.
pub const DHB_FRAME_PERIOD_NS: i64 = 100_000_000;

/// Loads a DHB sequence (`[frames, points, 3]` float32 `.npy`).
pub fn load_dhb(path: &Path) -> anyhow::Result<Sequence> {
    let frames = npy::read_point_sequence(path)?;
    let frames = frames
        .into_iter()
        .enumerate()
        .map(|(i, xyz)| Cloud::from_xyz("dhb", Time::from_nanos(i as i64 * DHB_FRAME_PERIOD_NS), xyz))
        .collect();
    Ok(Sequence { name: path.display().to_string(), kind: DatasetKind::Dhb, frames })
}

/// Loads every PointCloud2 of `topic` from a rosbag2, in log-time order.
pub fn load_bag(path: &Path, topic: &str) -> anyhow::Result<Sequence> {
    let reader = BagReader::open(path)?;
    let info = reader.topic(topic).ok_or_else(|| {
        let names: Vec<&str> = reader.topics().iter().map(|t| t.name.as_str()).collect();
        anyhow::anyhow!("{}: no topic {topic} (topics: {})", path.display(), names.join(", "))
    })?;
    if info.type_name != "sensor_msgs/msg/PointCloud2" {
        anyhow::bail!("{}: topic {topic} is {}, not sensor_msgs/msg/PointCloud2", path.display(), info.type_name);
    }
    let mut frames = Vec::new();
    for message in reader.messages(&[topic])? {
        let message = message?;
        let (cloud, _) = decode(&message.point_cloud2()?)
            .map_err(|e| anyhow::anyhow!("{topic} message at {} ns: {e}", message.log_time_ns))?;
        frames.push(cloud);
    }
    Ok(Sequence { name: format!("{}:{topic}", path.display()), kind: DatasetKind::Lidar, frames })
}

/// How to run an evaluation.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EvalOptions {
    /// Leave out the first K windows (to study a stretch of a sequence).
    pub skip: usize,
    /// Evaluate only the first N windows (after `skip`).
    pub windows: Option<usize>,
    /// Random subsample of every frame to this many points (LiDAR; `None`: full resolution).
    pub points: Option<usize>,
    pub seed: u64,
}

/// Scores of one window.
#[derive(Debug, Clone, Serialize)]
pub struct WindowScore {
    pub start: usize,
    pub cd_frames: [f32; 3],
    pub emd_frames: [f32; 3],
    pub fit_ms: f64,
    pub final_loss: Option<f32>,
    pub diverged: bool,
}

/// The result of an evaluation, in raw units (DHB: m², not ×10³). Serialised as the `--json` output.
#[derive(Debug, Clone, Serialize)]
pub struct EvalReport {
    pub model: String,
    pub dataset: String,
    pub kind: DatasetKind,
    pub protocol: &'static str,
    pub windows: usize,
    pub points: Option<usize>,
    pub seed: u64,
    pub cd_mean: f32,
    pub emd_mean: f32,
    pub cd_frames: [f32; 3],
    pub emd_frames: [f32; 3],
    pub fit_ms_median: f64,
    pub skipped: Vec<SkippedWindow>,
    pub per_window: Vec<WindowScore>,
}

/// The median of a list (`NaN` for none).
pub fn median(values: &[f64]) -> f64 {
    let mut v = values.to_vec();
    v.sort_by(f64::total_cmp);
    match v.len() {
        0 => f64::NAN,
        n if n % 2 == 1 => v[n / 2],
        n => 0.5 * (v[n / 2 - 1] + v[n / 2]),
    }
}

/// The nearest-rank `p`-quantile of a list, 0 ≤ p ≤ 1 (`NaN` for none): p95 of 20 values is the 19th.
pub fn percentile(values: &[f64], p: f64) -> f64 {
    let mut v = values.to_vec();
    v.sort_by(f64::total_cmp);
    if v.is_empty() {
        return f64::NAN;
    }
    let rank = (p * v.len() as f64).ceil().max(1.0) as usize;
    v[rank.min(v.len()) - 1]
}

/// Runs the paper protocol over `sequence` with `model`; `progress(done, total)` is called after each window.
pub fn evaluate(
    sequence: &Sequence,
    model: &mut dyn SceneModel,
    options: &EvalOptions,
    mut progress: impl FnMut(usize, usize),
) -> anyhow::Result<EvalReport> {
    let stamps: Vec<Time> = sequence.frames.iter().map(|f| f.stamp).collect();
    let (mut windows, skipped) = paper_windows(&stamps);
    if windows.is_empty() {
        anyhow::bail!(
            "{}: {} frames give no complete window (the protocol needs 13 consecutive frames)",
            sequence.name,
            sequence.frames.len()
        );
    }
    windows.drain(..options.skip.min(windows.len()));
    if let Some(n) = options.windows {
        windows.truncate(n);
    }
    if windows.is_empty() {
        anyhow::bail!("{}: --skip-windows {} leaves no window to evaluate", sequence.name, options.skip);
    }
    let preparation = Preparation {
        lidar_crop: sequence.kind == DatasetKind::Lidar,
        points: if sequence.kind == DatasetKind::Lidar { options.points } else { None },
        seed: options.seed,
    };
    let mut per_window = Vec::with_capacity(windows.len());
    for (done, window) in windows.iter().enumerate() {
        let inputs: Vec<std::sync::Arc<Cloud>> =
            window.inputs.iter().map(|&i| preparation.prepare(&sequence.frames[i], i).into()).collect();
        let report = model.fit(&inputs)?;
        let mut frames = [FrameScore::default(); 3];
        for (k, &t) in window.truths.iter().enumerate() {
            let truth = preparation.prepare(&sequence.frames[t], t);
            let predicted = model.predict(truth.stamp)?;
            frames[k] = score(&predicted, &truth);
        }
        per_window.push(WindowScore {
            start: window.start,
            cd_frames: frames.map(|s| s.cd),
            emd_frames: frames.map(|s| s.emd),
            fit_ms: report.wall.as_secs_f64() * 1e3,
            final_loss: report.final_loss(),
            diverged: report.diverged,
        });
        progress(done + 1, windows.len());
    }
    let frame_mean = |k: usize, emd: bool| {
        let v: Vec<f64> =
            per_window.iter().map(|w| if emd { w.emd_frames[k] } else { w.cd_frames[k] } as f64).collect();
        (v.iter().sum::<f64>() / v.len() as f64) as f32
    };
    let cd_frames = [0, 1, 2].map(|k| frame_mean(k, false));
    let emd_frames = [0, 1, 2].map(|k| frame_mean(k, true));
    let fit_ms: Vec<f64> = per_window.iter().map(|w| w.fit_ms).collect();
    Ok(EvalReport {
        model: model.name().to_string(),
        dataset: sequence.name.clone(),
        kind: sequence.kind,
        protocol: "paper",
        windows: per_window.len(),
        points: preparation.points,
        seed: options.seed,
        cd_mean: cd_frames.iter().sum::<f32>() / 3.0,
        emd_mean: emd_frames.iter().sum::<f32>() / 3.0,
        cd_frames,
        emd_frames,
        fit_ms_median: median(&fit_ms),
        skipped,
        per_window,
    })
}

impl EvalReport {
    /// The papers' table: Frame-1, Frame-2, Frame-3 and mean, CD and EMD (DHB ×10³, LiDAR raw).
    pub fn table(&self) -> String {
        let (scale, unit) = match self.kind {
            DatasetKind::Dhb => (1e3, "×10³"),
            DatasetKind::Lidar => (1.0, "CD m², EMD"),
        };
        let mut out = format!(
            "{} on {} — paper protocol, {} windows{}, seed {} ({unit})\n",
            self.model,
            self.dataset,
            self.windows,
            self.points.map(|p| format!(", {p} points")).unwrap_or_default(),
            self.seed
        );
        out += &format!("{:<6} {:>10} {:>10} {:>10} {:>10}\n", "", "Frame-1", "Frame-2", "Frame-3", "mean");
        for (name, frames, mean) in [("CD", self.cd_frames, self.cd_mean), ("EMD", self.emd_frames, self.emd_mean)] {
            out += &format!(
                "{name:<6} {:>10.4} {:>10.4} {:>10.4} {:>10.4}\n",
                frames[0] as f64 * scale,
                frames[1] as f64 * scale,
                frames[2] as f64 * scale,
                mean as f64 * scale
            );
        }
        out += &format!("fit: median {:.1} ms per window\n", self.fit_ms_median);
        for s in &self.skipped {
            out += &format!("skipped window at frame {}: {}\n", s.start, s.reason);
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::NearestSweep;

    #[test]
    fn nearest_rank_percentiles() {
        let v: Vec<f64> = (1..=20).map(f64::from).collect();
        assert_eq!(percentile(&v, 0.95), 19.0);
        assert_eq!(percentile(&v, 1.0), 20.0);
        assert_eq!(percentile(&v, 0.0), 1.0);
        assert_eq!(percentile(&[3.0], 0.5), 3.0);
        assert!(percentile(&[], 0.5).is_nan());
    }

    #[test]
    fn median_of_odd_and_even_lists() {
        assert_eq!(median(&[3.0, 1.0, 2.0]), 2.0);
        assert_eq!(median(&[4.0, 1.0, 2.0, 3.0]), 2.5);
    }

    #[test]
    fn copy_nearest_on_a_moving_line_scores_as_computed_by_hand() {
        // 13 frames of one point moving 1 m per frame along x; copy-nearest answers frame 5 with frame 4,
        // frame 6 with frame 4 (tie → earlier), frame 7 with frame 8: CD = 2·d², d = 1, 2, 1 → 2, 8, 2.
        let frames = (0..13)
            .map(|i| Cloud::from_xyz("l", Time::from_nanos(i * 100_000_000), vec![[10.0 + i as f32, 0.0, 0.0]]))
            .collect();
        let seq = Sequence { name: "line".into(), kind: DatasetKind::Lidar, frames };
        let options = EvalOptions { skip: 0, windows: None, points: None, seed: 0 };
        let report = evaluate(&seq, &mut NearestSweep::new(), &options, |_, _| {}).unwrap();
        assert_eq!(report.windows, 1);
        assert_eq!(report.cd_frames, [2.0, 8.0, 2.0]);
        assert_eq!(report.cd_mean, 4.0);
        assert_eq!(report.emd_frames, [1.0, 4.0, 1.0]);
    }

    #[test]
    fn too_few_frames_is_a_clear_error() {
        let frames = (0..12).map(|i| Cloud::from_xyz("l", Time::from_nanos(i * 1000), vec![[5.0, 0.0, 0.0]])).collect();
        let seq = Sequence { name: "short".into(), kind: DatasetKind::Lidar, frames };
        let err = evaluate(
            &seq,
            &mut NearestSweep::new(),
            &EvalOptions { skip: 0, windows: None, points: None, seed: 0 },
            |_, _| {},
        )
        .unwrap_err();
        assert!(err.to_string().contains("13 consecutive frames"), "{err}");
    }
}
