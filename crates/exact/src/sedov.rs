//! Sedov–Taylor point blast in planar (d = 1), cylindrical (d = 2) and
//! spherical (d = 3) geometry, uniform ambient density ρ0, zero ambient
//! pressure, any γ > 1 (Sedov 1959, ch. IV; Kamm & Timmes 2007,
//! LA-UR-07-2849).
//!
//! # Method
//!
//! With R(t) = ξ0 (E t²/ρ0)^(1/(d+2)), n = 2/(d+2) (so Ṙ = n R/t) and
//! ξ = r/R, the flow is self-similar:
//! u = Ṙ U(ξ), ρ = ρ0 G(ξ), P = ρ0 Ṙ² Π(ξ). Substituted into the Euler
//! equations (continuity, momentum, entropy) this gives
//!
//! * (U − ξ) G′ + G (U′ + (d−1) U/ξ) = 0,
//! * (n−1)/n U + (U − ξ) U′ + Π′/G = 0,
//! * 2(n−1)/n + (U − ξ) Π′/Π − γ (U − ξ) G′/G = 0,
//!
//! (Sedov 1959, ch. IV §5, eqs. 5.2 in these variables), with the
//! strong-shock Rankine–Hugoniot values at ξ = 1: G = (γ+1)/(γ−1),
//! U = Π = 2/(γ+1). They are integrated from the shock inward in
//! s = ln ξ for (φ = U/ξ, ln G, ln Π), which stays smooth down to the
//! singular centre (φ → 1/γ, G ∝ ξ^(d/(γ−1)), Π → const), by classical
//! fourth-order Runge–Kutta with a fixed step h ≤ 2⁻¹⁰ (global error O(h⁴)).
//! Z = γΠ/(Gξ²) is eliminated with Sedov's energy integral, which turns
//! φ(s) into an autonomous scalar ODE whose centre fixed point attracts the
//! inward integration (integrating the full 3-variable system instead
//! amplifies the step error like ξ^(−d) towards the centre). The table stops
//! at ξ_c = 10^(−14/d), below which the leading-order centre asymptotics
//! are used; the energy inside ξ_c (a fraction ~1e-14) is added in closed
//! form from the same asymptotics.
//!
//! The blast energy (Kamm & Timmes 2007, section 2)
//! E = ∫ (½ρu² + P/(γ−1)) dV fixes ξ0: E = α ρ0 R^(d+2)/t² with
//! α = n² σ_d ∫₀¹ (½ G U² + Π/(γ−1)) ξ^(d−1) dξ and ξ0 = α^(−1/(d+2)).
//! The volume element is dV = σ_d r^(d−1) dr with σ_1 = 2, σ_2 = 2π,
//! σ_3 = 4π. **Planar convention:** E is the energy per unit area of the
//! plane *of the whole blast*, which is symmetric about x = 0 and spans
//! −R < x < R (hence σ_1 = 2).

use crate::error::{self, ExactError};
use crate::RadialState;

/// Base step in s = ln ξ.
const BASE_STEP: f64 = 1.0 / 1024.0;
/// Largest step times the fastest decay rate 2 + d/(γ−1) (keeps RK4's
/// relative local error in the stiff mode below 1e-9 for γ close to 1).
const STIFF_STEP: f64 = 0.05;
/// Most RK4 steps of the similarity table (its two vectors then take
/// 48 MiB): γ closer to 1 than this allows, γ − 1 ≲ d/1500, is refused
/// rather than tabulated with billions of steps.
const MAX_STEPS: f64 = (1u64 << 20) as f64;
/// Fraction ξ_c^d of the blast volume left to the centre asymptotics.
const CENTRE_VOLUME: f64 = 1e-14;

/// The Sedov–Taylor blast: similarity profile computed once, evaluated at
/// any (r, t) in O(1).
#[derive(Debug, Clone, PartialEq)]
pub struct Sedov {
    d: usize,
    gamma: f64,
    e: f64,
    rho0: f64,
    alpha: f64,
    xi0: f64,
    /// Step in s between table nodes (nodes at s_i = −i h).
    h: f64,
    /// (φ, ln G, ln Π) at the nodes.
    y: Vec<[f64; 3]>,
    /// d/ds of (φ, ln G, ln Π) at the nodes.
    dy: Vec<[f64; 3]>,
}

