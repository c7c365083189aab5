//! Service requests in either of the two request–reply mappings that ROS 2 middlewares put on DDS, told apart by
//! their payload, and replies in the mapping the request came in.
//!
//! - **Enhanced** (rmw_fastrtps, ros2-client): the payload is the `rcl_interfaces` request
//!   itself; the request's identity travels in the RTPS message (its sample identity, or the related sample
//!   identity in the inline QoS), and the reply carries it back as the related sample identity.
//! - **Cyclone** (rmw_cyclonedds, the default of ROS 2 Galactic and the middleware Autoware recommends): the payload
//!   starts with a 16-byte header `{uint64 guid; int64 seq}` (the client's writer handle and its request
//!   number), then the request; the reply must start with the same 16 bytes, which is how the client finds it.
//!
//! Both arrive on the same topics (`rq/<node>/<service>Request`, `rr/<node>/<service>Reply`), so one server
//! takes the raw payload ([`RawPayload`]) and decides per request: the payload is an enhanced request when it
//! decodes as the request type exactly (every byte used, up to CDR's trailing padding), a Cyclone request when
//! it does not but the bytes after a 16-byte header do. A Cyclone payload passes for an enhanced one only by
//! a chance of the order of 2⁻⁶⁰: its first four bytes (the low half of the client's 64-bit writer handle)
//! would have to be a small element count that the rest of the payload then fills exactly. The reply goes out in the request's mapping;
//! the RTPS-level identity is set either way, which a Cyclone client ignores. Payloads are read as
//! little-endian CDR, as middlewares write them on x86 and ARM hosts.

use serde::de::{DeserializeOwned, SeqAccess, Visitor};
use serde::ser::SerializeTuple;
use serde::{Deserialize, Deserializer, Serialize, Serializer};

use byteorder::LittleEndian;
use cdr_encoding::{from_bytes, to_vec};

/// Length of the Cyclone request header.
pub const CYCLONE_HEADER_LEN: usize = 16;

/// A service message's CDR payload as it is on the wire (after the encapsulation header), both ways: it
/// (de)serialises to and from exactly its bytes, so a server of `RawPayload` sees every request whatever its
/// mapping.
#[derive(Debug, Clone, PartialEq, Eq, Default)]
pub struct RawPayload(pub Vec<u8>);

impl ros2_client::Message for RawPayload {}

impl Serialize for RawPayload {
    fn serialize<S: Serializer>(&self, serializer: S) -> Result<S::Ok, S::Error> {
        let mut tuple = serializer.serialize_tuple(self.0.len())?;
        for byte in &self.0 {
            tuple.serialize_element(byte)?;
        }
        tuple.end()
    }
}

impl<'de> Deserialize<'de> for RawPayload {
    fn deserialize<D: Deserializer<'de>>(deserializer: D) -> Result<Self, D::Error> {
        struct Bytes;
        impl<'de> Visitor<'de> for Bytes {
            type Value = RawPayload;
            fn expecting(&self, f: &mut std::fmt::Formatter) -> std::fmt::Result {
                f.write_str("the bytes of a CDR payload")
            }
            fn visit_seq<A: SeqAccess<'de>>(self, mut seq: A) -> Result<RawPayload, A::Error> {
                let mut bytes = Vec::new();
                // The payload's end is the deserializer's end of input: read bytes until it says so.
                while let Ok(Some(byte)) = seq.next_element::<u8>() {
                    bytes.push(byte);
                }
                Ok(RawPayload(bytes))
            }
        }
        deserializer.deserialize_tuple(usize::MAX, Bytes)
    }
}

/// The mapping a request came in, and what its reply must carry.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Mapping {
    Enhanced,
    /// The request's header, to be echoed.
    Cyclone([u8; CYCLONE_HEADER_LEN]),
}

/// Why a payload is no request of the expected type.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("a {len}-byte payload that is no {type_name} in either service mapping")]
pub struct NotARequest {
    pub len: usize,
    pub type_name: &'static str,
}

/// `bytes` decoded as one `T` using all of them (CDR may pad the end to four bytes).
fn exactly<T: DeserializeOwned>(bytes: &[u8]) -> Option<T> {
    let (value, used) = from_bytes::<T, LittleEndian>(bytes).ok()?;
    (bytes.len() - used < 4).then_some(value)
}

