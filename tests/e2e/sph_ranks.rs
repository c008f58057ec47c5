//! SPH scenes on 2, 3 and 4 ranks write one process's files to the byte:
//! the ranks are threads of this process, each with a one-thread rayon
//! pool, joined by [`hydrokit_sph::local_transports`]; rank 0 runs the
//! driver on [`hydrokit::sph_run::lead`] and the others
//! [`hydrokit::sph_run::serve`] (what `mpirun` does over MPI in the CLI).
//! Covered: the 1-D Sod tube (open box), the 2-D Sedov blast (periodic)
//! with each viscosity switch and the energy formulation, the 3-D Sedov
//! blast, Kelvin–Helmholtz (Balsara switch), a checkpoint from 3 ranks
//! resumed on 2, a failure on one rank reported once with the rank named,
//! and what is not distributed yet refused.

use crate::common::{assert_same_files, files, fresh_dir, scene};
use hydrokit::run::{build, resume_with, run_with, RunError, RunOptions, RunReport};
use hydrokit::scene::Scene;
use hydrokit::sph_run::{lead, serve};
use hydrokit_sph::local_transports;
use std::path::{Path, PathBuf};
use std::sync::{Arc, Mutex};

/// `f` on a one-thread rayon pool of its own.
fn on_pool<T: Send>(f: impl FnOnce() -> T + Send) -> T {
    rayon::ThreadPoolBuilder::new()
        .num_threads(1)
        .build()
        .expect("pool")
        .install(f)
}

/// Rank 0's `go(builder)` with `ranks - 1` more ranks serving `scene`
/// (a resume builds once, as a run does).
fn on_ranks(
    ranks: usize,
    scene: &Scene,
    go: impl FnOnce(&hydrokit::run::Builder) -> Result<RunReport, RunError> + Send,
) -> (Result<RunReport, RunError>, Vec<bool>) {
    let mut transports = local_transports(ranks);
    let others: Vec<_> = transports.drain(1..).collect();
    let first = Arc::new(Mutex::new(transports.pop()));
    std::thread::scope(|s| {
        let served: Vec<_> = others
            .into_iter()
            .map(|t| {
                let scene = scene.clone();
                s.spawn(move || on_pool(|| serve(&scene, Box::new(t))))
            })
            .collect();
        let report = on_pool(|| {
            go(&move |sc: &Scene| {
                let t = first.lock().unwrap().take().expect("one build per run");
                lead(sc, Box::new(t))
            })
        });
        let clean = served.into_iter().map(|j| j.join().unwrap()).collect();
        (report, clean)
    })
}

fn options(out: &Path) -> RunOptions {
    RunOptions {
        out: Some(out.to_path_buf()),
        ..RunOptions::default()
    }
}

fn one_process(scene: &Scene, tag: &str) -> PathBuf {
    let dir = fresh_dir("sph-ranks", tag);
    on_pool(|| run_with(scene, &options(&dir), &build)).expect("one process");
    dir
}

/// (built-in scene, overrides that keep it quick).
const CASES: &[(&str, &[&str])] = &[
    ("sod", &["output.snapshots=2"]),
    (
        "sedov",
        &["initial.resolution=32", "t_end=0.01", "output.snapshots=2"],
    ),
    (
        "sedov",
        &[
            "initial.resolution=32",
            "t_end=0.006",
            "physics.formulation=\"energy\"",
            "physics.viscosity.switch={ name = \"cullen-dehnen\" }",
        ],
    ),
    (
        "sedov",
        &[
            "initial.resolution=32",
            "t_end=0.006",
            "physics.viscosity.switch={ name = \"morris-monaghan\" }",
        ],
    ),
    ("sedov-3d", &["initial.resolution=16", "t_end=0.006"]),
    (
        "kelvin-helmholtz",
        &["initial.resolution=32", "t_end=0.08", "output.snapshots=2"],
    ),
];

#[test]
fn sph_scenes_on_two_three_and_four_ranks_write_the_one_process_files() {
    for (k, (name, sets)) in CASES.iter().enumerate() {
        let sc = scene(name, sets);
        let one = one_process(&sc, &format!("{k}-1"));
        for ranks in [2, 3, 4] {
            let many = fresh_dir("sph-ranks", &format!("{k}-{ranks}"));
            let (report, clean) = on_ranks(ranks, &sc, |b| run_with(&sc, &options(&many), b));
            report.unwrap_or_else(|e| panic!("{name} {sets:?} on {ranks} ranks: {e}"));
            assert!(clean.iter().all(|&c| c), "{name}: a rank ended unclean");
            assert_same_files(&one, &many, &format!("{name} {sets:?} on {ranks} ranks"));
            let _ = std::fs::remove_dir_all(&many);
        }
        let _ = std::fs::remove_dir_all(&one);
    }
}

