//! SWIFT/GADGET-style HDF5 snapshots and Athena++ `.athdf` meshes.
//!
//! The layout is the one swiftsimio, yt (GADGET/SWIFT frontends) and
//! sarracen read: a `/Header` group of attributes and a `/PartType0` group
//! of per-particle datasets, plus `/Units`, `/InternalCodeUnits` and
//! `/Cosmology` groups as SWIFT writes them. Header attributes are
//! one-element (or six-element) arrays, as in SWIFT.

use std::fs;
use std::path::Path;

use ::hdf5::types::FixedAscii;
use ::hdf5::{File, Group, H5Type};

use hydrokit::output::{ensure_dir, temporary_path, write_atomic, OutputError, Table};

/// The header of an HDF5 snapshot.
#[derive(Debug, Clone, PartialEq)]
pub struct Hdf5Header {
    /// The simulation time of the snapshot.
    pub time: f64,
    /// The box extent along each simulated axis (`dimension` values). Axes
    /// beyond `dimension` are written with extent 1, so that 3-D readers see
    /// a box of finite volume.
    pub box_size: Vec<f64>,
    /// 1, 2 or 3.
    pub dimension: usize,
    /// The number of particles; must equal the table's row count.
    pub particles: usize,
    /// Whether the box is periodic: written as SWIFT's
    /// `/Parameters` `InitialConditions:periodic`, which yt reads and
    /// hydrokit's file initial conditions take as their default.
    pub periodic: bool,
}

/// Where a table column goes in `/PartType0`.
struct Field {
    /// The table column.
    column: &'static str,
    /// The dataset.
    dataset: &'static str,
    /// Exponents of mass, length and time.
    units: [f32; 3],
    /// SWIFT's description.
    description: &'static str,
}

const SCALARS: [Field; 5] = [
    Field {
        column: "m",
        dataset: "Masses",
        units: [1.0, 0.0, 0.0],
        description: "Masses of the particles",
    },
    Field {
        column: "h",
        dataset: "SmoothingLengths",
        units: [0.0, 1.0, 0.0],
        description: "Smoothing lengths (FWHM of the kernel) of the particles",
    },
    Field {
        column: "rho",
        dataset: "Densities",
        units: [1.0, -3.0, 0.0],
        description: "Densities of the particles",
    },
    Field {
        column: "u",
        dataset: "InternalEnergies",
        units: [0.0, 2.0, -2.0],
        description: "Internal energies per unit mass of the particles",
    },
    Field {
        column: "p",
        dataset: "Pressures",
        units: [1.0, -1.0, -2.0],
        description: "Pressures of the particles",
    },
];

const POSITION_COLUMNS: [&str; 3] = ["x", "y", "z"];
const VELOCITY_COLUMNS: [&str; 3] = ["vx", "vy", "vz"];
const RESERVED: [&str; 3] = ["Coordinates", "Velocities", "ParticleIDs"];

