//! Distributed runs (the `mpi` feature): `mpirun -np N hydrokit run`
//! writes the files one rank writes, to the byte, on 2, 3 and 4 ranks;
//! a checkpoint from one rank count resumes on another; what is not
//! distributed is refused with its reason; a killed rank ends the run.
//! Needs Open MPI's `mpirun` on PATH (`.ci/run` installs it).

use crate::common::{assert_same_files, cli, files, fresh_dir, Launch};
use std::path::Path;
use std::process::{Command, Output};

/// `mpirun -np ranks hydrokit-e2e ARGS`, one thread per rank.
fn mpirun(ranks: usize, args: &[&str]) -> Output {
    mpirun_program(env!("CARGO_BIN_EXE_hydrokit-e2e"), ranks, args)
}

/// `mpirun -np ranks PROGRAM ARGS`, one thread per rank.
fn mpirun_program(program: &str, ranks: usize, args: &[&str]) -> Output {
    Command::new("mpirun")
        .args(["--allow-run-as-root", "--oversubscribe", "-np"])
        .arg(ranks.to_string())
        .args(["-x", "RAYON_NUM_THREADS=1"])
        .arg(program)
        .args(args)
        .run_output()
        .expect("mpirun runs (install Open MPI: apt-get install openmpi-bin libopenmpi-dev)")
}

/// The SPH passes over MPI ([`hydrokit_sph::Domain`] over the CLI's MPI
/// transport): every own particle has one process's bits after every
/// density and force pass of eight steps with grid rebuilds and
/// renumbering, on 2, 3 and 4 ranks (the program checks and says so).
#[test]
fn sph_passes_over_mpi_give_every_particle_the_one_process_bits() {
    for ranks in [2, 3, 4] {
        let out = mpirun_program(env!("CARGO_BIN_EXE_hydrokit-e2e-ranks"), ranks, &[]);
        ok(&out, &format!("the SPH passes on {ranks} ranks"));
        let line = String::from_utf8_lossy(&out.stdout);
        let line = line.trim();
        assert!(
            line.starts_with(&format!("ranks {ranks} passes 16 cuts "))
                && line.ends_with(" identical"),
            "{ranks} ranks: {line}"
        );
        let cuts: u64 = line.split(' ').nth(5).unwrap().parse().unwrap();
        assert!(
            cuts >= 2,
            "{ranks} ranks: the grid was never rebuilt ({line})"
        );
    }
}

fn one_rank(args: &[&str]) -> Output {
    cli()
        .env("RAYON_NUM_THREADS", "1")
        .args(args)
        .run_output()
        .unwrap()
}

fn ok(out: &Output, what: &str) {
    assert!(
        out.status.success(),
        "{what} failed: {}\n{}",
        String::from_utf8_lossy(&out.stderr),
        String::from_utf8_lossy(&out.stdout)
    );
}

/// Each case: a scene and the `--set`s that keep it quick.
const CASES: &[(&str, &[&str])] = &[
    ("sod-mesh", &["output.snapshots=3"]),
    // 24 cells repaired by the positivity fallback, at the blast centre
    // where four blocks meet.
    (
        "sedov-mesh",
        &[
            "initial.resolution=128",
            "t_end=0.003",
            "output.snapshots=2",
        ],
    ),
    (
        "sedov-mesh",
        &[
            "dimension=3",
            "initial.resolution=16",
            "t_end=0.005",
            "output.snapshots=2",
        ],
    ),
    (
        "kelvin-helmholtz-mesh",
        &[
            "initial.resolution=32",
            "t_end=0.1",
            "physics.scheme=\"ssp-rk3\"",
        ],
    ),
];

fn args<'a>(scene: &'a str, sets: &'a [&'a str], out: &'a str) -> Vec<&'a str> {
    let mut a = vec!["run", scene, "--quiet", "--out", out];
    for s in sets {
        a.extend(["--set", s]);
    }
    a
}

#[test]
fn two_three_and_four_ranks_write_the_one_rank_files() {
    same_files_on_ranks("mpi", CASES);
}

