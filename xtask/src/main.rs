//! `cargo xtask bench`: work-precision diagrams.
//!
//! `cargo xtask verify [--quick] [--case NAME]...`: runs the verification
//! suite, prints one table row per figure and writes
//! `target/verify/report.md`; exits 1 if any figure fails.

#![forbid(unsafe_code)]

mod bench;
mod mesh_step;
mod step;
mod verify;

use std::process::ExitCode;

const USAGE: &str = "\
usage: cargo xtask verify [--quick] [--case NAME]... [--list] [--tolerances]

  --quick       the reduced sweep that CI runs (cases marked full-only are skipped)
  --case NAME   run only the cases whose name contains NAME (repeatable)
  --list        list the cases and exit
  --tolerances  print every case's declared tolerances and their sources

Writes the table to stdout and target/verify/report.md with SVG plots.

usage: cargo xtask bench [--quick] [--only sod|sedov|sedov-3d|step|mesh-step]

  work-precision diagrams (wall time against L1 error) of Sod and the 2-D
  and 3-D Sedov blasts; CSV and SVG in target/bench/, the cheapest methods
  on stdout; `step`: the whole SPH step on the 64^3 and 100^3 uniform box,
  particle updates per second per core at 1 and 2 threads; `mesh-step`:
  the whole Euler step (PLM-MC, HLLC, van Leer) on 1-D Sod (1024 and 1e5
  cells), the 2-D (512^2) and 3-D (128^3) Sedov blasts, zone-cycles per
  second at 1 and 2 threads";

fn main() -> ExitCode {
    let args: Vec<String> = std::env::args().skip(1).collect();
    match args.first().map(String::as_str) {
        Some("verify") => match verify::Options::parse(&args[1..]) {
            Ok(opts) => verify::main(&opts),
            Err(msg) => {
                eprintln!("error: {msg}\n\n{USAGE}");
                ExitCode::from(2)
            }
        },
        Some("bench") => match bench::Options::parse(&args[1..]) {
            Ok(opts) => bench::main(&opts),
            Err(msg) => {
                eprintln!("error: {msg}\n\n{USAGE}");
                ExitCode::from(2)
            }
        },
        Some("-h" | "--help" | "help") | None => {
            println!("{USAGE}");
            ExitCode::SUCCESS
        }
        Some(other) => {
            eprintln!("error: unknown task `{other}`\n\n{USAGE}");
            ExitCode::from(2)
        }
    }
}
