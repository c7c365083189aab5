//! `eval --protocol replay` checked against an independent computation: the CLI runs the engine over every
//! other PandaSet sweep and writes its report and the synthetic sweeps it scored; Python (rosbags reads the bag,
//! scipy's k-d tree finds the neighbours) recomputes every interval's CD, above-ground CD, F-score and capped CD
//! for the synthetic sweep and both real neighbours from the definitions, and they must agree.

mod common;

/// What both checks share: the bag's clouds and stamps read with rosbags, the scores from their definitions
/// (scipy's k-d tree), the ground of a withheld sweep.
const PRELUDE: &str = r#"
import json, sys
import numpy as np
from scipy.spatial import cKDTree
from rosbags.rosbag2 import Reader
from rosbags.typesys import Stores, get_typestore

bag, topic, report_path, sweeps = sys.argv[1:5]
report = json.load(open(report_path))
ts = get_typestore(Stores.ROS2_HUMBLE)
clouds, stamps = [], []
with Reader(bag) as reader:
    conns = [c for c in reader.connections if c.topic == topic]
    for conn, _, raw in reader.messages(connections=conns):
        m = ts.deserialize_cdr(raw, conn.msgtype)
        off = {f.name: f.offset for f in m.fields}
        data = np.frombuffer(bytes(m.data), dtype=np.uint8).reshape(-1, m.point_step)
        xyz = np.stack([data[:, off[a]:off[a] + 4].copy().view('<f4')[:, 0] for a in 'xyz'], axis=1)
        clouds.append(xyz.astype(np.float64))
        stamps.append(m.header.stamp.sec * 10**9 + m.header.stamp.nanosec)

def scores(pred, truth):
    tp, tt = cKDTree(pred), cKDTree(truth)
    d_pt, _ = tt.query(pred)
    d_tp, _ = tp.query(truth)
    cd = np.mean(d_pt ** 2) + np.mean(d_tp ** 2)
    p, r = np.mean(d_pt <= 0.1), np.mean(d_tp <= 0.1)
    f = 2 * p * r / (p + r) if p + r > 0 else 0.0
    capped = np.mean(np.minimum(d_pt ** 2, 1.0)) + np.mean(np.minimum(d_tp ** 2, 1.0))
    return cd, f, capped

def above(points, g):
    return points[points[:, 2] > g + 0.3]

def ground(truth):
    zs = np.sort(truth[np.hypot(truth[:, 0], truth[:, 1]) <= 20.0][:, 2])
    return zs[max(int(np.ceil(0.05 * len(zs))), 1) - 1]

def row_of(row, name, pred, truth, g):
    cd, f, capped = scores(pred, truth)
    cd_obj, _, _ = scores(above(pred, g), above(truth, g))
    row['cd' + name], row['f10' + name], row['cd_obj' + name], row['cd_capped' + name] = cd, f, cd_obj, capped
"#;

/// The replay check: each synthetic sweep and both real neighbours against the withheld sweep.
const REPLAY: &str = r#"
k = report['factor']
out = []
for s in report['per_interval']:
    i = s['truth_index']
    truth = clouds[i]
    g = ground(truth)
    prev, nxt = i - i % k, i - i % k + k
    synthetic = np.load(f'{sweeps}/synthetic_{i}.npy').astype(np.float64)
    row = {'truth_index': i}
    for name, pred in [('', synthetic), ('_prev', clouds[prev]), ('_next', clouds[nxt])]:
        row_of(row, name, pred, truth, g)
    out.append(row)
print(json.dumps(out))
"#;

