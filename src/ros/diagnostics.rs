//! `/diagnostics`: one `diagnostic_msgs/DiagnosticStatus` per period describing the upsampler — fit time, final
//! loss, window state, queue depth, skipped windows, malformed inputs, latency and output lag.

use std::collections::BTreeMap;
use std::sync::atomic::{AtomicI64, AtomicU64, Ordering};
use std::sync::{Arc, Mutex};

use super::msgs::{DiagnosticArray, DiagnosticStatus, KeyValue};
use super::worker::{Shared, WorkerStatus};
use crate::cloud::{Header, Time};
use crate::pipeline::Schedule;

/// One input as the node runs it: its name in `inputs` (`None` for the one-input node), its worker lane and
/// its receive counters.
#[derive(Clone)]
pub struct InputLane {
    pub input: Option<String>,
    pub shared: Arc<Shared>,
    pub receive: Arc<ReceiveStats>,
}

/// Counters of the receive side.
#[derive(Debug)]
pub struct ReceiveStats {
    pub clouds: AtomicU64,
    pub malformed: AtomicU64,
    pub triggers: AtomicU64,
    pub malformed_triggers: AtomicU64,
    /// `/tf` and `/tf_static` messages that did not decode.
    pub malformed_transforms: AtomicU64,
    /// Stamp of the newest cloud received (ns), `i64::MIN` before the first.
    pub last_input_ns: AtomicI64,
    /// CPU time of the receive tasks' threads decoding clouds (ns), over every cloud received.
    pub decode_cpu_ns: AtomicU64,
    /// Malformed clouds and triggers by kind (`undecodable` for a sample that is not the message type at all,
    /// else [`crate::cloud::CodecError::kind`]). The kinds are a fixed set, so the map stays small.
    pub malformed_kinds: Mutex<BTreeMap<&'static str, u64>>,
}

impl ReceiveStats {
    /// Counts a malformed cloud of this kind.
    pub fn count_malformed(&self, kind: &'static str) {
        self.malformed.fetch_add(1, Ordering::Relaxed);
        *self.malformed_kinds.lock().expect("kinds lock").entry(kind).or_default() += 1;
    }
}

impl Default for ReceiveStats {
    fn default() -> Self {
        Self {
            clouds: AtomicU64::new(0),
            malformed: AtomicU64::new(0),
            triggers: AtomicU64::new(0),
            malformed_triggers: AtomicU64::new(0),
            malformed_transforms: AtomicU64::new(0),
            last_input_ns: AtomicI64::new(i64::MIN),
            decode_cpu_ns: AtomicU64::new(0),
            malformed_kinds: Mutex::new(BTreeMap::new()),
        }
    }
}

/// The schedule as the start line and the reports show it.
pub fn schedule_text(s: &Schedule) -> String {
    match s {
        Schedule::Factor(k) => format!("factor {k}"),
        Schedule::RateHz(hz) => format!("rate {hz} Hz"),
        Schedule::Trigger => "trigger".into(),
    }
}

fn kv(key: &str, value: impl ToString) -> KeyValue {
    KeyValue { key: key.to_string(), value: value.to_string() }
}

fn opt<T: ToString>(v: Option<T>) -> String {
    v.map(|v| v.to_string()).unwrap_or_else(|| "-".into())
}

/// What is reported besides the worker's status.
pub struct Context<'a> {
    pub node: &'a str,
    /// The input this report is about, when the node has several (`inputs`).
    pub input: Option<&'a str>,
    pub model: &'a str,
    pub schedule: String,
    pub now: Time,
    pub queue_depth: usize,
    pub receive: &'a ReceiveStats,
    /// Malformed inputs at the previous report (a rise makes the report a warning).
    pub malformed_before: u64,
    pub skipped_before: u64,
    /// Failed fits at the previous report.
    pub failed_before: u64,
}

