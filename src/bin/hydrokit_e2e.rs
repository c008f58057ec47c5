//! The `hydrokit` command line, built in the root package so the
//! end-to-end tests in `tests/` can run it as a process
//! (`env!("CARGO_BIN_EXE_hydrokit-e2e")`). Same code as the `hydrokit`
//! binary: [`hydrokit::cli::main`].

#![forbid(unsafe_code)]

fn main() -> std::process::ExitCode {
    hydrokit::cli::main()
}
