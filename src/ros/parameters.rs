//! The node's ROS parameters: which exist (the engine's and the model's settings, from `pipeline::params`, and the
//! node's own QoS/queue/diagnostics settings), their descriptions, types, ranges and defaults, how command-line and params-file values become declared values, and which may change at
//! runtime (the schedule — `upsample_factor`, `output_rate_hz` — and `publish_originals`; the rest is read-only
//! once the node runs, because it would need new DDS entities or a new model).

use ros2_client::ParameterValue;
use serde_norway::Value;

use crate::pipeline::param_table::find;
use crate::pipeline::params::{check_against, engine_table, is_engine_parameter};
use crate::pipeline::{ParamError, Parameters, UpsamplerConfig};
use crate::schema::{above, count, one_of, text, Allowed, ParamType, Setting};

use super::msgs;

/// One declared parameter.
#[derive(Debug, Clone, PartialEq)]
pub struct ParamSpec {
    pub name: String,
    pub default: ParameterValue,
    pub description: String,
    /// Can it change while the node runs?
    pub live: bool,
    /// The values it accepts besides its type (`describe_parameters` gives the numeric ranges).
    pub allowed: Allowed,
    /// The unit of its value.
    pub unit: &'static str,
}

impl ParamSpec {
    fn from_row(row: &Setting) -> Self {
        let default = match (&row.default, row.kind()) {
            // An empty list has no element type of its own.
            (Value::Sequence(items), ParamType::StringArray) => {
                ParameterValue::StringArray(items.iter().filter_map(|v| v.as_str().map(str::to_string)).collect())
            }
            (value, _) => to_parameter_value(value).expect("table defaults are parameter values"),
        };
        ParamSpec {
            name: row.name.clone(),
            default,
            description: row.description.to_string(),
            live: row.live,
            allowed: row.allowed,
            unit: row.unit,
        }
    }
}

/// Inputs one node serves at most.
pub const MAX_INPUTS: usize = 16;

/// The allowed `output_reliability` values.
const RELIABILITIES: [&str; 2] = ["reliable", "best_effort"];

/// The node's own rows of the parameter table (the engine's are `pipeline::engine_parameters`), defaults from
/// [`NodeSettings::default`].
pub fn node_parameters() -> Vec<Setting> {
    let d = NodeSettings::default();
    let depth = count(1, 10_000);
    vec![
        Setting::new(
            "inputs",
            Value::Sequence(Vec::new()),
            text("a list of topic names; empty: the one input points_in"),
            "Several LiDARs in one node: their input topics, each with its own window and schedule and its output on \
             the input's name + /upsampled (remappable), one worker fitting them in turn; empty: the one input \
             points_in -> points_out.",
        ),
        Setting::new(
            "trigger_type",
            d.trigger_type.into(),
            one_of(&msgs::TRIGGER_TYPE_NAMES),
            "The trigger topic's message type (only its header is read); the short name will do.",
        ),
        Setting::new(
            "input_qos_depth",
            (d.input_qos_depth as i64).into(),
            depth.advanced(),
            "points_in history depth (best effort, keep last).",
        ),
        Setting::new(
            "output_qos_depth",
            (d.output_qos_depth as i64).into(),
            depth.advanced(),
            "points_out history depth (keep last: the clouds kept for a reader that lags).",
        ),
        Setting::new(
            "output_reliability",
            (if d.output_reliable { "reliable" } else { "best_effort" }).into(),
            one_of(&RELIABILITIES),
            "points_out reliability: best_effort keeps only output_qos_depth clouds for a slow reader.",
        ),
        Setting::new(
            "queue_depth",
            (d.queue_depth as i64).into(),
            depth.advanced(),
            "Sweeps queued for the worker; beyond it the oldest is dropped.",
        ),
        Setting::new(
            "diagnostics_period_s",
            d.diagnostics_period_s.into(),
            above(0.0, 3600.0).unit("s").advanced(),
            "The /diagnostics period (node clock).",
        ),
        Setting::new(
            "odom_frame",
            "".into(),
            text("a tf2 frame id; empty: registration"),
            "Non-empty: ego-motion from /tf and /tf_static, the sensor's pose in this fixed frame; empty: the \
             sweeps are registered.",
        ),
    ]
}

