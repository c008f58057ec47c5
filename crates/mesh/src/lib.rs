//! Finite-volume solvers on a uniform Cartesian mesh in 1, 2 and 3
//! dimensions: linear advection with the schemes of the seed's "advection
//! problem" and their successors, and heat diffusion by the method of
//! lines.
//!
//! * [`Mesh`] and [`Field`]: cells, ghost layers, [`Boundary`] conditions
//!   (periodic, outflow, reflecting);
//! * [`Advection`] with a [`Scheme`]: FTCS (unstable, kept on purpose),
//!   first-order upwind, Lax–Friedrichs, Lax–Wendroff, MUSCL–Hancock and
//!   method-of-lines MUSCL with the four [`Limiter`]s, and WENO5 with
//!   SSP-RK3; unsplit in 2-D and 3-D; the timestep from a Courant number,
//!   with Courant numbers above a scheme's limit refused unless asked for;
//! * [`Diffusion`]: u_t = λ∇²u, stepped explicitly or by backward Euler /
//!   Crank–Nicolson (hydrokit-time with faer's sparse LU);
//! * [`Euler`]: the ideal-gas Euler equations, conservative and unsplit,
//!   with the exact (hydrokit-exact), HLLC or HLLE Riemann solver,
//!   piecewise-constant or limited piecewise-linear reconstruction of
//!   primitive variables, and van Leer's predictor–corrector or Runge–Kutta
//!   stepping; positivity violations are errors unless the caller switches
//!   on the first-order fallback.
//!
//! A step that goes unstable (a non-finite value, or growth beyond
//! [`DEFAULT_GROWTH_LIMIT`] times the initial max|u|) stops with
//! [`MeshError::Unstable`] naming the step and the cell, and leaves the
//! field as it was before that step.
//!
//! ```
//! use hydrokit_mesh::{Advection, Boundary, Mesh, Scheme};
//!
//! let mesh = Mesh::<1>::unit(200).unwrap();
//! let mut adv = Advection::new(mesh, [1.0], Scheme::Upwind, [Boundary::Periodic]).unwrap();
//! let mut u = adv.field(|[x]| (-((x - 0.5) / 0.05).powi(2)).exp()).unwrap();
//! let mass = u.total();
//! adv.run(&mut u, 0.0, 1.0, 0.5).unwrap(); // one period
//! assert!((u.total() - mass).abs() < 1e-12);
//! assert!(u.max() < 1.0); // upwind diffused the peak
//! assert!(adv.dt(1.5).is_err()); // C > 1 refused for upwind
//! ```

// One reviewed `unsafe` call, in `simd.rs`: the AVX2 kernels' entry.
#![deny(unsafe_code)]
#![warn(missing_docs)]
// `!(x > 0.0)` is how a NaN is refused along with the out-of-range values.
#![allow(clippy::neg_cmp_op_on_partial_ord)]
// Loops over axes index several per-axis arrays (n, dx, strides) at once.
#![allow(clippy::needless_range_loop)]

mod advection;
mod diffusion;
mod error;
mod euler;
mod halo;
mod limiter;
mod mesh;
mod pencil;
mod simd;
mod stencil;

pub use advection::{Advection, MolIntegrator, Scheme, DEFAULT_GROWTH_LIMIT};
pub use diffusion::{Diffusion, DiffusionMethod};
pub use error::MeshError;
pub use euler::{
    Euler, EulerScheme, EulerState, Primitive, Reconstruction, RiemannSolver, Stepping, Totals,
};
pub use halo::{Block, Decomposition, Halo};
pub use limiter::{weno5, Limiter, WENO_EPSILON};
pub use mesh::{Boundary, Field, Mesh, MAX_CELLS};

/// What a solver carries from one step to the next besides its field, as
/// plain data: with the field's storage it is everything a restart needs
/// to continue bit for bit (the solvers' other buffers are overwritten
/// before every use).
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct SolverProgress {
    /// Steps taken.
    pub steps: u64,
    /// The reference max|u| of the growth check (advection and diffusion;
    /// None before the first step).
    pub reference: Option<f64>,
    /// Cells repaired by the positivity fallback so far (Euler).
    pub fallback_cells: u64,
}

/// The README's example, compiled and run as a doc test.
#[doc = include_str!("../README.md")]
#[cfg(doctest)]
pub struct ReadmeDoctests;
