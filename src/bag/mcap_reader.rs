//! Reading one MCAP storage file: memory-mapped, its topics from the summary section, its messages streamed in
//! log-time order one decompressed chunk at a time (uncompressed, zstd or lz4 chunks).
//!
//! Ordering: the summary's chunk indexes drive `mcap`'s sans-io `IndexedReader` in log-time order. It loads
//! chunks by start time and, where chunks overlap in time or hold messages out of order, keeps the overlapping
//! chunks decompressed together and sorts their messages, so the output is in log-time order whatever order the
//! recorder wrote. Memory is one decompressed chunk in the common case (chunks that do not overlap).
//!
//! A file without a usable summary (no chunk indexes or no statistics: an unindexed or unchunked writer) is
//! first scanned once: every record is walked to rebuild the chunk indexes, schemas, channels and counts, and
//! messages outside chunks are indexed by (log time, offset) and merged with the chunked ones. (A file with
//! chunk indexes is trusted to keep every message in chunks, as every rosbag2 writer does.) A file that does
//! not end with the MCAP magic (truncated, or still being written) is an error.
//!
//! No record reaches `mcap`'s parser before `mcap_records` has checked that its lengths fit inside it.

use std::borrow::Cow;
use std::collections::{BTreeMap, HashMap, HashSet};
use std::fs::File;
use std::path::{Path, PathBuf};
use std::sync::Arc;

use mcap::read::parse_record;
use mcap::records::{self, ChunkIndex, Record, Statistics};
use mcap::sans_io::indexed_reader::{IndexedReadEvent, IndexedReader, IndexedReaderOptions, ReadOrder};
use mcap::{Channel, Schema, Summary, MAGIC};
use memmap2::Mmap;

use super::mcap_records::{check_record, check_summary_section, for_each_chunk_record, record_at};
use super::merge::{self, MessageStream};
use super::{BagError, BagMessage, MessageSchema, TopicInfo};

/// The largest record or decompressed chunk accepted; a larger length is taken for corruption.
const MAX_RECORD_LEN: u64 = 1 << 30;

pub(crate) struct McapFile {
    path: PathBuf,
    map: Mmap,
    summary: Summary,
    /// Messages outside chunks (only found by a scan), sorted by (log time, file offset).
    loose: Vec<LooseMessage>,
    channel_topics: HashMap<u16, Arc<str>>,
    topics: Vec<TopicInfo>,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
struct LooseMessage {
    log_time: u64,
    /// File offset of the message record.
    offset: usize,
    channel_id: u16,
}

impl McapFile {
    pub fn open(path: &Path) -> Result<Self, BagError> {
        let file = File::open(path).map_err(|e| BagError::io(path, e))?;
        // SAFETY: the mapping is only read. Bags are not modified while they are read; a file truncated under
        // a live mapping would fault on access, which no safe reader of a memory map can rule out.
        let map = unsafe { Mmap::map(&file) }.map_err(|e| BagError::io(path, e))?;
        if !map.starts_with(MAGIC) {
            return Err(BagError::corrupt_mcap(path, Some(0), "does not start with the MCAP magic: not an MCAP file"));
        }
        if map.len() < 2 * MAGIC.len() || !map.ends_with(MAGIC) {
            return Err(BagError::corrupt_mcap(
                path,
                None,
                "does not end with the MCAP magic: the file is truncated or still being written",
            ));
        }
        check_summary_section(path, &map, MAX_RECORD_LEN as usize)?;
        let summary = Summary::read(&map).map_err(|e| BagError::mcap(path, None, e))?;
        let (summary, loose) = match summary {
            Some(s) if !s.chunk_indexes.is_empty() && s.stats.is_some() => (s, Vec::new()),
            _ => scan(path, &map)?,
        };
        check_chunk_indexes(path, &summary, map.len())?;
        let channel_topics = summary.channels.iter().map(|(&id, c)| (id, Arc::from(c.topic.as_str()))).collect();
        let topics = topics_of(&summary);
        Ok(Self { path: path.to_path_buf(), map, summary, loose, channel_topics, topics })
    }

    pub fn topics(&self) -> &[TopicInfo] {
        &self.topics
    }

