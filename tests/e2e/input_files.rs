//! Initial conditions from files (`generator = "file"`): CSV particles and
//! cells run to the same answer as the built-in generator that made them,
//! any hydrokit snapshot is valid input, and every bad file is refused with
//! a message naming the file, the column or dataset and the row. The HDF5
//! cases (SWIFT/GADGET particles, Athena++ meshes) need `--features hdf5`.

use std::fs;
use std::path::Path;

use hydrokit::output::{read_snapshot_csv, read_summary, StopReason, Table};
use hydrokit::run::{build, run, RunOptions, STOP_SNAPSHOT};
use hydrokit::scene::{Scene, Source};

use crate::common;
use common::TempDir;

/// A scene whose `[initial]` reads `file` (relative to `dir`), with the
/// rest of the TOML given.
fn file_scene(dir: &Path, head: &str, initial: &str, tail: &str) -> Result<Scene, String> {
    let text = format!("{head}\n[initial]\ngenerator = \"file\"\n{initial}\n{tail}\n");
    Source {
        name: dir.join("scene.toml").display().to_string(),
        text,
        rewritten: false,
        dir: Some(dir.to_path_buf()),
    }
    .scene()
    .map_err(|e| e.to_string())
}

const SPH_1D: &str = "name = \"tube\"\nmethod = \"sph\"\ndimension = 1\nt_end = 0.01";
#[cfg_attr(not(feature = "hdf5"), allow(dead_code))]
const SPH_2D: &str = "name = \"square\"\nmethod = \"sph\"\ndimension = 2\nt_end = 0.01";
const MESH_1D: &str = "name = \"cells\"\nmethod = \"mesh\"\ndimension = 1\nt_end = 0.01";

/// The error of building a scene that reads `contents` as `name`.
fn refused(head: &str, name: &str, contents: &str, initial: &str) -> String {
    let dir = TempDir::new("bad");
    fs::write(dir.path().join(name), contents).unwrap();
    let scene = match file_scene(
        dir.path(),
        head,
        &format!("path = \"{name}\"\n{initial}"),
        "",
    ) {
        Ok(s) => s,
        Err(e) => return e,
    };
    match build(&scene) {
        Ok(_) => panic!("{name} was accepted:\n{contents}"),
        Err(e) => e.to_string(),
    }
}

fn assert_says(message: &str, needles: &[&str]) {
    for n in needles {
        assert!(message.contains(n), "{n:?} not in: {message}");
    }
}

/// Four particles of a 1-D periodic tube of length 1.
const GOOD_1D: &str =
    "x,vx,m,u\n0.125,0,0.25,1.5\n0.375,0,0.25,1.5\n0.625,0,0.25,1.5\n0.875,0,0.25,1.5\n";

