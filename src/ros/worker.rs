//! The fitting worker: one thread that owns an [`Upsampler`] per input ("lane"), each fed through its own
//! bounded event queue by the DDS receive tasks (which never fit). Each round it drains every lane's queued
//! events — sweeps go to `accept`, which replaces a not-yet-fitted window by the newer one (counted as skipped) —
//! then fits the newest complete window of every lane that has one, side by side on the engine's thread pool
//! (where there are cores for more than one, the inputs are fitted in parallel; where there are not, they share
//! them), and hands each lane's outputs to its sink. So when fits cannot keep up, every input gets a fit each
//! round, within an input the newest window wins, and memory stays bounded (a queue drops its oldest sweep beyond
//! `queue_depth`).
//!
//! CPU accounting: the process's CPU time over a round's fits is shared among them by their wall times (the
//! engine's share, with whatever else ran meanwhile), and each sink's calls are timed on the worker's thread
//! (encode and publish).
//!
//! Shutdown is checked after every fit: a fit finished after the request publishes nothing.

use std::collections::VecDeque;
use std::sync::{Arc, Condvar, Mutex};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use rayon::prelude::*;

use super::clock::NodeClock;
use crate::cloud::{Cloud, Time};
use crate::pipeline::tf_buffer::{TfBuffer, Transform};
use crate::pipeline::{Output, Schedule, Upsampler, UpsamplerStats};
use crate::usage::{process_cpu, thread_cpu};

/// What the receive side hands the worker.
#[derive(Debug)]
pub enum Event {
    Sweep {
        cloud: Cloud,
        received: Instant,
    },
    Trigger {
        stamp: Time,
        received: Instant,
    },
    Schedule(Schedule),
    PublishOriginals(bool),
    /// A `/tf` (`fixed: false`) or `/tf_static` (`fixed: true`) message's transforms.
    Transforms {
        transforms: Vec<Transform>,
        fixed: bool,
    },
}

/// `/tf` messages queued at most while a fit runs (10 s of a 100 Hz publisher); later ones are dropped, counted.
const MAX_QUEUED_TRANSFORMS: usize = 1_000;

#[derive(Default)]
struct Queue {
    events: VecDeque<Event>,
    sweeps: usize,
    triggers: usize,
    transforms: usize,
    shutdown: bool,
}

/// What the worker reports for diagnostics.
#[derive(Debug, Clone, Default)]
pub struct WorkerStatus {
    pub engine: UpsamplerStats,
    pub window_len: usize,
    pub fitting: bool,
    /// Sweeps dropped from a full queue.
    pub queue_dropped: u64,
    pub published: u64,
    pub publish_errors: u64,
    /// Receive of the sweep that completed the window → the fit's outputs handed to the sink.
    pub last_latency: Option<Duration>,
    pub max_latency: Option<Duration>,
    pub last_output_stamp: Option<Time>,
    pub last_error: Option<String>,
    /// The last job's fit or prediction failed (cleared by the next job that succeeds).
    pub last_job_failed: bool,
    /// `run_pending` of the last job: fit plus predictions.
    pub last_job: Option<Duration>,
    /// Encoding and publishing the last job's outputs.
    pub last_publish: Option<Duration>,
    /// CPU time of the engine's work (the process's over each round, shared by the lanes' wall times), and the
    /// number of its jobs: a window's fit with its predictions, and in a forecast the answers to triggers from
    /// the window fitted before (a job of their own, or before the next window's fit in the same job).
    pub engine_cpu: Duration,
    pub jobs: u64,
    /// CPU time of the worker's thread in the sink (encode and publish), over every output.
    pub publish_cpu: Duration,
    /// Sweeps whose sensor pose `/tf` gave (with `odom_frame` set).
    pub tf_poses: u64,
    /// Transforms the buffer refused (non-finite, self-parented, past its frame limit).
    pub tf_refused: u64,
    /// `/tf` messages dropped from a full queue.
    pub tf_dropped: u64,
    /// Trigger stamps dropped because the queue to the worker held `trigger_queue_depth` already.
    pub triggers_overflow: u64,
    /// From a trigger's arrival to the publication of its sweep.
    pub trigger_latency: RecentLatencies,
    /// From a scheduled (factor or rate) synthetic sweep's stamp to its publication, on the node's clock.
    pub stamp_to_publish: RecentLatencies,
    /// The worker thread has ended (after a shutdown request, or because it died).
    pub stopped: bool,
}

