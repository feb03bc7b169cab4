// Stage `update`: one invocation per cell of the group's bricks. Applies the
// batch's evidence to the stored log-odds (and hit/miss counts) and clamps.
// Each invocation owns its cell, so no atomics are needed. The cell pool is
// split into pages (each within one binding); a dispatch binds one page and
// updates the cells whose slot lies in it. CPU twin: src/engine/stages/update.rs.

@group(0) @binding(0) var<uniform> params: Params;
@group(0) @binding(1) var<storage, read> marks: array<u32>;
// The batch's brick list: batch index -> slot in the cell pool.
@group(0) @binding(2) var<storage, read> batch_slots: array<u32>;
// The page's cells, slot-major from slot page_first.
@group(0) @binding(3) var<storage, read_write> cells: array<i32>;
// Hit and miss counts per cell (written only when params.counts == 1).
@group(0) @binding(4) var<storage, read_write> hits: array<u32>;
@group(0) @binding(5) var<storage, read_write> misses: array<u32>;

// One Bayes step in log-odds: unknown cells start from the prior (0).
fn apply(l: i32, increment: i32) -> i32 {
    let base = select(l, 0i, l == UNKNOWN);
    return clamp(base + increment, params.l_min, params.l_max);
}

@compute @workgroup_size(WORKGROUP)
fn main(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>) {
    let i = linear_index(gid, nwg);
    if (i >= params.group_bricks << cells_log2()) {
        return;
    }
    let m = params.mark_words * i;
    var hit_mark = 0u;
    var free_mark = 0u;
    if (params.mark_bits != 0u) {
        // Packed per-scan marks (common.wgsl's packed_word).
        let bits = marks[packed_word(i)] >> packed_shift(i);
        let one = (1u << params.mark_bits) - 1u;
        hit_mark = bits & one;
        free_mark = (bits >> params.mark_bits) & one;
    } else {
        hit_mark = marks[m];
        free_mark = marks[m + 1u];
    }
    var touched = (hit_mark | free_mark) != 0u;
    if (params.policy == POLICY_PER_RAY) {
        touched = touched || marks[m + 2u] != 0u;
    }
    // Most cells of a batch's bricks saw nothing: their marks are read
    // first, and only touched cells look up their slot.
    if (!touched) {
        return;
    }
    // Unsigned: a slot before the page wraps past its end.
    let page_slot = batch_slots[params.group_first + (i >> cells_log2())] - params.page_first;
    if (page_slot >= params.page_slots) {
        return;
    }
    let j = (page_slot << cells_log2()) | (i & ((1u << cells_log2()) - 1u));
    var l = cells[j];
    var dh = 0u;
    var dm = 0u;
    if (params.policy == POLICY_PER_SCAN) {
        // The scans that saw the cell, in order; within a scan a hit wins
        // over a free pass.
        var seen = hit_mark | free_mark;
        while (seen != 0u) {
            let bit = seen & (~seen + 1u);
            seen ^= bit;
            l = apply(l, select(params.l_miss, params.l_hit, (hit_mark & bit) != 0u));
        }
        dh = countOneBits(hit_mark);
        dm = countOneBits(free_mark & ~hit_mark);
    } else {
        l = apply(l, bitcast<i32>(marks[m + 2u]));
        dh = hit_mark;
        dm = free_mark;
    }
    cells[j] = l;
    if (params.counts == 1u) {
        hits[j] = hits[j] + dh;
        misses[j] = misses[j] + dm;
    }
}
