//! `lidar_upsampler node --ros-args …`: the live node. Subscribes `points_in` (sensor-data QoS) — or each topic of
//! `inputs`, each with its own window, schedule and `<input>/upsampled` output, one worker serving them in turn —
//! decodes each cloud on the receive task and queues it for the fitting worker, publishes the worker's outputs on
//! `points_out` in the input's layout, optionally listens to a trigger topic, keeps its own `/clock`, declares
//! its parameters (live where they can apply live), logs to `/rosout`, reports on `/diagnostics`, and stops
//! cleanly on SIGINT/SIGTERM. This module wires the parts together: `entities` (node, topics, QoS from `qos`),
//! `receivers`, `worker`, `diagnostics_publisher` and `shutdown`.

use std::sync::Arc;
use std::time::Duration;

use anyhow::{bail, Context as _};
use ros2_client::Context;

use super::args::{ParamSource, RosArgs};
use super::clock::NodeClock;
use super::diagnostics::{schedule_text, InputLane};
use super::diagnostics_publisher::{self, Sources};
use super::entities::{create_node, Entities, Topics};
use super::env::DdsEnv;
use super::fault_injection::{PanicEveryNthFit, FAULT_INJECTION_ENV};
use super::live_params::LiveParams;
use super::logger::{log_level_floor, Logger, RateLimited};
use super::names::NameResolver;
use super::param_services::ParamServices;
use super::parameters::{self, Resolved};
use super::worker::{self, Doorbell, Lane, Shared};
use super::{receivers, shutdown};
use crate::cloud;
use crate::params_file::read_params_file;
use crate::pipeline::{Parameters, Upsampler};

/// The node's default name.
pub const DEFAULT_NODE_NAME: &str = "lidar_upsampler";

/// Collects the parameters of the node `fqn` (base name `name`) from files and `-p`, in command-line order.
pub fn gather_parameters(ros: &RosArgs, fqn: &str, name: &str) -> anyhow::Result<Parameters> {
    let mut params = Parameters::new();
    for source in &ros.params {
        match source {
            ParamSource::File(path) => params.merge(&read_params_file(path, fqn)?),
            ParamSource::Assignment { node, assignment } => {
                if node.as_deref().is_none_or(|n| n == name) {
                    params.set_from_text(assignment)?;
                }
            }
        }
    }
    Ok(params)
}

/// Runs the node until SIGINT or SIGTERM. `argv` is everything after `node`.
pub fn run(argv: &[String]) -> anyhow::Result<()> {
    let (ros, rest) = RosArgs::parse(argv)?;
    if !rest.is_empty() {
        bail!("unexpected arguments {rest:?}: the node takes only ROS arguments, after --ros-args");
    }
    let name = ros.node_name.clone().unwrap_or_else(|| DEFAULT_NODE_NAME.to_string());
    let ns = ros.namespace.clone().unwrap_or_else(|| "/".to_string());
    let resolver = NameResolver::new(&ns, &name, &ros.remaps)?;
    let fqn = resolver.fully_qualified_name();
    let params = gather_parameters(&ros, &fqn, &name)?;
    let resolved = parameters::resolve(&params)?;
    let min_level = log_level_floor(ros.log_level.as_deref())?;
    let env = DdsEnv::from_env()?;
    let runtime = tokio::runtime::Builder::new_multi_thread()
        .worker_threads(2)
        .thread_name("node-io")
        .enable_all()
        .build()
        .context("tokio runtime")?;
    runtime.block_on(serve(ros, resolver, params, resolved, env, min_level))
}

/// The engine the worker runs: the configured one, or under the test hook (src/ros/fault_injection.rs) the
/// configured model panicking on every n-th fit.
fn engine(resolved: &Resolved, log: &Logger) -> anyhow::Result<Upsampler> {
    let Ok(spec) = std::env::var(FAULT_INJECTION_ENV) else { return Ok(Upsampler::new(resolved.engine.clone())) };
    let model = resolved.engine.model.settings.build(resolved.engine.model.kind);
    let faulty = PanicEveryNthFit::from_spec(&spec, model).map_err(|e| anyhow::anyhow!(e))?;
    log.warn(&format!("{FAULT_INJECTION_ENV}={spec}: fits will panic on purpose"));
    Ok(Upsampler::with_model(resolved.engine.clone(), Box::new(faulty)))
}

