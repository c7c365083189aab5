//! Ego-motion, the first stage of every model but copy-nearest: the pose of each sweep of the window in the first
//! sweep's frame, from `/tf` where the node has it, else from point-to-plane ICP between consecutive sweeps (each
//! pair registered once, [`EgoMotion`]; point to point where point-to-plane is blind), and the SE(3) algebra that
//! interpolates between them.

mod icp;
mod point_icp;
mod se3;
mod window_poses;

pub(crate) use icp::normal_of;
pub use icp::{IcpConfig, PointToPlaneIcp, Registration};
pub use point_icp::register_point_to_point;
pub use se3::{interpolate, se3_exp, se3_log, transform_point};
pub use window_poses::{EgoMotion, KEPT_STEPS};

use crate::schema::{settings, switch, BLOCK};

settings! {
    /// Ego-motion compensation.
    #[derive(Copy)]
    pub struct EgoMotionConfig {
        /// Register the window's sweeps (or take their poses from `/tf`) so the static world stands still. Off:
        /// the learned models fit all motion, the papers' way, and rigid assumes a standing sensor.
        pub enabled: bool = true => switch(),
        pub icp: IcpConfig => BLOCK,
    }
}
