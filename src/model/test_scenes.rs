//! Small synthetic scenes shared by the models' tests: a blob of points translating at constant velocity, a box
//! room and a street of pillars seen by a moving sensor, the check every learned model must pass on the blob (a
//! short fit beats copy-nearest at the interval midpoint), and the papers' model settings the networks' tests
//! start from.

use crate::cloud::{Cloud, Time};
use crate::metrics::chamfer;
use crate::model::{ModelSettings, SceneModel};

/// The papers' model: no ego-motion, no moving-point test or objects, and the nearer frame warped to t alone
/// (no rendering, blend, ground re-cast); `residual` sets the network's fit.
pub fn papers_way(residual: impl FnOnce(&mut crate::model::residual::ResidualConfig)) -> ModelSettings {
    let mut s = ModelSettings::default();
    s.ego_motion.enabled = false;
    s.objects.enabled = false;
    s.residual.moving_points.enabled = false;
    s.assembly.render.enabled = false;
    s.assembly.blend.enabled = false;
    s.assembly.ground_rays.enabled = false;
    residual(&mut s.residual);
    s
}

/// `n` points on a unit sphere-like blob, shifted by `shift` along x.
pub fn blob(n: usize, shift: f32) -> Vec<[f32; 3]> {
    (0..n)
        .map(|i| {
            let a = i as f32 * 0.61;
            let b = i as f32 * 0.37;
            [a.cos() * b.sin() + shift, a.sin() * b.sin(), b.cos()]
        })
        .collect()
}

/// A floor and one wall sampled at random spots (`seed`), and pillars at irregular spacing beside them, their
/// faces every 0.1 m: a street, as two sweeps from different spots sample it.
pub fn street(seed: u64) -> Vec<[f32; 3]> {
    let mut state = seed.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
    let mut uniform = move || {
        state = state.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
        (state >> 40) as f32 / (1u64 << 24) as f32
    };
    let mut points = Vec::new();
    for _ in 0..400 {
        points.push([12.0 * uniform(), 6.0 * uniform(), 0.0]);
        points.push([12.0 * uniform(), 6.0, 3.0 * uniform()]);
    }
    for x in [1.0, 2.7, 5.1, 6.4, 9.5] {
        for k in 0..20 {
            let z = 0.1 * k as f32;
            for m in 0..6 {
                let u = 0.1 * m as f32;
                points.extend([[x + u, 3.0, z], [x + u, 3.6, z], [x, 3.0 + u, z], [x + 0.6, 3.0 + u, z]]);
            }
        }
    }
    points
}

/// Sweep `k` of [`street`] (its floor and wall sampled afresh for each sweep) seen from a sensor that moves 0.6 m per
/// 0.1 s along x.
pub fn street_sweep(k: i64) -> Cloud {
    let xyz = street(k as u64 + 1).into_iter().map(|p| [p[0] - 0.6 * k as f32, p[1], p[2]]).collect();
    Cloud::from_xyz("l", Time::from_nanos(k * 100_000_000), xyz)
}

/// Sweep `k` of a static box room (floor and three walls, 0.25 m grid) seen from a sensor that moves 0.3 m per
/// 0.1 s along x: the room's points sit 0.3·k further back.
pub fn room_sweep(k: i64) -> Cloud {
    let mut pts = Vec::new();
    for a in 0..80 {
        for b in 0..40 {
            let (u, v) = (a as f32 * 0.25 - 10.0, b as f32 * 0.25);
            pts.push([u, v - 5.0, -1.5]);
            pts.push([u, 8.0, v * 0.3 - 1.5]);
            pts.push([12.0, u * 0.5, v * 0.3 - 1.5]);
            pts.push([u, -6.0 + v * 0.05, v * 0.3 - 1.5]);
        }
    }
    let shift = 0.3 * k as f32;
    let xyz = pts.into_iter().map(|p| [p[0] - shift, p[1], p[2]]).collect();
    Cloud::from_xyz("l", Time::from_nanos(k * 100_000_000), xyz)
}

/// Sweep `k` of a 300-point blob moving 0.3 along x per 0.1 s.
pub fn translating_blob(k: i64) -> Cloud {
    Cloud::from_xyz("o", Time::from_nanos(k * 100_000_000), blob(300, 0.3 * k as f32))
}

/// Sweep `k` of a 300-point blob accelerating along x from rest: shifted 0.02·k² after k × 0.1 s.
pub fn accelerating_blob(k: i64) -> Cloud {
    Cloud::from_xyz("o", Time::from_nanos(k * 100_000_000), blob(300, 0.02 * (k * k) as f32))
}

/// Fits `model` to sweeps 0, 3, 6, 9 of the translating blob and checks that the loss at least halves and that
/// the predicted sweep 4 is more than twice as close (CD) to the truth as copy-nearest.
pub fn assert_learns_a_translation(model: &mut dyn SceneModel) {
    let window: Vec<std::sync::Arc<Cloud>> = (0..4).map(|k| translating_blob(3 * k)).map(std::sync::Arc::new).collect();
    let report = model.fit(&window).unwrap();
    assert!(!report.diverged);
    assert!(report.losses.last().unwrap() < &(report.losses[0] * 0.5), "{:?}", &report.losses[..3]);
    let truth = translating_blob(4);
    let predicted = model.predict(truth.stamp).unwrap();
    assert_eq!(predicted.stamp, truth.stamp);
    let cd_model = chamfer(&predicted.xyz, &truth.xyz);
    let cd_nearest = chamfer(&window[1].xyz, &truth.xyz);
    assert!(cd_model < 0.5 * cd_nearest, "model {cd_model} vs nearest {cd_nearest}");
}
