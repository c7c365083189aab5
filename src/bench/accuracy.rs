//! The accuracy part of the benchmark: the paper protocol on the bag with the configured model and with the same
//! model at `reference_scale`× the compute ([`ModelSettings::scaled_compute`]), on the same windows and points.

use serde::Serialize;

use super::BenchOptions;
use crate::eval::{evaluate, load_bag, EvalOptions};
use crate::model::ModelSettings;

/// Chamfer (m²) and EMD (m) of the configured model and its reference, means over the windows' three frames.
#[derive(Debug, Clone, Serialize)]
pub struct AccuracyComparison {
    pub accuracy_windows: usize,
    pub accuracy_points: Option<usize>,
    pub cd_realtime: f32,
    pub cd_reference: f32,
    /// cd_realtime / cd_reference.
    pub cd_ratio: f32,
    pub emd_realtime: f32,
    pub emd_reference: f32,
    pub realtime_fit_ms_median: f64,
    pub reference_fit_ms_median: f64,
    pub reference_scale: usize,
}

pub fn compare(options: &BenchOptions, mut progress: impl FnMut(usize, usize)) -> anyhow::Result<AccuracyComparison> {
    let sequence = load_bag(&options.bag, &options.topic)?;
    let eval = EvalOptions {
        skip: 0,
        windows: None,
        points: (options.points > 0).then_some(options.points),
        seed: options.seed,
    };
    let kind = options.config.model.kind;
    let settings: &ModelSettings = &options.config.model.settings;
    let realtime = evaluate(&sequence, settings.build(kind).as_mut(), &eval, |d, t| progress(d, 2 * t))?;
    let n = realtime.windows;
    let reference_settings = settings.scaled_compute(options.reference_scale);
    let reference = evaluate(&sequence, reference_settings.build(kind).as_mut(), &eval, |d, t| progress(n + d, 2 * t))?;
    Ok(AccuracyComparison {
        accuracy_windows: n,
        accuracy_points: eval.points,
        cd_realtime: realtime.cd_mean,
        cd_reference: reference.cd_mean,
        cd_ratio: realtime.cd_mean / reference.cd_mean,
        emd_realtime: realtime.emd_mean,
        emd_reference: reference.emd_mean,
        realtime_fit_ms_median: realtime.fit_ms_median,
        reference_fit_ms_median: reference.fit_ms_median,
        reference_scale: options.reference_scale,
    })
}