/// Right-hand side d/ds of (φ, ln G, ln Π) and the energy integrand
/// (½ G φ² ξ² + Π/(γ−1)) ξ^d (the integrand of α/(n² σ_d) in s).
///
/// Z = γΠ/(Gξ²) is eliminated with the energy integral of the blast
/// (Sedov 1959, ch. IV §11; the same relation underlies the closed form of
/// Kamm & Timmes 2007, written there in their variable V = nφ):
/// the energy inside every similarity sphere ξ = const is constant, so
/// (½GU² + Π/(γ−1))(ξ − U) = Π U, i.e.
/// Z = γ(γ−1) φ² (1 − φ) / (2(γφ − 1)).
fn rhs(d: f64, gamma: f64, s: f64, y: &[f64; 3]) -> ([f64; 3], f64) {
    let k = -0.5 * d; // (n − 1)/n
    let [phi, ln_g, ln_p] = *y;
    // ζ = 1/Z = G ξ²/(γ Π) from Sedov's energy integral (below): exact on
    // the blast solution, and it makes φ(s) an autonomous scalar ODE that is
    // stable when integrated inward (its fixed point φ = 1/γ attracts).
    let zeta =
        (2.0 * (gamma * phi - 1.0) / (gamma * (gamma - 1.0) * phi * phi * (1.0 - phi))).max(0.0);
    let num = -k * phi * (phi - 1.0) * zeta + (d - 1.0) * phi + 2.0 * k / gamma;
    let den = (phi - 1.0) * (phi - 1.0) * zeta - 1.0;
    let du = num / den; // U′(ξ)
    let dphi = du - phi;
    let dln_g = -(du + (d - 1.0) * phi) / (phi - 1.0);
    let dln_p = gamma * dln_g - 2.0 * k / (phi - 1.0);
    let xi = s.exp();
    let g = ln_g.exp();
    let integrand = (0.5 * g * phi * phi * xi * xi + ln_p.exp() / (gamma - 1.0)) * xi.powf(d);
    ([dphi, dln_g, dln_p], integrand)
}

fn axpy(y: &[f64; 3], a: f64, k: &[f64; 3]) -> [f64; 3] {
    [y[0] + a * k[0], y[1] + a * k[1], y[2] + a * k[2]]
}

impl Sedov {
    /// Builds the blast in dimension `d` (1, 2, 3) for ratio of specific
    /// heats `gamma` > 1, blast energy `e` > 0 (per unit area of the plane
    /// for d = 1, per unit length of the axis for d = 2) and ambient density
    /// `rho0` > 0.
    pub fn new(d: usize, gamma: f64, e: f64, rho0: f64) -> Result<Self, ExactError> {
        Self::with_step(d, gamma, e, rho0, BASE_STEP)
    }

