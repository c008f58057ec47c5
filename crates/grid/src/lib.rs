//! Neighbour finding for SPH: a cell-linked-list grid over a nested
//! hierarchy of cells, in boxes periodic or open per axis, for 1-, 2- and
//! 3-D, with a search radius per particle.
//!
//! * [`NeighbourGrid::build`] bins particles by counting sort into CSR
//!   arrays (cell offsets and particle indices in cell order), O(N), with
//!   the key computation and the in-cell ordering parallel;
//! * gather queries (|r_ij| < r_i, for density and h) and symmetric queries
//!   (|r_ij| < max(r_i, r_j), for forces), one particle at a time or all in
//!   parallel with rayon, lock-free, allocation-free;
//! * [`NeighbourGrid::order`], the cell-order permutation for reordering
//!   particle arrays;
//! * [`Skin`], the Verlet-skin test that says when a rebuild is due.
//! * [`Domains`], [`KeySpace`] and [`HaloMap`], for runs on many ranks:
//!   the Morton curve cut into contiguous pieces of equal measured work,
//!   and the particles each rank must send the others (a superset of the
//!   true halo, from each rank's own particles and the others' reach).
//!
//! ```
//! use hydrokit_grid::{NeighbourGrid, SimBox};
//! use nalgebra::Vector2;
//!
//! let simbox = SimBox::<2>::periodic([0.0; 2], [1.0; 2])?;
//! let x = vec![Vector2::new(0.05, 0.5), Vector2::new(0.95, 0.5), Vector2::new(0.5, 0.5)];
//! let r = vec![0.2; 3];
//! let grid = NeighbourGrid::build(&simbox, &x, &r, 0.0)?;
//! let mut found = Vec::new();
//! grid.gather_one(&x, &r, 0, |j, dx, dist| found.push((j, dx.x, dist)))?;
//! found.sort_by_key(|f| f.0);
//! assert_eq!(found.len(), 2); // itself and particle 1, across the periodic face
//! assert!((found[1].1 - 0.1).abs() < 1e-12);
//! # Ok::<(), hydrokit_grid::GridError>(())
//! ```

#![forbid(unsafe_code)]
#![warn(missing_docs)]

mod domain;
mod error;
mod grid;
mod morton;
mod simbox;
mod skin;

pub use domain::{merge_histograms, Domains, HaloMap, KeySpace};
pub use error::GridError;
pub use grid::{
    permuted, CellPairs, GridLayout, GridSummary, NeighbourGrid, PairChunk, PairSweep, Pruned,
    PAIR_CHUNK,
};
pub use simbox::{Axis, SimBox};
pub use skin::{max_displacement, GridBuild, GridCache, GridCacheState, Skin};

/// The README's example, compiled and run as a doc test.
#[doc = include_str!("../README.md")]
#[cfg(doctest)]
pub struct ReadmeDoctests;
