//! Size limits on what an input may make occmap allocate. Each has a default
//! that fits any real log or map and bounds memory on hostile input; each is
//! set by an environment variable (a plain count, or with a `K`, `M`, `G`
//! suffix: powers of 1024). Exceeding one is an input error that names the
//! file, the limit and the variable that raises it.
//!
//! | limit | variable | default |
//! |---|---|---|
//! | beams in one laser line | `OCCMAP_MAX_BEAMS` | 100,000 |
//! | points in one cloud (graph node, PCD, PLY, depth frame) | `OCCMAP_MAX_POINTS` | 50,000,000 |
//! | bytes decompressed from one bzip2 file | `OCCMAP_MAX_DECOMPRESSED_BYTES` | 4 GiB |
//! | cells in one expanded map or picture (`.bt` expansion, PGM, PNG, npy) | `OCCMAP_MAX_CELLS` | 2^30 |

use crate::error::{Error, Result};

/// How much one input may ask for before it is refused (each can be raised with its
/// `OCCMAP_MAX_*` variable).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Limits {
    /// Beams in one laser scan.
    pub max_beams: u64,
    /// Points in one cloud.
    pub max_points: u64,
    /// Bytes one compressed input may expand to.
    pub max_decompressed_bytes: u64,
    /// Cells a map read from a file may expand to.
    pub max_cells: u64,
}

impl Default for Limits {
    fn default() -> Self {
        Limits {
            max_beams: 100_000,
            max_points: 50_000_000,
            max_decompressed_bytes: 4 << 30,
            max_cells: 1 << 30,
        }
    }
}

/// Which limit: its variable, and what it counts (for messages).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Limit {
    /// Beams in one laser scan.
    Beams,
    /// Points in one cloud.
    Points,
    /// Bytes one compressed input may expand to.
    DecompressedBytes,
    /// Cells a map read from a file may expand to.
    Cells,
}

impl Limit {
    /// The environment variable that raises this limit.
    pub fn var(self) -> &'static str {
        match self {
            Limit::Beams => "OCCMAP_MAX_BEAMS",
            Limit::Points => "OCCMAP_MAX_POINTS",
            Limit::DecompressedBytes => "OCCMAP_MAX_DECOMPRESSED_BYTES",
            Limit::Cells => "OCCMAP_MAX_CELLS",
        }
    }

    /// The limit in force: [`set_override`]'s, else the variable's value,
    /// else the default.
    pub fn value(self) -> u64 {
        if let Some(o) = OVERRIDE.lock().ok().and_then(|o| *o) {
            return self.of(&o);
        }
        let default = self.of(&Limits::default());
        // A malformed variable is reported by `check_env` (the CLI calls it
        // first); here it falls back to the default.
        std::env::var(self.var())
            .ok()
            .and_then(|v| parse_size(&v))
            .unwrap_or(default)
    }

    fn of(self, l: &Limits) -> u64 {
        match self {
            Limit::Beams => l.max_beams,
            Limit::Points => l.max_points,
            Limit::DecompressedBytes => l.max_decompressed_bytes,
            Limit::Cells => l.max_cells,
        }
    }

    /// The sentence that ends every "over the limit" message.
    pub fn hint(self) -> String {
        format!(
            "the limit is {} (set {} to change it)",
            self.value(),
            self.var()
        )
    }
}

static OVERRIDE: std::sync::Mutex<Option<Limits>> = std::sync::Mutex::new(None);

/// Sets the limits for this process from code, over the variables (None:
/// back to the variables). For programs that embed occmap, and the fuzz
/// driver, which must not change the environment while threads read it.
pub fn set_override(limits: Option<Limits>) {
    if let Ok(mut o) = OVERRIDE.lock() {
        *o = limits;
    }
}

/// The limits in force.
pub fn current() -> Limits {
    Limits {
        max_beams: Limit::Beams.value(),
        max_points: Limit::Points.value(),
        max_decompressed_bytes: Limit::DecompressedBytes.value(),
        max_cells: Limit::Cells.value(),
    }
}

/// Fails on a limit variable that is set but is not a size.
pub fn check_env() -> Result<()> {
    for l in [
        Limit::Beams,
        Limit::Points,
        Limit::DecompressedBytes,
        Limit::Cells,
    ] {
        if let Some(raw) = std::env::var_os(l.var()) {
            // Bytes that are not UTF-8 are no size either: shown lossily.
            let v = raw.to_string_lossy();
            if raw.to_str().and_then(parse_size).is_none() {
                return Err(Error::Config {
                    field: l.var(),
                    reason: format!(
                        "`{v}` is not a size (a positive count, optionally with K, M or G)"
                    ),
                });
            }
        }
    }
    Ok(())
}

/// "100000", "64K", "4G" (powers of 1024); zero and overflow are refused.
pub fn parse_size(s: &str) -> Option<u64> {
    let s = s.trim();
    let (digits, shift) = match s.char_indices().last()? {
        (i, 'k' | 'K') => (&s[..i], 10),
        (i, 'm' | 'M') => (&s[..i], 20),
        (i, 'g' | 'G') => (&s[..i], 30),
        _ => (s, 0),
    };
    let n: u64 = digits.parse().ok()?;
    let v = n.checked_mul(1u64 << shift)?;
    (v > 0).then_some(v)
}

/// `n` copies of `fill`, or the out-of-memory error naming `what` when
/// memory runs out (a size that comes from an input is asked for, never
/// assumed: the allocator's failure would abort).
pub fn try_filled<T: Clone>(n: usize, fill: T, what: &str) -> Result<Vec<T>> {
    let mut v = Vec::new();
    if v.try_reserve_exact(n).is_err() {
        let bytes = (n as u128) * std::mem::size_of::<T>() as u128;
        return Err(Error::OutOfMemory(format!(
            "the {what} need {bytes} bytes of host memory, which could not be allocated"
        )));
    }
    v.resize(n, fill);
    Ok(v)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sizes_parse() {
        assert_eq!(parse_size("100000"), Some(100_000));
        assert_eq!(parse_size("64K"), Some(65_536));
        assert_eq!(parse_size("4g"), Some(4 << 30));
        for bad in [
            "",
            "0",
            "-1",
            "1.5G",
            "G",
            "99999999999999999999",
            "16777216T",
        ] {
            assert_eq!(parse_size(bad), None, "{bad}");
        }
    }
}
