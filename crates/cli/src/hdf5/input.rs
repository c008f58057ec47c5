//! HDF5 initial conditions: SPH particles in the
//! SWIFT/GADGET layout and meshes in Athena++'s `.athdf` layout.

use std::path::Path;

use ::hdf5::types::{FixedAscii, VarLenAscii, VarLenUnicode};
use ::hdf5::{File, Group, H5Type};

use hydrokit::input::{
    check_particles, position_location, rows_of, violation, Field, InputError, InputFormat,
    MeshData, ParticleData, Range, Thermal,
};

fn open(path: &Path) -> Result<File, InputError> {
    File::open(path).map_err(|e| {
        InputError::new(
            path,
            None,
            format!("cannot open as HDF5 (missing, truncated or not an HDF5 file): {e}"),
        )
    })
}

fn group(path: &Path, file: &File, name: &str) -> Result<Group, InputError> {
    file.group(name).map_err(|e| {
        InputError::new(
            path,
            Some(format!("group /{name}")),
            format!("missing or unreadable: {e}"),
        )
    })
}

/// An attribute's values, converted to `T`.
fn attr<T: H5Type>(
    path: &Path,
    g: &Group,
    gname: &str,
    name: &str,
) -> Result<Option<Vec<T>>, InputError> {
    if !g
        .attr_names()
        .map(|n| n.iter().any(|a| a == name))
        .unwrap_or(false)
    {
        return Ok(None);
    }
    g.attr(name)
        .and_then(|a| a.read_raw::<T>())
        .map(Some)
        .map_err(|e| {
            InputError::new(
                path,
                Some(format!("attribute {gname}/{name}")),
                format!("unreadable: {e}"),
            )
        })
}

/// A text attribute, whichever string type it was written with.
fn text_attr(g: &Group, name: &str) -> Option<String> {
    let a = g.attr(name).ok()?;
    if let Ok(s) = a.read_scalar::<FixedAscii<1024>>() {
        return Some(s.as_str().to_string());
    }
    if let Ok(s) = a.read_scalar::<VarLenUnicode>() {
        return Some(s.as_str().to_string());
    }
    if let Ok(s) = a.read_scalar::<VarLenAscii>() {
        return Some(s.as_str().to_string());
    }
    a.read_scalar::<i64>().ok().map(|v| v.to_string())
}

/// A dataset of `rows` × `width` values, converted to `T` (None when absent).
fn dataset<T: H5Type>(
    path: &Path,
    g: &Group,
    name: &str,
    rows: usize,
    width: usize,
) -> Result<Option<Vec<T>>, InputError> {
    if !g.link_exists(name) {
        return Ok(None);
    }
    let full = format!("{}/{name}", g.name());
    let ds = g.dataset(name).map_err(|e| {
        InputError::new(
            path,
            Some(format!("dataset {full}")),
            format!("unreadable: {e}"),
        )
    })?;
    let shape = ds.shape();
    let fits = match width {
        1 => shape == [rows] || shape == [rows, 1],
        w => shape == [rows, w],
    };
    if !fits {
        let wanted = if width == 1 {
            format!("[{rows}]")
        } else {
            format!("[{rows}, {width}]")
        };
        return Err(InputError::new(
            path,
            Some(format!("dataset {full}")),
            format!("has shape {shape:?}, but the header's particle count needs {wanted}"),
        ));
    }
    ds.read_raw::<T>().map(Some).map_err(|e| {
        InputError::new(
            path,
            Some(format!("dataset {full}")),
            format!("unreadable (truncated file?): {e}"),
        )
    })
}

