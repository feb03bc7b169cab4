//! CPU twin of `shaders/bricks.wgsl`: inserts the bricks of every ray into
//! the map's brick table (compare-exchange, a slot from a counter) and lists
//! the bricks the batch touches. Same table layout, keys and hash as the GPU.
//!
//! The walk is at brick resolution here with i64 error terms; the GPU walks
//! bricks in i32 where that cannot overflow and cells otherwise, which
//! visits exactly the same bricks (see `stages::common`).

use super::common::Walk;
use crate::engine::contract::FixedRay;
use crate::engine::contract::{
    brick_hash, key_words, Params, COUNTER_BATCH_BRICKS, COUNTER_OVERFLOW, COUNTER_SLOTS, EMPTY,
    ENTRY_WORDS, MAX_PROBES,
};
use crate::engine::fixed::FRAC_BITS;
use rayon::prelude::*;
use std::sync::atomic::{AtomicU32, Ordering::Relaxed};

/// The stage's buffers, in binding order after the params and rays.
pub struct BrickBuffers<'a> {
    pub table: &'a [AtomicU32],
    pub counters: &'a [AtomicU32],
    pub slot_keys: &'a [AtomicU32],
    pub stamps: &'a [AtomicU32],
    pub slot_local: &'a [AtomicU32],
    pub batch_slots: &'a [AtomicU32],
}

/// `claim`: word `i` holds `v` now — 0 it holds another value, 1 it did
/// already, 2 this call wrote it.
#[inline]
fn claim(table: &[AtomicU32], i: usize, v: u32) -> u32 {
    // Most words a ray meets are set already: a load, no read-modify-write.
    let now = table[i].load(Relaxed);
    if now != EMPTY {
        return (now == v) as u32;
    }
    match table[i].compare_exchange(EMPTY, v, Relaxed, Relaxed) {
        Ok(_) => 2,
        Err(old) if old == v => 1,
        Err(_) => 0,
    }
}

/// `insert`: the slot of brick `w`, inserting it when new; EMPTY when another
/// thread is giving it a slot right now, or the slot arrays are full or
/// MAX_PROBES entries are taken (overflow set).
pub fn insert(params: &Params, b: &BrickBuffers, w: [u32; 3]) -> u32 {
    let mask = params.table_mask;
    let mut h = brick_hash(w) & mask;
    for _ in 0..MAX_PROBES.min(mask + 1) {
        let e = h as usize * ENTRY_WORDS;
        if claim(b.table, e, w[0]) != 0 && claim(b.table, e + 1, w[1]) != 0 {
            match claim(b.table, e + 2, w[2]) {
                2 => {
                    let slot = b.counters[COUNTER_SLOTS].fetch_add(1, Relaxed);
                    if slot >= params.max_slots {
                        b.counters[COUNTER_OVERFLOW].store(1, Relaxed);
                        return EMPTY;
                    }
                    for (a, &v) in w.iter().enumerate() {
                        b.slot_keys[slot as usize * 4 + a].store(v, Relaxed);
                    }
                    b.table[e + 3].store(slot, Relaxed);
                    return slot;
                }
                1 => return b.table[e + 3].load(Relaxed),
                _ => {}
            }
        }
        h = (h + 1) & mask;
    }
    b.counters[COUNTER_OVERFLOW].store(1, Relaxed);
    EMPTY
}

/// `touch`: lists a slot in this batch's bricks, once.
#[inline]
fn touch(params: &Params, b: &BrickBuffers, slot: u32) {
    let stamp = &b.stamps[slot as usize];
    if stamp.load(Relaxed) == params.batch {
        return;
    }
    if stamp.swap(params.batch, Relaxed) != params.batch {
        let i = b.counters[COUNTER_BATCH_BRICKS].fetch_add(1, Relaxed);
        b.batch_slots[i as usize].store(slot, Relaxed);
        b.slot_local[slot as usize].store(i, Relaxed);
    }
}

/// The stage over every ray of the batch.
pub fn bricks(params: &Params, rays: &[FixedRay], b: &BrickBuffers) {
    let shape = params.shape();
    let shift = shape.log2.map(|l| FRAC_BITS + l);
    rays[..params.n_rays as usize]
        .par_iter()
        .with_min_len(256)
        .for_each(|ray| {
            // Once the table is full, rays stop claiming entries (checked
            // once a ray, as the shader does): the batch runs again on a
            // grown table.
            if b.counters[COUNTER_OVERFLOW].load(Relaxed) != 0 {
                return;
            }
            let mut w = Walk::start(ray.origin, ray.end, shift);
            loop {
                let slot = insert(params, b, key_words(w.cell()));
                if slot != EMPTY {
                    touch(params, b, slot);
                }
                if w.done() {
                    break;
                }
                w.step();
            }
        });
}
