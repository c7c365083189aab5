//! The node on real DDS with a real, independent peer (Eclipse Cyclone DDS from PyPI, `tests/peers/dds_peer.py`):
//!
//! - the PandaSet dev bag thinned to 5 Hz, played at real time by `lidar_upsampler play` into the node (factor 2,
//!   `publish_originals`), comes out on `points_out` as a 10 Hz stream a Cyclone subscriber receives: stamps
//!   strictly increasing and at the midpoints, the input's layout, real point counts, synthetic sweeps closer
//!   (Chamfer) to the withheld real sweep than both real neighbours in most intervals and on average; end-to-end latency measured;
//! - a Cyclone publisher drives a namespaced, remapped node on sim time (`/clock` as rosgraph_msgs/Clock) with
//!   camera triggers, clouds (some malformed, counted, never fatal), and changes a parameter at runtime over the
//!   `set_parameters` service; /diagnostics and /rosout come back;
//! - a Cyclone parameter client in rmw_cyclonedds's service mapping (a request header in the payload, echoed in
//!   the reply) and one in the enhanced mapping of rmw_fastrtps list, get, describe and set the node's
//!   parameters, and the output rate follows a live `upsample_factor`.
//!
//! Network rule: every test runs in a private network namespace that has only `lo`. A test started outside one
//! re-runs itself (the same test binary, that test only) under `unshare --net`; all participants are loopback only.

mod common;

use std::collections::BTreeSet;
use std::io::{BufRead, BufReader, Read};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, ExitStatus, Stdio};
use std::time::{Duration, Instant};

use lidar_upsampler::bag::{BagReader, BagWriter, Storage};
use lidar_upsampler::cloud::{decode, Cloud, Header, PointCloud2, PointField, Time};
use lidar_upsampler::eval::percentile;
use lidar_upsampler::metrics::chamfer;
use lidar_upsampler::pipeline::{OutputKind, Parameters, Upsampler, UpsamplerConfig};
use lidar_upsampler::usage::current_mib;
use serde_json::Value;

const BIN: &str = env!("CARGO_BIN_EXE_lidar_upsampler");
const TOPIC: &str = "/pandar64/points";

fn peer_script() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/peers/dds_peer.py")
}

/// The interfaces of this process's network namespace (`/proc/self/net/dev`; `/sys/class/net` shows the
/// namespace that mounted sysfs, not ours).
fn interfaces() -> Vec<String> {
    let text = std::fs::read_to_string("/proc/self/net/dev").unwrap_or_default();
    text.lines().skip(2).filter_map(|l| l.split(':').next()).map(|s| s.trim().to_string()).collect()
}

static DDS_TESTS: std::sync::Mutex<()> = std::sync::Mutex::new(());

/// Whether the body of test `name` should run here: yes inside a private namespace with only `lo`; otherwise the
/// test re-runs itself in one (and this call asserts that the child passed, then says no).
fn in_private_netns(name: &str) -> bool {
    if interfaces() == ["lo"] {
        return true;
    }
    assert!(
        std::env::var_os("LIDAR_UPSAMPLER_NETNS").is_none(),
        "re-run under unshare but interfaces are {:?}",
        interfaces()
    );
    // One DDS test at a time: they share two cores with the fits they measure.
    let _one_at_a_time = DDS_TESTS.lock().unwrap_or_else(|e| e.into_inner());
    let exe = std::env::current_exe().expect("test binary path");
    let status = Command::new("unshare")
        .args(["--net", "sh", "-c", "ip link set lo up && exec \"$0\" \"$@\""])
        .arg(&exe)
        .args([name, "--exact", "--nocapture", "--test-threads=1"])
        .env("LIDAR_UPSAMPLER_NETNS", "1")
        .status()
        .expect("unshare runs (needs root or user namespaces)");
    assert!(status.success(), "{name} failed inside its network namespace: {status}");
    false
}

/// Children are killed on drop, so a failing test leaves nothing running.
struct Proc {
    child: Child,
    name: &'static str,
    log: PathBuf,
}

