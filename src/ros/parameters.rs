//! The node's ROS parameters: which exist (the engine's, from `pipeline::params`, the model settings flattened
//! to `model_settings.<kind>.<…>`, and the node's own QoS/queue/diagnostics settings), their descriptions, types
//! and defaults, how command-line and params-file values become declared values, and which may change at
//! runtime (the schedule — `upsample_factor`, `output_rate_hz` — and `publish_originals`; the rest is read-only
//! once the node runs, because it would need new DDS entities or a new model).

use ros2_client::ParameterValue;
use serde_yaml::Value;

use crate::model::ModelSettings;
use crate::pipeline::params::is_engine_parameter;
use crate::pipeline::{ParamError, Parameters, UpsamplerConfig};

use super::msgs;

/// One declared parameter.
#[derive(Debug, Clone, PartialEq)]
pub struct ParamSpec {
    pub name: String,
    pub default: ParameterValue,
    pub description: String,
    /// Can it change while the node runs?
    pub live: bool,
}

fn spec(name: &str, default: ParameterValue, description: &str, live: bool) -> ParamSpec {
    ParamSpec { name: name.to_string(), default, description: description.to_string(), live }
}

/// The node's own parameters (not the engine's), with defaults.
pub const NODE_PARAMETERS: [&str; 6] =
    ["input_qos_depth", "output_qos_depth", "output_reliability", "queue_depth", "diagnostics_period_s", "odom_frame"];

/// Every parameter the node declares, in a stable order. `use_sim_time` is declared by ros2-client itself.
pub fn specs() -> Vec<ParamSpec> {
    use ParameterValue::{Boolean, Double, Integer, String as Str};
    let d = UpsamplerConfig::default();
    let factor = match d.schedule {
        crate::pipeline::Schedule::Factor(k) => k as i64,
        _ => 2,
    };
    let mut out = vec![
        spec("model", Str(d.model.kind.name().into()), "scene model: nearest, rigid, neuralpci, …", false),
        spec(
            "interval",
            Str("middle".into()),
            "window interval to fill: middle (papers, +1 sweep latency) or latest",
            false,
        ),
        spec(
            "max_gap_s",
            Double(d.window.max_gap_s),
            "a step between sweeps longer than this (s) resets the window",
            false,
        ),
        spec(
            "upsample_factor",
            Integer(factor),
            "k: k-1 evenly spaced synthetic sweeps between two real ones (1..=100)",
            true,
        ),
        spec("output_rate_hz", Double(0.0), "synthetic sweeps at multiples of 1/rate (0: use upsample_factor)", true),
        spec("trigger_topic", Str(String::new()), "non-empty: synthetic sweeps at this topic's header stamps", false),
        spec(
            "trigger_type",
            Str(msgs::TRIGGER_TYPES[0].into()),
            "trigger message type: Image, CompressedImage, CameraInfo or PointCloud2",
            false,
        ),
        spec(
            "trigger_queue_depth",
            Integer(d.triggers.queue_depth as i64),
            "trigger stamps kept waiting for their interval; the oldest are dropped beyond this (1..=100000)",
            false,
        ),
        spec(
            "trigger_span_s",
            Double(d.triggers.span_s),
            "trigger stamps further than this (s) from the newest sweep are refused (0.001..=86400)",
            false,
        ),
        spec(
            "publish_originals",
            Boolean(d.output.publish_originals),
            "republish the real sweeps so points_out is one uniform stream",
            true,
        ),
        spec(
            "fill_edges",
            Boolean(d.output.fill_edges),
            "also fill the intervals before the first window (offline use)",
            false,
        ),
        spec("input_qos_depth", Integer(5), "points_in history depth (best effort, keep last)", false),
        spec(
            "output_qos_depth",
            Integer(10),
            "points_out history depth (keep last; bounds a reliable writer's memory)",
            false,
        ),
        spec("output_reliability", Str("reliable".into()), "points_out reliability: reliable or best_effort", false),
        spec("queue_depth", Integer(8), "sweeps queued for the worker; the oldest are dropped beyond this", false),
        spec("diagnostics_period_s", Double(1.0), "period of /diagnostics (s, node clock)", false),
        spec(
            "odom_frame",
            Str(String::new()),
            "fixed frame of the sensor's poses from /tf and /tf_static ('': register the sweeps)",
            false,
        ),
    ];
    let settings = serde_yaml::to_value(ModelSettings::default()).expect("settings serialise");
    let mut flat = Vec::new();
    flatten("model_settings", &settings, &mut flat);
    for (name, value) in flat {
        if let Some(default) = to_parameter_value(&value) {
            out.push(spec(&name, default, "model setting (see the model's YAML settings)", false));
        }
    }
    out
}

fn flatten(prefix: &str, value: &Value, out: &mut Vec<(String, Value)>) {
    match value {
        Value::Mapping(map) => {
            for (k, v) in map {
                if let Some(k) = k.as_str() {
                    flatten(&format!("{prefix}.{k}"), v, out);
                }
            }
        }
        other => out.push((prefix.to_string(), other.clone())),
    }
}

