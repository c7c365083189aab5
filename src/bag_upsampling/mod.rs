//! The `bag` subcommand, the offline door into the engine: it reads a rosbag2, runs the engine over one PointCloud2 topic with
//! every interval filled, and writes a rosbag2 with every original message and the synthetic sweeps added.

mod bag_upsample;
pub mod cli;
mod options;
mod output_path;
mod reorder;
mod report;
mod trigger;

pub use bag_upsample::{upsample_bag, POINT_CLOUD2};
pub use options::{resolve_config, resolve_engine, BagUpsampleOptions, ResolvedConfig, ScheduleChoice};
pub use output_path::{prepare_output, remove_bag};
pub use reorder::{Pending, ReorderBuffer};
pub use report::{median_ms, BagUpsampleReport, Progress};
pub use trigger::{header_stamp, trigger_stamps};
