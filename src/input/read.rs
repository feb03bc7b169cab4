//! Reading each kind of input, every measurement handed to a sink as it
//! comes: depth sequences and 3D scenes a frame at a time, other files
//! (compact) read whole first, a directory of clouds file by file.

use super::detect::{InputFormat, Source};
use super::frame::upright;
use super::InputOptions;
use crate::error::{Error, Result};
use crate::io::carmen::{self, CarmenOptions};
use crate::io::LoadReport;
use crate::io::{depth, graph, pcd, ply};
use crate::measurement::Measurement;
use crate::sensor::PointCloud;
use crate::sim::{self, Scene, Scene3d};
use std::path::Path;

type Sink<'a> = &'a mut dyn FnMut(Measurement) -> Result<()>;

/// Reads `path`, a `source` of that kind, into `sink`.
pub(super) fn read_source(
    path: &Path,
    source: Source,
    opts: &InputOptions,
    sink: Sink,
) -> Result<LoadReport> {
    let format = match source {
        Source::CloudDir => return cloud_dir(path, opts, sink),
        Source::File(f) => f,
    };
    let clouds = |v: Vec<PointCloud>, sink: Sink| -> Result<()> {
        for c in v {
            sink(Measurement::Cloud(upright(c, opts.up)))?;
        }
        Ok(())
    };
    let mut report = LoadReport::default();
    match format {
        InputFormat::Scene => scene(path, sink)?,
        InputFormat::Depth => {
            let source = depth::depth_source(path, opts.intrinsics.as_deref())?;
            report.skipped = depth::for_each_frame(&source, &opts.depth, opts.skip_bad, |c| {
                sink(Measurement::Cloud(upright(c, opts.up)))
            })?;
        }
        InputFormat::Carmen => report = carmen_log(path, opts, sink)?,
        // A node at a time: a large graph is never held whole.
        InputFormat::Graph => {
            graph::for_each_node(path, &mut |c| sink(Measurement::Cloud(upright(c, opts.up))))?
        }
        InputFormat::GraphLog => {
            let text = crate::io::read_text(path)?;
            let (v, skipped) = graph::read_graph_log(path, &text, opts.skip_bad)?;
            report.skipped = skipped;
            clouds(v, sink)?;
        }
        InputFormat::Pcd => {
            let limit = opts.max_cloud_bytes.unwrap_or(pcd::DEFAULT_MAX_DATA_BYTES);
            let d = pcd::load_pcd(path, limit)?;
            report.details = d.notes;
            clouds(vec![opts.cloud_frame.apply(d.cloud)], sink)?;
        }
        InputFormat::Ply => clouds(vec![opts.cloud_frame.apply(ply::load_ply(path)?)], sink)?,
        InputFormat::Bag => {
            report = crate::io::bag::read_bag(path, &opts.bag, opts.depth.trunc, sink)?
        }
    }
    Ok(report)
}

/// A scene file: a 3D scene simulated and handed over a scan at a time; a
/// planar one simulated whole (a `[sonar]` ring gives the ring's readings).
fn scene(path: &Path, sink: Sink) -> Result<()> {
    let text = crate::io::read_text(path)?;
    if sim::is_3d_scene(&text) {
        return Scene3d::parse(&text, path)?.for_each_scan(sink);
    }
    let scene = Scene::parse(&text, path)?;
    if let Some(rings) = sim::simulate_sonar(&scene)? {
        for r in rings {
            sink(Measurement::Sonar(r))?;
        }
    } else {
        for s in sim::simulate(&scene)? {
            sink(Measurement::Laser(s))?;
        }
    }
    Ok(())
}

/// A CARMEN log, a scan at a time. Unless `opts.clear_no_return`, its
/// no-returns (readings at or past the scan's no-return value) are read as
/// no reading (NaN: dropped and counted), not as rays that clear free space
/// out to max range: on real logs those clear through walls (see
/// docs/formats.md). What was found and done is noted.
fn carmen_log(path: &Path, opts: &InputOptions, sink: Sink) -> Result<LoadReport> {
    let copts = CarmenOptions {
        no_return: opts.no_return,
        pose: opts.pose,
        skip_bad: opts.skip_bad,
        reach: opts.reach,
    };
    let drop = !opts.clear_no_return;
    let log = carmen::for_each_scan(path, &copts, &mut |mut s| {
        if drop {
            for r in s.ranges.iter_mut().filter(|r| **r >= s.range_max) {
                *r = f64::NAN;
            }
        }
        sink(Measurement::Laser(s))
    })?;
    let mut report = LoadReport {
        skipped: log.skipped,
        ..Default::default()
    };
    report.notes.push(no_return_note(
        path,
        &log.no_returns,
        log.flaser_no_return,
        opts,
    ));
    Ok(report)
}

