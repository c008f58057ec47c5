//! The run summary, `DIR/summary.json`.
//!
//! JSON has no NaN or infinity. A non-finite `f64` anywhere in a [`Summary`]
//! (a run that blew up, a zero wall time) is written as `null` rather than
//! refused, so that a failed run still leaves its summary; reading it back
//! with [`read_summary`] turns `null` into NaN (the sign of an infinity is
//! lost).

use std::fs;
use std::path::{Path, PathBuf};

use serde::{Deserialize, Deserializer, Serialize};

use super::{ensure_dir, write_atomic, OutputError};

/// Reads an `f64` that may have been written as `null` (a non-finite value):
/// `null` becomes NaN.
fn f64_or_nan<'de, D: Deserializer<'de>>(d: D) -> Result<f64, D::Error> {
    Ok(Option::<f64>::deserialize(d)?.unwrap_or(f64::NAN))
}

/// How a conserved quantity changed over a run.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Drift {
    /// The value at the start.
    #[serde(deserialize_with = "f64_or_nan")]
    pub initial: f64,
    /// The value at the end (`"final"` in JSON).
    #[serde(rename = "final", deserialize_with = "f64_or_nan")]
    pub final_: f64,
    /// `(final - initial) / scale`; see [`Drift::new`] and
    /// [`Drift::with_scale`] for the scale.
    #[serde(deserialize_with = "f64_or_nan")]
    pub relative_change: f64,
}

impl Drift {
    /// The drift from `initial` to `final_`, relative to `|initial|`.
    ///
    /// When `initial` is zero (the total momentum of a symmetric problem, say)
    /// a relative change is meaningless: `relative_change` is then the
    /// absolute change `final_ - initial`, that is the scale is 1 in the
    /// run's units. Use [`Drift::with_scale`] to give a physical scale
    /// instead.
    pub fn new(initial: f64, final_: f64) -> Self {
        Self::with_scale(initial, final_, 0.0)
    }

    /// The drift from `initial` to `final_`, relative to
    /// `max(|initial|, |scale|)`, or to 1 where both are zero (or `scale` is
    /// not finite and `initial` is zero).
    ///
    /// For momentum the natural scale is `Σ m |v|` at the start, which
    /// measures how much momentum is in motion even where the total is zero.
    pub fn with_scale(initial: f64, final_: f64, scale: f64) -> Self {
        let scale = if scale.is_finite() { scale.abs() } else { 0.0 };
        let denominator = initial.abs().max(scale);
        let denominator = if denominator > 0.0 { denominator } else { 1.0 };
        Drift {
            initial,
            final_,
            relative_change: (final_ - initial) / denominator,
        }
    }
}

/// The conservation figures of a run.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Conservation {
    /// Total mass.
    pub mass: Drift,
    /// Total momentum, one entry per axis (x, then y, then z).
    pub momentum: Vec<Drift>,
    /// Total energy (kinetic plus internal).
    pub energy: Drift,
}

/// How often a pipeline stage ran.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct StageCount {
    /// The stage's name.
    pub name: String,
    /// How many times it ran.
    pub calls: u64,
}

/// An error norm against an exact solution.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ErrorNorm {
    /// The quantity compared (`"rho"`, `"vx"`, `"p"`, ...).
    pub quantity: String,
    /// The L1 norm of the difference (mean absolute error over particles or
    /// cells, volume-weighted where the caller chooses so).
    #[serde(deserialize_with = "f64_or_nan")]
    pub l1: f64,
}

/// One snapshot written during a run.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SnapshotRecord {
    /// The snapshot's index (the `NNNN` in its name).
    pub index: usize,
    /// The simulation time it shows.
    #[serde(deserialize_with = "f64_or_nan")]
    pub time: f64,
    /// Its file name, relative to the output directory: the file of the
    /// scene's first format.
    pub file: String,
    /// Every file of the snapshot, one per format (an HDF5 mesh snapshot
    /// adds its XDMF file), relative to the output directory.
    #[serde(default)]
    pub files: Vec<String>,
}

/// Why a run stopped.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum StopReason {
    /// It reached the scene's end time.
    EndTime,
    /// It took its step limit (`numerics.max_steps` or `--max-steps`)
    /// before the end time.
    MaxSteps,
    /// SIGINT, SIGTERM or the caller's flag stopped it after a step.
    Interrupted,
    /// It went unstable or failed; the message says how.
    Error,
}

