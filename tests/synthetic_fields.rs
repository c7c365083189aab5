//! Fields that follow from geometry stay true in synthetic sweeps: the Ouster bag upsampled ×3 by the engine
//! (every third scan in), and every synthetic point's `range` (uint32 mm) is its distance from the sensor, as in
//! the real scans.

mod common;

use lidar_upsampler::bag::BagReader;
use lidar_upsampler::cloud::{decode, Cloud};
use lidar_upsampler::model::{ModelKind, ModelSettings};
use lidar_upsampler::pipeline::{ModelConfig, OutputConfig, OutputKind, Schedule, Upsampler, UpsamplerConfig};

/// The largest |range − 1000·‖xyz‖| (mm) over a sweep's points.
fn worst_range_error_mm(cloud: &Cloud) -> f64 {
    let range = cloud.attribute("range").expect("a range field");
    cloud
        .xyz
        .iter()
        .enumerate()
        .map(|(i, p)| {
            let norm = p.iter().map(|&v| (v as f64).powi(2)).sum::<f64>().sqrt();
            (range.values.get_f64(i) - 1000.0 * norm).abs()
        })
        .fold(0.0, f64::max)
}

#[test]
fn ouster_range_equals_the_point_norm_in_synthetic_sweeps() {
    let bag = BagReader::open(common::data("ouster-os0-8")).unwrap();
    let scans: Vec<Cloud> = bag
        .messages(&["/os_cloud_node/points"])
        .unwrap()
        .map(|m| decode(&m.unwrap().point_cloud2().unwrap()).unwrap().0)
        .collect();
    for scan in &scans {
        assert!(worst_range_error_mm(scan) <= 1.0, "a real scan's range is its norm in mm");
    }
    for kind in [ModelKind::Rigid, ModelKind::Nearest] {
        let mut engine = Upsampler::new(UpsamplerConfig {
            model: ModelConfig { kind, settings: ModelSettings::default() },
            schedule: Schedule::Factor(3),
            output: OutputConfig { publish_originals: false, fill_edges: true },
            ..Default::default()
        });
        let mut synthetic = Vec::new();
        for scan in scans.iter().step_by(3) {
            synthetic.extend(engine.push_sweep(scan.clone()).unwrap());
        }
        synthetic.extend(engine.finish().unwrap());
        assert_eq!(synthetic.len(), 2 * 3, "{kind:?}: two per interval, three intervals");
        for out in &synthetic {
            assert_eq!(out.kind, OutputKind::Synthetic);
            let worst = worst_range_error_mm(&out.cloud);
            assert!(worst <= 1.0, "{kind:?}: range off ‖xyz‖ by {worst} mm");
        }
    }
}
