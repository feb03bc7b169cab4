//! Every shader parses and validates with naga, and every WGSL struct has the
//! layout of the #[repr(C)] Rust struct it mirrors.

use occmap::testing::contract::FixedRay;
use occmap::testing::contract::{stages, Params};
use std::mem::{offset_of, size_of};

fn module(src: &str) -> naga::Module {
    naga::front::wgsl::parse_str(src).unwrap_or_else(|e| panic!("{}", e.emit_to_string(src)))
}

#[test]
fn every_stage_parses_and_validates() {
    for (name, src) in stages() {
        let m = module(&src);
        naga::valid::Validator::new(
            naga::valid::ValidationFlags::all(),
            naga::valid::Capabilities::empty(),
        )
        .validate(&m)
        .unwrap_or_else(|e| panic!("{name}: {}", e.emit_to_string(&src)));
        assert!(
            m.entry_points.iter().any(|e| e.name == "main"),
            "{name} has no main"
        );
    }
}

/// (member name, offset) of a WGSL struct, and its size.
fn wgsl_layout(m: &naga::Module, name: &str) -> (Vec<(String, u32)>, u32) {
    for (_, ty) in m.types.iter() {
        if ty.name.as_deref() == Some(name) {
            if let naga::TypeInner::Struct { members, span } = &ty.inner {
                let fields = members
                    .iter()
                    .map(|mb| (mb.name.clone().unwrap_or_default(), mb.offset))
                    .collect();
                return (fields, *span);
            }
        }
    }
    panic!("struct {name} not found in WGSL");
}

fn check(name: &str, rust: &[(&str, usize)], rust_size: usize) {
    let src = &stages()[0].1;
    let m = module(src);
    let (fields, size) = wgsl_layout(&m, name);
    let wgsl: Vec<(String, u32)> = fields;
    let rust: Vec<(String, u32)> = rust
        .iter()
        .map(|(n, o)| (n.to_string(), *o as u32))
        .collect();
    assert_eq!(
        wgsl, rust,
        "{name}: member names/offsets differ between WGSL and Rust"
    );
    assert_eq!(size as usize, rust_size, "{name}: size differs");
}

#[test]
fn params_layout_matches() {
    check(
        "Params",
        &[
            ("n_rays", offset_of!(Params, n_rays)),
            ("batch", offset_of!(Params, batch)),
            ("table_mask", offset_of!(Params, table_mask)),
            ("policy", offset_of!(Params, policy)),
            ("log2_x", offset_of!(Params, log2_x)),
            ("log2_y", offset_of!(Params, log2_y)),
            ("log2_z", offset_of!(Params, log2_z)),
            ("n_scans", offset_of!(Params, n_scans)),
            ("l_hit", offset_of!(Params, l_hit)),
            ("l_miss", offset_of!(Params, l_miss)),
            ("l_min", offset_of!(Params, l_min)),
            ("l_max", offset_of!(Params, l_max)),
            ("max_slots", offset_of!(Params, max_slots)),
            ("mark_words", offset_of!(Params, mark_words)),
            ("model", offset_of!(Params, model)),
            ("table_len", offset_of!(Params, table_len)),
            ("counts", offset_of!(Params, counts)),
            ("group_first", offset_of!(Params, group_first)),
            ("group_bricks", offset_of!(Params, group_bricks)),
            ("page_first", offset_of!(Params, page_first)),
            ("page_slots", offset_of!(Params, page_slots)),
            ("mark_bits", offset_of!(Params, mark_bits)),
            ("_pad1", offset_of!(Params, _pad1)),
            ("_pad2", offset_of!(Params, _pad2)),
        ],
        size_of::<Params>(),
    );
}

#[test]
fn ray_layout_matches() {
    check(
        "Ray",
        &[
            ("origin", offset_of!(FixedRay, origin)),
            ("flags", offset_of!(FixedRay, flags)),
            ("end", offset_of!(FixedRay, end)),
            ("scan", offset_of!(FixedRay, scan)),
            ("hit_step", offset_of!(FixedRay, hit_step)),
            ("step_len", offset_of!(FixedRay, step_len)),
            ("weight", offset_of!(FixedRay, weight)),
            ("fan", offset_of!(FixedRay, fan)),
        ],
        size_of::<FixedRay>(),
    );
}

