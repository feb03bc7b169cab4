//! `Mapper::set_cancel`: a cancelled insert returns `Error::Cancelled` and
//! leaves the mapper as it was before the call — the map's bytes, its open
//! batch (what later scans are batched with) and its counts — on the CPU
//! engine and the GPU, under per-scan and per-ray; a flag set while a large
//! insert runs (inside the CPU engine's walks) stops it the same way.

mod common;

use glam::DVec3;
use occmap::io::occ::encode_occ;
use occmap::{Backend, Dims, Error, MapConfig, Mapper, Policy, Ray, Scan};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::Instant;

/// `n` hits on a shell 1.5..6 m around `origin` (a fixed sequence).
fn shell(n: usize, seed: u64, origin: DVec3) -> Scan {
    let mut s = seed.wrapping_mul(0x9E37_79B9_7F4A_7C15) | 1;
    let mut next = || {
        s ^= s << 13;
        s ^= s >> 7;
        s ^= s << 17;
        (s >> 11) as f64 / (1u64 << 53) as f64
    };
    let rays = (0..n)
        .map(|_| {
            let (u, v, r) = (next(), next(), 1.5 + 4.5 * next());
            let (phi, z) = (std::f64::consts::TAU * u, 2.0 * v - 1.0);
            let q = (1.0 - z * z).sqrt();
            let d = DVec3::new(q * phi.cos(), q * phi.sin(), z);
            Ray::hit(origin, origin + d * r)
        })
        .collect();
    Scan { rays, dropped: 0 }
}

fn config(policy: Policy) -> MapConfig {
    MapConfig {
        dims: Dims::Three,
        policy,
        resolution: 0.1,
        max_range: 8.0,
        counts: true,
        ..MapConfig::default()
    }
}

fn mapper(config: &MapConfig, gpu: bool) -> Mapper {
    if gpu {
        Mapper::with_gpu(config.clone(), common::gpu()).unwrap()
    } else {
        Mapper::new(config.clone(), Backend::Cpu).unwrap()
    }
}

fn bytes(m: Mapper) -> Vec<u8> {
    encode_occ(&m.finish().unwrap().0)
}

#[test]
fn a_cancelled_insert_leaves_the_mapper_as_it_was() {
    let o = DVec3::new(0.3, -0.2, 0.1);
    let before: Vec<Scan> = (0..3).map(|s| shell(4000, s, o)).collect();
    let after: Vec<Scan> = (3..5).map(|s| shell(4000, s, o)).collect();
    // Larger than one per-ray batch, and a small one.
    let stopped = [shell(300_000, 9, o), shell(2000, 10, o)];
    for gpu in [false, true] {
        for policy in [Policy::PerScan, Policy::PerRay] {
            let what = format!("{policy:?} on the {}", if gpu { "GPU" } else { "CPU" });
            let c = config(policy);
            let mut plain = mapper(&c, gpu);
            plain.insert_scans(&before).unwrap();
            plain.insert_scans(&after).unwrap();
            let plain_stats = plain.stats().clone();

            let mut m = mapper(&c, gpu);
            let flag = Arc::new(AtomicBool::new(false));
            m.set_cancel(Some(flag.clone()));
            m.insert_scans(&before).unwrap();
            let stats = m.stats().clone();
            flag.store(true, Ordering::SeqCst);
            for s in &stopped {
                match m.insert_scan(s) {
                    Err(Error::Cancelled(why)) => {
                        assert!(why.contains("as it was"), "{what}: {why}")
                    }
                    other => panic!("{what}: a set flag gave {other:?}"),
                }
                assert_eq!(m.stats(), &stats, "{what}");
            }
            flag.store(false, Ordering::SeqCst);
            m.insert_scans(&after).unwrap();
            assert_eq!(m.stats(), &plain_stats, "{what}");
            // The open batch was put back too: the later scans are batched
            // as in the run that never saw the cancelled inserts.
            assert!(bytes(m) == bytes(plain), "{what}: the maps differ");
        }
    }
}

#[test]
fn a_flag_set_during_a_large_insert_stops_it_whole_or_not_at_all() {
    // One scan of 1.5 M rays: most of its time is the CPU engine's walks.
    // The flag is set at several moments of the insert; each insert either
    // ends before it sees the flag (its scan in the map) or stops with the
    // map as before, bit for bit.
    let o = DVec3::new(0.05, 0.05, 0.05);
    let first = shell(20_000, 1, o);
    let big = shell(1_500_000, 2, o);
    let c = config(Policy::PerScan);
    let map_of = |scans: &[&Scan]| {
        let mut m = mapper(&c, false);
        scans.iter().for_each(|s| m.insert_scan(s).unwrap());
        m.snapshot().unwrap()
    };
    let without = encode_occ(&map_of(&[&first]));
    let with = encode_occ(&map_of(&[&first, &big]));
    let t = Instant::now();
    map_of(&[&big]);
    let full = t.elapsed();
    let mut cancelled = 0;
    for k in 0..6 {
        let mut m = mapper(&c, false);
        m.insert_scan(&first).unwrap();
        m.snapshot().unwrap();
        let flag = Arc::new(AtomicBool::new(false));
        m.set_cancel(Some(flag.clone()));
        let at = full.mul_f64(k as f64 / 6.0);
        let setter = {
            let flag = flag.clone();
            std::thread::spawn(move || {
                std::thread::sleep(at);
                flag.store(true, Ordering::SeqCst);
            })
        };
        let result = m.insert_scan(&big);
        setter.join().unwrap();
        m.set_cancel(None);
        let now = encode_occ(&m.snapshot().unwrap());
        match result {
            Ok(()) => assert!(now == with, "flag at {at:?}: an insert that ended differs"),
            Err(Error::Cancelled(_)) => {
                cancelled += 1;
                assert!(
                    now == without,
                    "flag at {at:?}: a stopped insert changed the map"
                );
            }
            Err(e) => panic!("{e}"),
        }
    }
    assert!(cancelled > 0, "no insert was stopped ({full:?} an insert)");
    // A flag that is never set changes nothing.
    let mut m = mapper(&c, false);
    m.set_cancel(Some(Arc::new(AtomicBool::new(false))));
    m.insert_scan(&first).unwrap();
    m.insert_scan(&big).unwrap();
    assert!(encode_occ(&m.snapshot().unwrap()) == with);
}
