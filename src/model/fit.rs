//! Fitting a learned flow model to one window, the papers' way, and answering with warped real sweeps.
//!
//! Each iteration warps both middle frames to all four frame times (8 passes), sums the pass losses
//! (`losses.rs`), back-propagates and takes one Adam(W) step. A non-finite loss stops the fit and restores the
//! best iterate seen (never a NaN cloud); an optional plateau rule stops early. `LearnedModel` wraps any
//! [`FlowNetwork`] as a [`SceneModel`]: fit on a seeded subsample, predict at full resolution.
//!
//! Output assembly (`Assembly`): `nearest` warps the nearer middle frame to t (the papers' way: N points, the
//! sensor's own ring structure); `fused` warps both middle frames, merges them and resamples to the nearer frame's
//! point count (fills occlusions either frame misses, but mixes two scan patterns); `blended` warps both and
//! moves each point of the nearer one towards its nearest neighbour in the other by the other's time share
//! ([`crate::model::blend`]; the nearer frame's points, order and count); `trajectory` follows each point of the
//! nearer frame through the window: flowed to the other three frame times, snapped onto those real sweeps, placed
//! at t on the cubic through its four positions ([`crate::model::trajectory`]; the nearer frame's points too).
//!
//! `blended` is the default: it is the best on LiDAR sweeps, the product's input. Measured with `eval` (same fits,
//! only the assembly differs):
//! - PandaSet, 7 windows, 8192 points, NeuroGauss W=128, 100 iterations (m² / EMD): nearest 0.5170 / 99.28,
//!   blended 0.5133 / 99.23, trajectory 0.5134 / 98.63 with the approximate-match snap, 0.5131 / 99.67 with the
//!   nearest-point snap (a ring-patterned sweep's nearest point is often on another ring). The node predicts
//!   full-resolution sweeps, too large for the match ([`crate::model::trajectory::APPROX_MATCH_MAX_POINTS`]), so
//!   there the trajectory would snap to the nearest point and lose to `blended`.
//! - DHB swing, all 35 windows, NeuroGauss M=64, 300 iterations (×10³ CD / EMD): blended 0.628 / 2.482,
//!   **trajectory 0.446 / 1.437** (approximate-EMD snap). On object-scale clouds that see the whole object in
//!   every frame the trajectory is far better; `config/dhb.yaml` selects it.
//! - DHB, the 8 hard windows 88–116, W=128, M=32: nearest 1.560 / 7.605, fused 1.788 / 17.237, blended 1.517 /
//!   7.505. `fused` mixes two scan patterns and halves each, which EMD punishes.
//!
//! Ego-motion first (`ego_motion.enabled`): the window's sweeps are registered to each other
//! ([`crate::model::baselines::EgoMotion`], each pair once) and moved into the first sweep's frame before
//! anything is fitted, so the static world stands still and the network models only what is left. With the
//! moving-point test that is little: at 5 Hz input a car under 10 m/s stays within the test's 2 m of itself
//! (vehicles within 60 m are moved by the objects' step below), and the residual moves a few dozen sparse far
//! points a sweep (README, "What the residual moves today"). A prediction is the compensated points plus the
//! residual flow, moved into the sensor frame at t by the interpolated pose. A residual shorter than
//! `ego_motion.residual_gate` (m) is sensor noise and fitting noise on a static surface: it is zeroed, so such a
//! point stays exactly where ego-motion puts it.
//!
//! Moving objects (`ego_motion.objects`, the last step of an ego-motion `blended` sweep): the nearer sweep's
//! objects that moved are registered onto the other sweep as wholes, one horizontal shift each, and moved by the
//! other sweep's time share of it ([`crate::model::object_motion`]; found once per sweep pair and window).
//! Replay ×2, `config/realtime.yaml` (before the far field was rendered): PandaSet CD 0.0745 → 0.0699, F 0.902 →
//! 0.914, above the ground 0.0758 → 0.0675; KITTI-360 unchanged (0.0557 → 0.0558).
//!
//! The real-time config uses `blended` with ego-motion first, which needs no second prediction (the other sweep is
//! blended towards as registered, through its own k-d tree); without ego-motion blending costs a second
//! full-resolution prediction and a k-d tree, the trajectory three of each.

use std::time::Instant;

use serde::{Deserialize, Serialize};

use nalgebra::Isometry3;
use rayon::prelude::*;