#[test]
fn bad_csv_particle_files_name_the_file_column_and_row() {
    let box1 = "box = [1.0]";
    let cases: &[(&str, &str, &[&str])] = &[
        (
            "x,vx,u\n0.1,0,1\n",
            box1,
            &[
                "p.csv",
                "no `m` column (masses)",
                "the header has [x, vx, u]",
            ],
        ),
        (
            "x,vx,m\n0.1,0,1\n",
            box1,
            &[
                "no thermal column",
                "`u` (internal energy), `A` (entropy) or `p` (pressure)",
            ],
        ),
        (
            "x,vx,m,u\n0.1,0,1,1\n0.2,NaN,1,1\n",
            box1,
            &["column `vx`, line 3 (row 1)", "NaN is not finite"],
        ),
        (
            "x,vx,m,u\n0.1,0,-1,1\n",
            box1,
            &["column `m`, line 2 (row 0)", "-1 must be > 0"],
        ),
        (
            "x,vx,m,u,h\n0.1,0,1,1,0.1\n0.2,0,1,1,-0.1\n",
            box1,
            &["column `h`, line 3 (row 1)", "-0.1 must be > 0"],
        ),
        (
            "x,vx,m,u\n0.1,0,1,-2\n",
            box1,
            &["column `u`, line 2 (row 0)", "-2 must be >= 0"],
        ),
        (
            "x,vx,m,u\n0.1,0,1,1\n1.5,0,1,1\n",
            box1,
            &[
                "column `x`, line 3 (row 1)",
                "1.5 lies outside the periodic box [0, 1) (initial.box)",
            ],
        ),
        (
            "x,vx,m,u\n0.1,0,1,1\n0.2,0,1\n",
            box1,
            &["p.csv", "line 3", "3 fields, but the header names 4"],
        ),
        (
            "x,y,vx,vy,m,u\n0.1,0.1,0,0,1,1\n",
            box1,
            &["the coordinate columns are [x, y] but a 1-D scene needs [x]"],
        ),
        ("", box1, &["p.csv", "line 1", "the file is empty"]),
        ("x,vx,m,u\n", box1, &["no particles"]),
        // A file cut in the middle of a row.
        (
            "x,vx,m,u\n0.1,0,1,1\n0.2,0,",
            box1,
            &["line 3", "is not a number"],
        ),
        (
            "x,vx,m,u,id\n0.1,0,1,1,7\n0.2,0,1,1,7\n",
            box1,
            &[
                "column `id`, line 3 (row 1)",
                "ID 7 is also the ID of row 0",
            ],
        ),
        (
            "x,vx,m,u,id\n0.1,0,1,1,1.5\n",
            box1,
            &[
                "column `id`, line 2 (row 0)",
                "1.5 is not a non-negative integer",
            ],
        ),
        (
            "x,vx,m,u\n0.1,0,1,1\n",
            "periodic = true",
            &["initial.periodic = true needs a box"],
        ),
    ];
    for (contents, initial, needles) in cases {
        let message = refused(SPH_1D, "p.csv", contents, initial);
        assert_says(&message, needles);
        assert!(message.contains("initial conditions `"), "{message}");
    }
    // A file that is not there, and one whose format cannot be told.
    let dir = TempDir::new("missing");
    let scene = file_scene(dir.path(), SPH_1D, "path = \"nowhere.csv\"", "").unwrap();
    let message = build(&scene).err().unwrap().to_string();
    assert_says(&message, &["nowhere.csv", "cannot read the file"]);
    let message = refused(SPH_1D, "p.txt", GOOD_1D, box1);
    assert_says(
        &message,
        &["p.txt", "cannot tell the format from the extension"],
    );
    // A box with its lower corner elsewhere (the built-in Sedov blast's
    // [-1/2, 1/2)): refused from 0, read with `origin`.
    let centred: String = std::iter::once("x,vx,m,u\n".to_string())
        .chain((0..64).map(|k| format!("{},0,0.015625,1.5\n", (k as f64 + 0.5) / 64.0 - 0.5)))
        .collect();
    let centred = centred.as_str();
    let message = refused(SPH_1D, "p.csv", centred, box1);
    assert_says(
        &message,
        &[
            "line 2 (row 0)",
            "-0.4921875 lies outside the periodic box [0, 1)",
            "give initial.origin",
        ],
    );
    let dir = TempDir::new("origin");
    fs::write(dir.path().join("p.csv"), centred).unwrap();
    let scene = file_scene(
        dir.path(),
        SPH_1D,
        "path = \"p.csv\"\nbox = [1.0]\norigin = [-0.5]",
        "",
    )
    .unwrap();
    build(&scene).unwrap();
    // Scene keys that do not fit the file generator.
    let message = refused(SPH_1D, "p.csv", GOOD_1D, "box = [1.0, 1.0]");
    assert_says(&message, &["initial.box", "must be 1 finite lengths > 0"]);
    let message = refused(SPH_1D, "p.csv", GOOD_1D, "boundary = \"outflow\"");
    assert_says(&message, &["initial.boundary", "is for a mesh"]);
}

