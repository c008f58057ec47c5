//! Helpers shared by the workspace's end-to-end tests (each test file uses
//! some of them).

#![allow(dead_code)]

use hydrokit::scene::{Scene, Source};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, ExitStatus, Output, Stdio};
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::{RwLock, RwLockWriteGuard};

/// A fresh directory under the system temporary directory, removed on drop
/// unless `KEEP_OUTPUT` is set.
pub struct TempDir(PathBuf);

impl TempDir {
    /// A new empty directory whose name has `tag`, the process and a count.
    pub fn new(tag: &str) -> Self {
        static N: AtomicUsize = AtomicUsize::new(0);
        let n = N.fetch_add(1, Ordering::Relaxed);
        let dir = std::env::temp_dir().join(format!("hydrokit-{tag}-{}-{n}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).unwrap();
        TempDir(dir)
    }
    /// Its path.
    pub fn path(&self) -> &Path {
        &self.0
    }
}

impl Drop for TempDir {
    fn drop(&mut self) {
        if std::env::var_os("KEEP_OUTPUT").is_none() {
            let _ = std::fs::remove_dir_all(&self.0);
        }
    }
}

/// The built-in scene `name` with `key=value` overrides; panics with the
/// scene's error (a test set-up mistake, not a result).
pub fn scene(name: &str, sets: &[&str]) -> Scene {
    let sets: Vec<String> = sets.iter().map(|s| s.to_string()).collect();
    Source::resolve(name)
        .and_then(|s| s.with_overrides(&sets))
        .and_then(|s| s.scene())
        .unwrap_or_else(|e| panic!("{name}: {e}"))
}

/// The hydrokit CLI (`hydrokit_cli::main`) as a process: the root
/// package's `hydrokit-e2e` binary.
pub fn cli() -> Command {
    Command::new(env!("CARGO_BIN_EXE_hydrokit-e2e"))
}

/// Held exclusively while a test has HDF5 files open in this process, and
/// shared while a test starts a child process.
///
/// The HDF5 library opens files without close-on-exec and locks them with
/// `flock`. A child started while a test holds a file open for writing
/// inherits the descriptor, and with it the lock, for its whole life: the
/// test's next open of that file then fails with "unable to lock file"
/// (seen in CI when the HDF5 tests ran beside the CLI and MPI tests).
static FORK: RwLock<()> = RwLock::new(());

/// Call first in a test that opens HDF5 files in this process (through
/// the library or the `hdf5` crate): no child process starts while the
/// guard lives. It also installs the CLI's HDF5 formats in the facade, as
/// the `hydrokit` binary does at start-up, so scenes in this process read
/// and write HDF5.
pub fn hdf5_files_open() -> RwLockWriteGuard<'static, ()> {
    #[cfg(feature = "hdf5")]
    hydrokit_cli::hdf5::install();
    FORK.write().unwrap_or_else(|e| e.into_inner())
}

/// Child processes for the tests, started while no HDF5 file is open in
/// this process (see [`hdf5_files_open`]); use these in place of
/// `Command::output`, `status` and `spawn`.
pub trait Launch {
    /// As `Command::output`: stdin empty, stdout and stderr captured.
    fn run_output(&mut self) -> std::io::Result<Output>;
    /// As `Command::status`: the parent's stdio.
    fn run_status(&mut self) -> std::io::Result<ExitStatus>;
    /// As `Command::spawn`.
    fn start(&mut self) -> std::io::Result<Child>;
}

impl Launch for Command {
    fn run_output(&mut self) -> std::io::Result<Output> {
        self.stdin(Stdio::null())
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .start()?
            .wait_with_output()
    }
    fn run_status(&mut self) -> std::io::Result<ExitStatus> {
        self.start()?.wait()
    }
    fn start(&mut self) -> std::io::Result<Child> {
        // Only the fork needs the guard: what the child inherits is what
        // is open at that moment.
        let _guard = FORK.read().unwrap_or_else(|e| e.into_inner());
        self.spawn()
    }
}

/// A path under the system temporary directory, named by `tag`, `name` and
/// the process, with nothing there yet (the CLI run given it creates it).
pub fn fresh_dir(tag: &str, name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("hydrokit-{tag}-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    dir
}

/// Every file a run wrote, by name; the summary without its wall-clock
/// figures (the one thing two runs never share).
pub fn files(dir: &Path) -> std::collections::BTreeMap<String, Vec<u8>> {
    let mut out = std::collections::BTreeMap::new();
    for entry in std::fs::read_dir(dir).unwrap() {
        let path = entry.unwrap().path();
        let name = path.file_name().unwrap().to_string_lossy().into_owned();
        let bytes = std::fs::read(&path).unwrap();
        let bytes = if name == "summary.json" {
            let mut v: serde_json::Value = serde_json::from_slice(&bytes).unwrap();
            strip_wall(&mut v);
            serde_json::to_vec_pretty(&v).unwrap()
        } else {
            bytes
        };
        out.insert(name, bytes);
    }
    out
}

pub fn strip_wall(v: &mut serde_json::Value) {
    match v {
        serde_json::Value::Object(m) => {
            m.retain(|k, _| !k.contains("wall") && k != "updates_per_second");
            for x in m.values_mut() {
                strip_wall(x);
            }
        }
        serde_json::Value::Array(a) => a.iter_mut().for_each(strip_wall),
        _ => {}
    }
}

pub fn assert_same_files(a: &Path, b: &Path, what: &str) {
    let (fa, fb) = (files(a), files(b));
    assert_eq!(
        fa.keys().collect::<Vec<_>>(),
        fb.keys().collect::<Vec<_>>(),
        "{what}: different files"
    );
    for (name, bytes) in &fa {
        assert!(
            bytes == &fb[name],
            "{what}: {name} differs from the first run's"
        );
    }
}
