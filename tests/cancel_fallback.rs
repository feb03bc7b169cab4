//! `--backend auto`'s way back to the CPU keeps the cancel flag: the CPU
//! engine that takes over from a GPU that met its limits on the first
//! batch stops within its walks, as the CPU backend's does. (Its own test
//! binary: it sets `OCCMAP_GPU_FAULT` for the whole process.)

use glam::DVec3;
use occmap::{Backend, Dims, Error, MapConfig, Mapper, Policy, Ray, Scan};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::{Duration, Instant};

/// `n` hits on a shell 1.5..6 m around the origin (a fixed sequence).
fn shell(n: usize) -> Scan {
    let mut s = 0x9E37_79B9_7F4A_7C15u64;
    let mut next = || {
        s ^= s << 13;
        s ^= s >> 7;
        s ^= s << 17;
        (s >> 11) as f64 / (1u64 << 53) as f64
    };
    let o = DVec3::new(0.05, 0.05, 0.05);
    let rays = (0..n)
        .map(|_| {
            let (u, v, r) = (next(), next(), 1.5 + 4.5 * next());
            let (phi, z) = (std::f64::consts::TAU * u, 2.0 * v - 1.0);
            let q = (1.0 - z * z).sqrt();
            Ray::hit(o, o + DVec3::new(q * phi.cos(), q * phi.sin(), z) * r)
        })
        .collect();
    Scan { rays, dropped: 0 }
}

#[test]
fn the_cpu_engine_auto_falls_back_to_stops_on_the_cancel_flag() {
    // A GPU whose buffers hold 256 bytes: the first batch meets its limit
    // and the CPU runs it again.
    std::env::set_var(occmap::engine::FAULT_VAR, "oom");
    let config = MapConfig {
        dims: Dims::Three,
        policy: Policy::PerScan,
        resolution: 0.1,
        max_range: 8.0,
        ..MapConfig::default()
    };
    let big = shell(1_500_000);
    let auto = || Mapper::new(config.clone(), Backend::Auto).unwrap();
    let mut m = auto();
    let t = Instant::now();
    m.insert_scan(&big).unwrap();
    let full = t.elapsed();
    assert!(m.stats().rays > 0);
    // The flag is set while the CPU engine walks (most of the insert). An
    // engine that never got the flag would finish the walks, long after.
    let mut cancelled = 0;
    for frac in [0.4, 0.55, 0.7] {
        let mut m = auto();
        let flag = Arc::new(AtomicBool::new(false));
        m.set_cancel(Some(flag.clone()));
        let setter = std::thread::spawn(move || {
            std::thread::sleep(full.mul_f64(frac));
            flag.store(true, Ordering::SeqCst);
            Instant::now()
        });
        let result = m.insert_scan(&big);
        let done = Instant::now();
        let set_at = setter.join().unwrap();
        let late = done.saturating_duration_since(set_at);
        match result {
            Err(Error::Cancelled(_)) => {
                cancelled += 1;
                m.set_cancel(None);
                assert_eq!(m.snapshot().unwrap().summary().known_cells, 0);
            }
            Ok(()) => assert!(
                late <= full.mul_f64(0.25) + Duration::from_millis(50),
                "flag at {frac} of {full:?}: the insert ended {late:?} after it"
            ),
            Err(e) => panic!("{e}"),
        }
    }
    assert!(cancelled > 0, "no insert was stopped ({full:?} an insert)");
}
