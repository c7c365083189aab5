//! The ROS 2 messages a point cloud travels in: `std_msgs/Header`, `builtin_interfaces/Time`,
//! `sensor_msgs/PointField` and `sensor_msgs/PointCloud2`, as serde structs whose CDR form is the wire form.
//!
//! Field order matches the `.msg` definitions exactly (CDR is positional). `data` is `serde_bytes` so that a
//! 2 MB cloud (de)serialises as one block copy instead of two million `u8` visits.

use serde::{Deserialize, Serialize};

/// `builtin_interfaces/msg/Time`. A decoded stamp has `nanosec < 10⁹` (a message with a larger one is refused:
/// its ordering and its nanosecond count would disagree).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize, Deserialize)]
#[serde(try_from = "WireTime")]
pub struct Time {
    pub sec: i32,
    pub nanosec: u32,
}

/// `Time` as it arrives, before its `nanosec` is checked.
#[derive(Deserialize)]
struct WireTime {
    sec: i32,
    nanosec: u32,
}

impl TryFrom<WireTime> for Time {
    type Error = String;

    fn try_from(t: WireTime) -> Result<Self, Self::Error> {
        if t.nanosec >= 1_000_000_000 {
            return Err(format!("stamp {} s {} ns: nanosec must be below 10^9", t.sec, t.nanosec));
        }
        Ok(Time { sec: t.sec, nanosec: t.nanosec })
    }
}

impl Time {
    pub const fn new(sec: i32, nanosec: u32) -> Self {
        Self { sec, nanosec }
    }

    /// Nanoseconds since the epoch (negative stamps allowed).
    pub fn as_nanos(&self) -> i64 {
        self.sec as i64 * 1_000_000_000 + self.nanosec as i64
    }

    pub fn from_nanos(ns: i64) -> Self {
        Self { sec: ns.div_euclid(1_000_000_000) as i32, nanosec: ns.rem_euclid(1_000_000_000) as u32 }
    }

    pub fn as_secs_f64(&self) -> f64 {
        self.sec as f64 + self.nanosec as f64 * 1e-9
    }

    /// Rounds to the nearest nanosecond.
    pub fn from_secs_f64(s: f64) -> Self {
        Self::from_nanos((s * 1e9).round() as i64)
    }
}

/// `std_msgs/msg/Header`.
#[derive(Debug, Clone, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct Header {
    pub stamp: Time,
    pub frame_id: String,
}

/// `sensor_msgs/msg/PointField`.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct PointField {
    pub name: String,
    pub offset: u32,
    pub datatype: u8,
    pub count: u32,
}

/// `sensor_msgs/msg/PointCloud2`.
#[derive(Debug, Clone, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct PointCloud2 {
    pub header: Header,
    pub height: u32,
    pub width: u32,
    pub fields: Vec<PointField>,
    pub is_bigendian: bool,
    pub point_step: u32,
    pub row_step: u32,
    #[serde(with = "serde_bytes")]
    pub data: Vec<u8>,
    pub is_dense: bool,
}
