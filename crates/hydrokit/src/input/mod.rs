//! Initial conditions from files (`[initial] generator = "file"`).
//!
//! * SPH from CSV with named columns — `x` (`y`, `z` up to the dimension),
//!   `vx` (`vy`, `vz`), `m`, and one thermal column: `u` (internal energy
//!   per unit mass), `A` (entropic function, P = A ρ^γ) or `p` (pressure);
//!   optional `h` (hydrokit's smoothing length, the initial guess of the
//!   h–ρ iteration) and `id`; any other column is ignored — or from HDF5 in
//!   the SWIFT/GADGET layout (`hydrokit-cli`'s `hdf5` feature, see
//!   [`crate::formats`]).
//!   Every hydrokit SPH snapshot is valid input.
//! * Mesh from CSV of cell centres `x` (`y`, `z`) with `rho`, `vx`…, `p` on
//!   a complete uniform grid, rows in any order, or from an Athena++ `.athdf`
//!   file (`hydrokit-cli`'s `hdf5` feature). Every hydrokit mesh snapshot
//!   is valid input.
//!
//! Every value is checked: a missing column or dataset, a value that is not
//! finite, a mass, density or smoothing length that is not positive, a
//! negative internal energy, pressure or entropy, a particle outside a
//! periodic box, columns of unequal length, a dimension other than the
//! scene's and a truncated or malformed file are each an [`InputError`]
//! naming the file, the column or dataset and the row.

use std::path::{Path, PathBuf};

use thiserror::Error;

use crate::output::{read_snapshot_csv, OutputError, Table};

/// A file of initial conditions that cannot be used.
#[derive(Debug, Clone, PartialEq, Error)]
#[error("initial conditions `{}`{}: {message}", path.display(), location.as_ref().map(|l| format!(", {l}")).unwrap_or_default())]
pub struct InputError {
    /// The file.
    pub path: PathBuf,
    /// Where in it: the line, column, dataset or row, when one is at fault.
    pub location: Option<String>,
    /// What is wrong.
    pub message: String,
}

impl InputError {
    /// The error for `path`, at `location` (a line, column, dataset or row).
    pub fn new(path: &Path, location: Option<String>, message: impl Into<String>) -> Self {
        InputError {
            path: path.to_path_buf(),
            location,
            message: message.into(),
        }
    }
}

/// The thermal state given per particle.
#[derive(Debug, Clone, PartialEq)]
pub enum Thermal {
    /// Internal energy per unit mass u.
    InternalEnergy(Vec<f64>),
    /// The entropic function A of P = A ρ^γ.
    Entropy(Vec<f64>),
    /// The pressure P.
    Pressure(Vec<f64>),
}

impl Thermal {
    /// The values, whichever variable they are.
    pub fn values(&self) -> &[f64] {
        match self {
            Thermal::InternalEnergy(v) | Thermal::Entropy(v) | Thermal::Pressure(v) => v,
        }
    }
}

/// Particles read from a file, in the file's order.
#[derive(Debug, Clone, PartialEq)]
pub struct ParticleData {
    /// The number of coordinates per particle.
    pub dimension: usize,
    /// Positions, `dimension` per particle.
    pub x: Vec<f64>,
    /// Velocities, `dimension` per particle.
    pub v: Vec<f64>,
    /// Masses.
    pub m: Vec<f64>,
    /// The thermal variable.
    pub thermal: Thermal,
    /// hydrokit smoothing lengths (initial guesses), when the file has them.
    pub h: Option<Vec<f64>>,
    /// Particle IDs, when the file has them (kept in the outputs).
    pub ids: Option<Vec<u64>>,
    /// The periodic box's extent per axis, [0, L), when the file has one.
    pub box_size: Option<Vec<f64>>,
    /// Whether the file says its box is periodic.
    pub periodic: Option<bool>,
}

impl ParticleData {
    /// The number of particles.
    pub fn len(&self) -> usize {
        self.m.len()
    }
    /// Whether there are none.
    pub fn is_empty(&self) -> bool {
        self.m.is_empty()
    }
}

/// Cells read from a file: a complete uniform mesh, x fastest.
#[derive(Debug, Clone, PartialEq)]
pub struct MeshData {
    /// Cells per axis.
    pub cells: Vec<usize>,
    /// The lower corner.
    pub lower: Vec<f64>,
    /// The upper corner.
    pub upper: Vec<f64>,
    /// Densities.
    pub rho: Vec<f64>,
    /// Velocities, one component per axis per cell.
    pub v: Vec<f64>,
    /// Pressures.
    pub p: Vec<f64>,
}

