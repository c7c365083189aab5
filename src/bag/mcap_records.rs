//! MCAP record framing, and a check of every record's length-prefixed fields before `mcap` parses it.
//!
//! `mcap` 0.26 parses record fields with binrw, which reserves a string's declared length before reading a
//! byte of it: one corrupt length in a 100-byte Channel record asks the allocator for up to 4 GiB (a finding
//! of the `mcap_bag` fuzz target), and an Attachment shorter than its fixed fields makes it slice out of
//! range. So every record that `mcap` parses is checked here first — the summary section is walked before
//! `Summary::read`, a scan checks each record before it parses it, and the records inside a chunk come out of
//! [`for_each_chunk_record`] checked — and every length must fit inside its record. What `mcap` then
//! allocates is bounded by the bytes it was given.

use std::path::Path;

use mcap::records::op;
use mcap::sans_io::linear_reader::{LinearReadEvent, LinearReader, LinearReaderOptions};
use mcap::MAGIC;

use super::BagError;

/// Opcode and length field in front of every record body.
pub(super) const RECORD_PREFIX_LEN: usize = 9;

/// Footer record (prefix and 20-byte body) and the end magic.
const FOOTER_AND_MAGIC_LEN: usize = RECORD_PREFIX_LEN + 20 + 8;

/// The record at `offset`: opcode, body and the offset of the next record.
pub(super) fn record_at<'a>(path: &Path, buf: &'a [u8], offset: usize) -> Result<(u8, &'a [u8], usize), BagError> {
    let at = Some(offset as u64);
    let Some(prefix) = buf.get(offset..).and_then(|b| b.first_chunk::<RECORD_PREFIX_LEN>()) else {
        return Err(BagError::corrupt_mcap(path, at, "file ends inside a record header"));
    };
    let len = u64::from_le_bytes(prefix[1..].try_into().expect("8 length bytes"));
    let start = offset + RECORD_PREFIX_LEN;
    let available = (buf.len() - start) as u64;
    if len > available {
        return Err(BagError::corrupt_mcap(
            path,
            at,
            format!("record of {len} bytes runs past the end of the file ({available} bytes left)"),
        ));
    }
    let end = start + len as usize;
    Ok((prefix[0], &buf[start..end], end))
}

/// Checks the summary section that `Summary::read` will parse: the records from the footer's summary start
/// to the footer. A file whose footer `mcap` will refuse anyway, or that has no summary, passes.
pub(super) fn check_summary_section(path: &Path, buf: &[u8], record_length_limit: usize) -> Result<(), BagError> {
    let Some(footer_at) = buf.len().checked_sub(FOOTER_AND_MAGIC_LEN) else { return Ok(()) };
    if buf[footer_at] != op::FOOTER {
        return Ok(());
    }
    let body = footer_at + RECORD_PREFIX_LEN;
    let summary_start = u64::from_le_bytes(buf[body..body + 8].try_into().expect("8 bytes"));
    if summary_start == 0 {
        return Ok(());
    }
    let start = usize::try_from(summary_start).unwrap_or(usize::MAX);
    if start < MAGIC.len() || start > footer_at {
        return Err(BagError::corrupt_mcap(path, Some(summary_start), "summary section starts outside the file"));
    }
    check_records(path, buf, start, record_length_limit)
}

/// Checks every record from `start` up to and including the first footer, and the records inside every chunk
/// among them.
fn check_records(path: &Path, buf: &[u8], start: usize, record_length_limit: usize) -> Result<(), BagError> {
    let mut pos = start;
    loop {
        if pos + MAGIC.len() >= buf.len() {
            return Ok(()); // No footer: `mcap` refuses the section itself.
        }
        let (opcode, body, next) = record_at(path, buf, pos)?;
        check_record(path, pos, opcode, body)?;
        match opcode {
            op::FOOTER => return Ok(()),
            op::CHUNK => for_each_chunk_record(path, &buf[pos..next], pos, record_length_limit, |_, _| Ok(()))?,
            _ => {}
        }
        pos = next;
    }
}

/// [`check_fields`] for the record at file offset `offset`, as a bag error.
pub(super) fn check_record(path: &Path, offset: usize, opcode: u8, body: &[u8]) -> Result<(), BagError> {
    check_fields(opcode, body).map_err(|m| BagError::corrupt_mcap(path, Some(offset as u64), m))
}

