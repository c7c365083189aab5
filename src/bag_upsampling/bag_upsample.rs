//! `bag`: a recording in, the same recording out with the upsampled sweeps added — every message of the input
//! copied unchanged (raw bytes, log times, topic types, schemas and QoS), and the engine's synthetic sweeps on
//! one more topic, in the input cloud's layout and frame, logged at their header stamps.
//!
//! The input is read once in log-time order (twice for the trigger topic, whose stamps are all read first so
//! that no trigger is late). Synthetic sweeps leave the engine somewhat after the real sweeps around them, so
//! messages wait in a [`ReorderBuffer`] until the engine can no longer produce anything earlier, and the
//! output is written in log-time order. The bag is written at `OUT.partial` and renamed to `OUT` only when it is
//! complete. A broken input (a corrupt chunk, a malformed cloud) stops the run with an error naming the topic,
//! time or offset; what was written up to there is finished as a valid bag, but stays at `OUT.partial`.
//! Where the recording's `/tf` gives the sensor frame's pose at a sweep, it goes into the engine with the sweep
//! (ego-motion from `/tf` instead of registration for windows whose four sweeps all have one).

use std::collections::VecDeque;
use std::time::{Duration, Instant};

use anyhow::Context;

use super::options::{resolve_config, BagUpsampleOptions, ResolvedConfig};
use super::output_path::{complete_output, partial_path, prepare_output};
use super::reorder::{Pending, ReorderBuffer};
use super::report::{median_ms, BagUpsampleReport, Progress};
use super::trigger::trigger_stamps;
use crate::bag::{cdr, sensor_poses, BagMessage, BagReader, BagWriter};
use crate::cloud::{decode, encode};
use crate::model::ModelError;
use crate::pipeline::pose_history::pose_near;
use crate::pipeline::{Output, OutputKind, Schedule, Upsampler};

/// The message type `bag` upsamples.
pub const POINT_CLOUD2: &str = "sensor_msgs/msg/PointCloud2";

/// Runs `bag`. `progress` is called after every input sweep.
pub fn upsample_bag(
    options: &BagUpsampleOptions,
    mut progress: impl FnMut(Progress),
) -> anyhow::Result<BagUpsampleReport> {
    let start = Instant::now();
    let resolved = resolve_config(options)?;
    for note in &resolved.overridden {
        tracing::info!("params file: ignoring {note}");
    }
    let reader = BagReader::open(&options.input)?;
    let cloud_topic = reader.topic(&options.topic).cloned().ok_or_else(|| {
        let names: Vec<&str> = reader.topics().iter().map(|t| t.name.as_str()).collect();
        anyhow::anyhow!("{}: no topic {} (topics: {})", options.input.display(), options.topic, names.join(", "))
    })?;
    anyhow::ensure!(
        cloud_topic.type_name == POINT_CLOUD2,
        "{}: topic {} is {}, not {POINT_CLOUD2}",
        options.input.display(),
        options.topic,
        cloud_topic.type_name
    );
    let output_topic = options.output_topic();
    anyhow::ensure!(
        reader.topic(&output_topic).is_none(),
        "{}: has a topic {output_topic} already; choose another --output-topic",
        options.input.display()
    );
    let triggers = match &resolved.trigger_topic {
        Some(topic) => {
            anyhow::ensure!(reader.topic(topic).is_some(), "{}: no trigger topic {topic}", options.input.display());
            trigger_stamps(&reader, topic).with_context(|| format!("reading the trigger topic {topic}"))?
        }
        None => Vec::new(),
    };

    prepare_output(&options.output, &options.input, options.force)?;
    let stem = options.output.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_else(|| "bag".into());
    let partial = partial_path(&options.output);
    let mut writer = BagWriter::create_named(&partial, &stem, options.storage.unwrap_or(reader.storage()))?;
    for topic in reader.topics() {
        writer.add_topic_like(topic)?;
    }
    let mut synthetic_topic = cloud_topic.clone();
    synthetic_topic.name = output_topic.clone();
    writer.add_topic_like(&synthetic_topic)?;

    let engine = Upsampler::new(resolved.engine.clone());
    let trigger_count = triggers.len() as u64;
    let mut sorted_triggers = triggers;
    sorted_triggers.sort_unstable();
    let mut run = Run {
        writer,
        buffer: ReorderBuffer::new(),
        engine,
        cloud_topic: options.topic.clone(),
        output_topic,
        since_reset: Vec::new(),
        fitted_at_reset: 0,
        fit_times: Vec::new(),
        messages_copied: 0,
        messages_written: 0,
        synthetic_stamps_ns: Vec::new(),
        last_read: None,
        sweeps_total: cloud_topic.message_count,
        poses: None,
        triggers: sorted_triggers.into(),
    };
    match run.copy_and_upsample(&reader, &mut progress) {
        Ok(()) => {
            let report = run.report(options, &resolved, trigger_count, start.elapsed());
            run.writer.finish()?;
            complete_output(&options.output)?;
            Ok(report)
        }
        Err(error) => {
            let written = run.flush_all().map(|()| run.messages_written);
            let finished = run.writer.finish();
            let place = match &run.last_read {
                Some((topic, t)) => format!("after the message at {t} ns on {topic}"),
                None => "before the first message".to_string(),
            };
            let outcome = match (written, finished) {
                (Ok(n), Ok(dir)) => format!(
                    "no output at {}: {} holds the {n} messages written before it, as a valid but partial bag",
                    options.output.display(),
                    dir.display()
                ),
                (Err(e), _) => format!("and writing the output failed too: {e}"),
                (_, Err(e)) => format!("and finishing the output failed too: {e}"),
            };
            Err(error.context(format!("{}: the input broke {place}; {outcome}", options.input.display())))
        }
    }
}

