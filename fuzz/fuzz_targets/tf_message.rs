//! A `tf2_msgs/TFMessage` payload (`/tf`, `/tf_static`, a bag's `/tf`): decoded, fed to the bounded transform
//! buffer the node keeps, and every child frame looked up in every parent frame.
#![no_main]

use libfuzzer_sys::fuzz_target;
use lidar_upsampler::bag::cdr;
use lidar_upsampler::pipeline::tf_buffer::TfBuffer;

fuzz_target!(|payload: &[u8]| {
    let Ok(message) = cdr::decode_tf_message(payload) else { return };
    let mut buffer = TfBuffer::new();
    for (i, t) in message.transforms.iter().enumerate() {
        let pose = t.transform.isometry();
        buffer.insert(&t.header.frame_id, &t.child_frame_id, t.header.stamp, pose, i % 2 == 0);
    }
    for a in &message.transforms {
        for b in &message.transforms {
            if let Some(pose) = buffer.lookup(&a.header.frame_id, &b.child_frame_id, b.header.stamp) {
                assert!(pose.translation.vector.iter().all(|v| v.is_finite()));
            }
        }
    }
});
