//! The engine's scheduling and bookkeeping, with the copy-nearest model on sweeps whose content encodes their
//! stamp (so every output can be traced to the sweep it came from).

use lidar_upsampler::cloud::{Cloud, Time};
use lidar_upsampler::model::ModelKind;
use lidar_upsampler::pipeline::{
    Interval, ModelConfig, Output, OutputConfig, OutputKind, Schedule, TriggerConfig, Upsampler, UpsamplerConfig,
    WindowConfig,
};

const PERIOD_MS: i64 = 100;

fn sweep(index: i64) -> Cloud {
    Cloud::from_xyz("lidar", Time::from_nanos(index * PERIOD_MS * 1_000_000), vec![[10.0 + index as f32, 0.0, 0.0]])
}

fn config(schedule: Schedule, interval: Interval, publish_originals: bool, fill_edges: bool) -> UpsamplerConfig {
    UpsamplerConfig {
        window: WindowConfig { interval, ..Default::default() },
        model: ModelConfig { kind: ModelKind::Nearest, ..Default::default() },
        schedule,
        output: OutputConfig { publish_originals, fill_edges },
        ..Default::default()
    }
}

fn run(engine: &mut Upsampler, sweeps: impl IntoIterator<Item = Cloud>) -> Vec<Output> {
    let mut out = Vec::new();
    for s in sweeps {
        out.extend(engine.push_sweep(s).unwrap());
    }
    out.extend(engine.finish().unwrap());
    out
}

fn stamps_ms(out: &[Output], kind: OutputKind) -> Vec<i64> {
    out.iter().filter(|o| o.kind == kind).map(|o| o.cloud.stamp.as_nanos() / 1_000_000).collect()
}

fn assert_strictly_increasing(out: &[Output]) {
    assert!(out.windows(2).all(|w| w[0].cloud.stamp < w[1].cloud.stamp), "stamps not strictly increasing");
}

#[test]
fn offline_factor_two_fills_every_interval_in_order() {
    let mut engine = Upsampler::new(config(Schedule::Factor(2), Interval::Middle, true, true));
    let out = run(&mut engine, (0..10).map(sweep));
    assert_strictly_increasing(&out);
    assert_eq!(stamps_ms(&out, OutputKind::Original), (0..10).map(|i| i * 100).collect::<Vec<_>>());
    assert_eq!(stamps_ms(&out, OutputKind::Synthetic), (0..9).map(|i| i * 100 + 50).collect::<Vec<_>>());
    // Originals and synthetic sweeps alternate.
    assert!(out.iter().enumerate().all(|(i, o)| (o.kind == OutputKind::Original) == (i % 2 == 0)));
    // Copy-nearest at 50 ms is the sweep at 0 (ties go to the earlier sweep), re-stamped.
    assert_eq!(out[1].cloud.xyz, vec![[10.0, 0.0, 0.0]]);
    assert_eq!(engine.stats().windows_fitted, 7);
}

#[test]
fn live_middle_mode_leaves_the_edges_empty() {
    let mut engine = Upsampler::new(config(Schedule::Factor(3), Interval::Middle, true, false));
    let out = run(&mut engine, (0..10).map(sweep));
    assert_strictly_increasing(&out);
    assert_eq!(stamps_ms(&out, OutputKind::Original).len(), 10);
    // Intervals (1,2) … (7,8) are filled, two sweeps each.
    let synthetic = stamps_ms(&out, OutputKind::Synthetic);
    assert_eq!(synthetic.len(), 14);
    assert_eq!(&synthetic[..2], &[133, 166]);
    assert_eq!(*synthetic.last().unwrap(), 766);
}

#[test]
fn latest_mode_fills_the_newest_interval() {
    let mut engine = Upsampler::new(config(Schedule::Factor(2), Interval::Latest, false, false));
    let mut first = Vec::new();
    for i in 0..4 {
        first = engine.push_sweep(sweep(i)).unwrap();
    }
    assert_eq!(stamps_ms(&first, OutputKind::Synthetic), vec![250]);
}