/// Writes one snapshot to `path` in the SWIFT/GADGET layout (atomically,
/// creating the parent directory).
///
/// Columns of `table`, by name:
/// * `x` (`y`, `z` up to `dimension`) → `/PartType0/Coordinates` (N × 3,
///   zero-padded below 3-D), required;
/// * `vx` (`vy`, `vz`) → `/PartType0/Velocities` (N × 3, zero-padded),
///   required;
/// * `rho` → `Densities`, required; `m` → `Masses`, `h` →
///   `SmoothingLengths`, `u` → `InternalEnergies`, `p` → `Pressures`,
///   written when present (swiftsimio's and sarracen's SPH rendering needs
///   `m` and `h`);
/// * `id` → `ParticleIDs` (u64; the values must be non-negative integers);
///   without it the IDs are 1..=N;
/// * any other column → a dataset of its own name.
///
/// Every dataset carries SWIFT's unit-exponent attributes (`U_M exponent`,
/// …) with code units taken as cgs (`/Units` all 1), and a `Description`.
///
/// # Errors
/// [`OutputError::Hdf5Data`] for a dimension outside 1..=3, a `box_size` of
/// the wrong length, a particle count different from the table's, a missing
/// required column, a coordinate column beyond `dimension`, a bad `id`
/// column or a column name HDF5 cannot take; [`OutputError::Hdf5`] if the
/// library fails; [`OutputError::Io`] for the directory or the final rename.
pub fn write_snapshot_hdf5(
    path: &Path,
    header: &Hdf5Header,
    table: &Table,
) -> Result<(), OutputError> {
    let data_error = |message: String| OutputError::Hdf5Data {
        path: path.to_path_buf(),
        message,
    };
    let d = header.dimension;
    if !(1..=3).contains(&d) {
        return Err(data_error(format!("dimension {d} is not 1, 2 or 3")));
    }
    if header.box_size.len() != d {
        return Err(data_error(format!(
            "box_size has {} values for a {d}-D snapshot",
            header.box_size.len()
        )));
    }
    let n = table.len();
    if header.particles != n {
        return Err(data_error(format!(
            "the header says {} particles but the table has {n} rows",
            header.particles
        )));
    }
    for axis in d..3 {
        for name in [POSITION_COLUMNS[axis], VELOCITY_COLUMNS[axis]] {
            if table.column(name).is_some() {
                return Err(data_error(format!(
                    "column `{name}` given for a {d}-D snapshot"
                )));
            }
        }
    }
    let required = |name: &str| {
        table
            .column(name)
            .ok_or_else(|| data_error(format!("the table has no `{name}` column")))
    };
    let positions = interleave(n, d, |a| required(POSITION_COLUMNS[a]))?;
    let velocities = interleave(n, d, |a| required(VELOCITY_COLUMNS[a]))?;
    required("rho")?;
    let ids: Vec<u64> = match table.column("id") {
        Some(ids) => ids
            .iter()
            .enumerate()
            .map(|(k, &v)| {
                if v >= 0.0 && v.fract() == 0.0 && v < u64::MAX as f64 {
                    Ok(v as u64)
                } else {
                    Err(data_error(format!(
                        "id[{k}] = {v} is not a non-negative integer"
                    )))
                }
            })
            .collect::<Result<_, _>>()?,
        None => (1..=n as u64).collect(),
    };
    let standard: Vec<&str> = POSITION_COLUMNS
        .iter()
        .chain(VELOCITY_COLUMNS.iter())
        .copied()
        .chain(SCALARS.iter().map(|f| f.column))
        .chain(["id"])
        .collect();
    let extras: Vec<(&str, &[f64])> = table
        .columns
        .iter()
        .filter(|(name, _)| !standard.contains(&name.as_str()))
        .map(|(name, values)| (name.as_str(), values.as_slice()))
        .collect();
    for (name, _) in &extras {
        if name.contains('/')
            || *name == "."
            || RESERVED.contains(name)
            || SCALARS.iter().any(|f| f.dataset == *name)
        {
            return Err(data_error(format!(
                "column `{name}` cannot be written as a dataset of /PartType0"
            )));
        }
    }

    if let Some(parent) = path.parent().filter(|p| !p.as_os_str().is_empty()) {
        ensure_dir(parent)?;
    }
    let tmp = temporary_path(path);
    let result = (|| {
        let h5 = |action: &str| library_error(path, action);
        let file = File::create(&tmp).map_err(h5("creating the file"))?;
        write_header(&file, header, n).map_err(h5("writing /Header"))?;
        let part = file
            .create_group("PartType0")
            .map_err(h5("creating /PartType0"))?;
        write_vectors(
            &part,
            "Coordinates",
            &positions,
            n,
            [0.0, 1.0, 0.0],
            "Co-moving positions of the particles",
        )
        .map_err(h5("writing Coordinates"))?;
        write_vectors(
            &part,
            "Velocities",
            &velocities,
            n,
            [0.0, 1.0, -1.0],
            "Peculiar velocities of the particles",
        )
        .map_err(h5("writing Velocities"))?;
        for field in &SCALARS {
            if let Some(values) = table.column(field.column) {
                write_scalars(&part, field.dataset, values, field.units, field.description)
                    .map_err(h5(&format!("writing {}", field.dataset)))?;
            }
        }
        let ds = part
            .new_dataset::<u64>()
            .shape(n)
            .create("ParticleIDs")
            .and_then(|ds| {
                ds.write_raw(&ids)?;
                unit_attributes(&ds, [0.0; 3], "Unique IDs of the particles")?;
                Ok(ds)
            })
            .map_err(h5("writing ParticleIDs"))?;
        drop(ds);
        for (name, values) in &extras {
            write_scalars(&part, name, values, [0.0; 3], "hydrokit column")
                .map_err(h5(&format!("writing {name}")))?;
        }
        drop(part);
        file.close().map_err(h5("closing the file"))?;
        fs::rename(&tmp, path).map_err(|e| OutputError::io("rename into", path, e))
    })();
    if result.is_err() {
        let _ = fs::remove_file(&tmp);
    }
    result
}

