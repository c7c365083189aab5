//! The `eval` subcommand's command line. The replay protocol is the default (is it good on my recording?); the
//! forecast protocol scores sweeps predicted ahead of the newest input; the papers' protocol scores subsampled
//! windows as the papers do; the odometry protocol reports the registered motion between the sweeps fed. `--config`
//! is the node's params file in all: its
//! `model` is the model unless `--model` says otherwise. A flag the chosen protocol does not use is refused.

use std::path::{Path, PathBuf};

use indicatif::{ProgressBar, ProgressStyle};

use super::{evaluate, forecast, load_bag, load_dhb, odometry, replay, EvalOptions, ForecastOptions, ReplayOptions};
use crate::model::ModelKind;
use crate::params_file::read_engine_config;
use crate::pipeline::UpsamplerConfig;

/// `lidar_upsampler eval --bag DIR --topic T [--protocol replay|paper] …`
#[derive(Debug, Clone, clap::Args)]
pub struct EvalArgs {
    /// A rosbag2 directory (or a bare .mcap or .db3 file) ...
    #[arg(long, requires = "topic")]
    pub bag: Option<PathBuf>,
    /// ... and its PointCloud2 topic.
    #[arg(long)]
    pub topic: Option<String>,
    /// Paper protocol only: a DHB sequence, float32 `.npy` of shape [frames, points, 3].
    #[arg(long, conflicts_with = "bag")]
    pub dhb: Option<PathBuf>,
    /// `replay` (every K-th sweep in, through the engine as `bag` runs it; the rest scored at full resolution),
    /// `forecast` (every K-th sweep in; each withheld one predicted from the inputs before it only), `paper`
    /// (the papers' windows: inputs i, i+4, i+8, i+12, truth i+5..i+7, subsampled) or `odometry` (every K-th
    /// sweep registered in order; the motion per scan, against `/tf` where the bag has it).
    #[arg(long, default_value = "replay", value_parser = ["replay", "forecast", "paper", "odometry"])]
    pub protocol: String,
    /// The node's params file (config/*.yaml): the engine and model settings, and the model.
    #[arg(long)]
    pub config: Option<PathBuf>,
    /// The model (default: the params file's `model`, else rigid).
    #[arg(long, value_parser = crate::cli_args::model_kind())]
    pub model: Option<ModelKind>,
    /// Replay, forecast, odometry: keep every K-th sweep as input (2: a 10 Hz recording at 5 Hz; forecast 1: each
    /// sweep forecast from the four before it) [default: 2; odometry: 1].
    #[arg(long)]
    pub factor: Option<usize>,
    /// Replay, forecast: score only the first N withheld sweeps.
    #[arg(long)]
    pub intervals: Option<usize>,
    /// Replay, forecast: write every scored synthetic sweep to this folder as `.npy` ([N, 3] float32).
    #[arg(long)]
    pub save_sweeps: Option<PathBuf>,
    /// Replay, forecast: register the sweeps even where the bag's `/tf` gives the sensor's pose.
    #[arg(long)]
    pub ignore_tf: bool,
    /// Forecast: give the engine the bag's `/tf` pose at each forecast stamp too, as a node with an odometry
    /// faster than the LiDAR has it (the sensor's motion to the stamp known, the scene's forecast).
    #[arg(long, conflicts_with = "ignore_tf")]
    pub tf_at_stamp: bool,
    /// Paper: leave out the first K windows.
    #[arg(long)]
    pub skip_windows: Option<usize>,
    /// Paper: evaluate only the first N windows (after --skip-windows).
    #[arg(long)]
    pub windows: Option<usize>,
    /// Paper: a random subsample of every LiDAR frame to this many points (0: full resolution) [default: 8192].
    #[arg(long)]
    pub points: Option<usize>,
    /// Paper: the seed of the subsampling and shuffling [default: 0].
    #[arg(long)]
    pub seed: Option<u64>,
    /// Also write the report as JSON here.
    #[arg(long)]
    pub json: Option<PathBuf>,
}

/// A flag the chosen protocol does not use, or a missing input: one line, exit status 2.
#[derive(Debug, thiserror::Error)]
#[error("{0}")]
pub struct UsageError(pub String);

