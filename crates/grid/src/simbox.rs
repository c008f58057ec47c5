//! The simulation box: per axis periodic or open.

use crate::GridError;
use nalgebra::SVector;

/// One axis of the box.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Axis {
    /// Periodic on [lo, hi): separations use the minimum image.
    Periodic {
        /// Lower bound.
        lo: f64,
        /// Upper bound (excluded).
        hi: f64,
    },
    /// Open: no bounds, no images; the grid spans the particles.
    Open,
}

/// A box in `D` dimensions, each axis periodic or open.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SimBox<const D: usize> {
    axes: [Axis; D],
}

impl<const D: usize> SimBox<D> {
    /// A box from its axes; periodic bounds must be finite with lo < hi.
    pub fn new(axes: [Axis; D]) -> Result<Self, GridError> {
        for (axis, a) in axes.iter().enumerate() {
            if let Axis::Periodic { lo, hi } = *a {
                if !(lo.is_finite() && hi.is_finite() && lo < hi) {
                    return Err(GridError::InvalidBox { axis, lo, hi });
                }
            }
        }
        Ok(Self { axes })
    }

    /// Every axis periodic on [lo, hi).
    pub fn periodic(lo: [f64; D], hi: [f64; D]) -> Result<Self, GridError> {
        Self::new(std::array::from_fn(|a| Axis::Periodic {
            lo: lo[a],
            hi: hi[a],
        }))
    }

    /// Every axis open.
    pub fn open() -> Self {
        Self {
            axes: [Axis::Open; D],
        }
    }

    /// The axes.
    pub fn axes(&self) -> &[Axis; D] {
        &self.axes
    }

    /// Period of axis `a`, or `None` if it is open.
    #[inline]
    pub fn period(&self, a: usize) -> Option<f64> {
        match self.axes[a] {
            Axis::Periodic { lo, hi } => Some(hi - lo),
            Axis::Open => None,
        }
    }

    /// The minimum-image separation x_i − x_j: on periodic axes the
    /// component is brought into [−L/2, L/2].
    #[inline(always)]
    pub fn separation(&self, xi: &SVector<f64, D>, xj: &SVector<f64, D>) -> SVector<f64, D> {
        let mut dx = xi - xj;
        for a in 0..D {
            if let Axis::Periodic { lo, hi } = self.axes[a] {
                let l = hi - lo;
                let d = dx[a];
                if d > 0.5 * l {
                    dx[a] = d - l;
                } else if d < -0.5 * l {
                    dx[a] = d + l;
                }
            }
        }
        dx
    }

    /// Wraps `x` into the box on periodic axes (open axes are untouched).
    /// Positions are only ever wrapped when the caller asks.
    pub fn wrap(&self, x: &mut SVector<f64, D>) {
        for a in 0..D {
            if let Axis::Periodic { lo, hi } = self.axes[a] {
                let l = hi - lo;
                let mut v = lo + (x[a] - lo).rem_euclid(l);
                if v >= hi {
                    // rem_euclid can round up to exactly l.
                    v = lo;
                }
                x[a] = v;
            }
        }
    }

    /// Checks that every coordinate is finite and inside the periodic axes.
    pub fn check(&self, positions: &[SVector<f64, D>]) -> Result<(), GridError> {
        for (particle, x) in positions.iter().enumerate() {
            for axis in 0..D {
                let value = x[axis];
                if !value.is_finite() {
                    return Err(GridError::NonFinitePosition {
                        particle,
                        axis,
                        value,
                    });
                }
                if let Axis::Periodic { lo, hi } = self.axes[axis] {
                    if !(lo..hi).contains(&value) {
                        return Err(GridError::OutsidePeriodicBox {
                            particle,
                            axis,
                            value,
                            lo,
                            hi,
                        });
                    }
                }
            }
        }
        Ok(())
    }
}
