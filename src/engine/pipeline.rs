//! The pipeline: the [`Engine`] trait every executor implements, the one
//! stage list ([`run_stages`]) over the [`Stages`] steps, and the host-side
//! bookkeeping the executors share.
//!
//! Every batch (whole scans, their rays in fixed point) runs the same list
//! of stages, each a WGSL file in `shaders/` with a CPU twin of the same name
//! in `stages/`:
//!
//! ```text
//! rays      per reading  (raw lidar ranges / depth images only) the rays of
//!                        the readings at the scan's fixed-point pose, the
//!                        dropped ones left out, in reading order
//! bricks    per ray    insert the ray's bricks in the map's brick table
//!                      (new ones get a pool slot) and list the batch's bricks
//!           -- the executor reads the counters: slots in use, batch bricks,
//!              overflow (grow the table and run `bricks` again) --
//! for each group of batch bricks whose marks fit one binding:
//!   clear the marks
//!   traverse  per ray   mark what the batch saw in the group's cells
//!   update    per cell  apply the marks to the log-odds (once per pool page)
//! ```
//!
//! [`twin::TwinEngine`] runs the twins, [`crate::engine::gpu::GpuEngine`] the
//! shaders; both keep the same host-side bookkeeping ([`Capacity`],
//! [`groups`], [`rebuild_table`]), so they build the same map bit for bit,
//! whatever the thread count or scheduling. [`direct::CpuEngine`], the CPU
//! backend, builds that same map without marks (one walk per ray, a stamp
//! per cell; see its module doc). All three implement [`Engine`].

pub use crate::engine::brick_estimate::first_batch_bricks;
use crate::engine::contract::{
    brick_hash, key_of_words, BatchInput, FixedRay, Params, RawScan, RayCounts, EMPTY, ENTRY_WORDS,
    POLICY_PER_SCAN,
};
use crate::engine::key::BrickKey;
use crate::error::{Error, Result};
use crate::map::MapLayers;

/// What the mapper needs from an executor. `Send`, so a mapper can work on
/// another thread (the Python bindings map with the GIL released).
pub trait Engine: Send {
    /// Runs one batch through every stage.
    fn run(&mut self, batch: &BatchInput) -> Result<()>;
    /// Runs one batch whose rays are `batch.rays` followed by the rays the
    /// `rays` stage makes of `raw` (scan by scan). By default the CPU twin
    /// makes them on the host ([`run_raw_on_host`]); the GPU executor makes
    /// them on the device from the uploaded readings.
    fn run_raw(&mut self, batch: &BatchInput, raw: &[RawScan]) -> Result<RayCounts> {
        run_raw_on_host(self, batch, raw)
    }
    /// The map so far: the brick of each slot, and the slot-major layers.
    fn snapshot(&mut self, counts: bool) -> Result<(Vec<BrickKey>, MapLayers)>;
    /// The map at the end of a run: as `snapshot`, but an executor whose map
    /// lives in host memory hands it over instead of copying it.
    fn into_layers(mut self: Box<Self>, counts: bool) -> Result<(Vec<BrickKey>, MapLayers)> {
        self.snapshot(counts)
    }
    /// "cpu (2 threads)" or "gpu (adapter, backend, type)".
    fn describe(&self) -> String;
    /// Starts a fresh engine from a saved map: the brick of each slot and
    /// the slot-major layers (as `into_layers` hands them out), for maps of
    /// `params`' shape, policy and count layers.
    fn load(&mut self, params: &Params, keys: &[BrickKey], layers: MapLayers) -> Result<()>;
    /// Whether several scans per batch run faster than one at a time (a GPU
    /// fills its lanes; the CPU engine works scan by scan anyway).
    fn gains_from_batches(&self) -> bool {
        true
    }
    /// Seconds spent so far in each of the engine's stages, in order (empty
    /// for an engine that does not time them). The GPU engine waits for the
    /// device here, to read its timestamps.
    fn stage_seconds(&mut self) -> Result<Vec<crate::engine::timing::StageTime>> {
        Ok(Vec::new())
    }
    /// Times the host has waited for a device so far (read-backs of
    /// counters, timestamps and the map), or None for an engine on the host.
    fn host_waits(&self) -> Option<u64> {
        None
    }
    /// A flag that, once set, makes `run` return [`crate::Error::Cancelled`]
    /// as soon as it can, with none of the batch in the map. By default an
    /// engine runs its batches whole (the mapper looks at the flag between
    /// them).
    fn set_cancel(&mut self, _flag: Option<std::sync::Arc<std::sync::atomic::AtomicBool>>) {}
}

