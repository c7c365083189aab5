//! CDR (de)serialisation of ROS 2 messages, as they lie in a bag and travel over DDS: a 4-byte encapsulation
//! header (`00 01` = plain CDR little-endian, `00 00` = big-endian, then two option bytes) followed by the body,
//! which `cdr-encoding` lays out field by field with each primitive aligned to its size from the body's start.

use byteorder::{BigEndian, LittleEndian};
use serde::de::DeserializeOwned;
use serde::Serialize;

use super::tf::TfMessage;
use super::BagError;
use crate::cloud::PointCloud2;

/// The encapsulation header this crate writes: plain CDR, little-endian, no options.
pub const CDR_LE_HEADER: [u8; 4] = [0x00, 0x01, 0x00, 0x00];

/// Serialises `message` as little-endian CDR with its encapsulation header.
///
/// Panics only if `T` has a shape CDR cannot express (e.g. a serde map): ROS message structs always can.
pub fn serialize<T: Serialize>(message: &T) -> Vec<u8> {
    let mut out = Vec::with_capacity(64);
    out.extend_from_slice(&CDR_LE_HEADER);
    cdr_encoding::to_writer::<T, LittleEndian, _>(&mut out, message)
        .expect("a ROS message struct serialises to CDR without error");
    out
}

/// Deserialises a CDR payload (encapsulation header + body) of either byte order.
///
/// Trailing bytes after the message are accepted: DDS pads payloads to a multiple of four.
pub fn deserialize<T: DeserializeOwned>(payload: &[u8]) -> Result<T, BagError> {
    let Some((header, body)) = payload.split_first_chunk::<4>() else {
        return Err(BagError::Cdr(format!(
            "payload of {} bytes is shorter than the 4-byte encapsulation header",
            payload.len()
        )));
    };
    let decoded = match [header[0], header[1]] {
        [0x00, 0x01] => cdr_encoding::from_bytes::<T, LittleEndian>(body),
        [0x00, 0x00] => cdr_encoding::from_bytes::<T, BigEndian>(body),
        kind => {
            return Err(BagError::Cdr(format!(
                "unsupported encapsulation {:02x} {:02x} (only plain CDR, 00 00 or 00 01, is)",
                kind[0], kind[1]
            )))
        }
    };
    decoded.map(|(message, _consumed)| message).map_err(|e| BagError::Cdr(e.to_string()))
}

/// Decodes a `sensor_msgs/msg/PointCloud2` payload.
pub fn decode_point_cloud2(payload: &[u8]) -> Result<PointCloud2, BagError> {
    deserialize(payload)
}