/// The state of one run.
struct Run {
    writer: BagWriter,
    buffer: ReorderBuffer,
    engine: Upsampler,
    cloud_topic: String,
    output_topic: String,
    /// Stamps (ns) of the sweeps the window admitted since its last reset.
    since_reset: Vec<i64>,
    /// `windows_fitted` when the window last reset.
    fitted_at_reset: u64,
    fit_times: Vec<Duration>,
    messages_copied: u64,
    messages_written: u64,
    synthetic_stamps_ns: Vec<i64>,
    /// Topic and log time of the last message read.
    last_read: Option<(String, u64)>,
    sweeps_total: u64,
    /// The sensor's poses from the recording's `/tf` (read at the first sweep, once its frame is known).
    poses: Option<Vec<(crate::cloud::Time, nalgebra::Isometry3<f64>)>>,
    /// The trigger topic's stamps not yet given to the engine, in increasing order. Each goes in just before
    /// the first sweep later than it, as a live node would see it, so the engine's trigger queue stays short.
    triggers: VecDeque<crate::cloud::Time>,
}

impl Run {
    fn copy_and_upsample(&mut self, reader: &BagReader, progress: &mut impl FnMut(Progress)) -> anyhow::Result<()> {
        for message in reader.all_messages()? {
            let message = message?;
            self.last_read = Some((message.topic.to_string(), message.log_time_ns));
            if *message.topic == *self.cloud_topic {
                self.push_sweep(reader, &message)?;
                let stats = self.engine.stats();
                progress(Progress {
                    sweeps_done: stats.sweeps_in,
                    sweeps_total: self.sweeps_total.max(stats.sweeps_in),
                    synthetic_out: stats.synthetic_out,
                });
            } else {
                self.buffer.push(&message.topic, message.log_time_ns, message.data);
                self.messages_copied += 1;
            }
            self.flush_to_watermark()?;
        }
        while let Some(t) = self.triggers.pop_front() {
            self.engine.accept_trigger(t);
        }
        let outputs = self.engine.finish();
        self.take_outputs(outputs)?;
        self.flush_all()
    }

    /// Copies a sweep, and feeds it to the engine.
    fn push_sweep(&mut self, reader: &BagReader, message: &BagMessage) -> anyhow::Result<()> {
        let (cloud, _report) = decode(&message.point_cloud2()?).map_err(|e| {
            anyhow::anyhow!(
                "topic {}, message at {} ns: malformed PointCloud2: {e}",
                message.topic,
                message.log_time_ns
            )
        })?;
        self.buffer.push(&message.topic, message.log_time_ns, message.data.clone());
        self.messages_copied += 1;
        let stamp = cloud.stamp.as_nanos();
        // The sensor's pose from the recording's /tf, where it has one at this sweep (ego-motion from it).
        if self.poses.is_none() {
            self.poses = Some(sensor_poses(reader, &cloud.frame_id).context("reading /tf")?);
        }
        if let Some((t, pose)) = pose_near(self.poses.as_deref().unwrap_or_default(), cloud.stamp) {
            self.engine.accept_pose(t, pose);
        }
        while let Some(t) = self.triggers.front().copied().filter(|&t| t < cloud.stamp) {
            self.triggers.pop_front();
            self.engine.accept_trigger(t);
        }
        let before = self.engine.stats().clone();
        let outputs = self.engine.push_sweep(cloud);
        let after = self.engine.stats().clone();
        if after.resets > before.resets {
            let jumped_back = self.since_reset.last().is_some_and(|&last| stamp < last);
            self.since_reset.clear();
            self.fitted_at_reset = before.windows_fitted;
            if jumped_back {
                // A new stream earlier than what is buffered: order cannot be kept across the jump.
                self.flush_all()?;
            }
        }
        let dropped = after.duplicates + after.out_of_order + after.empty;
        if dropped == before.duplicates + before.out_of_order + before.empty {
            self.since_reset.push(stamp);
        }
        if after.windows_fitted > before.windows_fitted {
            self.fit_times.extend(after.last_fit);
        }
        self.take_outputs(outputs)
    }

