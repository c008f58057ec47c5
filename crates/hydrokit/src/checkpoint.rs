//! Checkpoints: complete, versioned restart files.
//!
//! A checkpoint holds the scene (as TOML), the pipeline's evolving state
//! ([`SimState`]: every particle or cell array, the integrator's and the
//! neighbour grid's state, the step counter and the time) and the run
//! driver's state (the next snapshot index, the snapshots written so far,
//! the initial conserved totals, the wall time spent), so that
//! [`crate::run::resume`] continues a run to the same final state, bit for
//! bit, as if it had never stopped.
//!
//! # File layout (format version 2)
//!
//! Version 2 (issue 21): SPH states keep their particles in the neighbour
//! grid's cell order with each particle's scene number in `ids`; a
//! version-1 file (scene order, no ids) is refused by its version.
//!
//! | bytes   | content                                                   |
//! |---------|-----------------------------------------------------------|
//! | 0..8    | magic `HKCHKPT\n`                                         |
//! | 8..12   | format version, u32 little-endian                         |
//! | 12..20  | payload length in bytes, u64 little-endian                |
//! | 20..24  | CRC-32 (IEEE) of bytes 8..20 followed by the payload      |
//! | 24..    | payload: a [`Checkpoint`] encoded with postcard            |
//!
//! postcard writes every `f64` as its 8 little-endian bytes, so values come
//! back with the same bits. A file is written to a temporary file in the
//! same directory, `fsync`ed, renamed over the target and the directory
//! `fsync`ed: a checkpoint on disk is the old one or the new one, never a
//! mixture. A reader checks the magic, the version, the length and the
//! checksum before decoding anything, so a truncated or corrupted file is
//! refused with a [`CheckpointError`] and never half-read.

use crate::scene::SceneError;
use crate::sim::{SimError, SimState, StateError};
use serde::{Deserialize, Serialize};
use std::fs;
use std::io::Write;
use std::path::{Path, PathBuf};
use std::str::FromStr;
use thiserror::Error;

/// The file name of the checkpoint in a run's output directory.
pub const CHECKPOINT_FILE: &str = "checkpoint.hkc";
/// The first 8 bytes of every checkpoint.
pub const MAGIC: [u8; 8] = *b"HKCHKPT\n";
/// The format version this build writes and reads.
pub const FORMAT_VERSION: u32 = 2;
/// Bytes before the payload.
pub const HEADER_LEN: usize = 24;

/// A checkpoint that cannot be written, read or used.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum CheckpointError {
    /// A file-system operation failed.
    #[error("cannot {action} checkpoint `{}`: {message}", path.display())]
    Io {
        /// What was being done.
        action: &'static str,
        /// The file.
        path: PathBuf,
        /// The system's message.
        message: String,
    },
    /// The file does not start with the checkpoint magic.
    #[error("`{}` is not a hydrokit checkpoint (it does not start with the HKCHKPT header)", path.display())]
    NotACheckpoint {
        /// The file.
        path: PathBuf,
    },
    /// A format version this build cannot read.
    #[error("checkpoint `{}` has format version {found}; this hydrokit reads version {supported}", path.display())]
    Version {
        /// The file.
        path: PathBuf,
        /// The version in the file.
        found: u32,
        /// The version read here.
        supported: u32,
    },
    /// The file is shorter or longer than its header says.
    #[error("checkpoint `{}` is truncated or has trailing bytes: {expected} bytes expected, {found} found", path.display())]
    Truncated {
        /// The file.
        path: PathBuf,
        /// The size the header promises (or the header's own size).
        expected: u64,
        /// The size found.
        found: u64,
    },
    /// The contents do not match the stored checksum.
    #[error("checkpoint `{}` is corrupted: the CRC-32 of its contents is {computed:08x}, the header says {stored:08x}", path.display())]
    Checksum {
        /// The file.
        path: PathBuf,
        /// The checksum in the header.
        stored: u32,
        /// The checksum of the contents.
        computed: u32,
    },
    /// The checksum matches but the payload does not decode (a file
    /// written by a build with another layout under the same version).
    #[error("checkpoint `{}` cannot be decoded: {message}", path.display())]
    Decode {
        /// The file.
        path: PathBuf,
        /// The decoder's message.
        message: String,
    },
    /// The checkpoint could not be encoded.
    #[error("cannot encode the checkpoint: {message}")]
    Encode {
        /// The encoder's message.
        message: String,
    },
    /// The scene stored in the checkpoint is invalid.
    #[error("checkpoint `{}`: {source}", path.display())]
    Scene {
        /// The file.
        path: PathBuf,
        /// What is wrong with the scene.
        source: Box<SceneError>,
    },
    /// The pipeline cannot be rebuilt from the stored scene.
    #[error("checkpoint `{}`: {source}", path.display())]
    Build {
        /// The file.
        path: PathBuf,
        /// The pipeline's error.
        source: Box<SimError>,
    },
    /// The stored state does not fit the pipeline the scene builds.
    #[error("checkpoint `{}` does not fit its scene: {source}", path.display())]
    State {
        /// The file.
        path: PathBuf,
        /// What does not fit.
        source: Box<StateError>,
    },
}

