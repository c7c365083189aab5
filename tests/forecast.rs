//! Forecast mode on a scene with known motion: the simulator's drive past moving vehicles, 10 Hz, the engine in
//! `forecast` mode asked at a stamp after its newest sweep, scored against the sweep the simulator renders at
//! that stamp (the truth) next to copy-last (the newest sweep as it is) — no later sweep is ever given.

use std::path::Path;

use lidar_upsampler::cloud::Time;
use lidar_upsampler::metrics::{ground_height, sweep_score};
use lidar_upsampler::params_file::read_engine_config;
use lidar_upsampler::pipeline::{Interval, OutputKind, Schedule, Upsampler};
use lidar_upsampler::sim::{SceneConfig, SensorConfig, Simulator};

/// The real-time config forecasting 50 and 100 ms after its newest sweep: closer to the truth than copying the
/// newest sweep on every point and on the F-score (the simulator's 32 beams over 40° are sparse rings: the ground
/// keeps its own ranges, as a copied sweep's does on its flat ground), and far closer above the ground, where the
/// vehicles that move are extrapolated with the motion the window shows for them.
#[test]
fn a_forecast_sweep_matches_the_scene_at_its_stamp() {
    let simulator = Simulator::new(&SceneConfig::default(), SensorConfig::default());
    let mut config = read_engine_config(Path::new("realtime")).unwrap();
    config.window.interval = Interval::Forecast;
    config.schedule = Schedule::Trigger;
    config.output.publish_originals = false;
    let mut engine = Upsampler::new(config);
    let stamp = |k: f64| Time::from_secs_f64(2.0 + 0.1 * k);
    let mut newest = None;
    for k in 0..4 {
        let sweep = simulator.render_sweep(stamp(k as f64));
        assert!(engine.push_sweep(sweep.clone()).unwrap().is_empty());
        newest = Some(sweep);
    }
    let newest = newest.unwrap();
    for ahead in [0.5, 1.0] {
        let t = stamp(3.0 + ahead);
        engine.accept_trigger(t);
        let out = engine.run_pending().unwrap();
        assert_eq!(out.len(), 1, "one sweep at {ahead} periods ahead");
        assert_eq!((out[0].kind, out[0].cloud.stamp), (OutputKind::Synthetic, t));
        let truth = simulator.render_sweep(t);
        let ground = ground_height(&truth.xyz);
        let (ours, last) =
            (sweep_score(&out[0].cloud.xyz, &truth.xyz, ground), sweep_score(&newest.xyz, &truth.xyz, ground));
        eprintln!("{ahead} periods ahead: forecast {ours:?}, copy-last {last:?}");
        assert!(ours.cd < last.cd, "CD {} against copy-last's {}", ours.cd, last.cd);
        assert!(ours.f10 > last.f10, "F {} against copy-last's {}", ours.f10, last.f10);
        assert!(ours.cd_obj < 0.5 * last.cd_obj, "above ground {} against copy-last's {}", ours.cd_obj, last.cd_obj);
    }
}
