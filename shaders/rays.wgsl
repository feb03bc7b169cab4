// Stage `rays`: rays from raw readings (lidar ranges, depth images) at a
// fixed-point pose, in integers only, so every device gets the same bits.
// WGSL has no 64-bit integers: the products are formed from 16-bit halves
// (a `vec2<u32>` is (low word, high word), two's complement when signed).
// The bounds that keep every value in range are proven in the CPU twin,
// src/engine/stages/rays.rs.
//
// Three entry points per scan, so the rays come out compacted in reading
// order (dropped readings leave no gap): `count` (readings each workgroup
// keeps), `offsets` (one invocation: where each workgroup's rays start,
// after the rays already written), `main` (each kept reading writes its ray
// at its workgroup's start plus the kept readings before it in the group).

struct RayParams {
    rot: array<vec4<i32>, 3>,
    origin: vec3<i32>,
    n_readings: u32,
    kind: u32,
    scan: u32,
    first: u32,
    word_offset: u32,
    group_first: u32,
    sensor_min: u32,
    sensor_max: u32,
    sensor_far: u32,
    depth_mul: u32,
    depth_shift: u32,
    min_range: u32,
    max_range: u32,
    tail: u32,
    flags: u32,
    _pad0: u32,
    _pad1: u32,
}

const RAYS_RANGE: u32 = 0u;
const RAYS_DEPTH: u32 = 1u;
const RAYS_IGNORE_NO_RETURN: u32 = 1u;
const RANGE_SHIFT: u32 = 16u;
const DIR_SHIFT: u32 = 30u;
const NORM_SHIFT: u32 = 28u;
const RAY_COUNTER_RAYS: u32 = 0u;
const RAY_COUNTER_CELLS_LO: u32 = 1u;
const RAY_COUNTER_CELLS_HI: u32 = 2u;

@group(0) @binding(0) var<uniform> gen: RayParams;
// The other stages' block, which common.wgsl's helpers name; this stage
// does not use it (nor bind it).
@group(0) @binding(6) var<uniform> params: Params;
@group(0) @binding(1) var<storage, read> words: array<u32>;
// Per reading: unit direction (DIR_SHIFT bits), then the length factor's bits.
@group(0) @binding(2) var<storage, read> dirs: array<vec4<i32>>;
// Per workgroup of each part: kept readings (`count`), then the group's first ray.
@group(0) @binding(3) var<storage, read_write> groups: array<atomic<u32>>;
@group(0) @binding(4) var<storage, read_write> rays_out: array<Ray>;
@group(0) @binding(5) var<storage, read_write> ray_counters: array<atomic<u32>>;

fn mul_u32(a: u32, b: u32) -> vec2<u32> {
    let a0 = a & 0xffffu;
    let a1 = a >> 16u;
    let b0 = b & 0xffffu;
    let b1 = b >> 16u;
    let p00 = a0 * b0;
    let mid = a0 * b1;
    let mid2 = mid + a1 * b0;
    // The middle sum may carry out of 32 bits: that is 2^48, 2^16 of the high word.
    let mid_carry = select(0u, 0x10000u, mid2 < mid);
    let lo = p00 + (mid2 << 16u);
    let lo_carry = select(0u, 1u, lo < p00);
    return vec2<u32>(lo, a1 * b1 + (mid2 >> 16u) + mid_carry + lo_carry);
}

fn add64(a: vec2<u32>, b: vec2<u32>) -> vec2<u32> {
    let lo = a.x + b.x;
    return vec2<u32>(lo, a.y + b.y + select(0u, 1u, lo < a.x));
}

fn neg64(a: vec2<u32>) -> vec2<u32> {
    return add64(~a, vec2<u32>(1u, 0u));
}

// |a|, |b| < 2^31 (never i32's minimum).
fn mul_i32(a: i32, b: i32) -> vec2<u32> {
    let p = mul_u32(u32(abs(a)), u32(abs(b)));
    if ((a < 0) != (b < 0)) {
        return neg64(p);
    }
    return p;
}