use super::baselines::{interpolate, transform_point, EgoMotion, IcpConfig};
use super::blend::{blend_towards, blend_towards_registered, BlendReach};
use super::flow::FlowNetwork;
use super::ground_rays::{recast_ground, GroundRaysConfig};
use super::losses::{LossConfig, WindowLosses};
use super::moving_points::{MovingPointsConfig, MovingPointsTest};
use super::object_motion::{moved_objects, Beyond, MovedObject, ObjectMotionConfig};
use super::output::moved_sweep;
use super::render::{render_far, RenderConfig};
use super::shared_flow::shared_flow;
use super::trajectory::{snap, Snap, Trajectories};
use super::{check_window, FitReport, ModelError, SceneModel, WindowTimes};
use crate::cloud::{sampling, Cloud, Time};
use crate::nn::{Adam, AdamConfig};

/// Fewest moving points per sweep worth fitting a residual to.
pub const MIN_MOVING_POINTS: usize = 16;

/// The window frames that are warped (the two middle ones).
pub const SOURCES: [usize; 2] = [1, 2];

/// How a predicted sweep is assembled.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Assembly {
    Nearest,
    Fused,
    #[default]
    Blended,
    Trajectory,
}

/// Ego-motion compensation before a learned fit.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct EgoMotionConfig {
    /// Register the window and fit the residual (false: the papers' way, the network models all motion).
    pub enabled: bool,
    /// A residual displacement shorter than this (m) is zeroed.
    pub residual_gate: f32,
    pub icp: IcpConfig,
    /// Fit and apply the residual only where something moved ([`crate::model::moving_points`]).
    pub moving_points: MovingPointsConfig,
    /// Re-cast the ground points of a `blended` sweep along their rays ([`crate::model::ground_rays`]).
    pub ground_rays: GroundRaysConfig,
    /// Move the objects that moved as wholes, one shift each ([`crate::model::object_motion`]).
    pub objects: ObjectMotionConfig,
    /// Render the far field of a `blended` sweep along the nearer sweep's own rays, first
    /// ([`crate::model::render::render_far`]; `min_range` must be above 0: the sweep keeps every point).
    pub render: RenderConfig,
}

impl Default for EgoMotionConfig {
    fn default() -> Self {
        Self {
            enabled: false,
            residual_gate: 0.1,
            icp: IcpConfig::default(),
            moving_points: Default::default(),
            ground_rays: Default::default(),
            objects: Default::default(),
            render: Default::default(),
        }
    }
}

/// Settings shared by the learned models' fits.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct FitConfig {
    pub iterations: usize,
    pub lr: f32,
    /// 0: Adam; > 0: AdamW with this decoupled weight decay.
    pub weight_decay: f32,
    /// Fit on a random subsample of this many points per frame (0: all).
    pub fit_points: usize,
    pub seed: u64,
    /// Stop when the loss has not improved by `min_improvement` (relative) for this many iterations (0: never).
    pub patience: usize,
    pub min_improvement: f32,
    pub losses: LossConfig,
    pub assembly: Assembly,
    /// Largest distance to the other frame's point that the `blended` assembly still blends with.
    pub blend_radius: f32,
    /// Nearest points of the other frame whose weighted mean a blended point moves towards
    /// ([`crate::model::blend`]; 1..=4; 1, the nearest alone, unless a config asks for more).
    pub blend_neighbors: usize,
    /// How the `trajectory` assembly snaps flowed points onto the real sweeps ([`crate::model::trajectory`]).
    pub snap: Snap,
    /// Largest distance from a flowed point to its snapping partner that is still the same surface.
    pub snap_radius: f32,
    /// Predict at full resolution with one network evaluation per voxel of this edge (0: every point;
    /// [`crate::model::shared_flow`]).
    pub predict_voxel: f32,
    /// Start each window's fit from the previous window's network instead of a fresh one. A sliding window
    /// shares three of its four sweeps with the one before, and in window-normalised time the flow it learned
    /// (mostly a function of t_dst − t_src) carries over, so far fewer iterations reach the same loss.
    pub warm_start: bool,
    /// Ego-motion first, the residual learned.
    pub ego_motion: EgoMotionConfig,
}

