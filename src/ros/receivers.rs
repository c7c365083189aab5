//! The node's receive tasks, one per subscription: each turns what arrives into worker events or clock
//! updates, and counts what it cannot use.

use std::sync::atomic::Ordering;
use std::sync::Arc;
use std::time::{Duration, Instant};

use futures::StreamExt;
use ros2_client::Subscription;
use tokio::task::JoinHandle;

use super::clock::NodeClock;
use super::diagnostics::{InputLane, ReceiveStats};
use super::logger::{Logger, RateLimited};
use super::msgs::{Clock, HeaderOnly};
use super::worker::{Event, Shared};
use crate::bag::tf::TfMessage;
use crate::cloud::{self, PointCloud2};
use crate::pipeline::tf_buffer::Transform;
use crate::usage::thread_cpu;

/// `points_in` → decode → the worker's queue; a malformed cloud is counted by kind and logged (rate-limited).
pub fn spawn_clouds(
    sub: Subscription<PointCloud2>,
    shared: Arc<Shared>,
    stats: Arc<ReceiveStats>,
    log: Logger,
) -> JoinHandle<()> {
    tokio::spawn(async move {
        let mut limit = RateLimited::new(Duration::from_secs(5));
        let stream = sub.async_stream();
        futures::pin_mut!(stream);
        while let Some(item) = stream.next().await {
            let problem = match item {
                Ok((msg, _info)) => match timed_decode(&msg, &stats) {
                    Ok((cloud, _report)) => {
                        stats.clouds.fetch_add(1, Ordering::Relaxed);
                        stats.last_input_ns.store(cloud.stamp.as_nanos(), Ordering::Relaxed);
                        shared.push(Event::Sweep { cloud, received: Instant::now() });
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
                stats.count_malformed(kind);
                if let Some(m) = limit.check(&problem) {
                    log.warn(&m);
                }
            }
        }
    })
}

/// Decodes `msg`, adding the thread's CPU time for it to `stats`.
fn timed_decode(
    msg: &PointCloud2,
    stats: &ReceiveStats,
) -> Result<(cloud::Cloud, cloud::DecodeReport), cloud::CodecError> {
    let start = thread_cpu();
    let decoded = cloud::decode(msg);
    stats.decode_cpu_ns.fetch_add(thread_cpu().saturating_sub(start).as_nanos() as u64, Ordering::Relaxed);
    decoded
}

/// The trigger topic → stamps for every input's lane (each counts them).
pub fn spawn_triggers(sub: Subscription<HeaderOnly>, lanes: Vec<InputLane>) -> JoinHandle<()> {
    tokio::spawn(async move {
        let stream = sub.async_stream();
        futures::pin_mut!(stream);
        while let Some(item) = stream.next().await {
            for lane in &lanes {
                match &item {
                    Ok((msg, _)) => {
                        lane.receive.triggers.fetch_add(1, Ordering::Relaxed);
                        lane.shared.push(Event::Trigger { stamp: msg.header.stamp, received: Instant::now() });
                    }
                    Err(_) => {
                        lane.receive.malformed_triggers.fetch_add(1, Ordering::Relaxed);
                    }
                }
            }
        }
    })
}

/// `/tf` or (`fixed`) `/tf_static` → the worker's transform buffer (which serves every lane: `shared` is any
/// one of them).
pub fn spawn_transforms(
    sub: Subscription<TfMessage>,
    fixed: bool,
    shared: Arc<Shared>,
    stats: Arc<ReceiveStats>,
) -> JoinHandle<()> {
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
                    shared.push(Event::Transforms { transforms, fixed });
                }
                Err(_) => {
                    stats.malformed_transforms.fetch_add(1, Ordering::Relaxed);
                }
            }
        }
    })
}

/// `/clock` → the node clock's simulated time.
pub fn spawn_clock(sub: Subscription<Clock>, clock: Arc<NodeClock>) -> JoinHandle<()> {
    tokio::spawn(async move {
        let stream = sub.async_stream();
        futures::pin_mut!(stream);
        while let Some(item) = stream.next().await {
            if let Ok((msg, _)) = item {
                clock.set_sim_time(msg.clock);
            }
        }
    })
}
