//! A bounded, time-ordered history of one frame's poses, and the lookups every user of `/tf` shares: the engine's
//! sensor poses ([`super::Upsampler::accept_pose`]), each edge of the node's tf buffer
//! ([`super::tf_buffer`]), and the poses a bag's `/tf` gives its sweeps ([`pose_near`]).
//!
//! A pose counts at a stamp when it lies within [`POSE_STAMP_TOLERANCE_NS`] of it; between two poses the
//! history interpolates on SE(3); beyond its ends it answers only within that tolerance, as a tf2 lookup does
//! not extrapolate either.

use nalgebra::Isometry3;

use crate::cloud::Time;
use crate::model::ego::interpolate;

/// A pose counts as a sweep's when its stamp is this close (ns) to the sweep's.
pub const POSE_STAMP_TOLERANCE_NS: i64 = 1_000_000;
/// A pose this much older (ns) than the newest kept one means its stream jumped back in time (a looped bag, a
/// restarted simulation): the history starts afresh. Kept, the old stream's poses would lie ahead of the new
/// one's, push them out (the oldest go first) and be taken as poses to come.
pub const POSE_JUMP_BACK_NS: i64 = 2_000_000_000;

/// Poses in stamp order, at most `capacity` of them (the newest by stamp).
#[derive(Debug, Clone)]
pub struct PoseHistory {
    poses: Vec<(Time, Isometry3<f64>)>,
    capacity: usize,
}

impl PoseHistory {
    /// An empty history that keeps at most `capacity` poses (at least one).
    pub fn new(capacity: usize) -> Self {
        Self { poses: Vec::new(), capacity: capacity.max(1) }
    }

    pub fn len(&self) -> usize {
        self.poses.len()
    }

    pub fn is_empty(&self) -> bool {
        self.poses.is_empty()
    }

    /// The newest pose.
    pub fn newest(&self) -> Option<Isometry3<f64>> {
        self.poses.last().map(|(_, pose)| *pose)
    }

    pub fn clear(&mut self) {
        self.poses.clear();
    }

    /// Records `pose` at `stamp`, in stamp order: a second pose at a stamp replaces the first, one
    /// [`POSE_JUMP_BACK_NS`] older than the newest starts the history afresh, and beyond the capacity the oldest
    /// go.
    pub fn insert(&mut self, stamp: Time, pose: Isometry3<f64>) {
        if self.poses.last().is_some_and(|(newest, _)| stamp.as_nanos() < newest.as_nanos() - POSE_JUMP_BACK_NS) {
            self.poses.clear();
        }
        let at = self.poses.partition_point(|(s, _)| *s < stamp);
        match self.poses.get_mut(at) {
            Some(same) if same.0 == stamp => same.1 = pose,
            _ => self.poses.insert(at, (stamp, pose)),
        }
        if self.poses.len() > self.capacity {
            let excess = self.poses.len() - self.capacity;
            self.poses.drain(..excess);
        }
    }

    /// The pose nearest `stamp` within [`POSE_STAMP_TOLERANCE_NS`] ([`pose_near`]).
    pub fn near(&self, stamp: Time) -> Option<Isometry3<f64>> {
        pose_near(&self.poses, stamp).map(|(_, pose)| pose)
    }

    /// The pose at `stamp`: the one at it, else interpolated between the two around it, else an end's within
    /// [`POSE_STAMP_TOLERANCE_NS`] (never extrapolated).
    pub fn at(&self, stamp: Time) -> Option<Isometry3<f64>> {
        let t = stamp.as_nanos();
        let after = self.poses.partition_point(|(s, _)| s.as_nanos() < t);
        match (after.checked_sub(1).map(|i| &self.poses[i]), self.poses.get(after)) {
            (_, Some((s, pose))) if s.as_nanos() == t => Some(*pose),
            (Some((s0, p0)), Some((s1, p1))) => {
                let s = (t - s0.as_nanos()) as f64 / (s1.as_nanos() - s0.as_nanos()) as f64;
                Some(interpolate(p0, p1, s))
            }
            _ => self.near(stamp),
        }
    }
}

