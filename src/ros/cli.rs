//! The `node` and `play` subcommands' arguments, for `src/main.rs`.

use std::path::PathBuf;
use std::time::Duration;

use clap::Args;

use super::play::PlayOptions;

/// `lidar_upsampler node --ros-args …`: everything after `node` is read as ROS arguments.
#[derive(Debug, Args)]
pub struct NodeArgs {
    /// `--ros-args [-r from:=to] [-r __ns:=/ns] [-r __node:=name] [-p name:=value] [--params-file FILE]
    /// [--log-level LEVEL] [--disable-rosout-logs] [--]`. Topics: points_in, points_out (relative),
    /// /diagnostics, /clock; parameters: see the README.
    #[arg(trailing_var_arg = true, allow_hyphen_values = true, value_name = "ROS_ARGS")]
    pub args: Vec<String>,
}

/// `lidar_upsampler play BAG`.
#[derive(Debug, Args)]
pub struct PlayArgs {
    /// A rosbag2 directory, or a bare .mcap or .db3 file.
    pub bag: PathBuf,
    /// Play only these topics (default: all).
    #[arg(long, num_args = 1..)]
    pub topics: Vec<String>,
    /// Playback speed factor.
    #[arg(long, default_value_t = 1.0)]
    pub rate: f64,
    /// Publish /clock (rosgraph_msgs/Clock, bag time) at this rate in Hz (40 when given without a value).
    #[arg(long, num_args = 0..=1, default_missing_value = "40", value_name = "HZ")]
    pub clock: Option<f64>,
    /// Start over at the end.
    #[arg(long = "loop")]
    pub looped: bool,
    /// Seconds to wait after creating the publishers (for discovery) before the first message.
    #[arg(long, default_value_t = 0.0)]
    pub delay: f64,
}

pub fn run_node_command(args: &NodeArgs) -> anyhow::Result<()> {
    super::node::run(&args.args)
}

pub fn run_play_command(args: &PlayArgs) -> anyhow::Result<()> {
    if !(args.delay >= 0.0 && args.delay <= super::play::MAX_DELAY_S) {
        anyhow::bail!("--delay {}: must lie in [0, {}] s", args.delay, super::play::MAX_DELAY_S);
    }
    super::play::run(&PlayOptions {
        bag: args.bag.clone(),
        topics: args.topics.clone(),
        rate: args.rate,
        clock_hz: args.clock,
        looped: args.looped,
        delay: Duration::from_secs_f64(args.delay),
        max_loops: None,
    })
}