/// The HDF5 library's error while `action` on `path`.
fn library_error(path: &Path, action: &str) -> impl FnOnce(::hdf5::Error) -> OutputError {
    let action = action.to_string();
    let path = path.to_path_buf();
    move |source| OutputError::Hdf5 {
        action,
        path,
        source: Box::new(source),
    }
}

/// Interleaves `d` columns into N × 3 row-major data, zero-padded.
fn interleave<'a>(
    n: usize,
    d: usize,
    column: impl Fn(usize) -> Result<&'a [f64], OutputError>,
) -> Result<Vec<f64>, OutputError> {
    let mut out = vec![0.0; 3 * n];
    for axis in 0..d {
        for (k, &v) in column(axis)?.iter().enumerate() {
            out[3 * k + axis] = v;
        }
    }
    Ok(out)
}

fn attr<T: H5Type>(location: &::hdf5::Location, name: &str, values: &[T]) -> ::hdf5::Result<()> {
    location
        .new_attr::<T>()
        .shape(values.len())
        .create(name)?
        .write_raw(values)
}

fn text_attr(location: &::hdf5::Location, name: &str, text: &str) -> ::hdf5::Result<()> {
    let value = FixedAscii::<256>::from_ascii(text.as_bytes())
        .map_err(|e| ::hdf5::Error::from(e.to_string()))?;
    location
        .new_attr::<FixedAscii<256>>()
        .create(name)?
        .write_scalar(&value)
}

fn write_header(file: &File, header: &Hdf5Header, n: usize) -> ::hdf5::Result<()> {
    let h = file.create_group("Header")?;
    let mut box_size = [1.0; 3];
    box_size[..header.dimension].copy_from_slice(&header.box_size);
    let n = n as u64;
    attr(&h, "BoxSize", &box_size)?;
    attr(&h, "Time", &[header.time])?;
    attr(&h, "Redshift", &[0.0f64])?;
    attr(&h, "Scale-factor", &[1.0f64])?;
    attr(&h, "Dimension", &[header.dimension as i32])?;
    attr(&h, "NumPart_ThisFile", &[n, 0, 0, 0, 0, 0])?;
    attr(&h, "NumPart_Total", &[n & 0xffff_ffff, 0, 0, 0, 0, 0])?;
    attr(
        &h,
        "NumPart_Total_HighWord",
        &[(n >> 32) as u32, 0, 0, 0, 0, 0],
    )?;
    attr(&h, "MassTable", &[0.0f64; 6])?;
    attr(&h, "Flag_Entropy_ICs", &[0u32; 6])?;
    attr(&h, "NumFilesPerSnapshot", &[1i32])?;
    attr(&h, "ThisFile", &[0i32])?;
    for flag in [
        "Flag_Cooling",
        "Flag_Sfr",
        "Flag_Feedback",
        "Flag_StellarAge",
        "Flag_Metals",
    ] {
        attr(&h, flag, &[0i32])?;
    }
    attr(&h, "Omega0", &[0.0f64])?;
    attr(&h, "OmegaLambda", &[0.0f64])?;
    attr(&h, "HubbleParam", &[1.0f64])?;
    // yt's SWIFT frontend recognises the layout by this attribute; the
    // `/Code` group below says which code wrote the file.
    text_attr(&h, "Code", "SWIFT")?;
    // The groups SWIFT writes and yt's SWIFT frontend opens: the run-time
    // parameters (yt reads the periodicity there), the policy (whether the
    // run is cosmological) and the scheme descriptions.
    let parameters = file.create_group("Parameters")?;
    text_attr(
        &parameters,
        "InitialConditions:periodic",
        if header.periodic { "1" } else { "0" },
    )?;
    let policy = file.create_group("Policy")?;
    attr(&policy, "cosmological integration", &[0i32])?;
    attr(&policy, "hydrodynamics", &[1i32])?;
    let scheme = file.create_group("HydroScheme")?;
    text_attr(&scheme, "Scheme", "hydrokit SPH")?;
    file.create_group("SubgridScheme")?;
    for group in ["Units", "InternalCodeUnits"] {
        let g = file.create_group(group)?;
        for unit in [
            "Unit mass in cgs (U_M)",
            "Unit length in cgs (U_L)",
            "Unit time in cgs (U_t)",
            "Unit current in cgs (U_I)",
            "Unit temperature in cgs (U_T)",
        ] {
            attr(&g, unit, &[1.0f64])?;
        }
    }
    let cosmology = file.create_group("Cosmology")?;
    attr(&cosmology, "Cosmological run", &[0i32])?;
    let code = file.create_group("Code")?;
    text_attr(&code, "Code", "hydrokit")?;
    Ok(())
}

