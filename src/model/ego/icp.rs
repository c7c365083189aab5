//! Point-to-plane ICP: the rigid motion that best lays one sweep onto another.
//!
//! Both sweeps are voxel-downsampled; target normals come from the principal axes of their nearest neighbours.
//! Each iteration pairs every moved source point with its nearest target point inside a correspondence
//! distance (wide for the first iterations, then tight), weights the pair with a Cauchy kernel, and solves the
//! linearised 6×6 normal equations of Σ w (n·(Tp − q))² for a twist applied on the left.

use nalgebra::{Isometry3, Matrix3, Matrix6, Vector3, Vector6};
use rayon::prelude::*;

use super::se3::{se3_exp, transform_point};
use crate::cloud::sampling::voxel_indices;
use crate::cloud::NearestNeighbors;
use crate::schema::{above, count, real, settings};

settings! {
    /// Point-to-plane ICP between consecutive sweeps; the defaults suit 32–128 beam automotive LiDAR sweeps
    /// 0.1–0.4 s apart.
    #[derive(Copy)]
    pub struct IcpConfig {
        /// Voxel edge for downsampling both sweeps: coarser registers fewer points, a few cm less accurately.
        pub voxel: f32 = 1.0 => above(0.0, 100.0).unit("m"),
        /// Fewest points a sweep is registered with: one that keeps fewer at `voxel` (a sensor of few beams) is
        /// downsampled finer, at the voxel that keeps about this many (0: `voxel` for every sweep).
        pub min_points: usize = 0 => count(0, 1_000_000),
        /// Neighbours used to estimate a target point's normal.
        pub normal_neighbors: usize = 10 => count(3, 100).advanced(),
        /// Final correspondence distance; the first `coarse_iterations` use three times this.
        pub max_correspondence: f32 = 1.0 => above(0.0, 1000.0).unit("m").advanced(),
        /// Iterations at three times the correspondence distance first (a step under `tolerance` there moves on
        /// to the final distance at once).
        pub coarse_iterations: usize = 4 => count(0, 10_000).advanced(),
        /// Iteration limit per sweep pair (point to plane; a blind pair's point-to-point pass has its own).
        pub max_iterations: usize = 12 => count(1, 10_000).advanced(),
        /// Stop when the update's rotation (rad) and translation (m) are both below this.
        pub tolerance: f64 = 1e-4 => above(0.0, 1.0).advanced(),
        /// A point-to-plane problem is blind along a direction when the smallest eigenvalue of its translation
        /// block is below this share of the largest (few beams: every normal is a ring's or the ground's);
        /// such a pair is registered point to point instead, with a wide gate. 0: never.
        pub degenerate_below: f64 = 0.14 => real(0.0, 1.0).advanced(),
    }
}

/// The finest [`IcpConfig::min_points`] makes a voxel, as a share of the configured one.
pub const MIN_POINTS_SHRINK: f32 = 0.25;

/// The outcome of one registration.
#[derive(Debug, Clone, PartialEq)]
pub struct Registration {
    /// Maps source coordinates into target coordinates.
    pub pose: Isometry3<f64>,
    /// Fraction of source points with a correspondence at the end.
    pub inlier_fraction: f64,
    /// Root-mean-square point-to-plane residual of the inliers (m).
    pub rmse: f64,
    pub iterations: usize,
    /// Smallest over largest eigenvalue of the last iteration's translation block (Σ w n nᵀ over the inliers):
    /// 1 when the normals pin every direction alike, near 0 when the problem cannot see one; `None` when no
    /// iteration had inliers enough to solve.
    pub conditioning: Option<f64>,
}

impl Registration {
    /// Whether the point-to-plane problem was too blind along some direction to trust (`degenerate_below`).
    pub fn is_degenerate(&self, config: &IcpConfig) -> bool {
        self.conditioning.is_some_and(|c| c < config.degenerate_below)
    }
}

/// A target sweep prepared for registration: downsampled points, their normals and a k-d tree.
pub struct PointToPlaneIcp {
    config: IcpConfig,
    points: Vec<[f32; 3]>,
    normals: Vec<Vector3<f64>>,
    tree: NearestNeighbors,
}

