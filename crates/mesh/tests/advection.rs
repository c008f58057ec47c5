//! Linear advection against the exact translated solution: numerical
//! diffusion, convergence orders, stability, conservation, 2-D.

use hydrokit_mesh::{Advection, Boundary, Field, Limiter, Mesh, MeshError, MolIntegrator, Scheme};
use std::f64::consts::PI;

const TAU: f64 = 2.0 * PI;
const P1: [Boundary; 1] = [Boundary::Periodic];
const P2: [Boundary; 2] = [Boundary::Periodic, Boundary::Periodic];

/// Every scheme, for sweeps.
fn all_schemes() -> Vec<Scheme> {
    let mut s = vec![
        Scheme::Ftcs,
        Scheme::Upwind,
        Scheme::LaxFriedrichs,
        Scheme::LaxWendroff,
        Scheme::weno5(),
    ];
    for l in Limiter::ALL {
        s.push(Scheme::MusclHancock(l));
        s.push(Scheme::Muscl {
            limiter: l,
            integrator: MolIntegrator::SspRk2,
        });
    }
    s
}

/// Cell averages of sin(2π x) on a periodic unit mesh of n cells, shifted by s.
fn sine_averages(n: usize, shift: f64) -> Vec<f64> {
    let h = 1.0 / n as f64;
    (0..n)
        .map(|i| {
            let (a, b) = (i as f64 * h - shift, (i + 1) as f64 * h - shift);
            ((TAU * a).cos() - (TAU * b).cos()) / (TAU * h)
        })
        .collect()
}

fn l1(a: &[f64], b: &[f64], cell: f64) -> f64 {
    a.iter().zip(b).map(|(x, y)| (x - y).abs()).sum::<f64>() * cell
}

/// Least-squares slope of log(err) against log(1/n).
fn fitted_slope(ns: &[usize], errs: &[f64]) -> f64 {
    let xs: Vec<f64> = ns.iter().map(|&n| (1.0 / n as f64).ln()).collect();
    let ys: Vec<f64> = errs.iter().map(|e| e.ln()).collect();
    let m = xs.len() as f64;
    let (mx, my) = (xs.iter().sum::<f64>() / m, ys.iter().sum::<f64>() / m);
    let sxy: f64 = xs.iter().zip(&ys).map(|(x, y)| (x - mx) * (y - my)).sum();
    let sxx: f64 = xs.iter().map(|x| (x - mx).powi(2)).sum();
    sxy / sxx
}

/// L1 error after one period of sin(2πx) at n cells, with `dt(h)`.
fn sine_error(scheme: Scheme, n: usize, dt_of_h: impl Fn(f64) -> f64) -> f64 {
    let mesh = Mesh::<1>::unit(n).unwrap();
    let mut adv = Advection::new(mesh, [1.0], scheme, P1).unwrap();
    let init = sine_averages(n, 0.0);
    let mut u = Field::from_interior(mesh, scheme.ghosts(), &init).unwrap();
    let h = 1.0 / n as f64;
    let steps = (1.0 / dt_of_h(h)).ceil() as usize;
    let dt = 1.0 / steps as f64;
    for _ in 0..steps {
        adv.step(&mut u, dt).unwrap();
    }
    l1(&u.interior(), &init, h)
}

#[test]
fn upwind_numerical_diffusion_is_v_h_half_one_minus_c() {
    // The donor-cell update u_i ← (1 − C) u_i + C u_(i−1) moves the
    // profile's mean by C h and adds C (1 − C) h² to its variance per step:
    // variance grows as 2 D t with D = v h (1 − C)/2 exactly.
    let measure = |n: usize, c: f64, v: f64| -> (f64, f64) {
        let mesh = Mesh::<1>::unit(n).unwrap();
        let mut adv = Advection::new(mesh, [v], Scheme::Upwind, P1).unwrap();
        let (x0, s0) = (0.5, 0.03);
        let mut u = adv
            .field(|[x]| (-0.5 * ((x - x0) / s0).powi(2)).exp())
            .unwrap();
        let h = 1.0 / n as f64;
        let moments = |u: &Field<1>, centre: f64| {
            let vals = u.interior();
            let (mut m0, mut m1, mut m2) = (0.0, 0.0, 0.0);
            for (i, w) in vals.iter().enumerate() {
                // Position relative to the expected centre, wrapped.
                let mut d = (i as f64 + 0.5) * h - centre;
                d -= d.round();
                m0 += w;
                m1 += w * d;
                m2 += w * d * d;
            }
            let mean = m1 / m0;
            m2 / m0 - mean * mean
        };
        let var0 = moments(&u, x0);
        let dt = adv.dt(c).unwrap();
        let steps = (0.3 / dt).round() as usize;
        for _ in 0..steps {
            adv.step(&mut u, dt).unwrap();
        }
        let t = steps as f64 * dt;
        let var = moments(&u, x0 + v * t);
        let measured = (var - var0) / (2.0 * t);
        let theory = v.abs() * h * (1.0 - c) / 2.0;
        (measured, theory)
    };
    for c in [0.1, 0.25, 0.5, 0.75, 0.9] {
        for v in [1.0, -0.7] {
            let (d400, th400) = measure(400, c, v);
            let rel = (d400 / th400 - 1.0).abs();
            assert!(
                rel < 0.05,
                "C = {c}, v = {v}: D = {d400:e}, theory {th400:e}"
            );
            // Halving h halves D.
            let (d800, _) = measure(800, c, v);
            let ratio = d800 / d400;
            eprintln!(
                "C = {c}, v = {v}: D/theory = {:.6}, D(h/2)/D(h) = {ratio:.6}",
                d400 / th400
            );
            assert!(
                (ratio - 0.5).abs() < 0.025,
                "C = {c}: D(h/2)/D(h) = {ratio}"
            );
        }
    }
}

