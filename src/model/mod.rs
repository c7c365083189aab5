//! Scene models: fitted to a window of four timed sweeps, then asked for the sweep at any time inside it.
//!
//! A synthetic sweep is made in a fixed order, a folder per stage: [`ego`] (the window's poses), [`dynamic`]
//! (what moved: the moving points, the objects that moved as wholes), [`residual`] (the learned flow on what is
//! left: NeuroGauss4D-PCI and NeuralPCI), [`assembly`] (the sweep at t along the sensor's rays, the ground
//! re-cast, the rest blended, its fields). The models compose them: copy-nearest ([`NearestSweep`]) uses none; rigid
//! ([`RigidEgoMotion`]) is ego-motion and the assembly; the learned models ([`LearnedModel`]) all four. Every
//! model sits behind [`SceneModel`], so the node, the bag tool, `eval` and `bench` treat them alike; models take
//! `Cloud`s and return `Cloud`s and know nothing of ROS. Their settings are one block per stage
//! ([`ModelSettings`]).

pub mod assembly;
pub mod dynamic;
pub mod ego;
pub mod learned;
pub mod nearest;
pub mod residual;
pub mod rigid;
pub mod settings;
pub mod stages;
#[cfg(test)]
pub(crate) mod test_scenes;

use std::sync::Arc;
use std::time::Duration;

use crate::cloud::{Cloud, Time};

pub use learned::LearnedModel;
pub use nearest::NearestSweep;
pub use rigid::RigidEgoMotion;
pub use settings::{ModelKind, ModelSettings};

/// Sweeps per window (the papers' setting: frames at window times 0, 1/3, 2/3, 1).
pub const WINDOW_LEN: usize = 4;

/// Share of an interval around its midpoint within which both of its sweeps are equally near
/// ([`WindowTimes::nearer_end`]).
pub const MIDPOINT_TIE: f64 = 0.01;

/// Farthest a model forecasts after the newest sweep of its window, in last intervals
/// ([`WindowTimes::check_reachable`]): beyond it a constant-velocity guess is no model of the scene.
pub const FORECAST_REACH: f64 = 3.0;

/// Why a model could not fit a window or predict a sweep.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ModelError {
    #[error("a window holds {WINDOW_LEN} sweeps, got {0}")]
    WindowSize(usize),
    #[error("sweep stamps must increase strictly through the window (sweep {index} at {stamp_ns} ns)")]
    StampOrder { index: usize, stamp_ns: i64 },
    #[error("sweep {0} of the window has no points")]
    EmptySweep(usize),
    #[error("predict called before a successful fit")]
    NotFitted,
    #[error("time {t_ns} ns lies outside what the fitted window reaches: [{start_ns}, {end_ns}] ns")]
    OutsideWindow { t_ns: i64, start_ns: i64, end_ns: i64 },
    #[error("{0}")]
    Config(String),
    /// The model panicked (a bug, or a setting no check refused); the engine caught it and reset the model.
    #[error("the model panicked: {0}")]
    Panicked(String),
}

/// What a fit did: its loss after each iteration (empty for models that do not iterate), its wall time, and
/// whether the optimisation diverged (non-finite loss) and fell back to its best iterate.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct FitReport {
    pub losses: Vec<f32>,
    pub wall: Duration,
    pub diverged: bool,
}

impl FitReport {
    pub fn final_loss(&self) -> Option<f32> {
        self.losses.last().copied()
    }
}

/// A 4D scene model of one window.
pub trait SceneModel: Send {
    /// Short name used on the command line and in reports (`neurogauss`, `neuralpci`, `rigid`, `nearest`).
    fn name(&self) -> &'static str;

    /// Fits the model to four sweeps with strictly increasing stamps (check with [`check_window`]).
    fn fit(&mut self, window: &[Arc<Cloud>]) -> Result<FitReport, ModelError>;

    /// The sweep at `stamp`, which must lie inside the fitted window: the layout, frame and attributes of the
    /// window's sweeps, `header.stamp = stamp`, and a per-point time field consistent with it.
    fn predict(&mut self, stamp: Time) -> Result<Cloud, ModelError>;

    /// Forgets everything carried from one window to the next (a warm start): the stream broke (a gap, a jump
    /// back in time), so the next window is unrelated to the last. Stateless models need do nothing.
    fn reset(&mut self) {}

    /// The sensor's pose in a fixed frame (from `/tf`) at each sweep of the next window to be fitted, or `None`:
    /// models that compensate ego-motion use them instead of registering the sweeps. Others ignore them.
    fn set_window_poses(&mut self, _poses: Option<[nalgebra::Isometry3<f64>; WINDOW_LEN]>) {}

    /// The sensor's motion from the fitted window's newest sweep to a stamp after it, where `/tf` knows it (or
    /// `None`): a forecast at that stamp puts the sensor there instead of continuing the last interval's motion.
    /// Returns whether the model uses it: models without ego-motion ignore it.
    fn set_motion_ahead(&mut self, _ahead: Option<MotionAhead>) -> bool {
        false
    }
}

/// The sensor's motion from the newest sweep of a window to a later stamp ([`SceneModel::set_motion_ahead`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MotionAhead {
    pub stamp: Time,
    /// The sensor's pose at `stamp` in the newest sweep's sensor frame.
    pub from_newest: nalgebra::Isometry3<f64>,
}

