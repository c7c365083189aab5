//! When synthetic sweeps are due: k−1 evenly spaced stamps per interval (`factor`), the stamps of a fixed-rate
//! clock (`rate`), or the stamps of a trigger topic (`trigger`).
//!
//! An interval between two real sweeps `(a, b)` is open at both ends for `factor` and `rate` (the real sweeps
//! stand at a and b); trigger stamps are taken from `[a, b)` so that every trigger lands in exactly one interval.

use serde::{Deserialize, Serialize};

use crate::cloud::Time;

/// How output stamps are chosen.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Schedule {
    /// `k − 1` evenly spaced sweeps between two real ones (k = 2 doubles the rate).
    Factor(u32),
    /// Sweeps at every multiple of 1/hz since the epoch that falls between two real sweeps.
    RateHz(f64),
    /// Sweeps at the stamps pushed with `Upsampler::push_trigger`.
    Trigger,
}

impl Default for Schedule {
    fn default() -> Self {
        Schedule::Factor(2)
    }
}

/// Real sweeps closer than this to a scheduled stamp make the stamp redundant (`rate` mode): 1 ms.
pub const COINCIDENT_NS: i64 = 1_000_000;

impl Schedule {
    /// The stamps this schedule puts strictly between `a` and `b` (for `Trigger`, none: they come from outside).
    pub fn stamps_between(&self, a: Time, b: Time) -> Vec<Time> {
        let (a_ns, b_ns) = (a.as_nanos(), b.as_nanos());
        if b_ns <= a_ns {
            return Vec::new();
        }
        match *self {
            Schedule::Factor(k) => (1..k.max(1) as i64)
                .map(|j| Time::from_nanos(a_ns + ((b_ns - a_ns) as i128 * j as i128 / k as i128) as i64))
                .collect(),
            Schedule::RateHz(hz) if hz > 0.0 => {
                let period = 1e9 / hz;
                let first = ((a_ns + COINCIDENT_NS) as f64 / period).ceil() as i64;
                (first..)
                    .map(|n| (n as f64 * period).round() as i64)
                    .take_while(|&t| t < b_ns - COINCIDENT_NS)
                    .map(Time::from_nanos)
                    .collect()
            }
            _ => Vec::new(),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn ms(v: i64) -> Time {
        Time::from_nanos(v * 1_000_000)
    }

    #[test]
    fn factor_spaces_stamps_evenly() {
        assert_eq!(Schedule::Factor(2).stamps_between(ms(100), ms(200)), vec![ms(150)]);
        assert_eq!(Schedule::Factor(4).stamps_between(ms(0), ms(100)), vec![ms(25), ms(50), ms(75)]);
        assert!(Schedule::Factor(1).stamps_between(ms(0), ms(100)).is_empty());
    }

    #[test]
    fn rate_follows_a_global_clock_and_skips_coincident_stamps() {
        // 20 Hz between 10 Hz sweeps at 1.000 and 1.100 s: only 1.050 (1.000 and 1.100 are the real sweeps).
        assert_eq!(Schedule::RateHz(20.0).stamps_between(ms(1000), ms(1100)), vec![ms(1050)]);
        // 30 Hz between sweeps at 0.105 and 0.205: 0.1333…, 0.1666…, 0.2.
        let s = Schedule::RateHz(30.0).stamps_between(ms(105), ms(205));
        assert_eq!(s.len(), 3);
        assert_eq!(s[2], ms(200));
        assert_eq!(s[0].as_nanos(), 133_333_333);
        assert_eq!(s[1].as_nanos(), 166_666_667);
    }
}
