//! `hydrokit-suite`: the workspace's root package. It has no code of its own;
//! it owns the cross-crate tests in `tests/` and the criterion benchmarks in
//! `benches/`, so that they can depend on every crate at once.

#![forbid(unsafe_code)]
#![warn(missing_docs)]