#[test]
fn rate_mode_publishes_on_the_clock() {
    let mut engine = Upsampler::new(config(Schedule::RateHz(40.0), Interval::Middle, false, true));
    let out = run(&mut engine, (0..5).map(sweep));
    assert_eq!(stamps_ms(&out, OutputKind::Synthetic), vec![25, 50, 75, 125, 150, 175, 225, 250, 275, 325, 350, 375]);
}

#[test]
fn triggers_get_one_sweep_each_inside_filled_intervals() {
    let mut engine = Upsampler::new(config(Schedule::Trigger, Interval::Middle, false, false));
    // Triggers before the first filled interval (100 ms) are dropped; one lands exactly on a real sweep.
    for t in [30, 120, 170, 200, 260, 980] {
        engine.accept_trigger(Time::from_nanos(t * 1_000_000));
    }
    let out = run(&mut engine, (0..6).map(sweep));
    // Filled intervals: [100, 200), [200, 300), [300, 400). The trigger at 980 is never reached: at the end
    // it counts as dropped too, with the one before the first interval.
    assert_eq!(stamps_ms(&out, OutputKind::Synthetic), vec![120, 170, 200, 260]);
    assert_eq!(engine.stats().triggers_dropped, 2);
    assert_eq!(engine.queued_triggers(), 0);
}

/// The trigger queue is bounded. A camera publishing while no LiDAR does keeps only the newest
/// `queue_depth` stamps (the rest counted as overflow); once sweeps arrive, a stamp further than `span_s` from
/// the newest sweep is refused and counted, and the stamps kept are still served.
#[test]
fn the_trigger_queue_keeps_the_newest_stamps_and_refuses_stamps_from_another_clock() {
    let mut c = config(Schedule::Trigger, Interval::Middle, false, false);
    c.triggers = TriggerConfig { queue_depth: 4, span_s: 1.0 };
    let mut engine = Upsampler::new(c);
    // Ten camera frames before any sweep: 10, 20, …, 100 ms, then 110..=190 ms of the first intervals.
    for t in (1..=10).map(|i| i * 10) {
        engine.accept_trigger(Time::from_nanos(t * 1_000_000));
    }
    assert_eq!((engine.queued_triggers(), engine.stats().triggers_overflow), (4, 6));
    let mut out = engine.push_sweep(sweep(0)).unwrap();
    // An hour ahead of the sweeps, and an hour behind: refused.
    engine.accept_trigger(Time::from_nanos(3_600_000_000_000));
    engine.accept_trigger(Time::from_nanos(-3_600_000_000_000));
    assert_eq!(engine.stats().triggers_out_of_span, 2);
    for t in [130, 150] {
        engine.accept_trigger(Time::from_nanos(t * 1_000_000));
    }
    out.extend(run(&mut engine, (1..5).map(sweep)));
    // Kept 70, 80, 90, 100; 130 and 150 push 70 and 80 out. 90 lies before the first filled interval
    // [100, 200) (late); 100, 130 and 150 get their sweeps.
    assert_eq!(stamps_ms(&out, OutputKind::Synthetic), vec![100, 130, 150]);
    assert_eq!((engine.stats().triggers_overflow, engine.stats().triggers_dropped), (8, 1));
}

#[test]
fn a_backlog_keeps_only_the_newest_window() {
    let mut engine = Upsampler::new(config(Schedule::Factor(2), Interval::Middle, false, false));
    for i in 0..6 {
        assert!(engine.accept(sweep(i)).is_empty());
    }
    // Three complete windows arrived; two were replaced before a fit could run.
    assert_eq!(engine.stats().windows_skipped, 2);
    let out = engine.run_pending().unwrap();
    assert_eq!(stamps_ms(&out, OutputKind::Synthetic), vec![350]);
    assert!(!engine.has_pending());
}

