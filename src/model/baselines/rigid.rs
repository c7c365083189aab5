//! Rigid ego-motion: register consecutive sweeps with point-to-plane ICP, interpolate the sensor pose on SE(3)
//! at the requested time, and move the nearer real sweep by the motion between its pose and that one.
//!
//! Exact for a static world seen by a moving sensor; everything that moves on its own stays where the nearer
//! sweep saw it, unless `blend` is on (the default): then the other sweep of the interval is moved to t as well
//! and the nearer one's points are blended towards it ([`crate::model::blend`]). Measured on the PandaSet bag at
//! 5 Hz (every other sweep withheld, `tests/interpolation.rs`): the blend is what makes the midpoint sweep closer
//! to the withheld one than either real neighbour in most intervals, not only on average.

use std::time::Instant;

use nalgebra::Isometry3;

use super::ego_motion::EgoMotion;
use super::icp::IcpConfig;
use super::se3::{interpolate, transform_point};
use crate::cloud::NearestNeighbors;
use crate::cloud::{Cloud, Time};
use crate::model::blend::{blend_towards_registered, BlendConfig};
use crate::model::ground_rays::{recast_ground, GroundRaysConfig};
use crate::model::output::{moved_subset, moved_sweep};
use crate::model::render::{render, render_far, RenderConfig};
use crate::model::{check_window, FitReport, ModelError, SceneModel, WindowTimes, WINDOW_LEN};

/// Settings of the rigid baseline.
#[derive(Debug, Clone, Default, PartialEq, serde::Deserialize, serde::Serialize)]
#[serde(default, deny_unknown_fields)]
pub struct RigidConfig {
    pub icp: IcpConfig,
    pub blend: BlendConfig,
    pub render: RenderConfig,
    pub ground_rays: GroundRaysConfig,
}

struct Fitted {
    sweeps: Vec<Cloud>,
    times: WindowTimes,
    /// Pose of each sweep's sensor frame in the first sweep's frame.
    poses: [Isometry3<f64>; WINDOW_LEN],
    /// k-d trees of the sweeps in their own frames, built when a blend first needs one.
    trees: [Option<NearestNeighbors>; WINDOW_LEN],
}

/// The rigid ego-motion baseline.
pub struct RigidEgoMotion {
    config: RigidConfig,
    ego: EgoMotion,
    fitted: Option<Fitted>,
}

impl RigidEgoMotion {
    pub fn new(config: RigidConfig) -> Self {
        Self { ego: EgoMotion::new(config.icp), config, fitted: None }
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

    fn fit(&mut self, window: &[Cloud]) -> Result<FitReport, ModelError> {
        let start = Instant::now();
        check_window(window)?;
        let poses = self.ego.window_poses(window);
        let trees = Default::default();
        self.fitted = Some(Fitted { sweeps: window.to_vec(), times: WindowTimes::of(window), poses, trees });
        Ok(FitReport { wall: start.elapsed(), ..Default::default() })
    }

    fn predict(&mut self, stamp: Time) -> Result<Cloud, ModelError> {
        let blend = self.config.blend;
        let fitted = self.fitted.as_mut().ok_or(ModelError::NotFitted)?;
        fitted.times.check_inside(stamp)?;
        let (a, s) = fitted.times.bracket(stamp);
        let pose_at_t = interpolate(&fitted.poses[a], &fitted.poses[a + 1], s);
        // The nearer end of the interval is moved; the other one is blended in.
        let (k, other, weight) = fitted.times.nearer_end(stamp);
        let motion = pose_at_t.inverse() * fitted.poses[k];
        let moved: Vec<[f32; 3]> = fitted.sweeps[k].xyz.iter().map(|p| transform_point(&motion, p)).collect();
        // Rendering first: the sensor's own rays (the nearer sweep's directions in its frame) from the pose at
        // t, each given the range where it meets the moved sweep; then the blend, on the rendered points.
        let (kept, moved) = if self.config.render.enabled && self.config.render.min_range > 0.0 {
            (None, render_far(&fitted.sweeps[k].xyz, &moved, &self.config.render))
        } else if self.config.render.enabled {
            let (kept, xyz) = render(&fitted.sweeps[k].xyz, &moved, &self.config.render);
            (Some(kept), xyz)
        } else {
            (None, moved)
        };
        let mut xyz = if !blend.enabled || weight <= 0.0 {
            moved
        } else {
            let other_motion = pose_at_t.inverse() * fitted.poses[other];
            let tree = fitted.trees[other].get_or_insert_with(|| NearestNeighbors::new(&fitted.sweeps[other].xyz));
            blend_towards_registered(
                &moved,
                tree,
                &fitted.sweeps[other].xyz,
                &other_motion,
                weight as f32,
                (&blend).into(),
            )
        };
        // Last, the ground: each ground point along its own ray onto the ground at t.
        let ground = &self.config.ground_rays;
        if ground.enabled {
            let source = &fitted.sweeps[k].xyz;
            // The rays are the source points themselves; only a rendered subset needs its own copy.
            let subset: Option<Vec<[f32; 3]>> = kept.as_ref().map(|kept| kept.iter().map(|&i| source[i]).collect());
            let rays = subset.as_deref().unwrap_or(source);
            let other_motion = pose_at_t.inverse() * fitted.poses[other];
            recast_ground(&mut xyz, rays, &fitted.sweeps[other].xyz, &other_motion, ground);
        }
        Ok(match kept {
            Some(kept) => moved_subset(&fitted.sweeps[k], &kept, xyz, stamp),
            None => moved_sweep(&fitted.sweeps[k], xyz, stamp),
        })
    }

    fn reset(&mut self) {
        self.ego.reset();
    }

    fn set_window_poses(&mut self, poses: Option<[Isometry3<f64>; WINDOW_LEN]>) {
        self.ego.set_given(poses);
    }
}