/// Decompresses the chunk record `chunk` (prefix and body, at file offset `offset`; its own fields already
/// checked) and hands every record inside it to `visit` as opcode and body, each checked first.
pub(super) fn for_each_chunk_record(
    path: &Path,
    chunk: &[u8],
    offset: usize,
    record_length_limit: usize,
    mut visit: impl FnMut(u8, &[u8]) -> Result<(), BagError>,
) -> Result<(), BagError> {
    let at = Some(offset as u64);
    let options = LinearReaderOptions::default()
        .with_skip_start_magic(true)
        .with_skip_end_magic(true)
        .with_record_length_limit(record_length_limit);
    let mut reader = LinearReader::new_with_options(options);
    let mut input = chunk;
    while let Some(event) = reader.next_event() {
        match event.map_err(|e| BagError::mcap(path, at, e))? {
            LinearReadEvent::ReadRequest(wanted) => {
                let n = wanted.min(input.len());
                reader.insert(n).copy_from_slice(&input[..n]);
                reader.notify_read(n);
                input = &input[n..];
            }
            LinearReadEvent::Record { opcode, data } => {
                check_fields(opcode, data).map_err(|m| BagError::corrupt_mcap(path, at, format!("in chunk: {m}")))?;
                visit(opcode, data)?;
            }
        }
    }
    Ok(())
}

/// Checks that the fields of one record body, laid out as the MCAP specification says for `opcode`, fit
/// inside it. Unknown opcodes (which `mcap` does not parse) pass.
pub(super) fn check_fields(opcode: u8, body: &[u8]) -> Result<(), String> {
    let mut fields = Fields { body, at: 0, record: record_name(opcode) };
    match opcode {
        op::HEADER => {
            fields.string("profile")?;
            fields.string("library")?;
        }
        op::FOOTER => fields.fixed(20, "footer")?,
        op::SCHEMA => {
            fields.fixed(2, "id")?;
            fields.string("name")?;
            fields.string("encoding")?;
            fields.prefixed32("data")?;
        }
        op::CHANNEL => {
            fields.fixed(4, "ids")?;
            fields.string("topic")?;
            fields.string("message encoding")?;
            fields.string_map("metadata")?;
        }
        op::MESSAGE => fields.fixed(22, "header")?,
        op::CHUNK => {
            fields.fixed(28, "header")?;
            fields.string("compression")?;
            fields.prefixed64("records")?;
        }
        op::MESSAGE_INDEX => {
            fields.fixed(2, "channel id")?;
            fields.prefixed32("entries")?;
        }
        op::CHUNK_INDEX => {
            fields.fixed(32, "offsets")?;
            fields.prefixed32("message index offsets")?;
            fields.fixed(8, "message index length")?;
            fields.string("compression")?;
            fields.fixed(16, "sizes")?;
        }
        op::ATTACHMENT => {
            fields.fixed(16, "times")?;
            fields.string("name")?;
            fields.string("media type")?;
            fields.prefixed64("data")?;
            fields.fixed(4, "crc")?;
        }
        op::ATTACHMENT_INDEX => {
            fields.fixed(40, "offsets")?;
            fields.string("name")?;
            fields.string("media type")?;
        }
        op::STATISTICS => {
            fields.fixed(42, "counts")?;
            fields.prefixed32("channel message counts")?;
        }
        op::METADATA => {
            fields.string("name")?;
            fields.string_map("metadata")?;
        }
        op::METADATA_INDEX => {
            fields.fixed(16, "offsets")?;
            fields.string("name")?;
        }
        op::SUMMARY_OFFSET => fields.fixed(17, "group")?,
        op::DATA_END => fields.fixed(4, "crc")?,
        _ => {}
    }
    Ok(())
}

fn record_name(opcode: u8) -> &'static str {
    match opcode {
        op::HEADER => "header",
        op::FOOTER => "footer",
        op::SCHEMA => "schema",
        op::CHANNEL => "channel",
        op::MESSAGE => "message",
        op::CHUNK => "chunk",
        op::MESSAGE_INDEX => "message index",
        op::CHUNK_INDEX => "chunk index",
        op::ATTACHMENT => "attachment",
        op::ATTACHMENT_INDEX => "attachment index",
        op::STATISTICS => "statistics",
        op::METADATA => "metadata",
        op::METADATA_INDEX => "metadata index",
        op::SUMMARY_OFFSET => "summary offset",
        op::DATA_END => "data end",
        _ => "unknown",
    }
}

/// A cursor over one record body that only measures.
struct Fields<'a> {
    body: &'a [u8],
    at: usize,
    record: &'static str,
}

