//! The `occmap` command line: a thin layer over the library.

// No function over 100 lines (clippy.toml).
#![warn(clippy::too_many_lines)]

mod cli;

fn main() {
    // Mesa's device-select layer prints a harmless XDG_RUNTIME_DIR error on
    // headless machines; it does nothing useful for compute. Set before any
    // thread exists.
    if std::env::var_os("NODEVICE_SELECT").is_none() {
        std::env::set_var("NODEVICE_SELECT", "1");
    }
    one_heap();
    std::process::exit(cli::main());
}

/// One malloc arena for every thread (glibc). With an arena per thread, what
/// the mapper's worker threads free (a scan's bitsets, parallel collects)
/// stays resident in their arenas, and `malloc_trim` cannot hand it back
/// before the map's layer is widened at the end of a run: peak RSS of the
/// lidar workload is 52 MiB with one arena, 59 with one per thread. The
/// workers do not allocate in their hot loops, so they do not contend.
fn one_heap() {
    #[cfg(all(target_os = "linux", target_env = "gnu"))]
    // SAFETY: mallopt only sets an allocator parameter; no thread exists yet.
    unsafe {
        libc::mallopt(libc::M_ARENA_MAX, 1);
    }
}
