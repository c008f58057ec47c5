//! Wendland kernels C2, C4 and C6 (Wendland 1995; Dehnen & Aly 2012,
//! MNRAS 425, 1068, Table 1), support 2h.
//!
//! With s = q/2 = r/H, H = 2h, the shapes are Dehnen & Aly's φ(s) and the
//! normalisations their C/2^d. Wendland's functions depend on the dimension:
//! the 1-D ones, (1 − s)³(1 + 3s) and so on, are positive definite only in
//! one dimension, while 2-D and 3-D share the next-higher family. The branch
//! on `D` is on a constant and is folded away when the kernel is monomorphised.

use crate::{dim_index, Kernel};
use std::f64::consts::PI;

/// Wendland C2, support 2h.
///
/// 1-D: φ = (1 − s)³(1 + 3s), σ = 5/8; 2-D/3-D: φ = (1 − s)⁴(1 + 4s),
/// σ = 7/(4π), 21/(16π) (Dehnen & Aly 2012, Table 1, with H = 2h).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct WendlandC2;

/// Wendland C4, support 2h.
///
/// 1-D: φ = (1 − s)⁵(1 + 5s + 8s²), σ = 3/4; 2-D/3-D:
/// φ = (1 − s)⁶(1 + 6s + 35s²/3), σ = 9/(4π), 495/(256π)
/// (Dehnen & Aly 2012, Table 1, with H = 2h).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct WendlandC4;

/// Wendland C6, support 2h.
///
/// 1-D: φ = (1 − s)⁷(1 + 7s + 19s² + 21s³), σ = 55/64; 2-D/3-D:
/// φ = (1 − s)⁸(1 + 8s + 25s² + 32s³), σ = 39/(14π), 1365/(512π)
/// (Dehnen & Aly 2012, Table 1, with H = 2h).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct WendlandC6;

/// s = q/2 and t = (1 − s)_+ for a Wendland kernel of support 2h.
#[inline(always)]
fn st(q: f64) -> (f64, f64) {
    let s = 0.5 * q;
    (s, (1.0 - s).max(0.0))
}

impl<const D: usize> Kernel<D> for WendlandC2 {
    const NAME: &'static str = "wendland-c2";
    const SUPPORT: f64 = 2.0;
    const DEFAULT_ETA: f64 = 1.3;
    const KNOTS: &'static [f64] = &[2.0];
    const SIGMA: f64 = [5.0 / 8.0, 7.0 / (4.0 * PI), 21.0 / (16.0 * PI)][dim_index(D)];
    // Closed forms 8/21, 5/9, 4/5.
    const SECOND_MOMENT: f64 = [8.0 / 21.0, 5.0 / 9.0, 4.0 / 5.0][dim_index(D)];

    #[inline(always)]
    fn shape(q: f64) -> f64 {
        let (s, t) = st(q);
        if D == 1 {
            t * t * t * (1.0 + 3.0 * s)
        } else {
            let t2 = t * t;
            t2 * t2 * (1.0 + 4.0 * s)
        }
    }

    #[inline(always)]
    fn shape_deriv(q: f64) -> f64 {
        // dφ/ds = −12 s t² (1-D), −20 s t³ (2-D/3-D); df/dq = ½ dφ/ds.
        let (s, t) = st(q);
        if D == 1 {
            -6.0 * s * t * t
        } else {
            -10.0 * s * t * t * t
        }
    }

    #[inline(always)]
    fn shape_and_deriv(q: f64) -> (f64, f64) {
        let (s, t) = st(q);
        let t2 = t * t;
        if D == 1 {
            (t2 * t * (1.0 + 3.0 * s), -6.0 * s * t2)
        } else {
            let t3 = t2 * t;
            (t3 * t * (1.0 + 4.0 * s), -10.0 * s * t3)
        }
    }
}

impl<const D: usize> Kernel<D> for WendlandC4 {
    const NAME: &'static str = "wendland-c4";
    const SUPPORT: f64 = 2.0;
    const DEFAULT_ETA: f64 = 1.5;
    const KNOTS: &'static [f64] = &[2.0];
    const SIGMA: f64 = [3.0 / 4.0, 9.0 / (4.0 * PI), 495.0 / (256.0 * PI)][dim_index(D)];
    // Closed forms 4/15, 14/33, 8/13.
    const SECOND_MOMENT: f64 = [4.0 / 15.0, 14.0 / 33.0, 8.0 / 13.0][dim_index(D)];