/// Wakes the worker when any of its lanes has a new event (or on shutdown); a ring before the worker waits is
/// kept, so none is lost.
#[derive(Default)]
pub struct Doorbell {
    rung: Mutex<bool>,
    wake: Condvar,
}

impl Doorbell {
    fn ring(&self) {
        *self.rung.lock().expect("doorbell lock") = true;
        self.wake.notify_all();
    }

    fn wait(&self) {
        let mut rung = self.rung.lock().expect("doorbell lock");
        while !*rung {
            rung = self.wake.wait(rung).expect("doorbell lock");
        }
        *rung = false;
    }
}

/// One lane's state shared by its receive side, the worker and diagnostics.
pub struct Shared {
    queue: Mutex<Queue>,
    bell: Arc<Doorbell>,
    capacity: usize,
    trigger_capacity: usize,
    status: Mutex<WorkerStatus>,
}

impl Shared {
    /// A queue of at most `queue_depth` sweeps and `trigger_depth` trigger stamps, with its own doorbell.
    pub fn new(queue_depth: usize, trigger_depth: usize) -> Arc<Self> {
        Self::with_doorbell(queue_depth, trigger_depth, Arc::default())
    }

    /// A queue that rings `bell`, shared by every lane of one worker.
    pub fn with_doorbell(queue_depth: usize, trigger_depth: usize, bell: Arc<Doorbell>) -> Arc<Self> {
        Arc::new(Self {
            queue: Mutex::new(Queue::default()),
            bell,
            capacity: queue_depth.max(1),
            trigger_capacity: trigger_depth.max(1),
            status: Mutex::new(WorkerStatus::default()),
        })
    }

    /// Queues an event; a sweep beyond the capacity drops the oldest queued sweep, a trigger or `/tf` message
    /// beyond its capacity is dropped itself (each counted).
    pub fn push(&self, event: Event) {
        let mut q = self.queue.lock().expect("queue lock");
        match &event {
            Event::Sweep { .. } => {
                if q.sweeps >= self.capacity {
                    if let Some(i) = q.events.iter().position(|e| matches!(e, Event::Sweep { .. })) {
                        q.events.remove(i);
                        q.sweeps -= 1;
                        self.status.lock().expect("status lock").queue_dropped += 1;
                    }
                }
                q.sweeps += 1;
            }
            Event::Trigger { .. } => {
                if q.triggers >= self.trigger_capacity {
                    self.status.lock().expect("status lock").triggers_overflow += 1;
                    return;
                }
                q.triggers += 1;
            }
            Event::Transforms { .. } => {
                if q.transforms >= MAX_QUEUED_TRANSFORMS {
                    self.status.lock().expect("status lock").tf_dropped += 1;
                    return;
                }
                q.transforms += 1;
            }
            _ => {}
        }
        q.events.push_back(event);
        drop(q);
        self.bell.ring();
    }

    /// Sweeps waiting for the worker.
    pub fn queue_depth(&self) -> usize {
        self.queue.lock().expect("queue lock").sweeps
    }

    pub fn status(&self) -> WorkerStatus {
        self.status.lock().expect("status lock").clone()
    }

    /// Asks the worker to stop after its current step.
    pub fn shutdown(&self) {
        self.queue.lock().expect("queue lock").shutdown = true;
        self.bell.ring();
    }

    pub fn is_shutdown(&self) -> bool {
        self.queue.lock().expect("queue lock").shutdown
    }

    /// The queued events (perhaps none), without waiting; `None` once shut down.
    fn drain(&self) -> Option<Vec<Event>> {
        let mut q = self.queue.lock().expect("queue lock");
        if q.shutdown {
            return None;
        }
        q.sweeps = 0;
        q.triggers = 0;
        q.transforms = 0;
        Some(q.events.drain(..).collect())
    }

