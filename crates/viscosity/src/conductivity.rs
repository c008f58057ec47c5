//! Artificial conductivity for contact discontinuities (Price 2008).

use crate::{non_negative, ViscosityError};
use hydrokit_sph::{Formulation, Pair, PairRates, PairTerm};

/// Price's (2008) artificial conductivity, smoothing the thermal energy
/// across contact discontinuities:
/// du_i/dt = Σ_j (m_j/ρ̄_ij) α_u v_sig,u (u_i − u_j) r̂_ij·∇_i W̄_ij,
/// v_sig,u = sqrt(|P_i − P_j|/ρ̄_ij). Antisymmetric in i ↔ j, so it conserves
/// total energy, and it carries heat from hot to cold (r̂·∇W̄ < 0). It acts
/// on u, so it applies to the energy formulation only (zero otherwise).
/// Its pair signal speed α_u v_sig,u enters the Courant step, for
/// receding pairs too: the term diffuses u with a diffusivity of order
/// α_u v_sig,u h, and a cold particle beside a hot one would otherwise step at
/// its own tiny sound speed.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Conductivity {
    alpha_u: f64,
}

impl Conductivity {
    /// α_u ≥ 0 (Price 2008 uses 1).
    pub fn new(alpha_u: f64) -> Result<Self, ViscosityError> {
        Ok(Self {
            alpha_u: non_negative("alpha_u", alpha_u)?,
        })
    }
}

impl<const D: usize> PairTerm<D> for Conductivity {
    #[inline(always)]
    fn rates(&self, pair: &Pair<'_, D>) -> PairRates<D> {
        let p = pair.particles;
        if p.formulation != Formulation::Energy || pair.r <= 0.0 {
            return PairRates::zero();
        }
        let (i, j) = (pair.i, pair.j);
        let rho_ij = 0.5 * (p.rho[i] + p.rho[j]);
        let v_sig = ((p.p[i] - p.p[j]).abs() / rho_ij).sqrt();
        let f_ij = pair.dx.dot(&(pair.grad_i + pair.grad_j)) * (0.5 / pair.r);
        let du = p.m[j] / rho_ij * self.alpha_u * v_sig * (p.thermal[i] - p.thermal[j]) * f_ij;
        PairRates {
            dthermal_dt: du,
            signal: self.alpha_u * v_sig,
            ..PairRates::zero()
        }
    }
}
