//! The per-scan engine's log-odds: 2 bytes a cell when the map's clamps fit
//! `i16` (OctoMap's -2..3.5 nats are -2,048..3,584 in fixed point), else 4.
//!
//! The cells live in a `Vec<i32>` either way, two narrow cells to a word, so
//! that the map's `i32` layer is made in place at the end: the vector grows
//! to a word a cell and each cell is widened into its own word, from the
//! last down (cell `i`'s word lies at or past the word holding it, so no cell
//! is overwritten before it is read). The map's layer and the pool are never
//! both whole in memory.

use super::{grow, out_of_memory};
use crate::engine::contract::Params;
use crate::engine::fixed::UNKNOWN;
use crate::engine::stages::update::apply;
use crate::error::Result;
use rayon::prelude::*;

/// The stored value of an unknown narrow cell; known values lie within the
/// clamps, which fit in the rest of `i16`.
const UNKNOWN_NARROW: i16 = i16::MIN;

/// Whether `l` can be stored in a narrow cell.
fn fits_narrow(l: i32) -> bool {
    l == UNKNOWN || (i16::MIN as i32 + 1..=i16::MAX as i32).contains(&l)
}

fn narrow(l: i32) -> i16 {
    if l == UNKNOWN {
        UNKNOWN_NARROW
    } else {
        l as i16
    }
}

fn widen(v: i16) -> i32 {
    if v == UNKNOWN_NARROW {
        UNKNOWN
    } else {
        v as i32
    }
}

/// The pool of log-odds, one brick per slot, cells in the map's order.
pub struct Pool {
    words: Vec<i32>,
    narrow: bool,
    cpb: usize,
    /// Cells in use (whole bricks).
    cells: usize,
}

/// The pool as the update step's tasks share it: each writes only its own
/// bricks, which [`PoolView::apply`] makes the caller promise.
pub struct PoolView<'a> {
    cells: Cells,
    /// The update on narrow cells, at the widest vectors this CPU has.
    apply_narrow: ApplyNarrow,
    len: usize,
    cpb: usize,
    _pool: std::marker::PhantomData<&'a mut Pool>,
}

#[derive(Clone, Copy)]
enum Cells {
    Narrow(*mut i16),
    Wide(*mut i32),
}

// SAFETY: the view only writes through `apply`, whose callers write each
// brick from one thread at a time.
unsafe impl Send for PoolView<'_> {}
unsafe impl Sync for PoolView<'_> {}

impl Pool {
    /// An empty pool for maps of `params`, narrow when its clamps fit.
    pub fn new(params: &Params) -> Pool {
        Pool {
            words: Vec::new(),
            narrow: fits_narrow(params.l_min) && fits_narrow(params.l_max),
            cpb: params.shape().cells_per_brick(),
            cells: 0,
        }
    }

    /// A pool holding `cells` (slot-major, the map's layer): narrow when the
    /// clamps and every value fit.
    pub fn from_cells(params: &Params, cells: &[i32]) -> Result<Pool> {
        let mut pool = Pool::new(params);
        pool.narrow &= cells.iter().all(|&l| fits_narrow(l));
        pool.grow(cells.len() / pool.cpb)?;
        if pool.narrow {
            let n: &mut [i16] = bytemuck::cast_slice_mut(&mut pool.words);
            n.iter_mut().zip(cells).for_each(|(n, &l)| *n = narrow(l));
        } else {
            pool.words[..cells.len()].copy_from_slice(cells);
        }
        Ok(pool)
    }

    /// Makes room for `bricks` bricks (new cells unknown).
    pub fn grow(&mut self, bricks: usize) -> Result<()> {
        let cells = bricks * self.cpb;
        if cells <= self.cells {
            return Ok(());
        }
        let (words, fill) = if self.narrow {
            let u = narrow(UNKNOWN) as u16 as u32;
            (cells.div_ceil(2), (u | u << 16) as i32)
        } else {
            (cells, UNKNOWN)
        };
        let bytes = words * 4;
        grow(&mut self.words, words, fill).map_err(|_| out_of_memory("map's cells", bytes))?;
        self.cells = cells;
        Ok(())
    }

    pub fn view(&mut self) -> PoolView<'_> {
        let (cells, len) = if self.narrow {
            let n: &mut [i16] = bytemuck::cast_slice_mut(&mut self.words);
            (Cells::Narrow(n.as_mut_ptr()), n.len())
        } else {
            (Cells::Wide(self.words.as_mut_ptr()), self.words.len())
        };
        PoolView {
            cells,
            apply_narrow: widest_apply_narrow(),
            len,
            cpb: self.cpb,
            _pool: std::marker::PhantomData,
        }
    }

    /// The map's layer (a copy).
    pub fn to_layer(&self) -> Vec<i32> {
        if self.narrow {
            let n: &[i16] = bytemuck::cast_slice(&self.words);
            n[..self.cells].iter().map(|&v| widen(v)).collect()
        } else {
            self.words[..self.cells].to_vec()
        }
    }

    /// The map's layer, made in place (see the module doc).
    pub fn into_layer(mut self) -> Result<Vec<i32>> {
        let n = self.cells;
        if self.narrow {
            release_freed_memory();
            self.words.truncate(n.div_ceil(2));
            self.words
                .try_reserve_exact(n - self.words.len())
                .map_err(|_| out_of_memory("map's cells", n * 4))?;
            widen_in_place(&mut self.words, n);
        }
        self.words.truncate(n);
        self.words.shrink_to_fit();
        Ok(self.words)
    }
}

