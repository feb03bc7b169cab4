//! Inputs that can be read only once: `-` (standard input), pipes, FIFOs,
//! character devices and sockets. Each is opened once for the whole run;
//! the first bytes (decompressed, when it is bzip2) are kept, so that telling
//! its format and its map's dimensions can look at them as often as they
//! need, and are then replayed ahead of the rest to the one reader that
//! reads it through. A stream that ends within the kept bytes can be read
//! through any number of times.

use crate::error::{Error, Result};
use std::collections::HashMap;
use std::io::{BufRead, BufReader, Cursor, Read};
use std::path::{Path, PathBuf};
use std::sync::{Mutex, OnceLock};

/// The path that names standard input.
pub const STDIN: &str = "-";

/// True for a path whose bytes can be read only once.
pub fn is_stream(path: &Path) -> bool {
    if path.as_os_str() == STDIN {
        return true;
    }
    #[cfg(unix)]
    {
        use std::os::unix::fs::FileTypeExt;
        std::fs::metadata(path).is_ok_and(|m| {
            let t = m.file_type();
            t.is_fifo() || t.is_char_device() || t.is_socket()
        })
    }
    #[cfg(not(unix))]
    false
}

type Reader = Box<dyn BufRead + Send>;

/// One stream: the bytes kept from its start, and the reader of the rest
/// (None once a reader took it, or once it ended within `head`).
struct Stream {
    head: Vec<u8>,
    rest: Option<Reader>,
    /// The stream ended (or failed: the error, as kind and text) within `head`.
    ended: bool,
    failed: Option<(std::io::ErrorKind, String)>,
}

fn streams() -> &'static Mutex<HashMap<PathBuf, Stream>> {
    static S: OnceLock<Mutex<HashMap<PathBuf, Stream>>> = OnceLock::new();
    S.get_or_init(Default::default)
}

fn already_read(path: &Path) -> Error {
    Error::input(
        path,
        0,
        "",
        "this pipe was already read: a pipe (or `-`) can be read only once, so name it once",
    )
}

/// Runs `f` on the stream of `path`, opened (through `decode`) on first use.
fn with_stream<T>(
    path: &Path,
    decode: fn(&Path, Box<dyn Read + Send>) -> Result<Reader>,
    f: impl FnOnce(&mut Stream) -> Result<T>,
) -> Result<T> {
    let mut all = streams().lock().unwrap_or_else(|p| p.into_inner());
    if !all.contains_key(path) {
        let raw: Box<dyn Read + Send> = if path.as_os_str() == STDIN {
            Box::new(std::io::stdin())
        } else {
            Box::new(std::fs::File::open(path).map_err(|e| Error::io(path, e))?)
        };
        let s = Stream {
            head: Vec::new(),
            rest: Some(decode(path, raw)?),
            ended: false,
            failed: None,
        };
        all.insert(path.to_path_buf(), s);
    }
    f(all.get_mut(path).expect("inserted above"))
}

impl Stream {
    /// Reads on until `head` holds `n` bytes or the stream ends (or fails).
    fn fill(&mut self, path: &Path, n: usize) -> Result<()> {
        let Some(r) = self.rest.as_mut() else {
            return if self.ended {
                Ok(())
            } else {
                Err(already_read(path))
            };
        };
        while self.head.len() < n {
            let mut chunk = vec![0u8; (n - self.head.len()).min(1 << 16)];
            match r.read(&mut chunk) {
                Ok(0) => {
                    self.ended = true;
                    self.rest = None;
                    break;
                }
                Ok(k) => self.head.extend_from_slice(&chunk[..k]),
                Err(e) if e.kind() == std::io::ErrorKind::Interrupted => {}
                Err(e) => {
                    self.failed = Some((e.kind(), e.to_string()));
                    self.ended = true;
                    self.rest = None;
                    break;
                }
            }
        }
        Ok(())
    }
}

/// Up to `n` of the stream's first bytes, read on first use and kept.
/// A stream that fails before giving any byte is an error.
pub(super) fn prefix(
    path: &Path,
    n: usize,
    decode: fn(&Path, Box<dyn Read + Send>) -> Result<Reader>,
) -> Result<std::result::Result<Vec<u8>, std::io::Error>> {
    with_stream(path, decode, |s| {
        s.fill(path, n)?;
        let head = s.head[..s.head.len().min(n)].to_vec();
        match (&s.failed, head.is_empty()) {
            (Some((kind, msg)), true) => Ok(Err(std::io::Error::new(*kind, msg.clone()))),
            _ => Ok(Ok(head)),
        }
    })
}

/// A reader of the whole stream: its kept bytes, then the rest. Only one
/// reader can be had of a stream longer than what was kept.
pub(super) fn open(
    path: &Path,
    decode: fn(&Path, Box<dyn Read + Send>) -> Result<Reader>,
) -> Result<Reader> {
    with_stream(path, decode, |s| {
        let failed = s
            .failed
            .clone()
            .map(|(kind, msg)| std::io::Error::new(kind, msg));
        let tail: Box<dyn Read + Send> = match (s.rest.take(), failed) {
            (Some(rest), _) => Box::new(rest),
            (None, Some(e)) => Box::new(Failing(Some(e))),
            (None, None) if s.ended => Box::new(std::io::empty()),
            (None, None) => return Err(already_read(path)),
        };
        // A stream that ended within the kept bytes is kept whole, for the
        // next reader; another's kept bytes go to this one.
        let head = if s.ended {
            s.head.clone()
        } else {
            std::mem::take(&mut s.head)
        };
        Ok(Box::new(BufReader::new(Cursor::new(head).chain(tail))) as Reader)
    })
}

/// A reader that fails once with the error the stream failed with.
struct Failing(Option<std::io::Error>);

impl Read for Failing {
    fn read(&mut self, _: &mut [u8]) -> std::io::Result<usize> {
        match self.0.take() {
            Some(e) => Err(e),
            None => Ok(0),
        }
    }
}