    fn update(&self, f: impl FnOnce(&mut WorkerStatus)) {
        f(&mut self.status.lock().expect("status lock"));
    }
}

/// Where outputs go (the node's publisher; a vector in tests). An error is counted, not fatal.
pub type Sink = Box<dyn FnMut(&Output) -> Result<(), String> + Send>;

/// Logs a fit error (the caller rate-limits).
pub type ErrorLog = Box<dyn FnMut(&str) + Send>;

/// Sweep poses from `/tf`: each sweep's stamp and frame wait in its lane until the buffer can place the frame in
/// the fixed frame at that stamp (a transform often arrives just after the cloud it belongs to); a sweep still
/// waiting when [`AWAITING_POSES`] newer ones have arrived goes without (its window is registered instead).
/// Trigger stamps wait the same way, in the newest sweep's frame: a forecast at a stamp the buffer reaches puts
/// the sensor where `/tf` says. One buffer serves every lane.
struct TfPoses {
    fixed_frame: String,
    buffer: TfBuffer,
}

/// Sweeps (and, apart, forecast trigger stamps) waiting for their pose at most, per lane.
pub const AWAITING_POSES: usize = 8;

/// One input's engine and where its outputs go.
pub struct Lane {
    pub shared: Arc<Shared>,
    pub engine: Upsampler,
    pub sink: Sink,
}

/// A lane as the worker runs it.
struct Served {
    shared: Arc<Shared>,
    engine: Upsampler,
    sink: Sink,
    /// When the newest sweep was received (the latency of the next job counts from it).
    newest_received: Option<Instant>,
    /// Sweeps waiting for their pose from `/tf`.
    awaiting: VecDeque<(Time, String)>,
    /// Forecast: trigger stamps waiting for the sensor's pose there (in the newest sweep's frame), at most
    /// [`AWAITING_POSES`].
    awaiting_triggers: VecDeque<(Time, String)>,
    /// The newest sweep's frame: the sensor's.
    sensor_frame: Option<String>,
    /// Trigger stamps not yet answered and when they arrived, oldest first, at most [`TRIGGER_ARRIVALS_KEPT`].
    trigger_arrivals: VecDeque<(Time, Instant)>,
    /// The node's clock (sim time where set), for how far behind its stamp a sweep is published.
    clock: Option<Arc<NodeClock>>,
}

/// Trigger arrivals kept for the latency of their answers.
pub const TRIGGER_ARRIVALS_KEPT: usize = 1_024;
/// Latencies kept for their median and maximum.
pub const LATENCIES_KEPT: usize = 512;

/// The last [`LATENCIES_KEPT`] latencies (ms; negative: published before the stamp) and how many there were.
#[derive(Debug, Clone, Default)]
pub struct RecentLatencies {
    pub recent_ms: VecDeque<f64>,
    pub count: u64,
}

impl RecentLatencies {
    fn record(&mut self, ms: f64) {
        self.count += 1;
        self.recent_ms.push_back(ms);
        while self.recent_ms.len() > LATENCIES_KEPT {
            self.recent_ms.pop_front();
        }
    }

    /// The median of the recent latencies (ms).
    pub fn median(&self) -> Option<f64> {
        let mut sorted: Vec<f64> = self.recent_ms.iter().copied().collect();
        sorted.sort_by(f64::total_cmp);
        (!sorted.is_empty()).then(|| sorted[sorted.len() / 2])
    }

    pub fn max(&self) -> Option<f64> {
        self.recent_ms.iter().copied().max_by(f64::total_cmp)
    }
}