impl Default for FitConfig {
    fn default() -> Self {
        Self {
            iterations: 300,
            lr: 1e-3,
            weight_decay: 0.0,
            fit_points: 8192,
            seed: 0,
            patience: 0,
            min_improvement: 1e-3,
            losses: LossConfig::default(),
            assembly: Assembly::Blended,
            blend_radius: 2.0,
            blend_neighbors: 1,
            snap: Snap::Auto,
            snap_radius: 2.0,
            predict_voxel: 0.0,
            warm_start: false,
            ego_motion: EgoMotionConfig::default(),
        }
    }
}

/// The optimiser a fit with `config` uses.
pub fn optimizer(config: &FitConfig) -> Adam {
    Adam::new(if config.weight_decay > 0.0 {
        AdamConfig {
            weight_decay: crate::nn::WeightDecay::Decoupled(config.weight_decay),
            ..AdamConfig::adamw(config.lr)
        }
    } else {
        AdamConfig::adam(config.lr)
    })
}

/// Runs the optimisation from the network's current parameters with a fresh optimiser; returns the loss curve
/// and whether it diverged. The network's parameters end at the best iterate.
pub fn fit_network(
    net: &mut dyn FlowNetwork,
    frames: &[Vec<[f32; 3]>],
    times: &[f32; 4],
    config: &FitConfig,
) -> FitReport {
    fit_network_with(net, &mut optimizer(config), frames, times, config)
}

/// [`fit_network`] continuing with the optimiser `adam` (a warm start keeps its moment estimates: a fresh Adam's
/// first steps move every parameter by about the learning rate, whatever its gradient, and would shake a
/// converged network).
pub fn fit_network_with(
    net: &mut dyn FlowNetwork,
    adam: &mut Adam,
    frames: &[Vec<[f32; 3]>],
    times: &[f32; 4],
    config: &FitConfig,
) -> FitReport {
    let start = Instant::now();
    if config.warm_start {
        net.prepare_warm(frames, times);
    } else {
        net.prepare(frames, times);
    }
    let mut losses = WindowLosses::new(config.losses, frames, &SOURCES);
    let mut curve = Vec::with_capacity(config.iterations);
    let mut best = (f32::INFINITY, net.params().values().to_vec());
    let mut since_improvement = 0;
    let mut diverged = false;
    for iteration in 0..config.iterations {
        net.params_mut().zero_grads();
        let mut total = 0.0f32;
        for &s in &SOURCES {
            net.begin_frame(&frames[s], times[s]);
            for (d, &t_dst) in times.iter().enumerate() {
                let flow = net.forward_time(t_dst).to_vec();
                let (loss, grad) = losses.pass(iteration, s, &frames[s], &flow, d, &frames[d]);
                total += loss;
                net.backward_time(&grad);
            }
            net.end_frame();
        }
        if !total.is_finite() || net.params().grads().iter().any(|g| !g.is_finite()) {
            diverged = true;
            break;
        }
        curve.push(total);
        if total < best.0 {
            if total < best.0 * (1.0 - config.min_improvement) {
                since_improvement = 0;
            }
            best.0 = total;
            best.1.copy_from_slice(net.params().values());
        } else {
            since_improvement += 1;
        }
        if config.patience > 0 && since_improvement >= config.patience {
            break;
        }
        adam.step(net.params_mut());
    }
    if best.0.is_finite() {
        net.params_mut().values_mut().copy_from_slice(&best.1);
    }
    FitReport { losses: curve, wall: start.elapsed(), diverged }
}

struct Fitted<N> {
    network: N,
    optimizer: Adam,
    sweeps: Vec<Cloud>,
    /// Each sweep's points in the common frame (the first sweep's; the sweeps' own without ego-motion).
    common: Vec<Vec<[f32; 3]>>,
    /// Each sweep's sensor pose in the common frame.
    poses: [Isometry3<f64>; 4],
    /// Per sweep, the points whose residual is applied (`None`: all).
    moving: Option<Vec<Vec<bool>>>,
    /// k-d trees of the sweeps in their own frames, built when an ego-motion blend first needs one.
    trees: [Option<crate::cloud::NearestNeighbors>; 4],
    times: WindowTimes,
    /// The middle frames' points followed through the window (the `trajectory` assembly), built on first use.
    trajectories: [Option<Trajectories>; 2],
    /// Per (nearer, other) sweep pair, the nearer sweep's objects that moved, in its own frame; found on first use.
    objects: Vec<((usize, usize), Vec<MovedObject>)>,
}