/// The node's rows, built once.
pub fn node_table() -> &'static [Setting] {
    static TABLE: std::sync::OnceLock<Vec<Setting>> = std::sync::OnceLock::new();
    TABLE.get_or_init(node_parameters)
}

/// Every parameter the node declares, in a stable order: the engine's rows (its own, then the model settings)
/// and the node's. `use_sim_time` is declared by ros2-client itself.
pub fn specs() -> Vec<ParamSpec> {
    engine_table().iter().chain(node_table()).map(ParamSpec::from_row).collect()
}

/// The groups of the parameter page: a title, what the group is, and which names it holds.
const GROUPS: [(&str, &str, &str); 6] = [
    ("Engine", "What the node makes: the model, the interval it fills, the schedule of synthetic sweeps.", ""),
    ("Node", "Topics, QoS, queues, diagnostics and ego-motion from `/tf`.", "node"),
    ("Ego-motion (`ego_motion.*`)", "The window's poses: registration of consecutive sweeps.", "ego_motion"),
    ("Moving objects (`objects.*`)", "The learned models' objects that moved, registered as wholes.", "objects"),
    ("Learned residual (`residual.*`)", "The learned models' network and its fit per window.", "residual"),
    ("Assembly (`assembly.*`)", "How every model but copy-nearest draws the sweep at t.", "assembly"),
];

/// A default as the parameter page writes it.
fn shown_default(value: &Value) -> String {
    match value {
        Value::String(s) if s.is_empty() => "\"\"".to_string(),
        Value::String(s) => s.clone(),
        Value::Number(n) if n.is_f64() => format!("{:?}", n.as_f64().expect("f64")),
        Value::Sequence(items) if items.is_empty() => "[]".to_string(),
        other => serde_norway::to_string(other).unwrap_or_default().trim().to_string(),
    }
}

/// docs/parameters.md: every parameter of the node by group (basic, then advanced), written from the table.
pub fn parameters_markdown() -> String {
    let mut out = String::from(
        "# Parameters\n\n\
         <!-- Generated by `lidar_upsampler params > docs/parameters.md` from the parameter table; a test keeps it \
         equal. -->\n\n\
         Every parameter of the node, with its default, the values it allows and what it does. Set them with \
         `-p name:=value` or a params file (`--params-file`; `config/` has examples); `bag`, `eval`, `bench` and \
         `demo` read the same files with `--config`. Only the parameters marked live change while the node runs \
         (`ros2 param set`); the rest are read at start. *Advanced* parameters are tuning constants: they work \
         when set, but the defaults are what was measured. `use_sim_time` (bool, default false) is ROS 2's own.\n",
    );
    let engine = engine_table();
    let node = node_table();
    for (title, about, prefix) in GROUPS {
        let rows: Vec<&Setting> = match prefix {
            "" => engine.iter().filter(|r| !r.name.contains('.')).collect(),
            "node" => node.iter().collect(),
            block => engine.iter().filter(|r| r.name.split('.').next() == Some(block)).collect(),
        };
        out += &format!("\n## {title}\n\n{about}\n");
        for (advanced, heading) in [(false, ""), (true, "\nAdvanced:\n")] {
            let group: Vec<&&Setting> = rows.iter().filter(|r| r.advanced == advanced).collect();
            if group.is_empty() {
                continue;
            }
            out += heading;
            out += "\n| parameter | type | default | allowed | live | description |\n|---|---|---|---|---|---|\n";
            for row in group {
                out += &format!(
                    "| `{}` | {} | {} | {} | {} | {} |\n",
                    row.name,
                    row.kind().name(),
                    shown_default(&row.default),
                    row.allowed_text(),
                    if row.live { "yes" } else { "no" },
                    row.description.replace('|', "\\|"),
                );
            }
        }
    }
    out
}

