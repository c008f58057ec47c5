//! The workspace's cross-crate and end-to-end tests, one module per
//! subject, built as one test binary: each binary links the whole facade,
//! so one instead of thirteen saves most of their link time (`cargo test
//! --test e2e -- input_files::` runs one subject).

mod common;

mod block;
mod checkpoint;
mod cli;
mod errors;
mod fuzz;
mod input_files;
#[cfg(feature = "mpi")]
mod mpi;
mod output;
mod pathological;
mod pressure_energy;
mod scenes;
#[cfg(unix)]
mod signal;
mod sph_ranks;
mod sphenix;
mod threads;