/// SWIFT's per-dataset unit attributes; `units` are the exponents of mass,
/// length and time.
fn unit_attributes(ds: &::hdf5::Dataset, units: [f32; 3], description: &str) -> ::hdf5::Result<()> {
    attr(ds, "U_M exponent", &[units[0]])?;
    attr(ds, "U_L exponent", &[units[1]])?;
    attr(ds, "U_t exponent", &[units[2]])?;
    attr(ds, "U_I exponent", &[0.0f32])?;
    attr(ds, "U_T exponent", &[0.0f32])?;
    attr(ds, "a-scale exponent", &[0.0f32])?;
    attr(ds, "h-scale exponent", &[0.0f32])?;
    attr(
        ds,
        "Conversion factor to CGS (not including cosmological corrections)",
        &[1.0f64],
    )?;
    attr(
        ds,
        "Conversion factor to physical CGS (including cosmological corrections)",
        &[1.0f64],
    )?;
    text_attr(ds, "Description", description)
}

fn write_vectors(
    group: &Group,
    name: &str,
    data: &[f64],
    n: usize,
    units: [f32; 3],
    description: &str,
) -> ::hdf5::Result<()> {
    let ds = group.new_dataset::<f64>().shape((n, 3)).create(name)?;
    ds.write_raw(data)?;
    unit_attributes(&ds, units, description)
}

fn write_scalars(
    group: &Group,
    name: &str,
    data: &[f64],
    units: [f32; 3],
    description: &str,
) -> ::hdf5::Result<()> {
    let ds = group.new_dataset::<f64>().shape(data.len()).create(name)?;
    ds.write_raw(data)?;
    unit_attributes(&ds, units, description)
}

/// The Athena++ name of a mesh column, or the column's own name.
fn athena_name(column: &str) -> &str {
    match column {
        "p" => "press",
        "vx" => "vel1",
        "vy" => "vel2",
        "vz" => "vel3",
        other => other,
    }
}

/// The variables of a mesh snapshot in the order written: `rho`, `press`,
/// `vel1`–`vel3` (zero-filled beyond the mesh's dimension), then every
/// other column but the cell centres under its own name.
fn mesh_variables(table: &Table, d: usize) -> Vec<(String, Option<&[f64]>)> {
    let mut vars: Vec<(String, Option<&[f64]>)> = vec![
        ("rho".into(), table.column("rho")),
        ("press".into(), table.column("p")),
    ];
    for (axis, name) in VELOCITY_COLUMNS.iter().enumerate() {
        let column = if axis < d { table.column(name) } else { None };
        vars.push((athena_name(name).into(), column));
    }
    for (name, values) in &table.columns {
        let standard = ["rho", "p"].contains(&name.as_str())
            || VELOCITY_COLUMNS.contains(&name.as_str())
            || POSITION_COLUMNS.contains(&name.as_str());
        if !standard {
            vars.push((name.clone(), Some(values.as_slice())));
        }
    }
    vars
}