    /// The messages of `topics` in log-time order.
    pub fn messages(&self, topics: &[&str]) -> Result<MessageStream<'_>, BagError> {
        let options = IndexedReaderOptions::new()
            .with_order(ReadOrder::LogTime)
            .include_topics(topics.iter().map(|t| t.to_string()))
            .with_record_length_limit(MAX_RECORD_LEN as usize);
        let reader =
            IndexedReader::new_with_options(&self.summary, options).map_err(|e| BagError::mcap(&self.path, None, e))?;
        let chunked: MessageStream<'_> = Box::new(ChunkedMessages { file: self, reader, done: false });
        if self.loose.is_empty() {
            return Ok(chunked);
        }
        let channels: HashSet<u16> = self
            .channel_topics
            .iter()
            .filter(|&(_, topic)| topics.iter().any(|t| *t == &**topic))
            .map(|(&id, _)| id)
            .collect();
        let loose = self.loose.iter().filter(move |m| channels.contains(&m.channel_id)).map(|m| self.loose_message(m));
        Ok(merge::by_log_time(vec![chunked, Box::new(loose)]))
    }

    fn topic_of(&self, channel_id: u16, offset: Option<u64>) -> Result<Arc<str>, BagError> {
        self.channel_topics.get(&channel_id).cloned().ok_or_else(|| {
            BagError::corrupt_mcap(&self.path, offset, format!("message on unknown channel {channel_id}"))
        })
    }

    fn loose_message(&self, index: &LooseMessage) -> Result<BagMessage, BagError> {
        let offset = Some(index.offset as u64);
        let (opcode, body, _) = record_at(&self.path, &self.map, index.offset)?;
        match parse_record(opcode, body).map_err(|e| BagError::mcap(&self.path, offset, e))? {
            Record::Message { header, data } => Ok(BagMessage {
                topic: self.topic_of(header.channel_id, offset)?,
                log_time_ns: header.log_time,
                data: data.into_owned(),
            }),
            _ => Err(BagError::corrupt_mcap(&self.path, offset, "indexed record is not a message")),
        }
    }
}

/// Chunked messages, driven by the indexed reader over the mapped file.
struct ChunkedMessages<'a> {
    file: &'a McapFile,
    reader: IndexedReader,
    done: bool,
}

impl Iterator for ChunkedMessages<'_> {
    type Item = Result<BagMessage, BagError>;

    fn next(&mut self) -> Option<Self::Item> {
        while !self.done {
            let result = match self.reader.next_event()? {
                Err(e) => Err(BagError::mcap(&self.file.path, None, e)),
                Ok(IndexedReadEvent::ReadChunkRequest { offset, length }) => {
                    let chunk = usize::try_from(offset)
                        .ok()
                        .and_then(|start| self.file.map.get(start..start.checked_add(length)?));
                    match chunk {
                        None => Err(BagError::corrupt_mcap(&self.file.path, Some(offset), "chunk runs past the end")),
                        Some(data) => match self.reader.insert_chunk_record_data(offset, data) {
                            Ok(()) => continue,
                            Err(e) => Err(BagError::mcap(&self.file.path, Some(offset), e)),
                        },
                    }
                }
                Ok(IndexedReadEvent::Message { header, data }) => {
                    let data = data.to_vec();
                    self.file.topic_of(header.channel_id, None).map(|topic| BagMessage {
                        topic,
                        log_time_ns: header.log_time,
                        data,
                    })
                }
            };
            self.done = result.is_err();
            return Some(result);
        }
        None
    }
}