/// Where in `cache` the objects of sweep `nearer` that moved on the way to sweep `other` (in `nearer`'s own
/// frame) are, found first if they are not there yet.
fn objects_between(
    cache: &mut Vec<((usize, usize), Vec<MovedObject>)>,
    sweeps: &[Cloud],
    poses: &[Isometry3<f64>; 4],
    frame_times: &[f64; 4],
    (nearer, other): (usize, usize),
    config: &ObjectMotionConfig,
) -> usize {
    if let Some(slot) = cache.iter().position(|(pair, _)| *pair == (nearer, other)) {
        return slot;
    }
    let in_nearer_frame = |sweep: usize| -> Vec<[f32; 3]> {
        let to_near = poses[nearer].inverse() * poses[sweep];
        sweeps[sweep].xyz.par_iter().map(|p| transform_point(&to_near, p)).collect()
    };
    let other_points = in_nearer_frame(other);
    let beyond = far_side(frame_times, (nearer, other)).filter(|&(b, _)| b < sweeps.len() && config.confirm);
    let beyond_points = beyond.map(|(b, _)| in_nearer_frame(b));
    let beyond = beyond.zip(beyond_points.as_deref()).map(|((_, time_ratio), points)| Beyond { points, time_ratio });
    cache.push(((nearer, other), moved_objects(&sweeps[nearer].xyz, &other_points, beyond, config)));
    cache.len() - 1
}

/// The sweep on the nearer one's far side from the other, when the window has one, and the time from it to the
/// nearer sweep over the time from the nearer sweep to the other ([`Beyond`]: it confirms the objects' shifts).
fn far_side(frame_times: &[f64; 4], (nearer, other): (usize, usize)) -> Option<(usize, f32)> {
    let beyond = (2 * nearer).checked_sub(other).filter(|&b| b < frame_times.len())?;
    let ratio = (frame_times[nearer] - frame_times[beyond]) / (frame_times[other] - frame_times[nearer]);
    (ratio.is_finite() && ratio > 0.0).then_some((beyond, ratio as f32))
}

/// A learned model as a [`SceneModel`]: a fresh network per window (from `make`), fitted by [`fit_network`].
pub struct LearnedModel<N: FlowNetwork> {
    name: &'static str,
    config: FitConfig,
    make: Box<dyn Fn(u64) -> N + Send>,
    ego: EgoMotion,
    moving: MovingPointsTest,
    fitted: Option<Fitted<N>>,
}

impl<N: FlowNetwork> LearnedModel<N> {
    pub fn new(name: &'static str, config: FitConfig, make: impl Fn(u64) -> N + Send + 'static) -> Self {
        let (ego, moving) =
            (EgoMotion::new(config.ego_motion.icp), MovingPointsTest::new(config.ego_motion.moving_points));
        Self { name, config, make: Box::new(make), ego, moving, fitted: None }
    }

    pub fn config(&self) -> &FitConfig {
        &self.config
    }

    /// The `blended` assembly's reach: radius and neighbour count.
    fn blend_reach(&self) -> BlendReach {
        BlendReach { radius: self.config.blend_radius, neighbors: self.config.blend_neighbors }
    }

    /// Frame `source`'s points moved to `stamp` by the fitted flow, in the common frame. With the moving-point
    /// test only the moving points are evaluated (the others keep their place): a few per cent of a sweep. Their
    /// voxels share the flow of their first moving point (before, of their first point, moving or not).
    fn warped_points(&mut self, source: usize, stamp: Time) -> Result<Vec<[f32; 3]>, ModelError> {
        let fitted = self.fitted.as_mut().ok_or(ModelError::NotFitted)?;
        let frame_times = fitted.times.frame_times();
        let (t_src, t_dst) = (frame_times[source] as f32, fitted.times.normalised(stamp) as f32);
        let points = &fitted.common[source];
        let network = &mut fitted.network;
        let gate = if self.config.ego_motion.enabled { self.config.ego_motion.residual_gate } else { 0.0 };
        let g2 = gate * gate;
        let moved = |p: &[f32; 3], f: &[f32; 3]| {
            if f[0] * f[0] + f[1] * f[1] + f[2] * f[2] < g2 {
                *p
            } else {
                [p[0] + f[0], p[1] + f[1], p[2] + f[2]]
            }
        };
        let voxel = self.config.predict_voxel;
        match fitted.moving.as_ref().map(|m| &m[source]) {
            Some(mask) => {
                let indices: Vec<usize> = (0..points.len()).filter(|&i| mask[i]).collect();
                let mut out = points.clone();
                if !indices.is_empty() {
                    let subset: Vec<[f32; 3]> = indices.iter().map(|&i| points[i]).collect();
                    let flow = shared_flow(&subset, voxel, |p| network.predict(p, t_src, t_dst));
                    for (&i, f) in indices.iter().zip(&flow) {
                        out[i] = moved(&points[i], f);
                    }
                }
                Ok(out)
            }
            None => {
                let flow = shared_flow(points, voxel, |p| network.predict(p, t_src, t_dst));
                Ok(points.iter().zip(&flow).map(|(p, f)| moved(p, f)).collect())
            }
        }
    }

