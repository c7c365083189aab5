//! Parameters as ROS 2 knows them — a flat map of dotted names to values, as params files (read by
//! `params_file`, on the door side) and `-p name:=value` give them — mapped onto an [`UpsamplerConfig`].
//!
//! The engine parameters are the rows of `param_table`, checked against them here: the engine's own, and the
//! model's settings by their blocks (`ego_motion.…`, `objects.…`, `residual.…`, `assembly.…`: the YAML of
//! `ModelSettings`, flattened).
//! Precedence of the schedule: a trigger topic, else `output_rate_hz > 0`, else `upsample_factor`.

use std::collections::BTreeMap;
use std::sync::OnceLock;

use serde_norway::{Mapping, Value};

use super::config::UpsamplerConfig;
use super::param_table::{engine_parameters, find};
use super::schedule::Schedule;
use super::window::Interval;
use crate::model::{ModelKind, ModelSettings};
use crate::schema::{InvalidSetting, Setting};

/// A parameter problem, with the parameter's name.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ParamError {
    #[error("{0}")]
    File(String),
    #[error("parameter '{name}': {reason}")]
    Invalid { name: String, reason: String },
}

impl From<InvalidSetting> for ParamError {
    fn from(e: InvalidSetting) -> Self {
        ParamError::Invalid { name: e.name, reason: e.reason }
    }
}

fn invalid(name: &str, reason: impl Into<String>) -> ParamError {
    ParamError::Invalid { name: name.to_string(), reason: reason.into() }
}

/// A flat, ordered map of parameter names to YAML values.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Parameters {
    values: BTreeMap<String, Value>,
}

impl Parameters {
    pub fn new() -> Self {
        Self::default()
    }

    /// Sets a parameter from `name:=value` text (the value is read as YAML: `2`, `2.0`, `true`, `middle`).
    pub fn set_from_text(&mut self, assignment: &str) -> Result<(), ParamError> {
        let (name, value) = assignment
            .split_once(":=")
            .ok_or_else(|| ParamError::File(format!("'{assignment}' is not name:=value")))?;
        let value: Value = serde_norway::from_str(value).unwrap_or_else(|_| Value::String(value.to_string()));
        self.values.insert(name.to_string(), value);
        Ok(())
    }

    pub fn set(&mut self, name: &str, value: Value) {
        self.values.insert(name.to_string(), value);
    }

    pub fn get(&self, name: &str) -> Option<&Value> {
        self.values.get(name)
    }

    pub fn names(&self) -> impl Iterator<Item = &str> {
        self.values.keys().map(String::as_str)
    }

    /// Extends (overrides) these parameters with `other`'s.
    pub fn merge(&mut self, other: &Parameters) {
        self.values.extend(other.values.iter().map(|(k, v)| (k.clone(), v.clone())));
    }

    pub fn f64(&self, name: &str) -> Result<Option<f64>, ParamError> {
        self.get(name)
            .map(|v| v.as_f64().ok_or_else(|| invalid(name, format!("expected a number, got {v:?}"))))
            .transpose()
    }

    pub fn i64(&self, name: &str) -> Result<Option<i64>, ParamError> {
        self.get(name)
            .map(|v| v.as_i64().ok_or_else(|| invalid(name, format!("expected an integer, got {v:?}"))))
            .transpose()
    }

    pub fn bool(&self, name: &str) -> Result<Option<bool>, ParamError> {
        self.get(name)
            .map(|v| v.as_bool().ok_or_else(|| invalid(name, format!("expected true or false, got {v:?}"))))
            .transpose()
    }

    pub fn string(&self, name: &str) -> Result<Option<String>, ParamError> {
        self.get(name)
            .map(|v| match v {
                Value::String(s) => Ok(s.clone()),
                other => Err(invalid(name, format!("expected a string, got {other:?}"))),
            })
            .transpose()
    }

    /// The parameters `keep` picks rebuilt as a nested YAML map.
    fn nested(&self, keep: impl Fn(&str) -> bool) -> Value {
        let mut root = Mapping::new();
        for (name, value) in self.values.iter().filter(|(name, _)| keep(name)) {
            let mut node = &mut root;
            let parts: Vec<&str> = name.split('.').collect();
            for part in &parts[..parts.len() - 1] {
                let key = Value::String(part.to_string());
                if !node.get(&key).is_some_and(Value::is_mapping) {
                    node.insert(key.clone(), Value::Mapping(Mapping::new()));
                }
                node = node.get_mut(&key).and_then(Value::as_mapping_mut).expect("just inserted");
            }
            node.insert(Value::String(parts[parts.len() - 1].to_string()), value.clone());
        }
        Value::Mapping(root)
    }
}

/// The engine's rows of the parameter table, built once.
pub fn engine_table() -> &'static [Setting] {
    static TABLE: OnceLock<Vec<Setting>> = OnceLock::new();
    TABLE.get_or_init(engine_parameters)
}

/// The blocks of the model's settings, the first part of their names.
pub const MODEL_BLOCKS: [&str; 4] = ["ego_motion", "objects", "residual", "assembly"];

/// Is `name` inside one of the model settings' blocks (a setting of it or not)?
fn in_model_block(name: &str) -> bool {
    name.split_once('.').is_some_and(|(block, _)| MODEL_BLOCKS.contains(&block))
}

/// Is `name` an engine parameter (its own, or a model setting)?
pub fn is_engine_parameter(name: &str) -> bool {
    find(engine_table(), name).is_some()
}

