//! `lidar_upsampler node --ros-args …`: the live node. Subscribes `points_in` (sensor-data QoS), decodes each
//! cloud on the receive task and queues it for the fitting worker, publishes the worker's outputs on
//! `points_out` in the input's layout, optionally listens to a trigger topic, keeps its own `/clock`, declares
//! its parameters (live where they can apply live), logs to `/rosout`, reports on `/diagnostics`, and stops
//! cleanly on SIGINT/SIGTERM.

use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use anyhow::{bail, Context as _};
use futures::StreamExt;
use ros2_client::log::{Log, LogLevel};
use ros2_client::qos::{Durability, History, QosProfile, WhenFull};
use ros2_client::rosout::{NodeLoggingHandle, RosoutRaw};
use ros2_client::{Context, MessageTypeName, Name, NodeName, NodeOptions, ParameterValue};

use super::args::{ParamSource, RosArgs};
use super::clock::NodeClock;
use super::diagnostics::{self, ReceiveStats};
use super::env::DdsEnv;
use super::msgs::{self, Clock, DiagnosticArray, HeaderOnly};
use super::names::NameResolver;
use super::param_services::ParamServices;
use super::parameters::{self, Resolved};
use super::worker::{self, Event, Shared};
use crate::bag::tf::TfMessage;
use crate::cloud::{self, PointCloud2, Time};
use crate::model::fault_injection::{PanicEveryNthFit, FAULT_INJECTION_ENV};
use crate::pipeline::tf_buffer::Transform;
use crate::pipeline::{Parameters, Schedule, Upsampler, UpsamplerConfig};

/// The node's default name.
pub const DEFAULT_NODE_NAME: &str = "lidar_upsampler";

/// Logs to tracing and `/rosout`, below a minimum level dropped.
#[derive(Clone)]
pub struct Logger {
    handle: Arc<Option<NodeLoggingHandle>>,
    name: String,
    min: u8,
    clock: Arc<NodeClock>,
}

impl Logger {
    pub fn log(&self, level: LogLevel, msg: &str) {
        if (level as u8) < self.min {
            return;
        }
        match level {
            LogLevel::Fatal | LogLevel::Error => tracing::error!("{msg}"),
            LogLevel::Warn => tracing::warn!("{msg}"),
            LogLevel::Info => tracing::info!("{msg}"),
            LogLevel::Debug => tracing::debug!("{msg}"),
        }
        let Some(handle) = self.handle.as_ref() else { return };
        if let Some(writer) = handle.rosout_writer().as_ref() {
            let _ = writer.publish(Log {
                stamp: ros2_client::builtin_interfaces::Time::from_nanos(self.clock.now().as_nanos()),
                level: level as u8,
                name: self.name.clone(),
                msg: msg.to_string(),
                file: file!().to_string(),
                function: "lidar_upsampler::ros::node".to_string(),
                line: line!(),
            });
        }
    }
    pub fn info(&self, msg: &str) {
        self.log(LogLevel::Info, msg)
    }
    pub fn warn(&self, msg: &str) {
        self.log(LogLevel::Warn, msg)
    }
}

/// Logs at most once per period, counting what it held back.
pub struct RateLimited {
    period: Duration,
    last: Option<Instant>,
    suppressed: u64,
}

impl RateLimited {
    pub fn new(period: Duration) -> Self {
        Self { period, last: None, suppressed: 0 }
    }

    /// The message to log now (with the count held back since the last one), or `None`.
    pub fn check(&mut self, msg: &str) -> Option<String> {
        let now = Instant::now();
        if self.last.is_some_and(|l| now.duration_since(l) < self.period) {
            self.suppressed += 1;
            return None;
        }
        self.last = Some(now);
        let held = std::mem::take(&mut self.suppressed);
        Some(if held > 0 { format!("{msg} ({held} similar messages suppressed)") } else { msg.to_string() })
    }
}

fn log_level_floor(level: Option<&str>) -> anyhow::Result<u8> {
    Ok(match level.map(str::to_ascii_lowercase).as_deref() {
        None | Some("info") => 20,
        Some("debug") => 10,
        Some("warn") | Some("warning") => 30,
        Some("error") => 40,
        Some("fatal") => 50,
        Some(other) => bail!("--log-level: '{other}' is not debug, info, warn, error or fatal"),
    })
}

