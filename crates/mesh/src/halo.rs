//! One mesh cut into blocks that step together: the Cartesian block
//! decomposition, and the [`Halo`] a block's solver exchanges its ghost
//! cells and global reductions through.
//!
//! A block is an ordinary mesh of its own cells with the ghost layers of
//! its scheme. Before every sweep that reads ghosts (each stage of each
//! scheme: van Leer's predictor and corrector, every Runge–Kutta stage),
//! the solver fills the sides on the mesh's boundary from the boundary
//! condition and asks its `Halo` for the sides that border another block:
//! the `g` cells next to each such side go across, and the neighbour's `g`
//! cells come back, axis by axis (axis 0 first, over every stored row, so
//! the later axes carry the corners as the one-block fill does). A block
//! then computes the same face fluxes from the same values as the whole
//! mesh would, and its cells get the same bits. How the values travel is
//! not this crate's business: the `hydrokit` facade moves them over MPI,
//! this crate's tests over threads.

use crate::MeshError;

/// Where a block lies in the whole mesh, and which of its sides border
/// another block.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Block<const D: usize> {
    /// Cells per axis of the whole mesh.
    pub whole: [usize; D],
    /// The whole mesh's index of the block's first cell.
    pub offset: [usize; D],
    /// The block's own cells per axis.
    pub n: [usize; D],
    /// Per axis, whether the side below (0) and above (1) borders another
    /// block (the others take the mesh's boundary condition; a periodic
    /// axis that is not cut is filled by the block itself).
    pub neighbour: [[bool; 2]; D],
}

impl<const D: usize> Block<D> {
    /// The whole mesh's flat index (x fastest) of the cell at the block's
    /// own index `local`.
    pub fn global_flat(&self, local: [usize; D]) -> u64 {
        let mut flat = 0u64;
        let mut stride = 1u64;
        for d in 0..D {
            flat += (self.offset[d] + local[d]) as u64 * stride;
            stride *= self.whole[d] as u64;
        }
        flat
    }

    /// The block's index of whole-mesh cell `global`, counted from the
    /// block's first cell (negative or ≥ n outside the block; no periodic
    /// wrap).
    pub fn local_of(&self, global: u64) -> [i64; D] {
        let mut rest = global;
        std::array::from_fn(|d| {
            let i = rest % self.whole[d] as u64;
            rest /= self.whole[d] as u64;
            i as i64 - self.offset[d] as i64
        })
    }
}

/// A Cartesian decomposition of a mesh into `parts[d]` blocks along each
/// axis, numbered x fastest; the cells of an axis are shared out as evenly
/// as they go, the first blocks taking one more where they do not divide.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Decomposition<const D: usize> {
    whole: [usize; D],
    parts: [usize; D],
    periodic: [bool; D],
}

impl<const D: usize> Decomposition<D> {
    /// The decomposition of a mesh of `whole` cells into `blocks` blocks
    /// with the least total cut surface (the cells a step exchanges), each
    /// axis cut into pieces of at least `min_cells` cells (the scheme's
    /// ghost width: a block sends only its own cells). Among equal
    /// surfaces the cut that puts more blocks on the later axes wins (their
    /// slabs are whole rows, contiguous in memory).
    pub fn new(
        whole: [usize; D],
        blocks: usize,
        periodic: [bool; D],
        min_cells: usize,
    ) -> Result<Self, MeshError> {
        if blocks == 0 {
            return Err(MeshError::Decomposition(format!(
                "0 blocks asked for a mesh of {whole:?} cells"
            )));
        }
        let min_cells = min_cells.max(1);
        let mut best: Option<([usize; D], u128)> = None;
        let mut parts = [1usize; D];
        fn search<const D: usize>(
            d: usize,
            left: usize,
            parts: &mut [usize; D],
            whole: &[usize; D],
            min_cells: usize,
            best: &mut Option<([usize; D], u128)>,
        ) {
            if d == D - 1 {
                parts[d] = left;
                if (0..D).any(|e| whole[e] / parts[e] < min_cells) {
                    return;
                }
                // Cut surface: every cut plane across axis e has the cells
                // of the other axes.
                let cells: u128 = whole.iter().map(|&w| w as u128).product();
                let surface: u128 = (0..D)
                    .map(|e| (parts[e] as u128 - 1) * cells / whole[e] as u128)
                    .sum();
                let better = match best {
                    None => true,
                    Some((b, s)) => {
                        surface < *s
                            || (surface == *s && parts.iter().rev().cmp(b.iter().rev()).is_gt())
                    }
                };
                if better {
                    *best = Some((*parts, surface));
                }
                return;
            }
            for p in 1..=left {
                if left.is_multiple_of(p) {
                    parts[d] = p;
                    search(d + 1, left / p, parts, whole, min_cells, best);
                }
            }
        }
        search(0, blocks, &mut parts, &whole, min_cells, &mut best);
        match best {
            Some((parts, _)) => Ok(Self {
                whole,
                parts,
                periodic,
            }),
            None => Err(MeshError::Decomposition(format!(
                "a mesh of {whole:?} cells cannot be cut into {blocks} blocks of at least {min_cells} cells per axis (the scheme's ghost width)"
            ))),
        }
    }

