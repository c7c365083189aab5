//! Ego-motion by registration on the shared bags (`src/model/ego`), against KISS-ICP's odometry on the same sweeps.
//!
//! KISS-ICP 1.3.0 from PyPI, measured on this project's machine: `KissICP` with its default configuration but
//! `data.deskew = false` (the bags carry no usable per-point times for it) and `mapping.voxel_size = 1.0` (its
//! default for a 100 m range), fed the sweeps in order; the figures are the norms of the translations between
//! consecutive poses it returns. It registers each sweep onto a local map of the sweeps before it, point to point.

mod common;

use lidar_upsampler::cloud::Cloud;
use lidar_upsampler::eval::{odometry, DatasetKind, Sequence};
use lidar_upsampler::pipeline::UpsamplerConfig;

/// KISS-ICP's motion (m) between consecutive scans of `ouster-os0-8`.
const KISS_ICP_OS0_8_PER_SCAN: [f64; 9] = [0.578, 0.564, 0.647, 0.658, 0.653, 0.853, 0.846, 0.824, 0.627];
/// KISS-ICP's mean motion (m) between consecutive scans of `kitti360-3000` and `kitti360-3000-16` (49 pairs each;
/// 0.962–1.073 and 0.959–1.064 m).
const KISS_ICP_KITTI_MEAN: f64 = 1.0206;
const KISS_ICP_KITTI_16_MEAN: f64 = 1.0197;
/// The same, fed every second scan (what the replay protocol's factor 2 registers): motion per pair of scans.
const KISS_ICP_OS0_8_EVERY_SECOND: [f64; 4] = [1.409, 1.525, 1.508, 1.584];

/// The engine's registered motion (m) between consecutive input sweeps — every `factor`-th of `clouds` — as the
/// window slides over them (`eval --protocol odometry`), and how many of those pairs were registered point to
/// point (point-to-plane blind).
fn registered_motion(clouds: &[Cloud], factor: usize) -> (Vec<f64>, u64) {
    registered_motion_with(&UpsamplerConfig::default(), clouds, factor)
}

/// [`registered_motion`] with the engine `config`.
fn registered_motion_with(config: &UpsamplerConfig, clouds: &[Cloud], factor: usize) -> (Vec<f64>, u64) {
    let sequence = Sequence { name: "shared bag".into(), kind: DatasetKind::Lidar, frames: clouds.to_vec() };
    let report = odometry(&sequence, config, factor, &[]).unwrap();
    let steps: Vec<f64> = report.steps.iter().map(|s| s.motion_per_scan_m * factor as f64).collect();
    assert_eq!(steps.len(), (clouds.len() - 1) / factor);
    (steps, report.point_to_point_pairs)
}

fn mean(values: &[f64]) -> f64 {
    values.iter().sum::<f64>() / values.len() as f64
}

/// On the 8-beam OS0-8 point-to-plane is blind (every normal is a ring's or the ground's): every pair is
/// registered point to point, and the motion per scan comes within 15 % of KISS-ICP's on average, and within a
/// quarter on every pair — scan to scan, and every second scan as the replay protocol's factor 2 feeds it. With
/// the default config and with the real-time one, whose coarser voxel keeps an 8-beam sweep at its
/// `min_points` (at 1.5 m it would register a few hundred points, normals that look well spread, and half the
/// motion).
#[test]
fn an_8_beam_sensor_moves_as_far_as_kiss_icp_says() {
    let clouds = common::clouds(common::data("ouster-os0-8"), "/os_cloud_node/points");
    let realtime = lidar_upsampler::params_file::read_engine_config(std::path::Path::new("realtime")).unwrap();
    let runs = [(1, &KISS_ICP_OS0_8_PER_SCAN[..]), (2, &KISS_ICP_OS0_8_EVERY_SECOND[..])];
    for ((spacing, kiss), (name, config)) in runs
        .iter()
        .flat_map(|run| [(*run, ("default", UpsamplerConfig::default())), (*run, ("realtime", realtime.clone()))])
    {
        let (ours, degenerate) = registered_motion_with(&config, &clouds, spacing);
        eprintln!("{name}, every {spacing}: ours {ours:.3?}, KISS-ICP {kiss:?}");
        assert_eq!(ours.len(), kiss.len());
        assert_eq!(degenerate, ours.len() as u64, "{name}: every pair point to point");
        let (a, b) = (mean(&ours), mean(kiss));
        assert!((a / b - 1.0).abs() < 0.15, "{name}, every {spacing}: mean {a:.3} m against KISS-ICP's {b:.3} m");
        for (x, y) in ours.iter().zip(kiss) {
            assert!((x / y - 1.0).abs() < 0.25, "{name}, every {spacing}: {x:.3} m against KISS-ICP's {y:.3} m");
        }
    }
}

