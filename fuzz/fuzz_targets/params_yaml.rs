//! A ROS params file (`--params-file`, `bag --config`): read for the node `/lidar_upsampler` and resolved into
//! the engine's and the node's settings, as at start-up. A bad file or value must be an error, never a panic.
#![no_main]

use libfuzzer_sys::fuzz_target;
use lidar_upsampler::params_file::{parse_params_yaml, DEFAULT_NODE_FQN};
use lidar_upsampler::ros::parameters;

fuzz_target!(|bytes: &[u8]| {
    let Ok(text) = std::str::from_utf8(bytes) else { return };
    let Ok(params) = parse_params_yaml(text, DEFAULT_NODE_FQN) else { return };
    if let Ok(resolved) = parameters::resolve(&params) {
        resolved.engine.model.settings.validate().expect("resolved settings are valid");
    }
});
