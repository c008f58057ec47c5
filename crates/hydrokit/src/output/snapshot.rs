//! One snapshot in every format a scene asks for.

use std::path::{Path, PathBuf};

use super::{
    snapshot_file_name, write_snapshot_csv, write_vtk_mesh, write_vtk_particles, OutputError, Table,
};
use crate::scene::Format;
use crate::sim::Geometry;

/// The file name of snapshot `index` in `format`: `snapshot_NNNN` with
/// `.csv`, `.hdf5` (SPH) or `.athdf` (mesh), `.vtp` (SPH) or `.vti` (mesh).
pub fn snapshot_name(index: usize, format: Format, particles: bool) -> String {
    let ext = match (format, particles) {
        (Format::Csv, _) => return snapshot_file_name(index),
        (Format::Hdf5, true) => "hdf5",
        (Format::Hdf5, false) => "athdf",
        (Format::Vtk, true) => "vtp",
        (Format::Vtk, false) => "vti",
    };
    format!("snapshot_{index:04}.{ext}")
}

/// The names of the files [`write_snapshot`] writes for snapshot `index`
/// in `formats`, in its order.
pub fn snapshot_files(index: usize, formats: &[Format], particles: bool) -> Vec<String> {
    let mut names = Vec::new();
    for &format in formats {
        let name = snapshot_name(index, format, particles);
        let xdmf = (format == Format::Hdf5 && !particles).then(|| format!("{name}.xdmf"));
        names.push(name);
        names.extend(xdmf);
    }
    names
}

/// Writes snapshot `index` of a state (its `table` of columns, the
/// `geometry` of its domain, the `time` and step `cycle`) into `dir` in
/// each of `formats`, and returns the files written, in the order of
/// `formats` (an HDF5 mesh snapshot's XDMF file follows its `.athdf`).
///
/// For SPH HDF5 the `h` column is written as SWIFT's smoothing length
/// (`Geometry::Particles::swift_h_per_h` times hydrokit's h) and a
/// periodic box as SWIFT's `BoxSize`, positions shifted to its [0, L)
/// when its lower corner is not 0. SWIFT's layout has no open axes: an
/// open axis gets the particles' largest coordinate as its extent, and
/// particles at negative coordinates (an open domain centred on 0, such
/// as Noh's) lie outside the [0, BoxSize) that yt assumes.
///
/// # Errors
/// Whatever the format's writer reports; an `hdf5` format in a process
/// without the HDF5 formats installed ([`crate::formats`]) is
/// [`OutputError::Data`] (scenes refuse it earlier).
pub fn write_snapshot(
    dir: &Path,
    index: usize,
    formats: &[Format],
    time: f64,
    cycle: u64,
    geometry: &Geometry,
    table: &Table,
) -> Result<Vec<PathBuf>, OutputError> {
    let particles = matches!(geometry, Geometry::Particles { .. });
    let mut files = Vec::new();
    for &format in formats {
        let path = dir.join(snapshot_name(index, format, particles));
        match (format, geometry) {
            (Format::Csv, _) => {
                files.push(write_snapshot_csv(dir, index, table)?);
                continue;
            }
            (Format::Vtk, Geometry::Particles { axes, .. }) => {
                write_vtk_particles(&path, time, axes.len(), table)?
            }
            (
                Format::Vtk,
                Geometry::Mesh {
                    cells,
                    lower,
                    upper,
                    ..
                },
            ) => write_vtk_mesh(&path, time, cells, lower, upper, table)?,
            (Format::Hdf5, _) => {
                let Some(hdf5) = crate::formats::hdf5() else {
                    return Err(OutputError::Data {
                        path,
                        message: crate::formats::NO_HDF5.into(),
                    });
                };
                hdf5.write_snapshot(&path, time, cycle, geometry, table)?;
                if !particles {
                    files.push(path.clone());
                    let mut xdmf = path.clone().into_os_string();
                    xdmf.push(".xdmf");
                    files.push(PathBuf::from(xdmf));
                    continue;
                }
            }
        }
        files.push(path);
    }
    Ok(files)
}
