//! A map's cell states as bits, for batched ray casts ([`Map::ray_cells`]):
//! two bits a cell and one word a brick, a sixteenth of the map, so that
//! the walks read them from the caches rather than from memory.

use crate::engine::fixed;
use crate::map::{BrickIndex, Map};

/// A map's cells as bits, brick by brick in slot order: which are occupied
/// and which end a ray that unknown cells stop too (occupied or unknown),
/// and what each brick holds: what ray walks read
/// ([`Map::ray_cells`]). It describes the map it was made from, as that
/// map was then.
#[derive(Clone, Debug)]
pub struct RayCells {
    /// Per brick: `words` words of occupied bits, then `words` of occupied
    /// or unknown (a walk reads one of the two: one cache line a brick).
    bits: Vec<u64>,
    words: usize,
    /// Per brick: its [`Entry`].
    entries: Vec<Entry>,
    /// The entries by brick key, when that array is small.
    grid: Option<EntryGrid>,
}

/// A brick as a walk sees it: 0 for no brick (every cell unknown), else
/// `(slot + 1) << 2 | flags` (ANY_OCCUPIED, ALL_KNOWN). One word, so that
/// the walk decides whether to cross a brick from one load. (2^30 bricks
/// would be 2 TiB of cells: slots fit.)
pub(crate) type Entry = u32;

const ANY_OCCUPIED: Entry = 1;
const ALL_KNOWN: Entry = 2;

/// Brick entries in a dense array over the box of the bricks, and their
/// flags alone in another (a quarter the size: what a walk across bricks
/// reads, from the nearest cache).
#[derive(Clone, Debug)]
pub(crate) struct EntryGrid {
    lo: [i64; 3],
    dims: [i64; 3],
    entries: Vec<Entry>,
    flags: Vec<u8>,
}

impl EntryGrid {
    /// Where brick `key` is in the arrays (it may lie outside them).
    #[inline(always)]
    pub(crate) fn cursor(&self, key: [i64; 3]) -> Cursor {
        let at = [0, 1, 2].map(|a| key[a] - self.lo[a]);
        let stride = [1, self.dims[0], self.dims[0] * self.dims[1]];
        Cursor {
            at,
            i: at[0] + at[1] * stride[1] + at[2] * stride[2],
            stride,
        }
    }

    #[inline(always)]
    fn inside(&self, c: &Cursor) -> bool {
        (0..3).all(|a| (c.at[a] as u64) < self.dims[a] as u64)
    }

    #[inline(always)]
    fn entry(&self, key: [i64; 3]) -> Entry {
        let c = self.cursor(key);
        if !self.inside(&c) {
            return 0;
        }
        self.entries[c.i as usize]
    }

    /// The flags of the brick at `c` (an [`Entry`]'s, so [`Stops::passes`]
    /// reads them).
    #[inline(always)]
    pub(crate) fn flags(&self, c: &Cursor) -> Entry {
        if !self.inside(c) {
            return 0;
        }
        self.flags[c.i as usize] as Entry
    }
}

/// A brick's place in an [`EntryGrid`], followed along a walk.
#[derive(Clone, Copy, Debug)]
pub(crate) struct Cursor {
    at: [i64; 3],
    i: i64,
    stride: [i64; 3],
}

impl Cursor {
    /// To the next brick along axis `a` (`step` -1 or 1).
    #[inline(always)]
    pub(crate) fn step(&mut self, a: usize, step: i64) {
        self.at[a] += step;
        self.i += step * self.stride[a];
    }
}

/// Whether a ray crosses a brick whatever cells of it it meets: what
/// [`Stops::passes`] tests, for one way of ending rays.
#[derive(Clone, Copy, Debug)]
pub(crate) struct Stops {
    mask: Entry,
    want: Entry,
    /// Unknown cells end a ray.
    pub unknown: bool,
}

impl Stops {
    pub(crate) fn new(stop_at_unknown: bool) -> Stops {
        match stop_at_unknown {
            // None occupied and all known.
            true => Stops {
                mask: ANY_OCCUPIED | ALL_KNOWN,
                want: ALL_KNOWN,
                unknown: true,
            },
            // None occupied (no brick: none occupied).
            false => Stops {
                mask: ANY_OCCUPIED,
                want: 0,
                unknown: false,
            },
        }
    }

    /// No cell of the brick `entry` ends a ray.
    #[inline]
    pub(crate) fn passes(&self, entry: Entry) -> bool {
        entry & self.mask == self.want
    }
}

impl RayCells {
    /// Whether these bits describe `map` (made from it, as many bricks).
    pub(crate) fn fits(&self, map: &Map) -> bool {
        self.entries.len() == map.index.len()
    }

    /// The dense array of the entries, when there is one.
    #[inline(always)]
    pub(crate) fn grid(&self) -> Option<&EntryGrid> {
        self.grid.as_ref()
    }

