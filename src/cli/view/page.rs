//! The page's files (the project's own code, embedded in the binary), and
//! `occmap export MAP x.html`: the same page in one file with the map inside.

use super::served::info_of;
use super::served::Snapshot;
use occmap::engine::fixed;
use occmap::text::s_int;
use occmap::{CellState, Error, Result};
use std::path::Path;

pub const INDEX_HTML: &str = include_str!("page/index.html");
pub const GL_JS: &str = include_str!("page/gl.js");
pub const VIEWER_JS: &str = include_str!("page/viewer.js");

/// Most known cells a self-contained page may carry (about 21 bytes each,
/// a third more as base64): past it the file would be too big to share.
pub const EXPORT_MAX_KNOWN_CELLS: u64 = 1_000_000;

/// `occmap export` writes a page when the output ends in .html or .htm.
pub fn is_html(out: &Path) -> bool {
    out.extension()
        .is_some_and(|e| e.eq_ignore_ascii_case("html") || e.eq_ignore_ascii_case("htm"))
}

/// `occmap export MAP x.html`.
pub fn export_run(map_path: &Path, out: &Path) -> Result<i32> {
    let bytes = export_html(map_path, out)?;
    println!(
        "wrote {} ({} bytes; opens offline in a browser)",
        out.display(),
        s_int(bytes)
    );
    Ok(0)
}

/// Writes `out` as one HTML file holding the page and the map `map_path`.
pub fn export_html(map_path: &Path, out: &Path) -> Result<u64> {
    let snap = Snapshot::load_whole(map_path)?;
    let known = snap.summary().known_cells;
    if known > EXPORT_MAX_KNOWN_CELLS {
        return Err(Error::Invalid {
            what: "export",
            reason: format!(
                "{} has {} known cells, more than a self-contained page carries ({}); \
                 serve it instead: occmap view {}",
                map_path.display(),
                s_int(known),
                s_int(EXPORT_MAX_KNOWN_CELLS),
                map_path.display()
            ),
        });
    }
    let name = map_path
        .file_name()
        .map_or(String::new(), |n| n.to_string_lossy().into_owned());
    let mut info = info_of(&snap, &name, usize::MAX);
    info["embedded"] = true.into();
    let data = serde_json::json!({
        "info": info,
        "cells": snap.pyramid.levels.first().map(|l| base64(&l.encode(0, None))),
        "known": base64(&known_cells(&snap)),
        "image": snap.image.as_ref().map(|(png, _)| base64(png)),
    });
    let html = self_contained(&data.to_string());
    occmap::io::write_atomic(out, html.as_bytes())?;
    Ok(html.len() as u64)
}

/// The page with its scripts inline and the data before them.
fn self_contained(data_json: &str) -> String {
    let inline = |src: &str| format!("<script>\n{src}\n</script>");
    INDEX_HTML
        .replace(
            r#"<script src="gl.js"></script>"#,
            &format!(
                "<script>window.OCCMAP_EMBED = {data_json};</script>\n{}",
                inline(GL_JS)
            ),
        )
        .replace(r#"<script src="viewer.js"></script>"#, &inline(VIEWER_JS))
}

/// Every known cell, for the readout of a page with no server: magic
/// `OCCK`, count u32, then count f64 probabilities, count x 3 i32 keys and
/// count u8 states (1 free, 2 occupied), as `occmap query` reads them.
fn known_cells(snap: &Snapshot) -> Vec<u8> {
    let map = snap.whole().expect("an export loads the whole map");
    let cells: Vec<_> = map.known_cells().collect();
    let mut out = Vec::with_capacity(8 + cells.len() * 21 + 3);
    out.extend_from_slice(b"OCCK");
    out.extend_from_slice(&(cells.len() as u32).to_le_bytes());
    for (_, v) in &cells {
        out.extend_from_slice(&fixed::probability(*v).to_le_bytes());
    }
    for (k, _) in &cells {
        for c in k {
            out.extend_from_slice(&c.to_le_bytes());
        }
    }
    for (_, v) in &cells {
        out.push(match map.state_of_value(*v) {
            CellState::Unknown => 0,
            CellState::Free => 1,
            CellState::Occupied => 2,
        });
    }
    out.resize(out.len().div_ceil(4) * 4, 0);
    out
}

/// Standard base64 with padding (RFC 4648).
fn base64(bytes: &[u8]) -> String {
    const A: &[u8; 64] = b"ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
    let mut s = String::with_capacity(bytes.len().div_ceil(3) * 4);
    for ch in bytes.chunks(3) {
        let n = (ch[0] as u32) << 16
            | (*ch.get(1).unwrap_or(&0) as u32) << 8
            | *ch.get(2).unwrap_or(&0) as u32;
        for i in 0..4 {
            if i <= ch.len() {
                s.push(A[(n >> (18 - 6 * i) & 63) as usize] as char);
            } else {
                s.push('=');
            }
        }
    }
    s
}

#[cfg(test)]
mod tests {
    #[test]
    fn base64_matches_rfc_4648_examples() {
        let cases = [
            ("", ""),
            ("f", "Zg=="),
            ("fo", "Zm8="),
            ("foo", "Zm9v"),
            ("foob", "Zm9vYg=="),
            ("fooba", "Zm9vYmE="),
            ("foobar", "Zm9vYmFy"),
        ];
        for (a, b) in cases {
            assert_eq!(super::base64(a.as_bytes()), b);
        }
    }
}