/// What a log's no-returns were and what was done with them.
fn no_return_note(
    path: &Path,
    n: &carmen::NoReturnCount,
    flaser: Option<f64>,
    opts: &InputOptions,
) -> String {
    use crate::error::num;
    let value = match (flaser, opts.no_return, n.detected) {
        (_, Some(v), _) => format!("at or past {} m (--no-return)", num(v)),
        (Some(_), None, Some((lo, hi))) if lo < hi => format!(
            "at or past {} m (the log's saturation codes, {}..{} m)",
            num(lo),
            num(lo),
            num(hi)
        ),
        (Some(v), None, Some(_)) => {
            format!("at or past {} m (the log's saturation reading)", num(v))
        }
        (Some(v), None, None) => format!(
            "at or past {} m (the SICK LMS default: no saturation reading found)",
            num(v)
        ),
        (None, None, _) => "at or past each line's max_range".to_string(),
    };
    let done = if opts.clear_no_return {
        "cleared free space up to --max-range (--clear-no-return)"
    } else {
        "dropped, not cleared (--clear-no-return clears with them)"
    };
    format!(
        "{}: {} of {} were no-returns, {value}: {done}",
        path.display(),
        crate::numbers::count(n.no_returns, "reading"),
        crate::numbers::s_int(n.readings),
    )
}

/// The `.pcd` and `.ply` files of a directory, in natural order (`2`
/// before `10`); under
/// `skip_bad` a file that fails is skipped.
fn cloud_dir(
    dir: &Path,
    opts: &InputOptions,
    sink: &mut dyn FnMut(Measurement) -> Result<()>,
) -> Result<LoadReport> {
    let mut files: Vec<_> = std::fs::read_dir(dir)
        .map_err(|e| Error::io(dir, e))?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| {
            p.extension()
                .is_some_and(|e| e.eq_ignore_ascii_case("pcd") || e.eq_ignore_ascii_case("ply"))
        })
        .collect();
    files.sort_by(|a, b| crate::io::natural_order(a, b));
    if files.is_empty() {
        return Err(Error::input(
            dir,
            0,
            "",
            format!(
                "directory holds neither depth frames (*.depth.png with {} beside them, in the \
                 folder above, or given with --intrinsics) nor .pcd/.ply clouds",
                crate::io::depth::INTRINSICS_FILE
            ),
        ));
    }
    let mut report = LoadReport::default();
    for f in files {
        // Each file is read whole before its clouds go to the sink, so a
        // file skipped under skip_bad never half-reached the map, and an
        // error of the sink is never taken for a bad file.
        match super::load_input(&f, opts) {
            Ok(l) => {
                report.append(l.report);
                for m in l.measurements {
                    sink(m)?;
                }
            }
            Err(e) if opts.skip_bad => report.skipped.push(e),
            Err(e) => return Err(e),
        }
    }
    Ok(report)
}

/// How many measurements an input will give without reading it: a
/// directory's depth frames or cloud files (one each, from their names), a
/// scan graph's nodes (from its first word). None for anything else.
pub fn count_measurements(path: &Path, opts: &InputOptions) -> Option<u64> {
    // A bag is always streamed; its count is what it says without a read.
    if opts.format == Some(InputFormat::Bag) || crate::io::bag::is_bag(path) {
        return Some(crate::io::bag::count(path, &opts.bag));
    }
    if !path.is_dir() {
        // A scan graph says how many nodes it holds in its first word.
        let head = crate::io::read_prefix(path, 64 * 1024).ok()?;
        let graph = match opts.format {
            Some(f) => f == InputFormat::Graph,
            None => crate::io::graph::looks_like_graph(&head),
        };
        return (graph && head.len() >= 4)
            .then(|| u32::from_le_bytes([head[0], head[1], head[2], head[3]]) as u64);
    }
    if opts.format == Some(InputFormat::Depth) || crate::io::depth::is_depth_dir(path) {
        let source = crate::io::depth::depth_source(path, opts.intrinsics.as_deref()).ok()?;
        return Some(source.frames.len() as u64);
    }
    let n = std::fs::read_dir(path)
        .ok()?
        .filter_map(|e| e.ok())
        .filter(|e| {
            let name = e.file_name().to_string_lossy().to_ascii_lowercase();
            name.ends_with(".pcd") || name.ends_with(".ply")
        })
        .count();
    Some(n as u64)
}
