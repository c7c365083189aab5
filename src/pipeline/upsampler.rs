//! `Upsampler`: the one engine behind the node, `bag`, `demo` and `bench`. Sweeps (and trigger stamps) go in;
//! the sweeps to publish come out, in strictly increasing stamp order.
//!
//! Work is split in two so the node can keep fitting off its receive path: [`Upsampler::accept`] is cheap (it
//! admits the sweep to the window and, when a window is complete, queues a fit job, replacing — and counting as
//! skipped — a job that was never run), and [`Upsampler::run_pending`] fits the queued job and predicts its
//! sweeps. [`Upsampler::push_sweep`] does both, for offline use.
//!
//! A job for the window s0…s3 fills one interval (a, b) — (s1, s2) in `middle` mode, (s2, s3) in `latest` — and
//! releases the real sweeps up to b when `publish_originals` is set, so each real sweep follows the synthetic
//! sweeps before it. Offline (`fill_edges`), the first window also fills the intervals before its own and
//! [`Upsampler::finish`] fills the ones after the last window, so every interval of a recording is filled.
//!
//! In `forecast` mode a job fills (s3, s3 + horizon] instead: the sweeps after the newest one, from its window
//! (no edges are filled). A trigger stamp inside that span that arrives after the job has run is answered at once
//! from the fitted window ([`Upsampler::has_pending`] says so, [`Upsampler::run_pending`] answers it, before a
//! newer window waiting to be fitted), not when the next sweep arrives.

use std::collections::VecDeque;
use std::sync::Arc;
use std::time::Duration;

use super::config::UpsamplerConfig;
use super::pose_history::PoseHistory;
use super::schedule::Schedule;
use super::window::{Admission, Interval, SweepWindow};
use crate::cloud::{Cloud, Time};
use crate::model::{ModelError, MotionAhead, SceneModel, FORECAST_REACH};

/// Poses (`accept_pose`) kept for the windows to come.
pub const KEPT_POSES: usize = 64;
/// The default forecast horizon's allowance beyond one input period, as a share of it (sweeps jitter).
pub const FORECAST_SLACK: f64 = 0.25;

/// Is an output sweep real or synthesised?
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum OutputKind {
    Original,
    Synthetic,
}

/// A sweep to publish (a real one is shared with the window that still holds it).
#[derive(Debug, Clone, PartialEq)]
pub struct Output {
    pub cloud: Arc<Cloud>,
    pub kind: OutputKind,
}

/// Counters for diagnostics and summaries.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct UpsamplerStats {
    pub sweeps_in: u64,
    pub duplicates: u64,
    pub out_of_order: u64,
    pub empty: u64,
    pub resets: u64,
    pub windows_fitted: u64,
    /// Windows fitted with the sensor poses given by `accept_pose` (`/tf`) rather than registered.
    pub windows_with_poses: u64,
    /// Forecast sweeps whose sensor pose at their stamp came from `accept_pose` (`/tf`), not the window's motion.
    pub forecasts_with_poses: u64,
    /// Complete windows replaced by a newer one before they could be fitted.
    pub windows_skipped: u64,
    pub fits_failed: u64,
    /// Windows whose fit began, once each however it ended (fitted, failed, or panicked while fitting or
    /// predicting): what the engine's CPU per window is shared by.
    pub fits_started: u64,
    pub synthetic_out: u64,
    pub originals_out: u64,
    /// Triggers older than any interval still to be filled, or left after the last one at `finish`.
    pub triggers_dropped: u64,
    /// Triggers dropped, oldest first, because the queue held `triggers.queue_depth` already.
    pub triggers_overflow: u64,
    /// Triggers refused because their stamp lay more than `triggers.span_s` from the newest sweep.
    pub triggers_out_of_span: u64,
    /// Outputs dropped because they would not have increased the output stamp.
    pub outputs_dropped: u64,
    pub last_fit: Option<Duration>,
    pub last_loss: Option<f32>,
    /// Wall time of the last synthetic sweep's prediction (the model's `predict`, full resolution).
    pub last_predict: Option<Duration>,
}

