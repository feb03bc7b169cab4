//! What the default does with no-returns on real logs: every log in
//! tests/data/2d maps as cleanly as with `--ignore-no-return` (no
//! starburst of cleared rays through walls), the run says how many
//! no-returns there were and what was done with them, and a cluster of
//! saturation codes just under the maximum (orebro's SICK) is found.

mod common;

use common::cli::{occmap, text};
use occmap::io::carmen::{detect_no_return_codes, flaser_angles};
use occmap::sensor::{LaserScan, Pose2};
use std::path::{Path, PathBuf};

fn logs() -> Vec<PathBuf> {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/2d");
    let mut v: Vec<PathBuf> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| {
            let n = p.file_name().unwrap().to_string_lossy();
            n.ends_with(".log") || n.contains(".clf")
        })
        .collect();
    v.sort();
    v
}

/// (known, occupied) cells of `occmap map LOG ARGS --json`, and its stderr.
fn cells(log: &Path, args: &[&str]) -> (u64, u64, String) {
    let mut a = vec!["map", log.to_str().unwrap(), "--json"];
    a.extend(args);
    let o = occmap(Path::new("."), &a);
    assert!(o.status.success(), "{a:?}: {}", text(&o));
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    let n = |k: &str| v["map"][k].as_u64().unwrap();
    (
        n("known_cells"),
        n("occupied_cells"),
        String::from_utf8_lossy(&o.stderr).into_owned(),
    )
}

#[test]
fn default_maps_of_every_real_log_are_as_clean_as_ignoring_no_returns() {
    let logs = logs();
    assert!(logs.len() >= 2, "{logs:?}");
    for log in &logs {
        let (known, occupied, note) = cells(log, &[]);
        let (clean_known, clean_occupied, _) = cells(log, &["--ignore-no-return"]);
        assert!(
            occupied as f64 >= 0.99 * clean_occupied as f64,
            "{log:?}: {occupied} occupied cells against {clean_occupied}"
        );
        assert!(
            known as f64 <= 1.15 * clean_known as f64,
            "{log:?}: {known} known cells against {clean_known}: a starburst"
        );
        // The run says how many no-returns there were, at what value, and
        // what was done with them.
        assert!(
            note.contains("were no-returns, at or past 81.83 m")
                && note.contains("dropped, not cleared"),
            "{log:?}: {note}"
        );
        // Clearing with them (the old default) is what erased walls.
        let (cleared_known, _, note) = cells(log, &["--clear-no-return"]);
        assert!(cleared_known > 2 * known, "{log:?}: {cleared_known}");
        assert!(note.contains("cleared free space"), "{note}");
    }
}

/// Scans of a room (walls 2..8 m) whose no-returns read one of orebro's
/// four saturation codes.
fn orebro_like(scans: usize) -> Vec<LaserScan> {
    let codes = [32.759, 32.763, 32.765, 32.767];
    let (angle_min, angle_increment) = flaser_angles(180);
    (0..scans)
        .map(|s| LaserScan {
            pose: Pose2::new(0.0, 0.0, 0.0),
            angle_min,
            angle_increment,
            ranges: (0..180)
                .map(|i| {
                    if i % 9 == 0 {
                        codes[(i / 9 + s) % 4]
                    } else {
                        2.0 + ((i * 13 + s * 7) % 600) as f64 / 100.0
                    }
                })
                .collect(),
            range_min: 0.0,
            range_max: 81.83,
            timestamp: s as f64,
        })
        .collect()
}

#[test]
fn a_cluster_of_saturation_codes_under_the_maximum_is_the_no_return() {
    let scans = orebro_like(50);
    assert_eq!(detect_no_return_codes(scans.iter()), Some((32.759, 32.767)));
    // Through the CLI: the codes are named, and with a max range past them
    // they leave no phantom arc of occupied cells.
    let d = common::cli::tmp("noret", "orebro");
    let mut text_log = String::new();
    for s in &scans {
        let r: Vec<String> = s.ranges.iter().map(|r| r.to_string()).collect();
        text_log.push_str(&format!(
            "FLASER 180 {} 0 0 0 0 0 0 {} host {}\n",
            r.join(" "),
            s.timestamp,
            s.timestamp
        ));
    }
    std::fs::write(d.join("orebro.log"), text_log).unwrap();
    let log = d.join("orebro.log");
    let (_, occupied, note) = cells(&log, &["--max-range", "40"]);
    assert!(note.contains("32.759..32.767 m"), "{note}");
    assert!(
        note.contains("1,000 readings of 9,000 were no-returns"),
        "{note}"
    );
    let (_, clean, _) = cells(&log, &["--max-range", "40", "--no-return", "32.75"]);
    assert_eq!(occupied, clean, "{note}");
}