pub(super) fn downsample(xyz: &[[f32; 3]], voxel: f32) -> Vec<[f32; 3]> {
    voxel_indices(xyz, voxel).into_iter().map(|i| xyz[i]).collect()
}

/// The unit normal of the surface through `points[neighbours]`: the direction of their least spread.
pub(crate) fn normal_of(points: &[[f32; 3]], neighbours: &[u32]) -> Vector3<f64> {
    let centre =
        neighbours.iter().fold(Vector3::zeros(), |acc, &j| acc + to_vec(&points[j as usize])) / neighbours.len() as f64;
    let mut cov = Matrix3::zeros();
    for &j in neighbours {
        let d = to_vec(&points[j as usize]) - centre;
        cov += d * d.transpose();
    }
    least_spread_axis(&cov)
}

/// The unit eigenvector of the smallest eigenvalue of the symmetric `cov`, in closed form: the eigenvalues from
/// the characteristic cubic (trigonometric solution), then the eigenvector as the longest cross product of two
/// rows of `cov − λ I`. An iterative solver (nalgebra's `SymmetricEigen`) costs ~10× as much, and a sweep's
/// normals are a third of preparing an ICP target. Where the smallest eigenvalue is (near) double — points on a
/// line — every direction across the line is as good, and one of them is returned; with no spread at all (all
/// points at one spot) or a matrix that is not finite, z (nalgebra gave x for the zero matrix).
fn least_spread_axis(cov: &Matrix3<f64>) -> Vector3<f64> {
    let off = cov[(0, 1)].powi(2) + cov[(0, 2)].powi(2) + cov[(1, 2)].powi(2);
    let diagonal = Vector3::new(cov[(0, 0)], cov[(1, 1)], cov[(2, 2)]);
    let scale = diagonal.abs().max().max(off.sqrt());
    if !(scale > 0.0 && scale.is_finite() && off.is_finite() && cov.trace().is_finite()) {
        // No spread at all (or not finite): no direction is better than another.
        return Vector3::z();
    }
    if off <= 1e-30 * scale * scale {
        // Diagonal: the axis of the smallest diagonal entry.
        return Vector3::ith(diagonal.imin(), 1.0);
    }
    let mean = cov.trace() / 3.0;
    let shifted = cov - Matrix3::identity() * mean;
    let p = ((shifted.norm_squared()) / 6.0).sqrt();
    let half_det = (shifted / p).determinant() / 2.0;
    let phi = half_det.clamp(-1.0, 1.0).acos() / 3.0;
    let smallest = mean + 2.0 * p * (phi + 2.0 * std::f64::consts::FRAC_PI_3).cos();
    let m = cov - Matrix3::identity() * smallest;
    let rows = [m.row(0).transpose(), m.row(1).transpose(), m.row(2).transpose()];
    let crosses = [rows[0].cross(&rows[1]), rows[0].cross(&rows[2]), rows[1].cross(&rows[2])];
    let best = crosses.iter().max_by(|a, b| a.norm_squared().total_cmp(&b.norm_squared())).expect("three");
    if best.norm_squared() > 1e-20 * scale.powi(4) {
        return best.normalize();
    }
    // A double smallest eigenvalue: any direction across the longest row (the largest eigenvalue's axis).
    let row = rows.iter().max_by(|a, b| a.norm_squared().total_cmp(&b.norm_squared())).expect("three");
    if row.norm_squared() <= 1e-30 * scale * scale {
        return Vector3::z();
    }
    let least_aligned = Vector3::ith(row.iamin(), 1.0);
    row.cross(&least_aligned).normalize()
}

pub(super) fn to_vec(p: &[f32; 3]) -> Vector3<f64> {
    Vector3::new(p[0] as f64, p[1] as f64, p[2] as f64)
}

