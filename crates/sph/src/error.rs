//! The crate's error type.

use hydrokit_grid::GridError;
use thiserror::Error;

/// What can go wrong in the SPH core.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum SphError {
    /// A particle field with a value outside its domain.
    #[error("particle {particle}: {field} = {value} ({reason})")]
    InvalidField {
        /// Index of the particle.
        particle: usize,
        /// The field: `x`, `v`, `m`, `h`, `u`, `A`.
        field: &'static str,
        /// The offending value.
        value: f64,
        /// What the value must be.
        reason: &'static str,
    },
    /// A parameter (γ, c_s, η, a tolerance) outside its domain.
    #[error("invalid {name} = {value}: {reason}")]
    InvalidParameter {
        /// The parameter.
        name: &'static str,
        /// Its value.
        value: f64,
        /// What it must be.
        reason: &'static str,
    },
    /// Particle arrays of different lengths.
    #[error("field {field} has {got} entries, expected {expected}")]
    LengthMismatch {
        /// The field.
        field: &'static str,
        /// Its length.
        got: usize,
        /// The number of particles.
        expected: usize,
    },
    /// The h–ρ iteration of a particle did not converge.
    #[error(
        "particle {particle}: smoothing length did not converge in {iterations} iterations (h = {h}, rho = {rho}, relative residual {residual:e})"
    )]
    NotConverged {
        /// Index of the particle.
        particle: usize,
        /// Last smoothing length.
        h: f64,
        /// Density at that h.
        rho: f64,
        /// |h − η (m/ρ)^(1/d)| / h at the last iterate.
        residual: f64,
        /// Iterations spent.
        iterations: usize,
    },
    /// An entry of an `active` list (block timesteps) that is not a
    /// particle index.
    #[error(
        "active[{position}] = {index} is not a particle index (there are {particles} particles)"
    )]
    ActiveIndex {
        /// Where in the list.
        position: usize,
        /// The offending index.
        index: usize,
        /// The number of particles.
        particles: usize,
    },
    /// The neighbour grid refused the input.
    #[error("neighbour grid: {0}")]
    Grid(#[from] GridError),
    /// One rank of a distributed run would search an own particle's
    /// neighbours beyond the halo it holds ([`crate::Held::covered`]).
    #[error(
        "particle {particle}: search radius {radius} reaches beyond the halo this rank holds ({covered}): widen the halo"
    )]
    HaloTooNarrow {
        /// Index of the particle.
        particle: usize,
        /// The radius searched.
        radius: f64,
        /// The radius within which the rank holds every particle.
        covered: f64,
    },
    /// The link between the ranks of a distributed run failed, or another
    /// rank failed in the same pass (that rank reports its own error).
    #[error("distributed run: {0}")]
    Ranks(String),
}

impl SphError {
    /// The same error with its particle index passed through `number`,
    /// as [`GridError::renumbered`] (for a pipeline that keeps particles
    /// in the grid's cell order and names them by their scene number).
    pub fn renumbered(self, number: impl Fn(usize) -> usize) -> Self {
        match self {
            Self::InvalidField {
                particle,
                field,
                value,
                reason,
            } => Self::InvalidField {
                particle: number(particle),
                field,
                value,
                reason,
            },
            Self::NotConverged {
                particle,
                h,
                rho,
                residual,
                iterations,
            } => Self::NotConverged {
                particle: number(particle),
                h,
                rho,
                residual,
                iterations,
            },
            Self::Grid(g) => Self::Grid(g.renumbered(number)),
            Self::HaloTooNarrow {
                particle,
                radius,
                covered,
            } => Self::HaloTooNarrow {
                particle: number(particle),
                radius,
                covered,
            },
            other => other,
        }
    }
}

/// Checks that every entry of `active` is below `n`.
/// Whether an active set is every particle in order (`None` is too): the
/// passes then run their full form, bit for bit.
pub(crate) fn every_particle(active: Option<&[usize]>, n: usize) -> bool {
    active.is_none_or(|a| a.len() == n && a.iter().enumerate().all(|(k, &i)| k == i))
}

pub(crate) fn check_active(active: &[usize], n: usize) -> Result<(), SphError> {
    match active.iter().position(|&i| i >= n) {
        Some(position) => Err(SphError::ActiveIndex {
            position,
            index: active[position],
            particles: n,
        }),
        None => Ok(()),
    }
}

/// Runs `f` on a thread of rayon's pool. A pass is a dozen short parallel
/// loops; started from outside the pool, each is injected into it and
/// waited for, which on small sets (the 1-D Sod, 900 particles) cost more
/// than the loops. From a worker, a loop too short to split runs inline.
/// Inside the pool already, `f` simply runs.
pub(crate) fn on_pool<R: Send>(f: impl FnOnce() -> R + Send) -> R {
    rayon::scope(|_| f())
}