#[test]
fn convergence_slopes_match_the_formal_orders() {
    // (scheme, resolutions in the asymptotic range, dt(h), expected slope,
    // tolerance or minimum)
    let c = 0.5;
    let cases: Vec<(Scheme, Vec<usize>, f64, bool)> = vec![
        (Scheme::Upwind, vec![256, 512, 1024, 2048], 1.0, true),
        (Scheme::LaxFriedrichs, vec![256, 512, 1024, 2048], 1.0, true),
        (Scheme::LaxWendroff, vec![32, 64, 128, 256], 2.0, true),
        (
            Scheme::MusclHancock(Limiter::Mc),
            vec![32, 64, 128, 256],
            1.8,
            false,
        ),
        (
            Scheme::Muscl {
                limiter: Limiter::Mc,
                integrator: MolIntegrator::SspRk2,
            },
            vec![32, 64, 128, 256],
            1.8,
            false,
        ),
        (
            Scheme::MusclHancock(Limiter::VanLeer),
            vec![32, 64, 128, 256],
            1.8,
            false,
        ),
    ];
    for (scheme, ns, expected, exact_theory) in cases {
        let errs: Vec<f64> = ns
            .iter()
            .map(|&n| sine_error(scheme, n, |h| c * h))
            .collect();
        let slope = fitted_slope(&ns, &errs);
        eprintln!("{}: slope {slope:.3}, errors {errs:?}", scheme.name());
        if exact_theory {
            assert!(
                (slope - expected).abs() < 0.15,
                "{}: slope {slope} (errors {errs:?})",
                scheme.name()
            );
        } else {
            assert!(
                slope >= expected,
                "{}: slope {slope} (errors {errs:?})",
                scheme.name()
            );
        }
    }
    // WENO5 with SSP-RK3: Δt ∝ h^(5/3) so the third-order time error
    // (∝ Δt³ = h⁵) stays below the fifth-order space error (Jiang & Shu
    // 1996, section 4).
    let ns = [20, 40, 80, 160];
    let errs: Vec<f64> = ns
        .iter()
        .map(|&n| sine_error(Scheme::weno5(), n, |h| 0.5 * h * (20.0 * h).powf(2.0 / 3.0)))
        .collect();
    let slope = fitted_slope(&ns, &errs);
    eprintln!("weno5: slope {slope:.3}, errors {errs:?}");
    assert!(slope >= 4.5, "weno5: slope {slope} (errors {errs:?})");
}

#[test]
fn ftcs_error_grows_without_bound_and_is_stopped() {
    let mesh = Mesh::<1>::unit(100).unwrap();
    let mut adv = Advection::new(mesh, [1.0], Scheme::Ftcs, P1).unwrap();
    let mut u = adv
        .field(|[x]| (-0.5 * ((x - 0.5) / 0.05).powi(2)).exp())
        .unwrap();
    let dt = adv.dt(0.5).unwrap();
    let mut maxes = vec![u.max_abs()];
    let err = loop {
        match adv.step(&mut u, dt) {
            Ok(()) => maxes.push(u.max_abs()),
            Err(e) => break e,
        }
        assert!(maxes.len() < 100_000, "FTCS never stopped");
    };
    match err {
        MeshError::Unstable {
            step, value, limit, ..
        } => {
            assert_eq!(step as usize, maxes.len() - 1);
            assert!(value.abs() > limit);
        }
        other => panic!("expected Unstable, got {other}"),
    }
    // The error grew by orders of magnitude before the stop, and the field
    // keeps the last good (finite) state.
    assert!(*maxes.last().unwrap() > 100.0 * maxes[0]);
    assert!(u.interior().iter().all(|v| v.is_finite()));
    assert_eq!(u.max_abs(), *maxes.last().unwrap());
}