/// Where row `k` of CSV column `column` is: row k is on line k + 2.
pub fn csv_row(column: &str, k: usize) -> String {
    format!("column `{column}`, line {} (row {k})", k + 2)
}

/// What a value must be.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Range {
    /// Finite.
    Finite,
    /// Finite and > 0.
    Positive,
    /// Finite and ≥ 0.
    NonNegative,
}

/// Why `v` is out of `range`, if it is.
pub fn violation(v: f64, range: Range) -> Option<&'static str> {
    if !v.is_finite() {
        return Some("is not finite");
    }
    match range {
        Range::Positive if v <= 0.0 => Some("must be > 0"),
        Range::NonNegative if v < 0.0 => Some("must be >= 0"),
        _ => None,
    }
}

/// Checks every value of a CSV column.
///
/// # Errors
/// An [`InputError`] naming the column and line of the first bad value.
pub fn check_values(
    path: &Path,
    column: &str,
    values: &[f64],
    range: Range,
) -> Result<(), InputError> {
    for (k, &v) in values.iter().enumerate() {
        if let Some(why) = violation(v, range) {
            return Err(InputError::new(
                path,
                Some(csv_row(column, k)),
                format!("{v} {why}"),
            ));
        }
    }
    Ok(())
}

/// Where component `a` of particle `k`'s position is in a file of `format`
/// (the CSV column and line, or the HDF5 dataset's row and component).
pub fn position_location(format: InputFormat, k: usize, a: usize) -> String {
    match format {
        InputFormat::Csv => csv_row(AXES[a], k),
        InputFormat::Hdf5 => format!("dataset /PartType0/Coordinates, row {k}, component {a}"),
    }
}

/// A field of [`ParticleData`], for naming where a bad value is.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Field {
    /// The positions.
    Position,
    /// The velocities.
    Velocity,
    /// The masses.
    Mass,
    /// The thermal column (u, A or P).
    Thermal,
    /// The smoothing lengths.
    SmoothingLength,
    /// The particle IDs.
    Id,
}

/// Checks every value's range and that IDs are unique; `locate(field, row,
/// component)` names the place of a bad value in the file.
///
/// # Errors
/// An [`InputError`] at the first bad value.
pub fn check_particles(
    path: &Path,
    data: &ParticleData,
    locate: impl Fn(Field, usize, usize) -> String,
) -> Result<(), InputError> {
    let d = data.dimension;
    let bad =
        |field, k, a, message: String| InputError::new(path, Some(locate(field, k, a)), message);
    for (field, values) in [(Field::Position, &data.x), (Field::Velocity, &data.v)] {
        if let Some(i) = values.iter().position(|v| !v.is_finite()) {
            return Err(bad(
                field,
                i / d,
                i % d,
                format!("{} is not finite", values[i]),
            ));
        }
    }
    let ranges = [
        (Field::Mass, Some(&data.m[..]), Range::Positive),
        (
            Field::Thermal,
            Some(data.thermal.values()),
            Range::NonNegative,
        ),
        (Field::SmoothingLength, data.h.as_deref(), Range::Positive),
    ];
    for (field, values, range) in ranges {
        let Some(values) = values else { continue };
        for (k, &v) in values.iter().enumerate() {
            if let Some(why) = violation(v, range) {
                return Err(bad(field, k, 0, format!("{v} {why}")));
            }
        }
    }
    if let Some(ids) = &data.ids {
        let mut seen = std::collections::HashMap::with_capacity(ids.len());
        for (k, &i) in ids.iter().enumerate() {
            if let Some(first) = seen.insert(i, k) {
                return Err(bad(
                    Field::Id,
                    k,
                    0,
                    format!("ID {i} is also the ID of row {first}: IDs must be unique"),
                ));
            }
        }
    }
    Ok(())
}

/// The CSV reader's error with the file named once.
fn csv_error(path: &Path, e: OutputError) -> InputError {
    match e {
        OutputError::Parse { line, message, .. } => {
            InputError::new(path, Some(format!("line {line}")), message)
        }
        OutputError::Io { source, .. } => {
            InputError::new(path, None, format!("cannot read the file: {source}"))
        }
        other => InputError::new(path, None, other.to_string()),
    }
}

const AXES: [&str; 3] = ["x", "y", "z"];
const VELOCITIES: [&str; 3] = ["vx", "vy", "vz"];