    /// Puts the engine's synthetic sweeps in the buffer; a failed fit is reported and the run goes on.
    fn take_outputs(&mut self, outputs: Result<Vec<Output>, ModelError>) -> anyhow::Result<()> {
        let outputs = match outputs {
            Ok(outputs) => outputs,
            Err(e) => {
                tracing::warn!("a window could not be fitted; its interval stays empty: {e}");
                return Ok(());
            }
        };
        for output in outputs.into_iter().filter(|o| o.kind == OutputKind::Synthetic) {
            let stamp = output.cloud.stamp.as_nanos();
            self.synthetic_stamps_ns.push(stamp);
            let data = cdr::serialize(&encode(&output.cloud));
            self.buffer.push(&self.output_topic, stamp.max(0) as u64, data);
        }
        Ok(())
    }

    /// Everything the engine emits from now on lies after this stamp: the first sweep of the window before its
    /// first fit (the first window fills the leading intervals), else the window's second newest sweep.
    fn watermark_ns(&self) -> Option<u64> {
        let fitted = self.engine.stats().windows_fitted > self.fitted_at_reset;
        let stamp = if fitted {
            self.since_reset.iter().rev().nth(1).or(self.since_reset.last())
        } else {
            self.since_reset.first()
        };
        stamp.map(|&s| s.max(0) as u64)
    }

    fn flush_to_watermark(&mut self) -> anyhow::Result<()> {
        if let Some(watermark) = self.watermark_ns() {
            let ready = self.buffer.pop_until(watermark);
            self.write(ready)?;
        }
        Ok(())
    }

    fn flush_all(&mut self) -> anyhow::Result<()> {
        let ready = self.buffer.drain();
        self.write(ready)
    }

    fn write(&mut self, messages: Vec<Pending>) -> anyhow::Result<()> {
        for m in messages {
            self.writer.write(&m.topic, m.log_time_ns, &m.data)?;
            self.messages_written += 1;
        }
        Ok(())
    }

    fn report(
        &self,
        options: &BagUpsampleOptions,
        resolved: &ResolvedConfig,
        triggers: u64,
        wall: Duration,
    ) -> BagUpsampleReport {
        let stats = self.engine.stats();
        let schedule = match resolved.engine.schedule {
            Schedule::Factor(k) => format!("factor {k}"),
            Schedule::RateHz(hz) => format!("{hz} Hz"),
            Schedule::Trigger => format!("triggered by {}", resolved.trigger_topic.as_deref().unwrap_or("?")),
        };
        BagUpsampleReport {
            input: options.input.clone(),
            output: options.output.clone(),
            topic: options.topic.clone(),
            output_topic: self.output_topic.clone(),
            model: self.engine.model_name().to_string(),
            schedule,
            messages_copied: self.messages_copied,
            sweeps_in: stats.sweeps_in,
            sweeps_out: self.synthetic_stamps_ns.len() as u64,
            sweeps_skipped: stats.duplicates + stats.out_of_order + stats.empty,
            windows_fitted: stats.windows_fitted,
            fits_failed: stats.fits_failed,
            triggers,
            // Every trigger that produced no sweep: before the first interval, after the last, outside the span
            // from the sweeps, or dropped from a full queue.
            triggers_dropped: stats.triggers_dropped + stats.triggers_out_of_span + stats.triggers_overflow,
            fit_ms_median: median_ms(&self.fit_times),
            wall_s: wall.as_secs_f64(),
            synthetic_stamps_ns: self.synthetic_stamps_ns.clone(),
        }
    }
}
