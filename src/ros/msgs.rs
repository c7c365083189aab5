//! The ROS 2 messages the node sends and receives besides PointCloud2 (which lives in `cloud::message`):
//! `rosgraph_msgs/Clock`, `diagnostic_msgs/DiagnosticArray`, and a header-only view of the trigger topics.
//!
//! CDR is positional and `std_msgs/Header` is the first field of `sensor_msgs/Image`, `CompressedImage`,
//! `CameraInfo` and `PointCloud2`, so [`HeaderOnly`] deserialises the header of any of them and ignores the rest.

use ros2_client::MessageTypeName;
use serde::{Deserialize, Serialize};

use crate::cloud::{Header, Time};

/// `rosgraph_msgs/msg/Clock`.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct Clock {
    pub clock: Time,
}

/// The header of a message whose first field is a `std_msgs/Header`.
#[derive(Debug, Clone, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct HeaderOnly {
    pub header: Header,
}

/// `diagnostic_msgs/msg/KeyValue`.
#[derive(Debug, Clone, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct KeyValue {
    pub key: String,
    pub value: String,
}

/// `diagnostic_msgs/msg/DiagnosticStatus`.
#[derive(Debug, Clone, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct DiagnosticStatus {
    /// OK = 0, WARN = 1, ERROR = 2, STALE = 3.
    pub level: u8,
    pub name: String,
    pub message: String,
    pub hardware_id: String,
    pub values: Vec<KeyValue>,
}

impl DiagnosticStatus {
    pub const OK: u8 = 0;
    pub const WARN: u8 = 1;
    pub const ERROR: u8 = 2;
    pub const STALE: u8 = 3;
}

/// `diagnostic_msgs/msg/DiagnosticArray`.
#[derive(Debug, Clone, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct DiagnosticArray {
    pub header: Header,
    pub status: Vec<DiagnosticStatus>,
}

/// The trigger topic types the node accepts (only their header is read).
pub const TRIGGER_TYPES: [&str; 4] = [
    "sensor_msgs/msg/Image",
    "sensor_msgs/msg/CompressedImage",
    "sensor_msgs/msg/CameraInfo",
    "sensor_msgs/msg/PointCloud2",
];

/// `pkg/msg/Type` (or `pkg/Type`) as a [`MessageTypeName`].
pub fn type_name(full: &str) -> Option<MessageTypeName> {
    let parts: Vec<&str> = full.split('/').collect();
    match parts.as_slice() {
        [pkg, "msg", name] | [pkg, name] if !pkg.is_empty() && !name.is_empty() => {
            Some(MessageTypeName::new(pkg, name))
        }
        _ => None,
    }
}

/// Every value `trigger_type` accepts: the full names of [`TRIGGER_TYPES`], then their short forms.
pub const TRIGGER_TYPE_NAMES: [&str; 8] = [
    "sensor_msgs/msg/Image",
    "sensor_msgs/msg/CompressedImage",
    "sensor_msgs/msg/CameraInfo",
    "sensor_msgs/msg/PointCloud2",
    "Image",
    "CompressedImage",
    "CameraInfo",
    "PointCloud2",
];

/// The trigger type a parameter value names: a full name from [`TRIGGER_TYPES`] or its short form (`Image`).
pub fn trigger_type(value: &str) -> Option<&'static str> {
    TRIGGER_TYPES.iter().copied().find(|t| *t == value || t.rsplit('/').next() == Some(value))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::bag::cdr;
    use crate::cloud::PointCloud2;

    #[test]
    fn a_header_only_view_reads_any_message_that_starts_with_a_header() {
        let cloud = PointCloud2 {
            header: Header { stamp: Time::new(12, 345), frame_id: "camera".into() },
            width: 3,
            data: vec![1, 2, 3, 4, 5, 6],
            ..Default::default()
        };
        let view: HeaderOnly = cdr::deserialize(&cdr::serialize(&cloud)).unwrap();
        assert_eq!(view.header, cloud.header);
    }

    #[test]
    fn clock_is_a_time_on_the_wire_and_names_parse() {
        let t = Time::new(7, 8);
        assert_eq!(cdr::serialize(&Clock { clock: t }), cdr::serialize(&t));
        assert_eq!(type_name("sensor_msgs/msg/Image").unwrap().dds_msg_type(), "sensor_msgs::msg::dds_::Image_");
        assert!(type_name("Image").is_none());
        assert_eq!(trigger_type("CameraInfo"), Some("sensor_msgs/msg/CameraInfo"));
        assert_eq!(trigger_type("sensor_msgs/msg/Image"), Some("sensor_msgs/msg/Image"));
        assert_eq!(trigger_type("Imu"), None);
        for name in TRIGGER_TYPE_NAMES {
            assert!(trigger_type(name).is_some(), "{name}");
        }
        // And every type is listed, in full and short.
        for full in TRIGGER_TYPES {
            assert!(
                TRIGGER_TYPE_NAMES.contains(&full) && TRIGGER_TYPE_NAMES.contains(&full.rsplit('/').next().unwrap())
            );
        }
    }
}
