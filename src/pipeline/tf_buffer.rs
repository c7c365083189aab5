//! A bounded transform buffer, as tf2 keeps one: the frames' tree from `/tf` (timed) and `/tf_static`
//! (timeless) transforms, and the pose of one frame in another at a stamp.
//!
//! Each frame has one parent. A timed edge keeps its last [`HISTORY_PER_FRAME`] transforms and is interpolated on
//! SE(3) between the two around the stamp; a stamp outside the edge's history is answered only near its ends, no
//! extrapolation ([`PoseHistory::at`]). At most [`MAX_FRAMES`] frames are kept (a peer inventing frame names cannot
//! grow it), and a lookup climbs at most [`MAX_DEPTH`] edges (a loop in a peer's tree ends there).

use std::collections::HashMap;

use nalgebra::Isometry3;

use super::pose_history::PoseHistory;
use crate::cloud::Time;

/// Timed transforms kept per frame: 2 s of a 100 Hz odometry.
pub const HISTORY_PER_FRAME: usize = 200;
/// Frames kept at most; transforms of further frames are refused.
pub const MAX_FRAMES: usize = 256;
/// Edges climbed at most from a frame towards the fixed frame.
pub const MAX_DEPTH: usize = 16;

#[derive(Debug)]
struct Edge {
    parent: String,
    /// Timeless (`/tf_static`): `history` holds one transform, valid at any stamp.
    fixed: bool,
    history: PoseHistory,
}

impl Edge {
    fn new(parent: &str, fixed: bool) -> Self {
        Self { parent: parent.to_string(), fixed, history: PoseHistory::new(if fixed { 1 } else { HISTORY_PER_FRAME }) }
    }

    /// The child's pose in the parent at `stamp` ([`PoseHistory::at`]; a fixed edge's at any stamp).
    fn at(&self, stamp: Time) -> Option<Isometry3<f64>> {
        if self.fixed {
            self.history.newest()
        } else {
            self.history.at(stamp)
        }
    }
}

/// One transform: `child`'s pose in `parent` at `stamp`.
#[derive(Debug, Clone, PartialEq)]
pub struct Transform {
    pub parent: String,
    pub child: String,
    pub stamp: Time,
    pub pose: Isometry3<f64>,
}

/// The transform tree.
#[derive(Debug, Default)]
pub struct TfBuffer {
    edges: HashMap<String, Edge>,
    /// Transforms refused: a full buffer, a non-finite pose, a frame that is its own parent.
    refused: u64,
}

impl TfBuffer {
    pub fn new() -> Self {
        Self::default()
    }

    /// Records `child`'s pose in `parent` at `stamp` (`fixed`: a `/tf_static` transform, valid at any stamp).
    /// A frame's parent is the latest one given for it (a re-parented frame starts a new history).
    pub fn insert(&mut self, parent: &str, child: &str, stamp: Time, pose: Isometry3<f64>, fixed: bool) {
        let finite = pose.translation.vector.iter().chain(pose.rotation.coords.iter()).all(|v| v.is_finite());
        if !finite || parent == child || parent.is_empty() || child.is_empty() {
            self.refused += 1;
            return;
        }
        if !self.edges.contains_key(child) && self.edges.len() >= MAX_FRAMES {
            self.refused += 1;
            return;
        }
        let edge = self.edges.entry(child.to_string()).or_insert_with(|| Edge::new(parent, fixed));
        if edge.parent != parent || edge.fixed != fixed {
            *edge = Edge::new(parent, fixed);
        }
        // A static transform replaces the last one, whatever its stamp.
        if fixed {
            edge.history.clear();
        }
        // In stamp order, bounded; a repeated stamp replaces its transform, and a transform far older than the
        // newest (time jumped back: a looped bag) starts the history afresh.
        edge.history.insert(stamp, pose);
    }

    /// The pose of `frame` in `fixed_frame` at `stamp`: the transforms from `frame` up its parents to
    /// `fixed_frame`, each at `stamp`. `None` when the chain does not reach it or an edge has no transform there.
    pub fn lookup(&self, fixed_frame: &str, frame: &str, stamp: Time) -> Option<Isometry3<f64>> {
        let mut pose = Isometry3::identity();
        let mut current = frame;
        for _ in 0..=MAX_DEPTH {
            if current == fixed_frame {
                return Some(pose);
            }
            let edge = self.edges.get(current)?;
            pose = edge.at(stamp)? * pose;
            current = &edge.parent;
        }
        None
    }

