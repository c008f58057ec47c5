//! Your own ODE system stepped with hydrokit-time: an eccentric Kepler
//! orbit, r'' = −GM r/|r|³, with GM = 1, semi-major axis a = 1 and
//! eccentricity e = 0.6, started at pericentre (r_p = a(1 − e), speed
//! v_p = sqrt(GM(1 + e)/(a(1 − e)))). The orbit is periodic with
//! Kepler's period P = 2π sqrt(a³/GM), so after one period the exact state
//! is the initial one: that is the analytic solution the error is measured
//! against.
//!
//! 1. `System` + each explicit integrator (Euler, SSP-RK2, SSP-RK3, RK4),
//!    with the timestep from the acceleration criterion
//!    Δt = C sqrt(r/|a|) (`criteria::acceleration`, the length scale
//!    being r itself, so Δt = C r^(3/2): short at pericentre, long at
//!    apocentre), the last step shortened to land on P. Halving C halves
//!    every step, so the error falls as C^p: the measured p is each
//!    method's order (1, 2, 3, 4).
//! 2. `Separable` + the kick-drift-kick `Leapfrog` at a fixed Δt (the
//!    criterion at pericentre) for 50 orbits: being symplectic, its energy
//!    error stays bounded, while SSP-RK2 of the same order and step drifts.
//!
//! Run with `cargo run --release -p hydrokit-time --example own_ode`.
//! It exits non-zero if a check fails.

use hydrokit_time::{
    criteria, Euler, Integrator, Leapfrog, Rk4, Separable, SspRk2, SspRk3, System,
};
use std::convert::Infallible;
use std::error::Error;
use std::f64::consts::PI;

const E: f64 = 0.6;

/// The user's system: y = (x, y, v_x, v_y).
struct Kepler;

impl Kepler {
    fn acc(q: &[f64]) -> [f64; 2] {
        let r2 = q[0] * q[0] + q[1] * q[1];
        let inv_r3 = 1.0 / (r2 * r2.sqrt());
        [-q[0] * inv_r3, -q[1] * inv_r3]
    }
}

impl System for Kepler {
    type Error = Infallible;
    fn rate(&mut self, _t: f64, y: &[f64], dydt: &mut [f64]) -> Result<(), Infallible> {
        let a = Kepler::acc(&y[..2]);
        dydt[0] = y[2];
        dydt[1] = y[3];
        dydt[2] = a[0];
        dydt[3] = a[1];
        Ok(())
    }
}

impl Separable for Kepler {
    type Error = Infallible;
    fn acceleration(
        &mut self,
        _t: f64,
        q: &[f64],
        _v: &[f64],
        a: &mut [f64],
    ) -> Result<(), Infallible> {
        a.copy_from_slice(&Kepler::acc(q));
        Ok(())
    }
}

/// The pericentre state (x, y, v_x, v_y).
fn initial() -> [f64; 4] {
    [1.0 - E, 0.0, 0.0, ((1.0 + E) / (1.0 - E)).sqrt()]
}

/// Specific orbital energy ½v² − 1/r (exact: −1/(2a) = −½).
fn energy(q: &[f64], v: &[f64]) -> f64 {
    0.5 * (v[0] * v[0] + v[1] * v[1]) - 1.0 / (q[0] * q[0] + q[1] * q[1]).sqrt()
}

/// One period with Courant-like factor `c`; returns (|y(P) − y(0)|, steps).
fn one_orbit<I: Integrator>(integrator: &mut I, c: f64) -> Result<(f64, usize), Box<dyn Error>> {
    let period = 2.0 * PI;
    let mut y = initial();
    let (mut t, mut steps) = (0.0, 0);
    while t < period {
        let r = (y[0] * y[0] + y[1] * y[1]).sqrt();
        let a = Kepler::acc(&y[..2]);
        let dt = criteria::acceleration(c, r, a[0].hypot(a[1]))?;
        let h = dt.min(period - t);
        integrator.step(&mut Kepler, t, &mut y, h)?;
        t = if h < dt { period } else { t + h };
        steps += 1;
    }
    let y0 = initial();
    let err = y
        .iter()
        .zip(&y0)
        .map(|(a, b)| (a - b).powi(2))
        .sum::<f64>()
        .sqrt();
    Ok((err, steps))
}