#[test]
fn duplicates_stragglers_and_gaps_are_handled() {
    let mut engine = Upsampler::new(config(Schedule::Factor(2), Interval::Middle, true, false));
    let mut out = Vec::new();
    for i in [0, 1, 1, 2, 3, 2, 4, 20, 21, 22, 23] {
        out.extend(engine.push_sweep(sweep(i)).unwrap());
    }
    out.extend(engine.finish().unwrap());
    assert_strictly_increasing(&out);
    let stats = engine.stats();
    assert_eq!((stats.duplicates, stats.out_of_order, stats.resets), (1, 1, 1));
    // Before the gap, intervals (1,2) and (2,3); after it, (21,22).
    assert_eq!(stamps_ms(&out, OutputKind::Synthetic), vec![150, 250, 2150]);
    assert_eq!(stamps_ms(&out, OutputKind::Original), vec![0, 100, 200, 300, 400, 2000, 2100, 2200, 2300]);
}

#[test]
fn a_jump_back_starts_a_new_output_stream() {
    let mut engine = Upsampler::new(config(Schedule::Factor(2), Interval::Middle, false, false));
    let mut out = Vec::new();
    for i in (0..5).chain(0..5) {
        out.extend(engine.push_sweep(sweep(i)).unwrap());
    }
    assert_eq!(stamps_ms(&out, OutputKind::Synthetic), vec![150, 250, 150, 250]);
    assert_eq!(engine.stats().resets, 1);
}

/// A gap breaks the stream: a warm-started model must start the next window from a fresh network, exactly as
/// if it had never seen the sweeps before the gap.
#[test]
fn a_gap_ends_the_models_warm_start() {
    use lidar_upsampler::model::{ModelKind, ModelSettings};
    // The papers' NeuralPCI (the network models all motion), small and warm-started.
    let mut settings = ModelSettings::default();
    settings.ego_motion.enabled = false;
    settings.residual.neuralpci.width = 16;
    let fit = &mut settings.residual.fit;
    (fit.iterations, fit.lr, fit.warm_start) = (5, 3e-3, true);
    let model = || settings.build(ModelKind::Neuralpci);
    // 64 points on a helix, drifting along x by 0.05 per sweep.
    let moving = |index: i64| {
        let points = (0..64)
            .map(|i| {
                let a = i as f32 * 0.3;
                [a.cos() + 0.05 * index as f32, a.sin(), 0.02 * i as f32]
            })
            .collect();
        Cloud::from_xyz("lidar", Time::from_nanos(index * PERIOD_MS * 1_000_000), points)
    };
    let after_gap: Vec<std::sync::Arc<Cloud>> = (20..24).map(moving).map(std::sync::Arc::new).collect();
    let fresh = model().fit(&after_gap).unwrap().final_loss();

    let fitted_loss = |sweeps: &[i64]| {
        let mut engine = Upsampler::with_model(config(Schedule::Factor(2), Interval::Middle, false, false), model());
        for &i in sweeps {
            engine.push_sweep(moving(i)).unwrap();
        }
        engine.stats().last_loss
    };
    assert_eq!(fitted_loss(&[0, 1, 2, 3, 4, 20, 21, 22, 23]), fresh);
    // Without the gap the same window is fitted warm, and ends elsewhere.
    assert_ne!(fitted_loss(&[16, 17, 18, 19, 20, 21, 22, 23]), fresh);
}

/// A model that panics on its second fit, and copies the nearest sweep otherwise.
struct PanicsOnce {
    inner: lidar_upsampler::model::NearestSweep,
    fits: usize,
}

impl lidar_upsampler::model::SceneModel for PanicsOnce {
    fn name(&self) -> &'static str {
        "panics-once"
    }

    fn fit(
        &mut self,
        window: &[std::sync::Arc<Cloud>],
    ) -> Result<lidar_upsampler::model::FitReport, lidar_upsampler::model::ModelError> {
        self.fits += 1;
        if self.fits == 2 {
            panic!("fit number {} fails on purpose", self.fits);
        }
        self.inner.fit(window)
    }

    fn predict(&mut self, stamp: Time) -> Result<Cloud, lidar_upsampler::model::ModelError> {
        self.inner.predict(stamp)
    }
}

