//! Cell and brick keys and the world <-> grid transform.
//!
//! A cell key is the integer cell index `floor(world / resolution)` on each
//! axis. Bricks are fixed blocks of cells with power-of-two edges, so a brick
//! key is `cell >> log2` (an arithmetic shift: floor for negative cells too)
//! and a cell's place inside its brick is the low bits.

use serde::{Deserialize, Serialize};

/// A cell's integer coordinates: `floor(world / resolution)` per axis.
pub type CellKey = [i32; 3];
/// A brick's integer coordinates: a cell key shifted right by the brick shape.
pub type BrickKey = [i32; 3];

/// Brick edge lengths as log2 per axis.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub struct BrickShape {
    /// log2 of the brick's edge in cells, per axis.
    pub log2: [u32; 3],
}

impl BrickShape {
    /// 32 x 32 x 1 cells: a 2D map is one cell thick.
    pub const TWO_D: BrickShape = BrickShape { log2: [5, 5, 0] };
    /// 8 x 8 x 8 cells.
    pub const THREE_D: BrickShape = BrickShape { log2: [3, 3, 3] };

    /// Cells in one brick.
    pub fn cells_per_brick(&self) -> usize {
        1 << (self.log2[0] + self.log2[1] + self.log2[2])
    }

    /// Edge of a brick along `axis`, in cells.
    pub fn edge(&self, axis: usize) -> i32 {
        1 << self.log2[axis]
    }

    /// The brick holding `cell`.
    pub fn brick_of(&self, cell: CellKey) -> BrickKey {
        [
            cell[0] >> self.log2[0],
            cell[1] >> self.log2[1],
            cell[2] >> self.log2[2],
        ]
    }

    /// Index of a cell inside its brick: x fastest, then y, then z.
    pub fn index_in_brick(&self, cell: CellKey) -> usize {
        let m = |a: usize| (cell[a] & ((1 << self.log2[a]) - 1)) as usize;
        m(0) | (m(1) << self.log2[0]) | (m(2) << (self.log2[0] + self.log2[1]))
    }

    /// The cell at `index` inside `brick` (inverse of `index_in_brick`).
    pub fn cell_at(&self, brick: BrickKey, index: usize) -> CellKey {
        let [bx, by, bz] = self.log2;
        let lx = (index & ((1 << bx) - 1)) as i32;
        let ly = ((index >> bx) & ((1 << by) - 1)) as i32;
        let lz = ((index >> (bx + by)) & ((1 << bz) - 1)) as i32;
        [
            (brick[0] << bx) + lx,
            (brick[1] << by) + ly,
            (brick[2] << bz) + lz,
        ]
    }
}

/// Cell key of a world point.
pub fn cell_of(p: [f64; 3], resolution: f64) -> CellKey {
    [
        (p[0] / resolution).floor() as i32,
        (p[1] / resolution).floor() as i32,
        (p[2] / resolution).floor() as i32,
    ]
}

/// World coordinates of a cell's centre.
pub fn cell_center(c: CellKey, resolution: f64) -> [f64; 3] {
    [
        (c[0] as f64 + 0.5) * resolution,
        (c[1] as f64 + 0.5) * resolution,
        (c[2] as f64 + 0.5) * resolution,
    ]
}
