//! The offline door, `bag`: PandaSet upsampled ×2 through the command line and read back by `rosbags` (counts,
//! stamps, layout, copied messages unchanged), the same engine as when driven directly (rate mode, sqlite3
//! output), trigger mode, refusing to overwrite, broken inputs (a truncated MCAP, a malformed cloud) reported
//! with a valid partial output, and the config files as params files.

mod common;

use std::path::Path;

use common::{data, lidar_upsampler, run_python};
use lidar_upsampler::bag::{cdr, BagReader, BagWriter, MessageSchema, Storage};
use lidar_upsampler::bag_upsampling::{resolve_config, upsample_bag, BagUpsampleOptions, ScheduleChoice};
use lidar_upsampler::cloud::{decode, encode, Cloud, Header, PointCloud2, Time};
use lidar_upsampler::model::ModelKind;
use lidar_upsampler::params_file::{read_params_file, DEFAULT_NODE_FQN};
use lidar_upsampler::pipeline::{OutputKind, Upsampler, UpsamplerConfig};
use serde::Serialize;
use serde_json::Value;

const PANDASET_TOPIC: &str = "/pandar64/points";
const OUSTER_TOPIC: &str = "/os_cloud_node/points";

/// rosbags' view of a bag: connections with counts, and per message its topic, log time, raw CRC-32 and, for
/// clouds, the header and layout.
const READ: &str = r#"
import json, sys, zlib
from pathlib import Path
from rosbags.rosbag2 import Reader
from rosbags.typesys import Stores, get_typestore
ts = get_typestore(Stores.ROS2_HUMBLE)
with Reader(Path(sys.argv[1])) as r:
    conns = {c.topic: {'type': c.msgtype, 'count': c.msgcount} for c in r.connections}
    msgs = []
    for c, t, raw in r.messages():
        d = {'topic': c.topic, 'log_time': t, 'crc': zlib.crc32(raw)}
        if c.msgtype == 'sensor_msgs/msg/PointCloud2':
            m = ts.deserialize_cdr(raw, c.msgtype)
            d.update(stamp=m.header.stamp.sec * 10**9 + m.header.stamp.nanosec, frame_id=m.header.frame_id,
                     fields=[[f.name, f.offset, f.datatype, f.count] for f in m.fields], point_step=m.point_step,
                     is_bigendian=bool(m.is_bigendian), height=m.height, width=m.width)
        msgs.append(d)
    print(json.dumps({'connections': conns, 'messages': msgs}))
"#;

fn rosbags_view(path: &Path) -> Value {
    run_python(READ, &[path.to_str().unwrap()])
}

fn on_topic<'a>(view: &'a Value, topic: &str) -> Vec<&'a Value> {
    view["messages"].as_array().unwrap().iter().filter(|m| m["topic"] == topic).collect()
}