#[test]
fn a_panicking_fit_is_contained_counted_and_the_next_window_is_fitted() {
    let model = PanicsOnce { inner: Default::default(), fits: 0 };
    let mut engine = Upsampler::with_model(config(Schedule::Factor(2), Interval::Middle, true, false), Box::new(model));
    let mut out = Vec::new();
    let mut errors = Vec::new();
    for i in 0..7 {
        match engine.push_sweep(sweep(i)) {
            Ok(o) => out.extend(o),
            Err(e) => errors.push(e.to_string()),
        }
    }
    out.extend(engine.finish().unwrap());
    // Windows 0–3, 1–4 (panics), 2–5, 3–6: the second one's interval (200, 300) stays empty.
    assert_eq!(errors, vec!["the model panicked: fit number 2 fails on purpose".to_string()]);
    assert_eq!(engine.stats().fits_failed, 1);
    assert_eq!(engine.stats().windows_fitted, 3);
    assert_eq!(stamps_ms(&out, OutputKind::Synthetic), vec![150, 350, 450]);
    // Every real sweep still comes out, in order.
    assert_eq!(stamps_ms(&out, OutputKind::Original), vec![0, 100, 200, 300, 400, 500, 600]);
    assert_strictly_increasing(&out);
}

/// A model whose predictions number `panic_at` panic; otherwise the nearest sweep.
struct PredictionPanics {
    inner: lidar_upsampler::model::NearestSweep,
    predictions: usize,
    panic_at: Vec<usize>,
}

impl lidar_upsampler::model::SceneModel for PredictionPanics {
    fn name(&self) -> &'static str {
        "prediction-panics"
    }

    fn fit(
        &mut self,
        window: &[std::sync::Arc<Cloud>],
    ) -> Result<lidar_upsampler::model::FitReport, lidar_upsampler::model::ModelError> {
        self.inner.fit(window)
    }

    fn predict(&mut self, stamp: Time) -> Result<Cloud, lidar_upsampler::model::ModelError> {
        self.predictions += 1;
        if self.panic_at.contains(&self.predictions) {
            panic!("prediction {} fails on purpose", self.predictions);
        }
        self.inner.predict(stamp)
    }
}

/// A prediction that panics half-way through a job (after the job had made a sweep and released real
/// ones), or in `finish`'s trailing interval, loses nothing: what was made and the real sweeps up to the
/// interval's end come out with the next call.
#[test]
fn a_panicking_prediction_loses_no_sweep_mid_job_or_at_the_end() {
    let model = PredictionPanics { inner: Default::default(), predictions: 0, panic_at: vec![2, 5] };
    let mut engine = Upsampler::with_model(config(Schedule::Factor(2), Interval::Middle, true, true), Box::new(model));
    let mut out = Vec::new();
    let mut errors = Vec::new();
    for i in 0..6 {
        match engine.push_sweep(sweep(i)) {
            Ok(o) => out.extend(o),
            Err(e) => errors.push(e.to_string()),
        }
    }
    // The first window fills (0, 100) and (100, 200): 50 is made, 150 panics.
    assert_eq!(errors, vec!["the model panicked: prediction 2 fails on purpose".to_string()]);
    // The trailing interval (400, 500) panics in `finish`; a second call returns what it released.
    let err = engine.finish().unwrap_err().to_string();
    assert_eq!(err, "the model panicked: prediction 5 fails on purpose");
    out.extend(engine.finish().unwrap());
    assert_eq!(stamps_ms(&out, OutputKind::Synthetic), vec![50, 250, 350]);
    assert_eq!(stamps_ms(&out, OutputKind::Original), vec![0, 100, 200, 300, 400, 500]);
    assert_strictly_increasing(&out);
    assert_eq!(engine.stats().fits_failed, 2);
}

