//! Slope limiters and the WENO5 face reconstruction.

/// A slope limiter for piecewise-linear (MUSCL) reconstruction. Each takes
/// the backward and forward undivided differences a = u_i − u_{i−1},
/// b = u_{i+1} − u_i and returns the limited slope Δ_i (undivided), zero at
/// an extremum (ab ≤ 0). All four lie in Sweby's (1984) second-order TVD
/// region, minmod on its lower edge and superbee on its upper edge.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Limiter {
    /// minmod(a, b) (Roe 1986): the most diffusive.
    Minmod,
    /// Monotonised central, minmod(2a, (a+b)/2, 2b) (van Leer 1977).
    Mc,
    /// van Leer's harmonic limiter 2ab/(a+b) (van Leer 1974).
    VanLeer,
    /// Superbee, maxmod(minmod(2a, b), minmod(a, 2b)) (Roe 1985): the most
    /// compressive; steepens smooth profiles.
    Superbee,
}

impl Limiter {
    /// All four, for sweeps and tests.
    pub const ALL: [Limiter; 4] = [
        Limiter::Minmod,
        Limiter::Mc,
        Limiter::VanLeer,
        Limiter::Superbee,
    ];

    /// The limiter's name.
    pub fn name(self) -> &'static str {
        match self {
            Limiter::Minmod => "minmod",
            Limiter::Mc => "mc",
            Limiter::VanLeer => "van-leer",
            Limiter::Superbee => "superbee",
        }
    }

    /// The limited slope Δ_i from a = u_i − u_{i−1} and b = u_{i+1} − u_i:
    /// 0 if ab ≤ 0, else minmod(a, b) (Roe 1986), minmod(2a, (a+b)/2, 2b)
    /// (van Leer 1977), 2ab/(a+b) (van Leer 1974) or
    /// maxmod(minmod(2a, b), minmod(a, 2b)) (Roe 1985).
    #[inline(always)]
    pub fn slope(self, a: f64, b: f64) -> f64 {
        match self {
            Limiter::Minmod => MinmodSlope::slope(a, b),
            Limiter::Mc => McSlope::slope(a, b),
            Limiter::VanLeer => VanLeerSlope::slope(a, b),
            Limiter::Superbee => SuperbeeSlope::slope(a, b),
        }
    }
}

/// A limiter as a type, so a sweep picks it once and its loops carry no
/// dispatch; [`Limiter::slope`] delegates here, so each formula is written
/// once.
pub(crate) trait Slope: Copy + Send + Sync {
    /// The limited slope from a = u_i − u_{i−1}, b = u_{i+1} − u_i.
    fn slope(a: f64, b: f64) -> f64;
}

/// The shared form of the four limiters: s·φ(|a|, |b|) with s = sign(a),
/// 0 at an extremum (ab ≤ 0). Written as a select over a value computed in
/// every case, so vector loops stay branch-free; the result is the same.
#[inline(always)]
fn limited(a: f64, b: f64, phi: impl Fn(f64, f64) -> f64) -> f64 {
    let v = a.signum() * phi(a.abs(), b.abs());
    if a * b <= 0.0 {
        0.0
    } else {
        v
    }
}

/// minmod(a, b) (Roe 1986).
#[derive(Debug, Clone, Copy)]
pub(crate) struct MinmodSlope;
/// minmod(2a, (a+b)/2, 2b) (van Leer 1977).
#[derive(Debug, Clone, Copy)]
pub(crate) struct McSlope;
/// 2ab/(a+b) (van Leer 1974).
#[derive(Debug, Clone, Copy)]
pub(crate) struct VanLeerSlope;
/// maxmod(minmod(2a, b), minmod(a, 2b)) (Roe 1985).
#[derive(Debug, Clone, Copy)]
pub(crate) struct SuperbeeSlope;

impl Slope for MinmodSlope {
    #[inline(always)]
    fn slope(a: f64, b: f64) -> f64 {
        limited(a, b, |a, b| a.min(b))
    }
}
impl Slope for McSlope {
    #[inline(always)]
    fn slope(a: f64, b: f64) -> f64 {
        limited(a, b, |a, b| (2.0 * a).min(0.5 * (a + b)).min(2.0 * b))
    }
}
impl Slope for VanLeerSlope {
    #[inline(always)]
    fn slope(a: f64, b: f64) -> f64 {
        limited(a, b, |a, b| 2.0 * a * b / (a + b))
    }
}
impl Slope for SuperbeeSlope {
    #[inline(always)]
    fn slope(a: f64, b: f64) -> f64 {
        limited(a, b, |a, b| (2.0 * a).min(b).max(a.min(2.0 * b)))
    }
}

