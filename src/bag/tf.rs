//! `tf2_msgs/msg/TFMessage` and the `geometry_msgs` it is built from (`TransformStamped`, `Transform`,
//! `Vector3`, `Quaternion`), as serde structs whose CDR form is the wire form (field order as in `msg/`).

use serde::{Deserialize, Serialize};

use crate::cloud::Header;

/// `geometry_msgs/msg/Vector3`.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct Vector3 {
    pub x: f64,
    pub y: f64,
    pub z: f64,
}

/// `geometry_msgs/msg/Quaternion`; the default is the identity rotation, as in ROS.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Quaternion {
    pub x: f64,
    pub y: f64,
    pub z: f64,
    pub w: f64,
}

impl Default for Quaternion {
    fn default() -> Self {
        Self { x: 0.0, y: 0.0, z: 0.0, w: 1.0 }
    }
}

/// `geometry_msgs/msg/Transform`.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct Transform {
    pub translation: Vector3,
    pub rotation: Quaternion,
}

/// `geometry_msgs/msg/TransformStamped`: the pose of `child_frame_id` in `header.frame_id` at `header.stamp`.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct TransformStamped {
    pub header: Header,
    pub child_frame_id: String,
    pub transform: Transform,
}

impl Transform {
    /// The transform as a rigid motion (child coordinates → parent coordinates).
    pub fn isometry(&self) -> nalgebra::Isometry3<f64> {
        let (t, q) = (self.translation, self.rotation);
        nalgebra::Isometry3::from_parts(
            nalgebra::Translation3::new(t.x, t.y, t.z),
            nalgebra::UnitQuaternion::from_quaternion(nalgebra::Quaternion::new(q.w, q.x, q.y, q.z)),
        )
    }
}

/// The pose of `frame_id` at every stamp a bag's `/tf` gives it directly (as a `child_frame_id`, in whatever
/// parent frame the recording uses; chains of transforms are not followed), in stamp order. None if the bag has
/// no `/tf` topic of type `tf2_msgs/msg/TFMessage`.
pub fn sensor_poses(
    reader: &crate::bag::BagReader,
    frame_id: &str,
) -> Result<Vec<(crate::cloud::Time, nalgebra::Isometry3<f64>)>, crate::bag::BagError> {
    const TOPIC: &str = "/tf";
    if reader.topic(TOPIC).is_none_or(|t| t.type_name != "tf2_msgs/msg/TFMessage") {
        return Ok(Vec::new());
    }
    let mut poses = Vec::new();
    for message in reader.messages(&[TOPIC])? {
        let tf: TfMessage = message?.decode()?;
        for t in tf.transforms.iter().filter(|t| t.child_frame_id == frame_id) {
            let q = t.transform.rotation;
            if [q.x, q.y, q.z, q.w].iter().all(|v| v.is_finite())
                && (q.x * q.x + q.y * q.y + q.z * q.z + q.w * q.w) > 0.5
            {
                poses.push((t.header.stamp, t.transform.isometry()));
            }
        }
    }
    poses.sort_by_key(|(stamp, _)| *stamp);
    Ok(poses)
}

/// `tf2_msgs/msg/TFMessage`, what `/tf` and `/tf_static` carry.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct TfMessage {
    pub transforms: Vec<TransformStamped>,
}