#[test]
fn pandaset_factor_two_through_the_cli_reads_back_in_rosbags() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("out");
    let input = data("pandaset-002");
    let start = std::time::Instant::now();
    let run = lidar_upsampler(&[
        "bag",
        input.to_str().unwrap(),
        out.to_str().unwrap(),
        "--topic",
        PANDASET_TOPIC,
        "--factor",
        "2",
        "--model",
        "nearest",
    ]);
    eprintln!("bag on PandaSet (factor 2, nearest): {:?}", start.elapsed());
    let stdout = String::from_utf8_lossy(&run.stdout);
    assert!(run.status.success(), "{}\n{stdout}", String::from_utf8_lossy(&run.stderr));
    assert!(stdout.contains("sweeps in") && stdout.contains("40") && stdout.contains("39"), "{stdout}");

    let view = rosbags_view(&out);
    let upsampled = format!("{PANDASET_TOPIC}/upsampled");
    let connections = &view["connections"];
    assert_eq!(connections[PANDASET_TOPIC]["count"], 40);
    assert_eq!(connections[upsampled.as_str()]["count"], 39);
    assert_eq!(connections[upsampled.as_str()]["type"], "sensor_msgs/msg/PointCloud2");
    assert_eq!(connections["/tf"]["count"], 40);

    let originals = on_topic(&view, PANDASET_TOPIC);
    let synthetic = on_topic(&view, &upsampled);
    for (k, s) in synthetic.iter().enumerate() {
        let (a, b) = (originals[k]["stamp"].as_i64().unwrap(), originals[k + 1]["stamp"].as_i64().unwrap());
        let stamp = s["stamp"].as_i64().unwrap();
        assert!((stamp - (a + b) / 2).abs() <= 1, "sweep {k}: {stamp} not midway between {a} and {b}");
        assert_eq!(s["log_time"].as_i64(), Some(stamp), "log time = header stamp");
        for key in ["fields", "point_step", "is_bigendian", "frame_id", "height"] {
            assert_eq!(s[key], originals[0][key], "{key}");
        }
    }
    // The output is in log-time order, and every original message is copied byte for byte at its log time.
    let times: Vec<u64> =
        view["messages"].as_array().unwrap().iter().map(|m| m["log_time"].as_u64().unwrap()).collect();
    assert!(times.windows(2).all(|w| w[0] <= w[1]), "log-time order");
    let input_bag = BagReader::open(&input).unwrap();
    let copied: Vec<(String, u64, u32)> = view["messages"]
        .as_array()
        .unwrap()
        .iter()
        .filter(|m| m["topic"] != upsampled.as_str())
        .map(|m| {
            (
                m["topic"].as_str().unwrap().to_string(),
                m["log_time"].as_u64().unwrap(),
                m["crc"].as_u64().unwrap() as u32,
            )
        })
        .collect();
    let expected: Vec<(String, u64, u32)> = input_bag
        .all_messages()
        .unwrap()
        .map(|m| m.unwrap())
        .map(|m| (m.topic.to_string(), m.log_time_ns, crc32fast::hash(&m.data)))
        .collect();
    assert_eq!(copied, expected);
    // Same schemas and types as the input.
    let output_bag = BagReader::open(&out).unwrap();
    for topic in input_bag.topics() {
        let copy = output_bag.topic(&topic.name).unwrap();
        assert_eq!((&copy.type_name, &copy.schema), (&topic.type_name, &topic.schema));
    }
}

#[test]
fn the_bag_tool_is_the_engine_driven_directly() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("rate");
    let mut options = BagUpsampleOptions::new(data("ouster-os0-8"), &out, OUSTER_TOPIC);
    options.schedule = Some(ScheduleChoice::RateHz(25.0));
    options.model = Some(ModelKind::Rigid);
    options.storage = Some(Storage::Sqlite3);
    let report = upsample_bag(&options, |_| {}).unwrap();
    assert_eq!(report.sweeps_in, 10);
    assert!(report.fit_ms_median.is_some());

    // The same configuration, driven by hand over the decoded sweeps.
    let config = resolve_config(&options).unwrap().engine;
    let mut engine = Upsampler::new(config);
    let mut direct: Vec<Cloud> = Vec::new();
    let input = BagReader::open(data("ouster-os0-8")).unwrap();
    for message in input.messages(&[OUSTER_TOPIC]).unwrap() {
        let (cloud, _) = decode(&message.unwrap().point_cloud2().unwrap()).unwrap();
        direct.extend(
            engine
                .push_sweep(cloud)
                .unwrap()
                .into_iter()
                .filter(|o| o.kind == OutputKind::Synthetic)
                .map(|o| std::sync::Arc::unwrap_or_clone(o.cloud)),
        );
    }
    direct.extend(engine.finish().unwrap().into_iter().map(|o| std::sync::Arc::unwrap_or_clone(o.cloud)));
    let direct_stamps: Vec<i64> = direct.iter().map(|c| c.stamp.as_nanos()).collect();
    assert_eq!(report.synthetic_stamps_ns, direct_stamps);
    assert!(direct_stamps.iter().all(|t| t % 40_000_000 == 0), "a 25 Hz clock");

    let written = BagReader::open(&out).unwrap();
    assert_eq!(written.storage(), Storage::Sqlite3);
    let upsampled: Vec<PointCloud2> = written
        .messages(&[format!("{OUSTER_TOPIC}/upsampled")])
        .unwrap()
        .map(|m| m.unwrap().point_cloud2().unwrap())
        .collect();
    assert_eq!(upsampled.len(), direct.len());
    for (message, cloud) in upsampled.iter().zip(&direct) {
        assert_eq!(*message, encode(cloud), "the bag holds exactly the engine's sweeps");
    }
}

