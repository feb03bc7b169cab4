//! CARMEN laser logs: `FLASER` (old front laser, fixed 180° geometry) and
//! `ROBOTLASER1` (general geometry) lines. Other line types (ODOM, PARAM,
//! NEFF, ...), blank lines and `#` comments are skipped.
//!
//! CARMEN has no minimum-range field, so the writer records a scan's
//! `range_min` in a comment, `# occmap range_min <metres>`, whenever it
//! changes; the reader applies it to the scans that follow (other CARMEN
//! readers skip it as a comment). Without one, `range_min` is 0.

mod fields;
mod parse;

use crate::error::{Error, Result};
use crate::sensor::LaserScan;
use parse::Parser;
use std::f64::consts::PI;
use std::fmt::Write as _;
use std::path::Path;

/// The reading a SICK LMS reports for "no return": 81.83 m. FLASER lines do
/// not say their maximum range, so this is the default for them.
pub const SICK_NO_RETURN: f64 = 81.83;

/// Shortest reading taken as a scanner's saturation value (metres): the
/// Hokuyo URG-04LX, one of the shortest-range scanners in CARMEN logs, reads 5.6 m.
pub const MIN_NO_RETURN: f64 = 4.0;

const RANGE_MIN_TAG: &str = "# occmap range_min";

/// How to read a CARMEN log.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct CarmenOptions {
    /// The no-return reading (metres): readings at or past it saw nothing.
    /// `None`: for FLASER the log's saturation reading (see
    /// [`detect_no_return`]), else `SICK_NO_RETURN`; the line's max_range for
    /// ROBOTLASER1.
    pub no_return: Option<f64>,
    /// Which of a line's two poses places the laser.
    pub pose: PoseSource,
    /// Skip lines that do not parse (counted in [`CarmenLog::skipped`])
    /// instead of failing on the first.
    pub skip_bad: bool,
    /// How far from the map origin (metres) a pose may be for its line's
    /// rays to fit the map (see `input::pose_reach`; the longest real
    /// reading counts, cut at max range); a pose farther is a bad line.
    /// None: not checked here (the mapper still refuses it).
    pub reach: Option<crate::geometry::Reach>,
}

/// FLASER and ROBOTLASER1 lines carry two poses: the laser's (corrected, in
/// GMapping's `.gfs.log`; odometry plus the laser offset in a raw `.clf`) and
/// the robot's odometry.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum PoseSource {
    /// The first triple: FLASER `x y theta`, ROBOTLASER1 `laser_x laser_y laser_theta`.
    #[default]
    Laser,
    /// The second: FLASER `odom_x odom_y odom_theta`, ROBOTLASER1 `robot_x ...`.
    Odometry,
}

/// A parsed log: the scans, the lines skipped under `skip_bad` (their
/// errors), and the no-return value FLASER scans got.
#[derive(Debug, Default)]
pub struct CarmenLog {
    /// The scans, in log order.
    pub scans: Vec<LaserScan>,
    /// Lines skipped under `skip_bad`, with their errors.
    pub skipped: Vec<Error>,
    /// The no-return value FLASER scans got, when the log had FLASER lines.
    pub flaser_no_return: Option<f64>,
    /// What was read about no-returns.
    pub no_returns: NoReturnCount,
}

/// How many readings of a log were no-returns, and how the FLASER value
/// was chosen.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct NoReturnCount {
    /// Readings of every scan.
    pub readings: u64,
    /// Readings at or past their scan's no-return value (`range_max`).
    pub no_returns: u64,
    /// The FLASER value found in the log ([`detect_no_return_codes`]): the
    /// lowest and highest saturation code; None when it was given, or none
    /// was found (the SICK default), or the log has no FLASER line.
    pub detected: Option<(f64, f64)>,
}

/// Reads a CARMEN log file.
pub fn load_carmen(path: &Path, opts: &CarmenOptions) -> Result<Vec<LaserScan>> {
    Ok(parse_carmen_file(path, opts)?.scans)
}

/// Parses CARMEN log text; `path` is only used in error messages.
pub fn read_carmen(path: &Path, text: &str, opts: &CarmenOptions) -> Result<Vec<LaserScan>> {
    Ok(parse_carmen(path, text, opts)?.scans)
}

/// Parses CARMEN log text, with the skipped lines and the no-return used.
pub fn parse_carmen(path: &Path, text: &str, opts: &CarmenOptions) -> Result<CarmenLog> {
    let mut scans = Vec::new();
    let mut sink = |s| {
        scans.push(s);
        Ok(())
    };
    let mut p = Parser::new(path, opts)?;
    for (i, line) in text.lines().enumerate() {
        p.line(i + 1, line, &mut sink)?;
    }
    let mut log = p.finish(&mut sink)?;
    log.scans = scans;
    Ok(log)
}

/// Parses a CARMEN log file whole (see [`for_each_scan`]).
pub fn parse_carmen_file(path: &Path, opts: &CarmenOptions) -> Result<CarmenLog> {
    let mut scans = Vec::new();
    let mut log = for_each_scan(path, opts, &mut |s| {
        scans.push(s);
        Ok(())
    })?;
    log.scans = scans;
    Ok(log)
}

