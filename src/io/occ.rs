//! The native map file, `.occ`: a lossless dump of a [`Map`] and its config.
//!
//! Layout, all integers little endian:
//!
//! | offset          | size            | field                                     |
//! |-----------------|-----------------|-------------------------------------------|
//! | 0               | 8               | magic `b"OCCMAP\0\0"`                     |
//! | 8               | 4               | format version, u32 (= 1)                 |
//! | 12              | 4               | header length `H` in bytes, u32           |
//! | 16              | H               | header: the [`MapConfig`] as JSON         |
//! | 16 + H          | 8               | brick count `N`, u64                      |
//! | 24 + H          | N * (12 + 4 C)  | bricks: key 3 x i32 (x, y, z), then the   |
//! |                 |                 | C = cells_per_brick cells as i32 log-odds |
//! |                 |                 | in the map's in-brick order; when the     |
//! |                 |                 | config has `counts`, then C u32 hit and   |
//! |                 |                 | C u32 miss counts (record 12 + 12 C)      |
//! | 24 + H + N(..)  | 4               | CRC32 (crc32fast) of every byte before it |
//!
//! The header is compact JSON with sorted keys. Besides the config fields it
//! holds `"f64_bits"`: the exact bit pattern (16 hex digits) of every float
//! field, because serde_json's default float parser can be one ulp off and the
//! config must round-trip exactly. Readers that ignore it still get the
//! decimal value; a header without it (hand-written) is accepted.
//!
//! Bricks are sorted by key as (z, y, x) so equal maps give byte-identical
//! files whatever order their bricks were allocated in, and bricks whose cells
//! are all unknown are left out. A cell value of `i32::MIN` inside a brick is
//! an unknown cell; every other value is stored as is.
//!
//! Reading checks the magic and version first (a later version may move the
//! checksum), then the checksum, then the contents, and every failure is an
//! [`Error::Input`] naming the byte offset. The brick count is checked against
//! the file size before anything is allocated.

use crate::config::MapConfig;
use crate::engine::fixed::UNKNOWN;
use crate::engine::key::BrickKey;
use crate::error::{Error, Result};
use crate::map::Map;
use serde_json::Value;
use std::io::Write;
use std::path::Path;

/// The first 8 bytes of every `.occ` file.
pub const MAGIC: &[u8; 8] = b"OCCMAP\0\0";
/// The format version this build writes.
pub const VERSION: u32 = 1;
/// Versions this reader understands, for the error message.
pub const SUPPORTED_VERSIONS: &[u32] = &[1];

/// Key of the exact-float block in the header.
const F64_BITS: &str = "f64_bits";
const HEADER_START: usize = 16;
/// Magic, version, header length, brick count and checksum.
const MIN_SIZE: usize = HEADER_START + 8 + 4;

/// True when `bytes` start like an `.occ` file (used to detect the format).
pub fn is_occ(bytes: &[u8]) -> bool {
    bytes.starts_with(MAGIC)
}

/// Writes `map` to `path` atomically. The config is validated first: the
/// reader rejects an invalid config, so such a file could never be read back
/// and the existing file is left alone. The same goes for a map whose
/// `config.dims` was changed after it was built (its bricks no longer have
/// the shape the header announces).
pub fn write_occ(map: &Map, path: &Path) -> Result<()> {
    map.config.validate()?;
    if map.shape != map.config.brick_shape() {
        return Err(Error::Invalid {
            what: "map",
            reason: format!(
                "its bricks have shape {:?} but its config ({:?}) says {:?}",
                map.shape.log2,
                map.config.dims,
                map.config.brick_shape().log2
            ),
        });
    }
    super::write_atomic_with(path, &mut |w| write_occ_to(map, w))
}

/// Reads a `.occ` file.
pub fn read_occ(path: &Path) -> Result<Map> {
    let bytes = std::fs::read(path).map_err(|e| Error::io(path, e))?;
    decode_occ(&bytes, path)
}

/// The `.occ` bytes of `map`, in memory (see [`write_occ`] for a file).
pub fn encode_occ(map: &Map) -> Vec<u8> {
    let mut out = Vec::new();
    // Writing into a Vec cannot fail.
    write_occ_to(map, &mut out).expect("writing to memory");
    out
}