/// The constants both sides hard-code agree.
#[test]
fn shared_constants_match() {
    let src = &stages()[0].1;
    let m = module(src);
    let consts: std::collections::HashMap<String, naga::Handle<naga::Expression>> = m
        .constants
        .iter()
        .filter_map(|(_, c)| c.name.clone().map(|n| (n, c.init)))
        .collect();
    let value = |name: &str| -> i64 {
        let h = consts[name];
        match m.global_expressions[h] {
            naga::Expression::Literal(naga::Literal::U32(v)) => v as i64,
            naga::Expression::Literal(naga::Literal::I32(v)) => v as i64,
            ref e => panic!("{name}: not a literal after const evaluation: {e:?}"),
        }
    };
    assert_eq!(
        value("POLICY_PER_SCAN"),
        occmap::testing::contract::POLICY_PER_SCAN as i64
    );
    assert_eq!(
        value("POLICY_PER_RAY"),
        occmap::testing::contract::POLICY_PER_RAY as i64
    );
    assert_eq!(value("EMPTY"), occmap::testing::contract::EMPTY as i64);
    assert_eq!(value("UNKNOWN"), occmap::engine::fixed::UNKNOWN as i64);
    assert_eq!(
        value("WORKGROUP"),
        occmap::testing::contract::WORKGROUP as i64
    );
    assert_eq!(
        value("FLAG_HIT"),
        occmap::testing::contract::FLAG_HIT as i64
    );
    assert_eq!(
        value("MODEL_CONSTANT"),
        occmap::testing::contract::MODEL_CONSTANT as i64
    );
    assert_eq!(
        value("MODEL_GAUSSIAN"),
        occmap::testing::contract::MODEL_GAUSSIAN as i64
    );
    assert_eq!(
        value("WEIGHT_ONE"),
        occmap::testing::contract::WEIGHT_ONE as i64
    );
    assert_eq!(
        value("TABLE_SHIFT"),
        occmap::testing::contract::TABLE_SHIFT as i64
    );
    assert_eq!(
        value("WEIGHT_SHIFT"),
        occmap::testing::contract::WEIGHT_SHIFT as i64
    );
    assert_eq!(
        value("FAN_SHIFT"),
        occmap::testing::contract::FAN_SHIFT as i64
    );
    assert_eq!(value("FRAC_BITS"), occmap::engine::fixed::FRAC_BITS as i64);
    assert_eq!(
        value("ENTRY_WORDS"),
        occmap::testing::contract::ENTRY_WORDS as i64
    );
    assert_eq!(
        value("KEY_BIAS"),
        occmap::testing::contract::KEY_BIAS as i64
    );
    assert_eq!(
        value("COUNTER_SLOTS"),
        occmap::testing::contract::COUNTER_SLOTS as i64
    );
    assert_eq!(
        value("COUNTER_BATCH_BRICKS"),
        occmap::testing::contract::COUNTER_BATCH_BRICKS as i64
    );
    assert_eq!(
        value("COUNTER_OVERFLOW"),
        occmap::testing::contract::COUNTER_OVERFLOW as i64
    );
    assert_eq!(
        value("COUNTER_MISSING"),
        occmap::testing::contract::COUNTER_MISSING as i64
    );
    assert_eq!(
        value("RAYS_RANGE"),
        occmap::testing::contract::RAYS_RANGE as i64
    );
    assert_eq!(
        value("RAYS_DEPTH"),
        occmap::testing::contract::RAYS_DEPTH as i64
    );
    assert_eq!(
        value("RAYS_IGNORE_NO_RETURN"),
        occmap::testing::contract::RAYS_IGNORE_NO_RETURN as i64
    );
    assert_eq!(
        value("RANGE_SHIFT"),
        occmap::testing::contract::RANGE_SHIFT as i64
    );
    assert_eq!(
        value("DIR_SHIFT"),
        occmap::testing::contract::DIR_SHIFT as i64
    );
    assert_eq!(
        value("NORM_SHIFT"),
        occmap::testing::contract::NORM_SHIFT as i64
    );
    assert_eq!(
        value("RAY_COUNTER_RAYS"),
        occmap::testing::contract::RAY_COUNTER_RAYS as i64
    );
    assert_eq!(
        value("RAY_COUNTER_CELLS_LO"),
        occmap::testing::contract::RAY_COUNTER_CELLS_LO as i64
    );
    assert_eq!(
        value("RAY_COUNTER_CELLS_HI"),
        occmap::testing::contract::RAY_COUNTER_CELLS_HI as i64
    );
    // The Rust side derives WEIGHT_ONE from WEIGHT_SHIFT; so must the WGSL.
    assert_eq!(1 << value("WEIGHT_SHIFT"), value("WEIGHT_ONE"));
}
