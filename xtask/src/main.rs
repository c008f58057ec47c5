//! `cargo xtask verify [--quick] [--case NAME]...`: runs the verification
//! suite and prints one table row per figure; exits 1 if any figure fails.

#![forbid(unsafe_code)]

mod verify;

use std::process::ExitCode;

const USAGE: &str = "\
usage: cargo xtask verify [--quick] [--case NAME]... [--list]

  --quick       the reduced sweep that CI runs
  --case NAME   run only the cases whose name contains NAME (repeatable)
  --list        list the cases and exit";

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
