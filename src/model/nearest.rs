//! Copy-nearest: the real sweep nearest in time, re-stamped. The floor every model must beat.

use std::sync::Arc;
use std::time::Instant;

use super::assembly::output::moved_sweep;
use super::{check_window, FitReport, ModelError, SceneModel, WindowTimes};
use crate::cloud::{Cloud, Time};

/// Repeats the window's sweep nearest to the requested time.
#[derive(Debug, Default)]
pub struct NearestSweep {
    window: Option<(Vec<Arc<Cloud>>, WindowTimes)>,
}

impl NearestSweep {
    pub fn new() -> Self {
        Self::default()
    }
}

impl SceneModel for NearestSweep {
    fn name(&self) -> &'static str {
        "nearest"
    }

    fn fit(&mut self, window: &[Arc<Cloud>]) -> Result<FitReport, ModelError> {
        let start = Instant::now();
        check_window(window)?;
        self.window = Some((window.to_vec(), WindowTimes::of(window)));
        Ok(FitReport { wall: start.elapsed(), ..Default::default() })
    }

    fn predict(&mut self, stamp: Time) -> Result<Cloud, ModelError> {
        let (sweeps, times) = self.window.as_ref().ok_or(ModelError::NotFitted)?;
        times.check_reachable(stamp)?;
        let source = &sweeps[times.nearest(stamp)];
        Ok(moved_sweep(source, source.xyz.clone(), stamp))
    }
}