impl PointToPlaneIcp {
    pub fn new(target: &[[f32; 3]], mut config: IcpConfig) -> Self {
        let mut points = downsample(target, config.voxel);
        if points.len() < config.min_points && !points.is_empty() {
            // A ring's samples number about its length over the voxel: the voxel that keeps `min_points`, at
            // most four times finer (a compact sweep, all in a few voxels, is not kept whole).
            config.voxel *= (points.len() as f32 / config.min_points as f32).max(MIN_POINTS_SHRINK);
            points = downsample(target, config.voxel);
        }
        let tree = NearestNeighbors::new(&points);
        let k = config.normal_neighbors.min(points.len()).max(1);
        let normals = if points.len() >= 3 {
            let knn = tree.k_nearest(&points, k);
            (0..points.len()).into_par_iter().map(|i| normal_of(&points, knn.row(i).0)).collect()
        } else {
            vec![Vector3::z(); points.len()]
        };
        Self { config, points, normals, tree }
    }

    /// The voxel the target was downsampled at (finer than the configured one for a sparse sweep).
    pub fn voxel(&self) -> f32 {
        self.config.voxel
    }

    /// The target's downsampled points (what [`PointToPlaneIcp::register_downsampled`] takes as a source).
    pub fn points(&self) -> &[[f32; 3]] {
        &self.points
    }

    /// Registers `source` onto the target, starting from `initial` (source → target).
    pub fn register(&self, source: &[[f32; 3]], initial: Isometry3<f64>) -> Registration {
        self.register_downsampled(&downsample(source, self.config.voxel), initial)
    }

    /// [`PointToPlaneIcp::register`] for a source already downsampled at the target's voxel ([`Self::voxel`]).
    pub fn register_downsampled(&self, source: &[[f32; 3]], initial: Isometry3<f64>) -> Registration {
        let mut pose = initial;
        let mut last = (0.0, 0.0);
        let mut iterations = 0;
        let mut conditioning = None;
        if self.points.len() < 6 || source.len() < 6 {
            return Registration { pose, inlier_fraction: 0.0, rmse: f64::INFINITY, iterations, conditioning };
        }
        let mut coarse_left = self.config.coarse_iterations;
        for iteration in 0..self.config.max_iterations {
            iterations = iteration + 1;
            let coarse = coarse_left > 0;
            coarse_left = coarse_left.saturating_sub(1);
            let max_d = self.config.max_correspondence as f64 * if coarse { 3.0 } else { 1.0 };
            let moved: Vec<[f32; 3]> = source.iter().map(|p| transform_point(&pose, p)).collect();
            let nearest = self.tree.nearest(&moved);
            let kernel = max_d / 3.0;
            let (h, g, count, sq) = (0..moved.len())
                .into_par_iter()
                .filter(|&i| (nearest.sq_dist[i] as f64) < max_d * max_d)
                .fold(
                    || (Matrix6::<f64>::zeros(), Vector6::<f64>::zeros(), 0usize, 0.0f64),
                    |(mut h, mut g, count, sq), i| {
                        let j = nearest.index[i] as usize;
                        let p = to_vec(&moved[i]);
                        let n = self.normals[j];
                        let r = n.dot(&(p - to_vec(&self.points[j])));
                        let w = 1.0 / (1.0 + (r / kernel).powi(2));
                        let c = p.cross(&n);
                        let jac = Vector6::new(c.x, c.y, c.z, n.x, n.y, n.z);
                        h += jac * jac.transpose() * w;
                        g += jac * (w * r);
                        (h, g, count + 1, sq + r * r)
                    },
                )
                .reduce(
                    || (Matrix6::zeros(), Vector6::zeros(), 0, 0.0),
                    |a, b| (a.0 + b.0, a.1 + b.1, a.2 + b.2, a.3 + b.3),
                );
            last = (count as f64 / moved.len() as f64, (sq / count.max(1) as f64).sqrt());
            if count < 6 {
                break;
            }
            conditioning = Some(translation_conditioning(&h));
            let Some(step) = h.cholesky().map(|c| c.solve(&(-g))) else { break };
            pose = se3_exp(&step) * pose;
            let small = settled(&step, self.config.tolerance);
            // Settled at the wide distance: on to the tight one at once; settled there: done.
            if small && coarse {
                coarse_left = 0;
            } else if small {
                break;
            }
        }
        Registration { pose, inlier_fraction: last.0, rmse: last.1, iterations, conditioning }
    }
}

