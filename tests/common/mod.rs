//! Helpers shared by the facade's integration tests.

use hydrokit::scene::{Scene, Source};

/// The built-in scene `name` with `key=value` overrides; panics with the
/// scene's error (a test set-up mistake, not a result).
pub fn scene(name: &str, sets: &[&str]) -> Scene {
    let sets: Vec<String> = sets.iter().map(|s| s.to_string()).collect();
    Source::resolve(name)
        .and_then(|s| s.with_overrides(&sets))
        .and_then(|s| s.scene())
        .unwrap_or_else(|e| panic!("{name}: {e}"))
}