/// Where the point-to-plane problem sees every direction — the 64-beam sensors, and the 16 beams of KITTI-360
/// (its rings' normals span enough) — no pair falls back to point to point, and on KITTI-360 the mean motion per
/// scan is within 5 % of KISS-ICP's at 64 beams and at 16.
#[test]
fn dense_and_16_beam_sweeps_keep_point_to_plane() {
    for (bag, topic, sweeps, kiss) in [
        ("pandaset-002", "/pandar64/points", 12, None),
        ("kitti360-3000", "/velodyne_points", 50, Some(KISS_ICP_KITTI_MEAN)),
        ("kitti360-3000-16", "/velodyne_points", 50, Some(KISS_ICP_KITTI_16_MEAN)),
    ] {
        let clouds = common::clouds(common::data(bag), topic);
        let (motion, degenerate) = registered_motion(&clouds[..sweeps.min(clouds.len())], 1);
        assert_eq!(degenerate, 0, "{bag}: {degenerate} pairs point to point");
        assert!(motion.iter().all(|m| m.is_finite()), "{bag}: {motion:?}");
        if let Some(kiss) = kiss {
            assert_eq!(motion.len(), 49);
            let ours = mean(&motion);
            eprintln!("{bag}: mean {ours:.4} m per scan, KISS-ICP {kiss} m");
            assert!((ours / kiss - 1.0).abs() < 0.05, "{bag}: mean {ours:.4} m against KISS-ICP's {kiss} m");
        }
    }
}

/// `eval --protocol odometry` on PandaSet, whose `/tf` holds the dataset's poses: every pair point to plane, and
/// the registered motion per scan within 2 cm of `/tf`'s on average (the sensor stands, then drives up to 0.3 m
/// per scan), its mean within 10 % of `/tf`'s; at factor 2 each step covers two scans.
#[test]
fn the_odometry_protocol_reports_motion_against_the_bags_poses() {
    let dir = tempfile::tempdir().unwrap();
    let bag = common::data("pandaset-002");
    for factor in [1usize, 2] {
        let json = dir.path().join(format!("odometry{factor}.json"));
        let output = common::lidar_upsampler(&[
            "eval",
            "--protocol",
            "odometry",
            "--bag",
            bag.to_str().unwrap(),
            "--topic",
            "/pandar64/points",
            "--factor",
            &factor.to_string(),
            "--json",
            json.to_str().unwrap(),
        ]);
        assert!(output.status.success(), "{}", String::from_utf8_lossy(&output.stderr));
        let report: serde_json::Value = serde_json::from_slice(&std::fs::read(&json).unwrap()).unwrap();
        let steps = report["steps"].as_array().unwrap();
        assert_eq!(steps.len(), (40 - 1) / factor, "pairs of every {factor}th sweep of 40");
        assert_eq!(report["pairs"].as_u64(), Some(steps.len() as u64));
        assert_eq!(report["point_to_point_pairs"].as_u64(), Some(0));
        for (k, step) in steps.iter().enumerate() {
            assert_eq!(step["from_index"].as_u64(), Some((k * factor) as u64));
            assert_eq!(step["to_index"].as_u64(), Some(((k + 1) * factor) as u64));
        }
        let value = |key: &str| report[key].as_f64().unwrap();
        let ours: Vec<f64> = steps.iter().map(|s| s["motion_per_scan_m"].as_f64().unwrap()).collect();
        assert!((value("motion_per_scan_mean") - mean(&ours)).abs() < 1e-9);
        assert!(value("error_per_scan_mean") < 0.02, "error {} m per scan", value("error_per_scan_mean"));
        let (a, b) = (value("motion_per_scan_mean"), value("tf_motion_per_scan_mean"));
        assert!((a / b - 1.0).abs() < 0.1, "mean {a} m per scan against /tf's {b} m");
    }
}