/// Writes a uniform mesh as an Athena++ HDF5 file (`.athdf`, one mesh block
/// covering the mesh at level 0, 64-bit floats) and the XDMF description
/// beside it (`PATH.xdmf`) that ParaView and VisIt open.
///
/// The layout is Athena++'s (`outputs/athena_hdf5.cpp`), which yt's
/// Athena++ frontend reads: root attributes `Time`, `NumCycles`,
/// `Coordinates` (`cartesian`), `RootGridX1`–`X3` (min, max, ratio 1),
/// `RootGridSize`, `NumMeshBlocks`, `MeshBlockSize`, `MaxLevel`,
/// `DatasetNames` (`prim`), `NumVariables` and `VariableNames`; datasets
/// `Levels`, `LogicalLocations`, `x1f`…`x3v` (face and centre coordinates)
/// and `prim` (variables × blocks × nz × ny × nx). The table's rows are the
/// cells, x fastest; `rho`, `p` and `vx`… become `rho`, `press` and
/// `vel1`…`vel3` (Athena++'s names), any other column but the cell centres
/// a variable of its own name. Below 3-D the missing axes are one cell on
/// [0, 1].
///
/// # Errors
/// [`OutputError::Data`] when the corners or cell counts do not match, the
/// row count is not the number of cells, or `rho`, `p` or a velocity column
/// is missing; [`OutputError::Hdf5`] if the library fails;
/// [`OutputError::Io`] for the directory, the XDMF file or the rename.
pub fn write_mesh_athdf(
    path: &Path,
    time: f64,
    cycle: u64,
    cells: &[usize],
    lower: &[f64],
    upper: &[f64],
    table: &Table,
) -> Result<(), OutputError> {
    let data_error = |message: String| OutputError::Data {
        path: path.to_path_buf(),
        message,
    };
    let d = cells.len();
    if !(1..=3).contains(&d) || lower.len() != d || upper.len() != d {
        return Err(data_error(format!(
            "a mesh needs 1 to 3 axes with a lower and upper bound each (got {d} axes, {} and {} bounds)",
            lower.len(),
            upper.len()
        )));
    }
    let n_cells: usize = cells.iter().product();
    if n_cells != table.len() {
        return Err(data_error(format!(
            "{cells:?} cells but the table has {} rows",
            table.len()
        )));
    }
    let vars = mesh_variables(table, d);
    for (name, column) in vars.iter().take(2 + d) {
        if column.is_none() {
            let column = match name.as_str() {
                "press" => "p",
                "vel1" => "vx",
                "vel2" => "vy",
                "vel3" => "vz",
                other => other,
            };
            return Err(data_error(format!("the table has no `{column}` column")));
        }
    }
    let mut n = [1usize; 3];
    let mut lo = [0.0; 3];
    let mut hi = [1.0; 3];
    n[..d].copy_from_slice(cells);
    lo[..d].copy_from_slice(lower);
    hi[..d].copy_from_slice(upper);
    if (0..3).any(|a| !(lo[a].is_finite() && hi[a].is_finite() && hi[a] > lo[a])) {
        return Err(data_error(format!(
            "the mesh {lower:?} to {upper:?} has no volume"
        )));
    }
    let faces = |a: usize| -> Vec<f64> {
        (0..=n[a])
            .map(|k| lo[a] + (hi[a] - lo[a]) * k as f64 / n[a] as f64)
            .collect()
    };
    let centres = |a: usize| -> Vec<f64> {
        (0..n[a])
            .map(|k| lo[a] + (hi[a] - lo[a]) * (k as f64 + 0.5) / n[a] as f64)
            .collect()
    };
    let mut prim = Vec::with_capacity(vars.len() * n_cells);
    for (_, column) in &vars {
        match column {
            Some(values) => prim.extend_from_slice(values),
            None => prim.extend(std::iter::repeat_n(0.0, n_cells)),
        }
    }
    if let Some(parent) = path.parent().filter(|p| !p.as_os_str().is_empty()) {
        ensure_dir(parent)?;
    }
    let h5 = |action: &str| library_error(path, action);
    let tmp = temporary_path(path);
    let result = (|| {
        let file = File::create(&tmp).map_err(h5("creating the file"))?;
        let grid = |a: usize| [lo[a], hi[a], 1.0];
        let ints = |v: [usize; 3]| v.map(|x| x as i32);
        (|| {
            scalar_attr(&file, "NumCycles", cycle as i32)?;
            scalar_attr(&file, "Time", time)?;
            let coordinates = FixedAscii::<32>::from_ascii(b"cartesian")
                .map_err(|e| ::hdf5::Error::from(e.to_string()))?;
            file.new_attr::<FixedAscii<32>>()
                .create("Coordinates")?
                .write_scalar(&coordinates)?;
            attr(&file, "RootGridX1", &grid(0))?;
            attr(&file, "RootGridX2", &grid(1))?;
            attr(&file, "RootGridX3", &grid(2))?;
            attr(&file, "RootGridSize", &ints(n))?;
            scalar_attr(&file, "NumMeshBlocks", 1i32)?;
            attr(&file, "MeshBlockSize", &ints(n))?;
            scalar_attr(&file, "MaxLevel", 0i32)?;
            let ascii = |s: &str| {
                FixedAscii::<64>::from_ascii(s.as_bytes())
                    .map_err(|e| ::hdf5::Error::from(e.to_string()))
            };
            let names: Vec<FixedAscii<64>> = vars
                .iter()
                .map(|(name, _)| ascii(name))
                .collect::<Result<_, _>>()?;
            attr(&file, "DatasetNames", &[ascii("prim")?])?;
            attr(&file, "NumVariables", &[vars.len() as i32])?;
            attr(&file, "VariableNames", &names)?;
            Ok(())
        })()
        .map_err(h5("writing the root attributes"))?;
        (|| {
            dataset(&file, "Levels", &[1], &[0i32])?;
            dataset(&file, "LogicalLocations", &[1, 3], &[0i64; 3])?;
            for a in 0..3 {
                let f = faces(a);
                dataset(&file, &format!("x{}f", a + 1), &[1, f.len()], &f)?;
                let c = centres(a);
                dataset(&file, &format!("x{}v", a + 1), &[1, c.len()], &c)?;
            }
            dataset(&file, "prim", &[vars.len(), 1, n[2], n[1], n[0]], &prim)
        })()
        .map_err(h5("writing the datasets"))?;
        file.close().map_err(h5("closing the file"))?;
        fs::rename(&tmp, path).map_err(|e| OutputError::io("rename into", path, e))
    })();
    if result.is_err() {
        let _ = fs::remove_file(&tmp);
        return result;
    }
    let name = path
        .file_name()
        .map(|f| f.to_string_lossy().into_owned())
        .unwrap_or_default();
    let xdmf = xdmf_text(&name, time, n, &vars);
    let mut xdmf_path = path.as_os_str().to_owned();
    xdmf_path.push(".xdmf");
    write_atomic(Path::new(&xdmf_path), |w| w.write_all(xdmf.as_bytes()))
}

