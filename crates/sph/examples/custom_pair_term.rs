//! A user-defined pair term plugged into hydrokit-sph's force loop through
//! the `PairTerm` trait, without touching the crates: a physical
//! (Navier–Stokes) shear viscosity in the form of Morris, Fox & Zhu (1997,
//! J. Comput. Phys. 136, 214),
//!
//!   dv_i/dt = Σ_j m_j (μ_i + μ_j)/(ρ_i ρ_j) · r_ij·∇_i W̄_ij/(r_ij² + ε h_ij²) · v_ij,
//!
//! with μ = ρν, W̄_ij = ½[W_ij(h_i) + W_ij(h_j)], ε = 0.01, and the heating
//! that balances its work, du_i/dt = −½ Σ_j m_j K_ij |v_ij|² (K_ij the
//! factor in front of v_ij above, symmetric in i and j).
//!
//! The test is the decay of a shear wave v_x = V sin(2πy) in a periodic
//! box, whose exact solution is v_x(y, t) = V e^(−νk²t) sin(ky), k = 2π:
//!
//! 1. at t = 0 the term's acceleration (the force pass with the term minus
//!    the pass without it) is compared with −νk² v_x, and its work is
//!    checked against its heating and its momentum against zero;
//! 2. the wave is then stepped with a kick-drift-kick leapfrog, the
//!    timestep the smaller of the Courant limit 0.25 h/c and the viscous
//!    limit 0.125 h²/ν (Morris et al. 1997), to one e-folding time, and the
//!    amplitude is compared with e^(−1).
//!
//! Run with `cargo run --release -p hydrokit-sph --example custom_pair_term`.
//! It exits non-zero if a check fails.

use hydrokit_grid::SimBox;
use hydrokit_kernel::CubicSpline;
use hydrokit_sph::{
    compute_density, compute_forces, DensityConfig, Eos, Formulation, Pair, PairRates, PairTerm,
    Particles,
};
use nalgebra::Vector2;
use std::error::Error;
use std::f64::consts::PI;

/// The user's own term: a physical shear viscosity of kinematic
/// viscosity ν (Morris, Fox & Zhu 1997).
struct ShearViscosity {
    nu: f64,
}

impl PairTerm<2> for ShearViscosity {
    fn rates(&self, pair: &Pair<'_, 2>) -> PairRates<2> {
        let p = pair.particles;
        let (i, j) = (pair.i, pair.j);
        let (rho_i, rho_j) = (p.rho[i], p.rho[j]);
        let h_ij = 0.5 * (p.h[i] + p.h[j]);
        let grad = (pair.grad_i + pair.grad_j) * 0.5;
        // K_ij = (μ_i + μ_j)/(ρ_i ρ_j) r_ij·∇W̄/(r² + ε h²) ≤ 0, symmetric.
        let mu_sum = self.nu * (rho_i + rho_j);
        let k_ij =
            mu_sum / (rho_i * rho_j) * pair.dx.dot(&grad) / (pair.r * pair.r + 0.01 * h_ij * h_ij);
        let m_j = p.m[j];
        PairRates {
            dvdt: pair.v_ij * (m_j * k_ij),
            dthermal_dt: -0.5 * m_j * k_ij * pair.v_ij.norm_squared(),
            // No signal speed of its own: the particle keeps c_i.
            signal: 0.0,
        }
    }
}

fn check(ok: bool, what: &str) -> Result<(), Box<dyn Error>> {
    if ok {
        Ok(())
    } else {
        Err(format!("check failed: {what}").into())
    }
}

/// Amplitude of the sin(ky) mode of v_x: Σ m v_x sin(ky) / Σ m sin²(ky).
fn amplitude(p: &Particles<2>, k: f64) -> f64 {
    let (mut num, mut den) = (0.0, 0.0);
    for i in 0..p.len() {
        let s = (k * p.x[i].y).sin();
        num += p.m[i] * p.v[i].x * s;
        den += p.m[i] * s * s;
    }
    num / den
}

