//! Particle sets shared by the SPH benches: a 3-D periodic lattice and a
//! relaxed, tiled glass in the unit cube, M4 with η = 1.2.

#![allow(dead_code)] // each bench uses its own subset

use hydrokit_grid::{NeighbourGrid, SimBox};
use hydrokit_kernel::CubicSpline;
use hydrokit_sph::*;
use nalgebra::Vector3;

/// The kernel of every SPH bench.
pub const K: CubicSpline = CubicSpline;

/// The unit periodic cube.
pub fn unit_box() -> SimBox<3> {
    SimBox::<3>::periodic([0.0; 3], [1.0; 3]).expect("box")
}

/// M4's defaults (η = 1.2, tolerance 1e-4).
pub fn config() -> DensityConfig {
    DensityConfig::for_kernel::<_, 3>(&K)
}

/// Equal-mass particles at rest at `x`, ρ ≈ 1, u = 1, h from the spacing.
pub fn particles(x: Vec<Vector3<f64>>) -> Particles<3> {
    let n = x.len();
    let dx = (1.0 / n as f64).cbrt();
    Particles::new(
        x,
        vec![Vector3::zeros(); n],
        vec![1.0 / n as f64; n],
        vec![1.2 * dx; n],
        vec![1.0; n],
        Formulation::Energy,
    )
    .expect("valid particles")
}

/// A simple cubic lattice of side³ particles, x fastest.
pub fn lattice(side: usize) -> Vec<Vector3<f64>> {
    let d = 1.0 / side as f64;
    (0..side * side * side)
        .map(|k| {
            Vector3::new(
                (k % side) as f64 + 0.5,
                ((k / side) % side) as f64 + 0.5,
                (k / (side * side)) as f64 + 0.5,
            ) * d
        })
        .collect()
}

/// A deterministic stream of uniform numbers in [0, 1).
pub fn uniform(seed: u64) -> impl FnMut() -> f64 {
    let mut s = seed;
    move || {
        s = s
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        (s >> 11) as f64 / (1u64 << 53) as f64
    }
}

/// A relaxed glass of `n` particles in the unit periodic cube: random
/// particles relaxed by damped isothermal SPH pressure forces until the
/// density scatter is below 1%.
pub fn glass(n: usize) -> Vec<Vector3<f64>> {
    let mut next = uniform(0x2545_f491_4f6c_dd1d);
    let b = unit_box();
    let mut p = particles(
        (0..n)
            .map(|_| Vector3::new(next(), next(), next()))
            .collect(),
    );
    let eos = Eos::isothermal(1.0).expect("eos");
    let dx = (1.0 / n as f64).cbrt();
    for _ in 0..300 {
        compute_density(&K, &b, &mut p, &config()).expect("density");
        let mean = p.rho.iter().sum::<f64>() / n as f64;
        let var = p.rho.iter().map(|r| (r - mean) * (r - mean)).sum::<f64>() / n as f64;
        if var.sqrt() / mean < 0.01 {
            eprintln!("glass: density scatter {:.2e}", var.sqrt() / mean);
            break;
        }
        compute_forces(&K, &b, &eos, &mut p, &()).expect("forces");
        // Damped relaxation: move down the pressure gradient, at most 0.05Δ.
        let a_max = p.dvdt.iter().map(|a| a.norm()).fold(0.0, f64::max);
        let scale = 0.05 * dx / a_max;
        for i in 0..n {
            let mut x = p.x[i] + p.dvdt[i] * scale;
            b.wrap(&mut x);
            p.x[i] = x;
        }
    }
    p.x
}

/// `copies`³ periodic copies of `base`, scaled back into the unit cube.
pub fn tile(base: &[Vector3<f64>], copies: usize) -> Vec<Vector3<f64>> {
    let c = copies as f64;
    let mut out = Vec::with_capacity(base.len() * copies.pow(3));
    for i in 0..copies {
        for j in 0..copies {
            for k in 0..copies {
                let shift = Vector3::new(i as f64, j as f64, k as f64);
                out.extend(base.iter().map(|x| (x + shift) / c));
            }
        }
    }
    out
}

/// Converged particles at `x` as given (no reordering).
pub fn converged(x: Vec<Vector3<f64>>) -> Particles<3> {
    let mut p = particles(x);
    compute_density(&K, &unit_box(), &mut p, &config()).expect("density");
    p
}

/// `p` permuted by `order` (`new[k] = old[order[k]]`), every field.
pub fn permuted(p: &Particles<3>, order: &[usize]) -> Particles<3> {
    let pick = |v: &[f64]| order.iter().map(|&i| v[i]).collect::<Vec<_>>();
    let pickv = |v: &[Vector3<f64>]| order.iter().map(|&i| v[i]).collect::<Vec<_>>();
    let mut q = p.clone();
    q.x = pickv(&p.x);
    q.v = pickv(&p.v);
    q.dvdt = pickv(&p.dvdt);
    q.m = pick(&p.m);
    q.h = pick(&p.h);
    q.rho = pick(&p.rho);
    q.thermal = pick(&p.thermal);
    q.p = pick(&p.p);
    q.c = pick(&p.c);
    q.f = pick(&p.f);
    q.dthermal_dt = pick(&p.dthermal_dt);
    q.div_v = pick(&p.div_v);
    q.curl_v = pick(&p.curl_v);
    q.v_sig = pick(&p.v_sig);
    q
}

/// The grid's cell (Morton) order of `p`.
pub fn cell_order(p: &Particles<3>) -> Vec<usize> {
    let radii: Vec<f64> = p.h.iter().map(|h| 2.0 * h).collect();
    let grid = NeighbourGrid::build(&unit_box(), &p.x, &radii, 0.0).expect("grid");
    grid.order().iter().map(|&i| i as usize).collect()
}

/// Converged particles in cell order, and their mean neighbour count, as a
/// code has them after a rebuild that reorders.
pub fn prepared(x: Vec<Vector3<f64>>) -> (Particles<3>, f64) {
    let p = converged(x);
    let mut q = permuted(&p, &cell_order(&p));
    let report = compute_density(&K, &unit_box(), &mut q, &config()).expect("density");
    (q, report.mean_neighbours)
}

/// The type of [`K`].
pub type Kernel3 = CubicSpline;