fn top_hat(x: f64) -> f64 {
    if (0.3..0.6).contains(&x) {
        1.0
    } else {
        0.0
    }
}

#[test]
fn upwind_is_monotone_up_to_c_one_and_blows_up_beyond() {
    let mesh = Mesh::<1>::unit(128).unwrap();
    for c in [0.25, 0.5, 0.75, 0.9, 1.0] {
        for v in [1.0, -1.0] {
            let mut adv = Advection::new(mesh, [v], Scheme::Upwind, P1).unwrap();
            let mut u = adv.field(|[x]| top_hat(x)).unwrap();
            let dt = adv.dt(c).unwrap();
            let (mut lo, mut hi, mut tv) = (u.min(), u.max(), u.total_variation(&P1));
            for _ in 0..300 {
                adv.step(&mut u, dt).unwrap();
                assert!(u.max() <= hi && u.min() >= lo, "C = {c}: new extremum");
                let tv_new = u.total_variation(&P1);
                assert!(tv_new <= tv + 1e-12, "C = {c}: TV grew {tv} -> {tv_new}");
                (lo, hi, tv) = (u.min(), u.max(), tv_new);
            }
        }
    }
    // C > 1 is refused, and when forced it blows up.
    assert_eq!(Scheme::Upwind.cfl_limit(1), Some(1.0));
    let adv = Advection::new(mesh, [1.0], Scheme::Upwind, P1).unwrap();
    let err = adv.dt(1.2).unwrap_err();
    assert!(matches!(err, MeshError::UnstableCfl { cfl, limit, .. } if cfl == 1.2 && limit == 1.0));
    assert!(err.to_string().contains("upwind"), "{err}");
    let mut adv = adv.allow_unstable(true);
    let mut u = adv.field(|[x]| top_hat(x)).unwrap();
    let dt = adv.dt(1.2).unwrap();
    let mut max = u.max();
    let err = (0..10_000)
        .find_map(|_| {
            let r = adv.step(&mut u, dt).err();
            max = max.max(u.max());
            r
        })
        .expect("upwind at C = 1.2 stayed bounded");
    assert!(matches!(err, MeshError::Unstable { .. }), "{err}");
    assert!(max > 1.0, "no growth before the stop");
}

#[test]
fn limited_muscl_is_tvd_and_lax_wendroff_overshoots() {
    let mesh = Mesh::<1>::unit(128).unwrap();
    let mut schemes: Vec<(Scheme, f64)> = Vec::new();
    for l in Limiter::ALL {
        schemes.push((Scheme::MusclHancock(l), 0.8));
        schemes.push((Scheme::MusclHancock(l), 1.0));
        // Forward-Euler stages of MOL-MUSCL are TVD for C ≤ 1/2; SSP-RK2
        // keeps that bound.
        schemes.push((
            Scheme::Muscl {
                limiter: l,
                integrator: MolIntegrator::SspRk2,
            },
            0.5,
        ));
    }
    for (scheme, c) in schemes {
        let mut adv = Advection::new(mesh, [1.0], scheme, P1).unwrap();
        let mut u = adv.field(|[x]| top_hat(x)).unwrap();
        let dt = adv.dt(c).unwrap();
        let mut tv = u.total_variation(&P1);
        for _ in 0..256 {
            adv.step(&mut u, dt).unwrap();
            let tv_new = u.total_variation(&P1);
            assert!(
                tv_new <= tv + 1e-12,
                "{} at C = {c}: TV {tv} -> {tv_new}",
                scheme.name()
            );
            assert!(
                u.max() <= 1.0 + 1e-12 && u.min() >= -1e-12,
                "{}",
                scheme.name()
            );
            tv = tv_new;
        }
    }
    // Lax–Wendroff at a step: the dispersive wiggles overshoot both levels.
    let mut adv = Advection::new(mesh, [1.0], Scheme::LaxWendroff, P1).unwrap();
    let mut u = adv.field(|[x]| top_hat(x)).unwrap();
    let tv0 = u.total_variation(&P1);
    adv.run(&mut u, 0.0, 0.25, 0.5).unwrap();
    let (over, under) = (u.max() - 1.0, -u.min());
    assert!(
        over > 0.05 && under > 0.05,
        "overshoot {over}, undershoot {under}"
    );
    assert!(u.total_variation(&P1) > tv0 * 1.1);
}

#[test]
fn upwind_at_c_one_translates_exactly() {
    let n = 64;
    let mesh = Mesh::<1>::unit(n).unwrap();
    for v in [1.0, -1.0] {
        let mut adv = Advection::new(mesh, [v], Scheme::Upwind, P1).unwrap();
        let mut u = adv.field(|[x]| (TAU * x).sin() + top_hat(x)).unwrap();
        let init = u.interior();
        let dt = adv.dt(1.0).unwrap();
        for k in 1..=n {
            adv.step(&mut u, dt).unwrap();
            let now = u.interior();
            for (i, value) in now.iter().enumerate() {
                let src = if v > 0.0 {
                    (i + n - k % n) % n
                } else {
                    (i + k) % n
                };
                assert!((value - init[src]).abs() < 1e-14, "step {k} cell {i}");
            }
        }
    }
}