/// Each case on 1 rank, then on 2, 3 and 4: the same files.
fn same_files_on_ranks(tag: &str, cases: &[(&str, &[&str])]) {
    for (k, (scene, sets)) in cases.iter().enumerate() {
        let one = fresh_dir(tag, &format!("{k}-1"));
        let one_s = one.to_string_lossy().into_owned();
        ok(&one_rank(&args(scene, sets, &one_s)), scene);
        for ranks in [2, 3, 4] {
            let many = fresh_dir(tag, &format!("{k}-{ranks}"));
            let many_s = many.to_string_lossy().into_owned();
            let out = mpirun(ranks, &args(scene, sets, &many_s));
            ok(&out, &format!("{scene} on {ranks} ranks"));
            assert_same_files(&one, &many, &format!("{scene} {sets:?} on {ranks} ranks"));
            let _ = std::fs::remove_dir_all(&many);
        }
        let _ = std::fs::remove_dir_all(&one);
    }
}

/// A run stopped by its step limit on 3 ranks, resumed on 2, ends with
/// the files of one uninterrupted rank.
#[test]
fn a_checkpoint_from_three_ranks_resumes_on_two() {
    let sets = ["initial.resolution=64", "t_end=0.01", "output.snapshots=2"];
    let one = fresh_dir("mpi", "ck-1");
    let one_s = one.to_string_lossy().into_owned();
    ok(&one_rank(&args("sedov-mesh", &sets, &one_s)), "one rank");
    let many = fresh_dir("mpi", "ck-3-2");
    let many_s = many.to_string_lossy().into_owned();
    let mut a = args("sedov-mesh", &sets, &many_s);
    // A schedule makes the step-limit stop write a checkpoint.
    a.extend(["--max-steps", "7", "--checkpoint-every", "5min"]);
    let out = mpirun(3, &a);
    ok(&out, "7 steps on 3 ranks");
    let ck = many.join("checkpoint.hkc");
    assert!(
        ck.exists(),
        "no checkpoint: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    let ck_s = ck.to_string_lossy().into_owned();
    ok(
        &mpirun(2, &["resume", &ck_s, "--quiet"]),
        "resume on 2 ranks",
    );
    // The stopped run's own files (its stop snapshot, the checkpoint)
    // are not in the uninterrupted run; the rest must match.
    let (fa, fb) = (files(&one), files(&many));
    for (name, bytes) in &fa {
        assert!(
            fb.get(name) == Some(bytes),
            "{name} differs after the resume"
        );
    }
}

#[test]
fn sph_with_block_timesteps_on_two_ranks_is_refused_with_the_reason() {
    let out = mpirun(
        2,
        &[
            "run",
            "sedov",
            "--quiet",
            "--max-steps",
            "1",
            "--set",
            "numerics.block_timesteps=true",
        ],
    );
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    let why = "SPH with block timesteps (numerics.block_timesteps) runs on one rank only";
    assert!(err.contains(why), "{err}");
    assert_eq!(err.matches(why).count(), 1, "reported once: {err}");
}

/// SPH scenes over MPI: the files of one rank, to the byte, on 2, 3 and 4
/// ranks (the thread-rank tests of `sph_ranks.rs` cover more cases).
#[test]
fn sph_on_two_three_and_four_ranks_writes_the_one_rank_files() {
    let cases: &[(&str, &[&str])] = &[
        ("sod", &["output.snapshots=2"]),
        ("sedov-3d", &["initial.resolution=12", "t_end=0.004"]),
        ("kelvin-helmholtz", &["initial.resolution=32", "t_end=0.04"]),
    ];
    same_files_on_ranks("mpi-sph", cases);
}

/// An SPH step that fails on one rank of three ends the run on every
/// rank, its error (the one-rank error) reported once, with the rank.
#[test]
fn an_sph_failure_on_one_rank_is_reported_once() {
    let sets = [
        "initial.resolution=16",
        "initial.rho=1000.0",
        "physics.viscosity.law={ name = \"monaghan\", beta = 1e300 }",
    ];
    let (d1, d3) = (fresh_dir("mpi", "fail-1"), fresh_dir("mpi", "fail-3"));
    let (d1, d3) = (d1.to_string_lossy(), d3.to_string_lossy());
    let one = one_rank(&args("sedov", &sets, &d1));
    let out = mpirun(3, &args("sedov", &sets, &d3));
    assert!(!out.status.success() && !one.status.success());
    let (e1, e3) = (
        String::from_utf8_lossy(&one.stderr),
        String::from_utf8_lossy(&out.stderr),
    );
    let unstable = |e: &str| {
        e.lines()
            .find_map(|l| l.find("unstable at step").map(|k| l[k..].to_string()))
            .map(|m| {
                m.split(" (last good state")
                    .next()
                    .unwrap_or("")
                    .to_string()
            })
            .unwrap_or_default()
    };
    assert!(!unstable(&e1).is_empty(), "{e1}");
    assert_eq!(unstable(&e3), unstable(&e1), "{e3}");
    assert_eq!(e3.matches("unstable at step").count(), 1, "{e3}");
}

/// The processes whose parent is `pid` (Linux /proc).
fn children(pid: u32) -> Vec<u32> {
    let mut out = Vec::new();
    for entry in std::fs::read_dir("/proc").unwrap().flatten() {
        let Ok(child) = entry.file_name().to_string_lossy().parse::<u32>() else {
            continue;
        };
        let Ok(stat) = std::fs::read_to_string(entry.path().join("stat")) else {
            continue;
        };
        // pid (comm) state ppid ...: the fields after the last ')'.
        let ppid = stat
            .rsplit_once(')')
            .and_then(|(_, rest)| rest.split_whitespace().nth(1))
            .and_then(|p| p.parse::<u32>().ok());
        if ppid == Some(pid) {
            out.push(child);
        }
    }
    out
}

/// A rank killed in the middle of a run ends the job with an error naming
/// the lost process, within seconds, not a hang.
#[cfg(target_os = "linux")]
#[test]
fn a_killed_rank_ends_the_run_instead_of_hanging() {
    killed_rank_ends("sedov-mesh", &["initial.resolution=256", "t_end=1.0"]);
    killed_rank_ends("sedov", &["initial.resolution=64", "t_end=1.0"]);
}

/// A run of `scene` on 2 ranks whose rank 1 is killed once it runs ends
/// with mpirun's report of the kill, not a hang.
fn killed_rank_ends(scene: &str, sets: &[&str]) {
    use std::time::{Duration, Instant};
    let dir = fresh_dir("mpi", &format!("killed-{scene}"));
    let dir_s = dir.to_string_lossy().into_owned();
    let mut job = Command::new("mpirun")
        .args(["--allow-run-as-root", "--oversubscribe", "-np", "2"])
        .args(["-x", "RAYON_NUM_THREADS=1"])
        .arg(env!("CARGO_BIN_EXE_hydrokit-e2e"))
        .args(["run", scene, "--quiet", "--out", &dir_s])
        .args(sets.iter().flat_map(|s| ["--set", s]))
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .start()
        .unwrap();
    // Running: the initial snapshot is written once every rank has its block.
    let start = Instant::now();
    while !dir.join("snapshot_0000.csv").exists() {
        assert!(
            start.elapsed() < Duration::from_secs(60),
            "the run did not start"
        );
        std::thread::sleep(Duration::from_millis(50));
    }
    std::thread::sleep(Duration::from_millis(300));
    let ranks = children(job.id());
    assert_eq!(ranks.len(), 2, "mpirun's children: {ranks:?}");
    // The higher pid: the rank started last, rank 1 here.
    let victim = *ranks.iter().max().unwrap();
    let killed = Command::new("kill")
        .args(["-9", &victim.to_string()])
        .run_status()
        .unwrap();
    assert!(killed.success());
    let start = Instant::now();
    let status = loop {
        if let Some(s) = job.try_wait().unwrap() {
            break s;
        }
        if start.elapsed() > Duration::from_secs(60) {
            let _ = job.kill();
            panic!("the run hung after a rank was killed");
        }
        std::thread::sleep(Duration::from_millis(50));
    };
    let out = job.wait_with_output().unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!status.success(), "a run with a killed rank succeeded");
    assert!(
        err.contains("signal 9") || err.contains("Killed") || err.contains("killed"),
        "the error does not say a process was killed: {err}"
    );
    let _ = std::fs::remove_dir_all(&dir);
}