/// The XDMF (version 2) description of one `.athdf` file, as Athena++
/// writes it: a rectilinear mesh from the face coordinates and one cell
/// attribute per variable, each a hyperslab of `prim`.
fn xdmf_text(file: &str, time: f64, n: [usize; 3], vars: &[(String, Option<&[f64]>)]) -> String {
    let [nx, ny, nz] = n;
    let nv = vars.len();
    let mut t = String::new();
    t += "<?xml version=\"1.0\" ?>\n<!DOCTYPE Xdmf SYSTEM \"Xdmf.dtd\" []>\n<Xdmf Version=\"2.0\">\n<Domain>\n";
    t += "<Grid Name=\"Mesh\" GridType=\"Collection\">\n";
    t += &format!("  <Time Value=\"{time:e}\"/>\n");
    t += "  <Grid Name=\"MeshBlock0\" GridType=\"Uniform\">\n";
    t += &format!(
        "    <Topology TopologyType=\"3DRectMesh\" NumberOfElements=\"{} {} {}\"/>\n",
        nz + 1,
        ny + 1,
        nx + 1
    );
    t += "    <Geometry GeometryType=\"VXVYVZ\">\n";
    for (a, m) in [nx, ny, nz].iter().enumerate() {
        t += &format!(
            "      <DataItem ItemType=\"HyperSlab\" Dimensions=\"{f}\">\n        <DataItem Dimensions=\"3 2\" NumberType=\"Int\"> 0 0 1 1 1 {f} </DataItem>\n        <DataItem Dimensions=\"1 {f}\" Format=\"HDF\" NumberType=\"Float\" Precision=\"8\"> {file}:/x{k}f </DataItem>\n      </DataItem>\n",
            f = m + 1,
            k = a + 1
        );
    }
    t += "    </Geometry>\n";
    for (v, (name, _)) in vars.iter().enumerate() {
        t += &format!(
            "    <Attribute Name=\"{name}\" Center=\"Cell\">\n      <DataItem ItemType=\"HyperSlab\" Dimensions=\"{nz} {ny} {nx}\">\n        <DataItem Dimensions=\"3 5\" NumberType=\"Int\"> {v} 0 0 0 0 1 1 1 1 1 1 1 {nz} {ny} {nx} </DataItem>\n        <DataItem Dimensions=\"{nv} 1 {nz} {ny} {nx}\" Format=\"HDF\" NumberType=\"Float\" Precision=\"8\"> {file}:/prim </DataItem>\n      </DataItem>\n    </Attribute>\n"
        );
    }
    t += "  </Grid>\n</Grid>\n</Domain>\n</Xdmf>\n";
    t
}

fn scalar_attr<T: H5Type>(location: &::hdf5::Location, name: &str, value: T) -> ::hdf5::Result<()> {
    location.new_attr::<T>().create(name)?.write_scalar(&value)
}

fn dataset<T: H5Type>(
    group: &Group,
    name: &str,
    shape: &[usize],
    data: &[T],
) -> ::hdf5::Result<()> {
    group
        .new_dataset::<T>()
        .shape(shape)
        .create(name)?
        .write_raw(data)
}
