//! A command line after `lidar_upsampler node` (NUL-separated arguments): `--ros-args` parsed as rcl does, the
//! node's name and namespace validated, its topics resolved through the remap rules, and the `-p` assignments
//! resolved into its settings — everything the node does before it creates a DDS participant.
#![no_main]

use libfuzzer_sys::fuzz_target;
use lidar_upsampler::pipeline::Parameters;
use lidar_upsampler::ros::args::{ParamSource, RosArgs};
use lidar_upsampler::ros::names::NameResolver;
use lidar_upsampler::ros::node::DEFAULT_NODE_NAME;
use lidar_upsampler::ros::parameters;

fuzz_target!(|bytes: &[u8]| {
    let Ok(text) = std::str::from_utf8(bytes) else { return };
    let args: Vec<&str> = text.split('\0').collect();
    let Ok((ros, _rest)) = RosArgs::parse(&args) else { return };
    let namespace = ros.namespace.clone().unwrap_or_else(|| "/".to_string());
    let node_name = ros.node_name.clone().unwrap_or_else(|| DEFAULT_NODE_NAME.to_string());
    if let Ok(resolver) = NameResolver::new(&namespace, &node_name, &ros.remaps) {
        for topic in ["points_in", "points_out", "/tf", "~/get_parameters"] {
            let _ = resolver.resolve(topic);
        }
    }
    let mut params = Parameters::new();
    for source in &ros.params {
        if let ParamSource::Assignment { node: None, assignment } = source {
            if params.set_from_text(assignment).is_err() {
                return;
            }
        }
    }
    let _ = parameters::resolve(&params);
});