#[test]
fn constants_stay_constant_and_mass_is_conserved() {
    let mesh1 = Mesh::<1>::unit(50).unwrap();
    let mesh2 = Mesh::<2>::unit(24).unwrap();
    for scheme in all_schemes() {
        // A constant: every flux difference vanishes.
        let mut adv = Advection::new(mesh1, [0.8], scheme, P1).unwrap();
        let mut u = adv.field(|_| 3.7).unwrap();
        let dt = adv.dt(0.5).unwrap();
        for _ in 0..20 {
            adv.step(&mut u, dt).unwrap();
        }
        let dev = u
            .interior()
            .iter()
            .map(|v| (v - 3.7).abs())
            .fold(0.0, f64::max);
        assert!(
            dev < 1e-14,
            "{}: constant drifted by {dev:e}",
            scheme.name()
        );

        let mut adv = Advection::new(mesh2, [0.8, -0.5], scheme, P2).unwrap();
        let mut u = adv.field(|_| 3.7).unwrap();
        let dt = adv.dt(0.5).unwrap();
        for _ in 0..20 {
            adv.step(&mut u, dt).unwrap();
        }
        let dev = u
            .interior()
            .iter()
            .map(|v| (v - 3.7).abs())
            .fold(0.0, f64::max);
        assert!(
            dev < 1e-14,
            "{} 2-D: constant drifted by {dev:e}",
            scheme.name()
        );

        // Mass: telescoping fluxes on a periodic mesh.
        let mut adv = Advection::new(mesh2, [0.8, -0.5], scheme, P2).unwrap();
        let mut u = adv
            .field(|[x, y]| (-((x - 0.4).powi(2) + (y - 0.6).powi(2)) / 0.02).exp() + top_hat(x))
            .unwrap();
        let m0 = u.total();
        let dt = adv.dt(0.4).unwrap();
        let steps = if scheme == Scheme::Ftcs { 30 } else { 100 };
        for _ in 0..steps {
            adv.step(&mut u, dt).unwrap();
        }
        let drift = (u.total() - m0).abs() / m0;
        assert!(drift < 1e-13, "{}: mass drift {drift:e}", scheme.name());
    }
}

/// L1 error of the diagonal plane wave sin(2π(x + y)) after t = 1 on n², and
/// of sin(2πx) on n cells in 1-D, both at Courant number c.
fn diagonal_errors(scheme: Scheme, n: usize, c: f64) -> (f64, f64) {
    let e1 = sine_error(scheme, n, |h| c * h);
    let mesh = Mesh::<2>::unit(n).unwrap();
    let mut adv = Advection::new(mesh, [1.0, 1.0], scheme, P2).unwrap();
    let h = 1.0 / n as f64;
    // Cell averages of sin(2π(x + y)).
    let avg = |i: usize, j: usize| {
        let (x0, y0) = (i as f64 * h, j as f64 * h);
        let f = |x: f64, y: f64| -(TAU * (x + y)).sin() / (TAU * TAU);
        (f(x0 + h, y0 + h) - f(x0 + h, y0) - f(x0, y0 + h) + f(x0, y0)) / (h * h)
    };
    let init: Vec<f64> = (0..n * n).map(|k| avg(k % n, k / n)).collect();
    let mut u = Field::from_interior(mesh, scheme.ghosts(), &init).unwrap();
    let dt = adv.dt(c).unwrap();
    let steps = (1.0 / dt).ceil() as usize;
    for _ in 0..steps {
        adv.step(&mut u, 1.0 / steps as f64).unwrap();
    }
    (l1(&u.interior(), &init, h * h), e1)
}

