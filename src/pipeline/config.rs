//! `UpsamplerConfig`: everything the engine needs, in groups (window, model, schedule, output, triggers) with
//! defaults.
//! The node maps its ROS parameters onto it, `bag` and `demo` their flags; all read the same YAML shape.

use serde::{Deserialize, Serialize};

use super::schedule::Schedule;
use super::window::WindowConfig;
use crate::model::{ModelKind, ModelSettings};

/// Which model and its settings.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ModelConfig {
    pub kind: ModelKind,
    pub settings: ModelSettings,
}

impl Default for ModelConfig {
    fn default() -> Self {
        Self { kind: ModelKind::Rigid, settings: ModelSettings::default() }
    }
}

/// What goes out besides the synthetic sweeps.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct OutputConfig {
    /// Republish the real sweeps too, so the output is one uniform stream in stamp order.
    pub publish_originals: bool,
    /// Offline: also fill the first interval (from the first window) and the last one (from the last window).
    pub fill_edges: bool,
}

/// Bounds on the trigger stamps waiting for their interval (trigger mode). A camera that publishes while no
/// LiDAR does, or stamps from another clock, must not grow the queue without end.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct TriggerConfig {
    /// Trigger stamps kept at most; a new one beyond this drops the oldest (counted as `triggers_overflow`).
    /// The default holds 10 s of a 30 Hz camera.
    pub queue_depth: usize,
    /// A trigger stamp further than this (s) from the newest sweep's stamp is refused (counted as
    /// `triggers_out_of_span`): it belongs to another clock or to no interval the window can fill.
    pub span_s: f64,
}

impl Default for TriggerConfig {
    fn default() -> Self {
        Self { queue_depth: 300, span_s: 10.0 }
    }
}

/// The engine's configuration.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct UpsamplerConfig {
    pub window: WindowConfig,
    pub model: ModelConfig,
    pub schedule: Schedule,
    pub output: OutputConfig,
    pub triggers: TriggerConfig,
}
