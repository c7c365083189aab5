//! Parameters as ROS 2 knows them — a flat map of dotted names to values — read from params files
//! (`node_name: ros__parameters:` YAML, `/**` wildcards, nested maps flattened with dots) and `-p name:=value`,
//! and mapped onto an [`UpsamplerConfig`]. ROS-free, so `bag` and `demo` read the node's params files too.
//!
//! Engine parameters (see `config/default.yaml` for the commented list):
//! `model`, `interval`, `max_gap_s`, `upsample_factor`, `output_rate_hz`, `trigger_topic` (non-empty selects
//! trigger mode; `trigger_type` says its message type; `trigger_queue_depth` and `trigger_span_s` bound the
//! stamps waiting for their interval), `publish_originals`, `fill_edges`, and
//! `model_settings.<kind>.<…>` for the model's own settings (the YAML of `ModelSettings`, flattened).
//! Precedence of the schedule: a trigger topic, else `output_rate_hz > 0`, else `upsample_factor`.

use std::collections::BTreeMap;
use std::path::Path;

use serde_yaml::{Mapping, Value};

use super::config::UpsamplerConfig;
use super::schedule::Schedule;
use super::window::Interval;
use crate::model::{ModelKind, ModelSettings};

/// A parameter problem, with the parameter's name.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ParamError {
    #[error("{0}")]
    File(String),
    #[error("parameter '{name}': {reason}")]
    Invalid { name: String, reason: String },
}

fn invalid(name: &str, reason: impl Into<String>) -> ParamError {
    ParamError::Invalid { name: name.to_string(), reason: reason.into() }
}

/// A flat, ordered map of parameter names to YAML values.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Parameters {
    values: BTreeMap<String, Value>,
}

fn flatten(prefix: &str, value: &Value, out: &mut BTreeMap<String, Value>) {
    match value {
        Value::Mapping(map) => {
            for (k, v) in map {
                let key = match k {
                    Value::String(s) => s.clone(),
                    other => serde_yaml::to_string(other).unwrap_or_default().trim().to_string(),
                };
                let name = if prefix.is_empty() { key } else { format!("{prefix}.{key}") };
                flatten(&name, v, out);
            }
        }
        other => {
            out.insert(prefix.to_string(), other.clone());
        }
    }
}

/// Does a params-file key (`/**`, `node`, `/ns/node`, `/**/node`) address the node `fqn` (`/ns/node`)?
fn addresses(key: &str, fqn: &str) -> bool {
    let node = fqn.rsplit('/').next().unwrap_or(fqn);
    key == "/**"
        || key == "**"
        || key == node
        || key == fqn
        || key == format!("/{node}")
        || key == format!("/**/{node}")
}

impl Parameters {
    pub fn new() -> Self {
        Self::default()
    }

    /// Reads the parameters a params file gives the node `fqn` (e.g. `/lidar_upsampler` or `/ns/name`): the
    /// wildcard entries first, then the node's own, which override them.
    pub fn from_params_file(path: &Path, fqn: &str) -> Result<Self, ParamError> {
        let text = std::fs::read_to_string(path)
            .map_err(|e| ParamError::File(format!("cannot read params file {}: {e}", path.display())))?;
        Self::from_params_yaml(&text, fqn).map_err(|e| match e {
            ParamError::File(m) => ParamError::File(format!("{}: {m}", path.display())),
            other => other,
        })
    }

    pub fn from_params_yaml(text: &str, fqn: &str) -> Result<Self, ParamError> {
        let doc: Value = serde_yaml::from_str(text).map_err(|e| ParamError::File(e.to_string()))?;
        let Value::Mapping(nodes) = doc else {
            return Err(ParamError::File("expected a map of node names to `ros__parameters`".into()));
        };
        let mut params = Self::new();
        let entries: Vec<(&str, &Value)> =
            nodes.iter().filter_map(|(k, v)| k.as_str().map(|k| (k, v))).filter(|(k, _)| addresses(k, fqn)).collect();
        let wildcard_first =
            entries.iter().filter(|(k, _)| k.contains("**")).chain(entries.iter().filter(|(k, _)| !k.contains("**")));
        for (key, entry) in wildcard_first {
            let p = entry
                .get("ros__parameters")
                .ok_or_else(|| ParamError::File(format!("entry '{key}' has no ros__parameters")))?;
            flatten("", p, &mut params.values);
        }
        Ok(params)
    }