#[test]
fn diagonal_advection_in_2d_matches_1d() {
    // Upwind's modified equation in 2-D (Taylor-expanding the unsplit
    // donor-cell update) is u_t + v·∇u = Σ_d (h v_d/2) ∂_dd u − (Δt/2)(v·∇)²u.
    // For the diagonal plane wave (v = (1, 1), ∂_xx = ∂_yy = ∂_xy = −k²,
    // k = 2π, Δt = C h/2) its amplitude decays at a_2 = k² h (1 − C) per unit
    // time; the 1-D wave at a_1 = k² h (1 − C)/2. The L1 errors after t = 1
    // are (2/π)(1 − e^(−a)) in both cases, so their ratio is fixed:
    let n = 256;
    let (e2, e1) = diagonal_errors(Scheme::Upwind, n, 0.5);
    let a1 = TAU * TAU * (1.0 - 0.5) / (2.0 * n as f64);
    let predicted = (1.0 - (-2.0 * a1).exp()) / (1.0 - (-a1).exp());
    let ratio = e2 / e1;
    assert!(
        (ratio / predicted - 1.0).abs() < 0.02,
        "upwind 2-D/1-D error ratio {ratio}, modified equation {predicted}"
    );
    // The higher-order schemes: the 2-D diagonal error between 1 and 3
    // times the 1-D error at the same resolution (upwind's factor 2 comes
    // from the wave's |k|² = 2 (2π)² along the diagonal; the leading error
    // terms of the others scale with |k| the same way up to their different
    // Courant-number dependence: measured 2.00 Lax–Wendroff, 1.53
    // MUSCL–Hancock MC, 2.00 WENO5 at 64²), and the same order within 0.3.
    for scheme in [
        Scheme::LaxWendroff,
        Scheme::MusclHancock(Limiter::Mc),
        Scheme::weno5(),
    ] {
        let (a2, a1) = diagonal_errors(scheme, 32, 0.5);
        let (b2, b1) = diagonal_errors(scheme, 64, 0.5);
        let ratio = b2 / b1;
        eprintln!("{}: 2-D/1-D error ratio {ratio:.3}", scheme.name());
        assert!(
            (1.0..=3.0).contains(&ratio),
            "{}: 2-D/1-D error ratio {ratio} ({b2:e} vs {b1:e})",
            scheme.name()
        );
        let (o2, o1) = ((a2 / b2).log2(), (a1 / b1).log2());
        assert!(
            (o2 - o1).abs() < 0.3,
            "{}: orders {o2} (2-D) vs {o1} (1-D)",
            scheme.name()
        );
    }
}

#[test]
fn muscl_hancock_2d_diagonal_top_hat_stays_bounded() {
    // Unsplit MUSCL–Hancock without corner coupling, diagonal flow at
    // C = Σ_d C_d ≤ 1: no growth of the maximum over many crossings.
    let mesh = Mesh::<2>::unit(48).unwrap();
    for c in [0.5, 0.9, 1.0] {
        let mut adv =
            Advection::new(mesh, [1.0, 1.0], Scheme::MusclHancock(Limiter::Mc), P2).unwrap();
        let mut u = adv.field(|[x, y]| top_hat(x) * top_hat(y)).unwrap();
        adv.run(&mut u, 0.0, 2.0, c).unwrap();
        assert!(
            u.max() <= 1.0 + 1e-3 && u.min() >= -1e-3,
            "C = {c}: [{}, {}]",
            u.min(),
            u.max()
        );
    }
}

#[test]
fn results_do_not_depend_on_the_thread_count() {
    let run = |threads: usize| {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap();
        pool.install(|| {
            let mesh = Mesh::<2>::unit(40).unwrap();
            let mut adv = Advection::new(mesh, [1.0, 0.3], Scheme::weno5(), P2).unwrap();
            let mut u = adv.field(|[x, y]| top_hat(x) + (TAU * y).sin()).unwrap();
            adv.run(&mut u, 0.0, 0.3, 0.8).unwrap();
            // 4e4 cells: large enough for hydrokit-time's parallel stage
            // combinations, and MUSCL–Hancock for the one-step path.
            let mesh = Mesh::<1>::unit(40_000).unwrap();
            let mut adv = Advection::new(mesh, [1.0], Scheme::weno5(), P1).unwrap();
            let mut z = adv.field(|[x]| top_hat(x)).unwrap();
            for _ in 0..3 {
                adv.step(&mut z, 1e-5).unwrap();
            }
            let mut adv =
                Advection::new(mesh, [1.0], Scheme::MusclHancock(Limiter::Mc), P1).unwrap();
            let mut w = adv.field(|[x]| top_hat(x)).unwrap();
            for _ in 0..5 {
                adv.step(&mut w, 1e-5).unwrap();
            }
            (u.interior(), w.interior(), z.interior())
        })
    };
    assert_eq!(run(1), run(2));
}