/// The number of coordinate columns of a table (x, x y, or x y z), with a
/// check that they come in order.
fn coordinate_dimension(path: &Path, table: &Table, dimension: usize) -> Result<(), InputError> {
    let found: Vec<&str> = AXES
        .iter()
        .copied()
        .filter(|a| table.column(a).is_some())
        .collect();
    let d = found.len();
    if found != AXES[..d] || d != dimension {
        return Err(InputError::new(
            path,
            None,
            format!(
                "the coordinate columns are [{}] but a {dimension}-D scene needs [{}]",
                found.join(", "),
                AXES[..dimension].join(", ")
            ),
        ));
    }
    Ok(())
}

fn column<'a>(
    path: &Path,
    table: &'a Table,
    name: &str,
    what: &str,
) -> Result<&'a [f64], InputError> {
    table.column(name).ok_or_else(|| {
        let have: Vec<&str> = table.names().collect();
        InputError::new(
            path,
            None,
            format!(
                "no `{name}` column ({what}); the header has [{}]",
                have.join(", ")
            ),
        )
    })
}

/// Interleaves `d` columns named `names` into `d` values per row.
fn interleave(
    path: &Path,
    table: &Table,
    names: &[&str],
    what: &str,
) -> Result<Vec<f64>, InputError> {
    let cols: Vec<&[f64]> = names
        .iter()
        .map(|n| column(path, table, n, what))
        .collect::<Result<_, _>>()?;
    Ok(rows_of(&cols, table.len()))
}

/// A CSV file's table, with at least one row and the coordinate columns of
/// `dimension` axes; `what` names the rows (particles or cells).
fn read_table(path: &Path, dimension: usize, what: &str) -> Result<Table, InputError> {
    let table = read_snapshot_csv(path).map_err(|e| csv_error(path, e))?;
    if table.is_empty() {
        return Err(InputError::new(
            path,
            None,
            format!("no {what} (a header line and no rows)"),
        ));
    }
    coordinate_dimension(path, &table, dimension)?;
    Ok(table)
}

/// `columns[a][c]` as one vector per cell or particle: `columns.len()`
/// values per row, rows in order.
pub fn rows_of<C: AsRef<[f64]>>(columns: &[C], rows: usize) -> Vec<f64> {
    let mut out = Vec::with_capacity(rows * columns.len());
    for c in 0..rows {
        out.extend(columns.iter().map(|col| col.as_ref()[c]));
    }
    out
}

/// Reads SPH particles from a CSV file with named columns (see the module
/// notes) for a `dimension`-D scene.
///
/// # Errors
/// An [`InputError`] naming the file and the line, column or row.
pub fn read_particles_csv(path: &Path, dimension: usize) -> Result<ParticleData, InputError> {
    let table = read_table(path, dimension, "particles")?;
    let x = interleave(path, &table, &AXES[..dimension], "positions")?;
    let v = interleave(path, &table, &VELOCITIES[..dimension], "velocities")?;
    let m = column(path, &table, "m", "masses")?.to_vec();
    let (thermal, thermal_name) = if let Some(u) = table.column("u") {
        (Thermal::InternalEnergy(u.to_vec()), "u")
    } else if let Some(a) = table.column("A") {
        (Thermal::Entropy(a.to_vec()), "A")
    } else if let Some(p) = table.column("p") {
        (Thermal::Pressure(p.to_vec()), "p")
    } else {
        let have: Vec<&str> = table.names().collect();
        return Err(InputError::new(
            path,
            None,
            format!(
                "no thermal column: give `u` (internal energy), `A` (entropy) or `p` (pressure); the header has [{}]",
                have.join(", ")
            ),
        ));
    };
    let ids = table
        .column("id")
        .map(|ids| {
            ids.iter()
                .enumerate()
                .map(|(k, &i)| {
                    if i >= 0.0 && i.fract() == 0.0 && i < 2f64.powi(53) {
                        Ok(i as u64)
                    } else {
                        Err(InputError::new(
                            path,
                            Some(csv_row("id", k)),
                            format!("{i} is not a non-negative integer"),
                        ))
                    }
                })
                .collect::<Result<Vec<u64>, _>>()
        })
        .transpose()?;
    let data = ParticleData {
        dimension,
        x,
        v,
        m,
        thermal,
        h: table.column("h").map(<[f64]>::to_vec),
        ids,
        box_size: None,
        periodic: None,
    };
    check_particles(path, &data, |field, k, a| {
        let name = match field {
            Field::Position => return position_location(InputFormat::Csv, k, a),
            Field::Velocity => VELOCITIES[a],
            Field::Mass => "m",
            Field::Thermal => thermal_name,
            Field::SmoothingLength => "h",
            Field::Id => "id",
        };
        csv_row(name, k)
    })?;
    Ok(data)
}

