//! SIGINT and SIGTERM sent to the binary mid-run: it writes a checkpoint
//! and a snapshot and exits with status 130; `hydrokit resume` then ends
//! byte for byte where the uninterrupted run ends.

use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

use crate::common::cli as hydrokit;
use crate::common::Launch;

fn temp(name: &str) -> PathBuf {
    crate::common::fresh_dir("sig", name)
}

/// A run long enough to interrupt (several seconds in a test build).
const SCENE: [&str; 6] = [
    "sod",
    "--set",
    "initial.resolution=2000",
    "--set",
    "t_end=0.2",
    "-q",
];

fn start(out: &Path) -> Child {
    hydrokit()
        .arg("run")
        .args(SCENE)
        .arg("--out")
        .arg(out)
        .stderr(Stdio::piped())
        .start()
        .unwrap()
}

/// Waits until the run is stepping (its first snapshot is written), then
/// a little longer, and sends `signal`.
fn interrupt(child: &Child, out: &Path, signal: &str) {
    let t0 = Instant::now();
    while !out.join("snapshot_0000.csv").exists() {
        assert!(
            t0.elapsed() < Duration::from_secs(120),
            "the run never started"
        );
        std::thread::sleep(Duration::from_millis(5));
    }
    std::thread::sleep(Duration::from_millis(300));
    let status = Command::new("kill")
        .args([signal, &child.id().to_string()])
        .run_status()
        .unwrap();
    assert!(status.success());
}

#[test]
fn sigint_writes_a_checkpoint_and_the_resumed_run_matches_the_uninterrupted_one() {
    let full = temp("full");
    let status = hydrokit()
        .arg("run")
        .args(SCENE)
        .arg("--out")
        .arg(&full)
        .run_status()
        .unwrap();
    assert!(status.success());

    let out = temp("int");
    let child = start(&out);
    interrupt(&child, &out, "-INT");
    let result = child.wait_with_output().unwrap();
    let err = String::from_utf8_lossy(&result.stderr);
    assert_eq!(result.status.code(), Some(130), "{err}");
    assert!(err.contains("interrupted at step"), "{err}");
    assert!(err.contains("hydrokit resume"), "{err}");
    let checkpoint = out.join("checkpoint.hkc");
    assert!(checkpoint.exists());
    let last = hydrokit::output::read_snapshot_csv(&out.join("snapshot_9998.csv")).unwrap();
    assert!(last.len() > 2000);
    // The interrupt came mid-run, not after the end.
    let ck = hydrokit::checkpoint::read(&checkpoint).unwrap();
    let t = ck.sim.scalars["t"];
    assert!(t > 0.0 && t < 0.2, "interrupted at t = {t}");
    assert!(!out.join("snapshot_0002.csv").exists());

    let status = hydrokit()
        .args(["resume", "-q"])
        .arg(&checkpoint)
        .run_status()
        .unwrap();
    assert!(status.success());
    for name in ["snapshot_0001.csv", "snapshot_0002.csv"] {
        let a = std::fs::read(full.join(name)).unwrap();
        let b = std::fs::read(out.join(name)).unwrap();
        assert!(a == b, "{name} differs after interrupt and resume");
    }
    let a = hydrokit::output::read_summary(&full.join("summary.json")).unwrap();
    let b = hydrokit::output::read_summary(&out.join("summary.json")).unwrap();
    assert_eq!(a.steps, b.steps);
    assert_eq!(a.conservation, b.conservation);
}

#[test]
fn sigterm_writes_a_checkpoint_too() {
    let out = temp("term");
    let child = start(&out);
    interrupt(&child, &out, "-TERM");
    let result = child.wait_with_output().unwrap();
    let err = String::from_utf8_lossy(&result.stderr);
    assert_eq!(result.status.code(), Some(130), "{err}");
    assert!(err.contains("interrupted at step"), "{err}");
    hydrokit::checkpoint::read(&out.join("checkpoint.hkc")).unwrap();
}

#[test]
fn resume_refuses_a_corrupted_checkpoint_with_a_clear_message() {
    let out = temp("corrupt");
    let status = hydrokit()
        .args([
            "run",
            "sod-mesh",
            "--set",
            "initial.resolution=32",
            "--max-steps",
            "3",
            "--checkpoint-every",
            "5min",
            "-q",
            "--out",
        ])
        .arg(&out)
        .run_status()
        .unwrap();
    assert!(status.success());
    let path = out.join("checkpoint.hkc");
    let mut bytes = std::fs::read(&path).unwrap();
    let n = bytes.len();
    bytes[n / 2] ^= 0x01;
    std::fs::write(&path, &bytes).unwrap();
    let result = hydrokit().arg("resume").arg(&path).run_output().unwrap();
    assert_eq!(result.status.code(), Some(1));
    let err = String::from_utf8_lossy(&result.stderr);
    assert!(err.starts_with("error: checkpoint `"), "{err}");
    assert!(err.contains("is corrupted"), "{err}");
    std::fs::write(&path, &bytes[..n / 2]).unwrap();
    let result = hydrokit().arg("resume").arg(&path).run_output().unwrap();
    let err = String::from_utf8_lossy(&result.stderr);
    assert!(err.contains("is truncated"), "{err}");
    // A bad schedule is refused by the argument parser.
    let result = hydrokit()
        .args(["run", "sod", "--checkpoint-every", "soon"])
        .run_output()
        .unwrap();
    assert_eq!(result.status.code(), Some(2));
    let err = String::from_utf8_lossy(&result.stderr);
    assert!(err.contains("invalid --checkpoint-every \"soon\""), "{err}");
}
