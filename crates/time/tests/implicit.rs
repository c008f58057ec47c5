//! Backward Euler and Crank–Nicolson on the 1-D heat equation, against the
//! explicit limit.

use hydrokit_time::*;
use std::convert::Infallible;

const N: usize = 100;
const LAMBDA: f64 = 1.0;

/// The seed's method-of-lines Laplacian, periodic: u_i' = λ(u_{i+1} − 2u_i + u_{i−1})/Δx².
fn laplacian() -> Vec<(usize, usize, f64)> {
    let dx = 1.0 / N as f64;
    let c = LAMBDA / (dx * dx);
    let mut a = Vec::new();
    for i in 0..N {
        a.push((i, i, -2.0 * c));
        a.push((i, (i + 1) % N, c));
        a.push((i, (i + N - 1) % N, c));
    }
    a
}

struct Heat;
impl System for Heat {
    type Error = Infallible;
    fn rate(&mut self, _t: f64, u: &[f64], dudt: &mut [f64]) -> Result<(), Infallible> {
        let dx = 1.0 / N as f64;
        for i in 0..N {
            dudt[i] = LAMBDA * (u[(i + 1) % N] - 2.0 * u[i] + u[(i + N - 1) % N]) / (dx * dx);
        }
        Ok(())
    }
}

fn initial() -> Vec<f64> {
    // A smooth mode plus a grid-scale one, which the explicit scheme amplifies first.
    (0..N)
        .map(|i| {
            let x = (i as f64 + 0.5) / N as f64;
            (2.0 * std::f64::consts::PI * x).sin() + 0.01 * if i % 2 == 0 { 1.0 } else { -1.0 }
        })
        .collect()
}

/// Exact discrete solution of the smooth mode at time t (its eigenvalue of
/// the discrete Laplacian), to separate time error from space error.
fn smooth_mode_exact(t: f64) -> Vec<f64> {
    let dx = 1.0 / N as f64;
    let k = 2.0 * std::f64::consts::PI;
    let eig = -4.0 * LAMBDA / (dx * dx) * (0.5 * k * dx).sin().powi(2);
    (0..N)
        .map(|i| (k * (i as f64 + 0.5) * dx).sin() * (eig * t).exp())
        .collect()
}

#[test]
fn implicit_steps_are_stable_at_100x_the_explicit_limit() {
    let dt_explicit = criteria::diffusion_limit(1.0 / N as f64, 1, LAMBDA).unwrap();
    let dt = 100.0 * dt_explicit;
    let steps = 40;
    for mut stepper in [
        ThetaMethod::backward_euler(N, &laplacian(), vec![0.0; N]).unwrap(),
        ThetaMethod::crank_nicolson(N, &laplacian(), vec![0.0; N]).unwrap(),
    ] {
        let mut u = initial();
        let mut max_prev = u.iter().fold(0.0f64, |m, v| m.max(v.abs()));
        let mut early = Vec::new();
        for n in 0..steps {
            stepper.step(&mut u, dt).unwrap();
            let max = u.iter().fold(0.0f64, |m, v| m.max(v.abs()));
            assert!(
                max.is_finite() && max <= max_prev * (1.0 + 1e-12),
                "order {}: grew to {max}",
                stepper.order()
            );
            max_prev = max;
            if n == 4 {
                early = u.clone();
            }
        }
        // After 5 steps (t = 0.025, the smooth mode at e^-1) it is still
        // followed, to the first- or second-order error of so large a step.
        let u = early;
        let exact = smooth_mode_exact(dt * 5.0);
        let amp = exact.iter().fold(0.0f64, |m, v| m.max(v.abs()));
        let err = u
            .iter()
            .zip(&exact)
            .fold(0.0f64, |m, (a, b)| m.max((a - b).abs()));
        println!(
            "order {}: error {err:.3e} of amplitude {amp:.3e}",
            stepper.order()
        );
        assert!(err < 0.2 * amp, "order {}: {err} vs {amp}", stepper.order());
    }
}

#[test]
fn forward_euler_beyond_its_limit_is_reported_unstable() {
    let dt_explicit = criteria::diffusion_limit(1.0 / N as f64, 1, LAMBDA).unwrap();
    // Just inside the limit: bounded.
    let mut u = initial();
    let mut euler = Euler::default();
    for n in 0..2000 {
        euler
            .step(&mut Heat, n as f64, &mut u, 0.99 * dt_explicit)
            .unwrap();
    }
    assert!(u.iter().all(|v| v.abs() <= 1.1));
    // 1.5x beyond: the grid-scale mode grows by 2 per step until it overflows.
    let mut u = initial();
    let mut t = 0.0;
    let err = loop {
        match euler.step(&mut Heat, t, &mut u, 1.5 * dt_explicit) {
            Ok(()) => t += 1.5 * dt_explicit,
            Err(e) => break e,
        }
        assert!(t < 10_000.0 * dt_explicit, "instability never reported");
    };
    assert!(matches!(err, TimeError::NonFinite { .. }), "{err}");
    assert!(
        u.iter().all(|v| v.is_finite()),
        "the last finite state is kept"
    );
}

#[test]
fn crank_nicolson_is_second_order_and_backward_euler_first() {
    let t_end = 0.01;
    for (order, make) in [
        (
            1.0,
            ThetaMethod::backward_euler
                as fn(
                    usize,
                    &[(usize, usize, f64)],
                    Vec<f64>,
                ) -> Result<ThetaMethod, ImplicitError>,
        ),
        (2.0, ThetaMethod::crank_nicolson),
    ] {
        let mut errs = Vec::new();
        let steps = [10, 20, 40, 80];
        for &n in &steps {
            let mut s = make(N, &laplacian(), vec![0.0; N]).unwrap();
            let mut u = smooth_mode_exact(0.0);
            for _ in 0..n {
                s.step(&mut u, t_end / n as f64).unwrap();
            }
            let exact = smooth_mode_exact(t_end);
            errs.push(
                u.iter()
                    .zip(&exact)
                    .fold(0.0f64, |m, (a, b)| m.max((a - b).abs())),
            );
        }
        let slopes: Vec<f64> = errs.windows(2).map(|w| (w[0] / w[1]).log2()).collect();
        println!("theta order {order}: slopes {slopes:?}");
        for s in slopes {
            assert!((s - order).abs() < 0.1, "{s} vs {order}");
        }
    }
}

#[test]
fn bad_input_is_refused() {
    assert!(matches!(
        ThetaMethod::backward_euler(3, &[(0, 5, 1.0)], vec![0.0; 3]),
        Err(ImplicitError::BadEntry { row: 0, col: 5, .. })
    ));
    assert!(ThetaMethod::backward_euler(3, &[(0, 0, f64::NAN)], vec![0.0; 3]).is_err());
    let mut s = ThetaMethod::crank_nicolson(3, &[], vec![0.0; 3]).unwrap();
    assert!(matches!(
        s.step(&mut [0.0; 3], -1.0),
        Err(ImplicitError::Dt(_))
    ));
    assert!(matches!(
        s.step(&mut [0.0; 2], 0.1),
        Err(ImplicitError::Length { .. })
    ));
    // A singular I − θΔt A: A = (2/Δt) I with θ = ½ gives the zero matrix.
    let mut s =
        ThetaMethod::crank_nicolson(2, &[(0, 0, 20.0), (1, 1, 20.0)], vec![0.0; 2]).unwrap();
    let mut y = [1.0, 2.0];
    assert!(s.step(&mut y, 0.1).is_err());
    assert_eq!(y, [1.0, 2.0]);
}
