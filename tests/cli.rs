//! The command line as a user runs it: `info` on the shared recordings, and `eval`'s errors on bad input.

mod common;

use common::{data, lidar_upsampler};
use serde_json::Value;

#[test]
fn info_json_lists_the_pandaset_topics() {
    let out = lidar_upsampler(&["info", data("pandaset-002").to_str().unwrap(), "--json"]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let json: Value = serde_json::from_slice(&out.stdout).unwrap();
    let topics = json["topics"].as_array().unwrap();
    let find = |name: &str| topics.iter().find(|t| t["name"] == name).unwrap().clone();
    let points = find("/pandar64/points");
    assert_eq!(points["type"], "sensor_msgs/msg/PointCloud2");
    assert_eq!(points["count"], 40);
    assert_eq!(points["fields"], serde_json::json!(["x", "y", "z", "intensity", "time"]));
    let tf = find("/tf");
    assert_eq!(tf["type"], "tf2_msgs/msg/TFMessage");
    assert_eq!(tf["count"], 40);
    assert!(tf.get("fields").is_none());
}

#[test]
fn info_table_shows_the_ouster_layout() {
    let out = lidar_upsampler(&["info", data("ouster-os0-8").to_str().unwrap()]);
    assert!(out.status.success());
    let text = String::from_utf8(out.stdout).unwrap();
    assert!(text.contains("/os_cloud_node/points") && text.contains("reflectivity") && text.contains("48"), "{text}");
}

#[test]
fn eval_reports_a_missing_topic_and_a_bad_npy_clearly() {
    let out = lidar_upsampler(&["eval", "--bag", data("pandaset-002").to_str().unwrap(), "--topic", "/nope"]);
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("no topic /nope") && err.contains("/pandar64/points"), "{err}");

    let dir = tempfile::tempdir().unwrap();
    let bad = dir.path().join("bad.npy");
    std::fs::write(&bad, b"not numpy").unwrap();
    let out = lidar_upsampler(&["eval", "--protocol", "paper", "--dhb", bad.to_str().unwrap()]);
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("not a NumPy .npy file"));
}

