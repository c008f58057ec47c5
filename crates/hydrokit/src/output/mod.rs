//! Files a run leaves behind: snapshots in each of a scene's
//! `output.formats` ([`write_snapshot`]: CSV, VTK XML and, with the HDF5
//! formats installed ([`crate::formats`], `hydrokit-cli`'s `hdf5` feature),
//! SPH in the SWIFT/GADGET HDF5 layout and meshes in Athena++'s `.athdf`
//! layout with XDMF), the JSON summary and SVG plots.
//!
//! The layouts follow DESIGN.md, "Interfaces outside the crates":
//!
//! * `DIR/snapshot_NNNN.csv` — one header line naming the columns (`x`, `y`,
//!   `z`, `rho`, `vx`, `vy`, `vz`, `p`, `u`, and for SPH `m`, `h`), then one
//!   row per particle or cell, written by [`write_snapshot_csv`] and read back
//!   by [`read_snapshot_csv`];
//! * `DIR/summary.json` — a pretty-printed [`Summary`], written by
//!   [`write_summary`] and read back by [`read_summary`];
//! * VTK XML snapshots for ParaView and VisIt ([`write_vtk_particles`],
//!   [`write_vtk_mesh`], [`write_pvd`]);
//! * SVG figures of stacked panels, drawn by [`plot_svg`] with the plotters
//!   SVG backend (text is SVG text, so no font files or system libraries are
//!   involved).
//!
//! Every file is written atomically: into a hidden temporary file in the
//! target directory, which is then renamed over the target. A reader never
//! sees a half-written file, and a failed write leaves no temporary file
//! behind. (The data are not `fsync`ed: the rename is atomic for readers, not
//! a guarantee against power loss.)
//!
//! Numbers are written with full round-trip precision: reading a file back
//! gives the same `f64` bits (signed zeros included; NaN payloads are not
//! kept).

mod csv;
mod plot;
mod snapshot;
mod summary;
mod vtk;

use std::fs;
use std::io::{self, Write};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, Ordering};

pub use csv::{read_snapshot_csv, snapshot_file_name, write_snapshot_csv, Table};
pub use plot::{plot_svg, Curve, Panel, Scale, Style};
pub use snapshot::{snapshot_files, snapshot_name, write_snapshot};
pub use summary::{
    read_summary, write_summary, Conservation, Drift, ErrorNorm, SnapshotRecord, StageCount, Stop,
    StopReason, Summary, SUMMARY_FILE,
};
pub use vtk::{write_pvd, write_vtk_mesh, write_vtk_particles};

