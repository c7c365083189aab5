//! Stopping the node: waiting for SIGINT or SIGTERM, the summary line, stopping the tasks, and the worker's
//! fate (a worker thread that died makes the process exit non-zero).

use std::sync::atomic::Ordering;
use std::thread::JoinHandle as ThreadHandle;
use std::time::{Duration, Instant};

use anyhow::{bail, Context as _};
use tokio::task::JoinHandle;

use super::diagnostics::{InputLane, ReceiveStats};
use super::logger::Logger;
use super::worker::Shared;
use crate::pipeline::UpsamplerStats;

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

/// Stops the worker, logs one summary line per input (`label`: the input's name when the node has several),
/// stops `tasks`, and waits briefly for a fit in progress (the worker publishes nothing after the request). An
/// error if the worker thread had died.
pub async fn stop(
    lanes: &[InputLane],
    log: &Logger,
    tasks: Vec<JoinHandle<()>>,
    worker: ThreadHandle<()>,
) -> anyhow::Result<()> {
    for lane in lanes {
        lane.shared.shutdown();
    }
    // The process's CPU over every cloud every input received: the node's whole cost per sweep.
    let clouds: u64 = lanes.iter().map(|l| l.receive.clouds.load(Ordering::Relaxed)).sum();
    let per_cloud = crate::usage::process_cpu().as_secs_f64() * 1e3 / clouds.max(1) as f64;
    for lane in lanes {
        summary(lane.input.as_deref(), &lane.shared, &lane.receive, per_cloud, log);
    }
    for task in tasks {
        task.abort();
    }
    let deadline = Instant::now() + Duration::from_secs(2);
    while !worker.is_finished() && Instant::now() < deadline {
        tokio::time::sleep(Duration::from_millis(10)).await;
    }
    if worker.is_finished() && worker.join().is_err() {
        bail!("the fitting worker thread panicked; windows after that were not fitted");
    }
    Ok(())
}

/// The engine's CPU per window whose fit began (fitted or not): every round of its work counts, so in a forecast
/// the predictions that answered triggers from a window are part of that window's cost, as its fit is.
fn engine_cpu_ms_per_window(engine_cpu: Duration, stats: &UpsamplerStats) -> f64 {
    if stats.fits_started == 0 {
        0.0
    } else {
        engine_cpu.as_secs_f64() * 1e3 / stats.fits_started as f64
    }
}

fn summary(label: Option<&str>, shared: &Shared, receive: &ReceiveStats, cpu_ms_per_cloud: f64, log: &Logger) {
    let status = shared.status();
    let e = &status.engine;
    let input = label.map(|l| format!("input={l} ")).unwrap_or_default();
    let clouds = receive.clouds.load(Ordering::Relaxed);
    let published = e.synthetic_out + e.originals_out;
    let per = |total_ns: f64, count: u64| if count == 0 { 0.0 } else { total_ns / 1e6 / count as f64 };
    log.info(&format!(
        "shutting down: {input}clouds_received={} malformed_inputs={} sweeps_in={} windows_fitted={} \
         windows_skipped={} synthetic_published={} originals_published={} queue_dropped={} publish_errors={} \
         windows_with_tf_poses={} forecasts_with_tf_poses={} window_resets={} fits_failed={} decode_cpu_ms_per_cloud={:.2} \
         engine_cpu_ms_per_window={:.1} publish_cpu_ms_per_output={:.2} process_cpu_ms_per_cloud={:.1} \
         triggers_received={} triggers_answered={} triggers_dropped={} triggers_out_of_span={} triggers_overflow={} \
         trigger_latency_ms_p50={} stamp_to_publish_ms_p50={}",
        clouds,
        receive.malformed.load(Ordering::Relaxed) + receive.malformed_triggers.load(Ordering::Relaxed),
        e.sweeps_in,
        e.windows_fitted,
        e.windows_skipped,
        e.synthetic_out,
        e.originals_out,
        status.queue_dropped,
        status.publish_errors,
        e.windows_with_poses,
        e.forecasts_with_poses,
        e.resets,
        e.fits_failed,
        per(receive.decode_cpu_ns.load(Ordering::Relaxed) as f64, clouds),
        engine_cpu_ms_per_window(status.engine_cpu, e),
        per(status.publish_cpu.as_nanos() as f64, published),
        cpu_ms_per_cloud,
        receive.triggers.load(Ordering::Relaxed),
        status.trigger_latency.count,
        e.triggers_dropped,
        e.triggers_out_of_span,
        e.triggers_overflow + status.triggers_overflow,
        status.trigger_latency.median().map_or("none".into(), |ms| format!("{ms:.1}")),
        status.stamp_to_publish.median().map_or("none".into(), |ms| format!("{ms:.1}")),
    ));
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_engine_cpu_is_shared_by_the_windows_whose_fit_began() {
        // Five fits began: four fitted, one of which then failed while predicting (counted in both), and one
        // failed; 500 ms of engine CPU over them.
        let stats = UpsamplerStats { fits_started: 5, windows_fitted: 4, fits_failed: 2, ..Default::default() };
        assert!((engine_cpu_ms_per_window(Duration::from_millis(500), &stats) - 100.0).abs() < 1e-9);
        assert_eq!(engine_cpu_ms_per_window(Duration::from_millis(500), &UpsamplerStats::default()), 0.0);
    }
}