/// Forecast mode, factor 2 with the real sweeps republished: after each window's newest sweep, one synthetic
/// sweep half a period ahead, out before the next real sweep exists; copy-nearest forecasts copy the newest.
#[test]
fn forecast_mode_puts_each_synthetic_sweep_after_the_newest_real_one() {
    let mut engine = Upsampler::new(config(Schedule::Factor(2), Interval::Forecast, true, true));
    let mut out = Vec::new();
    for i in 0..8 {
        let made = engine.push_sweep(sweep(i)).unwrap();
        // Everything a sweep releases lies at or after it: nothing waits for the next one.
        if i >= 3 {
            assert_eq!(stamps_ms(&made, OutputKind::Synthetic), vec![i * 100 + 50], "after sweep {i}");
            let forecast = made.iter().find(|o| o.kind == OutputKind::Synthetic).unwrap();
            assert_eq!(forecast.cloud.xyz, vec![[10.0 + i as f32, 0.0, 0.0]], "copies the newest sweep");
        }
        out.extend(made);
    }
    out.extend(engine.finish().unwrap());
    assert_strictly_increasing(&out);
    assert_eq!(stamps_ms(&out, OutputKind::Original), (0..8).map(|i| i * 100).collect::<Vec<_>>());
    assert_eq!(stamps_ms(&out, OutputKind::Synthetic), (3..8).map(|i| i * 100 + 50).collect::<Vec<_>>());
}

/// Forecast with a trigger schedule: a trigger after the newest sweep is answered at once from the fitted
/// window, without a later sweep; one beyond the horizon waits and is answered by the next window (from inside
/// it) rather than lost; one at or before the sweep before the newest is late.
#[test]
fn forecast_answers_a_trigger_after_the_newest_sweep_at_once() {
    let mut engine = Upsampler::new(config(Schedule::Trigger, Interval::Forecast, false, false));
    for i in 0..4 {
        assert!(engine.push_sweep(sweep(i)).unwrap().is_empty());
    }
    assert!(!engine.has_pending(), "nothing asked yet");
    let at = |ms: i64| Time::from_nanos(ms * 1_000_000);
    engine.accept_trigger(at(333));
    assert!(engine.has_pending(), "a trigger inside the horizon is work now");
    let answered = engine.run_pending().unwrap();
    assert_eq!(stamps_ms(&answered, OutputKind::Synthetic), vec![333]);
    assert_eq!(answered[0].cloud.xyz, vec![[13.0, 0.0, 0.0]]);
    // The horizon is one period and a quarter: 300 + 125 ms.
    engine.accept_trigger(at(425));
    engine.accept_trigger(at(430));
    assert_eq!(stamps_ms(&engine.run_pending().unwrap(), OutputKind::Synthetic), vec![425]);
    assert!(!engine.has_pending(), "430 ms lies beyond the horizon");
    // The next sweep comes late (at 440 ms): its window answers 430 from inside (nearest: the sweep at 440).
    let late = Cloud::from_xyz("lidar", at(440), vec![[14.0, 0.0, 0.0]]);
    let out = engine.push_sweep(late).unwrap();
    assert_eq!(stamps_ms(&out, OutputKind::Synthetic), vec![430]);
    assert_eq!(out[0].cloud.xyz, vec![[14.0, 0.0, 0.0]]);
    assert_eq!(engine.stats().triggers_dropped, 0);
    engine.accept_trigger(at(420));
    assert_eq!(engine.stats().triggers_dropped, 1, "at or before the last output: late");
}