#[test]
fn outflow_lets_the_profile_leave_and_reflecting_mirrors() {
    let mesh = Mesh::<1>::unit(100).unwrap();
    let mut adv = Advection::new(
        mesh,
        [1.0],
        Scheme::MusclHancock(Limiter::Mc),
        [Boundary::Outflow],
    )
    .unwrap();
    let mut u = adv
        .field(|[x]| (-0.5 * ((x - 0.7) / 0.05).powi(2)).exp())
        .unwrap();
    adv.run(&mut u, 0.0, 0.8, 0.8).unwrap();
    // The pulse has left through the right edge; nothing came back in.
    assert!(u.max_abs() < 1e-6, "left over {}", u.max_abs());

    // Reflecting ghost cells mirror the interior (an even reflection).
    let mut f =
        Field::from_interior(mesh, 3, &(0..100).map(|i| i as f64).collect::<Vec<_>>()).unwrap();
    f.fill_ghosts(&[Boundary::Reflecting]);
    let d = f.data();
    assert_eq!(&d[0..3], &[2.0, 1.0, 0.0]);
    assert_eq!(&d[103..106], &[99.0, 98.0, 97.0]);
    f.fill_ghosts(&[Boundary::Periodic]);
    let d = f.data();
    assert_eq!(&d[0..3], &[97.0, 98.0, 99.0]);
    assert_eq!(&d[103..106], &[0.0, 1.0, 2.0]);
    f.fill_ghosts(&[Boundary::Outflow]);
    let d = f.data();
    assert_eq!(&d[0..3], &[0.0, 0.0, 0.0]);
    assert_eq!(&d[103..106], &[99.0, 99.0, 99.0]);
}

#[test]
fn bad_input_is_refused_with_the_field_and_value() {
    let e = Mesh::<2>::new([10, 0], [0.0; 2], [1.0; 2]).unwrap_err();
    assert_eq!(
        e.to_string(),
        "invalid cells on axis 1: n = 0, must be >= 1"
    );
    let e = Mesh::<1>::new([10], [1.0], [1.0]).unwrap_err();
    assert!(e.to_string().contains("lo = 1, hi = 1"), "{e}");
    let e = Mesh::<1>::new([10], [0.0], [f64::NAN]).unwrap_err();
    assert!(matches!(e, MeshError::Extent { axis: 0, .. }));
    let mesh = Mesh::<1>::unit(10).unwrap();
    let e = Advection::new(mesh, [f64::NAN], Scheme::Upwind, P1).unwrap_err();
    assert!(e.to_string().contains("velocity = NaN"), "{e}");
    let mut adv = Advection::new(mesh, [1.0], Scheme::weno5(), P1).unwrap();
    let mut thin = Field::from_fn(mesh, 2, |_| 0.0).unwrap();
    let e = adv.step(&mut thin, 0.01).unwrap_err();
    assert_eq!(
        e.to_string(),
        "field has 2 ghost layers, the scheme weno5 needs 3"
    );
    let mut u = adv.field(|_| 1.0).unwrap();
    for dt in [0.0, -1.0, f64::INFINITY, f64::NAN] {
        assert!(matches!(
            adv.step(&mut u, dt),
            Err(MeshError::Parameter { name: "dt", .. })
        ));
    }
    for cfl in [0.0, -0.5, f64::NAN] {
        assert!(matches!(
            adv.dt(cfl),
            Err(MeshError::Parameter { name: "cfl", .. })
        ));
    }
    let other = Mesh::<1>::unit(11).unwrap();
    let mut w = Field::from_fn(other, 3, |_| 0.0).unwrap();
    assert!(matches!(
        adv.step(&mut w, 0.01),
        Err(MeshError::MeshMismatch { .. })
    ));
    let e = Field::from_fn(mesh, 1, |[x]| if x > 0.5 { f64::NAN } else { 0.0 }).unwrap_err();
    assert_eq!(e.to_string(), "non-finite value NaN in cell [5]");
    let e = Field::from_interior(mesh, 1, &[1.0; 3]).unwrap_err();
    assert_eq!(e.to_string(), "interior values has length 3, expected 10");
    assert!(matches!(Field::zeros(mesh, 0), Err(MeshError::Ghosts(0))));
    // Upwind at a dt above C = 1 is refused in step() too.
    let mut adv = Advection::new(mesh, [1.0], Scheme::Upwind, P1).unwrap();
    let mut u = adv.field(|_| 1.0).unwrap();
    assert!(matches!(
        adv.step(&mut u, 0.2),
        Err(MeshError::UnstableCfl { .. })
    ));
    // Storage (ghosts included) beyond the cell limit is refused before
    // anything is allocated.
    let huge = Mesh::<1>::new([hydrokit_mesh::MAX_CELLS], [0.0], [1.0]).unwrap();
    assert!(matches!(
        Field::zeros(huge, 3),
        Err(MeshError::TooManyCells { .. })
    ));
    // A NaN left in a ghost cell is refilled, not reported.
    let mut adv = Advection::new(mesh, [1.0], Scheme::weno5(), P1).unwrap();
    let mut u = adv.field(|[x]| x).unwrap();
    u.data_mut()[0] = f64::NAN;
    adv.step(&mut u, 0.01).unwrap();
    // Zero velocity: no CFL limit.
    let adv = Advection::new(mesh, [0.0], Scheme::Upwind, P1).unwrap();
    assert_eq!(adv.dt(0.5).unwrap(), f64::INFINITY);
}