/// Rebuilds what a summary holds by walking every record of the file once.
fn scan(path: &Path, buf: &[u8]) -> Result<(Summary, Vec<LooseMessage>), BagError> {
    let mut catalog = Catalog::default();
    let mut loose = Vec::new();
    let mut pos = MAGIC.len();
    loop {
        if pos >= buf.len() - MAGIC.len() {
            return Err(BagError::corrupt_mcap(path, Some(pos as u64), "no footer record before the end magic"));
        }
        let at = Some(pos as u64);
        let (opcode, body, next) = record_at(path, buf, pos)?;
        check_record(path, pos, opcode, body)?;
        match parse_record(opcode, body).map_err(|e| BagError::mcap(path, at, e))? {
            Record::Schema { header, data } => catalog.add_schema(header, data).map_err(|m| corrupt(path, at, m))?,
            Record::Channel(channel) => catalog.add_channel(channel).map_err(|m| corrupt(path, at, m))?,
            Record::Message { header, .. } => {
                catalog.count(header.channel_id, header.log_time);
                loose.push(LooseMessage { log_time: header.log_time, offset: pos, channel_id: header.channel_id });
            }
            Record::Chunk { header, data } => {
                if header.uncompressed_size > MAX_RECORD_LEN {
                    return Err(corrupt(path, at, format!("chunk of {} bytes", header.uncompressed_size)));
                }
                catalog.chunk_indexes.push(ChunkIndex {
                    message_start_time: header.message_start_time,
                    message_end_time: header.message_end_time,
                    chunk_start_offset: pos as u64,
                    chunk_length: (next - pos) as u64,
                    message_index_offsets: BTreeMap::new(),
                    message_index_length: 0,
                    compression: header.compression.clone(),
                    compressed_size: data.len() as u64,
                    uncompressed_size: header.uncompressed_size,
                });
                for_each_chunk_record(path, &buf[pos..next], pos, MAX_RECORD_LEN as usize, |opcode, data| {
                    match parse_record(opcode, data).map_err(|e| BagError::mcap(path, at, e))? {
                        Record::Schema { header, data } => {
                            catalog.add_schema(header, data).map_err(|m| corrupt(path, at, m))?
                        }
                        Record::Channel(channel) => catalog.add_channel(channel).map_err(|m| corrupt(path, at, m))?,
                        Record::Message { header, .. } => catalog.count(header.channel_id, header.log_time),
                        _ => {}
                    }
                    Ok(())
                })?;
            }
            Record::Footer(_) => break,
            _ => {}
        }
        pos = next;
    }
    loose.sort_unstable();
    Ok((catalog.into_summary(), loose))
}

fn corrupt(path: &Path, offset: Option<u64>, message: String) -> BagError {
    BagError::corrupt_mcap(path, offset, message)
}

/// Schemas, channels, chunks and counts gathered by a scan.
#[derive(Default)]
struct Catalog {
    schemas: HashMap<u16, Arc<Schema<'static>>>,
    channels: HashMap<u16, Arc<Channel<'static>>>,
    chunk_indexes: Vec<ChunkIndex>,
    counts: BTreeMap<u16, u64>,
    start: u64,
    end: u64,
}

impl Catalog {
    fn add_schema(&mut self, header: records::SchemaHeader, data: Cow<'_, [u8]>) -> Result<(), String> {
        if header.id == 0 {
            return Err("schema with id 0".into());
        }
        let schema =
            Schema { id: header.id, name: header.name, encoding: header.encoding, data: data.into_owned().into() };
        self.schemas.entry(schema.id).or_insert_with(|| Arc::new(schema));
        Ok(())
    }

    fn add_channel(&mut self, channel: records::Channel) -> Result<(), String> {
        let schema = match channel.schema_id {
            0 => None,
            id => {
                Some(self.schemas.get(&id).cloned().ok_or(format!("channel {} uses unknown schema {id}", channel.id))?)
            }
        };
        let channel = Channel {
            id: channel.id,
            topic: channel.topic,
            schema,
            message_encoding: channel.message_encoding,
            metadata: channel.metadata,
        };
        self.channels.entry(channel.id).or_insert_with(|| Arc::new(channel));
        Ok(())
    }

    fn count(&mut self, channel_id: u16, log_time: u64) {
        let total: u64 = self.counts.values().sum();
        if total == 0 {
            (self.start, self.end) = (log_time, log_time);
        }
        self.start = self.start.min(log_time);
        self.end = self.end.max(log_time);
        *self.counts.entry(channel_id).or_default() += 1;
    }

    fn into_summary(self) -> Summary {
        let stats = Statistics {
            message_count: self.counts.values().sum(),
            schema_count: self.schemas.len() as u16,
            channel_count: self.channels.len() as u32,
            attachment_count: 0,
            metadata_count: 0,
            chunk_count: self.chunk_indexes.len() as u32,
            message_start_time: self.start,
            message_end_time: self.end,
            channel_message_counts: self.counts,
        };
        Summary {
            stats: Some(stats),
            channels: self.channels,
            schemas: self.schemas,
            chunk_indexes: self.chunk_indexes,
            ..Summary::default()
        }
    }
}

