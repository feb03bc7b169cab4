// Long: two line kinds (FLASER, ROBOTLASER1), their field-by-field checks and the writer are one
// format.
//! CARMEN laser logs: `FLASER` (old front laser, fixed 180° geometry) and
//! `ROBOTLASER1` (general geometry) lines. Other line types (ODOM, PARAM,
//! NEFF, ...), blank lines and `#` comments are skipped.
//!
//! CARMEN has no minimum-range field, so the writer records a scan's
//! `range_min` in a comment, `# occmap range_min <metres>`, whenever it
//! changes; the reader applies it to the scans that follow (other CARMEN
//! readers skip it as a comment). Without one, `range_min` is 0.

use crate::error::{num, shown, Error, Result};
use crate::limits::Limit;
use crate::sensor::{LaserScan, Pose2};
use std::f64::consts::PI;
use std::fmt::Write as _;
use std::path::Path;

/// The reading a SICK LMS reports for "no return": 81.83 m. FLASER lines do
/// not say their maximum range, so this is the default for them.
pub const SICK_NO_RETURN: f64 = 81.83;

/// Shortest reading taken as a scanner's saturation value (metres): the
/// Hokuyo URG-04LX, one of the shortest-range scanners in CARMEN logs, reads 5.6 m.
pub const MIN_NO_RETURN: f64 = 4.0;

/// Largest pose heading or start angle (radians) taken as real: past it an
/// f64 angle has lost the precision that tells one beam from the next
/// (at 1e6 rad one ulp is 1e-10 rad).
pub const MAX_ANGLE: f64 = 1e6;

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
    /// How far from the map origin (metres) a pose may be for every ray
    /// from it to fit the map (see `input::pose_reach`); a pose farther is
    /// a bad line. None: not checked here (the mapper still refuses it).
    pub reach: Option<f64>,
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

type ScanSink<'s> = &'s mut dyn FnMut(LaserScan) -> Result<()>;

/// A log read one line at a time.
struct Parser<'a> {
    path: &'a Path,
    opts: &'a CarmenOptions,
    log: CarmenLog,
    /// FLASER lines' no-return value, once known.
    flaser_value: Option<f64>,
    /// Scans waiting for it (with whether each is FLASER's), in log order,
    /// and their readings: others', FLASER's.
    pending: Vec<(LaserScan, bool)>,
    pending_beams: [u64; 2],
    range_min: f64,
}

impl<'a> Parser<'a> {
    fn new(path: &'a Path, opts: &'a CarmenOptions) -> Result<Self> {
        if let Some(v) = opts.no_return {
            if !(v.is_finite() && v > 0.0) {
                return Err(Error::Invalid {
                    what: "no_return",
                    reason: format!("{} must be finite and > 0", num(v)),
                });
            }
        }
        Ok(Parser {
            path,
            opts,
            log: CarmenLog::default(),
            flaser_value: opts.no_return,
            pending: Vec::new(),
            pending_beams: [0; 2],
            range_min: 0.0,
        })
    }

    fn line(&mut self, number: usize, line: &str, sink: ScanSink) -> Result<()> {
        let tokens: Vec<&str> = line.split_whitespace().collect();
        let mut f = Fields {
            tokens: &tokens,
            pos: 1,
            path: self.path,
            line: number,
            reach: self.opts.reach,
        };
        let parsed = match tokens.first() {
            Some(&"FLASER") => f.flaser(self.opts, self.range_min).map(Some),
            Some(&"ROBOTLASER1") => f.robotlaser(self.opts, self.range_min).map(Some),
            Some(_) if line.trim_start().starts_with(RANGE_MIN_TAG) => {
                f.range_min_comment().map(|v| {
                    self.range_min = v;
                    None
                })
            }
            _ => Ok(None),
        };
        match parsed {
            Ok(Some(s)) => self.scan(s, tokens[0] == "FLASER", sink)?,
            Ok(None) => {}
            Err(e) if self.opts.skip_bad => self.log.skipped.push(e),
            Err(e) => return Err(e),
        }
        Ok(())
    }

    /// A scan to the sink, or to wait until FLASER's no-return value is known.
    fn scan(&mut self, s: LaserScan, flaser: bool, sink: ScanSink) -> Result<()> {
        if self.pending.is_empty() && (!flaser || self.flaser_value.is_some()) {
            return self.emit(s, flaser, sink);
        }
        let n = s.ranges.len() as u64;
        self.pending_beams[usize::from(flaser)] += n;
        self.pending.push((s, flaser));
        // Enough FLASER readings to tell, or so many others between them
        // that waiting longer would hold too much.
        let [others, flaser] = self.pending_beams;
        if flaser >= DETECT_BEAMS || others >= 4 * DETECT_BEAMS {
            self.decide(sink)?;
        }
        Ok(())
    }

