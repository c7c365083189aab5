//! What `bag` is asked to do — input, output, topics, schedule, model, params file, storage — and the engine
//! configuration that follows from it: the params file (the node's, read with the node's name) first, the
//! command-line flags over it, and the offline output rules last (every interval filled, originals not
//! republished: they are in the bag already).

use std::path::PathBuf;

use crate::bag::Storage;
use crate::model::ModelKind;
use crate::params_file::DEFAULT_NODE_FQN;
use crate::pipeline::param_table::find;
use crate::pipeline::params::engine_table;
use crate::pipeline::{Schedule, UpsamplerConfig};

/// When synthetic sweeps are due, as the command line says it.
#[derive(Debug, Clone, PartialEq)]
pub enum ScheduleChoice {
    /// `k − 1` sweeps between two real ones.
    Factor(u32),
    /// On a fixed-rate clock.
    RateHz(f64),
    /// At the header stamps of the messages of this topic.
    TriggerTopic(String),
}

/// The options of one `bag` run.
#[derive(Debug, Clone, PartialEq)]
pub struct BagUpsampleOptions {
    /// A rosbag2 directory, or a bare `.mcap` / `.db3`.
    pub input: PathBuf,
    /// The rosbag2 directory to write.
    pub output: PathBuf,
    /// The PointCloud2 topic to upsample.
    pub topic: String,
    /// Where the synthetic sweeps go (`None`: `<topic>/upsampled`).
    pub output_topic: Option<String>,
    /// `None`: the params file's schedule, else the engine's default (factor 2).
    pub schedule: Option<ScheduleChoice>,
    /// A ROS 2 params file, shared with the node.
    pub config: Option<PathBuf>,
    /// Overrides the params file's `model`.
    pub model: Option<ModelKind>,
    /// `None`: the input's storage.
    pub storage: Option<Storage>,
    /// Replace an existing output bag.
    pub force: bool,
}

impl BagUpsampleOptions {
    /// Options with defaults for everything but the paths and the topic.
    pub fn new(input: impl Into<PathBuf>, output: impl Into<PathBuf>, topic: impl Into<String>) -> Self {
        Self {
            input: input.into(),
            output: output.into(),
            topic: topic.into(),
            output_topic: None,
            schedule: None,
            config: None,
            model: None,
            storage: None,
            force: false,
        }
    }

    /// The topic the synthetic sweeps are written to.
    pub fn output_topic(&self) -> String {
        self.output_topic.clone().unwrap_or_else(|| format!("{}/upsampled", self.topic.trim_end_matches('/')))
    }
}

/// The engine configuration of a run, and the trigger topic when the schedule is `Trigger`.
#[derive(Debug, Clone, PartialEq)]
pub struct ResolvedConfig {
    pub engine: UpsamplerConfig,
    pub trigger_topic: Option<String>,
    /// Settings of the params file that `bag` overrides (to tell the user).
    pub overridden: Vec<String>,
}

/// Builds the engine configuration: params file, then flags, then the offline output rules.
pub fn resolve_config(options: &BagUpsampleOptions) -> anyhow::Result<ResolvedConfig> {
    resolve_engine(options.config.as_deref(), options.model, options.schedule.as_ref())
}

/// The offline engine configuration from a params file, a model and a schedule (each optional): what `bag` runs,
/// and what `eval --protocol replay` runs.
pub fn resolve_engine(
    config: Option<&std::path::Path>,
    model: Option<ModelKind>,
    schedule: Option<&ScheduleChoice>,
) -> anyhow::Result<ResolvedConfig> {
    let mut engine = UpsamplerConfig::default();
    let mut trigger_topic = None;
    let mut overridden = Vec::new();
    if let Some(path) = config {
        let params = crate::params_file::read_params_file(path, DEFAULT_NODE_FQN)?;
        engine = UpsamplerConfig::from_parameters(&engine, &params)?;
        trigger_topic = params.string("trigger_topic")?.filter(|t| !t.is_empty());
        if params.bool("publish_originals")? == Some(true) {
            overridden.push("publish_originals: true (the originals are copied into the output bag already)".into());
        }
        if params.bool("fill_edges")? == Some(false) {
            overridden.push("fill_edges: false (offline, every interval is filled)".into());
        }
    }
    if let Some(model) = model {
        engine.model.kind = model;
    }
    match schedule {
        Some(ScheduleChoice::Factor(k)) => {
            let row = find(engine_table(), "upsample_factor").expect("a table row");
            row.check(&(*k as i64).into()).map_err(|e| anyhow::anyhow!("--factor: {e}"))?;
            engine.schedule = Schedule::Factor(*k);
            trigger_topic = None;
        }
        Some(ScheduleChoice::RateHz(hz)) => {
            anyhow::ensure!(*hz > 0.0 && *hz <= 1000.0, "--rate must lie in (0, 1000] Hz, got {hz}");
            engine.schedule = Schedule::RateHz(*hz);
            trigger_topic = None;
        }
        Some(ScheduleChoice::TriggerTopic(topic)) => {
            engine.schedule = Schedule::Trigger;
            trigger_topic = Some(topic.clone());
        }
        None => {}
    }
    if engine.schedule == Schedule::Trigger && trigger_topic.is_none() {
        anyhow::bail!("the trigger schedule needs a trigger topic (--trigger-topic)");
    }
    engine.output.publish_originals = false;
    engine.output.fill_edges = true;
    Ok(ResolvedConfig { engine, trigger_topic, overridden })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn flags_override_the_params_file_and_offline_rules_win() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("p.yaml");
        let file = r#"
/**:
  ros__parameters:
    model: nearest
    upsample_factor: 4
    publish_originals: true
    fill_edges: false
    trigger_topic: /camera/image
"#;
        std::fs::write(&path, file).unwrap();
        let mut options = BagUpsampleOptions::new("in", "out", "/points");
        options.config = Some(path);
        let resolved = resolve_config(&options).unwrap();
        assert_eq!(resolved.engine.schedule, Schedule::Trigger);
        assert_eq!(resolved.trigger_topic.as_deref(), Some("/camera/image"));
        assert_eq!(resolved.engine.model.kind, ModelKind::Nearest);
        assert!(resolved.engine.output.fill_edges && !resolved.engine.output.publish_originals);
        assert_eq!(resolved.overridden.len(), 2);

        options.schedule = Some(ScheduleChoice::Factor(3));
        options.model = Some(ModelKind::Rigid);
        let resolved = resolve_config(&options).unwrap();
        assert_eq!((resolved.engine.schedule, resolved.trigger_topic), (Schedule::Factor(3), None));
        assert_eq!(resolved.engine.model.kind, ModelKind::Rigid);
        assert_eq!(options.output_topic(), "/points/upsampled");
    }

    #[test]
    fn without_a_file_or_flags_the_engine_defaults_apply() {
        let resolved = resolve_config(&BagUpsampleOptions::new("in", "out", "/points")).unwrap();
        assert_eq!(resolved.engine.schedule, Schedule::Factor(2));
        let mut options = BagUpsampleOptions::new("in", "out", "/points");
        options.schedule = Some(ScheduleChoice::Factor(0));
        assert!(resolve_config(&options).is_err());
    }
}
