//! `demo`: the whole product on a simulated drive, with nothing but the binary — record sweeps, run the engine
//! once per model (the chosen one and the copy-nearest and rigid baselines), score every synthetic sweep against
//! the simulator's true sweep at its stamp, and write DIR/demo (bag), DIR/bev.png and DIR/summary.json.

use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};
use std::time::Instant;

use serde_json::json;

use super::bev::{render_bev, BevScene};
use super::recording::write_recording;
use super::runs::{engine_config, run_engine, ModelRun};
use super::scenario::{Scenario, ScenarioConfig};
use super::scoring::{point_errors, score_all, ScoringConfig, SweepScore};
use super::summary::{DemoSummary, ModelSummary};
use crate::bag_upsampling::{median_ms, remove_bag};
use crate::cloud::{Cloud, Time};
use crate::metrics::FrameScore;
use crate::model::{ModelKind, ModelSettings};

/// The model the demo shows when none is asked for: NeuroGauss4D-PCI as it runs live ([`realtime_settings`]).
pub const DEFAULT_MODEL: ModelKind = ModelKind::Neurogauss;

/// `config/realtime.yaml`, built in: the demo's model settings when no params file is given.
pub const REALTIME_PARAMS: &str = include_str!("../../config/realtime.yaml");

/// The model settings of [`REALTIME_PARAMS`] (a test keeps the built-in file valid).
pub fn realtime_settings() -> anyhow::Result<ModelSettings> {
    let params = crate::params_file::parse_params_yaml(REALTIME_PARAMS, crate::params_file::DEFAULT_NODE_FQN)?;
    Ok(crate::pipeline::UpsamplerConfig::from_parameters(&Default::default(), &params)?.model.settings)
}

/// The baselines every demo run scores next to the chosen model.
pub const BASELINES: [ModelKind; 2] = [ModelKind::Nearest, ModelKind::Rigid];

/// What the demo does.
#[derive(Debug, Clone, PartialEq)]
pub struct DemoOptions {
    /// Where DIR/demo, DIR/bev.png and DIR/summary.json go.
    pub out: PathBuf,
    pub model: ModelKind,
    pub settings: ModelSettings,
    /// Synthetic sweeps per real interval + 1 (3 triples the rate).
    pub factor: u32,
    pub scenario: ScenarioConfig,
    pub scoring: ScoringConfig,
}

impl Default for DemoOptions {
    /// The default model with the built-in real-time settings (the library defaults, should the built-in file
    /// ever fail to parse: a test forbids that).
    fn default() -> Self {
        Self {
            out: PathBuf::from("demo_out"),
            model: DEFAULT_MODEL,
            settings: realtime_settings().unwrap_or_default(),
            factor: 3,
            scenario: ScenarioConfig::default(),
            scoring: ScoringConfig::default(),
        }
    }
}

/// The files a demo run wrote.
pub struct DemoFiles {
    pub bag: PathBuf,
    pub png: PathBuf,
    pub summary: PathBuf,
}

impl DemoFiles {
    pub fn in_dir(dir: &Path) -> Self {
        Self { bag: dir.join("demo"), png: dir.join("bev.png"), summary: dir.join("summary.json") }
    }
}

/// The chosen model first, then the baselines, each once.
fn models_to_run(model: ModelKind) -> Vec<ModelKind> {
    let mut kinds = vec![model];
    kinds.extend(BASELINES.iter().copied().filter(|&k| k != model));
    kinds
}

