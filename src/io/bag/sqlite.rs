//! rosbag2's SQLite3 storage (`.db3`): a `topics` table and a `messages`
//! table of (topic_id, timestamp, data) rows, streamed in timestamp order.

use super::message::{count, RawMessage, Topics};
use crate::error::{Error, Result};
use rusqlite::{Connection, OpenFlags};
use std::collections::HashMap;
use std::path::Path;

struct Topic {
    name: String,
    msg_type: String,
    encoding: String,
}

fn db_error(path: &Path, what: &str, e: rusqlite::Error) -> Error {
    Error::input(path, 0, what, format!("SQLite3 bag: {e}"))
}

pub fn read(
    path: &Path,
    wanted: &dyn Fn(&str, &str) -> bool,
    topics: &mut Topics,
    f: &mut dyn FnMut(&RawMessage) -> Result<()>,
) -> Result<()> {
    let db = Connection::open_with_flags(
        path,
        OpenFlags::SQLITE_OPEN_READ_ONLY | OpenFlags::SQLITE_OPEN_NO_MUTEX,
    )
    .map_err(|e| db_error(path, "", e))?;
    let mut by_id: HashMap<i64, Topic> = HashMap::new();
    {
        let mut q = db
            .prepare("SELECT id, name, type, serialization_format FROM topics")
            .map_err(|e| db_error(path, "topics", e))?;
        let rows = q
            .query_map([], |r| {
                Ok((
                    r.get::<_, i64>(0)?,
                    Topic {
                        name: r.get(1)?,
                        msg_type: r.get(2)?,
                        encoding: r.get(3)?,
                    },
                ))
            })
            .map_err(|e| db_error(path, "topics", e))?;
        for row in rows {
            let (id, t) = row.map_err(|e| db_error(path, "topics", e))?;
            by_id.insert(id, t);
        }
    }
    // Every topic is counted in SQL; only wanted topics' rows are read.
    {
        let mut q = db
            .prepare(
                "SELECT topic_id, COUNT(*), MIN(timestamp), MAX(timestamp) FROM messages \
                 GROUP BY topic_id",
            )
            .map_err(|e| db_error(path, "messages", e))?;
        let mut rows = q.query([]).map_err(|e| db_error(path, "messages", e))?;
        while let Some(r) = rows.next().map_err(|e| db_error(path, "messages", e))? {
            let id: i64 = r.get(0).map_err(|e| db_error(path, "messages", e))?;
            let n: i64 = r.get(1).map_err(|e| db_error(path, "messages", e))?;
            let lo: i64 = r.get(2).map_err(|e| db_error(path, "messages", e))?;
            let hi: i64 = r.get(3).map_err(|e| db_error(path, "messages", e))?;
            let t = by_id.get(&id).ok_or_else(|| {
                Error::input(
                    path,
                    0,
                    "messages.topic_id",
                    format!("{id} is not a topic's id"),
                )
            })?;
            if wanted(&t.name, &t.msg_type) {
                continue; // counted as its rows are read below
            }
            count(topics, &t.name, &t.msg_type, &t.encoding, lo);
            let info = topics.get_mut(&t.name).expect("just counted");
            info.count += n.max(1) as u64 - 1;
            info.span = info.span.map(|(a, b)| (a.min(lo), b.max(hi)));
        }
    }
    let ids: Vec<String> = by_id
        .iter()
        .filter(|(_, t)| wanted(&t.name, &t.msg_type))
        .map(|(id, _)| id.to_string())
        .collect();
    if ids.is_empty() {
        return Ok(());
    }
    let sql = format!(
        "SELECT topic_id, timestamp, data FROM messages WHERE topic_id IN ({}) \
         ORDER BY timestamp, id",
        ids.join(",")
    );
    let mut q = db
        .prepare(&sql)
        .map_err(|e| db_error(path, "messages", e))?;
    let mut rows = q.query([]).map_err(|e| db_error(path, "messages", e))?;
    while let Some(r) = rows.next().map_err(|e| db_error(path, "messages", e))? {
        let id: i64 = r
            .get(0)
            .map_err(|e| db_error(path, "messages.topic_id", e))?;
        let t: i64 = r
            .get(1)
            .map_err(|e| db_error(path, "messages.timestamp", e))?;
        let data = r
            .get_ref(2)
            .and_then(|v| v.as_blob().map_err(Into::into))
            .map_err(|e| db_error(path, "messages.data", e))?;
        let topic = &by_id[&id];
        let index = count(topics, &topic.name, &topic.msg_type, &topic.encoding, t);
        f(&RawMessage {
            topic: &topic.name,
            msg_type: &topic.msg_type,
            encoding: &topic.encoding,
            log_time: t,
            index,
            data,
        })?;
    }
    Ok(())
}
