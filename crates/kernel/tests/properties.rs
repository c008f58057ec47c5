//! Property tests over random kernels, dimensions, separations and
//! smoothing lengths.

use hydrokit_kernel::{Kernel, KernelKind, KernelVisitor};
use nalgebra::SVector;
use proptest::prelude::*;

fn any_kind() -> impl Strategy<Value = KernelKind> {
    (0..KernelKind::ALL.len()).prop_map(|i| KernelKind::ALL[i])
}

proptest! {
    // Failures print the minimal input; nothing is written beside the tests.
    #![proptest_config(ProptestConfig {
        cases: 2000,
        failure_persistence: None,
        ..ProptestConfig::default()
    })]

    /// W ≥ 0 and finite; W > 0 strictly inside the support and 0 outside;
    /// ∂W/∂r ≤ 0 (every built-in kernel decreases monotonically).
    #[test]
    fn sign_support_and_monotonicity(
        kind in any_kind(), dim in 1usize..=3, x in 0.0..1.3f64, h in 1e-3..1e3f64,
    ) {
        let q = x * kind.support();
        let v = kind.evaluate(dim, q * h, h).unwrap();
        prop_assert!(v.w.is_finite() && v.dw_dr.is_finite() && v.dw_dh.is_finite());
        prop_assert!(v.w >= 0.0);
        if q < kind.support() {
            prop_assert!(v.w > 0.0, "W = 0 at q = {} < support", q);
        } else {
            prop_assert_eq!(v.w, 0.0);
            prop_assert_eq!(v.dw_dr, 0.0);
            prop_assert_eq!(v.dw_dh, 0.0);
        }
        prop_assert!(v.dw_dr <= 0.0);
    }

    /// W(λr, λh) = λ^-d W(r, h) and ∂W/∂r(λr, λh) = λ^-(d+1) ∂W/∂r(r, h):
    /// the kernel depends on r only through q = r/h. q = r/h carries a
    /// rounding error of ~2ε, which W amplifies by its condition number
    /// |d ln W / d ln q| = |r W'/W| (large near the support, where W ∝ t^n
    /// with t → 0); the tolerance is that amplified round-off.
    #[test]
    fn scaling(
        kind in any_kind(), dim in 1usize..=3, x in 0.0..1.0f64,
        h in 1e-2..1e2f64, lambda in 1e-3..1e3f64,
    ) {
        let r = x * kind.support() * h;
        let a = kind.evaluate(dim, r, h).unwrap();
        let b = kind.evaluate(dim, lambda * r, lambda * h).unwrap();
        let l = lambda.powi(dim as i32);
        let cond = (r * a.dw_dr / a.w).abs();
        let tol = 1e-13 + 32.0 * f64::EPSILON * (1.0 + cond);
        prop_assert!((b.w * l - a.w).abs() <= tol * a.w.abs(), "W: cond {}", cond);
        prop_assert!(
            (b.dw_dr * l * lambda - a.dw_dr).abs() <= tol * a.dw_dr.abs(),
            "dW/dr: cond {}", cond
        );
    }

    /// ∂W/∂h = −(d W + r ∂W/∂r)/h at random points, to round-off of its terms.
    #[test]
    fn dw_dh_identity(kind in any_kind(), dim in 1usize..=3, x in 0.0..1.2f64, h in 1e-3..1e3f64) {
        let r = x * kind.support() * h;
        let v = kind.evaluate(dim, r, h).unwrap();
        let d = dim as f64;
        let scale = (d * v.w.abs() + r * v.dw_dr.abs()) / h;
        prop_assert!((v.dw_dh + (d * v.w + r * v.dw_dr) / h).abs() <= 1e-13 * scale.max(1e-300));
    }

    /// ∇W is antiparallel to r_ij, has length |∂W/∂r|, and is antisymmetric
    /// in i ↔ j, in every dimension.
    #[test]
    fn gradient_geometry(
        kind in any_kind(), dim in 1usize..=3,
        dir in prop::array::uniform3(prop_oneof![-1.0..-0.05f64, 0.05..1.0f64]), x in 0.01..1.2f64, h in 1e-2..1e2f64,
    ) {
        let r = x * kind.support() * h;
        let ok = match dim {
            1 => kind.dispatch::<1, _>(Geometry { dir, r, h }),
            2 => kind.dispatch::<2, _>(Geometry { dir, r, h }),
            _ => kind.dispatch::<3, _>(Geometry { dir, r, h }),
        };
        prop_assert!(ok.is_ok(), "{}", ok.unwrap_err());
    }
}

struct Geometry {
    dir: [f64; 3],
    r: f64,
    h: f64,
}

impl<const D: usize> KernelVisitor<D> for Geometry {
    type Output = Result<(), String>;
    fn visit<K: Kernel<D>>(self, k: K) -> Result<(), String> {
        let unit = SVector::<f64, D>::from_fn(|i, _| self.dir[i]).normalize();
        let dx = unit * self.r;
        let g = k.grad_w(&dx, self.r, self.h);
        let dwdr = k.dw_dr(self.r, self.h);
        let tol = 1e-13 * dwdr.abs() + 1e-300;
        if (g.norm() - dwdr.abs()).abs() > tol {
            return Err(format!("|∇W| = {} but |∂W/∂r| = {}", g.norm(), dwdr.abs()));
        }
        if (g + unit * dwdr.abs()).norm() > tol {
            return Err(format!("∇W = {g:?} not antiparallel to {unit:?}"));
        }
        if k.grad_w(&-dx, self.r, self.h) != -g {
            return Err("∇W not antisymmetric".into());
        }
        Ok(())
    }
}