/// Every score of one row (`cd`, `cd_obj`, `f10`, `cd_capped`, each with every suffix) ours against scipy's, to
/// a relative 1e-4.
fn assert_scores_agree(ours: &serde_json::Value, theirs: &serde_json::Value, suffixes: &[&str]) {
    for metric in ["cd", "cd_obj", "f10", "cd_capped"] {
        for suffix in suffixes {
            let key = format!("{metric}{suffix}");
            let (x, y) = (ours[&key].as_f64().unwrap(), theirs[&key].as_f64().unwrap());
            assert!(
                (x - y).abs() <= 1e-4 * y.abs().max(1e-3),
                "sweep {}: {key} ours {x}, scipy {y}",
                ours["truth_index"]
            );
        }
    }
}

#[test]
fn replay_scores_agree_with_scipy() {
    let dir = tempfile::tempdir().unwrap();
    let (report_path, sweeps) = (dir.path().join("replay.json"), dir.path().join("sweeps"));
    let bag = common::data("pandaset-002");
    let (bag_arg, report, saved) = (bag.to_str().unwrap(), report_path.to_str().unwrap(), sweeps.to_str().unwrap());
    let output = common::lidar_upsampler(&[
        "eval",
        "--bag",
        bag_arg,
        "--topic",
        "/pandar64/points",
        "--protocol",
        "replay",
        "--factor",
        "2",
        "--model",
        "rigid",
        "--intervals",
        "4",
        "--json",
        report,
        "--save-sweeps",
        saved,
    ]);
    assert!(output.status.success(), "{}", String::from_utf8_lossy(&output.stderr));
    let report: serde_json::Value = serde_json::from_slice(&std::fs::read(&report_path).unwrap()).unwrap();
    assert_eq!(report["protocol"], "replay");
    assert_eq!(report["input_poses"], 20, "every input sweep's pose from the bag's /tf");
    assert_eq!(report["intervals"], 4);
    let ours = report["per_interval"].as_array().unwrap();
    assert_eq!(
        ours.iter().map(|s| s["truth_index"].as_u64().unwrap()).collect::<Vec<_>>(),
        vec![1, 3, 5, 7],
        "the withheld sweeps, in order"
    );
    let theirs = common::run_python(
        &format!("{PRELUDE}{REPLAY}"),
        &[bag.to_str().unwrap(), "/pandar64/points", report_path.to_str().unwrap(), sweeps.to_str().unwrap()],
    );
    let theirs = theirs.as_array().unwrap();
    assert_eq!(theirs.len(), ours.len());
    for (a, b) in ours.iter().zip(theirs) {
        assert_scores_agree(a, b, &["", "_prev", "_next"]);
        let beats = |key: &str| {
            let (s, p, n) = (a[key].as_f64(), a[format!("{key}_prev")].as_f64(), a[format!("{key}_next")].as_f64());
            s < p && s < n
        };
        assert_eq!(a["wins"].as_bool(), Some(beats("cd")));
        assert_eq!(a["wins_capped"].as_bool(), Some(beats("cd_capped")));
        // A capped distance never exceeds the distance.
        assert!(a["cd_capped"].as_f64() <= a["cd"].as_f64());
    }
    // The means are the means of the intervals.
    let mean = |key: &str| ours.iter().map(|s| s[key].as_f64().unwrap()).sum::<f64>() / ours.len() as f64;
    assert!((report["cd_mean"].as_f64().unwrap() - mean("cd")).abs() < 1e-12);
    assert!((report["f10_mean"].as_f64().unwrap() - mean("f10")).abs() < 1e-12);
    for of in ["cd_capped", "cd_capped_prev", "cd_capped_next"] {
        assert!((report[format!("{of}_mean")].as_f64().unwrap() - mean(of)).abs() < 1e-12, "{of}_mean");
    }
    let best = ours.iter().map(|s| s["cd_capped_prev"].as_f64().unwrap().min(s["cd_capped_next"].as_f64().unwrap()));
    let best = best.sum::<f64>() / ours.len() as f64;
    assert!((report["cd_capped_best_neighbour_mean"].as_f64().unwrap() - best).abs() < 1e-12);
    let won = ours.iter().filter(|s| s["wins_capped"].as_bool() == Some(true)).count() as u64;
    assert_eq!(report["wins_capped"].as_u64(), Some(won));
    // The cap bites on real sweeps: their stray returns are most of the plain CD.
    assert!(ours.iter().all(|s| s["cd_capped"].as_f64().unwrap() < 0.8 * s["cd"].as_f64().unwrap()));
}

