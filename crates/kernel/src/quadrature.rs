//! Radial moments of a kernel by Gauss–Legendre quadrature.
//!
//! ∫ r^p W(r, h) dV = S_d ∫_0^{SUPPORT·h} r^(p+d−1) W(r, h) dr, with S_d the
//! area of the unit sphere. The radial integral is split at the kernel's
//! knots, so on each piece the integrand is a polynomial and a Gauss–Legendre
//! rule of enough points is exact to round-off; the pieces are subdivided
//! further so that a user-written, non-polynomial kernel is still integrated
//! accurately.

use crate::{unit_sphere_area, Kernel};

/// Nodes and weights of the n-point Gauss–Legendre rule on [−1, 1], found by
/// Newton's iteration on the Legendre polynomial P_n (Abramowitz & Stegun
/// 25.4.29); exact for polynomials of degree ≤ 2n − 1.
pub fn gauss_legendre(n: usize) -> (Vec<f64>, Vec<f64>) {
    let mut nodes = vec![0.0; n];
    let mut weights = vec![0.0; n];
    for i in 0..n.div_ceil(2) {
        // Tricomi's initial guess for the i-th root (largest first).
        let mut x = (std::f64::consts::PI * (i as f64 + 0.75) / (n as f64 + 0.5)).cos();
        let mut dp = 1.0;
        for _ in 0..100 {
            let (p, d) = legendre(n, x);
            dp = d;
            let step = p / d;
            x -= step;
            if step.abs() < 1e-15 {
                break;
            }
        }
        let (_, d) = legendre(n, x);
        if d.is_finite() {
            dp = d;
        }
        let w = 2.0 / ((1.0 - x * x) * dp * dp);
        nodes[i] = -x;
        nodes[n - 1 - i] = x;
        weights[i] = w;
        weights[n - 1 - i] = w;
    }
    (nodes, weights)
}

/// P_n(x) and P_n'(x) by the three-term recurrence.
fn legendre(n: usize, x: f64) -> (f64, f64) {
    let (mut p0, mut p1) = (1.0, x);
    if n == 0 {
        return (1.0, 0.0);
    }
    for k in 2..=n {
        let k = k as f64;
        let p2 = ((2.0 * k - 1.0) * x * p1 - (k - 1.0) * p0) / k;
        p0 = p1;
        p1 = p2;
    }
    let dp = n as f64 * (x * p1 - p0) / (x * x - 1.0);
    (p1, dp)
}

/// Points per sub-interval: exact for the polynomial pieces of every
/// built-in kernel times r^(p+d−1) up to degree 31.
const POINTS: usize = 16;
/// Sub-intervals per polynomial piece.
const SUBDIVISIONS: usize = 8;

/// ∫ r^p W(r, h = 1) dV over all space in `D` dimensions, i.e. the p-th
/// radial moment in units of h^p. `p = 0` is the normalisation (1 for a
/// correctly normalised kernel), `p = 2` the squared width, compared with
/// [`Kernel::SECOND_MOMENT`].
pub fn radial_moment<K: Kernel<D>, const D: usize>(kernel: &K, p: i32) -> f64 {
    let (x, w) = gauss_legendre(POINTS);
    let mut edges = vec![0.0];
    edges.extend_from_slice(K::KNOTS);
    let mut sum = 0.0;
    for piece in edges.windows(2) {
        let width = (piece[1] - piece[0]) / SUBDIVISIONS as f64;
        for s in 0..SUBDIVISIONS {
            let a = piece[0] + s as f64 * width;
            let half = 0.5 * width;
            let mid = a + half;
            for (xi, wi) in x.iter().zip(&w) {
                let r = mid + half * xi;
                sum += half * wi * r.powi(p + D as i32 - 1) * kernel.w(r, 1.0);
            }
        }
    }
    unit_sphere_area(D) * sum
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn gauss_legendre_is_exact_to_degree_2n_minus_1() {
        for n in [1, 2, 5, 8, 16] {
            let (x, w) = gauss_legendre(n);
            for deg in 0..2 * n {
                let num: f64 = x.iter().zip(&w).map(|(x, w)| w * x.powi(deg as i32)).sum();
                let exact = if deg % 2 == 1 {
                    0.0
                } else {
                    2.0 / (deg as f64 + 1.0)
                };
                assert!(
                    (num - exact).abs() < 1e-14,
                    "n={n} deg={deg}: {num} vs {exact}"
                );
            }
            // and not beyond: x^(2n) is integrated with an error.
            let num: f64 = x
                .iter()
                .zip(&w)
                .map(|(x, w)| w * x.powi(2 * n as i32))
                .sum();
            assert!((num - 2.0 / (2.0 * n as f64 + 1.0)).abs() > 1e-12);
        }
    }
}