/// What `bricks` left in the counters.
#[derive(Clone, Copy, Debug)]
pub struct BrickCounts {
    /// Bricks the batch touched (`COUNTER_BATCH_BRICKS`).
    pub batch_bricks: u32,
    /// Insertions that found no free entry (`COUNTER_OVERFLOW`).
    pub overflow: u32,
}

/// One batch on an executor: each method is one step of [`run_stages`],
/// a stage's dispatch or the host-side bookkeeping between two. The twin
/// executor runs the CPU twins, the GPU executor the shaders.
pub trait Stages {
    /// `rays`: makes the rays of the batch's raw readings, after its
    /// prepared rays (nothing for a batch without raw readings). Returns
    /// the most rays the batch can have: its prepared rays and readings.
    fn rays(&mut self) -> Result<u64>;
    /// What `rays` made (known once `bricks` has run: the GPU executor reads
    /// it back with the brick counters, in the same wait).
    fn ray_counts(&self) -> RayCounts;
    /// The batch's rays on the host, and its raw scans whose rays `rays`
    /// made on the device only (to estimate the first table's bricks).
    fn host_rays(&self) -> (&[FixedRay], &[RawScan]);
    /// The brick table's capacity now.
    fn capacity(&self) -> Capacity;
    /// The slots in use.
    fn slots(&self) -> u32;
    /// Grows the slot arrays and rebuilds the table for `to`.
    fn grow(&mut self, to: Capacity) -> Result<()>;
    /// The next batch number, which `bricks` stamps.
    fn next_batch(&mut self) -> u32;
    /// `bricks` over all the batch's rays at `params`; then the counters.
    fn bricks(&mut self, params: &Params) -> Result<BrickCounts>;
    /// Makes room in the cell pool for the slots in use; returns the most
    /// batch bricks whose marks one group holds.
    fn reserve_pool(&mut self, params: &Params) -> Result<u32>;
    /// Zeroes the marks of the group `params` names.
    fn clear_marks(&mut self, params: &Params) -> Result<()>;
    /// `traverse` over all the batch's rays, for the group.
    fn traverse(&mut self, params: &Params) -> Result<()>;
    /// `update` of the group's cells (every pool page).
    fn update(&mut self, params: &Params) -> Result<()>;
    /// After the last group: the executor's own checks.
    fn finish(&mut self) -> Result<()>;
}

/// THE stage list: the order in which every executor of the stages runs
/// one batch (`base`: the batch's params). Written here once; the twin and
/// GPU executors only say how each step runs on them.
pub fn run_stages<S: Stages>(s: &mut S, base: &Params) -> Result<RayCounts> {
    s.rays()?;
    let mut grown = s.capacity().for_slots(s.slots());
    if s.slots() == 0 {
        let (rays, raw) = s.host_rays();
        grown = grown.for_slots(first_batch_bricks(rays, raw, base));
    }
    if grown != s.capacity() {
        s.grow(grown)?;
    }
    // `bricks` until no insertion overflows, on a table eight times as
    // large each time one does.
    let (mut params, n) = loop {
        let batch = s.next_batch();
        let params = s.capacity().bricks_params(batch, base);
        let c = s.bricks(&params)?;
        if c.overflow == 0 {
            break (params, c.batch_bricks);
        }
        s.grow(s.capacity().after_overflow())?;
    };
    params.mark_bits = mark_bits(base);
    let max_group = s.reserve_pool(&params)?;
    for (first, count) in groups(n, max_group) {
        params.group_first = first;
        params.group_bricks = count;
        s.clear_marks(&params)?;
        s.traverse(&params)?;
        s.update(&params)?;
    }
    s.finish()?;
    Ok(s.ray_counts())
}

/// How a batch packs its marks (`Params::mark_bits`): a per-scan batch of
/// at most 16 scans in the fewest bits per scan that hold them, so a group
/// holds 2 to 8 times the bricks of two words per cell and fewer groups walk
/// every ray again; 0 (not packed) otherwise.
fn mark_bits(base: &Params) -> u32 {
    match base.n_scans {
        _ if base.policy != POLICY_PER_SCAN => 0,
        0..=4 => 4,
        5..=8 => 8,
        9..=16 => 16,
        _ => 0,
    }
}