/// Live forecast with a newer window waiting to be fitted: a trigger before that window's newest sweep is
/// answered first, from the window already fitted (as `bag` and `eval` answer it: from the sweeps before its
/// stamp), then the newer window is fitted.
#[test]
fn forecast_answers_waiting_triggers_before_fitting_the_next_window() {
    let mut engine = Upsampler::new(config(Schedule::Trigger, Interval::Forecast, false, false));
    for i in 0..4 {
        engine.push_sweep(sweep(i)).unwrap();
    }
    let at = |ms: i64| Time::from_nanos(ms * 1_000_000);
    assert!(engine.accept(sweep(4)).is_empty());
    engine.accept_trigger(at(366));
    engine.accept_trigger(at(433));
    let out = engine.run_pending().unwrap();
    // 366 from the window ending at 300 (copy-nearest: the sweep at 300), then the window ending at 400 fitted,
    // which answers 433 (its sweep at 400).
    assert_eq!(stamps_ms(&out, OutputKind::Synthetic), vec![366, 433]);
    assert_eq!(out[0].cloud.xyz, vec![[13.0, 0.0, 0.0]]);
    assert_eq!(out[1].cloud.xyz, vec![[14.0, 0.0, 0.0]]);
    assert_eq!(engine.stats().windows_fitted, 2);
}

/// Forecast at factor 4 with the real sweeps republished and a horizon of three periods: the forecasts stop
/// before the next real sweep is due, so no real sweep is ever dropped to keep the stamps increasing.
#[test]
fn forecast_stamps_stop_before_the_next_real_sweep() {
    let mut c = config(Schedule::Factor(4), Interval::Forecast, true, false);
    c.window.forecast_horizon_s = 0.3;
    let mut engine = Upsampler::new(c);
    let out = run(&mut engine, (0..7).map(sweep));
    assert_strictly_increasing(&out);
    assert_eq!(stamps_ms(&out, OutputKind::Original), (0..7).map(|i| i * 100).collect::<Vec<_>>());
    let expected: Vec<i64> = (3..7).flat_map(|i| [25, 50, 75].map(|d| i * 100 + d)).collect();
    assert_eq!(stamps_ms(&out, OutputKind::Synthetic), expected);
    assert_eq!(engine.stats().outputs_dropped, 0);
}

/// A forecast horizon longer than a model reaches is cut to the reach: a trigger 2.5 periods ahead is answered,
/// one 3.5 periods ahead waits (and is answered from inside the next window, no fit failing on the way).
#[test]
fn a_forecast_horizon_beyond_the_models_reach_is_cut_to_it() {
    let mut c = config(Schedule::Trigger, Interval::Forecast, false, false);
    c.window.forecast_horizon_s = 5.0;
    let mut engine = Upsampler::new(c);
    for i in 0..4 {
        engine.push_sweep(sweep(i)).unwrap();
    }
    let at = |ms: i64| Time::from_nanos(ms * 1_000_000);
    engine.accept_trigger(at(550));
    engine.accept_trigger(at(650));
    assert_eq!(stamps_ms(&engine.run_pending().unwrap(), OutputKind::Synthetic), vec![550]);
    assert!(!engine.has_pending());
    assert_eq!(engine.stats().fits_failed, 0);
}

/// A stream that jumps back in time (a looped bag) after more than [`KEPT_POSES`] poses: the old pass's poses,
/// all ahead of the new pass, go, and the new pass's windows are fitted with its own poses — given before each
/// sweep (as `eval` gives them) or after it (as the node resolves them).
#[test]
fn poses_of_a_stream_that_jumped_back_make_room_for_the_new_ones() {
    use lidar_upsampler::pipeline::upsampler::KEPT_POSES;
    for pose_first in [true, false] {
        let mut c = config(Schedule::Factor(2), Interval::Latest, false, false);
        c.model.kind = ModelKind::Rigid;
        let mut engine = Upsampler::new(c);
        let at = |ms: i64| Time::from_nanos(ms * 1_000_000);
        let scene: Vec<[f32; 3]> = (0..20).map(|i| [5.0 + i as f32, (i % 4) as f32, 0.5]).collect();
        let feed = |engine: &mut Upsampler, ms: i64| {
            let pose = nalgebra::Isometry3::translation(ms as f64 * 1e-3, 0.0, 0.0);
            let sweep = Cloud::from_xyz("lidar", at(ms), scene.clone());
            if pose_first {
                engine.accept_pose(at(ms), pose);
                engine.push_sweep(sweep).unwrap();
            } else {
                engine.accept(sweep);
                engine.accept_pose(at(ms), pose);
                engine.run_pending().unwrap();
            }
        };
        let first_pass = KEPT_POSES as i64 + 10;
        for i in 0..first_pass {
            feed(&mut engine, 60_000 + i * PERIOD_MS);
        }
        let before = engine.stats().windows_with_poses;
        for i in 0..8 {
            feed(&mut engine, i * PERIOD_MS);
        }
        assert_eq!(engine.stats().resets, 1);
        assert_eq!(before, first_pass as u64 - 3, "pose first: {pose_first}");
        assert_eq!(engine.stats().windows_with_poses - before, 5, "pose first: {pose_first}");
    }
}

