//! A per-scan task's bitsets (see `per_scan`, step 1), and the one-ray
//! walk that sets them when they are not dense (the lanes' walk, for dense
//! bits, is in `lanes`; `walkers` picks between them).

use super::window::Window;
use crate::engine::contract::FixedRay;
use crate::engine::contract::EMPTY;
use crate::engine::fixed::FRAC_BITS;
use crate::engine::key::{BrickKey, BrickShape};
use crate::engine::stages::common::Walk;

/// Most bricks a task's dense window spans (4 MiB of slots); bricks of a
/// larger box are found in a hash map.
const WINDOW_CAP: usize = 1 << 20;

/// Most bricks a task's box may span for its bits to be dense over it: 2
/// MiB of bits (3D) for the box of a lidar's quadrant at 0.1 m and 20 m.
/// Larger boxes keep bits for the bricks their rays enter.
const DENSE_CAP: usize = 1 << 14;

/// The cells one task's rays saw in one scan, as bitsets per brick (bit `i`
/// of a brick is its cell `i` in the map's order, x fastest).
///
/// The bits are dense over the task's box of bricks when it is small enough
/// (walked by the lanes, `lanes`): a cell's bit is found by arithmetic, and
/// the bricks entered are listed after the walk ([`Bits::collect`]).
/// Otherwise they are kept for each brick as its first ray enters it, found
/// through the window (walked one ray at a time, [`Bits::walk`]).
#[derive(Default)]
pub struct Bits {
    window: Window,
    /// The bricks entered; brick `b`'s bits are words `at[b]..` of `free`
    /// and `hit`.
    pub keys: Vec<BrickKey>,
    at: Vec<usize>,
    free: Vec<u64>,
    hit: Vec<u64>,
    /// Dense bits only: per brick of the box, whether a miss ray ended in
    /// it (the walk enters a miss ray's end cell but sets no bit there).
    ends: Vec<u64>,
    dense: bool,
    log2: [u32; 3],
    /// Words of a brick's bits.
    pub words: usize,
}

impl Bits {
    pub fn reset(&mut self, shape: &BrickShape, lo: [i32; 3], hi: [i32; 3]) {
        // Dense bits are cleared where the last scan set them.
        if self.dense {
            for &a in &self.at {
                self.free[a..a + self.words].fill(0);
                self.hit[a..a + self.words].fill(0);
            }
            if let Some(trash) = self.free.last_mut() {
                *trash = 0;
            }
        } else {
            self.free.clear();
            self.hit.clear();
        }
        self.window.reset(lo, hi, WINDOW_CAP);
        self.keys.clear();
        self.at.clear();
        self.log2 = shape.log2;
        self.words = shape.cells_per_brick().div_ceil(64);
        let volume = self.window.slots.len();
        self.dense = self.window.is_dense() && volume <= DENSE_CAP;
        if self.dense {
            // One more word: the trash that idle lanes set.
            self.free.resize(volume * self.words + 1, 0);
            self.hit.resize(volume * self.words + 1, 0);
            self.ends.clear();
            self.ends.resize(volume.div_ceil(64), 0);
        } else {
            self.free.clear();
            self.hit.clear();
        }
    }

    /// Whether the bits are dense over the box (walked by the lanes).
    pub fn is_dense(&self) -> bool {
        self.dense
    }

    /// The number of brick `k` in this task, given bitsets when new.
    #[inline(always)]
    fn enter(&mut self, k: BrickKey) -> u32 {
        let b = self.window.get(k);
        if b != EMPTY {
            return b;
        }
        self.add(k)
    }

    /// `enter` for the brick a step moved into, at `pos` in a dense window.
    #[inline(always)]
    fn next(&mut self, dense: bool, pos: usize, k: BrickKey) -> u32 {
        if !dense {
            return self.enter(k);
        }
        match self.window.slots[pos] {
            EMPTY => self.add(k),
            b => b,
        }
    }

    #[inline(never)]
    fn add(&mut self, k: BrickKey) -> u32 {
        let b = self.keys.len() as u32;
        self.keys.push(k);
        self.at.push(self.free.len());
        self.free.resize(self.free.len() + self.words, 0);
        self.hit.resize(self.hit.len() + self.words, 0);
        self.window.set(k, b);
        b
    }