    /// Blocks along each axis.
    pub fn parts(&self) -> [usize; D] {
        self.parts
    }

    /// Number of blocks.
    pub fn blocks(&self) -> usize {
        self.parts.iter().product()
    }

    /// The grid coordinates of block `b`.
    fn coords(&self, b: usize) -> [usize; D] {
        let mut rest = b;
        std::array::from_fn(|d| {
            let c = rest % self.parts[d];
            rest /= self.parts[d];
            c
        })
    }

    /// Block `b` (0 ≤ b < [`Decomposition::blocks`]).
    pub fn block(&self, b: usize) -> Block<D> {
        let c = self.coords(b);
        let mut offset = [0; D];
        let mut n = [0; D];
        let mut neighbour = [[false; 2]; D];
        for d in 0..D {
            let (q, r) = (self.whole[d] / self.parts[d], self.whole[d] % self.parts[d]);
            n[d] = q + usize::from(c[d] < r);
            offset[d] = c[d] * q + c[d].min(r);
            let cut = self.parts[d] > 1;
            neighbour[d] = [
                cut && (c[d] > 0 || self.periodic[d]),
                cut && (c[d] + 1 < self.parts[d] || self.periodic[d]),
            ];
        }
        Block {
            whole: self.whole,
            offset,
            n,
            neighbour,
        }
    }

    /// The block beyond side `side` (0 below, 1 above) of axis `axis` of
    /// block `b`, if one borders it there.
    pub fn neighbour(&self, b: usize, axis: usize, side: usize) -> Option<usize> {
        let mut c = self.coords(b);
        let p = self.parts[axis];
        if !self.block(b).neighbour[axis][side] {
            return None;
        }
        c[axis] = if side == 0 {
            (c[axis] + p - 1) % p
        } else {
            (c[axis] + 1) % p
        };
        let mut flat = 0;
        let mut stride = 1;
        for d in 0..D {
            flat += c[d] * stride;
            stride *= self.parts[d];
        }
        Some(flat)
    }
}

/// What joins one block's solver to the others (see the module text).
/// Every block calls the methods in the same order with matching sizes.
pub trait Halo<const D: usize> {
    /// This block.
    fn block(&self) -> Block<D>;

    /// Sends `send[s]` (the cells next to side `s` of `axis`, 0 below and
    /// 1 above) to the block beyond that side, and fills `recv[s]` with
    /// what that block sent across the same face. Sides without a
    /// neighbour have empty slices.
    fn exchange(
        &mut self,
        axis: usize,
        send: [&[f64]; 2],
        recv: [&mut [f64]; 2],
    ) -> Result<(), MeshError>;

    /// The minimum of `value` over all blocks (a global reduction; exact,
    /// so the same on every block whatever their number).
    fn min(&mut self, value: u64) -> Result<u64, MeshError>;
}

/// The neighbour sides of `halo`'s block, or none without one.
pub(crate) fn skip_of<const D: usize>(halo: &Option<&mut dyn Halo<D>>) -> [[bool; 2]; D] {
    halo.as_ref()
        .map_or([[false; 2]; D], |h| h.block().neighbour)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn blocks_tile_the_mesh_and_neighbours_agree() {
        let dec = Decomposition::<2>::new([10, 7], 6, [true, false], 2).unwrap();
        assert_eq!(dec.blocks(), 6);
        let mut covered = [0u8; 70];
        for b in 0..dec.blocks() {
            let blk = dec.block(b);
            for j in 0..blk.n[1] {
                for i in 0..blk.n[0] {
                    covered[blk.global_flat([i, j]) as usize] += 1;
                }
            }
            for axis in 0..2 {
                for side in 0..2 {
                    if let Some(o) = dec.neighbour(b, axis, side) {
                        // The neighbour sees this block across the same face.
                        assert_eq!(dec.neighbour(o, axis, 1 - side), Some(b));
                        // Faces match cell for cell on the other axis.
                        let other = 1 - axis;
                        assert_eq!(dec.block(o).n[other], blk.n[other]);
                    }
                }
            }
        }
        assert!(covered.iter().all(|&c| c == 1));
    }

    #[test]
    fn least_surface_cut() {
        // 64² on 4 blocks: 2 × 2 (cut surface 128) beats 1 × 4 (192).
        let dec = Decomposition::<2>::new([64, 64], 4, [false; 2], 2).unwrap();
        assert_eq!(dec.parts(), [2, 2]);
        // A long thin mesh is cut across its length.
        let dec = Decomposition::<2>::new([256, 8], 4, [false; 2], 2).unwrap();
        assert_eq!(dec.parts(), [4, 1]);
        // 3 blocks of 1-D: the first takes the remainder.
        let dec = Decomposition::<1>::new([10], 3, [false], 2).unwrap();
        let n: Vec<_> = (0..3).map(|b| dec.block(b).n[0]).collect();
        assert_eq!(n, vec![4, 3, 3]);
        assert_eq!(dec.block(1).offset, [4]);
        assert_eq!(dec.block(0).neighbour, [[false, true]]);
    }

    #[test]
    fn too_small_a_mesh_is_refused() {
        let e = Decomposition::<1>::new([5], 4, [false], 2).unwrap_err();
        assert!(e.to_string().contains("cannot be cut into 4 blocks"), "{e}");
    }
}
