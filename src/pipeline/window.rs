//! The sliding window of the last four sweeps: admits sweeps in stamp order, drops duplicates and stragglers,
//! and starts over after a gap or a jump back in time (a bag played in a loop).
//!
//! A gap follows the input's own period: a step is a gap when it is longer than `max_gap_s` *and* longer than
//! [`GAP_PERIODS`] times the median of the last [`PERIOD_HISTORY`] steps (before the first step, `max_gap_s`
//! stands for the period). So a 3.3 Hz input (0.3 s steps) is not
//! broken after every sweep by `max_gap_s: 0.3`, while one dropped second in a 10 Hz stream still is.

use std::collections::VecDeque;
use std::sync::Arc;

use serde::{Deserialize, Serialize};

use crate::cloud::{Cloud, Time};
use crate::model::WINDOW_LEN;

/// A step longer than this many recent periods (and than `max_gap_s`) is a gap.
pub const GAP_PERIODS: f64 = 2.5;
/// Steps the period estimate is the median of.
pub const PERIOD_HISTORY: usize = 5;

/// Which interval of a full window is filled with synthetic sweeps.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Interval {
    /// Between the two middle sweeps (the papers' setting: the model sees context on both sides; one sweep period
    /// more latency).
    #[default]
    Middle,
    /// Between the last two sweeps (lowest latency of the interpolating modes).
    Latest,
    /// After the newest sweep, up to `forecast_horizon_s` ahead: a sweep exists as soon as its stamp has passed
    /// (or before), without waiting for the next real sweep; its accuracy is that of an extrapolation.
    Forecast,
}

impl Interval {
    /// The names the settings use, in declaration order.
    pub const NAMES: [&'static str; 3] = ["middle", "latest", "forecast"];

    pub fn name(self) -> &'static str {
        match self {
            Interval::Middle => "middle",
            Interval::Latest => "latest",
            Interval::Forecast => "forecast",
        }
    }
}

impl std::str::FromStr for Interval {
    type Err = String;

    fn from_str(s: &str) -> Result<Self, String> {
        match s {
            "middle" => Ok(Interval::Middle),
            "latest" => Ok(Interval::Latest),
            "forecast" => Ok(Interval::Forecast),
            other => Err(format!("'{other}' is not one of {}", Interval::NAMES.join(", "))),
        }
    }
}

/// Settings of the window.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct WindowConfig {
    pub interval: Interval,
    /// A step between consecutive sweeps longer than this (s) and than [`GAP_PERIODS`] recent periods starts a
    /// new window.
    pub max_gap_s: f64,
    /// `forecast`: how far (s) after the newest sweep synthetic sweeps are made; 0: one input period (the last
    /// step between sweeps) and a quarter, so that a sweep that comes a little late is still forecast.
    pub forecast_horizon_s: f64,
}

impl Default for WindowConfig {
    fn default() -> Self {
        Self { interval: Interval::Middle, max_gap_s: 0.5, forecast_horizon_s: 0.0 }
    }
}

/// What became of a sweep offered to the window.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Admission {
    /// Appended; the window is full (four sweeps) when `full` is set.
    Accepted { full: bool },
    /// Same stamp as the newest sweep: dropped.
    Duplicate,
    /// Older than the newest sweep, but not older than the oldest one nor by more than `max_gap_s`: dropped.
    OutOfOrder,
    /// No points: dropped.
    Empty,
    /// Accepted as the first sweep of a new window after a gap longer than `max_gap_s`.
    ResetAfterGap,
    /// Accepted as the first sweep of a new window after a jump back in time past the oldest sweep of the
    /// window or longer than `max_gap_s` (a bag played in a loop).
    ResetAfterJumpBack,
}

/// The last (up to) four admitted sweeps.
#[derive(Debug, Clone, Default)]
pub struct SweepWindow {
    config: WindowConfig,
    /// Shared with the jobs, models and outputs that hold them: a sweep is stored once.
    sweeps: VecDeque<Arc<Cloud>>,
    /// The last positive steps between admitted sweeps (ns), kept across resets: the input's period.
    steps: VecDeque<i64>,
}

impl SweepWindow {
    pub fn new(config: WindowConfig) -> Self {
        Self { config, sweeps: VecDeque::with_capacity(WINDOW_LEN + 1), steps: VecDeque::new() }
    }

    pub fn config(&self) -> &WindowConfig {
        &self.config
    }

    pub fn len(&self) -> usize {
        self.sweeps.len()
    }

    pub fn is_empty(&self) -> bool {
        self.sweeps.is_empty()
    }

    pub fn is_full(&self) -> bool {
        self.sweeps.len() == WINDOW_LEN
    }

    /// The sweeps, oldest first.
    pub fn sweeps(&self) -> Vec<Arc<Cloud>> {
        self.sweeps.iter().cloned().collect()
    }

    /// The stamp of the `index`-th sweep, oldest first.
    pub fn stamp_at(&self, index: usize) -> Option<Time> {
        self.sweeps.get(index).map(|c| c.stamp)
    }

    /// The newest sweep's stamp.
    pub fn newest_stamp(&self) -> Option<Time> {
        self.sweeps.back().map(|c| c.stamp)
    }

