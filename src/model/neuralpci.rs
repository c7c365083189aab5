//! The NeuralPCI baseline (Zheng et al., CVPR 2023): the 4D neural field alone, as released — a fresh network
//! per window, Adam at 1e-3, both middle frames warped to all four frame times each iteration.
//!
//! Released settings are W = 512 and 1000 iterations (minutes per window on a GPU); the defaults here are the
//! CPU budget's (`width`, `fit.iterations` are configurable).

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use super::fit::{FitConfig, LearnedModel};
use super::flow::FlowNetwork;
use crate::nn::neural_field::{NeuralPciField, NeuralPciWorkspace};
use crate::nn::ParamStore;

/// Settings of the NeuralPCI baseline.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct NeuralPciConfig {
    /// Hidden width W (512 in the paper).
    pub width: usize,
    pub fit: FitConfig,
}

impl Default for NeuralPciConfig {
    fn default() -> Self {
        Self { width: 128, fit: FitConfig { iterations: 300, ..FitConfig::default() } }
    }
}

/// The field with its parameters and buffers.
pub struct NeuralPciNetwork {
    field: NeuralPciField,
    store: ParamStore,
    workspace: NeuralPciWorkspace,
}

impl NeuralPciNetwork {
    pub fn new(width: usize, seed: u64) -> Self {
        let mut store = ParamStore::new();
        let field = NeuralPciField::new(width, &mut store, &mut ChaCha8Rng::seed_from_u64(seed));
        let workspace = field.workspace();
        Self { field, store, workspace }
    }
}

impl FlowNetwork for NeuralPciNetwork {
    fn params(&self) -> &ParamStore {
        &self.store
    }

    fn params_mut(&mut self) -> &mut ParamStore {
        &mut self.store
    }

    fn begin_frame(&mut self, points: &[[f32; 3]], t_src: f32) {
        self.field.begin_frame(&self.store, points, t_src, &mut self.workspace);
    }

    fn forward_time(&mut self, t_dst: f32) -> &[[f32; 3]] {
        self.field.forward_time(&self.store, t_dst, &mut self.workspace)
    }

    fn backward_time(&mut self, d_displacement: &[[f32; 3]]) {
        self.field.backward_time(&mut self.store, &mut self.workspace, d_displacement);
    }

    fn end_frame(&mut self) {
        self.field.end_frame(&mut self.store, &mut self.workspace, None);
    }

    fn predict(&mut self, points: &[[f32; 3]], t_src: f32, t_dst: f32) -> Vec<[f32; 3]> {
        let mut out = vec![[0.0; 3]; points.len()];
        self.field.predict(&self.store, points, t_src, t_dst, &mut self.workspace, &mut out);
        out
    }
}

