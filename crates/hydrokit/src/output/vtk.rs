//! VTK XML snapshots for ParaView and VisIt: particles as poly-data
//! vertices (`.vtp`), a uniform mesh as image data (`.vti`), and a `.pvd`
//! collection that lists the snapshots with their times, so a whole run
//! opens as one time series.
//!
//! The files are the XML formats of the VTK file-format documentation
//! ("VTK XML Formats": `PolyData`, `ImageData`, `Collection`), written in
//! ASCII with every number in shortest round-trip exponent form, so they
//! need no library and read back to the same bits. Positions and
//! velocities become 3-component arrays (zero-padded below 3-D); every
//! other column is a scalar array of its own name. The snapshot time is
//! the `TIME` field-data array, which ParaView shows.

use std::io::{self, Write};
use std::path::Path;

use super::{ensure_dir, write_atomic, OutputError, Table};

const POSITIONS: [&str; 3] = ["x", "y", "z"];
const VELOCITIES: [&str; 3] = ["vx", "vy", "vz"];

fn data_error(path: &Path, message: String) -> OutputError {
    OutputError::Data {
        path: path.to_path_buf(),
        message,
    }
}

/// Writes `values` as ASCII, a few per line.
fn numbers(w: &mut dyn Write, values: impl Iterator<Item = f64>) -> io::Result<()> {
    for (k, v) in values.enumerate() {
        if k % 6 == 0 {
            w.write_all(b"\n")?;
        } else {
            w.write_all(b" ")?;
        }
        write!(w, "{v:e}")?;
    }
    w.write_all(b"\n")
}

/// The scalar columns: every column but the coordinates and velocities.
fn scalars(table: &Table) -> impl Iterator<Item = (&str, &[f64])> {
    table
        .columns
        .iter()
        .filter(|(name, _)| {
            !POSITIONS.contains(&name.as_str()) && !VELOCITIES.contains(&name.as_str())
        })
        .map(|(name, values)| (name.as_str(), values.as_slice()))
}

/// N × 3 values of `names[..]` columns, zero where a column is absent.
fn vectors<'a>(table: &'a Table, names: &'a [&str; 3]) -> impl Iterator<Item = f64> + 'a {
    let cols: [Option<&[f64]>; 3] = names.map(|n| table.column(n));
    (0..table.len()).flat_map(move |i| (0..3).map(move |a| cols[a].map_or(0.0, |c| c[i])))
}

fn array_open(w: &mut dyn Write, name: &str, components: usize) -> io::Result<()> {
    write!(
        w,
        "<DataArray type=\"Float64\" Name=\"{name}\" NumberOfComponents=\"{components}\" format=\"ascii\">"
    )
}

/// The field data holding the snapshot time.
fn time_field(w: &mut dyn Write, time: f64) -> io::Result<()> {
    writeln!(
        w,
        "<FieldData><DataArray type=\"Float64\" Name=\"TIME\" NumberOfTuples=\"1\" format=\"ascii\">{time:e}</DataArray></FieldData>"
    )
}

/// The point or cell data: velocity as a vector, then each scalar.
fn attributes(w: &mut dyn Write, table: &Table, tag: &str) -> io::Result<()> {
    writeln!(w, "<{tag} Vectors=\"velocity\">")?;
    array_open(w, "velocity", 3)?;
    numbers(w, vectors(table, &VELOCITIES))?;
    writeln!(w, "</DataArray>")?;
    for (name, values) in scalars(table) {
        array_open(w, name, 1)?;
        numbers(w, values.iter().copied())?;
        writeln!(w, "</DataArray>")?;
    }
    writeln!(w, "</{tag}>")
}

/// Checks that `table` has the coordinate columns of `dimension` axes and
/// none beyond, and that column names can stand in XML.
fn check(
    path: &Path,
    table: &Table,
    dimension: usize,
    coordinates: bool,
) -> Result<(), OutputError> {
    if !(1..=3).contains(&dimension) {
        return Err(data_error(
            path,
            format!("dimension {dimension} is not 1, 2 or 3"),
        ));
    }
    for axis in 0..3 {
        let wanted = axis < dimension;
        for name in [POSITIONS[axis], VELOCITIES[axis]] {
            let is_position = name == POSITIONS[axis];
            if wanted && (coordinates || !is_position) && table.column(name).is_none() {
                return Err(data_error(
                    path,
                    format!("the table has no `{name}` column"),
                ));
            }
            if !wanted && table.column(name).is_some() {
                return Err(data_error(
                    path,
                    format!("column `{name}` given for a {dimension}-D snapshot"),
                ));
            }
        }
    }
    if let Some((name, _)) = table
        .columns
        .iter()
        .find(|(n, _)| n.contains(['<', '>', '&', '"']) || n == "velocity")
    {
        return Err(data_error(
            path,
            format!("column `{name}` cannot name a VTK array"),
        ));
    }
    Ok(())
}