/// `sensor_msgs/msg/Image`, a trigger type with no `.msg` in the project.
#[derive(Serialize)]
struct Image {
    header: Header,
    height: u32,
    width: u32,
    encoding: String,
    is_bigendian: u8,
    step: u32,
    #[serde(with = "serde_bytes")]
    data: Vec<u8>,
}

const IMAGE_MSG: &str = "std_msgs/Header header\nuint32 height\nuint32 width\nstring encoding\nuint8 is_bigendian\n\
                         uint32 step\nuint8[] data\n================================================================================\n\
                         MSG: std_msgs/Header\nbuiltin_interfaces/Time stamp\nstring frame_id\n\
                         ================================================================================\n\
                         MSG: builtin_interfaces/Time\nint32 sec\nuint32 nanosec\n";

/// The Ouster sweeps plus a camera topic, written in log-time order.
fn bag_with_camera(dir: &Path, camera_stamps: &[i64]) -> Vec<i64> {
    let input = BagReader::open(data("ouster-os0-8")).unwrap();
    let mut writer = BagWriter::create(dir, Storage::Mcap).unwrap();
    writer.add_topic_like(input.topic(OUSTER_TOPIC).unwrap()).unwrap();
    let schema = MessageSchema { encoding: "ros2msg".into(), text: IMAGE_MSG.into() };
    writer.add_topic_with_schema("/camera/image", "sensor_msgs/msg/Image", schema).unwrap();
    let mut messages: Vec<(u64, String, Vec<u8>)> = Vec::new();
    let mut sweep_stamps = Vec::new();
    for m in input.messages(&[OUSTER_TOPIC]).unwrap() {
        let m = m.unwrap();
        sweep_stamps.push(m.point_cloud2().unwrap().header.stamp.as_nanos());
        messages.push((m.log_time_ns, OUSTER_TOPIC.into(), m.data));
    }
    for &t in camera_stamps {
        let stamp = Time::from_nanos(sweep_stamps[0] + t);
        let image = Image {
            header: Header { stamp, frame_id: "camera".into() },
            height: 2,
            width: 2,
            encoding: "mono8".into(),
            is_bigendian: 0,
            step: 2,
            data: vec![1, 2, 3, 4],
        };
        // Logged a little after the exposure, as a recorder would.
        messages.push((stamp.as_nanos() as u64 + 5_000_000, "/camera/image".into(), cdr::serialize(&image)));
    }
    messages.sort_by_key(|m| m.0);
    for (t, topic, data) in messages {
        writer.write(&topic, t, &data).unwrap();
    }
    writer.finish().unwrap();
    sweep_stamps
}

#[test]
fn trigger_mode_puts_one_sweep_at_each_camera_stamp() {
    let tmp = tempfile::tempdir().unwrap();
    let input = tmp.path().join("with_camera");
    // Relative to the first sweep: one before it, several inside, one exactly on a sweep, one after the last.
    let offsets_ms: [i64; 6] = [-30, 15, 160, 400, 733, 5000];
    let sweeps = bag_with_camera(&input, &offsets_ms.map(|ms| ms * 1_000_000));
    let out = tmp.path().join("out");
    let mut options = BagUpsampleOptions::new(&input, &out, OUSTER_TOPIC);
    options.schedule = Some(ScheduleChoice::TriggerTopic("/camera/image".into()));
    options.output_topic = Some("/lidar/at_camera".into());
    let report = upsample_bag(&options, |_| {}).unwrap();
    let last = *sweeps.last().unwrap();
    let expected: Vec<i64> =
        offsets_ms.iter().map(|ms| sweeps[0] + ms * 1_000_000).filter(|&t| t >= sweeps[0] && t < last).collect();
    assert_eq!(report.synthetic_stamps_ns, expected);
    // Outside the recording: the one before the first sweep and the one after the last, both counted.
    assert_eq!((report.triggers, report.triggers_dropped), (6, 2));
    let written = BagReader::open(&out).unwrap();
    assert_eq!(written.topic("/lidar/at_camera").unwrap().message_count, expected.len() as u64);
    assert_eq!(written.topic("/camera/image").unwrap().message_count, 6);
    assert_eq!(
        written.topic("/camera/image").unwrap().schema,
        BagReader::open(&input).unwrap().topic("/camera/image").unwrap().schema
    );
}