impl Served {
    fn handle(&mut self, event: Event, tf: &mut Option<TfPoses>) {
        match event {
            Event::Sweep { cloud, received } => {
                self.newest_received = Some(received);
                if tf.is_some() {
                    self.sensor_frame = Some(cloud.frame_id.clone());
                    self.awaiting.push_back((cloud.stamp, cloud.frame_id.clone()));
                    while self.awaiting.len() > AWAITING_POSES {
                        self.awaiting.pop_front();
                    }
                }
                let out = self.engine.accept(cloud);
                self.publish(out, None);
            }
            Event::Trigger { stamp, received } => {
                self.trigger_arrivals.push_back((stamp, received));
                while self.trigger_arrivals.len() > TRIGGER_ARRIVALS_KEPT {
                    self.trigger_arrivals.pop_front();
                }
                let forecast = self.engine.config().window.interval == crate::pipeline::Interval::Forecast;
                if let Some(frame) = self.sensor_frame.clone().filter(|_| forecast) {
                    self.awaiting_triggers.push_back((stamp, frame));
                    while self.awaiting_triggers.len() > AWAITING_POSES {
                        self.awaiting_triggers.pop_front();
                    }
                }
                self.engine.accept_trigger(stamp);
            }
            Event::Schedule(schedule) => self.engine.set_schedule(schedule),
            Event::PublishOriginals(on) => self.engine.set_publish_originals(on),
            Event::Transforms { transforms, fixed } => {
                if let Some(tf) = tf.as_mut() {
                    for t in transforms {
                        tf.buffer.insert(&t.parent, &t.child, t.stamp, t.pose, fixed);
                    }
                }
            }
        }
    }

    /// Hands the engine every waiting sweep's pose the buffer now knows.
    fn resolve_poses(&mut self, tf: &Option<TfPoses>) {
        let Some(tf) = tf else { return };
        let (buffer, fixed, engine) = (&tf.buffer, tf.fixed_frame.as_str(), &mut self.engine);
        let mut resolve = |(stamp, frame): &(Time, String)| match buffer.lookup(fixed, frame, *stamp) {
            Some(pose) => {
                engine.accept_pose(*stamp, pose);
                false
            }
            None => true,
        };
        let waiting = self.awaiting.len();
        self.awaiting.retain(&mut resolve);
        let found = (waiting - self.awaiting.len()) as u64;
        self.awaiting_triggers.retain(&mut resolve);
        let refused = buffer.refused();
        self.shared.update(|s| {
            s.tf_poses += found;
            s.tf_refused = refused;
        });
    }

    /// Runs the pending job: its outputs, and how long it took.
    fn run(&mut self) -> (Result<Vec<Output>, crate::model::ModelError>, Duration) {
        self.shared.update(|s| s.fitting = true);
        let job_start = Instant::now();
        let result = self.engine.run_pending();
        let job = job_start.elapsed();
        self.shared.update(|s| {
            s.fitting = false;
            s.last_job = Some(job);
            s.jobs += 1;
        });
        (result, job)
    }

    /// Publishes what a job made (or logs why it failed).
    fn settle(&mut self, result: Result<Vec<Output>, crate::model::ModelError>, on_error: &mut ErrorLog) {
        match result {
            Ok(out) => {
                self.shared.update(|s| s.last_job_failed = false);
                self.publish(out, self.newest_received)
            }
            Err(e) => {
                let msg = format!("fit failed: {e}");
                on_error(&msg);
                self.shared.update(|s| {
                    s.last_error = Some(msg);
                    s.last_job_failed = true;
                });
            }
        }
    }