/// A YAML value as a ROS parameter value (maps and mixed sequences have none).
pub fn to_parameter_value(value: &Value) -> Option<ParameterValue> {
    Some(match value {
        Value::Bool(b) => ParameterValue::Boolean(*b),
        Value::Number(n) if n.is_i64() => ParameterValue::Integer(n.as_i64()?),
        Value::Number(n) => ParameterValue::Double(n.as_f64()?),
        Value::String(s) => ParameterValue::String(s.clone()),
        Value::Null => ParameterValue::NotSet,
        Value::Sequence(items) if items.iter().all(Value::is_bool) => {
            ParameterValue::BooleanArray(items.iter().filter_map(Value::as_bool).collect())
        }
        Value::Sequence(items) if items.iter().all(Value::is_i64) => {
            ParameterValue::IntegerArray(items.iter().filter_map(Value::as_i64).collect())
        }
        Value::Sequence(items) if items.iter().all(Value::is_number) => {
            ParameterValue::DoubleArray(items.iter().filter_map(Value::as_f64).collect())
        }
        Value::Sequence(items) if items.iter().all(Value::is_string) => {
            ParameterValue::StringArray(items.iter().filter_map(|v| v.as_str().map(str::to_string)).collect())
        }
        _ => return None,
    })
}

/// A ROS parameter value as YAML.
pub fn to_yaml(value: &ParameterValue) -> Value {
    match value {
        ParameterValue::NotSet => Value::Null,
        ParameterValue::Boolean(b) => Value::Bool(*b),
        ParameterValue::Integer(i) => Value::from(*i),
        ParameterValue::Double(f) => Value::from(*f),
        ParameterValue::String(s) => Value::String(s.clone()),
        ParameterValue::ByteArray(v) => Value::Sequence(v.iter().map(|&b| Value::from(b)).collect()),
        ParameterValue::BooleanArray(v) => Value::Sequence(v.iter().map(|&b| Value::Bool(b)).collect()),
        ParameterValue::IntegerArray(v) => Value::Sequence(v.iter().map(|&i| Value::from(i)).collect()),
        ParameterValue::DoubleArray(v) => Value::Sequence(v.iter().map(|&f| Value::from(f)).collect()),
        ParameterValue::StringArray(v) => Value::Sequence(v.iter().map(|s| Value::String(s.clone())).collect()),
    }
}

/// Coerces `value` to the type of `declared` where ROS users expect it (an integer given for a double).
fn coerce(declared: &ParameterValue, value: ParameterValue) -> ParameterValue {
    match (declared, value) {
        (ParameterValue::Double(_), ParameterValue::Integer(i)) => ParameterValue::Double(i as f64),
        (_, v) => v,
    }
}

/// The node's own settings.
#[derive(Debug, Clone, PartialEq)]
pub struct NodeSettings {
    pub input_qos_depth: usize,
    pub output_qos_depth: usize,
    pub output_reliable: bool,
    pub queue_depth: usize,
    pub diagnostics_period_s: f64,
    /// Full type name of the trigger topic.
    pub trigger_type: &'static str,
    pub trigger_topic: Option<String>,
    /// The fixed frame in which `/tf` gives the sensor's pose; `None`: ego-motion by registration.
    pub odom_frame: Option<String>,
}

fn invalid(name: &str, reason: &str) -> ParamError {
    ParamError::Invalid { name: name.to_string(), reason: reason.to_string() }
}

fn depth(params: &Parameters, name: &str, default: usize) -> Result<usize, ParamError> {
    match params.i64(name)? {
        None => Ok(default),
        Some(d) if (1..=10_000).contains(&d) => Ok(d as usize),
        Some(_) => Err(invalid(name, "must lie in 1..=10000")),
    }
}

impl NodeSettings {
    pub fn from_parameters(params: &Parameters) -> Result<Self, ParamError> {
        let output_reliable = match params.string("output_reliability")?.as_deref() {
            None | Some("reliable") => true,
            Some("best_effort") => false,
            Some(_) => return Err(invalid("output_reliability", "must be reliable or best_effort")),
        };
        let diagnostics_period_s = params.f64("diagnostics_period_s")?.unwrap_or(1.0);
        if !(diagnostics_period_s > 0.0 && diagnostics_period_s <= 3600.0) {
            return Err(invalid("diagnostics_period_s", "must lie in (0, 3600]"));
        }
        let trigger_type = match params.string("trigger_type")? {
            None => msgs::TRIGGER_TYPES[0],
            Some(t) => msgs::trigger_type(&t).ok_or_else(|| {
                invalid("trigger_type", &format!("'{t}' is not one of {}", msgs::TRIGGER_TYPES.join(", ")))
            })?,
        };
        let odom_frame = params.string("odom_frame")?.filter(|f| !f.is_empty());
        if let Some(frame) = &odom_frame {
            if frame.starts_with('/') || frame.chars().any(char::is_whitespace) {
                return Err(invalid(
                    "odom_frame",
                    &format!("'{frame}' is not a tf2 frame id (no leading '/', no whitespace)"),
                ));
            }
        }
        Ok(Self {
            input_qos_depth: depth(params, "input_qos_depth", 5)?,
            output_qos_depth: depth(params, "output_qos_depth", 10)?,
            output_reliable,
            queue_depth: depth(params, "queue_depth", 8)?,
            diagnostics_period_s,
            trigger_type,
            trigger_topic: params.string("trigger_topic")?.filter(|t| !t.is_empty()),
            odom_frame,
        })
    }
}