/// The params file `path` with the parameter `name` (dotted: `assembly.blend.neighbors`) set to `value`.
fn with_setting(path: &str, name: &str, value: serde_norway::Value) -> String {
    let mut doc: serde_norway::Value = serde_norway::from_str(&std::fs::read_to_string(path).unwrap()).unwrap();
    let mut node = doc.get_mut("/**").and_then(|n| n.get_mut("ros__parameters")).expect("a /** entry");
    let parts: Vec<&str> = name.split('.').collect();
    for part in &parts[..parts.len() - 1] {
        let map = node.as_mapping_mut().expect("a map");
        node = map.entry(serde_norway::Value::from(*part)).or_insert_with(|| serde_norway::Mapping::new().into());
    }
    node.as_mapping_mut().expect("a map").insert(serde_norway::Value::from(parts[parts.len() - 1]), value);
    serde_norway::to_string(&doc).unwrap()
}

/// Runs the replay protocol (every `factor`-th sweep in) on `bag`'s `topic` with the params file `config`, over
/// the first `intervals` withheld sweeps, and returns its JSON report.
fn replay(
    bag: &std::path::Path,
    topic: &str,
    config: &str,
    factor: u32,
    intervals: usize,
    json: &std::path::Path,
) -> serde_json::Value {
    let (bag, json_path, intervals) = (bag.to_str().unwrap(), json.to_str().unwrap(), intervals.to_string());
    let factor = factor.to_string();
    let output = common::lidar_upsampler(&[
        "eval",
        "--bag",
        bag,
        "--topic",
        topic,
        "--protocol",
        "replay",
        "--factor",
        &factor,
        "--config",
        config,
        "--intervals",
        &intervals,
        "--json",
        json_path,
    ]);
    assert!(output.status.success(), "{}", String::from_utf8_lossy(&output.stderr));
    serde_json::from_slice(&std::fs::read(json).unwrap()).unwrap()
}

/// The replay reports (every `factor`-th sweep in) of `config` as it is and with its setting `name` set to `value`
/// ([`with_setting`]), over the first `intervals` withheld sweeps of the shared bag `bag`'s `topic`.
fn as_is_and_with(
    bag: &str,
    topic: &str,
    config: &str,
    (name, value): (&str, serde_norway::Value),
    factor: u32,
    intervals: usize,
) -> (serde_json::Value, serde_json::Value) {
    let dir = tempfile::tempdir().unwrap();
    let bag = common::data(bag);
    let changed = dir.path().join("changed.yaml");
    std::fs::write(&changed, with_setting(config, name, value)).unwrap();
    let run = |config: &str, name: &str| replay(&bag, topic, config, factor, intervals, &dir.path().join(name));
    let reports = (run(config, "as_is.json"), run(changed.to_str().unwrap(), "changed.json"));
    assert_eq!(reports.0["per_interval"].as_array().unwrap().len(), intervals);
    assert_eq!(reports.1["per_interval"].as_array().unwrap().len(), intervals);
    reports
}

/// [`as_is_and_with`] the switch `enabled` off.
fn with_and_without(
    bag: &str,
    topic: &str,
    config: &str,
    enabled: &str,
    intervals: usize,
) -> (serde_json::Value, serde_json::Value) {
    as_is_and_with(bag, topic, config, (enabled, false.into()), 2, intervals)
}