/// The first of `names` present.
fn first_of<T: H5Type>(
    path: &Path,
    g: &Group,
    names: &[&'static str],
    rows: usize,
    width: usize,
) -> Result<Option<(Vec<T>, &'static str)>, InputError> {
    for name in names {
        if let Some(v) = dataset::<T>(path, g, name, rows, width)? {
            return Ok(Some((v, name)));
        }
    }
    Ok(None)
}

/// Reads SPH particles (`/PartType0`) from an HDF5 file in the SWIFT/GADGET
/// layout for a `dimension`-D scene.
///
/// * `/Header`: `NumPart_ThisFile` (or `NumPart_Total`) gives the gas
///   particle count; `Dimension` (3 when absent, as in GADGET) must be the
///   scene's; `BoxSize` (one value or three) is the box [0, L); a
///   `MassTable` entry stands in for `Masses` when that is absent;
///   `Flag_Entropy_ICs` = 1 makes `InternalEnergy` an entropy, as in
///   GADGET.
/// * `/PartType0`: `Coordinates` and `Velocities` (N × 3, the first
///   `dimension` columns used), `Masses`, `InternalEnergy`,
///   `InternalEnergies` or `Entropies`, optional `SmoothingLength` or
///   `SmoothingLengths` (SWIFT's h = 2σ, converted to hydrokit's h with
///   `swift_h_per_h`), optional `ParticleIDs`.
/// * `/Parameters` `InitialConditions:periodic`, when present, says whether
///   the box is periodic.
///
/// # Errors
/// An [`InputError`] naming the file and the group, attribute or dataset
/// and row at fault.
pub fn read_particles_hdf5(
    path: &Path,
    dimension: usize,
    swift_h_per_h: f64,
) -> Result<ParticleData, InputError> {
    let file = open(path)?;
    let header = group(path, &file, "Header")?;
    let counts = match attr::<u64>(path, &header, "/Header", "NumPart_ThisFile")? {
        Some(c) => c,
        None => attr::<u64>(path, &header, "/Header", "NumPart_Total")?.ok_or_else(|| {
            InputError::new(
                path,
                Some("group /Header".into()),
                "has no NumPart_ThisFile or NumPart_Total attribute",
            )
        })?,
    };
    let files = attr::<i64>(path, &header, "/Header", "NumFilesPerSnapshot")?
        .and_then(|f| f.first().copied())
        .unwrap_or(1);
    if files > 1 {
        return Err(InputError::new(
            path,
            Some("attribute /Header/NumFilesPerSnapshot".into()),
            format!("is {files}: a snapshot split over several files cannot be read; join its files into one first"),
        ));
    }
    let n = usize::try_from(counts.first().copied().unwrap_or(0)).unwrap_or(usize::MAX);
    if n == 0 {
        return Err(InputError::new(
            path,
            Some("attribute /Header/NumPart_ThisFile".into()),
            "says there are no gas particles (PartType0)",
        ));
    }
    let d_file = attr::<i64>(path, &header, "/Header", "Dimension")?
        .and_then(|d| d.first().copied())
        .unwrap_or(3);
    if d_file != dimension as i64 {
        return Err(InputError::new(
            path,
            Some("attribute /Header/Dimension".into()),
            format!("is {d_file} but the scene is {dimension}-D"),
        ));
    }
    let box_size = attr::<f64>(path, &header, "/Header", "BoxSize")?.map(|b| match b.len() {
        1 => vec![b[0]; dimension],
        _ => b.into_iter().take(dimension).collect::<Vec<f64>>(),
    });
    if let Some(b) = &box_size {
        if b.len() != dimension || b.iter().any(|l| !(l.is_finite() && *l > 0.0)) {
            return Err(InputError::new(
                path,
                Some("attribute /Header/BoxSize".into()),
                format!("is {b:?}: it needs {dimension} finite values > 0"),
            ));
        }
    }
    let entropy_flag = attr::<i64>(path, &header, "/Header", "Flag_Entropy_ICs")?
        .and_then(|f| f.first().copied())
        .unwrap_or(0)
        != 0;
    let periodic = file
        .group("Parameters")
        .ok()
        .and_then(|g| text_attr(&g, "InitialConditions:periodic"))
        .and_then(|s| s.trim().parse::<i64>().ok())
        .map(|p| p != 0);

    let part = group(path, &file, "PartType0")?;
    let need = |name: &str| {
        InputError::new(
            path,
            Some(format!("dataset /PartType0/{name}")),
            "is missing",
        )
    };
    let columns = |v: Vec<f64>| -> Vec<f64> {
        (0..n)
            .flat_map(|k| v[3 * k..3 * k + dimension].to_vec())
            .collect()
    };
    let x = columns(
        dataset::<f64>(path, &part, "Coordinates", n, 3)?.ok_or_else(|| need("Coordinates"))?,
    );
    let v = columns(
        dataset::<f64>(path, &part, "Velocities", n, 3)?.ok_or_else(|| need("Velocities"))?,
    );
    let m = match dataset::<f64>(path, &part, "Masses", n, 1)? {
        Some(m) => m,
        None => {
            let table = attr::<f64>(path, &header, "/Header", "MassTable")?;
            match table.and_then(|t| t.first().copied()).filter(|&m| m > 0.0) {
                Some(m) => vec![m; n],
                None => return Err(need("Masses (and /Header/MassTable[0] is not > 0)")),
            }
        }
    };
    let (thermal, thermal_name) = match first_of::<f64>(
        path,
        &part,
        &["InternalEnergy", "InternalEnergies", "Entropies"],
        n,
        1,
    )? {
        Some((values, "Entropies")) => (Thermal::Entropy(values), "Entropies"),
        Some((values, name)) if entropy_flag => (Thermal::Entropy(values), name),
        Some((values, name)) => (Thermal::InternalEnergy(values), name),
        None => return Err(need("InternalEnergy (or InternalEnergies, Entropies)")),
    };
    let h = first_of::<f64>(path, &part, &["SmoothingLength", "SmoothingLengths"], n, 1)?;
    let h_name = h.as_ref().map_or("SmoothingLength", |(_, name)| name);
    let ids = dataset::<u64>(path, &part, "ParticleIDs", n, 1)?;
    // IDs travel with the particles as f64 columns: exact below 2^53.
    if let Some(k) = ids
        .as_ref()
        .and_then(|ids| ids.iter().position(|&i| i >= 1 << 53))
    {
        return Err(InputError::new(
            path,
            Some(format!("dataset /PartType0/ParticleIDs, row {k}")),
            "is 2^53 or more: hydrokit keeps IDs below 2^53 (exact in its f64 columns)",
        ));
    }
    let data = ParticleData {
        dimension,
        x,
        v,
        m,
        thermal,
        h: h.map(|(h, _)| h.into_iter().map(|h| h / swift_h_per_h).collect()),
        ids,
        box_size,
        periodic,
    };
    check_particles(path, &data, |field, k, a| {
        let (name, component) = match field {
            Field::Position => return position_location(InputFormat::Hdf5, k, a),
            Field::Velocity => ("Velocities", Some(a)),
            Field::Mass => ("Masses", None),
            Field::Thermal => (thermal_name, None),
            Field::SmoothingLength => (h_name, None),
            Field::Id => ("ParticleIDs", None),
        };
        match component {
            Some(a) => format!("dataset /PartType0/{name}, row {k}, component {a}"),
            None => format!("dataset /PartType0/{name}, row {k}"),
        }
    })?;
    Ok(data)
}

/// Reads a uniform mesh from an Athena++ `.athdf` file (any number of mesh
/// blocks at level 0, as Athena++ and hydrokit write them) for a
/// `dimension`-D scene: the root grid from `RootGridX1`–`X3` and
/// `RootGridSize`, the cells from each block's `LogicalLocations`, and the
/// variables `rho`, `press` and `vel1`… from the dataset that holds them.
///
/// # Errors
/// An [`InputError`] naming the file and the attribute, dataset or cell.
pub fn read_mesh_athdf(path: &Path, dimension: usize) -> Result<MeshData, InputError> {
    let file = open(path)?;
    let root: &Group = &file;
    let need = |name: &str| InputError::new(path, Some(format!("attribute /{name}")), "is missing");
    let ints = |name: &str| -> Result<Vec<i64>, InputError> {
        attr::<i64>(path, root, "", name)?.ok_or_else(|| need(name))
    };
    let size = ints("RootGridSize")?;
    let block = ints("MeshBlockSize")?;
    let blocks = ints("NumMeshBlocks")?.first().copied().unwrap_or(0);
    let max_level = attr::<i64>(path, root, "", "MaxLevel")?
        .and_then(|l| l.first().copied())
        .unwrap_or(0);
    if max_level != 0 {
        return Err(InputError::new(
            path,
            Some("attribute /MaxLevel".into()),
            format!("is {max_level}: hydrokit's mesh is uniform, so only level-0 (unrefined) files can be read"),
        ));
    }
    if size.len() != 3
        || block.len() != 3
        || size.iter().chain(&block).any(|&s| s < 1)
        || blocks < 1
    {
        return Err(InputError::new(
            path,
            Some("attribute /RootGridSize".into()),
            format!("RootGridSize {size:?}, MeshBlockSize {block:?} and NumMeshBlocks {blocks} do not describe a mesh"),
        ));
    }
    let found = 3 - size.iter().rev().take_while(|&&s| s == 1).count().min(2);
    if found != dimension {
        return Err(InputError::new(
            path,
            Some("attribute /RootGridSize".into()),
            format!("is {size:?}, a {found}-D mesh, but the scene is {dimension}-D"),
        ));
    }
    let mut lower = Vec::new();
    let mut upper = Vec::new();
    for a in 0..dimension {
        let name = format!("RootGridX{}", a + 1);
        let g = attr::<f64>(path, root, "", &name)?.ok_or_else(|| need(&name))?;
        if g.len() != 3 || !(g[0].is_finite() && g[1].is_finite() && g[1] > g[0]) || g[2] != 1.0 {
            return Err(InputError::new(
                path,
                Some(format!("attribute /{name}")),
                format!("is {g:?}: it needs min < max and a cell-size ratio of 1 (a uniform mesh)"),
            ));
        }
        lower.push(g[0]);
        upper.push(g[1]);
    }
    let cells: Vec<usize> = size[..dimension].iter().map(|&s| s as usize).collect();
    let nb = blocks as usize;
    let bs: Vec<usize> = block.iter().map(|&b| b as usize).collect();
    // The blocks must tile the root grid: each axis a whole number of
    // blocks, as many blocks as that makes, and no more cells than memory
    // can take (checked before anything is allocated).
    let tiles: Option<usize> = (0..3).try_fold(1usize, |t, a| {
        let n = if a < dimension { cells[a] } else { 1 };
        (n % bs[a] == 0).then(|| t.checked_mul(n / bs[a])).flatten()
    });
    let total = cells.iter().try_fold(1usize, |t, &n| t.checked_mul(n));
    let per_block = bs[0] * bs[1] * bs[2];
    let (Some(tiles), Some(total)) = (tiles, total) else {
        return Err(InputError::new(
            path,
            Some("attribute /MeshBlockSize".into()),
            format!("is {block:?}: it must divide RootGridSize {size:?} on every axis"),
        ));
    };
    if tiles != nb {
        return Err(InputError::new(
            path,
            Some("attribute /NumMeshBlocks".into()),
            format!("is {nb}, but {block:?} blocks tile the {size:?} root grid {tiles} times"),
        ));
    }
    let locations = dataset::<i64>(path, root, "LogicalLocations", nb, 3)?.ok_or_else(|| {
        InputError::new(path, Some("dataset /LogicalLocations".into()), "is missing")
    })?;
    // Each block's first cell (flat, x fastest), checked once.
    let mut origins = Vec::with_capacity(nb);
    for b in 0..nb {
        let loc = &locations[3 * b..3 * b + 3];
        let start: Option<Vec<usize>> = (0..3)
            .map(|a| {
                let l = usize::try_from(loc[a]).ok()?;
                let g = l.checked_mul(bs[a])?;
                let n = if a < dimension { cells[a] } else { 1 };
                (g + bs[a] <= n).then_some(g)
            })
            .collect();
        let Some(start) = start else {
            return Err(InputError::new(
                path,
                Some(format!("dataset /LogicalLocations, row {b}")),
                format!("block at {loc:?} lies outside the root grid {size:?}"),
            ));
        };
        origins.push(start);
    }
    let flat = |g: [usize; 3]| -> usize {
        let mut flat = 0;
        let mut stride = 1;
        for a in 0..dimension {
            flat += g[a] * stride;
            stride *= cells[a];
        }
        flat
    };
    // Which dataset and slot holds each variable.
    let datasets = text_list(path, root, "DatasetNames")?;
    let counts = ints("NumVariables")?;
    let variables = text_list(path, root, "VariableNames")?;
    let mut slots = std::collections::HashMap::new();
    let mut k = 0;
    for (name, &count) in datasets.iter().zip(&counts) {
        for j in 0..count.max(0) as usize {
            if let Some(var) = variables.get(k) {
                slots.insert(var.clone(), (name.clone(), j, count as usize));
            }
            k += 1;
        }
    }
    // Each dataset is read once, whatever number of variables it holds.
    let mut read_sets: std::collections::HashMap<String, Vec<f64>> = Default::default();
    let mut read = |var: &str, range: Range| -> Result<Vec<f64>, InputError> {
        let (name, slot, count) = slots.get(var).cloned().ok_or_else(|| {
            InputError::new(
                path,
                Some("attribute /VariableNames".into()),
                format!("has no `{var}` (variables: [{}])", variables.join(", ")),
            )
        })?;
        if !read_sets.contains_key(&name) {
            let ds = root.dataset(&name).map_err(|e| {
                InputError::new(
                    path,
                    Some(format!("dataset /{name}")),
                    format!("unreadable: {e}"),
                )
            })?;
            let wanted = [count, nb, bs[2], bs[1], bs[0]];
            if ds.shape() != wanted {
                return Err(InputError::new(
                    path,
                    Some(format!("dataset /{name}")),
                    format!(
                        "has shape {:?}, but the attributes need {wanted:?}",
                        ds.shape()
                    ),
                ));
            }
            let all = ds.read_raw::<f64>().map_err(|e| {
                InputError::new(
                    path,
                    Some(format!("dataset /{name}")),
                    format!("unreadable (truncated file?): {e}"),
                )
            })?;
            read_sets.insert(name.clone(), all);
        }
        let all = &read_sets[&name];
        let mut out = vec![0.0; total];
        let mut covered = vec![false; total];
        for (b, start) in origins.iter().enumerate() {
            let base = (slot * nb + b) * per_block;
            for kz in 0..bs[2] {
                for ky in 0..bs[1] {
                    for kx in 0..bs[0] {
                        let value = all[base + (kz * bs[1] + ky) * bs[0] + kx];
                        if let Some(why) = violation(value, range) {
                            return Err(InputError::new(
                                path,
                                Some(format!(
                                    "dataset /{name}, variable `{var}`, block {b}, cell ({kx}, {ky}, {kz})"
                                )),
                                format!("{value} {why}"),
                            ));
                        }
                        let c = flat([start[0] + kx, start[1] + ky, start[2] + kz]);
                        out[c] = value;
                        covered[c] = true;
                    }
                }
            }
        }
        if let Some(c) = covered.iter().position(|&done| !done) {
            return Err(InputError::new(
                path,
                Some("dataset /LogicalLocations".into()),
                format!("the mesh blocks leave cell {c} (flat, x fastest) uncovered"),
            ));
        }
        Ok(out)
    };
    let rho = read("rho", Range::Positive)?;
    let p = read("press", Range::Positive)?;
    let vels: Vec<Vec<f64>> = (1..=dimension)
        .map(|a| read(&format!("vel{a}"), Range::Finite))
        .collect::<Result<_, _>>()?;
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

/// A list-of-strings attribute of the root group.
fn text_list(path: &Path, root: &Group, name: &str) -> Result<Vec<String>, InputError> {
    let a = root
        .attr(name)
        .map_err(|_| InputError::new(path, Some(format!("attribute /{name}")), "is missing"))?;
    if let Ok(v) = a.read_raw::<FixedAscii<256>>() {
        return Ok(v.iter().map(|s| s.as_str().to_string()).collect());
    }
    if let Ok(v) = a.read_raw::<VarLenUnicode>() {
        return Ok(v.iter().map(|s| s.as_str().to_string()).collect());
    }
    Err(InputError::new(
        path,
        Some(format!("attribute /{name}")),
        "is not a list of strings",
    ))
}