    fn publish(&mut self, outputs: Vec<Output>, received: Option<Instant>) {
        if outputs.is_empty() {
            return;
        }
        let (started, cpu_start) = (Instant::now(), thread_cpu());
        let (mut ok, mut failed) = (0u64, 0u64);
        let mut last_error = None;
        for out in &outputs {
            match (self.sink)(out) {
                Ok(()) => ok += 1,
                Err(e) => {
                    failed += 1;
                    last_error = Some(e);
                }
            }
        }
        let latency = received.map(|r| r.elapsed());
        let (took, cpu) = (started.elapsed(), thread_cpu().saturating_sub(cpu_start));
        let (mut answered, mut lags) = (Vec::new(), Vec::new());
        let now = self.clock.as_ref().map(|c| c.now());
        for out in outputs.iter().filter(|o| o.kind == crate::pipeline::OutputKind::Synthetic) {
            // Outputs go out in stamp order: a trigger at or before this one's stamp is answered now or never.
            let stamp = out.cloud.stamp;
            match self.trigger_arrivals.iter().find(|(t, _)| *t == stamp) {
                Some(&(_, arrived)) => answered.push(arrived.elapsed().as_secs_f64() * 1e3),
                None => lags.extend(now.map(|now| (now.as_nanos() - stamp.as_nanos()) as f64 * 1e-6)),
            }
            self.trigger_arrivals.retain(|(t, _)| *t > stamp);
        }
        self.shared.update(|s| {
            s.publish_cpu += cpu;
            if received.is_some() {
                s.last_publish = Some(took);
            }
            s.published += ok;
            s.publish_errors += failed;
            answered.iter().for_each(|&ms| s.trigger_latency.record(ms));
            lags.iter().for_each(|&ms| s.stamp_to_publish.record(ms));
            s.last_output_stamp = outputs.last().map(|o| o.cloud.stamp);
            if latency.is_some() {
                s.last_latency = latency;
                s.max_latency = s.max_latency.max(latency);
            }
            if last_error.is_some() {
                s.last_error = last_error;
            }
        });
    }

    fn report_engine(&self) {
        let (stats, window_len) = (self.engine.stats().clone(), self.engine.window_len());
        self.shared.update(|s| {
            s.engine = stats;
            s.window_len = window_len;
        });
    }
}

/// Starts the worker thread for one input. With `fixed_frame` (the `odom_frame` parameter) each sweep's sensor
/// pose in that frame comes from the `/tf` and `/tf_static` transforms it is sent ([`Event::Transforms`]).
pub fn spawn(
    shared: Arc<Shared>,
    engine: Upsampler,
    sink: Sink,
    on_error: ErrorLog,
    fixed_frame: Option<String>,
) -> JoinHandle<()> {
    spawn_lanes(vec![Lane { shared, engine, sink }], on_error, fixed_frame, None)
}