/// Collects the parameters of the node `fqn` (base name `name`) from files and `-p`, in command-line order.
pub fn gather_parameters(ros: &RosArgs, fqn: &str, name: &str) -> anyhow::Result<Parameters> {
    let mut params = Parameters::new();
    for source in &ros.params {
        match source {
            ParamSource::File(path) => params.merge(&Parameters::from_params_file(path, fqn)?),
            ParamSource::Assignment { node, assignment } => {
                if node.as_deref().is_none_or(|n| n == name) {
                    params.set_from_text(assignment)?;
                }
            }
        }
    }
    Ok(params)
}

fn schedule_text(s: &Schedule) -> String {
    match s {
        Schedule::Factor(k) => format!("factor {k}"),
        Schedule::RateHz(hz) => format!("rate {hz} Hz"),
        Schedule::Trigger => "trigger".into(),
    }
}

/// The parameter callbacks' shared state.
struct LiveParams {
    started: AtomicBool,
    current: Mutex<Parameters>,
    shared: Arc<Shared>,
    live: Vec<String>,
    schedule: Mutex<Schedule>,
}

impl LiveParams {
    fn validate(&self, name: &str, value: &ParameterValue) -> Result<(), String> {
        if !self.started.load(Ordering::SeqCst) {
            return Ok(());
        }
        if !self.live.iter().any(|n| n == name) {
            return Err(format!(
                "parameter '{name}' is read-only while the node runs: set it with -p or --params-file"
            ));
        }
        let mut candidate = self.current.lock().expect("params lock").clone();
        candidate.set(name, parameters::to_yaml(value));
        parameters::resolve(&candidate).map(|_| ()).map_err(|e| e.to_string())
    }

    fn apply(&self, name: &str, value: &ParameterValue) -> Result<(), String> {
        if !self.started.load(Ordering::SeqCst) {
            return Ok(());
        }
        let mut current = self.current.lock().expect("params lock");
        current.set(name, parameters::to_yaml(value));
        let config =
            UpsamplerConfig::from_parameters(&UpsamplerConfig::default(), &current).map_err(|e| e.to_string())?;
        match name {
            "publish_originals" => self.shared.push(Event::PublishOriginals(config.output.publish_originals)),
            _ => {
                *self.schedule.lock().expect("schedule lock") = config.schedule;
                self.shared.push(Event::Schedule(config.schedule));
            }
        }
        Ok(())
    }
}

/// Sensor-data QoS (best effort, keep last `depth`), as rclcpp's `SensorDataQoS`.
pub fn sensor_data_qos(depth: usize) -> QosProfile {
    QosProfile::subscription_default().reliability_best_effort().history(History::KeepLast { depth })
}

/// The output QoS: keep last `depth` (bounds a reliable writer's unacknowledged samples).
pub fn output_qos(depth: usize, reliable: bool) -> QosProfile {
    let q = QosProfile::publisher_default().history(History::KeepLast { depth });
    if reliable {
        q.reliability_reliable(WhenFull::Wait(Duration::from_millis(100)))
    } else {
        q.reliability_best_effort()
    }
}

/// `/tf` as tf2's listener reads it: keep last 100; best effort, which matches reliable and best-effort writers.
pub fn tf_qos() -> QosProfile {
    QosProfile::subscription_default().reliability_best_effort().history(History::KeepLast { depth: 100 })
}

/// `/tf_static` as tf2 publishes it: reliable and transient-local (latched: a late subscriber gets them).
pub fn tf_static_qos() -> QosProfile {
    QosProfile::subscription_default()
        .reliability_reliable(WhenFull::Wait(Duration::from_millis(100)))
        .durability(Durability::TransientLocal)
        .history(History::KeepLast { depth: 100 })
}

