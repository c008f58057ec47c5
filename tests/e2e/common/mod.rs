//! Helpers shared by the workspace's end-to-end tests (each test file uses
//! some of them).

#![allow(dead_code)]

use hydrokit::scene::{Scene, Source};
use std::path::{Path, PathBuf};
use std::process::Command;
use std::sync::atomic::{AtomicUsize, Ordering};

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

/// The hydrokit CLI (`hydrokit::cli::main`) as a process: the root
/// package's `hydrokit-e2e` binary.
pub fn cli() -> Command {
    Command::new(env!("CARGO_BIN_EXE_hydrokit-e2e"))
}

/// A path under the system temporary directory, named by `tag`, `name` and
/// the process, with nothing there yet (the CLI run given it creates it).
pub fn fresh_dir(tag: &str, name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("hydrokit-{tag}-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    dir
}
