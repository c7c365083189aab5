//! Trigger stamps: the `header.stamp` of every message of a trigger topic, whatever its type, as long as the
//! type starts with a `std_msgs/Header` (images, camera infos, …): only that prefix of the CDR is read.

use crate::bag::{cdr, BagError, BagMessage, BagReader};
use crate::cloud::{Header, Time};

/// The header stamp of a message whose type starts with a `std_msgs/Header`.
pub fn header_stamp(message: &BagMessage) -> Result<Time, BagError> {
    // CDR is positional and trailing bytes are accepted, so the header alone deserialises from the prefix.
    let header: Header = cdr::deserialize(&message.data).map_err(|e| BagError::Message {
        topic: message.topic.to_string(),
        log_time_ns: message.log_time_ns,
        source: Box::new(e),
    })?;
    Ok(header.stamp)
}

/// Every header stamp of `topic`, in log-time order.
pub fn trigger_stamps(reader: &BagReader, topic: &str) -> Result<Vec<Time>, BagError> {
    reader.messages(&[topic])?.map(|message| header_stamp(&message?)).collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::cloud::PointCloud2;

    #[test]
    fn reads_the_header_of_any_header_first_message() {
        let cloud = PointCloud2 {
            header: Header { stamp: Time::new(12, 345), frame_id: "camera".into() },
            data: vec![1, 2, 3],
            ..Default::default()
        };
        let message = BagMessage { topic: "/t".into(), log_time_ns: 9, data: cdr::serialize(&cloud) };
        assert_eq!(header_stamp(&message).unwrap(), Time::new(12, 345));
        let broken = BagMessage { topic: "/t".into(), log_time_ns: 9, data: vec![0, 1, 0, 0, 1] };
        let err = header_stamp(&broken).unwrap_err().to_string();
        assert!(err.contains("topic /t, message at 9 ns"), "{err}");
    }
}