/// Writes the `.occ` bytes of `map` to `w` as they are made, so a large map
/// is never held twice; the CRC is computed on the way.
pub fn write_occ_to(map: &Map, w: &mut dyn Write) -> std::io::Result<()> {
    use rayon::prelude::*;
    let header = encode_header(&map.config);
    let cpb = map.shape.cells_per_brick();
    let (hits, misses) = map.count_layers();
    let mut bricks: Vec<(usize, BrickKey, &[i32])> = map
        .index()
        .keys()
        .par_iter()
        .copied()
        .zip(map.cells().par_chunks_exact(cpb))
        .enumerate()
        .map(|(slot, (k, c))| (slot, k, c))
        .filter(|(_, _, cells)| cells.iter().any(|&v| v != UNKNOWN))
        .collect();
    bricks.par_sort_unstable_by_key(|(_, k, _)| [k[2], k[1], k[0]]);

    let mut out = CrcWriter {
        inner: std::io::BufWriter::with_capacity(1 << 16, w),
        crc: crc32fast::Hasher::new(),
    };
    out.put(MAGIC)?;
    out.put(&VERSION.to_le_bytes())?;
    out.put(&(header.len() as u32).to_le_bytes())?;
    out.put(&header)?;
    out.put(&(bricks.len() as u64).to_le_bytes())?;
    let record = brick_bytes(cpb, map.config.counts) as usize;
    let encode = |part: &[(usize, BrickKey, &[i32])]| {
        let mut bytes = Vec::with_capacity(part.len() * record);
        for &(slot, key, cells) in part {
            put_le(&mut bytes, &key);
            put_le(&mut bytes, cells);
            if map.config.counts {
                for layer in [hits, misses] {
                    put_le(&mut bytes, &layer[slot * cpb..(slot + 1) * cpb]);
                }
            }
        }
        let mut crc = crc32fast::Hasher::new();
        crc.update(&bytes);
        (bytes, crc)
    };
    // Records are encoded and checksummed in parallel, a few hundred KB a
    // part, and written in order; the CRCs are combined.
    const PART_BRICKS: usize = 256;
    let parts_at_once = 2 * rayon::current_num_threads();
    for group in bricks.chunks(PART_BRICKS * parts_at_once) {
        let parts: Vec<_> = group.par_chunks(PART_BRICKS).map(encode).collect();
        for (bytes, crc) in parts {
            out.inner.write_all(&bytes)?;
            out.crc.combine(&crc);
        }
    }
    let crc = out.crc.clone().finalize();
    out.inner.write_all(&crc.to_le_bytes())?;
    out.inner.flush()
}

/// Appends 32-bit values little endian (on a little-endian machine, their
/// bytes as they are).
fn put_le<T: bytemuck::Pod + Into<i64>>(bytes: &mut Vec<u8>, values: &[T]) {
    if cfg!(target_endian = "little") {
        bytes.extend_from_slice(bytemuck::cast_slice(values));
    } else {
        for &v in values {
            bytes.extend_from_slice(&(v.into() as u32).to_le_bytes());
        }
    }
}

/// A writer that keeps the CRC of what went through it.
struct CrcWriter<W: Write> {
    inner: W,
    crc: crc32fast::Hasher,
}

impl<W: Write> CrcWriter<W> {
    fn put(&mut self, bytes: &[u8]) -> std::io::Result<()> {
        self.crc.update(bytes);
        self.inner.write_all(bytes)
    }
}

/// Bytes of one brick record: key plus cells (plus hit and miss counts).
fn brick_bytes(cells_per_brick: usize, counts: bool) -> u64 {
    12 + if counts { 12 } else { 4 } * cells_per_brick as u64
}

pub(crate) fn encode_header(config: &MapConfig) -> Vec<u8> {
    // MapConfig only holds numbers, strings and enums: serializing cannot fail.
    let mut v = serde_json::to_value(config).expect("MapConfig serializes to JSON");
    if let Value::Object(obj) = &mut v {
        let bits: serde_json::Map<String, Value> = obj
            .iter()
            .filter_map(|(k, n)| {
                let f = n.as_f64().filter(|_| n.is_f64())?;
                Some((k.clone(), Value::String(format!("{:016x}", f.to_bits()))))
            })
            .collect();
        obj.insert(F64_BITS.into(), Value::Object(bits));
    }
    serde_json::to_vec(&v).expect("a JSON value serializes")
}

fn u32_at(b: &[u8], off: usize) -> u32 {
    u32::from_le_bytes(b[off..off + 4].try_into().unwrap())
}

fn u64_at(b: &[u8], off: usize) -> u64 {
    u64::from_le_bytes(b[off..off + 8].try_into().unwrap())
}

fn i32_at(b: &[u8], off: usize) -> i32 {
    i32::from_le_bytes(b[off..off + 4].try_into().unwrap())
}

fn truncated(path: &Path, len: usize, expected: impl std::fmt::Display) -> Error {
    Error::input(
        path,
        0,
        "size",
        format!("file is truncated at byte {len}: expected {expected} bytes, found {len}"),
    )
}

