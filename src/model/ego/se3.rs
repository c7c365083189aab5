//! Rigid motions on SE(3): the exponential and logarithm maps and geodesic interpolation between two poses.
//!
//! A twist is `[ω, v]` (rotation vector, then translation part); `exp` is the closed form with the left
//! Jacobian V(ω), so interpolating `exp(s · log(T))` moves along the screw from the identity to `T`.

use nalgebra::{Isometry3, Matrix3, Translation3, UnitQuaternion, Vector3, Vector6};

fn hat(w: &Vector3<f64>) -> Matrix3<f64> {
    Matrix3::new(0.0, -w.z, w.y, w.z, 0.0, -w.x, -w.y, w.x, 0.0)
}

/// V(ω) = I + (1 − cos θ)/θ² [ω]× + (θ − sin θ)/θ³ [ω]×², with its Taylor form near θ = 0.
fn left_jacobian(w: &Vector3<f64>) -> Matrix3<f64> {
    let theta2 = w.norm_squared();
    let k = hat(w);
    let (a, b) = if theta2 < 1e-10 {
        (0.5 - theta2 / 24.0, 1.0 / 6.0 - theta2 / 120.0)
    } else {
        let theta = theta2.sqrt();
        ((1.0 - theta.cos()) / theta2, (theta - theta.sin()) / (theta2 * theta))
    };
    Matrix3::identity() + k * a + k * k * b
}

/// The pose reached by following the twist `[ω, v]` for unit time.
pub fn se3_exp(twist: &Vector6<f64>) -> Isometry3<f64> {
    let w = Vector3::new(twist[0], twist[1], twist[2]);
    let v = Vector3::new(twist[3], twist[4], twist[5]);
    let rotation = UnitQuaternion::from_scaled_axis(w);
    Isometry3::from_parts(Translation3::from(left_jacobian(&w) * v), rotation)
}

/// The twist whose exponential is `pose` (rotation angle in [0, π]).
pub fn se3_log(pose: &Isometry3<f64>) -> Vector6<f64> {
    let w = pose.rotation.scaled_axis();
    let v = left_jacobian(&w).try_inverse().unwrap_or_else(Matrix3::identity) * pose.translation.vector;
    Vector6::new(w.x, w.y, w.z, v.x, v.y, v.z)
}

/// `pose` applied to an f32 point (computed in f64).
pub fn transform_point(pose: &Isometry3<f64>, p: &[f32; 3]) -> [f32; 3] {
    let q = pose * nalgebra::Point3::new(p[0] as f64, p[1] as f64, p[2] as f64);
    [q.x as f32, q.y as f32, q.z as f32]
}

/// The pose a fraction `s` of the way from `a` to `b` along the SE(3) geodesic (`s` = 0 gives `a`, 1 gives `b`;
/// above 1 the same screw motion continues: constant velocity).
pub fn interpolate(a: &Isometry3<f64>, b: &Isometry3<f64>, s: f64) -> Isometry3<f64> {
    let delta = a.inverse() * b;
    a * se3_exp(&(se3_log(&delta) * s))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn log_inverts_exp() {
        for twist in [
            Vector6::new(0.1, -0.2, 0.3, 1.0, 2.0, -0.5),
            Vector6::new(0.0, 0.0, 1e-7, 0.3, 0.0, 0.0),
            Vector6::new(2.5, 0.5, -0.4, -3.0, 1.0, 0.2),
        ] {
            let back = se3_log(&se3_exp(&twist));
            assert!((back - twist).norm() < 1e-9, "{back} vs {twist}");
        }
    }

    #[test]
    fn a_quarter_turn_screw_is_halved_correctly() {
        // Yaw by 90° while moving 2 m along x in the rotating frame: the midpoint yaws 45°.
        let a = Isometry3::identity();
        let b = se3_exp(&Vector6::new(0.0, 0.0, std::f64::consts::FRAC_PI_2, 2.0, 0.0, 0.0));
        let mid = interpolate(&a, &b, 0.5);
        assert!((mid.rotation.angle() - std::f64::consts::FRAC_PI_4).abs() < 1e-12);
        let twice = mid * mid;
        assert!((twice.translation.vector - b.translation.vector).norm() < 1e-12);
        assert!(interpolate(&a, &b, 1.0).rotation.angle_to(&b.rotation) < 1e-12);
    }

    #[test]
    fn a_pure_translation_interpolates_linearly() {
        let a = Isometry3::translation(1.0, 0.0, 0.0);
        let b = Isometry3::translation(3.0, 4.0, 0.0);
        let p = interpolate(&a, &b, 0.25);
        assert!((p.translation.vector - Vector3::new(1.5, 1.0, 0.0)).norm() < 1e-12);
    }
}
