//! `occmap export MAP out.ply|out.pcd`: occupied voxel centres (and free
//! ones with --free), each with its probability, parsed back as PCL and
//! Open3D read them; `.npy` and `.pgm` layers of a 3D map.

use occmap::io::{npy, pcd, ply, voxels};
use occmap::{Map, MapConfig};
use std::path::PathBuf;
use std::process::{Command, Output};

fn tmp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("occmap-voxels-{}", std::process::id()));
    std::fs::create_dir_all(&d).unwrap();
    d.join(name)
}

fn occmap(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_occmap"))
        .args(args)
        .output()
        .unwrap()
}

/// A 3D map at 0.1 m: an occupied wall at x = 2 (cells [20, 0..10, 0..5]),
/// free cells in front of it, and a free layer at z = 1.
fn room(name: &str) -> (Map, PathBuf) {
    let mut m = Map::new(MapConfig::new_3d(0.1));
    let f = m.config.fixed();
    for y in 0..10 {
        for z in 0..5 {
            m.set([20, y, z], f.l_max);
            for x in 0..20 {
                m.set([x, y, z], f.l_min);
            }
        }
    }
    for x in 0..3 {
        m.set([x, 0, 10], f.l_min);
    }
    let p = tmp(&format!("{name}.occ"));
    occmap::io::occ::write_occ(&m, &p).unwrap();
    (m, p)
}

fn ok(o: &Output) -> String {
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    String::from_utf8_lossy(&o.stdout).into_owned()
}

/// The header's text (up to and including `end`).
fn header(bytes: &[u8], end: &str) -> String {
    let i = bytes
        .windows(end.len())
        .position(|w| w == end.as_bytes())
        .unwrap()
        + end.len();
    String::from_utf8(bytes[..i].to_vec()).unwrap()
}

#[test]
fn ply_and_pcd_hold_the_occupied_centres() {
    let (_, occ) = room("ply");
    let occ = occ.to_str().unwrap();
    let (ply_out, pcd_out) = (tmp("room.ply"), tmp("room.pcd"));
    let text = ok(&occmap(&["export", occ, ply_out.to_str().unwrap()]));
    assert!(text.contains("50 centres of occupied cells"), "{text}");
    ok(&occmap(&["export", occ, pcd_out.to_str().unwrap()]));
    let ply_bytes = std::fs::read(&ply_out).unwrap();
    let h = header(&ply_bytes, "end_header\n");
    assert!(
        h.contains("format binary_little_endian 1.0\n")
            && h.contains("element vertex 50\nproperty float x\nproperty float y\nproperty float z\nproperty float probability\n"),
        "{h}"
    );
    let pcd_bytes = std::fs::read(&pcd_out).unwrap();
    let h = header(&pcd_bytes, "DATA binary\n");
    assert!(
        h.contains("FIELDS x y z probability\nSIZE 4 4 4 4\nTYPE F F F F\n"),
        "{h}"
    );
    assert!(
        h.contains("WIDTH 50\nHEIGHT 1\n") && h.contains("POINTS 50\n"),
        "{h}"
    );
    // Parsed back by the cloud readers (which follow PCL's and the PLY
    // spec's layouts): every point is a wall cell's centre.
    let a = ply::decode_ply(&ply_out, &ply_bytes).unwrap();
    let b = pcd::decode_pcd(&pcd_out, &pcd_bytes).unwrap();
    assert_eq!(a.points, b.points);
    assert_eq!(a.points.len(), 50);
    for p in &a.points {
        assert!((p.x - 2.05).abs() < 1e-6, "{p}");
        assert!(p.y > 0.0 && p.y < 1.0 && p.z > 0.0 && p.z < 0.5, "{p}");
    }
    // The probability of each record, read straight from the bytes.
    let data = &ply_bytes[header(&ply_bytes, "end_header\n").len()..];
    assert_eq!(data.len(), 50 * 16);
    for r in data.chunks(16) {
        let p = f32::from_le_bytes(r[12..16].try_into().unwrap());
        assert!((p - 0.971).abs() < 1e-3, "{p}");
    }
}

