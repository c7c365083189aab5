//! Fields that follow from geometry stay true in synthetic sweeps: the Ouster bag upsampled ×3 by the engine
//! (every third scan in), and every synthetic point's `range` (uint32 mm) is its distance from the sensor, as in
//! the real scans; the KITTI-360 bag upsampled ×2 with each scan's real beams as a `ring` field, and every
//! synthetic point's `ring` names the beam of the ray it lies on, as the withheld real scan shows the rays; and the
//! same on the simulator's drive, whose beams' elevations are known exactly.

mod common;

use lidar_upsampler::bag::BagReader;
use lidar_upsampler::cloud::{decode, Attribute, Cloud, Column, Time};
use lidar_upsampler::model::assembly::beams::BeamModel;
use lidar_upsampler::model::{ModelKind, ModelSettings};
use lidar_upsampler::pipeline::{ModelConfig, Output, OutputConfig, OutputKind, Schedule, Upsampler, UpsamplerConfig};
use lidar_upsampler::sim::{SceneConfig, SensorConfig, Simulator};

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

/// A model with the library's default settings.
fn defaults(kind: ModelKind) -> ModelConfig {
    ModelConfig { kind, settings: ModelSettings::default() }
}

/// The engine's synthetic sweeps (no originals) from the scans `inputs`, upsampled ×`factor` by `model`.
fn upsampled<'a>(
    inputs: impl IntoIterator<Item = &'a Cloud>,
    factor: u32,
    model: ModelConfig,
    fill_edges: bool,
) -> Vec<Output> {
    let mut engine = Upsampler::new(UpsamplerConfig {
        model,
        schedule: Schedule::Factor(factor),
        output: OutputConfig { publish_originals: false, fill_edges },
        ..Default::default()
    });
    let mut synthetic = Vec::new();
    for scan in inputs {
        synthetic.extend(engine.push_sweep(scan.clone()).unwrap());
    }
    synthetic.extend(engine.finish().unwrap());
    synthetic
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
    // The real-time NeuroGauss too: its blend, ground re-cast and moving objects move points after the warp.
    let realtime = lidar_upsampler::demo::realtime_settings().unwrap();
    let models = [
        defaults(ModelKind::Rigid),
        defaults(ModelKind::Nearest),
        ModelConfig { kind: ModelKind::Neurogauss, settings: realtime },
    ];
    for model in models {
        let kind = model.kind;
        let synthetic = upsampled(scans.iter().step_by(3), 3, model, true);
        assert_eq!(synthetic.len(), 2 * 3, "{kind:?}: two per interval, three intervals");
        for out in &synthetic {
            assert_eq!(out.kind, OutputKind::Synthetic);
            let worst = worst_range_error_mm(&out.cloud);
            assert!(worst <= 1.0, "{kind:?}: range off ‖xyz‖ by {worst} mm");
        }
    }
}

/// The beams of a KITTI-360 scan, from its point order: the raw HDL-64E scans list the beams one after the other,
/// top to bottom, each in azimuth order, so a beam ends where the azimuth wraps. The last wrap's short tail is
/// the bottom beam's (64 beams, 0 the top one).
fn kitti_beams(scan: &Cloud) -> Vec<u16> {
    let mut beam = 0u16;
    let mut last_azimuth = f32::NAN;
    scan.xyz
        .iter()
        .map(|p| {
            let azimuth = p[1].atan2(p[0]);
            if azimuth - last_azimuth < -std::f32::consts::PI {
                beam = (beam + 1).min(63);
            }
            last_azimuth = azimuth;
            beam
        })
        .collect()
}

/// The scan with its real beams in two fields: `ring`, which the engine keeps true, and `laser`, a name it does
/// not know and carries as it is.
fn with_rings(scan: &Cloud) -> Cloud {
    let beams = kitti_beams(scan);
    let mut attributes = scan.attributes.clone();
    attributes.push(Attribute::new("ring", 1, Column::U16(beams.clone())));
    attributes.push(Attribute::new("laser", 1, Column::U16(beams)));
    Cloud::from_columns(scan.frame_id.clone(), scan.stamp, scan.xyz.clone(), attributes, scan.point_time.clone())
}