/// Finds the uniform grid of a set of cell-centre coordinates along one
/// axis: the number of cells, the spacing, the first centre, and each
/// row's cell index.
fn axis_grid(
    path: &Path,
    name: &str,
    values: &[f64],
) -> Result<(usize, f64, f64, Vec<usize>), InputError> {
    check_values(path, name, values, Range::Finite)?;
    let mut sorted = values.to_vec();
    sorted.sort_by(f64::total_cmp);
    let (first, last) = (sorted[0], sorted[sorted.len() - 1]);
    let extent = last - first;
    // Centres closer than a millionth of the mean row spacing, or than a
    // few rounding steps of their magnitude, are one centre.
    let tolerance = (1e-6 * extent / values.len() as f64)
        .max(8.0 * f64::EPSILON * first.abs().max(last.abs()))
        .max(f64::MIN_POSITIVE);
    let mut centres = vec![first];
    for &c in &sorted[1..] {
        if c - centres[centres.len() - 1] > tolerance {
            centres.push(c);
        }
    }
    let n = centres.len();
    let dx = if n > 1 { extent / (n - 1) as f64 } else { 0.0 };
    for (k, pair) in centres.windows(2).enumerate() {
        let gap = pair[1] - pair[0];
        if (gap - dx).abs() > 1e-6 * dx {
            return Err(InputError::new(
                path,
                Some(format!("column `{name}`")),
                format!(
                    "the cell centres are not evenly spaced: {} to {} is {gap} but the mean spacing is {dx} (centre {k} of {n})",
                    pair[0], pair[1]
                ),
            ));
        }
    }
    let index = values
        .iter()
        .map(|&c| {
            if n > 1 {
                ((c - first) / dx).round() as usize
            } else {
                0
            }
        })
        .collect();
    Ok((n, dx, first, index))
}

/// Reads a uniform mesh from a CSV file of cell centres (see the module
/// notes) for a `dimension`-D scene. An axis with one cell (a 1-D file for
/// a 2-D scene, say) is refused: its width cannot be known.
///
/// # Errors
/// An [`InputError`] naming the file and the line, column or cell.
pub fn read_mesh_csv(path: &Path, dimension: usize) -> Result<MeshData, InputError> {
    let table = read_table(path, dimension, "cells")?;
    let mut cells = Vec::new();
    let mut lower = Vec::new();
    let mut upper = Vec::new();
    let mut indices = Vec::new();
    for name in &AXES[..dimension] {
        let (n, dx, first, index) =
            axis_grid(path, name, column(path, &table, name, "cell centres")?)?;
        if n < 2 {
            return Err(InputError::new(
                path,
                Some(format!("column `{name}`")),
                "every cell has the same centre: an axis needs at least 2 cells to give its spacing",
            ));
        }
        cells.push(n);
        lower.push(first - 0.5 * dx);
        upper.push(first + (n as f64 - 0.5) * dx);
        indices.push(index);
    }
    let rows = table.len();
    // Far more cells than rows cannot be a mesh with a few cells left out
    // (a diagonal line of rows in 3-D, say): refuse before allocating it.
    let total = cells
        .iter()
        .try_fold(1usize, |t, &n| t.checked_mul(n))
        .filter(|&t| t <= rows.saturating_mul(8).max(64))
        .ok_or_else(|| {
            InputError::new(
                path,
                None,
                format!(
                    "{rows} rows cannot fill a {cells:?} mesh: the cell centres of a uniform mesh must appear once each"
                ),
            )
        })?;
    let mut row_of = vec![usize::MAX; total];
    for k in 0..rows {
        let mut flat = 0;
        let mut stride = 1;
        for (index, n) in indices.iter().zip(&cells) {
            flat += index[k] * stride;
            stride *= n;
        }
        if row_of[flat] != usize::MAX {
            return Err(InputError::new(
                path,
                Some(format!("line {} (row {k})", k + 2)),
                format!(
                    "the cell of this row is also the cell of line {} (row {}): each cell must appear once",
                    row_of[flat] + 2,
                    row_of[flat]
                ),
            ));
        }
        row_of[flat] = k;
    }
    if rows != total {
        let missing = row_of.iter().position(|&r| r == usize::MAX).unwrap_or(0);
        let mut rest = missing;
        let centre: Vec<String> = (0..dimension)
            .map(|a| {
                let i = rest % cells[a];
                rest /= cells[a];
                let dx = (upper[a] - lower[a]) / cells[a] as f64;
                format!("{}", lower[a] + (i as f64 + 0.5) * dx)
            })
            .collect();
        return Err(InputError::new(
            path,
            None,
            format!(
                "{rows} rows for a {cells:?} mesh of {total} cells: the cell at ({}) is missing",
                centre.join(", ")
            ),
        ));
    }
    let pick = |values: &[f64]| -> Vec<f64> { row_of.iter().map(|&k| values[k]).collect() };
    let rho = pick(column(path, &table, "rho", "densities")?);
    let p = pick(column(path, &table, "p", "pressures")?);
    let vels: Vec<Vec<f64>> = VELOCITIES[..dimension]
        .iter()
        .map(|n| column(path, &table, n, "velocities").map(pick))
        .collect::<Result<_, _>>()?;
    // Checked in file order, so a message names the file's line.
    check_values(
        path,
        "rho",
        column(path, &table, "rho", "densities")?,
        Range::Positive,
    )?;
    check_values(
        path,
        "p",
        column(path, &table, "p", "pressures")?,
        Range::Positive,
    )?;
    for n in &VELOCITIES[..dimension] {
        check_values(
            path,
            n,
            column(path, &table, n, "velocities")?,
            Range::Finite,
        )?;
    }
    let v = rows_of(&vels, total);
    Ok(MeshData {
        cells,
        lower,
        upper,
        rho,
        v,
        p,
    })
}