/// `rclcpp::ClockQoS`: best effort, keep last 1.
pub fn clock_qos() -> QosProfile {
    QosProfile::subscription_default().reliability_best_effort().history(History::KeepLast { depth: 1 })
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

async fn serve(
    ros: RosArgs,
    resolver: NameResolver,
    params: Parameters,
    resolved: Resolved,
    env: DdsEnv,
    min_level: u8,
) -> anyhow::Result<()> {
    let fqn = resolver.fully_qualified_name();
    let points_in = resolver.resolve("points_in")?;
    let points_out = resolver.resolve("points_out")?;
    let trigger_topic = resolved.node.trigger_topic.as_deref().map(|t| resolver.resolve(t)).transpose()?;
    let diagnostics_topic = resolver.resolve("/diagnostics")?;
    let clock_topic = resolver.resolve("/clock")?;

    let shared = Shared::new(resolved.node.queue_depth, resolved.engine.triggers.queue_depth);
    let live = Arc::new(LiveParams {
        started: AtomicBool::new(false),
        current: Mutex::new(params),
        shared: shared.clone(),
        live: parameters::specs().into_iter().filter(|s| s.live).map(|s| s.name).collect(),
        schedule: Mutex::new(resolved.engine.schedule),
    });

    let participant = env.participant()?;
    let context = Context::from_domain_participant(participant).map_err(|e| anyhow::anyhow!("DDS context: {e:?}"))?;
    let mut options = NodeOptions::new().enable_rosout(ros.rosout.unwrap_or(true)).start_parameter_services(false);
    for (spec, value) in &resolved.declared {
        options = options.declare_parameter(&spec.name, value.clone());
    }
    options = options.declare_parameter("use_sim_time", ParameterValue::Boolean(resolved.use_sim_time));
    let (v, a) = (live.clone(), live.clone());
    options = options
        .parameter_validator(Box::new(move |n, value| v.validate(n, value)))
        .parameter_set_action(Box::new(move |n, value| a.apply(n, value)));
    let node_name =
        NodeName::new(resolver.namespace(), resolver.node_name()).map_err(|e| anyhow::anyhow!("node name: {e}"))?;
    let mut node = context.new_node(node_name, options).map_err(|e| anyhow::anyhow!("creating the node: {e}"))?;
    let spinner = node.spinner().map_err(|e| anyhow::anyhow!("node spinner: {e:?}"))?;
    tokio::spawn(async move {
        if let Err(e) = spinner.spin().await {
            tracing::error!("node spinner stopped: {e:?}");
        }
    });

    let clock = Arc::new(NodeClock::new(resolved.use_sim_time));
    let log = Logger {
        handle: Arc::new(ros.rosout.unwrap_or(true).then(|| node.logging_handle())),
        name: fqn.trim_start_matches('/').replace('/', "."),
        min: min_level,
        clock: clock.clone(),
    };
    for unknown in &resolved.unknown {
        log.warn(&format!("ignoring parameter '{unknown}': the node does not declare it"));
    }

    let topic = |node: &ros2_client::Node, name: &str, ty: MessageTypeName, qos: &QosProfile| {
        let parsed = Name::parse(name).map_err(|e| anyhow::anyhow!("topic {name}: {e}"))?;
        node.create_topic(&parsed, ty, qos).map_err(|e| anyhow::anyhow!("topic {name}: {e:?}"))
    };
    let cloud_type = || MessageTypeName::new("sensor_msgs", "PointCloud2");
    let in_qos = sensor_data_qos(resolved.node.input_qos_depth);
    let in_topic = topic(&node, &points_in, cloud_type(), &in_qos)?;
    let cloud_sub = node
        .create_subscription::<PointCloud2>(&in_topic, Some(in_qos))
        .map_err(|e| anyhow::anyhow!("subscribing {points_in}: {e:?}"))?;
    let out_qos = output_qos(resolved.node.output_qos_depth, resolved.node.output_reliable);
    let out_topic = topic(&node, &points_out, cloud_type(), &out_qos)?;
    let cloud_pub = Arc::new(
        node.create_publisher::<PointCloud2>(&out_topic, Some(out_qos))
            .map_err(|e| anyhow::anyhow!("publishing {points_out}: {e:?}"))?,
    );
    let diag_qos = QosProfile::publisher_default().history(History::KeepLast { depth: 10 });
    let diag_topic =
        topic(&node, &diagnostics_topic, MessageTypeName::new("diagnostic_msgs", "DiagnosticArray"), &diag_qos)?;
    let diag_pub = node
        .create_publisher::<DiagnosticArray>(&diag_topic, Some(diag_qos))
        .map_err(|e| anyhow::anyhow!("publishing /diagnostics: {e:?}"))?;
    let clk_topic = topic(&node, &clock_topic, MessageTypeName::new("rosgraph_msgs", "Clock"), &clock_qos())?;
    let clock_sub = node
        .create_subscription::<Clock>(&clk_topic, Some(clock_qos()))
        .map_err(|e| anyhow::anyhow!("subscribing /clock: {e:?}"))?;
    let trigger_sub = match &trigger_topic {
        Some(name) => {
            let ty = msgs::type_name(resolved.node.trigger_type).expect("trigger types are pkg/msg/Type");
            let qos = sensor_data_qos(resolved.node.input_qos_depth.max(10));
            let t = topic(&node, name, ty, &qos)?;
            Some(
                node.create_subscription::<HeaderOnly>(&t, Some(qos))
                    .map_err(|e| anyhow::anyhow!("subscribing {name}: {e:?}"))?,
            )
        }
        None => None,
    };
    // /tf and /tf_static, when the sensor's pose is to come from them (`odom_frame`).
    let tf_subs = match &resolved.node.odom_frame {
        Some(_) => {
            let mut subs = Vec::new();
            for (name, qos, fixed) in [("/tf", tf_qos(), false), ("/tf_static", tf_static_qos(), true)] {
                let resolved_name = resolver.resolve(name)?;
                let t = topic(&node, &resolved_name, MessageTypeName::new("tf2_msgs", "TFMessage"), &qos)?;
                let sub = node
                    .create_subscription::<TfMessage>(&t, Some(qos))
                    .map_err(|e| anyhow::anyhow!("subscribing {resolved_name}: {e:?}"))?;
                subs.push((sub, fixed));
            }
            subs
        }
        None => Vec::new(),
    };
    let services = ParamServices::create(&mut node)?;
    let node = Arc::new(node);
    let service_tasks = services.spawn(node.clone(), Arc::new(parameters::specs()));

    // The worker: fits off the receive path, publishes what it produces.
    let engine = match std::env::var(FAULT_INJECTION_ENV) {
        // The test hook (src/model/fault_injection.rs): the configured model, panicking on every n-th fit.
        Ok(spec) => {
            let model = resolved.engine.model.settings.build(resolved.engine.model.kind);
            let faulty = PanicEveryNthFit::from_spec(&spec, model).map_err(|e| anyhow::anyhow!(e))?;
            log.warn(&format!("{FAULT_INJECTION_ENV}={spec}: fits will panic on purpose"));
            Upsampler::with_model(resolved.engine.clone(), Box::new(faulty))
        }
        Err(_) => Upsampler::new(resolved.engine.clone()),
    };
    let model_name = engine.model_name();
    let publisher = cloud_pub.clone();
    let sink: worker::Sink =
        Box::new(move |out| publisher.publish(cloud::encode(&out.cloud)).map_err(|e| format!("publish: {e:?}")));
    let fit_log = log.clone();
    let mut fit_limit = RateLimited::new(Duration::from_secs(5));
    let on_error: worker::ErrorLog = Box::new(move |msg| {
        if let Some(m) = fit_limit.check(msg) {
            fit_log.warn(&m);
        }
    });
    let worker = worker::spawn(shared.clone(), engine, sink, on_error, resolved.node.odom_frame.clone());
    live.started.store(true, Ordering::SeqCst);

    log.info(&format!(
        "{fqn}: {points_in} -> {points_out}, model {model_name}, {}, interval {:?}, originals {}{}{}, domain {}, discovery {:?}",
        schedule_text(&resolved.engine.schedule),
        resolved.engine.window.interval,
        resolved.engine.output.publish_originals,
        trigger_topic.as_deref().map(|t| format!(", trigger {t} ({})", resolved.node.trigger_type)).unwrap_or_default(),
        resolved.node.odom_frame.as_deref().map(|f| format!(", sensor poses from /tf in {f}")).unwrap_or_default(),
        env.domain_id,
        env.range,
    ));

    let receive = Arc::new(ReceiveStats::default());

    // points_in → decode → queue.
    let (rx_shared, rx_stats, rx_log) = (shared.clone(), receive.clone(), log.clone());
    let cloud_task = tokio::spawn(async move {
        let mut limit = RateLimited::new(Duration::from_secs(5));
        let stream = cloud_sub.async_stream();
        futures::pin_mut!(stream);
        while let Some(item) = stream.next().await {
            let problem = match item {
                Ok((msg, _info)) => match cloud::decode(&msg) {
                    Ok((cloud, _report)) => {
                        rx_stats.clouds.fetch_add(1, Ordering::Relaxed);
                        rx_stats.last_input_ns.store(cloud.stamp.as_nanos(), Ordering::Relaxed);
                        rx_shared.push(Event::Sweep { cloud, received: Instant::now() });
                        None
                    }
                    Err(e) => Some((
                        e.kind(),
                        format!("malformed PointCloud2 (stamp {:.3}): {e}", msg.header.stamp.as_secs_f64()),
                    )),
                },
                Err(e) => Some(("undecodable", format!("undecodable message on points_in: {e:?}"))),
            };
            if let Some((kind, problem)) = problem {
                rx_stats.count_malformed(kind);
                if let Some(m) = limit.check(&problem) {
                    rx_log.warn(&m);
                }
            }
        }
    });

    // trigger → stamps.
    let (tr_shared, tr_stats) = (shared.clone(), receive.clone());
    let trigger_task = trigger_sub.map(|sub| {
        tokio::spawn(async move {
            let stream = sub.async_stream();
            futures::pin_mut!(stream);
            while let Some(item) = stream.next().await {
                match item {
                    Ok((msg, _)) => {
                        tr_stats.triggers.fetch_add(1, Ordering::Relaxed);
                        tr_shared.push(Event::Trigger(msg.header.stamp));
                    }
                    Err(_) => {
                        tr_stats.malformed_triggers.fetch_add(1, Ordering::Relaxed);
                    }
                }
            }
        })
    });

    // /tf, /tf_static → the worker's transform buffer.
    let tf_tasks: Vec<_> = tf_subs
        .into_iter()
        .map(|(sub, fixed)| {
            let (tf_shared, tf_stats) = (shared.clone(), receive.clone());
            tokio::spawn(async move {
                let stream = sub.async_stream();
                futures::pin_mut!(stream);
                while let Some(item) = stream.next().await {
                    match item {
                        Ok((msg, _)) => {
                            let transforms = msg
                                .transforms
                                .iter()
                                .map(|t| Transform {
                                    parent: t.header.frame_id.trim_start_matches('/').to_string(),
                                    child: t.child_frame_id.trim_start_matches('/').to_string(),
                                    stamp: t.header.stamp,
                                    pose: t.transform.isometry(),
                                })
                                .collect();
                            tf_shared.push(Event::Transforms { transforms, fixed });
                        }
                        Err(_) => {
                            tf_stats.malformed_transforms.fetch_add(1, Ordering::Relaxed);
                        }
                    }
                }
            })
        })
        .collect();

    // /clock.
    let clk = clock.clone();
    let clock_task = tokio::spawn(async move {
        let stream = clock_sub.async_stream();
        futures::pin_mut!(stream);
        while let Some(item) = stream.next().await {
            if let Ok((msg, _)) = item {
                clk.set_sim_time(msg.clock);
            }
        }
    });

    // /diagnostics, on the node clock.
    let (dg_shared, dg_stats, dg_clock, dg_node, dg_live) =
        (shared.clone(), receive.clone(), clock.clone(), node.clone(), live.clone());
    let period_ns = (resolved.node.diagnostics_period_s * 1e9) as i64;
    let dg_fqn = fqn.clone();
    let diag_task = tokio::spawn(async move {
        let mut last: Option<Time> = None;
        let (mut malformed_before, mut skipped_before, mut failed_before) = (0, 0, 0);
        let mut tick = tokio::time::interval(Duration::from_millis(50));
        loop {
            tick.tick().await;
            let sim = matches!(dg_node.get_parameter("use_sim_time"), Some(ParameterValue::Boolean(true)));
            dg_clock.set_use_sim_time(sim);
            if sim && dg_clock.sim_time().is_none() {
                continue; // no time yet
            }
            let now = dg_clock.now();
            let due = match last {
                None => true,
                Some(l) => now.as_nanos() - l.as_nanos() >= period_ns || now < l,
            };
            if !due {
                continue;
            }
            last = Some(now);
            let status = dg_shared.status();
            let schedule = schedule_text(&dg_live.schedule.lock().expect("schedule lock"));
            let ctx = diagnostics::Context {
                node: &dg_fqn,
                model: model_name,
                schedule,
                now,
                queue_depth: dg_shared.queue_depth(),
                receive: &dg_stats,
                malformed_before,
                skipped_before,
                failed_before,
            };
            let msg = diagnostics::report(&ctx, &status);
            malformed_before =
                dg_stats.malformed.load(Ordering::Relaxed) + dg_stats.malformed_triggers.load(Ordering::Relaxed);
            skipped_before = status.engine.windows_skipped;
            failed_before = status.engine.fits_failed;
            if let Err(e) = diag_pub.publish(msg) {
                tracing::debug!("diagnostics publish: {e:?}");
            }
        }
    });

    wait_for_signal().await?;
    shared.shutdown();
    let status = shared.status();
    let e = &status.engine;
    log.info(&format!(
        "shutting down: clouds_received={} malformed_inputs={} sweeps_in={} windows_fitted={} windows_skipped={} \
         synthetic_published={} originals_published={} queue_dropped={} publish_errors={} \
         windows_with_tf_poses={} window_resets={} fits_failed={}",
        receive.clouds.load(Ordering::Relaxed),
        receive.malformed.load(Ordering::Relaxed) + receive.malformed_triggers.load(Ordering::Relaxed),
        e.sweeps_in,
        e.windows_fitted,
        e.windows_skipped,
        e.synthetic_out,
        e.originals_out,
        status.queue_dropped,
        status.publish_errors,
        e.windows_with_poses,
        e.resets,
        e.fits_failed,
    ));
    cloud_task.abort();
    clock_task.abort();
    diag_task.abort();
    if let Some(t) = trigger_task {
        t.abort();
    }
    for t in tf_tasks {
        t.abort();
    }
    for t in service_tasks {
        t.abort();
    }
    // A fit in progress is abandoned (the worker publishes nothing after the request); wait briefly for it.
    let deadline = Instant::now() + Duration::from_secs(2);
    while !worker.is_finished() && Instant::now() < deadline {
        tokio::time::sleep(Duration::from_millis(10)).await;
    }
    let worker_died = worker.is_finished() && worker.join().is_err();
    node.stop_spinner();
    if worker_died {
        bail!("the fitting worker thread panicked; windows after that were not fitted");
    }
    Ok(())
}

/// Resolves on SIGINT or SIGTERM.
pub async fn wait_for_signal() -> anyhow::Result<()> {
    use tokio::signal::unix::{signal, SignalKind};
    let mut term = signal(SignalKind::terminate()).context("SIGTERM handler")?;
    let mut int = signal(SignalKind::interrupt()).context("SIGINT handler")?;
    tokio::select! {
        _ = term.recv() => {}
        _ = int.recv() => {}
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rate_limited_logging_counts_what_it_holds_back() {
        let mut r = RateLimited::new(Duration::from_secs(60));
        assert_eq!(r.check("a").as_deref(), Some("a"));
        assert!(r.check("b").is_none());
        assert!(r.check("c").is_none());
        r.last = Some(Instant::now() - Duration::from_secs(61));
        assert_eq!(r.check("d").as_deref(), Some("d (2 similar messages suppressed)"));
    }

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
        assert!(log_level_floor(Some("loud")).is_err());
    }
}