/// Writes particles as a VTK XML poly-data file of vertices: `Points` from
/// the `x` (`y`, `z`) columns, a `velocity` vector from `vx` (`vy`, `vz`),
/// and every other column as point data.
///
/// # Errors
/// [`OutputError::Data`] for a missing coordinate or velocity
/// column, a column beyond `dimension` or a name XML cannot hold;
/// [`OutputError::Io`] when the file system refuses.
pub fn write_vtk_particles(
    path: &Path,
    time: f64,
    dimension: usize,
    table: &Table,
) -> Result<(), OutputError> {
    check(path, table, dimension, true)?;
    if let Some(parent) = path.parent().filter(|p| !p.as_os_str().is_empty()) {
        ensure_dir(parent)?;
    }
    let n = table.len();
    write_atomic(path, |w| {
        writeln!(w, "<?xml version=\"1.0\"?>")?;
        writeln!(
            w,
            "<VTKFile type=\"PolyData\" version=\"1.0\" byte_order=\"LittleEndian\" header_type=\"UInt64\">"
        )?;
        writeln!(w, "<PolyData>")?;
        time_field(w, time)?;
        writeln!(
            w,
            "<Piece NumberOfPoints=\"{n}\" NumberOfVerts=\"{n}\" NumberOfLines=\"0\" NumberOfStrips=\"0\" NumberOfPolys=\"0\">"
        )?;
        attributes(w, table, "PointData")?;
        writeln!(w, "<Points>")?;
        array_open(w, "position", 3)?;
        numbers(w, vectors(table, &POSITIONS))?;
        writeln!(w, "</DataArray>\n</Points>\n<Verts>")?;
        write!(
            w,
            "<DataArray type=\"Int64\" Name=\"connectivity\" format=\"ascii\">"
        )?;
        for k in 0..n {
            write!(w, "{}{k}", if k % 12 == 0 { "\n" } else { " " })?;
        }
        writeln!(w, "\n</DataArray>")?;
        write!(
            w,
            "<DataArray type=\"Int64\" Name=\"offsets\" format=\"ascii\">"
        )?;
        for k in 1..=n {
            write!(w, "{}{k}", if k % 12 == 1 { "\n" } else { " " })?;
        }
        writeln!(
            w,
            "\n</DataArray>\n</Verts>\n</Piece>\n</PolyData>\n</VTKFile>"
        )
    })
}

/// Writes a uniform mesh as VTK XML image data: `cells` per axis on the box
/// from `lower` to `upper`, the table's rows being the cells (x fastest, as
/// VTK orders them), a `velocity` vector from `vx` (`vy`, `vz`) and every
/// other column but the cell centres as cell data. Below 3-D the missing
/// axes are one cell thick, with the first axis's spacing.
///
/// # Errors
/// [`OutputError::Data`] when the corners or cell counts do not
/// match the dimension, the row count is not the number of cells, or a
/// column is missing or misnamed; [`OutputError::Io`] when the file system
/// refuses.
pub fn write_vtk_mesh(
    path: &Path,
    time: f64,
    cells: &[usize],
    lower: &[f64],
    upper: &[f64],
    table: &Table,
) -> Result<(), OutputError> {
    let d = cells.len();
    check(path, table, d, false)?;
    if lower.len() != d || upper.len() != d {
        return Err(data_error(
            path,
            format!("a {d}-D mesh needs {d} lower and upper bounds"),
        ));
    }
    if cells.iter().product::<usize>() != table.len() {
        return Err(data_error(
            path,
            format!("{cells:?} cells but the table has {} rows", table.len()),
        ));
    }
    let dx: Vec<f64> = (0..d)
        .map(|a| (upper[a] - lower[a]) / cells[a] as f64)
        .collect();
    if dx.iter().any(|h| !(h.is_finite() && *h > 0.0)) {
        return Err(data_error(
            path,
            format!("the mesh {lower:?} to {upper:?} has no volume"),
        ));
    }
    let axis = |a: usize| {
        if a < d {
            (cells[a], lower[a], dx[a])
        } else {
            (1, 0.0, dx[0])
        }
    };
    let (n, o, h): (Vec<usize>, Vec<f64>, Vec<f64>) = (0..3).map(axis).fold(
        (vec![], vec![], vec![]),
        |(mut n, mut o, mut h), (a, b, c)| {
            n.push(a);
            o.push(b);
            h.push(c);
            (n, o, h)
        },
    );
    if let Some(parent) = path.parent().filter(|p| !p.as_os_str().is_empty()) {
        ensure_dir(parent)?;
    }
    // The cell centres are implied by the extent; they are not cell data.
    let mut data = Table::new();
    for (name, values) in &table.columns {
        if !POSITIONS.contains(&name.as_str()) {
            data.push(name, values.clone())?;
        }
    }
    let extent = format!("0 {} 0 {} 0 {}", n[0], n[1], n[2]);
    write_atomic(path, |w| {
        writeln!(w, "<?xml version=\"1.0\"?>")?;
        writeln!(
            w,
            "<VTKFile type=\"ImageData\" version=\"1.0\" byte_order=\"LittleEndian\" header_type=\"UInt64\">"
        )?;
        writeln!(
            w,
            "<ImageData WholeExtent=\"{extent}\" Origin=\"{:e} {:e} {:e}\" Spacing=\"{:e} {:e} {:e}\">",
            o[0], o[1], o[2], h[0], h[1], h[2]
        )?;
        time_field(w, time)?;
        writeln!(w, "<Piece Extent=\"{extent}\">")?;
        attributes(w, &data, "CellData")?;
        writeln!(w, "</Piece>\n</ImageData>\n</VTKFile>")
    })
}