/// Starts the worker thread serving every lane in turn; the lanes must share one [`Doorbell`]
/// ([`Shared::with_doorbell`]). Transforms may come on any lane: one buffer places every lane's sweeps.
/// `clock` (the node's) dates each scheduled sweep's publication against its stamp (`stamp_to_publish`).
pub fn spawn_lanes(
    lanes: Vec<Lane>,
    mut on_error: ErrorLog,
    fixed_frame: Option<String>,
    clock: Option<Arc<NodeClock>>,
) -> JoinHandle<()> {
    std::thread::Builder::new()
        .name("upsampler-worker".into())
        .spawn(move || {
            // Marks every lane stopped however the thread ends, a panic included (diagnostics then say ERROR).
            struct Stopped(Vec<Arc<Shared>>);
            impl Drop for Stopped {
                fn drop(&mut self) {
                    for shared in &self.0 {
                        if let Ok(mut status) = shared.status.lock() {
                            status.stopped = true;
                        }
                    }
                }
            }
            let _stopped = Stopped(lanes.iter().map(|l| l.shared.clone()).collect());
            let Some(bell) = lanes.first().map(|l| l.shared.bell.clone()) else { return };
            let mut tf = fixed_frame.map(|fixed_frame| TfPoses { fixed_frame, buffer: TfBuffer::new() });
            let mut lanes: Vec<Served> = lanes
                .into_iter()
                .map(|l| Served {
                    shared: l.shared,
                    engine: l.engine,
                    sink: l.sink,
                    newest_received: None,
                    awaiting: VecDeque::new(),
                    awaiting_triggers: VecDeque::new(),
                    sensor_frame: None,
                    trigger_arrivals: VecDeque::new(),
                    clock: clock.clone(),
                })
                .collect();
            'serve: loop {
                for lane in lanes.iter_mut() {
                    let Some(events) = lane.shared.drain() else { break 'serve };
                    for event in events {
                        lane.handle(event, &mut tf);
                    }
                }
                for lane in lanes.iter_mut() {
                    lane.resolve_poses(&tf);
                }
                // Every lane with a window waiting gets its fit, side by side.
                let mut due: Vec<&mut Served> = lanes.iter_mut().filter(|l| l.engine.has_pending()).collect();
                let fitted = !due.is_empty();
                if fitted {
                    let cpu_start = process_cpu();
                    let results: Vec<_> = due.par_iter_mut().map(|lane| lane.run()).collect();
                    let cpu = process_cpu().saturating_sub(cpu_start);
                    let wall: Duration = results.iter().map(|(_, took)| *took).sum();
                    if due.iter().any(|lane| lane.shared.is_shutdown()) {
                        break; // abandon: nothing half-made goes out
                    }
                    for (lane, (result, took)) in due.into_iter().zip(results) {
                        let share = if wall.is_zero() { 0.0 } else { took.as_secs_f64() / wall.as_secs_f64() };
                        lane.shared.update(|s| s.engine_cpu += cpu.mul_f64(share));
                        lane.settle(result, &mut on_error);
                    }
                }
                // Reported before any wait, so diagnostics see every accepted sweep at once.
                for lane in &lanes {
                    lane.report_engine();
                }
                if !fitted {
                    bell.wait();
                }
            }
        })
        .expect("spawn the worker thread")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn recent_latencies_keep_the_last_ones_and_their_median() {
        let mut l = RecentLatencies::default();
        assert_eq!((l.median(), l.max()), (None, None));
        for ms in [-20.0, 5.0, 40.0] {
            l.record(ms);
        }
        assert_eq!((l.median(), l.max(), l.count), (Some(5.0), Some(40.0), 3));
        for _ in 0..LATENCIES_KEPT {
            l.record(1.0);
        }
        assert_eq!((l.recent_ms.len(), l.count, l.max()), (LATENCIES_KEPT, 3 + LATENCIES_KEPT as u64, Some(1.0)));
    }
    use crate::model::ModelKind;
    use crate::pipeline::{ModelConfig, OutputConfig, OutputKind, UpsamplerConfig};

    fn sweep(i: i64) -> Event {
        let cloud = Cloud::from_xyz("l", Time::from_nanos(i * 100_000_000), vec![[i as f32, 0.0, 0.0]]);
        Event::Sweep { cloud, received: Instant::now() }
    }

    fn engine() -> Upsampler {
        Upsampler::new(UpsamplerConfig {
            model: ModelConfig { kind: ModelKind::Nearest, ..Default::default() },
            output: OutputConfig { publish_originals: true, fill_edges: false },
            ..Default::default()
        })
    }

    type Collected = Arc<Mutex<Vec<(Time, OutputKind)>>>;

    fn collecting() -> (Collected, Sink) {
        let got = Collected::default();
        let g = got.clone();
        let sink: Sink = Box::new(move |o: &Output| {
            g.lock().unwrap().push((o.cloud.stamp, o.kind));
            Ok(())
        });
        (got, sink)
    }

    fn wait_for(shared: &Shared, pred: impl Fn(&WorkerStatus) -> bool) {
        let start = Instant::now();
        while !pred(&shared.status()) {
            assert!(start.elapsed() < Duration::from_secs(10), "worker did not get there: {:?}", shared.status());
            std::thread::sleep(Duration::from_millis(5));
        }
    }

    #[test]
    fn a_backlog_is_drained_and_only_the_newest_window_is_fitted() {
        let shared = Shared::new(100, 300);
        for i in 0..10 {
            shared.push(sweep(i));
        }
        let (got, sink) = collecting();
        let handle = spawn(shared.clone(), engine(), sink, Box::new(|_| {}), None);
        wait_for(&shared, |s| s.engine.sweeps_in == 10 && !s.fitting);
        shared.shutdown();
        handle.join().unwrap();
        let status = shared.status();
        assert_eq!(status.engine.windows_fitted, 1);
        assert_eq!(status.engine.windows_skipped, 6);
        let got = got.lock().unwrap();
        assert!(got.windows(2).all(|w| w[0].0 < w[1].0), "strictly increasing");
        assert_eq!(got.iter().filter(|o| o.1 == OutputKind::Synthetic).count(), 1);
        assert!(status.last_latency.is_some());
    }

    #[test]
    fn a_full_queue_drops_its_oldest_sweep_but_keeps_control_events() {
        let shared = Shared::new(3, 300);
        shared.push(Event::PublishOriginals(false));
        for i in 0..5 {
            shared.push(sweep(i));
        }
        assert_eq!(shared.queue_depth(), 3);
        assert_eq!(shared.status().queue_dropped, 2);
        let events = shared.drain().unwrap();
        assert!(matches!(events[0], Event::PublishOriginals(false)));
        assert!(matches!(&events[1], Event::Sweep { cloud, .. } if cloud.stamp == Time::from_nanos(200_000_000)));
        shared.shutdown();
        assert!(shared.drain().is_none());
    }

    #[test]
    fn live_schedule_changes_apply_to_the_next_window() {
        let shared = Shared::new(100, 300);
        let (got, sink) = collecting();
        let handle = spawn(shared.clone(), engine(), sink, Box::new(|_| {}), None);
        for i in 0..5 {
            shared.push(sweep(i));
            wait_for(&shared, |s| s.engine.sweeps_in == i as u64 + 1 && !s.fitting);
        }
        shared.push(Event::Schedule(Schedule::Factor(4)));
        shared.push(sweep(5));
        wait_for(&shared, |s| s.engine.sweeps_in == 6 && !s.fitting);
        shared.shutdown();
        handle.join().unwrap();
        let synthetic: Vec<i64> = got
            .lock()
            .unwrap()
            .iter()
            .filter(|o| o.1 == OutputKind::Synthetic)
            .map(|o| o.0.as_nanos() / 1_000_000)
            .collect();
        // Factor 2 in (100, 200) and (200, 300); factor 4 in (300, 400).
        assert_eq!(synthetic, vec![150, 250, 325, 350, 375]);
    }

    /// Forecast at a camera's trigger with the sensor's poses from `/tf`: the trigger stamp is looked up in the
    /// buffer like a sweep's, and the forecast sweep is the newest one moved to where `/tf` puts the sensor at the
    /// trigger (0.9 m along x), not where the window's motion continued would (0.65 m). Rigid ego-motion with
    /// every assembly step off, so the sweep shows exactly that motion.
    #[test]
    fn a_forecast_trigger_takes_the_sensor_pose_tf_gives_at_its_stamp() {
        let mut config = engine().config().clone();
        config.model.kind = ModelKind::Rigid;
        let assembly = &mut config.model.settings.assembly;
        (assembly.render.enabled, assembly.ground_rays.enabled, assembly.blend.enabled) = (false, false, false);
        (config.window.interval, config.schedule) = (crate::pipeline::Interval::Forecast, Schedule::Trigger);
        config.output.publish_originals = false;
        let shared = Shared::new(100, 300);
        let got = Arc::new(Mutex::new(Vec::new()));
        let g = got.clone();
        let sink: Sink = Box::new(move |o: &Output| {
            g.lock().unwrap().push((o.cloud.stamp, o.cloud.xyz.clone()));
            Ok(())
        });
        let odom = Some("odom".to_string());
        let handle = spawn(shared.clone(), Upsampler::new(config), sink, Box::new(|_| {}), odom);
        let at = |ms: i64| Time::from_nanos(ms * 1_000_000);
        let pose = |ms: i64, x: f64| Transform {
            parent: "odom".into(),
            child: "l".into(),
            stamp: at(ms),
            pose: nalgebra::Isometry3::translation(x, 0.0, 0.0),
        };
        // The sensor at 0.2 m per sweep, and at 0.9 m (it sped up) 50 ms after the newest sweep.
        let transforms = vec![pose(0, 0.0), pose(100, 0.2), pose(200, 0.4), pose(300, 0.6), pose(350, 0.9)];
        shared.push(Event::Transforms { transforms, fixed: false });
        let scene: Vec<[f32; 3]> = (0..20).map(|i| [5.0 + i as f32, (i % 3) as f32, 0.5]).collect();
        for i in 0..4 {
            let cloud = Cloud::from_xyz("l", at(i * 100), scene.clone());
            shared.push(Event::Sweep { cloud, received: Instant::now() });
        }
        wait_for(&shared, |s| s.engine.windows_fitted == 1 && !s.fitting);
        shared.push(Event::Trigger { stamp: at(350), received: Instant::now() });
        wait_for(&shared, |s| s.engine.synthetic_out == 1);
        shared.shutdown();
        handle.join().unwrap();
        let status = shared.status();
        assert_eq!(status.engine.forecasts_with_poses, 1);
        // Two jobs, one window: the trigger was answered in a round of its own, from the window fitted before.
        assert_eq!((status.jobs, status.engine.fits_started, status.engine.windows_fitted), (2, 1, 1));
        let got = got.lock().unwrap();
        assert_eq!(got.len(), 1);
        assert_eq!(got[0].0, at(350));
        // The newest sweep's points, seen from 0.3 m further on.
        for (p, s) in got[0].1.iter().zip(&scene) {
            assert!((p[0] - (s[0] - 0.3)).abs() < 1e-4 && (p[1] - s[1]).abs() < 1e-4, "{p:?} from {s:?}");
        }
    }

    /// Copy-nearest, 20 ms per fit: slower than the sweeps come.
    struct SlowFit(Box<dyn crate::model::SceneModel>);

    impl crate::model::SceneModel for SlowFit {
        fn name(&self) -> &'static str {
            "slow"
        }
        fn fit(
            &mut self,
            window: &[std::sync::Arc<Cloud>],
        ) -> Result<crate::model::FitReport, crate::model::ModelError> {
            std::thread::sleep(Duration::from_millis(20));
            self.0.fit(window)
        }
        fn predict(&mut self, stamp: Time) -> Result<Cloud, crate::model::ModelError> {
            self.0.predict(stamp)
        }
        fn reset(&mut self) {
            self.0.reset()
        }
    }

    #[test]
    fn lanes_take_turns_when_fits_cannot_keep_up() {
        let bell = Arc::new(Doorbell::default());
        let lanes: Vec<(Arc<Shared>, Collected, Lane)> = (0..2)
            .map(|_| {
                let shared = Shared::with_doorbell(100, 300, bell.clone());
                let (got, sink) = collecting();
                let model = Box::new(SlowFit(crate::model::ModelSettings::default().build(ModelKind::Nearest)));
                let engine = Upsampler::with_model(engine().config().clone(), model);
                (shared.clone(), got, Lane { shared, engine, sink })
            })
            .collect();
        let shared: Vec<Arc<Shared>> = lanes.iter().map(|l| l.0.clone()).collect();
        let handle = spawn_lanes(lanes.into_iter().map(|l| l.2).collect(), Box::new(|_| {}), None, None);
        // Both inputs send a sweep every 5 ms, four times faster than one fit (on a loaded machine perhaps not: then
        // every window is fitted, and the counts agree all the same).
        for i in 0..60 {
            for s in &shared {
                s.push(sweep(i));
            }
            std::thread::sleep(Duration::from_millis(5));
        }
        for s in &shared {
            wait_for(s, |st| st.engine.sweeps_in == 60 && !st.fitting);
        }
        shared[0].shutdown();
        handle.join().unwrap();
        let fitted: Vec<u64> = shared.iter().map(|s| s.status().engine.windows_fitted).collect();
        assert!(fitted.iter().all(|&f| f >= 3), "both inputs fitted: {fitted:?}");
        // Whenever both had a window waiting, both were fitted.
        assert!(fitted[0].abs_diff(fitted[1]) <= 2, "fits shared fairly: {fitted:?}");
        for s in &shared {
            let status = s.status();
            assert_eq!(status.jobs, status.engine.windows_fitted + status.engine.fits_failed);
            assert_eq!(status.jobs, status.engine.fits_started);
            assert!(status.engine_cpu > Duration::ZERO && status.publish_cpu > Duration::ZERO, "{status:?}");
        }
    }
}