    /// The map from the common frame into the sensor frame at `stamp` (the pose interpolated on SE(3) between
    /// the frames around it; the identity without ego-motion).
    fn to_sensor_at(&self, stamp: Time) -> Result<Isometry3<f64>, ModelError> {
        let fitted = self.fitted.as_ref().ok_or(ModelError::NotFitted)?;
        let (a, s) = fitted.times.bracket(stamp);
        Ok(interpolate(&fitted.poses[a], &fitted.poses[a + 1], s).inverse())
    }

    /// Points of the common frame seen from the sensor at `stamp`.
    fn to_sensor_frame(&self, mut xyz: Vec<[f32; 3]>, stamp: Time) -> Result<Vec<[f32; 3]>, ModelError> {
        if self.config.ego_motion.enabled {
            let to_sensor = self.to_sensor_at(stamp)?;
            xyz.iter_mut().for_each(|p| *p = transform_point(&to_sensor, p));
        }
        Ok(xyz)
    }

    /// Frame `source`'s points followed through the window: flowed to every other frame time and snapped onto
    /// that frame's real sweep.
    fn trajectories(&mut self, source: usize) -> Result<&Trajectories, ModelError> {
        let slot = source - SOURCES[0];
        let fitted = self.fitted.as_ref().ok_or(ModelError::NotFitted)?;
        if fitted.trajectories[slot].is_none() {
            let stamps = fitted.times.stamps;
            let flowed: Vec<Vec<[f32; 3]>> = (0..4)
                .map(|k| if k == source { Ok(Vec::new()) } else { self.warped_points(source, stamps[k]) })
                .collect::<Result<_, _>>()?;
            let fitted = self.fitted.as_mut().ok_or(ModelError::NotFitted)?;
            let positions: [Vec<[f32; 3]>; 4] = std::array::from_fn(|k| {
                let frame = &fitted.common[k];
                if k == source {
                    frame.clone()
                } else {
                    snap(&flowed[k], frame, self.config.snap, self.config.snap_radius)
                }
            });
            fitted.trajectories[slot] = Some(Trajectories::new(fitted.times.frame_times(), positions));
        }
        Ok(self.fitted.as_ref().and_then(|f| f.trajectories[slot].as_ref()).expect("built above"))
    }

    /// Frame `source` as a sweep at `stamp` (its layout and attributes, its points moved).
    fn warp(&mut self, source: usize, stamp: Time) -> Result<Cloud, ModelError> {
        let xyz = self.warped_points(source, stamp)?;
        let xyz = self.to_sensor_frame(xyz, stamp)?;
        let fitted = self.fitted.as_ref().ok_or(ModelError::NotFitted)?;
        Ok(moved_sweep(&fitted.sweeps[source], xyz, stamp))
    }
}

