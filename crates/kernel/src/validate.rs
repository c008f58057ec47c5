//! Checks that every kernel must pass, for the built-in ones and for a
//! user's own [`Kernel`] implementation alike.
//!
//! Each function returns a figure (an error), not a verdict: the tests and
//! `cargo xtask verify` put the thresholds beside it.
//!
//! A user's own kernel, Lucy's (1977) quartic f(q) = (1 + 3q)(1 − q)³ on
//! q < 1, with σ_d = 5/4, 5/π, 105/(16π) and ∫ r² W dV = 2/21, 5/28, 1/4
//! h² in 1, 2, 3 D, checked like the built-in ones:
//!
//! ```
//! use hydrokit_kernel::{dim_index, validate, Kernel};
//! use std::f64::consts::PI;
//!
//! #[derive(Debug, Clone, Copy, Default)]
//! struct Lucy;
//!
//! impl<const D: usize> Kernel<D> for Lucy {
//!     const NAME: &'static str = "lucy";
//!     const SUPPORT: f64 = 1.0;
//!     const DEFAULT_ETA: f64 = 0.6;
//!     const KNOTS: &'static [f64] = &[1.0];
//!     const SIGMA: f64 = [5.0 / 4.0, 5.0 / PI, 105.0 / (16.0 * PI)][dim_index(D)];
//!     const SECOND_MOMENT: f64 = [2.0 / 21.0, 5.0 / 28.0, 0.25][dim_index(D)];
//!     fn shape(q: f64) -> f64 {
//!         let t = (1.0 - q).max(0.0);
//!         (1.0 + 3.0 * q) * t * t * t
//!     }
//!     fn shape_deriv(q: f64) -> f64 {
//!         let t = (1.0 - q).max(0.0);
//!         -12.0 * q * t * t
//!     }
//! }
//!
//! assert!(validate::normalisation_error::<_, 3>(&Lucy) < 1e-14);
//! assert!(validate::second_moment_error::<_, 2>(&Lucy) < 1e-14);
//! let d = validate::derivative_errors::<_, 3>(&Lucy, 1.0, 200);
//! assert!(d.dw_dr < 1e-6 && d.dw_dh < 1e-6);
//! ```

use crate::quadrature::radial_moment;
use crate::Kernel;

/// |∫ W dV − 1|, by quadrature of the radial profile (not from σ_d).
pub fn normalisation_error<K: Kernel<D>, const D: usize>(kernel: &K) -> f64 {
    (radial_moment(kernel, 0) - 1.0).abs()
}

/// Relative difference between ∫ r² W dV by quadrature and the closed form
/// [`Kernel::SECOND_MOMENT`]. A kernel with a wrong scaling of its argument
/// (support 2h written as h, say) can still be normalised, but not this.
pub fn second_moment_error<K: Kernel<D>, const D: usize>(kernel: &K) -> f64 {
    let m2 = radial_moment(kernel, 2);
    (m2 - K::SECOND_MOMENT).abs() / K::SECOND_MOMENT
}

/// Worst relative errors of the analytic derivatives over a sweep of q.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DerivativeErrors {
    /// max |∂W/∂r − central difference in r| / |∂W/∂r|.
    pub dw_dr: f64,
    /// max |∂W/∂h − central difference in h| / s, with the scale
    /// s = (d|W| + r|∂W/∂r|)/h of the two terms that make ∂W/∂h. ∂W/∂h
    /// changes sign inside the support (where d f = −q f'), so an error
    /// relative to |∂W/∂h| itself is undefined there.
    pub dw_dh: f64,
    /// max |∂W/∂h + (d W + r ∂W/∂r)/h| / s: the scaling identity, same scale.
    pub identity: f64,
    /// Number of sample points used.
    pub samples: usize,
}

/// Distance in q kept from the knots, from q = 0 (where ∂W/∂r → 0 and a
/// relative error is meaningless) and from the support, where the
/// difference quotient would straddle a change of polynomial.
pub const KNOT_MARGIN: f64 = 1e-2;

/// Step of the central differences, in units of h. The truncation error is
/// ~δ² f'''/(6 f'); with δ = 1e-6 it stays near 1e-7 at [`KNOT_MARGIN`]
/// from the support of the steepest kernel (Wendland C6, f ∝ (1 − q/2)⁸,
/// where the error is ~(δ/2t)²·7 with t = 1 − q/2 = 0.005), while the
/// rounding error ~ε |W| / (δ |W'|) stays below 1e-8 down to q = KNOT_MARGIN.
pub const FD_STEP: f64 = 1e-6;

/// The sample points q_k of an even sweep over (0, SUPPORT), skipping those
/// within [`KNOT_MARGIN`] of 0 or a knot.
pub fn sample_points<K: Kernel<D>, const D: usize>(samples: usize) -> Vec<f64> {
    (0..samples)
        .map(|k| K::SUPPORT * (k as f64 + 0.5) / samples as f64)
        .filter(|q| *q > KNOT_MARGIN && K::KNOTS.iter().all(|knot| (q - knot).abs() > KNOT_MARGIN))
        .collect()
}

