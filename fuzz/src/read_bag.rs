//! What `info`, `bag` and `eval` do with a storage file: open it, list its topics, and read every message,
//! decoding the PointCloud2 and TFMessage ones. Errors are fine; a panic, a hang or an abort is a finding.

use std::io::Write;
use std::path::PathBuf;

use lidar_upsampler::bag::BagReader;
use lidar_upsampler::cloud::decode;

/// Writes `bytes` to a file named `name` in this process's scratch directory (tmpfs when there is one) and
/// reads it as a bag.
pub fn read_bag_file(bytes: &[u8], name: &str) {
    let dir = scratch_dir();
    let path = dir.join(name);
    {
        let mut file = std::fs::File::create(&path).expect("scratch file");
        file.write_all(bytes).expect("scratch write");
    }
    read_bag(&path);
    let _ = std::fs::remove_file(&path);
}

fn scratch_dir() -> PathBuf {
    let base = if std::path::Path::new("/dev/shm").is_dir() { PathBuf::from("/dev/shm") } else { std::env::temp_dir() };
    let dir = base.join(format!("lidar_upsampler-fuzz-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("scratch dir");
    dir
}

fn read_bag(path: &std::path::Path) {
    let Ok(reader) = BagReader::open(path) else { return };
    let _ = reader.topics().len();
    let Ok(messages) = reader.all_messages() else { return };
    for message in messages.take(10_000) {
        let Ok(message) = message else { break };
        let type_name = reader.topic(&message.topic).map(|t| t.type_name.clone()).unwrap_or_default();
        match type_name.as_str() {
            "sensor_msgs/msg/PointCloud2" => {
                if let Ok(cloud) = message.point_cloud2() {
                    let _ = decode(&cloud);
                }
            }
            "tf2_msgs/msg/TFMessage" => {
                let _ = message.tf_message();
            }
            _ => {}
        }
    }
}
