//! A CARMEN log read one line at a time: each scan goes to a sink as soon
//! as its no-return value is known.

use super::fields::Fields;
use super::{
    detect_no_return_codes, CarmenLog, CarmenOptions, DETECT_BEAMS, RANGE_MIN_TAG, SICK_NO_RETURN,
};
use crate::error::{num, Error, Result};
use crate::sensor::LaserScan;
use std::path::Path;

pub(super) type ScanSink<'s> = &'s mut dyn FnMut(LaserScan) -> Result<()>;

/// A log read one line at a time.
pub(super) struct Parser<'a> {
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
    pub(super) fn new(path: &'a Path, opts: &'a CarmenOptions) -> Result<Self> {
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

    pub(super) fn line(&mut self, number: usize, line: &str, sink: ScanSink) -> Result<()> {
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

    pub(super) fn finish(mut self, sink: ScanSink) -> Result<CarmenLog> {
        if !self.pending.is_empty() {
            self.decide(sink)?;
        }
        Ok(self.log)
    }
}
