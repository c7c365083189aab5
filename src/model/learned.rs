//! A learned model: ego-motion, the moving objects, the learned residual, then the assembly — the stages in that
//! order around any [`FlowNetwork`] (NeuroGauss4D-PCI or NeuralPCI).
//!
//! Fit: the window's sweeps are registered ([`EgoMotion`], each pair once) and moved into the first sweep's frame,
//! the moving-point test picks the points that moved ([`MovingPointsTest`]), and the network is fitted to those
//! on a seeded subsample ([`fit_network_with`]). Without ego-motion (the papers' way) the network is fitted to
//! every point and models all motion.
//!
//! Predict at t: the interval's nearer sweep, each point moved by the residual (or followed along its trajectory,
//! [`Trajectories`]) and seen from the sensor's interpolated pose at t; beside the assembly's blend and ground
//! re-cast, the nearer sweep's objects that moved are found ([`WindowObjects`]) and placed by their share of the
//! shift; then the [`Assembler`] puts it together.

use std::sync::Arc;
use std::time::Instant;

use nalgebra::Isometry3;

use super::assembly::{Assembler, OtherSweep, Placed};
use super::dynamic::{MovingPointsTest, ObjectMotionConfig, WindowObjects};
use super::ego::{transform_point, EgoMotion, EgoMotionConfig};
use super::residual::shared_flow::shared_flow;
use super::residual::trajectory::{snap, Trajectories};
use super::residual::{fit::optimizer, fit_network_with, FlowNetwork, ResidualConfig, SOURCES};
use super::stages::Stage;
use super::{check_window, FitReport, ModelError, ModelSettings, SceneModel, WindowTimes, WINDOW_LEN};
use crate::cloud::{sampling, Cloud, NearestNeighbors, Time};
use crate::nn::Adam;

/// Sweep `k`'s points in the common frame, moved there on first use.
fn common<'a>(
    common: &'a mut [Option<Vec<[f32; 3]>>; WINDOW_LEN],
    sweeps: &[Arc<Cloud>],
    poses: &[Isometry3<f64>; WINDOW_LEN],
    k: usize,
) -> &'a Vec<[f32; 3]> {
    common[k].get_or_insert_with(|| {
        let pose = &poses[k];
        if *pose == Isometry3::identity() {
            sweeps[k].xyz.clone()
        } else {
            sweeps[k].xyz.iter().map(|p| transform_point(pose, p)).collect()
        }
    })
}

/// Fewest moving points per sweep worth fitting a residual to.
pub const MIN_MOVING_POINTS: usize = 16;

/// What a fit leaves for the window's predictions.
struct Fitted<N> {
    network: N,
    optimizer: Adam,
    sweeps: Vec<Arc<Cloud>>,
    /// Each sweep's points in the common frame (the first sweep's; the sweeps' own without ego-motion), moved
    /// there when a fit or prediction first needs them.
    common: [Option<Vec<[f32; 3]>>; WINDOW_LEN],
    /// Each sweep's sensor pose in the common frame.
    poses: [Isometry3<f64>; WINDOW_LEN],
    /// Per sweep, the points whose residual is applied (`None`: all).
    moving: Option<Vec<Vec<bool>>>,
    /// k-d trees of the sweeps in their own frames, built when a blend first needs one.
    trees: [Option<NearestNeighbors>; WINDOW_LEN],
    times: WindowTimes,
    /// The middle frames' points followed through the window (`residual.trajectory`), built on first use.
    trajectories: [Option<Trajectories>; 2],
    objects: WindowObjects,
}

/// A learned model as a [`SceneModel`]: a fresh network per window (from `make`), or the previous window's with
/// a warm start.
pub struct LearnedModel<N: FlowNetwork> {
    name: &'static str,
    ego_motion: EgoMotionConfig,
    objects: ObjectMotionConfig,
    residual: ResidualConfig,
    make: Box<dyn Fn(u64) -> N + Send>,
    ego: EgoMotion,
    moving: MovingPointsTest,
    assembler: Assembler,
    fitted: Option<Fitted<N>>,
}

impl<N: FlowNetwork> LearnedModel<N> {
    pub fn new(name: &'static str, settings: &ModelSettings, make: impl Fn(u64) -> N + Send + 'static) -> Self {
        Self {
            name,
            ego_motion: settings.ego_motion,
            objects: settings.objects,
            residual: settings.residual,
            make: Box::new(make),
            ego: EgoMotion::new(settings.ego_motion),
            moving: MovingPointsTest::new(settings.residual.moving_points),
            assembler: Assembler::new(settings.assembly),
            fitted: None,
        }
    }

