// Stage `traverse`: one invocation per ray. Walks the cells the ray crosses
// (integer Amanatides-Woo DDA on fixed-point endpoints, one face at a time)
// and records per cell what this batch saw. Under per-scan: a bit per scan
// (atomicOr) for "hit" and for "free". Under per-ray: a hit count, a free
// count and the sum of the inverse sensor model's increments (atomicAdd).
// Marks are order-independent integers, so the result does not depend on
// thread scheduling. CPU twin: src/cpu/traverse.rs (same arithmetic; the
// proof that these i32 terms never overflow is there).

@group(0) @binding(0) var<uniform> params: Params;
@group(0) @binding(1) var<storage, read> rays: array<Ray>;
@group(0) @binding(2) var<storage, read> table: array<BrickEntry>;
// mark_words words per cell of the batch's bricks.
@group(0) @binding(3) var<storage, read_write> marks: array<atomic<u32>>;
// [0]: cells whose brick was missing from the table (must stay 0).
@group(0) @binding(4) var<storage, read_write> status: array<atomic<u32>>;
// Gaussian model: exp(-d^2 / 2 sigma^2) * 1024 at d = i / 16 cell.
@group(0) @binding(5) var<storage, read> gauss: array<i32>;

fn lookup(b: vec3<i32>) -> u32 {
    var h = brick_hash(b) & params.table_mask;
    for (var probe = 0u; probe <= params.table_mask; probe++) {
        let e = table[h];
        if (e.index == EMPTY) {
            return EMPTY;
        }
        if (all(e.key == b)) {
            return e.index;
        }
        h = (h + 1u) & params.table_mask;
    }
    return EMPTY;
}

// The Gaussian at `steps` traversal steps from the measured cell.
fn gauss_at(steps: u32, step_len: u32) -> i32 {
    let i = (steps * step_len) >> TABLE_SHIFT;
    if (i < params.table_len) {
        return gauss[i];
    }
    return 0i;
}

// What a cell at step k of a ray is: 0 hit, 1 free, 2 tail (past a Gaussian hit).
const KIND_HIT: u32 = 0u;
const KIND_FREE: u32 = 1u;
const KIND_TAIL: u32 = 2u;

// The per-ray increment of a cell (inverse sensor model, weighted).
fn increment(ray: Ray, k: u32, kind: u32) -> i32 {
    var base = params.l_miss;
    if (kind == KIND_HIT) {
        base = params.l_hit;
    }
    if (params.model == MODEL_GAUSSIAN && (ray.flags & FLAG_HIT) != 0u) {
        if (kind == KIND_FREE) {
            base = params.l_miss + (((params.l_hit - params.l_miss) * gauss_at(ray.hit_step - k, ray.step_len)) >> 10u);
        } else if (kind == KIND_TAIL) {
            base = (params.l_hit * gauss_at(k - ray.hit_step, ray.step_len)) >> 10u;
        }
    }
    var density = i32(WEIGHT_ONE);
    if (ray.fan != 0u) {
        density = min(i32(WEIGHT_ONE), i32((((k * ray.step_len) >> 8u) * ray.fan) >> 6u));
    }
    return (((base * i32(ray.weight)) >> 10u) * density) >> 10u;
}

@compute @workgroup_size(WORKGROUP)
fn main(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>) {
    let i = linear_index(gid, nwg);
    if (i >= params.n_rays) {
        return;
    }
    let ray = rays[i];
    let f = vec3<u32>(params.frac_bits);
    let unit = 1i << params.frac_bits;
    let log2 = vec3<u32>(params.log2_x, params.log2_y, params.log2_z);
    let cells_log2 = params.log2_x + params.log2_y + params.log2_z;
    let is_hit = (ray.flags & FLAG_HIT) != 0u;
    let bit = 1u << ray.scan;

    let d = ray.end - ray.origin;
    var c = ray.origin >> f;
    let end_cell = ray.end >> f;
    let step = sign(d);
    let ad = abs(d);
    // Face crossings left on each axis.
    var n = abs(end_cell - c);
    // Distance (fixed units) from the origin to the first face on each axis.
    let db = select(select(vec3<i32>(0), ray.origin - (c << f), d < vec3<i32>(0)), ((c + vec3<i32>(1)) << f) - ray.origin, d > vec3<i32>(0));
    // t_a <= t_b  <=>  db_a * ad_b <= db_b * ad_a; kept incrementally.
    var exy = db.x * ad.y - db.y * ad.x;
    var exz = db.x * ad.z - db.z * ad.x;
    var eyz = db.y * ad.z - db.z * ad.y;

    var brick = vec3<i32>(0);
    var brick_index = EMPTY;
    var k = 0u;
    loop {
        let last = all(n == vec3<i32>(0));
        var kind = KIND_FREE;
        if (is_hit && k == ray.hit_step) {
            kind = KIND_HIT;
        } else if (is_hit && k > ray.hit_step) {
            kind = KIND_TAIL;
        }
        // A miss ray does not update its end cell.
        var skip = last && !is_hit;
        var inc = 0i;
        if (!skip && params.policy == POLICY_PER_RAY) {
            inc = increment(ray, k, kind);
            // A zero increment carries no evidence: the cell stays as it is.
            skip = inc == 0i;
        }
        if (!skip) {
            let b = c >> log2;
            if (brick_index == EMPTY || any(b != brick)) {
                brick = b;
                brick_index = lookup(b);
            }
            if (brick_index == EMPTY) {
                atomicAdd(&status[0], 1u);
            } else {
                let l = c - (b << log2);
                let cell = u32(l.x) | (u32(l.y) << log2.x) | (u32(l.z) << (log2.x + log2.y));
                let w = params.mark_words * ((brick_index << cells_log2) | cell);
                if (params.policy == POLICY_PER_SCAN) {
                    let word = w + select(1u, 0u, kind == KIND_HIT);
                    // Rays of one scan share the cells near the sensor: a
                    // load skips most read-modify-writes (same result).
                    if ((atomicLoad(&marks[word]) & bit) == 0u) {
                        atomicOr(&marks[word], bit);
                    }
                } else {
                    if (kind != KIND_TAIL) {
                        atomicAdd(&marks[w + select(1u, 0u, kind == KIND_HIT)], 1u);
                    }
                    atomicAdd(&marks[w + 2u], bitcast<u32>(inc));
                }
            }
        }
        if (last) {
            break;
        }
        k += 1u;
        if (n.x > 0 && (n.y == 0 || exy <= 0) && (n.z == 0 || exz <= 0)) {
            c.x += step.x;
            n.x -= 1;
            exy += unit * ad.y;
            exz += unit * ad.z;
        } else if (n.y > 0 && (n.z == 0 || eyz <= 0)) {
            c.y += step.y;
            n.y -= 1;
            exy -= unit * ad.x;
            eyz += unit * ad.z;
        } else {
            c.z += step.z;
            n.z -= 1;
            exz -= unit * ad.x;
            eyz -= unit * ad.y;
        }
    }
}
