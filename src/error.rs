//! One error type for the library. Every variant that comes from user input
//! names where the problem is (file, line, field) so the CLI can print it as is.

use std::path::PathBuf;

#[derive(Debug, thiserror::Error)]
pub enum Error {
    /// A configuration value is out of range or inconsistent.
    #[error("invalid {field}: {reason}")]
    Config { field: &'static str, reason: String },

    /// Bad input data: a file (or `<embedded>`), a 1-based line (0 = whole file),
    /// the field that is wrong, and why.
    #[error("{}: {}", location(path, *line), reason_with_field(field, reason))]
    Input {
        path: PathBuf,
        line: usize,
        field: String,
        reason: String,
    },

    /// Input that the library API received directly (not from a file).
    #[error("invalid {what}: {reason}")]
    Invalid { what: &'static str, reason: String },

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

    /// Host memory ran out; the message says how much was needed.
    #[error("out of memory: {0}")]
    OutOfMemory(String),

    #[error("{path}: {source}")]
    Io {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
}

fn location(path: &std::path::Path, line: usize) -> String {
    if line == 0 {
        path.display().to_string()
    } else {
        format!("{}:{}", path.display(), line)
    }
}

fn reason_with_field(field: &str, reason: &str) -> String {
    if field.is_empty() {
        reason.to_string()
    } else {
        format!("field `{field}`: {reason}")
    }
}

impl Error {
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

    pub fn io(path: impl Into<PathBuf>, source: std::io::Error) -> Self {
        Error::Io {
            path: path.into(),
            source,
        }
    }

    /// True when the error is the user's input (exit status 2 in the CLI).
    pub fn is_user_input(&self) -> bool {
        matches!(
            self,
            Error::Config { .. } | Error::Input { .. } | Error::Invalid { .. } | Error::Io { .. }
        )
    }
}

pub type Result<T> = std::result::Result<T, Error>;