impl Fields<'_> {
    fn left(&self) -> usize {
        self.body.len() - self.at
    }

    fn fixed(&mut self, len: usize, what: &str) -> Result<(), String> {
        if len > self.left() {
            return Err(format!("{} record of {} bytes ends inside its {what}", self.record, self.body.len()));
        }
        self.at += len;
        Ok(())
    }

    fn length(&mut self, width: usize, what: &str) -> Result<u64, String> {
        let start = self.at;
        self.fixed(width, what)?;
        let mut bytes = [0u8; 8];
        bytes[..width].copy_from_slice(&self.body[start..self.at]);
        Ok(u64::from_le_bytes(bytes))
    }

    fn prefixed(&mut self, width: usize, what: &str) -> Result<(), String> {
        let len = self.length(width, what)?;
        if len > self.left() as u64 {
            return Err(format!(
                "{} record: {what} of {len} bytes runs past the record's end ({} bytes left)",
                self.record,
                self.left()
            ));
        }
        self.at += len as usize;
        Ok(())
    }

    fn string(&mut self, what: &str) -> Result<(), String> {
        self.prefixed(4, what)
    }

    fn prefixed32(&mut self, what: &str) -> Result<(), String> {
        self.prefixed(4, what)
    }

    fn prefixed64(&mut self, what: &str) -> Result<(), String> {
        self.prefixed(8, what)
    }

    /// A map of strings to strings: its byte length, then key and value strings while inside it (as `mcap`
    /// reads it, each string may end past the map but not past the record).
    fn string_map(&mut self, what: &str) -> Result<(), String> {
        let byte_len = self.length(4, what)?;
        let start = self.at;
        while ((self.at - start) as u64) < byte_len {
            self.string(what)?;
            self.string(what)?;
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn string(s: &str) -> Vec<u8> {
        let mut out = (s.len() as u32).to_le_bytes().to_vec();
        out.extend_from_slice(s.as_bytes());
        out
    }

    fn channel(topic_len: u32, metadata: &[u8]) -> Vec<u8> {
        let mut body = vec![1, 0, 1, 0];
        body.extend_from_slice(&topic_len.to_le_bytes());
        body.extend_from_slice(b"/points");
        body.extend(string("cdr"));
        body.extend_from_slice(metadata);
        body
    }

    #[test]
    fn well_formed_records_pass() {
        let mut map = string("k");
        map.extend(string("value"));
        let mut metadata = (map.len() as u32).to_le_bytes().to_vec();
        metadata.extend(map);
        assert_eq!(check_fields(op::CHANNEL, &channel(7, &metadata)), Ok(()));
        assert_eq!(check_fields(op::CHANNEL, &channel(7, &0u32.to_le_bytes())), Ok(()));
        assert_eq!(check_fields(op::FOOTER, &[0; 20]), Ok(()));
        assert_eq!(check_fields(0x80, &[]), Ok(()), "unknown opcodes are not parsed");
    }

    #[test]
    fn a_length_past_the_record_is_refused_before_anything_is_allocated() {
        let err = check_fields(op::CHANNEL, &channel(u32::MAX, &0u32.to_le_bytes())).unwrap_err();
        assert!(err.contains("channel record: topic of 4294967295 bytes runs past"), "{err}");
        // A string inside the metadata map, one byte too long.
        let mut metadata = 9u32.to_le_bytes().to_vec();
        metadata.extend(string("k"));
        metadata.extend_from_slice(&5u32.to_le_bytes());
        metadata.extend_from_slice(b"vale");
        let err = check_fields(op::CHANNEL, &channel(7, &metadata)).unwrap_err();
        assert!(err.contains("metadata of 5 bytes runs past the record's end (4 bytes left)"), "{err}");
    }

    #[test]
    fn records_shorter_than_their_fixed_fields_are_refused() {
        assert!(check_fields(op::FOOTER, &[0; 19]).unwrap_err().contains("footer record of 19 bytes"));
        assert!(check_fields(op::MESSAGE, &[0; 21]).is_err());
        // An attachment without room for its CRC (`mcap` would slice out of range).
        let mut attachment = vec![0; 16];
        attachment.extend(string("a"));
        attachment.extend(string("b"));
        attachment.extend_from_slice(&0u64.to_le_bytes());
        let err = check_fields(op::ATTACHMENT, &attachment).unwrap_err();
        assert!(err.contains("ends inside its crc"), "{err}");
        attachment.extend_from_slice(&[0; 4]);
        assert_eq!(check_fields(op::ATTACHMENT, &attachment), Ok(()));
    }
}
