//! The hydrokit command line: `hydrokit run <scene|file.toml>`,
//! `hydrokit resume <checkpoint>`, `hydrokit list`, `hydrokit show <scene>`.
//!
//! It lives in the library so that the `hydrokit` binary (in
//! `hydrokit-cli`, which adds the HDF5 formats and MPI runs behind its
//! features) and the workspace's end-to-end tests run the same code:
//! [`main`] without them, [`main_with`] with a [`Distribution`].
//!
//! SIGINT (Ctrl-C) and SIGTERM stop a run after the step in progress: it
//! writes a checkpoint and a snapshot and exits with status 130. A second
//! signal exits at once.

use crate::checkpoint::CheckpointEvery;
use crate::run::{summary_text, RunError, RunOptions, RunReport};
use crate::scene::Scene;
use crate::scene::Source;
use clap::{Parser, Subcommand};
use std::path::Path;
use std::path::PathBuf;
use std::process::ExitCode;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;

/// The exit status of an interrupted run (128 + SIGINT, as shells report).
const INTERRUPTED: u8 = 130;

#[derive(Parser)]
#[command(
    name = "hydrokit",
    version,
    about = "Hydrodynamics with SPH and finite volumes: run a built-in scene or your own TOML"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Run a built-in scene or a scene file.
    Run {
        /// A built-in scene name (see `hydrokit list`) or a .toml file.
        scene: String,
        /// Output directory (default: out/<scene name>).
        #[arg(long)]
        out: Option<PathBuf>,
        /// Override a scene key, e.g. --set initial.resolution=800 (repeatable).
        #[arg(long = "set", value_name = "KEY=VALUE")]
        sets: Vec<String>,
        /// Stop after this many steps.
        #[arg(long)]
        max_steps: Option<u64>,
        /// Write DIR/checkpoint.hkc every this much simulation time (e.g.
        /// 0.05) or wall time (e.g. 5min).
        #[arg(long, value_name = "TIME|Nmin")]
        checkpoint_every: Option<CheckpointEvery>,
        /// No progress bar and no summary on stdout.
        #[arg(long, short)]
        quiet: bool,
    },
    /// Continue a run from its checkpoint file.
    Resume {
        /// The checkpoint (DIR/checkpoint.hkc).
        checkpoint: PathBuf,
        /// Output directory (default: the checkpoint's directory).
        #[arg(long)]
        out: Option<PathBuf>,
        /// Stop after this many steps in all.
        #[arg(long)]
        max_steps: Option<u64>,
        /// A new checkpoint schedule (default: the checkpoint's).
        #[arg(long, value_name = "TIME|Nmin")]
        checkpoint_every: Option<CheckpointEvery>,
        /// No progress bar and no summary on stdout.
        #[arg(long, short)]
        quiet: bool,
    },
    /// List the built-in scenes.
    List,
    /// Print a scene's TOML, to start your own from it.
    Show {
        /// A built-in scene name or a .toml file.
        scene: String,
    },
}

/// Runs spread over several processes, as `hydrokit-cli`'s `mpi` feature
/// provides them over MPI (`mpirun -np N hydrokit run SCENE`).
pub trait Distribution {
    /// The number of processes (ranks) in the run.
    fn ranks(&self) -> usize;
    /// Whether this process is one of the ranks that serve rank 0's run
    /// rather than running the command themselves.
    fn serves(&self) -> bool;
    /// Serves rank 0's run until it ends.
    fn serve(&self);
    /// Rank 0, after its command: lets the serving ranks go.
    fn release(&self);
    /// A scene's run on every rank.
    ///
    /// # Errors
    /// As [`crate::run::run`], with the rank named where one failed.
    fn run(&self, scene: &Scene, options: &RunOptions) -> Result<RunReport, RunError>;
    /// A checkpoint's resumed run on every rank.
    ///
    /// # Errors
    /// As [`crate::run::resume`].
    fn resume(&self, path: &Path, options: &RunOptions) -> Result<RunReport, RunError>;
}

/// Parses the process's arguments, runs the command, prints its output
/// (errors on stderr) and returns the exit status: 0, 1 on an error, 130
/// after an interrupt.
pub fn main() -> ExitCode {
    main_with(&|| None)
}

