//! hydrokit: every crate of the workspace under one roof, plus what needs
//! more than one of them — scenes, pipeline assembly, outputs and the CLI.

#![forbid(unsafe_code)]
#![warn(missing_docs)]

pub mod output;

pub use hydrokit_exact as exact;
pub use hydrokit_grid as grid;
pub use hydrokit_kernel as kernel;
pub use hydrokit_mesh as mesh;
pub use hydrokit_sph as sph;
pub use hydrokit_time as time;
pub use hydrokit_viscosity as viscosity;

pub mod analysis;
pub mod checkpoint;
pub mod cli;
pub mod formats;
// Initial-condition generators: internal to the pipelines (a scene is the
// public way to ask for initial conditions).
pub(crate) mod ic;
pub mod input;
pub mod mesh_run;
pub mod run;
pub mod scene;
pub mod sim;
pub mod sph_run;

/// The README's example, compiled and run as a doc test.
#[doc = include_str!("../README.md")]
#[cfg(doctest)]
pub struct ReadmeDoctests;
