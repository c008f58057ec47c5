//! Schoenberg B-spline kernels M4, M5 and M6 (Monaghan & Lattanzio 1985;
//! Price 2012, J. Comput. Phys. 231, 759).
//!
//! Outside the innermost knot each shape is written in truncated-power form,
//! f(q) = Σ_k c_k (a_k − q)_+^n, the B-spline's own definition: exactly zero
//! beyond the support and free of large cancelling coefficients there. On the
//! innermost piece the truncated powers cancel to O(q) in f' (for M6,
//! −405 + 480 − 75 at q = 0), so there the expanded polynomial, whose f' is
//! q times a polynomial, keeps full relative accuracy as q → 0.

use crate::{dim_index, select, Kernel};

/// (a − q)_+ : the truncated power base.
#[inline(always)]
fn tp(a: f64, q: f64) -> f64 {
    (a - q).max(0.0)
}

/// Cubic spline M4, support 2h.
///
/// f(q) = ¼[(2 − q)³₊ − 4(1 − q)³₊], σ = 2/3, 10/(7π), 1/π in 1, 2, 3 D
/// (Monaghan & Lattanzio 1985; Price 2012).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct CubicSpline;

/// Quartic spline M5, support 2.5h.
///
/// f(q) = (5/2 − q)⁴₊ − 5(3/2 − q)⁴₊ + 10(1/2 − q)⁴₊, σ = 1/24, 96/(1199π),
/// 1/(20π) in 1, 2, 3 D (Price 2012).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct QuarticSpline;

/// Quintic spline M6, support 3h.
///
/// f(q) = (3 − q)⁵₊ − 6(2 − q)⁵₊ + 15(1 − q)⁵₊, σ = 1/120, 7/(478π),
/// 1/(120π) in 1, 2, 3 D (Price 2012).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct QuinticSpline;

use std::f64::consts::PI;

impl<const D: usize> Kernel<D> for CubicSpline {
    const NAME: &'static str = "m4";
    const SUPPORT: f64 = 2.0;
    const DEFAULT_ETA: f64 = 1.2;
    const KNOTS: &'static [f64] = &[1.0, 2.0];
    const SIGMA: f64 = [2.0 / 3.0, 10.0 / (7.0 * PI), 1.0 / PI][dim_index(D)];
    // Closed forms 1/3, 31/49, 9/10: the 1-D value is the variance of four
    // convolved unit boxes (4/12).
    const SECOND_MOMENT: f64 = [1.0 / 3.0, 31.0 / 49.0, 9.0 / 10.0][dim_index(D)];

    // Both pieces are evaluated and one selected, without a branch: pair
    // loops meet q < 1 and q ≥ 1 in no predictable order.
    #[inline(always)]
    fn shape(q: f64) -> f64 {
        // 1 − 3q²/2 + 3q³/4
        let inner = 1.0 + q * q * (-1.5 + 0.75 * q);
        let t = tp(2.0, q);
        let outer = 0.25 * (t * t * t);
        select(q < 1.0, inner, outer)
    }

    #[inline(always)]
    fn shape_deriv(q: f64) -> f64 {
        let inner = q * (-3.0 + 2.25 * q);
        let t = tp(2.0, q);
        let outer = -0.75 * (t * t);
        select(q < 1.0, inner, outer)
    }

    #[inline(always)]
    fn shape_and_deriv(q: f64) -> (f64, f64) {
        let inner = (1.0 + q * q * (-1.5 + 0.75 * q), q * (-3.0 + 2.25 * q));
        let t = tp(2.0, q);
        let t2 = t * t;
        let near = q < 1.0;
        (
            select(near, inner.0, 0.25 * t2 * t),
            select(near, inner.1, -0.75 * t2),
        )
    }
}

impl<const D: usize> Kernel<D> for QuarticSpline {
    const NAME: &'static str = "m5";
    const SUPPORT: f64 = 2.5;
    const DEFAULT_ETA: f64 = 1.1;
    const KNOTS: &'static [f64] = &[0.5, 1.5, 2.5];
    const SIGMA: f64 = [1.0 / 24.0, 96.0 / (1199.0 * PI), 1.0 / (20.0 * PI)][dim_index(D)];
    // Closed forms 5/12, 9759/12208, 23/20.
    const SECOND_MOMENT: f64 = [5.0 / 12.0, 9759.0 / 12208.0, 23.0 / 20.0][dim_index(D)];

    #[inline(always)]
    fn shape(q: f64) -> f64 {
        <Self as Kernel<D>>::shape_and_deriv(q).0
    }

    #[inline(always)]
    fn shape_deriv(q: f64) -> f64 {
        <Self as Kernel<D>>::shape_and_deriv(q).1
    }

    #[inline(always)]
    fn shape_and_deriv(q: f64) -> (f64, f64) {
        let q2 = q * q;
        // 115/8 − 15q² + 6q⁴
        let inner = (
            115.0 / 8.0 + q2 * (-15.0 + 6.0 * q2),
            q * (-30.0 + 24.0 * q2),
        );
        let (a, b) = (tp(2.5, q), tp(1.5, q));
        let (a3, b3) = (a * a * a, b * b * b);
        let outer = (a3 * a - 5.0 * (b3 * b), -4.0 * a3 + 20.0 * b3);
        // Both pieces and a select: no branch in a loop over pairs.
        let near = q < 0.5;
        (
            select(near, inner.0, outer.0),
            select(near, inner.1, outer.1),
        )
    }
}

impl<const D: usize> Kernel<D> for QuinticSpline {
    const NAME: &'static str = "m6";
    const SUPPORT: f64 = 3.0;
    const DEFAULT_ETA: f64 = 1.0;
    const KNOTS: &'static [f64] = &[1.0, 2.0, 3.0];
    const SIGMA: f64 = [1.0 / 120.0, 7.0 / (478.0 * PI), 1.0 / (120.0 * PI)][dim_index(D)];
    // Closed forms 1/2, 2771/2868, 7/5.
    const SECOND_MOMENT: f64 = [0.5, 2771.0 / 2868.0, 7.0 / 5.0][dim_index(D)];

    #[inline(always)]
    fn shape(q: f64) -> f64 {
        <Self as Kernel<D>>::shape_and_deriv(q).0
    }

    #[inline(always)]
    fn shape_deriv(q: f64) -> f64 {
        <Self as Kernel<D>>::shape_and_deriv(q).1
    }

    #[inline(always)]
    fn shape_and_deriv(q: f64) -> (f64, f64) {
        let q2 = q * q;
        // 66 − 60q² + 30q⁴ − 10q⁵
        let inner = (
            66.0 + q2 * (-60.0 + q2 * (30.0 - 10.0 * q)),
            q * (-120.0 + q2 * (120.0 - 50.0 * q)),
        );
        let (a, b) = (tp(3.0, q), tp(2.0, q));
        let (a4, b4) = ((a * a) * (a * a), (b * b) * (b * b));
        let outer = (a4 * a - 6.0 * (b4 * b), -5.0 * a4 + 30.0 * b4);
        // Both pieces and a select: no branch in a loop over pairs.
        let near = q < 1.0;
        (
            select(near, inner.0, outer.0),
            select(near, inner.1, outer.1),
        )
    }
}
