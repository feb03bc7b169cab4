//! occmap::teaching::prob against the course's hand-worked numbers.

use occmap::teaching::prob::*;
use rand::rngs::StdRng;
use rand::{RngExt, SeedableRng};

fn close(a: f64, b: f64, tol: f64) {
    assert!((a - b).abs() <= tol, "{a} vs {b} (tolerance {tol})");
}

#[test]
fn erf_and_cdf_reference_values() {
    // Tabulated values (Abramowitz-Stegun table 7.1, and Phi tables).
    close(erf(0.5), 0.520_499_877_8, 1e-10);
    close(erf(1.0), 0.842_700_792_9, 1e-10);
    close(erf(-2.0), -0.995_322_265_0, 1e-10);
    close(std_normal_cdf(0.0), 0.5, 1e-15);
    close(std_normal_cdf(1.0), 0.841_344_746_1, 1e-10);
    close(std_normal_cdf(1.96), 0.975_002_104_9, 1e-10);
    // The lower tail keeps relative accuracy.
    let tail = std_normal_cdf(-8.0);
    assert!((tail / 6.220_960_574_3e-16 - 1.0).abs() < 1e-8, "{tail}");
    close(normal_pdf(0.0, 0.0, 1.0), 0.398_942_280_4, 1e-10);
    close(normal_pdf(3.0, 1.0, 2.0), 0.120_985_362_3, 1e-10);
    close(normal_interval(-1.0, 1.0, 0.0, 1.0), 0.682_689_492_1, 1e-10);
    // Narrow interval far in the upper tail is not lost to cancellation.
    let far = normal_interval(10.0, 10.1, 0.0, 1.0);
    assert!((far / 4.857_743_55e-24 - 1.0).abs() < 1e-6, "{far}");
}

#[test]
fn two_fast_foods_run_out_of_oil() {
    let a = Normal::new(10.0, 2.0).unwrap();
    let b = Normal::new(7.0, 1.5).unwrap();
    let total = a + b;
    close(total.mean, 17.0, 1e-12);
    close(total.sd, 2.5, 1e-12);
    close(total.z_score(20.0), 1.2, 1e-12);
    // P(use more than the 20 l in stock)
    close(total.sf(20.0), 0.115, 5e-4);
    close(1.0 - total.cdf(20.0), 0.1151, 1e-4);
}

#[test]
fn second_parcel_arrives_first() {
    let first = Normal::new(7.0, 2.0).unwrap();
    let second = Normal::new(12.0, 4.0).unwrap();
    // The second arrives first when second - first < 0.
    let d = second - first;
    close(d.mean, 5.0, 1e-12);
    close(d.sd, 4.47, 5e-3);
    close(d.z_score(0.0), -1.12, 5e-3);
    close(d.cdf(0.0), 0.132, 1e-3);
}

#[test]
fn fusion_of_two_readings() {
    let v = fuse_with_variances(5.0, 0.5, 5.5, 0.7);
    close(v.mean, 5.208, 5e-4);
    close(v.sd, 0.540, 5e-4);
    let s = fuse_with_sds(5.0, 0.5, 5.5, 0.7);
    close(s.mean, 5.17, 5e-3);
    close(s.sd, 0.41, 5e-3);
    let e = fuse_with_sds(5.0, 0.8, 11.0, 0.8);
    close(e.mean, 8.0, 1e-12);
    close(e.sd, 0.566, 1e-3); // the course rounds 0.8/sqrt(2) down to 0.56
                              // The method on Normal agrees with the free functions.
    let f = Normal::new(5.0, 0.5)
        .unwrap()
        .fuse(&Normal::new(5.5, 0.7).unwrap());
    close(f.mean, s.mean, 1e-12);
    close(f.sd, s.sd, 1e-12);
    let g = Normal::from_variance(5.0, 0.5).unwrap();
    close(g.sd, 0.5f64.sqrt(), 1e-15);
}

#[test]
fn normal_rejects_bad_parameters() {
    assert!(Normal::new(0.0, 0.0).is_err());
    assert!(Normal::new(0.0, -1.0).is_err());
    assert!(Normal::new(f64::NAN, 1.0).is_err());
    assert!(Normal::new(0.0, f64::INFINITY).is_err());
}

#[test]
fn bayes_rule() {
    close(posterior(0.6, 0.6, 0.2), 0.818, 5e-4);
    // Evidence impossible under both hypotheses: the prior stands.
    close(posterior(0.3, 0.0, 0.0), 0.3, 0.0);
}

#[test]
fn one_d_cell_update() {
    let p1 = update_cell(0.5, 0.3, 0.7);
    close(p1, 0.3, 1e-12);
    let p2 = update_cell(p1, 0.3, 0.7);
    close(p2, 0.155, 5e-4);
}

#[test]
fn log_odds_round_trip() {
    for p in [1e-6, 0.1, 0.3, 0.5, 0.7, 0.999] {
        close(from_log_odds(log_odds(p)), p, 1e-12);
    }
    close(log_odds(0.5), 0.0, 0.0);
}

#[test]
fn log_odds_update_equals_direct_ratio_form() {
    let mut rng = StdRng::seed_from_u64(7);
    for _ in 0..10_000 {
        let p0 = rng.random_range(0.01..0.99);
        let steps = rng.random_range(1..20);
        let mut l = log_odds(p0);
        let mut p = p0;
        for _ in 0..steps {
            let p_z = rng.random_range(0.05..0.95);
            l = update_log_odds(l, p_z, p0);
            p = direct_ratio_update(p, p_z, p0);
            close(from_log_odds(l), p, 1e-6);
        }
    }
}

#[test]
fn log_odds_update_equals_bayes_rule_on_likelihoods() {
    // With a uniform prior p0 = 0.5 and P(z|m^E) = 1 - P(z|m^O), the inverse
    // model P(m^O|z) equals P(z|m^O), and all three forms agree.
    let mut rng = StdRng::seed_from_u64(8);
    for _ in 0..1000 {
        let mut p = 0.5;
        let mut l = 0.0;
        for _ in 0..10 {
            let q = rng.random_range(0.05..0.95);
            p = update_cell(p, q, 1.0 - q);
            l = update_log_odds(l, q, 0.5);
        }
        close(from_log_odds(l), p, 1e-9);
    }
}
