//! Kick-drift-kick leapfrog for separable systems.

use crate::{check_dt, check_finite, Kick, TimeError};

/// q' = v, v' = a(t, q, v): positions and velocities as flat vectors of the
/// same length (D components per particle, in any layout the system likes).
pub trait Separable {
    /// The error an acceleration evaluation can return.
    type Error: std::fmt::Debug + std::fmt::Display;
    /// Writes a(t, q, v) into `a`.
    fn acceleration(
        &mut self,
        t: f64,
        q: &[f64],
        v: &[f64],
        a: &mut [f64],
    ) -> Result<(), Self::Error>;
}

/// Kick-drift-kick leapfrog (velocity Verlet):
/// v^(n+½) = v^n + ½Δt a^n; q^(n+1) = q^n + Δt v^(n+½);
/// v^(n+1) = v^(n+½) + ½Δt a^(n+1).
///
/// Second order, symplectic and time-reversible for velocity-independent
/// accelerations, so the energy error of a Hamiltonian system stays bounded
/// instead of drifting. The acceleration of the step's end is kept for the
/// next step's first kick (one evaluation per step). Where a depends on v
/// (artificial viscosity), a^(n+1) is evaluated at the predicted velocity
/// v^(n+½) + ½Δt a^n, as in SPH codes.
#[derive(Debug, Clone, Default)]
pub struct Leapfrog {
    a: Vec<f64>,
    a_next: Vec<f64>,
    kick: Kick<f64>,
    q0: Vec<f64>,
    v0: Vec<f64>,
    valid: bool,
}

impl Leapfrog {
    /// Forgets the cached acceleration (after the system changed outside
    /// the integrator, e.g. a restart or a changed timestep bin).
    pub fn reset(&mut self) {
        self.valid = false;
    }

    /// One kick-drift-kick step of size `dt` from `t`:
    /// v^(n+½) = v^n + ½Δt a^n, q^(n+1) = q^n + Δt v^(n+½),
    /// v^(n+1) = v^(n+½) + ½Δt a^(n+1) (velocity Verlet; Swope et al. 1982,
    /// J. Chem. Phys. 76, 637), with the operations of [`Kick`]. On error
    /// q and v are left unchanged.
    pub fn step<S: Separable>(
        &mut self,
        system: &mut S,
        t: f64,
        q: &mut [f64],
        v: &mut [f64],
        dt: f64,
    ) -> Result<(), TimeError<S::Error>> {
        check_dt(dt)?;
        let n = q.len();
        if v.len() != n {
            return Err(TimeError::InvalidParameter {
                name: "v.len()",
                value: v.len() as f64,
                reason: "must equal q.len()",
            });
        }
        for buf in [&mut self.a, &mut self.a_next, &mut self.q0, &mut self.v0] {
            if buf.len() != n {
                buf.resize(n, 0.0);
                self.valid = false;
            }
        }
        if !self.valid {
            system
                .acceleration(t, q, v, &mut self.a)
                .map_err(|error| TimeError::Rate { t, error })?;
            self.valid = true;
        }
        self.q0.copy_from_slice(q);
        self.v0.copy_from_slice(v);
        // v is the predicted v^(n+½) + ½Δt a^n while a^(n+1) is evaluated.
        self.kick.open_drift(dt, q, v, &self.a)?;
        let (kick, a_next) = (&self.kick, &mut self.a_next);
        let result = system
            .acceleration(t + dt, q, v, a_next)
            .map_err(|error| TimeError::Rate { t: t + dt, error })
            .and_then(|()| kick.close(dt, v, a_next))
            .and_then(|()| check_finite(t, q).and_then(|()| check_finite(t, v)));
        match result {
            Ok(()) => {
                std::mem::swap(&mut self.a, &mut self.a_next);
                Ok(())
            }
            Err(e) => {
                q.copy_from_slice(&self.q0);
                v.copy_from_slice(&self.v0);
                Err(e)
            }
        }
    }
}