/// A complete window waiting to be fitted, and the intervals it fills.
#[derive(Debug, Clone)]
struct Job {
    window: Vec<Arc<Cloud>>,
    /// Intervals (a, b) to fill, in time order.
    intervals: Vec<(Time, Time)>,
}

/// The engine.
pub struct Upsampler {
    config: UpsamplerConfig,
    window: SweepWindow,
    model: Box<dyn SceneModel>,
    /// Stamps of the window the model was last fitted to (for `finish`).
    fitted: Option<Vec<Time>>,
    pending: Option<Job>,
    /// Outputs made but not yet returned: a job puts its sweeps here as it makes them, and a call returns them.
    /// When a job fails or panics half-way (its error is the return value), what it made and the real sweeps it
    /// releases stay here and go out first with the next call's outputs — a failure loses no sweep.
    ready: Vec<Output>,
    /// Real sweeps not yet released, oldest first.
    originals: VecDeque<Arc<Cloud>>,
    /// Trigger stamps not yet served, in increasing order.
    triggers: VecDeque<Time>,
    /// Sensor poses in a fixed frame (`/tf`), in stamp order, at most [`KEPT_POSES`].
    poses: PoseHistory,
    /// Whether a window has been fitted since the last reset (the first one fills the leading intervals).
    started: bool,
    last_output: Option<Time>,
    stats: UpsamplerStats,
}

impl Upsampler {
    pub fn new(config: UpsamplerConfig) -> Self {
        let model = config.model.settings.build(config.model.kind);
        Self::with_model(config, model)
    }

    /// An engine around a model built elsewhere.
    pub fn with_model(config: UpsamplerConfig, model: Box<dyn SceneModel>) -> Self {
        Self {
            window: SweepWindow::new(config.window),
            config,
            model,
            fitted: None,
            pending: None,
            ready: Vec::new(),
            originals: VecDeque::new(),
            triggers: VecDeque::new(),
            poses: PoseHistory::new(KEPT_POSES),
            started: false,
            last_output: None,
            stats: UpsamplerStats::default(),
        }
    }

    pub fn config(&self) -> &UpsamplerConfig {
        &self.config
    }

    pub fn stats(&self) -> &UpsamplerStats {
        &self.stats
    }