/// Everything the parameters say, checked.
#[derive(Debug, Clone)]
pub struct Resolved {
    pub engine: UpsamplerConfig,
    pub node: NodeSettings,
    /// The declared parameters with their start values (defaults overridden by the command line and files).
    pub declared: Vec<(ParamSpec, ParameterValue)>,
    /// Values given that name no declared parameter (ignored, as rclcpp does).
    pub unknown: Vec<String>,
    /// `use_sim_time` as given (ros2-client declares it).
    pub use_sim_time: bool,
}

/// Checks the effective parameters and works out the declared values.
pub fn resolve(params: &Parameters) -> Result<Resolved, ParamError> {
    let engine = UpsamplerConfig::from_parameters(&UpsamplerConfig::default(), params)?;
    let node = NodeSettings::from_parameters(params)?;
    let use_sim_time = params.bool("use_sim_time")?.unwrap_or(false);
    // Built once: the model settings' defaults are serialised to list them, which a live `set_parameters`
    // (resolved afresh each time) need not repeat.
    static SPECS: std::sync::OnceLock<Vec<ParamSpec>> = std::sync::OnceLock::new();
    let specs = SPECS.get_or_init(specs);
    let mut declared = Vec::with_capacity(specs.len());
    for s in specs.iter().cloned() {
        let value = match params.get(&s.name) {
            Some(v) => {
                let v = to_parameter_value(v).ok_or_else(|| invalid(&s.name, "not a parameter value"))?;
                let v = coerce(&s.default, v);
                if std::mem::discriminant(&v) != std::mem::discriminant(&s.default) {
                    return Err(invalid(&s.name, &format!("expected a value like {:?}, got {v:?}", s.default)));
                }
                v
            }
            None => s.default.clone(),
        };
        declared.push((s, value));
    }
    let unknown = params
        .names()
        .filter(|n| *n != "use_sim_time" && !declared.iter().any(|(s, _)| s.name == *n))
        .map(str::to_string)
        .collect();
    Ok(Resolved { engine, node, declared, unknown, use_sim_time })
}

/// Is `name` one of the node's parameters (engine, model settings, node's own, `use_sim_time`)?
pub fn is_node_parameter(name: &str) -> bool {
    is_engine_parameter(name) || NODE_PARAMETERS.contains(&name) || name == "use_sim_time"
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::pipeline::Schedule;

    #[test]
    fn specs_cover_the_engine_and_model_settings() {
        let specs = specs();
        for name in crate::pipeline::params::ENGINE_PARAMETERS {
            assert!(specs.iter().any(|s| s.name == name), "{name} declared");
        }
        assert!(specs.iter().any(|s| s.name == "model_settings.rigid.icp.voxel"));
        assert!(specs.iter().all(|s| is_node_parameter(&s.name)));
        let live: Vec<&str> = specs.iter().filter(|s| s.live).map(|s| s.name.as_str()).collect();
        assert_eq!(live, ["upsample_factor", "output_rate_hz", "publish_originals"]);
    }

    #[test]
    fn resolve_coerces_checks_and_reports_unknown_names() {
        let mut p = Parameters::new();
        for a in ["upsample_factor:=3", "max_gap_s:=1", "trigger_type:=CameraInfo", "bogus:=1", "use_sim_time:=true"] {
            p.set_from_text(a).unwrap();
        }
        let r = resolve(&p).unwrap();
        assert_eq!(r.engine.schedule, Schedule::Factor(3));
        assert_eq!(r.node.trigger_type, "sensor_msgs/msg/CameraInfo");
        assert!(r.use_sim_time);
        assert_eq!(r.unknown, vec!["bogus".to_string()]);
        let gap = r.declared.iter().find(|(s, _)| s.name == "max_gap_s").unwrap();
        assert_eq!(gap.1, ParameterValue::Double(1.0));
        for bad in [
            "output_reliability:=maybe",
            "queue_depth:=0",
            "trigger_type:=Imu",
            "upsample_factor:=two",
            "odom_frame:=/odom",
        ] {
            let mut p = Parameters::new();
            p.set_from_text(bad).unwrap();
            assert!(resolve(&p).is_err(), "{bad}");
        }
    }

    #[test]
    fn yaml_and_parameter_values_convert_both_ways() {
        for v in [
            ParameterValue::Boolean(true),
            ParameterValue::Integer(-3),
            ParameterValue::Double(0.25),
            ParameterValue::String("x".into()),
            ParameterValue::DoubleArray(vec![1.5, 2.0]),
            ParameterValue::StringArray(vec!["a".into()]),
        ] {
            assert_eq!(to_parameter_value(&to_yaml(&v)), Some(v));
        }
    }
}