/// Parses the bytes of a `.occ` file (`path` for messages); a damaged file is an input error
/// naming the field. The frame (magic, version, lengths) and the checksum
/// are checked first, then the header, then the brick layout, then the
/// bricks are read.
pub fn decode_occ(bytes: &[u8], path: &Path) -> Result<Map> {
    let frame = read_frame(bytes, path)?;
    check_checksum(bytes, path, &frame)?;
    let config = decode_header(&bytes[HEADER_START..frame.header_end], path)?;
    let bb = check_layout(path, &frame, &config)?;
    read_bricks(bytes, path, &frame, config, bb)
}

/// Where the parts of a `.occ` file lie.
struct Frame {
    /// First byte after the JSON header: the brick count.
    header_end: usize,
    /// The brick count.
    count: u64,
    /// First byte of the first brick.
    bricks_start: usize,
    /// Where the checksum is: the last 4 bytes.
    crc_at: usize,
}

/// Checks the magic and version, and that the file is long enough for the
/// header it declares.
fn read_frame(bytes: &[u8], path: &Path) -> Result<Frame> {
    let len = bytes.len();
    let err = |field: &str, reason: String| Error::input(path, 0, field, reason);

    // A short prefix of the magic is a truncated .occ file, anything else is
    // some other file.
    let head = &bytes[..len.min(MAGIC.len())];
    if head != &MAGIC[..head.len()] {
        return Err(err(
            "magic",
            format!(
                "not an occmap .occ file (bad magic at byte 0: expected {:?}, found {:?})",
                String::from_utf8_lossy(MAGIC),
                String::from_utf8_lossy(head)
            ),
        ));
    }
    if len < 12 {
        return Err(truncated(path, len, format_args!("at least {MIN_SIZE}")));
    }
    let version = u32_at(bytes, 8);
    if !SUPPORTED_VERSIONS.contains(&version) {
        return Err(err(
            "version",
            format!(
                "unsupported format version {version} at byte 8 (supported: {})",
                SUPPORTED_VERSIONS
                    .iter()
                    .map(|v| v.to_string())
                    .collect::<Vec<_>>()
                    .join(", ")
            ),
        ));
    }
    if len < MIN_SIZE {
        return Err(truncated(path, len, format_args!("at least {MIN_SIZE}")));
    }
    let header_len = u32_at(bytes, 12) as usize;
    // header_len < 2^32, so this cannot overflow a 64-bit usize.
    let header_end = HEADER_START as u64 + header_len as u64;
    if header_end + 12 > len as u64 {
        return Err(truncated(
            path,
            len,
            format_args!(
                "at least {} (header of {header_len} bytes)",
                header_end + 12
            ),
        ));
    }
    let header_end = header_end as usize;
    Ok(Frame {
        header_end,
        count: u64_at(bytes, header_end),
        bricks_start: header_end + 8,
        crc_at: len - 4,
    })
}

/// The stored checksum must match the bytes before it. A mismatch in a file
/// shorter than its header says is reported as the truncation it is.
fn check_checksum(bytes: &[u8], path: &Path, f: &Frame) -> Result<()> {
    let (len, crc_at, count) = (bytes.len(), f.crc_at, f.count);
    let stored = u32_at(bytes, crc_at);
    let computed = crc32fast::hash(&bytes[..crc_at]);
    if stored == computed {
        return Ok(());
    }
    // The commonest cause is a cut-off file; say so when the header
    // still tells how long the file should be.
    if let Ok(config) = decode_header(&bytes[HEADER_START..f.header_end], path) {
        let bb = brick_bytes(config.brick_shape().cells_per_brick(), config.counts) as u128;
        let expected = f.bricks_start as u128 + count as u128 * bb + 4;
        if expected > len as u128 {
            return Err(truncated(
                path,
                len,
                format_args!("{expected} ({count} bricks)"),
            ));
        }
    }
    Err(Error::input(
        path,
        0,
        "checksum",
        format!(
            "checksum mismatch at byte {crc_at}: stored {stored:08x}, computed {computed:08x} \
             (the file is corrupt)"
        ),
    ))
}

/// The brick count must fill the bytes between header and checksum
/// exactly; checked before any brick is allocated. Gives a brick's bytes.
fn check_layout(path: &Path, f: &Frame, config: &MapConfig) -> Result<u64> {
    let err = |field: &str, reason: String| Error::input(path, 0, field, reason);
    let (count, crc_at) = (f.count, f.crc_at);
    let bb = brick_bytes(config.brick_shape().cells_per_brick(), config.counts);
    let room = (crc_at - f.bricks_start) as u64;
    if count > room / bb {
        return Err(err(
            "brick_count",
            format!(
                "brick count {count} at byte {} is larger than the file can hold: \
                 {room} bytes of brick data hold at most {} bricks of {bb} bytes",
                f.header_end,
                room / bb
            ),
        ));
    }
    let end = f.bricks_start + (count * bb) as usize;
    if end != crc_at {
        return Err(err(
            "size",
            format!(
                "{} unexpected bytes at byte {end} after the last of {count} bricks",
                crc_at - end
            ),
        ));
    }
    Ok(bb)
}