impl<N: FlowNetwork> SceneModel for LearnedModel<N> {
    fn name(&self) -> &'static str {
        self.name
    }

    fn fit(&mut self, window: &[Cloud]) -> Result<FitReport, ModelError> {
        check_window(window)?;
        let start = Instant::now();
        let times = WindowTimes::of(window);
        let tau = times.frame_times().map(|t| t as f32);
        let (poses, common, prepared) = if self.config.ego_motion.enabled {
            // The moving-point test's voxels of the sweeps not grouped yet (after the first window, the newest) need
            // no poses: grouped while the window is registered.
            let (ego, moving) = (&mut self.ego, &mut self.moving);
            let prepare = self.config.ego_motion.moving_points.enabled;
            let (poses, prepared) =
                rayon::join(|| ego.window_poses(window), || prepare.then(|| moving.prepare(window)));
            let common =
                window.iter().zip(&poses).map(|(c, pose)| c.xyz.iter().map(|p| transform_point(pose, p)).collect());
            (poses, common.collect(), prepared)
        } else {
            ([Isometry3::identity(); 4], window.iter().map(|c| c.xyz.clone()).collect::<Vec<_>>(), None)
        };
        // The moving-point test runs with ego-motion only: prepared above exactly then.
        let moving = prepared.map(|prepared| self.moving.prepared_window(window, &poses, prepared));
        // With the moving-point test the network sees only what moved; a window where something moved in too
        // few places has nothing to fit, and no residual is applied.
        let sources: &Vec<Vec<[f32; 3]>> = moving.as_ref().map_or(&common, |m| &m.samples);
        let too_few = moving.as_ref().is_some_and(|m| m.samples.iter().any(|s| s.len() < MIN_MOVING_POINTS));
        let frames: Vec<Vec<[f32; 3]>> = sources
            .iter()
            .enumerate()
            .map(|(i, xyz)| {
                if self.config.fit_points == 0 || xyz.len() <= self.config.fit_points {
                    xyz.clone()
                } else {
                    let idx = sampling::random_indices(xyz.len(), self.config.fit_points, self.config.seed + i as u64);
                    idx.into_iter().map(|j| xyz[j]).collect()
                }
            })
            .collect();
        let (mut network, mut optimizer) = match self.fitted.take() {
            Some(previous) if self.config.warm_start => (previous.network, previous.optimizer),
            _ => ((self.make)(self.config.seed), optimizer(&self.config)),
        };
        let mut report = if too_few {
            FitReport::default()
        } else {
            fit_network_with(&mut network, &mut optimizer, &frames, &tau, &self.config)
        };
        let moving = moving.map(|mut m| {
            if too_few {
                m.masks.iter_mut().for_each(|mask| mask.fill(false));
            }
            m.masks
        });
        // The fit's wall time includes the registration.
        report.wall = start.elapsed();
        self.fitted = Some(Fitted {
            network,
            optimizer,
            sweeps: window.to_vec(),
            common,
            poses,
            moving,
            trees: Default::default(),
            times,
            trajectories: [None, None],
            objects: Vec::new(),
        });
        Ok(report)
    }

    /// The sweep at `stamp`, assembled as configured.
    fn predict(&mut self, stamp: Time) -> Result<Cloud, ModelError> {
        let fitted = self.fitted.as_ref().ok_or(ModelError::NotFitted)?;
        fitted.times.check_inside(stamp)?;
        let frame_times = fitted.times.frame_times();
        let tau = fitted.times.normalised(stamp);
        // The frames around t: the middle two for the papers' targets (and `middle` mode), the last two in
        // `latest` mode. The nearer one is warped; `blended` blends it towards the other.
        let (nearer, other, _) = fitted.times.nearer_end(stamp);
        match self.config.assembly {
            Assembly::Nearest => self.warp(nearer, stamp),
            Assembly::Fused => {
                let a = self.warp(1, stamp)?;
                let b = self.warp(2, stamp)?;
                let count = if nearer == 1 { a.len() } else { b.len() };
                let mut merged = a;
                merged.append(&b);
                let keep = sampling::random_indices(merged.len(), count, self.config.seed ^ stamp.as_nanos() as u64);
                Ok(merged.select(&keep))
            }
            Assembly::Blended => {
                // The points first, then the sweep: its geometric fields follow the final positions.
                let warped = self.warped_points(nearer, stamp)?;
                let mut xyz = self.to_sensor_frame(warped, stamp)?;
                let render = &self.config.ego_motion.render;
                if self.config.ego_motion.enabled && render.enabled {
                    let fitted = self.fitted.as_ref().ok_or(ModelError::NotFitted)?;
                    xyz = render_far(&fitted.sweeps[nearer].xyz, &xyz, render);
                }
                let weight = ((tau - frame_times[nearer]) / (frame_times[other] - frame_times[nearer])).abs();
                if weight > 0.0 && self.config.ego_motion.enabled {
                    let to_sensor = self.to_sensor_at(stamp)?;
                    let (reach, ground, objects) =
                        (self.blend_reach(), &self.config.ego_motion.ground_rays, &self.config.ego_motion.objects);
                    let fitted = self.fitted.as_mut().ok_or(ModelError::NotFitted)?;
                    let Fitted { sweeps, poses, trees, objects: found, .. } = fitted;
                    let other_to_sensor = to_sensor * poses[other];
                    // The blend and the ground re-cast, and beside them (they read only the raw sweeps and their
                    // poses) the objects that moved: the sequential parts of each (k-d tree builds, grouping)
                    // overlap the other's parallel ones.
                    let (blended, slot) = rayon::join(
                        || {
                            // Ego-motion first: blend towards the other sweep as registered (rigid's blend: a
                            // nearest-neighbour scene flow), through its own k-d tree — no second network prediction.
                            let raw = &sweeps[other].xyz;
                            let tree = trees[other].get_or_insert_with(|| crate::cloud::NearestNeighbors::new(raw));
                            let mut xyz =
                                blend_towards_registered(&xyz, tree, raw, &other_to_sensor, weight as f32, reach);
                            // Then the ground along the nearer sweep's own rays.
                            if ground.enabled {
                                recast_ground(&mut xyz, &sweeps[nearer].xyz, raw, &other_to_sensor, ground);
                            }
                            xyz
                        },
                        || {
                            objects
                                .enabled
                                .then(|| objects_between(found, sweeps, poses, &frame_times, (nearer, other), objects))
                        },
                    );
                    xyz = blended;
                    // Last, the objects that moved, each by its share of its own shift.
                    if let Some(slot) = slot {
                        let near_to_sensor = to_sensor * poses[nearer];
                        let raw = &sweeps[nearer].xyz;
                        for object in &found[slot].1 {
                            let shift = object.shift.map(|v| weight as f32 * v);
                            for &i in &object.points {
                                let p = raw[i as usize];
                                xyz[i as usize] = transform_point(
                                    &near_to_sensor,
                                    &[p[0] + shift[0], p[1] + shift[1], p[2] + shift[2]],
                                );
                            }
                        }
                    }
                } else if weight > 0.0 {
                    // Without ego-motion the sweeps share the frame the network warps in.
                    let far = self.warped_points(other, stamp)?;
                    let tree = crate::cloud::NearestNeighbors::new(&far);
                    let same = |p: &[f32; 3]| *p;
                    xyz = blend_towards(&xyz, &tree, &far, same, same, weight as f32, self.blend_reach());
                }
                let fitted = self.fitted.as_ref().ok_or(ModelError::NotFitted)?;
                Ok(moved_sweep(&fitted.sweeps[nearer], xyz, stamp))
            }
            Assembly::Trajectory => {
                // Trajectories follow the middle frames' points.
                let nearer = nearer.clamp(SOURCES[0], SOURCES[1]);
                let xyz = self.trajectories(nearer)?.at(tau);
                let xyz = self.to_sensor_frame(xyz, stamp)?;
                let fitted = self.fitted.as_ref().ok_or(ModelError::NotFitted)?;
                Ok(moved_sweep(&fitted.sweeps[nearer], xyz, stamp))
            }
        }
    }

    /// Drops the fitted network, so the next fit starts from a fresh one even with `warm_start`, and the kept
    /// registrations and moving-point tests.
    fn reset(&mut self) {
        self.fitted = None;
        self.ego.reset();
        self.moving.reset();
    }

    fn set_window_poses(&mut self, poses: Option<[Isometry3<f64>; 4]>) {
        self.ego.set_given(poses);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_far_side_sweep_and_its_time_ratio() {
        let even = [0.0, 1.0 / 3.0, 2.0 / 3.0, 1.0];
        let (b, r) = far_side(&even, (1, 2)).unwrap();
        assert_eq!(b, 0);
        assert!((r - 1.0).abs() < 1e-6);
        assert_eq!(far_side(&even, (2, 1)).map(|(b, _)| b), Some(3));
        // The window's ends have no far side.
        assert_eq!(far_side(&even, (0, 1)), None);
        assert_eq!(far_side(&even, (3, 2)), None);
        // Uneven stamps: 0.2 before the nearer sweep against 0.4 to the other; 0.4 after against 0.4 before.
        let uneven = [0.0, 0.2, 0.6, 1.0];
        let (b, r) = far_side(&uneven, (1, 2)).unwrap();
        assert_eq!(b, 0);
        assert!((r - 0.5).abs() < 1e-6, "{r}");
        let (b, r) = far_side(&uneven, (2, 1)).unwrap();
        assert_eq!(b, 3);
        assert!((r - 1.0).abs() < 1e-6, "{r}");
    }
}