/// The ground re-cast (`src/model/assembly/ground_rays.rs`) on a raw scan: KITTI-360's Velodyne sweeps, every other one
/// withheld, rigid ego-motion from registration. Putting the ground points back on the rings the sensor draws at
/// t must raise the F-score in every interval and by more than 0.03 on average, and lower the mean Chamfer
/// distance.
#[test]
fn ground_rays_put_kitti_ground_rings_where_the_sensor_draws_them() {
    let (with, without) = with_and_without(
        "kitti360-3000",
        "/velodyne_points",
        "config/default.yaml",
        "assembly.ground_rays.enabled",
        12,
    );
    let (on, off) = (with["per_interval"].as_array().unwrap(), without["per_interval"].as_array().unwrap());
    for (a, b) in on.iter().zip(off) {
        let (f_on, f_off) = (a["f10"].as_f64().unwrap(), b["f10"].as_f64().unwrap());
        eprintln!("interval {}: F {f_off:.3} → {f_on:.3}, CD {} → {}", a["truth_index"], b["cd"], a["cd"]);
        assert!(f_on > f_off, "interval {}: F {f_off} → {f_on}", a["truth_index"]);
    }
    let mean = |r: &serde_json::Value, key: &str| r[key].as_f64().unwrap();
    assert!(
        mean(&with, "f10_mean") > mean(&without, "f10_mean") + 0.03,
        "F {} → {}",
        without["f10_mean"],
        with["f10_mean"]
    );
    assert!(mean(&with, "cd_mean") < mean(&without, "cd_mean"), "CD {} → {}", without["cd_mean"], with["cd_mean"]);
}

/// Moving objects as wholes (`src/model/dynamic/objects.rs`) in the real-time NeuroGauss, on PandaSet at 5 Hz (all
/// 19 withheld sweeps; ego-motion from the bag's `/tf`). With it the above-ground Chamfer distance falls in at
/// least 17 intervals, the mean by more than a twentieth, and the all-point CD and F-score follow.
#[test]
fn objects_that_moved_move_as_wholes_on_pandaset() {
    let (with, without) =
        with_and_without("pandaset-002", "/pandar64/points", "config/realtime.yaml", "objects.enabled", 19);
    let (on, off) = (with["per_interval"].as_array().unwrap(), without["per_interval"].as_array().unwrap());
    let value = |r: &serde_json::Value, key: &str| r[key].as_f64().unwrap();
    let better = on.iter().zip(off).filter(|(a, b)| value(a, "cd_obj") < value(b, "cd_obj")).count();
    for (a, b) in on.iter().zip(off) {
        eprintln!("interval {}: CD above ground {} → {}", a["truth_index"], b["cd_obj"], a["cd_obj"]);
    }
    assert!(better >= 17, "above-ground CD lower in {better} of 19 intervals");
    let (obj_on, obj_off) = (value(&with, "cd_obj_mean"), value(&without, "cd_obj_mean"));
    assert!(obj_on < 0.95 * obj_off, "CD above ground {obj_off} → {obj_on}");
    assert!(value(&with, "cd_mean") < value(&without, "cd_mean"), "CD {} → {}", without["cd_mean"], with["cd_mean"]);
    assert!(
        value(&with, "f10_mean") > value(&without, "f10_mean") + 0.005,
        "F {} → {}",
        without["f10_mean"],
        with["f10_mean"]
    );
}

