//! The `lidar_upsampler` command line: one binary, one subcommand per door into the engine.

use std::path::PathBuf;
use std::process::ExitCode;

use clap::{Parser, Subcommand};

#[derive(Parser)]
#[command(name = "lidar_upsampler", version, about = "Raise a LiDAR's frame rate with a 4D scene model")]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// List a rosbag2's topics (type, message count; field layout and point counts of PointCloud2 topics).
    Info {
        /// A rosbag2 directory, or a bare .mcap or .db3 file.
        path: PathBuf,
        /// Print one JSON object instead of a table.
        #[arg(long)]
        json: bool,
    },
    /// Score a model on a recording: the replay protocol (every K-th sweep in, through the engine as `bag` runs
    /// it, the withheld sweeps scored at full resolution), the forecast protocol (each withheld sweep predicted
    /// from the inputs before it) or the papers' protocol.
    Eval(lidar_upsampler::eval::cli::EvalArgs),
    /// Every parameter of the node — name, type, default, range, unit, description — as a table, or the defaults
    /// as a params file.
    Params(lidar_upsampler::ros::cli::ParamsArgs),
    /// Real-time benchmark on a bag: fit, prediction and latency per window as the node runs them, peak RSS, and
    /// accuracy against the same model at 20× the compute (JSON with --json).
    Bench(lidar_upsampler::bench::cli::BenchArgs),
    /// Upsample a recording: every topic copied unchanged, synthetic sweeps added on TOPIC/upsampled.
    Bag(lidar_upsampler::bag_upsampling::cli::BagArgs),
    /// Simulate a drive, upsample it ×3, score against ground truth; write a bag, a picture and a summary.
    Demo(lidar_upsampler::demo::cli::DemoArgs),
    /// Run the ROS 2 node: `node --ros-args -r points_in:=/velodyne_points -p upsample_factor:=2 …`.
    Node(lidar_upsampler::ros::cli::NodeArgs),
    /// Replay a rosbag2 to DDS in real time (like `ros2 bag play`).
    Play(lidar_upsampler::ros::cli::PlayArgs),
}

fn run(cli: Cli) -> anyhow::Result<()> {
    match cli.command {
        Command::Info { path, json } => {
            let summary = lidar_upsampler::bag::summarize(&path)?;
            if json {
                println!("{}", serde_json::to_string(&summary)?);
            } else {
                print!("{summary}");
            }
        }
        Command::Bench(args) => lidar_upsampler::bench::cli::run_bench_command(&args)?,
        Command::Bag(args) => lidar_upsampler::bag_upsampling::cli::run_bag_command(&args)?,
        Command::Demo(args) => lidar_upsampler::demo::cli::run_demo_command(&args)?,
        Command::Node(args) => lidar_upsampler::ros::cli::run_node_command(&args)?,
        Command::Play(args) => lidar_upsampler::ros::cli::run_play_command(&args)?,
        Command::Eval(args) => lidar_upsampler::eval::cli::run_eval_command(&args)?,
        Command::Params(args) => lidar_upsampler::ros::cli::run_params_command(&args)?,
    }
    Ok(())
}

fn main() -> ExitCode {
    // ros2-client warns of every service request without a related sample identity, which is every request
    // from rmw_cyclonedds (its mapping carries the identity in the payload): not worth a line per `ros2 param`.
    tracing_subscriber::fmt()
        .with_env_filter(
            tracing_subscriber::EnvFilter::try_from_default_env()
                .unwrap_or_else(|_| "info,rustdds=error,ros2_client=warn,ros2_client::service::wrappers=error".into()),
        )
        .with_writer(std::io::stderr)
        .init();
    match run(Cli::parse()) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e:#}");
            // A bad parameter, setting or flag (nothing was started): exit 2, as a usage error.
            let usage = |c: &(dyn std::error::Error + 'static)| {
                c.downcast_ref::<lidar_upsampler::pipeline::ParamError>().is_some()
                    || c.downcast_ref::<lidar_upsampler::eval::cli::UsageError>().is_some()
            };
            if e.chain().any(usage) {
                ExitCode::from(2)
            } else {
                ExitCode::FAILURE
            }
        }
    }
}
