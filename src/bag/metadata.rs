//! `metadata.yaml`, the description of a rosbag2 directory (storage, files, topics, counts, times), and
//! `Storage`, the two storage formats a bag's files can have.
//!
//! Written as rosbag2 version 9 (Jazzy); read leniently from any version that names its storage and files.
//! `offered_qos_profiles` is written as the YAML text the storage file holds, a string as rosbag2 writes it
//! (rosbags writes a list in version 9; either is accepted on reading, where the storage is authoritative).

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use super::BagError;

/// The metadata.yaml version this crate writes.
pub const METADATA_VERSION: u32 = 9;

/// The `ros_distro` recorded in bags this crate writes: their formats are those of rosbag2 in Jazzy.
pub const ROS_DISTRO: &str = "jazzy";

/// How a bag's files store messages.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Storage {
    /// MCAP files (`.mcap`), profile `ros2`.
    Mcap,
    /// sqlite3 databases (`.db3`).
    Sqlite3,
}

impl Storage {
    /// The `storage_identifier` of metadata.yaml.
    pub fn identifier(self) -> &'static str {
        match self {
            Storage::Mcap => "mcap",
            Storage::Sqlite3 => "sqlite3",
        }
    }

    /// The file extension of a storage file, without the dot.
    pub fn extension(self) -> &'static str {
        match self {
            Storage::Mcap => "mcap",
            Storage::Sqlite3 => "db3",
        }
    }

    pub fn from_identifier(identifier: &str) -> Option<Self> {
        match identifier {
            "mcap" => Some(Storage::Mcap),
            "sqlite3" => Some(Storage::Sqlite3),
            _ => None,
        }
    }

    pub fn from_extension(path: &Path) -> Option<Self> {
        match path.extension()?.to_str()? {
            "mcap" => Some(Storage::Mcap),
            "db3" => Some(Storage::Sqlite3),
            _ => None,
        }
    }
}

#[derive(Debug, Clone, Serialize, Deserialize)]
pub(crate) struct MetadataFile {
    pub rosbag2_bagfile_information: BagInfo,
}

/// The `rosbag2_bagfile_information` map.
#[derive(Debug, Clone, Default, Serialize, Deserialize)]
#[serde(default)]
pub(crate) struct BagInfo {
    pub version: u32,
    pub storage_identifier: String,
    pub duration: Duration,
    pub starting_time: StartingTime,
    pub message_count: u64,
    pub topics_with_message_count: Vec<TopicWithCount>,
    pub compression_format: String,
    pub compression_mode: String,
    pub relative_file_paths: Vec<String>,
    pub files: Vec<FileInfo>,
    pub custom_data: Option<BTreeMap<String, String>>,
    pub ros_distro: String,
}

#[derive(Debug, Clone, Copy, Default, Serialize, Deserialize)]
pub(crate) struct Duration {
    pub nanoseconds: i64,
}

#[derive(Debug, Clone, Copy, Default, Serialize, Deserialize)]
pub(crate) struct StartingTime {
    pub nanoseconds_since_epoch: i64,
}

#[derive(Debug, Clone, Default, Serialize, Deserialize)]
#[serde(default)]
pub(crate) struct TopicWithCount {
    pub topic_metadata: TopicMetadata,
    pub message_count: u64,
}

#[derive(Debug, Clone, Default, Serialize, Deserialize)]
#[serde(default)]
pub(crate) struct TopicMetadata {
    pub name: String,
    #[serde(rename = "type")]
    pub type_name: String,
    pub serialization_format: String,
    pub offered_qos_profiles: serde_norway::Value,
    pub type_description_hash: String,
}

#[derive(Debug, Clone, Default, Serialize, Deserialize)]
#[serde(default)]
pub(crate) struct FileInfo {
    pub path: String,
    pub starting_time: StartingTime,
    pub duration: Duration,
    pub message_count: u64,
}

impl BagInfo {
    /// Reads `<dir>/metadata.yaml`.
    pub fn read(dir: &Path) -> Result<Self, BagError> {
        let path = dir.join("metadata.yaml");
        let text = std::fs::read_to_string(&path).map_err(|e| BagError::io(&path, e))?;
        let file: MetadataFile = serde_norway::from_str(&text)
            .map_err(|e| BagError::Metadata { path: path.clone(), message: e.to_string() })?;
        Ok(file.rosbag2_bagfile_information)
    }

    /// The storage the metadata names.
    pub fn storage(&self, dir: &Path) -> Result<Storage, BagError> {
        Storage::from_identifier(&self.storage_identifier).ok_or_else(|| {
            BagError::unsupported(
                &dir.join("metadata.yaml"),
                format!("storage {:?} (only mcap and sqlite3 are)", self.storage_identifier),
            )
        })
    }

    /// The storage files, resolved against the bag directory. Versions before 4 listed paths with the bag's
    /// directory in front; those are resolved by file name.
    pub fn file_paths(&self, dir: &Path) -> Vec<PathBuf> {
        self.relative_file_paths
            .iter()
            .map(|relative| {
                let direct = dir.join(relative);
                match Path::new(relative).file_name() {
                    Some(name) if !direct.exists() => dir.join(name),
                    _ => direct,
                }
            })
            .collect()
    }

    /// Fails unless messages are stored uncompressed by rosbag2 itself (MCAP chunk compression is fine).
    pub fn check_compression(&self, dir: &Path) -> Result<(), BagError> {
        let mode = self.compression_mode.to_ascii_lowercase();
        if mode.is_empty() || mode == "none" {
            return Ok(());
        }
        Err(BagError::unsupported(
            &dir.join("metadata.yaml"),
            format!(
                "rosbag2 {mode} compression ({}); decompress the bag first (ros2 bag convert)",
                self.compression_format
            ),
        ))
    }

    /// The metadata.yaml document.
    pub fn to_yaml(&self) -> String {
        let file = MetadataFile { rosbag2_bagfile_information: self.clone() };
        serde_norway::to_string(&file).expect("metadata serialises to YAML")
    }

    /// The inner map alone, as rosbag2 embeds it in its storage files.
    pub fn to_embedded_yaml(&self) -> String {
        serde_norway::to_string(self).expect("metadata serialises to YAML")
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn reads_the_pandaset_metadata() {
        let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../shared/data/pandaset-002");
        let info = BagInfo::read(&dir).unwrap();
        assert_eq!(info.version, 9);
        assert_eq!(info.storage(&dir).unwrap(), Storage::Mcap);
        assert_eq!(info.file_paths(&dir), [dir.join("pandaset-002.mcap")]);
        assert_eq!(info.topics_with_message_count.len(), 2);
        assert_eq!(info.topics_with_message_count[1].topic_metadata.type_name, "tf2_msgs/msg/TFMessage");
        assert_eq!(info.topics_with_message_count[0].message_count, 40);
        info.check_compression(&dir).unwrap();
    }

    #[test]
    fn written_yaml_reads_back() {
        let info = BagInfo {
            version: METADATA_VERSION,
            storage_identifier: "sqlite3".into(),
            message_count: 3,
            compression_mode: "file".into(),
            compression_format: "zstd".into(),
            relative_file_paths: vec!["a_0.db3".into()],
            ..BagInfo::default()
        };
        let back: MetadataFile = serde_norway::from_str(&info.to_yaml()).unwrap();
        let back = back.rosbag2_bagfile_information;
        assert_eq!((back.version, back.message_count), (9, 3));
        assert_eq!(back.relative_file_paths, ["a_0.db3"]);
        let err = back.check_compression(Path::new("bag")).unwrap_err().to_string();
        assert!(err.contains("file compression (zstd)"), "{err}");
    }
}