/// Everything that can go wrong while writing or reading an output file.
///
/// Messages name the file or directory involved and what failed.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum OutputError {
    /// A file-system operation failed.
    #[error("cannot {action} `{}`: {source}", path.display())]
    Io {
        /// What was being done ("create directory", "write", ...).
        action: &'static str,
        /// The file or directory concerned.
        path: PathBuf,
        /// The underlying error.
        #[source]
        source: io::Error,
    },
    /// A column name is empty, non-ASCII, or contains a character that
    /// cannot stand in a CSV header (comma, double quote, control character).
    #[error("invalid column name {name:?}: {reason}")]
    InvalidColumnName {
        /// The offending name.
        name: String,
        /// Why it was refused.
        reason: &'static str,
    },
    /// A column with this name is already in the table.
    #[error("duplicate column name `{name}`")]
    DuplicateColumn {
        /// The repeated name.
        name: String,
    },
    /// A column's length differs from the table's.
    #[error("column `{name}` has {found} values but the table has {expected} rows")]
    ColumnLength {
        /// The column pushed.
        name: String,
        /// The table's row count.
        expected: usize,
        /// The column's length.
        found: usize,
    },
    /// A table without columns cannot be written.
    #[error("cannot write `{}`: the table has no columns", path.display())]
    EmptyTable {
        /// The file that was to be written.
        path: PathBuf,
    },
    /// A snapshot file could not be parsed.
    #[error("cannot read `{}`, line {line}: {message}", path.display())]
    Parse {
        /// The file read.
        path: PathBuf,
        /// The 1-based line number.
        line: usize,
        /// What was wrong.
        message: String,
    },
    /// JSON encoding or decoding failed.
    #[error("cannot {action} JSON `{}`: {source}", path.display())]
    Json {
        /// "encode" or "decode".
        action: &'static str,
        /// The file concerned.
        path: PathBuf,
        /// The underlying error.
        #[source]
        source: serde_json::Error,
    },
    /// The data given to [`plot_svg`] cannot be plotted.
    #[error("cannot plot `{}`: {message}", path.display())]
    PlotData {
        /// The figure that was to be written.
        path: PathBuf,
        /// What is wrong with the data.
        message: String,
    },
    /// The plotting library failed while drawing.
    #[error("cannot draw `{}`: {message}", path.display())]
    Plot {
        /// The figure that was to be written.
        path: PathBuf,
        /// The plotting library's message.
        message: String,
    },
    /// The data given to a snapshot writer do not fit its format (a
    /// missing column, a wrong dimension, a row count that is not the
    /// number of cells).
    #[error("cannot write `{}`: {message}", path.display())]
    Data {
        /// The file that was to be written.
        path: PathBuf,
        /// What is wrong with the data.
        message: String,
    },
    /// The data given to an HDF5 writer are unusable.
    #[error("cannot write HDF5 `{}`: {message}", path.display())]
    Hdf5Data {
        /// The file that was to be written.
        path: PathBuf,
        /// What is wrong with the data.
        message: String,
    },
    /// The HDF5 library failed.
    #[error("HDF5 error on `{}` while {action}: {source}", path.display())]
    Hdf5 {
        /// What was being done.
        action: String,
        /// The file concerned.
        path: PathBuf,
        /// The underlying error.
        #[source]
        source: Box<dyn std::error::Error + Send + Sync>,
    },
}

impl OutputError {
    /// A failed file-system operation: `action` (such as "create") on `path`.
    pub fn io(action: &'static str, path: &Path, source: io::Error) -> Self {
        OutputError::Io {
            action,
            path: path.to_path_buf(),
            source,
        }
    }
}

/// Creates `dir` (and its parents) if needed.
pub fn ensure_dir(dir: &Path) -> Result<(), OutputError> {
    fs::create_dir_all(dir).map_err(|e| OutputError::io("create directory", dir, e))
}

/// A name for a temporary file beside `target`, unique within the process
/// and across processes.
pub fn temporary_path(target: &Path) -> PathBuf {
    static COUNTER: AtomicU64 = AtomicU64::new(0);
    let n = COUNTER.fetch_add(1, Ordering::Relaxed);
    let name = target
        .file_name()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_else(|| "output".to_string());
    let tmp = format!(".{name}.tmp-{}-{n}", std::process::id());
    match target.parent() {
        Some(parent) => parent.join(tmp),
        None => PathBuf::from(tmp),
    }
}

/// Writes `target` atomically: `fill` writes the contents into a temporary
/// file in the same directory, which is then renamed over `target`. On any
/// failure the temporary file is removed.
pub fn write_atomic<F>(target: &Path, fill: F) -> Result<(), OutputError>
where
    F: FnOnce(&mut dyn Write) -> io::Result<()>,
{
    let tmp = temporary_path(target);
    let result = (|| {
        let file = fs::File::create_new(&tmp).map_err(|e| OutputError::io("create", &tmp, e))?;
        let mut writer = io::BufWriter::with_capacity(1 << 16, file);
        fill(&mut writer).map_err(|e| OutputError::io("write", &tmp, e))?;
        writer
            .into_inner()
            .map_err(|e| OutputError::io("write", &tmp, e.into_error()))?;
        fs::rename(&tmp, target).map_err(|e| OutputError::io("rename into", target, e))
    })();
    if result.is_err() {
        // Best effort: the file may not exist if creating it failed.
        let _ = fs::remove_file(&tmp);
    }
    result
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn temporary_paths_are_distinct_and_hidden() {
        let a = temporary_path(Path::new("dir/summary.json"));
        let b = temporary_path(Path::new("dir/summary.json"));
        assert_ne!(a, b);
        assert_eq!(a.parent(), Some(Path::new("dir")));
        assert!(a
            .file_name()
            .unwrap()
            .to_string_lossy()
            .starts_with(".summary.json.tmp-"));
    }
}