/// Checks the shape of a window: four non-empty sweeps, strictly increasing stamps.
pub fn check_window(window: &[Arc<Cloud>]) -> Result<(), ModelError> {
    if window.len() != WINDOW_LEN {
        return Err(ModelError::WindowSize(window.len()));
    }
    for (i, sweep) in window.iter().enumerate() {
        if sweep.is_empty() {
            return Err(ModelError::EmptySweep(i));
        }
        if i > 0 && sweep.stamp <= window[i - 1].stamp {
            return Err(ModelError::StampOrder { index: i, stamp_ns: sweep.stamp.as_nanos() });
        }
    }
    Ok(())
}

/// The stamps of a fitted window, and the normalised window time τ ∈ [0, 1] of any stamp in it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct WindowTimes {
    pub stamps: [Time; WINDOW_LEN],
}

impl WindowTimes {
    pub fn of(window: &[Arc<Cloud>]) -> Self {
        Self { stamps: std::array::from_fn(|i| window[i].stamp) }
    }

    /// τ = (t − t₀) / (t₃ − t₀).
    pub fn normalised(&self, stamp: Time) -> f64 {
        let t0 = self.stamps[0].as_nanos();
        let span = (self.stamps[WINDOW_LEN - 1].as_nanos() - t0) as f64;
        (stamp.as_nanos() - t0) as f64 / span
    }

    /// The interval of the window holding `stamp`: the index `a` of its first sweep and the fraction
    /// `s` ∈ [0, 1] of the way from sweep `a` to sweep `a + 1`. After the newest sweep (a forecast) it is the
    /// last interval with `s` > 1: poses interpolated with it continue the last interval's motion (constant
    /// velocity on SE(3)).
    pub fn bracket(&self, stamp: Time) -> (usize, f64) {
        let tau = self.normalised(stamp);
        let frame_times = self.frame_times();
        let a = (0..WINDOW_LEN - 1).rfind(|&i| frame_times[i] <= tau).unwrap_or(0);
        (a, ((tau - frame_times[a]) / (frame_times[a + 1] - frame_times[a])).max(0.0))
    }

    /// The sensor's pose at `stamp` from the window's poses: interpolated on SE(3) between the sweeps around it,
    /// or, after the newest sweep, the last interval's screw motion continued (constant velocity: on the shared
    /// recordings it forecasts better than a constant acceleration through the last three poses).
    pub fn pose_at(&self, poses: &[nalgebra::Isometry3<f64>; WINDOW_LEN], stamp: Time) -> nalgebra::Isometry3<f64> {
        let (a, s) = self.bracket(stamp);
        ego::interpolate(&poses[a], &poses[a + 1], s)
    }

    /// How far `stamp` lies after the newest sweep, in units of the last interval (0 inside the window).
    pub fn ahead(&self, stamp: Time) -> f64 {
        let (a, s) = self.bracket(stamp);
        if a == WINDOW_LEN - 2 {
            (s - 1.0).max(0.0)
        } else {
            0.0
        }
    }

    /// The interval's sweep nearer to `stamp`, the other one, and the other one's share of the time between them
    /// (0 ≤ weight ≤ ½). A stamp within [`MIDPOINT_TIE`] of the interval from its midpoint is a tie and goes to
    /// the earlier sweep: recorded stamps jitter by microseconds, and a midpoint sweep must not switch sources
    /// from one interval to the next with the jitter's sign. The earlier sweep is the better source on the shared
    /// recordings (copying it scores a lower CD than copying the later one).
    ///
    /// After the newest sweep the nearer one is the newest and the other the one before it, with weight 0:
    /// nothing later to blend towards (the older sweep is still part of the scene a sparse sweep is drawn onto).
    pub fn nearer_end(&self, stamp: Time) -> (usize, usize, f64) {
        let (a, s) = self.bracket(stamp);
        if s > 1.0 {
            (a + 1, a, 0.0)
        } else if s <= 0.5 + MIDPOINT_TIE {
            (a, a + 1, s)
        } else {
            (a + 1, a, 1.0 - s)
        }
    }

    /// τ of each sweep of the window.
    pub fn frame_times(&self) -> [f64; WINDOW_LEN] {
        std::array::from_fn(|i| self.normalised(self.stamps[i]))
    }

    /// Whether a model can answer at `stamp`: inside the window, or a forecast at most [`FORECAST_REACH`]
    /// last intervals after its newest sweep (the engine's horizon is usually one).
    pub fn check_reachable(&self, stamp: Time) -> Result<(), ModelError> {
        let (start, end) = (self.stamps[0], self.stamps[WINDOW_LEN - 1]);
        let last = (end.as_nanos() - self.stamps[WINDOW_LEN - 2].as_nanos()) as f64;
        let reach = Time::from_nanos(end.as_nanos() + (last * FORECAST_REACH) as i64);
        if stamp < start || stamp > reach {
            return Err(ModelError::OutsideWindow {
                t_ns: stamp.as_nanos(),
                start_ns: start.as_nanos(),
                end_ns: reach.as_nanos(),
            });
        }
        Ok(())
    }

    /// The sweep nearest in time to `stamp` (ties to the earlier one).
    pub fn nearest(&self, stamp: Time) -> usize {
        (0..WINDOW_LEN).min_by_key(|&i| (self.stamps[i].as_nanos() - stamp.as_nanos()).abs()).expect("non-empty")
    }
}
