//! The `hydrokit` command line; see [`hydrokit_cli::main`].

#![forbid(unsafe_code)]

fn main() -> std::process::ExitCode {
    hydrokit_cli::main()
}