#[test]
fn bad_csv_mesh_files_name_the_cell() {
    let cases: &[(&str, &[&str])] = &[
        (
            "x,rho,vx,p\n0.25,1,0,1\n",
            &["column `x`", "an axis needs at least 2 cells"],
        ),
        (
            "x,rho,vx,p\n0.125,1,0,1\n0.375,1,0,1\n0.875,1,0,1\n",
            &["not evenly spaced"],
        ),
        (
            "x,rho,vx,p\n0.25,1,0,1\n0.75,1,0,1\n0.25,2,0,1\n",
            &["line 4 (row 2)", "also the cell of line 2 (row 0)"],
        ),
        (
            "x,rho,vx,p\n0.25,1,0,1\n0.75,-1,0,1\n",
            &["column `rho`, line 3 (row 1)", "-1 must be > 0"],
        ),
        (
            "x,rho,vx\n0.25,1,0\n0.75,1,0\n",
            &["no `p` column (pressures)"],
        ),
    ];
    for (contents, needles) in cases {
        let message = refused(MESH_1D, "c.csv", contents, "");
        assert_says(&message, needles);
    }
    // A 2-D mesh with a cell missing names the missing centre.
    let head = "name = \"cells\"\nmethod = \"mesh\"\ndimension = 2\nt_end = 0.01";
    let message = refused(
        head,
        "c.csv",
        "x,y,rho,vx,vy,p\n0.25,0.25,1,0,0,1\n0.75,0.25,1,0,0,1\n0.25,0.75,1,0,0,1\n",
        "",
    );
    assert_says(
        &message,
        &[
            "3 rows for a [2, 2] mesh of 4 cells",
            "the cell at (0.75, 0.75) is missing",
        ],
    );
    let message = refused(
        MESH_1D,
        "c.csv",
        "x,rho,vx,p\n0.25,1,0,1\n0.75,1,0,1\n",
        "box = [1.0]",
    );
    assert_says(&message, &["initial.box", "takes its extent from the file"]);
}

/// Runs `scene` into `dir` and returns the final CSV snapshot.
fn final_snapshot(scene: &Scene, dir: &Path) -> Table {
    let report = run(
        scene,
        &RunOptions {
            out: Some(dir.to_path_buf()),
            ..RunOptions::default()
        },
    )
    .unwrap_or_else(|e| panic!("{}: {e}", scene.name));
    let last = report.summary.snapshots.last().unwrap();
    read_snapshot_csv(&dir.join(&last.file)).unwrap()
}

fn max_relative(a: &[f64], b: &[f64]) -> f64 {
    assert_eq!(a.len(), b.len());
    a.iter()
        .zip(b)
        .map(|(x, y)| (x - y).abs() / y.abs().max(1e-300))
        .fold(0.0, f64::max)
}

#[test]
fn a_csv_snapshot_of_particles_runs_as_initial_conditions() {
    let dir = TempDir::new("sph-csv");
    // The built-in Gresho vortex, and the same particles read back from its
    // initial snapshot (positions, velocities, masses, u, converged h).
    let built_in = common::scene(
        "gresho",
        &["initial.resolution=16", "t_end=0.02", "output.plot=false"],
    );
    let a = final_snapshot(&built_in, &dir.path().join("built-in"));
    fs::copy(
        dir.path().join("built-in/snapshot_0000.csv"),
        dir.path().join("ic.csv"),
    )
    .unwrap();
    let physics = "[physics]\ngamma = 1.6666666666666667\nkernel = \"wendland-c4\"\nformulation = \"entropy\"\nviscosity = { law = { name = \"monaghan\", beta = 2.0 }, switch = { name = \"balsara\", alpha = 1.0 } }\n[numerics]\ncfl = 0.3\n[output]\nplot = false";
    let scene = file_scene(
        dir.path(),
        "name = \"from-file\"\nmethod = \"sph\"\ndimension = 2\nt_end = 0.02",
        "path = \"ic.csv\"\nbox = [1.0, 1.0]",
        physics,
    )
    .unwrap();
    let b = final_snapshot(&scene, &dir.path().join("from-file"));
    // The runs differ only in the h–ρ iteration's first guess (the file's
    // converged h against the lattice's), so within its tolerance.
    for (col, tol) in [("x", 1e-9), ("y", 1e-9), ("rho", 1e-6), ("u", 1e-6)] {
        let e = max_relative(b.column(col).unwrap(), a.column(col).unwrap());
        assert!(e < tol, "{col}: max relative difference {e:e}");
    }
    // Without a box the particles are in open space.
    let open = file_scene(
        dir.path(),
        "name = \"open\"\nmethod = \"sph\"\ndimension = 2\nt_end = 0.001",
        "path = \"ic.csv\"",
        physics,
    )
    .unwrap();
    build(&open).unwrap();
}