/// The far field rendered along the sensor's own rays (`render_far`) in the rigid default, on PandaSet at 5 Hz
/// (all 19 withheld sweeps). While the ego car stands (withheld sweeps 1–27) a moved sweep's far samples already
/// lie on the rays and little changes; once it drives (29–37) they sit between them, and rendering raises the
/// F-score in each of those five intervals by more than 0.004, the standing ones move by less than 0.002, and the
/// CD is no worse.
#[test]
fn the_far_field_is_rendered_along_the_sensors_rays_on_pandaset() {
    let (with, without) =
        with_and_without("pandaset-002", "/pandar64/points", "config/default.yaml", "assembly.render.enabled", 19);
    let (on, off) = (with["per_interval"].as_array().unwrap(), without["per_interval"].as_array().unwrap());
    let value = |r: &serde_json::Value, key: &str| r[key].as_f64().unwrap();
    for (a, b) in on.iter().zip(off) {
        let (f_on, f_off) = (value(a, "f10"), value(b, "f10"));
        eprintln!("interval {}: F {f_off} → {f_on}", a["truth_index"]);
        if a["truth_index"].as_u64().unwrap() >= 29 {
            assert!(f_on > f_off + 0.004, "interval {}: F {f_off} → {f_on}", a["truth_index"]);
        } else {
            // Standing: the moved far samples already lie on the rays.
            assert!((f_on - f_off).abs() < 0.002, "interval {}: F {f_off} → {f_on}", a["truth_index"]);
        }
    }
    let (f_on, f_off) = (value(&with, "f10_mean"), value(&without, "f10_mean"));
    assert!(f_on > f_off + 0.003, "F {f_off} → {f_on}");
    let (cd_on, cd_off) = (value(&with, "cd_mean"), value(&without, "cd_mean"));
    assert!(cd_on < cd_off + 0.0002, "CD {cd_off} → {cd_on}");
}

/// Sparse rings (`src/model/assembly/ring_gap.rs`): KITTI-360 at 16 beams, every other sweep withheld,
/// `realtime.yaml` as shipped (its rings 1–1.3° apart: every ray rendered onto the interval's two sweeps, the
/// ground kept at its own ranges) against the same config drawing it as a dense sweep (the far field rendered, the
/// ground re-cast onto the ground at t). The sparse drawing raises the F-score in at least 11 of the 12 intervals
/// (the first, where both real neighbours score under 0.4, is within 0.03), the mean by more than 0.05 and above
/// the best real neighbour's by as much, and brings the CD below 0.7 of the dense drawing's and below the best
/// neighbour's.
#[test]
fn sparse_rings_are_drawn_along_the_sensors_rays_on_kitti_16_beams() {
    let never = ("assembly.sparse_ring_gap", 180.0.into());
    let (sparse, dense) = as_is_and_with("kitti360-3000-16", "/velodyne_points", "config/realtime.yaml", never, 2, 12);
    let (a, b) = (sparse["per_interval"].as_array().unwrap(), dense["per_interval"].as_array().unwrap());
    let value = |r: &serde_json::Value, key: &str| r[key].as_f64().unwrap();
    for (x, y) in a.iter().zip(b) {
        eprintln!("interval {}: F {} → {}, CD {} → {}", x["truth_index"], y["f10"], x["f10"], y["cd"], x["cd"]);
        assert!(
            value(x, "f10") > value(y, "f10") - 0.03,
            "interval {}: F {} → {}",
            x["truth_index"],
            y["f10"],
            x["f10"]
        );
    }
    let raised = a.iter().zip(b).filter(|(x, y)| value(x, "f10") > value(y, "f10")).count();
    assert!(raised >= 11, "F raised in {raised} of 12 intervals");
    let (f_sparse, f_dense) = (value(&sparse, "f10_mean"), value(&dense, "f10_mean"));
    assert!(f_sparse > f_dense + 0.05, "F {f_dense} → {f_sparse}");
    let best = value(&sparse, "f10_best_neighbour_mean");
    assert!(f_sparse > best + 0.05, "F {f_sparse} against the best neighbour's {best}");
    let (cd_sparse, cd_dense) = (value(&sparse, "cd_mean"), value(&dense, "cd_mean"));
    assert!(cd_sparse < 0.7 * cd_dense, "CD {cd_dense} → {cd_sparse}");
    let best = value(&sparse, "cd_best_neighbour_mean");
    assert!(cd_sparse < best, "CD {cd_sparse} against the best neighbour's {best}");
}