/// When a run writes checkpoints.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub enum CheckpointEvery {
    /// Whenever the simulation time passes a multiple of this interval.
    SimTime(f64),
    /// Whenever this many minutes of wall time have passed since the last.
    WallMinutes(f64),
}

/// A `--checkpoint-every` value that cannot be read.
#[derive(Debug, Clone, PartialEq, Error)]
#[error("invalid --checkpoint-every {value:?}: {reason}")]
pub struct ScheduleError {
    /// The value given.
    pub value: String,
    /// What it must be.
    pub reason: String,
}

impl FromStr for CheckpointEvery {
    type Err = ScheduleError;

    /// `0.05` is an interval of simulation time; `5min` (or `5m`) is
    /// minutes of wall time. Both must be finite and > 0.
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        let t = s.trim();
        let bad = |reason: &str| ScheduleError {
            value: s.to_string(),
            reason: reason.to_string(),
        };
        let (number, wall) = match t.strip_suffix("min").or_else(|| t.strip_suffix('m')) {
            Some(n) => (n.trim(), true),
            None => (t, false),
        };
        let v: f64 = number.parse().map_err(|_| {
            bad("expected a simulation time such as 0.05 or wall minutes such as 5min")
        })?;
        if !(v.is_finite() && v > 0.0) {
            return Err(bad("the interval must be finite and > 0"));
        }
        Ok(if wall {
            CheckpointEvery::WallMinutes(v)
        } else {
            CheckpointEvery::SimTime(v)
        })
    }
}

/// The run driver's state at a checkpoint.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct DriverState {
    /// Index of the next regular snapshot in the output schedule.
    pub next_output: u64,
    /// Snapshots written so far (the `snapshot-output` stage count).
    pub outputs: u64,
    /// The snapshots written so far, for the summary: (index, time, file
    /// name). (Not [`crate::output::SnapshotRecord`] itself, whose JSON reader takes
    /// `null` for NaN, which a binary format cannot mirror.)
    pub snapshots: Vec<(u64, f64, String)>,
    /// Total mass at the start of the run.
    pub initial_mass: f64,
    /// Total momentum per axis at the start of the run.
    pub initial_momentum: Vec<f64>,
    /// Total energy at the start of the run.
    pub initial_energy: f64,
    /// Wall time spent so far, in seconds.
    pub wall_seconds: f64,
    /// The checkpoint schedule, kept by a resumed run unless overridden.
    pub checkpoint_every: Option<CheckpointEvery>,
    /// Checkpoints written so far, this one included.
    pub checkpoints: u64,
}

/// Everything a restart needs.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Checkpoint {
    /// The hydrokit version that wrote it.
    pub hydrokit: String,
    /// The scene, as TOML.
    pub scene: String,
    /// The pipeline's state.
    pub sim: SimState,
    /// The driver's state.
    pub driver: DriverState,
}

/// The checksummed bytes of a checkpoint file.
pub fn encode(checkpoint: &Checkpoint) -> Result<Vec<u8>, CheckpointError> {
    let payload = postcard::to_stdvec(checkpoint).map_err(|e| CheckpointError::Encode {
        message: e.to_string(),
    })?;
    let mut bytes = Vec::with_capacity(HEADER_LEN + payload.len());
    bytes.extend_from_slice(&MAGIC);
    bytes.extend_from_slice(&FORMAT_VERSION.to_le_bytes());
    bytes.extend_from_slice(&(payload.len() as u64).to_le_bytes());
    let crc = checksum(&bytes[8..20], &payload);
    bytes.extend_from_slice(&crc.to_le_bytes());
    bytes.extend_from_slice(&payload);
    Ok(bytes)
}