/// `interval: forecast` offline: every camera stamp after the first window and within the horizon of the sweep
/// before it gets its sweep, made from the sweeps before that stamp only (the same sweeps the node would have
/// when the camera frame arrives); one before the first window or past the last sweep's horizon is counted.
#[test]
fn forecast_mode_answers_each_camera_stamp_from_the_sweeps_before_it() {
    let tmp = tempfile::tempdir().unwrap();
    let input = tmp.path().join("with_camera");
    // The Ouster bag is 10 Hz: its fourth sweep (the first window's newest) is at about 300 ms.
    let offsets_ms: [i64; 6] = [150, 333, 366, 450, 633, 5000];
    let sweeps = bag_with_camera(&input, &offsets_ms.map(|ms| ms * 1_000_000));
    let config = tmp.path().join("forecast.yaml");
    std::fs::write(&config, "/**:\n  ros__parameters:\n    interval: forecast\n").unwrap();
    let out = tmp.path().join("out");
    let mut options = BagUpsampleOptions::new(&input, &out, OUSTER_TOPIC);
    options.config = Some(config);
    options.schedule = Some(ScheduleChoice::TriggerTopic("/camera/image".into()));
    let report = upsample_bag(&options, |_| {}).unwrap();
    let last = *sweeps.last().unwrap();
    let expected: Vec<i64> = offsets_ms
        .iter()
        .map(|ms| sweeps[0] + ms * 1_000_000)
        .filter(|&t| t > sweeps[3] && t <= last + (last - sweeps[sweeps.len() - 2]) * 5 / 4)
        .collect();
    assert_eq!(expected.len(), 4, "333, 366, 450 and 633 ms");
    assert_eq!(report.synthetic_stamps_ns, expected);
    assert_eq!((report.triggers, report.triggers_dropped), (6, 2));
}

#[test]
fn refuses_to_overwrite_unless_forced_and_never_a_foreign_folder() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("out");
    let input = data("ouster-os0-8");
    let args = |force: bool| {
        let mut a =
            vec!["bag", input.to_str().unwrap(), out.to_str().unwrap(), "--topic", OUSTER_TOPIC, "--model", "nearest"];
        if force {
            a.push("--force");
        }
        a.into_iter().map(String::from).collect::<Vec<_>>()
    };
    let run = |a: Vec<String>| lidar_upsampler(&a.iter().map(String::as_str).collect::<Vec<_>>());
    assert!(run(args(false)).status.success());
    let again = run(args(false));
    assert!(!again.status.success());
    assert!(String::from_utf8_lossy(&again.stderr).contains("--force"), "{}", String::from_utf8_lossy(&again.stderr));
    let forced = run(args(true));
    assert!(forced.status.success(), "{}", String::from_utf8_lossy(&forced.stderr));
    assert_eq!(BagReader::open(&out).unwrap().topic(&format!("{OUSTER_TOPIC}/upsampled")).unwrap().message_count, 9);
    std::fs::write(out.join("notes.txt"), "mine").unwrap();
    assert!(!run(args(true)).status.success());
    assert!(out.join("notes.txt").exists());
}

