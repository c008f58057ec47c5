//! Artificial conductivity for contact discontinuities (Price 2008).

use crate::{non_negative, ViscosityError};
use hydrokit_sph::{Formulation, Pair, PairRates, PairTerm};
use serde::{Deserialize, Serialize};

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
///
/// With [`ConductionLimiter::Compression`] the term is off for a pair in
/// which either particle is compressed (∇·v < 0): it acts in expanding
/// flow (a blast's hot interior) but not in shocks, where |ΔP| is large
/// and v_sig,u would carry heat ahead of the front.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Conductivity {
    alpha_u: f64,
    limiter: ConductionLimiter,
}

/// Where the conductivity is switched off.
///
/// Price's (2008) v_sig,u = sqrt(|ΔP|/ρ̄) vanishes at a contact in pressure
/// balance but not at a shock, where ΔP is the jump itself: unlimited, the
/// term pre-heats the gas ahead of a blast wave (3-D Sedov, 48³: kinetic
/// energy 0.82 of Sedov's, against 1.05 without conduction). SWIFT's
/// SPHENIX scheme (Borrow et al. 2022) caps its diffusion coefficient by
/// the largest viscosity α among a particle's neighbours, so that it does
/// not diffuse a supernova's energy away, and drives it by ∇²u so that it
/// decays in smooth flow. [`ConductionLimiter::Compression`] is a cruder
/// stand-in for the cap with a constant α: the sign of ∇·v, negative in
/// every shock and its pre-shock region. It has no ∇²u drive, so it stays
/// on in an expanding post-shock shell, and at a contact at rest, where
/// ∇·v is noise about zero, it switches off the pairs whose particles
/// happen to be compressed.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum ConductionLimiter {
    /// Conduction on every pair (Price 2008).
    #[default]
    None,
    /// No conduction on a pair with ∇·v_i < 0 or ∇·v_j < 0 (∇·v = 0, gas
    /// at rest, counts as not compressed). Symmetric in i ↔ j within one
    /// force evaluation, so the term stays antisymmetric and conserves
    /// energy with global steps (with block steps the two particles of a
    /// pair may see ∇·v from different times).
    Compression,
}

impl Conductivity {
    /// α_u ≥ 0 (Price 2008 uses 1), on every pair.
    pub fn new(alpha_u: f64) -> Result<Self, ViscosityError> {
        Ok(Self {
            alpha_u: non_negative("alpha_u", alpha_u)?,
            limiter: ConductionLimiter::None,
        })
    }

    /// The same conductivity, switched off where `limiter` says.
    ///
    /// ```
    /// use hydrokit_viscosity::{ConductionLimiter, Conductivity};
    ///
    /// let c = Conductivity::new(1.0)?.with_limiter(ConductionLimiter::Compression);
    /// assert_eq!(c.limiter(), ConductionLimiter::Compression);
    /// # Ok::<(), hydrokit_viscosity::ViscosityError>(())
    /// ```
    pub fn with_limiter(self, limiter: ConductionLimiter) -> Self {
        Self { limiter, ..self }
    }

    /// The limiter in use.
    pub fn limiter(&self) -> ConductionLimiter {
        self.limiter
    }
}

impl<const D: usize> PairTerm<D> for Conductivity {
    #[inline(always)]
    fn rates(&self, pair: &Pair<'_, D>) -> PairRates<D> {
        self.rates_both(pair).0
    }

    /// The signal speed and F_ij are symmetric in i ↔ j: du_i/dt and
    /// du_j/dt share them, with the other particle's mass and the opposite
    /// sign of u_i − u_j (energy conserved pair by pair).
    #[inline(always)]
    fn rates_both(&self, pair: &Pair<'_, D>) -> (PairRates<D>, PairRates<D>) {
        let p = pair.particles;
        if p.formulation != Formulation::Energy || pair.r <= 0.0 {
            return (PairRates::zero(), PairRates::zero());
        }
        let (i, j) = (pair.i, pair.j);
        if self.limiter == ConductionLimiter::Compression && (p.div_v[i] < 0.0 || p.div_v[j] < 0.0)
        {
            return (PairRates::zero(), PairRates::zero());
        }
        let rho_ij = 0.5 * (p.rho[i] + p.rho[j]);
        let v_sig = ((p.p[i] - p.p[j]).abs() / rho_ij).sqrt();
        let f_ij = pair.dx.dot(&(pair.grad_i + pair.grad_j)) * (0.5 / pair.r);
        let flux = self.alpha_u * v_sig * (p.thermal[i] - p.thermal[j]) * f_ij / rho_ij;
        let side = |du| PairRates {
            dthermal_dt: du,
            signal: self.alpha_u * v_sig,
            ..PairRates::zero()
        };
        (side(p.m[j] * flux), side(-p.m[i] * flux))
    }
}