    /// Transforms refused so far.
    pub fn refused(&self) -> u64 {
        self.refused
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::{Translation3, UnitQuaternion, Vector3};

    fn at(secs: f64) -> Time {
        Time::from_nanos((secs * 1e9) as i64)
    }

    #[test]
    fn a_chain_of_timed_and_static_edges_is_composed_and_interpolated() {
        let mut tf = TfBuffer::new();
        // odom → base_link moves 1 m/s along x; base_link → lidar is fixed: 1.5 m up, yawed 90°.
        tf.insert("odom", "base_link", at(10.0), Isometry3::translation(0.0, 0.0, 0.0), false);
        tf.insert("odom", "base_link", at(11.0), Isometry3::translation(1.0, 0.0, 0.0), false);
        let mount = Isometry3::from_parts(
            Translation3::new(0.0, 0.0, 1.5),
            UnitQuaternion::from_axis_angle(&Vector3::z_axis(), std::f64::consts::FRAC_PI_2),
        );
        tf.insert("base_link", "lidar", at(0.0), mount, true);
        let pose = tf.lookup("odom", "lidar", at(10.25)).unwrap();
        assert!((pose.translation.vector - Vector3::new(0.25, 0.0, 1.5)).norm() < 1e-9);
        // The lidar's x axis is odom's y.
        assert!((pose.rotation * Vector3::x() - Vector3::y()).norm() < 1e-9);
        // An exact stamp gives its transform exactly.
        assert_eq!(tf.lookup("odom", "base_link", at(11.0)), Some(Isometry3::translation(1.0, 0.0, 0.0)));
        // No extrapolation beyond the history's ends (but their own stamps, within the tolerance).
        assert_eq!(tf.lookup("odom", "lidar", at(11.5)), None);
        assert!(tf.lookup("odom", "lidar", Time::from_nanos(at(11.0).as_nanos() + 500_000)).is_some());
        // A frame the chain does not reach, and the frame itself.
        assert_eq!(tf.lookup("map", "lidar", at(10.5)), None);
        assert_eq!(tf.lookup("lidar", "lidar", at(10.5)), Some(Isometry3::identity()));
    }

    #[test]
    fn a_jump_back_in_time_starts_an_edges_history_afresh() {
        let mut tf = TfBuffer::new();
        let at = |ms: i64| Time::from_nanos(ms * 1_000_000);
        let x = |v: f64| Isometry3::translation(v, 0.0, 0.0);
        // A full history of a first pass, 10 s on; then the bag starts over at 0.
        for k in 0..HISTORY_PER_FRAME as i64 {
            tf.insert("odom", "lidar", at(10_000 + 10 * k), x(100.0), false);
        }
        tf.insert("odom", "lidar", at(0), x(1.0), false);
        tf.insert("odom", "lidar", at(100), x(2.0), false);
        let pose = tf.lookup("odom", "lidar", at(50)).expect("the new pass is kept");
        assert!((pose.translation.x - 1.5).abs() < 1e-9, "{pose:?}");
        assert!(tf.lookup("odom", "lidar", at(10_500)).is_none(), "the old pass is gone");
        // Late by less than the jump: kept beside the rest, in order.
        tf.insert("odom", "lidar", at(40), x(1.4), false);
        assert!((tf.lookup("odom", "lidar", at(40)).unwrap().translation.x - 1.4).abs() < 1e-9);
        assert!(tf.lookup("odom", "lidar", at(100)).is_some());
    }

    #[test]
    fn bounded_against_a_flood_and_a_loop() {
        let mut tf = TfBuffer::new();
        for k in 0..1000 {
            tf.insert(
                "odom",
                "lidar",
                Time::from_nanos(k * 10_000_000),
                Isometry3::translation(k as f64, 0.0, 0.0),
                false,
            );
        }
        assert_eq!(tf.edges["lidar"].history.len(), HISTORY_PER_FRAME);
        assert_eq!(tf.lookup("odom", "lidar", Time::from_nanos(0)), None, "the oldest were dropped");
        for k in 0..2 * MAX_FRAMES {
            tf.insert("odom", &format!("f{k}"), Time::from_nanos(0), Isometry3::identity(), true);
        }
        assert_eq!(tf.edges.len(), MAX_FRAMES);
        assert!(tf.refused() >= MAX_FRAMES as u64);
        // a → b → a: the lookup gives up instead of spinning.
        let mut tf = TfBuffer::new();
        tf.insert("a", "b", Time::from_nanos(0), Isometry3::identity(), true);
        tf.insert("b", "a", Time::from_nanos(0), Isometry3::identity(), true);
        assert_eq!(tf.lookup("odom", "a", Time::from_nanos(0)), None);
        // Non-finite poses and self-parented frames are refused.
        let mut bad = Isometry3::identity();
        bad.translation.x = f64::NAN;
        tf.insert("odom", "c", Time::from_nanos(0), bad, false);
        tf.insert("c", "c", Time::from_nanos(0), Isometry3::identity(), false);
        assert_eq!(tf.refused(), 2);
    }
}