/// Forecast with the sensor's poses from `/tf`: where the recorded poses reach the forecast stamp (one at it, or
/// two around it, interpolated) the sensor at t is where they put it; where they stop before it the window's
/// motion is continued (a `/tf` lookup does not extrapolate). Rigid ego-motion with every assembly step off, so a
/// forecast sweep is the newest sweep moved by exactly that motion.
#[test]
fn a_forecast_moves_the_sensor_as_tf_says_where_tf_reaches_the_stamp() {
    let mut c = config(Schedule::Trigger, Interval::Forecast, false, false);
    c.model.kind = ModelKind::Rigid;
    let assembly = &mut c.model.settings.assembly;
    (assembly.render.enabled, assembly.ground_rays.enabled, assembly.blend.enabled) = (false, false, false);
    let at = |ms: i64| Time::from_nanos(ms * 1_000_000);
    let x_at = |x: f64| nalgebra::Isometry3::translation(x, 0.0, 0.0);
    let scene: Vec<[f32; 3]> = (0..20).map(|i| [5.0 + i as f32, (i % 4) as f32, 0.5]).collect();
    // The sensor moves 0.1 m along x per 100 ms sweep; the forecast at 350 ms continues that to x = 0.35.
    let forecast_x = |poses: &[(i64, f64)]| -> f32 {
        let mut engine = Upsampler::new(c.clone());
        for i in 0..4 {
            engine.accept_pose(at(i * PERIOD_MS), x_at(0.1 * i as f64));
        }
        for &(ms, x) in poses {
            engine.accept_pose(at(ms), x_at(x));
        }
        for i in 0..4 {
            assert!(engine.push_sweep(Cloud::from_xyz("lidar", at(i * PERIOD_MS), scene.clone())).unwrap().is_empty());
        }
        engine.accept_trigger(at(350));
        let out = engine.run_pending().unwrap();
        assert_eq!(stamps_ms(&out, OutputKind::Synthetic), vec![350]);
        let with_poses = engine.stats().forecasts_with_poses;
        assert_eq!(with_poses, u64::from(poses.iter().any(|&(ms, _)| ms >= 350)), "{poses:?}");
        // Every point is shifted by the newest sweep's pose minus the pose at t.
        let shifts: Vec<f32> = out[0].cloud.xyz.iter().zip(&scene).map(|(p, s)| p[0] - s[0]).collect();
        assert!(shifts.iter().all(|d| (d - shifts[0]).abs() < 1e-5), "{shifts:?}");
        0.3 - shifts[0]
    };
    let close = |a: f32, b: f32| (a - b).abs() < 1e-5;
    let continued = forecast_x(&[]);
    assert!(close(continued, 0.35), "the last interval continued: {continued}");
    let given = forecast_x(&[(350, 0.6)]);
    assert!(close(given, 0.6), "the pose at the stamp: {given}");
    let between = forecast_x(&[(340, 0.5), (360, 0.7)]);
    assert!(close(between, 0.6), "interpolated between the poses around it: {between}");
    let short = forecast_x(&[(340, 0.5)]);
    assert!(close(short, 0.35), "a pose before the stamp only: not extrapolated, {short}");
}
