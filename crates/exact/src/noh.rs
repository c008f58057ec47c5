//! Noh's implosion (Noh 1987, J. Comput. Phys. 72, 78, section II): cold
//! gas of density ρ0 flowing at speed v0 towards the origin (d = 3), the
//! axis (d = 2) or the plane (d = 1). A shock leaves the centre at
//! speed (γ−1)v0/2; behind it the gas is at rest.

use crate::error::{self, ExactError};
use crate::RadialState;

/// Noh's problem in dimension d for any γ > 1.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Noh {
    d: usize,
    gamma: f64,
    rho0: f64,
    v0: f64,
}

impl Noh {
    /// Dimension `d` (1, 2, 3), `gamma` > 1, ambient density `rho0` > 0 and
    /// inflow speed `v0` > 0 (towards the centre).
    ///
    /// ```
    /// use hydrokit_exact::noh::Noh;
    ///
    /// // The standard 3-D test: γ = 5/3, ρ0 = 1, v0 = 1.
    /// let noh = Noh::new(3, 5.0 / 3.0, 1.0, 1.0)?;
    /// assert!((noh.shock_speed() - 1.0 / 3.0).abs() < 1e-15);
    /// assert!((noh.post_shock_density() - 64.0).abs() < 1e-12); // ρ0 ((γ+1)/(γ−1))^3
    /// let behind = noh.profile(0.1, 0.6)?; // the shock is at r = 0.2
    /// assert!(behind.v == 0.0 && (behind.rho - 64.0).abs() < 1e-12);
    /// let ahead = noh.profile(0.4, 0.6)?; // ρ0 (1 + v0 t/r)^2
    /// assert!((ahead.rho - 6.25).abs() < 1e-12 && ahead.v == -1.0);
    /// assert!(Noh::new(3, 1.0, 1.0, 1.0).is_err()); // γ ≤ 1 refused
    /// # Ok::<(), hydrokit_exact::ExactError>(())
    /// ```
    pub fn new(d: usize, gamma: f64, rho0: f64, v0: f64) -> Result<Self, ExactError> {
        Ok(Self {
            d: error::dimension(d)?,
            gamma: error::gamma(gamma)?,
            rho0: error::positive("rho0", rho0)?,
            v0: error::positive("v0", v0)?,
        })
    }

    /// Shock speed (γ−1) v0 / 2 (Noh 1987, section II: the shocked gas is at
    /// rest, so the jump condition gives D = (γ−1) v0/2).
    pub fn shock_speed(&self) -> f64 {
        0.5 * (self.gamma - 1.0) * self.v0
    }

    /// Shock radius (γ−1) v0 t / 2 at time `t` ≥ 0.
    pub fn shock_radius(&self, t: f64) -> Result<f64, ExactError> {
        Ok(self.shock_speed() * error::non_negative("t", t)?)
    }

    /// Post-shock density ρ0 ((γ+1)/(γ−1))^d.
    pub fn post_shock_density(&self) -> f64 {
        self.rho0 * ((self.gamma + 1.0) / (self.gamma - 1.0)).powi(self.d as i32)
    }

    /// Post-shock pressure (γ−1)/2 ρ2 v0²: the specific internal energy
    /// behind the shock is the inflow's kinetic energy v0²/2.
    pub fn post_shock_pressure(&self) -> f64 {
        0.5 * (self.gamma - 1.0) * self.post_shock_density() * self.v0 * self.v0
    }

    /// Density, radial velocity (negative: inflow) and pressure at radius
    /// `r` ≥ 0 and time `t` ≥ 0. Behind the shock (r < R): (ρ2, 0, P2);
    /// ahead: ρ0 (1 + v0 t / r)^(d−1), −v0, 0 (Noh 1987, section II; the
    /// pre-shock compression is the convergence of the uniform inflow).
    /// At r = 0, t > 0 the shocked state; at t = 0 the initial state
    /// (ρ0, −v0, 0), also at r = 0.
    pub fn profile(&self, r: f64, t: f64) -> Result<RadialState, ExactError> {
        let r = error::non_negative("r", r)?;
        let t = error::non_negative("t", t)?;
        if t > 0.0 && r < self.shock_speed() * t {
            return Ok(RadialState {
                rho: self.post_shock_density(),
                v: 0.0,
                p: self.post_shock_pressure(),
            });
        }
        let rho = if t == 0.0 {
            self.rho0
        } else {
            self.rho0 * (1.0 + self.v0 * t / r).powi(self.d as i32 - 1)
        };
        Ok(RadialState {
            rho,
            v: -self.v0,
            p: 0.0,
        })
    }
}