fn checksum(header: &[u8], payload: &[u8]) -> u32 {
    let mut h = crc32fast::Hasher::new();
    h.update(header);
    h.update(payload);
    h.finalize()
}

/// Decodes the bytes of a checkpoint file (`path` names it in errors):
/// magic, version, length and checksum are checked, in that order, before
/// the payload is decoded.
pub fn decode(bytes: &[u8], path: &Path) -> Result<Checkpoint, CheckpointError> {
    let path = path.to_path_buf();
    let found = bytes.len() as u64;
    if bytes.len() < MAGIC.len() {
        return Err(if MAGIC.starts_with(bytes) {
            CheckpointError::Truncated {
                path,
                expected: HEADER_LEN as u64,
                found,
            }
        } else {
            CheckpointError::NotACheckpoint { path }
        });
    }
    if bytes[..8] != MAGIC {
        return Err(CheckpointError::NotACheckpoint { path });
    }
    if bytes.len() < HEADER_LEN {
        return Err(CheckpointError::Truncated {
            path,
            expected: HEADER_LEN as u64,
            found,
        });
    }
    let version = u32::from_le_bytes([bytes[8], bytes[9], bytes[10], bytes[11]]);
    if version != FORMAT_VERSION {
        return Err(CheckpointError::Version {
            path,
            found: version,
            supported: FORMAT_VERSION,
        });
    }
    let mut len = [0u8; 8];
    len.copy_from_slice(&bytes[12..20]);
    let len = u64::from_le_bytes(len);
    let stored = u32::from_le_bytes([bytes[20], bytes[21], bytes[22], bytes[23]]);
    let expected = (HEADER_LEN as u64).saturating_add(len);
    if expected != found {
        return Err(CheckpointError::Truncated {
            path,
            expected,
            found,
        });
    }
    let payload = &bytes[HEADER_LEN..];
    let computed = checksum(&bytes[8..20], payload);
    if computed != stored {
        return Err(CheckpointError::Checksum {
            path,
            stored,
            computed,
        });
    }
    postcard::from_bytes(payload).map_err(|e| CheckpointError::Decode {
        path,
        message: e.to_string(),
    })
}

/// Writes `checkpoint` to `path` durably and atomically (temporary file
/// in the same directory, `fsync`, rename, `fsync` of the directory);
/// returns the file's size in bytes. The directory must exist.
pub fn write(path: &Path, checkpoint: &Checkpoint) -> Result<u64, CheckpointError> {
    let bytes = encode(checkpoint)?;
    let io = |action: &'static str, p: &Path, e: std::io::Error| CheckpointError::Io {
        action,
        path: p.to_path_buf(),
        message: e.to_string(),
    };
    let tmp = crate::output::temporary_path(path);
    let result = (|| {
        let mut file = fs::File::create_new(&tmp).map_err(|e| io("create", &tmp, e))?;
        file.write_all(&bytes).map_err(|e| io("write", &tmp, e))?;
        file.sync_all().map_err(|e| io("sync", &tmp, e))?;
        drop(file);
        fs::rename(&tmp, path).map_err(|e| io("rename into", path, e))?;
        // The rename itself is durable once the directory is synced
        // (unix; elsewhere a directory cannot be opened as a file).
        #[cfg(unix)]
        if let Some(dir) = path.parent() {
            let dir = if dir.as_os_str().is_empty() {
                Path::new(".")
            } else {
                dir
            };
            fs::File::open(dir)
                .and_then(|d| d.sync_all())
                .map_err(|e| io("sync the directory of", path, e))?;
        }
        Ok(())
    })();
    if result.is_err() {
        let _ = fs::remove_file(&tmp);
    }
    result.map(|()| bytes.len() as u64)
}

/// Reads and checks a checkpoint file.
pub fn read(path: &Path) -> Result<Checkpoint, CheckpointError> {
    let bytes = fs::read(path).map_err(|e| CheckpointError::Io {
        action: "read",
        path: path.to_path_buf(),
        message: e.to_string(),
    })?;
    decode(&bytes, path)
}
