//! The interface every assembled pipeline offers the run driver.

use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use thiserror::Error;

/// A run that cannot go on. Instabilities name the step, the particle or
/// cell and the quantity.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum SimError {
    /// A non-finite or non-physical value after a step; the pipeline
    /// keeps the state from before it.
    #[error("unstable at step {step} (t = {time}): {element} {index} has {quantity} = {value}")]
    Unstable {
        /// The failing step.
        step: u64,
        /// Time at its start.
        time: f64,
        /// `particle` or `cell`.
        element: &'static str,
        /// Its index (cells: flat, x fastest).
        index: usize,
        /// The quantity.
        quantity: &'static str,
        /// Its value.
        value: f64,
    },
    /// An error from one of the physics crates.
    #[error("step {step} (t = {time}): {message}")]
    Physics {
        /// The failing step.
        step: u64,
        /// Time at its start.
        time: f64,
        /// The crate's message.
        message: String,
    },
    /// The scene asks for something the pipeline cannot build.
    #[error("cannot build the pipeline: {0}")]
    Build(String),
    /// An error another rank of a distributed run met (its message; the
    /// run stopped on every rank).
    #[error("rank {rank}: {message}")]
    Rank {
        /// The rank that met it.
        rank: usize,
        /// Its message.
        message: String,
    },
    /// This rank of a distributed run stopped because another rank failed
    /// in the same collective step (that rank reports the error).
    #[error("stopped with the other ranks: {0}")]
    Elsewhere(String),
    /// The next stable timestep is below the floor (`numerics.dt_min`, by
    /// default 1e-12 of the end time) or too small to advance the time at
    /// all; names the particle or cell whose criterion forces it.
    #[error("timestep collapse at step {step} (t = {time}): dt = {dt:e} is below the floor {floor:e}, forced by {element} {index}")]
    TimestepCollapse {
        /// The step about to be taken.
        step: u64,
        /// Time at its start.
        time: f64,
        /// The timestep offered.
        dt: f64,
        /// The floor it fell below.
        floor: f64,
        /// `particle` or `cell`.
        element: &'static str,
        /// The particle or cell (cells: flat, x fastest) with the smallest
        /// criterion.
        index: usize,
    },
}

/// Mass, momentum and energy of the whole system.
#[derive(Debug, Clone, PartialEq)]
pub struct Conserved {
    /// Total mass.
    pub mass: f64,
    /// Total momentum per axis.
    pub momentum: Vec<f64>,
    /// Total energy (kinetic + thermal).
    pub energy: f64,
}

/// A curve for plots: x and y values.
#[derive(Debug, Clone, PartialEq)]
pub struct Series {
    /// Abscissae.
    pub x: Vec<f64>,
    /// Ordinates.
    pub y: Vec<f64>,
}

/// One quantity of the final state against its exact solution, for the
/// summary and the plot.
#[derive(Debug, Clone, PartialEq)]
pub struct Comparison {
    /// Quantity name (`rho`, `v`, `p`, `u`, `v_phi`).
    pub quantity: String,
    /// Axis label of the abscissa (`x` or `r`).
    pub abscissa: String,
    /// The numerical values.
    pub numerical: Series,
    /// The exact solution on a fine abscissa.
    pub exact: Series,
    /// Volume-weighted L1 error of the numerical values against the exact
    /// solution, over the region where the comparison is valid.
    pub l1: f64,
}

/// Where a pipeline's particles or cells live, for the snapshot formats
/// that record the domain (HDF5, VTK) and for reading them back.
#[derive(Debug, Clone, PartialEq)]
pub enum Geometry {
    /// Particles. Each axis is periodic on `[lo, hi)` (`Some`) or open.
    Particles {
        /// Per axis, the periodic bounds or `None` for an open axis.
        axes: Vec<Option<(f64, f64)>>,
        /// SWIFT's smoothing length per hydrokit `h`: SWIFT (and
        /// swiftsimio, yt) use h = 2σ with σ² = ∫ r² W dV / d, the
        /// kernel's variance (Dehnen & Aly 2012, §2.1), so the factor is
        /// 2 (SECOND_MOMENT/d)^½ of the run's kernel.
        swift_h_per_h: f64,
    },
    /// A uniform mesh; cell values are flat, x fastest.
    Mesh {
        /// Cells per axis.
        cells: Vec<usize>,
        /// The domain's lower corner.
        lower: Vec<f64>,
        /// The domain's upper corner.
        upper: Vec<f64>,
        /// Per axis, whether the boundary is periodic.
        periodic: Vec<bool>,
    },
}

/// A saved state that does not fit the pipeline it is restored into.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum StateError {
    /// A value the pipeline needs is not in the state.
    #[error("the saved state has no {kind} {key:?}")]
    Missing {
        /// `counter`, `scalar` or `array`.
        kind: &'static str,
        /// Its name.
        key: String,
    },
    /// An array of the wrong length.
    #[error("the saved array {key:?} has {found} values, the pipeline needs {expected}")]
    Length {
        /// Its name.
        key: String,
        /// The length needed.
        expected: usize,
        /// The length saved.
        found: usize,
    },
    /// A value the pipeline refuses (non-finite, out of range, another
    /// kind of pipeline).
    #[error("the saved {key:?} does not fit: {reason}")]
    Invalid {
        /// Its name.
        key: String,
        /// Why.
        reason: String,
    },
}

