//! The binary on tiny scenes: the files it writes and their columns, the
//! exit status and the last good state of an unstable run.

use hydrokit::output::{read_snapshot_csv, read_summary};
use std::path::PathBuf;

use crate::common::cli as hydrokit;
use crate::common::Launch;

fn temp(name: &str) -> PathBuf {
    crate::common::fresh_dir("cli", name)
}

#[test]
fn run_writes_snapshots_summary_and_plot() {
    let out = temp("sod");
    let status = hydrokit()
        .args([
            "run",
            "sod",
            "--set",
            "initial.resolution=100",
            "--set",
            "t_end=0.05",
            "--out",
        ])
        .arg(&out)
        .run_output()
        .unwrap();
    assert!(
        status.status.success(),
        "{}",
        String::from_utf8_lossy(&status.stderr)
    );
    let stdout = String::from_utf8_lossy(&status.stdout);
    assert!(stdout.contains("L1 error vs exact"), "{stdout}");
    for k in 0..3 {
        let t = read_snapshot_csv(&out.join(format!("snapshot_000{k}.csv"))).unwrap();
        let names: Vec<&str> = t.names().collect();
        assert_eq!(names, ["x", "rho", "vx", "p", "u", "m", "h"]);
        assert!(t.len() > 100);
    }
    let s = read_summary(&out.join("summary.json")).unwrap();
    assert_eq!(s.scene, "sod");
    assert_eq!(s.method, "sph");
    assert_eq!(s.dimension, 1);
    assert!((s.final_time - 0.05).abs() < 1e-12);
    assert_eq!(s.snapshots.len(), 3);
    let svg = std::fs::read_to_string(out.join("sod.svg")).unwrap();
    assert!(svg.contains("exact"));

    // A 2-D mesh scene: cell centres as x, y.
    let out = temp("sedov-mesh");
    let status = hydrokit()
        .args([
            "run",
            "sedov-mesh",
            "--set",
            "initial.resolution=32",
            "--max-steps",
            "5",
            "-q",
            "--out",
        ])
        .arg(&out)
        .run_status()
        .unwrap();
    assert!(status.success());
    let t = read_snapshot_csv(&out.join("snapshot_0000.csv")).unwrap();
    let names: Vec<&str> = t.names().collect();
    assert_eq!(names, ["x", "y", "rho", "vx", "vy", "p", "u"]);
    assert_eq!(t.len(), 32 * 32);
}

#[test]
fn list_show_and_errors() {
    let out = hydrokit().arg("list").run_output().unwrap();
    assert!(out.status.success());
    let text = String::from_utf8_lossy(&out.stdout);
    assert_eq!(
        text.lines().count(),
        hydrokit::scene::BUILT_IN.len() + 1,
        "{text}"
    );
    let out = hydrokit().args(["show", "sedov"]).run_output().unwrap();
    let text = String::from_utf8_lossy(&out.stdout).into_owned();
    assert!(text.contains("generator = \"sedov\""));
    // The shown TOML is a valid scene file.
    let file = temp("show").with_extension("toml");
    std::fs::write(&file, &text).unwrap();
    let out = hydrokit()
        .args([
            "run",
            file.to_str().unwrap(),
            "--max-steps",
            "1",
            "-q",
            "--out",
        ])
        .arg(temp("show-run"))
        .run_status()
        .unwrap();
    assert!(out.success());
    let out = hydrokit().args(["run", "nosuch"]).run_output().unwrap();
    assert_eq!(out.status.code(), Some(1));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.starts_with("error: unknown scene \"nosuch\""), "{err}");
}

#[test]
fn an_unstable_run_stops_with_the_step_particle_and_quantity_and_keeps_its_last_state() {
    // At 8 times the Courant limit the SPH timestep collapses (the signal
    // speeds blow up) before any value turns non-finite: the run stops at
    // the floor, naming the particle that forces it.
    let out = temp("unstable");
    let result = hydrokit()
        .args(["run", "sod", "--set", "numerics.cfl=8", "-q", "--out"])
        .arg(&out)
        .run_output()
        .unwrap();
    assert_eq!(result.status.code(), Some(1));
    let err = String::from_utf8_lossy(&result.stderr);
    assert!(
        err.contains("timestep collapse at step") && err.contains("forced by particle"),
        "{err}"
    );
    assert!(err.contains("last good state written to"), "{err}");
    let last = read_snapshot_csv(&out.join("snapshot_9999.csv")).unwrap();
    for (name, values) in &last.columns {
        assert!(values.iter().all(|v| v.is_finite()), "{name} not finite");
    }
    // The summary says why and when it stopped, and where the state is.
    let summary = hydrokit::output::read_summary(&out.join("summary.json")).unwrap();
    let stop = summary.stop.expect("a stop record");
    assert_eq!(stop.reason, hydrokit::output::StopReason::Error);
    assert_eq!(stop.snapshot, ["snapshot_9999.csv"]);
    assert_eq!(stop.step, summary.steps);
    let message = stop.message.unwrap_or_default();
    assert!(message.contains("timestep collapse at step"), "{message}");
    // FTCS advection grows without bound: the growth check stops it,
    // naming the cell and the quantity.
    let out = temp("unstable-ftcs");
    let result = hydrokit()
        .args([
            "run",
            "advection",
            "--set",
            "physics.scheme=\"ftcs\"",
            "-q",
            "--out",
        ])
        .arg(&out)
        .run_output()
        .unwrap();
    assert_eq!(result.status.code(), Some(1));
    let err = String::from_utf8_lossy(&result.stderr);
    assert!(
        err.contains("unstable at step") && err.contains("cell") && err.contains("has u = "),
        "{err}"
    );
    let last = read_snapshot_csv(&out.join("snapshot_9999.csv")).unwrap();
    for (name, values) in &last.columns {
        assert!(values.iter().all(|v| v.is_finite()), "{name} not finite");
    }
}
