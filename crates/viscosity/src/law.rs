//! Viscosity laws: Π_ij for one approaching pair.

use crate::{non_negative, ViscosityError};

/// What a law needs of a pair. Means are arithmetic (seed).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PairState {
    /// α_ij from the switch.
    pub alpha: f64,
    /// v_ij·r_ij (< 0 for an approaching pair).
    pub v_dot_r: f64,
    /// |r_ij|.
    pub r: f64,
    /// h_ij = ½(h_i + h_j).
    pub h_ij: f64,
    /// c_i.
    pub c_i: f64,
    /// c_j.
    pub c_j: f64,
    /// ρ_ij = ½(ρ_i + ρ_j).
    pub rho_ij: f64,
}

/// A viscosity law: Π_ij ≥ 0 for an approaching pair, and the pair's
/// signal speed for the timestep criterion. Called only when
/// v_ij·r_ij < 0; it must be symmetric in i ↔ j.
pub trait Law: Sync + Send {
    /// (Π_ij, signal speed).
    fn pi(&self, s: &PairState) -> (f64, f64);
}

/// Monaghan's standard viscosity (Monaghan 1992; the seed):
/// Π_ij = (−α c_ij μ_ij + β μ_ij²)/ρ_ij, μ_ij = h_ij v_ij·r_ij/(r² + ε h_ij²).
/// The signal speed is Monaghan's (1992) timestep form c_ij + 1.2(α c_ij + β|μ_ij|).
///
/// ```
/// use hydrokit_viscosity::{Law, Monaghan, PairState};
///
/// // An approaching pair: v_ij·r_ij = −0.1 at r = h = 0.1, c = ρ = 1, α = 1.
/// let s = PairState { alpha: 1.0, v_dot_r: -0.1, r: 0.1, h_ij: 0.1, c_i: 1.0, c_j: 1.0, rho_ij: 1.0 };
/// let (pi, signal) = Monaghan::default().pi(&s);
/// let mu = 0.1 * -0.1 / (0.01 + 0.01 * 0.01); // μ_ij, ε = 0.01
/// assert!((pi - (-mu + 2.0 * mu * mu)).abs() < 1e-12);
/// assert!((signal - (1.0 + 1.2 * (1.0 + 2.0 * mu.abs()))).abs() < 1e-12);
/// assert!(Monaghan::new(-1.0, 0.01).is_err()); // β < 0 refused
/// ```
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Monaghan {
    beta: f64,
    epsilon: f64,
}

impl Monaghan {
    /// β ≥ 0 (quadratic term, default 2) and ε ≥ 0 (default 0.01).
    pub fn new(beta: f64, epsilon: f64) -> Result<Self, ViscosityError> {
        Ok(Self {
            beta: non_negative("beta", beta)?,
            epsilon: non_negative("epsilon", epsilon)?,
        })
    }
}

impl Default for Monaghan {
    fn default() -> Self {
        Self {
            beta: 2.0,
            epsilon: 0.01,
        }
    }
}

impl Law for Monaghan {
    #[inline(always)]
    fn pi(&self, s: &PairState) -> (f64, f64) {
        let c_ij = 0.5 * (s.c_i + s.c_j);
        let mu = s.h_ij * s.v_dot_r / (s.r * s.r + self.epsilon * s.h_ij * s.h_ij);
        let pi = (-s.alpha * c_ij * mu + self.beta * mu * mu) / s.rho_ij;
        (pi, c_ij + 1.2 * (s.alpha * c_ij + self.beta * mu.abs()))
    }
}

/// Monaghan's (1997) signal-velocity viscosity, as in Phantom, SWIFT and
/// GADGET-4: Π_ij = −α v_sig w_ij/ρ_ij, v_sig = c_i + c_j − β w_ij,
/// w_ij = v_ij·r̂_ij < 0. β defaults to 3, SWIFT's choice.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SignalVelocity {
    beta: f64,
}

impl SignalVelocity {
    /// β ≥ 0.
    pub fn new(beta: f64) -> Result<Self, ViscosityError> {
        Ok(Self {
            beta: non_negative("beta", beta)?,
        })
    }
}

impl Default for SignalVelocity {
    fn default() -> Self {
        Self { beta: 3.0 }
    }
}

impl Law for SignalVelocity {
    #[inline(always)]
    fn pi(&self, s: &PairState) -> (f64, f64) {
        let w = s.v_dot_r / s.r;
        let v_sig = s.c_i + s.c_j - self.beta * w;
        (-s.alpha * v_sig * w / s.rho_ij, v_sig)
    }
}