/// The bricks, each key checked (in range, not seen before).
fn read_bricks(bytes: &[u8], path: &Path, f: &Frame, config: MapConfig, bb: u64) -> Result<Map> {
    let err = |field: &str, reason: String| Error::input(path, 0, field, reason);
    let shape = config.brick_shape();
    let cpb = shape.cells_per_brick();
    let mut map = Map::new(config);
    // The count fits the file (check_layout): room for every brick at once.
    map.try_reserve_bricks(f.count)?;
    for i in 0..f.count as usize {
        let off = f.bricks_start + i * bb as usize;
        let key: BrickKey = [
            i32_at(bytes, off),
            i32_at(bytes, off + 4),
            i32_at(bytes, off + 8),
        ];
        // A brick key whose cells fall outside i32 would wrap in cell_at.
        for a in 0..3 {
            let (lo, hi) = (i32::MIN >> shape.log2[a], i32::MAX >> shape.log2[a]);
            if !(lo..=hi).contains(&key[a]) {
                return Err(err(
                    "brick_key",
                    format!(
                        "brick key {key:?} at byte {off} is out of range (axis {a} must be in [{lo}, {hi}])"
                    ),
                ));
            }
        }
        let before = map.index().len();
        let slot = map.ensure_brick(key) as usize;
        if map.index().len() == before {
            return Err(err(
                "brick_key",
                format!("duplicate brick key {key:?} at byte {off}"),
            ));
        }
        // Layer `j` of the brick: cells, then hits and misses.
        let words = |j: usize| {
            bytes[off + 12 + 4 * j * cpb..][..4 * cpb]
                .chunks_exact(4)
                .map(|w| [w[0], w[1], w[2], w[3]])
        };
        let counts = map.config.counts;
        let layers = map.layers_mut();
        let at = slot * cpb..(slot + 1) * cpb;
        for (c, w) in layers.cells[at.clone()].iter_mut().zip(words(0)) {
            *c = i32::from_le_bytes(w);
        }
        if counts {
            for (c, w) in layers.hits[at.clone()].iter_mut().zip(words(1)) {
                *c = u32::from_le_bytes(w);
            }
            for (c, w) in layers.misses[at].iter_mut().zip(words(2)) {
                *c = u32::from_le_bytes(w);
            }
        }
    }
    Ok(map)
}

/// Parses and validates the JSON header, restoring exact floats.
pub(crate) fn decode_header(header: &[u8], path: &Path) -> Result<MapConfig> {
    let err = |reason: String| Error::input(path, 0, "header", reason);
    let mut v: Value = serde_json::from_slice(header).map_err(|e| {
        // The header is written on one line, so the column is the byte.
        let at = if e.line() <= 1 {
            HEADER_START + e.column().saturating_sub(1)
        } else {
            HEADER_START
        };
        err(format!("header is not valid JSON at byte {at}: {e}"))
    })?;
    let Value::Object(obj) = &mut v else {
        return Err(err(format!(
            "header at byte {HEADER_START} is not a JSON object"
        )));
    };
    if let Some(bits) = obj.remove(F64_BITS) {
        let Value::Object(bits) = bits else {
            return Err(err(format!(
                "header `{F64_BITS}` at byte {HEADER_START} is not an object"
            )));
        };
        for (k, b) in bits {
            let exact = b
                .as_str()
                .filter(|s| s.len() == 16)
                .and_then(|s| u64::from_str_radix(s, 16).ok())
                .map(f64::from_bits)
                .filter(|f| f.is_finite());
            let decimal = obj.get(&k).and_then(Value::as_f64);
            match (exact, decimal) {
                // The decimal is the shortest round-trip form of the bits, so
                // parsed approximately it is within an ulp or two.
                (Some(x), Some(d)) if (x - d).abs() <= 4.0 * f64::EPSILON * x.abs() => {
                    obj.insert(k, Value::from(x));
                }
                _ => {
                    return Err(err(format!(
                        "header `{F64_BITS}.{k}` at byte {HEADER_START} does not match field `{k}`"
                    )))
                }
            }
        }
    }
    let config: MapConfig = serde_json::from_value(v).map_err(|e| {
        err(format!(
            "header at byte {HEADER_START} is not a valid map config: {e}"
        ))
    })?;
    config.validate().map_err(|e| match e {
        Error::Config { field, reason } => Error::input(
            path,
            0,
            field,
            format!("header config at byte {HEADER_START} is invalid: {reason}"),
        ),
        other => other,
    })?;
    Ok(config)
}
