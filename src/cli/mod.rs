//! Subcommands. Exit status: 0 success, 1 a failure that is not the input's
//! fault (GPU error) or `compare --exact` finding differences, 2 bad input or
//! flags (as clap does for usage errors).

mod args;
mod commands;

use clap::Parser;

pub fn main() -> i32 {
    let cli = match args::Cli::try_parse() {
        Ok(c) => c,
        Err(e) => {
            let code = if e.use_stderr() { 2 } else { 0 };
            let _ = e.print();
            return code;
        }
    };
    match commands::run(cli) {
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