/// The 8-beam OS0-8 (rings 11° apart), every other sweep withheld, `realtime.yaml` as shipped: registered point to
/// point (point-to-plane is blind there), its ground kept at its own ranges, the rest moved (no ray between two
/// rings that far apart reaches either). In every interval the F-score beats both real neighbours; on average it
/// beats the best of them (an oracle) by more than 0.05 and its CD is lower; drawn as a dense sweep instead (the
/// ground re-cast onto the ground at t, which a few rings cannot show) the mean F-score is lower (the dense
/// drawing's CD is the lower one: docs/design.md, "Assembly").
#[test]
fn an_8_beam_sensors_sweeps_beat_copying_either_neighbour() {
    let never = ("assembly.sparse_ring_gap", 180.0.into());
    let (sparse, dense) = as_is_and_with("ouster-os0-8", "/os_cloud_node/points", "config/realtime.yaml", never, 2, 4);
    let value = |r: &serde_json::Value, key: &str| r[key].as_f64().unwrap();
    for x in sparse["per_interval"].as_array().unwrap() {
        eprintln!("interval {}: F {} (neighbours {}, {})", x["truth_index"], x["f10"], x["f10_prev"], x["f10_next"]);
        assert!(value(x, "f10") > value(x, "f10_prev").max(value(x, "f10_next")), "interval {}", x["truth_index"]);
    }
    let (f, best) = (value(&sparse, "f10_mean"), value(&sparse, "f10_best_neighbour_mean"));
    assert!(f > best + 0.05, "F {f} against the best neighbour's {best}");
    let (cd, best) = (value(&sparse, "cd_mean"), value(&sparse, "cd_best_neighbour_mean"));
    assert!(cd < best, "CD {cd} against the best neighbour's {best}");
    let f_dense = value(&dense, "f10_mean");
    assert!(f > f_dense + 0.006, "F {f_dense} drawn dense → {f}");
}

/// The 8-beam OS0-8 with two of every three sweeps withheld (×3: 0.1 s from the nearer input, 0.65 m of motion),
/// `realtime.yaml` as shipped, over the whole bag: the sweeps beat copying the nearer input (`model: nearest`) by
/// more than 0.05 on the F-score and lower its CD. Without the ground read by azimuth column
/// (`assembly.ground_rays.by_column` off) the F-score is more than 0.02 lower: the third ground ring (12° down,
/// 5–6 m out) keeps its range only where its cell's 3 × 3 block holds a plane, and elsewhere is moved off the ring
/// the sensor draws at t (docs/design.md, "Assembly").
#[test]
fn an_8_beam_sensors_ground_is_read_by_column_with_two_sweeps_in_three_withheld() {
    let columns_off = ("assembly.ground_rays.by_column", false.into());
    let config = "config/realtime.yaml";
    let (with, without) = as_is_and_with("ouster-os0-8", "/os_cloud_node/points", config, columns_off, 3, 6);
    let dir = tempfile::tempdir().unwrap();
    let copying = dir.path().join("nearest.yaml");
    std::fs::write(&copying, with_setting(config, "model", "nearest".into())).unwrap();
    let bag = common::data("ouster-os0-8");
    let copy = replay(&bag, "/os_cloud_node/points", copying.to_str().unwrap(), 3, 6, &dir.path().join("copy.json"));
    assert_eq!(copy["model"], "nearest");
    let value = |r: &serde_json::Value, key: &str| r[key].as_f64().unwrap();
    let (f, f_copy, f_without) = (value(&with, "f10_mean"), value(&copy, "f10_mean"), value(&without, "f10_mean"));
    eprintln!("F {f} (copying {f_copy}, without columns {f_without})");
    assert!(f > f_copy + 0.05, "F {f} against copying's {f_copy}");
    assert!(f > f_without + 0.02, "F {f_without} without the columns → {f}");
    let (cd, cd_copy) = (value(&with, "cd_mean"), value(&copy, "cd_mean"));
    assert!(cd < cd_copy, "CD {cd} against copying's {cd_copy}");
}