    pub fn find(&self, k: BrickKey) -> Option<u32> {
        Some(self.window.get(k)).filter(|&b| b != EMPTY)
    }

    pub fn brick(&self, b: u32) -> (&[u64], &[u64]) {
        let r = self.at[b as usize]..self.at[b as usize] + self.words;
        (&self.free[r.clone()], &self.hit[r])
    }

    /// Dense bits: the bit of cell `c`, and the bit index's stride of a
    /// brick along each axis in bricks.
    #[inline]
    pub fn dense_index(&self, c: [i32; 3]) -> Option<(usize, [usize; 3])> {
        debug_assert!(self.dense);
        let lg = self.log2;
        let shape = BrickShape { log2: lg };
        let pos = self.window.position(shape.brick_of(c))?;
        let local = (0..3).fold(0, |i, a| {
            let shift = lg[..a].iter().sum::<u32>();
            i | ((c[a] as usize) & ((1 << lg[a]) - 1)) << shift
        });
        let d = self.window.dims.map(|d| d as usize);
        Some((
            pos << (lg[0] + lg[1] + lg[2]) | local,
            [1, d[0], d[0] * d[1]],
        ))
    }

    /// Dense bits: the bit index's stride of a brick along each axis in
    /// bricks (as `dense_index` gives it).
    pub fn dense_stride(&self) -> [usize; 3] {
        let d = self.window.dims.map(|d| d as usize);
        [1, d[0], d[0] * d[1]]
    }

    /// Dense bits: the box's first brick and its size in bricks.
    pub fn dense_box(&self) -> ([i32; 3], [u32; 3]) {
        (self.window.min, self.window.dims)
    }

    /// Log2 of the brick's cells along each axis.
    pub fn log2(&self) -> [u32; 3] {
        self.log2
    }

    /// Dense bits: the bit idle lanes set, past the box's.
    pub fn trash_bit(&self) -> i32 {
        ((self.free.len() - 1) * 64) as i32
    }

    /// Dense bits: sets the `free` bits of cells given as their words and
    /// bits in them (`words[s][l]`, `bits[s][l]`).
    ///
    /// The lanes' walk sets a bit a step, so this is most of its work: the
    /// words and bits come from the steps' vector operations, their bound
    /// is one vector loop, and a cell costs its `or` alone.
    #[inline(always)]
    pub fn set_free<const L: usize>(&mut self, words: &[[u32; L]], bits: &[[u64; L]]) {
        let top = words.iter().flatten().fold(0, |m, &w| m.max(w));
        assert!(
            (top as usize) < self.free.len(),
            "the lanes' cells lie in their box"
        );
        for (w, b) in words.iter().zip(bits) {
            for (&w, &b) in w.iter().zip(b) {
                // SAFETY: w <= top < len (checked above).
                unsafe { *self.free.get_unchecked_mut(w as usize) |= b };
            }
        }
    }

    /// [`Bits::set_free`], or with `PACK` (set only where the CPU has
    /// AVX-512) [`Bits::set_free_packed`] with room `packed`.
    #[inline(always)]
    #[cfg_attr(not(target_arch = "x86_64"), allow(unused_variables))]
    pub fn set_free_lanes<const L: usize, const PACK: bool>(
        &mut self,
        words: &[[u32; L]],
        bits: &[[u64; L]],
        packed: (&mut [u32], &mut [u64]),
    ) {
        #[cfg(target_arch = "x86_64")]
        if PACK {
            let (w, b) = (words.as_flattened(), bits.as_flattened());
            // SAFETY: PACK is only set on CPUs with the features.
            return unsafe { self.set_free_packed(w, b, packed.0, packed.1) };
        }
        self.set_free(words, bits)
    }

