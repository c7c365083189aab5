//! The task that publishes `/diagnostics` every `diagnostics_period_s` of node time (simulated time when
//! `use_sim_time` is on, and nothing before the first `/clock`), each report built by `diagnostics::report`:
//! one status per input.

use std::sync::atomic::Ordering;
use std::sync::Arc;
use std::time::Duration;

use ros2_client::{Node, ParameterValue, Publisher};
use tokio::task::JoinHandle;

use super::clock::NodeClock;
use super::diagnostics::{self, schedule_text, InputLane};
use super::live_params::LiveParams;
use super::msgs::DiagnosticArray;
use crate::cloud::{Header, Time};

/// What the reports read.
pub struct Sources {
    pub node: Arc<Node>,
    pub fqn: String,
    pub model: &'static str,
    pub lanes: Vec<InputLane>,
    pub clock: Arc<NodeClock>,
    pub live: Arc<LiveParams>,
}

/// What the previous report of one lane said (a rise since makes the next one a warning).
#[derive(Default, Clone, Copy)]
struct Before {
    malformed: u64,
    skipped: u64,
    failed: u64,
}

pub fn spawn(publisher: Publisher<DiagnosticArray>, sources: Sources, period_s: f64) -> JoinHandle<()> {
    let period_ns = (period_s * 1e9) as i64;
    tokio::spawn(async move {
        let Sources { node, fqn, model, lanes, clock, live } = sources;
        let mut last: Option<Time> = None;
        let mut before = vec![Before::default(); lanes.len()];
        let mut tick = tokio::time::interval(Duration::from_millis(50));
        loop {
            tick.tick().await;
            let sim = matches!(node.get_parameter("use_sim_time"), Some(ParameterValue::Boolean(true)));
            clock.set_use_sim_time(sim);
            if sim && clock.sim_time().is_none() {
                continue; // no time yet
            }
            let now = clock.now();
            let due = match last {
                None => true,
                Some(l) => now.as_nanos() - l.as_nanos() >= period_ns || now < l,
            };
            if !due {
                continue;
            }
            last = Some(now);
            let schedule = schedule_text(&live.schedule());
            let mut msg =
                DiagnosticArray { header: Header { stamp: now, frame_id: String::new() }, status: Vec::new() };
            for (lane, before) in lanes.iter().zip(before.iter_mut()) {
                let status = lane.shared.status();
                let ctx = diagnostics::Context {
                    node: &fqn,
                    input: lane.input.as_deref(),
                    model,
                    schedule: schedule.clone(),
                    now,
                    queue_depth: lane.shared.queue_depth(),
                    receive: &lane.receive,
                    malformed_before: before.malformed,
                    skipped_before: before.skipped,
                    failed_before: before.failed,
                };
                msg.status.extend(diagnostics::report(&ctx, &status).status);
                let receive = &lane.receive;
                *before = Before {
                    malformed: receive.malformed.load(Ordering::Relaxed)
                        + receive.malformed_triggers.load(Ordering::Relaxed),
                    skipped: status.engine.windows_skipped,
                    failed: status.engine.fits_failed,
                };
            }
            if let Err(e) = publisher.publish(msg) {
                tracing::debug!("diagnostics publish: {e:?}");
            }
        }
    })
}