#[test]
fn a_csv_snapshot_of_cells_runs_as_initial_conditions() {
    let dir = TempDir::new("mesh-csv");
    let built_in = common::scene(
        "sod-mesh",
        &["initial.resolution=64", "t_end=0.05", "output.plot=false"],
    );
    let a = final_snapshot(&built_in, &dir.path().join("built-in"));
    // Rows in any order: reverse them.
    let text = fs::read_to_string(dir.path().join("built-in/snapshot_0000.csv")).unwrap();
    let mut lines: Vec<&str> = text.lines().collect();
    lines[1..].reverse();
    fs::write(dir.path().join("cells.csv"), lines.join("\n") + "\n").unwrap();
    let scene = file_scene(
        dir.path(),
        "name = \"from-file\"\nmethod = \"mesh\"\ndimension = 1\nt_end = 0.05",
        "path = \"cells.csv\"\nboundary = \"outflow\"",
        "[physics]\ngamma = 1.4\nscheme = \"van-leer\"\nriemann = \"hllc\"\nlimiter = \"mc\"\n[numerics]\ncfl = 0.8\n[output]\nsnapshots = 3\nplot = false",
    )
    .unwrap();
    let b = final_snapshot(&scene, &dir.path().join("from-file"));
    // The mesh's corners are recovered from the centres to rounding.
    for col in ["x", "rho", "p"] {
        let e = max_relative(b.column(col).unwrap(), a.column(col).unwrap());
        assert!(e < 1e-12, "{col}: max relative difference {e:e}");
    }
}

#[test]
fn a_run_stopped_by_its_step_limit_writes_its_last_state_and_says_why() {
    let dir = TempDir::new("stop");
    let scene = common::scene(
        "sod",
        &[
            "initial.resolution=100",
            "numerics.max_steps=3",
            "output.formats=[\"csv\", \"vtk\"]",
        ],
    );
    let report = run(
        &scene,
        &RunOptions {
            out: Some(dir.path().to_path_buf()),
            ..RunOptions::default()
        },
    )
    .unwrap();
    let stop = report.summary.stop.clone().unwrap();
    assert_eq!(stop.reason, StopReason::MaxSteps);
    assert_eq!(stop.step, 3);
    assert!(stop.time > 0.0 && stop.time < scene.t_end);
    let names = [
        format!("snapshot_{STOP_SNAPSHOT}.csv"),
        format!("snapshot_{STOP_SNAPSHOT}.vtp"),
    ];
    assert_eq!(stop.snapshot, names);
    for name in &names {
        assert!(dir.path().join(name).exists(), "{name}");
    }
    let last = read_snapshot_csv(&dir.path().join(&names[0])).unwrap();
    assert_eq!(last.len(), report.summary.particles.unwrap());
    let text = hydrokit::run::summary_text(&report.summary, None);
    assert!(
        text.contains("stopped at step 3") && text.contains("stopped by the step limit (3 steps)"),
        "{text}"
    );
    assert!(
        text.contains("last state in snapshot_9997.csv, snapshot_9997.vtp"),
        "{text}"
    );
    let on_disk = read_summary(&dir.path().join("summary.json")).unwrap();
    assert_eq!(on_disk.stop, Some(stop));
    // The regular snapshots list both formats, and the VTK collection
    // lists the VTK files.
    assert_eq!(
        on_disk.snapshots[0].files,
        ["snapshot_0000.csv", "snapshot_0000.vtp"]
    );
    let pvd = fs::read_to_string(dir.path().join("snapshots.pvd")).unwrap();
    assert!(pvd.contains("file=\"snapshot_0000.vtp\""), "{pvd}");
}

