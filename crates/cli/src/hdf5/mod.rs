//! HDF5 files (this crate's `hdf5` feature, over the system HDF5 library):
//! SPH snapshots and initial conditions in the SWIFT/GADGET layout, meshes
//! in Athena++'s `.athdf` layout with an XDMF file beside each.
//!
//! [`install`] hands them to the facade ([`hydrokit::formats`]), after
//! which scenes read `format = "hdf5"` initial conditions and write
//! `output.formats = ["hdf5"]` through the facade's own readers and
//! writers.

mod input;
mod output;

use std::path::Path;

use hydrokit::formats::Hdf5Formats;
use hydrokit::input::{InputError, MeshData, ParticleData};
use hydrokit::output::{OutputError, Table};
use hydrokit::sim::Geometry;

pub use input::{read_mesh_athdf, read_particles_hdf5};
pub use output::{write_mesh_athdf, write_snapshot_hdf5, Hdf5Header};

/// The HDF5 formats, as the facade asks for them.
struct Formats;

impl Hdf5Formats for Formats {
    fn read_particles(
        &self,
        path: &Path,
        dimension: usize,
        swift_h_per_h: f64,
    ) -> Result<ParticleData, InputError> {
        read_particles_hdf5(path, dimension, swift_h_per_h)
    }
    fn read_mesh(&self, path: &Path, dimension: usize) -> Result<MeshData, InputError> {
        read_mesh_athdf(path, dimension)
    }
    fn write_snapshot(
        &self,
        path: &Path,
        time: f64,
        cycle: u64,
        geometry: &Geometry,
        table: &Table,
    ) -> Result<(), OutputError> {
        snapshot(path, time, cycle, geometry, table)
    }
}

/// Installs the HDF5 formats in the facade for the rest of the process
/// (a second call changes nothing).
pub fn install() {
    hydrokit::formats::install_hdf5(&Formats);
}

/// One snapshot in the HDF5 layout of its geometry (see
/// [`hydrokit::output::write_snapshot`]).
fn snapshot(
    path: &Path,
    time: f64,
    cycle: u64,
    geometry: &Geometry,
    table: &Table,
) -> Result<(), OutputError> {
    const POSITIONS: [&str; 3] = ["x", "y", "z"];
    match geometry {
        Geometry::Mesh {
            cells,
            lower,
            upper,
            ..
        } => write_mesh_athdf(path, time, cycle, cells, lower, upper, table),
        Geometry::Particles {
            axes,
            swift_h_per_h,
        } => {
            let mut swift = Table::new();
            let mut box_size = Vec::with_capacity(axes.len());
            for (name, values) in &table.columns {
                let axis = POSITIONS.iter().position(|p| p == name);
                let values = match (axis.and_then(|a| axes.get(a)), name.as_str()) {
                    (Some(Some((lo, hi))), _) if *lo != 0.0 => values
                        .iter()
                        .map(|x| {
                            // Shifted into [0, L): a rounding up to L wraps to 0.
                            let s = x - lo;
                            if s >= hi - lo {
                                0.0
                            } else {
                                s
                            }
                        })
                        .collect(),
                    (_, "h") => values.iter().map(|h| h * swift_h_per_h).collect(),
                    _ => values.clone(),
                };
                swift.push(name, values)?;
            }
            for (a, bounds) in axes.iter().enumerate() {
                box_size.push(match bounds {
                    Some((lo, hi)) => hi - lo,
                    None => table
                        .column(POSITIONS[a])
                        .map_or(1.0, |x| x.iter().fold(f64::MIN_POSITIVE, |m, &v| m.max(v))),
                });
            }
            let header = Hdf5Header {
                time,
                box_size,
                dimension: axes.len(),
                particles: table.len(),
                periodic: axes.iter().all(Option::is_some),
            };
            write_snapshot_hdf5(path, &header, &swift)
        }
    }
}
