// Stage `traverse`: one invocation per ray. Walks the cells the ray crosses
// and records per cell what this batch saw. Under per-scan: a bit per scan
// (atomicOr) for "hit" and for "free". Under per-ray: a hit count, a free
// count and the sum of the inverse sensor model's increments (atomicAdd).
// A per-scan batch of at most 16 scans packs both bit sets of a cell in a
// part of a word (common.wgsl's packed_word). Marks are order-independent integers, so the result does
// not depend on thread scheduling. Only cells of the current group of batch
// bricks are marked: a batch whose marks do not fit one binding runs in
// several groups, each cell in exactly one. CPU twin: src/engine/stages/traverse.rs.

@group(0) @binding(0) var<uniform> params: Params;
@group(0) @binding(1) var<storage, read> rays: array<Ray>;
// One entry a vector: a probe is one load (three key words, then the slot).
@group(0) @binding(2) var<storage, read> table: array<vec4<u32>>;
@group(0) @binding(3) var<storage, read> slot_local: array<u32>;
// mark_words words per cell of the group's bricks.
@group(0) @binding(4) var<storage, read_write> marks: array<atomic<u32>>;
@group(0) @binding(5) var<storage, read_write> counters: array<atomic<u32>>;
// Gaussian model: exp(-d^2 / 2 sigma^2) * WEIGHT_ONE at d = i / 16 cell.
@group(0) @binding(6) var<storage, read> gauss: array<i32>;

// The policy (params.policy), fixed when the pipeline is made, one pipeline
// per policy: a SIMD device (lavapipe) runs every branch of the walk's body
// on each step, lanes masked, so the other policy's branches would cost
// every step. The CPU twin tests params.policy.
override POLICY: u32 = POLICY_PER_SCAN;

