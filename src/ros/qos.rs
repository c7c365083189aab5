//! The QoS profiles the node and `play` use, each as the rclcpp or tf2 counterpart it must match.

use std::time::Duration;

use ros2_client::qos::{Durability, History, QosProfile, WhenFull};

/// Sensor-data QoS (best effort, keep last `depth`), as rclcpp's `SensorDataQoS`.
pub fn sensor_data_qos(depth: usize) -> QosProfile {
    QosProfile::subscription_default().reliability_best_effort().history(History::KeepLast { depth })
}

/// The output QoS: keep last `depth`. A reliable writer also keeps each cloud a reliable reader has not yet
/// acknowledged: RustDDS bounds those only at its default resource limit (8192 samples), which ros2-client's
/// profile does not expose.
pub fn output_qos(depth: usize, reliable: bool) -> QosProfile {
    let q = QosProfile::publisher_default().history(History::KeepLast { depth });
    if reliable {
        q.reliability_reliable(WhenFull::Wait(Duration::from_millis(100)))
    } else {
        q.reliability_best_effort()
    }
}

/// `/diagnostics`: reliable, keep last 10, as `diagnostic_updater` publishes.
pub fn diagnostics_qos() -> QosProfile {
    QosProfile::publisher_default().history(History::KeepLast { depth: 10 })
}

/// `/tf` as tf2's listener reads it: keep last 100; best effort, which matches reliable and best-effort writers.
pub fn tf_qos() -> QosProfile {
    QosProfile::subscription_default().reliability_best_effort().history(History::KeepLast { depth: 100 })
}

/// `/tf_static` as tf2 publishes it: reliable and transient-local (latched: a late subscriber gets them).
pub fn tf_static_qos() -> QosProfile {
    QosProfile::subscription_default()
        .reliability_reliable(WhenFull::Wait(Duration::from_millis(100)))
        .durability(Durability::TransientLocal)
        .history(History::KeepLast { depth: 100 })
}

/// `rclcpp::ClockQoS`: best effort, keep last 1.
pub fn clock_qos() -> QosProfile {
    QosProfile::subscription_default().reliability_best_effort().history(History::KeepLast { depth: 1 })
}

/// `ros2 bag play`'s default for every topic it replays: reliable, keep last 10.
pub fn player_qos() -> QosProfile {
    QosProfile::publisher_default().history(History::KeepLast { depth: 10 })
}