/// Cells a thread widens at a time.
const WIDEN_RUN: usize = 1 << 16;

/// Widens the `n` narrow cells that `words` holds (two to a word) into one
/// word each, in place, with room for `n` words reserved.
///
/// Cells `n/2..n` (rounded up) are read from below word `n/2` and written
/// at or past it, which is where the vector grows; so they are widened
/// first, in parallel, into the new words (not filled before). Then cells
/// `n/4..n/2` the same way into words `n/4..n/2`, whose narrow cells were
/// read in the step before, and so on down to a few cells done one by one
/// from the last.
fn widen_in_place(words: &mut Vec<i32>, n: usize) {
    let lo = n.div_ceil(2);
    assert!(words.len() == lo && words.capacity() >= n);
    let base = words.as_mut_ptr();
    // SAFETY: the narrow cells lo..n are i16s lo..n of the `lo` words in
    // use (bytes 2 lo..2 n), their targets the reserved words lo..n (bytes
    // 4 lo..4 n, past them as 2 lo >= n), so the two slices are disjoint
    // and in the allocation; every reserved word is written before the
    // length takes it in.
    unsafe {
        let narrow = std::slice::from_raw_parts((base as *const i16).add(lo), n - lo);
        let new =
            std::slice::from_raw_parts_mut(base.add(lo) as *mut std::mem::MaybeUninit<i32>, n - lo);
        new.par_chunks_mut(WIDEN_RUN)
            .zip(narrow.par_chunks(WIDEN_RUN))
            .for_each(|(w, c)| {
                w.iter_mut().zip(c).for_each(|(w, &c)| {
                    w.write(widen(c));
                })
            });
        words.set_len(n);
    }
    let mut hi = lo;
    while hi > WIDEN_RUN {
        let lo = hi.div_ceil(2);
        let (head, tail) = words.split_at_mut(lo);
        let narrow: &[i16] = &bytemuck::cast_slice(head)[lo..hi];
        tail[..hi - lo]
            .par_chunks_mut(WIDEN_RUN)
            .zip(narrow.par_chunks(WIDEN_RUN))
            .for_each(|(w, c)| w.iter_mut().zip(c).for_each(|(w, &c)| *w = widen(c)));
        hi = lo;
    }
    for i in (0..hi).rev() {
        let pair: [i16; 2] = bytemuck::cast(words[i / 2]);
        words[i] = widen(pair[i % 2]);
    }
}

impl PoolView<'_> {
    /// Step 3 for brick `slot`: `l_hit` for its `hit` cells, `l_miss` for
    /// its other `free` cells (bit `i` of word `w` is cell `64 w + i`).
    ///
    /// # Safety
    /// No other thread reads or writes brick `slot` during the call.
    pub unsafe fn apply(&self, slot: u32, free: &[u64], hit: &[u64], p: &Params) {
        let start = slot as usize * self.cpb;
        assert!(
            start + self.cpb <= self.len,
            "brick {slot} outside the pool"
        );
        match self.cells {
            // SAFETY: in bounds (checked), the pool is borrowed for the
            // view's life, and the caller keeps other threads off the brick.
            Cells::Narrow(c) => {
                let cells = unsafe { std::slice::from_raw_parts_mut(c.add(start), self.cpb) };
                (self.apply_narrow)(cells, free, hit, p);
            }
            Cells::Wide(c) => {
                let cells = unsafe { std::slice::from_raw_parts_mut(c.add(start), self.cpb) };
                apply_cells(cells, free, hit, p, |l| l, |l| l);
            }
        }
    }
}

/// `apply_cells` on narrow cells.
type ApplyNarrow = fn(&mut [i16], &[u64], &[u64], &Params);

/// `apply_cells` on narrow cells, with the widest vectors this CPU has.
fn widest_apply_narrow() -> ApplyNarrow {
    #[cfg(target_arch = "x86_64")]
    {
        if super::has_avx512() {
            // SAFETY: the CPU has the features (checked).
            return |c, f, h, p| unsafe { x86::apply_avx512(c, f, h, p) };
        }
        if super::has_avx2() {
            // SAFETY: the CPU has the features (checked).
            return |c, f, h, p| unsafe { x86::apply_avx2(c, f, h, p) };
        }
    }
    |c, f, h, p| apply_cells(c, f, h, p, widen, narrow)
}

#[cfg(target_arch = "x86_64")]
mod x86 {
    use super::*;