    /// FLASER's no-return value from the waiting scans; they go to the sink.
    fn decide(&mut self, sink: ScanSink) -> Result<()> {
        if self.flaser_value.is_none() {
            let flaser = || self.pending.iter().filter(|p| p.1).map(|p| &p.0);
            let codes = detect_no_return_codes(flaser());
            self.log.no_returns.detected = codes;
            self.flaser_value = Some(codes.map_or(SICK_NO_RETURN, |c| c.0));
        }
        for (s, flaser) in std::mem::take(&mut self.pending) {
            self.emit(s, flaser, sink)?;
        }
        self.pending_beams = [0; 2];
        Ok(())
    }

    fn emit(&mut self, mut s: LaserScan, flaser: bool, sink: ScanSink) -> Result<()> {
        if flaser {
            s.range_max = self
                .flaser_value
                .expect("decided before a FLASER scan goes out");
            self.log.flaser_no_return = self.flaser_value;
        }
        let n = &mut self.log.no_returns;
        n.readings += s.ranges.len() as u64;
        n.no_returns += s.ranges.iter().filter(|r| **r >= s.range_max).count() as u64;
        sink(s)
    }

    fn finish(mut self, sink: ScanSink) -> Result<CarmenLog> {
        if !self.pending.is_empty() {
            self.decide(sink)?;
        }
        Ok(self.log)
    }
}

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

/// A cursor over one line's whitespace-separated fields.
struct Fields<'a> {
    tokens: &'a [&'a str],
    pos: usize,
    path: &'a Path,
    line: usize,
    reach: Option<f64>,
}

impl<'a> Fields<'a> {
    fn err(&self, field: impl Into<String>, reason: impl Into<String>) -> Error {
        Error::input(self.path, self.line, field, reason)
    }