#[test]
fn an_interrupted_run_says_why_in_its_summary() {
    let dir = TempDir::new("interrupt");
    let scene = common::scene("sod", &["initial.resolution=100"]);
    let flag = std::sync::Arc::new(std::sync::atomic::AtomicBool::new(true));
    let error = run(
        &scene,
        &RunOptions {
            out: Some(dir.path().to_path_buf()),
            interrupt: Some(flag),
            ..RunOptions::default()
        },
    )
    .unwrap_err();
    assert!(
        error.to_string().contains("interrupted at step 0"),
        "{error}"
    );
    let summary = read_summary(&dir.path().join("summary.json")).unwrap();
    let stop = summary.stop.unwrap();
    assert_eq!(stop.reason, StopReason::Interrupted);
    assert_eq!(stop.snapshot, ["snapshot_9998.csv"]);
}

#[cfg(feature = "hdf5")]
mod hdf5_files {
    use super::*;

    /// Writes a SWIFT-layout file of `n` 2-D particles on a lattice of the
    /// unit square, letting `edit` change it first.
    fn swift_file(path: &Path, n: usize, edit: impl FnOnce(&hdf5::File, &hdf5::Group)) {
        let side = (n as f64).sqrt() as usize;
        let file = hdf5::File::create(path).unwrap();
        let h = file.create_group("Header").unwrap();
        let attr = |name: &str, v: &[f64]| {
            h.new_attr::<f64>()
                .shape(v.len())
                .create(name)
                .unwrap()
                .write_raw(v)
                .unwrap();
        };
        attr("BoxSize", &[1.0, 1.0, 1.0]);
        h.new_attr::<i32>()
            .shape(1)
            .create("Dimension")
            .unwrap()
            .write_raw(&[2])
            .unwrap();
        h.new_attr::<u64>()
            .shape(6)
            .create("NumPart_ThisFile")
            .unwrap()
            .write_raw(&[n as u64, 0, 0, 0, 0, 0])
            .unwrap();
        let part = file.create_group("PartType0").unwrap();
        let mut x = Vec::new();
        for k in 0..n {
            x.extend([
                ((k % side) as f64 + 0.5) / side as f64,
                ((k / side) as f64 + 0.5) / side as f64,
                0.0,
            ]);
        }
        let ds = |name: &str, data: &[f64], shape: &[usize]| {
            part.new_dataset::<f64>()
                .shape(shape)
                .create(name)
                .unwrap()
                .write_raw(data)
                .unwrap();
        };
        ds("Coordinates", &x, &[n, 3]);
        ds("Velocities", &vec![0.0; 3 * n], &[n, 3]);
        ds("Masses", &vec![1.0 / n as f64; n], &[n]);
        ds("InternalEnergy", &vec![1.5; n], &[n]);
        edit(&file, &part);
    }

    fn refused_hdf5(edit: impl FnOnce(&hdf5::File, &hdf5::Group)) -> String {
        let dir = TempDir::new("bad-h5");
        swift_file(&dir.path().join("ic.hdf5"), 64, edit);
        let scene = file_scene(dir.path(), SPH_2D, "path = \"ic.hdf5\"", "").unwrap();
        build(&scene).err().expect("accepted").to_string()
    }

