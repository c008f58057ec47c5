//! Convergence orders, symplecticity, strong stability, and failure handling.

use hydrokit_time::*;
use std::convert::Infallible;

/// y' = λ y.
struct Linear(f64);
impl System for Linear {
    type Error = Infallible;
    fn rate(&mut self, _t: f64, y: &[f64], dydt: &mut [f64]) -> Result<(), Infallible> {
        dydt[0] = self.0 * y[0];
        Ok(())
    }
}

/// Harmonic oscillator as a first-order system (q, p), ω = 1.
struct Oscillator;
impl System for Oscillator {
    type Error = Infallible;
    fn rate(&mut self, _t: f64, y: &[f64], dydt: &mut [f64]) -> Result<(), Infallible> {
        dydt[0] = y[1];
        dydt[1] = -y[0];
        Ok(())
    }
}
impl Separable for Oscillator {
    type Error = Infallible;
    fn acceleration(
        &mut self,
        _t: f64,
        q: &[f64],
        _v: &[f64],
        a: &mut [f64],
    ) -> Result<(), Infallible> {
        a[0] = -q[0];
        Ok(())
    }
}

fn integrate<I: Integrator, S: System>(
    mut i: I,
    s: &mut S,
    y0: &[f64],
    t_end: f64,
    steps: usize,
) -> Vec<f64> {
    let dt = t_end / steps as f64;
    let mut y = y0.to_vec();
    for n in 0..steps {
        i.step(s, n as f64 * dt, &mut y, dt).unwrap();
    }
    y
}

/// Least-squares slope of log(error) against log(dt).
fn slope(dts: &[f64], errs: &[f64]) -> f64 {
    let n = dts.len() as f64;
    let (x, y): (Vec<f64>, Vec<f64>) = dts.iter().zip(errs).map(|(d, e)| (d.ln(), e.ln())).unzip();
    let (mx, my) = (x.iter().sum::<f64>() / n, y.iter().sum::<f64>() / n);
    let sxy: f64 = x.iter().zip(&y).map(|(a, b)| (a - mx) * (b - my)).sum();
    let sxx: f64 = x.iter().map(|a| (a - mx) * (a - mx)).sum();
    sxy / sxx
}

fn check_order<I: Integrator + Default + Clone>(expected: f64, steps: &[usize]) {
    let order = I::default().order() as f64;
    assert_eq!(order, expected);
    let dts: Vec<f64> = steps.iter().map(|&n| 1.0 / n as f64).collect();
    // y' = −y on [0, 1].
    let errs: Vec<f64> = steps
        .iter()
        .map(|&n| {
            (integrate(I::default(), &mut Linear(-1.0), &[1.0], 1.0, n)[0] - (-1.0f64).exp()).abs()
        })
        .collect();
    let s = slope(&dts, &errs);
    assert!(
        (s - expected).abs() < 0.1,
        "y' = -y: slope {s:.3}, expected {expected}, errors {errs:?}"
    );
    // Oscillator on [0, 2π].
    let t = 2.0 * std::f64::consts::PI;
    let dts: Vec<f64> = steps.iter().map(|&n| t / n as f64).collect();
    let errs: Vec<f64> = steps
        .iter()
        .map(|&n| {
            let y = integrate(I::default(), &mut Oscillator, &[1.0, 0.0], t, n);
            ((y[0] - 1.0).powi(2) + y[1].powi(2)).sqrt()
        })
        .collect();
    let s = slope(&dts, &errs);
    assert!(
        (s - expected).abs() < 0.1,
        "oscillator: slope {s:.3}, expected {expected}, errors {errs:?}"
    );
    println!("order {expected}: slope {s:.3}");
}

#[test]
fn convergence_orders() {
    check_order::<Euler>(1.0, &[400, 800, 1600, 3200]);
    check_order::<SspRk2>(2.0, &[50, 100, 200, 400]);
    check_order::<SspRk3>(3.0, &[25, 50, 100, 200]);
    check_order::<Rk4>(4.0, &[12, 24, 48, 96]);
}

fn leapfrog_oscillator(steps: usize, t_end: f64) -> (f64, f64) {
    let dt = t_end / steps as f64;
    let (mut q, mut v) = ([1.0], [0.0]);
    let mut lf = Leapfrog::default();
    for n in 0..steps {
        lf.step(&mut Oscillator, n as f64 * dt, &mut q, &mut v, dt)
            .unwrap();
    }
    (q[0], v[0])
}

#[test]
fn leapfrog_is_second_order() {
    let t = 2.0 * std::f64::consts::PI;
    let steps = [50, 100, 200, 400];
    let dts: Vec<f64> = steps.iter().map(|&n| t / n as f64).collect();
    let errs: Vec<f64> = steps
        .iter()
        .map(|&n| {
            let (q, v) = leapfrog_oscillator(n, t);
            ((q - 1.0).powi(2) + v.powi(2)).sqrt()
        })
        .collect();
    let s = slope(&dts, &errs);
    assert!((s - 2.0).abs() < 0.1, "leapfrog slope {s}");
}