/// When and why a run stopped, and the snapshot of its last state.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Stop {
    /// Why.
    pub reason: StopReason,
    /// Steps taken.
    pub step: u64,
    /// The simulation time reached (the last good state's, after an error).
    #[serde(deserialize_with = "f64_or_nan")]
    pub time: f64,
    /// The error or interrupt message, if any.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub message: Option<String>,
    /// The files of the last state's snapshot, when the stop wrote one
    /// apart from the regular schedule (relative to the output directory).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub snapshot: Vec<String>,
}

/// What a run did: `DIR/summary.json`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Summary {
    /// The scene's name.
    pub scene: String,
    /// `"sph"` or `"mesh"`.
    pub method: String,
    /// 1, 2 or 3.
    pub dimension: usize,
    /// The number of particles (SPH runs), else `null`.
    pub particles: Option<usize>,
    /// The number of cells (mesh runs), else `null`.
    pub cells: Option<usize>,
    /// Time steps taken.
    pub steps: u64,
    /// The simulation time reached.
    #[serde(deserialize_with = "f64_or_nan")]
    pub final_time: f64,
    /// Wall-clock time of the run, in seconds.
    #[serde(deserialize_with = "f64_or_nan")]
    pub wall_seconds: f64,
    /// Particle or cell updates per wall-clock second:
    /// `(particles or cells) × steps / wall_seconds`.
    #[serde(deserialize_with = "f64_or_nan")]
    pub updates_per_second: f64,
    /// Mass, momentum and energy at the start and the end.
    pub conservation: Conservation,
    /// How often each pipeline stage ran.
    pub stages: Vec<StageCount>,
    /// L1 errors against the exact solution, where the scene has one (empty
    /// otherwise).
    pub errors: Vec<ErrorNorm>,
    /// The snapshots written.
    pub snapshots: Vec<SnapshotRecord>,
    /// Why and when the run stopped (absent in summaries written before
    /// hydrokit recorded it).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub stop: Option<Stop>,
}

/// The file name of the summary in an output directory.
pub const SUMMARY_FILE: &str = "summary.json";

/// Writes `DIR/summary.json` (creating `DIR`), pretty-printed, atomically,
/// and returns its path. Non-finite numbers are written as `null` (see the
/// module notes).
///
/// # Errors
/// [`OutputError::Io`] naming the directory or file when the file system
/// refuses; [`OutputError::Json`] if encoding fails.
pub fn write_summary(dir: &Path, summary: &Summary) -> Result<PathBuf, OutputError> {
    let path = dir.join(SUMMARY_FILE);
    let mut text = serde_json::to_string_pretty(summary).map_err(|source| OutputError::Json {
        action: "encode",
        path: path.clone(),
        source,
    })?;
    text.push('\n');
    ensure_dir(dir)?;
    write_atomic(&path, |w| w.write_all(text.as_bytes()))?;
    Ok(path)
}

/// Reads a summary written by [`write_summary`]; `null` numbers become NaN.
///
/// # Errors
/// [`OutputError::Io`] if the file cannot be read, [`OutputError::Json`] if
/// it is not a summary.
pub fn read_summary(path: &Path) -> Result<Summary, OutputError> {
    let text = fs::read_to_string(path).map_err(|e| OutputError::io("read", path, e))?;
    serde_json::from_str(&text).map_err(|source| OutputError::Json {
        action: "decode",
        path: path.to_path_buf(),
        source,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn drift_relative_and_absolute() {
        let d = Drift::new(2.0, 2.5);
        assert_eq!(d.relative_change, 0.25);
        let d = Drift::new(-2.0, -2.5);
        assert_eq!(d.relative_change, -0.25);
        // zero initial: absolute change
        let d = Drift::new(0.0, 1e-12);
        assert_eq!(d.relative_change, 1e-12);
        // zero initial with a scale
        let d = Drift::with_scale(0.0, 1e-12, 4.0);
        assert_eq!(d.relative_change, 2.5e-13);
        // the scale never inflates a change relative to a larger initial
        let d = Drift::with_scale(10.0, 11.0, 1.0);
        assert_eq!(d.relative_change, 0.1);
        let d = Drift::with_scale(0.0, 3.0, f64::NAN);
        assert_eq!(d.relative_change, 3.0);
    }
}
