//! The first-run demo: a simulated drive through the real engine, scored against the simulator's ground truth,
//! written as a bag (Foxglove), a bird's-eye picture and a JSON summary.

mod bev;
pub mod cli;
mod font;
mod raster;
mod recording;
mod run_demo;
mod runs;
mod scenario;
mod scoring;
mod summary;

pub use bev::{bev_size, render_bev, BevScene};
pub use raster::Canvas;
pub use recording::{sensor_tf, write_recording, INPUT_TOPIC, OUTPUT_TOPIC, TRUTH_TOPIC, WORLD_FRAME};
pub use run_demo::{realtime_settings, run_demo, DemoFiles, DemoOptions, BASELINES, DEFAULT_MODEL, REALTIME_PARAMS};
pub use runs::{engine_config, run_engine, ModelRun};
pub use scenario::{Scenario, ScenarioConfig, FIRST_STAMP_S};
pub use scoring::{point_errors, score_all, score_sweep, ScoringConfig, SweepScore};
pub use summary::{DemoSummary, ModelSummary};