impl Proc {
    fn spawn(name: &'static str, cmd: &mut Command, dir: &Path) -> Proc {
        let log = dir.join(format!("{name}.log"));
        let err = std::fs::File::create(&log).unwrap();
        let child = cmd
            .env("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
            .env("RUST_LOG", "info,rustdds=error,ros2_client=warn")
            .stderr(err)
            .spawn()
            .unwrap_or_else(|e| panic!("{name} starts: {e}"));
        Proc { child, name, log }
    }

    fn log(&self) -> String {
        std::fs::read_to_string(&self.log).unwrap_or_default()
    }

    fn signal(&self, sig: &str) {
        Command::new("kill").args([sig, &self.child.id().to_string()]).status().unwrap();
    }

    fn wait_timeout(&mut self, limit: Duration) -> Option<ExitStatus> {
        let start = Instant::now();
        while start.elapsed() < limit {
            if let Some(s) = self.child.try_wait().unwrap() {
                return Some(s);
            }
            std::thread::sleep(Duration::from_millis(20));
        }
        None
    }

    /// SIGINT (or SIGTERM), then the exit status and how long the shutdown took.
    fn stop(&mut self, sig: &str) -> (ExitStatus, Duration) {
        let start = Instant::now();
        self.signal(sig);
        let status = self.wait_timeout(Duration::from_secs(10));
        let status = status.unwrap_or_else(|| panic!("{} did not stop on {sig}:\n{}", self.name, self.log()));
        (status, start.elapsed())
    }
}

impl Drop for Proc {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

fn python_peer(args: &[&str]) -> Command {
    let mut cmd = Command::new(common::python());
    cmd.arg(peer_script()).args(args).stdout(Stdio::piped());
    cmd
}

/// Reads the first stdout line of a peer (its `{"ready": true}`).
fn wait_ready(p: &mut Proc) -> BufReader<std::process::ChildStdout> {
    let mut out = BufReader::new(p.child.stdout.take().unwrap());
    let mut line = String::new();
    out.read_line(&mut line).unwrap();
    assert!(line.contains("ready"), "peer not ready: {line:?}\n{}", p.log());
    out
}

fn read_json(mut out: impl Read, p: &Proc) -> Value {
    let mut text = String::new();
    out.read_to_string(&mut text).unwrap();
    serde_json::from_str(text.trim()).unwrap_or_else(|e| panic!("peer JSON ({e}): {text:?}\n{}", p.log()))
}

fn stamp_of(v: &Value) -> i64 {
    v["stamp_ns"].as_i64().unwrap()
}

/// A received cloud back as a message and a Cloud (its data was saved by the peer).
fn received_cloud(meta: &Value) -> (PointCloud2, Cloud) {
    let fields = meta["fields"]
        .as_array()
        .unwrap()
        .iter()
        .map(|f| PointField {
            name: f[0].as_str().unwrap().into(),
            offset: f[1].as_u64().unwrap() as u32,
            datatype: f[2].as_u64().unwrap() as u8,
            count: f[3].as_u64().unwrap() as u32,
        })
        .collect();
    let msg = PointCloud2 {
        header: Header { stamp: Time::from_nanos(stamp_of(meta)), frame_id: meta["frame_id"].as_str().unwrap().into() },
        height: meta["height"].as_u64().unwrap() as u32,
        width: meta["width"].as_u64().unwrap() as u32,
        fields,
        is_bigendian: meta["is_bigendian"].as_bool().unwrap(),
        point_step: meta["point_step"].as_u64().unwrap() as u32,
        row_step: meta["row_step"].as_u64().unwrap() as u32,
        data: std::fs::read(meta["file"].as_str().unwrap()).unwrap(),
        is_dense: meta["is_dense"].as_bool().unwrap(),
    };
    let (cloud, _) = decode(&msg).expect("the node's output decodes");
    (msg, cloud)
}

/// Every 4th point (the same stride for every cloud, so a moved copy of a sweep keeps its points).
/// The node's closing summary line (`shutting down: key=value …`).
fn shutdown_summary(node: &Proc) -> String {
    let log = node.log();
    let line = log.lines().find(|l| l.contains("shutting down:")).unwrap_or_else(|| panic!("no summary:\n{log}"));
    line[line.find("shutting down").unwrap()..].to_string()
}

fn summary_count(summary: &str, key: &str) -> usize {
    let at = summary.find(&format!(" {key}=")).unwrap_or_else(|| panic!("{key} in {summary}")) + key.len() + 2;
    summary[at..].split(|c: char| !c.is_ascii_digit()).next().unwrap().parse().unwrap()
}

#[test]
fn dds_runs_only_on_loopback() {
    if !in_private_netns("dds_runs_only_on_loopback") {
        return;
    }
    assert_eq!(interfaces(), ["lo"]);
}

/// The synthetic sweeps the engine makes of `inputs` live (`middle` mode, no edge intervals) with the node's
/// `-p` settings, every window fitted.
fn engine_synthetic_sweeps(inputs: &[&PointCloud2], settings: &[&str]) -> Vec<Cloud> {
    let mut params = Parameters::new();
    for setting in settings {
        params.set_from_text(setting).unwrap();
    }
    let config = UpsamplerConfig::from_parameters(&UpsamplerConfig::default(), &params).unwrap();
    let mut engine = Upsampler::new(config);
    let mut out = Vec::new();
    for input in inputs {
        out.extend(engine.push_sweep(decode(input).unwrap().0).unwrap());
    }
    out.into_iter()
        .filter(|o| o.kind == OutputKind::Synthetic)
        .map(|o| std::sync::Arc::unwrap_or_clone(o.cloud))
        .collect()
}

/// The PandaSet bag thinned to 5 Hz (its even sweeps) at `path`, with every message of `also` (e.g. `/tf`).
fn pandaset_at_5hz(source: &BagReader, path: &Path, also: &[&str]) {
    let mut writer = BagWriter::create(path, Storage::Mcap).unwrap();
    for topic in std::iter::once(&TOPIC).chain(also) {
        writer.add_topic_like(source.topic(topic).unwrap()).unwrap();
    }
    for (i, m) in source.messages(&[TOPIC]).unwrap().enumerate() {
        let m = m.unwrap();
        if i % 2 == 0 {
            writer.write(TOPIC, m.log_time_ns, &m.data).unwrap();
        }
    }
    for topic in also {
        for m in source.messages(&[topic]).unwrap() {
            let m = m.unwrap();
            writer.write(topic, m.log_time_ns, &m.data).unwrap();
        }
    }
    writer.finish().unwrap();
}

/// `play BAG --topics … --clock` after 5 s, at the recording's own rate, waited for. A busy machine may make
/// the node skip windows (counted); the DDS tests check every sweep that was published, whatever their number.
fn play_in_real_time(bag: &Path, topics: &[&str], dir: &Path) {
    let mut args = vec!["play", bag.to_str().unwrap(), "--topics"];
    args.extend(topics);
    args.extend(["--clock", "--delay", "5"]);
    let mut play = Proc::spawn("play", Command::new(BIN).args(&args), dir);
    let played = play.wait_timeout(Duration::from_secs(30)).expect("play finishes");
    assert!(played.success(), "play failed:\n{}", play.log());
}

#[test]
fn dds_pandaset_replay_doubles_the_rate() {
    if !in_private_netns("dds_pandaset_replay_doubles_the_rate") {
        return;
    }
    assert_eq!(interfaces(), ["lo"], "only loopback");
    let dir = tempfile::tempdir().unwrap();
    let dir = dir.path();

    // The 10 Hz recording, and a 5 Hz bag of its even sweeps.
    let source = BagReader::open(common::data("pandaset-002")).unwrap();
    let all = common::point_clouds(common::data("pandaset-002"), TOPIC);
    let bag5 = dir.join("pandaset-5hz");
    pandaset_at_5hz(&source, &bag5, &[]);
    let inputs: Vec<&PointCloud2> = all.iter().step_by(2).collect();
    let input_stamps: Vec<i64> = inputs.iter().map(|m| m.header.stamp.as_nanos()).collect();

    let save = dir.join("received");
    std::fs::create_dir(&save).unwrap();
    let save_arg = save.to_str().unwrap();
    let mut listener = Proc::spawn(
        "listener",
        &mut python_peer(&[
            "listen",
            "--clouds",
            "/points_out",
            "--meta-only",
            TOPIC,
            "--save-dir",
            save_arg,
            "--diagnostics",
            "--duration",
            "60",
            "--idle",
            "3",
        ]),
        dir,
    );
    let out = wait_ready(&mut listener);
    let settings = [
        "publish_originals:=true",
        "upsample_factor:=2",
        "model:=rigid",
        "ego_motion.icp.voxel:=1.0",
        "ego_motion.icp.max_iterations:=12",
        "ego_motion.icp.coarse_iterations:=4",
    ];
    let mut node_args = vec!["node".to_string(), "--ros-args".into(), "-r".into(), format!("points_in:={TOPIC}")];
    for setting in settings.iter().chain(&["use_sim_time:=true"]) {
        node_args.extend(["-p".to_string(), setting.to_string()]);
    }
    let mut node = Proc::spawn("node", Command::new(BIN).args(&node_args), dir);
    play_in_real_time(&bag5, &[TOPIC], dir);
    let result = read_json(out, &listener);
    let (status, took) = node.stop("-INT");
    assert!(status.success(), "node exit {status}:\n{}", node.log());
    assert!(took < Duration::from_secs(3), "SIGINT shutdown took {took:?}");

    if let Some(d) = result["diagnostics"].as_array().and_then(|d| d.last()) {
        eprintln!("last diagnostics: {}", d["status"][0]["values"]);
    }
    let received = result["clouds"]["/points_out"].as_array().unwrap();
    let seen_inputs = result["clouds"][TOPIC].as_array().unwrap();
    eprintln!(
        "peer received {} of {} inputs, {} outputs",
        seen_inputs.len(),
        inputs.len(),
        result["clouds"]["/points_out"].as_array().unwrap().len()
    );
    assert!(!received.is_empty(), "nothing on /points_out; node log:\n{}", node.log());
    let stamps: Vec<i64> = received.iter().map(stamp_of).collect();
    assert!(stamps.windows(2).all(|w| w[0] < w[1]), "stamps strictly increasing: {stamps:?}");

    // Originals are the input stamps; everything else is synthetic and lies at an interval's midpoint.
    let (originals, synthetic): (Vec<&Value>, Vec<&Value>) =
        received.iter().partition(|m| input_stamps.contains(&stamp_of(m)));
    assert!(originals.len() >= input_stamps.len() - 2, "originals {} of {}", originals.len(), input_stamps.len());
    // Live middle mode leaves the first and last interval empty; every other interval gets its sweep unless its
    // window was skipped because a fit could not keep up (counted). Under CI load a few may be.
    let fillable = input_stamps.len() - 3;
    let diags = result["diagnostics"].as_array().unwrap();
    let last = &diags.last().expect("diagnostics arrived")["status"][0]["values"];
    // The node's closing summary (diagnostics stop with the bag's clock).
    let summary = shutdown_summary(&node);
    let count = |key: &str| summary_count(&summary, key);
    eprintln!("{summary}");
    assert_eq!(count("synthetic_published"), synthetic.len(), "every synthetic sweep published was received");
    assert_eq!(count("malformed_inputs"), 0);
    assert_eq!(
        synthetic.len() + count("windows_skipped"),
        fillable,
        "every interval filled or its window counted as skipped"
    );
    assert!(!synthetic.is_empty(), "the node fitted no window: {summary}");
    // The engine run in this process over the same inputs with the same settings, nothing skipped: what the node
    // publishes for an interval is this sweep (up to ICP's start guess, which a skipped window changes).
    let engine_sweeps = engine_synthetic_sweeps(&inputs, &settings);
    let first = &inputs[0];
    let mut scores = Vec::new();
    let mut latencies = Vec::new();
    let mut behind = Vec::new();
    for s in &synthetic {
        let t = stamp_of(s);
        let k = input_stamps.iter().position(|&x| x > t).expect("inside the recording");
        let (a, b) = (input_stamps[k - 1], input_stamps[k]);
        assert!((t - (a + b) / 2).abs() <= 1, "synthetic {t} at the midpoint of ({a}, {b})");
        // Layout and frame as the input.
        assert_eq!(s["frame_id"], first.header.frame_id.as_str());
        assert_eq!(s["point_step"].as_u64().unwrap() as u32, first.point_step);
        assert_eq!(s["is_bigendian"].as_bool().unwrap(), first.is_bigendian);
        let fields: Vec<(String, u32, u8, u32)> = s["fields"]
            .as_array()
            .unwrap()
            .iter()
            .map(|f| {
                (
                    f[0].as_str().unwrap().into(),
                    f[1].as_u64().unwrap() as u32,
                    f[2].as_u64().unwrap() as u8,
                    f[3].as_u64().unwrap() as u32,
                )
            })
            .collect();
        let want: Vec<(String, u32, u8, u32)> =
            first.fields.iter().map(|f| (f.name.clone(), f.offset, f.datatype, f.count)).collect();
        assert_eq!(fields, want, "field layout");
        let (_, cloud) = received_cloud(s);
        let (ca, cb) = (decode(inputs[k - 1]).unwrap().0, decode(inputs[k]).unwrap().0);
        let n = cloud.len() as f64;
        let neighbours = (ca.len() + cb.len()) as f64 / 2.0;
        assert!(n > 0.5 * neighbours && n < 1.5 * neighbours, "{n} points vs neighbours' {neighbours}");
        let engine = engine_sweeps.iter().find(|c| c.stamp.as_nanos() == t).expect("the engine filled this interval");
        let from_engine = chamfer(&cloud.xyz, &engine.xyz);
        assert!(from_engine < 1e-3, "the node's sweep at {t} is {from_engine} m² from the engine's");
        // Latency, from the DDS writers' source timestamps (same host clock; delivery adds ~1 ms): publish of
        // the synthetic sweep − publish of the input that completed its window (the sweep after b, in middle
        // mode); and how late it was published behind its place in played time (− publish of a − (t − a) / rate).
        let in_at =
            |stamp: i64| seen_inputs.iter().find(|m| stamp_of(m) == stamp).map(|m| m["source_ts_ns"].as_i64().unwrap());
        let out_ts = s["source_ts_ns"].as_i64().unwrap();
        if let (Some(c), Some(ia)) = (input_stamps.get(k + 1).and_then(|&c| in_at(c)), in_at(a)) {
            latencies.push((out_ts - c) as f64 * 1e-6);
            behind.push((out_ts - ia) as f64 * 1e-6 - (t - a) as f64 * 1e-6);
        }
    }
    // Accuracy, on every fillable interval (the engine's sweeps, so the figure does not depend on which windows
    // a busy machine skipped): the withheld real sweep at each stamp is the odd sweep between its inputs.
    assert_eq!(engine_sweeps.len(), fillable);
    for sweep in &engine_sweeps {
        let t = sweep.stamp.as_nanos();
        let k = input_stamps.iter().position(|&x| x > t).expect("inside the recording");
        let (ca, cb) = (decode(inputs[k - 1]).unwrap().0, decode(inputs[k]).unwrap().0);
        let truth = decode(&all[2 * (k - 1) + 1]).unwrap().0;
        // Every point: a strided subset of a ring-ordered cloud measures which rings the stride happened to pick.
        scores.push((
            chamfer(&sweep.xyz, &truth.xyz) as f64,
            chamfer(&ca.xyz, &truth.xyz) as f64,
            chamfer(&cb.xyz, &truth.xyz) as f64,
        ));
    }
    let wins = scores.iter().filter(|(s, a, b)| s < a && s < b).count();
    let mean = |f: fn(&(f64, f64, f64)) -> f64| scores.iter().map(f).sum::<f64>() / scores.len() as f64;
    let (ms, ma, mb) = (mean(|x| x.0), mean(|x| x.1), mean(|x| x.2));
    let mmin = mean(|x| x.1.min(x.2));
    eprintln!("chamfer (m²): synthetic {ms:.4}, previous {ma:.4}, next {mb:.4}, best neighbour {mmin:.4}; synthetic wins {wins}/{}", scores.len());
    for (i, s) in scores.iter().enumerate() {
        eprintln!("  interval {i}: synthetic {:.4} previous {:.4} next {:.4}", s.0, s.1, s.2);
    }
    if !latencies.is_empty() {
        let (p50, max) = (percentile(&latencies, 0.5), percentile(&latencies, 1.0));
        let (b50, bmax) = (percentile(&behind, 0.5), percentile(&behind, 1.0));
        eprintln!("latency (completing input published → synthetic published): p50 {p50:.1} ms, max {max:.1} ms");
        eprintln!("end to end (synthetic published − its place in played time): p50 {b50:.1} ms, max {bmax:.1} ms");
    }
    // Rigid ego-motion with the blend (src/model/assembly/blend.rs): closer than either real neighbour in most intervals
    // and on average.
    assert!(2 * wins > scores.len(), "synthetic closer than both neighbours in only {wins}/{}", scores.len());
    assert!(ms < ma && ms < mb, "on average synthetic {ms} vs neighbours {ma}, {mb}");

    // /diagnostics at 1 Hz of bag time (play --clock drives the node's sim time), with the engine's numbers.
    assert!(diags.len() >= 3, "diagnostics: {}", diags.len());
    let (bag_start, bag_end) = (input_stamps[0], *input_stamps.last().unwrap());
    assert!(
        diags.iter().all(|d| stamp_of(d) >= bag_start && stamp_of(d) <= bag_end + 1_000_000_000),
        "diagnostics stamped with bag time"
    );
    let lag: f64 = last["output_lag_s"].as_str().unwrap().parse().unwrap();
    assert!(lag.abs() < 2.0, "output lag on sim time: {lag} s");
    for key in [
        "fit_time_ms",
        "final_loss",
        "window_state",
        "queue_depth",
        "windows_skipped",
        "malformed_inputs",
        "output_lag_s",
    ] {
        assert!(last.get(key).is_some(), "diagnostics key {key}: {last}");
    }
    assert_eq!(last["malformed_inputs"], "0");
}

/// The real-time config on real DDS: the full 10 Hz bag played at real time into the node with `config/realtime.yaml`
/// (NeuroGauss4D-PCI, warm start, best-effort output). Every window is fitted or counted as skipped, and the count
/// is printed (how many a machine fits in time is a speed figure: docs/performance.md).
/// A second subscriber of `points_out` hangs (SIGSTOP) as soon as the sweeps flow; the node must go on serving
/// the live one, and its memory must stay inside the 500 MiB budget while it publishes ~70 clouds of 2 MB (the
/// best-effort writer keeps `output_qos_depth` of them; a reliable rustdds writer with a stalled reliable reader
/// keeps every one: docs/ros-interface.md, "Memory and the output QoS").
#[test]
fn dds_realtime_config_at_full_rate_with_a_stalled_reader() {
    if !in_private_netns("dds_realtime_config_at_full_rate_with_a_stalled_reader") {
        return;
    }
    assert_eq!(interfaces(), ["lo"], "only loopback");
    let dir = tempfile::tempdir().unwrap();
    let dir = dir.path();
    let bag = common::data("pandaset-002");
    let sweeps = BagReader::open(&bag).unwrap().topic(TOPIC).unwrap().message_count as usize;

    let listen = |name: &'static str| {
        let args = [
            "listen",
            "--meta-only",
            "/points_out",
            "--best-effort",
            "--diagnostics",
            "--duration",
            "60",
            "--idle",
            "3",
        ];
        let mut p = Proc::spawn(name, &mut python_peer(&args), dir);
        let out = wait_ready(&mut p);
        (p, out)
    };
    let (listener, out) = listen("listener");
    let (stalled, _stalled_out) = listen("stalled");
    let config = Path::new(env!("CARGO_MANIFEST_DIR")).join("config/realtime.yaml");
    let node_args = ["node", "--ros-args", "-r", &format!("points_in:={TOPIC}"), "--params-file"];
    let mut node = Proc::spawn(
        "node",
        Command::new(BIN).args(node_args).args([config.to_str().unwrap(), "-p", "use_sim_time:=true"]),
        dir,
    );
    let mut play = Proc::spawn(
        "play",
        Command::new(BIN).args(["play", bag.to_str().unwrap(), "--topics", TOPIC, "--clock", "--delay", "5"]),
        dir,
    );
    // The node's memory every 100 ms while the bag plays (from the first sweep on, ~4 s).
    let (pid, start) = (node.child.id(), Instant::now());
    let mut rss = Vec::new();
    while play.child.try_wait().unwrap().is_none() {
        assert!(start.elapsed() < Duration::from_secs(40), "play did not finish:\n{}", play.log());
        if start.elapsed() > Duration::from_millis(5200) {
            if rss.is_empty() {
                stalled.signal("-STOP");
            }
            rss.push(current_mib(pid).unwrap_or(0.0));
        }
        std::thread::sleep(Duration::from_millis(100));
    }
    let result = read_json(out, &listener);
    let (status, _) = node.stop("-INT");
    stalled.signal("-CONT");
    assert!(status.success(), "node exit {status}:\n{}", node.log());
    let summary = shutdown_summary(&node);
    eprintln!("{summary}");
    let count = |key: &str| summary_count(&summary, key);
    let received = result["clouds"]["/points_out"].as_array().unwrap().len();
    let (half, peak) = (rss[rss.len() / 2], rss.iter().cloned().fold(0.0, f64::max));
    eprintln!(
        "node RSS over the bag: {:.1} → {half:.1} (half way) → peak {peak:.1} MiB; live reader got {received}",
        rss[0]
    );
    // The node's own latency figures (sweep received → its synthetic sweep published), from /diagnostics.
    let latency: Vec<f64> = result["diagnostics"]
        .as_array()
        .unwrap()
        .iter()
        .filter_map(|d| d["status"][0]["values"]["latency_ms"].as_str().and_then(|v| v.parse().ok()))
        .collect();
    if !latency.is_empty() {
        let (p50, max) = (percentile(&latency, 0.5), percentile(&latency, 1.0));
        eprintln!("node latency (received → published, /diagnostics at 1 Hz): p50 {p50:.1} ms, max {max:.1} ms");
    }

