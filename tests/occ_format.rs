//! The `.occ` file: exact round trips, deterministic bytes, and an Input error
//! (never a panic) for every kind of damaged file.

use occmap::engine::fixed::UNKNOWN;
use occmap::io::occ::{decode_occ, encode_occ, read_occ, write_occ};
use occmap::io::read_map;
use occmap::{compare, Error, Map, MapConfig, Policy};
use std::path::{Path, PathBuf};

/// splitmix64: a seeded generator, so failures reproduce.
struct Rng(u64);

impl Rng {
    fn next(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9e37_79b9_7f4a_7c15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
        z ^ (z >> 31)
    }
    fn range(&mut self, lo: i32, hi: i32) -> i32 {
        lo + (self.next() % (hi - lo + 1) as u64) as i32
    }
    /// Any i32 but UNKNOWN.
    fn value(&mut self) -> i32 {
        loop {
            let v = self.next() as i32;
            if v != UNKNOWN {
                return v;
            }
        }
    }
}

/// A config whose floats serde_json's default parser does not read back
/// exactly, so the exact-bits header is exercised.
fn odd_config(mut c: MapConfig) -> MapConfig {
    c.resolution = 0.1 + 0.2;
    c.clamp_max = 0.9941414234726625;
    c.min_range = 10.341253515882265;
    c.max_range = 24.273201994816198;
    c.p_hit = 0.7000000000000001;
    c.policy = Policy::PerRay;
    c.batch_scans = 7;
    c.validate().unwrap();
    c
}

fn random_map(config: MapConfig, seed: u64, n: usize, span: [i32; 3]) -> Map {
    let mut rng = Rng(seed);
    let f = config.fixed();
    let mut map = Map::new(config);
    for _ in 0..n {
        let c = [
            rng.range(-span[0], span[0]),
            rng.range(-span[1], span[1]),
            rng.range(-span[2], span[2]),
        ];
        let v = rng.value();
        map.set(c, v);
    }
    // Clamp bounds, extreme values, and cells at the ends of the key range.
    map.set([-1, -1, 0], f.l_min);
    map.set([1, -1, 0], f.l_max);
    map.set([2, 2, 0], i32::MIN + 1);
    map.set([3, 2, 0], i32::MAX);
    map.set([4, 2, 0], 0);
    map.set([i32::MIN, i32::MAX, 0], 5);
    map.set([i32::MAX, i32::MIN, -1], -5);
    map
}

fn map_2d() -> Map {
    random_map(odd_config(MapConfig::new_2d(0.05)), 1, 3000, [200, 200, 0])
}

fn map_3d() -> Map {
    random_map(odd_config(MapConfig::new_3d(0.1)), 2, 5000, [40, 40, 40])
}

/// A small map, so looping over every byte offset stays quick.
fn small_map() -> Map {
    random_map(MapConfig::new_3d(0.1), 3, 40, [6, 6, 6])
}

fn assert_exact(a: &Map, b: &Map) {
    let d = compare(a, b);
    assert!(d.is_exact(), "maps differ: {d:?}");
    let d = compare(b, a);
    assert!(d.is_exact(), "maps differ: {d:?}");
    assert_eq!(a.config, b.config);
}

fn p() -> &'static Path {
    Path::new("test.occ")
}

/// The Input error's reason, or a panic naming what came back instead.
fn input_reason(r: occmap::Result<Map>) -> (String, String) {
    match r {
        Err(Error::Input {
            field,
            reason,
            path,
            ..
        }) => {
            assert_eq!(path, p());
            assert!(reason.contains("at byte "), "no offset in: {reason}");
            (field, reason)
        }
        Err(e) => panic!("expected an Input error, got {e:?}"),
        Ok(_) => panic!("expected an Input error, got a map"),
    }
}