/// Streams a CARMEN log file (bzip2 decompressed on the way) a scan at a
/// time into `sink`: the text is never held whole, nor are the scans (but
/// those of the first [`DETECT_BEAMS`] readings of a FLASER log, kept
/// until its no-return value is found). The returned log holds no scans.
pub fn for_each_scan(
    path: &Path,
    opts: &CarmenOptions,
    sink: &mut dyn FnMut(LaserScan) -> Result<()>,
) -> Result<CarmenLog> {
    let mut p = Parser::new(path, opts)?;
    super::for_each_line(path, &mut |i, line| p.line(i, line, sink))?;
    p.finish(sink)
}

/// Readings of FLASER scans looked at to find a log's no-return value
/// (8 MB of scans): the scans up to here wait, the rest stream through.
pub const DETECT_BEAMS: u64 = 1 << 20;

/// FLASER lines do not say what "no return" reads as. A scanner reports it
/// as its saturation value: see [`detect_no_return_codes`]. A log without
/// one gets the SICK LMS default, 81.83 m.
pub fn detect_no_return<'a>(scans: impl Iterator<Item = &'a LaserScan> + Clone) -> f64 {
    detect_no_return_codes(scans).map_or(SICK_NO_RETURN, |c| c.0)
}

/// Width of the band of saturation codes below a log's largest reading:
/// some scanners report "no return" as several codes just under their
/// maximum (orebro's SICK: 32.759, 32.763, 32.765 and 32.767 m).
pub const CODE_BAND: f64 = 0.0005;

/// A log's saturation codes, as (lowest, highest): the readings within
/// [`CODE_BAND`] (0.05 %) below the largest reading, when they recur (at
/// least 1 in 2000 beams, and at least 3 times), the largest is at least
/// [`MIN_NO_RETURN`] (no scanner saturates closer; a small test log whose
/// beams all read the same short range is not saturation), and readings
/// pile up there: at least as many read a code as read anything in the
/// 5 % below the lowest code. A wall seen again and again at one range is
/// not saturation: the readings of the room around it fill that band.
/// Readings at or past the lowest code are the no-returns.
pub fn detect_no_return_codes<'a>(
    scans: impl Iterator<Item = &'a LaserScan> + Clone,
) -> Option<(f64, f64)> {
    let finite = |s: &'a LaserScan| s.ranges.iter().copied().filter(|r| r.is_finite());
    let (mut max, mut total) = (f64::NEG_INFINITY, 0u64);
    for r in scans.clone().flat_map(finite) {
        total += 1;
        max = max.max(r);
    }
    let floor = max * (1.0 - CODE_BAND);
    let lowest = scans
        .clone()
        .flat_map(finite)
        .filter(|&r| r >= floor)
        .fold(max, f64::min);
    let (mut count, mut below) = (0u64, 0u64);
    for r in scans.flat_map(finite) {
        if r >= lowest {
            count += 1;
        } else if r >= 0.95 * lowest {
            below += 1;
        }
    }
    (max >= MIN_NO_RETURN && count >= 3 && count * 2000 >= total && count >= below)
        .then_some((lowest, max))
}

/// Writes scans as `ROBOTLASER1` lines, atomically. `{}` formatting of an f64
/// is the shortest text that reads back to the same value, so a round trip
/// through [`read_carmen`] is lossless.
pub fn write_carmen(path: &Path, scans: &[LaserScan]) -> Result<()> {
    let mut out = String::from("# occmap simulate: ROBOTLASER1 laser scans\n");
    let mut range_min = 0.0;
    for s in scans {
        if s.range_min.to_bits() != f64::to_bits(range_min) {
            range_min = s.range_min;
            let _ = writeln!(out, "{RANGE_MIN_TAG} {range_min}");
        }
        let n = s.ranges.len();
        let fov = if n > 0 {
            s.angle_increment * (n - 1) as f64
        } else {
            0.0
        };
        // type 0, accuracy 0, remission_mode 0.
        let _ = write!(
            out,
            "ROBOTLASER1 0 {} {} {} {} 0 0 {}",
            s.angle_min, fov, s.angle_increment, s.range_max, n
        );
        for r in &s.ranges {
            let _ = write!(out, " {r}");
        }
        let p = s.pose;
        // No remissions; robot pose = laser pose; tv rv forward_safety side_safety turn_axis = 0.
        let _ = writeln!(
            out,
            " 0 {x} {y} {t} {x} {y} {t} 0 0 0 0 0 {ts} occmap {ts}",
            x = p.x,
            y = p.y,
            t = p.theta,
            ts = s.timestamp
        );
    }
    super::write_atomic(path, out.as_bytes())
}

/// FLASER geometry: 180° starting at −90°. 180 and 360 beams are spaced π/n
/// (the last beam stops one step short of +90°), every other count spans the
/// full π with n − 1 gaps; a single beam looks straight ahead.
pub fn flaser_angles(n: usize) -> (f64, f64) {
    match n {
        0 | 1 => (if n == 0 { -PI / 2.0 } else { 0.0 }, 0.0),
        180 | 360 => (-PI / 2.0, PI / n as f64),
        _ => (-PI / 2.0, PI / (n - 1) as f64),
    }
}