// Unsigned v >> s, 0 < s < 64.
fn shr64(v: vec2<u32>, s: u32) -> vec2<u32> {
    if (s >= 32u) {
        return vec2<u32>(v.y >> (s - 32u), 0u);
    }
    return vec2<u32>((v.x >> s) | (v.y << (32u - s)), v.y >> s);
}

// Bit s of v, 0 <= s < 64.
fn bit64(v: vec2<u32>, s: u32) -> u32 {
    if (s >= 32u) {
        return (v.y >> (s - 32u)) & 1u;
    }
    return (v.x >> s) & 1u;
}

// v >> s rounded half up, u32::MAX if it does not fit (1 <= s < 64).
fn round_shr_u(v: vec2<u32>, s: u32) -> u32 {
    let q = add64(shr64(v, s), vec2<u32>(bit64(v, s - 1u), 0u));
    return select(q.x, 0xffffffffu, q.y != 0u);
}

// Signed (v + 2^(s-1)) >> s (arithmetic), 32 < s < 64, the result fits i32.
fn round_shr_i_high(v: vec2<u32>, s: u32) -> i32 {
    let h = add64(v, vec2<u32>(0u, 1u << (s - 33u)));
    return bitcast<i32>(h.y) >> (s - 32u);
}

// Signed (v + 2^(s-1)) >> s (arithmetic), 0 < s < 32, the result fits i32.
fn round_shr_i_low(v: vec2<u32>, s: u32) -> i32 {
    let h = add64(v, vec2<u32>(1u << (s - 1u), 0u));
    return bitcast<i32>((h.x >> s) | (h.y << (32u - s)));
}

// The length before the factor (x) and 1 if a no-return (y); y = 2: dropped.
fn reading_length(k: u32) -> vec2<u32> {
    if (gen.kind == RAYS_DEPTH) {
        let d = (words[gen.word_offset + k / 2u] >> (16u * (k & 1u))) & 0xffffu;
        if (d == 0u) {
            return vec2<u32>(0u, 2u);
        }
        if (d >= gen.sensor_max) {
            return vec2<u32>(gen.sensor_far, 1u);
        }
        return vec2<u32>(round_shr_u(mul_u32(d, gen.depth_mul), gen.depth_shift), 0u);
    }
    let v = words[gen.word_offset + k];
    if (v != 0u && v < gen.sensor_min) {
        return vec2<u32>(0u, 2u);
    }
    if (v == 0u || v >= gen.sensor_max) {
        return vec2<u32>(gen.sensor_far, 1u);
    }
    return vec2<u32>(v, 0u);
}

// The ray's length cut to max_range (x) and 1 if a hit (y); y = 2: dropped.
fn classify(k: u32) -> vec2<u32> {
    let l = reading_length(k);
    if (l.y == 2u || (l.y == 1u && (gen.flags & RAYS_IGNORE_NO_RETURN) != 0u)) {
        return vec2<u32>(0u, 2u);
    }
    let factor = bitcast<u32>(dirs[k].w);
    let r = round_shr_u(mul_u32(l.x, factor), NORM_SHIFT);
    if (r < gen.min_range) {
        return vec2<u32>(0u, 2u);
    }
    if (r > gen.max_range) {
        return vec2<u32>(gen.max_range, 0u);
    }
    return vec2<u32>(r, 1u - l.y);
}

// origin + r * w, plus what rounding the origin left out (rot[a].w), rounded once.
fn end_point(w: vec3<i32>, r: u32) -> vec3<i32> {
    let s = DIR_SHIFT + RANGE_SHIFT - FRAC_BITS;
    let ri = i32(r);
    let one = 1i << DIR_SHIFT;
    return gen.origin + vec3<i32>(
        round_shr_i_high(add64(mul_i32(ri, w.x), mul_i32(gen.rot[0].w, one)), s),
        round_shr_i_high(add64(mul_i32(ri, w.y), mul_i32(gen.rot[1].w, one)), s),
        round_shr_i_high(add64(mul_i32(ri, w.z), mul_i32(gen.rot[2].w, one)), s),
    );
}

