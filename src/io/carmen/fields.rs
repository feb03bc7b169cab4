//! One CARMEN line's fields, read and checked one at a time: the FLASER and
//! ROBOTLASER1 layouts and occmap's `range_min` comment.

use super::{flaser_angles, CarmenOptions, PoseSource, SICK_NO_RETURN};
use crate::error::{num, shown, Error, Result};
use crate::geometry::{longest_reading, Reach, MAX_ANGLE};
use crate::limits::Limit;
use crate::sensor::{LaserScan, Pose2};
use std::f64::consts::PI;
use std::path::Path;

/// A cursor over one line's whitespace-separated fields.
pub(super) struct Fields<'a> {
    pub(super) tokens: &'a [&'a str],
    pub(super) pos: usize,
    pub(super) path: &'a Path,
    pub(super) line: usize,
    pub(super) reach: Option<Reach>,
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
    /// the position within the map's reach for rays as long as the line's
    /// longest reading (`ranges`, cut at max range), the heading within
    /// [`MAX_ANGLE`].
    fn pose(&mut self, names: [&str; 3], ranges: &[f64]) -> Result<Pose2> {
        let mut p = [0.0; 3];
        for (v, name) in p.iter_mut().zip(names) {
            *v = self.pose_part(name)?;
        }
        if let Some(reach) = self.reach {
            let longest = longest_reading(ranges).min(reach.max_range);
            let far = reach.with_rays(longest);
            for (v, name) in p[..2].iter().zip(names) {
                if v.abs() > far {
                    return Err(self.err(
                        name,
                        format!(
                            "pose {} m is farther from the map origin than the map reaches for this line's rays (±{} m with rays up to {} m at this resolution)",
                            num(*v),
                            num(far.floor()),
                            num(longest)
                        ),
                    ));
                }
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
    pub(super) fn flaser(&mut self, opts: &CarmenOptions, range_min: f64) -> Result<LaserScan> {
        let n = self.count("n")?;
        self.check_length(n, n + 11, n + 9, "n")?;
        let ranges = self.ranges(n)?;
        // The first pose: the corrected one in GMapping's .gfs.log files.
        let laser = self.pose(["x", "y", "theta"], &ranges)?;
        let odom = self.pose(["odom_x", "odom_y", "odom_theta"], &ranges)?;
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
    pub(super) fn robotlaser(&mut self, opts: &CarmenOptions, range_min: f64) -> Result<LaserScan> {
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
        let laser = self.pose(["laser_x", "laser_y", "laser_theta"], &ranges)?;
        let robot = self.pose(["robot_x", "robot_y", "robot_theta"], &ranges)?;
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
    pub(super) fn range_min_comment(&mut self) -> Result<f64> {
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
