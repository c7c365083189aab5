//! `lidar_upsampler`: raises a LiDAR's frame rate by fitting a 4D scene model to a sliding window of sweeps and
//! synthesising the sweeps in between.
//!
//! The algorithm (`cloud`, `metrics`, `sim`) knows nothing of ROS; only `bag` sees messages and files.

pub mod bag;
pub mod bench;
pub mod cloud;
pub mod demo;
pub mod eval;
pub mod metrics;
pub mod model;
pub mod nn;
pub mod offline;
pub mod pipeline;
pub mod ros;
pub mod sim;
