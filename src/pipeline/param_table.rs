//! The parameter table: every parameter's name, type, default, allowed values, whether it can change while a
//! node runs, and its description, written once. The engine's rows are here ([`engine_parameters`]); the node
//! adds its own rows in the same shape (`ros::parameters`). The table drives validation (`check`, where the
//! parameters are resolved), the node's declared parameters and `describe_parameters` ranges, and tests hold
//! `config/*.yaml` and the README's parameter table to it.
//!
//! Defaults are not repeated here: each row reads its default from the configuration's `Default`
//! ([`UpsamplerConfig::default`]), where it is written once.

use serde_norway::Value;

use super::config::UpsamplerConfig;
use super::schedule::Schedule;
use super::window::Interval;
use crate::model::ModelKind;

/// What values a parameter accepts besides its type.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Allowed {
    /// Any value of the type.
    Any,
    /// Integers in `min..=max`.
    Integers { min: i64, max: i64 },
    /// Numbers in `[min, max]`, or `(min, max]` when `open_min`; `unit` is appended to the range in messages.
    Numbers { min: f64, max: f64, open_min: bool, unit: &'static str },
    /// One of these strings.
    OneOf(&'static [&'static str]),
}

/// A parameter's type, as the README and `ros2 param describe` name it.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ParamType {
    Bool,
    Integer,
    Double,
    String,
    /// A list of strings (`string[]`).
    StringArray,
}

impl ParamType {
    pub fn name(self) -> &'static str {
        match self {
            ParamType::Bool => "bool",
            ParamType::Integer => "int",
            ParamType::Double => "double",
            ParamType::String => "string",
            ParamType::StringArray => "string[]",
        }
    }

    fn of(value: &Value) -> Option<ParamType> {
        match value {
            Value::Bool(_) => Some(ParamType::Bool),
            Value::Number(n) if n.is_i64() || n.is_u64() => Some(ParamType::Integer),
            Value::Number(_) => Some(ParamType::Double),
            Value::String(_) => Some(ParamType::String),
            Value::Sequence(items) if items.iter().all(Value::is_string) => Some(ParamType::StringArray),
            _ => None,
        }
    }
}

/// One row of the table.
#[derive(Debug, Clone, PartialEq)]
pub struct ParamDef {
    pub name: &'static str,
    pub default: Value,
    pub allowed: Allowed,
    /// Can it change while the node runs?
    pub live: bool,
    pub description: &'static str,
}

impl ParamDef {
    pub fn kind(&self) -> ParamType {
        ParamType::of(&self.default).expect("defaults are scalars or string lists")
    }

    /// The allowed values as the README and error messages write them (`1..=100`, `(0, 3600] s`, `a, b`), or
    /// `""` for any value of the type.
    pub fn allowed_text(&self) -> String {
        match self.allowed {
            Allowed::Any => String::new(),
            Allowed::Integers { min, max } => format!("{min}..={max}"),
            Allowed::Numbers { min, max, open_min: false, unit } => format!("{min}..={max}{}", with_space(unit)),
            Allowed::Numbers { min, max, open_min: true, unit } => format!("({min}, {max}]{}", with_space(unit)),
            Allowed::OneOf(names) => names.join(", "),
        }
    }

    /// Checks `value` against the row's type and allowed values; the reason names the value and the range.
    /// An integer is accepted for a double, as ROS users expect.
    pub fn check(&self, value: &Value) -> Result<(), String> {
        let kind = self.kind();
        let given = ParamType::of(value);
        let type_ok = given == Some(kind) || (kind == ParamType::Double && given == Some(ParamType::Integer));
        if !type_ok {
            return Err(format!("expected a {}, got {}", kind.name(), show(value)));
        }
        let inside = match self.allowed {
            Allowed::Any => true,
            Allowed::Integers { min, max } => value.as_i64().is_some_and(|v| (min..=max).contains(&v)),
            Allowed::Numbers { min, max, open_min, .. } => {
                let v = value.as_f64().unwrap_or(f64::NAN);
                (if open_min { v > min } else { v >= min }) && v <= max
            }
            Allowed::OneOf(names) => value.as_str().is_some_and(|v| names.contains(&v)),
        };
        match (inside, self.allowed) {
            (true, _) => Ok(()),
            (false, Allowed::OneOf(_)) => Err(format!("{} is not one of {}", show(value), self.allowed_text())),
            (false, _) => Err(format!("{} is outside {}", show(value), self.allowed_text())),
        }
    }
}

fn with_space(unit: &str) -> String {
    if unit.is_empty() {
        String::new()
    } else {
        format!(" {unit}")
    }
}

/// A value as a message shows it: numbers as Rust prints them (`NaN`, `-1.5`), strings quoted.
fn show(value: &Value) -> String {
    match value {
        Value::Number(n) if n.is_f64() => n.as_f64().map(|f| f.to_string()).unwrap_or_default(),
        Value::Number(n) => n.to_string(),
        Value::String(s) => format!("'{s}'"),
        Value::Bool(b) => b.to_string(),
        other => serde_norway::to_string(other).unwrap_or_default().trim().to_string(),
    }
}

