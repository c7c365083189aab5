//! The first-run demo on a short, small simulation: the bag (read by `rosbags`) with input, output and
//! ground-truth topics and /tf, the picture (a PNG of the documented size), and the summary (finite scores;
//! rigid ego-motion no worse than copying the nearest sweep above the ground); and the `demo` command line.

mod common;

use common::run_python;
use lidar_upsampler::demo::{bev_size, run_demo, DemoOptions, INPUT_TOPIC, OUTPUT_TOPIC, TRUTH_TOPIC};
use lidar_upsampler::model::ModelKind;
use serde_json::Value;

const COUNTS: &str = r#"
import json, sys
from pathlib import Path
from rosbags.rosbag2 import Reader
from rosbags.typesys import Stores, get_typestore
ts = get_typestore(Stores.ROS2_HUMBLE)
with Reader(Path(sys.argv[1])) as r:
    out = {c.topic: {'type': c.msgtype, 'count': c.msgcount, 'stamps': []} for c in r.connections}
    for c, t, raw in r.messages():
        m = ts.deserialize_cdr(raw, c.msgtype)
        h = m.transforms[0].header if c.msgtype == 'tf2_msgs/msg/TFMessage' else m.header
        out[c.topic]['stamps'].append(h.stamp.sec * 10**9 + h.stamp.nanosec)
    print(json.dumps(out))
"#;

fn small_options(out: &std::path::Path) -> DemoOptions {
    let mut options = DemoOptions { out: out.to_path_buf(), model: ModelKind::Rigid, ..Default::default() };
    options.scenario.seconds = 0.8;
    options.scoring.emd_points = 256;
    options
}

#[test]
fn a_short_demo_writes_the_bag_the_picture_and_the_summary() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("demo_out");
    let start = std::time::Instant::now();
    let summary = run_demo(&small_options(&out)).unwrap();
    eprintln!("short demo: {:?}\n{summary}", start.elapsed());

    // 9 real sweeps, 8 intervals × 2 synthetic sweeps, the truth at each, /tf at every stamp.
    let bag: Value = run_python(COUNTS, &[out.join("demo").to_str().unwrap()]);
    assert_eq!(bag[INPUT_TOPIC]["count"], 9);
    assert_eq!(bag[OUTPUT_TOPIC]["count"], 16);
    assert_eq!(bag[TRUTH_TOPIC]["count"], 16);
    assert_eq!(bag["/tf"]["count"], 25);
    assert_eq!(bag[OUTPUT_TOPIC]["stamps"], bag[TRUTH_TOPIC]["stamps"]);
    assert_eq!(bag[INPUT_TOPIC]["type"], "sensor_msgs/msg/PointCloud2");
    assert_eq!(bag["/tf"]["type"], "tf2_msgs/msg/TFMessage");

    let decoder = png::Decoder::new(std::io::BufReader::new(std::fs::File::open(out.join("bev.png")).unwrap()));
    let reader = decoder.read_info().unwrap();
    let (width, height) = bev_size();
    assert_eq!((reader.info().width as usize, reader.info().height as usize), (width, height));

    let json: Value = serde_json::from_slice(&std::fs::read(out.join("summary.json")).unwrap()).unwrap();
    assert_eq!(json["model"], "rigid");
    for model in ["rigid", "nearest"] {
        let m = &json["models"][model];
        assert_eq!(m["sweeps"], 16, "{model}");
        for key in ["cd_mean", "emd_mean", "fit_ms_median"] {
            let v = m[key].as_f64().unwrap_or(f64::NAN);
            assert!(v.is_finite() && v >= 0.0, "{model} {key} = {}", m[key]);
        }
    }
    // Above the ground, where motion shows, rigid ego-motion places the sweep better than copying the nearest
    // one. On every point it does not: the ground rings lie at fixed ranges from the sensor, so a copied sweep
    // reproduces them exactly (see src/demo/scoring.rs); that is reported, not asserted.
    let (rigid, nearest) = (&json["models"]["rigid"], &json["models"]["nearest"]);
    let above = |m: &Value| m["cd_above_ground_mean"].as_f64().unwrap();
    assert!(above(rigid) <= above(nearest), "rigid {} vs nearest {} above the ground", above(rigid), above(nearest));
    assert_eq!(json["config"]["factor"], 3);
    assert_eq!(json["config"]["scoring"]["emd_points"], 256);

    // A second run over the same folder replaces the bag.
    run_demo(&small_options(&out)).unwrap();
}

/// The default demo is the real-time NeuroGauss (`config/realtime.yaml`, built in), and it beats copy-nearest and
/// rigid ego-motion on every point and above the ground: the simulated vehicles move 0.4–1.2 m a sweep, as
/// wholes (`src/model/dynamic/objects.rs`).
#[test]
fn the_default_demo_shows_the_real_time_neurogauss_beating_both_baselines() {
    let tmp = tempfile::tempdir().unwrap();
    let mut options = DemoOptions { out: tmp.path().join("d"), ..Default::default() };
    options.scoring.emd_points = 64;
    assert_eq!(options.model, ModelKind::Neurogauss);
    let realtime =
        lidar_upsampler::params_file::read_engine_config("config/realtime.yaml".as_ref()).unwrap().model.settings;
    assert_eq!(options.settings, realtime);
    run_demo(&options).unwrap();
    let json: Value = serde_json::from_slice(&std::fs::read(tmp.path().join("d/summary.json")).unwrap()).unwrap();
    assert_eq!(json["model"], "neurogauss");
    let score = |model: &str, key: &str| json["models"][model][key].as_f64().unwrap();
    for key in ["cd_mean", "cd_above_ground_mean"] {
        let (ours, rigid, nearest) = (score("neurogauss", key), score("rigid", key), score("nearest", key));
        eprintln!("{key}: neurogauss {ours}, rigid {rigid}, nearest {nearest}");
        assert!(ours < rigid && ours < nearest, "{key}: neurogauss {ours}, rigid {rigid}, nearest {nearest}");
    }
}

#[test]
fn the_demo_command_prints_the_score_table() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("d");
    let run = common::lidar_upsampler(&[
        "demo",
        "--out",
        out.to_str().unwrap(),
        "--seconds",
        "0.4",
        "--emd-points",
        "256",
        "--model",
        "nearest",
    ]);
    let stdout = String::from_utf8_lossy(&run.stdout);
    assert!(run.status.success(), "{}", String::from_utf8_lossy(&run.stderr));
    assert!(stdout.contains("nearest") && stdout.contains("rigid") && stdout.contains("CD"), "{stdout}");
    assert!(
        out.join("bev.png").is_file() && out.join("summary.json").is_file() && out.join("demo/metadata.yaml").is_file()
    );
}
