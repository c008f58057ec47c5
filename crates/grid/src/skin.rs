//! Verlet-skin bookkeeping: when must the grid be rebuilt?

use crate::{GridError, SimBox};
use nalgebra::SVector;

/// Tracks how far particles may have moved, and radii grown, since the last
/// build, against the skin the grid was built with.
///
/// A grid built with skin s answers every query exactly while
/// (largest displacement of any particle) + (largest growth of any radius)
/// ≤ s, because each particle's cell was chosen from its position at the
/// build and every stencil is widened by s. Record each step's largest
/// displacement (|v|_max Δt is a valid bound) and radius growth; the sum of
/// per-step maxima bounds the largest total, as in SWIFT's and Gadget's
/// drift bookkeeping. Steps where nothing moved far skip the rebuild.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Skin {
    skin: f64,
    drift: f64,
    growth: f64,
}

impl Skin {
    /// A tracker for a grid built with `skin` ≥ 0.
    pub fn new(skin: f64) -> Result<Self, GridError> {
        if !(skin.is_finite() && skin >= 0.0) {
            return Err(GridError::InvalidSkin { value: skin });
        }
        Ok(Self {
            skin,
            drift: 0.0,
            growth: 0.0,
        })
    }

    /// Records one step: the largest displacement of any particle and the
    /// largest increase of any search radius (negative growth counts as 0).
    /// NaN is recorded as infinity, forcing a rebuild.
    pub fn record(&mut self, max_displacement: f64, max_radius_growth: f64) {
        let clean = |v: f64| {
            if v.is_nan() {
                f64::INFINITY
            } else {
                v.max(0.0)
            }
        };
        self.drift += clean(max_displacement);
        self.growth += clean(max_radius_growth);
    }

    /// Whether the accumulated drift and growth exceed the skin.
    pub fn needs_rebuild(&self) -> bool {
        self.drift + self.growth > self.skin
    }

    /// The part of the skin still unused (negative once a rebuild is due).
    pub fn remaining(&self) -> f64 {
        self.skin - self.drift - self.growth
    }

    /// Call after a rebuild.
    pub fn reset(&mut self) {
        self.drift = 0.0;
        self.growth = 0.0;
    }
}

/// Largest minimum-image displacement between two position sets, for
/// callers that keep the positions of the last build.
pub fn max_displacement<const D: usize>(
    simbox: &SimBox<D>,
    old: &[SVector<f64, D>],
    new: &[SVector<f64, D>],
) -> Result<f64, GridError> {
    if old.len() != new.len() {
        return Err(GridError::LengthMismatch {
            positions: old.len(),
            radii: new.len(),
        });
    }
    Ok(old
        .iter()
        .zip(new)
        .map(|(a, b)| simbox.separation(b, a).norm())
        .fold(0.0, f64::max))
}