/// Every parameter at its default, as a params file (the advanced ones included).
pub fn defaults_yaml() -> String {
    let mut params = serde_norway::Mapping::new();
    for row in engine_table().iter().chain(node_table()) {
        let mut node = &mut params;
        let parts: Vec<&str> = row.name.split('.').collect();
        for part in &parts[..parts.len() - 1] {
            let key = Value::from(*part);
            if !node.get(&key).is_some_and(Value::is_mapping) {
                node.insert(key.clone(), Value::Mapping(Default::default()));
            }
            node = node.get_mut(&key).and_then(Value::as_mapping_mut).expect("just inserted");
        }
        node.insert(Value::from(parts[parts.len() - 1]), row.default.clone());
    }
    let mut root = serde_norway::Mapping::new();
    let mut entry = serde_norway::Mapping::new();
    entry.insert(Value::from("ros__parameters"), Value::Mapping(params));
    root.insert(Value::from("/**"), Value::Mapping(entry));
    format!(
        "# lidar_upsampler: every parameter at its default (`lidar_upsampler params --yaml`).\n{}",
        serde_norway::to_string(&Value::Mapping(root)).expect("YAML")
    )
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
        // `[]` reads as an empty list of booleans.
        (ParameterValue::StringArray(_), ParameterValue::BooleanArray(v)) if v.is_empty() => {
            ParameterValue::StringArray(Vec::new())
        }
        (_, v) => v,
    }
}

/// The node's own settings.
#[derive(Debug, Clone, PartialEq)]
pub struct NodeSettings {
    /// The input topics (`inputs`); empty: the one input `points_in`.
    pub inputs: Vec<String>,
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

impl Default for NodeSettings {
    fn default() -> Self {
        Self {
            inputs: Vec::new(),
            input_qos_depth: 5,
            output_qos_depth: 10,
            output_reliable: true,
            queue_depth: 8,
            diagnostics_period_s: 1.0,
            trigger_type: msgs::TRIGGER_TYPES[0],
            trigger_topic: None,
            odom_frame: None,
        }
    }
}

fn invalid(name: &str, reason: &str) -> ParamError {
    ParamError::Invalid { name: name.to_string(), reason: reason.to_string() }
}

impl NodeSettings {
    /// The node's settings `params` give, each checked against its row of the table.
    pub fn from_parameters(params: &Parameters) -> Result<Self, ParamError> {
        check_against(node_table(), params)?;
        let d = Self::default();
        let depth = |name: &str, default: usize| -> Result<usize, ParamError> {
            Ok(params.i64(name)?.map_or(default, |v| v as usize))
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
            inputs: inputs(params)?,
            input_qos_depth: depth("input_qos_depth", d.input_qos_depth)?,
            output_qos_depth: depth("output_qos_depth", d.output_qos_depth)?,
            output_reliable: params.string("output_reliability")?.map_or(d.output_reliable, |r| r == "reliable"),
            queue_depth: depth("queue_depth", d.queue_depth)?,
            diagnostics_period_s: params.f64("diagnostics_period_s")?.unwrap_or(d.diagnostics_period_s),
            trigger_type: match params.string("trigger_type")? {
                None => d.trigger_type,
                Some(t) => {
                    msgs::trigger_type(&t).ok_or_else(|| invalid("trigger_type", &format!("'{t}' is unknown")))?
                }
            },
            trigger_topic: params.string("trigger_topic")?.filter(|t| !t.is_empty()),
            odom_frame,
        })
    }
}

