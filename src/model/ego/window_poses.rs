//! The window's poses: the pose of every sweep's sensor frame in the first sweep's frame, from pairwise
//! point-to-plane ICP between consecutive sweeps — each pair registered once; a pair whose point-to-plane problem
//! is degenerate is registered point to point instead.
//!
//! A window slides by one sweep, so three of its four consecutive pairs were registered for the previous window:
//! their steps are kept (keyed by the two stamps) and only the newest pair is registered, from a constant-velocity
//! guess (the previous step). The newest sweep's prepared ICP target (downsampled points, normals, k-d tree) is kept
//! for the next pair. Everything is bounded: [`KEPT_STEPS`] steps and one target.

use std::collections::VecDeque;
use std::sync::Arc;

use nalgebra::Isometry3;

use super::icp::PointToPlaneIcp;
use super::point_icp::register_point_to_point;
use super::EgoMotionConfig;
use crate::cloud::{Cloud, Time};
use crate::model::stages::Stage;
use crate::model::{MotionAhead, WindowTimes, WINDOW_LEN};

/// Registered steps kept between windows (a window needs three; the rest allow a small reordering).
pub const KEPT_STEPS: usize = 8;

/// One registered pair: the pose of sweep `to` in the frame of sweep `from`.
#[derive(Debug, Clone, Copy)]
struct Step {
    from: Time,
    to: Time,
    pose: Isometry3<f64>,
}

/// The registration state carried from window to window.
pub struct EgoMotion {
    config: EgoMotionConfig,
    /// Poses of the next window's sweeps in a fixed frame (`/tf`), used instead of registration once.
    given: Option<[Isometry3<f64>; WINDOW_LEN]>,
    /// The sensor's motion to a stamp after the fitted window (`/tf`), for the forecast at that stamp.
    ahead: Option<MotionAhead>,
    steps: VecDeque<Step>,
    target: Option<(Time, PointToPlaneIcp)>,
    /// Pairs registered since construction (a measure of the cache's work).
    registrations: u64,
    /// Of those, the pairs whose point-to-plane problem was degenerate and that were registered point to point.
    degenerate: u64,
}

impl EgoMotion {
    pub fn new(config: EgoMotionConfig) -> Self {
        Self { config, given: None, ahead: None, steps: VecDeque::new(), target: None, registrations: 0, degenerate: 0 }
    }

    /// Pairs registered so far (the others came from the cache).
    pub fn registrations(&self) -> u64 {
        self.registrations
    }

    /// Pairs registered point to point because point-to-plane was blind along a direction.
    pub fn degenerate_registrations(&self) -> u64 {
        self.degenerate
    }

    /// Forgets every kept step and target (the stream broke).
    pub fn reset(&mut self) {
        self.given = None;
        self.ahead = None;
        self.steps.clear();
        self.target = None;
    }

    fn kept(&self, from: Time, to: Time) -> Option<Isometry3<f64>> {
        self.steps.iter().find(|s| s.from == from && s.to == to).map(|s| s.pose)
    }

    /// Sets the sensor poses (in a fixed frame) of the next window's sweeps: that window's poses come from them,
    /// not from registration.
    pub fn set_given(&mut self, poses: Option<[Isometry3<f64>; WINDOW_LEN]>) {
        self.given = poses;
    }

    /// Sets the sensor's motion from the fitted window's newest sweep to a stamp after it (`/tf`): the pose
    /// [`Self::pose_at`] gives at that stamp. Returns whether it is used (not with ego-motion off).
    pub fn set_ahead(&mut self, ahead: Option<MotionAhead>) -> bool {
        self.ahead = ahead;
        self.config.enabled && ahead.is_some()
    }

