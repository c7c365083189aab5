//! A PointCloud2 CDR payload as a DDS peer or a bag delivers it: decoded into a `Cloud`, which, when it decodes,
//! must encode again and decode to the same points.
#![no_main]

use libfuzzer_sys::fuzz_target;
use lidar_upsampler::bag::cdr;
use lidar_upsampler::cloud::{decode, encode};

fuzz_target!(|payload: &[u8]| {
    let Ok(message) = cdr::decode_point_cloud2(payload) else { return };
    let Ok((cloud, _report)) = decode(&message) else { return };
    let again = encode(&cloud);
    let (back, _) = decode(&again).expect("an encoded cloud decodes");
    assert_eq!(back.xyz.len(), cloud.xyz.len());
    assert!(back.xyz.iter().zip(&cloud.xyz).all(|(a, b)| a == b));
});
