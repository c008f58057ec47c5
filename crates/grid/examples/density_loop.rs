//! A hand-written SPH density loop over your own particle arrays, using only
//! `hydrokit-kernel` (for W) and `hydrokit-grid` (for the neighbours).
//!
//! The density summation ρ_i = Σ_j m_j W(|r_i − r_j|, h_i) (Monaghan 1992,
//! ARA&A 30, 543; Price 2012, JCP 231, 759) is evaluated three ways:
//!
//! 1. on a uniform periodic lattice, where the exact density is known
//!    (ρ0 = 1): the error is the kernel's lattice error, below 1e-3 for
//!    the B-splines and ~1e-2 for Wendland C2 (its known positive density
//!    bias; Dehnen & Aly 2012, MNRAS 425, 1068);
//! 2. against a brute-force O(N²) sum with minimum-image separations, on
//!    jittered positions: the grid must find exactly the same neighbours
//!    (agreement to round-off);
//! 3. on a sinusoidal density ρ(x) = ρ0 [1 + A sin(2πx)] made by placing
//!    equal-mass particles at the inverse of the cumulative mass: the error
//!    falls as the smoothing error O(h²), so the measured order is ≈ 2
//!    (with M6, whose lattice error is far below the smoothing error).
//!
//! Run with `cargo run --release -p hydrokit-grid --example density_loop`.
//! It exits non-zero if a check fails.

use hydrokit_grid::{NeighbourGrid, SimBox};
use hydrokit_kernel::{CubicSpline, Kernel, QuinticSpline, WendlandC2};
use nalgebra::Vector3;
use std::error::Error;
use std::f64::consts::PI;

/// The user's own particle storage: plain arrays, nothing from hydrokit.
struct MyParticles {
    pos: Vec<[f64; 3]>,
    mass: Vec<f64>,
    h: Vec<f64>,
    rho: Vec<f64>,
}

impl MyParticles {
    fn new(pos: Vec<[f64; 3]>, mass: Vec<f64>, h: Vec<f64>) -> Self {
        let n = pos.len();
        Self {
            pos,
            mass,
            h,
            rho: vec![0.0; n],
        }
    }
}

/// ρ_i = Σ_j m_j W(r_ij, h_i) over the gather neighbours |r_ij| < R·h_i
/// (self included), in parallel: each i writes only its own slot. Returns
/// the mean number of neighbours.
fn density<K: Kernel<3>>(
    kernel: &K,
    simbox: &SimBox<3>,
    p: &mut MyParticles,
) -> Result<f64, Box<dyn Error>> {
    // The grid wants nalgebra vectors and a search radius per particle.
    let x: Vec<Vector3<f64>> = p.pos.iter().map(|&r| Vector3::from(r)).collect();
    let radii: Vec<f64> = p.h.iter().map(|&h| kernel.support_radius(h)).collect();
    let grid = NeighbourGrid::build(simbox, &x, &radii, 0.0)?;
    // One (ρ_i, neighbour count) slot per particle.
    let mut sums = vec![(0.0, 0usize); x.len()];
    let (m, h) = (&p.mass, &p.h);
    grid.par_gather(&x, &radii, &mut sums, |i, (rho_i, count), j, _dx, r| {
        *rho_i += m[j] * kernel.w(r, h[i]);
        *count += 1;
    })?;
    let mut neighbours = 0;
    for (rho_i, (sum, count)) in p.rho.iter_mut().zip(sums) {
        *rho_i = sum;
        neighbours += count;
    }
    Ok(neighbours as f64 / x.len() as f64)
}

/// The same sum by brute force over every j, minimum image, for particle i.
fn density_brute<K: Kernel<3>>(kernel: &K, simbox: &SimBox<3>, p: &MyParticles, i: usize) -> f64 {
    let xi = Vector3::from(p.pos[i]);
    (0..p.pos.len())
        .map(|j| {
            let r = simbox.separation(&xi, &Vector3::from(p.pos[j])).norm();
            p.mass[j] * kernel.w(r, p.h[i])
        })
        .sum()
}

/// `n`³ cell centres of the unit box, each moved by up to ±`jitter`/2 of
/// the spacing (a deterministic LCG), with equal masses summing to 1.
fn lattice(n: usize, eta: f64, jitter: f64) -> MyParticles {
    let d = 1.0 / n as f64;
    let mut state = 12345u64;
    let mut rand = move || {
        state = state
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        (state >> 11) as f64 / (1u64 << 53) as f64 - 0.5
    };
    let mut pos = Vec::with_capacity(n * n * n);
    for k in 0..n {
        for j in 0..n {
            for i in 0..n {
                pos.push([i, j, k].map(|c| (c as f64 + 0.5 + jitter * rand()) * d));
            }
        }
    }
    let count = pos.len();
    MyParticles::new(pos, vec![1.0 / count as f64; count], vec![eta * d; count])
}