/// The blend towards the weighted mean of the other sweep's 3 nearest points (`src/model/assembly/blend.rs`) in the rigid
/// default, against its nearest point alone, on PandaSet at 5 Hz (all 19 withheld sweeps). Once the ego car
/// drives (withheld sweeps 25–37) the two sweeps sample each surface at different spots, and a point moved
/// towards one sample of the other lands off the surface the sensor sees at t: there the F-score rises in each
/// interval, and the CD falls in nearly every interval.
#[test]
fn the_blend_moves_towards_the_other_sweeps_surface_not_one_sample_on_pandaset() {
    let defaults = lidar_upsampler::model::ModelSettings::default();
    assert_eq!(defaults.assembly.blend.neighbors, 3, "the default blends towards 3 neighbours");
    let one = ("assembly.blend.neighbors", 1.into());
    let (three, nearest) = as_is_and_with("pandaset-002", "/pandar64/points", "config/default.yaml", one, 2, 19);
    let (a, b) = (three["per_interval"].as_array().unwrap(), nearest["per_interval"].as_array().unwrap());
    let value = |r: &serde_json::Value, key: &str| r[key].as_f64().unwrap();
    for (x, y) in a.iter().zip(b) {
        eprintln!("interval {}: F {} → {}, CD {} → {}", x["truth_index"], y["f10"], x["f10"], y["cd"], x["cd"]);
        if x["truth_index"].as_u64().unwrap() >= 25 {
            assert!(
                value(x, "f10") > value(y, "f10") + 0.003,
                "interval {}: F {} → {}",
                x["truth_index"],
                y["f10"],
                x["f10"]
            );
        }
    }
    let lower = a.iter().zip(b).filter(|(x, y)| value(x, "cd") < value(y, "cd")).count();
    assert!(lower >= 16, "CD lower in {lower} of 19 intervals");
    assert!(
        value(&three, "f10_mean") > value(&nearest, "f10_mean") + 0.002,
        "F {} → {}",
        nearest["f10_mean"],
        three["f10_mean"]
    );
    assert!(value(&three, "cd_mean") < value(&nearest, "cd_mean"), "CD {} → {}", nearest["cd_mean"], three["cd_mean"]);
}

/// The forecast check: each forecast, copy-last's sweep and the ego-only sweep against the withheld sweep.
const FORECAST: &str = r#"
k = report['factor']
out = []
for s in report['per_interval']:
    i = s['truth_index']
    truth = clouds[i]
    g = ground(truth)
    # The newest input strictly before the forecast sweep: the last multiple of k below i.
    last = (i - 1) - (i - 1) % k
    row = {'truth_index': i, 'last_index': last, 'horizon_s': (stamps[i] - stamps[last]) * 1e-9}
    for name, pred in [('', np.load(f'{sweeps}/forecast_{i}.npy')), ('_last', clouds[last]),
                       ('_ego', np.load(f'{sweeps}/ego_{i}.npy'))]:
        row_of(row, name, pred.astype(np.float64), truth, g)
    out.append(row)
print(json.dumps(out))
"#;