/// A pipeline's state as plain data, for checkpoints: named counters,
/// scalars and `f64` arrays (vectors flattened, components fastest). With
/// the scene it came from it is everything the pipeline needs to continue
/// bit for bit ([`Simulation::save_state`], [`Simulation::restore_state`]).
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct SimState {
    /// Counters (steps, stage calls).
    pub counters: BTreeMap<String, u64>,
    /// Scalars (the time).
    pub scalars: BTreeMap<String, f64>,
    /// Arrays (particle fields, cell storage).
    pub arrays: BTreeMap<String, Vec<f64>>,
}

impl SimState {
    /// Records a counter.
    pub fn put_counter(&mut self, key: &str, value: u64) {
        self.counters.insert(key.to_string(), value);
    }
    /// Records a scalar.
    pub fn put_scalar(&mut self, key: &str, value: f64) {
        self.scalars.insert(key.to_string(), value);
    }
    /// Records an array.
    pub fn put_array(&mut self, key: &str, values: Vec<f64>) {
        self.arrays.insert(key.to_string(), values);
    }
    /// A counter.
    pub fn counter(&self, key: &str) -> Result<u64, StateError> {
        self.counters
            .get(key)
            .copied()
            .ok_or_else(|| StateError::Missing {
                kind: "counter",
                key: key.to_string(),
            })
    }
    /// A scalar.
    pub fn scalar(&self, key: &str) -> Result<f64, StateError> {
        self.scalars
            .get(key)
            .copied()
            .ok_or_else(|| StateError::Missing {
                kind: "scalar",
                key: key.to_string(),
            })
    }
    /// An array of exactly `len` values.
    pub fn array(&self, key: &str, len: usize) -> Result<&[f64], StateError> {
        let a = self.arrays.get(key).ok_or_else(|| StateError::Missing {
            kind: "array",
            key: key.to_string(),
        })?;
        if a.len() != len {
            return Err(StateError::Length {
                key: key.to_string(),
                expected: len,
                found: a.len(),
            });
        }
        Ok(a)
    }
    /// An array of exactly `len` values, if recorded.
    pub fn optional_array(&self, key: &str, len: usize) -> Result<Option<&[f64]>, StateError> {
        if self.arrays.contains_key(key) {
            self.array(key, len).map(Some)
        } else {
            Ok(None)
        }
    }
    /// A time: a scalar that must be finite and ≥ 0.
    pub fn time(&self, key: &str) -> Result<f64, StateError> {
        let t = self.scalar(key)?;
        if t.is_finite() && t >= 0.0 {
            Ok(t)
        } else {
            Err(StateError::Invalid {
                key: key.to_string(),
                reason: format!("{t} is not a time (finite, >= 0)"),
            })
        }
    }
}

/// An assembled pipeline, stepped by the run driver.
pub trait Simulation {
    /// `sph` or `mesh`.
    fn method(&self) -> &'static str;
    /// Dimension.
    fn dimension(&self) -> usize;
    /// Particles or cells.
    fn elements(&self) -> usize;
    /// Current time.
    fn time(&self) -> f64;
    /// Steps taken.
    fn steps(&self) -> u64;
    /// The next stable timestep.
    fn dt(&mut self) -> Result<f64, SimError>;
    /// Advances by `dt`; on error the state is the last good one.
    fn step(&mut self, dt: f64) -> Result<(), SimError>;
    /// The snapshot columns (DESIGN.md: x, y, z, rho, vx, vy, vz, p, u,
    /// and for SPH m, h).
    fn columns(&self) -> Vec<(String, Vec<f64>)>;
    /// The domain: the box of the particles or the mesh of the cells.
    fn geometry(&self) -> Geometry;
    /// Conserved totals.
    fn conserved(&self) -> Conserved;
    /// Each stage of the pipeline with how often it ran.
    fn stages(&self) -> Vec<(String, u64)>;
    /// Comparisons with the exact solution, where one exists.
    fn compare(&self) -> Vec<Comparison>;
    /// The particle or cell whose timestep criterion is the smallest (for
    /// the message of a timestep collapse): (`particle` or `cell`, index).
    fn dt_limiter(&self) -> (&'static str, usize);
    /// Everything that evolves from step to step (checkpoints).
    fn save_state(&self) -> SimState;
    /// Overwrites the evolving state with a [`Simulation::save_state`] of
    /// a pipeline built from the same scene; the pipeline then continues
    /// bit for bit as the saved one would have. On error the pipeline may
    /// be partly overwritten and must be dropped.
    fn restore_state(&mut self, state: &SimState) -> Result<(), StateError>;
}