    pub fn residual(&self) -> &ResidualConfig {
        &self.residual
    }

    /// Frame `source`'s points moved to `stamp` by the fitted flow, in the common frame. With the moving-point
    /// test only the moving points are evaluated (the others keep their place): a few per cent of a sweep. Their
    /// voxels share the flow of their first moving point.
    fn warped_points(&mut self, source: usize, stamp: Time) -> Result<Vec<[f32; 3]>, ModelError> {
        let fitted = self.fitted.as_mut().ok_or(ModelError::NotFitted)?;
        let frame_times = fitted.times.frame_times();
        let points = common(&mut fitted.common, &fitted.sweeps, &fitted.poses, source);
        if fitted.times.ahead(stamp) > 0.0 {
            // A forecast: the residual is pinned only at the frame times. Asked beyond them, or continued from
            // its last interval, it forecasts worse than no residual at all (docs/design.md, "Forecast").
            return Ok(points.clone());
        }
        let (t_src, t_dst) = (frame_times[source] as f32, fitted.times.normalised(stamp) as f32);
        let network = &mut fitted.network;
        let gate = if self.ego_motion.enabled { self.residual.gate } else { 0.0 };
        let g2 = gate * gate;
        let moved = |p: &[f32; 3], f: &[f32; 3]| {
            if f[0] * f[0] + f[1] * f[1] + f[2] * f[2] < g2 {
                *p
            } else {
                [p[0] + f[0], p[1] + f[1], p[2] + f[2]]
            }
        };
        let voxel = self.residual.predict_voxel;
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
        Ok(self.ego.pose_at(&fitted.times, &fitted.poses, stamp).inverse())
    }

    /// Points of the common frame seen from the sensor at `stamp`.
    fn to_sensor_frame(&self, mut xyz: Vec<[f32; 3]>, stamp: Time) -> Result<Vec<[f32; 3]>, ModelError> {
        if self.ego_motion.enabled {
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
            let flowed: Vec<Vec<[f32; 3]>> = (0..WINDOW_LEN)
                .map(|k| if k == source { Ok(Vec::new()) } else { self.warped_points(source, stamps[k]) })
                .collect::<Result<_, _>>()?;
            let trajectory = self.residual.trajectory;
            let fitted = self.fitted.as_mut().ok_or(ModelError::NotFitted)?;
            for k in 0..WINDOW_LEN {
                common(&mut fitted.common, &fitted.sweeps, &fitted.poses, k);
            }
            let positions: [Vec<[f32; 3]>; WINDOW_LEN] = std::array::from_fn(|k| {
                let frame = fitted.common[k].as_ref().expect("moved above");
                if k == source {
                    frame.clone()
                } else {
                    snap(&flowed[k], frame, trajectory.snap, trajectory.radius)
                }
            });
            fitted.trajectories[slot] = Some(Trajectories::new(fitted.times.frame_times(), positions));
        }
        Ok(self.fitted.as_ref().and_then(|f| f.trajectories[slot].as_ref()).expect("built above"))
    }
}

