//! The node and its DDS entities: the node with its parameters declared (sets checked by [`LiveParams`]), and
//! every subscription and publisher on its resolved name with its QoS.

use std::sync::Arc;

use ros2_client::dds::rustdds::Topic;
use ros2_client::qos::QosProfile;
use ros2_client::{
    Context, MessageTypeName, Name, Node, NodeName, NodeOptions, ParameterValue, Publisher, Subscription,
};

use super::live_params::LiveParams;
use super::msgs::{self, Clock, DiagnosticArray, HeaderOnly};
use super::names::NameResolver;
use super::parameters::Resolved;
use super::qos::{clock_qos, diagnostics_qos, output_qos, sensor_data_qos, tf_qos, tf_static_qos};
use crate::bag::tf::TfMessage;
use crate::cloud::PointCloud2;

/// One input's topics, resolved.
pub struct LaneTopics {
    /// The input as `inputs` lists it; `None` for the one-input node (`points_in`).
    pub label: Option<String>,
    pub input: String,
    pub output: String,
}

/// The resolved names of the node's own topics.
pub struct Topics {
    pub lanes: Vec<LaneTopics>,
    pub trigger: Option<String>,
    pub diagnostics: String,
    pub clock: String,
}

impl Topics {
    /// `points_in` → `points_out`, or with `inputs` each input → `<input>/upsampled` (the output name is
    /// remappable like any other).
    pub fn resolve(resolver: &NameResolver, resolved: &Resolved) -> anyhow::Result<Self> {
        let lanes = if resolved.node.inputs.is_empty() {
            vec![LaneTopics {
                label: None,
                input: resolver.resolve("points_in")?,
                output: resolver.resolve("points_out")?,
            }]
        } else {
            let mut lanes = Vec::new();
            for name in &resolved.node.inputs {
                let input = resolver.resolve(name).map_err(|e| anyhow::anyhow!("parameter 'inputs': {e}"))?;
                let output = resolver.resolve(&format!("{input}/upsampled"))?;
                lanes.push(LaneTopics { label: Some(name.clone()), input, output });
            }
            lanes
        };
        Ok(Self {
            lanes,
            trigger: resolved.node.trigger_topic.as_deref().map(|t| resolver.resolve(t)).transpose()?,
            diagnostics: resolver.resolve("/diagnostics")?,
            clock: resolver.resolve("/clock")?,
        })
    }
}

/// One input's subscription and output.
pub struct LaneEntities {
    pub clouds: Subscription<PointCloud2>,
    pub output: Publisher<PointCloud2>,
}

/// The node's subscriptions and publishers.
pub struct Entities {
    pub lanes: Vec<LaneEntities>,
    pub diagnostics: Publisher<DiagnosticArray>,
    pub clock: Subscription<Clock>,
    pub triggers: Option<Subscription<HeaderOnly>>,
    /// `/tf` and `/tf_static` (`true`: static), when sensor poses come from tf (`odom_frame`).
    pub transforms: Vec<(Subscription<TfMessage>, bool)>,
}

/// The node, its parameters declared with their start values; `live` checks and applies every later set.
pub fn create_node(
    context: &Context,
    resolver: &NameResolver,
    resolved: &Resolved,
    rosout: bool,
    live: &Arc<LiveParams>,
) -> anyhow::Result<Node> {
    let mut options = NodeOptions::new().enable_rosout(rosout).start_parameter_services(false);
    for (spec, value) in &resolved.declared {
        options = options.declare_parameter(&spec.name, value.clone());
    }
    options = options.declare_parameter("use_sim_time", ParameterValue::Boolean(resolved.use_sim_time));
    let (v, a) = (live.clone(), live.clone());
    options = options
        .parameter_validator(Box::new(move |n, value| v.validate(n, value)))
        .parameter_set_action(Box::new(move |n, value| a.apply(n, value)));
    let node_name =
        NodeName::new(resolver.namespace(), resolver.node_name()).map_err(|e| anyhow::anyhow!("node name: {e}"))?;
    context.new_node(node_name, options).map_err(|e| anyhow::anyhow!("creating the node: {e}"))
}

fn topic(node: &Node, name: &str, ty: MessageTypeName, qos: &QosProfile) -> anyhow::Result<Topic> {
    let parsed = Name::parse(name).map_err(|e| anyhow::anyhow!("topic {name}: {e}"))?;
    node.create_topic(&parsed, ty, qos).map_err(|e| anyhow::anyhow!("topic {name}: {e:?}"))
}

fn cloud_type() -> MessageTypeName {
    MessageTypeName::new("sensor_msgs", "PointCloud2")
}

impl Entities {
    pub fn create(
        node: &mut Node,
        resolver: &NameResolver,
        resolved: &Resolved,
        topics: &Topics,
    ) -> anyhow::Result<Self> {
        let settings = &resolved.node;
        let mut lanes = Vec::new();
        for lane in &topics.lanes {
            let in_qos = sensor_data_qos(settings.input_qos_depth);
            let in_topic = topic(node, &lane.input, cloud_type(), &in_qos)?;
            let clouds = node
                .create_subscription::<PointCloud2>(&in_topic, Some(in_qos))
                .map_err(|e| anyhow::anyhow!("subscribing {}: {e:?}", lane.input))?;
            let out_qos = output_qos(settings.output_qos_depth, settings.output_reliable);
            let out_topic = topic(node, &lane.output, cloud_type(), &out_qos)?;
            let output = node
                .create_publisher::<PointCloud2>(&out_topic, Some(out_qos))
                .map_err(|e| anyhow::anyhow!("publishing {}: {e:?}", lane.output))?;
            lanes.push(LaneEntities { clouds, output });
        }
        let diag_type = MessageTypeName::new("diagnostic_msgs", "DiagnosticArray");
        let diag_topic = topic(node, &topics.diagnostics, diag_type, &diagnostics_qos())?;
        let diagnostics = node
            .create_publisher::<DiagnosticArray>(&diag_topic, Some(diagnostics_qos()))
            .map_err(|e| anyhow::anyhow!("publishing /diagnostics: {e:?}"))?;
        let clock_topic = topic(node, &topics.clock, MessageTypeName::new("rosgraph_msgs", "Clock"), &clock_qos())?;
        let clock = node
            .create_subscription::<Clock>(&clock_topic, Some(clock_qos()))
            .map_err(|e| anyhow::anyhow!("subscribing /clock: {e:?}"))?;
        let triggers = match &topics.trigger {
            Some(name) => {
                let ty = msgs::type_name(settings.trigger_type).expect("trigger types are pkg/msg/Type");
                let qos = sensor_data_qos(settings.input_qos_depth.max(10));
                let t = topic(node, name, ty, &qos)?;
                Some(
                    node.create_subscription::<HeaderOnly>(&t, Some(qos))
                        .map_err(|e| anyhow::anyhow!("subscribing {name}: {e:?}"))?,
                )
            }
            None => None,
        };
        let mut transforms = Vec::new();
        if settings.odom_frame.is_some() {
            for (name, qos, fixed) in [("/tf", tf_qos(), false), ("/tf_static", tf_static_qos(), true)] {
                let resolved_name = resolver.resolve(name)?;
                let t = topic(node, &resolved_name, MessageTypeName::new("tf2_msgs", "TFMessage"), &qos)?;
                let sub = node
                    .create_subscription::<TfMessage>(&t, Some(qos))
                    .map_err(|e| anyhow::anyhow!("subscribing {resolved_name}: {e:?}"))?;
                transforms.push((sub, fixed));
            }
        }
        Ok(Self { lanes, diagnostics, clock, triggers, transforms })
    }
}
