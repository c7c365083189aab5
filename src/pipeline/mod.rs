//! The engine every door shares: a sliding window of sweeps, a scene model fitted per window, and a schedule
//! of output stamps, composed in [`Upsampler`] from one [`UpsamplerConfig`].

pub mod config;
pub mod param_table;
pub mod params;
pub mod pose_history;
pub mod schedule;
pub mod tf_buffer;
pub mod upsampler;
pub mod window;

pub use config::{ModelConfig, OutputConfig, TriggerConfig, UpsamplerConfig};
pub use param_table::engine_parameters;
pub use params::{ParamError, Parameters};
pub use schedule::Schedule;
pub use upsampler::{Output, OutputKind, Upsampler, UpsamplerStats};
pub use window::{Admission, Interval, SweepWindow, WindowConfig};