    /// The entry of brick `key`, from the dense array or else the map's
    /// index.
    #[inline(always)]
    pub(crate) fn entry(&self, index: &BrickIndex, key: [i64; 3]) -> Entry {
        match &self.grid {
            Some(grid) => grid.entry(key),
            None => self.hashed_entry(index, key),
        }
    }

    #[inline(never)]
    fn hashed_entry(&self, index: &BrickIndex, key: [i64; 3]) -> Entry {
        let key = key.map(i32::try_from);
        match key {
            [Ok(x), Ok(y), Ok(z)] => index.get(&[x, y, z]),
            _ => None,
        }
        .map_or(0, |s| self.entries[s as usize])
    }

    /// The bits of brick `entry` as a walk under `stops` reads them; None
    /// for no brick.
    #[inline]
    pub(crate) fn brick(&self, entry: Entry, stops: Stops) -> Option<BrickBits<'_>> {
        let at = (2 * slot_of(entry)? + stops.unknown as usize) * self.words;
        Some(BrickBits {
            stops: &self.bits[at..at + self.words],
        })
    }

    /// Whether cell `i` of brick `entry` is occupied.
    #[inline]
    pub(crate) fn occupied(&self, entry: Entry, i: usize) -> bool {
        slot_of(entry).is_some_and(|s| {
            let at = 2 * s * self.words + i / 64;
            self.bits[at] & (1u64 << (i % 64)) != 0
        })
    }
}

/// One brick's bits, for a walk through it: the cells that end it.
pub(crate) struct BrickBits<'a> {
    stops: &'a [u64],
}

impl BrickBits<'_> {
    /// Whether the brick's cell `i` ends a ray.
    #[inline]
    pub(crate) fn stops(&self, i: usize) -> bool {
        self.stops[i / 64] & (1u64 << (i % 64)) != 0
    }
}

/// The slot of brick `entry`; None for no brick.
#[inline]
pub(crate) fn slot_of(entry: Entry) -> Option<usize> {
    (entry >> 2).checked_sub(1).map(|s| s as usize)
}

impl Map {
    /// The map's cell states, two bits a cell, in brick slot order, for
    /// [`Map::cast_rays_in`]. A ray walks a few hundred cells; in the map
    /// itself each brick it enters is a cache miss, in this copy (a
    /// sixteenth of the map) mostly not. Made in one pass over the cells.
    pub fn ray_cells(&self) -> RayCells {
        use rayon::prelude::*;
        let per_brick = self.shape.cells_per_brick();
        let words = per_brick.div_ceil(64);
        let l_occupied = self.config.fixed().l_occupied;
        let mut bits = vec![0u64; 2 * words * self.index.keys().len()];
        bits.par_chunks_mut(2 * words)
            .zip(self.cells.par_chunks(per_brick))
            .for_each(|(out, cells)| {
                let (occupied, stops) = out.split_at_mut(words);
                for (i, &v) in cells.iter().enumerate() {
                    let bit = 1u64 << (i % 64);
                    // UNKNOWN is below any threshold.
                    if v > l_occupied {
                        occupied[i / 64] |= bit;
                    }
                    if v > l_occupied || v == fixed::UNKNOWN {
                        stops[i / 64] |= bit;
                    }
                }
            });
        let entries = bits
            .par_chunks(2 * words)
            .enumerate()
            .map(|(slot, b)| {
                let (occupied, stops) = b.split_at(words);
                // No cell unknown: those that end rays are the occupied.
                let all_known = occupied == stops;
                let any_occupied = occupied.iter().any(|&w| w != 0);
                ((slot as Entry + 1) << 2)
                    | (any_occupied as Entry * ANY_OCCUPIED)
                    | (all_known as Entry * ALL_KNOWN)
            })
            .collect::<Vec<_>>();
        let grid = self.brick_box().and_then(|b| self.entry_grid(b, &entries));
        RayCells {
            bits,
            words,
            entries,
            grid,
        }
    }

    /// The entry of every brick of the box `lo..=hi`, in a dense array,
    /// when it is not much larger than the bricks themselves (a walk
    /// crosses a brick every few cells, and a hash lookup each time costs
    /// more than the cells).
    fn entry_grid(&self, (lo, hi): ([i64; 3], [i64; 3]), entries: &[Entry]) -> Option<EntryGrid> {
        let dims = [0, 1, 2].map(|a| hi[a] - lo[a] + 1);
        let volume = dims.iter().try_fold(1i64, |v, &d| v.checked_mul(d))?;
        let keys = self.index.keys();
        if volume > 8 * keys.len() as i64 + (1 << 20) {
            return None;
        }
        let mut grid = vec![0; volume as usize];
        for (k, &entry) in keys.iter().zip(entries) {
            let at = [0, 1, 2].map(|a| k[a] as i64 - lo[a]);
            grid[((at[2] * dims[1] + at[1]) * dims[0] + at[0]) as usize] = entry;
        }
        Some(EntryGrid {
            lo,
            dims,
            flags: grid
                .iter()
                .map(|&e| (e & (ANY_OCCUPIED | ALL_KNOWN)) as u8)
                .collect(),
            entries: grid,
        })
    }
}
