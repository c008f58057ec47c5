//! The `hydrokit` command line, built in the root package so the
//! end-to-end tests in `tests/` can run it as a process
//! (`env!("CARGO_BIN_EXE_hydrokit-e2e")`). Same code as the `hydrokit`
//! binary: [`hydrokit_cli::main`], with the root package's `hdf5` and `mpi`
//! features passed on to it.

#![forbid(unsafe_code)]

fn main() -> std::process::ExitCode {
    hydrokit_cli::main()
}