    /// The sensor's pose at `stamp` in the first sweep's frame, given the window's `poses`: after the newest
    /// sweep, moved from it by the motion [`Self::set_ahead`] gave for that stamp where there is one; otherwise
    /// interpolated or continued from the poses ([`WindowTimes::pose_at`]).
    pub fn pose_at(&self, times: &WindowTimes, poses: &[Isometry3<f64>; WINDOW_LEN], stamp: Time) -> Isometry3<f64> {
        let newest = WINDOW_LEN - 1;
        match self.ahead {
            Some(ahead) if self.config.enabled && ahead.stamp == stamp && stamp > times.stamps[newest] => {
                poses[newest] * ahead.from_newest
            }
            _ => times.pose_at(poses, stamp),
        }
    }

    /// The pose of each sweep's sensor frame in the first sweep's frame (the identity for every sweep when
    /// ego-motion is off).
    pub fn window_poses(&mut self, window: &[Arc<Cloud>]) -> [Isometry3<f64>; WINDOW_LEN] {
        let given = self.given.take();
        if !self.config.enabled {
            return [Isometry3::identity(); WINDOW_LEN];
        }
        if let Some(given) = given {
            let first = given[0].inverse();
            return given.map(|pose| first * pose);
        }
        let mut poses = [Isometry3::identity(); WINDOW_LEN];
        let mut guess = self.steps.back().map(|s| s.pose).unwrap_or_else(Isometry3::identity);
        for k in 1..WINDOW_LEN.min(window.len()) {
            let (from, to) = (&window[k - 1], &window[k]);
            let step = match self.kept(from.stamp, to.stamp) {
                Some(step) => step,
                None => {
                    let step = self.register(from, to, guess);
                    self.steps.push_back(Step { from: from.stamp, to: to.stamp, pose: step });
                    while self.steps.len() > KEPT_STEPS {
                        self.steps.pop_front();
                    }
                    step
                }
            };
            // Constant velocity: this step is the next one's initial guess.
            guess = step;
            poses[k] = poses[k - 1] * step;
        }
        poses
    }

    /// Registers `to` onto `from`, reusing `from`'s prepared target when it is the one kept, and keeps `to`'s.
    fn register(&mut self, from: &Cloud, to: &Cloud, guess: Isometry3<f64>) -> Isometry3<f64> {
        Stage::Registration.time(|| self.register_untimed(from, to, guess))
    }

