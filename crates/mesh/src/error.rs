//! The crate's error type.

use thiserror::Error;

/// Everything that can go wrong building or stepping a mesh solver.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum MeshError {
    /// A dimension other than 1, 2 or 3.
    #[error("invalid dimension D = {0}: must be 1, 2 or 3")]
    Dimension(usize),
    /// An axis without cells.
    #[error("invalid cells on axis {axis}: n = {n}, must be >= 1")]
    Cells {
        /// Axis.
        axis: usize,
        /// Requested cells.
        n: usize,
    },
    /// An axis whose extent is not finite and positive.
    #[error("invalid extent on axis {axis}: lo = {lo}, hi = {hi}; need finite hi > lo")]
    Extent {
        /// Axis.
        axis: usize,
        /// Lower edge.
        lo: f64,
        /// Upper edge.
        hi: f64,
    },
    /// More cells than [`crate::MAX_CELLS`].
    #[error("mesh of {cells} cells exceeds the limit of {max}")]
    TooManyCells {
        /// Requested cells.
        cells: usize,
        /// The limit.
        max: usize,
    },
    /// A ghost width outside 1..=8.
    #[error("invalid ghost width {0}: must be 1 to 8")]
    Ghosts(usize),
    /// The field has fewer ghost layers than the scheme's stencil needs.
    #[error("field has {got} ghost layers, the scheme {scheme} needs {needed}")]
    TooFewGhosts {
        /// Scheme name.
        scheme: &'static str,
        /// Ghost layers of the field.
        got: usize,
        /// Layers needed.
        needed: usize,
    },
    /// A field on a different mesh than the solver's.
    #[error("field mesh {got} differs from the solver's mesh {expected}")]
    MeshMismatch {
        /// The field's cells per axis.
        got: String,
        /// The solver's.
        expected: String,
    },
    /// A slice of the wrong length.
    #[error("{what} has length {got}, expected {expected}")]
    Length {
        /// Which slice.
        what: &'static str,
        /// Its length.
        got: usize,
        /// The length needed.
        expected: usize,
    },
    /// A non-finite value in an initial field.
    #[error("non-finite value {value} in cell {cell:?}")]
    NonFiniteValue {
        /// Cell multi-index.
        cell: Vec<usize>,
        /// The value.
        value: f64,
    },
    /// A parameter outside its domain (velocity, λ, CFL, dt, ...).
    #[error("invalid {name} = {value}: {reason}")]
    Parameter {
        /// Parameter.
        name: &'static str,
        /// Its value.
        value: f64,
        /// What it must be.
        reason: &'static str,
    },
    /// A Courant number above the scheme's stability limit, refused unless
    /// the caller asked for unstable steps explicitly.
    #[error(
        "CFL = {cfl} exceeds the stability limit {limit} of {scheme}; \
         call allow_unstable(true) to run it anyway (stability stress test)"
    )]
    UnstableCfl {
        /// Scheme name.
        scheme: &'static str,
        /// Requested Courant number.
        cfl: f64,
        /// The scheme's limit.
        limit: f64,
    },
    /// A step whose result is not finite or grew beyond the growth limit:
    /// the scheme is unstable at this timestep. The field keeps the state
    /// from before the step.
    #[error(
        "unstable at step {step}: cell {cell:?} has {quantity} = {value} \
         (limit {limit}); the field keeps the state before this step"
    )]
    Unstable {
        /// Index of the failing step (0 = first step taken by the solver).
        step: u64,
        /// Cell multi-index.
        cell: Vec<usize>,
        /// Which quantity.
        quantity: &'static str,
        /// Its value.
        value: f64,
        /// The bound it broke (∞ for a non-finite value).
        limit: f64,
    },
    /// An initial state with a non-positive density or pressure, or a
    /// non-finite value.
    #[error("invalid initial {quantity} = {value} in cell {cell:?}: density and pressure must be finite and > 0, velocity finite")]
    InitialState {
        /// Cell multi-index.
        cell: Vec<usize>,
        /// Which quantity.
        quantity: &'static str,
        /// Its value.
        value: f64,
    },
    /// A step of the Euler solver produced a non-positive density or
    /// pressure (or a non-finite value). The state keeps its values from
    /// before the step.
    #[error(
        "non-physical {quantity} = {value} in cell {cell:?} at step {step}; \
         the state keeps the step's start (switch on the positivity fallback \
         or lower the CFL number)"
    )]
    Positivity {
        /// Index of the failing step.
        step: u64,
        /// Cell multi-index.
        cell: Vec<usize>,
        /// Which quantity.
        quantity: &'static str,
        /// Its value.
        value: f64,
    },
    /// The Riemann solver failed at a face (the exact solver's iteration
    /// did not converge).
    #[error("Riemann solver failed at step {step} on the upper face of cell {cell:?} along axis {axis}: {message}")]
    Riemann {
        /// Index of the failing step.
        step: u64,
        /// Cell multi-index (the cell below the face).
        cell: Vec<usize>,
        /// Axis of the face.
        axis: usize,
        /// The solver's message.
        message: String,
    },
    /// The implicit solve failed.
    #[error("implicit step: {0}")]
    Implicit(#[from] hydrokit_time::ImplicitError),
    /// A time-integration error that is not an instability.
    #[error("time integration: {0}")]
    Time(String),
    /// A mesh that cannot be cut into the blocks asked for.
    #[error("block decomposition: {0}")]
    Decomposition(String),
    /// The exchange between blocks failed, or a block does not fit its
    /// solver.
    #[error("block exchange: {0}")]
    Halo(String),
    /// Another block's step failed; this block's state is unchanged (the
    /// failing block's error names the cell).
    #[error("step {step} failed on another block; this block's state is unchanged")]
    Remote {
        /// Index of the failing step.
        step: u64,
    },
}