/// The allowed `interval` values.
pub const INTERVALS: [&str; 2] = ["middle", "latest"];

/// The engine's parameters, in the order the node declares them.
pub fn engine_parameters() -> Vec<ParamDef> {
    let d = UpsamplerConfig::default();
    let factor = match d.schedule {
        Schedule::Factor(k) => k as i64,
        _ => unreachable!("the default schedule is a factor"),
    };
    let interval = match d.window.interval {
        Interval::Middle => "middle",
        Interval::Latest => "latest",
    };
    let row = |name, default: Value, allowed, live, description| ParamDef { name, default, allowed, live, description };
    let seconds = |min, max, open_min| Allowed::Numbers { min, max, open_min, unit: "s" };
    vec![
        row("model", d.model.kind.name().into(), Allowed::OneOf(&ModelKind::NAMES), false, "the scene model"),
        row(
            "interval",
            interval.into(),
            Allowed::OneOf(&INTERVALS),
            false,
            "the window interval to fill: middle (the papers' setting, one sweep more latency) or latest",
        ),
        row(
            "max_gap_s",
            d.window.max_gap_s.into(),
            seconds(0.0, 3600.0, true),
            false,
            "a step longer than this and than 2.5 recent input periods starts a new window",
        ),
        row(
            "upsample_factor",
            factor.into(),
            Allowed::Integers { min: 1, max: 100 },
            true,
            "k: k-1 evenly spaced synthetic sweeps per interval",
        ),
        row(
            "output_rate_hz",
            0.0.into(),
            Allowed::Numbers { min: 0.0, max: 1000.0, open_min: false, unit: "Hz" },
            true,
            "> 0: synthetic sweeps at multiples of 1/rate (overrides upsample_factor)",
        ),
        row(
            "trigger_topic",
            "".into(),
            Allowed::Any,
            false,
            "non-empty: a synthetic sweep at each of this topic's header stamps (overrides both)",
        ),
        row(
            "trigger_queue_depth",
            (d.triggers.queue_depth as i64).into(),
            Allowed::Integers { min: 1, max: 100_000 },
            false,
            "trigger stamps kept waiting for their interval; beyond it the oldest is dropped (triggers_overflow)",
        ),
        row(
            "trigger_span_s",
            d.triggers.span_s.into(),
            seconds(0.001, 86_400.0, false),
            false,
            "a trigger stamp further than this from the newest sweep is refused (triggers_out_of_span)",
        ),
        row(
            "publish_originals",
            d.output.publish_originals.into(),
            Allowed::Any,
            true,
            "republish the real sweeps too: one uniform stream, strictly increasing stamps",
        ),
        row(
            "fill_edges",
            d.output.fill_edges.into(),
            Allowed::Any,
            false,
            "also fill the leading intervals (offline use)",
        ),
    ]
}

/// The row named `name` in `table`.
pub fn find<'a>(table: &'a [ParamDef], name: &str) -> Option<&'a ParamDef> {
    table.iter().find(|d| d.name == name)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn def(name: &str) -> ParamDef {
        find(&engine_parameters(), name).unwrap().clone()
    }

    #[test]
    fn values_are_checked_against_type_and_range() {
        assert_eq!(def("upsample_factor").check(&Value::from(3)), Ok(()));
        assert_eq!(def("upsample_factor").check(&Value::from(0)).unwrap_err(), "0 is outside 1..=100");
        assert_eq!(def("upsample_factor").check(&Value::from(2.5)).unwrap_err(), "expected a int, got 2.5");
        assert_eq!(def("max_gap_s").check(&Value::from(1)), Ok(()), "an integer for a double");
        assert_eq!(def("max_gap_s").check(&Value::from(0.0)).unwrap_err(), "0 is outside (0, 3600] s");
        assert_eq!(def("trigger_span_s").check(&Value::from(f64::NAN)).unwrap_err(), "NaN is outside 0.001..=86400 s");
        assert_eq!(
            def("interval").check(&Value::from("sideways")).unwrap_err(),
            "'sideways' is not one of middle, latest"
        );
        assert_eq!(def("publish_originals").check(&Value::from("maybe")).unwrap_err(), "expected a bool, got 'maybe'");
    }

    #[test]
    fn defaults_come_from_the_configuration_and_pass_their_own_check() {
        let table = engine_parameters();
        for d in &table {
            d.check(&d.default).unwrap_or_else(|e| panic!("{}: {e}", d.name));
        }
        assert_eq!(def("max_gap_s").default, Value::from(UpsamplerConfig::default().window.max_gap_s));
        assert_eq!(def("model").default, Value::from("rigid"));
    }
}