/// Refuses chunk indexes that point outside the file or promise absurd sizes, before any is followed.
fn check_chunk_indexes(path: &Path, summary: &Summary, file_len: usize) -> Result<(), BagError> {
    for index in &summary.chunk_indexes {
        let at = Some(index.chunk_start_offset);
        let data_start = index.compressed_data_offset().map_err(|e| BagError::mcap(path, at, e))?;
        let inside = data_start.checked_add(index.compressed_size).is_some_and(|end| end <= file_len as u64);
        if !inside {
            return Err(BagError::corrupt_mcap(path, at, "chunk index points past the end of the file"));
        }
        if index.uncompressed_size > MAX_RECORD_LEN {
            return Err(BagError::corrupt_mcap(path, at, format!("chunk of {} bytes", index.uncompressed_size)));
        }
    }
    Ok(())
}

/// One `TopicInfo` per topic name (channels of the same topic are summed), in channel id order.
fn topics_of(summary: &Summary) -> Vec<TopicInfo> {
    let counts = summary.stats.as_ref().map(|s| &s.channel_message_counts);
    let mut ids: Vec<u16> = summary.channels.keys().copied().collect();
    ids.sort_unstable();
    let mut topics: Vec<TopicInfo> = Vec::new();
    for id in ids {
        let channel = &summary.channels[&id];
        let count = counts.and_then(|c| c.get(&id)).copied().unwrap_or(0);
        if let Some(known) = topics.iter_mut().find(|t| t.name == channel.topic) {
            known.message_count += count;
            continue;
        }
        let metadata = |key: &str| channel.metadata.get(key).cloned().unwrap_or_default();
        let schema = channel.schema.as_ref();
        topics.push(TopicInfo {
            name: channel.topic.clone(),
            type_name: schema.map(|s| s.name.clone()).unwrap_or_default(),
            serialization_format: channel.message_encoding.clone(),
            message_count: count,
            offered_qos_profiles: metadata("offered_qos_profiles"),
            type_description_hash: metadata("topic_type_hash"),
            schema: schema.filter(|s| !s.data.is_empty()).map(|s| MessageSchema {
                encoding: s.encoding.clone(),
                text: String::from_utf8_lossy(&s.data).into_owned(),
            }),
        });
    }
    topics
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::io::Cursor;

    use mcap::records::MessageHeader;
    use mcap::write::WriteOptions;

    /// An MCAP file with one channel whose messages carry their log time as payload.
    fn mcap_with(options: WriteOptions, times: &[u64]) -> Vec<u8> {
        let mut out = Cursor::new(Vec::new());
        {
            let mut writer = options.create(&mut out).unwrap();
            let schema = writer.add_schema("std_msgs/msg/Empty", "ros2msg", b"").unwrap();
            let channel = writer.add_channel(schema, "/t", "cdr", &BTreeMap::new()).unwrap();
            for &t in times {
                let header = MessageHeader { channel_id: channel, sequence: 0, log_time: t, publish_time: t };
                writer.write_to_known_channel(&header, &t.to_le_bytes()).unwrap();
            }
            writer.finish().unwrap();
        }
        out.into_inner()
    }

    /// (message count, log times as read, number of chunks) of an MCAP file's only topic.
    fn read_times(bytes: &[u8]) -> Result<(u64, Vec<u64>, usize), BagError> {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("t.mcap");
        std::fs::write(&path, bytes).unwrap();
        let file = McapFile::open(&path)?;
        let count = file.topics()[0].message_count;
        let mut times = Vec::new();
        for message in file.messages(&["/t"])? {
            let message = message?;
            assert_eq!(message.data, message.log_time_ns.to_le_bytes(), "payload belongs to its message");
            times.push(message.log_time_ns);
        }
        Ok((count, times, file.summary.chunk_indexes.len()))
    }

    fn has_chunk_indexes(bytes: &[u8]) -> bool {
        Summary::read(bytes).unwrap().is_some_and(|s| !s.chunk_indexes.is_empty())
    }

    const SHUFFLED: [u64; 12] = [50, 10, 40, 20, 30, 90, 60, 80, 70, 5, 100, 1];

    fn sorted() -> Vec<u64> {
        let mut sorted = SHUFFLED.to_vec();
        sorted.sort();
        sorted
    }

    #[test]
    fn overlapping_chunks_out_of_order_are_merged() {
        // Tiny chunks: every few messages a new chunk, with time ranges that overlap.
        let bytes = mcap_with(WriteOptions::new().chunk_size(Some(40)), &SHUFFLED);
        let (count, times, chunks) = read_times(&bytes).unwrap();
        assert_eq!((count, times), (12, sorted()));
        assert!(chunks >= 4, "{chunks} chunks");
    }

    #[test]
    fn lz4_and_uncompressed_chunks_are_read() {
        for compression in [Some(mcap::Compression::Lz4), None] {
            let bytes = mcap_with(WriteOptions::new().compression(compression).chunk_size(Some(64)), &SHUFFLED);
            let (count, times, chunks) = read_times(&bytes).unwrap();
            assert_eq!((count, times), (12, sorted()));
            assert!(chunks >= 4, "{chunks} chunks");
        }
    }

    #[test]
    fn files_without_chunk_indexes_are_scanned() {
        let options = WriteOptions::new().chunk_size(Some(40)).emit_chunk_indexes(false).emit_statistics(false);
        let bytes = mcap_with(options, &SHUFFLED);
        assert!(!has_chunk_indexes(&bytes));
        let (count, times, chunks) = read_times(&bytes).unwrap();
        assert_eq!((count, times), (12, sorted()));
        assert!(chunks >= 4, "{chunks} chunks rebuilt by the scan");
        let no_summary = WriteOptions::new().emit_summary_records(false).emit_summary_offsets(false);
        let no_summary = no_summary.emit_chunk_indexes(false).emit_statistics(false).emit_message_indexes(false);
        let bytes = mcap_with(no_summary, &SHUFFLED);
        assert!(Summary::read(&bytes).unwrap().is_none());
        assert_eq!(read_times(&bytes).unwrap(), (12, sorted(), 1));
    }

    #[test]
    fn a_corrupt_length_inside_a_chunk_is_refused_by_the_scan() {
        let options = WriteOptions::new().compression(None).emit_chunk_indexes(false).emit_statistics(false);
        let mut bytes = mcap_with(options, &SHUFFLED);
        let topic = b"\x02\x00\x00\x00/t";
        let at = bytes.windows(topic.len()).position(|w| w == topic).expect("the chunk's channel record");
        bytes[at..at + 4].copy_from_slice(&u32::MAX.to_le_bytes());
        let err = read_times(&bytes).unwrap_err().to_string();
        assert!(err.contains("in chunk: channel record: topic of 4294967295 bytes runs past"), "{err}");
    }

    #[test]
    fn unchunked_messages_are_sorted() {
        let bytes = mcap_with(WriteOptions::new().use_chunks(false), &SHUFFLED);
        assert!(!has_chunk_indexes(&bytes));
        assert_eq!(read_times(&bytes).unwrap(), (12, sorted(), 0));
    }

    #[test]
    fn truncated_and_garbled_files_are_errors() {
        let bytes = mcap_with(WriteOptions::new().chunk_size(Some(40)), &SHUFFLED);
        for len in [0, 8, 20, bytes.len() / 2, bytes.len() - 1] {
            let err = read_times(&bytes[..len]).unwrap_err().to_string();
            assert!(err.contains("corrupt MCAP"), "{len}: {err}");
        }
        // Flipping bytes anywhere must give messages or an error, never a panic.
        let dir = tempfile::tempdir().unwrap();
        for i in (0..bytes.len()).step_by(3) {
            let mut garbled = bytes.clone();
            garbled[i] ^= 0x5a;
            let path = dir.path().join(format!("{i}.mcap"));
            std::fs::write(&path, &garbled).unwrap();
            if let Ok(file) = McapFile::open(&path) {
                let names: Vec<&str> = file.topics().iter().map(|t| t.name.as_str()).collect();
                if let Ok(messages) = file.messages(&names) {
                    messages.for_each(drop);
                }
            }
        }
    }
}
