//! Time integration shared by the particle and mesh solvers, and by users'
//! own systems.
//!
//! * [`System`]: y' = f(t, y) on a flat state vector, stepped by [`Euler`]
//!   (the seed's), [`SspRk2`] (Heun), [`SspRk3`] (Shu–Osher) and [`Rk4`]
//!   through the [`Integrator`] trait;
//! * [`Separable`]: q' = v, v' = a(t, q, v), stepped by the symplectic
//!   kick-drift-kick [`Leapfrog`] (the default for SPH);
//! * [`criteria`]: timestep limits (SPH Courant, Monaghan's viscous form,
//!   acceleration, mesh CFL, explicit diffusion) with validated inputs;
//! * [`ThetaMethod`]: backward Euler and Crank–Nicolson for linear stiff
//!   systems y' = A y + b (heat diffusion), with faer's sparse LU;
//! * [`BlockSteps`]: hierarchical block timesteps (power-of-two bins, the
//!   4x neighbour limiter with wake-up), stepped by [`block_leapfrog`];
//! * [`Kick`] and [`BlockKick`]: the kick, drift and predict operations of
//!   both leapfrogs over columns of scalars or fixed-size vectors
//!   ([`Phase`]), parallel and allocation-free per step; the facade's SPH
//!   pipeline steps its particles with them.
//!
//! Integrators keep their stage buffers and reuse them: after the first
//! step of a given size no step allocates.
//!
//! ```
//! use hydrokit_time::{Integrator, Rk4, System};
//!
//! struct Decay;
//! impl System for Decay {
//!     type Error = std::convert::Infallible;
//!     fn rate(&mut self, _t: f64, y: &[f64], dydt: &mut [f64]) -> Result<(), Self::Error> {
//!         dydt[0] = -y[0];
//!         Ok(())
//!     }
//! }
//! let mut y = [1.0];
//! let mut rk4 = Rk4::default();
//! for n in 0..10 {
//!     rk4.step(&mut Decay, n as f64 * 0.1, &mut y, 0.1).unwrap();
//! }
//! assert!((y[0] - (-1.0f64).exp()).abs() < 1e-6);
//! ```

#![forbid(unsafe_code)]
#![warn(missing_docs)]

mod block;
pub mod criteria;
mod explicit;
mod implicit;
mod kdk;
mod leapfrog;

pub use block::{block_leapfrog, ActiveSeparable, BlockError, BlockSteps, WokenUp};
pub use explicit::{Euler, Integrator, Rk4, SspRk2, SspRk3, System};
pub use implicit::{ImplicitError, ThetaMethod};
pub use kdk::{BlockKick, Kick, Phase};
pub use leapfrog::{Leapfrog, Separable};

use thiserror::Error;

/// What can go wrong in a step or a timestep criterion.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum TimeError<E> {
    /// The system's rate function failed.
    #[error("rate evaluation at t = {t}: {error}")]
    Rate {
        /// Time of the failing evaluation.
        t: f64,
        /// The system's error.
        error: E,
    },
    /// An argument outside its domain (dt ≤ 0, a Courant number ≤ 0, NaN).
    #[error("invalid {name} = {value}: {reason}")]
    InvalidParameter {
        /// The argument.
        name: &'static str,
        /// Its value.
        value: f64,
        /// What it must be.
        reason: &'static str,
    },
    /// The state became non-finite: the step was unstable.
    #[error("step at t = {t}: component {index} of the state is {value} (unstable step?)")]
    NonFinite {
        /// Time at the start of the failing step.
        t: f64,
        /// Index of the first non-finite component.
        index: usize,
        /// Its value.
        value: f64,
    },
}

pub(crate) fn check_dt<E>(dt: f64) -> Result<(), TimeError<E>> {
    if dt.is_finite() && dt > 0.0 {
        Ok(())
    } else {
        Err(TimeError::InvalidParameter {
            name: "dt",
            value: dt,
            reason: "must be finite and > 0",
        })
    }
}

/// Checks a state after a step; on failure the caller restores the old one.
pub(crate) fn check_finite<E>(t: f64, y: &[f64]) -> Result<(), TimeError<E>> {
    use rayon::prelude::*;
    // The first non-finite component, found in parallel for large states.
    let first = if y.len() >= 1 << 15 {
        y.par_iter().position_first(|v| !v.is_finite())
    } else {
        y.iter().position(|v| !v.is_finite())
    };
    match first {
        Some(index) => Err(TimeError::NonFinite {
            t,
            index,
            value: y[index],
        }),
        None => Ok(()),
    }
}

/// The README's example, compiled and run as a doc test.
#[doc = include_str!("../README.md")]
#[cfg(doctest)]
pub struct ReadmeDoctests;
