//! MCAP bags through Foxglove's streaming reader: the file is pulled in as
//! needed and one chunk at a time is held (decompressed, its CRC checked
//! before any of its messages is handed over), so a bag far larger than
//! memory reads in the memory of its largest chunk.

use super::message::{count, RawMessage, Topics};
use crate::error::{Error, Result};
use mcap::sans_io::LinearReaderOptions;
use std::path::Path;

pub fn read(
    path: &Path,
    wanted: &dyn Fn(&str, &str) -> bool,
    topics: &mut Topics,
    f: &mut dyn FnMut(&RawMessage) -> Result<()>,
) -> Result<()> {
    let file = std::fs::File::open(path).map_err(|e| Error::io(path, e))?;
    let limit = crate::limits::Limit::DecompressedBytes.value();
    let options = LinearReaderOptions::default()
        .with_prevalidate_chunk_crcs(true)
        .with_validate_data_section_crc(true)
        .with_record_length_limit(usize::try_from(limit).unwrap_or(usize::MAX));
    let reader = mcap::io::MessageReader::new_with_options(std::io::BufReader::new(file), options);
    // Where the reader was when an error came: the last message read.
    let mut last: Option<(String, u64)> = None;
    for m in reader {
        let m = m.map_err(|e| mcap_error(path, &e, &last))?;
        let channel = &m.channel;
        let msg_type = channel.schema.as_ref().map_or("", |s| s.name.as_str());
        let t = i64::try_from(m.log_time).unwrap_or(i64::MAX);
        let index = count(
            topics,
            &channel.topic,
            msg_type,
            &channel.message_encoding,
            t,
        );
        if wanted(&channel.topic, msg_type) {
            f(&RawMessage {
                topic: &channel.topic,
                msg_type,
                encoding: &channel.message_encoding,
                log_time: t,
                index,
                data: &m.data,
            })?;
        }
        match &mut last {
            Some((topic, i)) if *topic == channel.topic => *i = index,
            _ => last = Some((channel.topic.clone(), index)),
        }
    }
    Ok(())
}

/// An MCAP reading error as an input error: which record was bad, and the
/// last message read before it.
fn mcap_error(path: &Path, e: &mcap::McapError, last: &Option<(String, u64)>) -> Error {
    use mcap::McapError as M;
    let field = match e {
        M::BadChunkCrc { .. }
        | M::UnexpectedEoc
        | M::BadChunkLength { .. }
        | M::DecompressionError(_)
        | M::UnsupportedCompression(_) => "chunk",
        M::BadDataCrc { .. } => "data_section_crc",
        M::BadMagic => "magic",
        M::UnexpectedEof => "record",
        _ => "record",
    };
    let where_ = match last {
        Some((topic, i)) => format!("after topic {topic} message index {i}"),
        None => "before the first message".to_string(),
    };
    let what = match e {
        M::UnexpectedEof => "the file ends in the middle of a record (truncated?)".to_string(),
        e => e.to_string(),
    };
    Error::input(path, 0, field, format!("MCAP: {what}, {where_}"))
}