fn cell_count(o: vec3<i32>, e: vec3<i32>) -> u32 {
    let d = abs((e >> vec3<u32>(FRAC_BITS)) - (o >> vec3<u32>(FRAC_BITS)));
    return u32(d.x + d.y + d.z) + 1u;
}

fn rotate_row(m: vec4<i32>, u: vec4<i32>) -> i32 {
    let s = add64(add64(mul_i32(m.x, u.x), mul_i32(m.y, u.y)), mul_i32(m.z, u.z));
    return round_shr_i_low(s, DIR_SHIFT);
}

fn make_ray(k: u32, r: u32, hit: bool) -> Ray {
    let u = dirs[k];
    let w = vec3<i32>(rotate_row(gen.rot[0], u), rotate_row(gen.rot[1], u), rotate_row(gen.rot[2], u));
    let end = end_point(w, r);
    let steps = cell_count(gen.origin, end) - 1u;
    var step_len = 1u << FRAC_BITS;
    if (steps > 0u) {
        let unit = steps << (RANGE_SHIFT - FRAC_BITS);
        step_len = clamp((r + unit / 2u) / unit, 1u, 512u);
    }
    var ray: Ray;
    ray.origin = gen.origin;
    ray.flags = select(0u, FLAG_HIT, hit);
    ray.end = end;
    if (hit && gen.tail != 0u && r > 0u) {
        ray.end = end_point(w, r + gen.tail);
    }
    ray.scan = gen.scan;
    ray.hit_step = steps;
    ray.step_len = step_len;
    ray.weight = WEIGHT_ONE;
    ray.fan = 0u;
    return ray;
}

var<workgroup> kept: array<u32, WORKGROUP>;

@compute @workgroup_size(WORKGROUP)
fn count(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>) {
    let i = gid.x + gid.y * nwg.x * WORKGROUP;
    if (i >= gen.n_readings) {
        return;
    }
    if (classify(gen.first + i).y != 2u) {
        atomicAdd(&groups[gen.group_first + i / WORKGROUP], 1u);
    }
}

// One invocation: exclusive prefix of the part's group counts, after the
// rays the batch holds already; then the part's rays are counted in.
@compute @workgroup_size(1)
fn offsets() {
    var at = atomicLoad(&ray_counters[RAY_COUNTER_RAYS]);
    let n_groups = (gen.n_readings + WORKGROUP - 1u) / WORKGROUP;
    for (var g = 0u; g < n_groups; g++) {
        let c = atomicLoad(&groups[gen.group_first + g]);
        atomicStore(&groups[gen.group_first + g], at);
        at += c;
    }
    atomicStore(&ray_counters[RAY_COUNTER_RAYS], at);
}

@compute @workgroup_size(WORKGROUP)
fn main(
    @builtin(global_invocation_id) gid: vec3<u32>,
    @builtin(num_workgroups) nwg: vec3<u32>,
    @builtin(local_invocation_index) lid: u32,
) {
    let i = gid.x + gid.y * nwg.x * WORKGROUP;
    var c = vec2<u32>(0u, 2u);
    if (i < gen.n_readings) {
        c = classify(gen.first + i);
    }
    kept[lid] = select(1u, 0u, c.y == 2u);
    workgroupBarrier();
    if (c.y == 2u) {
        return;
    }
    var before = 0u;
    for (var j = 0u; j < lid; j++) {
        before += kept[j];
    }
    let at = atomicLoad(&groups[gen.group_first + i / WORKGROUP]) + before;
    let ray = make_ray(gen.first + i, c.x, c.y == 1u);
    rays_out[at] = ray;
    let cells = cell_count(ray.origin, ray.end) - select(1u, 0u, c.y == 1u);
    let old = atomicAdd(&ray_counters[RAY_COUNTER_CELLS_LO], cells);
    if (old > 0xffffffffu - cells) {
        atomicAdd(&ray_counters[RAY_COUNTER_CELLS_HI], 1u);
    }
}
