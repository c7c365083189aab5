//! The baselines a user would otherwise pick: repeat the nearest real sweep, or move it by the ego-motion
//! estimated with ICP and interpolated on SE(3).

mod ego_motion;
mod icp;
mod nearest;
mod rigid;
mod se3;

pub use ego_motion::EgoMotion;
pub(crate) use icp::normal_of;
pub use icp::{IcpConfig, PointToPlaneIcp};
pub use nearest::NearestSweep;
pub use rigid::{RigidConfig, RigidEgoMotion};
pub use se3::{interpolate, se3_exp, se3_log, transform_point};