/// Errors at c, c/2, c/4; returns the order measured on the last halving.
fn convergence<I: Integrator>(
    name: &str,
    mut integrator: I,
    c0: f64,
) -> Result<f64, Box<dyn Error>> {
    let mut prev: Option<f64> = None;
    let mut order = 0.0;
    for k in 0..3 {
        let c = c0 / f64::from(1u32 << k);
        let (err, steps) = one_orbit(&mut integrator, c)?;
        print!("  {name:<8} C = {c:.1e}: {steps:6} steps, |y(P) - y(0)| = {err:.2e}");
        if let Some(e0) = prev {
            order = (e0 / err).log2();
            print!(", order {order:.2}");
        }
        println!();
        prev = Some(err);
    }
    println!("  {name:<8} formal order {}", integrator.order());
    Ok(order)
}

fn check(ok: bool, what: &str) -> Result<(), Box<dyn Error>> {
    if ok {
        Ok(())
    } else {
        Err(format!("check failed: {what}").into())
    }
}

fn main() -> Result<(), Box<dyn Error>> {
    println!("1. Kepler orbit e = {E}, one period, dt = C sqrt(r/|a|):");
    let orders = [
        (convergence("euler", Euler::default(), 2e-4)?, 1.0),
        (convergence("ssp-rk2", SspRk2::default(), 1e-2)?, 2.0),
        (convergence("ssp-rk3", SspRk3::default(), 2e-2)?, 3.0),
        (convergence("rk4", Rk4::default(), 4e-2)?, 4.0),
    ];
    for (measured, formal) in orders {
        check(
            (measured - formal).abs() < 0.3,
            &format!("measured order {measured:.2} within 0.3 of {formal}"),
        )?;
    }

    // 2. 50 orbits at a fixed step: the criterion at pericentre.
    let r_p = 1.0 - E;
    let dt = criteria::acceleration(0.05, r_p, 1.0 / (r_p * r_p))?;
    let steps = (50.0 * 2.0 * PI / dt).ceil() as usize;
    let dt = 50.0 * 2.0 * PI / steps as f64;
    let e0 = energy(&initial()[..2], &initial()[2..]);
    let mut lf = Leapfrog::default();
    let [x, y, vx, vy] = initial();
    let (mut q, mut v) = ([x, y], [vx, vy]);
    let mut rk2 = SspRk2::default();
    let mut s = initial();
    let (mut lf_max, mut rk2_max) = (0.0_f64, 0.0_f64);
    for n in 0..steps {
        let t = n as f64 * dt;
        lf.step(&mut Kepler, t, &mut q, &mut v, dt)?;
        rk2.step(&mut Kepler, t, &mut s, dt)?;
        lf_max = lf_max.max(((energy(&q, &v) - e0) / e0).abs());
        rk2_max = rk2_max.max(((energy(&s[..2], &s[2..]) - e0) / e0).abs());
    }
    let lf_end = ((energy(&q, &v) - e0) / e0).abs();
    let rk2_end = ((energy(&s[..2], &s[2..]) - e0) / e0).abs();
    println!("2. 50 orbits, {steps} steps of dt = {dt:.3e} (C = 0.05 at pericentre):");
    println!("  leapfrog: max |dE/E| = {lf_max:.2e}, at the end {lf_end:.2e}");
    println!("  ssp-rk2:  max |dE/E| = {rk2_max:.2e}, at the end {rk2_end:.2e}");
    check(lf_max < 1e-2, "leapfrog energy error bounded below 1e-2")?;
    check(
        rk2_end > 3.0 * lf_end,
        "the non-symplectic RK2 drifts beyond the leapfrog",
    )?;
    println!("own_ode: all checks passed");
    Ok(())
}