#[test]
fn kitti_ring_names_the_beam_of_the_ray_each_synthetic_point_lies_on() {
    let bag = BagReader::open(common::data("kitti360-3000")).unwrap();
    let scans: Vec<Cloud> = bag
        .messages(&["/velodyne_points"])
        .unwrap()
        .take(13)
        .map(|m| with_rings(&decode(&m.unwrap().point_cloud2().unwrap()).unwrap().0))
        .collect();
    let beams_of = |scan: &Cloud| -> Vec<f64> { kitti_beams(scan).into_iter().map(f64::from).collect() };
    // The derived beams are the scan's: 64 of them, their elevations falling from the first to the last.
    for scan in &scans {
        let beams = kitti_beams(scan);
        assert_eq!(beams.last(), Some(&63));
        let mut previous = f32::INFINITY;
        for b in 0..64u16 {
            let mut elevations: Vec<f32> = (scan.xyz.iter().zip(&beams))
                .filter(|(_, &k)| k == b)
                .map(|(p, _)| p[2].atan2((p[0] * p[0] + p[1] * p[1]).sqrt()))
                .collect();
            elevations.sort_by(f32::total_cmp);
            let median = elevations[elevations.len() / 2];
            assert!(median < previous, "beam {b} lies below beam {}", b.saturating_sub(1));
            previous = median;
        }
    }
    // Where the truth is known, the beams a real scan shows name the next real scan's points right: each point
    // of scan k + 1 gets its own beam from the fit to scan k.
    for pair in scans.windows(2) {
        let model = BeamModel::fit(&pair[0].xyz, &beams_of(&pair[0])).unwrap();
        let truth = beams_of(&pair[1]);
        let right = model.beams_of(&pair[1].xyz).iter().zip(&truth).filter(|(a, b)| **a == Some(**b)).count();
        let share = right as f64 / truth.len() as f64;
        assert!(share >= 0.98, "{share:.4} of a real scan's points get their own beam");
    }
    let synthetic = upsampled(scans.iter().step_by(2), 2, defaults(ModelKind::Rigid), false);
    assert!(synthetic.len() >= 4, "{} synthetic scans", synthetic.len());
    for out in &synthetic {
        // The withheld real scan at this stamp shows the beams' rays at t: the beam each synthetic point lies on.
        let truth = scans.iter().find(|s| s.stamp == out.cloud.stamp).expect("a withheld scan at the stamp");
        let on = BeamModel::fit(&truth.xyz, &beams_of(truth)).unwrap().beams_of(&out.cloud.xyz);
        let field = |name: &str| out.cloud.attribute(name).unwrap().values.clone();
        let (Column::U16(ring), Column::U16(laser)) = (field("ring"), field("laser")) else { panic!("u16 fields") };
        let share = |names: &[u16]| {
            let right = names.iter().zip(&on).filter(|(a, b)| Some(f64::from(**a)) == **b).count();
            right as f64 / names.len() as f64
        };
        let (named, carried) = (share(&ring), share(&laser));
        eprintln!("{:?}: ring names the beam for {named:.4}, the carried beam {carried:.4}", out.cloud.stamp);
        assert!(named >= 0.95 && carried < 0.9, "ring names the beam for {named:.4}, the carried one {carried:.4}");
    }
}

/// The simulator knows each beam's elevation exactly (its rays start at the sensor's origin), so the beam a
/// synthetic point lies on is the one whose elevation is nearest the point's.
#[test]
fn simulated_ring_is_the_beam_nearest_in_elevation() {
    let sensor = SensorConfig::default();
    let simulator = Simulator::new(&SceneConfig { vehicles: 6, ..SceneConfig::default() }, sensor.clone());
    let scans: Vec<Cloud> = (0..10)
        .map(|k| {
            let scan = simulator.render_sweep(Time::from_secs_f64(1.0 + 0.1 * k as f64));
            let mut attributes = scan.attributes.clone();
            attributes.push(Attribute::new("laser", 1, scan.attribute("ring").unwrap().values.clone()));
            Cloud::from_columns(
                scan.frame_id.clone(),
                scan.stamp,
                scan.xyz.clone(),
                attributes,
                scan.point_time.clone(),
            )
        })
        .collect();
    // Every scan in, ×3: two synthetic scans per interval.
    let synthetic = upsampled(&scans, 3, defaults(ModelKind::Rigid), true);
    assert_eq!(synthetic.len(), 2 * 9);
    let nearest_beam = |p: &[f32; 3]| {
        let elevation = (p[2] as f64).atan2((p[0] as f64).hypot(p[1] as f64)).to_degrees();
        let off = |b: &usize| (sensor.elevations_deg[*b] - elevation).abs();
        (0..sensor.elevations_deg.len()).min_by(|a, b| off(a).total_cmp(&off(b))).unwrap() as u16
    };
    for out in &synthetic {
        let field = |name: &str| out.cloud.attribute(name).unwrap().values.clone();
        let (Column::U16(ring), Column::U16(laser)) = (field("ring"), field("laser")) else { panic!("u16 fields") };
        let on: Vec<u16> = out.cloud.xyz.iter().map(nearest_beam).collect();
        let share = |names: &[u16]| names.iter().zip(&on).filter(|(a, b)| a == b).count() as f64 / on.len() as f64;
        let (named, carried) = (share(&ring), share(&laser));
        eprintln!("{:?}: ring names the beam for {named:.5}, the carried beam {carried:.5}", out.cloud.stamp);
        assert!(named >= 0.999 && named > carried, "ring names the beam for {named:.5}, the carried one {carried:.5}");
    }
}
