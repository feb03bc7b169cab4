//! Where in a TOML file a problem is: the 1-based line of a byte offset and
//! the dotted field name there (`laser.sigma`, `circle[2].radius`), so scene
//! errors can name both.

use crate::error::Error;
use std::path::Path;

/// Turns a TOML error into an input error at the line of its span, naming
/// the key there (or the missing / unknown key the message quotes).
pub(crate) fn toml_error(text: &str, path: &Path, e: &toml::de::Error) -> Error {
    let offset = e.span().map_or(0, |s| s.start);
    let line = if e.span().is_some() {
        line_of(text, offset)
    } else {
        0
    };
    let msg = e.message().trim();
    let quoted = ["missing field `", "unknown field `"]
        .iter()
        .find_map(|p| msg.strip_prefix(p))
        .and_then(|rest| rest.split('`').next());
    let at = key_at(text, offset);
    let unknown = msg.starts_with("unknown field");
    let field = match (quoted, at.key, at.header) {
        // An unknown table: the header itself is the bad key.
        (Some(_), _, Some(h)) if unknown => h,
        (Some(q), _, _) => join(&at.table, q),
        (None, Some(k), _) => join(&at.table, &k),
        (None, None, _) => at.table,
    };
    Error::input(path, line, field, msg)
}

fn join(table: &str, key: &str) -> String {
    if table.is_empty() {
        key.to_string()
    } else {
        format!("{table}.{key}")
    }
}

/// 1-based line of a byte offset.
pub(crate) fn line_of(text: &str, offset: usize) -> usize {
    let end = offset.min(text.len());
    text.as_bytes()[..end]
        .iter()
        .filter(|&&b| b == b'\n')
        .count()
        + 1
}

/// Where an offset is in terms of keys.
struct KeyAt {
    /// The table in effect (`laser`, `circle[2]`; empty at the top).
    table: String,
    /// The key whose value is there: the `key =` on that line, or on the line
    /// a multi-line value started.
    key: Option<String>,
    /// The header's name when the offset is on a table header line.
    header: Option<String>,
}

/// A plain line scan: enough for the flat layout scenes use.
fn key_at(text: &str, offset: usize) -> KeyAt {
    let target = line_of(text, offset);
    let mut table = String::new();
    let mut counts: Vec<(String, usize)> = Vec::new();
    let mut key = None;
    let mut header_line = None;
    for (i, raw) in text.lines().enumerate().take(target) {
        let l = raw.trim();
        let last = i + 1 == target;
        if let Some(name) = l.strip_prefix("[[").and_then(|r| r.split("]]").next()) {
            let name = name.trim().to_string();
            let n = match counts.iter_mut().find(|(k, _)| *k == name) {
                Some((_, n)) => {
                    *n += 1;
                    *n
                }
                None => {
                    counts.push((name.clone(), 0));
                    0
                }
            };
            table = format!("{name}[{n}]");
            key = None;
            header_line = last.then_some(name);
        } else if let Some(name) = header(l) {
            table = name.clone();
            key = None;
            header_line = last.then_some(name);
        } else if let Some(name) = last.then(|| broken_header(l)).flatten() {
            // `[laser` without its `]`: the error is about that table.
            table = name;
            key = None;
        } else if let Some((k, _)) = l.split_once('=') {
            let k = k.trim();
            if !k.is_empty() && !k.starts_with('#') {
                key = Some(k.trim_matches('"').to_string());
            }
        }
    }
    KeyAt {
        table,
        key,
        header: header_line,
    }
}

/// The name in a `[table]` header line. A line of a multi-line array such as
/// `[2.0, 3.0],` is not one: a table name starts like a key and the line ends
/// after the bracket (or in a comment).
fn header(l: &str) -> Option<String> {
    let (name, rest) = l.strip_prefix('[')?.split_once(']')?;
    let name = name.trim();
    let starts_like_key = name
        .chars()
        .next()
        .is_some_and(|c| c.is_ascii_alphabetic() || c == '_' || c == '"' || c == '\'');
    let rest = rest.trim();
    (starts_like_key && (rest.is_empty() || rest.starts_with('#'))).then(|| name.to_string())
}

/// The name of a table header the error's line starts but does not close
/// (`[laser`, `[[circle`).
fn broken_header(l: &str) -> Option<String> {
    let name = l.trim_start_matches('[').split([']', '#']).next()?.trim();
    let starts_like_key = name
        .chars()
        .next()
        .is_some_and(|c| c.is_ascii_alphabetic() || c == '_' || c == '"' || c == '\'');
    (l.starts_with('[') && starts_like_key).then(|| name.to_string())
}