impl EvalArgs {
    /// The flags given that `protocol` does not use.
    fn foreign_flags(&self) -> Vec<&'static str> {
        let replay_and_forecast = [
            ("--factor", self.factor.is_some()),
            ("--intervals", self.intervals.is_some()),
            ("--save-sweeps", self.save_sweeps.is_some()),
            ("--ignore-tf", self.ignore_tf),
        ];
        let forecast_only = [("--tf-at-stamp", self.tf_at_stamp)];
        let paper_only = [
            ("--dhb", self.dhb.is_some()),
            ("--skip-windows", self.skip_windows.is_some()),
            ("--windows", self.windows.is_some()),
            ("--points", self.points.is_some()),
            ("--seed", self.seed.is_some()),
        ];
        let foreign: Vec<(&'static str, bool)> = match self.protocol.as_str() {
            "forecast" => paper_only.to_vec(),
            "replay" => paper_only.iter().chain(&forecast_only).copied().collect(),
            "odometry" => paper_only
                .iter()
                .chain(&replay_and_forecast[1..])
                .chain(&forecast_only)
                .chain(&[("--model", self.model.is_some())])
                .copied()
                .collect(),
            _ => replay_and_forecast.iter().chain(&forecast_only).copied().collect(),
        };
        foreign.iter().filter(|(_, given)| *given).map(|(flag, _)| *flag).collect()
    }

    fn check(&self) -> Result<(), UsageError> {
        let foreign = self.foreign_flags();
        if !foreign.is_empty() {
            return Err(UsageError(format!(
                "{} not used by --protocol {} (see `lidar_upsampler eval --help`)",
                foreign.join(", "),
                self.protocol
            )));
        }
        if self.bag.is_none() && self.dhb.is_none() {
            return Err(UsageError("give --bag DIR --topic T (or, with --protocol paper, --dhb FILE.npy)".into()));
        }
        Ok(())
    }

    fn engine(&self) -> anyhow::Result<UpsamplerConfig> {
        let mut engine = match &self.config {
            Some(path) => read_engine_config(path)?,
            None => UpsamplerConfig::default(),
        };
        if let Some(model) = self.model {
            engine.model.kind = model;
        }
        Ok(engine)
    }
}

fn progress_bar(what: &str) -> ProgressBar {
    let bar = ProgressBar::new(0);
    bar.set_style(
        ProgressStyle::with_template("{msg} [{bar:30}] {pos}/{len} {elapsed_precise} eta {eta}")
            .expect("valid template")
            .progress_chars("=> "),
    );
    bar.set_message(what.to_string());
    bar
}

fn write_json(path: Option<&Path>, report: &impl serde::Serialize) -> anyhow::Result<()> {
    if let Some(path) = path {
        std::fs::write(path, serde_json::to_string_pretty(report)? + "\n")?;
    }
    Ok(())
}

/// The sensor's poses from a bag's `/tf`, in stamp order ([`crate::bag::sensor_poses`]).
type SensorPoses = Vec<(crate::cloud::Time, nalgebra::Isometry3<f64>)>;

/// The bag's topic as a sequence, and the sensor's poses from its `/tf` (none with `--ignore-tf`).
fn bag_and_poses(args: &EvalArgs) -> anyhow::Result<(super::Sequence, SensorPoses)> {
    let bag = args.bag.as_deref().ok_or_else(|| UsageError("--dhb is for --protocol paper only".into()))?;
    let sequence = load_bag(bag, args.topic.as_deref().expect("clap requires --topic"))?;
    let poses = match (args.ignore_tf, sequence.frames.first()) {
        (false, Some(first)) => crate::bag::sensor_poses(&crate::bag::BagReader::open(bag)?, &first.frame_id)?,
        _ => Vec::new(),
    };
    Ok((sequence, poses))
}