fn temp_dir(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("occmap-occ-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

fn no_temp_files(dir: &Path) {
    for e in std::fs::read_dir(dir).unwrap() {
        let name = e.unwrap().file_name().to_string_lossy().into_owned();
        assert!(!name.ends_with(".tmp"), "temp file left behind: {name}");
    }
}

/// Header length, so tests can find the brick count and the bricks.
fn header_end(bytes: &[u8]) -> usize {
    16 + u32::from_le_bytes(bytes[12..16].try_into().unwrap()) as usize
}

fn fix_crc(bytes: &mut [u8]) {
    let n = bytes.len() - 4;
    let crc = crc32fast::hash(&bytes[..n]);
    bytes[n..].copy_from_slice(&crc.to_le_bytes());
}

#[test]
fn round_trip_is_exact_2d_and_3d() {
    for map in [map_2d(), map_3d()] {
        let bytes = encode_occ(&map);
        let back = decode_occ(&bytes, p()).unwrap();
        assert_exact(&map, &back);
        // Encoding the decoded map gives the same file.
        assert_eq!(encode_occ(&back), bytes);
        assert_eq!(back.get([i32::MIN, i32::MAX, 0]), Some(5));
        assert_eq!(back.get([i32::MAX, i32::MIN, -1]), Some(-5));
        assert_eq!(back.get([3, 2, 0]), Some(i32::MAX));
        assert_eq!(back.get([2, 2, 0]), Some(i32::MIN + 1));
    }
}

#[test]
fn round_trip_through_files() {
    let dir = temp_dir("files");
    for (i, map) in [map_2d(), map_3d()].into_iter().enumerate() {
        let path = dir.join(format!("nested/deeper/m{i}.occ"));
        write_occ(&map, &path).unwrap();
        assert_exact(&map, &read_occ(&path).unwrap());
        assert_exact(&map, &read_map(&path).unwrap());
        no_temp_files(path.parent().unwrap());
    }
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn empty_map_round_trips() {
    let map = Map::new(MapConfig::new_2d(0.05));
    let back = decode_occ(&encode_occ(&map), p()).unwrap();
    assert_eq!(back.known_cells().count(), 0);
    assert_eq!(back.config, map.config);
}

#[test]
fn equal_maps_give_identical_files() {
    let a = map_3d();
    let mut cells: Vec<_> = a.known_cells().collect();
    let mut rng = Rng(99);
    for i in (1..cells.len()).rev() {
        cells.swap(i, (rng.next() % (i as u64 + 1)) as usize);
    }
    let mut b = Map::new(a.config.clone());
    // A brick that is allocated but all unknown is not part of the map.
    b.set([1000, 1000, 1000], 7);
    b.set([1000, 1000, 1000], UNKNOWN);
    for (c, v) in cells {
        b.set(c, v);
    }
    assert_ne!(a.bricks().count(), b.bricks().count());
    assert_eq!(encode_occ(&a), encode_occ(&b));
}

#[test]
fn truncation_at_any_offset_is_an_input_error() {
    let bytes = encode_occ(&small_map());
    for n in 0..bytes.len() {
        let (field, reason) = input_reason(decode_occ(&bytes[..n], p()));
        assert_eq!(field, "size", "cut at {n}: {reason}");
        assert!(reason.contains("truncated"), "cut at {n}: {reason}");
        assert!(
            reason.contains(&format!("found {n}")),
            "cut at {n}: {reason}"
        );
    }
    // The full file names the expected size when cut in the bricks.
    let (_, reason) = input_reason(decode_occ(&bytes[..bytes.len() - 100], p()));
    assert!(
        reason.contains(&format!("expected {}", bytes.len())),
        "{reason}"
    );
}

#[test]
fn flipped_bytes_are_input_errors() {
    let bytes = encode_occ(&small_map());
    let bricks = header_end(&bytes) + 8;
    for i in 0..bytes.len() {
        let mut b = bytes.clone();
        b[i] ^= 0x20;
        let (field, reason) = input_reason(decode_occ(&b, p()));
        if i < 8 {
            assert!(reason.contains("not an occmap .occ file"), "{i}: {reason}");
        } else if i < 12 {
            assert_eq!(field, "version", "{i}: {reason}");
        } else if i >= bricks {
            assert_eq!(field, "checksum", "{i}: {reason}");
            assert!(reason.contains("checksum mismatch"), "{i}: {reason}");
        }
    }
}

/// Random damage: a file cut short, or changed without its checksum
/// fixed, is refused as bad input; one whose checksum was fixed after the
/// change may be accepted, and then is a map that round-trips and, when
/// the change was in the bricks, is not the original map.
#[test]
fn random_damage_is_refused_unless_the_checksum_is_fixed() {
    let original = small_map();
    let bytes = encode_occ(&original);
    let bricks_from = header_end(&bytes) + 8;
    let crc_at = bytes.len() - 4;
    let mut rng = Rng(7);
    let (mut refused, mut accepted) = (0, 0);
    for round in 0..3000 {
        let mut b = bytes.clone();
        let mut changed = Vec::new();
        for _ in 0..1 + rng.next() % 4 {
            let i = (rng.next() % b.len() as u64) as usize;
            b[i] = rng.next() as u8;
            changed.push(i);
        }
        let crc_fixed = round % 2 == 0;
        if crc_fixed {
            fix_crc(&mut b);
        }
        let cut = round % 3 == 0;
        if cut {
            b.truncate((rng.next() % b.len() as u64) as usize);
        }
        let r = decode_occ(&b, p());
        if b == bytes {
            assert_exact(&r.unwrap(), &original);
        } else if cut || !crc_fixed {
            assert!(
                matches!(r, Err(Error::Input { .. })),
                "round {round}: damage at {changed:?} (cut: {cut}) not refused: {r:?}"
            );
            refused += 1;
        } else if let Ok(m) = r {
            accepted += 1;
            assert_exact(&decode_occ(&encode_occ(&m), p()).unwrap(), &m);
            if changed.iter().all(|&i| (bricks_from..crc_at).contains(&i)) {
                assert!(
                    !compare(&original, &m).is_exact(),
                    "round {round}: bricks changed at {changed:?}, same map read back"
                );
            }
        }
    }
    assert!(refused > 1500, "{refused}");
    assert!(accepted > 100, "{accepted}");
    // Pure noise, with and without the magic.
    for len in [0, 5, 30, 1000] {
        let mut b: Vec<u8> = (0..len).map(|_| rng.next() as u8).collect();
        assert!(decode_occ(&b, p()).is_err());
        if len >= 8 {
            b[..8].copy_from_slice(b"OCCMAP\0\0");
            assert!(decode_occ(&b, p()).is_err());
        }
    }
}

#[test]
fn wrong_magic() {
    let mut bytes = encode_occ(&small_map());
    bytes[..8].copy_from_slice(b"PNG\r\n\x1a\n\0");
    let (field, reason) = input_reason(decode_occ(&bytes, p()));
    assert_eq!(field, "magic");
    assert!(reason.contains("not an occmap .occ file"), "{reason}");
}

#[test]
fn unsupported_version() {
    let mut bytes = encode_occ(&small_map());
    bytes[8..12].copy_from_slice(&99u32.to_le_bytes());
    fix_crc(&mut bytes);
    let (field, reason) = input_reason(decode_occ(&bytes, p()));
    assert_eq!(field, "version");
    assert!(reason.contains("version 99"), "{reason}");
    assert!(reason.contains("supported: 1"), "{reason}");
}

#[test]
fn lying_brick_count() {
    let bytes = encode_occ(&small_map());
    let at = header_end(&bytes);
    let real = u64::from_le_bytes(bytes[at..at + 8].try_into().unwrap());
    for count in [real + 1, 1 << 40, u64::MAX / 2, u64::MAX] {
        let mut b = bytes.clone();
        b[at..at + 8].copy_from_slice(&count.to_le_bytes());
        // With a correct checksum the count itself is rejected ...
        fix_crc(&mut b);
        let (field, reason) = input_reason(decode_occ(&b, p()));
        assert_eq!(field, "brick_count", "{reason}");
        assert!(reason.contains(&count.to_string()), "{reason}");
        assert!(reason.contains("larger than the file can hold"), "{reason}");
        // ... and without it the file reads as cut off.
        b[at + 8] ^= 1;
        let (field, reason) = input_reason(decode_occ(&b, p()));
        assert_eq!(field, "size", "{reason}");
    }
    // Fewer bricks than the file holds: trailing bytes.
    let mut b = bytes.clone();
    b[at..at + 8].copy_from_slice(&(real - 1).to_le_bytes());
    fix_crc(&mut b);
    let (field, reason) = input_reason(decode_occ(&b, p()));
    assert_eq!(field, "size");
    assert!(reason.contains("unexpected bytes"), "{reason}");
}

#[test]
fn duplicate_and_out_of_range_brick_keys() {
    let map = small_map();
    let bytes = encode_occ(&map);
    let first = header_end(&bytes) + 8;
    let brick = 12 + 4 * map.shape.cells_per_brick();
    let key0 = bytes[first..first + 12].to_vec();
    let mut b = bytes.clone();
    b[first + brick..first + brick + 12].copy_from_slice(&key0);
    fix_crc(&mut b);
    let (field, reason) = input_reason(decode_occ(&b, p()));
    assert_eq!(field, "brick_key");
    assert!(reason.contains("duplicate brick key"), "{reason}");
    assert!(
        reason.contains(&format!("at byte {}", first + brick)),
        "{reason}"
    );

    let mut b = bytes.clone();
    b[first..first + 4].copy_from_slice(&i32::MAX.to_le_bytes());
    fix_crc(&mut b);
    let (field, reason) = input_reason(decode_occ(&b, p()));
    assert_eq!(field, "brick_key");
    assert!(reason.contains("out of range"), "{reason}");
}

/// Replaces the header, keeping the rest and fixing the lengths and checksum.
fn with_header(bytes: &[u8], header: &[u8]) -> Vec<u8> {
    let end = header_end(bytes);
    let mut b = bytes[..12].to_vec();
    b.extend_from_slice(&(header.len() as u32).to_le_bytes());
    b.extend_from_slice(header);
    b.extend_from_slice(&bytes[end..]);
    fix_crc(&mut b);
    b
}

#[test]
fn bad_headers() {
    let bytes = encode_occ(&small_map());
    let header = &bytes[16..header_end(&bytes)];
    let text = std::str::from_utf8(header).unwrap();
    assert!(text.contains("\"resolution\":0.1"), "{text}");

    let (field, reason) = input_reason(decode_occ(&with_header(&bytes, b"{\"resol"), p()));
    assert_eq!(field, "header");
    assert!(reason.contains("not valid JSON"), "{reason}");

    let (field, reason) = input_reason(decode_occ(&with_header(&bytes, b"[1, 2]"), p()));
    assert_eq!(field, "header");
    assert!(reason.contains("not a JSON object"), "{reason}");

    let (field, reason) = input_reason(decode_occ(&with_header(&bytes, b"{}"), p()));
    assert_eq!(field, "header");
    assert!(reason.contains("not a valid map config"), "{reason}");

    // A config that parses but fails validation names the field.
    let mut v: serde_json::Value = serde_json::from_slice(header).unwrap();
    v.as_object_mut().unwrap().remove("f64_bits");
    v["resolution"] = serde_json::json!(-1.0);
    let h = serde_json::to_vec(&v).unwrap();
    let (field, reason) = input_reason(decode_occ(&with_header(&bytes, &h), p()));
    assert_eq!(field, "resolution");
    assert!(reason.contains("invalid"), "{reason}");

    // A header without exact bits (hand-written) is fine.
    v["resolution"] = serde_json::json!(0.1);
    let h = serde_json::to_vec(&v).unwrap();
    let back = decode_occ(&with_header(&bytes, &h), p()).unwrap();
    assert_eq!(back.config.resolution, 0.1);

    // Exact bits that contradict the decimal value are rejected.
    let mut v: serde_json::Value = serde_json::from_slice(header).unwrap();
    v["resolution"] = serde_json::json!(0.2);
    let h = serde_json::to_vec(&v).unwrap();
    let (field, reason) = input_reason(decode_occ(&with_header(&bytes, &h), p()));
    assert_eq!(field, "header");
    assert!(reason.contains("does not match"), "{reason}");
}

#[test]
fn read_map_detects_the_format() {
    let dir = temp_dir("detect");
    let occ = dir.join("map.bin");
    write_occ(&small_map(), &occ).unwrap();
    assert_exact(&small_map(), &read_map(&occ).unwrap());

    let other = dir.join("map.occ");
    std::fs::write(&other, b"P5\n1 1\n255\n\0").unwrap();
    match read_map(&other) {
        Err(Error::Input { reason, .. }) => {
            assert!(
                reason.contains("unknown map format (supported: occmap .occ, OctoMap .bt and .ot)")
            )
        }
        r => panic!("expected an Input error, got {:?}", r.map(|_| ())),
    }
    // An OctoMap header is read as a .bt, whatever the name: this one is cut off.
    std::fs::write(&other, b"# Octomap OcTree binary file\n").unwrap();
    match read_map(&other) {
        Err(Error::Input { reason, .. }) => {
            assert!(reason.contains("without a `data` line"), "{reason}")
        }
        r => panic!("expected an Input error, got {:?}", r.map(|_| ())),
    }
    assert!(matches!(
        read_map(&dir.join("missing.occ")),
        Err(Error::Io { .. })
    ));
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn failed_writes_leave_existing_files_alone() {
    let dir = temp_dir("atomic");
    let path = dir.join("map.occ");
    write_occ(&small_map(), &path).unwrap();
    let before = std::fs::read(&path).unwrap();

    // A map the reader would reject is refused before anything is written.
    let mut bad = small_map();
    bad.config.resolution = f64::NAN;
    assert!(write_occ(&bad, &path).is_err());
    assert_eq!(std::fs::read(&path).unwrap(), before);
    no_temp_files(&dir);

    let mut bad = small_map();
    bad.config.dims = occmap::Dims::Two;
    assert!(write_occ(&bad, &path).is_err());
    assert_eq!(std::fs::read(&path).unwrap(), before);

    // A write that fails at the rename (target is a non-empty directory)
    // removes its temp file and leaves the directory as it was.
    let blocker = dir.join("blocked.occ");
    std::fs::create_dir(&blocker).unwrap();
    std::fs::write(blocker.join("keep"), b"x").unwrap();
    assert!(write_occ(&small_map(), &blocker).is_err());
    assert_eq!(std::fs::read(blocker.join("keep")).unwrap(), b"x");
    no_temp_files(&dir);

    // Overwriting works and still leaves no temp file.
    write_occ(&map_2d(), &path).unwrap();
    assert_exact(&map_2d(), &read_occ(&path).unwrap());
    no_temp_files(&dir);
    std::fs::remove_dir_all(&dir).unwrap();
}
