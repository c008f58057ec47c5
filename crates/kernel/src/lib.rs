//! SPH smoothing kernels in 1, 2 and 3 dimensions.
//!
//! Every kernel has the form W(r, h) = σ_d h^-d f(q), q = r/h, with a
//! dimensionless shape f of compact support [`Kernel::SUPPORT`] (in units of
//! h) and the normalisation σ_d that makes ∫ W dV = 1 in `D` dimensions.
//!
//! | kernel | type | support | default η (Phantom) |
//! |---|---|---|---|
//! | cubic spline M4 | [`CubicSpline`] | 2h | 1.2 |
//! | quartic spline M5 | [`QuarticSpline`] | 2.5h | 1.1 |
//! | quintic spline M6 | [`QuinticSpline`] | 3h | 1.0 |
//! | Wendland C2 | [`WendlandC2`] | 2h | 1.3 |
//! | Wendland C4 | [`WendlandC4`] | 2h | 1.5 |
//! | Wendland C6 | [`WendlandC6`] | 2h | 1.6 |
//!
//! Two ways in:
//! * the generic trait [`Kernel<D>`], whose `#[inline]` methods are
//!   monomorphised into a caller's pair loop (the hot path: no checks, no
//!   dispatch);
//! * the run-time [`KernelKind`] (serde names `m4`, `m5`, `m6`,
//!   `wendland-c2`, `wendland-c4`, `wendland-c6`), which validates its
//!   arguments and dispatches once, outside loops, through [`KernelVisitor`].
//!
//! ```
//! use hydrokit_kernel::{CubicSpline, Kernel};
//! use nalgebra::Vector3;
//!
//! let k = CubicSpline;
//! let h = 0.1;
//! let dx = Vector3::new(0.05, 0.02, 0.0);
//! let r = dx.norm();
//! let w: f64 = Kernel::<3>::w(&k, r, h);
//! let grad = k.grad_w(&dx, r, h);
//! assert!(w > 0.0 && grad.dot(&dx) < 0.0); // ∇W points down the slope
//! ```
//!
//! [`quadrature`] integrates any kernel's radial moments, and [`validate`]
//! gathers the checks (normalisation, derivatives, continuity at knots) that a
//! user-written kernel should pass too.

#![forbid(unsafe_code)]
#![warn(missing_docs)]

mod bspline;
mod error;
mod kind;
pub mod quadrature;
pub mod validate;
mod wendland;

pub use bspline::{CubicSpline, QuarticSpline, QuinticSpline};
pub use error::KernelError;
pub use kind::{KernelKind, KernelVisitor};
pub use wendland::{WendlandC2, WendlandC4, WendlandC6};

/// `a` if `c`, else `b`, as a select rather than a branch: both are
/// computed, and the choice is a mask, so a loop over pairs that uses it
/// keeps no data-dependent branch and the compiler can vectorise it (an
/// `if` on a float comparison is often turned back into a jump).
#[inline(always)]
pub fn select(c: bool, a: f64, b: f64) -> f64 {
    // Blend by mask: compiles to a compare and bitwise ops, or a blend.
    let mask = (c as u64).wrapping_neg();
    f64::from_bits((a.to_bits() & mask) | (b.to_bits() & !mask))
}

use nalgebra::SVector;
use std::f64::consts::PI;

/// Index 0, 1, 2 of dimension `d` in the per-dimension constant tables.
///
/// Called in constant context, so a kernel used with a dimension other than
/// 1, 2 or 3 fails to compile instead of failing at run time.
pub const fn dim_index(d: usize) -> usize {
    assert!(
        d >= 1 && d <= 3,
        "hydrokit kernels are defined in 1, 2 and 3 dimensions"
    );
    d - 1
}

/// Surface area of the unit sphere S^(d-1): 2, 2π, 4π. Radial integrals are
/// ∫ g(|x|) dV = S_d ∫ g(r) r^(d-1) dr.
pub const fn unit_sphere_area(d: usize) -> f64 {
    [2.0, 2.0 * PI, 4.0 * PI][dim_index(d)]
}

/// Volume of the unit ball in d dimensions: 2, π, 4π/3.
pub const fn unit_ball_volume(d: usize) -> f64 {
    [2.0, PI, 4.0 * PI / 3.0][dim_index(d)]
}

