//! The `occmap` command line: a thin layer over the library.

mod cli;

fn main() {
    // Mesa's device-select layer prints a harmless XDG_RUNTIME_DIR error on
    // headless machines; it does nothing useful for compute. Set before any
    // thread exists.
    if std::env::var_os("NODEVICE_SELECT").is_none() {
        std::env::set_var("NODEVICE_SELECT", "1");
    }
    std::process::exit(cli::main());
}