/// The format of an initial-conditions file: the scene's `format`, else
/// from the extension (`.csv`; `.hdf5`, `.h5`, `.athdf`).
pub fn file_format(path: &Path, given: Option<InputFormat>) -> Result<InputFormat, InputError> {
    if let Some(f) = given {
        return Ok(f);
    }
    match path.extension().and_then(|e| e.to_str()).map(str::to_ascii_lowercase).as_deref() {
        Some("csv") => Ok(InputFormat::Csv),
        Some("hdf5" | "h5" | "athdf") => Ok(InputFormat::Hdf5),
        _ => Err(InputError::new(
            path,
            None,
            "cannot tell the format from the extension: name the file .csv, .hdf5, .h5 or .athdf, or give initial.format = \"csv\" or \"hdf5\"",
        )),
    }
}

/// The format of an initial-conditions file (`initial.format`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum InputFormat {
    /// Named columns, one row per particle or cell.
    Csv,
    /// SWIFT/GADGET HDF5 (SPH) or Athena++ `.athdf` (mesh); `hydrokit-cli`'s
    /// `hdf5` feature (see [`crate::formats`]).
    Hdf5,
}

/// Reads particles from `path` in `format`; `swift_h_per_h` converts an
/// HDF5 file's SWIFT smoothing lengths to hydrokit's.
///
/// # Errors
/// An [`InputError`]; HDF5 in a process without the HDF5 formats installed
/// ([`crate::formats`]) is one.
pub fn read_particles(
    path: &Path,
    format: InputFormat,
    dimension: usize,
    swift_h_per_h: f64,
) -> Result<ParticleData, InputError> {
    match format {
        InputFormat::Csv => read_particles_csv(path, dimension),
        InputFormat::Hdf5 => crate::formats::hdf5()
            .ok_or_else(|| no_hdf5(path))?
            .read_particles(path, dimension, swift_h_per_h),
    }
}

/// Reads a mesh from `path` in `format`.
///
/// # Errors
/// An [`InputError`]; HDF5 in a process without the HDF5 formats installed
/// ([`crate::formats`]) is one.
pub fn read_mesh(
    path: &Path,
    format: InputFormat,
    dimension: usize,
) -> Result<MeshData, InputError> {
    match format {
        InputFormat::Csv => read_mesh_csv(path, dimension),
        InputFormat::Hdf5 => crate::formats::hdf5()
            .ok_or_else(|| no_hdf5(path))?
            .read_mesh(path, dimension),
    }
}

fn no_hdf5(path: &Path) -> InputError {
    InputError::new(
        path,
        None,
        format!("cannot read it: {}", crate::formats::NO_HDF5),
    )
}