pub fn run_eval_command(args: &EvalArgs) -> anyhow::Result<()> {
    args.check()?;
    let engine = args.engine()?;
    if args.protocol == "odometry" {
        // The bag's /tf is the reference here, never an input: --ignore-tf is refused.
        let (sequence, poses) = bag_and_poses(args)?;
        let report = odometry(&sequence, &engine, args.factor.unwrap_or(1), &poses)?;
        print!("{}", report.table());
        return write_json(args.json.as_deref(), &report);
    }
    if args.protocol == "replay" || args.protocol == "forecast" {
        let (sequence, poses) = bag_and_poses(args)?;
        if args.tf_at_stamp && poses.is_empty() {
            eprintln!(
                "warning: --tf-at-stamp: the bag has no /tf pose of the sensor; every forecast continues the motion"
            );
        }
        if args.protocol == "forecast" {
            let (factor, intervals, tf_at_stamp) = (args.factor.unwrap_or(2), args.intervals, args.tf_at_stamp);
            let options = ForecastOptions { factor, intervals, tf_at_stamp };
            let bar = progress_bar(&format!("forecast {}", engine.model.kind.name()));
            let advance = |done: usize, total: usize| {
                bar.set_length(total as u64);
                bar.set_position(done as u64);
            };
            if let Some(dir) = &args.save_sweeps {
                std::fs::create_dir_all(dir)?;
            }
            let report = forecast(&sequence, engine, &options, &poses, args.save_sweeps.as_deref(), advance)?;
            bar.finish_and_clear();
            print!("{}", report.table());
            return write_json(args.json.as_deref(), &report);
        }
        let options = ReplayOptions { factor: args.factor.unwrap_or(2), intervals: args.intervals };
        let bar = progress_bar(&format!("replay {}", engine.model.kind.name()));
        if let Some(dir) = &args.save_sweeps {
            std::fs::create_dir_all(dir)?;
        }
        let advance = |done: usize, total: usize| {
            bar.set_length(total as u64);
            bar.set_position(done as u64);
        };
        let report = replay(&sequence, engine, &options, &poses, args.save_sweeps.as_deref(), advance)?;
        bar.finish_and_clear();
        print!("{}", report.table());
        return write_json(args.json.as_deref(), &report);
    }
    let sequence = match (&args.dhb, &args.bag) {
        (Some(path), _) => load_dhb(path)?,
        (None, Some(path)) => load_bag(path, args.topic.as_deref().expect("clap requires --topic"))?,
        (None, None) => unreachable!("checked"),
    };
    let points = args.points.unwrap_or(8192);
    let options = EvalOptions {
        skip: args.skip_windows.unwrap_or(0),
        windows: args.windows,
        points: (points > 0).then_some(points),
        seed: args.seed.unwrap_or(0),
    };
    let mut model = engine.model.settings.build(engine.model.kind);
    let bar = progress_bar(&format!("eval {}", model.name()));
    let advance = |done: usize, total: usize| {
        bar.set_length(total as u64);
        bar.set_position(done as u64);
    };
    let report = evaluate(&sequence, model.as_mut(), &options, advance)?;
    bar.finish_and_clear();
    print!("{}", report.table());
    write_json(args.json.as_deref(), &report)
}

#[cfg(test)]
mod tests {
    use super::*;
    use clap::Parser;

    #[derive(Parser)]
    struct Cli {
        #[command(flatten)]
        eval: EvalArgs,
    }

    fn parse(args: &[&str]) -> EvalArgs {
        Cli::try_parse_from(std::iter::once("eval").chain(args.iter().copied())).unwrap().eval
    }

    #[test]
    fn replay_is_the_default_and_foreign_flags_are_refused() {
        let a = parse(&["--bag", "b", "--topic", "/t"]);
        assert_eq!(a.protocol, "replay");
        a.check().unwrap();
        let e = parse(&["--bag", "b", "--topic", "/t", "--points", "100", "--seed", "3"]).check().unwrap_err();
        assert_eq!(e.to_string(), "--points, --seed not used by --protocol replay (see `lidar_upsampler eval --help`)");
        let e = parse(&["--bag", "b", "--topic", "/t", "--protocol", "paper", "--factor", "2"]).check().unwrap_err();
        assert!(e.to_string().starts_with("--factor not used by --protocol paper"), "{e}");
        parse(&["--bag", "b", "--topic", "/t", "--protocol", "forecast", "--factor", "1"]).check().unwrap();
        let e = parse(&["--bag", "b", "--topic", "/t", "--protocol", "forecast", "--points", "9"]).check().unwrap_err();
        assert!(e.to_string().starts_with("--points not used by --protocol forecast"), "{e}");
        parse(&["--dhb", "x.npy", "--protocol", "paper", "--windows", "2"]).check().unwrap();
        parse(&["--bag", "b", "--topic", "/t", "--protocol", "odometry", "--factor", "2"]).check().unwrap();
        let e =
            parse(&["--bag", "b", "--topic", "/t", "--protocol", "odometry", "--intervals", "3"]).check().unwrap_err();
        assert!(e.to_string().starts_with("--intervals not used by --protocol odometry"), "{e}");
        let e =
            parse(&["--bag", "b", "--topic", "/t", "--protocol", "odometry", "--model", "rigid"]).check().unwrap_err();
        assert!(e.to_string().starts_with("--model not used by --protocol odometry"), "{e}");
        assert!(parse(&["--protocol", "paper"]).check().is_err(), "no input");
    }
}