    /// Dense bits: [`Bits::set_free`] of words and bits given flat
    /// (`words[i]`, `bits[i]`), in vector registers 16 at a time: the
    /// entries whose bits are 0 (most of those the lanes give, see
    /// `lanes::steps`) are packed out of a register before it is stored,
    /// and only the rest cost an `or` into memory.
    ///
    /// `pw` and `pb` are room for the packed entries (16 more than
    /// `words`: each store writes a whole register).
    ///
    /// # Safety
    /// The CPU has the features (`super::has_avx512`).
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx512f,avx512bw,avx512vl,avx512dq,popcnt")]
    pub unsafe fn set_free_packed(
        &mut self,
        words: &[u32],
        bits: &[u64],
        pw: &mut [u32],
        pb: &mut [u64],
    ) {
        use std::arch::x86_64::*;
        const N: usize = 16;
        assert!(
            words.len() == bits.len()
                && words.len().is_multiple_of(N)
                && pw.len() >= words.len() + N
                && pb.len() >= words.len() + N,
            "the lanes give whole vectors of cells, with room to pack them"
        );
        let top = words.iter().fold(0, |m, &w| m.max(w));
        assert!(
            (top as usize) < self.free.len(),
            "the lanes' cells lie in their box"
        );
        let mut n = 0;
        for (w, b) in words.chunks_exact(N).zip(bits.chunks_exact(N)) {
            // SAFETY: w and b hold N entries; n + N <= words.len() + N (n
            // counts at most the entries before these).
            unsafe {
                let wv = _mm512_loadu_si512(w.as_ptr().cast());
                let lo = _mm512_loadu_si512(b.as_ptr().cast());
                let hi = _mm512_loadu_si512(b.as_ptr().add(8).cast());
                let (ml, mh) = (
                    _mm512_test_epi64_mask(lo, lo),
                    _mm512_test_epi64_mask(hi, hi),
                );
                let m = ml as u16 | (mh as u16) << 8;
                let nl = ml.count_ones() as usize;
                _mm512_storeu_si512(
                    pw.as_mut_ptr().add(n).cast(),
                    _mm512_maskz_compress_epi32(m, wv),
                );
                _mm512_storeu_si512(
                    pb.as_mut_ptr().add(n).cast(),
                    _mm512_maskz_compress_epi64(ml, lo),
                );
                _mm512_storeu_si512(
                    pb.as_mut_ptr().add(n + nl).cast(),
                    _mm512_maskz_compress_epi64(mh, hi),
                );
                n += m.count_ones() as usize;
            }
        }
        for (&w, &b) in pw[..n].iter().zip(&pb[..n]) {
            // SAFETY: w <= top < len (checked above).
            unsafe { *self.free.get_unchecked_mut(w as usize) |= b };
        }
    }

    /// Dense bits: sets the `free` bits of word `w` (at most the trash
    /// word) that are set in `b`.
    pub fn or_free(&mut self, w: u32, b: u64) {
        self.free[w as usize] |= b;
    }

    /// Dense bits: the end cell of ray `r` (bit `end`), as [`Bits::walk`]
    /// treats it.
    pub fn end_ray(&mut self, r: &FixedRay, end: usize) {
        match End::of(r) {
            End::Entered => {
                let b = end >> (self.log2.iter().sum::<u32>());
                set(&mut self.ends, b);
            }
            End::Hit => set(&mut self.hit, end),
            End::Tail(c) => {
                set(&mut self.free, end);
                let (i, _) = self
                    .dense_index(c)
                    .expect("a ray's cells lie in its task's box");
                set(&mut self.hit, i);
            }
        }
    }

    /// Dense bits: ray `r` walked cell by cell with crossing counts.
    pub fn walk_exact(&mut self, r: &FixedRay) {
        let mut w = Walk::start(r.origin, r.end, [FRAC_BITS; 3]);
        loop {
            let (i, _) = self
                .dense_index(w.cell())
                .expect("a ray's cells lie in its task's box");
            if w.done() {
                return self.end_ray(r, i);
            }
            set(&mut self.free, i);
            w.step();
        }
    }

    /// Dense bits: lists the bricks entered (those with a bit set, or a
    /// miss ray's end), x fastest.
    pub fn collect(&mut self) {
        let words = self.words;
        let d = self.window.dims.map(|d| d as i32);
        let lo = self.window.min;
        let mut pos = 0;
        for z in 0..d[2] {
            for y in 0..d[1] {
                for x in 0..d[0] {
                    let a = pos * words;
                    let set = self.free[a..a + words]
                        .iter()
                        .chain(&self.hit[a..a + words])
                        .fold(0, |o, w| o | w)
                        != 0;
                    if set || (self.ends[pos >> 6] >> (pos & 63)) & 1 != 0 {
                        self.window.slots[pos] = self.keys.len() as u32;
                        self.keys.push([lo[0] + x, lo[1] + y, lo[2] + z]);
                        self.at.push(a);
                    }
                    pos += 1;
                }
            }
        }
    }