/// The `communication` lines of a run's stderr, one per rank, as
/// (rank, cells, messages, bytes sent, bytes received, rounds).
fn traffic(stderr: &str) -> Vec<[u64; 6]> {
    stderr
        .lines()
        .filter_map(|l| l.strip_prefix("communication: rank "))
        .map(|l| {
            let n: Vec<u64> = l
                .split(|c: char| !c.is_ascii_digit())
                .filter(|w| !w.is_empty())
                .filter_map(|w| w.parse().ok())
                .collect();
            // rank, cells, messages, sent, received, rounds (the halo
            // fraction's digits and the reductions follow).
            [n[0], n[1], n[2], n[3], n[4], n[5]]
        })
        .collect()
}

fn summary_steps(dir: &Path) -> u64 {
    let s: serde_json::Value =
        serde_json::from_slice(&std::fs::read(dir.join("summary.json")).unwrap()).unwrap();
    s["steps"].as_u64().expect("steps in summary.json")
}

#[test]
fn the_halo_traffic_is_what_the_decomposition_says() {
    // 1-D Sod on 2 ranks: one face, van Leer (two sweeps a step), PLM (two
    // ghost layers), three values per cell: each rank sends one 48-byte
    // message per sweep.
    let dir = fresh_dir("mpi", "traffic-1d");
    let dir_s = dir.to_string_lossy().into_owned();
    let out = mpirun(
        2,
        &[
            "run",
            "sod-mesh",
            "--out",
            &dir_s,
            "--set",
            "output.plot=false",
        ],
    );
    ok(&out, "sod-mesh on 2 ranks");
    let lines = traffic(&String::from_utf8_lossy(&out.stderr));
    let steps = summary_steps(&dir);
    assert_eq!(lines.len(), 2, "one line per rank");
    for (r, [rank, cells, messages, sent, received, rounds]) in lines.into_iter().enumerate() {
        assert_eq!(rank, r as u64);
        assert!(cells > 0);
        assert_eq!(rounds, 2 * steps, "rank {r}: two sweeps a step");
        assert_eq!(messages, rounds, "rank {r}: one neighbour");
        assert_eq!(sent, 48 * messages, "rank {r}: 2 cells × 3 values × 8 B");
        assert_eq!(received, sent, "rank {r}");
    }
    let _ = std::fs::remove_dir_all(&dir);

    // 2-D periodic Kelvin–Helmholtz on 2×2 blocks, SSP-RK3 (three stages a
    // step): every rank has a neighbour on each side of both axes, so four
    // messages a round, and all ranks move the same bytes.
    let dir = fresh_dir("mpi", "traffic-2d");
    let dir_s = dir.to_string_lossy().into_owned();
    let sets = [
        "initial.resolution=32",
        "t_end=0.02",
        "physics.scheme=\"ssp-rk3\"",
        "output.plot=false",
    ];
    let mut a = vec!["run", "kelvin-helmholtz-mesh", "--out", &dir_s];
    for s in &sets {
        a.extend(["--set", s]);
    }
    let out = mpirun(4, &a);
    ok(&out, "kelvin-helmholtz-mesh on 4 ranks");
    let lines = traffic(&String::from_utf8_lossy(&out.stderr));
    let steps = summary_steps(&dir);
    assert_eq!(lines.len(), 4, "one line per rank");
    for [_, cells, messages, sent, received, rounds] in &lines {
        assert_eq!(*cells, 16 * 16);
        assert_eq!(*rounds, 3 * steps);
        assert_eq!(*messages, 4 * rounds);
        assert_eq!(received, sent);
        assert_eq!(sent, &lines[0][3]);
    }
    let _ = std::fs::remove_dir_all(&dir);
}