/// Writes a ParaView collection (`.pvd`) listing `entries` (time, file name
/// relative to the collection) as one time series.
///
/// # Errors
/// [`OutputError::Io`] when the file system refuses.
pub fn write_pvd(path: &Path, entries: &[(f64, String)]) -> Result<(), OutputError> {
    if let Some(parent) = path.parent().filter(|p| !p.as_os_str().is_empty()) {
        ensure_dir(parent)?;
    }
    write_atomic(path, |w| {
        writeln!(w, "<?xml version=\"1.0\"?>")?;
        writeln!(
            w,
            "<VTKFile type=\"Collection\" version=\"1.0\">\n<Collection>"
        )?;
        for (time, file) in entries {
            writeln!(
                w,
                "<DataSet timestep=\"{time:e}\" part=\"0\" file=\"{file}\"/>"
            )?;
        }
        writeln!(w, "</Collection>\n</VTKFile>")
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn dir(tag: &str) -> std::path::PathBuf {
        let d = std::env::temp_dir().join(format!("hydrokit-vtk-{tag}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&d);
        d
    }

    #[test]
    fn particles_are_vertices_with_point_data() {
        let d = dir("p");
        let mut t = Table::new();
        t.push("x", vec![0.25, 0.75]).unwrap();
        t.push("y", vec![0.5, 0.5]).unwrap();
        t.push("vx", vec![1.0, -1.0]).unwrap();
        t.push("vy", vec![0.0, 1e-300]).unwrap();
        t.push("rho", vec![1.0, 2.0]).unwrap();
        let path = d.join("s.vtp");
        write_vtk_particles(&path, 0.5, 2, &t).unwrap();
        let text = std::fs::read_to_string(&path).unwrap();
        assert!(text.contains("NumberOfPoints=\"2\" NumberOfVerts=\"2\""));
        assert!(
            text.contains("\n2.5e-1 5e-1 0e0 7.5e-1 5e-1 0e0\n"),
            "{text}"
        );
        assert!(text.contains("\n1e0 0e0 0e0 -1e0 1e-300 0e0\n"), "{text}");
        assert!(text.contains("Name=\"rho\""));
        assert!(text.contains(">5e-1</DataArray>"));
        // A 3-D column in a 2-D snapshot is refused.
        t.push("z", vec![0.0, 0.0]).unwrap();
        let e = write_vtk_particles(&path, 0.5, 2, &t).unwrap_err();
        assert!(
            e.to_string()
                .contains("column `z` given for a 2-D snapshot"),
            "{e}"
        );
        let _ = std::fs::remove_dir_all(&d);
    }

    #[test]
    fn a_mesh_is_image_data_with_cell_data() {
        let d = dir("m");
        let mut t = Table::new();
        t.push("x", vec![0.25, 0.75]).unwrap();
        t.push("rho", vec![1.0, 0.125]).unwrap();
        t.push("vx", vec![0.0, 0.0]).unwrap();
        let path = d.join("s.vti");
        write_vtk_mesh(&path, 0.0, &[2], &[0.0], &[1.0], &t).unwrap();
        let text = std::fs::read_to_string(&path).unwrap();
        assert!(
            text.contains(
                "WholeExtent=\"0 2 0 1 0 1\" Origin=\"0e0 0e0 0e0\" Spacing=\"5e-1 5e-1 5e-1\""
            ),
            "{text}"
        );
        assert!(text.contains("<CellData"));
        assert!(!text.contains("Name=\"x\""));
        let e = write_vtk_mesh(&path, 0.0, &[3], &[0.0], &[1.0], &t).unwrap_err();
        assert!(
            e.to_string().contains("[3] cells but the table has 2 rows"),
            "{e}"
        );
        write_pvd(&d.join("all.pvd"), &[(0.0, "s.vti".into())]).unwrap();
        let pvd = std::fs::read_to_string(d.join("all.pvd")).unwrap();
        assert!(pvd.contains("<DataSet timestep=\"0e0\" part=\"0\" file=\"s.vti\"/>"));
        let _ = std::fs::remove_dir_all(&d);
    }
}
