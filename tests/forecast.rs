//! Forecast mode on a scene with known motion: the simulator's drive past moving vehicles, 10 Hz, the engine in
//! `forecast` mode asked at a stamp after its newest sweep, scored against the sweep the simulator renders at
//! that stamp (the truth) next to copy-last (the newest sweep as it is) — no later sweep is ever given.

use std::path::Path;

mod common;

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

/// `eval --protocol forecast` on `bag`'s `topic` with `config/realtime.yaml`, every `factor`-th sweep in: its JSON
/// report.
fn forecast_report(bag: &str, topic: &str, factor: usize) -> serde_json::Value {
    let dir = tempfile::tempdir().unwrap();
    let json = dir.path().join("forecast.json");
    let (bag, factor) = (common::data(bag), factor.to_string());
    let output = common::lidar_upsampler(&[
        "eval",
        "--protocol",
        "forecast",
        "--bag",
        bag.to_str().unwrap(),
        "--topic",
        topic,
        "--factor",
        &factor,
        "--config",
        "realtime",
        "--json",
        json.to_str().unwrap(),
    ]);
    assert!(output.status.success(), "{}", String::from_utf8_lossy(&output.stderr));
    serde_json::from_slice(&std::fs::read(json).unwrap()).unwrap()
}

/// The forecast of real sweeps 0.1 s ahead with the real-time config, on the two dense shared recordings: on
/// PandaSet (half the sweeps in) an F-score of 0.90 or more, a Chamfer distance at most 0.9 × copying the newest
/// sweep's, and the moving objects extrapolated closer than ego-motion alone moves them; with every sweep in, an
/// F-score 0.04 above copy-last's; on KITTI-360 (half the sweeps in) F ≥ 0.82 and CD ≤ 0.075 (copy-last about
/// 0.72 / 0.14).
#[test]
fn forecasts_of_real_sweeps_beat_copying_the_newest_one() {
    let key = |r: &serde_json::Value, k: &str| r[k].as_f64().unwrap_or_else(|| panic!("{k} in {r}"));
    let pandaset = forecast_report("pandaset-002", "/pandar64/points", 2);
    let (f, cd, obj) = (key(&pandaset, "f10_mean"), key(&pandaset, "cd_mean"), key(&pandaset, "cd_obj_mean"));
    eprintln!("PandaSet x2: F {f:.4} CD {cd:.4} above ground {obj:.4}");
    assert!((key(&pandaset, "horizon_s_mean") - 0.1).abs() < 0.005);
    assert!(f >= 0.90, "PandaSet x2 F {f}");
    assert!(cd <= 0.9 * key(&pandaset, "cd_last_mean"), "PandaSet x2 CD {cd} against copy-last's {pandaset}");
    assert!(obj < key(&pandaset, "cd_obj_ego_mean"), "PandaSet x2 above-ground CD {obj} against ego-only's");
    let every = forecast_report("pandaset-002", "/pandar64/points", 1);
    let (f, last) = (key(&every, "f10_mean"), key(&every, "f10_last_mean"));
    eprintln!("PandaSet x1: F {f:.4} against copy-last's {last:.4}");
    assert!(f >= last + 0.04, "PandaSet x1 F {f} against copy-last's {last}");
    let kitti = forecast_report("kitti360-3000", "/velodyne_points", 2);
    let (f, cd) = (key(&kitti, "f10_mean"), key(&kitti, "cd_mean"));
    eprintln!("KITTI-360 x2: F {f:.4} CD {cd:.4}");
    assert!(f >= 0.82 && cd <= 0.075, "KITTI-360 x2 F {f} CD {cd}");
}