/// The NeuralPCI scene model.
pub fn neuralpci(config: NeuralPciConfig) -> LearnedModel<NeuralPciNetwork> {
    let width = config.width;
    LearnedModel::new("neuralpci", config.fit, move |seed| NeuralPciNetwork::new(width, seed))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::cloud::Cloud;
    use crate::metrics::chamfer;
    use crate::model::fit::Assembly;
    use crate::model::test_scenes::{accelerating_blob, assert_learns_a_translation, room_sweep};
    use crate::model::SceneModel;

    /// A small blob translating at constant velocity: a fitted field must beat copy-nearest at the midpoint.
    #[test]
    fn a_short_fit_learns_a_translation() {
        let mut model = neuralpci(NeuralPciConfig {
            width: 32,
            fit: FitConfig { iterations: 150, lr: 3e-3, ..FitConfig::default() },
        });
        assert_learns_a_translation(&mut model);
    }

    /// The `trajectory` assembly on an accelerating blob: the cubic through the snapped frame positions follows
    /// the acceleration, the network's own warp and a chord between the middle frames fall behind.
    #[test]
    fn the_trajectory_assembly_follows_an_acceleration() {
        let window: Vec<Cloud> = (0..4).map(|k| accelerating_blob(3 * k)).collect();
        let fit = |assembly| {
            let mut model = neuralpci(NeuralPciConfig {
                width: 32,
                fit: FitConfig { iterations: 150, lr: 3e-3, assembly, ..FitConfig::default() },
            });
            model.fit(&window).unwrap();
            model
        };
        let (mut trajectory, mut nearest) = (fit(Assembly::Trajectory), fit(Assembly::Nearest));
        for k in [4, 5] {
            let truth = accelerating_blob(k);
            let predicted = trajectory.predict(truth.stamp).unwrap();
            assert_eq!((predicted.len(), predicted.stamp), (300, truth.stamp));
            let cd_trajectory = chamfer(&predicted.xyz, &truth.xyz);
            let cd_network = chamfer(&nearest.predict(truth.stamp).unwrap().xyz, &truth.xyz);
            eprintln!("sweep {k}: trajectory {cd_trajectory:.5}, network {cd_network:.5}");
            assert!(cd_trajectory < 0.5 * cd_network, "sweep {k}: trajectory {cd_trajectory} vs network {cd_network}");
        }
    }

    /// With a warm start the second window's fit continues from the first window's network; after `reset` it
    /// starts from a fresh one, exactly like a model that never saw the first window.
    #[test]
    fn reset_ends_the_warm_start() {
        let config = NeuralPciConfig {
            width: 16,
            fit: FitConfig { iterations: 5, lr: 3e-3, warm_start: true, ..FitConfig::default() },
        };
        let first: Vec<Cloud> = (0..4).map(|k| accelerating_blob(3 * k)).collect();
        let second: Vec<Cloud> = (0..4).map(|k| accelerating_blob(3 * k + 1)).collect();
        let curve = |model: &mut dyn SceneModel| model.fit(&second).unwrap().losses;
        let fresh = curve(&mut neuralpci(config));
        let mut warm = neuralpci(config);
        warm.fit(&first).unwrap();
        let continued = curve(&mut warm);
        assert_ne!(continued, fresh, "the warm start carried nothing over");
        warm.fit(&first).unwrap();
        warm.reset();
        assert_eq!(curve(&mut warm), fresh);
    }

    /// Ego-motion first: in a static world every residual is under the gate, so the prediction is the nearer
    /// sweep moved by the registered, interpolated ego-motion — whatever the barely fitted network says.
    #[test]
    fn ego_motion_first_leaves_a_static_world_to_the_registration() {
        let window: Vec<Cloud> = (0..4).map(room_sweep).collect();
        let fit = |enabled: bool| {
            let mut model = neuralpci(NeuralPciConfig {
                width: 16,
                fit: FitConfig {
                    iterations: 2,
                    fit_points: 512,
                    assembly: Assembly::Nearest,
                    ego_motion: crate::model::fit::EgoMotionConfig {
                        enabled,
                        residual_gate: 5.0,
                        icp: crate::model::baselines::IcpConfig { voxel: 0.2, ..Default::default() },
                        ..Default::default()
                    },
                    ..FitConfig::default()
                },
            });
            model.fit(&window).unwrap();
            model
        };
        let midpoint = crate::cloud::Time::from_nanos(150_000_000);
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
    /// ego-motion puts it even with no gate, and the moving box gets the network's residual.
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
        let window: Vec<Cloud> = (0..4).map(sweep).collect();
        let mut model = neuralpci(NeuralPciConfig {
            width: 16,
            fit: FitConfig {
                iterations: 20,
                fit_points: 512,
                assembly: Assembly::Nearest,
                ego_motion: crate::model::fit::EgoMotionConfig {
                    enabled: true,
                    residual_gate: 0.0,
                    icp: crate::model::baselines::IcpConfig { voxel: 0.2, ..Default::default() },
                    moving_points: crate::model::moving_points::MovingPointsConfig {
                        enabled: true,
                        ..Default::default()
                    },
                    ..Default::default()
                },
                ..FitConfig::default()
            },
        });
        model.fit(&window).unwrap();
        let predicted = model.predict(crate::cloud::Time::from_nanos(140_000_000)).unwrap();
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