/// Bytes of marks of `bricks` bricks at `params` (packed or not), a whole
/// number of words.
pub fn mark_bytes(params: &Params, bricks: u64) -> u64 {
    let cells = bricks << params.cells_log2();
    if params.mark_bits == 0 {
        cells * params.mark_words as u64 * 4
    } else {
        (cells * 2 * params.mark_bits as u64).div_ceil(32) * 4
    }
}

/// The most bricks whose marks fit `bytes` at `params`.
pub fn bricks_in(params: &Params, bytes: u64) -> u32 {
    let per_brick = mark_bytes(params, 1).max(1);
    (bytes / per_brick).min(u32::MAX as u64) as u32
}

/// [`Engine::run_raw`] with the rays made by the CPU twin (`stages::rays`).
pub fn run_raw_on_host<E: Engine + ?Sized>(
    engine: &mut E,
    batch: &BatchInput,
    raw: &[RawScan],
) -> Result<RayCounts> {
    let mut rays = batch.rays.to_vec();
    let counts = crate::engine::stages::rays::generate(raw, &mut rays);
    engine.run(&BatchInput {
        params: Params {
            n_rays: rays.len() as u32,
            ..batch.params
        },
        rays: &rays,
        gauss: batch.gauss,
    })?;
    Ok(counts)
}

/// Slots the slot arrays hold and the brick table's size. The table has
/// twice as many entries as slots, so it is at most half full and every
/// probe sequence ends at an empty entry.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Capacity {
    pub slots: u32,
}

impl Capacity {
    pub const INITIAL: Capacity = Capacity { slots: 1 << 10 };

    pub fn table_entries(self) -> usize {
        2 * self.slots as usize
    }

    pub fn table_mask(self) -> u32 {
        (self.table_entries() - 1) as u32
    }

    /// The capacity to grow to before a batch: at most half the slots in
    /// use, so a batch has room to add as many bricks as the map holds.
    pub fn for_slots(self, used: u32) -> Capacity {
        let mut c = self;
        while used as u64 * 2 > c.slots as u64 {
            c.slots *= 2;
        }
        c
    }

    /// The `bricks` params of batch number `batch` on a table of this capacity.
    pub fn bricks_params(self, batch: u32, base: &Params) -> Params {
        Params {
            batch,
            table_mask: self.table_mask(),
            max_slots: self.slots,
            ..*base
        }
    }

    /// The capacity after an overflow: eight times as large, so a batch
    /// that adds many bricks to a small map runs `bricks` again few times.
    pub fn after_overflow(self) -> Capacity {
        Capacity {
            slots: self.slots.saturating_mul(8),
        }
    }
}

/// The groups `(first, bricks)` of a batch's `n` bricks that fit
/// `max_bricks` each.
pub fn groups(n: u32, max_bricks: u32) -> impl Iterator<Item = (u32, u32)> {
    let max = max_bricks.max(1);
    (0..n.div_ceil(max)).map(move |g| (g * max, max.min(n - g * max)))
}

/// A brick table of `capacity` holding the bricks of slots `0..n` (key words
/// from `slot_keys`, four per slot), as `bricks` would have inserted them.
pub fn rebuild_table(slot_keys: &[u32], n: usize, capacity: Capacity) -> Vec<u32> {
    let mask = capacity.table_mask();
    let mut table = vec![EMPTY; capacity.table_entries() * ENTRY_WORDS];
    for slot in 0..n {
        let w = [
            slot_keys[slot * 4],
            slot_keys[slot * 4 + 1],
            slot_keys[slot * 4 + 2],
        ];
        let mut h = brick_hash(w) & mask;
        while table[h as usize * ENTRY_WORDS] != EMPTY {
            h = (h + 1) & mask;
        }
        let e = h as usize * ENTRY_WORDS;
        table[e..e + 3].copy_from_slice(&w);
        table[e + 3] = slot as u32;
    }
    table
}

/// The bricks of slots `0..n`.
pub fn keys_of_slots(slot_keys: &[u32], n: usize) -> Vec<BrickKey> {
    (0..n)
        .map(|s| key_of_words([slot_keys[s * 4], slot_keys[s * 4 + 1], slot_keys[s * 4 + 2]]))
        .collect()
}

/// Every executor fails the same way when `traverse` met a brick `bricks`
/// had not inserted.
pub fn check_missing(missing: u32) -> Result<()> {
    if missing == 0 {
        Ok(())
    } else {
        Err(Error::Internal(format!(
            "{missing} brick lookups found no brick in the table"
        )))
    }
}
