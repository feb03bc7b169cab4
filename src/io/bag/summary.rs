//! What a bag holds, told without reading its messages: an MCAP file's
//! summary section (channels and per-channel counts, found from the footer),
//! a SQLite3 bag's topics table and counts.

use super::message::{TopicInfo, Topics};
use super::storage::{self, Kind};
use mcap::sans_io::{SummaryReadEvent, SummaryReader, SummaryReaderOptions};
use std::io::{Read, Seek};
use std::path::Path;

/// The bag's topics and counts, or None when the bag does not say them
/// without a full read (an MCAP file with no summary or statistics).
pub fn topics(path: &Path) -> Option<Topics> {
    let mut all = Topics::new();
    for (file, kind) in storage::files_of(path).ok()? {
        let part = match kind {
            Kind::Mcap => mcap_topics(&file)?,
            Kind::Sqlite => {
                let mut t = Topics::new();
                super::sqlite::read(&file, &|_, _| false, &mut t, &mut |_| Ok(())).ok()?;
                t
            }
        };
        for (name, info) in part {
            let e = all.entry(name).or_insert_with(|| TopicInfo {
                count: 0,
                span: None,
                ..info.clone()
            });
            e.count += info.count;
            e.span = match (e.span, info.span) {
                (Some((a, b)), Some((c, d))) => Some((a.min(c), b.max(d))),
                (x, y) => x.or(y),
            };
        }
    }
    Some(all)
}

fn mcap_topics(path: &Path) -> Option<Topics> {
    let mut file = std::fs::File::open(path).ok()?;
    let size = file.metadata().ok()?.len();
    let mut reader = SummaryReader::new_with_options(
        SummaryReaderOptions::default()
            .with_file_size(size)
            .with_record_length_limit(64 << 20),
    );
    while let Some(event) = reader.next_event() {
        match event.ok()? {
            SummaryReadEvent::ReadRequest(n) => {
                let read = file.read(reader.insert(n)).ok()?;
                reader.notify_read(read);
            }
            SummaryReadEvent::SeekRequest(to) => {
                let pos = file.seek(to).ok()?;
                reader.notify_seeked(pos);
            }
        }
    }
    let summary = reader.finish()?;
    let stats = summary.stats?;
    let mut topics = Topics::new();
    for (id, ch) in &summary.channels {
        let n = stats.channel_message_counts.get(id).copied().unwrap_or(0);
        let e = topics.entry(ch.topic.clone()).or_insert_with(|| TopicInfo {
            name: ch.topic.clone(),
            msg_type: ch
                .schema
                .as_ref()
                .map(|s| s.name.clone())
                .unwrap_or_default(),
            encoding: ch.message_encoding.clone(),
            count: 0,
            span: None,
        });
        e.count += n;
        if n > 0 {
            let span = (
                i64::try_from(stats.message_start_time).unwrap_or(i64::MAX),
                i64::try_from(stats.message_end_time).unwrap_or(i64::MAX),
            );
            // The statistics give the file's span, not each channel's.
            e.span = Some(span);
        }
    }
    Some(topics)
}