    pub fn model_name(&self) -> &'static str {
        self.model.name()
    }

    /// Sweeps currently in the window.
    pub fn window_len(&self) -> usize {
        self.window.len()
    }

    /// Is there work for [`Self::run_pending`]: a window to fit, or (forecast) a trigger the fitted window
    /// can answer now?
    pub fn has_pending(&self) -> bool {
        self.pending.is_some() || self.answerable_trigger()
    }

    /// Forecast: the span (newest sweep, end of the horizon] of the fitted window.
    fn forecast_span(&self) -> Option<(Time, Time)> {
        if self.config.window.interval != Interval::Forecast {
            return None;
        }
        let s = self.fitted.as_ref()?;
        let (newest, before) = (s[s.len() - 1], s[s.len() - 2]);
        Some((newest, self.horizon_end(before, newest)))
    }

    /// The end of the forecast horizon after `newest` (`before` is the sweep before it). By default one input
    /// period and [`FORECAST_SLACK`] of one more: a sweep a little late is still forecast. Never beyond what a
    /// model reaches ([`FORECAST_REACH`] periods).
    fn horizon_end(&self, before: Time, newest: Time) -> Time {
        let horizon_s = self.config.window.forecast_horizon_s;
        let period = (newest.as_nanos() - before.as_nanos()) as f64;
        let horizon = if horizon_s > 0.0 { horizon_s * 1e9 } else { period * (1.0 + FORECAST_SLACK) };
        Time::from_nanos(newest.as_nanos() + horizon.min(period * FORECAST_REACH) as i64)
    }

    /// Forecast with a trigger schedule: is the oldest queued trigger inside the fitted window's span?
    fn answerable_trigger(&self) -> bool {
        if self.config.schedule != Schedule::Trigger {
            return false;
        }
        match (self.forecast_span(), self.triggers.front()) {
            (Some((_, end)), Some(&t)) => t <= end,
            _ => false,
        }
    }

    /// Changes the schedule from the next job on (a runtime parameter change).
    pub fn set_schedule(&mut self, schedule: Schedule) {
        self.config.schedule = schedule;
    }

    /// Turns republishing of the real sweeps on or off from now on.
    pub fn set_publish_originals(&mut self, on: bool) {
        self.config.output.publish_originals = on;
        if !on {
            self.originals.clear();
        }
    }

    /// Admits a sweep. Returns the sweeps that can be published right away (real sweeps released by a reset or
    /// by a job that was skipped).
    pub fn accept(&mut self, sweep: Cloud) -> Vec<Output> {
        self.stats.sweeps_in += 1;
        let sweep = Arc::new(sweep);
        let admission = self.window.push(sweep.clone());
        match admission {
            Admission::Duplicate => self.stats.duplicates += 1,
            Admission::OutOfOrder => self.stats.out_of_order += 1,
            Admission::Empty => self.stats.empty += 1,
            Admission::ResetAfterGap | Admission::ResetAfterJumpBack => {
                self.stats.resets += 1;
                // Whatever the old stream had queued is released; a jump back starts a new output stream.
                if self.pending.take().is_some() {
                    self.stats.windows_skipped += 1;
                }
                self.release_all_originals();
                if admission == Admission::ResetAfterJumpBack {
                    self.last_output = None;
                    self.triggers.clear();
                }
                self.started = false;
                self.fitted = None;
                self.model.reset();
            }
            Admission::Accepted { .. } => {}
        }
        if matches!(admission, Admission::Accepted { .. } | Admission::ResetAfterGap | Admission::ResetAfterJumpBack) {
            if self.config.output.publish_originals {
                self.originals.push_back(sweep);
            }
            if self.window.is_full() {
                let job = self.job_for_window();
                if self.pending.replace(job).is_some() {
                    self.stats.windows_skipped += 1;
                }
            }
        }
        self.release_originals_up_to(self.unfillable_before());
        std::mem::take(&mut self.ready)
    }

    /// Records the sensor's pose in a fixed frame at `stamp` (from `/tf`). A window whose four sweeps all have a
    /// pose near their stamps ([`PoseHistory::near`]) is fitted with those poses instead of registering its
    /// sweeps (models that compensate ego-motion; others ignore them). A forecast at a stamp the poses reach
    /// moves the sensor as they say ([`Self::motion_ahead`]). At most [`KEPT_POSES`] are kept, as
    /// [`PoseHistory::insert`] keeps them.
    pub fn accept_pose(&mut self, stamp: Time, pose: nalgebra::Isometry3<f64>) {
        self.poses.insert(stamp, pose);
    }

    /// Forecast: the sensor's motion from the fitted window's newest sweep to `stamp`, where the recorded poses
    /// know both ends — one at the newest sweep, and one at `stamp` or two around it ([`PoseHistory::at`]).
    /// Never extrapolated, as a `/tf` lookup is not: beyond the newest pose the model continues the window's
    /// motion.
    fn motion_ahead(&self, stamp: Time) -> Option<MotionAhead> {
        let newest = *self.fitted.as_ref()?.last()?;
        if stamp <= newest {
            return None;
        }
        let at_newest = self.poses.near(newest)?;
        let at_stamp = self.poses.at(stamp)?;
        Some(MotionAhead { stamp, from_newest: at_newest.inverse() * at_stamp })
    }

    /// The recorded poses at the window's stamps, if every one has a pose.
    fn window_poses(&self, window: &[Arc<Cloud>]) -> Option<[nalgebra::Isometry3<f64>; crate::model::WINDOW_LEN]> {
        if self.poses.is_empty() || window.len() != crate::model::WINDOW_LEN {
            return None;
        }
        let found: Vec<_> = window.iter().filter_map(|c| self.poses.near(c.stamp)).collect();
        (found.len() == window.len()).then(|| std::array::from_fn(|i| found[i]))
    }

    /// Queues a trigger stamp (trigger mode): a synthetic sweep at that stamp is produced by the job whose
    /// interval contains it. A stamp at or before the last output is late (`triggers_dropped`); one further than
    /// `triggers.span_s` from the newest sweep is refused (`triggers_out_of_span`); the queue keeps at most
    /// `triggers.queue_depth` stamps, dropping the oldest (`triggers_overflow`). Before the first sweep there is
    /// no reference for the span, and only the queue bounds what is kept.
    pub fn accept_trigger(&mut self, stamp: Time) {
        if self.last_output.is_some_and(|last| stamp <= last) {
            self.stats.triggers_dropped += 1;
            return;
        }
        if let Some(newest) = self.window.newest_stamp() {
            let span_ns = self.config.triggers.span_s * 1e9;
            if ((stamp.as_nanos() - newest.as_nanos()) as f64).abs() > span_ns {
                self.stats.triggers_out_of_span += 1;
                return;
            }
        }
        let at = self.triggers.partition_point(|&t| t < stamp);
        if self.triggers.get(at) == Some(&stamp) {
            return;
        }
        self.triggers.insert(at, stamp);
        while self.triggers.len() > self.config.triggers.queue_depth.max(1) {
            self.triggers.pop_front();
            self.stats.triggers_overflow += 1;
        }
    }

    /// Trigger stamps waiting for their interval.
    pub fn queued_triggers(&self) -> usize {
        self.triggers.len()
    }

    /// Fits the queued job, if any, and returns the sweeps it produces (with released real sweeps in order).
    ///
    /// A model that panics does not take the engine down: the panic is caught, counted as a failed fit
    /// ([`ModelError::Panicked`], with its message), the model is reset (its state may be half-updated), and the
    /// sweeps the job had made and the window's real sweeps go out with the next call's outputs (as after any
    /// failed fit or prediction); the next window is fitted afresh.
    pub fn run_pending(&mut self) -> Result<Vec<Output>, ModelError> {
        if self.answerable_trigger() {
            // Forecast: the fitted window answers what it can before a newer window is fitted — with a newer
            // window waiting, the triggers before its newest sweep (which it would only answer a fit later).
            let (a, mut b) = self.forecast_span().expect("answerable only in a fitted forecast");
            if let Some(job) = &self.pending {
                let newest = job.window.last().expect("a full window").stamp;
                b = b.min(Time::from_nanos(newest.as_nanos() - 1));
            }
            if b > a {
                let result = self.contained(|engine| engine.fill_interval(a, b));
                if result.is_err() || self.pending.is_none() {
                    return self.settle(result, a);
                }
            }
        }
        let Some(job) = self.pending.take() else { return Ok(std::mem::take(&mut self.ready)) };
        let end = job.intervals.last().map(|iv| iv.1).expect("a job fills at least one interval");
        let result = self.contained(|engine| engine.run_job(job));
        self.settle(result, end)
    }

    /// Runs `work` with a panic caught: a panic counts as a failed fit, resets the model, and becomes
    /// [`ModelError::Panicked`].
    fn contained(&mut self, work: impl FnOnce(&mut Self) -> Result<(), ModelError>) -> Result<(), ModelError> {
        std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| work(self))).unwrap_or_else(|payload| {
            self.stats.fits_failed += 1;
            self.fitted = None;
            self.model.reset();
            Err(ModelError::Panicked(panic_message(payload.as_ref())))
        })
    }

    /// The outputs of a job that ended with `result`: all of them on success; on failure the error, with the
    /// real sweeps up to `end` released to [`Self::ready`] for the next call.
    fn settle(&mut self, result: Result<(), ModelError>, end: Time) -> Result<Vec<Output>, ModelError> {
        match result {
            Ok(()) => Ok(std::mem::take(&mut self.ready)),
            Err(e) => {
                self.release_originals_up_to(Some(end));
                Err(e)
            }
        }
    }

    fn run_job(&mut self, job: Job) -> Result<(), ModelError> {
        self.stats.fits_started += 1;
        let poses = self.window_poses(&job.window);
        let posed = poses.is_some();
        self.model.set_window_poses(poses);
        let report = match self.model.fit(&job.window) {
            Ok(report) => report,
            Err(e) => {
                self.stats.fits_failed += 1;
                self.fitted = None;
                return Err(e);
            }
        };
        if posed {
            self.stats.windows_with_poses += 1;
        }
        self.stats.windows_fitted += 1;
        self.stats.last_fit = Some(report.wall);
        self.stats.last_loss = report.final_loss();
        self.started = true;
        self.fitted = Some(job.window.iter().map(|c| c.stamp).collect());
        for (a, b) in job.intervals {
            self.fill_interval(a, b)?;
        }
        Ok(())
    }

    /// `accept` then `run_pending`: the offline path. Triggers queued since the last sweep that the fitted
    /// window can answer (forecast) are answered first. On an error the sweep is still admitted, and what was
    /// made stays in [`Self::ready`] for the next call.
    pub fn push_sweep(&mut self, sweep: Cloud) -> Result<Vec<Output>, ModelError> {
        let answered = self.run_pending();
        let mut out = self.accept(sweep);
        let result = answered.and_then(|mut answered| {
            answered.append(&mut out);
            out = answered;
            self.run_pending()
        });
        match result {
            Ok(more) => {
                out.extend(more);
                Ok(out)
            }
            Err(e) => {
                out.append(&mut self.ready);
                self.ready = out;
                Err(e)
            }
        }
    }

    /// End of input: runs a queued job, fills the trailing intervals from the last window when `fill_edges` is
    /// set, and releases every real sweep still held. On an error (a panic included), what could be released
    /// stays in [`Self::ready`] and a further call returns it.
    pub fn finish(&mut self) -> Result<Vec<Output>, ModelError> {
        let mut out = self.run_pending()?;
        if self.config.output.fill_edges {
            if let Some(s) = self.fitted.clone() {
                let trailing: &[(Time, Time)] = match self.config.window.interval {
                    Interval::Middle => &[(s[2], s[3])],
                    Interval::Latest | Interval::Forecast => &[],
                };
                for &(a, b) in trailing {
                    let result = self.contained(|engine| engine.fill_interval(a, b));
                    out.extend(self.settle(result, b)?);
                }
            }
        }
        self.release_all_originals();
        out.extend(std::mem::take(&mut self.ready));
        // No interval is left to serve the triggers still queued (they lie after the last sweep).
        self.stats.triggers_dropped += self.triggers.len() as u64;
        self.triggers.clear();
        Ok(out)
    }

    /// The intervals the current full window fills.
    fn job_for_window(&self) -> Job {
        let window = self.window.sweeps();
        let s: Vec<Time> = window.iter().map(|c| c.stamp).collect();
        let mut intervals = Vec::new();
        let leading = self.config.output.fill_edges && !self.started;
        match self.config.window.interval {
            Interval::Middle => {
                if leading {
                    intervals.push((s[0], s[1]));
                }
                intervals.push((s[1], s[2]));
            }
            Interval::Latest => {
                if leading {
                    intervals.push((s[0], s[1]));
                    intervals.push((s[1], s[2]));
                }
                intervals.push((s[2], s[3]));
            }
            Interval::Forecast => intervals.push((s[3], self.horizon_end(s[2], s[3]))),
        }
        Job { window, intervals }
    }

    /// Real sweeps older than this can no longer be preceded by a synthetic sweep: before a window exists,
    /// everything before the interval the first window will fill.
    fn unfillable_before(&self) -> Option<Time> {
        if self.started || self.pending.is_some() || self.config.output.fill_edges {
            return None;
        }
        // Live, before the first fit: the first interval filled starts at the window's second (middle) or
        // third (latest) sweep, so sweeps before that can go out now.
        let first_filled = match self.config.window.interval {
            Interval::Middle => 1,
            Interval::Latest => 2,
            Interval::Forecast => 3,
        };
        self.window.stamp_at(first_filled).map(|t| Time::from_nanos(t.as_nanos() - 1))
    }

    /// Predicts the scheduled sweeps in (a, b) (trigger stamps in [a, b)) and releases real sweeps up to b, all
    /// into [`Self::ready`]. A forecast span (a the newest sweep, b the horizon's end) takes the trigger stamps
    /// in (s, b], s the sweep before the newest (those up to a the horizon of the window before missed), and the
    /// schedule's stamps after a up to the next real sweep's due stamp or b, whichever comes first: a factor or
    /// rate forecast never passes the real sweep to come.
    fn fill_interval(&mut self, a: Time, b: Time) -> Result<(), ModelError> {
        let forecast = self.config.window.interval == Interval::Forecast;
        // A forecast answers the triggers since the sweep before the newest: one beyond the last horizon (the
        // newest sweep came late) is answered from inside this window rather than lost.
        let since = match (&self.fitted, forecast) {
            (Some(s), true) => s[s.len() - 2],
            _ => a,
        };
        self.release_originals_up_to(Some(since));
        // The trigger stamps taken, as a half-open range [from, to): [a, b), or (since, b] in a forecast.
        let after = |t: Time| Time::from_nanos(t.as_nanos() + 1);
        let (from, to) = if forecast { (after(since), after(b)) } else { (a, b) };
        let stamps = match self.config.schedule {
            Schedule::Trigger => {
                while self.triggers.front().is_some_and(|&t| t < from) {
                    self.triggers.pop_front();
                    self.stats.triggers_dropped += 1;
                }
                let mut due = Vec::new();
                while let Some(&t) = self.triggers.front().filter(|&&t| t < to) {
                    due.push(t);
                    self.triggers.pop_front();
                }
                due
            }
            schedule if forecast => {
                let next_due = Time::from_nanos(2 * a.as_nanos() - since.as_nanos());
                let mut stamps = schedule.stamps_between(a, next_due);
                stamps.retain(|&t| t <= b);
                stamps
            }
            schedule => schedule.stamps_between(a, b),
        };
        let triggered = self.config.schedule == Schedule::Trigger;
        for (n, &stamp) in stamps.iter().enumerate() {
            // A real sweep at the very stamp goes first (and the synthetic one is dropped as not later).
            self.release_originals_up_to(Some(stamp));
            let start = std::time::Instant::now();
            let ahead = if forecast { self.motion_ahead(stamp) } else { None };
            let posed = self.model.set_motion_ahead(ahead);
            let cloud = self.model.predict(stamp).inspect_err(|_| {
                if triggered {
                    // The triggers of this call not answered now never will be.
                    self.stats.triggers_dropped += (stamps.len() - n) as u64;
                }
            })?;
            self.stats.last_predict = Some(start.elapsed());
            self.stats.forecasts_with_poses += u64::from(posed);
            self.emit(Arc::new(cloud), OutputKind::Synthetic);
        }
        self.release_originals_up_to(Some(b));
        Ok(())
    }

    /// Releases the real sweeps up to `limit` into [`Self::ready`].
    fn release_originals_up_to(&mut self, limit: Option<Time>) {
        let Some(limit) = limit else { return };
        while self.originals.front().is_some_and(|c| c.stamp <= limit) {
            let cloud = self.originals.pop_front().expect("checked");
            self.emit(cloud, OutputKind::Original);
        }
    }

    /// Releases every real sweep still held into [`Self::ready`].
    fn release_all_originals(&mut self) {
        while let Some(cloud) = self.originals.pop_front() {
            self.emit(cloud, OutputKind::Original);
        }
    }

    /// Emits a sweep into [`Self::ready`] if it keeps the output stamps strictly increasing.
    fn emit(&mut self, cloud: Arc<Cloud>, kind: OutputKind) {
        if self.last_output.is_some_and(|last| cloud.stamp <= last) {
            self.stats.outputs_dropped += 1;
            return;
        }
        self.last_output = Some(cloud.stamp);
        match kind {
            OutputKind::Original => self.stats.originals_out += 1,
            OutputKind::Synthetic => self.stats.synthetic_out += 1,
        }
        self.ready.push(Output { cloud, kind });
    }
}
/// The text a panic was raised with (`panic!("…")` gives a `&str` or a `String`).
fn panic_message(payload: &(dyn std::any::Any + Send)) -> String {
    payload
        .downcast_ref::<&str>()
        .map(|s| s.to_string())
        .or_else(|| payload.downcast_ref::<String>().cloned())
        .unwrap_or_else(|| "a panic without a message".to_string())
}
