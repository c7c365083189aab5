//! rosbag2 input and output: reading bags in either storage (MCAP, sqlite3) as streams of raw CDR messages in
//! log-time order, writing new bags in either storage, CDR (de)serialisation, the message definitions of
//! `msg/`, and the `info` summary of a bag.
//!
//! ```no_run
//! use lidar_upsampler::bag::{BagReader, BagWriter, Storage};
//! # fn main() -> Result<(), lidar_upsampler::bag::BagError> {
//! let bag = BagReader::open("in_bag")?;
//! let mut out = BagWriter::create("out_bag", Storage::Mcap)?;
//! for topic in bag.topics() {
//!     out.add_topic_like(topic)?;
//! }
//! for message in bag.all_messages()? {
//!     let message = message?;
//!     out.write(&message.topic, message.log_time_ns, &message.data)?;
//! }
//! out.finish()?;
//! # Ok(())
//! # }
//! ```

pub mod cdr;
mod error;
pub mod info;
#[allow(unsafe_code)] // memory-maps the storage file
mod mcap_reader;
mod mcap_records;
mod mcap_writer;
mod merge;
mod metadata;
mod reader;
pub mod schema;
mod sqlite_reader;
mod sqlite_writer;
pub mod tf;
mod writer;

pub use error::BagError;
pub use info::{summarize, BagSummary, CloudLayout, TopicSummary};
pub use metadata::Storage;
pub use reader::{BagMessage, BagReader, Messages, TopicInfo};
pub use schema::MessageSchema;
pub use tf::{sensor_poses, Quaternion, TfMessage, Transform, TransformStamped, Vector3};
pub use writer::BagWriter;
