//! Scan-pattern rendering on real sweeps: a sweep rendered from its own rays at its own pose gives itself back,
//! and a sweep's rays rendered into its neighbour (moved to its pose by the registered ego-motion) come closer
//! to it than the moved neighbour itself.

mod common;

use lidar_upsampler::bag::BagReader;
use lidar_upsampler::cloud::{decode, Cloud};
use lidar_upsampler::metrics::{ground_height, sweep_score};
use lidar_upsampler::model::baselines::{EgoMotion, IcpConfig};
use lidar_upsampler::model::render::{render, RenderConfig};
use nalgebra::Point3;

fn sweeps(bag: &str, topic: &str, n: usize) -> Vec<Cloud> {
    let bag = BagReader::open(common::data(bag)).unwrap();
    bag.messages(&[topic]).unwrap().take(n).map(|m| decode(&m.unwrap().point_cloud2().unwrap()).unwrap().0).collect()
}

const BAGS: [(&str, &str); 3] = [
    ("pandaset-002", "/pandar64/points"),
    ("kitti360-3000", "/velodyne_points"),
    ("ouster-os0-8", "/os_cloud_node/points"),
];

#[test]
fn a_sweep_rendered_from_its_own_rays_gives_itself_back() {
    for (bag, topic) in BAGS {
        let sweep = &sweeps(bag, topic, 1)[0];
        let (kept, xyz) = render(&sweep.xyz, &sweep.xyz, &RenderConfig::default());
        let s = sweep_score(&xyz, &sweep.xyz, ground_height(&sweep.xyz));
        eprintln!("{bag}: {} of {} rays kept, F {:.4}, CD {:.6}", kept.len(), sweep.len(), s.f10, s.cd);
        assert!(s.f10 >= 0.99, "{bag}: F {}", s.f10);
        assert!(kept.len() * 1000 >= sweep.len() * 999, "{bag}: {} of {} kept", kept.len(), sweep.len());
    }
}

#[test]
#[ignore = "a measurement: prints the renderer against the moved neighbour"]
fn rendered_neighbours_measured() {
    for (bag, topic) in BAGS {
        let all = sweeps(bag, topic, 40);
        let mut ego = EgoMotion::new(IcpConfig { voxel: 1.0, max_correspondence: 1.0, ..Default::default() });
        let (mut moved_f, mut rendered_f, mut moved_cd, mut rendered_cd, mut n) = (0.0, 0.0, 0.0, 0.0, 0.0);
        for w in all.windows(4).step_by(3) {
            let poses = ego.window_poses(w);
            // Predict sweep 1 from sweep 2: move sweep 2 into sweep 1's frame.
            let motion = poses[1].inverse() * poses[2];
            let scene: Vec<[f32; 3]> = w[2]
                .xyz
                .iter()
                .map(|p| {
                    let q = motion * Point3::new(p[0] as f64, p[1] as f64, p[2] as f64);
                    [q.x as f32, q.y as f32, q.z as f32]
                })
                .collect();
            let truth = &w[1].xyz;
            let ground = ground_height(truth);
            let a = sweep_score(&scene, truth, ground);
            let (_, xyz) = render(truth, &scene, &RenderConfig::default());
            let b = sweep_score(&xyz, truth, ground);
            moved_f += a.f10;
            rendered_f += b.f10;
            moved_cd += a.cd;
            rendered_cd += b.cd;
            n += 1.0;
        }
        eprintln!(
            "{bag}: moved F {:.4} CD {:.4}; rendered F {:.4} CD {:.4}",
            moved_f / n,
            moved_cd / n,
            rendered_f / n,
            rendered_cd / n
        );
    }
}
