//! One error type for the library. Every variant that comes from user input
//! names where the problem is (file, line, field) so the CLI can print it as is.

use std::path::PathBuf;

/// Every failure occmap reports. [`Error::is_user_input`] tells bad input (the CLI exits 2)
/// from failures that are not the input's fault (exit 1).
#[derive(Debug, thiserror::Error)]
pub enum Error {
    /// A configuration value is out of range or inconsistent.
    #[error("invalid {field}: {reason}")]
    Config {
        /// The `MapConfig` field.
        field: &'static str,
        /// Why it is wrong.
        reason: String,
    },

    /// Bad input data: a file (or `<embedded>`), a 1-based line (0 = whole file),
    /// the field that is wrong, and why.
    #[error("{}: {}", location(path, *line), reason_with_field(field, reason))]
    Input {
        /// The file, or `<embedded>`.
        path: PathBuf,
        /// 1-based line; 0 for the whole file.
        line: usize,
        /// The field that is wrong.
        field: String,
        /// Why it is wrong.
        reason: String,
    },

    /// Input that the library API received directly (not from a file).
    #[error("invalid {what}: {reason}")]
    Invalid {
        /// What was wrong (a scan, a pose, a flag).
        what: &'static str,
        /// Why.
        reason: String,
    },

    /// The map or batch does not fit what the GPU allows.
    #[error("GPU limit: {0}")]
    GpuLimit(String),

    /// No usable GPU adapter, or device creation failed.
    #[error("{0}")]
    NoGpu(String),

    /// Something inside the GPU path went wrong (validation error, lost device).
    #[error("GPU error: {0}")]
    Gpu(String),

    /// A bug in occmap, not the input's fault (exit status 1).
    #[error("internal error: {0}")]
    Internal(String),

    /// The caller's cancel flag stopped the work (see
    /// `Mapper::set_cancel`); the message says what was left as it was.
    #[error("cancelled: {0}")]
    Cancelled(String),

    /// Host memory ran out; the message says how much was needed.
    #[error("out of memory: {0}")]
    OutOfMemory(String),

    /// An output could not be written (disk full, no permission, a FIFO
    /// without a reader, a directory in the way): not the input's fault.
    #[error("cannot write {}: {reason}", path.display())]
    Write {
        /// The output.
        path: PathBuf,
        /// Why it could not be written.
        reason: String,
    },

    /// A reading file could not be opened or read.
    #[error("{}: {}", path.display(), io_reason(source))]
    Io {
        /// The file.
        path: PathBuf,
        /// The operating system's error.
        #[source]
        source: std::io::Error,
    },
}

/// The operating system's reason in words, without the "(os error 2)" that
/// means nothing to a user.
pub(crate) fn io_reason(e: &std::io::Error) -> String {
    use std::io::ErrorKind::*;
    match e.kind() {
        NotFound => "no such file or directory".into(),
        IsADirectory => "is a directory, not a file".into(),
        NotADirectory => "a part of the path is not a directory".into(),
        PermissionDenied => "permission denied".into(),
        _ => {
            let s = e.to_string();
            match s.rfind(" (os error ") {
                Some(at) if s.ends_with(')') => s[..at].to_string(),
                _ => s,
            }
        }
    }
}

fn location(path: &std::path::Path, line: usize) -> String {
    if line == 0 {
        path.display().to_string()
    } else {
        format!("{}:{}", path.display(), line)
    }
}

fn reason_with_field(field: &str, reason: &str) -> String {
    // Whatever a reader quoted from the file, a control byte is never
    // printed raw (it could move the cursor or clear the terminal).
    let reason = escape_controls(reason);
    if field.is_empty() {
        reason
    } else {
        format!("field `{}`: {reason}", escape_controls(field))
    }
}

fn escape_controls(s: &str) -> String {
    if !s.chars().any(char::is_control) {
        return s.to_string();
    }
    s.chars()
        .flat_map(|c| {
            let e: Vec<char> = if c.is_control() {
                c.escape_debug().collect()
            } else {
                vec![c]
            };
            e
        })
        .collect()
}

impl Error {
    /// An [`Error::Input`] about `path`, `line` (0: the whole file) and `field`.
    pub fn input(
        path: impl Into<PathBuf>,
        line: usize,
        field: impl Into<String>,
        reason: impl Into<String>,
    ) -> Self {
        Error::Input {
            path: path.into(),
            line,
            field: field.into(),
            reason: reason.into(),
        }
    }

    /// An [`Error::Io`] reading `path`.
    pub fn io(path: impl Into<PathBuf>, source: std::io::Error) -> Self {
        Error::Io {
            path: path.into(),
            source,
        }
    }

    /// An [`Error::Write`] for `path`.
    pub fn write(path: impl Into<PathBuf>, reason: impl std::fmt::Display) -> Self {
        Error::Write {
            path: path.into(),
            reason: reason.to_string(),
        }
    }

    /// True when the error is the user's input (exit status 2 in the CLI);
    /// a failed write or a GPU fault is not (exit status 1).
    pub fn is_user_input(&self) -> bool {
        matches!(
            self,
            Error::Config { .. } | Error::Input { .. } | Error::Invalid { .. } | Error::Io { .. }
        )
    }
}

/// occmap's result type.
pub type Result<T> = std::result::Result<T, Error>;

/// A number for a message: as written when short, in exponent form when
/// `{}` would print hundreds of digits (1e200 is "1e200", not 201 digits).
pub fn num(v: f64) -> String {
    let a = v.abs();
    if a != 0.0 && a.is_finite() && !(1e-6..1e9).contains(&a) {
        format!("{v:e}")
    } else {
        v.to_string()
    }
}

/// A token from an input file, quoted for a message: control bytes and
/// other invisible characters escaped (`\u{1b}`, never raw), and cut after
/// 40 characters.
pub fn shown(token: &str) -> String {
    const MAX: usize = 40;
    let mut out: String = token
        .chars()
        .take(MAX)
        .flat_map(char::escape_debug)
        .collect();
    if token.chars().count() > MAX {
        out.push('…');
    }
    format!("`{out}`")
}
