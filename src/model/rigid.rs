//! Rigid ego-motion: the window registered ([`EgoMotion`]), the sensor pose interpolated on SE(3) at the requested
//! time, the nearer real sweep moved by the motion between its pose and that one, and the sweep assembled
//! ([`Assembler`]: the far field rendered, the ground re-cast, the rest blended towards the interval's other sweep).
//!
//! Exact for a static world seen by a moving sensor; what moves on its own stays where the nearer sweep saw it,
//! but for the blend, which moves it part of the way towards where the other sweep saw it.

use std::sync::Arc;
use std::time::Instant;

use nalgebra::Isometry3;

use super::assembly::{Assembler, OtherSweep, Placed};
use super::ego::{transform_point, EgoMotion};
use super::stages::Stage;
use super::{check_window, FitReport, ModelError, ModelSettings, MotionAhead, SceneModel, WindowTimes, WINDOW_LEN};
use crate::cloud::{Cloud, NearestNeighbors, Time};

struct Fitted {
    sweeps: Vec<Arc<Cloud>>,
    times: WindowTimes,
    /// Pose of each sweep's sensor frame in the first sweep's frame.
    poses: [Isometry3<f64>; WINDOW_LEN],
    /// k-d trees of the sweeps in their own frames, built when a blend first needs one.
    trees: [Option<NearestNeighbors>; WINDOW_LEN],
}

/// The rigid ego-motion baseline.
pub struct RigidEgoMotion {
    ego: EgoMotion,
    assembler: Assembler,
    fitted: Option<Fitted>,
}

impl RigidEgoMotion {
    pub fn new(settings: &ModelSettings) -> Self {
        Self { ego: EgoMotion::new(settings.ego_motion), assembler: Assembler::new(settings.assembly), fitted: None }
    }

    /// The fitted sensor poses (sweep frame → first sweep's frame).
    pub fn poses(&self) -> Option<&[Isometry3<f64>; WINDOW_LEN]> {
        self.fitted.as_ref().map(|f| &f.poses)
    }
}

impl SceneModel for RigidEgoMotion {
    fn name(&self) -> &'static str {
        "rigid"
    }

    fn fit(&mut self, window: &[Arc<Cloud>]) -> Result<FitReport, ModelError> {
        let start = Instant::now();
        check_window(window)?;
        let poses = self.ego.window_poses(window);
        let trees = Default::default();
        self.fitted = Some(Fitted { sweeps: window.to_vec(), times: WindowTimes::of(window), poses, trees });
        Ok(FitReport { wall: start.elapsed(), ..Default::default() })
    }

    fn predict(&mut self, stamp: Time) -> Result<Cloud, ModelError> {
        let Fitted { sweeps, times, poses, trees } = self.fitted.as_mut().ok_or(ModelError::NotFitted)?;
        times.check_reachable(stamp)?;
        let to_sensor = self.ego.pose_at(times, poses, stamp).inverse();
        // The nearer end of the interval is moved; the other one is blended in.
        let (k, other, weight) = times.nearer_end(stamp);
        let weight = weight as f32;
        let motion = to_sensor * poses[k];
        let moved: Vec<[f32; 3]> =
            Stage::Motion.time(|| sweeps[k].xyz.iter().map(|p| transform_point(&motion, p)).collect());
        let other_sweep = self.assembler.reads_other(weight).then(|| {
            let raw = &sweeps[other].xyz;
            let tree =
                self.assembler.blends(weight).then(|| &*trees[other].get_or_insert_with(|| NearestNeighbors::new(raw)));
            OtherSweep { points: raw, tree, to_sensor: to_sensor * poses[other], weight }
        });
        Ok(self.assembler.assemble(&sweeps[k], moved, other_sweep, Placed::new, stamp))
    }

    fn reset(&mut self) {
        self.ego.reset();
    }

    fn set_window_poses(&mut self, poses: Option<[Isometry3<f64>; WINDOW_LEN]>) {
        self.ego.set_given(poses);
    }

    fn set_motion_ahead(&mut self, ahead: Option<MotionAhead>) -> bool {
        self.ego.set_ahead(ahead)
    }
}