/// Builds the diagnostics message.
pub fn report(ctx: &Context, status: &WorkerStatus) -> DiagnosticArray {
    let e = &status.engine;
    let malformed =
        ctx.receive.malformed.load(Ordering::Relaxed) + ctx.receive.malformed_triggers.load(Ordering::Relaxed);
    let window_state = if status.fitting {
        "fitting"
    } else if status.window_len == crate::model::WINDOW_LEN {
        "full"
    } else {
        "filling"
    };
    let output_lag =
        status.last_output_stamp.map(|t| format!("{:.3}", (ctx.now.as_nanos() - t.as_nanos()) as f64 * 1e-9));
    let (level, message) = if status.stopped {
        (DiagnosticStatus::ERROR, "the fitting worker has stopped: no more sweeps will be fitted".to_string())
    } else if status.last_job_failed {
        (DiagnosticStatus::ERROR, format!("fits failing: {}", status.last_error.clone().unwrap_or_default()))
    } else if e.fits_failed > ctx.failed_before {
        let last = status.last_error.clone().unwrap_or_default();
        (
            DiagnosticStatus::WARN,
            format!("{} fits failed since the last report ({last})", e.fits_failed - ctx.failed_before),
        )
    } else if malformed > ctx.malformed_before {
        (DiagnosticStatus::WARN, format!("{} malformed inputs since the last report", malformed - ctx.malformed_before))
    } else if e.windows_skipped > ctx.skipped_before {
        (DiagnosticStatus::WARN, "fits cannot keep up: windows skipped".to_string())
    } else if e.sweeps_in == 0 {
        (DiagnosticStatus::OK, "waiting for sweeps".to_string())
    } else {
        (DiagnosticStatus::OK, format!("window {window_state}"))
    };
    let last_input = match ctx.receive.last_input_ns.load(Ordering::Relaxed) {
        i64::MIN => "-".to_string(),
        ns => format!("{:.6}", ns as f64 * 1e-9),
    };
    let mut values = vec![
        kv("model", ctx.model),
        kv("schedule", &ctx.schedule),
        kv("window_state", window_state),
        kv("window_sweeps", status.window_len),
        kv("queue_depth", ctx.queue_depth),
        kv("queue_dropped", status.queue_dropped),
        kv("clouds_received", ctx.receive.clouds.load(Ordering::Relaxed)),
        kv("malformed_inputs", malformed),
        kv("triggers_received", ctx.receive.triggers.load(Ordering::Relaxed)),
        kv("malformed_triggers", ctx.receive.malformed_triggers.load(Ordering::Relaxed)),
        kv("triggers_late", e.triggers_dropped),
        kv("triggers_overflow", e.triggers_overflow + status.triggers_overflow),
        kv("triggers_out_of_span", e.triggers_out_of_span),
        kv("duplicates_dropped", e.duplicates),
        kv("out_of_order_dropped", e.out_of_order),
        kv("window_resets", e.resets),
        kv("windows_fitted", e.windows_fitted),
        kv("windows_skipped", e.windows_skipped),
        kv("fits_failed", e.fits_failed),
        kv("windows_with_tf_poses", e.windows_with_poses),
        kv("forecasts_with_tf_poses", e.forecasts_with_poses),
        kv("tf_poses", status.tf_poses),
        kv("tf_refused", status.tf_refused),
        kv("tf_dropped", status.tf_dropped),
        kv("tf_malformed", ctx.receive.malformed_transforms.load(Ordering::Relaxed)),
        kv("fit_time_ms", opt(e.last_fit.map(|d| format!("{:.1}", d.as_secs_f64() * 1e3)))),
        kv("job_time_ms", opt(status.last_job.map(|d| format!("{:.1}", d.as_secs_f64() * 1e3)))),
        kv("publish_time_ms", opt(status.last_publish.map(|d| format!("{:.1}", d.as_secs_f64() * 1e3)))),
        kv("final_loss", opt(e.last_loss)),
        kv("synthetic_published", e.synthetic_out),
        kv("outputs_dropped", e.outputs_dropped),
        kv("originals_published", e.originals_out),
        kv("publish_errors", status.publish_errors),
        kv("latency_ms", opt(status.last_latency.map(|d| format!("{:.1}", d.as_secs_f64() * 1e3)))),
        kv("max_latency_ms", opt(status.max_latency.map(|d| format!("{:.1}", d.as_secs_f64() * 1e3)))),
        kv("triggers_answered", status.trigger_latency.count),
        kv("trigger_latency_p50_ms", opt(status.trigger_latency.median().map(|ms| format!("{ms:.1}")))),
        kv("trigger_latency_max_ms", opt(status.trigger_latency.max().map(|ms| format!("{ms:.1}")))),
        kv("stamp_to_publish_p50_ms", opt(status.stamp_to_publish.median().map(|ms| format!("{ms:.1}")))),
        kv("stamp_to_publish_max_ms", opt(status.stamp_to_publish.max().map(|ms| format!("{ms:.1}")))),
        kv("output_lag_s", opt(output_lag)),
        kv("last_input_stamp", last_input),
        kv("empty_dropped", e.empty),
    ];
    let kinds = ctx.receive.malformed_kinds.lock().expect("kinds lock").clone();
    values.extend(kinds.into_iter().map(|(kind, n)| kv(&format!("malformed_{kind}"), n)));
    DiagnosticArray {
        header: Header { stamp: ctx.now, frame_id: String::new() },
        status: vec![DiagnosticStatus {
            level,
            name: match ctx.input {
                None => format!("{}: upsampler", ctx.node.trim_start_matches('/')),
                Some(input) => format!("{}: upsampler {input}", ctx.node.trim_start_matches('/')),
            },
            message,
            hardware_id: ctx.node.to_string(),
            values,
        }],
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn report_names_every_key_and_warns_on_new_malformed_inputs() {
        let receive = ReceiveStats::default();
        receive.malformed.store(2, Ordering::Relaxed);
        let ctx = Context {
            node: "/lidar_upsampler",
            input: None,
            model: "rigid",
            schedule: "factor 2".into(),
            now: Time::new(10, 0),
            queue_depth: 1,
            receive: &receive,
            malformed_before: 0,
            skipped_before: 0,
            failed_before: 0,
        };
        let mut status = WorkerStatus { last_output_stamp: Some(Time::new(9, 500_000_000)), ..Default::default() };
        status.engine.sweeps_in = 3;
        let msg = report(&ctx, &status);
        let s = &msg.status[0];
        assert_eq!(s.level, DiagnosticStatus::WARN);
        let get = |k: &str| s.values.iter().find(|v| v.key == k).map(|v| v.value.clone()).unwrap();
        assert_eq!(get("malformed_inputs"), "2");
        assert_eq!(get("output_lag_s"), "0.500");
        assert_eq!(get("fit_time_ms"), "-");
        assert_eq!(msg.header.stamp, Time::new(10, 0));
    }

    #[test]
    fn a_failed_fit_is_an_error_while_the_last_job_failed_then_a_warning_then_ok() {
        let receive = ReceiveStats::default();
        let ctx = |failed_before| Context {
            node: "/n",
            input: None,
            model: "rigid",
            schedule: "factor 2".into(),
            now: Time::new(10, 0),
            queue_depth: 0,
            receive: &receive,
            malformed_before: 0,
            skipped_before: 0,
            failed_before,
        };
        let mut status = WorkerStatus::default();
        status.engine.sweeps_in = 9;
        status.engine.fits_failed = 1;
        status.last_error = Some("fit failed: the model panicked: boom".into());
        status.last_job_failed = true;
        let failing = report(&ctx(0), &status).status[0].clone();
        assert_eq!(
            (failing.level, failing.message.as_str()),
            (DiagnosticStatus::ERROR, "fits failing: fit failed: the model panicked: boom")
        );
        status.last_job_failed = false;
        let recovered = report(&ctx(0), &status).status[0].clone();
        assert_eq!(recovered.level, DiagnosticStatus::WARN);
        assert!(recovered.message.starts_with("1 fits failed since the last report"), "{}", recovered.message);
        assert_eq!(report(&ctx(1), &status).status[0].level, DiagnosticStatus::OK);
    }
}