#[test]
fn negative_velocity_mirrors_positive_for_every_scheme() {
    // Advecting the mirror image with −v gives the mirror image of the
    // result with +v (the upwind side must flip with the sign of v).
    let n = 64;
    let mesh = Mesh::<1>::unit(n).unwrap();
    let profile =
        |x: f64| top_hat(x) + 0.3 * (TAU * x).sin() + 0.2 * (-((x - 0.2) / 0.05).powi(2)).exp();
    for scheme in all_schemes() {
        let run = |v: f64, f: &dyn Fn(f64) -> f64| {
            let mut adv = Advection::new(mesh, [v], scheme, P1).unwrap();
            let mut u = adv.field(|[x]| f(x)).unwrap();
            let dt = adv.dt(0.4).unwrap();
            for _ in 0..if scheme == Scheme::Ftcs { 5 } else { 40 } {
                adv.step(&mut u, dt).unwrap();
            }
            u.interior()
        };
        let plus = run(1.0, &profile);
        let minus = run(-1.0, &|x: f64| profile(1.0 - x));
        for i in 0..n {
            let d = (plus[i] - minus[n - 1 - i]).abs();
            assert!(d < 1e-13, "{}: cell {i} differs by {d:e}", scheme.name());
        }
    }
}

#[test]
fn lax_wendroff_is_second_order_on_rectangular_cells() {
    // Δy = Δx/2 and v = (1, 0.5): every axis has its own Δx in the flux
    // and the mixed term.
    let err = |n: usize| {
        let mesh = Mesh::<2>::new([n, 2 * n], [0.0; 2], [1.0; 2]).unwrap();
        let mut adv = Advection::new(mesh, [1.0, 0.5], Scheme::LaxWendroff, P2).unwrap();
        let f = |x: f64, y: f64| (TAU * (x + y)).sin();
        let mut u = adv.field(|[x, y]| f(x, y)).unwrap();
        let dt = adv.dt(0.5).unwrap();
        let steps = (1.0 / dt).ceil() as usize;
        for _ in 0..steps {
            adv.step(&mut u, 1.0 / steps as f64).unwrap();
        }
        // After t = 1 the wave has moved by (1, 0.5): back to f(x, y + 0.5).
        let mut e = 0.0;
        for (k, v) in u.interior().iter().enumerate() {
            let [x, y] = mesh.centre(mesh.unflatten(k));
            e += (v - f(x, y - 0.5)).abs();
        }
        e / mesh.cells() as f64
    };
    let (a, b) = (err(32), err(64));
    let order = (a / b).log2();
    assert!((order - 2.0).abs() < 0.15, "order {order} ({a:e}, {b:e})");
}

#[test]
fn cfl_limits_in_two_and_three_dimensions() {
    let mesh = Mesh::<2>::unit(32).unwrap();
    for scheme in [Scheme::LaxFriedrichs, Scheme::LaxWendroff] {
        let limit = scheme.cfl_limit(2).unwrap();
        assert!((limit - 0.5f64.sqrt()).abs() < 1e-15);
        assert_eq!(scheme.cfl_limit(3), Some(1.0 / 3f64.sqrt()));
        assert_eq!(scheme.cfl_limit(1), Some(1.0));
        let adv = Advection::new(mesh, [1.0, 0.0], scheme, P2).unwrap();
        assert!(matches!(adv.dt(0.95), Err(MeshError::UnstableCfl { .. })));
        // At the limit, along an axis and along the diagonal, noise stays
        // bounded for 600 steps.
        for v in [[1.0, 0.0], [1.0, 1.0]] {
            let mut adv = Advection::new(mesh, v, scheme, P2).unwrap();
            let mut u = adv
                .field(|[x, y]| ((1234.5 * x * x + 987.6 * y).sin() * 43758.5453).fract())
                .unwrap();
            let max0 = u.max_abs();
            let dt = adv.dt(limit).unwrap();
            for _ in 0..600 {
                adv.step(&mut u, dt).unwrap();
            }
            assert!(
                u.max_abs() <= max0 * (1.0 + 1e-9),
                "{} {v:?}",
                scheme.name()
            );
        }
    }
}

