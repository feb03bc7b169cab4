// Definitions shared by every stage; prepended to each stage's source.
// Each struct mirrors a #[repr(C)] Rust struct (src/stage.rs, src/ray.rs);
// tests/shader_layout.rs checks offsets and sizes through naga.

struct Params {
    n_rays: u32,
    n_cells: u32,
    table_mask: u32,
    policy: u32,
    log2_x: u32,
    log2_y: u32,
    log2_z: u32,
    n_scans: u32,
    l_hit: i32,
    l_miss: i32,
    l_min: i32,
    l_max: i32,
    frac_bits: u32,
    mark_words: u32,
    model: u32,
    table_len: u32,
    counts: u32,
    _pad0: u32,
    _pad1: u32,
    _pad2: u32,
}

// Fixed-point ray: endpoints in cells * 2^frac_bits.
struct Ray {
    origin: vec3<i32>,
    flags: u32,
    end: vec3<i32>,
    scan: u32,
    hit_step: u32,
    step_len: u32,
    weight: u32,
    fan: u32,
}

// One slot of the per-batch brick hash table (open addressing, linear probing).
struct BrickEntry {
    key: vec3<i32>,
    index: u32,
}

const POLICY_PER_SCAN: u32 = 0u;
const POLICY_PER_RAY: u32 = 1u;
const MODEL_CONSTANT: u32 = 0u;
const MODEL_GAUSSIAN: u32 = 1u;
const WEIGHT_ONE: u32 = 1024u;
const TABLE_SHIFT: u32 = 4u;
const FLAG_HIT: u32 = 1u;
const EMPTY: u32 = 0xffffffffu;
const UNKNOWN: i32 = -2147483647i - 1i;
const WORKGROUP: u32 = 64u;

// Dispatches are 2D when one row of workgroups is not enough (65535 max).
fn linear_index(gid: vec3<u32>, nwg: vec3<u32>) -> u32 {
    return gid.x + gid.y * nwg.x * WORKGROUP;
}

fn brick_hash(b: vec3<i32>) -> u32 {
    return (bitcast<u32>(b.x) * 73856093u) ^ (bitcast<u32>(b.y) * 19349663u) ^ (bitcast<u32>(b.z) * 83492791u);
}
