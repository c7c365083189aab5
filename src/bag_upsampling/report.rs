//! What a `bag` run did: sweeps in and out, what was skipped, fit times, wall time — the final summary the
//! command prints, and the progress it reports on the way.

use std::fmt;
use std::path::PathBuf;
use std::time::Duration;

use serde::Serialize;

/// Progress of a run, after each input sweep.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Progress {
    pub sweeps_done: u64,
    pub sweeps_total: u64,
    pub synthetic_out: u64,
}

/// The summary of a finished run.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct BagUpsampleReport {
    pub input: PathBuf,
    pub output: PathBuf,
    pub topic: String,
    pub output_topic: String,
    pub model: String,
    pub schedule: String,
    /// Messages of the input copied unchanged (every topic).
    pub messages_copied: u64,
    pub sweeps_in: u64,
    /// Synthetic sweeps written to the output topic.
    pub sweeps_out: u64,
    /// Input sweeps the window did not take (duplicate stamps, stragglers, empty sweeps).
    pub sweeps_skipped: u64,
    pub windows_fitted: u64,
    pub fits_failed: u64,
    pub triggers: u64,
    /// Triggers outside every filled interval (before the first sweep, or after the last).
    pub triggers_dropped: u64,
    pub fit_ms_median: Option<f64>,
    pub wall_s: f64,
    /// Header stamps of the synthetic sweeps, in order (ns).
    #[serde(skip)]
    pub synthetic_stamps_ns: Vec<i64>,
}

/// The median of some durations, in milliseconds.
pub fn median_ms(durations: &[Duration]) -> Option<f64> {
    let mut ms: Vec<f64> = durations.iter().map(|d| d.as_secs_f64() * 1e3).collect();
    if ms.is_empty() {
        return None;
    }
    ms.sort_by(f64::total_cmp);
    let mid = ms.len() / 2;
    Some(if ms.len() % 2 == 1 { ms[mid] } else { (ms[mid - 1] + ms[mid]) / 2.0 })
}

impl fmt::Display for BagUpsampleReport {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        writeln!(
            f,
            "wrote {} ({} on {}, model {})",
            self.output.display(),
            self.schedule,
            self.output_topic,
            self.model
        )?;
        writeln!(f, "  sweeps in        {:>8}   ({})", self.sweeps_in, self.topic)?;
        writeln!(f, "  sweeps out       {:>8}   (synthetic)", self.sweeps_out)?;
        writeln!(f, "  skipped          {:>8}   (duplicate, out-of-order or empty sweeps)", self.sweeps_skipped)?;
        writeln!(f, "  windows fitted   {:>8}   ({} failed)", self.windows_fitted, self.fits_failed)?;
        if self.triggers > 0 {
            writeln!(f, "  triggers         {:>8}   ({} outside the recording)", self.triggers, self.triggers_dropped)?;
        }
        writeln!(f, "  messages copied  {:>8}", self.messages_copied)?;
        match self.fit_ms_median {
            Some(ms) => writeln!(f, "  fit time median  {ms:>8.1} ms")?,
            None => writeln!(f, "  fit time median       n/a")?,
        }
        writeln!(f, "  wall time        {:>8.1} s", self.wall_s)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn median_of_odd_even_and_no_durations() {
        let ms = |v: u64| Duration::from_millis(v);
        assert_eq!(median_ms(&[ms(30), ms(10), ms(20)]), Some(20.0));
        assert_eq!(median_ms(&[ms(40), ms(10), ms(20), ms(30)]), Some(25.0));
        assert_eq!(median_ms(&[]), None);
    }
}