#[test]
fn a_truncated_mcap_is_reported_before_anything_is_written() {
    let tmp = tempfile::tempdir().unwrap();
    let bytes = std::fs::read(data("ouster-os0-8/ouster-os0-8.mcap")).unwrap();
    let truncated = tmp.path().join("cut.mcap");
    std::fs::write(&truncated, &bytes[..bytes.len() / 2]).unwrap();
    let out = tmp.path().join("out");
    let err = upsample_bag(&BagUpsampleOptions::new(&truncated, &out, OUSTER_TOPIC), |_| {}).unwrap_err();
    let text = format!("{err:#}");
    assert!(text.contains("cut.mcap") && text.contains("truncated"), "{text}");
    assert!(!out.exists(), "nothing to salvage: no output is created");
}

#[test]
fn a_malformed_cloud_stops_the_run_and_leaves_a_valid_partial_bag_beside_no_output() {
    let tmp = tempfile::tempdir().unwrap();
    let input = tmp.path().join("broken");
    let source = BagReader::open(data("ouster-os0-8")).unwrap();
    let mut writer = BagWriter::create(&input, Storage::Mcap).unwrap();
    writer.add_topic_like(source.topic(OUSTER_TOPIC).unwrap()).unwrap();
    let mut bad_time = 0;
    for (k, m) in source.messages(&[OUSTER_TOPIC]).unwrap().enumerate() {
        let m = m.unwrap();
        let mut data = m.data.clone();
        if k == 7 {
            // Claims more points than its data holds.
            let mut cloud = m.point_cloud2().unwrap();
            cloud.width += 10;
            cloud.row_step = cloud.width * cloud.point_step;
            data = cdr::serialize(&cloud);
            bad_time = m.log_time_ns;
        }
        writer.write(OUSTER_TOPIC, m.log_time_ns, &data).unwrap();
    }
    writer.finish().unwrap();

    let out = tmp.path().join("out");
    let mut options = BagUpsampleOptions::new(&input, &out, OUSTER_TOPIC);
    options.model = Some(ModelKind::Nearest);
    let err = format!("{:#}", upsample_bag(&options, |_| {}).unwrap_err());
    assert!(err.contains(OUSTER_TOPIC) && err.contains(&format!("{bad_time} ns")), "{err}");
    assert!(err.contains("valid but partial bag") && err.contains("out.partial"), "{err}");
    assert!(!out.exists(), "no output that looks complete");

    let view = rosbags_view(&out.with_file_name("out.partial"));
    let originals = on_topic(&view, OUSTER_TOPIC);
    assert_eq!(originals.len(), 7, "the sweeps before the broken one");
    let synthetic = on_topic(&view, &format!("{OUSTER_TOPIC}/upsampled"));
    assert!(!synthetic.is_empty() && synthetic.len() < 7, "{} synthetic sweeps", synthetic.len());
    assert!(synthetic.iter().all(|s| s["stamp"].as_i64() < originals[6]["stamp"].as_i64()));
}

/// A run killed half-way leaves no OUT (its bag is written at OUT.partial until complete); the next run, given
/// the same OUT, clears the partial one and leaves only OUT.
#[test]
fn a_killed_run_leaves_no_output_and_the_next_one_completes() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("up");
    let bag = data("pandaset-002");
    let args = ["bag", bag.to_str().unwrap(), out.to_str().unwrap(), "--topic", "/pandar64/points"];
    let mut slow = std::process::Command::new(env!("CARGO_BIN_EXE_lidar_upsampler"))
        .args(args)
        .args(["--config", "quality"])
        .stderr(std::process::Stdio::null())
        .spawn()
        .unwrap();
    // Killed once it has written part of its output.
    let partial = tmp.path().join("up.partial");
    let start = std::time::Instant::now();
    while !partial.join("metadata.yaml").exists() && !partial.join("up_0.mcap").exists() {
        assert!(start.elapsed() < std::time::Duration::from_secs(60), "the run never started writing");
        std::thread::sleep(std::time::Duration::from_millis(20));
    }
    std::thread::sleep(std::time::Duration::from_millis(300));
    slow.kill().unwrap();
    let status = slow.wait().unwrap();
    assert!(!status.success());
    assert!(!out.exists(), "a killed run left an output that looks complete");
    let done = lidar_upsampler(&[&args[..], &["--model", "nearest"]].concat());
    assert!(done.status.success(), "{}", String::from_utf8_lossy(&done.stderr));
    assert!(out.join("metadata.yaml").exists() && out.join("up_0.mcap").exists());
    assert!(!partial.exists(), "the partial bag was cleared");
    assert_eq!(on_topic(&rosbags_view(&out), "/pandar64/points").len(), 40);
}