/// Checks every parameter of `table` that `params` sets against its row (type and allowed values).
pub fn check_against(table: &[Setting], params: &Parameters) -> Result<(), ParamError> {
    for row in table {
        if let Some(value) = params.get(&row.name) {
            row.check(value)?;
        }
    }
    Ok(())
}

impl UpsamplerConfig {
    /// The configuration `params` describe, starting from `base` (whose values stand where a parameter is unset).
    /// Every engine parameter is checked against its row of the table first.
    pub fn from_parameters(base: &UpsamplerConfig, params: &Parameters) -> Result<UpsamplerConfig, ParamError> {
        // A name inside a model block that is no setting is a typo: refused, as a params file's would be.
        if let Some(name) = params.names().find(|n| in_model_block(n) && !is_engine_parameter(n)) {
            return Err(invalid(name, "no such setting (docs/parameters.md lists them)"));
        }
        check_against(engine_table(), params)?;
        let mut c = base.clone();
        if let Some(model) = params.string("model")? {
            c.model.kind = model.parse::<ModelKind>().map_err(|reason| invalid("model", reason))?;
        }
        if let Some(interval) = params.string("interval")? {
            c.window.interval = interval.parse::<Interval>().map_err(|reason| invalid("interval", reason))?;
        }
        if let Some(horizon) = params.f64("forecast_horizon_s")? {
            c.window.forecast_horizon_s = horizon;
        }
        if let Some(gap) = params.f64("max_gap_s")? {
            c.window.max_gap_s = gap;
        }
        let factor = params.i64("upsample_factor")?;
        let rate = params.f64("output_rate_hz")?;
        let trigger = params.string("trigger_topic")?.filter(|t| !t.is_empty());
        c.schedule = match (trigger, rate, factor) {
            (Some(_), _, _) => Schedule::Trigger,
            (None, Some(hz), _) if hz > 0.0 => Schedule::RateHz(hz),
            (None, _, Some(k)) => Schedule::Factor(k as u32),
            (None, _, None) => match base.schedule {
                Schedule::Trigger => Schedule::Factor(2),
                other => other,
            },
        };
        if let Some(depth) = params.i64("trigger_queue_depth")? {
            c.triggers.queue_depth = depth as usize;
        }
        if let Some(span) = params.f64("trigger_span_s")? {
            c.triggers.span_s = span;
        }
        if let Some(on) = params.bool("publish_originals")? {
            c.output.publish_originals = on;
        }
        if let Some(on) = params.bool("fill_edges")? {
            c.output.fill_edges = on;
        }
        let nested = params.nested(in_model_block);
        if nested.as_mapping().is_some_and(|m| !m.is_empty()) {
            let mut merged = serde_norway::to_value(c.model.settings).expect("settings serialise");
            merge_yaml(&mut merged, &nested);
            c.model.settings = serde_norway::from_value::<ModelSettings>(merged)
                .map_err(|e| invalid("model settings", e.to_string()))?;
        }
        c.model.settings.validate()?;
        Ok(c)
    }
}

fn merge_yaml(base: &mut Value, overlay: &Value) {
    match (base, overlay) {
        (Value::Mapping(b), Value::Mapping(o)) => {
            for (k, v) in o {
                match b.get_mut(k) {
                    Some(existing) => merge_yaml(existing, v),
                    None => {
                        b.insert(k.clone(), v.clone());
                    }
                }
            }
        }
        (b, o) => *b = o.clone(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn command_line_values_and_schedule_precedence() {
        let mut p = Parameters::new();
        p.set_from_text("output_rate_hz:=20.0").unwrap();
        p.set_from_text("upsample_factor:=3").unwrap();
        let c = UpsamplerConfig::from_parameters(&UpsamplerConfig::default(), &p).unwrap();
        assert_eq!(c.schedule, Schedule::RateHz(20.0));
        p.set_from_text("trigger_topic:=/camera/image_raw").unwrap();
        let c = UpsamplerConfig::from_parameters(&UpsamplerConfig::default(), &p).unwrap();
        assert_eq!(c.schedule, Schedule::Trigger);
    }

    #[test]
    fn model_settings_are_read_by_their_blocks() {
        let mut p = Parameters::new();
        p.set_from_text("assembly.blend.radius:=1").unwrap();
        p.set_from_text("ego_motion.icp.voxel:=0.5").unwrap();
        let c = UpsamplerConfig::from_parameters(&UpsamplerConfig::default(), &p).unwrap();
        assert_eq!((c.model.settings.assembly.blend.radius, c.model.settings.ego_motion.icp.voxel), (1.0, 0.5));
        assert_eq!(c.model.settings.assembly.blend.neighbors, ModelSettings::default().assembly.blend.neighbors);
    }

    #[test]
    fn bad_values_name_the_parameter() {
        for (text, name) in [
            ("interval:=sideways", "interval"),
            ("upsample_factor:=0", "upsample_factor"),
            ("max_gap_s:=-1", "max_gap_s"),
            ("model:=magic", "model"),
            ("publish_originals:=maybe", "publish_originals"),
            ("ego_motion.icp.voxle:=1", "ego_motion.icp.voxle"),
            ("ego_motion.icp.voxel:=0", "ego_motion.icp.voxel"),
            ("assembly.blend.neighbors:=2.5", "assembly.blend.neighbors"),
        ] {
            let mut p = Parameters::new();
            p.set_from_text(text).unwrap();
            let err = UpsamplerConfig::from_parameters(&UpsamplerConfig::default(), &p).unwrap_err();
            assert!(matches!(&err, ParamError::Invalid { name: n, .. } if n == name), "{text}: {err}");
        }
    }
}
