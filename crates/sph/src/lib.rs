//! The SPH core: particles, density and smoothing length with grad-h terms,
//! equations of state, the entropy, energy and pressure–energy
//! formulations, and the
//! momentum equation (seed, "Thermodynamics in SPH: entropy and energy").
//!
//! A step's physics is two passes over neighbours:
//! 1. [`compute_density`]: ρ_i and h_i together (h_i = η (m_i/ρ_i)^(1/d) by
//!    Newton–Raphson with a bisection fallback), the grad-h factor
//!    f_i = 1/Ω_i, ∇·v_i and |∇×v_i|;
//! 2. [`compute_forces`]: P_i and c_i from the [`Eos`] (in the
//!    pressure–energy formulation, [`Formulation::PressureEnergy`], the
//!    smoothed P̄_i of Hopkins 2013 from a gather at the converged h), then
//!    one fused pair loop for dv_i/dt and, in the energy and pressure–energy
//!    formulations only, du_i/dt; an extra [`PairTerm`] (artificial
//!    viscosity) joins the same loop, and `()` adds nothing.
//!
//! For block timesteps, [`compute_density_active`] and
//! [`compute_forces_active`] run the same passes for a subset of active
//! particles; the others keep their values and serve as neighbours.
//!
//! For a distributed run, [`compute_density_held`] and
//! [`compute_forces_held`] run the same passes on one rank's particles and
//! halo ([`Held`]), agreeing the sweeps' schedule with the other ranks
//! through [`Ranks`]: each rank's own particles get the one-process bits.
//!
//! Boundaries are periodic or open per axis (through `hydrokit-grid`);
//! reflecting walls are not implemented yet.
//!
//! ```
//! use hydrokit_grid::SimBox;
//! use hydrokit_kernel::CubicSpline;
//! use hydrokit_sph::*;
//! use nalgebra::Vector1;
//!
//! // A uniform periodic 1-D lattice at rest.
//! let n = 64;
//! let dx = 1.0 / n as f64;
//! let x = (0..n).map(|k| Vector1::new((k as f64 + 0.5) * dx)).collect();
//! let mut p = Particles::new(x, vec![Vector1::zeros(); n], vec![dx; n], vec![1.5 * dx; n],
//!     vec![1.0; n], Formulation::Energy)?;
//! let simbox = SimBox::<1>::periodic([0.0], [1.0])?;
//! compute_density(&CubicSpline, &simbox, &mut p, &DensityConfig::for_kernel::<_, 1>(&CubicSpline))?;
//! compute_forces(&CubicSpline, &simbox, &Eos::adiabatic(1.4)?, &mut p, &())?;
//! assert!((p.rho[0] - 1.0).abs() < 5e-3); // lattice error of M4 at η = 1.2: ~2e-3
//! assert!(p.dvdt.iter().all(|a| a.norm() < 1e-12));
//! # Ok::<(), SphError>(())
//! ```

#![forbid(unsafe_code)]
#![warn(missing_docs)]

mod density;
mod domain;
mod eos;
mod error;
mod forces;
mod gather;
mod glass;
mod local;
mod particles;
mod ranks;

pub use density::{
    compute_density, compute_density_active, compute_density_cached, compute_density_held,
    density_search_radii, DensityConfig, DensityReport,
};
pub use domain::{max_over_ranks, sum_over_ranks, Domain, DomainConfig, Transport};
pub use eos::{Eos, Formulation};
pub use error::SphError;
pub use forces::{
    compute_forces, compute_forces_active, compute_forces_cached, compute_forces_held, ForceReport,
    Pair, PairRates, PairTerm,
};
pub use gather::{gather_neighbours, NeighbourGather, NeighbourPair};
pub use glass::{
    density_noise, glass_tile_side, relax_glass, tile_glass, unit_glass, GlassConfig, GlassReport,
    SplitMix, GLASS_TILE_MAX_PARTICLES, GLASS_TILE_MIN_SIDE,
};
pub use local::{local_transports, on_local_ranks, LocalTransport};
pub use particles::Particles;
pub use ranks::{Held, Ranks, SingleRank};

/// The README's example, compiled and run as a doc test.
#[doc = include_str!("../README.md")]
#[cfg(doctest)]
pub struct ReadmeDoctests;
