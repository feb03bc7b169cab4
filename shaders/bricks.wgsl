// Stage `bricks`: one invocation per ray. Makes sure every brick the ray
// updates is in the map's brick table — inserted with compare-exchange, given
// a slot of the cell pool from a counter — and lists the bricks this batch
// touches: the first invocation to stamp a slot with the batch's number gives
// it the next index of the batch's brick list. The walk is at brick
// resolution wherever its i32 error terms allow (`walks_bricks`), else the
// cell walk acting on each change of brick; both visit the same bricks.
// CPU twin: src/engine/stages/bricks.rs.

@group(0) @binding(0) var<uniform> params: Params;
@group(0) @binding(1) var<storage, read> rays: array<Ray>;
// ENTRY_WORDS per entry: three key words, then the slot (EMPTY until given).
@group(0) @binding(2) var<storage, read_write> table: array<atomic<u32>>;
@group(0) @binding(3) var<storage, read_write> counters: array<atomic<u32>>;
// Per slot: its brick's key words and a spare word, for the host to read back.
@group(0) @binding(4) var<storage, read_write> slot_keys: array<u32>;
// Per slot: the last batch that touched it, and its index in that batch's list.
@group(0) @binding(5) var<storage, read_write> stamps: array<atomic<u32>>;
@group(0) @binding(6) var<storage, read_write> slot_local: array<u32>;
// The batch's brick list: slots, in the order they were first touched.
@group(0) @binding(7) var<storage, read_write> batch_slots: array<u32>;

// Word `i` of the table holds `v` now: 0 it holds another value, 1 it did
// already, 2 this call wrote it. Words are written once (EMPTY -> value), so
// every invocation that probes an entry sees the same key in the end.
fn claim(i: u32, v: u32) -> u32 {
    // Most words a ray meets are set already: a load, no read-modify-write.
    let now = atomicLoad(&table[i]);
    if (now != EMPTY) {
        return select(0u, 1u, now == v);
    }
    var exchanged = false;
    var old = EMPTY;
    // A weak exchange may fail spuriously: retry while the word is empty.
    loop {
        let r = atomicCompareExchangeWeak(&table[i], EMPTY, v);
        exchanged = r.exchanged;
        old = r.old_value;
        if (exchanged || old != EMPTY) {
            break;
        }
    }
    if (exchanged) {
        return 2u;
    }
    return select(0u, 1u, old == v);
}

// The slot of brick `w`, inserting it when new. EMPTY when another
// invocation is giving it a slot right now (that one lists it), or when the
// slot arrays are full or MAX_PROBES entries are taken (the overflow counter
// is set).
fn insert(w: vec3<u32>) -> u32 {
    var h = brick_hash(w) & params.table_mask;
    for (var probe = 0u; probe < min(MAX_PROBES, params.table_mask + 1u); probe++) {
        let e = h * ENTRY_WORDS;
        let c0 = claim(e, w.x);
        if (c0 != 0u) {
            let c1 = claim(e + 1u, w.y);
            if (c1 != 0u) {
                let c2 = claim(e + 2u, w.z);
                if (c2 == 2u) {
                    let slot = atomicAdd(&counters[COUNTER_SLOTS], 1u);
                    if (slot >= params.max_slots) {
                        atomicStore(&counters[COUNTER_OVERFLOW], 1u);
                        return EMPTY;
                    }
                    slot_keys[slot * 4u] = w.x;
                    slot_keys[slot * 4u + 1u] = w.y;
                    slot_keys[slot * 4u + 2u] = w.z;
                    atomicStore(&table[e + 3u], slot);
                    return slot;
                }
                if (c2 == 1u) {
                    return atomicLoad(&table[e + 3u]);
                }
            }
        }
        h = (h + 1u) & params.table_mask;
    }
    atomicStore(&counters[COUNTER_OVERFLOW], 1u);
    return EMPTY;
}

// Lists a slot in this batch's bricks, once.
fn touch(slot: u32) {
    if (atomicLoad(&stamps[slot]) == params.batch) {
        return;
    }
    if (atomicExchange(&stamps[slot], params.batch) != params.batch) {
        let i = atomicAdd(&counters[COUNTER_BATCH_BRICKS], 1u);
        batch_slots[i] = slot;
        slot_local[slot] = i;
    }
}

// Whether the walk of `ray` at brick resolution keeps its error terms in
// i32: they stay within unit * max(ad) (common.wgsl), so a ray whose longest
// axis is under 2^30 / unit fixed units walks bricks (exactly the bricks of
// its cells, an eighth of the steps or fewer); a longer one walks cells.
fn walks_bricks(ray: Ray, shift: vec3<u32>) -> bool {
    let ad = abs(ray.end - ray.origin);
    let longest = u32(max(ad.x, max(ad.y, ad.z)));
    return longest < (1u << (30u - max(shift.x, max(shift.y, shift.z))));
}

@compute @workgroup_size(WORKGROUP)
fn main(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>) {
    let i = linear_index(gid, nwg);
    if (i >= params.n_rays) {
        return;
    }
    // Once the table is full, rays stop claiming entries: the batch runs
    // again on a grown table. (Checked once a ray, not on every brick: a
    // ray that goes on after an overflow claims entries the grown table
    // rebuilds from its slots, or none.)
    if (atomicLoad(&counters[COUNTER_OVERFLOW]) != 0u) {
        return;
    }
    let ray = rays[i];
    let shape = brick_shape();
    let brick_shift = vec3<u32>(FRAC_BITS) + shape;
    let coarse = walks_bricks(ray, brick_shift);
    // From the walk's coordinates to a brick's: none on a brick walk.
    let to_brick = select(shape, vec3<u32>(0u), coarse);
    let shift = select(vec3<u32>(FRAC_BITS), brick_shift, coarse);
    let unit = vec3<i32>(1) << shift;
    var w = walk_start(ray.origin, ray.end, shift);
    var brick = w.c >> to_brick;
    var first = true;
    loop {
        let b = w.c >> to_brick;
        if (first || any(b != brick)) {
            first = false;
            brick = b;
            let slot = insert(key_words(b));
            if (slot != EMPTY) {
                touch(slot);
            } else if (atomicLoad(&counters[COUNTER_OVERFLOW]) != 0u) {
                // The batch runs again on a grown table: the rest of this
                // walk would insert nothing.
                return;
            }
        }
        if (walk_done(w)) {
            break;
        }
        walk_step(&w, unit);
    }
}
