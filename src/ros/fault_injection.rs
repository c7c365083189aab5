//! A test hook: a model that panics on every n-th fit and otherwise is the model it wraps. The node installs it
//! only when `LIDAR_UPSAMPLER_FAULT_INJECTION=panic_every_nth_fit:N` is set, so that a test can check over DDS
//! that a panicking fit is contained (counted, logged, the model reset, the next windows served).

use std::sync::Arc;

use crate::cloud::{Cloud, Time};
use crate::model::{FitReport, ModelError, SceneModel, WINDOW_LEN};

/// The environment variable that turns the hook on.
pub const FAULT_INJECTION_ENV: &str = "LIDAR_UPSAMPLER_FAULT_INJECTION";

/// Wraps a model; every `every`-th call of `fit` panics.
pub struct PanicEveryNthFit {
    inner: Box<dyn SceneModel>,
    every: u64,
    fits: u64,
}

impl PanicEveryNthFit {
    pub fn new(inner: Box<dyn SceneModel>, every: u64) -> Self {
        Self { inner, every: every.max(1), fits: 0 }
    }

    /// The hook `value` asks for (`panic_every_nth_fit:N`, N ≥ 1) around `inner`, or an error naming the value.
    pub fn from_spec(value: &str, inner: Box<dyn SceneModel>) -> Result<Self, String> {
        let every = value
            .strip_prefix("panic_every_nth_fit:")
            .and_then(|n| n.parse::<u64>().ok())
            .filter(|&n| n >= 1)
            .ok_or_else(|| format!("{FAULT_INJECTION_ENV}='{value}': expected panic_every_nth_fit:N with N >= 1"))?;
        Ok(Self::new(inner, every))
    }
}

impl SceneModel for PanicEveryNthFit {
    fn name(&self) -> &'static str {
        self.inner.name()
    }

    fn fit(&mut self, window: &[Arc<Cloud>]) -> Result<FitReport, ModelError> {
        self.fits += 1;
        if self.fits.is_multiple_of(self.every) {
            panic!("fault injection: fit {} panics ({FAULT_INJECTION_ENV})", self.fits);
        }
        self.inner.fit(window)
    }

    fn predict(&mut self, stamp: Time) -> Result<Cloud, ModelError> {
        self.inner.predict(stamp)
    }

    fn reset(&mut self) {
        self.inner.reset();
    }

    fn set_window_poses(&mut self, poses: Option<[nalgebra::Isometry3<f64>; WINDOW_LEN]>) {
        self.inner.set_window_poses(poses);
    }

    fn set_motion_ahead(&mut self, ahead: Option<crate::model::MotionAhead>) -> bool {
        self.inner.set_motion_ahead(ahead)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::ModelKind;
    use crate::model::ModelSettings;

    #[test]
    fn the_spec_is_parsed_and_a_bad_one_named() {
        let inner = || ModelSettings::default().build(ModelKind::Nearest);
        assert_eq!(PanicEveryNthFit::from_spec("panic_every_nth_fit:3", inner()).unwrap().every, 3);
        for bad in ["panic_every_nth_fit:0", "panic_every_nth_fit:x", "panic"] {
            let err = PanicEveryNthFit::from_spec(bad, inner()).err().unwrap();
            assert!(err.contains(bad) && err.contains(FAULT_INJECTION_ENV), "{err}");
        }
    }
}
