//! OctoMap `.bt`: the sample map's facts, round trips, OctoMap's own reader.

use occmap::io::bt;
use std::path::Path;

const GEB079: &str = concat!(
    env!("CARGO_MANIFEST_DIR"),
    "/../shared/data/octomap/geb079.bt"
);

#[test]
fn geb079_info_matches_octomap() {
    let t = bt::read_bt(Path::new(GEB079)).unwrap();
    let i = &t.info;
    eprintln!("{i:#?}");
    assert_eq!(i.nodes, 532_566);
    assert_eq!(i.occupied_leaves, 143_729);
    assert_eq!(i.free_leaves, 284_415);
    assert_eq!(i.resolution, 0.08);
}
