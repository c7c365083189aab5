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
    for lane in lanes {
        summary(lane.input.as_deref(), &lane.shared, &lane.receive, log);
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

fn summary(label: Option<&str>, shared: &Shared, receive: &ReceiveStats, log: &Logger) {
    let status = shared.status();
    let e = &status.engine;
    let input = label.map(|l| format!("input={l} ")).unwrap_or_default();
    log.info(&format!(
        "shutting down: {input}clouds_received={} malformed_inputs={} sweeps_in={} windows_fitted={} \
         windows_skipped={} synthetic_published={} originals_published={} queue_dropped={} publish_errors={} \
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
}
