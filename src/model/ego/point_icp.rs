//! Point-to-point ICP with a wide gate: the registration for the pairs where point-to-plane is blind.
//!
//! With few beams a sweep's normals are its rings' and the ground's: they agree, the point-to-plane problem cannot
//! see the direction of travel, and it settles at almost no motion (the ground rings, which travel with the
//! sensor, match best there). Point-to-point residuals need no normals; with a gate of several metres and a
//! robust kernel the walls and poles that a sparse sensor does see pull the sweep to where they overlap — the
//! approach of KISS-ICP (its point-to-point residual, wide adaptive gate and robust kernel), scan to scan here.
//! The target is kept at half the registration voxel so that a source point finds a sample of the surface near
//! it rather than one a voxel away.

use nalgebra::{Isometry3, Matrix6, Vector3, Vector6};
use rayon::prelude::*;

use super::icp::{downsample, settled, to_vec, IcpConfig};
use super::se3::{se3_exp, transform_point};
use crate::cloud::NearestNeighbors;

/// Gate of the wide stage, in units of the configured correspondence distance: a sparse sensor's pair 0.2 s
/// apart is 1–2 m off at the constant-velocity guess, and its nearest walls several metres apart.
const WIDE_GATE: f64 = 6.0;
/// Gate of the final stage, in the same units.
const FINAL_GATE: f64 = 2.0;
/// Iterations at the wide gate (fewer when a step is below the tolerance) and in all.
const WIDE_ITERATIONS: usize = 40;
const ITERATIONS: usize = 60;

/// Registers `source` (downsampled at the configured voxel) onto the sweep `target` from `initial`, point to
/// point: the pose maps source coordinates into target coordinates. `None` when either cloud has too few points, or
/// an iteration too few pairs within its gate to solve (the caller keeps what it had).
pub fn register_point_to_point(
    target: &[[f32; 3]],
    source: &[[f32; 3]],
    initial: Isometry3<f64>,
    config: &IcpConfig,
) -> Option<Isometry3<f64>> {
    let target = downsample(target, config.voxel * 0.5);
    if target.len() < 6 || source.len() < 6 {
        return None;
    }
    let tree = NearestNeighbors::new(&target);
    let mut pose = initial;
    let mut wide_left = WIDE_ITERATIONS;
    for _ in 0..ITERATIONS {
        let wide = wide_left > 0;
        wide_left = wide_left.saturating_sub(1);
        let gate = config.max_correspondence as f64 * if wide { WIDE_GATE } else { FINAL_GATE };
        let moved: Vec<[f32; 3]> = source.iter().map(|p| transform_point(&pose, p)).collect();
        let nearest = tree.nearest(&moved);
        let kernel = gate / 3.0;
        let (h, g, count) = (0..moved.len())
            .into_par_iter()
            .filter(|&i| (nearest.sq_dist[i] as f64) < gate * gate)
            .fold(
                || (Matrix6::<f64>::zeros(), Vector6::<f64>::zeros(), 0usize),
                |(mut h, mut g, count), i| {
                    let p = to_vec(&moved[i]);
                    let r = p - to_vec(&target[nearest.index[i] as usize]);
                    let w = 1.0 / (1.0 + r.norm_squared() / (kernel * kernel));
                    // Residual component a against a left twist (ω, v): ∂r_a = (p × e_a)·ω + v_a.
                    for a in 0..3 {
                        let e = Vector3::ith(a, 1.0);
                        let c = p.cross(&e);
                        let jac = Vector6::new(c.x, c.y, c.z, e.x, e.y, e.z);
                        h += jac * jac.transpose() * w;
                        g += jac * (w * r[a]);
                    }
                    (h, g, count + 1)
                },
            )
            .reduce(|| (Matrix6::zeros(), Vector6::zeros(), 0), |a, b| (a.0 + b.0, a.1 + b.1, a.2 + b.2));
        if count < 6 {
            return None;
        }
        let step = h.cholesky()?.solve(&(-g));
        pose = se3_exp(&step) * pose;
        let small = settled(&step, config.tolerance);
        if small && wide {
            wide_left = 0;
        } else if small {
            break;
        }
    }
    Some(pose)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::ego::{transform_point, PointToPlaneIcp};
    use crate::model::test_scenes::street;
    use nalgebra::{Translation3, UnitQuaternion};

    #[test]
    fn recovers_a_metre_of_travel_from_the_identity() {
        let config = IcpConfig { voxel: 0.2, ..Default::default() };
        let target = street(1);
        let truth =
            Isometry3::from_parts(Translation3::new(1.2, 0.05, 0.0), UnitQuaternion::from_euler_angles(0.0, 0.0, 0.02));
        let inverse = truth.inverse();
        // The source samples the street at other spots, as a sensor that moved does.
        let source: Vec<[f32; 3]> = street(2).iter().map(|p| transform_point(&inverse, p)).collect();
        let prepared = PointToPlaneIcp::new(&source, config);
        let found = register_point_to_point(&target, prepared.points(), Isometry3::identity(), &config).unwrap();
        let error = found.inverse() * truth;
        assert!(error.translation.vector.norm() < 0.05, "translation error {}", error.translation.vector.norm());
        assert!(error.rotation.angle() < 0.01, "rotation error {}", error.rotation.angle());
        // Too few points to register, or none within the gate: nothing.
        let initial = Isometry3::translation(0.3, 0.0, 0.0);
        assert_eq!(register_point_to_point(&target[..4], prepared.points(), initial, &config), None);
        let far = Isometry3::translation(500.0, 0.0, 0.0);
        assert_eq!(register_point_to_point(&target, prepared.points(), far, &config), None);
    }
}
