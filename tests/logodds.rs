//! Hand-checked log-odds: the binary Bayes filter as OctoMap defines it, on
//! both backends.

mod common;

use glam::DVec3;
use occmap::engine::fixed::{logit, probability, sigmoid};
use occmap::{Backend, Map, MapConfig, Mapper, Policy, Ray, Scan};

const RES: f64 = 0.1;

fn both(config: MapConfig, scans: &[Scan], f: impl Fn(&Map)) {
    for gpu in [false, true] {
        f(&common::build(&config, scans, gpu));
    }
}

fn o() -> DVec3 {
    DVec3::new(0.05, 0.05, 0.0)
}

/// A hit at cell x = 10 seen from cell 0 along +x.
fn hit_scan() -> Scan {
    Scan {
        rays: vec![Ray::hit(o(), DVec3::new(1.05, 0.05, 0.0))],
        dropped: 0,
    }
}

/// A beam through cell 10 ending in a hit at cell 20.
fn pass_scan() -> Scan {
    Scan {
        rays: vec![Ray::hit(o(), DVec3::new(2.05, 0.05, 0.0))],
        dropped: 0,
    }
}

fn cfg() -> MapConfig {
    MapConfig {
        resolution: RES,
        ..MapConfig::default()
    }
}

#[test]
fn one_hit_from_the_prior_reads_p_hit() {
    both(cfg(), &[hit_scan()], |m| {
        let p = m.probability([10, 0, 0]).unwrap();
        assert!((p - 0.7).abs() < 1e-3, "p = {p}");
        // cells before the hit were passed once: p_miss
        let q = m.probability([5, 0, 0]).unwrap();
        assert!((q - 0.4).abs() < 1e-3, "q = {q}");
        assert_eq!(m.get([11, 0, 0]), None, "beyond the hit stays unknown");
    });
}

#[test]
fn hit_then_miss_follows_bayes() {
    both(cfg(), &[hit_scan(), pass_scan()], |m| {
        let f = m.config.fixed();
        assert_eq!(m.get([10, 0, 0]), Some(f.l_hit + f.l_miss));
        // Bayes in probability form: p' = p*p_z / (p*p_z + (1-p)(1-p_z)).
        let bayes = 0.7 * 0.4 / (0.7 * 0.4 + 0.3 * 0.6);
        let p = m.probability([10, 0, 0]).unwrap();
        assert!((p - bayes).abs() < 1e-3, "{p} vs {bayes}");
    });
}

#[test]
fn clamping_holds_both_ways() {
    let hits: Vec<Scan> = (0..40).map(|_| hit_scan()).collect();
    both(cfg(), &hits, |m| {
        assert_eq!(m.get([10, 0, 0]), Some(m.config.fixed().l_max));
        assert!((m.probability([10, 0, 0]).unwrap() - 0.971).abs() < 1e-3);
        assert_eq!(m.get([3, 0, 0]), Some(m.config.fixed().l_min));
        assert!((m.probability([3, 0, 0]).unwrap() - 0.1192).abs() < 1e-3);
    });
    // Clamped at the top, one miss brings it straight down by l_miss (OctoMap clamps every update).
    let mut s = hits.clone();
    s.push(pass_scan());
    both(cfg(), &s, |m| {
        let f = m.config.fixed();
        assert_eq!(m.get([10, 0, 0]), Some(f.l_max + f.l_miss));
    });
}

#[test]
fn per_scan_updates_a_cell_once_and_a_hit_wins() {
    // Two rays of one scan end in cell 10, a third passes through it.
    let scan = Scan {
        rays: vec![
            Ray::hit(o(), DVec3::new(1.05, 0.05, 0.0)),
            Ray::hit(o(), DVec3::new(1.07, 0.06, 0.0)),
            Ray::hit(o(), DVec3::new(2.05, 0.05, 0.0)),
        ],
        dropped: 0,
    };
    let scans = [scan];
    both(cfg(), &scans, |m| {
        let f = m.config.fixed();
        assert_eq!(m.get([10, 0, 0]), Some(f.l_hit), "per-scan: once, hit wins");
        assert_eq!(m.get([5, 0, 0]), Some(f.l_miss), "per-scan: free once");
    });
    let per_ray = MapConfig {
        policy: Policy::PerRay,
        ..cfg()
    };
    both(per_ray, &scans, |m| {
        let f = m.config.fixed();
        assert_eq!(
            m.get([10, 0, 0]),
            Some(2 * f.l_hit + f.l_miss),
            "per-ray: every ray counts"
        );
        assert_eq!(m.get([5, 0, 0]), Some((3 * f.l_miss).max(f.l_min)));
    });
}

#[test]
fn miss_rays_clear_but_do_not_mark_their_end() {
    let scan = Scan {
        rays: vec![Ray::miss(o(), DVec3::new(1.05, 0.05, 0.0))],
        dropped: 0,
    };
    both(cfg(), &[scan], |m| {
        assert_eq!(m.get([10, 0, 0]), None);
        assert_eq!(m.get([9, 0, 0]), Some(m.config.fixed().l_miss));
    });
}

#[test]
fn rays_past_max_range_are_cut_and_only_clear() {
    let c = MapConfig {
        max_range: 1.0,
        ..cfg()
    };
    let scan = Scan {
        rays: vec![Ray::hit(o(), DVec3::new(3.05, 0.05, 0.0))],
        dropped: 0,
    };
    both(c, &[scan], |m| {
        assert_eq!(m.get([30, 0, 0]), None, "the far hit is not marked");
        assert_eq!(m.get([10, 0, 0]), None, "the cut end cell is not marked");
        assert_eq!(m.get([9, 0, 0]), Some(m.config.fixed().l_miss));
    });
}

#[test]
fn short_rays_are_dropped_and_counted() {
    let c = MapConfig {
        min_range: 0.5,
        ..cfg()
    };
    let scan = Scan {
        rays: vec![
            Ray::hit(o(), DVec3::new(0.25, 0.05, 0.0)),
            Ray::hit(o(), DVec3::new(1.05, 0.05, 0.0)),
        ],
        dropped: 3,
    };
    let mut m = Mapper::new(c, Backend::Cpu).unwrap();
    m.insert_scan(&scan).unwrap();
    let (map, stats) = m.finish().unwrap();
    assert_eq!(stats.dropped, 4);
    assert_eq!(stats.rays, 1);
    assert_eq!(
        map.get([2, 0, 0]),
        Some(map.config.fixed().l_miss),
        "the long ray still clears it"
    );
}

#[test]
fn fixed_point_matches_the_float_filter() {
    let c = cfg();
    let f = c.fixed();
    // A long random-ish sequence, with clamping, in fixed point and in f64.
    let mut l_fixed = 0i32;
    let mut l = 0f64;
    let (lmin, lmax) = (logit(c.clamp_min), logit(c.clamp_max));
    for i in 0..200 {
        let hit = (i * 7 + 3) % 5 < 2;
        l_fixed = (l_fixed + if hit { f.l_hit } else { f.l_miss }).clamp(f.l_min, f.l_max);
        l = (l + if hit { logit(c.p_hit) } else { logit(c.p_miss) }).clamp(lmin, lmax);
        assert!((probability(l_fixed) - sigmoid(l)).abs() < 5e-3, "step {i}");
    }
}