    fn register_untimed(&mut self, from: &Cloud, to: &Cloud, guess: Isometry3<f64>) -> Isometry3<f64> {
        self.registrations += 1;
        let target = match self.target.take() {
            Some((stamp, target)) if stamp == from.stamp => target,
            _ => PointToPlaneIcp::new(&from.xyz, self.config.icp),
        };
        // The newest sweep is prepared once: its downsampled points are this pair's source, and it is the
        // next pair's target.
        let newest = PointToPlaneIcp::new(&to.xyz, self.config.icp);
        let registration = target.register_downsampled(newest.points(), guess);
        let point_to_point = if registration.is_degenerate(&self.config.icp) {
            let config = super::IcpConfig { voxel: newest.voxel(), ..self.config.icp };
            register_point_to_point(&from.xyz, newest.points(), guess, &config)
        } else {
            None
        };
        self.degenerate += point_to_point.is_some() as u64;
        let pose = point_to_point.unwrap_or(registration.pose);
        self.target = Some((to.stamp, newest));
        pose
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::{Point3, Translation3};

    use crate::model::ego::IcpConfig;
    use crate::model::test_scenes::room_sweep as sweep;

    fn room_config() -> EgoMotionConfig {
        EgoMotionConfig { icp: IcpConfig { voxel: 0.2, ..Default::default() }, ..Default::default() }
    }

    #[test]
    fn a_sliding_window_registers_only_its_newest_pair() {
        let sweeps: Vec<std::sync::Arc<Cloud>> = (0..6).map(sweep).map(std::sync::Arc::new).collect();
        let mut ego = EgoMotion::new(room_config());
        let first = ego.window_poses(&sweeps[0..4]);
        assert_eq!(ego.registrations(), 3);
        let second = ego.window_poses(&sweeps[1..5]);
        assert_eq!(ego.registrations(), 4, "one new pair per window");
        ego.window_poses(&sweeps[2..6]);
        assert_eq!(ego.registrations(), 5);
        for poses in [first, second] {
            for (k, pose) in poses.iter().enumerate() {
                let truth = Translation3::new(0.3 * k as f64, 0.0, 0.0);
                let error = (pose.translation.vector - truth.vector).norm();
                assert!(error < 0.02, "sweep {k}: {:?}", pose.translation);
            }
        }
        // Back to an older window: every step is still kept.
        ego.window_poses(&sweeps[1..5]);
        assert_eq!(ego.registrations(), 5);
        ego.reset();
        let again = ego.window_poses(&sweeps[1..5]);
        assert_eq!(ego.registrations(), 8);
        let p = again[3] * Point3::origin();
        assert!((p.x - 0.9).abs() < 0.02, "{p:?}");
    }

    #[test]
    fn a_blind_pair_is_registered_point_to_point() {
        let sweeps: Vec<std::sync::Arc<Cloud>> =
            (0..4).map(crate::model::test_scenes::street_sweep).map(std::sync::Arc::new).collect();
        // The street's pillars pin the direction of travel: no pair is blind.
        let mut seeing = EgoMotion::new(room_config());
        let planar = seeing.window_poses(&sweeps);
        assert_eq!(seeing.degenerate_registrations(), 0);
        // Every pair called blind: each is registered again point to point, and that pose is the one kept.
        let mut config = room_config();
        config.icp.degenerate_below = 1.0;
        let mut blind = EgoMotion::new(config);
        let poses = blind.window_poses(&sweeps);
        assert_eq!((blind.registrations(), blind.degenerate_registrations()), (3, 3));
        for (k, (pose, planar)) in poses.iter().zip(&planar).enumerate().skip(1) {
            let truth = Translation3::new(0.6 * k as f64, 0.0, 0.0);
            let error = (pose.translation.vector - truth.vector).norm();
            eprintln!(
                "sweep {k}: point to point {error} m off, apart from point to plane by {}",
                (pose.translation.vector - planar.translation.vector).norm()
            );
            assert!(error < 0.05, "sweep {k}: {:?}", pose.translation);
            assert_ne!(pose, planar, "sweep {k}: the point-to-point pose");
        }
    }

    #[test]
    fn given_poses_replace_registration_for_one_window() {
        let sweeps: Vec<std::sync::Arc<Cloud>> = (0..5).map(sweep).map(std::sync::Arc::new).collect();
        let mut ego = EgoMotion::new(room_config());
        // Poses in a fixed frame: the sensor 100 m along y, moving 0.5 m per sweep along x (not the truth).
        let given = std::array::from_fn(|k| Isometry3::translation(0.5 * k as f64, 100.0, 0.0));
        ego.set_given(Some(given));
        let poses = ego.window_poses(&sweeps[0..4]);
        assert_eq!(ego.registrations(), 0, "nothing registered");
        for (k, pose) in poses.iter().enumerate() {
            assert!((pose.translation.vector - Translation3::new(0.5 * k as f64, 0.0, 0.0).vector).norm() < 1e-9);
        }
        // Used once: the next window registers.
        ego.window_poses(&sweeps[1..5]);
        assert_eq!(ego.registrations(), 3);
    }

    #[test]
    fn without_ego_motion_every_pose_is_the_identity() {
        let sweeps: Vec<std::sync::Arc<Cloud>> = (0..4).map(sweep).map(std::sync::Arc::new).collect();
        let mut ego = EgoMotion::new(EgoMotionConfig { enabled: false, ..room_config() });
        ego.set_given(Some(std::array::from_fn(|k| Isometry3::translation(k as f64, 0.0, 0.0))));
        let poses = ego.window_poses(&sweeps);
        assert_eq!(ego.registrations(), 0);
        assert!(poses.iter().all(|p| *p == Isometry3::identity()));
    }
}
