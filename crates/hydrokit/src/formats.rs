//! File formats whose libraries the facade does not link: HDF5 (SWIFT/GADGET
//! particle snapshots and initial conditions, Athena++ `.athdf` meshes).
//!
//! The facade builds with nothing but a Rust toolchain. The HDF5 readers and
//! writers live in `hydrokit-cli` behind its `hdf5` feature (the system HDF5
//! library), which installs them here once at start-up
//! (`hydrokit_cli::hdf5::install`); from then on scenes that read or write
//! `"hdf5"` work through [`crate::input`] and [`crate::output`] as the other
//! formats do. Without them, such a scene is refused when it is checked,
//! with an error that says how to build with HDF5.
//!
//! Keeping the library out of the facade is also what lets a build with
//! HDF5 reuse the facade compiled without it: the pipelines, which are most
//! of the compile time, are not built twice.

use std::path::Path;
use std::sync::OnceLock;

use crate::input::{InputError, MeshData, ParticleData};
use crate::output::{OutputError, Table};
use crate::sim::Geometry;

/// HDF5 input and output, as `hydrokit-cli`'s `hdf5` feature provides them.
pub trait Hdf5Formats: Send + Sync {
    /// Particles from a SWIFT/GADGET-layout file; `swift_h_per_h` converts
    /// the file's SWIFT smoothing lengths to hydrokit's.
    ///
    /// # Errors
    /// An [`InputError`] naming the file, dataset and row.
    fn read_particles(
        &self,
        path: &Path,
        dimension: usize,
        swift_h_per_h: f64,
    ) -> Result<ParticleData, InputError>;

    /// A mesh from an Athena++ `.athdf` file.
    ///
    /// # Errors
    /// An [`InputError`] naming the file, dataset and row.
    fn read_mesh(&self, path: &Path, dimension: usize) -> Result<MeshData, InputError>;

    /// Writes one snapshot: particles in the SWIFT layout, a mesh as
    /// `.athdf` with its XDMF file beside it (`path` + `.xdmf`).
    ///
    /// # Errors
    /// An [`OutputError`] naming the file.
    fn write_snapshot(
        &self,
        path: &Path,
        time: f64,
        cycle: u64,
        geometry: &Geometry,
        table: &Table,
    ) -> Result<(), OutputError>;
}

static HDF5: OnceLock<&'static dyn Hdf5Formats> = OnceLock::new();

/// Installs the HDF5 formats for the rest of the process; false if some
/// were installed before (they stay).
pub fn install_hdf5(formats: &'static dyn Hdf5Formats) -> bool {
    HDF5.set(formats).is_ok()
}

/// The installed HDF5 formats, if any.
pub fn hdf5() -> Option<&'static dyn Hdf5Formats> {
    HDF5.get().copied()
}

/// How to get HDF5, for the errors of a process without it.
pub const NO_HDF5: &str = "HDF5 needs the hydrokit command built with the `hdf5` feature (system HDF5 library; `cargo run --release -p hydrokit-cli --features hdf5 -- run ...`), or, in a program that embeds hydrokit, `hydrokit_cli::hdf5::install()` called first";
