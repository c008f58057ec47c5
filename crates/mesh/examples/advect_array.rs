//! A mesh advection scheme applied to your own array of cell values, with
//! the CFL timestep, checked against the exact translated profile.
//!
//! Linear advection u_t + v u_x = 0 on the periodic unit interval has the
//! exact solution u(x, t) = u0(x − vt); its cell averages are computed in
//! closed form by hydrokit-exact (`advection::Advected::cell_average`).
//!
//! 1. A smooth profile u0 = 1 + ½ sin(2πx), given as the user's own
//!    `Vec<f64>` of exact cell averages, is advected for one period with
//!    WENO5 + SSP-RK3 (Jiang & Shu 1996; Shu & Osher 1988) and with
//!    MUSCL–Hancock and the MC limiter (van Leer 1979), at Δt from the
//!    Courant number C = v Δt/Δx (`Advection::dt`). The L1 error against
//!    the exact averages is measured at 64, 128 and 256 cells, and the
//!    convergence order from the last doubling: at least ≈ 3 for WENO5
//!    (RK3's temporal error, Δt ∝ Δx) and ≈ 2 for MUSCL–Hancock.
//! 2. A top hat advected for one period with MUSCL–Hancock stays within its
//!    initial bounds (the scheme is TVD in 1-D for C ≤ 1) and conserves
//!    Σ u Δx to round-off (flux form on a periodic mesh).
//!
//! Run with `cargo run --release -p hydrokit-mesh --example advect_array`.
//! It exits non-zero if a check fails.

use hydrokit_exact::advection::{Advected, Shape};
use hydrokit_mesh::{Advection, Boundary, Field, Limiter, Mesh, Scheme};
use std::error::Error;
use std::f64::consts::PI;

/// Advects `values` (cell averages on n = values.len() cells of [0, 1))
/// at speed `v` to time `t_end` with `scheme` at Courant number `cfl`;
/// returns the values and the number of steps.
fn advect(
    values: &[f64],
    v: f64,
    t_end: f64,
    scheme: Scheme,
    cfl: f64,
) -> Result<(Vec<f64>, usize), Box<dyn Error>> {
    let mesh = Mesh::<1>::unit(values.len())?;
    let mut u = Field::from_interior(mesh, scheme.ghosts(), values)?;
    let mut adv = Advection::new(mesh, [v], scheme, [Boundary::Periodic])?;
    let dt = adv.dt(cfl)?;
    let (mut t, mut steps) = (0.0, 0);
    while t < t_end {
        let h = dt.min(t_end - t);
        adv.step(&mut u, h)?;
        t = if h < dt { t_end } else { t + h };
        steps += 1;
    }
    Ok((u.interior(), steps))
}

/// L1 error (Σ |u − u_exact| Δx) against the exact cell averages at t.
fn l1_error(u: &[f64], exact: &Advected, t: f64) -> Result<f64, Box<dyn Error>> {
    let dx = 1.0 / u.len() as f64;
    let mut sum = 0.0;
    for (i, ui) in u.iter().enumerate() {
        let a = i as f64 * dx;
        sum += (ui - exact.cell_average(a, a + dx, t)?).abs() * dx;
    }
    Ok(sum)
}

fn check(ok: bool, what: &str) -> Result<(), Box<dyn Error>> {
    if ok {
        Ok(())
    } else {
        Err(format!("check failed: {what}").into())
    }
}

fn main() -> Result<(), Box<dyn Error>> {
    let v = 1.0;
    let t_end = 1.0; // one period
    let exact = Advected::new(
        Shape::Sine {
            modes: 1,
            phase: 0.0,
        },
        1.0,
        0.5,
        0.0,
        1.0,
        v,
    )?;
    println!("1. u0 = 1 + 0.5 sin(2 pi x), v = {v}, one period, L1 error vs the exact averages:");
    for (scheme, cfl, min_order) in [
        (Scheme::weno5(), 0.8, 2.7),
        (Scheme::MusclHancock(Limiter::Mc), 0.8, 1.8),
    ] {
        let mut prev: Option<f64> = None;
        let mut order = 0.0;
        for n in [64, 128, 256] {
            // The user's own array: exact cell averages of u0, by hand.
            let dx = 1.0 / n as f64;
            let values: Vec<f64> = (0..n)
                .map(|i| {
                    let (a, b) = (i as f64 * dx, (i + 1) as f64 * dx);
                    1.0 + 0.5 * ((2.0 * PI * a).cos() - (2.0 * PI * b).cos()) / (2.0 * PI * dx)
                })
                .collect();
            let (u, steps) = advect(&values, v, t_end, scheme, cfl)?;
            let err = l1_error(&u, &exact, t_end)?;
            if let Some(e0) = prev {
                order = (e0 / err).log2();
            }
            println!(
                "  {:<20} C = {cfl}: {n:3} cells, {steps:3} steps, L1 = {err:.3e}{}",
                scheme.name(),
                if prev.is_some() {
                    format!(", order {order:.2}")
                } else {
                    String::new()
                }
            );
            prev = Some(err);
        }
        check(
            order >= min_order,
            &format!("{} converges at order >= {min_order}", scheme.name()),
        )?;
    }

    println!("2. top hat on [0.25, 0.5], MUSCL-Hancock (MC), 200 cells, C = 0.9, one period:");
    let n = 200;
    let values: Vec<f64> = (0..n)
        .map(|i| if (50..100).contains(&i) { 1.0 } else { 0.0 })
        .collect();
    let (u, steps) = advect(&values, v, t_end, Scheme::MusclHancock(Limiter::Mc), 0.9)?;
    let (lo, hi) = u
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &x| {
            (a.min(x), b.max(x))
        });
    let mass0: f64 = values.iter().sum::<f64>() / n as f64;
    let mass: f64 = u.iter().sum::<f64>() / n as f64;
    let hat = Advected::new(
        Shape::TopHat {
            centre: 0.375,
            width: 0.25,
        },
        0.0,
        1.0,
        0.0,
        1.0,
        v,
    )?;
    let err = l1_error(&u, &hat, t_end)?;
    println!(
        "  {steps} steps: min {lo:.2e}, max {hi:.12}, mass change {:.1e}, L1 = {err:.3e}",
        mass - mass0
    );
    check(lo >= -1e-12 && hi <= 1.0 + 1e-12, "no new extrema (TVD)")?;
    check((mass - mass0).abs() < 1e-13, "mass conserved to round-off")?;
    check(err < 0.05, "top-hat L1 error below 0.05")?;
    println!("advect_array: all checks passed");
    Ok(())
}
