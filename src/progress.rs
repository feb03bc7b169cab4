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

/// Scans mapped out of `total` (which may grow as inputs are read, see
/// `ProgressBar::inc_length`), with the rate (the message) and the ETA; a
/// spinner when the total is unknown.
pub fn mapping(total: Option<u64>) -> ProgressBar {
    let pb = match total {
        Some(_) => bar(
            total,
            "mapping [{bar:30}] {human_pos}/{human_len} scans, {msg}, ETA {eta}",
        ),
        None => bar(None, "{spinner} mapping {human_pos} scans, {msg} ({elapsed})"),
    };
    pb.set_message("measuring the rate");
    pb
}