#[test]
fn overflow_and_mol_blow_ups_are_stopped_with_the_last_good_state() {
    // A one-step scheme without a growth limit still stops at ∞.
    let mesh = Mesh::<1>::unit(50).unwrap();
    let mut adv = Advection::new(mesh, [1.0], Scheme::Ftcs, P1)
        .unwrap()
        .growth_limit(f64::INFINITY)
        .unwrap();
    let mut u = adv.field(|[x]| top_hat(x)).unwrap();
    let dt = adv.dt(0.9).unwrap();
    let mut last = u.interior();
    let err = (0..1_000_000)
        .find_map(|_| {
            last = u.interior();
            adv.step(&mut u, dt).err()
        })
        .expect("FTCS never overflowed");
    assert!(
        matches!(err, MeshError::Unstable { limit, .. } if limit == f64::INFINITY),
        "{err}"
    );
    assert_eq!(u.interior(), last);
    assert!(last.iter().all(|v| v.is_finite()));
    // Method-of-lines MUSCL with forward Euler beyond its C = ½ bound.
    let mut adv = Advection::new(
        mesh,
        [1.0],
        Scheme::Muscl {
            limiter: Limiter::Superbee,
            integrator: MolIntegrator::Euler,
        },
        P1,
    )
    .unwrap()
    .allow_unstable(true);
    assert!(Advection::new(mesh, [1.0], adv.scheme(), P1)
        .unwrap()
        .dt(0.9)
        .is_err());
    let mut u = adv
        .field(|[x]| top_hat(x) + 0.01 * (40.0 * x).sin())
        .unwrap();
    let dt = adv.dt(2.5).unwrap();
    let mut last = u.interior();
    let err = (0..100_000)
        .find_map(|_| {
            last = u.interior();
            adv.step(&mut u, dt).err()
        })
        .expect("MOL MUSCL at C = 2.5 stayed bounded");
    assert!(matches!(err, MeshError::Unstable { .. }), "{err}");
    assert_eq!(u.interior(), last);
}

#[test]
fn three_dimensional_advection_conserves_and_converges() {
    let mesh = Mesh::<3>::new([10, 8, 6], [0.0; 3], [1.0, 0.8, 0.9]).unwrap();
    let p3 = [Boundary::Periodic; 3];
    for scheme in all_schemes() {
        let mut adv = Advection::new(mesh, [0.8, -0.5, 0.3], scheme, p3).unwrap();
        let mut c = adv.field(|_| 2.5).unwrap();
        let mut u = adv
            .field(|[x, y, z]| ((17.0 * x + 3.0 * y * y + 5.0 * z).sin() * 1e3).fract())
            .unwrap();
        let m0 = u.total();
        let dt = adv.dt(0.4).unwrap();
        let steps = if scheme == Scheme::Ftcs { 5 } else { 30 };
        for _ in 0..steps {
            adv.step(&mut c, dt).unwrap();
            adv.step(&mut u, dt).unwrap();
        }
        let dev = c
            .interior()
            .iter()
            .map(|v| (v - 2.5).abs())
            .fold(0.0, f64::max);
        assert!(
            dev < 1e-13,
            "{}: constant drifted by {dev:e}",
            scheme.name()
        );
        assert!(
            (u.total() - m0).abs() < 1e-13 * m0.abs().max(1.0),
            "{}",
            scheme.name()
        );
    }
    // Diagonal wave sin 2π(x + y + z): Lax–Wendroff second order.
    let err = |n: usize| {
        let mesh = Mesh::<3>::unit(n).unwrap();
        let mut adv = Advection::new(mesh, [1.0; 3], Scheme::LaxWendroff, p3).unwrap();
        let f = |x: f64, y: f64, z: f64| (TAU * (x + y + z)).sin();
        let mut u = adv.field(|[x, y, z]| f(x, y, z)).unwrap();
        let dt = adv.dt(0.5).unwrap();
        let steps = (1.0 / dt).ceil() as usize;
        for _ in 0..steps {
            adv.step(&mut u, 1.0 / steps as f64).unwrap();
        }
        let e: f64 = u
            .interior()
            .iter()
            .enumerate()
            .map(|(k, v)| {
                let [x, y, z] = mesh.centre(mesh.unflatten(k));
                (v - f(x, y, z)).abs()
            })
            .sum();
        e / mesh.cells() as f64
    };
    let order = (err(16) / err(32)).log2();
    assert!((order - 2.0).abs() < 0.15, "3-D Lax–Wendroff order {order}");
}

#[test]
fn progress_round_trips_and_a_bad_reference_is_refused() {
    let mesh = Mesh::<1>::unit(32).unwrap();
    let mut adv = Advection::new(mesh, [1.0], Scheme::Upwind, [Boundary::Periodic]).unwrap();
    let mut u = Field::from_interior(mesh, 1, &sine_averages(32, 0.0)).unwrap();
    adv.step(&mut u, 0.01).unwrap();
    let progress = adv.progress();
    assert_eq!(progress.steps, 1);
    assert!(progress.reference.is_some());
    let mut other = Advection::new(mesh, [1.0], Scheme::Upwind, [Boundary::Periodic]).unwrap();
    other.set_progress(progress).unwrap();
    assert_eq!(other.progress(), progress);
    let bad = hydrokit_mesh::SolverProgress {
        reference: Some(f64::INFINITY),
        ..progress
    };
    let e = other.set_progress(bad).unwrap_err();
    assert!(e.to_string().contains("growth reference"), "{e}");
}