    #[inline(always)]
    fn shape(q: f64) -> f64 {
        let (s, t) = st(q);
        let t2 = t * t;
        if D == 1 {
            t2 * t2 * t * (1.0 + s * (5.0 + 8.0 * s))
        } else {
            t2 * t2 * t2 * (1.0 + s * (6.0 + (35.0 / 3.0) * s))
        }
    }

    #[inline(always)]
    fn shape_deriv(q: f64) -> f64 {
        // dφ/ds = −14 s (1 + 4s) t⁴ (1-D), −(56/3) s (1 + 5s) t⁵ (2-D/3-D).
        let (s, t) = st(q);
        let t2 = t * t;
        if D == 1 {
            -7.0 * s * (1.0 + 4.0 * s) * (t2 * t2)
        } else {
            -(28.0 / 3.0) * s * (1.0 + 5.0 * s) * (t2 * t2 * t)
        }
    }

    #[inline(always)]
    fn shape_and_deriv(q: f64) -> (f64, f64) {
        let (s, t) = st(q);
        let t2 = t * t;
        let t4 = t2 * t2;
        if D == 1 {
            (
                t4 * t * (1.0 + s * (5.0 + 8.0 * s)),
                -7.0 * s * (1.0 + 4.0 * s) * t4,
            )
        } else {
            let t5 = t4 * t;
            (
                t5 * t * (1.0 + s * (6.0 + (35.0 / 3.0) * s)),
                -(28.0 / 3.0) * s * (1.0 + 5.0 * s) * t5,
            )
        }
    }
}

impl<const D: usize> Kernel<D> for WendlandC6 {
    const NAME: &'static str = "wendland-c6";
    const SUPPORT: f64 = 2.0;
    const DEFAULT_ETA: f64 = 1.6;
    const KNOTS: &'static [f64] = &[2.0];
    const SIGMA: f64 = [55.0 / 64.0, 39.0 / (14.0 * PI), 1365.0 / (512.0 * PI)][dim_index(D)];
    // Closed forms 8/39, 12/35, 1/2.
    const SECOND_MOMENT: f64 = [8.0 / 39.0, 12.0 / 35.0, 0.5][dim_index(D)];

    #[inline(always)]
    fn shape(q: f64) -> f64 {
        let (s, t) = st(q);
        let t2 = t * t;
        let t4 = t2 * t2;
        if D == 1 {
            t4 * t2 * t * (1.0 + s * (7.0 + s * (19.0 + 21.0 * s)))
        } else {
            t4 * t4 * (1.0 + s * (8.0 + s * (25.0 + 32.0 * s)))
        }
    }

    #[inline(always)]
    fn shape_deriv(q: f64) -> f64 {
        // dφ/ds = −6 s (3 + 18s + 35s²) t⁶ (1-D), −22 s (1 + 7s + 16s²) t⁷ (2-D/3-D).
        let (s, t) = st(q);
        let t2 = t * t;
        let t6 = t2 * t2 * t2;
        if D == 1 {
            -3.0 * s * (3.0 + s * (18.0 + 35.0 * s)) * t6
        } else {
            -11.0 * s * (1.0 + s * (7.0 + 16.0 * s)) * (t6 * t)
        }
    }

    #[inline(always)]
    fn shape_and_deriv(q: f64) -> (f64, f64) {
        let (s, t) = st(q);
        let t2 = t * t;
        let t6 = t2 * t2 * t2;
        if D == 1 {
            (
                t6 * t * (1.0 + s * (7.0 + s * (19.0 + 21.0 * s))),
                -3.0 * s * (3.0 + s * (18.0 + 35.0 * s)) * t6,
            )
        } else {
            let t7 = t6 * t;
            (
                t7 * t * (1.0 + s * (8.0 + s * (25.0 + 32.0 * s))),
                -11.0 * s * (1.0 + s * (7.0 + 16.0 * s)) * t7,
            )
        }
    }
}