/// Compares ∂W/∂r and ∂W/∂h with central differences of W at `samples`
/// evenly spaced q (see [`sample_points`]) and smoothing length `h`.
pub fn derivative_errors<K: Kernel<D>, const D: usize>(
    kernel: &K,
    h: f64,
    samples: usize,
) -> DerivativeErrors {
    let mut out = DerivativeErrors {
        dw_dr: 0.0,
        dw_dh: 0.0,
        identity: 0.0,
        samples: 0,
    };
    let d = FD_STEP * h;
    for q in sample_points::<K, D>(samples) {
        let r = q * h;
        let v = kernel.eval(r, h);
        let fd_r = (kernel.w(r + d, h) - kernel.w(r - d, h)) / (2.0 * d);
        let fd_h = (kernel.w(r, h + d) - kernel.w(r, h - d)) / (2.0 * d);
        let ident = -(D as f64 * v.w + r * v.dw_dr) / h;
        let scale = (D as f64 * v.w.abs() + r * v.dw_dr.abs()) / h;
        out.dw_dr = out.dw_dr.max(rel(v.dw_dr, fd_r, v.dw_dr.abs()));
        out.dw_dh = out.dw_dh.max(rel(v.dw_dh, fd_h, scale));
        out.identity = out.identity.max(rel(v.dw_dh, ident, scale));
        // The standalone methods must agree with the fused evaluation.
        out.dw_dr = out
            .dw_dr
            .max(rel(kernel.dw_dr(r, h), v.dw_dr, v.dw_dr.abs()));
        out.dw_dh = out.dw_dh.max(rel(kernel.dw_dh(r, h), v.dw_dh, scale));
        out.samples += 1;
    }
    out
}

/// |a − b| / scale, with 0 when a = b; NaN anywhere reports infinity so
/// that a threshold test fails.
fn rel(a: f64, b: f64, scale: f64) -> f64 {
    if a == b {
        return 0.0;
    }
    let e = (a - b).abs() / scale;
    if e.is_nan() {
        f64::INFINITY
    } else {
        e
    }
}

/// Largest jumps of W and ∂W/∂r across the knots (the support included).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct KnotJumps {
    /// max |W(k⁺) − W(k⁻)| / W(0).
    pub w: f64,
    /// max |W'(k⁺) − W'(k⁻)| / max |W'|.
    pub dw_dr: f64,
}

/// Step used to take the one-sided limits at a knot.
const KNOT_STEP: f64 = 1e-6;

/// The one-sided limits at each knot by linear extrapolation from two points
/// on that side (g(k) ≈ 2g(k ∓ δ) − g(k ∓ 2δ), error O(δ² g'')), so a
/// continuous function shows a jump of O(1e-12) and a discontinuity shows
/// its full size.
pub fn knot_jumps<K: Kernel<D>, const D: usize>(kernel: &K) -> KnotJumps {
    let h = 1.0;
    let peak = kernel.w(0.0, h);
    let slope = sample_points::<K, D>(2000)
        .into_iter()
        .map(|q| kernel.dw_dr(q, h).abs())
        .fold(0.0, f64::max);
    let limit = |g: &dyn Fn(f64) -> f64, k: f64, side: f64| {
        2.0 * g(k + side * KNOT_STEP) - g(k + 2.0 * side * KNOT_STEP)
    };
    let w = |r: f64| kernel.w(r, h);
    let dw = |r: f64| kernel.dw_dr(r, h);
    let mut jumps = KnotJumps { w: 0.0, dw_dr: 0.0 };
    for &k in K::KNOTS {
        let jw = (limit(&w, k, 1.0) - limit(&w, k, -1.0)).abs() / peak;
        let jd = (limit(&dw, k, 1.0) - limit(&dw, k, -1.0)).abs() / slope;
        jumps.w = jumps.w.max(if jw.is_nan() { f64::INFINITY } else { jw });
        jumps.dw_dr = jumps
            .dw_dr
            .max(if jd.is_nan() { f64::INFINITY } else { jd });
    }
    jumps
}

/// min W over a dense sweep of [0, 1.5·SUPPORT] and max |W| at and beyond
/// the support: a kernel must be non-negative and vanish outside.
pub fn sign_and_support<K: Kernel<D>, const D: usize>(kernel: &K, samples: usize) -> (f64, f64) {
    let h = 1.0;
    let mut min_w = f64::INFINITY;
    let mut outside = 0.0_f64;
    for k in 0..=samples {
        let q = 1.5 * K::SUPPORT * k as f64 / samples as f64;
        let w = kernel.w(q, h);
        min_w = min_w.min(w);
        if q >= K::SUPPORT {
            outside = outside.max(w.abs());
        }
    }
    outside = outside.max(kernel.w(K::SUPPORT, h).abs());
    (min_w, outside)
}