    #[test]
    fn bad_swift_files_name_the_dataset_and_row() {
        let _files = crate::common::hdf5_files_open();
        let m = refused_hdf5(|_, p| p.unlink("Masses").unwrap());
        assert_says(&m, &["ic.hdf5", "dataset /PartType0/Masses", "is missing"]);
        let m = refused_hdf5(|_, p| {
            p.unlink("Masses").unwrap();
            p.new_dataset::<f64>()
                .shape(63)
                .create("Masses")
                .unwrap()
                .write_raw(&[1.0; 63])
                .unwrap();
        });
        assert_says(
            &m,
            &["dataset /PartType0/Masses", "has shape [63]", "needs [64]"],
        );
        let m = refused_hdf5(|f, _| {
            let h = f.group("Header").unwrap();
            h.delete_attr("Dimension").unwrap();
            h.new_attr::<i32>()
                .shape(1)
                .create("Dimension")
                .unwrap()
                .write_raw(&[3])
                .unwrap();
        });
        assert_says(
            &m,
            &["attribute /Header/Dimension", "is 3 but the scene is 2-D"],
        );
        let m = refused_hdf5(|_, p| {
            p.unlink("InternalEnergy").unwrap();
        });
        assert_says(&m, &["dataset /PartType0/InternalEnergy", "is missing"]);
        let m = refused_hdf5(|_, p| {
            p.unlink("Masses").unwrap();
            let mut masses = vec![1.0; 64];
            masses[5] = -2.0;
            p.new_dataset::<f64>()
                .shape(64)
                .create("Masses")
                .unwrap()
                .write_raw(&masses)
                .unwrap();
        });
        assert_says(&m, &["dataset /PartType0/Masses, row 5", "-2 must be > 0"]);
        let m = refused_hdf5(|_, p| {
            p.unlink("Coordinates").unwrap();
            let mut x = vec![0.5; 192];
            x[3 * 7 + 1] = f64::NAN;
            p.new_dataset::<f64>()
                .shape([64, 3])
                .create("Coordinates")
                .unwrap()
                .write_raw(&x)
                .unwrap();
        });
        assert_says(
            &m,
            &[
                "dataset /PartType0/Coordinates, row 7, component 1",
                "NaN is not finite",
            ],
        );
        let m = refused_hdf5(|_, p| {
            p.unlink("Coordinates").unwrap();
            let mut x = vec![0.5; 192];
            x[3 * 9] = 1.25;
            p.new_dataset::<f64>()
                .shape([64, 3])
                .create("Coordinates")
                .unwrap()
                .write_raw(&x)
                .unwrap();
        });
        assert_says(
            &m,
            &[
                "dataset /PartType0/Coordinates, row 9, component 0",
                "1.25 lies outside the periodic box [0, 1) (the file's BoxSize)",
            ],
        );
        let m = refused_hdf5(|f, _| {
            let h = f.group("Header").unwrap();
            h.new_attr::<i32>()
                .shape(1)
                .create("NumFilesPerSnapshot")
                .unwrap()
                .write_raw(&[2])
                .unwrap();
        });
        assert_says(&m, &["attribute /Header/NumFilesPerSnapshot", "is 2"]);
        let m = refused_hdf5(|_, p| {
            let mut ids: Vec<u64> = (1..=64).collect();
            ids[4] = 1 << 60;
            p.new_dataset::<u64>()
                .shape(64)
                .create("ParticleIDs")
                .unwrap()
                .write_raw(&ids)
                .unwrap();
        });
        assert_says(&m, &["dataset /PartType0/ParticleIDs, row 4", "2^53"]);
        // A truncated file.
        let dir = TempDir::new("truncated");
        let path = dir.path().join("ic.hdf5");
        swift_file(&path, 64, |_, _| {});
        let bytes = fs::read(&path).unwrap();
        fs::write(&path, &bytes[..bytes.len() / 2]).unwrap();
        let scene = file_scene(dir.path(), SPH_2D, "path = \"ic.hdf5\"", "").unwrap();
        let m = build(&scene).err().unwrap().to_string();
        assert_says(
            &m,
            &[
                "ic.hdf5",
                "cannot open as HDF5 (missing, truncated or not an HDF5 file)",
            ],
        );
    }