    fn token(&mut self, field: &str) -> Result<&'a str> {
        let t = self.tokens.get(self.pos).copied().ok_or_else(|| {
            let tag = self.tokens.first().copied().unwrap_or("");
            self.err(field, format!("truncated {tag} line: `{field}` is missing"))
        })?;
        self.pos += 1;
        Ok(t)
    }

    fn number(&mut self, field: &str) -> Result<f64> {
        let t = self.token(field)?;
        // Rust reads "nan", "inf" and "infinity" (any case) too: the sensor
        // reports those and `LaserScan::to_scan` drops them.
        t.parse::<f64>()
            .map_err(|_| self.err(field, format!("{} is not a number", shown(t))))
    }

    fn pose_part(&mut self, field: &str) -> Result<f64> {
        let v = self.number(field)?;
        if !v.is_finite() {
            return Err(self.err(field, format!("pose value {v} is not finite")));
        }
        Ok(v)
    }

    fn count(&mut self, field: &str) -> Result<usize> {
        let t = self.token(field)?;
        let n = t.parse::<usize>().map_err(|_| {
            self.err(
                field,
                format!("{} is not a beam count (a whole number >= 0)", shown(t)),
            )
        })?;
        let max = Limit::Beams.value();
        if n as u64 > max {
            return Err(self.err(
                field,
                format!(
                    "{n} beams is more than a laser line may hold; {}",
                    Limit::Beams.hint()
                ),
            ));
        }
        Ok(n)
    }

    /// Checks the field count before reading values, so that a beam count that
    /// does not match the ranges is reported as such and not as some value in
    /// the wrong place. `host_at` is where the (non-numeric) host name belongs.
    fn check_length(
        &self,
        n: usize,
        expected: usize,
        host_at: usize,
        count_field: &str,
    ) -> Result<()> {
        let len = self.tokens.len();
        if len == expected {
            return Ok(());
        }
        // The host is the only non-numeric field after the tag.
        let host = (2..len)
            .rev()
            .find(|&i| self.tokens[i].parse::<f64>().is_err());
        match host {
            Some(h) if h != host_at => {
                let held = n as isize + h as isize - host_at as isize;
                let reason = if held >= 0 {
                    format!("declares {n} beams but the line holds {held} ranges")
                } else {
                    // Too short to hold even the fields around the ranges.
                    format!("declares {n} beams but the line holds only {len} fields")
                };
                Err(self.err(count_field, reason))
            }
            _ if len > expected => Err(self.err(
                "logger_timestamp",
                format!(
                    "{} unexpected extra field(s) at the end of the line",
                    len - expected
                ),
            )),
            // Short: reading field by field names the first missing one.
            _ => Ok(()),
        }
    }

    fn ranges(&mut self, n: usize) -> Result<Vec<f64>> {
        // The field's name is made only for an error: a log has millions.
        (0..n)
            .map(
                |i| match self.tokens.get(self.pos).map(|t| t.parse::<f64>()) {
                    Some(Ok(v)) => {
                        self.pos += 1;
                        Ok(v)
                    }
                    _ => self.number(&format!("range[{i}]")),
                },
            )
            .collect()
    }

    /// A pose triple (x, y, theta) of finite numbers, fields named as given:
    /// the position within the map's reach, the heading within [`MAX_ANGLE`].
    fn pose(&mut self, names: [&str; 3]) -> Result<Pose2> {
        let mut p = [0.0; 3];
        for (v, name) in p.iter_mut().zip(names) {
            *v = self.pose_part(name)?;
        }
        for (v, name) in p[..2].iter().zip(names) {
            if let Some(reach) = self.reach.filter(|r| v.abs() > *r) {
                return Err(self.err(
                    name,
                    format!(
                        "pose {} m is farther from the map origin than the map reaches (±{} m at this resolution and max range)",
                        num(*v),
                        num(reach.floor())
                    ),
                ));
            }
        }
        self.angle(p[2], names[2])?;
        Ok(Pose2::new(p[0], p[1], p[2]))
    }

    /// An angle small enough to tell neighbouring beams apart.
    fn angle(&self, v: f64, field: &str) -> Result<f64> {
        if v.abs() > MAX_ANGLE {
            return Err(self.err(
                field,
                format!(
                    "angle {} rad is beyond ±{} rad: every beam would point the same way",
                    num(v),
                    num(MAX_ANGLE)
                ),
            ));
        }
        Ok(v)
    }

    /// `FLASER n r1 … rn x y θ odom_x odom_y odom_θ ipc_timestamp host logger_timestamp`.
    fn flaser(&mut self, opts: &CarmenOptions, range_min: f64) -> Result<LaserScan> {
        let n = self.count("n")?;
        self.check_length(n, n + 11, n + 9, "n")?;
        let ranges = self.ranges(n)?;
        // The first pose: the corrected one in GMapping's .gfs.log files.
        let laser = self.pose(["x", "y", "theta"])?;
        let odom = self.pose(["odom_x", "odom_y", "odom_theta"])?;
        let pose = match opts.pose {
            PoseSource::Laser => laser,
            PoseSource::Odometry => odom,
        };
        let timestamp = self.number("ipc_timestamp")?;
        self.token("host")?;
        self.number("logger_timestamp")?;
        let (angle_min, angle_increment) = flaser_angles(n);
        Ok(LaserScan {
            pose,
            angle_min,
            angle_increment,
            ranges,
            range_min,
            range_max: opts.no_return.unwrap_or(SICK_NO_RETURN),
            timestamp,
        })
    }

    /// `ROBOTLASER1 type start_angle fov angular_res max_range accuracy
    /// remission_mode n r1 … rn n_remissions rem… laser_x laser_y laser_theta
    /// robot_x robot_y robot_theta tv rv forward_safety side_safety turn_axis
    /// ipc_timestamp host logger_timestamp`.
    fn robotlaser(&mut self, opts: &CarmenOptions, range_min: f64) -> Result<LaserScan> {
        self.number("type")?;
        let angle_min = self.pose_part("start_angle")?;
        self.angle(angle_min, "start_angle")?;
        self.number("fov")?;
        let angle_increment = self.pose_part("angular_res")?;
        let max_range = self.number("max_range")?;
        self.number("accuracy")?;
        self.number("remission_mode")?;
        let n = self.count("n")?;
        // n_remissions follows the ranges; peek at it to know the line length.
        let m = match self.tokens.get(self.pos + n).map(|t| t.parse::<usize>()) {
            Some(Ok(m)) if m as u64 <= Limit::Beams.value() => m,
            _ => 0,
        };
        self.check_length(n, n + m + 24, n + m + 22, "n")?;
        // More than a full turn between the first and the last beam: the
        // step is not an angular resolution.
        let span = angle_increment.abs() * n.saturating_sub(1) as f64;
        if span > 2.0 * PI * (1.0 + 1e-9) {
            return Err(self.err(
                "angular_res",
                format!(
                    "{} rad between beams spans {} rad over {n} beams, more than a full turn",
                    num(angle_increment),
                    num(span)
                ),
            ));
        }
        let ranges = self.ranges(n)?;
        let m = self.count("n_remissions")?;
        for i in 0..m {
            self.number(&format!("remission[{i}]"))?;
        }
        let laser = self.pose(["laser_x", "laser_y", "laser_theta"])?;
        let robot = self.pose(["robot_x", "robot_y", "robot_theta"])?;
        let pose = match opts.pose {
            PoseSource::Laser => laser,
            PoseSource::Odometry => robot,
        };
        for f in ["tv", "rv"] {
            self.number(f)?;
        }
        for f in ["forward_safety", "side_safety", "turn_axis"] {
            self.number(f)?;
        }
        let timestamp = self.number("ipc_timestamp")?;
        self.token("host")?;
        self.number("logger_timestamp")?;
        let range_max = match opts.no_return {
            Some(v) => v,
            None if max_range.is_finite() && max_range > 0.0 => max_range,
            None => {
                return Err(self.err(
                    "max_range",
                    format!("{} must be finite and > 0", num(max_range)),
                ))
            }
        };
        Ok(LaserScan {
            pose,
            angle_min,
            angle_increment,
            ranges,
            range_min,
            range_max,
            timestamp,
        })
    }

    /// `# occmap range_min <metres>`.
    fn range_min_comment(&mut self) -> Result<f64> {
        // Tokens: "#", "occmap", "range_min", value.
        self.pos = 3;
        let v = self.number("range_min")?;
        if v.is_finite() && v >= 0.0 {
            Ok(v)
        } else {
            Err(self.err("range_min", format!("{} must be finite and >= 0", num(v))))
        }
    }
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