impl<N: FlowNetwork> SceneModel for LearnedModel<N> {
    fn name(&self) -> &'static str {
        self.name
    }

    fn fit(&mut self, window: &[Arc<Cloud>]) -> Result<FitReport, ModelError> {
        check_window(window)?;
        let start = Instant::now();
        let times = WindowTimes::of(window);
        let tau = times.frame_times().map(|t| t as f32);
        let (poses, prepared) = if self.ego_motion.enabled {
            // The moving-point test's voxels of the sweeps not grouped yet (after the first window, the newest) need
            // no poses: grouped while the window is registered.
            let (ego, moving) = (&mut self.ego, &mut self.moving);
            let prepare = self.residual.moving_points.enabled;
            let (poses, prepared) = rayon::join(
                || ego.window_poses(window),
                || prepare.then(|| Stage::MovingPoints.time(|| moving.prepare(window))),
            );
            (poses, prepared)
        } else {
            ([Isometry3::identity(); WINDOW_LEN], None)
        };
        // The moving-point test runs with ego-motion only: prepared above exactly then.
        let moving =
            prepared.map(|prepared| Stage::MovingPoints.time(|| self.moving.prepared_window(window, &poses, prepared)));
        // With the moving-point test the network sees only what moved; a window where something moved in too
        // few places has nothing to fit, and no residual is applied.
        let mut common: [Option<Vec<[f32; 3]>>; WINDOW_LEN] = Default::default();
        if moving.is_none() {
            for k in 0..WINDOW_LEN {
                self::common(&mut common, window, &poses, k);
            }
        }
        let every_point: Vec<Vec<[f32; 3]>>;
        let sources: &Vec<Vec<[f32; 3]>> = match &moving {
            Some(m) => &m.samples,
            None => {
                every_point = common.iter().map(|c| c.clone().expect("moved above")).collect();
                &every_point
            }
        };
        let too_few = moving.as_ref().is_some_and(|m| m.samples.iter().any(|s| s.len() < MIN_MOVING_POINTS));
        let fit = &self.residual.fit;
        let frames: Vec<Vec<[f32; 3]>> = sources
            .iter()
            .enumerate()
            .map(|(i, xyz)| {
                if fit.fit_points == 0 || xyz.len() <= fit.fit_points {
                    xyz.clone()
                } else {
                    let idx = sampling::random_indices(xyz.len(), fit.fit_points, fit.seed + i as u64);
                    idx.into_iter().map(|j| xyz[j]).collect()
                }
            })
            .collect();
        let (mut network, mut optimizer) = match self.fitted.take() {
            Some(previous) if fit.warm_start => (previous.network, previous.optimizer),
            _ => ((self.make)(fit.seed), optimizer(fit)),
        };
        let mut report = if too_few {
            FitReport::default()
        } else {
            Stage::Fit.time(|| fit_network_with(&mut network, &mut optimizer, &frames, &tau, fit))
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
            objects: WindowObjects::default(),
        });
        Ok(report)
    }

    fn predict(&mut self, stamp: Time) -> Result<Cloud, ModelError> {
        let fitted = self.fitted.as_ref().ok_or(ModelError::NotFitted)?;
        fitted.times.check_reachable(stamp)?;
        let frame_times = fitted.times.frame_times();
        let tau = fitted.times.normalised(stamp);
        // The frames around t: the middle two for the papers' targets (and `middle` mode), the last two in
        // `latest` mode.
        let (nearer, other, _) = fitted.times.nearer_end(stamp);
        // After the newest sweep (a forecast) nothing later is blended in, and the objects that moved continue the
        // shift the last interval shows: `share` is the share of an object's shift from the nearer sweep to the
        // other that places it at t (negative ahead of the window: onwards, away from the older sweep). The
        // trajectories' cubic is not extrapolated.
        let ahead = fitted.times.ahead(stamp) as f32;
        if self.residual.trajectory.enabled && ahead == 0.0 {
            // Trajectories follow the middle frames' points through all four sweeps: nothing left to blend.
            let nearer = nearer.clamp(SOURCES[0], SOURCES[1]);
            let xyz = self.trajectories(nearer)?.at(tau);
            let xyz = self.to_sensor_frame(xyz, stamp)?;
            let fitted = self.fitted.as_ref().ok_or(ModelError::NotFitted)?;
            return Ok(self.assembler.assemble(&fitted.sweeps[nearer], xyz, None, Placed::new, stamp));
        }
        let weight = if ahead > 0.0 {
            0.0
        } else {
            ((tau - frame_times[nearer]) / (frame_times[other] - frame_times[nearer])).abs() as f32
        };
        let share = if ahead > 0.0 { -ahead } else { weight };
        let xyz = Stage::Motion.time(|| {
            let xyz = self.warped_points(nearer, stamp)?;
            self.to_sensor_frame(xyz, stamp)
        })?;
        let to_sensor = self.to_sensor_at(stamp)?;
        let (blends, needs_other) = (self.assembler.blends(weight), self.assembler.reads_other(weight));
        // Without ego-motion the sweeps share the frame the network warps in: the other sweep is warped to t too.
        let warped_other =
            if !self.ego_motion.enabled && needs_other { Some(self.warped_points(other, stamp)?) } else { None };
        let warped_tree = warped_other.as_ref().filter(|_| blends).map(|points| NearestNeighbors::new(points));
        let fitted = self.fitted.as_mut().ok_or(ModelError::NotFitted)?;
        let Fitted { sweeps, poses, trees, objects: found, .. } = fitted;
        let other_sweep = match &warped_other {
            Some(points) => {
                Some(OtherSweep { points, tree: warped_tree.as_ref(), to_sensor: Isometry3::identity(), weight })
            }
            None if self.ego_motion.enabled && needs_other => {
                // Ego-motion first: the other sweep as registered (rigid's blend: a nearest-neighbour scene flow),
                // through its own k-d tree — no second network prediction.
                let raw = &sweeps[other].xyz;
                let tree = blends.then(|| &*trees[other].get_or_insert_with(|| NearestNeighbors::new(raw)));
                Some(OtherSweep { points: raw, tree, to_sensor: to_sensor * poses[other], weight })
            }
            None => None,
        };
        // The objects that moved, each placed by its share of its own shift.
        let objects = &self.objects;
        let with_objects = self.ego_motion.enabled && objects.enabled && share != 0.0;
        let (sweeps, poses) = (&*sweeps, &*poses);
        let placed = move || -> Placed {
            if !with_objects {
                return Placed::new();
            }
            Stage::Objects.time(|| {
                let near_to_sensor = to_sensor * poses[nearer];
                let raw = &sweeps[nearer].xyz;
                let mut placed = Placed::new();
                for object in found.between(sweeps, poses, &frame_times, (nearer, other), objects) {
                    let shift = object.shift.map(|v| share * v);
                    placed.extend(object.points.iter().map(|&i| {
                        let p = raw[i as usize];
                        (i, transform_point(&near_to_sensor, &[p[0] + shift[0], p[1] + shift[1], p[2] + shift[2]]))
                    }));
                }
                placed
            })
        };
        Ok(self.assembler.assemble(&sweeps[nearer], xyz, other_sweep, placed, stamp))
    }

    /// Drops the fitted network, so the next fit starts from a fresh one even with a warm start, and the kept
    /// registrations and moving-point tests.
    fn reset(&mut self) {
        self.fitted = None;
        self.ego.reset();
        self.moving.reset();
    }

    fn set_window_poses(&mut self, poses: Option<[Isometry3<f64>; WINDOW_LEN]>) {
        self.ego.set_given(poses);
    }

    fn set_motion_ahead(&mut self, ahead: Option<super::MotionAhead>) -> bool {
        self.ego.set_ahead(ahead)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::metrics::chamfer;
    use crate::model::ego::IcpConfig;
    use crate::model::residual::{NeuralPciNetwork, ResidualConfig};
    use crate::model::test_scenes::{accelerating_blob, assert_learns_a_translation, papers_way, room_sweep};

    fn neuralpci(settings: &ModelSettings) -> LearnedModel<NeuralPciNetwork> {
        let width = settings.residual.neuralpci.width;
        LearnedModel::new("neuralpci", settings, move |seed| NeuralPciNetwork::new(width, seed))
    }

    fn small(iterations: usize, width: usize) -> impl FnOnce(&mut ResidualConfig) {
        move |r: &mut ResidualConfig| {
            r.neuralpci.width = width;
            r.fit.iterations = iterations;
            r.fit.lr = 3e-3;
        }
    }

    /// A small blob translating at constant velocity: a fitted field must beat copy-nearest at the midpoint.
    #[test]
    fn a_short_fit_learns_a_translation() {
        assert_learns_a_translation(&mut neuralpci(&papers_way(small(150, 32))));
    }

    /// The trajectory on an accelerating blob: the cubic through the snapped frame positions follows the
    /// acceleration, the network's own warp falls behind.
    #[test]
    fn the_trajectory_follows_an_acceleration() {
        let window: Vec<std::sync::Arc<Cloud>> =
            (0..4).map(|k| accelerating_blob(3 * k)).map(std::sync::Arc::new).collect();
        let fit = |trajectory: bool| {
            let mut model = neuralpci(&papers_way(|r| {
                small(150, 32)(r);
                r.trajectory.enabled = trajectory;
            }));
            model.fit(&window).unwrap();
            model
        };
        let (mut trajectory, mut network) = (fit(true), fit(false));
        for k in [4, 5] {
            let truth = accelerating_blob(k);
            let predicted = trajectory.predict(truth.stamp).unwrap();
            assert_eq!((predicted.len(), predicted.stamp), (300, truth.stamp));
            let cd_trajectory = chamfer(&predicted.xyz, &truth.xyz);
            let cd_network = chamfer(&network.predict(truth.stamp).unwrap().xyz, &truth.xyz);
            assert!(cd_trajectory < 0.5 * cd_network, "sweep {k}: trajectory {cd_trajectory} vs network {cd_network}");
        }
    }

    /// With a warm start the second window's fit continues from the first window's network; after `reset` it
    /// starts from a fresh one, exactly like a model that never saw the first window.
    #[test]
    fn reset_ends_the_warm_start() {
        let settings = papers_way(|r| {
            small(5, 16)(r);
            r.fit.warm_start = true;
        });
        let first: Vec<std::sync::Arc<Cloud>> =
            (0..4).map(|k| accelerating_blob(3 * k)).map(std::sync::Arc::new).collect();
        let second: Vec<std::sync::Arc<Cloud>> =
            (0..4).map(|k| accelerating_blob(3 * k + 1)).map(std::sync::Arc::new).collect();
        let curve = |model: &mut dyn SceneModel| model.fit(&second).unwrap().losses;
        let fresh = curve(&mut neuralpci(&settings));
        let mut warm = neuralpci(&settings);
        warm.fit(&first).unwrap();
        let continued = curve(&mut warm);
        assert_ne!(continued, fresh, "the warm start carried nothing over");
        warm.fit(&first).unwrap();
        warm.reset();
        assert_eq!(curve(&mut warm), fresh);
    }

    /// The room, registered at 0.2 m voxels, with the residual as `residual` sets it.
    fn room_settings(ego: bool, residual: impl FnOnce(&mut ResidualConfig)) -> ModelSettings {
        let mut settings = papers_way(|r| {
            r.neuralpci.width = 16;
            r.fit.fit_points = 512;
            residual(r);
        });
        settings.ego_motion.enabled = ego;
        settings.ego_motion.icp = IcpConfig { voxel: 0.2, ..Default::default() };
        settings
    }

    /// Ego-motion first: in a static world every residual is under the gate, so the prediction is the nearer
    /// sweep moved by the registered, interpolated ego-motion — whatever the barely fitted network says.
    #[test]
    fn ego_motion_first_leaves_a_static_world_to_the_registration() {
        let window: Vec<std::sync::Arc<Cloud>> = (0..4).map(room_sweep).map(std::sync::Arc::new).collect();
        let fit = |ego: bool| {
            let mut model = neuralpci(&room_settings(ego, |r| {
                r.fit.iterations = 2;
                r.gate = 5.0;
            }));
            model.fit(&window).unwrap();
            model
        };
        let midpoint = Time::from_nanos(150_000_000);
        let predicted = fit(true).predict(midpoint).unwrap();
        // Sweep 1 seen from 0.15 m further along x.
        for (p, q) in window[1].xyz.iter().zip(&predicted.xyz) {
            let error = ((p[0] - 0.15 - q[0]).powi(2) + (p[1] - q[1]).powi(2) + (p[2] - q[2]).powi(2)).sqrt();
            assert!(error < 0.02, "{p:?} → {q:?}");
        }
        // Without ego-motion the two-iteration network cannot place the sweep.
        let plain = fit(false).predict(midpoint).unwrap();
        let truth: Vec<[f32; 3]> = window[1].xyz.iter().map(|p| [p[0] - 0.15, p[1], p[2]]).collect();
        assert!(chamfer(&plain.xyz, &truth) > 10.0 * chamfer(&predicted.xyz, &truth));
    }

    /// With the moving-point test the residual is applied only to what moved: the static room is exactly where
    /// ego-motion puts it even with no gate, and the moving board gets the network's residual.
    #[test]
    fn only_the_moving_points_get_the_residual() {
        // The room, and a 2 m × 1 m board 2 m out that moves 3 m per sweep along x (the sensor 0.3 m).
        let sweep = |k: i64| {
            let mut cloud = room_sweep(k);
            for a in 0..20 {
                for b in 0..10 {
                    cloud.xyz.push([3.0 * k as f32 - 0.3 * k as f32 + a as f32 * 0.1, 2.0, -1.0 + b as f32 * 0.1]);
                }
            }
            cloud
        };
        let window: Vec<std::sync::Arc<Cloud>> = (0..4).map(sweep).map(std::sync::Arc::new).collect();
        let mut model = neuralpci(&room_settings(true, |r| {
            r.fit.iterations = 20;
            r.gate = 0.0;
            r.moving_points.enabled = true;
            (r.moving_points.voxel, r.moving_points.threshold) = (0.3, 0.5);
        }));
        model.fit(&window).unwrap();
        let predicted = model.predict(Time::from_nanos(140_000_000)).unwrap();
        let room = window[1].len() - 200;
        let error = |p: &[f32; 3], q: &[f32; 3]| {
            ((p[0] - 0.12 - q[0]).powi(2) + (p[1] - q[1]).powi(2) + (p[2] - q[2]).powi(2)).sqrt()
        };
        for (p, q) in window[1].xyz[..room].iter().zip(&predicted.xyz[..room]) {
            assert!(error(p, q) < 0.02, "static {p:?} → {q:?}");
        }
        // The board's points: the network's residual (whatever it learned in 20 steps) moved them off ego-motion's
        // place.
        let moved =
            window[1].xyz[room..].iter().zip(&predicted.xyz[room..]).filter(|(p, q)| error(p, q) > 0.02).count();
        assert!(moved > 100, "{moved} of 200 board points carry a residual");
    }
}
