//! Checkpoints: a run stopped at a checkpoint and resumed ends bit for bit
//! where the uninterrupted run ends (SPH and mesh, 1-D and 2-D, block
//! timesteps and every viscosity switch), continues its snapshot sequence
//! and summary; truncated, corrupted and misfit files are refused with a
//! typed error naming the file.

use crate::common;
use common::scene;
use hydrokit::checkpoint::{
    self, Checkpoint, CheckpointError, CheckpointEvery, ScheduleError, CHECKPOINT_FILE,
    FORMAT_VERSION, HEADER_LEN,
};
use hydrokit::output::read_summary;
use hydrokit::run::{build, resume, run, RunError, RunOptions, INTERRUPT_SNAPSHOT};
use hydrokit::scene::{Scene, Source};
use hydrokit::sim::{SimState, Simulation, StateError};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;

fn temp(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("hydrokit-ck-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

/// Whether two states are equal bit for bit (f64 compared by their bits).
fn same_bits(a: &SimState, b: &SimState) -> Result<(), String> {
    if a.counters != b.counters {
        return Err(format!("counters {:?} vs {:?}", a.counters, b.counters));
    }
    let keys = |m: &std::collections::BTreeMap<String, f64>| m.keys().cloned().collect::<Vec<_>>();
    if keys(&a.scalars) != keys(&b.scalars) {
        return Err("scalar names differ".into());
    }
    for (k, v) in &a.scalars {
        if v.to_bits() != b.scalars[k].to_bits() {
            return Err(format!("scalar {k}: {v} vs {}", b.scalars[k]));
        }
    }
    if a.arrays.keys().ne(b.arrays.keys()) {
        return Err("array names differ".into());
    }
    for (k, v) in &a.arrays {
        let w = &b.arrays[k];
        if v.len() != w.len() {
            return Err(format!("array {k}: {} vs {} values", v.len(), w.len()));
        }
        if let Some(i) = (0..v.len()).find(|&i| v[i].to_bits() != w[i].to_bits()) {
            return Err(format!("array {k}[{i}]: {} vs {}", v[i], w[i]));
        }
    }
    Ok(())
}

fn advance(sim: &mut dyn Simulation, steps: usize) {
    for _ in 0..steps {
        let dt = sim.dt().unwrap();
        sim.step(dt).unwrap();
    }
}

/// The scenes of the pipeline-level test: (label, built-in, overrides).
const CASES: [(&str, &str, &[&str]); 14] = [
    ("sph 1-D sod", "sod", &["initial.resolution=100"]),
    (
        "sph 1-D energy formulation",
        "sod",
        &["initial.resolution=100", "physics.formulation=\"energy\""],
    ),
    (
        "sph 1-D pressure-energy formulation",
        "sod",
        &[
            "initial.resolution=100",
            "physics.formulation=\"pressure-energy\"",
        ],
    ),
    (
        "sph 2-D kelvin-helmholtz, pressure-energy, block timesteps",
        "kelvin-helmholtz",
        &[
            "initial.resolution=16",
            "physics.formulation=\"pressure-energy\"",
            "numerics.block_timesteps=true",
        ],
    ),
    ("sph 1-D isentropic", "isentropic-compression", &["initial.resolution=64"]),
    ("sph 2-D sedov", "sedov", &["initial.resolution=20"]),
    (
        "sph 2-D sedov, block timesteps",
        "sedov",
        &["initial.resolution=20", "numerics.block_timesteps=true"],
    ),
    (
        "sph 2-D kelvin-helmholtz (balsara)",
        "kelvin-helmholtz",
        &["initial.resolution=16"],
    ),
    (
        "sph 2-D gresho, cullen-dehnen",
        "gresho",
        &[
            "initial.resolution=16",
            "physics.viscosity.switch={ name = \"cullen-dehnen\", alpha_min = 0.0, alpha_max = 1.0, sigma = 0.1 }",
        ],
    ),
    (
        "sph 2-D noh, morris-monaghan",
        "noh",
        &[
            "initial.resolution=16",
            "physics.viscosity.switch={ name = \"morris-monaghan\", alpha_min = 0.1, alpha_max = 1.5, sigma = 0.1 }",
        ],
    ),
    ("mesh 1-D sod", "sod-mesh", &["initial.resolution=64"]),
    ("mesh 2-D sedov", "sedov-mesh", &["initial.resolution=24"]),
    ("mesh 1-D advection", "advection", &["initial.resolution=64"]),
    ("mesh 1-D diffusion", "heat-diffusion", &["initial.resolution=64"]),
];

#[test]
fn a_pipeline_restored_from_a_checkpoint_continues_bit_for_bit() {
    for (label, name, sets) in CASES {
        let scene = scene(name, sets);
        let mut a = build(&scene).unwrap();
        advance(a.as_mut(), 12);
        // Through the file format, as a restart would.
        let ck = Checkpoint {
            hydrokit: "test".into(),
            scene: String::new(),
            sim: a.save_state(),
            driver: dummy_driver(),
        };
        let bytes = checkpoint::encode(&ck).unwrap();
        let back = checkpoint::decode(&bytes, Path::new("mem")).unwrap();
        same_bits(&ck.sim, &back.sim).unwrap();
        let mut b = build(&scene).unwrap();
        b.restore_state(&back.sim).unwrap();
        assert_eq!(b.steps(), 12, "{label}");
        assert_eq!(b.time().to_bits(), a.time().to_bits(), "{label}");
        advance(a.as_mut(), 12);
        advance(b.as_mut(), 12);
        same_bits(&a.save_state(), &b.save_state()).unwrap_or_else(|e| panic!("{label}: {e}"));
        assert_eq!(a.columns(), b.columns(), "{label}");
        assert_eq!(a.stages(), b.stages(), "{label}");
    }
}

fn dummy_driver() -> checkpoint::DriverState {
    checkpoint::DriverState {
        next_output: 1,
        outputs: 1,
        snapshots: vec![(0, 0.0, "snapshot_0000.csv".into())],
        initial_mass: 1.0,
        initial_momentum: vec![0.0],
        initial_energy: 1.0,
        wall_seconds: 0.5,
        checkpoint_every: Some(CheckpointEvery::WallMinutes(5.0)),
        checkpoints: 1,
    }
}

#[test]
fn the_neighbour_grid_is_part_of_the_state() {
    // Restoring the particles alone, with the grid rebuilt at the current
    // positions, does not continue bit for bit: the grid's build positions
    // decide the order of the neighbour sums. This is why the state keeps
    // them.
    let scene = scene("kelvin-helmholtz", &["initial.resolution=16"]);
    let mut a = build(&scene).unwrap();
    advance(a.as_mut(), 30);
    let mut state = a.save_state();
    let builds = state.counters["grid.builds"];
    let reuses = state.counters["grid.reuses"];
    assert!(
        reuses > 0,
        "the grid must have been reused ({builds} builds)"
    );
    for key in ["grid.box", "grid.positions", "grid.radii"] {
        state.arrays.remove(key);
    }
    state.counters.remove("grid.built-particles");
    let mut b = build(&scene).unwrap();
    b.restore_state(&state).unwrap();
    advance(a.as_mut(), 30);
    advance(b.as_mut(), 30);
    assert!(
        same_bits(&a.save_state(), &b.save_state()).is_err(),
        "without the grid state the continuation should differ in the last bits"
    );
}

/// Runs a scene uninterrupted, and again stopped halfway with a checkpoint
/// and resumed; the snapshot files must be byte for byte the same and the
/// summaries equal but for the wall time.
fn stop_and_resume(label: &str, scene: &Scene) -> (u64, usize) {
    let a = temp(&format!("{label}-a"));
    let b = temp(&format!("{label}-b"));
    let full = run(
        scene,
        &RunOptions {
            out: Some(a.clone()),
            ..RunOptions::default()
        },
    )
    .unwrap();
    let steps = full.summary.steps;
    assert!(steps >= 4, "{label}: {steps} steps");
    let half = run(
        scene,
        &RunOptions {
            out: Some(b.clone()),
            max_steps: Some(steps / 2),
            checkpoint_every: Some(CheckpointEvery::WallMinutes(60.0)),
            ..RunOptions::default()
        },
    )
    .unwrap();
    let (path, size) = half.checkpoint.clone().expect("a checkpoint at the stop");
    assert_eq!(path, b.join(CHECKPOINT_FILE));
    assert_eq!(std::fs::metadata(&path).unwrap().len(), size);
    let resumed = resume(&path, &RunOptions::default()).unwrap();
    assert_eq!(resumed.summary.steps, steps, "{label}");
    for record in &full.summary.snapshots {
        let x = std::fs::read(a.join(&record.file)).unwrap();
        let y = std::fs::read(b.join(&record.file)).unwrap();
        assert!(x == y, "{label}: {} differs after the resume", record.file);
    }
    let (mut sa, mut sb) = (
        read_summary(&a.join("summary.json")).unwrap(),
        read_summary(&b.join("summary.json")).unwrap(),
    );
    for s in [&mut sa, &mut sb] {
        s.wall_seconds = 0.0;
        s.updates_per_second = 0.0;
    }
    assert_eq!(sa, sb, "{label}: summaries differ");
    (size, sa.particles.or(sa.cells).unwrap_or(0))
}

#[test]
fn a_run_stopped_at_a_checkpoint_and_resumed_ends_bit_identical_sph_1d() {
    let s = scene(
        "sod",
        &["initial.resolution=100", "t_end=0.05", "output.snapshots=4"],
    );
    let (size, n) = stop_and_resume("sph1", &s);
    // 14 particle arrays of 8-byte values in 1-D and the grid's build
    // positions and radii, plus the scene and names.
    assert!(
        size > n as u64 * 8 * 16 && size < n as u64 * 8 * 16 + 4096,
        "{size} bytes, {n} particles"
    );
}

#[test]
fn a_run_stopped_at_a_checkpoint_and_resumed_ends_bit_identical_sph_2d() {
    let s = scene(
        "sedov",
        &["initial.resolution=20", "t_end=0.01", "output.snapshots=3"],
    );
    stop_and_resume("sph2", &s);
    let s = scene(
        "sedov",
        &[
            "initial.resolution=20",
            "t_end=0.01",
            "numerics.block_timesteps=true",
            "output.snapshots=6",
        ],
    );
    stop_and_resume("sph2-block", &s);
}

#[test]
fn a_run_stopped_at_a_checkpoint_and_resumed_ends_bit_identical_mesh_1d() {
    let s = scene(
        "sod-mesh",
        &["initial.resolution=64", "t_end=0.1", "output.snapshots=5"],
    );
    stop_and_resume("mesh1", &s);
    let s = scene(
        "advection",
        &[
            "initial.resolution=64",
            "t_end=0.2",
            "physics.scheme=\"weno5\"",
        ],
    );
    stop_and_resume("mesh1-adv", &s);
}

#[test]
fn a_run_stopped_at_a_checkpoint_and_resumed_ends_bit_identical_mesh_2d() {
    let s = scene(
        "sedov-mesh",
        &["initial.resolution=32", "t_end=0.01", "output.snapshots=3"],
    );
    stop_and_resume("mesh2", &s);
}

#[test]
fn checkpoints_on_a_schedule_do_not_change_the_run() {
    let s = scene("sod", &["initial.resolution=100", "t_end=0.05"]);
    let a = temp("sched-a");
    let b = temp("sched-b");
    run(
        &s,
        &RunOptions {
            out: Some(a.clone()),
            ..RunOptions::default()
        },
    )
    .unwrap();
    let report = run(
        &s,
        &RunOptions {
            out: Some(b.clone()),
            checkpoint_every: Some(CheckpointEvery::SimTime(0.01)),
            ..RunOptions::default()
        },
    )
    .unwrap();
    // Four crossings of a multiple of 0.01 before t = 0.05 (the end itself
    // needs none): the last checkpoint is the fourth.
    let ck = checkpoint::read(&report.checkpoint.unwrap().0).unwrap();
    assert_eq!(ck.driver.checkpoints, 4);
    let t = ck.sim.scalars["t"];
    assert!((0.04..0.05).contains(&t), "last checkpoint at t = {t}");
    let x = std::fs::read(a.join("snapshot_0002.csv")).unwrap();
    let y = std::fs::read(b.join("snapshot_0002.csv")).unwrap();
    assert!(x == y);
}

#[test]
fn an_interrupt_writes_a_checkpoint_and_a_snapshot_and_the_resume_matches() {
    let s = scene("sod-mesh", &["initial.resolution=64", "t_end=0.1"]);
    let a = temp("int-a");
    let b = temp("int-b");
    run(
        &s,
        &RunOptions {
            out: Some(a.clone()),
            ..RunOptions::default()
        },
    )
    .unwrap();
    // The flag is up before the first step: the run stops at once.
    let flag = Arc::new(AtomicBool::new(true));
    let options = RunOptions {
        out: Some(b.clone()),
        interrupt: Some(flag.clone()),
        ..RunOptions::default()
    };
    let err = run(&s, &options).unwrap_err();
    let RunError::Interrupted {
        step,
        checkpoint,
        snapshot,
        ..
    } = &err
    else {
        panic!("{err}")
    };
    assert_eq!(*step, 0);
    assert_eq!(
        checkpoint.as_deref(),
        Some(b.join(CHECKPOINT_FILE).as_path())
    );
    let snapshot_name = format!("snapshot_{INTERRUPT_SNAPSHOT}.csv");
    assert_eq!(snapshot.as_deref(), Some(b.join(&snapshot_name).as_path()));
    let message = err.to_string();
    assert!(
        message.starts_with("interrupted at step 0 (t = 0)"),
        "{message}"
    );
    assert!(message.contains("hydrokit resume"), "{message}");
    assert!(message.contains(&snapshot_name), "{message}");
    // Interrupted again at once by the same flag, then let go.
    let path = b.join(CHECKPOINT_FILE);
    assert!(matches!(
        resume(&path, &options),
        Err(RunError::Interrupted { step: 0, .. })
    ));
    flag.store(false, Ordering::SeqCst);
    resume(&path, &options).unwrap();
    let x = std::fs::read(a.join("snapshot_0001.csv")).unwrap();
    let y = std::fs::read(b.join("snapshot_0001.csv")).unwrap();
    assert!(x == y);
    // Without an output directory nothing is written, and the message
    // says so.
    let err = run(
        &s,
        &RunOptions {
            interrupt: Some(Arc::new(AtomicBool::new(true))),
            ..RunOptions::default()
        },
    )
    .unwrap_err();
    assert!(
        err.to_string()
            .contains("no output directory, nothing written"),
        "{err}"
    );
}

#[test]
fn checkpoints_need_an_output_directory() {
    let s = scene("sod-mesh", &["initial.resolution=64", "t_end=0.01"]);
    let err = run(
        &s,
        &RunOptions {
            checkpoint_every: Some(CheckpointEvery::SimTime(0.01)),
            ..RunOptions::default()
        },
    )
    .unwrap_err();
    assert!(matches!(err, RunError::CheckpointWithoutOutput));
    assert_eq!(
        err.to_string(),
        "checkpoints need an output directory (RunOptions::out)"
    );
}

#[test]
fn checkpoint_every_reads_sim_time_or_wall_minutes() {
    let ok = |s: &str| s.parse::<CheckpointEvery>().unwrap();
    assert_eq!(ok("0.05"), CheckpointEvery::SimTime(0.05));
    assert_eq!(ok(" 2 "), CheckpointEvery::SimTime(2.0));
    assert_eq!(ok("5min"), CheckpointEvery::WallMinutes(5.0));
    assert_eq!(ok("0.5m"), CheckpointEvery::WallMinutes(0.5));
    assert_eq!(ok("10 min"), CheckpointEvery::WallMinutes(10.0));
    for (bad, reason) in [
        ("", "expected a simulation time"),
        ("abc", "expected a simulation time"),
        ("5h", "expected a simulation time"),
        ("0", "finite and > 0"),
        ("-1", "finite and > 0"),
        ("nan", "finite and > 0"),
        ("infmin", "finite and > 0"),
    ] {
        let e: ScheduleError = bad.parse::<CheckpointEvery>().unwrap_err();
        assert_eq!(e.value, bad);
        let message = e.to_string();
        assert!(
            message.starts_with(&format!("invalid --checkpoint-every {bad:?}: ")),
            "{message}"
        );
        assert!(message.contains(reason), "{bad}: {message}");
    }
}

/// A small valid checkpoint file and its bytes.
fn sample(dir: &Path) -> (PathBuf, Vec<u8>) {
    let s = scene("sod-mesh", &["initial.resolution=32", "t_end=0.05"]);
    let report = run(
        &s,
        &RunOptions {
            out: Some(dir.to_path_buf()),
            max_steps: Some(3),
            checkpoint_every: Some(CheckpointEvery::SimTime(1.0)),
            ..RunOptions::default()
        },
    )
    .unwrap();
    let path = report.checkpoint.unwrap().0;
    let bytes = std::fs::read(&path).unwrap();
    (path, bytes)
}

#[test]
fn truncated_files_are_refused_at_every_length() {
    let dir = temp("trunc");
    let (_, bytes) = sample(&dir);
    let p = dir.join("cut.hkc");
    for len in 0..bytes.len() {
        std::fs::write(&p, &bytes[..len]).unwrap();
        let e = checkpoint::read(&p).unwrap_err();
        match &e {
            CheckpointError::Truncated {
                path,
                expected,
                found,
            } => {
                assert_eq!(path, &p);
                assert_eq!(*found, len as u64);
                let want = if len < HEADER_LEN {
                    HEADER_LEN
                } else {
                    bytes.len()
                };
                assert_eq!(*expected, want as u64);
                let message = e.to_string();
                assert!(message.contains("is truncated"), "{message}");
                assert!(message.contains("cut.hkc"), "{message}");
            }
            other => panic!("length {len}: {other}"),
        }
        // resume says the same, before building anything.
        let err = resume(&p, &RunOptions::default()).unwrap_err();
        assert!(matches!(
            err,
            RunError::Checkpoint(CheckpointError::Truncated { .. })
        ));
    }
    // Trailing bytes too.
    let mut long = bytes.clone();
    long.push(0);
    std::fs::write(&p, &long).unwrap();
    assert!(matches!(
        checkpoint::read(&p),
        Err(CheckpointError::Truncated { .. })
    ));
}

#[test]
fn a_flipped_bit_anywhere_is_refused() {
    let dir = temp("flip");
    let (_, bytes) = sample(&dir);
    let p = dir.join("flip.hkc");
    let mut kinds = std::collections::BTreeMap::new();
    // Every byte of the header and a spread of the payload, each bit.
    let positions: Vec<usize> = (0..HEADER_LEN)
        .chain((HEADER_LEN..bytes.len()).step_by(97))
        .chain([bytes.len() - 1])
        .collect();
    for &at in &positions {
        for bit in 0..8 {
            let mut b = bytes.clone();
            b[at] ^= 1 << bit;
            let e = checkpoint::decode(&b, &p).unwrap_err();
            let kind = match e {
                CheckpointError::NotACheckpoint { .. } => "magic",
                CheckpointError::Version { .. } => "version",
                CheckpointError::Truncated { .. } => "length",
                CheckpointError::Checksum { .. } => "checksum",
                other => panic!("byte {at} bit {bit}: {other}"),
            };
            *kinds.entry(kind).or_insert(0) += 1;
        }
    }
    assert_eq!(kinds["magic"], 64);
    assert_eq!(kinds["version"], 32);
    assert_eq!(kinds["length"], 64);
    assert!(kinds["checksum"] >= 32 + 8 * (positions.len() - HEADER_LEN));
    // The messages.
    let mut b = bytes.clone();
    b[HEADER_LEN + 5] ^= 0x10;
    let e = checkpoint::decode(&b, &p).unwrap_err();
    let message = e.to_string();
    assert!(message.contains("flip.hkc` is corrupted"), "{message}");
    assert!(message.contains("CRC-32"), "{message}");
    let mut b = bytes.clone();
    b[8..12].copy_from_slice(&(FORMAT_VERSION + 1).to_le_bytes());
    let message = checkpoint::decode(&b, &p).unwrap_err().to_string();
    assert!(
        message.contains(&format!(
            "has format version {}; this hydrokit reads version {FORMAT_VERSION}",
            FORMAT_VERSION + 1
        )),
        "{message}"
    );
    let message = checkpoint::decode(b"# a TOML file\n", &p)
        .unwrap_err()
        .to_string();
    assert!(
        message.contains("flip.hkc` is not a hydrokit checkpoint"),
        "{message}"
    );
}

/// A file with a valid header and checksum around `payload`.
fn framed(payload: &[u8]) -> Vec<u8> {
    let mut b = Vec::new();
    b.extend_from_slice(&checkpoint::MAGIC);
    b.extend_from_slice(&FORMAT_VERSION.to_le_bytes());
    b.extend_from_slice(&(payload.len() as u64).to_le_bytes());
    let mut h = crc32fast::Hasher::new();
    h.update(&b[8..20]);
    h.update(payload);
    b.extend_from_slice(&h.finalize().to_le_bytes());
    b.extend_from_slice(payload);
    b
}

#[test]
fn a_checksummed_payload_that_does_not_decode_is_refused() {
    let e = checkpoint::decode(&framed(&[0xff; 40]), Path::new("x.hkc")).unwrap_err();
    assert!(matches!(e, CheckpointError::Decode { .. }), "{e}");
    assert!(
        e.to_string()
            .starts_with("checkpoint `x.hkc` cannot be decoded: "),
        "{e}"
    );
}

#[test]
fn a_checkpoint_whose_scene_or_state_does_not_fit_is_refused() {
    let dir = temp("misfit");
    let (path, _) = sample(&dir);
    let good = checkpoint::read(&path).unwrap();
    let p = dir.join("misfit.hkc");
    let try_resume = |ck: &Checkpoint| {
        checkpoint::write(&p, ck).unwrap();
        match resume(&p, &RunOptions::default()) {
            Err(RunError::Checkpoint(e)) => e,
            other => panic!("{other:?}"),
        }
    };
    // An invalid scene.
    let mut ck = good.clone();
    ck.scene = ck.scene.replace("t_end = 0.05", "t_end = -1.0");
    let e = try_resume(&ck);
    assert!(matches!(e, CheckpointError::Scene { .. }), "{e}");
    let message = e.to_string();
    assert!(message.contains("invalid t_end = -1"), "{message}");
    assert!(message.contains("misfit.hkc"), "{message}");
    // A valid scene the pipeline cannot build.
    let mut ck = good.clone();
    ck.scene = ck.scene.replace("limiter = \"mc\"", "limiter = \"nope\"");
    let e = try_resume(&ck);
    assert!(matches!(e, CheckpointError::Build { .. }), "{e}");
    assert!(e.to_string().contains("unknown physics.limiter"), "{e}");
    // A scene of another resolution: the saved storage does not fit.
    let mut ck = good.clone();
    ck.scene = ck.scene.replace("resolution = 32", "resolution = 40");
    let e = try_resume(&ck);
    let CheckpointError::State { source, .. } = &e else {
        panic!("{e}")
    };
    assert!(matches!(**source, StateError::Length { .. }), "{source}");
    let message = e.to_string();
    assert!(message.contains("does not fit its scene"), "{message}");
    assert!(message.contains("\"state\""), "{message}");
    // A missing array, a non-finite value, a negative time.
    let mut ck = good.clone();
    ck.sim.arrays.clear();
    let e = try_resume(&ck);
    assert!(
        e.to_string()
            .contains("the saved state has no array \"state\""),
        "{e}"
    );
    let mut ck = good.clone();
    ck.sim.arrays.get_mut("state").unwrap()[40] = f64::NAN;
    let e = try_resume(&ck);
    assert!(e.to_string().contains("non-finite value NaN"), "{e}");
    let mut ck = good;
    ck.sim.scalars.insert("t".into(), -1.0);
    let e = try_resume(&ck);
    assert!(e.to_string().contains("-1 is not a time"), "{e}");
}

#[test]
fn a_missing_file_and_an_unwritable_directory_are_io_errors() {
    let dir = temp("io");
    let missing = dir.join("none.hkc");
    let e = checkpoint::read(&missing).unwrap_err();
    assert!(matches!(e, CheckpointError::Io { action: "read", .. }));
    assert!(e.to_string().starts_with("cannot read checkpoint `"), "{e}");
    let ck = checkpoint::read(&sample(&dir).0).unwrap();
    let e = checkpoint::write(&dir.join("no/such/dir/x.hkc"), &ck).unwrap_err();
    assert!(
        matches!(
            e,
            CheckpointError::Io {
                action: "create",
                ..
            }
        ),
        "{e}"
    );
}

#[test]
fn a_write_replaces_the_old_file_atomically_and_leaves_no_temporary() {
    let dir = temp("atomic");
    let (path, before) = sample(&dir);
    let mut ck = checkpoint::read(&path).unwrap();
    ck.driver.checkpoints += 1;
    let size = checkpoint::write(&path, &ck).unwrap();
    let after = std::fs::read(&path).unwrap();
    assert_ne!(before, after);
    assert_eq!(after.len() as u64, size);
    assert_eq!(checkpoint::read(&path).unwrap(), ck);
    let stray: Vec<_> = std::fs::read_dir(&dir)
        .unwrap()
        .filter_map(|e| e.ok())
        .map(|e| e.file_name().to_string_lossy().into_owned())
        .filter(|n| n.contains(".tmp-"))
        .collect();
    assert!(stray.is_empty(), "{stray:?}");
}

#[test]
fn every_built_in_scene_round_trips_through_its_toml() {
    // A checkpoint stores the scene as TOML: it must parse back equal.
    for (name, _) in hydrokit::scene::BUILT_IN {
        let s = scene(name, &[]);
        let text = toml::to_string(&s).unwrap();
        let back = Source {
            name: name.into(),
            text,
            rewritten: true,
            dir: None,
        }
        .scene()
        .unwrap();
        assert_eq!(back, s, "{name}");
    }
}

#[test]
fn a_wall_time_schedule_writes_checkpoints_as_the_minutes_pass() {
    // An interval of 1e-9 minutes has passed after every step: a
    // checkpoint after each step but the last (the end needs none).
    let s = scene("sod-mesh", &["initial.resolution=32", "t_end=0.01"]);
    let dir = temp("wall");
    let report = run(
        &s,
        &RunOptions {
            out: Some(dir.clone()),
            checkpoint_every: Some(CheckpointEvery::WallMinutes(1e-9)),
            ..RunOptions::default()
        },
    )
    .unwrap();
    let steps = report.summary.steps;
    let ck = checkpoint::read(&report.checkpoint.unwrap().0).unwrap();
    assert_eq!(ck.driver.checkpoints, steps - 1);
    assert_eq!(ck.sim.counters["steps"], steps - 1);
    // The schedule is kept by a resumed run.
    assert_eq!(
        ck.driver.checkpoint_every,
        Some(CheckpointEvery::WallMinutes(1e-9))
    );
}

#[test]
fn the_format_version_2_layout_is_pinned() {
    // A fixed checkpoint encodes to fixed bytes. If this fails, the
    // payload layout changed: bump FORMAT_VERSION (old files must then be
    // refused by version, not misread) and update the pinned bytes.
    let mut sim = SimState::default();
    sim.put_counter("steps", 7);
    sim.put_scalar("t", 0.25);
    sim.put_array("x", vec![1.0, -0.0, f64::MIN_POSITIVE]);
    let ck = Checkpoint {
        hydrokit: "0.1.0".into(),
        scene: "name = \"a\"\n".into(),
        sim,
        driver: dummy_driver(),
    };
    let bytes = checkpoint::encode(&ck).unwrap();
    assert_eq!(&bytes[..8], b"HKCHKPT\n");
    assert_eq!(bytes[8..12], 2u32.to_le_bytes());
    let len = u64::from_le_bytes(bytes[12..20].try_into().unwrap());
    assert_eq!(len as usize, bytes.len() - HEADER_LEN);
    let hex: String = bytes[HEADER_LEN..]
        .iter()
        .map(|b| format!("{b:02x}"))
        .collect();
    insta::assert_snapshot!(hex);
    assert_eq!(checkpoint::decode(&bytes, Path::new("pinned")).unwrap(), ck);
}