/// Runs the demo.
pub fn run_demo(options: &DemoOptions) -> anyhow::Result<DemoSummary> {
    anyhow::ensure!((2..=100).contains(&options.factor), "the factor must lie in 2..=100");
    let total = Instant::now();
    let mut timings = BTreeMap::new();
    let mut lap = |name: &str, since: Instant| {
        timings.insert(name.to_string(), since.elapsed().as_secs_f64());
    };

    let start = Instant::now();
    let scenario = Scenario::record(&options.scenario);
    anyhow::ensure!(scenario.sweeps.len() >= 4, "the simulation is too short for a window of four sweeps");
    lap("simulate", start);

    let mut runs: Vec<ModelRun> = Vec::new();
    for kind in models_to_run(options.model) {
        let run = run_engine(engine_config(kind, &options.settings, options.factor), &scenario.sweeps);
        lap(&format!("engine_{}", run.name), Instant::now() - run.wall);
        runs.push(run);
    }

    let start = Instant::now();
    let stamps: BTreeSet<i64> = runs.iter().flat_map(|r| r.synthetic.iter().map(|c| c.stamp.as_nanos())).collect();
    let truth = scenario.ground_truth(stamps.iter().map(|&ns| Time::from_nanos(ns)));
    lap("ground_truth", start);

    let start = Instant::now();
    let mount_height = options.scenario.sensor.mount_height as f32;
    let scores: Vec<Vec<SweepScore>> = runs
        .iter()
        .map(|run| {
            let pairs: Vec<(&Cloud, &Cloud)> = run.synthetic.iter().map(|c| (c, &truth[&c.stamp.as_nanos()])).collect();
            score_all(&pairs, mount_height, &options.scoring)
        })
        .collect();
    lap("scoring", start);

    std::fs::create_dir_all(&options.out)?;
    let files = DemoFiles::in_dir(&options.out);
    let main = &runs[0];
    anyhow::ensure!(!main.synthetic.is_empty(), "the {} model produced no synthetic sweep", main.name);

    let start = Instant::now();
    if files.bag.symlink_metadata().is_ok() {
        remove_bag(&files.bag)?;
    }
    let truths: Vec<&Cloud> = main.synthetic.iter().map(|c| &truth[&c.stamp.as_nanos()]).collect();
    write_recording(&files.bag, &scenario.simulator, &scenario.sweeps, &main.synthetic, &truths)?;
    lap("bag", start);

    let start = Instant::now();
    let shown = bev_sweep(&scenario.sweeps, &main.synthetic);
    let synthetic = &main.synthetic[shown];
    let true_sweep = &truth[&synthetic.stamp.as_nanos()];
    let after = scenario.sweeps.iter().position(|s| s.stamp > synthetic.stamp).expect("inside the recording");
    let errors = point_errors(synthetic, true_sweep);
    let canvas = render_bev(&BevScene {
        before: &scenario.sweeps[after - 1],
        after: &scenario.sweeps[after],
        synthetic,
        truth: true_sweep,
        errors: &errors,
        model: main.name,
        mount_height,
    });
    canvas.write_png(&files.png)?;
    lap("png", start);
    lap("total", total);

    let models = runs
        .iter()
        .zip(&scores)
        .map(|(run, scores)| {
            let all: Vec<FrameScore> = scores.iter().map(|s| s.all).collect();
            let mean = FrameScore::mean(&all);
            let above: Vec<f64> = scores.iter().map(|s| s.cd_above_ground as f64).filter(|v| v.is_finite()).collect();
            let summary = ModelSummary {
                cd_mean: mean.cd as f64,
                emd_mean: mean.emd as f64,
                cd_above_ground_mean: above.iter().sum::<f64>() / above.len() as f64,
                fit_ms_median: median_ms(&run.fit_times),
                sweeps: scores.len(),
                windows_fitted: run.windows_fitted,
                fits_failed: run.fits_failed,
                engine_s: run.wall.as_secs_f64(),
                cd_per_sweep: all.iter().map(|s| s.cd).collect(),
                emd_per_sweep: all.iter().map(|s| s.emd).collect(),
                cd_above_ground_per_sweep: scores.iter().map(|s| s.cd_above_ground).collect(),
            };
            (run.name.to_string(), summary)
        })
        .collect();
    let summary = DemoSummary {
        model: main.name.to_string(),
        models,
        stamps_s: main.synthetic.iter().map(|c| c.stamp.as_secs_f64()).collect(),
        bev_stamp_s: synthetic.stamp.as_secs_f64(),
        config: config_json(options, scenario.sweeps.len()),
        timings_s: timings,
    };
    std::fs::write(&files.summary, serde_json::to_string_pretty(&summary)? + "\n")?;
    Ok(summary)
}

/// The synthetic sweep the picture shows: the one nearest the middle of the recording.
fn bev_sweep(sweeps: &[Cloud], synthetic: &[Cloud]) -> usize {
    let first = sweeps[0].stamp.as_nanos();
    let last = sweeps[sweeps.len() - 1].stamp.as_nanos();
    let middle = first + (last - first) / 2;
    (0..synthetic.len()).min_by_key(|&i| (synthetic[i].stamp.as_nanos() - middle).abs()).expect("non-empty")
}

fn config_json(options: &DemoOptions, sweeps: usize) -> serde_json::Value {
    let (scene, sensor) = (&options.scenario.scene, &options.scenario.sensor);
    json!({
        "seconds": options.scenario.seconds,
        "sweeps_in": sweeps,
        "factor": options.factor,
        "sensor": {
            "frame_id": sensor.frame_id, "beams": sensor.beams(), "columns": sensor.columns,
            "rotation_hz": sensor.rotation_hz, "range_noise_std_m": sensor.range_noise_std,
            "mount_height_m": sensor.mount_height, "max_range_m": sensor.max_range,
        },
        "scene": {
            "seed": scene.seed, "vehicles": scene.vehicles, "static_boxes": scene.static_boxes,
            "ego_speed_mps": scene.ego_speed, "ego_curvature": scene.ego_curvature,
        },
        "scoring": {
            "cd": "Chamfer distance on every point: squared distances, mean per direction, both directions summed (m²)",
            "emd": "approximate-matching EMD (Fan et al.) on a random subsample of both sweeps, divided by N",
            "emd_points": options.scoring.emd_points,
            "emd_seed": options.scoring.seed,
            "cd_above_ground": "Chamfer distance on the points at least ground_clearance_m above the flat ground",
            "ground_clearance_m": options.scoring.ground_clearance,
        },
        "engine": engine_config(options.model, &options.settings, options.factor),
    })
}
