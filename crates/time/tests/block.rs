//! Block timesteps on many independent oscillators with spread frequencies:
//! the same answer as each element's own leapfrog, for far less work than
//! one global step.

use hydrokit_time::*;

/// ω_i spread over 1..=1000 log-uniformly; most elements are slow.
fn frequencies(n: usize) -> Vec<f64> {
    (0..n)
        .map(|i| {
            let u = i as f64 / (n - 1) as f64;
            // Quadratic weighting puts most elements at low ω (quiescent).
            1000f64.powf(u * u * u)
        })
        .collect()
}

/// Criterion dt_i = 0.02 / ω_i (leapfrog phase error ~ (ω dt)²).
fn criterion(omega: f64) -> f64 {
    0.02 / omega
}

/// Independent oscillators q'' = −ω² q as an [`ActiveSeparable`] system.
pub struct Oscillators(pub Vec<f64>);

impl ActiveSeparable for Oscillators {
    type Error = std::convert::Infallible;
    fn components(&self) -> usize {
        1
    }
    fn accelerations(
        &mut self,
        active: &[usize],
        q: &[f64],
        _v: &[f64],
        a: &mut [f64],
    ) -> Result<(), Self::Error> {
        for &i in active {
            a[i] = -self.0[i] * self.0[i] * q[i];
        }
        Ok(())
    }
    fn criteria(&self, _q: &[f64], _v: &[f64], _a: &[f64], dt: &mut [f64]) {
        for (d, &w) in dt.iter_mut().zip(&self.0) {
            *d = criterion(w);
        }
    }
}

/// Block stepping over `big_steps` steps of `dt_max`; (q, v, force evaluations).
fn block_run(omega: &[f64], dt_max: f64, big_steps: usize) -> (Vec<f64>, Vec<f64>, u64) {
    let n = omega.len();
    let mut sys = Oscillators(omega.to_vec());
    let (mut q, mut v) = (vec![1.0; n], vec![0.0; n]);
    let mut a = vec![0.0; n];
    let all: Vec<usize> = (0..n).collect();
    sys.accelerations(&all, &q, &v, &mut a).unwrap();
    let mut evals = n as u64;
    let mut sched = BlockSteps::new(n, dt_max, 20).unwrap();
    for _ in 0..big_steps {
        evals += block_leapfrog(&mut sys, &mut sched, &mut q, &mut v, &mut a).unwrap();
    }
    (q, v, evals)
}

/// Plain leapfrog of one oscillator with step `dt` over `t`.
fn solo(omega: f64, dt: f64, t: f64) -> (f64, f64) {
    struct Osc(f64);
    impl Separable for Osc {
        type Error = std::convert::Infallible;
        fn acceleration(
            &mut self,
            _t: f64,
            q: &[f64],
            _v: &[f64],
            a: &mut [f64],
        ) -> Result<(), Self::Error> {
            a[0] = -self.0 * self.0 * q[0];
            Ok(())
        }
    }
    let steps = (t / dt).round() as usize;
    let (mut q, mut v) = ([1.0], [0.0]);
    let mut lf = Leapfrog::default();
    for k in 0..steps {
        lf.step(&mut Osc(omega), k as f64 * dt, &mut q, &mut v, dt)
            .unwrap();
    }
    (q[0], v[0])
}