/// The recipe for many recordings (tools/upsample-many, xargs -P) over the shared data: every bag upsampled into
/// its own output, the one folder that is no bag (DHB's .npy) reported as failed with the exit status saying so.
#[test]
fn many_recordings_are_upsampled_side_by_side_and_a_failure_is_reported() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("out");
    let script = Path::new(env!("CARGO_MANIFEST_DIR")).join("tools/upsample-many");
    let run = std::process::Command::new(&script)
        .args([data("").to_str().unwrap(), out.to_str().unwrap(), "2", "--", "--model", "nearest"])
        .env("LIDAR_UPSAMPLER", env!("CARGO_BIN_EXE_lidar_upsampler"))
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&run.stderr);
    assert_eq!(run.status.code(), Some(1), "{stderr}");
    assert!(stderr.contains("dhb-swing") && !stderr.contains("pandaset-002"), "{stderr}");
    for (name, topic, sweeps) in [
        ("pandaset-002", "/pandar64/points", 40),
        ("kitti360-3000", "/velodyne_points", 50),
        ("kitti360-3000-16", "/velodyne_points", 50),
        ("ouster-os0-8", OUSTER_TOPIC, 10),
    ] {
        let view = rosbags_view(&out.join(name));
        assert_eq!(on_topic(&view, topic).len(), sweeps, "{name}");
        assert!(!on_topic(&view, &format!("{topic}/upsampled")).is_empty(), "{name}");
    }
    assert!(!out.join("dhb-swing").exists() && !out.join("dhb-swing.partial").exists());
}

#[test]
fn the_config_files_are_short_params_files_that_the_tools_read() {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("config");
    for name in ["default.yaml", "realtime.yaml", "quality.yaml", "dhb.yaml"] {
        let path = dir.join(name);
        let params = read_params_file(&path, DEFAULT_NODE_FQN).unwrap();
        UpsamplerConfig::from_parameters(&UpsamplerConfig::default(), &params)
            .unwrap_or_else(|e| panic!("{name}: {e}"));
        // A three-line header (what it is for, what it costs, where its measurements are), then one line per
        // key, its comment beside it.
        let text = std::fs::read_to_string(&path).unwrap();
        let lines: Vec<&str> = text.lines().collect();
        assert!(lines[..3].iter().all(|l| l.starts_with("# ")) && lines[3] == "/**:", "{name}: the header");
        for line in &lines[4..] {
            assert!(!line.trim_start().starts_with('#'), "{name}: a comment line in the body: '{line}'");
            assert!(line.len() <= 120, "{name}: '{line}'");
        }
        // And the offline tool reads it.
        let mut options = BagUpsampleOptions::new("in", "out", "/points");
        options.config = Some(path);
        resolve_config(&options).unwrap();
    }
}

#[test]
fn the_node_runs_the_same_engine_with_and_without_default_yaml() {
    use lidar_upsampler::pipeline::Parameters;
    use lidar_upsampler::ros::parameters::resolve;
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("config/default.yaml");
    let with = resolve(&read_params_file(&path, DEFAULT_NODE_FQN).unwrap()).unwrap();
    let without = resolve(&Parameters::new()).unwrap();
    assert_eq!(with.engine, without.engine);
    assert_eq!(with.node, without.node);
    assert_eq!(with.declared, without.declared, "every declared parameter starts at its default");
    // The file sets something of each kind: an engine parameter, a node one, a model setting.
    let params = read_params_file(&path, DEFAULT_NODE_FQN).unwrap();
    for name in ["model", "output_reliability", "assembly.blend.neighbors"] {
        assert!(params.get(name).is_some(), "default.yaml sets {name}");
    }
}