/// `eval --protocol forecast` against the same independent computation: each forecast sweep and ego-only sweep
/// the CLI scored, copy-last's sweep (the newest input before the forecast stamp) and the withheld sweep are
/// scored again in Python, and the report's means are the means of its intervals. At factor 2 every withheld
/// sweep is one period after the newest input, never before it.
#[test]
fn forecast_scores_agree_with_scipy() {
    let dir = tempfile::tempdir().unwrap();
    let (report_path, sweeps) = (dir.path().join("forecast.json"), dir.path().join("sweeps"));
    let bag = common::data("pandaset-002");
    let (bag_arg, report_arg, saved) = (bag.to_str().unwrap(), report_path.to_str().unwrap(), sweeps.to_str().unwrap());
    let output = common::lidar_upsampler(&[
        "eval",
        "--bag",
        bag_arg,
        "--topic",
        "/pandar64/points",
        "--protocol",
        "forecast",
        "--factor",
        "2",
        "--config",
        "realtime",
        "--intervals",
        "3",
        "--json",
        report_arg,
        "--save-sweeps",
        saved,
    ]);
    assert!(output.status.success(), "{}", String::from_utf8_lossy(&output.stderr));
    let report: serde_json::Value = serde_json::from_slice(&std::fs::read(&report_path).unwrap()).unwrap();
    assert_eq!(report["protocol"], "forecast");
    assert_eq!(report["intervals"], 3);
    assert_eq!(report["unmatched"], 0);
    let ours = report["per_interval"].as_array().unwrap();
    // Inputs 0, 2, 4, 6 make the first window: its forecast is sweep 7, then 9 and 11.
    assert_eq!(ours.iter().map(|s| s["truth_index"].as_u64().unwrap()).collect::<Vec<_>>(), vec![7, 9, 11]);
    let theirs = common::run_python(&format!("{PRELUDE}{FORECAST}"), &[bag_arg, "/pandar64/points", report_arg, saved]);
    let theirs = theirs.as_array().unwrap();
    assert_eq!(theirs.len(), ours.len());
    for (a, b) in ours.iter().zip(theirs) {
        assert_eq!(a["last_index"], b["last_index"]);
        let horizon = a["horizon_s"].as_f64().unwrap();
        assert!((horizon - b["horizon_s"].as_f64().unwrap()).abs() < 1e-9 && horizon > 0.05, "{horizon}");
        assert_scores_agree(a, b, &["", "_last", "_ego"]);
        assert_eq!(a["wins"].as_bool(), Some(a["cd"].as_f64() < a["cd_last"].as_f64()));
    }
    let mean = |key: &str| ours.iter().map(|s| s[key].as_f64().unwrap()).sum::<f64>() / ours.len() as f64;
    for key in [
        "cd",
        "f10",
        "cd_obj",
        "cd_capped",
        "cd_last",
        "f10_last",
        "cd_obj_last",
        "cd_capped_last",
        "cd_ego",
        "f10_ego",
        "cd_obj_ego",
        "cd_capped_ego",
        "horizon_s",
    ] {
        assert!((report[format!("{key}_mean")].as_f64().unwrap() - mean(key)).abs() < 1e-12, "{key}_mean");
    }
}

/// The forecast protocol gives a model nothing after the stamp it forecasts: copy-nearest, asked after the newest
/// input, copies that input — its forecast is exactly copy-last, at factor 2 and at factor 1 (where the sweep
/// forecast is an input sweep itself, pushed only after its forecast was made).
#[test]
fn a_forecast_sees_only_the_sweeps_before_its_stamp() {
    let bag = common::data("pandaset-002");
    for factor in ["2", "1"] {
        let dir = tempfile::tempdir().unwrap();
        let report_path = dir.path().join("forecast.json");
        let output = common::lidar_upsampler(&[
            "eval",
            "--bag",
            bag.to_str().unwrap(),
            "--topic",
            "/pandar64/points",
            "--protocol",
            "forecast",
            "--factor",
            factor,
            "--model",
            "nearest",
            "--intervals",
            "4",
            "--json",
            report_path.to_str().unwrap(),
        ]);
        assert!(output.status.success(), "{}", String::from_utf8_lossy(&output.stderr));
        let report: serde_json::Value = serde_json::from_slice(&std::fs::read(&report_path).unwrap()).unwrap();
        let rows = report["per_interval"].as_array().unwrap();
        assert_eq!(rows.len(), 4);
        for row in rows {
            assert_eq!(row["cd"], row["cd_last"], "factor {factor}, sweep {}: {row}", row["truth_index"]);
            assert_eq!(row["f10"], row["f10_last"], "factor {factor}, sweep {}", row["truth_index"]);
            assert!(row["cd"].as_f64().unwrap() > 0.0, "not the withheld sweep itself");
        }
    }
}