#[test]
fn block_steps_match_each_elements_own_leapfrog_and_do_less_work() {
    let omega = frequencies(200);
    let dt_max = 0.02; // the slowest element's criterion
    let big = 50;
    let t = dt_max * big as f64;
    let (q, v, evals) = block_run(&omega, dt_max, big);
    let sched = BlockSteps::new(1, dt_max, 20).unwrap();
    let mut worst: f64 = 0.0;
    let mut worst_exact: f64 = 0.0;
    for i in 0..omega.len() {
        let b = sched.bin_for(0, criterion(omega[i])).unwrap();
        let dt = dt_max / 2f64.powi(b as i32);
        let (qs, vs) = solo(omega[i], dt, t);
        // Same steps, same kicks: equal to round-off (drifts are split).
        worst = worst.max((q[i] - qs).abs() + (v[i] - vs).abs() / omega[i]);
        // And within the integrator's error of the exact solution.
        let (qe, ve) = ((omega[i] * t).cos(), -omega[i] * (omega[i] * t).sin());
        worst_exact = worst_exact.max((q[i] - qe).abs() + (v[i] - ve).abs() / omega[i]);
    }
    assert!(worst < 1e-9, "block vs own leapfrog: {worst:e}");
    // Phase error of leapfrog ~ ω² dt² t ω / 24 ≤ (0.02)² ω t / 24 per element.
    let bound = 0.02f64.powi(2) * 1000.0 * t / 24.0 * 2.0;
    assert!(
        worst_exact < bound,
        "block vs exact: {worst_exact:e} (bound {bound:e})"
    );
    // Global stepping at the smallest criterion.
    let dt_min = omega
        .iter()
        .map(|&w| criterion(w))
        .fold(f64::INFINITY, f64::min);
    let sched = BlockSteps::new(1, dt_max, 20).unwrap();
    let b_min = sched.bin_for(0, dt_min).unwrap();
    let global_steps = (t / (dt_max / 2f64.powi(b_min as i32))).round() as u64;
    let global_evals = global_steps * omega.len() as u64;
    let ratio = global_evals as f64 / evals as f64;
    println!("block timesteps: {evals} force evaluations against {global_evals} global ({ratio:.1}x fewer)");
    assert!(ratio > 5.0, "only {ratio:.2}x fewer evaluations");
}

/// A chain of identical slow oscillators, one of which is fast: with the
/// limiter its neighbours step within 4x of it, and the run still matches
/// the exact solution to the integrator's error.
struct Chain {
    omega: Vec<f64>,
}

impl ActiveSeparable for Chain {
    type Error = std::convert::Infallible;
    fn components(&self) -> usize {
        1
    }
    fn accelerations(
        &mut self,
        active: &[usize],
        q: &[f64],
        _v: &[f64],
        a: &mut [f64],
    ) -> Result<(), Self::Error> {
        for &i in active {
            a[i] = -self.omega[i] * self.omega[i] * q[i];
        }
        Ok(())
    }
    fn criteria(&self, _q: &[f64], _v: &[f64], _a: &[f64], dt: &mut [f64]) {
        for (d, &w) in dt.iter_mut().zip(&self.omega) {
            *d = criterion(w);
        }
    }
    fn neighbours(&self, i: usize, f: &mut dyn FnMut(usize)) {
        if i > 0 {
            f(i - 1);
        }
        if i + 1 < self.omega.len() {
            f(i + 1);
        }
    }
}

#[test]
fn neighbour_limiter_keeps_steps_within_4x_along_a_chain() {
    let n = 12;
    let mut omega = vec![1.0; n];
    omega[5] = 1000.0;
    let mut sys = Chain {
        omega: omega.clone(),
    };
    let (mut q, mut v) = (vec![1.0; n], vec![0.0; n]);
    let mut a: Vec<f64> = omega.iter().zip(&q).map(|(w, x)| -w * w * x).collect();
    let mut sched = BlockSteps::new(n, 0.02, 20).unwrap();
    let big = 20;
    for _ in 0..big {
        block_leapfrog(&mut sys, &mut sched, &mut q, &mut v, &mut a).unwrap();
        for i in 0..n - 1 {
            let (b0, b1) = (sched.bin(i) as i64, sched.bin(i + 1) as i64);
            assert!((b0 - b1).abs() <= 2, "bins {b0} and {b1} at {i}");
        }
    }
    let t = 0.02 * big as f64;
    for i in 0..n {
        let (qe, ve) = ((omega[i] * t).cos(), -omega[i] * (omega[i] * t).sin());
        let err = (q[i] - qe).abs() + (v[i] - ve).abs() / omega[i];
        // Leapfrog's phase error at the element's own or a shorter step.
        let bound = 0.02f64.powi(2) * omega[i] * t / 24.0 * 4.0 + 1e-12;
        assert!(err < bound, "element {i}: {err:e} vs {bound:e}");
    }
}