    #[test]
    fn a_swift_file_runs_and_an_hdf5_snapshot_restarts() {
        let _files = crate::common::hdf5_files_open();
        let dir = TempDir::new("swift");
        swift_file(&dir.path().join("ic.hdf5"), 256, |_, p| {
            let ids: Vec<u64> = (0..256).map(|k| 1000 + k).collect();
            p.new_dataset::<u64>()
                .shape(256)
                .create("ParticleIDs")
                .unwrap()
                .write_raw(&ids)
                .unwrap();
        });
        let scene = file_scene(
            dir.path(),
            SPH_2D,
            "path = \"ic.hdf5\"",
            "[output]\nformats = [\"csv\", \"hdf5\"]\nplot = false",
        )
        .unwrap();
        let t = final_snapshot(&scene, &dir.path().join("run"));
        // A uniform lattice at rest stays at rest, with the file's IDs.
        assert_eq!(t.column("id").unwrap()[3], 1003.0);
        let vmax = t
            .column("vx")
            .unwrap()
            .iter()
            .fold(0.0f64, |m, v| m.max(v.abs()));
        assert!(vmax < 1e-10, "max |vx| = {vmax:e}");
        // Its final HDF5 snapshot is valid input, and gives back the same
        // positions, masses and IDs.
        let again = file_scene(
            dir.path(),
            "name = \"again\"\nmethod = \"sph\"\ndimension = 2\nt_end = 0.001",
            "path = \"run/snapshot_0001.hdf5\"",
            "[output]\nplot = false",
        )
        .unwrap();
        let u = final_snapshot(&again, &dir.path().join("again"));
        assert_eq!(u.column("id"), t.column("id"));
        assert_eq!(u.column("m"), t.column("m"));
    }

    #[test]
    fn an_athdf_snapshot_restarts_as_its_csv_does() {
        let _files = crate::common::hdf5_files_open();
        let dir = TempDir::new("athdf");
        let sets = [
            "initial.resolution=24",
            "t_end=0.004",
            "output.plot=false",
            "output.formats=[\"csv\", \"hdf5\"]",
        ];
        let first = common::scene("sedov-mesh", &sets);
        final_snapshot(&first, &dir.path().join("first"));
        // Continue from the final .athdf against the same run from the CSV.
        let tail = "[physics]\ngamma = 1.4\n[output]\nplot = false";
        let head = "name = \"again\"\nmethod = \"mesh\"\ndimension = 2\nt_end = 0.002";
        let from_h5 = file_scene(
            dir.path(),
            head,
            "path = \"first/snapshot_0001.athdf\"\nboundary = \"outflow\"",
            tail,
        )
        .unwrap();
        let a = final_snapshot(&from_h5, &dir.path().join("h5"));
        let from_csv = file_scene(
            dir.path(),
            head,
            "path = \"first/snapshot_0001.csv\"\nboundary = \"outflow\"",
            tail,
        )
        .unwrap();
        let b = final_snapshot(&from_csv, &dir.path().join("csv"));
        for col in ["rho", "p", "vx", "vy"] {
            let e = max_relative(a.column(col).unwrap(), b.column(col).unwrap());
            assert!(e < 1e-12, "{col}: {e:e}");
        }
        // A NaN in the cell data is named by variable, block and cell.
        let path = dir.path().join("first/snapshot_0001.athdf");
        let nan = dir.path().join("nan.athdf");
        fs::copy(&path, &nan).unwrap();
        {
            let file = hdf5::File::open_rw(&nan).unwrap();
            let prim = file.dataset("prim").unwrap();
            let mut values = prim.read_raw::<f64>().unwrap();
            values[24 * 3 + 5] = f64::NAN;
            prim.write_raw(&values).unwrap();
        }
        let bad = file_scene(
            dir.path(),
            head,
            "path = \"nan.athdf\"\nboundary = \"outflow\"",
            tail,
        )
        .unwrap();
        let m = build(&bad).err().unwrap().to_string();
        assert_says(
            &m,
            &[
                "nan.athdf",
                "dataset /prim, variable `rho`, block 0, cell (5, 3, 0)",
                "NaN is not finite",
            ],
        );
        // A refined file is refused by name.
        let file = hdf5::File::open_rw(&path).unwrap();
        file.delete_attr("MaxLevel").unwrap();
        file.new_attr::<i32>()
            .create("MaxLevel")
            .unwrap()
            .write_scalar(&1)
            .unwrap();
        drop(file);
        let m = build(&from_h5).err().unwrap().to_string();
        assert_says(
            &m,
            &["snapshot_0001.athdf", "attribute /MaxLevel", "only level-0"],
        );
    }
}