    // Latest mode, live: the first two intervals stay empty, every later one is a window fitted or skipped.
    // What is asserted is bookkeeping, which holds however loaded the machine is; how many windows a busy machine
    // fits in time is a speed figure (`bench`, docs/performance.md).
    assert_eq!(count("clouds_received"), sweeps, "every sweep arrived");
    assert_eq!(count("malformed_inputs"), 0);
    assert_eq!(count("sweeps_in") + count("queue_dropped"), sweeps, "every sweep reached the engine or was counted");
    // A run of n sweeps between window resets (a queue drop can open a gap) forms n − 3 windows.
    let windows = count("windows_fitted") + count("windows_skipped");
    let (n, resets) = (count("sweeps_in"), count("window_resets"));
    assert!(windows + 3 <= n && windows + 3 * (resets + 1) >= n, "every window fitted or counted: {summary}");
    assert_eq!(count("synthetic_published"), count("windows_fitted"), "one synthetic sweep per fitted window");
    assert!(count("windows_fitted") >= 1, "the node fits while a reader hangs: {summary}");
    // Best effort on loopback: the live reader gets nearly everything published.
    let published = count("synthetic_published") + count("originals_published");
    assert!(received * 10 >= published * 9, "live reader got {received} of {published}");
    assert!(peak < 500.0, "node RSS {peak:.1} MiB");
}

#[test]
fn dds_cyclone_peer_drives_a_namespaced_node_on_sim_time() {
    if !in_private_netns("dds_cyclone_peer_drives_a_namespaced_node_on_sim_time") {
        return;
    }
    assert_eq!(interfaces(), ["lo"], "only loopback");
    let dir = tempfile::tempdir().unwrap();
    let dir = dir.path();
    let params = dir.join("params.yaml");
    std::fs::write(&params, "/**:\n  ros__parameters:\n    publish_originals: false\n    max_gap_s: 0.5\nup:\n  ros__parameters:\n    model: nearest\n").unwrap();
    let mut node = Proc::spawn(
        "node",
        Command::new(BIN).args([
            "node",
            "--ros-args",
            "-r",
            "__ns:=/robot",
            "-r",
            "__node:=up",
            "-r",
            "points_in:=/cloud_in",
            "--params-file",
            params.to_str().unwrap(),
            "-p",
            "trigger_topic:=/camera/image_raw",
            "-p",
            "trigger_type:=Image",
            "-p",
            "use_sim_time:=true",
        ]),
        dir,
    );
    let sim0: i64 = 1_000_000_000_000;
    let mut peer = Proc::spawn(
        "scenario",
        &mut python_peer(&[
            "scenario",
            "--node",
            "/robot/up",
            "--points-in",
            "/cloud_in",
            "--points-out",
            "/robot/points_out",
            "--trigger",
            "/camera/image_raw",
            "--sweeps",
            "14",
            "--sim-start-ns",
            &sim0.to_string(),
        ]),
        dir,
    );
    let out = peer.child.stdout.take().unwrap();
    let result = read_json(out, &peer);
    assert!(result.get("error").is_none(), "{result}\nnode log:\n{}", node.log());
    let (status, took) = node.stop("-TERM");
    assert!(status.success(), "node exit {status}:\n{}", node.log());
    assert!(took < Duration::from_secs(3), "SIGTERM shutdown took {took:?}");

    // Runtime parameters (from a participant of their own): a live one applies; read-only ones, values out of
    // range and values of the wrong type are refused.
    let p = &result["params"];
    assert_eq!(p["publish_originals"][0]["successful"], true, "{p}");
    for refused in ["model", "upsample_factor_bad", "output_rate_hz_bad", "upsample_factor_type", "trigger_span_s"] {
        assert_eq!(p[refused][0]["successful"], false, "{refused}: {p}");
    }
    assert!(p["output_rate_hz_bad"][0]["reason"].as_str().unwrap().contains("output_rate_hz"), "{p}");

    let sweeps: Vec<i64> = result["sweeps"].as_array().unwrap().iter().map(|v| v.as_i64().unwrap()).collect();
    let triggers: Vec<i64> = result["triggers"].as_array().unwrap().iter().map(|v| v.as_i64().unwrap()).collect();
    let received = result["clouds"]["/robot/points_out"].as_array().unwrap();
    let stamps: Vec<i64> = received.iter().map(stamp_of).collect();
    assert!(stamps.windows(2).all(|w| w[0] < w[1]), "strictly increasing");
    // Trigger mode: one cloud per trigger stamp inside each filled interval [s1, s2) … [s(n-3), s(n-2)).
    let n = sweeps.len();
    let want: BTreeSet<i64> = triggers.iter().copied().filter(|&t| t >= sweeps[1] && t < sweeps[n - 2]).collect();
    let synthetic: BTreeSet<i64> = stamps.iter().copied().filter(|s| !sweeps.contains(s)).collect();
    assert_eq!(synthetic, want, "synthetic stamps are the trigger stamps inside the filled intervals");
    // Only well-formed sweeps go out: the layout and size of the real ones (2000 points of x y z intensity).
    assert!(received.iter().all(|m| m["frame_id"] == "lidar"
        && m["point_step"] == 16
        && m["width"].as_u64().unwrap() * m["height"].as_u64().unwrap() == 2000
        && m["data_len"] == 32_000));
    // publish_originals switched on at runtime: real sweeps appear, only after the switch.
    let on_at = p["originals_on_at_ns"].as_i64().unwrap();
    let originals: Vec<i64> = stamps.iter().copied().filter(|s| sweeps.contains(s)).collect();
    assert!(originals.len() >= 2, "originals after the switch: {originals:?}");
    assert!(
        originals.iter().all(|&s| s >= on_at - 400_000_000),
        "originals {originals:?} before the switch at {on_at}"
    );

    // Diagnostics on sim time, about one per simulated second, malformed inputs counted.
    let diags = result["diagnostics"].as_array().unwrap();
    assert!(diags.len() >= 2, "diagnostics: {diags:?}");
    let sim_end = result["sim_end_ns"].as_i64().unwrap();
    let dstamps: Vec<i64> = diags.iter().map(stamp_of).collect();
    assert!(dstamps.iter().all(|&s| s >= sim0 && s <= sim_end), "diagnostics stamped with sim time: {dstamps:?}");
    assert!(dstamps.windows(2).all(|w| w[1] - w[0] >= 900_000_000), "1 Hz on the sim clock: {dstamps:?}");
    let counter = |key: &str| -> u64 {
        diags
            .iter()
            .filter_map(|d| d["status"][0]["values"][key].as_str().map(|v| v.parse::<u64>().unwrap()))
            .max()
            .unwrap_or(0)
    };
    let malformed = counter("malformed_inputs");
    let absurd = &result["absurd_triggers"];
    let sent = result["malformed_sent"].as_u64().unwrap() + absurd["malformed_triggers"].as_u64().unwrap();
    assert_eq!(malformed, sent, "malformed inputs counted");
    // Every rejection counted by kind: each codec error, undecodable samples, empty and all-NaN clouds, and
    // the triggers from no sane clock (an hour ahead, 2038: out of span; nanosec ≥ 10⁹: malformed).
    for (kind, n) in result["malformed_kinds"].as_object().unwrap() {
        let key = if kind == "empty" { "empty_dropped".to_string() } else { format!("malformed_{kind}") };
        assert_eq!(counter(&key), n.as_u64().unwrap(), "{key}");
    }
    for (key, n) in absurd.as_object().unwrap() {
        assert_eq!(counter(key), n.as_u64().unwrap(), "{key}");
    }
    eprintln!(
        "scenario: {} sweeps, {} triggers → {} synthetic + {} originals out; {} diagnostics; {malformed}/{sent} malformed counted; params {p}",
        sweeps.len(),
        triggers.len(),
        synthetic.len(),
        originals.len(),
        diags.len()
    );
    // rosout carries the node's warnings under its name.
    let rosout = result["rosout"].as_array().unwrap();
    assert!(
        rosout.iter().any(|l| l["name"] == "robot.up" && l["msg"].as_str().unwrap().contains("malformed")),
        "rosout: {rosout:?}"
    );
}

/// A float32 `[N, 3]` `.npy` (as `eval --save-sweeps` writes them).
fn read_npy_xyz(path: &Path) -> Vec<[f32; 3]> {
    let bytes = std::fs::read(path).unwrap();
    assert_eq!(&bytes[..6], b"\x93NUMPY");
    let header_len = u16::from_le_bytes([bytes[8], bytes[9]]) as usize;
    let header = std::str::from_utf8(&bytes[10..10 + header_len]).unwrap();
    assert!(header.contains("'<f4'") && header.contains("False"), "{header}");
    bytes[10 + header_len..]
        .chunks_exact(12)
        .map(|c| std::array::from_fn(|k| f32::from_le_bytes(c[4 * k..4 * k + 4].try_into().unwrap())))
        .collect()
}

/// The node takes the sensor's pose from `/tf` (`odom_frame`) and publishes the very sweeps the replay
/// protocol scores. The PandaSet bag thinned to 5 Hz is played with its `/tf` (world → pandar64 at every sweep)
/// into the node with `config/default.yaml`; `eval --protocol replay --factor 2` runs the same engine over the
/// 10 Hz bag and saves the sweeps it scores. Every synthetic sweep the Cyclone subscriber receives must be the
/// replay's sweep at that stamp, point for point, every window must have been fitted with the `/tf` poses, and
/// the received sweeps, scored against the withheld real ones, must give the replay's per-interval Chamfer.
#[test]
fn dds_node_with_tf_poses_publishes_the_replay_sweeps() {
    if !in_private_netns("dds_node_with_tf_poses_publishes_the_replay_sweeps") {
        return;
    }
    assert_eq!(interfaces(), ["lo"], "only loopback");
    let dir = tempfile::tempdir().unwrap();
    let dir = dir.path();
    let source_path = common::data("pandaset-002");
    let source = BagReader::open(&source_path).unwrap();
    let all = common::point_clouds(common::data("pandaset-002"), TOPIC);
    let bag5 = dir.join("pandaset-5hz-tf");
    pandaset_at_5hz(&source, &bag5, &["/tf"]);
    let input_stamps: Vec<i64> = all.iter().step_by(2).map(|m| m.header.stamp.as_nanos()).collect();

    // The replay protocol's sweeps.
    let replay_dir = dir.join("replay");
    let replay_json = dir.join("replay.json");
    let eval = Command::new(BIN)
        .args(["eval", "--bag", source_path.to_str().unwrap(), "--topic", TOPIC, "--protocol", "replay"])
        .args(["--factor", "2", "--config", "config/default.yaml"])
        .args(["--save-sweeps", replay_dir.to_str().unwrap(), "--json", replay_json.to_str().unwrap()])
        .output()
        .unwrap();
    assert!(eval.status.success(), "eval: {}", String::from_utf8_lossy(&eval.stderr));
    let report: Value = serde_json::from_str(&std::fs::read_to_string(&replay_json).unwrap()).unwrap();
    assert!(report["input_poses"].as_u64().unwrap() > 0, "the replay used the bag's /tf");

    let save = dir.join("received");
    std::fs::create_dir(&save).unwrap();
    let mut listener = Proc::spawn(
        "listener",
        &mut python_peer(&[
            "listen",
            "--clouds",
            "/points_out",
            "--save-dir",
            save.to_str().unwrap(),
            "--duration",
            "60",
            "--idle",
            "3",
        ]),
        dir,
    );
    let out = wait_ready(&mut listener);
    let params = std::fs::canonicalize("config/default.yaml").unwrap();
    let mut node = Proc::spawn(
        "node",
        Command::new(BIN).args([
            "node",
            "--ros-args",
            "--params-file",
            params.to_str().unwrap(),
            "-r",
            &format!("points_in:={TOPIC}"),
            "-p",
            "odom_frame:=world",
            "-p",
            "publish_originals:=false",
            "-p",
            "use_sim_time:=true",
        ]),
        dir,
    );
    play_in_real_time(&bag5, &[TOPIC, "/tf"], dir);
    let result = read_json(out, &listener);
    let (status, _) = node.stop("-INT");
    assert!(status.success(), "node exit {status}:\n{}", node.log());
    let summary = shutdown_summary(&node);
    eprintln!("{summary}");
    let count = |key: &str| summary_count(&summary, key);
    assert!(count("windows_fitted") > 0, "{summary}");
    assert_eq!(count("windows_with_tf_poses"), count("windows_fitted"), "every window fitted with the /tf poses");

    let received = result["clouds"]["/points_out"].as_array().unwrap();
    let fillable = input_stamps.len() - 3;
    let published = count("synthetic_published");
    assert_eq!(published + count("windows_skipped"), fillable, "every interval filled or counted as skipped");
    // A 2 MB cloud is a burst of UDP fragments: on a busy machine one may be lost on the way; what arrives is
    // checked sweep by sweep.
    assert!(received.len() * 10 >= published * 9, "received {} of {published}", received.len());
    assert!(published >= 1, "no interval filled: {summary}");
    let per_interval = report["per_interval"].as_array().unwrap();
    for s in received {
        let t = stamp_of(s);
        let scored = per_interval
            .iter()
            .find(|p| (p["stamp_ns"].as_i64().unwrap() - t).abs() < 1_000_000)
            .unwrap_or_else(|| panic!("the replay scored no sweep at {t}"));
        let index = scored["truth_index"].as_u64().unwrap();
        let replayed = read_npy_xyz(&replay_dir.join(format!("synthetic_{index}.npy")));
        let (_, cloud) = received_cloud(s);
        assert_eq!(cloud.len(), replayed.len(), "sweep {index}: point count");
        let worst = cloud
            .xyz
            .iter()
            .zip(&replayed)
            .map(|(a, b)| (0..3).map(|k| (a[k] - b[k]).abs()).fold(0.0f32, f32::max))
            .fold(0.0f32, f32::max);
        assert!(worst < 1e-4, "sweep {index}: the node's sweep differs from the replay's by {worst} m");
        // Scored as the replay scores it: the same Chamfer against the withheld real sweep.
        let truth = decode(&all[index as usize]).unwrap().0;
        let cd = chamfer(&cloud.xyz, &truth.xyz) as f64;
        let theirs = scored["cd"].as_f64().unwrap();
        assert!((cd - theirs).abs() <= 1e-3 * theirs, "sweep {index}: CD {cd} against the replay's {theirs}");
    }
}

/// A fit that panics does not take the node down. With the test hook
/// (`LIDAR_UPSAMPLER_FAULT_INJECTION=panic_every_nth_fit:3`, src/ros/fault_injection.rs) every third fit
/// panics while the 5 Hz PandaSet bag plays: each panic is counted as a failed fit and reported (`/diagnostics`
/// WARN "… fits failed since the last report (… the model panicked: …)", ERROR while the last job failed), the
/// windows after it are fitted and published, no real sweep is lost, and the node exits 0 on SIGINT.
#[test]
fn dds_a_panicking_fit_is_contained_and_the_node_serves_on() {
    if !in_private_netns("dds_a_panicking_fit_is_contained_and_the_node_serves_on") {
        return;
    }
    assert_eq!(interfaces(), ["lo"], "only loopback");
    let dir = tempfile::tempdir().unwrap();
    let dir = dir.path();
    let source = BagReader::open(common::data("pandaset-002")).unwrap();
    let bag5 = dir.join("pandaset-5hz");
    pandaset_at_5hz(&source, &bag5, &[]);
    let mut listener = Proc::spawn(
        "listener",
        &mut python_peer(&["listen", "--meta-only", "/points_out", "--diagnostics", "--duration", "60", "--idle", "3"]),
        dir,
    );
    let out = wait_ready(&mut listener);
    let mut node = Proc::spawn(
        "node",
        Command::new(BIN)
            .args(["node", "--ros-args", "-r", &format!("points_in:={TOPIC}"), "-p", "model:=nearest"])
            .args(["-p", "publish_originals:=true", "-p", "use_sim_time:=true"])
            .env("LIDAR_UPSAMPLER_FAULT_INJECTION", "panic_every_nth_fit:3"),
        dir,
    );
    play_in_real_time(&bag5, &[TOPIC], dir);
    let result = read_json(out, &listener);
    let (status, _) = node.stop("-INT");
    assert!(status.success(), "node exit {status}:\n{}", node.log());
    let summary = shutdown_summary(&node);
    eprintln!("{summary}");
    let count = |key: &str| summary_count(&summary, key);
    let (fitted, failed, skipped) = (count("windows_fitted"), count("fits_failed"), count("windows_skipped"));
    // Every third fit attempted panics: attempts = fitted + failed, failed = attempts / 3.
    assert!(failed >= 1, "no fit panicked: {summary}");
    assert_eq!(failed, (fitted + failed) / 3, "{summary}");
    assert!(fitted >= 2, "the node went on fitting after a panic: {summary}");
    // A run of n sweeps between window resets forms n − 3 windows (a queue drop on a busy machine can reset).
    let (windows, n, resets) = (fitted + failed + skipped, count("sweeps_in"), count("window_resets"));
    assert!(windows + 3 <= n && windows + 3 * (resets + 1) >= n, "every window attempted or counted: {summary}");
    assert_eq!(count("synthetic_published"), fitted, "one sweep per fitted window");
    // Every real sweep goes out but the newest, which waits for the interval after it (and, when the last job
    // failed, the one its failure carried over to the next call). Before the fix each failed fit lost one.
    let held = count("sweeps_in") - count("originals_published");
    assert!((1..=2).contains(&held), "no real sweep lost to a panic: {summary}");
    let diags = result["diagnostics"].as_array().unwrap();
    assert!(
        diags.iter().any(|d| d["status"][0]["level"].as_u64().unwrap() >= 1
            && d["status"][0]["message"].as_str().unwrap().contains("the model panicked: fault injection")),
        "diagnostics report the panic: {diags:?}"
    );
    let received = result["clouds"]["/points_out"].as_array().unwrap().len();
    let published = count("synthetic_published") + count("originals_published");
    assert!(received * 10 >= published * 9, "received {received} of {published}");
    assert!(node.log().contains("panicked"), "the panic is logged:\n{}", node.log());
}

/// The node's closing summary line for one of its `inputs`.
fn input_summary(node: &Proc, input: &str) -> String {
    let log = node.log();
    let needle = format!("shutting down: input={input} ");
    let line = log.lines().find(|l| l.contains(&needle)).unwrap_or_else(|| panic!("no summary for {input}:\n{log}"));
    line[line.find("shutting down").unwrap()..].to_string()
}

/// Several LiDARs in one node (`inputs`): the PandaSet and KITTI-360 bags played at once, each on its own topic,
/// into a node with the default (rigid) configuration, whose fits are far slower than two 10 Hz inputs need.
/// Each input's sweeps come out on `<input>/upsampled`, in that input's frame and between its own sweeps (nothing
/// crosses over); `/diagnostics` reports each input; and neither input is starved: the worker takes them in turn.
#[test]
fn dds_two_inputs_share_the_worker_in_turn() {
    if !in_private_netns("dds_two_inputs_share_the_worker_in_turn") {
        return;
    }
    assert_eq!(interfaces(), ["lo"], "only loopback");
    let dir = tempfile::tempdir().unwrap();
    let dir = dir.path();
    const KITTI: &str = "/velodyne_points";
    let bags = [(common::data("pandaset-002"), TOPIC), (common::data("kitti360-3000"), KITTI)];
    // Each input's sweep stamps and frame.
    let sweeps: Vec<(Vec<i64>, String)> = bags
        .iter()
        .map(|(bag, topic)| {
            let reader = BagReader::open(bag).unwrap();
            let clouds: Vec<PointCloud2> =
                reader.messages(&[topic]).unwrap().map(|m| m.unwrap().point_cloud2().unwrap()).collect();
            (clouds.iter().map(|c| c.header.stamp.as_nanos()).collect(), clouds[0].header.frame_id.clone())
        })
        .collect();
    let outputs: Vec<String> = bags.iter().map(|(_, t)| format!("{t}/upsampled")).collect();

    let mut listener_args = vec!["listen", "--clouds"];
    listener_args.extend(outputs.iter().map(String::as_str));
    listener_args.extend(["--diagnostics", "--duration", "60", "--idle", "3"]);
    let mut listener = Proc::spawn("listener", &mut python_peer(&listener_args), dir);
    let out = wait_ready(&mut listener);
    let inputs = format!("inputs:=[{TOPIC}, {KITTI}]");
    let mut node = Proc::spawn("node", Command::new(BIN).args(["node", "--ros-args", "-p", &inputs]), dir);
    // Both bags at once, at their own rate.
    let mut players: Vec<Proc> = bags
        .iter()
        .map(|(bag, topic)| {
            let args = ["play", bag.to_str().unwrap(), "--topics", topic, "--delay", "5"];
            Proc::spawn(if *topic == TOPIC { "play-pandaset" } else { "play-kitti" }, Command::new(BIN).args(args), dir)
        })
        .collect();
    for play in &mut players {
        let played = play.wait_timeout(Duration::from_secs(40)).expect("play finishes");
        assert!(played.success(), "play failed:\n{}", play.log());
    }
    let result = read_json(out, &listener);
    let (status, _) = node.stop("-INT");
    assert!(status.success(), "node exit {status}:\n{}", node.log());

    let mut fitted = Vec::new();
    for (((_, topic), (stamps, frame)), output) in bags.iter().zip(&sweeps).zip(&outputs) {
        let received = result["clouds"][output.as_str()].as_array().unwrap();
        assert!(!received.is_empty(), "nothing on {output}; node log:\n{}", node.log());
        let got: Vec<i64> = received.iter().map(stamp_of).collect();
        assert!(got.windows(2).all(|w| w[0] < w[1]), "{output}: stamps strictly increasing");
        for (meta, stamp) in received.iter().zip(&got) {
            assert_eq!(meta["frame_id"], frame.as_str(), "{output} carries {topic}'s frame");
            assert!(
                stamps[0] < *stamp && *stamp < stamps[stamps.len() - 1],
                "{output}: {stamp} inside {topic}'s sweeps"
            );
            assert!(!stamps.contains(stamp), "{output}: a synthetic stamp, not a real one");
        }
        let summary = input_summary(&node, topic);
        assert_eq!(summary_count(&summary, "synthetic_published"), received.len(), "{topic}: {summary}");
        assert!(summary_count(&summary, "clouds_received") + 2 >= stamps.len(), "{topic}: {summary}");
        fitted.push(summary_count(&summary, "windows_fitted"));
        let skipped = summary_count(&summary, "windows_skipped");
        eprintln!("{topic}: {} sweeps, fitted {}, skipped {skipped}", stamps.len(), fitted.last().unwrap());
    }
    // Fairness: while both inputs had windows waiting the worker alternated; the longer recording (KITTI-360, 5 s
    // against 4 s) adds its own tail. Neither is starved.
    let (fewer, more) = (fitted[0].min(fitted[1]), fitted[0].max(fitted[1]));
    assert!(fewer >= 1 && more <= 3 * fewer + 2, "fits shared in turn: {fitted:?}");

    // One /diagnostics status per input, named for it.
    let diags = result["diagnostics"].as_array().unwrap();
    let last = diags.last().expect("diagnostics received");
    let names: Vec<&str> = last["status"].as_array().unwrap().iter().map(|s| s["name"].as_str().unwrap()).collect();
    assert_eq!(names, [format!("lidar_upsampler: upsampler {TOPIC}"), format!("lidar_upsampler: upsampler {KITTI}")]);
}

/// One run of the `params` peer against a node (rigid off: `nearest`, factor 2), in `mapping`.
fn parameter_client_run(mapping: &str) {
    let dir = tempfile::tempdir().unwrap();
    let dir = dir.path();
    let mut node = Proc::spawn(
        "node",
        Command::new(BIN).args([
            "node",
            "--ros-args",
            "-r",
            "__node:=up",
            "-r",
            "points_in:=/cloud_in",
            "-p",
            "model:=nearest",
            "-p",
            "upsample_factor:=2",
            "-p",
            "publish_originals:=false",
        ]),
        dir,
    );
    let mut peer = Proc::spawn(
        "params",
        &mut python_peer(&[
            "params",
            "--mapping",
            mapping,
            "--node",
            "/up",
            "--points-in",
            "/cloud_in",
            "--points-out",
            "/points_out",
            "--sweeps",
            "30",
            "--factor",
            "4",
        ]),
        dir,
    );
    let out = peer.child.stdout.take().unwrap();
    let result = read_json(out, &peer);
    assert!(result.get("error").is_none(), "{mapping}: {result}\nnode log:\n{}", node.log());
    let (status, _) = node.stop("-INT");
    assert!(status.success(), "node exit {status}:\n{}", node.log());
    let r = &result["replies"];
    eprintln!(
        "{mapping}: {} parameters listed; get {}; set {}; set_bad {}",
        r["list"].as_array().map_or(0, Vec::len),
        r["get"],
        r["set"],
        r["set_bad"]
    );
    assert_eq!(result["foreign_replies"], 0, "{mapping}: every reply echoes its request's header");

    // list: the node's parameters; get: their values; describe: range and live flag from the table.
    let names: Vec<&str> = r["list"].as_array().expect("a list reply").iter().map(|v| v.as_str().unwrap()).collect();
    for name in ["upsample_factor", "model", "output_rate_hz", "use_sim_time", "ego_motion.icp.voxel"] {
        assert!(names.contains(&name), "{mapping}: {name} listed in {names:?}");
    }
    let get = r["get"].as_array().expect("a get reply");
    assert_eq!((get[0]["type"].as_u64(), get[0]["integer"].as_i64()), (Some(2), Some(2)), "{mapping}: {get:?}");
    assert_eq!((get[1]["type"].as_u64(), get[1]["string"].as_str()), (Some(4), Some("nearest")), "{mapping}");
    let described = r["describe"].as_array().expect("a describe reply");
    assert_eq!(described[0]["name"], "upsample_factor");
    assert_eq!(described[0]["read_only"], false, "{mapping}: upsample_factor is live");
    assert_eq!(described[0]["integer_range"], serde_json::json!([[1, 100, 1]]), "{mapping}");
    assert_eq!(described[1]["read_only"], true, "{mapping}: model is not live");
    // Every listed parameter has a real description and a range or a constraint.
    assert_eq!(described.len(), names.len(), "{mapping}: one descriptor per listed parameter");
    for d in described {
        let (name, description) = (d["name"].as_str().unwrap(), d["description"].as_str().unwrap());
        assert!(names.contains(&name), "{mapping}: {name}");
        assert!(description.len() > 10 && !description.contains("missing"), "{mapping}: {name}: '{description}'");
        assert!(!description.contains("model setting (see"), "{mapping}: {name}: a placeholder");
        let ranged = d["integer_range"].as_array().is_some_and(|r| !r.is_empty())
            || d["floating_point_range"].as_array().is_some_and(|r| !r.is_empty());
        let constrained = !d["additional_constraints"].as_str().unwrap_or("").is_empty();
        assert!(ranged || constrained, "{mapping}: {name} has neither a range nor a constraint: {d}");
    }
    let voxel = described.iter().find(|d| d["name"] == "ego_motion.icp.voxel").unwrap();
    assert_eq!(voxel["floating_point_range"], serde_json::json!([[0.0, 100.0, 0.0]]), "{mapping}: {voxel}");
    assert!(voxel["additional_constraints"].as_str().unwrap().contains("(0, 100] m"), "{mapping}: {voxel}");
    // set: applied live; a bad value refused with the parameter's name and its range; the value stays.
    assert_eq!(r["set"][0]["successful"], true, "{mapping}: {r}");
    assert_eq!(r["set_bad"][0]["successful"], false, "{mapping}: {r}");
    let reason = r["set_bad"][0]["reason"].as_str().unwrap();
    assert!(reason.contains("upsample_factor") && reason.contains("1..=100"), "{mapping}: {reason}");
    assert_eq!(r["get_after"][0]["integer"], 4, "{mapping}: {r}");

    // The output rate follows: one synthetic sweep per input interval before the set, three after it.
    let sweeps: Vec<i64> = result["sweeps"].as_array().unwrap().iter().map(|v| v.as_i64().unwrap()).collect();
    let switch = result["switch_ns"].as_i64().unwrap();
    let stamps: Vec<i64> = result["clouds"]["/points_out"].as_array().unwrap().iter().map(stamp_of).collect();
    let (mut before, mut after) = (Vec::new(), Vec::new());
    for w in sweeps.windows(2) {
        let inside = stamps.iter().filter(|&&s| s > w[0] && s < w[1]).count();
        if inside == 0 {
            continue; // not filled (the window's edges, or a skipped fit)
        }
        // The interval being filled when the set was answered may be either.
        if w[1] < switch - 300_000_000 {
            before.push(inside);
        } else if w[0] > switch {
            after.push(inside);
        }
    }
    eprintln!("{mapping}: synthetic sweeps per interval before the set {before:?}, after {after:?}");
    assert!(before.len() >= 4 && before.iter().all(|&n| n == 1), "{mapping}: before {before:?}");
    assert!(after.len() >= 4 && after.iter().all(|&n| n == 3), "{mapping}: after {after:?}");
}

#[test]
fn dds_parameter_services_answer_both_mappings() {
    if !in_private_netns("dds_parameter_services_answer_both_mappings") {
        return;
    }
    assert_eq!(interfaces(), ["lo"], "only loopback");
    // rmw_cyclonedds's request header, and the bare requests of rmw_fastrtps, served by the same node.
    parameter_client_run("cyclone");
    parameter_client_run("enhanced");
}

/// Forecast mode live: the PandaSet bag played at its 10 Hz into the node with `config/realtime.yaml` and
/// `interval: forecast`, and a Cyclone camera peer sending two triggers per sweep (30 Hz, stamped 33 and 67 ms
/// after the sweep, each sent once its stamp has passed; the output reliable). The node answers a
/// trigger from the window it has, without waiting for the next sweep: every output is at a trigger's exact
/// stamp, once; every trigger the node received is answered or counted as refused, once, and every output the
/// peer received is counted; the share answered and the node's own trigger-to-publish latency are printed (speed
/// figures, not asserted).
#[test]
fn dds_forecast_answers_camera_triggers_without_waiting_for_the_next_sweep() {
    if !in_private_netns("dds_forecast_answers_camera_triggers_without_waiting_for_the_next_sweep") {
        return;
    }
    assert_eq!(interfaces(), ["lo"], "only loopback");
    let dir = tempfile::tempdir().unwrap();
    let dir = dir.path();
    let bag = common::data("pandaset-002");
    // The output is reliable (the config's best effort overridden, the reader reliable too): best effort may lose
    // a 2 MB cloud to a full socket buffer. The peer records until 3 s after the last sweep (its `idle` and
    // `tail`), far longer than the fit a trigger may wait for.
    let args =
        ["camera", "--points-in", TOPIC, "--points-out", "/points_out", "--trigger", "/camera/image_raw", "--reliable"];
    let mut camera = Proc::spawn("camera", &mut python_peer(&args), dir);
    let out = wait_ready(&mut camera);
    let config = Path::new(env!("CARGO_MANIFEST_DIR")).join("config/realtime.yaml");
    let mut node = Proc::spawn(
        "node",
        Command::new(BIN).args(["node", "--ros-args", "-r", &format!("points_in:={TOPIC}"), "--params-file"]).args([
            config.to_str().unwrap(),
            "-p",
            "use_sim_time:=true",
            "-p",
            "interval:=forecast",
            "-p",
            "publish_originals:=false",
            "-p",
            "trigger_topic:=/camera/image_raw",
            "-p",
            "trigger_type:=Image",
            "-p",
            "output_reliability:=reliable",
        ]),
        dir,
    );
    play_in_real_time(&bag, &[TOPIC], dir);
    let result = read_json(out, &camera);
    let (status, _) = node.stop("-INT");
    assert!(status.success(), "node exit {status}:\n{}", node.log());
    let summary = shutdown_summary(&node);
    eprintln!("{summary}");
    let count = |key: &str| summary_count(&summary, key);
    let stamps =
        |key: &str| -> Vec<i64> { result[key].as_array().unwrap().iter().map(|v| v.as_i64().unwrap()).collect() };
    let (sweeps, triggers) = (stamps("sweeps"), stamps("triggers"));
    let out: Vec<i64> = result["clouds"]["/points_out"].as_array().unwrap().iter().map(stamp_of).collect();
    assert!(sweeps.len() >= 30, "the camera saw {} sweeps", sweeps.len());
    assert_eq!(triggers.len(), 2 * sweeps.len(), "two triggers per sweep");
    // Every output is at a trigger's stamp, once, in order; none waits for a later sweep to exist, so none lies
    // at a real sweep's stamp.
    assert!(out.windows(2).all(|w| w[0] < w[1]), "strictly increasing");
    let asked: BTreeSet<i64> = triggers.iter().copied().collect();
    assert!(out.iter().all(|s| asked.contains(s) && !sweeps.contains(s)), "outputs at trigger stamps only");
    // Every trigger the node received is answered or counted as late, out of span or over its queue, once (the
    // triggers travel best effort, as a camera's images do: the node's count of those received is the reference).
    let after_first_window = triggers.iter().filter(|&&t| t > sweeps[3]).count();
    let answered = count("triggers_answered");
    let accounted = answered + count("triggers_dropped") + count("triggers_out_of_span") + count("triggers_overflow");
    assert_eq!(accounted, count("triggers_received"), "{summary}");
    assert!(count("triggers_received") <= triggers.len() && answered > 0, "{summary}");
    // Each output the peer received was counted as answered; not every answer need arrive (an answer of the first
    // window has been seen published and never received, with the output reliable too).
    assert!(out.len() <= answered, "the peer received {} of the {answered} answers", out.len());
    eprintln!(
        "forecast: {} sweeps, {} triggers ({after_first_window} after the first window) → {answered} answered \
         ({:.0} % of those received), {} received by the peer; trigger-to-publish p50 {} ms (node's counter)",
        sweeps.len(),
        triggers.len(),
        100.0 * answered as f64 / count("triggers_received").max(1) as f64,
        out.len(),
        summary.split("trigger_latency_ms_p50=").nth(1).unwrap_or("?").split_whitespace().next().unwrap_or("?")
    );
}
