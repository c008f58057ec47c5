//! `hydrokit-suite`: the workspace's root package. It has no library code of
//! its own; it owns the cross-crate and end-to-end tests in `tests/e2e/` (scenes, CLI
//! runs, checkpoints, file round trips) and the criterion benchmarks in
//! `benches/`, so that they can depend on every crate at once, and the
//! `hydrokit-e2e` binary, the CLI under a name the tests can start.

#![forbid(unsafe_code)]
#![warn(missing_docs)]