    pub(crate) fn with_step(
        d: usize,
        gamma: f64,
        e: f64,
        rho0: f64,
        base_step: f64,
    ) -> Result<Self, ExactError> {
        let d = error::dimension(d)?;
        let gamma = error::gamma(gamma)?;
        let e = error::positive("e", e)?;
        let rho0 = error::positive("rho0", rho0)?;
        let df = d as f64;
        let lambda = 2.0 + df / (gamma - 1.0);
        let s_c = CENTRE_VOLUME.ln() / df;
        let steps = (-s_c / base_step.min(STIFF_STEP / lambda)).ceil();
        if steps.is_nan() || steps > MAX_STEPS {
            return Err(ExactError::InvalidParameter {
                field: "gamma",
                value: gamma,
                requirement: "far enough above 1 (gamma - 1 > d/1500) for the stiff similarity ODE to be tabulated",
            });
        }
        let steps = steps as usize;
        let h = -s_c / steps as f64;
        let mut y = Vec::with_capacity(steps + 1);
        let mut dy = Vec::with_capacity(steps + 1);
        let mut state = [
            2.0 / (gamma + 1.0),
            ((gamma + 1.0) / (gamma - 1.0)).ln(),
            (2.0 / (gamma + 1.0)).ln(),
        ];
        // ∫ integrand ds over [s_c, 0], accumulated by the same RK4 stages.
        let mut integral = 0.0;
        let (mut f, mut q) = rhs(df, gamma, 0.0, &state);
        for i in 0..steps {
            let s = -(i as f64) * h;
            y.push(state);
            dy.push(f);
            // One RK4 step of size −h.
            let (k2, q2) = rhs(df, gamma, s - 0.5 * h, &axpy(&state, -0.5 * h, &f));
            let (k3, q3) = rhs(df, gamma, s - 0.5 * h, &axpy(&state, -0.5 * h, &k2));
            let (k4, q4) = rhs(df, gamma, s - h, &axpy(&state, -h, &k3));
            for c in 0..3 {
                state[c] -= h / 6.0 * (f[c] + 2.0 * k2[c] + 2.0 * k3[c] + k4[c]);
            }
            integral += h / 6.0 * (q + 2.0 * q2 + 2.0 * q3 + q4);
            (f, q) = rhs(df, gamma, s - h, &state);
            let ok = state.iter().chain(f.iter()).all(|v| v.is_finite())
                && state[0] < 1.0
                && state[0] > 0.0;
            if !ok {
                return Err(ExactError::Integration {
                    xi: (s - h).exp(),
                    reason: "similarity variables left 0 < U/xi < 1 or became non-finite",
                });
            }
        }
        y.push(state);
        dy.push(f);
        // Centre asymptotics below ξ_c: φ and ln Π frozen, ln G linear in s
        // with slope g; the integrand is then Π/(γ−1) ξ^d + ½ G φ² ξ^(d+2).
        let [phi_c, ln_g_c, ln_p_c] = state;
        let slope_g = f[1];
        let xi_c = s_c.exp();
        let tail = ln_p_c.exp() / (gamma - 1.0) * xi_c.powf(df) / df
            + 0.5 * ln_g_c.exp() * phi_c * phi_c * xi_c.powf(df + 2.0) / (slope_g + df + 2.0);
        let integral = integral + tail;
        let n = 2.0 / (df + 2.0);
        let sigma = match d {
            1 => 2.0,
            2 => 2.0 * std::f64::consts::PI,
            _ => 4.0 * std::f64::consts::PI,
        };
        let alpha = n * n * sigma * integral;
        let xi0 = alpha.powf(-1.0 / (df + 2.0));
        Ok(Self {
            d,
            gamma,
            e,
            rho0,
            alpha,
            xi0,
            h,
            y,
            dy,
        })
    }

    /// Dimension d.
    pub fn dimension(&self) -> usize {
        self.d
    }

    /// Ratio of specific heats γ.
    pub fn gamma(&self) -> f64 {
        self.gamma
    }

    /// Blast energy E.
    pub fn energy(&self) -> f64 {
        self.e
    }

    /// Ambient density ρ0.
    pub fn rho0(&self) -> f64 {
        self.rho0
    }

    /// Energy constant α = E t²/(ρ0 R^(d+2)) (the α of Kamm & Timmes 2007,
    /// section 2, with this module's planar convention σ_1 = 2).
    pub fn alpha(&self) -> f64 {
        self.alpha
    }

    /// ξ0 = α^(−1/(d+2)) in R(t) = ξ0 (E t²/ρ0)^(1/(d+2)).
    pub fn xi0(&self) -> f64 {
        self.xi0
    }

    fn check_time(t: f64) -> Result<f64, ExactError> {
        error::positive("t", t)
    }

    fn radius_unchecked(&self, t: f64) -> f64 {
        self.xi0 * (self.e * t * t / self.rho0).powf(1.0 / (self.d as f64 + 2.0))
    }

    /// Shock radius R(t) = ξ0 (E t²/ρ0)^(1/(d+2)) (Sedov 1959, ch. IV §11),
    /// t > 0.
    pub fn shock_radius(&self, t: f64) -> Result<f64, ExactError> {
        let t = Self::check_time(t)?;
        Ok(self.radius_unchecked(t))
    }

    /// Shock speed Ṙ = (2/(d+2)) R/t, t > 0.
    pub fn shock_speed(&self, t: f64) -> Result<f64, ExactError> {
        let t = Self::check_time(t)?;
        Ok(2.0 / (self.d as f64 + 2.0) * self.radius_unchecked(t) / t)
    }