/// Whether an update `step` (rotation, then translation) is below `tolerance` in both parts: the iteration settled.
pub(super) fn settled(step: &Vector6<f64>, tolerance: f64) -> bool {
    step.fixed_rows::<3>(0).norm() < tolerance && step.fixed_rows::<3>(3).norm() < tolerance
}

/// Smallest over largest eigenvalue of the translation block of a point-to-plane normal matrix (0 when it is
/// zero or not finite).
fn translation_conditioning(h: &Matrix6<f64>) -> f64 {
    let block: Matrix3<f64> = h.fixed_view::<3, 3>(3, 3).into_owned();
    if !block.iter().all(|v| v.is_finite()) {
        return 0.0;
    }
    let eigenvalues = block.symmetric_eigenvalues();
    let largest = eigenvalues.max();
    if largest > 0.0 {
        (eigenvalues.min() / largest).max(0.0)
    } else {
        0.0
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::{Point3, SymmetricEigen, Translation3, UnitQuaternion};

    #[test]
    fn the_least_spread_axis_is_the_iterative_solvers_smallest_eigenvector() {
        // Covariances R diag(l) Rᵀ of many rotations and spreads: surfaces (one small eigenvalue), edges, blobs.
        let mut worst: f64 = 1.0;
        for i in 0..500 {
            let t = i as f64;
            let rotation = UnitQuaternion::from_euler_angles(0.37 * t, 1.3 * t.sin(), 0.11 * t * t);
            let spreads = [1.0 + (0.7 * t).sin().abs() * 4.0, 0.3 + (1.1 * t).cos().abs(), 1e-4 * (i % 7) as f64];
            let r = rotation.to_rotation_matrix().into_inner();
            let cov = r * Matrix3::from_diagonal(&Vector3::from(spreads)) * r.transpose();
            let eig = SymmetricEigen::new(cov);
            let truth = eig.eigenvectors.column(eig.eigenvalues.imin()).into_owned();
            let axis = least_spread_axis(&cov);
            assert!((axis.norm() - 1.0).abs() < 1e-9);
            worst = worst.min(axis.dot(&truth).abs());
        }
        assert!(worst > 1.0 - 1e-9, "worst |cos| {worst}");
        // Degenerate cases: a diagonal matrix, a line (double zero eigenvalue), zero, not finite.
        assert_eq!(least_spread_axis(&Matrix3::from_diagonal(&Vector3::new(2.0, 0.5, 1.0))), Vector3::y());
        let line = Vector3::new(1.0, 2.0, 2.0) / 3.0;
        let across = least_spread_axis(&(line * line.transpose()));
        assert!(across.dot(&line).abs() < 1e-9 && (across.norm() - 1.0).abs() < 1e-9, "{across:?}");
        assert_eq!(least_spread_axis(&Matrix3::zeros()), Vector3::z());
        assert!(least_spread_axis(&Matrix3::repeat(f64::NAN)).iter().all(|v| v.is_finite()));
    }

    /// A corner of a room: floor and two walls, sampled on a grid (a shape that pins all six degrees of freedom).
    fn room() -> Vec<[f32; 3]> {
        let mut pts = Vec::new();
        for i in 0..60 {
            for j in 0..60 {
                let (a, b) = (i as f32 * 0.2, j as f32 * 0.2);
                pts.push([a, b, 0.0]);
                pts.push([a, 0.0, b * 0.5]);
                pts.push([0.0, a, b * 0.5]);
                pts.push([a, 12.0, b * 0.3]);
            }
        }
        pts
    }

    #[test]
    fn a_sweep_of_few_points_is_downsampled_finer_down_to_a_quarter_of_the_voxel() {
        // Eight rings of 360 points (1° apart) at 10 m: at 2 m voxels a ring keeps about 31 voxels.
        let rings: Vec<[f32; 3]> = (0..8)
            .flat_map(|ring| {
                (0..360).map(move |k| {
                    let (az, z) = ((k as f32).to_radians(), -1.0 + 0.3 * ring as f32);
                    [10.0 * az.cos(), 10.0 * az.sin(), z]
                })
            })
            .collect();
        let at = |voxel: f32, min_points: usize| {
            let icp = PointToPlaneIcp::new(&rings, IcpConfig { voxel, min_points, ..Default::default() });
            (icp.voxel(), icp.points().len())
        };
        let (voxel, coarse) = at(2.0, 0);
        assert_eq!(voxel, 2.0, "min_points 0: the configured voxel");
        let (finer, kept) = at(2.0, 2 * coarse);
        assert!((finer - 1.0).abs() < 0.05, "twice the points: half the voxel, {finer}");
        assert!(kept as f32 > 1.6 * coarse as f32, "{kept} points against {coarse}");
        let (finest, _) = at(2.0, 100 * coarse);
        assert_eq!(finest, 2.0 * MIN_POINTS_SHRINK, "at most four times finer");
        // Enough points already: unchanged; one point: no change worth making, and no panic.
        assert_eq!(at(2.0, coarse / 2).0, 2.0);
        let lone = PointToPlaneIcp::new(&rings[..1], IcpConfig { voxel: 2.0, min_points: 300, ..Default::default() });
        assert_eq!(lone.points().len(), 1);
    }

    #[test]
    fn recovers_a_known_motion() {
        let target = room();
        let truth = Isometry3::from_parts(
            Translation3::new(0.4, -0.25, 0.05),
            UnitQuaternion::from_euler_angles(0.01, -0.02, 0.06),
        );
        // source = truth⁻¹ · target, so registering source onto target must give `truth`.
        let inverse = truth.inverse();
        let source: Vec<[f32; 3]> = target
            .iter()
            .map(|p| {
                let q = inverse * Point3::new(p[0] as f64, p[1] as f64, p[2] as f64);
                [q.x as f32, q.y as f32, q.z as f32]
            })
            .collect();
        let icp = PointToPlaneIcp::new(&target, IcpConfig { voxel: 0.1, ..Default::default() });
        let found = icp.register(&source, Isometry3::identity());
        let error = found.pose.inverse() * truth;
        assert!(error.translation.vector.norm() < 0.02, "translation error {}", error.translation.vector.norm());
        assert!(error.rotation.angle() < 0.002, "rotation error {}", error.rotation.angle());
        assert!(found.inlier_fraction > 0.8);
        // Too few points to solve: no conditioning, so not blind either.
        let nothing = icp.register(&source[..3], Isometry3::identity());
        assert_eq!(nothing.conditioning, None);
        assert!(!nothing.is_degenerate(&IcpConfig::default()));
    }

    #[test]
    fn the_conditioning_is_the_translation_blocks_eigenvalue_ratio() {
        let mut h = Matrix6::<f64>::identity() * 7.0;
        let rotation = UnitQuaternion::from_euler_angles(0.3, -0.7, 1.1).to_rotation_matrix().into_inner();
        let block = rotation * Matrix3::from_diagonal(&Vector3::new(4.0, 2.0, 1.0)) * rotation.transpose();
        h.fixed_view_mut::<3, 3>(3, 3).copy_from(&block);
        assert!((translation_conditioning(&h) - 0.25).abs() < 1e-12);
        assert_eq!(translation_conditioning(&Matrix6::zeros()), 0.0);
        assert_eq!(translation_conditioning(&Matrix6::repeat(f64::NAN)), 0.0);
    }

    #[test]
    fn a_floor_and_one_wall_cannot_see_along_the_wall() {
        // Normals up and across the wall only: a shift along it changes no residual.
        let mut corridor = Vec::new();
        for i in 0..60 {
            for j in 0..60 {
                let (a, b) = (i as f32 * 0.2, j as f32 * 0.2);
                corridor.push([a, b, 0.0]);
                corridor.push([a, 12.0, b * 0.3]);
            }
        }
        let config = IcpConfig { voxel: 0.1, ..Default::default() };
        let blind = PointToPlaneIcp::new(&corridor, config).register(&corridor, Isometry3::identity());
        assert!(blind.conditioning.unwrap() < 1e-3 && blind.is_degenerate(&config), "{:?}", blind.conditioning);
        // The room's three walls and floor pin every direction.
        let room = room();
        let seeing = PointToPlaneIcp::new(&room, config).register(&room, Isometry3::identity());
        assert!(seeing.conditioning.unwrap() > 0.3 && !seeing.is_degenerate(&config), "{:?}", seeing.conditioning);
    }
}
