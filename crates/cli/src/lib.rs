//! The hydrokit command line (`hydrokit run SCENE`, `resume`, `list`,
//! `show`; see [`hydrokit::cli`]) with what needs system libraries, each
//! behind a default-off feature:
//!
//! * `hdf5`: SPH snapshots and initial conditions in the SWIFT/GADGET HDF5
//!   layout, meshes in Athena++'s `.athdf` layout with XDMF (`hdf5`);
//!   needs the system HDF5 library.
//! * `mpi`: `mpirun -np N hydrokit run SCENE` spreads a mesh scene over N
//!   ranks, bit for bit the one-rank files (`distributed`); needs Open MPI.
//!
//! They live here, not in the facade, so that the facade (its pipelines are
//! most of the workspace's compile time) is built once whichever features
//! are on. A program that embeds hydrokit and wants HDF5 files calls
//! `hydrokit_cli::hdf5::install()` once; scenes then read and write
//! `"hdf5"` as any other format.

#![forbid(unsafe_code)]
#![warn(missing_docs)]

#[cfg(feature = "mpi")]
pub mod distributed;
#[cfg(feature = "hdf5")]
pub mod hdf5;
#[cfg(feature = "mpi")]
pub mod transport;

use std::process::ExitCode;

/// The `hydrokit` binary: installs the HDF5 formats (feature `hdf5`),
/// starts MPI (feature `mpi`; under `mpirun` rank 0 runs the command and
/// the other ranks serve its run) and runs [`hydrokit::cli::main_with`].
pub fn main() -> ExitCode {
    #[cfg(feature = "hdf5")]
    hdf5::install();
    #[cfg(feature = "mpi")]
    let start =
        || distributed::Mpi::init().map(|m| Box::new(m) as Box<dyn hydrokit::cli::Distribution>);
    #[cfg(not(feature = "mpi"))]
    let start = || None;
    hydrokit::cli::main_with(&start)
}
