//! Numbers as occmap writes them for people and scripts alike: thousands
//! separators, counts with their noun, decimals rounded away from float
//! noise.

/// 1234567 -> "1,234,567".
pub fn s_int(v: u64) -> String {
    let s = v.to_string();
    let mut out = String::new();
    for (i, c) in s.chars().enumerate() {
        if i > 0 && (s.len() - i).is_multiple_of(3) {
            out.push(',');
        }
        out.push(c);
    }
    out
}

/// "1 scan", "2 scans", "1,234 cells": a count with its noun.
pub fn count(n: u64, noun: &str) -> String {
    if n == 1 {
        format!("1 {noun}")
    } else {
        format!("{} {noun}s", s_int(n))
    }
}

/// `v` rounded to `digits` decimals, for output meant for people and
/// scripts alike: 50.050000000000004 -> 50.05, -19.900000000000002 -> -19.9.
pub fn round_to(v: f64, digits: i32) -> f64 {
    let f = 10f64.powi(digits);
    let r = (v * f).round() / f;
    if r == 0.0 {
        0.0
    } else {
        r
    }
}