/// Equal-mass particles sampling ρ(x) = 1 + A sin(2πx) on the unit box: x
/// from the inverse cumulative mass M(x) = x + A (1 − cos 2πx)/(2π)
/// (Newton), y and z on a uniform lattice; h_i = η (m/ρ(x_i))^(1/3).
fn sine_density(n: usize, amplitude: f64, eta: f64) -> MyParticles {
    let cumulative = |x: f64| x + amplitude * (1.0 - (2.0 * PI * x).cos()) / (2.0 * PI);
    let rho = |x: f64| 1.0 + amplitude * (2.0 * PI * x).sin();
    let xs: Vec<f64> = (0..n)
        .map(|k| {
            let target = (k as f64 + 0.5) / n as f64;
            let mut x = target;
            for _ in 0..50 {
                x -= (cumulative(x) - target) / rho(x);
            }
            x
        })
        .collect();
    let d = 1.0 / n as f64;
    let count = n * n * n;
    let m = 1.0 / count as f64;
    let mut pos = Vec::with_capacity(count);
    let mut h = Vec::with_capacity(count);
    for k in 0..n {
        for j in 0..n {
            for &x in &xs {
                pos.push([x, (j as f64 + 0.5) * d, (k as f64 + 0.5) * d]);
                h.push(eta * (m / rho(x)).cbrt());
            }
        }
    }
    MyParticles::new(pos, vec![m; count], h)
}

fn check(ok: bool, what: &str) -> Result<(), Box<dyn Error>> {
    if ok {
        Ok(())
    } else {
        Err(format!("check failed: {what}").into())
    }
}

fn lattice_error<K: Kernel<3>>(kernel: K, simbox: &SimBox<3>) -> Result<(), Box<dyn Error>> {
    let eta = K::DEFAULT_ETA;
    let mut p = lattice(24, eta, 0.0);
    let neighbours = density(&kernel, simbox, &mut p)?;
    let err = p
        .rho
        .iter()
        .map(|r| (r - 1.0).abs())
        .fold(0.0_f64, f64::max);
    println!(
        "  {:<12} eta = {eta:.1}: {neighbours:5.1} neighbours (mean expected {:5.1}), \
         max |rho - 1| = {err:.2e}",
        K::NAME,
        kernel.neighbour_number(eta)
    );
    check(
        (neighbours / kernel.neighbour_number(eta) - 1.0).abs() < 0.15,
        "neighbour count within 15% of V_d (R eta)^d (a lattice counts whole shells)",
    )?;
    // Wendland kernels carry a known positive density bias of ~1% at these
    // neighbour numbers (Dehnen & Aly 2012); the B-splines far less.
    check(err < 2e-2, "lattice density within 2e-2 of rho0 = 1")
}

fn main() -> Result<(), Box<dyn Error>> {
    let simbox = SimBox::<3>::periodic([0.0; 3], [1.0; 3])?;

    println!("1. uniform lattice, 24^3 particles, exact density 1:");
    lattice_error(CubicSpline, &simbox)?;
    lattice_error(QuinticSpline, &simbox)?;
    lattice_error(WendlandC2, &simbox)?;

    println!("2. grid against brute force, jittered 16^3 lattice (M4):");
    let mut p = lattice(16, 1.2, 0.6);
    density(&CubicSpline, &simbox, &mut p)?;
    let sample: Vec<usize> = (0..p.pos.len()).step_by(17).collect();
    let worst = sample
        .iter()
        .map(|&i| (p.rho[i] - density_brute(&CubicSpline, &simbox, &p, i)).abs() / p.rho[i])
        .fold(0.0_f64, f64::max);
    println!(
        "  max relative difference over {} particles = {worst:.1e}",
        sample.len()
    );
    check(
        worst < 1e-12,
        "grid and brute-force sums agree to round-off",
    )?;

    // M6: its lattice error (2e-5 above) stays below the smoothing error.
    let eta = <QuinticSpline as Kernel<3>>::DEFAULT_ETA;
    println!("3. rho = 1 + 0.2 sin(2 pi x), equal masses, M6, eta = {eta}:");
    let mut last: Option<(usize, f64)> = None;
    let mut order = 0.0;
    for n in [16, 24, 32] {
        let mut p = sine_density(n, 0.2, eta);
        density(&QuinticSpline, &simbox, &mut p)?;
        let l1 = p
            .pos
            .iter()
            .zip(&p.rho)
            .map(|(x, r)| (r - (1.0 + 0.2 * (2.0 * PI * x[0]).sin())).abs())
            .sum::<f64>()
            / p.rho.len() as f64;
        match last {
            Some((n0, l0)) => {
                order = (l0 / l1).ln() / (n as f64 / n0 as f64).ln();
                println!("  N = {n:2}^3: L1 error = {l1:.3e}, order = {order:.2}");
            }
            None => println!("  N = {n:2}^3: L1 error = {l1:.3e}"),
        }
        last = Some((n, l1));
    }
    check(
        (1.5..2.6).contains(&order),
        "the smoothing error converges at second order",
    )?;
    println!("density_loop: all checks passed");
    Ok(())
}