    /// Sets a parameter from `name:=value` text (the value is read as YAML: `2`, `2.0`, `true`, `middle`).
    pub fn set_from_text(&mut self, assignment: &str) -> Result<(), ParamError> {
        let (name, value) = assignment
            .split_once(":=")
            .ok_or_else(|| ParamError::File(format!("'{assignment}' is not name:=value")))?;
        let value: Value = serde_yaml::from_str(value).unwrap_or_else(|_| Value::String(value.to_string()));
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

    /// The parameters under `prefix.` rebuilt as a nested YAML map.
    fn nested(&self, prefix: &str) -> Value {
        let mut root = Mapping::new();
        for (name, value) in &self.values {
            let Some(rest) = name.strip_prefix(prefix).and_then(|r| r.strip_prefix('.')) else { continue };
            let mut node = &mut root;
            let parts: Vec<&str> = rest.split('.').collect();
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

/// The engine parameters this module reads; others (topics, QoS, …) belong to the door that runs the engine.
pub const ENGINE_PARAMETERS: [&str; 11] = [
    "model",
    "interval",
    "max_gap_s",
    "upsample_factor",
    "output_rate_hz",
    "trigger_topic",
    "trigger_type",
    "trigger_queue_depth",
    "trigger_span_s",
    "publish_originals",
    "fill_edges",
];

/// Is `name` an engine parameter (including `model_settings.…`)?
pub fn is_engine_parameter(name: &str) -> bool {
    ENGINE_PARAMETERS.contains(&name) || name.starts_with("model_settings.")
}

impl UpsamplerConfig {
    /// The configuration `params` describe, starting from `base` (whose values stand where a parameter is unset).
    pub fn from_parameters(base: &UpsamplerConfig, params: &Parameters) -> Result<UpsamplerConfig, ParamError> {
        let mut c = base.clone();
        if let Some(model) = params.string("model")? {
            c.model.kind = <ModelKind as clap::ValueEnum>::from_str(&model, true).map_err(|_| {
                let names: Vec<String> =
                    <ModelKind as clap::ValueEnum>::value_variants().iter().map(|k| k.name().to_string()).collect();
                invalid("model", format!("'{model}' is not one of {}", names.join(", ")))
            })?;
        }
        if let Some(interval) = params.string("interval")? {
            c.window.interval = match interval.as_str() {
                "middle" => Interval::Middle,
                "latest" => Interval::Latest,
                other => return Err(invalid("interval", format!("'{other}' is not middle or latest"))),
            };
        }
        if let Some(gap) = params.f64("max_gap_s")? {
            if gap.is_nan() || gap <= 0.0 {
                return Err(invalid("max_gap_s", "must be > 0"));
            }
            c.window.max_gap_s = gap;
        }
        let factor = params.i64("upsample_factor")?;
        if let Some(k) = factor {
            if !(1..=100).contains(&k) {
                return Err(invalid("upsample_factor", "must lie in 1..=100"));
            }
        }
        let rate = params.f64("output_rate_hz")?;
        if let Some(hz) = rate {
            if !(0.0..=1000.0).contains(&hz) {
                return Err(invalid("output_rate_hz", "must lie in 0..=1000 (0: off)"));
            }
        }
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
            let range = super::config::TRIGGER_QUEUE_RANGE;
            c.triggers.queue_depth = usize::try_from(depth).ok().filter(|d| range.contains(d)).ok_or_else(|| {
                invalid("trigger_queue_depth", format!("{depth} is outside {}..={}", range.start(), range.end()))
            })?;
        }
        if let Some(span) = params.f64("trigger_span_s")? {
            let range = super::config::TRIGGER_SPAN_RANGE;
            if !range.contains(&span) {
                return Err(invalid(
                    "trigger_span_s",
                    format!("{span} is outside {}..={} s", range.start(), range.end()),
                ));
            }
            c.triggers.span_s = span;
        }
        if let Some(on) = params.bool("publish_originals")? {
            c.output.publish_originals = on;
        }
        if let Some(on) = params.bool("fill_edges")? {
            c.output.fill_edges = on;
        }
        let nested = params.nested("model_settings");
        if nested.as_mapping().is_some_and(|m| !m.is_empty()) {
            let mut merged = serde_yaml::to_value(&c.model.settings).expect("settings serialise");
            merge_yaml(&mut merged, &nested);
            c.model.settings = serde_yaml::from_value::<ModelSettings>(merged)
                .map_err(|e| invalid("model_settings", e.to_string()))?;
        }
        c.model.settings.validate().map_err(|e| invalid(&e.name, e.reason))?;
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

    const FILE: &str = r#"
/**:
  ros__parameters:
    interval: latest
    upsample_factor: 4
    model_settings:
      rigid:
        icp: { voxel: 0.3 }
lidar_upsampler:
  ros__parameters:
    interval: middle
    publish_originals: true
other_node:
  ros__parameters:
    model: nearest
"#;

    #[test]
    fn params_file_wildcards_nesting_and_precedence() {
        let p = Parameters::from_params_yaml(FILE, "/lidar_upsampler").unwrap();
        assert_eq!(p.string("interval").unwrap().as_deref(), Some("middle"));
        assert_eq!(p.f64("model_settings.rigid.icp.voxel").unwrap(), Some(0.3));
        assert!(p.get("model").is_none(), "other_node's parameters do not apply");
        let c = UpsamplerConfig::from_parameters(&UpsamplerConfig::default(), &p).unwrap();
        assert_eq!(c.window.interval, Interval::Middle);
        assert_eq!(c.schedule, Schedule::Factor(4));
        assert!(c.output.publish_originals);
        assert_eq!(c.model.settings.rigid.icp.voxel, 0.3);
        // Under a namespace the node-specific entry still applies by its name.
        let q = Parameters::from_params_yaml(FILE, "/robot/lidar_upsampler").unwrap();
        assert_eq!(q.bool("publish_originals").unwrap(), Some(true));
    }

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
    fn bad_values_name_the_parameter() {
        for (text, name) in [
            ("interval:=sideways", "interval"),
            ("upsample_factor:=0", "upsample_factor"),
            ("max_gap_s:=-1", "max_gap_s"),
            ("model:=magic", "model"),
            ("publish_originals:=maybe", "publish_originals"),
            ("model_settings.rigid.icp.voxle:=1", "model_settings"),
        ] {
            let mut p = Parameters::new();
            p.set_from_text(text).unwrap();
            let err = UpsamplerConfig::from_parameters(&UpsamplerConfig::default(), &p).unwrap_err();
            assert!(matches!(&err, ParamError::Invalid { name: n, .. } if n == name), "{text}: {err}");
        }
    }
}