#[test]
fn eval_nearest_on_pandaset_writes_the_json_report() {
    let dir = tempfile::tempdir().unwrap();
    let json = dir.path().join("eval.json");
    let out = lidar_upsampler(&[
        "eval",
        "--protocol",
        "paper",
        "--bag",
        data("pandaset-002").to_str().unwrap(),
        "--topic",
        "/pandar64/points",
        "--model",
        "nearest",
        "--windows",
        "1",
        "--points",
        "2048",
        "--json",
        json.to_str().unwrap(),
    ]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let report: Value = serde_json::from_slice(&std::fs::read(&json).unwrap()).unwrap();
    for key in ["model", "windows", "cd_mean", "emd_mean", "cd_frames", "emd_frames", "fit_ms_median", "seed"] {
        assert!(report.get(key).is_some(), "missing {key}");
    }
    assert_eq!(report["model"], "nearest");
    assert_eq!(report["windows"], 1);
    let cd = report["cd_mean"].as_f64().unwrap();
    // Two independent 2048-point subsamples of nearby sweeps: CD of a few tenths of a m² up to ~1.5.
    assert!(cd > 0.05 && cd < 3.0, "cd {cd}");
    assert!(String::from_utf8_lossy(&out.stdout).contains("Frame-1"));
}

/// `eval` without a protocol runs the replay protocol; a flag of the other protocol is refused: one line, exit 2.
#[test]
fn eval_defaults_to_the_replay_protocol_and_refuses_the_other_protocols_flags() {
    let dir = tempfile::tempdir().unwrap();
    let json = dir.path().join("replay.json");
    let bag = data("pandaset-002");
    let bag = bag.to_str().unwrap();
    let out = lidar_upsampler(&[
        "eval",
        "--bag",
        bag,
        "--topic",
        "/pandar64/points",
        "--model",
        "nearest",
        "--intervals",
        "2",
        "--json",
        json.to_str().unwrap(),
    ]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let report: Value = serde_json::from_slice(&std::fs::read(&json).unwrap()).unwrap();
    assert_eq!((report["protocol"].as_str(), report["intervals"].as_u64()), (Some("replay"), Some(2)));
    for (args, shown) in [
        (vec!["--protocol", "paper", "--factor", "2"], "--factor not used by --protocol paper"),
        (vec!["--points", "100"], "--points not used by --protocol replay"),
    ] {
        let mut full = vec!["eval", "--bag", bag, "--topic", "/pandar64/points"];
        full.extend(args);
        let out = lidar_upsampler(&full);
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{stderr}");
        let lines: Vec<&str> = stderr.lines().filter(|l| !l.trim().is_empty()).collect();
        assert_eq!(lines.len(), 1, "one line: {stderr}");
        assert!(lines[0].contains(shown), "{stderr}");
    }
}

/// A setting no model can run with is refused before anything starts — one line naming the
/// parameter, the value and the range, exit status 2 — by the node (no DDS participant is created) and by `bag`.
#[test]
fn a_bad_model_setting_is_refused_at_start_with_its_name_value_and_range() {
    for (setting, shown) in [
        ("ego_motion.icp.voxel:=0", "'ego_motion.icp.voxel': 0 is outside (0, 100] m"),
        ("ego_motion.icp.voxel:=-1.5", "'ego_motion.icp.voxel': -1.5 is outside (0, 100] m"),
        ("residual.neurogauss.gaussians:=0", "'residual.neurogauss.gaussians': 0 is outside 1..=4096"),
        ("assembly.blend.radius:=yes", "'assembly.blend.radius': expected a double, got 'yes'"),
        ("ego_motion.icp.voxle:=1", "'ego_motion.icp.voxle': no such setting"),
        ("trigger_queue_depth:=0", "'trigger_queue_depth': 0 is outside 1..=100000"),
        ("trigger_span_s:=.nan", "'trigger_span_s': NaN is outside [0.001, 86400] s"),
    ] {
        let out = lidar_upsampler(&["node", "--ros-args", "-p", setting]);
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{setting}: {stderr}");
        let lines: Vec<&str> = stderr.lines().filter(|l| !l.trim().is_empty()).collect();
        assert_eq!(lines.len(), 1, "one line: {stderr}");
        assert!(lines[0].contains(shown), "{setting}: {stderr}");
    }
    let dir = tempfile::tempdir().unwrap();
    let params = dir.path().join("bad.yaml");
    std::fs::write(&params, "/**:\n  ros__parameters:\n    ego_motion:\n      icp:\n        voxel: 0.0\n").unwrap();
    let out = lidar_upsampler(&[
        "bag",
        data("pandaset-002").to_str().unwrap(),
        dir.path().join("out").to_str().unwrap(),
        "--topic",
        "/pandar64/points",
        "--config",
        params.to_str().unwrap(),
    ]);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success(), "{stderr}");
    assert!(stderr.contains("ego_motion.icp.voxel") && stderr.contains("(0, 100] m"), "{stderr}");
    assert!(!stderr.contains("panicked"), "{stderr}");
}

/// `play` refuses a playback or `/clock` rate that is not finite, not positive or absurdly high
/// (`--clock inf` would give a zero period and spin a core) before it opens the bag or creates a participant.
#[test]
fn play_refuses_rates_outside_their_range() {
    let bag = data("pandaset-002");
    for (args, shown) in [
        (vec!["--clock", "inf"], "--clock inf: must lie in (0, 1000] Hz"),
        (vec!["--clock", "0"], "--clock 0: must lie in (0, 1000] Hz"),
        (vec!["--clock", "NaN"], "--clock NaN: must lie in (0, 1000] Hz"),
        (vec!["--speed=-1"], "--speed -1: must lie in (0, 100]"),
        (vec!["--speed", "1e9"], "--speed 1000000000: must lie in (0, 100]"),
        (vec!["--rate", "0"], "--speed 0: must lie in (0, 100]"),
        (vec!["--delay", "inf"], "--delay inf: must lie in [0, 3600] s"),
    ] {
        let mut full = vec!["play", bag.to_str().unwrap()];
        full.extend(&args);
        let out = lidar_upsampler(&full);
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert!(!out.status.success(), "{args:?}: {stderr}");
        assert!(stderr.contains(shown), "{args:?}: {stderr}");
    }
}