#[test]
fn leapfrog_energy_stays_bounded_while_rk2_drifts() {
    let dt = 0.1;
    let steps = 1_000_000;
    let energy = |q: f64, v: f64| 0.5 * (q * q + v * v);
    let (mut q, mut v) = ([1.0], [0.0]);
    let mut lf = Leapfrog::default();
    let mut max_err: f64 = 0.0;
    let mut early_max: f64 = 0.0;
    for n in 0..steps {
        lf.step(&mut Oscillator, n as f64 * dt, &mut q, &mut v, dt)
            .unwrap();
        let e = (energy(q[0], v[0]) - 0.5).abs();
        max_err = max_err.max(e);
        if n < 1000 {
            early_max = early_max.max(e);
        }
    }
    // Bounded: O(dt²), and 1e6 steps (~16 000 orbits) end no worse than the
    // first 16 orbits, i.e. no secular drift.
    assert!(max_err < 0.01, "leapfrog energy error {max_err}");
    assert!(
        max_err <= early_max * 1.01,
        "{max_err} vs first orbits {early_max}"
    );
    let mut y = vec![1.0, 0.0];
    let mut rk2 = SspRk2::default();
    for n in 0..10_000 {
        rk2.step(&mut Oscillator, n as f64 * dt, &mut y, dt)
            .unwrap();
    }
    let drift = energy(y[0], y[1]) - 0.5;
    // Heun's amplification factor is sqrt(1 + dt⁴/4) per step: secular growth.
    let expected = 0.5 * ((1.0 + dt.powi(4) / 4.0).powi(10_000) - 1.0);
    assert!((drift - expected).abs() < 1e-9, "{drift} vs {expected}");
    assert!(
        drift > 10.0 * max_err,
        "SSP-RK2 drift {drift} vs leapfrog's bound {max_err}"
    );
}

/// First-order upwind advection u_t + u_x = 0 on a periodic grid.
struct Upwind {
    dx: f64,
}
impl System for Upwind {
    type Error = Infallible;
    fn rate(&mut self, _t: f64, u: &[f64], dudt: &mut [f64]) -> Result<(), Infallible> {
        let n = u.len();
        for i in 0..n {
            let left = u[(i + n - 1) % n];
            dudt[i] = -(u[i] - left) / self.dx;
        }
        Ok(())
    }
}

fn total_variation(u: &[f64]) -> f64 {
    let n = u.len();
    (0..n).map(|i| (u[(i + 1) % n] - u[i]).abs()).sum()
}

fn check_tvd<I: Integrator + Default>(cfl: f64) -> f64 {
    let n = 100;
    let dx = 1.0 / n as f64;
    let mut u: Vec<f64> = (0..n)
        .map(|i| if (30..60).contains(&i) { 1.0 } else { 0.0 })
        .collect();
    let mut sys = Upwind { dx };
    let mut int = I::default();
    let mut tv = total_variation(&u);
    let mut worst_increase: f64 = 0.0;
    for step in 0..300 {
        int.step(&mut sys, step as f64 * cfl * dx, &mut u, cfl * dx)
            .unwrap();
        let new = total_variation(&u);
        worst_increase = worst_increase.max(new - tv);
        tv = new;
    }
    worst_increase
}

#[test]
fn ssp_integrators_keep_upwind_tvd_at_their_cfl_limit() {
    // SSP coefficient 1 for Euler, SSP-RK2 and SSP-RK3: TVD at CFL 1.
    assert!(check_tvd::<Euler>(1.0) <= 1e-12);
    assert!(check_tvd::<SspRk2>(1.0) <= 1e-12);
    assert!(check_tvd::<SspRk3>(1.0) <= 1e-12);
    // Beyond it they are not: the check can fail.
    assert!(check_tvd::<Euler>(1.2) > 1e-3);
}

/// A system whose rate fails on request.
struct Failing {
    fail_at: usize,
    calls: usize,
}
impl System for Failing {
    type Error = String;
    fn rate(&mut self, _t: f64, y: &[f64], dydt: &mut [f64]) -> Result<(), String> {
        self.calls += 1;
        if self.calls == self.fail_at {
            return Err("density did not converge".into());
        }
        dydt.copy_from_slice(y);
        Ok(())
    }
}

#[test]
fn failures_leave_the_state_and_name_the_time() {
    for fail_at in 1..=4 {
        let mut y = vec![1.0, 2.0];
        let e = Rk4::default()
            .step(&mut Failing { fail_at, calls: 0 }, 0.5, &mut y, 0.1)
            .unwrap_err();
        assert_eq!(y, [1.0, 2.0], "stage {fail_at}");
        assert!(e.to_string().contains("density did not converge"));
    }
    let mut y = vec![1.0];
    assert!(matches!(
        Euler::default().step(&mut Linear(-1.0), 0.0, &mut y, 0.0),
        Err(TimeError::InvalidParameter { name: "dt", .. })
    ));
    // Forward Euler far beyond its stability limit blows up: reported as an
    // error naming the step's time, with the last finite state kept.
    let mut y = vec![1.0];
    let mut euler = Euler::default();
    let mut t = 0.0;
    let err = loop {
        match euler.step(&mut Linear(-1000.0), t, &mut y, 0.1) {
            Ok(()) => t += 0.1,
            Err(e) => break e,
        }
        assert!(t < 1e3, "never detected");
    };
    assert!(
        matches!(err, TimeError::NonFinite { index: 0, .. }),
        "{err}"
    );
    assert!(y[0].is_finite());
}