    #[target_feature(enable = "avx512f,avx512bw,avx512vl,avx512dq,bmi2")]
    pub fn apply_avx512(cells: &mut [i16], free: &[u64], hit: &[u64], p: &Params) {
        apply_cells(cells, free, hit, p, widen, narrow)
    }

    #[target_feature(enable = "avx2,bmi2")]
    pub fn apply_avx2(cells: &mut [i16], free: &[u64], hit: &[u64], p: &Params) {
        apply_cells(cells, free, hit, p, widen, narrow)
    }
}

/// `PoolView::apply` on one brick's cells: every cell of a word whose bits
/// are not all clear is computed, and kept or replaced by a select, so the
/// loop runs in vector registers (a brick's free cells near the sensor are
/// most of its cells).
#[inline(always)]
fn apply_cells<T: Copy>(
    cells: &mut [T],
    free: &[u64],
    hit: &[u64],
    p: &Params,
    get: impl Fn(T) -> i32,
    put: impl Fn(i32) -> T,
) {
    let (l_hit, l_miss) = (p.l_hit, p.l_miss);
    for ((cells, &f), &h) in cells.chunks_exact_mut(64).zip(free).zip(hit) {
        if f | h == 0 {
            continue;
        }
        for (i, c) in cells.iter_mut().enumerate() {
            let (is_hit, is_free) = ((h >> i) & 1 != 0, (f >> i) & 1 != 0);
            let inc = if is_hit { l_hit } else { l_miss };
            let new = put(apply(p, get(*c), inc));
            *c = if is_hit | is_free { new } else { *c };
        }
    }
}

/// Hands the heap's freed pages back to the system. glibc keeps what the
/// mapping freed (a scan's buffers, the tasks' bitsets) for reuse, and the
/// layer about to double would come on top of it in the peak RSS.
fn release_freed_memory() {
    #[cfg(all(target_os = "linux", target_env = "gnu"))]
    // SAFETY: malloc_trim only returns free heap memory to the system.
    unsafe {
        libc::malloc_trim(0);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The update on narrow cells gives the same cells compiled plainly and
    /// for each vector extension this CPU has: every value, clamps and
    /// unknown cells included, hit, free and untouched cells.
    #[test]
    fn narrow_updates_agree_on_every_width() {
        let params = Params::new(&crate::MapConfig::default());
        let mut x: u64 = 0x9e3779b97f4a7c15;
        let mut next = || {
            x ^= x << 13;
            x ^= x >> 7;
            x ^= x << 17;
            x
        };
        for _ in 0..200 {
            let span = (params.l_max - params.l_min + 1) as u64;
            let cells: Vec<i16> = (0..512)
                .map(|_| match next() % 5 {
                    0 => UNKNOWN,
                    1 => params.l_max,
                    2 => params.l_min,
                    _ => params.l_min + (next() % span) as i32,
                })
                .map(narrow)
                .collect();
            let free: Vec<u64> = (0..8).map(|_| next() & next()).collect();
            let hit: Vec<u64> = (0..8).map(|_| next() & next() & next()).collect();
            let mut plain = cells.clone();
            apply_cells(&mut plain, &free, &hit, &params, widen, narrow);
            assert!(plain != cells, "the update changes cells");
            let mut best = cells.clone();
            widest_apply_narrow()(&mut best, &free, &hit, &params);
            assert_eq!(best, plain, "the widest");
            #[cfg(target_arch = "x86_64")]
            {
                if super::super::has_avx2() {
                    let mut v = cells.clone();
                    // SAFETY: the CPU has the features (checked).
                    unsafe { x86::apply_avx2(&mut v, &free, &hit, &params) };
                    assert_eq!(v, plain, "AVX2");
                }
                if super::super::has_avx512() {
                    let mut v = cells.clone();
                    // SAFETY: the CPU has the features (checked).
                    unsafe { x86::apply_avx512(&mut v, &free, &hit, &params) };
                    assert_eq!(v, plain, "AVX-512");
                }
            }
        }
    }

    /// Widening in place gives every cell its value, unknown ones included,
    /// for sizes below, at and across the parallel steps' runs, odd or not.
    #[test]
    fn widening_in_place_keeps_every_cell() {
        for n in [
            0,
            1,
            2,
            3,
            64,
            WIDEN_RUN - 1,
            WIDEN_RUN + 1,
            4 * WIDEN_RUN + 3,
            1_000_001,
        ] {
            let value = |i: usize| match i % 7 {
                0 => UNKNOWN,
                k => (i as i32 % 3000) * if k % 2 == 0 { 1 } else { -1 },
            };
            let narrow: Vec<i16> = (0..n.div_ceil(2) * 2).map(|i| narrow(value(i))).collect();
            let mut words: Vec<i32> = narrow
                .chunks(2)
                .map(|p| bytemuck::cast([p[0], p[1]]))
                .collect();
            words.reserve_exact(n - words.len());
            widen_in_place(&mut words, n);
            assert_eq!(words.len(), n);
            let wrong = (0..n).find(|&i| words[i] != value(i));
            assert!(wrong.is_none(), "{n} cells: cell {wrong:?} differs");
        }
    }
}