/// Decodes a `tf2_msgs/msg/TFMessage` payload.
pub fn decode_tf_message(payload: &[u8]) -> Result<TfMessage, BagError> {
    deserialize(payload)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::bag::tf::{Quaternion, Transform, TransformStamped, Vector3};
    use crate::cloud::{Header, PointField, Time};

    fn cloud() -> PointCloud2 {
        PointCloud2 {
            header: Header { stamp: Time::new(1_557_539_956, 500_022_016), frame_id: "pandar64".into() },
            height: 1,
            width: 2,
            fields: vec![
                PointField { name: "x".into(), offset: 0, datatype: 7, count: 1 },
                PointField { name: "intensity".into(), offset: 4, datatype: 2, count: 1 },
            ],
            is_bigendian: false,
            point_step: 5,
            row_step: 10,
            data: vec![0, 0, 128, 63, 7, 0, 0, 0, 64, 9],
            is_dense: true,
        }
    }

    #[test]
    fn point_cloud2_bytes_match_the_wire_layout() {
        let bytes = serialize(&cloud());
        #[rustfmt::skip]
        let prefix: &[u8] = &[
            0x00, 0x01, 0x00, 0x00,                         // encapsulation: CDR little-endian
            0x74, 0x2c, 0xd6, 0x5c,                         // stamp.sec 1557539956
            0x00, 0xbb, 0xcd, 0x1d,                         // stamp.nanosec 500022016
            0x09, 0x00, 0x00, 0x00, b'p', b'a', b'n', b'd', // frame_id: length 9 incl. NUL
            b'a', b'r', b'6', b'4', 0x00,
            0x00, 0x00, 0x00,                               // padding to 4
            0x01, 0x00, 0x00, 0x00,                         // height 1
            0x02, 0x00, 0x00, 0x00,                         // width 2
            0x02, 0x00, 0x00, 0x00,                         // two fields
            0x02, 0x00, 0x00, 0x00, b'x', 0x00,             // name "x"
            0x00, 0x00,                                     // padding to 4
            0x00, 0x00, 0x00, 0x00,                         // offset 0
            0x07,                                           // datatype FLOAT32
        ];
        assert_eq!(&bytes[..prefix.len()], prefix);
        // The tail: data as a length-prefixed byte block, then is_dense.
        let tail: &[u8] = &[10, 0, 0, 0, 0, 0, 128, 63, 7, 0, 0, 0, 64, 9, 1];
        assert_eq!(&bytes[bytes.len() - tail.len()..], tail);
    }

    #[test]
    fn point_cloud2_round_trips() {
        let original = cloud();
        let back: PointCloud2 = deserialize(&serialize(&original)).unwrap();
        assert_eq!(back, original);
        assert_eq!(decode_point_cloud2(&serialize(&original)).unwrap(), original);
    }

    fn tf() -> TfMessage {
        TfMessage {
            transforms: vec![TransformStamped {
                header: Header { stamp: Time::new(5, 6), frame_id: "world".into() },
                child_frame_id: "pandar64".into(),
                transform: Transform {
                    translation: Vector3 { x: 1.5, y: -2.0, z: 0.25 },
                    rotation: Quaternion { x: 0.0, y: 0.0, z: 0.5f64.sqrt(), w: 0.5f64.sqrt() },
                },
            }],
        }
    }

    #[test]
    fn tf_message_bytes_align_doubles_to_eight() {
        let bytes = serialize(&tf());
        #[rustfmt::skip]
        let prefix: &[u8] = &[
            0x00, 0x01, 0x00, 0x00,                         // encapsulation
            0x01, 0x00, 0x00, 0x00,                         // one transform
            0x05, 0x00, 0x00, 0x00, 0x06, 0x00, 0x00, 0x00, // stamp 5 s 6 ns
            0x06, 0x00, 0x00, 0x00, b'w', b'o', b'r', b'l', b'd', 0x00, // "world"
            0x00, 0x00,                                     // padding to 4
            0x09, 0x00, 0x00, 0x00, b'p', b'a', b'n', b'd', b'a', b'r', b'6', b'4', 0x00, // "pandar64"
            0x00, 0x00, 0x00,                               // padding to 8 (body offset 40)
            0, 0, 0, 0, 0, 0, 0xf8, 0x3f,                   // translation.x 1.5
        ];
        assert_eq!(&bytes[..prefix.len()], prefix);
        assert_eq!(bytes.len(), 4 + 40 + 7 * 8);
    }

    #[test]
    fn tf_message_round_trips() {
        let original = tf();
        assert_eq!(decode_tf_message(&serialize(&original)).unwrap(), original);
    }

    #[test]
    fn a_stamp_with_nanosec_of_a_second_or_more_is_refused() {
        let mut bad = cloud();
        bad.header.stamp = Time { sec: 5, nanosec: 1_000_000_000 };
        let err = decode_point_cloud2(&serialize(&bad)).unwrap_err().to_string();
        assert!(err.contains("nanosec must be below 10^9"), "{err}");
        let mut tf = tf();
        tf.transforms[0].header.stamp = Time { sec: 5, nanosec: u32::MAX };
        assert!(decode_tf_message(&serialize(&tf)).is_err());
        bad.header.stamp = Time { sec: 5, nanosec: 999_999_999 };
        assert_eq!(decode_point_cloud2(&serialize(&bad)).unwrap().header.stamp, Time::new(5, 999_999_999));
    }

    #[test]
    fn big_endian_payloads_are_read() {
        let mut payload = vec![0x00, 0x00, 0x00, 0x00];
        payload.extend_from_slice(&[0x00, 0x00, 0x00, 0x05, 0x00, 0x00, 0x00, 0x06]);
        assert_eq!(deserialize::<Time>(&payload).unwrap(), Time::new(5, 6));
    }

    #[test]
    fn bad_payloads_are_errors() {
        assert!(matches!(deserialize::<Time>(&[0, 1]), Err(BagError::Cdr(_))));
        assert!(matches!(deserialize::<Time>(&[0, 7, 0, 0, 1, 0, 0, 0, 2, 0, 0, 0]), Err(BagError::Cdr(_))));
        let bytes = serialize(&cloud());
        for len in [4, 20, 60, bytes.len() - 1] {
            assert!(deserialize::<PointCloud2>(&bytes[..len]).is_err(), "truncated to {len} bytes");
        }
    }
}