/// The `inputs` list: at most [`MAX_INPUTS`] topic names, none empty, none twice.
fn inputs(params: &Parameters) -> Result<Vec<String>, ParamError> {
    let Some(list) = params.get("inputs").and_then(Value::as_sequence) else { return Ok(Vec::new()) };
    let names: Vec<String> = list.iter().filter_map(|v| v.as_str().map(str::to_string)).collect();
    if names.len() > MAX_INPUTS {
        return Err(invalid("inputs", &format!("{} topics: at most {MAX_INPUTS}", names.len())));
    }
    for (i, name) in names.iter().enumerate() {
        if name.trim().is_empty() {
            return Err(invalid("inputs", "an empty topic name"));
        }
        if names[..i].contains(name) {
            return Err(invalid("inputs", &format!("'{name}' is listed twice")));
        }
    }
    Ok(names)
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
    is_engine_parameter(name) || find(node_table(), name).is_some() || name == "use_sim_time"
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::pipeline::Schedule;

    #[test]
    fn specs_cover_the_engine_and_model_settings() {
        let specs = specs();
        for row in engine_table().iter().chain(node_table()) {
            assert!(specs.iter().any(|s| s.name == row.name), "{} declared", row.name);
        }
        assert!(specs.iter().any(|s| s.name == "ego_motion.icp.voxel"));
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

    fn repo_file(name: &str) -> std::path::PathBuf {
        std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join(name)
    }

    #[test]
    fn docs_parameters_md_is_the_table() {
        let written = std::fs::read_to_string(repo_file("docs/parameters.md")).unwrap_or_default();
        assert!(
            written == parameters_markdown(),
            "docs/parameters.md differs from the parameter table: run `lidar_upsampler params > docs/parameters.md`"
        );
        // Every parameter is on the page, once.
        for row in engine_table().iter().chain(node_table()) {
            assert_eq!(written.matches(&format!("| `{}` |", row.name)).count(), 1, "{}", row.name);
        }
    }

    #[test]
    fn the_defaults_file_is_the_defaults() {
        let params = crate::params_file::parse_params_yaml(&defaults_yaml(), "/lidar_upsampler").unwrap();
        let resolved = resolve(&params).unwrap();
        let plain = resolve(&Parameters::new()).unwrap();
        assert_eq!((resolved.engine, resolved.node), (plain.engine, plain.node));
        assert!(resolved.unknown.is_empty());
    }

    #[test]
    fn the_config_files_resolve_with_no_unknown_names() {
        for name in ["default", "realtime", "quality", "dhb"] {
            let params =
                crate::params_file::read_params_file(&repo_file(&format!("config/{name}.yaml")), "/lidar_upsampler")
                    .unwrap();
            let resolved = resolve(&params).unwrap_or_else(|e| panic!("{name}.yaml: {e}"));
            assert!(resolved.unknown.is_empty(), "{name}.yaml: unknown {:?}", resolved.unknown);
        }
    }

    #[test]
    fn inputs_are_a_list_of_distinct_topics() {
        let mut p = Parameters::new();
        p.set_from_text("inputs:=[/lidar/front/points, /lidar/rear/points]").unwrap();
        let r = resolve(&p).unwrap();
        assert_eq!(r.node.inputs, ["/lidar/front/points", "/lidar/rear/points"]);
        let declared = r.declared.iter().find(|(s, _)| s.name == "inputs").unwrap();
        assert_eq!(declared.1, ParameterValue::StringArray(r.node.inputs.clone()));
        let mut p = Parameters::new();
        p.set_from_text("inputs:=[]").unwrap();
        let r = resolve(&p).unwrap();
        assert!(r.node.inputs.is_empty());
        assert_eq!(r.declared.iter().find(|(s, _)| s.name == "inputs").unwrap().1, ParameterValue::StringArray(vec![]));
        for (bad, reason) in [
            ("inputs:=[/a, /a]", "parameter 'inputs': '/a' is listed twice"),
            ("inputs:=['']", "parameter 'inputs': an empty topic name"),
            ("inputs:=/a", "parameter 'inputs': expected a string[], got '/a'"),
        ] {
            let mut p = Parameters::new();
            p.set_from_text(bad).unwrap();
            assert_eq!(resolve(&p).unwrap_err().to_string(), reason, "{bad}");
        }
    }

    #[test]
    fn a_value_outside_its_row_is_refused_with_the_range() {
        let mut p = Parameters::new();
        p.set_from_text("queue_depth:=0").unwrap();
        let err = resolve(&p).unwrap_err().to_string();
        assert_eq!(err, "parameter 'queue_depth': 0 is outside 1..=10000");
        let mut p = Parameters::new();
        p.set_from_text("diagnostics_period_s:=0").unwrap();
        assert_eq!(resolve(&p).unwrap_err().to_string(), "parameter 'diagnostics_period_s': 0 is outside (0, 3600] s");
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