    /// Sets the bits of one ray: `hit` for its measured cell, `free` for
    /// every other cell but a miss ray's end cell (which only has its brick
    /// entered, as the stages allocate it).
    ///
    /// The walk's state is its error terms, its crossings left
    /// per axis and one bit index (the brick's bits, then the cell's in the
    /// brick), so it stays in registers: a step adds to the index, and a
    /// step out of a brick flips the local coordinate of that axis (from
    /// its last value to its first) and finds the next brick in the window.
    // The hot walk is one piece: split into calls, its state would leave the
    // registers on every step.
    #[allow(clippy::too_many_lines)]
    #[inline(never)]
    pub fn walk<
        const LX: u32,
        const LY: u32,
        const LZ: u32,
        const PX: bool,
        const PY: bool,
        const PZ: bool,
    >(
        &mut self,
        ray: &FixedRay,
    ) {
        let shape = BrickShape { log2: [LX, LY, LZ] };
        let lg = shape.log2;
        let walk = Walk::start(ray.origin, ray.end, [FRAC_BITS; 3]);
        // The directions as constants (an axis the ray does not move along
        // takes either: it is never stepped).
        let sign = |p: bool| if p { 1 } else { -1 };
        let [dx, dy, dz] = [sign(PX), sign(PY), sign(PZ)];
        let moves = walk.direction().map(|d| d != 0);
        let (_, [mut exy, mut exz, mut eyz], de) = walk.parts();
        let [ux_ady, ux_adz, uy_adx, uy_adz, uz_adx, uz_ady] = de;
        let c = walk.cell();
        let mut brick = shape.brick_of(c);
        // Per axis: the local coordinate's bits in the index, what a step
        // adds to the index, and the local coordinate a step leaves from.
        let shifts = [0, lg[0], lg[0] + lg[1]];
        let mask = [0, 1, 2].map(|a| ((1usize << lg[a]) - 1) << shifts[a]);
        let d = [dx, dy, dz];
        let [ax, ay, az] = [0, 1, 2].map(|a| ((d[a] as isize) << shifts[a]) as usize);
        let [ex, ey, ez] = [0, 1, 2].map(|a| if d[a] > 0 { mask[a] } else { 0 });
        let [mx, my, mz] = mask;
        let local =
            |c: [i32; 3]| (0..3).fold(0, |i, a| i | ((c[a] as usize) << shifts[a]) & mask[a]);
        let bits = 1usize << (LX + LY + LZ);
        let mut bit = self.enter(brick) as usize * bits + local(c);
        // The brick's place in a dense window, followed from brick to brick
        // (the task's box holds every brick of its rays).
        let dense = self.window.is_dense();
        let mut pos = self.window.position(brick).unwrap_or(0);
        let wd = self.window.dims.map(|d| d as isize);
        let [px, py, pz] = [
            dx as isize,
            dy as isize * wd[0],
            dz as isize * wd[0] * wd[1],
        ];
        // The bits of the word the walk is in gather in a register; the
        // word goes to memory when the walk leaves it (a step along x or y
        // inside a brick never does: a word holds whole rows of x). An `or`
        // into memory per cell would chain each cell on the last one's store.
        let (mut word, mut acc) = (bit >> 6, 0u64);
        let rows_in_word = lg[0] <= 6;
        let planes_in_word = lg[0] + lg[1] <= 6;
        // Error terms that decide for an axis the ray does not move along:
        // a static axis always loses. Then, until the last two steps, the
        // walk needs no crossings-left counts: an axis whose crossings are
        // used up crosses next at t >= 1, after every crossing left but
        // those at t = 1 exactly, and at most two of those can be left.
        const BIG: i64 = 1 << 62;
        let decide = |a: bool, b: bool, e: i64| match (a, b) {
            (false, _) => BIG,
            (_, false) => -BIG,
            _ => e,
        };
        let [mvx, mvy, mvz] = moves;
        (exy, exz, eyz) = (
            decide(mvx, mvy, exy),
            decide(mvx, mvz, exz),
            decide(mvy, mvz, eyz),
        );
        let steps = walk.steps_left();
        // Crossings left per axis: kept only for the last two steps, which
        // count them from the cell the walk is in.
        let mut n = [0i64; 3];
        macro_rules! step {
            ($x:expr, $y:expr, $count:expr) => {{
                acc |= 1 << (bit & 63);
                if $x {
                    if $count {
                        n[0] -= 1;
                    }
                    exy += ux_ady;
                    exz += ux_adz;
                    if bit & mx == ex {
                        brick[0] += dx;
                        pos = pos.wrapping_add(px as usize);
                        bit = self.next(dense, pos, brick) as usize * bits
                            + ((bit & (bits - 1)) ^ mx);
                    } else {
                        bit = bit.wrapping_add(ax);
                        if rows_in_word {
                            continue;
                        }
                    }
                } else if $y {
                    if $count {
                        n[1] -= 1;
                    }
                    exy -= uy_adx;
                    eyz += uy_adz;
                    if bit & my == ey {
                        brick[1] += dy;
                        pos = pos.wrapping_add(py as usize);
                        bit = self.next(dense, pos, brick) as usize * bits
                            + ((bit & (bits - 1)) ^ my);
                    } else {
                        bit = bit.wrapping_add(ay);
                        if planes_in_word {
                            continue;
                        }
                    }
                } else {
                    if $count {
                        n[2] -= 1;
                    }
                    exz -= uz_adx;
                    eyz -= uz_ady;
                    if bit & mz == ez {
                        brick[2] += dz;
                        pos = pos.wrapping_add(pz as usize);
                        bit = self.next(dense, pos, brick) as usize * bits
                            + ((bit & (bits - 1)) ^ mz);
                    } else {
                        bit = bit.wrapping_add(az);
                    }
                }
                if bit >> 6 != word {
                    self.free[word] |= acc;
                    (word, acc) = (bit >> 6, 0);
                }
            }};
        }
        for _ in 0..steps.saturating_sub(2) {
            step!(exy <= 0 && exz <= 0, eyz <= 0, false);
        }
        // The crossings left, from the cell the walk is in.
        let end = ray.end.map(|v| v >> FRAC_BITS);
        let at = |a: usize| (brick[a] << lg[a]) + ((bit & mask[a]) >> shifts[a]) as i32;
        n = [0, 1, 2].map(|a| (end[a] - at(a)).unsigned_abs() as i64);
        for _ in steps.saturating_sub(2)..steps {
            step!(
                n[0] > 0 && (n[1] == 0 || exy <= 0) && (n[2] == 0 || exz <= 0),
                n[1] > 0 && (n[2] == 0 || eyz <= 0),
                true
            );
        }
        self.free[word] |= acc;
        match End::of(ray) {
            // The walk entered the end cell's brick.
            End::Entered => {}
            End::Hit => set(&mut self.hit, bit),
            End::Tail(c) => {
                set(&mut self.free, bit);
                let bit = self.enter(shape.brick_of(c)) as usize * bits + local(c);
                set(&mut self.hit, bit);
            }
        }
    }
}

/// Sets bit `i` of `words`.
#[inline(always)]
fn set(words: &mut [u64], i: usize) {
    words[i >> 6] |= 1 << (i & 63);
}

/// What a ray's end cell gets, besides its brick being entered.
enum End {
    /// Nothing: a miss ray's end cell is not updated.
    Entered,
    /// The hit.
    Hit,
    /// A free pass, and the hit goes to this cell short of it: the Gaussian
    /// model walks past the measured cell (found by walking again).
    Tail([i32; 3]),
}

impl End {
    #[inline]
    fn of(r: &FixedRay) -> End {
        if !r.is_hit() {
            return End::Entered;
        }
        if r.hit_step as u64 + 1 == r.cell_count() {
            return End::Hit;
        }
        End::tail(r)
    }

    /// The Gaussian model's case, found by walking again.
    #[cold]
    #[inline(never)]
    fn tail(r: &FixedRay) -> End {
        let mut w = Walk::start(r.origin, r.end, [FRAC_BITS; 3]);
        for _ in 0..r.hit_step {
            w.step();
        }
        End::Tail(w.cell())
    }
}
