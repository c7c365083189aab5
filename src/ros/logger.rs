//! The node's log: every line to `tracing` and `/rosout` (below `--log-level` dropped), and a rate limit for
//! messages that can repeat at the input's rate.

use std::sync::Arc;
use std::time::{Duration, Instant};

use anyhow::bail;
use ros2_client::log::{Log, LogLevel};
use ros2_client::rosout::{NodeLoggingHandle, RosoutRaw};

use super::clock::NodeClock;

/// Logs to tracing and `/rosout`, below a minimum level dropped.
#[derive(Clone)]
pub struct Logger {
    handle: Arc<Option<NodeLoggingHandle>>,
    name: String,
    min: u8,
    clock: Arc<NodeClock>,
}

impl Logger {
    /// A logger named `name` (`ns.node`); `handle` is the node's `/rosout` writer, `None` with rosout off.
    pub fn new(handle: Option<NodeLoggingHandle>, name: String, min: u8, clock: Arc<NodeClock>) -> Self {
        Self { handle: Arc::new(handle), name, min, clock }
    }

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

/// The `/rosout` level below which `--log-level` drops messages.
pub fn log_level_floor(level: Option<&str>) -> anyhow::Result<u8> {
    Ok(match level.map(str::to_ascii_lowercase).as_deref() {
        None | Some("info") => 20,
        Some("debug") => 10,
        Some("warn") | Some("warning") => 30,
        Some("error") => 40,
        Some("fatal") => 50,
        Some(other) => bail!("--log-level: '{other}' is not debug, info, warn, error or fatal"),
    })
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
    fn log_levels_by_name() {
        assert_eq!(log_level_floor(None).unwrap(), 20);
        assert_eq!(log_level_floor(Some("WARN")).unwrap(), 30);
        assert!(log_level_floor(Some("loud")).is_err());
    }
}