#[test]
fn free_cells_too_with_their_probability() {
    let (m, occ) = room("free");
    let out = tmp("room-free.ply");
    let text = ok(&occmap(&[
        "export",
        occ.to_str().unwrap(),
        out.to_str().unwrap(),
        "--free",
    ]));
    let known = m.summary().known_cells as usize;
    let n = occmap::text::s_int(known as u64);
    assert!(
        text.contains(&format!("{n} centres of occupied and free cells")),
        "{text}"
    );
    let vs = voxels::voxels(&m, true).unwrap();
    assert_eq!(vs.len(), known);
    let free = vs.iter().filter(|v| v.probability < 0.5).count();
    assert_eq!(free, known - 50);
    // --free means nothing to other formats: refused, not ignored.
    let o = occmap(&[
        "export",
        occ.to_str().unwrap(),
        tmp("x.npy").to_str().unwrap(),
        "--free",
    ]);
    assert_eq!(o.status.code(), Some(2));
}

#[test]
fn npy_and_pgm_layers_honour_slice() {
    let (_, occ) = room("layers");
    let occ = occ.to_str().unwrap();
    let npy_out = tmp("layer.npy");
    let text = ok(&occmap(&[
        "export",
        occ,
        npy_out.to_str().unwrap(),
        "--slice",
        "z=1.05",
    ]));
    assert!(text.contains("layer z 1 to 1.1 m"), "{text}");
    let bytes = std::fs::read(&npy_out).unwrap();
    let h = String::from_utf8_lossy(&bytes[10..80]).into_owned();
    assert!(h.contains("'shape': (1, 3)"), "{h}");
    let meta: serde_json::Value =
        serde_json::from_slice(&std::fs::read(npy::sidecar_path(&npy_out)).unwrap()).unwrap();
    assert_eq!(meta["axes"], "yx");
    assert_eq!(meta["origin"], serde_json::json!([0.0, 0.0, 1.0]));
    // A layer with nothing known is an error, not an empty array.
    let o = occmap(&["export", occ, npy_out.to_str().unwrap(), "--slice", "z=3"]);
    assert_eq!(o.status.code(), Some(2));
    // The whole 3D map without --slice.
    ok(&occmap(&["export", occ, npy_out.to_str().unwrap()]));
    let bytes = std::fs::read(&npy_out).unwrap();
    assert!(String::from_utf8_lossy(&bytes[10..80]).contains("'shape': (11, 10, 21)"));
    // map_server pictures are 2D: a 3D map needs its layer named.
    let pgm = tmp("layer.pgm");
    let o = occmap(&["export", occ, pgm.to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("--slice z=H"));
    let text = ok(&occmap(&[
        "export",
        occ,
        pgm.to_str().unwrap(),
        "--slice",
        "z=0.2",
    ]));
    assert!(
        text.contains("21 x 10 pixels, layer z 0.2 to 0.3 m"),
        "{text}"
    );
    // --slice means nothing to a .bt: refused.
    let o = occmap(&[
        "export",
        occ,
        tmp("x.bt").to_str().unwrap(),
        "--slice",
        "z=1",
    ]);
    assert_eq!(o.status.code(), Some(2));
}

#[test]
fn unknown_extension_lists_the_formats() {
    let (_, occ) = room("ext");
    let o = occmap(&[
        "export",
        occ.to_str().unwrap(),
        tmp("x.xyz").to_str().unwrap(),
    ]);
    assert_eq!(o.status.code(), Some(2));
    let e = String::from_utf8_lossy(&o.stderr);
    assert!(
        e.contains(".ply") && e.contains(".pcd") && e.contains(".ot"),
        "{e}"
    );
}
