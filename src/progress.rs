//! Progress bars for long reads and mapping runs: drawn on stderr when it is
//! a terminal, hidden otherwise (pipes, CI logs, tests), so output that
//! scripts read never holds escape codes.

use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};
use std::io::IsTerminal;
use std::time::Duration;

/// True when progress bars are drawn.
pub fn enabled() -> bool {
    std::io::stderr().is_terminal() && std::env::var_os("OCCMAP_NO_PROGRESS").is_none()
}

fn bar(len: Option<u64>, template: &str) -> ProgressBar {
    if !enabled() {
        return ProgressBar::hidden();
    }
    let pb = match len {
        Some(n) => ProgressBar::with_draw_target(Some(n), ProgressDrawTarget::stderr()),
        None => ProgressBar::with_draw_target(None, ProgressDrawTarget::stderr()),
    };
    if let Ok(style) = ProgressStyle::with_template(template) {
        pb.set_style(style.progress_chars("=> "));
    }
    pb.enable_steady_tick(Duration::from_millis(200));
    pb
}

/// Scans mapped (out of `total` when known): position, rays/s (set as the
/// message) and, with a total, the ETA.
pub fn mapping(total: Option<u64>) -> ProgressBar {
    match total {
        Some(_) => bar(
            total,
            "mapping [{bar:30}] {pos}/{len} scans, {msg} rays/s, ETA {eta}",
        ),
        None => bar(
            None,
            "{spinner} mapping {pos} scans, {msg} rays/s ({elapsed})",
        ),
    }
}