// The slot of a brick (its key words), or EMPTY.
fn lookup(w: vec3<u32>) -> u32 {
    var h = brick_hash(w) & params.table_mask;
    for (var probe = 0u; probe <= params.table_mask; probe++) {
        let e = table[h];
        if (e.x == EMPTY) {
            return EMPTY;
        }
        if (all(e.xyz == w)) {
            return e.w;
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

// What a cell at step k of a ray is: hit, free, or tail (past a Gaussian hit).
const KIND_HIT: u32 = 0u;
const KIND_FREE: u32 = 1u;
const KIND_TAIL: u32 = 2u;

fn kind_at(ray: Ray, k: u32) -> u32 {
    let is_hit = (ray.flags & FLAG_HIT) != 0u;
    if (is_hit && k == ray.hit_step) {
        return KIND_HIT;
    }
    if (is_hit && k > ray.hit_step) {
        return KIND_TAIL;
    }
    return KIND_FREE;
}

// The per-ray increment of a cell (inverse sensor model, weighted).
fn increment(ray: Ray, k: u32, kind: u32) -> i32 {
    var base = params.l_miss;
    if (kind == KIND_HIT) {
        base = params.l_hit;
    }
    if (params.model == MODEL_GAUSSIAN && (ray.flags & FLAG_HIT) != 0u) {
        if (kind == KIND_FREE) {
            base = params.l_miss + (((params.l_hit - params.l_miss) * gauss_at(ray.hit_step - k, ray.step_len)) >> WEIGHT_SHIFT);
        } else if (kind == KIND_TAIL) {
            base = (params.l_hit * gauss_at(k - ray.hit_step, ray.step_len)) >> WEIGHT_SHIFT;
        }
    }
    var density = i32(WEIGHT_ONE);
    if (ray.fan != 0u) {
        density = min(i32(WEIGHT_ONE), i32((((k * ray.step_len) >> FRAC_BITS) * ray.fan) >> FAN_SHIFT));
    }
    return (((base * i32(ray.weight)) >> WEIGHT_SHIFT) * density) >> WEIGHT_SHIFT;
}

// Records the per-ray evidence of cell `c` of the group in its marks (the
// per-scan marks are set in `main`).
fn mark(c: u32, kind: u32, inc: i32) {
    let w = params.mark_words * c;
    if (kind != KIND_TAIL) {
        atomicAdd(&marks[w + select(1u, 0u, kind == KIND_HIT)], 1u);
    }
    atomicAdd(&marks[w + 2u], bitcast<u32>(inc));
}

// The group index of brick `b` (EMPTY outside the group). `bricks` has put
// every brick of the ray's walk in the table; one that is not there is
// counted as missing.
fn group_index_of(b: vec3<i32>) -> u32 {
    let slot = lookup(key_words(b));
    if (slot == EMPTY) {
        atomicAdd(&counters[COUNTER_MISSING], 1u);
        return EMPTY;
    }
    // Unsigned: a brick before the group wraps past its end.
    let g = slot_local[slot] - params.group_first;
    return select(EMPTY, g, g < params.group_bricks);
}

// Two loops, bricks outside and their cells inside, so the lookup runs once
// per brick and not on every step: a SIMD device (lavapipe) executes the
// whole loop body, lanes masked, on each step; what does not change along
// the ray is worked out before the loops. A walk crosses one face a step,
// n.x + n.y + n.z in all (walk_start), so its last cell is at step `steps`.
@compute @workgroup_size(WORKGROUP)
fn main(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>) {
    let i = linear_index(gid, nwg);
    if (i >= params.n_rays) {
        return;
    }
    let ray = rays[i];
    let is_hit = (ray.flags & FLAG_HIT) != 0u;
    let shape = brick_shape();
    let cl2 = cells_log2();
    var w = walk_start(ray.origin, ray.end, vec3<u32>(FRAC_BITS));
    let steps = u32(w.n.x + w.n.y + w.n.z);
    // The change of a cell's index in its brick on a step along each axis.
    let delta = w.step * vec3<i32>(1i, 1i << shape.x, 1i << (shape.x + shape.y));
    // Per-scan marks: the step of the hit cell (none on a miss ray), and
    // the packing (common.wgsl's packed_word and packed_shift).
    let hit_k = select(EMPTY, ray.hit_step, is_hit);
    let scan_bit = 1u << ray.scan;
    let packed = params.mark_bits != 0u;
    let lanes_log2 = 4u - firstTrailingBit(params.mark_bits);
    let lane_mask = (1u << lanes_log2) - 1u;
    let lane_shift = firstTrailingBit(params.mark_bits) + 1u;
    let free_shift = params.mark_bits;
    let mark_words = params.mark_words;
    var k = 0u;
    loop {
        let b = w.c >> shape;
        let group_index = group_index_of(b);
        let first = group_index << cl2;
        var cell = index_in_brick(w.c, b);
        var last = false;
        loop {
            last = k == steps;
            // A miss ray does not update its end cell.
            var skip = (last && !is_hit) || group_index == EMPTY;
            if (POLICY == POLICY_PER_SCAN) {
                if (!skip) {
                    let c = first | cell;
                    let hit = k == hit_k;
                    var word = mark_words * c + select(1u, 0u, hit);
                    var bit = scan_bit;
                    if (packed) {
                        word = c >> lanes_log2;
                        bit = scan_bit << (((c & lane_mask) << lane_shift) + select(free_shift, 0u, hit));
                    }
                    // Rays of one scan share the cells near the sensor: a
                    // load skips most read-modify-writes (same result).
                    if ((atomicLoad(&marks[word]) & bit) == 0u) {
                        atomicOr(&marks[word], bit);
                    }
                }
            } else {
                let kind = kind_at(ray, k);
                var inc = 0i;
                if (!skip) {
                    inc = increment(ray, k, kind);
                    // A zero increment carries no evidence: the cell stays as it is.
                    skip = inc == 0i;
                }
                if (!skip) {
                    mark(first | cell, kind, inc);
                }
            }
            if (last) {
                break;
            }
            k += 1u;
            let axis = walk_step(&w, vec3<i32>(1i << FRAC_BITS));
            if (any((w.c >> shape) != b)) {
                break;
            }
            cell += bitcast<u32>(select(select(delta.z, delta.y, axis == 1u), delta.x, axis == 0u));
        }
        if (last) {
            break;
        }
    }
}
