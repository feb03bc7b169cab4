// Definitions shared by every stage; prepended to each stage's source.
// Each struct mirrors a #[repr(C)] Rust struct (src/engine/contract.rs);
// tests/shader_layout.rs checks offsets and sizes through naga, and the
// constants below against their Rust twins by value.

struct Params {
    n_rays: u32,
    batch: u32,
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
    max_slots: u32,
    mark_words: u32,
    model: u32,
    table_len: u32,
    counts: u32,
    group_first: u32,
    group_bricks: u32,
    page_first: u32,
    page_slots: u32,
    mark_bits: u32,
    _pad1: u32,
    _pad2: u32,
}

// Fixed-point ray: endpoints in cells * 2^FRAC_BITS.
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

const POLICY_PER_SCAN: u32 = 0u;
const POLICY_PER_RAY: u32 = 1u;
const MODEL_CONSTANT: u32 = 0u;
const MODEL_GAUSSIAN: u32 = 1u;
const FRAC_BITS: u32 = 8u;
const WEIGHT_SHIFT: u32 = 10u;
const WEIGHT_ONE: u32 = 1024u;
const TABLE_SHIFT: u32 = 4u;
const FAN_SHIFT: u32 = 6u;
const FLAG_HIT: u32 = 1u;
const EMPTY: u32 = 0xffffffffu;
const UNKNOWN: i32 = -2147483647i - 1i;
const WORKGROUP: u32 = 64u;
const ENTRY_WORDS: u32 = 4u;
const MAX_PROBES: u32 = 64u;
const KEY_BIAS: i32 = 8388608i;
const COUNTER_SLOTS: u32 = 0u;
const COUNTER_BATCH_BRICKS: u32 = 1u;
const COUNTER_OVERFLOW: u32 = 2u;
const COUNTER_MISSING: u32 = 3u;

// Dispatches are 2D when one row of workgroups is not enough (65535 max).
fn linear_index(gid: vec3<u32>, nwg: vec3<u32>) -> u32 {
    return gid.x + gid.y * nwg.x * WORKGROUP;
}

fn key_words(b: vec3<i32>) -> vec3<u32> {
    return bitcast<vec3<u32>>(b + vec3<i32>(KEY_BIAS));
}

fn brick_hash(w: vec3<u32>) -> u32 {
    var h = (w.x * 73856093u) ^ (w.y * 19349663u) ^ (w.z * 83492791u);
    // Neighbouring bricks differ in their low bits only: mix the high bits
    // into the low ones the table mask keeps, or probe runs grow long.
    h ^= h >> 16u;
    h *= 0x7feb352du;
    h ^= h >> 15u;
    h *= 0x846ca68bu;
    h ^= h >> 16u;
    return h;
}

fn brick_shape() -> vec3<u32> {
    return vec3<u32>(params.log2_x, params.log2_y, params.log2_z);
}

fn cells_log2() -> u32 {
    return params.log2_x + params.log2_y + params.log2_z;
}

// Index of a cell inside its brick: x fastest, then y, then z.
// Packed per-scan marks (params.mark_bits 4, 8 or 16; 0: not packed): a
// cell's hit bits, then its free bits, mark_bits each, 16 / mark_bits cells
// to a word. The word of group cell `c`, and the shift of its hit bits in
// that word. CPU twins in src/engine/stages/common.rs.
fn packed_word(c: u32) -> u32 {
    return c >> (4u - firstTrailingBit(params.mark_bits));
}

fn packed_shift(c: u32) -> u32 {
    let lane = c & ((1u << (4u - firstTrailingBit(params.mark_bits))) - 1u);
    return lane << (firstTrailingBit(params.mark_bits) + 1u);
}

fn index_in_brick(c: vec3<i32>, b: vec3<i32>) -> u32 {
    let log2 = brick_shape();
    let l = vec3<u32>(c - (b << log2));
    return l.x | (l.y << log2.x) | (l.z << (log2.x + log2.y));
}

// The walk, an integer Amanatides-Woo DDA on fixed-point endpoints that
// moves one face at a time, over cells (`shift` = FRAC_BITS on each axis) or
// over bricks (`shift` = FRAC_BITS + the brick's log2 on each axis). CPU twin:
// `Walk` in src/engine/stages/common.rs, where the proof that these i32 terms
// never overflow on a cell walk is written down; a brick walk stays within
// i32 when `unit * max(ad) < 2^29` (see `walks_bricks` in bricks.wgsl).
struct Walk {
    c: vec3<i32>,
    step: vec3<i32>,
    ad: vec3<i32>,
    // Face crossings left on each axis.
    n: vec3<i32>,
    // t_a <= t_b  <=>  db_a * ad_b <= db_b * ad_a; kept incrementally.
    exy: i32,
    exz: i32,
    eyz: i32,
}

fn walk_start(o: vec3<i32>, e: vec3<i32>, shift: vec3<u32>) -> Walk {
    let c = o >> shift;
    let d = e - o;
    let ad = abs(d);
    // Distance (fixed units) from the origin to the first face on each axis.
    let db = select(select(vec3<i32>(0), o - (c << shift), d < vec3<i32>(0)), ((c + vec3<i32>(1)) << shift) - o, d > vec3<i32>(0));
    var w: Walk;
    w.c = c;
    w.step = sign(d);
    w.ad = ad;
    w.n = abs((e >> shift) - c);
    w.exy = db.x * ad.y - db.y * ad.x;
    w.exz = db.x * ad.z - db.z * ad.x;
    w.eyz = db.y * ad.z - db.z * ad.y;
    return w;
}

fn walk_done(w: Walk) -> bool {
    return all(w.n == vec3<i32>(0));
}

// Crosses the next face (corner ties: x, then y, then z) and returns its
// axis (0, 1, 2). `u`: a cell's (or brick's) edge in fixed units on each
// axis, 1 << the walk's shift; a parameter rather than a field, so the cell
// walk's stays a constant.
fn walk_step(w: ptr<function, Walk>, u: vec3<i32>) -> u32 {
    let n = (*w).n;
    if (n.x > 0 && (n.y == 0 || (*w).exy <= 0) && (n.z == 0 || (*w).exz <= 0)) {
        (*w).c.x += (*w).step.x;
        (*w).n.x -= 1;
        (*w).exy += u.x * (*w).ad.y;
        (*w).exz += u.x * (*w).ad.z;
        return 0u;
    } else if (n.y > 0 && (n.z == 0 || (*w).eyz <= 0)) {
        (*w).c.y += (*w).step.y;
        (*w).n.y -= 1;
        (*w).exy -= u.y * (*w).ad.x;
        (*w).eyz += u.y * (*w).ad.z;
        return 1u;
    } else {
        (*w).c.z += (*w).step.z;
        (*w).n.z -= 1;
        (*w).exz -= u.z * (*w).ad.x;
        (*w).eyz -= u.z * (*w).ad.y;
        return 2u;
    }
}
