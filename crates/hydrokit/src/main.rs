//! The `hydrokit` command line; see [`hydrokit::cli`].

#![forbid(unsafe_code)]

fn main() -> std::process::ExitCode {
    hydrokit::cli::main()
}
