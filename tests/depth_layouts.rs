//! Depth sequences as the datasets ship them: 3DMatch's scene folder
//! (`camera-intrinsics.txt` beside `seq-01/`, `seq-02/`, … of frames), one
//! sequence folder, one frame, and `--intrinsics FILE`. Each maps to the
//! same bytes as the same frames in one flat folder; what is not a depth
//! input is told so.

mod common;

use common::cli::{occmap, text, tmp};
use std::path::{Path, PathBuf};

fn studyroom() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/3d/rgbd_studyroom")
}

const FRAMES: [&str; 5] = [
    "frame-000000",
    "frame-000001",
    "frame-000002",
    "frame-000116",
    "frame-000422",
];

fn copy_frame(name: &str, to: &Path) {
    std::fs::create_dir_all(to).unwrap();
    for ext in ["depth.png", "pose.txt"] {
        let f = format!("{name}.{ext}");
        std::fs::copy(studyroom().join(&f), to.join(&f)).unwrap();
    }
}

/// A folder `to` holding the study room's intrinsics and these frames.
fn flat_folder(to: &Path, frames: &[&str]) -> PathBuf {
    std::fs::create_dir_all(to).unwrap();
    let k = "camera-intrinsics.txt";
    std::fs::copy(studyroom().join(k), to.join(k)).unwrap();
    for f in frames {
        copy_frame(f, to);
    }
    to.to_path_buf()
}

/// The study room laid out as 3DMatch ships a scene: intrinsics at the
/// top, the first three frames in `seq-01`, the others in `seq-02`.
fn scene_folder(root: &Path) -> PathBuf {
    let scene = flat_folder(&root.join("studyroom"), &[]);
    for (i, f) in FRAMES.iter().enumerate() {
        copy_frame(f, &scene.join(if i < 3 { "seq-01" } else { "seq-02" }));
    }
    scene
}

/// `occmap map INPUT -o OUT` at 0.05 m with +y up; the run must succeed.
fn map(dir: &Path, input: &Path, out: &str, extra: &[&str]) -> String {
    let mut args = vec![
        "map",
        input.to_str().unwrap(),
        "-o",
        out,
        "--resolution",
        "0.05",
        "--up",
        "y",
        "--depth-stride",
        "4",
    ];
    args.extend_from_slice(extra);
    let o = occmap(dir, &args);
    assert!(o.status.success(), "map {}: {}", input.display(), text(&o));
    text(&o)
}

fn same(dir: &Path, a: &str, b: &str) {
    let o = occmap(dir, &["compare", a, b, "--exact"]);
    assert!(o.status.success(), "{a} != {b}: {}", text(&o));
}

#[test]
fn a_3dmatch_scene_folder_maps_as_the_flat_folder() {
    let dir = tmp("depth", "scene");
    let scene = scene_folder(&dir);
    map(&dir, &studyroom(), "flat.occ", &[]);
    map(&dir, &scene, "scene.occ", &[]);
    same(&dir, "flat.occ", "scene.occ");
}

#[test]
fn a_sequence_folder_finds_the_intrinsics_above_it() {
    let dir = tmp("depth", "seq");
    let scene = scene_folder(&dir);
    let flat = flat_folder(&dir.join("first3"), &FRAMES[..3]);
    map(&dir, &flat, "flat.occ", &[]);
    map(&dir, &scene.join("seq-01"), "seq.occ", &[]);
    same(&dir, "flat.occ", "seq.occ");
    // One frame, its intrinsics two folders up from nothing but the frame.
    let one = scene.join("seq-02/frame-000116.depth.png");
    map(&dir, &one, "one.occ", &[]);
    let single = flat_folder(&dir.join("single"), &["frame-000116"]);
    map(&dir, &single, "single.occ", &[]);
    same(&dir, "one.occ", "single.occ");
}

#[test]
fn intrinsics_can_be_given_and_their_absence_is_told() {
    let dir = tmp("depth", "given");
    let bare = dir.join("frames");
    for f in &FRAMES {
        copy_frame(f, &bare);
    }
    let k = dir.join("K.txt");
    std::fs::copy(studyroom().join("camera-intrinsics.txt"), &k).unwrap();
    map(&dir, &studyroom(), "flat.occ", &[]);
    map(
        &dir,
        &bare,
        "given.occ",
        &["--intrinsics", k.to_str().unwrap(), "--format", "depth"],
    );
    same(&dir, "flat.occ", "given.occ");

    // Without them: the message says where it looked and what to give.
    let o = occmap(
        &dir,
        &["map", "frames/frame-000000.depth.png", "-o", "x.occ"],
    );
    let t = text(&o);
    assert_eq!(o.status.code(), Some(2), "{t}");
    assert!(
        t.contains("camera-intrinsics.txt") && t.contains("--intrinsics"),
        "{t}"
    );
    assert!(!t.contains("os error"), "{t}");
    // A given file that is not there is named, in words.
    let o = occmap(
        &dir,
        &[
            "map",
            "frames",
            "--format",
            "depth",
            "--intrinsics",
            "nope.txt",
            "-o",
            "x.occ",
        ],
    );
    let t = text(&o);
    assert_eq!(o.status.code(), Some(2), "{t}");
    assert!(t.contains("nope.txt") && t.contains("no such file"), "{t}");
    assert!(!t.contains("os error"), "{t}");
    assert!(!dir.join("x.occ").exists());
}

#[test]
fn a_picture_is_not_taken_for_a_depth_frame() {
    let dir = tmp("depth", "picture");
    image::GrayImage::from_pixel(8, 8, image::Luma([200]))
        .save(dir.join("csail.png"))
        .unwrap();
    image::RgbImage::from_pixel(8, 8, image::Rgb([1, 2, 3]))
        .save(dir.join("photo.png"))
        .unwrap();
    for (file, kind) in [("csail.png", "8-bit greyscale"), ("photo.png", "8-bit RGB")] {
        let o = occmap(&dir, &["map", file, "-o", "x.occ"]);
        let t = text(&o);
        assert_eq!(o.status.code(), Some(2), "{t}");
        assert!(
            t.contains("not a depth image") && t.contains(kind),
            "{file}: {t}"
        );
        assert!(!t.contains("intrinsics"), "{file}: {t}");
    }
}

#[test]
fn a_missing_input_is_named_in_words() {
    let dir = tmp("depth", "missing");
    let o = occmap(&dir, &["map", "no-such.clf", "-o", "x.occ"]);
    let t = text(&o);
    assert_eq!(o.status.code(), Some(2), "{t}");
    assert!(t.contains("no-such.clf") && !t.contains("os error"), "{t}");
    std::fs::create_dir_all(dir.join("d.pcd")).unwrap();
    let o = occmap(&dir, &["info", "d.pcd"]);
    let t = text(&o);
    assert!(!o.status.success() && !t.contains("os error"), "{t}");
}

#[test]
fn bad_depth_options_are_told_by_name() {
    let dir = tmp("depth", "options");
    for (flag, value, says) in [
        ("--depth-trunc", "0", "depth truncation"),
        ("--depth-stride", "0", "depth stride"),
        ("--depth-scale=-1", "", "depth scale"),
    ] {
        let input = studyroom();
        let mut args = vec!["map", input.to_str().unwrap(), "-o", "x.occ", flag];
        if !value.is_empty() {
            args.push(value);
        }
        let o = occmap(&dir, &args);
        let t = text(&o);
        assert_eq!(o.status.code(), Some(2), "{flag}: {t}");
        assert!(
            t.contains(says) && !t.contains("DepthOptions"),
            "{flag}: {t}"
        );
    }
}