async fn serve(
    ros: RosArgs,
    resolver: NameResolver,
    params: Parameters,
    resolved: Resolved,
    env: DdsEnv,
    min_level: u8,
) -> anyhow::Result<()> {
    let fqn = resolver.fully_qualified_name();
    let topics = Topics::resolve(&resolver, &resolved)?;
    let bell = Arc::new(Doorbell::default());
    let (queue_depth, trigger_depth) = (resolved.node.queue_depth, resolved.engine.triggers.queue_depth);
    let lanes: Vec<InputLane> = topics
        .lanes
        .iter()
        .map(|l| InputLane {
            input: l.label.clone(),
            shared: Shared::with_doorbell(queue_depth, trigger_depth, bell.clone()),
            receive: Arc::default(),
        })
        .collect();
    let live = LiveParams::new(params, lanes.iter().map(|l| l.shared.clone()).collect(), resolved.engine.schedule);

    let participant = env.participant()?;
    let context = Context::from_domain_participant(participant).map_err(|e| anyhow::anyhow!("DDS context: {e:?}"))?;
    let rosout = ros.rosout.unwrap_or(true);
    let mut node = create_node(&context, &resolver, &resolved, rosout, &live)?;
    let spinner = node.spinner().map_err(|e| anyhow::anyhow!("node spinner: {e:?}"))?;
    tokio::spawn(async move {
        if let Err(e) = spinner.spin().await {
            tracing::error!("node spinner stopped: {e:?}");
        }
    });
    let clock = Arc::new(NodeClock::new(resolved.use_sim_time));
    let log_name = fqn.trim_start_matches('/').replace('/', ".");
    let log = Logger::new(rosout.then(|| node.logging_handle()), log_name, min_level, clock.clone());
    for unknown in &resolved.unknown {
        log.warn(&format!("ignoring parameter '{unknown}': the node does not declare it"));
    }
    let entities = Entities::create(&mut node, &resolver, &resolved, &topics)?;
    let services = ParamServices::create(&mut node)?;
    let node = Arc::new(node);
    let mut tasks = services.spawn(node.clone(), Arc::new(parameters::specs()));

    // The worker: fits off the receive path, every input in turn, and publishes what it produces.
    let mut worker_lanes = Vec::new();
    let mut subscriptions = Vec::new();
    for (lane, entities) in lanes.iter().zip(entities.lanes) {
        let output = entities.output;
        let sink: worker::Sink =
            Box::new(move |out| output.publish(cloud::encode(&out.cloud)).map_err(|e| format!("publish: {e:?}")));
        worker_lanes.push(Lane { shared: lane.shared.clone(), engine: engine(&resolved, &log)?, sink });
        subscriptions.push(entities.clouds);
    }
    let model_name = worker_lanes[0].engine.model_name();
    let fit_log = log.clone();
    let mut fit_limit = RateLimited::new(Duration::from_secs(5));
    let on_error: worker::ErrorLog = Box::new(move |msg| {
        if let Some(m) = fit_limit.check(msg) {
            fit_log.warn(&m);
        }
    });
    let worker = worker::spawn_lanes(worker_lanes, on_error, resolved.node.odom_frame.clone(), Some(clock.clone()));
    live.start();

    let routes: Vec<String> = topics.lanes.iter().map(|l| format!("{} -> {}", l.input, l.output)).collect();
    log.info(&format!(
        "{fqn}: {}, model {model_name}, {}, interval {:?}, originals {}{}{}, domain {}, discovery {:?}",
        routes.join(", "),
        schedule_text(&resolved.engine.schedule),
        resolved.engine.window.interval,
        resolved.engine.output.publish_originals,
        topics
            .trigger
            .as_deref()
            .map(|t| format!(", trigger {t} ({})", resolved.node.trigger_type))
            .unwrap_or_default(),
        resolved.node.odom_frame.as_deref().map(|f| format!(", sensor poses from /tf in {f}")).unwrap_or_default(),
        env.domain_id,
        env.range,
    ));

    for (lane, sub) in lanes.iter().zip(subscriptions) {
        tasks.push(receivers::spawn_clouds(sub, lane.shared.clone(), lane.receive.clone(), log.clone()));
    }
    if let Some(sub) = entities.triggers {
        tasks.push(receivers::spawn_triggers(sub, lanes.clone()));
    }
    // One transform buffer serves every lane; the first lane carries the transforms and counts the bad ones.
    let first = &lanes[0];
    for (sub, fixed) in entities.transforms {
        tasks.push(receivers::spawn_transforms(sub, fixed, first.shared.clone(), first.receive.clone()));
    }
    tasks.push(receivers::spawn_clock(entities.clock, clock.clone()));
    let sources =
        Sources { node: node.clone(), fqn: fqn.clone(), model: model_name, lanes: lanes.clone(), clock, live };
    tasks.push(diagnostics_publisher::spawn(entities.diagnostics, sources, resolved.node.diagnostics_period_s));

    shutdown::wait_for_signal().await?;
    let stopped = shutdown::stop(&lanes, &log, tasks, worker).await;
    node.stop_spinner();
    stopped
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn parameters_come_from_files_and_the_command_line_in_order() {
        let dir = tempfile::tempdir().unwrap();
        let file = dir.path().join("p.yaml");
        std::fs::write(
            &file,
            "/**:\n  ros__parameters:\n    upsample_factor: 4\n    model: nearest\ny:\n  ros__parameters:\n    interval: latest\n",
        )
        .unwrap();
        let f = file.to_str().unwrap();
        let args = [
            "--ros-args",
            "-p",
            "upsample_factor:=3",
            "--params-file",
            f,
            "-r",
            "__node:=y",
            "-p",
            "other:model:=rigid",
        ];
        let (ros, _) = RosArgs::parse(&args).unwrap();
        let p = gather_parameters(&ros, "/y", "y").unwrap();
        // The file came after `-p upsample_factor:=3`, so it wins; `other:` assignments do not apply to `y`.
        assert_eq!(p.i64("upsample_factor").unwrap(), Some(4));
        assert_eq!(p.string("model").unwrap().as_deref(), Some("nearest"));
        assert_eq!(p.string("interval").unwrap().as_deref(), Some("latest"));
    }
}
