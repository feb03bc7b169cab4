//! Subcommands. Exit status: 0 success, 1 a failure that is not the input's
//! fault (GPU error) or `compare --exact` finding differences, 2 bad input or
//! flags (as clap does for usage errors).

mod args;
mod bag;
mod bench;
mod choice;
mod compare;
mod export;
mod flags;
mod info;
mod map;
mod one_d;
mod output;
mod query;
mod render;
mod simulate;
mod tiles;
mod view;

use args::{Cli, Command};

use clap::Parser;

pub fn main() -> i32 {
    end_quietly_on_closed_pipe();
    let cli = match args::Cli::try_parse() {
        Ok(c) => c,
        Err(e) => {
            let code = if e.use_stderr() { 2 } else { 0 };
            let _ = e.print();
            return code;
        }
    };
    match run(cli) {
        Ok(code) => code,
        Err(e) => {
            eprintln!("occmap: error: {e}");
            if e.is_user_input() {
                2
            } else {
                1
            }
        }
    }
}

/// One subcommand, one file: each has its flags and its `run`.
fn run(cli: Cli) -> occmap::Result<i32> {
    occmap::limits::check_env()?;
    occmap::engine::check_fault_var()?;
    match cli.command {
        None => map::default_job(&cli.out_dir, &cli.map),
        Some(Command::Simulate(a)) => simulate::run(a),
        Some(Command::Map(a)) => map::run(a),
        Some(Command::Render(a)) => render::run(a),
        Some(Command::Info(a)) => info::run(a),
        Some(Command::Export(a)) => export::run(a),
        Some(Command::Compare(a)) => compare::run(a),
        Some(Command::Bench(a)) => bench::run(a),
        Some(Command::OneD(a)) => one_d::run(a),
        Some(Command::Query(a)) => query::run(a),
        Some(Command::View(a)) => view::run(a),
        Some(Command::Bag(a)) => bag::run(a),
        Some(Command::Merge(a)) => tiles::merge(a),
    }
}

/// `occmap info x.bt | head -1`: when the reader of stdout goes away, end
/// at once and quietly, as other command-line tools do, instead of
/// panicking in `println!`. Rust ignores SIGPIPE by default; this restores
/// the default action (end the process) for it.
fn end_quietly_on_closed_pipe() {
    #[cfg(unix)]
    // SAFETY: setting a signal's disposition to SIG_DFL at start-up, before
    // any other thread exists, has no memory-safety preconditions.
    unsafe {
        libc::signal(libc::SIGPIPE, libc::SIG_DFL);
    }
}