/// The request in `payload` and the mapping it came in.
pub fn decode_request<T: DeserializeOwned>(payload: &RawPayload) -> Result<(Mapping, T), NotARequest> {
    let bytes = &payload.0;
    if let Some(request) = exactly::<T>(bytes) {
        return Ok((Mapping::Enhanced, request));
    }
    if bytes.len() >= CYCLONE_HEADER_LEN {
        let (header, body) = bytes.split_at(CYCLONE_HEADER_LEN);
        if let Some(request) = exactly::<T>(body) {
            return Ok((Mapping::Cyclone(header.try_into().expect("16 bytes")), request));
        }
    }
    Err(NotARequest { len: bytes.len(), type_name: std::any::type_name::<T>() })
}

/// The reply `response` in `mapping`.
pub fn encode_reply<T: Serialize>(mapping: Mapping, response: &T) -> RawPayload {
    // Serialising into a Vec cannot fail: the writer never errs and every sequence of these serde-derived
    // messages has a known length.
    let body = to_vec::<T, LittleEndian>(response).expect("a reply serialises");
    match mapping {
        Mapping::Enhanced => RawPayload(body),
        Mapping::Cyclone(header) => RawPayload([header.as_slice(), &body].concat()),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use ros2_client::rcl_interfaces::{GetParametersRequest, ListParametersRequest};

    fn names(list: &[&str]) -> GetParametersRequest {
        GetParametersRequest { names: list.iter().map(|s| s.to_string()).collect() }
    }

    fn cdr<T: Serialize>(value: &T) -> Vec<u8> {
        to_vec::<T, LittleEndian>(value).unwrap()
    }

    #[test]
    fn a_raw_payload_is_its_bytes_both_ways() {
        let bytes = cdr(&names(&["upsample_factor"]));
        let (raw, used) = from_bytes::<RawPayload, LittleEndian>(&bytes).unwrap();
        assert_eq!((raw.0.as_slice(), used), (bytes.as_slice(), bytes.len()));
        assert_eq!(to_vec::<RawPayload, LittleEndian>(&raw).unwrap(), bytes);
    }

    #[test]
    fn each_mapping_is_recognised_and_answered_in_kind() {
        let request = names(&["upsample_factor", "model"]);
        let plain = RawPayload(cdr(&request));
        let (mapping, decoded) = decode_request::<GetParametersRequest>(&plain).unwrap();
        assert_eq!((mapping, &decoded.names), (Mapping::Enhanced, &request.names));
        assert_eq!(encode_reply(mapping, &request).0, plain.0);
        // rmw_cyclonedds: {guid, seq} first.
        let header: [u8; 16] = [0x5a, 0x3c, 0x91, 0xe2, 0x07, 0x6b, 0xd4, 0x18, 7, 0, 0, 0, 0, 0, 0, 0];
        let cyclone = RawPayload([header.as_slice(), &plain.0].concat());
        let (mapping, decoded) = decode_request::<GetParametersRequest>(&cyclone).unwrap();
        assert_eq!((mapping, &decoded.names), (Mapping::Cyclone(header), &request.names));
        assert_eq!(encode_reply(mapping, &request).0, cyclone.0, "the reply starts with the request's header");
    }

    #[test]
    fn short_requests_are_told_apart_too() {
        // An empty list request is 16 bytes (count 0, padding, depth): exactly one Cyclone header long.
        let request = ListParametersRequest { prefixes: vec![], depth: 0 };
        let plain = cdr(&request);
        assert_eq!(plain.len(), 16);
        assert_eq!(decode_request::<ListParametersRequest>(&RawPayload(plain.clone())).unwrap().0, Mapping::Enhanced);
        let header = [0xa7, 0x10, 0x4e, 0xc2, 0x99, 0x01, 0x3f, 0x6d, 1, 0, 0, 0, 0, 0, 0, 0];
        let cyclone = RawPayload([header.as_slice(), &plain].concat());
        assert_eq!(decode_request::<ListParametersRequest>(&cyclone).unwrap().0, Mapping::Cyclone(header));
    }

    #[test]
    fn what_is_no_request_is_refused() {
        for bytes in [vec![], vec![1, 2, 3], vec![0xff; 40]] {
            let err = decode_request::<GetParametersRequest>(&RawPayload(bytes.clone())).unwrap_err();
            assert_eq!(err.len, bytes.len());
        }
    }
}