/// h^-d from 1/h for a dimension known at compile time (folded to multiplies).
#[inline(always)]
fn inv_pow<const D: usize>(h_inv: f64) -> f64 {
    match D {
        1 => h_inv,
        2 => h_inv * h_inv,
        3 => h_inv * h_inv * h_inv,
        _ => h_inv.powi(D as i32),
    }
}

/// W, ∂W/∂r and ∂W/∂h of one pair, evaluated together so they share the
/// shape's powers (the density pass needs W and ∂W/∂h at once).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct KernelValue {
    /// W(r, h).
    pub w: f64,
    /// ∂W/∂r at fixed h.
    pub dw_dr: f64,
    /// ∂W/∂h at fixed r, the ingredient of the grad-h term Ω_i (Price 2012).
    pub dw_dh: f64,
}

/// The factors of W(r, h) that depend on h alone, 1/h and σ_d h^-d, for
/// loops that evaluate many pairs at one h ([`Kernel::scale`]): the `_at`
/// methods then cost no division, with the same bits as the plain ones.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Scale {
    /// 1/h.
    pub h_inv: f64,
    /// σ_d h^-d.
    pub norm: f64,
}

/// A smoothing kernel W(r, h) = σ_d h^-d f(r/h) in `D` dimensions.
///
/// Implementors give the shape f and its derivative on q ≥ 0 and the
/// constants; every other method is provided and `#[inline]`, so a pair loop
/// generic over `K: Kernel<D>` compiles to straight-line code.
///
/// The methods do not validate r and h: they are the inner loop. A negative
/// or NaN argument gives a meaningless (but never panicking) result; use
/// [`KernelKind::evaluate`] for checked evaluation.
pub trait Kernel<const D: usize>: Copy + Default + Send + Sync + std::fmt::Debug + 'static {
    /// The scene name (`m4`, `wendland-c2`, ...).
    const NAME: &'static str;
    /// Support radius in units of h: W = 0 for r ≥ SUPPORT·h.
    const SUPPORT: f64;
    /// Recommended η in h = η (m/ρ)^(1/d) (Phantom's defaults).
    const DEFAULT_ETA: f64;
    /// The knots of the piecewise-polynomial shape in q, ascending, ending at
    /// [`Kernel::SUPPORT`] (0 is not listed). Quadrature splits there and the
    /// continuity checks probe there.
    const KNOTS: &'static [f64];
    /// Normalisation σ_d, so that ∫ W dV = 1.
    const SIGMA: f64;
    /// Closed form of ∫ r² W dV in units of h²: the kernel's width.
    const SECOND_MOMENT: f64;

    /// Dimensionless shape f(q), q = r/h ≥ 0; zero for q ≥ SUPPORT.
    fn shape(q: f64) -> f64;

    /// df/dq.
    fn shape_deriv(q: f64) -> f64;

    /// (f(q), df/dq) together; override when the two share work.
    #[inline(always)]
    fn shape_and_deriv(q: f64) -> (f64, f64) {
        (Self::shape(q), Self::shape_deriv(q))
    }

    /// Support radius SUPPORT·h in length units: the neighbour search radius.
    #[inline(always)]
    fn support_radius(&self, h: f64) -> f64 {
        Self::SUPPORT * h
    }

    /// W(r, h) = σ_d h^-d f(r/h).
    #[inline(always)]
    fn w(&self, r: f64, h: f64) -> f64 {
        let h_inv = 1.0 / h;
        Self::SIGMA * inv_pow::<D>(h_inv) * Self::shape(r * h_inv)
    }

    /// ∂W/∂r = σ_d h^-(d+1) f'(q).
    #[inline(always)]
    fn dw_dr(&self, r: f64, h: f64) -> f64 {
        self.dw_dr_at(r, self.scale(h))
    }

    /// The h-factors of the kernel at `h` (one division, for many pairs).
    #[inline(always)]
    fn scale(&self, h: f64) -> Scale {
        let h_inv = 1.0 / h;
        Scale {
            h_inv,
            norm: Self::SIGMA * inv_pow::<D>(h_inv),
        }
    }

    /// [`Kernel::dw_dr`] with h given by its [`Scale`].
    #[inline(always)]
    fn dw_dr_at(&self, r: f64, s: Scale) -> f64 {
        s.norm * s.h_inv * Self::shape_deriv(r * s.h_inv)
    }

    /// ∂W/∂h = −σ_d h^-(d+1) [d f(q) + q f'(q)], which is the identity
    /// ∂W/∂h = −(d W + r ∂W/∂r)/h (the ingredient of the grad-h term Ω;
    /// Springel & Hernquist 2002, Price 2012).
    #[inline(always)]
    fn dw_dh(&self, r: f64, h: f64) -> f64 {
        self.eval(r, h).dw_dh
    }

    /// W, ∂W/∂r and ∂W/∂h in one evaluation of the shape.
    #[inline(always)]
    fn eval(&self, r: f64, h: f64) -> KernelValue {
        self.eval_at(r, self.scale(h))
    }

    /// [`Kernel::eval`] with h given by its [`Scale`].
    #[inline(always)]
    fn eval_at(&self, r: f64, s: Scale) -> KernelValue {
        let (h_inv, norm) = (s.h_inv, s.norm);
        let q = r * h_inv;
        let (f, df) = Self::shape_and_deriv(q);
        let norm1 = norm * h_inv;
        KernelValue {
            w: norm * f,
            dw_dr: norm1 * df,
            dw_dh: -norm1 * (D as f64 * f + q * df),
        }
    }

    /// ∇_i W_ij = (∂W/∂r) r_ij / |r_ij| for the separation `dx` = r_i − r_j
    /// of length `r`; zero at r = 0, where the gradient of a smooth kernel
    /// vanishes by symmetry.
    #[inline(always)]
    fn grad_w(&self, dx: &SVector<f64, D>, r: f64, h: f64) -> SVector<f64, D> {
        self.grad_w_at(dx, r, self.scale(h))
    }

    /// The factor of ∇_i W_ij = r_ij (∂W/∂r)/|r_ij|: (∂W/∂r)/r, and 0 at
    /// r = 0, with h given by its [`Scale`]. Branch-free (a select), so a
    /// loop over a chunk of pairs that calls it vectorises.
    #[inline(always)]
    fn grad_factor_at(&self, r: f64, s: Scale) -> f64 {
        select(r > 0.0, self.dw_dr_at(r, s) / r, 0.0)
    }

    /// [`Kernel::grad_w`] with h given by its [`Scale`].
    #[inline(always)]
    fn grad_w_at(&self, dx: &SVector<f64, D>, r: f64, s: Scale) -> SVector<f64, D> {
        if r > 0.0 {
            dx * self.grad_factor_at(r, s)
        } else {
            SVector::zeros()
        }
    }

    /// W and ∇W together (the force pass needs both for some pair terms).
    #[inline(always)]
    fn w_and_grad(&self, dx: &SVector<f64, D>, r: f64, h: f64) -> (f64, SVector<f64, D>) {
        let h_inv = 1.0 / h;
        let (f, df) = Self::shape_and_deriv(r * h_inv);
        let norm = Self::SIGMA * inv_pow::<D>(h_inv);
        let grad = if r > 0.0 {
            dx * (norm * h_inv * df / r)
        } else {
            SVector::zeros()
        };
        (norm * f, grad)
    }

    /// The self-contribution W(0, h) = σ_d f(0) h^-d to a particle's own density.
    #[inline(always)]
    fn self_contribution(&self, h: f64) -> f64 {
        Self::SIGMA * inv_pow::<D>(1.0 / h) * Self::shape(0.0)
    }

    /// Mean neighbour number inside the support implied by η:
    /// N = V_d (SUPPORT·η)^d, V_d the unit-ball volume (Price 2012;
    /// 57.9 for M4 with η = 1.2 in 3-D).
    #[inline]
    fn neighbour_number(&self, eta: f64) -> f64 {
        unit_ball_volume(D) * (Self::SUPPORT * eta).powi(D as i32)
    }

    /// The η that gives `n` neighbours on average: the inverse of
    /// [`Kernel::neighbour_number`].
    #[inline]
    fn eta_for_neighbours(&self, n: f64) -> f64 {
        (n / unit_ball_volume(D)).powf(1.0 / D as f64) / Self::SUPPORT
    }
}

#[cfg(test)]
mod tests;

/// The README's example, compiled and run as a doc test.
#[doc = include_str!("../README.md")]
#[cfg(doctest)]
pub struct ReadmeDoctests;
