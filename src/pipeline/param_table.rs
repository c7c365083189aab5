//! The engine's parameter table: the rows of the engine's own parameters (model, interval, schedule, output), each
//! written once with its default (read from [`UpsamplerConfig::default`]), range, unit, whether it can change
//! while a node runs, and its description; the model's settings follow as the rows of their blocks
//! ([`ModelSettings::rows`]). The node adds its own rows in the same shape (`ros::parameters`).

use super::config::UpsamplerConfig;
use super::schedule::Schedule;
use super::window::Interval;
use crate::model::ModelKind;
use crate::schema::{above, count, one_of, real, switch, text, Setting};

/// The engine's parameters, in the order the node declares them: its own, then every model setting.
pub fn engine_parameters() -> Vec<Setting> {
    let d = UpsamplerConfig::default();
    let factor = match d.schedule {
        Schedule::Factor(k) => k as i64,
        _ => unreachable!("the default schedule is a factor"),
    };
    let mut rows = vec![
        Setting::new("model", d.model.kind.name().into(), one_of(&ModelKind::NAMES), "The scene model."),
        Setting::new(
            "interval",
            d.window.interval.name().into(),
            one_of(&Interval::NAMES),
            "What to fill: middle (the papers' setting: between the middle sweeps, one period more latency), \
             latest (between the newest two) or forecast (after the newest sweep, up to forecast_horizon_s).",
        ),
        Setting::new(
            "forecast_horizon_s",
            d.window.forecast_horizon_s.into(),
            real(0.0, 10.0).unit("s"),
            "With interval forecast: how far after the newest sweep synthetic sweeps are made (0: 1.25 input \
             periods; at most 3 periods).",
        ),
        Setting::new(
            "max_gap_s",
            d.window.max_gap_s.into(),
            above(0.0, 3600.0).unit("s").advanced(),
            "A step between sweeps longer than this and than 2.5 recent input periods starts a new window.",
        ),
        Setting::new(
            "upsample_factor",
            factor.into(),
            count(1, 100).live(),
            "k: k - 1 evenly spaced synthetic sweeps per interval.",
        ),
        Setting::new(
            "output_rate_hz",
            0.0.into(),
            real(0.0, 1000.0).unit("Hz").live(),
            "Above 0: synthetic sweeps at multiples of 1/rate (overrides upsample_factor).",
        ),
        Setting::new(
            "trigger_topic",
            "".into(),
            text("a topic name; empty: off"),
            "Non-empty: a synthetic sweep at each of this topic's header stamps (overrides both).",
        ),
        Setting::new(
            "trigger_queue_depth",
            (d.triggers.queue_depth as i64).into(),
            count(1, 100_000).advanced(),
            "Trigger stamps kept waiting for their interval; beyond it the oldest is dropped (triggers_overflow).",
        ),
        Setting::new(
            "trigger_span_s",
            d.triggers.span_s.into(),
            real(0.001, 86_400.0).unit("s").advanced(),
            "A trigger stamp further than this from the newest sweep is refused (triggers_out_of_span).",
        ),
        Setting::new(
            "publish_originals",
            d.output.publish_originals.into(),
            switch().live(),
            "Republish the real sweeps too: one uniform stream, strictly increasing stamps.",
        ),
        Setting::new(
            "fill_edges",
            d.output.fill_edges.into(),
            switch().advanced(),
            "Also fill the leading and trailing intervals (offline use).",
        ),
    ];
    rows.extend(d.model.settings.rows());
    rows
}

/// The row named `name` in `table`.
pub fn find<'a>(table: &'a [Setting], name: &str) -> Option<&'a Setting> {
    table.iter().find(|d| d.name == name)
}

#[cfg(test)]
mod tests {
    use super::*;
    use serde_norway::Value;

    fn def(name: &str) -> Setting {
        find(&engine_parameters(), name).unwrap().clone()
    }

    #[test]
    fn values_are_checked_against_type_and_range() {
        assert_eq!(def("upsample_factor").check(&Value::from(0)).unwrap_err().reason, "0 is outside 1..=100");
        assert_eq!(def("max_gap_s").check(&Value::from(0.0)).unwrap_err().reason, "0 is outside (0, 3600] s");
        let e = def("interval").check(&Value::from("sideways")).unwrap_err();
        assert_eq!(e.to_string(), "parameter 'interval': 'sideways' is not one of middle, latest, forecast");
        let e = def("residual.fit.lr").check(&Value::from(-1.0)).unwrap_err();
        assert_eq!(e.to_string(), "parameter 'residual.fit.lr': -1 is outside (0, 10]");
    }

    #[test]
    fn defaults_come_from_the_configuration_and_pass_their_own_check() {
        let table = engine_parameters();
        for d in &table {
            d.check(&d.default).unwrap_or_else(|e| panic!("{e}"));
        }
        assert_eq!(def("max_gap_s").default, Value::from(UpsamplerConfig::default().window.max_gap_s));
        assert_eq!(def("model").default, Value::from("rigid"));
        assert_eq!(def("assembly.blend.neighbors").default, Value::from(3));
    }
}
