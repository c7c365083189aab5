//! The ring spacing read from real sweeps (`src/model/assembly/ring_gap.rs`), and the drawing rule it sets: the
//! shared bags' sensors fall on the sides of [`AssemblyConfig::sparse_ring_gap`] and of the every-ray bound (twice
//! [`RenderConfig::max_angle_deg`]) their scores say they should (docs/design.md, "Assembly").

mod common;

use lidar_upsampler::model::assembly::ring_gap::ring_gap_deg;
use lidar_upsampler::model::assembly::{AssemblyConfig, RenderConfig};

/// The median ring gap of every sweep of `bag`'s `topic`: the smallest and the largest.
fn gaps(bag: &str, topic: &str) -> (f32, f32) {
    let clouds = common::clouds(common::data(bag), topic);
    assert!(!clouds.is_empty());
    let gaps: Vec<f32> = clouds.iter().map(|c| ring_gap_deg(&c.xyz).expect("rings")).collect();
    (gaps.iter().copied().fold(f32::INFINITY, f32::min), gaps.iter().copied().fold(0.0, f32::max))
}

#[test]
fn each_shared_sensor_has_the_ring_gap_of_its_beams() {
    let threshold = AssemblyConfig::default().sparse_ring_gap;
    let every_ray_below = 2.0 * RenderConfig::default().max_angle_deg;
    // Pandar64: 0.167° between the rings of its dense band: moved sweeps, the far field rendered.
    let (lo, hi) = gaps("pandaset-002", "/pandar64/points");
    assert!(lo > 0.1 && hi < 0.2 && hi < threshold, "PandaSet {lo}..{hi}");
    // HDL-64E: 0.33° (upper block) to 0.5° (lower block) apart; moved too.
    let (lo, hi) = gaps("kitti360-3000", "/velodyne_points");
    assert!(lo > 0.35 && hi < 0.55 && hi < threshold, "KITTI-360 {lo}..{hi}");
    // Every 4th of the HDL-64E's lasers: rings about four times as far apart; sparse, every ray rendered.
    let (lo, hi) = gaps("kitti360-3000-16", "/velodyne_points");
    assert!(lo > 0.8 && lo > threshold && hi < 2.0 && hi < every_ray_below, "KITTI-360 at 16 beams {lo}..{hi}");
    // OS0-8: 8 beams over 90°; sparse, too far apart for a ray between two rings to reach either.
    let (lo, hi) = gaps("ouster-os0-8", "/os_cloud_node/points");
    assert!(lo > 9.0 && hi < 14.0 && lo > every_ray_below, "OS0-8 {lo}..{hi}");
}