/// A run stopped by its step limit on 3 ranks, resumed on 2, ends with
/// the files of one uninterrupted process; the checkpoint's state (the
/// whole set, gathered on rank 0) is the one process's to the bit (its
/// driver state differs only in the wall time).
#[test]
fn an_sph_checkpoint_from_three_ranks_resumes_on_two() {
    use hydrokit::checkpoint::CheckpointEvery;
    let sc = scene(
        "sedov",
        &["initial.resolution=32", "t_end=0.01", "output.snapshots=2"],
    );
    let one = one_process(&sc, "ck-1");
    let stop = |dir: &Path| RunOptions {
        max_steps: Some(4),
        // A schedule makes the step-limit stop write a checkpoint.
        checkpoint_every: Some(CheckpointEvery::WallMinutes(5.0)),
        ..options(dir)
    };
    let stopped_one = fresh_dir("sph-ranks", "ck-stop-1");
    on_pool(|| run_with(&sc, &stop(&stopped_one), &build)).expect("4 steps, one process");
    let many = fresh_dir("sph-ranks", "ck-3-2");
    let (report, _) = on_ranks(3, &sc, |b| run_with(&sc, &stop(&many), b));
    report.expect("4 steps on 3 ranks");
    let ck = many.join("checkpoint.hkc");
    let (a, b) = (
        hydrokit::checkpoint::read(&ck).expect("a checkpoint"),
        hydrokit::checkpoint::read(&stopped_one.join("checkpoint.hkc")).unwrap(),
    );
    let (sa, sb) = (&a.sim, &b.sim);
    for (k, v) in &sb.counters {
        assert_eq!(sa.counters.get(k), Some(v), "counter {k}");
    }
    for (k, v) in &sb.scalars {
        assert_eq!(
            sa.scalars.get(k).map(|x| x.to_bits()),
            Some(v.to_bits()),
            "{k}"
        );
    }
    for (k, v) in &sb.arrays {
        let w = sa.arrays.get(k).unwrap_or_else(|| panic!("no array {k}"));
        let first = (0..v.len()).find(|&i| w.get(i).map(|x| x.to_bits()) != Some(v[i].to_bits()));
        assert_eq!(first, None, "array {k}");
    }
    assert_eq!(
        (sa.counters.len(), sa.scalars.len(), sa.arrays.len()),
        (sb.counters.len(), sb.scalars.len(), sb.arrays.len()),
        "the states' keys"
    );
    assert_eq!(a.scene, b.scene);
    let (report, clean) = on_ranks(2, &sc, |b| resume_with(&ck, &RunOptions::default(), b));
    report.expect("resume on 2 ranks");
    assert!(clean.iter().all(|&c| c), "a rank ended unclean");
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

/// A blast heated past what f64 holds (β = 1e300, found by the fuzz test)
/// goes unstable: on 3 ranks
/// the run stops at the one-process step with the one-process error
/// (its particle named by scene number), reported once with the rank that
/// met it, and every rank ends; the last good state is written as one
/// process writes it.
#[test]
fn an_sph_failure_on_one_rank_ends_the_run_on_every_rank() {
    let sc = scene(
        "sedov",
        &[
            "initial.resolution=16",
            "initial.rho=1000.0",
            "physics.viscosity.law={ name = \"monaghan\", beta = 1e300 }",
        ],
    );
    let one = fresh_dir("sph-ranks", "fail-1");
    let e1 = on_pool(|| run_with(&sc, &options(&one), &build))
        .expect_err("unstable on one process")
        .to_string();
    let many = fresh_dir("sph-ranks", "fail-3");
    let (report, clean) = on_ranks(3, &sc, |b| run_with(&sc, &options(&many), b));
    let e3 = report.expect_err("unstable on 3 ranks").to_string();
    assert!(
        clean.iter().all(|&c| !c),
        "the serving ranks ended clean: {e3}"
    );
    // Rank r's error is one process's, prefixed "rank r: " when r > 0.
    let body = e3
        .strip_prefix("rank ")
        .and_then(|rest| rest.split_once(": ").map(|(_, b)| b.to_string()))
        .unwrap_or(e3.clone());
    let strip = |e: &str| e.split(" (last good state").next().unwrap_or(e).to_string();
    assert_eq!(strip(&body), strip(&e1), "3 ranks: {e3}\none process: {e1}");
    assert_same_files(&one, &many, "the failed run's files");
}

#[test]
fn what_is_not_distributed_yet_is_refused_naming_it() {
    for (sets, what) in [
        (&["numerics.block_timesteps=true"][..], "block timesteps"),
        (&["physics.scheme=\"sphenix\""][..], "SPHENIX"),
        (
            &["physics.formulation=\"pressure-energy\""][..],
            "pressure-energy",
        ),
    ] {
        let sc = scene("sedov", &[&["initial.resolution=16"][..], sets].concat());
        let (report, clean) = on_ranks(2, &sc, |b| run_with(&sc, &RunOptions::default(), b));
        let e = report.expect_err("refused").to_string();
        assert!(e.contains(what) && e.contains("one rank only"), "{e}");
        assert_eq!(clean, [false]);
    }
}