/// The WENO smoothness parameter ε of Jiang & Shu (1996), for data of
/// order unity (it is not scale-invariant: rescale u to O(1)).
pub const WENO_EPSILON: f64 = 1e-6;

/// Fifth-order WENO reconstruction (Jiang & Shu 1996, eqs. 2.10–2.17) of
/// the value at the face between `u0` and `u1` from the upwind-biased
/// stencil (u_{−2}, u_{−1}, u0, u1, u2) = (`um2`, `um1`, `u0`, `u1`, `u2`),
/// where u0 is the upwind cell. For flow in the −x direction pass the
/// mirrored stencil.
#[inline(always)]
pub fn weno5(um2: f64, um1: f64, u0: f64, u1: f64, u2: f64) -> f64 {
    // Candidate third-order values on the three sub-stencils.
    let q0 = (2.0 * um2 - 7.0 * um1 + 11.0 * u0) / 6.0;
    let q1 = (-um1 + 5.0 * u0 + 2.0 * u1) / 6.0;
    let q2 = (2.0 * u0 + 5.0 * u1 - u2) / 6.0;
    // Smoothness indicators β_k.
    let b0 =
        13.0 / 12.0 * (um2 - 2.0 * um1 + u0).powi(2) + 0.25 * (um2 - 4.0 * um1 + 3.0 * u0).powi(2);
    let b1 = 13.0 / 12.0 * (um1 - 2.0 * u0 + u1).powi(2) + 0.25 * (um1 - u1).powi(2);
    let b2 = 13.0 / 12.0 * (u0 - 2.0 * u1 + u2).powi(2) + 0.25 * (3.0 * u0 - 4.0 * u1 + u2).powi(2);
    // Non-linear weights from the linear ones (1/10, 6/10, 3/10).
    let a0 = 0.1 / (WENO_EPSILON + b0).powi(2);
    let a1 = 0.6 / (WENO_EPSILON + b1).powi(2);
    let a2 = 0.3 / (WENO_EPSILON + b2).powi(2);
    (a0 * q0 + a1 * q1 + a2 * q2) / (a0 + a1 + a2)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn limiters_vanish_at_extrema_and_match_their_definitions() {
        for l in Limiter::ALL {
            assert_eq!(l.slope(1.0, -1.0), 0.0);
            assert_eq!(l.slope(0.0, 3.0), 0.0);
            // Equal differences: every limiter returns the common slope.
            assert!((l.slope(0.5, 0.5) - 0.5).abs() < 1e-15, "{}", l.name());
            // Odd symmetry.
            assert_eq!(l.slope(-1.0, -3.0), -l.slope(1.0, 3.0));
        }
        assert_eq!(Limiter::Minmod.slope(1.0, 3.0), 1.0);
        assert_eq!(Limiter::Mc.slope(1.0, 3.0), 2.0);
        assert_eq!(Limiter::Mc.slope(1.0, 1.5), 1.25);
        assert_eq!(Limiter::VanLeer.slope(1.0, 3.0), 1.5);
        assert_eq!(Limiter::Superbee.slope(1.0, 3.0), 2.0);
        assert_eq!(Limiter::Superbee.slope(1.0, 1.5), 1.5);
    }

    #[test]
    fn weno5_face_value_is_fifth_order_on_smooth_averages() {
        // Cell averages of sin(x) on cells of width h centred at i h; the
        // exact face value at h/2 is sin(h/2). Away from critical points
        // the non-linear weights approach the linear ones fast enough for
        // the local error to scale as h^5 (ratio 32 per halving).
        let err = |h: f64| {
            let x0 = 0.3; // not a critical point of sin
            let avg = |i: f64| {
                let (a, b) = (x0 + (i - 0.5) * h, x0 + (i + 0.5) * h);
                (a.cos() - b.cos()) / h
            };
            let w = weno5(avg(-2.0), avg(-1.0), avg(0.0), avg(1.0), avg(2.0));
            (w - (x0 + 0.5 * h).sin()).abs()
        };
        let (e1, e2) = (err(0.1), err(0.05));
        let order = (e1 / e2).log2();
        assert!((order - 5.0).abs() < 0.3, "order {order} ({e1:e}, {e2:e})");
        // On a linear profile all three candidates agree: WENO is exact.
        let w = weno5(-2.0, -1.0, 0.0, 1.0, 2.0);
        assert!((w - 0.5).abs() < 1e-15);
        // At a step the weight of the stencil crossing it vanishes: no new
        // extremum from the face value.
        let w = weno5(0.0, 0.0, 0.0, 1.0, 1.0);
        assert!((0.0..=1.0).contains(&w), "{w}");
        assert!(w < 0.05, "{w}");
    }
}