/// The pose of `poses` (in stamp order) nearest `stamp`, with its stamp, if one lies within
/// [`POSE_STAMP_TOLERANCE_NS`].
pub fn pose_near(poses: &[(Time, Isometry3<f64>)], stamp: Time) -> Option<(Time, Isometry3<f64>)> {
    let t = stamp.as_nanos();
    let from = poses.partition_point(|(s, _)| s.as_nanos() < t - POSE_STAMP_TOLERANCE_NS);
    poses[from..]
        .iter()
        .take_while(|(s, _)| s.as_nanos() <= t + POSE_STAMP_TOLERANCE_NS)
        .min_by_key(|(s, _)| (s.as_nanos() - t).abs())
        .copied()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn ms(v: i64) -> Time {
        Time::from_nanos(v * 1_000_000)
    }

    fn x(v: f64) -> Isometry3<f64> {
        Isometry3::translation(v, 0.0, 0.0)
    }

    #[test]
    fn the_pose_nearest_a_stamp_within_a_millisecond() {
        let poses: Vec<(Time, Isometry3<f64>)> = (0..5).map(|k| (ms(k * 100), x(k as f64))).collect();
        let at = |ns: i64| pose_near(&poses, Time::from_nanos(ns)).map(|(t, p)| (t.as_nanos(), p.translation.x));
        assert_eq!(at(200_000_000), Some((200_000_000, 2.0)));
        assert_eq!(at(200_900_000), Some((200_000_000, 2.0)));
        assert_eq!(at(199_100_000), Some((200_000_000, 2.0)));
        assert_eq!(at(201_100_000), None);
        assert_eq!(at(450_000_000), None);
        assert_eq!(at(201_000_000), Some((200_000_000, 2.0)), "the tolerance is inclusive");
        assert_eq!(at(299_999_500), Some((300_000_000, 3.0)));
        assert_eq!(at(250_000_000), None, "nothing within 1 ms");
        assert_eq!(at(-5), Some((0, 0.0)));
        assert_eq!(pose_near(&[], Time::from_nanos(0)), None);
    }

    #[test]
    fn a_history_keeps_stamp_order_replaces_a_repeated_stamp_and_drops_the_oldest() {
        let mut history = PoseHistory::new(3);
        for (t, v) in [(300, 3.0), (100, 1.0), (200, 2.0), (200, 2.5)] {
            history.insert(ms(t), x(v));
        }
        assert_eq!(history.len(), 3);
        assert_eq!(history.near(ms(200)), Some(x(2.5)));
        history.insert(ms(400), x(4.0));
        assert_eq!(history.len(), 3);
        assert_eq!(history.near(ms(100)), None, "the oldest went");
        assert_eq!(history.newest(), Some(x(4.0)));
        // Late by less than the jump back: kept in order.
        history.insert(ms(250), x(2.7));
        assert_eq!(history.at(ms(250)), Some(x(2.7)));
        assert_eq!(history.near(ms(200)), None, "pushed out by the late one");
    }

    #[test]
    fn a_jump_back_in_time_starts_afresh() {
        let mut history = PoseHistory::new(64);
        for k in 0..64 {
            history.insert(ms(10_000 + 10 * k), x(100.0));
        }
        history.insert(ms(0), x(1.0));
        assert_eq!(history.len(), 1);
        assert_eq!(history.near(ms(0)), Some(x(1.0)));
        assert_eq!(history.near(ms(10_000)), None);
    }

    #[test]
    fn between_two_poses_the_history_interpolates_and_beyond_its_ends_it_does_not_extrapolate() {
        let mut history = PoseHistory::new(8);
        history.insert(ms(1000), x(0.0));
        history.insert(ms(2000), x(1.0));
        assert!((history.at(ms(1250)).unwrap().translation.x - 0.25).abs() < 1e-12);
        assert_eq!(history.at(ms(2000)), Some(x(1.0)));
        // Half a millisecond past the newest: its own pose; half a second past it: nothing.
        assert_eq!(history.at(Time::from_nanos(2_000_500_000)), Some(x(1.0)));
        assert_eq!(history.at(ms(2500)), None);
        assert_eq!(history.at(ms(500)), None);
        // Half a millisecond before the oldest: its own pose; half a millisecond after it, between two: interpolated.
        assert_eq!(history.at(Time::from_nanos(999_500_000)), Some(x(0.0)));
        assert!((history.at(Time::from_nanos(1_000_500_000)).unwrap().translation.x - 0.0005).abs() < 1e-12);
        assert_eq!(PoseHistory::new(4).at(ms(0)), None);
    }
}