    pub fn clear(&mut self) {
        self.sweeps.clear();
    }

    /// The input's recent period: the median of the last steps (ns), if any.
    pub fn period_ns(&self) -> Option<f64> {
        let mut steps: Vec<i64> = self.steps.iter().copied().collect();
        steps.sort_unstable();
        steps.get(steps.len() / 2).map(|&s| s as f64)
    }

    /// Offers a sweep to the window.
    pub fn push(&mut self, sweep: Arc<Cloud>) -> Admission {
        if sweep.is_empty() {
            return Admission::Empty;
        }
        let max_gap_ns = (self.config.max_gap_s * 1e9) as i64;
        let mut admission = Admission::Accepted { full: false };
        if let (Some(oldest), Some(newest)) = (self.sweeps.front(), self.sweeps.back()) {
            let step = sweep.stamp.as_nanos() - newest.stamp.as_nanos();
            if step == 0 {
                return Admission::Duplicate;
            }
            if step < 0 && sweep.stamp >= oldest.stamp && -step <= max_gap_ns {
                return Admission::OutOfOrder;
            }
            if step < 0 {
                self.sweeps.clear();
                self.steps.clear();
                admission = Admission::ResetAfterJumpBack;
            } else {
                // Before any period is known (the second sweep of a stream), `max_gap_s` stands for it.
                let period = self.period_ns().unwrap_or(max_gap_ns as f64);
                if step > max_gap_ns && step as f64 > GAP_PERIODS * period {
                    self.sweeps.clear();
                    admission = Admission::ResetAfterGap;
                }
                self.steps.push_back(step);
                if self.steps.len() > PERIOD_HISTORY {
                    self.steps.pop_front();
                }
            }
        }
        self.sweeps.push_back(sweep);
        if self.sweeps.len() > WINDOW_LEN {
            self.sweeps.pop_front();
        }
        match admission {
            Admission::Accepted { .. } => Admission::Accepted { full: self.is_full() },
            other => other,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::cloud::Time;

    fn sweep(ms: i64) -> Arc<Cloud> {
        Arc::new(Cloud::from_xyz("l", Time::from_nanos(ms * 1_000_000), vec![[1.0, 0.0, 0.0]]))
    }

    #[test]
    fn slides_drops_stragglers_and_resets() {
        let mut w = SweepWindow::new(WindowConfig::default());
        assert_eq!(w.push(sweep(0)), Admission::Accepted { full: false });
        assert_eq!(w.push(sweep(100)), Admission::Accepted { full: false });
        assert_eq!(w.push(sweep(100)), Admission::Duplicate);
        assert_eq!(w.push(sweep(50)), Admission::OutOfOrder);
        assert_eq!(w.push(sweep(200)), Admission::Accepted { full: false });
        assert_eq!(w.push(sweep(300)), Admission::Accepted { full: true });
        assert_eq!(w.push(sweep(400)), Admission::Accepted { full: true });
        assert_eq!(w.sweeps()[0].stamp, Time::from_nanos(100_000_000));
        assert_eq!(w.push(sweep(1000)), Admission::ResetAfterGap);
        assert_eq!(w.len(), 1);
        assert_eq!(w.push(sweep(1100)), Admission::Accepted { full: false });
        assert_eq!(w.push(sweep(1050)), Admission::OutOfOrder);
        assert_eq!(w.push(sweep(900)), Admission::ResetAfterJumpBack);
        assert_eq!(w.push(sweep(0)), Admission::ResetAfterJumpBack);
        assert_eq!(w.len(), 1);
        let empty = Cloud::from_xyz("l", Time::from_nanos(5), vec![]);
        assert_eq!(w.push(Arc::new(empty)), Admission::Empty);
    }

    #[test]
    fn a_gap_follows_the_input_period() {
        // 3.3 Hz input (303 ms steps) against max_gap_s 0.3: no step breaks the window.
        let mut w = SweepWindow::new(WindowConfig { max_gap_s: 0.3, ..Default::default() });
        assert_eq!(w.push(sweep(0)), Admission::Accepted { full: false });
        for k in 1..8 {
            assert!(matches!(w.push(sweep(303 * k)), Admission::Accepted { .. }), "step {k}");
        }
        assert!(w.is_full());
        // A dropout of four periods is a gap all the same.
        assert_eq!(w.push(sweep(303 * 7 + 1300)), Admission::ResetAfterGap);
        // 10 Hz: a 0.6 s step is over max_gap_s 0.5 and over 2.5 periods.
        let mut w = SweepWindow::new(WindowConfig::default());
        for k in 0..6 {
            w.push(sweep(100 * k));
        }
        assert_eq!(w.period_ns(), Some(1e8));
        assert_eq!(w.push(sweep(1100)), Admission::ResetAfterGap);
        // The second sweep of a stream, an hour after the first: a gap (2.5 × max_gap_s stands for the period).
        let mut w = SweepWindow::new(WindowConfig::default());
        w.push(sweep(0));
        assert_eq!(w.push(sweep(1250)), Admission::Accepted { full: false });
        assert_eq!(w.push(sweep(3_600_000)), Admission::ResetAfterGap);
    }
}