/// [`main`] with runs spread by the distribution `start` returns (called
/// once the arguments parse, so `--help` or a usage error ends the process
/// before any MPI start-up; the distribution lives until the command's
/// output is printed) when it has more than one rank: the serving ranks
/// serve and return, rank 0 runs the command.
pub fn main_with(start: &dyn Fn() -> Option<Box<dyn Distribution>>) -> ExitCode {
    let cli = Cli::parse();
    let started = start();
    let distribution = started.as_deref().filter(|d| d.ranks() > 1);
    let served = matches!(cli.command, Command::Run { .. } | Command::Resume { .. });
    if let Some(d) = distribution {
        if d.serves() {
            if served {
                // mpirun passes signals to every rank: rank 0 acts on them.
                let _ = interrupt_flag();
                d.serve();
            }
            return ExitCode::SUCCESS;
        }
    }
    let result = execute(cli.command, distribution);
    if let (Some(d), true) = (distribution, served) {
        d.release();
    }
    match result {
        Ok(text) => {
            print!("{text}");
            ExitCode::SUCCESS
        }
        Err(Failure::Interrupted(message)) => {
            eprintln!("{message}");
            ExitCode::from(INTERRUPTED)
        }
        Err(Failure::Other(message)) => {
            eprintln!("error: {message}");
            ExitCode::FAILURE
        }
    }
}

enum Failure {
    Interrupted(String),
    Other(String),
}

impl From<RunError> for Failure {
    fn from(e: RunError) -> Self {
        match e {
            RunError::Interrupted { .. } => Failure::Interrupted(e.to_string()),
            other => Failure::Other(other.to_string()),
        }
    }
}

fn other(e: impl std::fmt::Display) -> Failure {
    Failure::Other(e.to_string())
}

/// A flag set by SIGINT or SIGTERM; a second signal exits at once.
fn interrupt_flag() -> Result<Arc<AtomicBool>, Failure> {
    let flag = Arc::new(AtomicBool::new(false));
    let seen = flag.clone();
    ctrlc::set_handler(move || {
        if seen.swap(true, Ordering::SeqCst) {
            eprintln!("second interrupt: exiting without a checkpoint");
            std::process::exit(INTERRUPTED.into());
        }
        eprintln!("interrupt: stopping after this step to write a checkpoint");
    })
    .map_err(|e| Failure::Other(format!("cannot install the interrupt handler: {e}")))?;
    Ok(flag)
}

fn execute(command: Command, distribution: Option<&dyn Distribution>) -> Result<String, Failure> {
    match command {
        Command::List => Ok(crate::scene::list_text()),
        Command::Show { scene } => {
            let source = Source::resolve(&scene).map_err(other)?;
            // Validate, then print the text as written (comments kept).
            source.scene().map_err(other)?;
            Ok(source.text)
        }
        Command::Run {
            scene,
            out,
            sets,
            max_steps,
            checkpoint_every,
            quiet,
        } => {
            let source = Source::resolve(&scene)
                .and_then(|s| s.with_overrides(&sets))
                .map_err(other)?;
            let scene = source.scene().map_err(other)?;
            let out = out.unwrap_or_else(|| PathBuf::from("out").join(&scene.name));
            let options = RunOptions {
                out: Some(out.clone()),
                progress: !quiet,
                max_steps,
                checkpoint_every,
                interrupt: Some(interrupt_flag()?),
            };
            let report = match distribution {
                Some(d) => d.run(&scene, &options)?,
                None => crate::run::run(&scene, &options)?,
            };
            Ok(if quiet {
                String::new()
            } else {
                summary_text(&report.summary, Some(&out))
            })
        }
        Command::Resume {
            checkpoint,
            out,
            max_steps,
            checkpoint_every,
            quiet,
        } => {
            let options = RunOptions {
                out: out.clone(),
                progress: !quiet,
                max_steps,
                checkpoint_every,
                interrupt: Some(interrupt_flag()?),
            };
            let report = match distribution {
                Some(d) => d.resume(&checkpoint, &options)?,
                None => crate::run::resume(&checkpoint, &options)?,
            };
            let dir = out.unwrap_or_else(|| {
                checkpoint
                    .parent()
                    .filter(|p| !p.as_os_str().is_empty())
                    .map_or_else(|| PathBuf::from("."), |p| p.to_path_buf())
            });
            Ok(if quiet {
                String::new()
            } else {
                summary_text(&report.summary, Some(&dir))
            })
        }
    }
}