fn main() -> Result<(), Box<dyn Error>> {
    // A 48 x 48 lattice in the unit box, ρ0 = 1, isothermal. The sound
    // speed is kept low (Mach 0.2): as the rows of a particle lattice shear
    // past each other, the pressure force resists like an elastic shear
    // modulus ∝ c_s² (a lattice artefact of SPH, not viscosity), which at
    // c_s = 1 would add ~25% to the decay over the run.
    let (side, v0, nu, c_s) = (48, 0.01, 0.05, 0.05);
    let k = 2.0 * PI;
    let d = 1.0 / side as f64;
    let x: Vec<Vector2<f64>> = (0..side * side)
        .map(|q| Vector2::new((q % side) as f64 + 0.5, (q / side) as f64 + 0.5) * d)
        .collect();
    let v: Vec<Vector2<f64>> = x
        .iter()
        .map(|x| Vector2::new(v0 * (k * x.y).sin(), 0.0))
        .collect();
    let n = x.len();
    let kernel = CubicSpline;
    let config = DensityConfig::for_kernel::<_, 2>(&kernel);
    let mut p = Particles::new(
        x,
        v,
        vec![d * d; n],
        vec![config.eta * d; n],
        vec![0.0; n],
        Formulation::Energy,
    )?;
    let simbox = SimBox::<2>::periodic([0.0; 2], [1.0; 2])?;
    let eos = Eos::isothermal(c_s)?;
    let term = ShearViscosity { nu };

    // 1. The term's rates at t = 0.
    compute_density(&kernel, &simbox, &mut p, &config)?;
    compute_forces(&kernel, &simbox, &eos, &mut p, &())?;
    let pressure_only = p.dvdt.clone();
    compute_forces(&kernel, &simbox, &eos, &mut p, &term)?;
    let a_visc: Vec<Vector2<f64>> = p
        .dvdt
        .iter()
        .zip(&pressure_only)
        .map(|(a, b)| a - b)
        .collect();
    let (mut err2, mut ref2) = (0.0, 0.0);
    let (mut work, mut heat, mut momentum, mut scale) = (0.0, 0.0, Vector2::zeros(), 0.0);
    for (i, a) in a_visc.iter().enumerate() {
        let exact = -nu * k * k * p.v[i].x;
        err2 += (a.x - exact).powi(2) + a.y.powi(2);
        ref2 += exact * exact;
        work += p.m[i] * p.v[i].dot(a);
        heat += p.m[i] * p.dthermal_dt[i];
        momentum += a * p.m[i];
        scale += p.m[i] * a.norm();
    }
    let rate_error = (err2 / ref2).sqrt();
    println!("1. shear wave v_x = {v0} sin(2 pi y), nu = {nu}, {side}^2 particles (M4):");
    println!("  viscous acceleration vs -nu k^2 v_x: relative L2 error = {rate_error:.2e}");
    println!(
        "  work {work:.6e} + heating {heat:.6e} = {:.1e} (relative {:.1e})",
        work + heat,
        ((work + heat) / work).abs()
    );
    println!(
        "  total viscous force |sum m a| / sum m |a| = {:.1e}",
        momentum.norm() / scale
    );
    check(rate_error < 0.05, "viscous rate within 5% of -nu k^2 v")?;
    check(
        ((work + heat) / work).abs() < 1e-10,
        "heating balances the viscous work",
    )?;
    check(
        momentum.norm() / scale < 1e-12,
        "the term conserves momentum",
    )?;

    // 2. Decay over one e-folding time, kick-drift-kick.
    let t_end = 1.0 / (nu * k * k);
    let h = p.h.iter().cloned().fold(f64::INFINITY, f64::min);
    let dt_max = (0.25 * h / c_s).min(0.125 * h * h / nu);
    let steps = (t_end / dt_max).ceil() as usize;
    let dt = t_end / steps as f64;
    for _ in 0..steps {
        for ((v, x), a) in p.v.iter_mut().zip(&mut p.x).zip(&p.dvdt) {
            *v += a * (0.5 * dt);
            *x += *v * dt;
        }
        // The passes wrap positions back into the periodic box.
        compute_density(&kernel, &simbox, &mut p, &config)?;
        compute_forces(&kernel, &simbox, &eos, &mut p, &term)?;
        for (v, a) in p.v.iter_mut().zip(&p.dvdt) {
            *v += a * (0.5 * dt);
        }
    }
    let ratio = amplitude(&p, k) / v0;
    let exact = (-1.0f64).exp();
    println!(
        "2. after {steps} steps of dt = {dt:.2e} to t = {t_end:.4}: V(t)/V(0) = {ratio:.5}, \
         exact e^-1 = {exact:.5}, relative error = {:.2e}",
        (ratio - exact).abs() / exact
    );
    check(
        (ratio - exact).abs() / exact < 0.03,
        "decay within 3% of the exact e^(-nu k^2 t)",
    )?;
    println!("custom_pair_term: all checks passed");
    Ok(())
}
