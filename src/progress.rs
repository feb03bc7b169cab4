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

const MAPPING: &str = "mapping [{bar:30}] {human_pos}/{human_len} scans, {msg}, ETA {eta}";
const COUNTING: &str = "{spinner} mapping {human_pos} scans, {msg} ({elapsed})";
const READING: &str = "{spinner} {msg} ({elapsed})";

fn set_template(pb: &ProgressBar, template: &str) {
    if let Ok(style) = ProgressStyle::with_template(template) {
        pb.set_style(style.progress_chars("=> "));
    }
}

/// The mapping bar: scans mapped out of `total` with the rate (the
/// message) and the ETA, or a spinner counting scans when the total is
/// unknown. A `Some(0)` total starts as [`reading`]; [`counted`] adds to it.
pub fn mapping(total: Option<u64>) -> ProgressBar {
    if !enabled() {
        return ProgressBar::hidden();
    }
    let pb = ProgressBar::with_draw_target(total, ProgressDrawTarget::stderr());
    set_template(
        &pb,
        match total {
            Some(0) => READING,
            Some(_) => MAPPING,
            None => COUNTING,
        },
    );
    pb.set_message("measuring the rate");
    pb.enable_steady_tick(Duration::from_millis(200));
    pb
}

/// The bar shows that an input is being read (a spinner: no scans to count yet).
pub fn reading(pb: &ProgressBar, what: &str) {
    set_template(pb, READING);
    pb.set_message(format!("reading {what}"));
}

/// `n` more scans to map: back to the bar, its ETA measured from now (the
/// time spent reading says nothing about the mapping rate).
pub fn counted(pb: &ProgressBar, n: u64) {
    pb.inc_length(n);
    set_template(pb, MAPPING);
    pb.set_message("measuring the rate");
    pb.reset_eta();
}

/// A bar for a write of `total` steps that appears only once the write has
/// taken a second, so short writes print nothing.
pub struct Delayed {
    bar: ProgressBar,
    start: std::time::Instant,
    shown: bool,
}

impl Delayed {
    /// A hidden bar for writing `total` steps of `what`.
    pub fn new(total: u64, what: &str) -> Self {
        let bar = ProgressBar::hidden();
        bar.set_length(total);
        set_template(&bar, "writing {msg} [{bar:30}] {percent}%, ETA {eta}");
        bar.set_message(what.to_string());
        Delayed {
            bar,
            start: std::time::Instant::now(),
            shown: false,
        }
    }

    /// One more step done.
    pub fn inc(&mut self) {
        self.bar.inc(1);
        if !self.shown && self.start.elapsed() > Duration::from_secs(1) {
            self.shown = true;
            if enabled() {
                self.bar.set_draw_target(ProgressDrawTarget::stderr());
            }
        }
    }
}

impl Drop for Delayed {
    fn drop(&mut self) {
        self.bar.finish_and_clear();
    }
}
