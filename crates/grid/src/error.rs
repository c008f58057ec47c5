//! The crate's error type.

use thiserror::Error;

/// What can be wrong with the input of a grid build or a box.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum GridError {
    /// A position coordinate is NaN or infinite.
    #[error("particle {particle}: coordinate {axis} is {value}, not finite")]
    NonFinitePosition {
        /// Index of the particle.
        particle: usize,
        /// The axis (0 = x, 1 = y, 2 = z).
        axis: usize,
        /// The coordinate.
        value: f64,
    },
    /// A position lies outside a periodic axis [lo, hi); wrap it first
    /// ([`crate::SimBox::wrap`]) if that is what is meant.
    #[error(
        "particle {particle}: coordinate {axis} = {value} is outside the periodic box [{lo}, {hi})"
    )]
    OutsidePeriodicBox {
        /// Index of the particle.
        particle: usize,
        /// The axis.
        axis: usize,
        /// The coordinate.
        value: f64,
        /// Lower bound of the axis.
        lo: f64,
        /// Upper bound of the axis.
        hi: f64,
    },
    /// A search radius is NaN, infinite or negative.
    #[error("particle {particle}: search radius {value} must be finite and >= 0")]
    InvalidRadius {
        /// Index of the particle.
        particle: usize,
        /// The radius.
        value: f64,
    },
    /// A search radius (plus the skin) reaches half a periodic box or more,
    /// where the minimum image is no longer unique.
    #[error(
        "particle {particle}: search radius {radius} (skin included) is not below half the periodic box length {half} on axis {axis}"
    )]
    RadiusTooLarge {
        /// Index of the particle.
        particle: usize,
        /// The radius plus the skin.
        radius: f64,
        /// The axis.
        axis: usize,
        /// Half the box length on that axis.
        half: f64,
    },
    /// A periodic axis with hi ≤ lo or non-finite bounds.
    #[error("periodic axis {axis}: bounds [{lo}, {hi}) must be finite with lo < hi")]
    InvalidBox {
        /// The axis.
        axis: usize,
        /// Lower bound.
        lo: f64,
        /// Upper bound.
        hi: f64,
    },
    /// A position outside the bounds of a domain decomposition's key
    /// space (the periodic box, or the bounds given for open axes).
    #[error(
        "particle {particle}: coordinate {axis} = {value} is outside the decomposition's bounds [{lo}, {hi}]"
    )]
    OutsideBounds {
        /// Index of the particle.
        particle: usize,
        /// The axis.
        axis: usize,
        /// The coordinate.
        value: f64,
        /// Lower bound.
        lo: f64,
        /// Upper bound.
        hi: f64,
    },
    /// A parameter of a domain decomposition out of its range.
    #[error("domain decomposition: {what} = {value} {reason}")]
    InvalidDecomposition {
        /// The parameter.
        what: &'static str,
        /// Its value.
        value: f64,
        /// What is wrong with it.
        reason: &'static str,
    },
    /// Positions and radii of different lengths.
    #[error("{positions} positions but {radii} radii")]
    LengthMismatch {
        /// Number of positions.
        positions: usize,
        /// Number of radii.
        radii: usize,
    },
    /// A negative or non-finite Verlet skin.
    #[error("skin = {value} must be finite and >= 0")]
    InvalidSkin {
        /// The skin.
        value: f64,
    },
    /// More particles than 32-bit indices can hold.
    #[error("{count} particles exceed the grid's limit of 2^32 - 1")]
    TooManyParticles {
        /// The number of particles.
        count: usize,
    },
    /// A particle index beyond the grid's particles.
    #[error("particle index {index} out of range for {len} particles")]
    IndexOutOfRange {
        /// The index asked for.
        index: usize,
        /// The number of particles.
        len: usize,
    },
    /// A distributed run's grid ([`crate::GridCache::build_in`]) asked for
    /// positions or radii beyond its skin: the ranks must rebuild it
    /// together.
    #[error(
        "drift plus radius growth {excess} since the neighbour grid's build exceeds its skin {skin}: a grid pinned to the ranks' layout is rebuilt only by every rank together (GridCache::build_in, as Domain::prepare does)"
    )]
    RebuildDue {
        /// Largest displacement plus largest radius growth since the build.
        excess: f64,
        /// The skin.
        skin: f64,
    },
    /// An output slice of the wrong length for a parallel query.
    #[error("output slice has {got} entries, the grid {expected} particles")]
    OutputLength {
        /// The number of particles.
        expected: usize,
        /// The slice's length.
        got: usize,
    },
}

impl GridError {
    /// The same error with its particle index passed through `number`
    /// (for a caller that keeps particles in another order than its
    /// user's, e.g. the grid's cell order): only the variants that name a
    /// particle change, and `usize::MAX` (a query point, not a particle)
    /// is kept.
    pub fn renumbered(self, number: impl Fn(usize) -> usize) -> Self {
        let n = |i: usize| if i == usize::MAX { i } else { number(i) };
        match self {
            Self::NonFinitePosition {
                particle,
                axis,
                value,
            } => Self::NonFinitePosition {
                particle: n(particle),
                axis,
                value,
            },
            Self::OutsidePeriodicBox {
                particle,
                axis,
                value,
                lo,
                hi,
            } => Self::OutsidePeriodicBox {
                particle: n(particle),
                axis,
                value,
                lo,
                hi,
            },
            Self::OutsideBounds {
                particle,
                axis,
                value,
                lo,
                hi,
            } => Self::OutsideBounds {
                particle: n(particle),
                axis,
                value,
                lo,
                hi,
            },
            Self::InvalidRadius { particle, value } => Self::InvalidRadius {
                particle: n(particle),
                value,
            },
            Self::RadiusTooLarge {
                particle,
                radius,
                axis,
                half,
            } => Self::RadiusTooLarge {
                particle: n(particle),
                radius,
                axis,
                half,
            },
            other => other,
        }
    }
}