    /// Similarity variables (U/ξ, G, Π) at ξ = r/R ∈ (0, 1], by cubic
    /// Hermite interpolation of the RK4 table (interpolation error
    /// ~h⁴/384 ≈ 2e-15 relative).
    fn similarity(&self, xi: f64) -> (f64, f64, f64) {
        let s = xi.ln();
        let x = -s / self.h;
        let last = self.y.len() - 1;
        if x >= last as f64 {
            // Centre asymptotics.
            let ds = s + last as f64 * self.h;
            let [phi, ln_g, ln_p] = self.y[last];
            let slope = self.dy[last][1];
            return (phi, (ln_g + slope * ds).exp(), ln_p.exp());
        }
        let i = (x.floor() as usize).min(last - 1);
        let t = x - i as f64; // in [0, 1], s = s_i − t h
        let (h00, h10, h01, h11) = (
            (1.0 + 2.0 * t) * (1.0 - t) * (1.0 - t),
            t * (1.0 - t) * (1.0 - t),
            t * t * (3.0 - 2.0 * t),
            t * t * (t - 1.0),
        );
        let mut out = [0.0; 3];
        for (c, o) in out.iter_mut().enumerate() {
            // d/dt = −h d/ds.
            *o = h00 * self.y[i][c]
                + h10 * (-self.h) * self.dy[i][c]
                + h01 * self.y[i + 1][c]
                + h11 * (-self.h) * self.dy[i + 1][c];
        }
        (out[0], out[1].exp(), out[2].exp())
    }

    /// Density, radial velocity and pressure at radius `r` ≥ 0 (|x| for
    /// d = 1) and time `t` > 0. Ahead of the shock (r > R) the ambient gas
    /// (ρ0, 0, 0); at r = R the post-shock state; at r = 0 the centre limit
    /// (ρ = 0, v = 0 and the finite central pressure).
    pub fn profile(&self, r: f64, t: f64) -> Result<RadialState, ExactError> {
        let t = Self::check_time(t)?;
        let r = error::non_negative("r", r)?;
        let big_r = self.radius_unchecked(t);
        if r > big_r {
            return Ok(RadialState {
                rho: self.rho0,
                v: 0.0,
                p: 0.0,
            });
        }
        let r_dot = 2.0 / (self.d as f64 + 2.0) * big_r / t;
        let xi = r / big_r;
        let (phi, g, pi) = if xi > 0.0 {
            self.similarity(xi)
        } else {
            let last = self.y.len() - 1;
            (self.y[last][0], 0.0, self.y[last][2].exp())
        };
        Ok(RadialState {
            rho: self.rho0 * g,
            v: r_dot * phi * xi,
            p: self.rho0 * r_dot * r_dot * pi,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Halving the RK4 step changes α by its O(h⁴) error only. With
    /// h = 2⁻¹⁰ and rates up to λ = 2 + d/(γ−1) ≈ 10 behind the shock the
    /// error estimate is h⁴λ⁵/120 ≈ 1e-9; the test asserts that bound
    /// (observed up to 1e-11), far below the 1e-6 the energy check needs.
    #[test]
    fn alpha_converged_in_step() {
        for d in 1..=3 {
            for gamma in [1.4, 5.0 / 3.0, 3.0] {
                let a = Sedov::with_step(d, gamma, 1.0, 1.0, BASE_STEP)
                    .unwrap()
                    .alpha;
                let b = Sedov::with_step(d, gamma, 1.0, 1.0, BASE_STEP / 2.0)
                    .unwrap()
                    .alpha;
                let c = Sedov::with_step(d, gamma, 1.0, 1.0, 1.0 / 64.0)
                    .unwrap()
                    .alpha;
                println!(
                    "d {d} gamma {gamma:.4}: alpha {a:.15}, change on halving {:.1e}",
                    (a - b) / a
                );
                assert!(
                    ((a - b) / a).abs() < 1e-9,
                    "d {d} gamma {gamma}: {a} vs {b}"
                );
                // ...and the step matters at all: a coarse step is visibly off
                // by more than the fine-step difference (the test can fail).
                assert!((c - b).abs() > (a - b).abs());
            }
        }
    }
}
