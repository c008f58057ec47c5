//! The Euler equations on the mesh against the exact Riemann solution and
//! the Sedov blast of hydrokit-exact; conservation, symmetry, positivity.

use hydrokit_exact::riemann::{solve, Primitive as P1};
use hydrokit_exact::sedov::Sedov;
use hydrokit_mesh::{
    Boundary, Euler, EulerScheme, EulerState, Limiter, Mesh, MeshError, MolIntegrator, Primitive,
    Reconstruction, RiemannSolver, Stepping,
};

const GAMMA: f64 = 1.4;
const TAU: f64 = std::f64::consts::TAU;
const OUT1: [Boundary; 1] = [Boundary::Outflow];

/// A shock tube on [0, 1] with the diaphragm at x0, run to t; returns the
/// L1 density error against the exact solution at cell centres and the
/// final state.
fn tube(
    scheme: EulerScheme,
    n: usize,
    left: P1,
    right: P1,
    x0: f64,
    t: f64,
    cfl: f64,
) -> Result<(f64, EulerState<1>), MeshError> {
    let mesh = Mesh::<1>::unit(n).unwrap();
    let mut euler = Euler::new(mesh, GAMMA, scheme, OUT1)?;
    let mut state = euler.state(|[x]| {
        let w = if x < x0 { left } else { right };
        Primitive {
            rho: w.rho,
            v: [w.u],
            p: w.p,
        }
    })?;
    euler.run(&mut state, 0.0, t, cfl)?;
    let exact = solve(left, right, GAMMA).unwrap();
    let h = 1.0 / n as f64;
    let l1 = state
        .primitives()
        .iter()
        .enumerate()
        .map(|(i, w)| {
            let x = (i as f64 + 0.5) * h;
            (w.rho - exact.sample((x - x0) / t).rho).abs()
        })
        .sum::<f64>()
        * h;
    Ok((l1, state))
}

fn sod_left() -> P1 {
    P1::new(1.0, 0.0, 1.0)
}
fn sod_right() -> P1 {
    P1::new(0.125, 0.0, 0.1)
}

fn slope(ns: &[usize], errs: &[f64]) -> f64 {
    let xs: Vec<f64> = ns.iter().map(|&n| (1.0 / n as f64).ln()).collect();
    let ys: Vec<f64> = errs.iter().map(|e| e.ln()).collect();
    let m = xs.len() as f64;
    let (mx, my) = (xs.iter().sum::<f64>() / m, ys.iter().sum::<f64>() / m);
    let sxy: f64 = xs.iter().zip(&ys).map(|(x, y)| (x - mx) * (y - my)).sum();
    let sxx: f64 = xs.iter().map(|x| (x - mx).powi(2)).sum();
    sxy / sxx
}

#[test]
fn sod_l1_errors_and_convergence() {
    let ns = [128, 256, 512, 1024];
    // Discontinuities bound the L1 rate: a shock converges as h, a contact
    // as h^(p/(p+1)) for a scheme of order p (h^½ first order, h^⅔ second
    // order; Harten 1983), so the Sod slope lies between those.
    let schemes = [
        (
            "default (hllc, plm-mc, vl2)",
            EulerScheme::default(),
            0.6,
            1.0,
        ),
        (
            "exact, plm-mc, vl2",
            EulerScheme {
                riemann: RiemannSolver::Exact,
                ..EulerScheme::default()
            },
            0.6,
            1.0,
        ),
        (
            "hlle, plm-van-leer, ssp-rk2",
            EulerScheme {
                riemann: RiemannSolver::Hlle,
                reconstruction: Reconstruction::Linear(Limiter::VanLeer),
                stepping: Stepping::Mol(MolIntegrator::SspRk2),
            },
            0.6,
            1.0,
        ),
        (
            "godunov hllc",
            EulerScheme::godunov(RiemannSolver::Hllc),
            0.45,
            1.0,
        ),
    ];
    let mut at128 = Vec::new();
    for (name, scheme, lo, hi) in schemes {
        let cfl = if scheme.stepping == Stepping::VanLeer {
            0.8
        } else {
            0.5
        };
        let errs: Vec<f64> = ns
            .iter()
            .map(|&n| {
                tube(scheme, n, sod_left(), sod_right(), 0.5, 0.2, cfl)
                    .unwrap()
                    .0
            })
            .collect();
        let s = slope(&ns, &errs);
        eprintln!("{name}: L1(rho) {errs:?}, slope {s:.3}");
        assert!((lo..=hi).contains(&s), "{name}: slope {s}");
        at128.push(errs[0]);
    }
    // Athena++'s Sod regression threshold at 128 cells.
    assert!(
        at128[0] < 0.011,
        "default scheme at 128 cells: {}",
        at128[0]
    );
    // Second order beats first order at equal resolution.
    assert!(at128[0] < 0.7 * at128[3]);
}

#[test]
fn toro_tests_run_clean() {
    // Toro (2009) Table 4.1: (left, right, end time), diaphragm at 0.5.
    let tests = [
        (P1::new(1.0, 0.0, 1.0), P1::new(0.125, 0.0, 0.1), 0.25),
        (P1::new(1.0, -2.0, 0.4), P1::new(1.0, 2.0, 0.4), 0.15),
        (P1::new(1.0, 0.0, 1000.0), P1::new(1.0, 0.0, 0.01), 0.012),
        (P1::new(1.0, 0.0, 0.01), P1::new(1.0, 0.0, 100.0), 0.035),
        (
            P1::new(5.99924, 19.5975, 460.894),
            P1::new(5.99242, -6.19633, 46.0950),
            0.035,
        ),
    ];
    for riemann in [
        RiemannSolver::Hllc,
        RiemannSolver::Hlle,
        RiemannSolver::Exact,
    ] {
        let scheme = EulerScheme {
            riemann,
            ..EulerScheme::default()
        };
        for (k, (l, r, t)) in tests.iter().enumerate() {
            let (l1, state) = tube(scheme, 200, *l, *r, 0.5, *t, 0.8)
                .unwrap_or_else(|e| panic!("{} test {}: {e}", riemann.name(), k + 1));
            for w in state.primitives() {
                assert!(w.rho > 0.0 && w.p > 0.0 && w.v[0].is_finite());
            }
            // Density scale of the problem, for a relative figure.
            let scale = l.rho.max(r.rho);
            eprintln!(
                "{} test {}: L1(rho)/rho_max = {:.4}",
                riemann.name(),
                k + 1,
                l1 / scale
            );
            assert!(
                l1 / scale < 0.1,
                "{} test {}: L1 {l1}",
                riemann.name(),
                k + 1
            );
        }
    }
}

#[test]
fn periodic_runs_conserve_mass_momentum_and_energy() {
    let mesh = Mesh::<2>::unit(32).unwrap();
    for scheme in [
        EulerScheme::default(),
        EulerScheme {
            riemann: RiemannSolver::Exact,
            reconstruction: Reconstruction::Linear(Limiter::Minmod),
            stepping: Stepping::Mol(MolIntegrator::SspRk3),
        },
    ] {
        let mut euler = Euler::new(mesh, GAMMA, scheme, [Boundary::Periodic; 2]).unwrap();
        let mut state = euler
            .state(|[x, y]| Primitive {
                rho: 1.0
                    + 0.5 * (TAU * x).sin() * (TAU * y).cos()
                    + if x < 0.3 { 1.0 } else { 0.0 },
                v: [0.3 + 0.2 * (TAU * y).sin(), -0.1],
                p: 1.0 + 0.3 * (TAU * (x + y)).cos(),
            })
            .unwrap();
        let t0 = state.totals();
        euler.run(&mut state, 0.0, 0.2, 0.6).unwrap();
        let t1 = state.totals();
        let rel = |a: f64, b: f64, s: f64| (a - b).abs() / s;
        assert!(
            rel(t1.mass, t0.mass, t0.mass) < 1e-13,
            "mass {} -> {}",
            t0.mass,
            t1.mass
        );
        assert!(rel(t1.energy, t0.energy, t0.energy) < 1e-13, "energy");
        for d in 0..2 {
            // Momentum relative to the mass (its natural scale here).
            assert!(
                rel(t1.momentum[d], t0.momentum[d], t0.mass) < 1e-13,
                "momentum {d}"
            );
        }
    }
}

#[test]
fn planar_sod_along_x_and_y_is_identical_and_the_diagonal_matches_1d() {
    let n = 100;
    let sod = |x: f64| {
        if x < 0.5 {
            (1.0, 1.0)
        } else {
            (0.125, 0.1)
        }
    };
    let scheme = EulerScheme::default();
    // Along x on n × 4, along y on 4 × n (outflow, so the transverse axis
    // is uniform): the same arithmetic, bit for bit.
    let run2 = |nx: usize, ny: usize, along_x: bool| {
        let mesh = Mesh::<2>::new(
            [nx, ny],
            [0.0; 2],
            [nx as f64 / n as f64, ny as f64 / n as f64],
        )
        .unwrap();
        let mut e = Euler::new(mesh, GAMMA, scheme, [Boundary::Outflow; 2]).unwrap();
        let mut s = e
            .state(|[x, y]| {
                let (rho, p) = sod(if along_x { x } else { y });
                Primitive {
                    rho,
                    v: [0.0; 2],
                    p,
                }
            })
            .unwrap();
        e.run(&mut s, 0.0, 0.2, 0.8).unwrap();
        s
    };
    let sx = run2(n, 4, true);
    let sy = run2(4, n, false);
    for i in 0..n {
        for j in 0..4 {
            let a = sx.primitive([i, j]);
            let b = sy.primitive([j, i]);
            assert_eq!(a.rho.to_bits(), b.rho.to_bits(), "rho at {i}");
            assert_eq!(a.p.to_bits(), b.p.to_bits(), "p at {i}");
            assert_eq!(a.v[0].to_bits(), b.v[1].to_bits(), "v at {i}");
            assert_eq!(a.v[1].to_bits(), b.v[0].to_bits(), "v_t at {i}");
        }
    }
    // The 2-D runs reproduce the 1-D run (same cells along the flow).
    let (_, s1) = tube(scheme, n, sod_left(), sod_right(), 0.5, 0.2, 0.8).unwrap();
    let w1 = s1.primitives();
    let max_dev = (0..n)
        .map(|i| (sx.primitive([i, 1]).rho - w1[i].rho).abs())
        .fold(0.0, f64::max);
    eprintln!("x-run vs 1-D: max |Δρ| = {max_dev:e}");
    // The 2-D CFL sums the transverse sound crossing (c/Δy), so its Δt is
    // smaller than the 1-D one: agreement to the scheme's error, not bits.
    assert!(max_dev < 0.05, "{max_dev}");

    // Along the diagonal x + y = 1 of an N × N mesh: compare with the exact
    // solution in ξ = (x + y − 1)/√2 on the diagonal cells away from the
    // corners, against the 1-D error at the same normal resolution.
    let nd = 128;
    let mesh = Mesh::<2>::unit(nd).unwrap();
    let mut e = Euler::new(mesh, GAMMA, scheme, [Boundary::Outflow; 2]).unwrap();
    let mut s = e
        .state(|[x, y]| {
            let (rho, p) = sod(0.5 + (x + y - 1.0) / 2f64.sqrt());
            Primitive {
                rho,
                v: [0.0; 2],
                p,
            }
        })
        .unwrap();
    e.run(&mut s, 0.0, 0.2, 0.8).unwrap();
    let exact = solve(sod_left(), sod_right(), GAMMA).unwrap();
    let h = 1.0 / nd as f64;
    let (mut err_diag, mut count) = (0.0, 0);
    for i in 0..nd {
        let c = (i as f64 + 0.5) * h;
        let xi = (2.0 * c - 1.0) / 2f64.sqrt();
        if xi.abs() <= 0.4 {
            err_diag += (s.primitive([i, i]).rho - exact.sample(xi / 0.2).rho).abs();
            count += 1;
        }
    }
    let err_diag = err_diag / count as f64;
    // 1-D at the diagonal's normal spacing h/√2 (181 cells), same window.
    let n1 = (nd as f64 * 2f64.sqrt()).round() as usize;
    let (_, s1) = tube(scheme, n1, sod_left(), sod_right(), 0.5, 0.2, 0.8).unwrap();
    let h1 = 1.0 / n1 as f64;
    let (mut err_1d, mut c1) = (0.0, 0);
    for (i, w) in s1.primitives().iter().enumerate() {
        let xi = (i as f64 + 0.5) * h1 - 0.5;
        if xi.abs() <= 0.4 {
            err_1d += (w.rho - exact.sample(xi / 0.2).rho).abs();
            c1 += 1;
        }
    }
    let err_1d = err_1d / c1 as f64;
    eprintln!("diagonal mean |Δρ| {err_diag:.4e}, 1-D {err_1d:.4e}");
    assert!(
        err_diag < 2.0 * err_1d,
        "diagonal {err_diag} vs 1-D {err_1d}"
    );
}

#[test]
fn sedov_2d_shock_radius_within_one_percent() {
    // One quadrant of a 256² blast on [−½, ½]²: 128² cells on [0, ½]² with
    // reflecting walls on the axes (the blast's symmetry planes).
    let n = 128;
    let h = 0.5 / n as f64;
    let (e_total, rho0, p0) = (1.0, 1.0, 1e-5);
    let mesh = Mesh::<2>::new([n, n], [0.0; 2], [0.5; 2]).unwrap();
    // A pressure jump of 10⁸: the documented positivity fallback repairs
    // the few cells whose corrector pressure (E minus a dominant kinetic
    // energy) comes out negative behind the strong shock.
    let mut euler = Euler::new(
        mesh,
        GAMMA,
        EulerScheme::default(),
        [Boundary::Reflecting, Boundary::Reflecting],
    )
    .unwrap()
    .positivity_fallback(true);
    // Deposit E/4 in the quadrant's cells with centres inside r0 = 3.5h.
    let r0 = 3.5 * h;
    let inside = |x: f64, y: f64| (x * x + y * y).sqrt() < r0;
    let mut count = 0usize;
    for k in 0..mesh.cells() {
        let [x, y] = mesh.centre(mesh.unflatten(k));
        if inside(x, y) {
            count += 1;
        }
    }
    let p_blast = (GAMMA - 1.0) * 0.25 * e_total / (count as f64 * h * h);
    let mut state = euler
        .state(|[x, y]| Primitive {
            rho: rho0,
            v: [0.0; 2],
            p: if inside(x, y) { p_blast } else { p0 },
        })
        .unwrap();
    let sedov = Sedov::new(2, GAMMA, e_total, rho0).unwrap();
    let t = 0.08;
    euler.run(&mut state, 0.0, t, 0.8).unwrap();
    // Radial profile in bins of h/2; the shock is where the density, coming
    // in from outside, first crosses the middle of the strong-shock jump,
    // (ρ0 + ρ0 (γ+1)/(γ−1))/2: a captured shock spreads its jump over a few
    // cells about the discontinuity, and the mid-jump level marks where it
    // is. (Half the numerical peak, which the smearing lowers, would sit
    // outside it.)
    let bins = (0.5 / (0.5 * h)) as usize;
    let (mut sum, mut num) = (vec![0.0; bins], vec![0usize; bins]);
    for k in 0..mesh.cells() {
        let idx = mesh.unflatten(k);
        let [x, y] = mesh.centre(idx);
        let b = ((x * x + y * y).sqrt() / (0.5 * h)) as usize;
        if b < bins {
            sum[b] += state.primitive(idx).rho;
            num[b] += 1;
        }
    }
    let prof: Vec<(f64, f64)> = (0..bins)
        .filter(|&b| num[b] > 0)
        .map(|b| ((b as f64 + 0.5) * 0.5 * h, sum[b] / num[b] as f64))
        .collect();
    let peak = prof.iter().map(|p| p.1).fold(0.0, f64::max);
    let half = 0.5 * (rho0 + rho0 * (GAMMA + 1.0) / (GAMMA - 1.0));
    assert!(peak > half, "peak {peak} below the mid-jump level");
    let k = prof.iter().rposition(|p| p.1 >= half).unwrap();
    let (a, b) = (prof[k], prof[k + 1]);
    let r_shock = a.0 + (a.1 - half) / (a.1 - b.1) * (b.0 - a.0);
    let r_exact = sedov.shock_radius(t).unwrap();
    let rel = r_shock / r_exact - 1.0;
    let totals = state.totals();
    eprintln!(
        "sedov 2-D: R = {r_shock:.5}, exact {r_exact:.5}, rel {rel:+.4}, peak rho {peak:.3}, steps {}, repaired {}, energy {:.6}",
        euler.steps(),
        euler.fallback_cells(),
        4.0 * totals.energy
    );
    assert!(rel.abs() < 0.01, "shock radius {r_shock} vs {r_exact}");
}

#[test]
fn negative_pressure_is_an_error_unless_the_fallback_is_on() {
    // A strong double rarefaction: (1, −3, 0.4) | (1, 3, 0.4), Δu = 6 just
    // below the vacuum threshold 2(c_L + c_R)/(γ−1) ≈ 7.5 for γ = 1.4.
    let left = P1::new(1.0, -3.0, 0.4);
    let right = P1::new(1.0, 3.0, 0.4);
    let scheme = EulerScheme {
        riemann: RiemannSolver::Hllc,
        reconstruction: Reconstruction::Linear(Limiter::Superbee),
        stepping: Stepping::VanLeer,
    };
    let mesh = Mesh::<1>::unit(200).unwrap();
    let init = |[x]: [f64; 1]| {
        let w = if x < 0.5 { left } else { right };
        Primitive {
            rho: w.rho,
            v: [w.u],
            p: w.p,
        }
    };
    // At CFL 1.5 the half step overshoots and a cell goes negative.
    let mut e = Euler::new(mesh, GAMMA, scheme, OUT1).unwrap();
    let mut s = e.state(init).unwrap();
    let mut err = None;
    for _ in 0..200 {
        let before = s.primitives();
        let dt = e.dt(&s, 1.5).unwrap();
        if let Err(x) = e.step(&mut s, dt) {
            assert_eq!(s.primitives(), before, "state changed by a failed step");
            err = Some(x);
            break;
        }
    }
    let err = err.expect("no positivity failure at CFL 1.5");
    assert!(matches!(err, MeshError::Positivity { .. }), "{err}");
    let msg = err.to_string();
    assert!(
        msg.contains("non-physical") && msg.contains("at step"),
        "{msg}"
    );
    eprintln!("{msg}");
}

#[test]
fn the_positivity_fallback_repairs_cells_conservatively() {
    // Near-vacuum double rarefaction at CFL 0.9 with the compressive
    // superbee limiter and the exact solver.
    let left = P1::new(1.0, -3.5, 0.4);
    let right = P1::new(1.0, 3.5, 0.4);
    let mesh = Mesh::<1>::unit(400).unwrap();
    let init = |[x]: [f64; 1]| {
        let w = if x < 0.5 { left } else { right };
        Primitive {
            rho: w.rho,
            v: [w.u],
            p: w.p,
        }
    };
    let scheme = EulerScheme {
        riemann: RiemannSolver::Hllc,
        reconstruction: Reconstruction::Linear(Limiter::Superbee),
        stepping: Stepping::VanLeer,
    };
    let mut e = Euler::new(mesh, GAMMA, scheme, [Boundary::Periodic])
        .unwrap()
        .positivity_fallback(true);
    let mut s = e.state(init).unwrap();
    let m0 = s.totals();
    e.run(&mut s, 0.0, 0.05, 0.9).unwrap();
    let m1 = s.totals();
    eprintln!("fallback repaired {} cells", e.fallback_cells());
    assert!((m1.mass - m0.mass).abs() < 1e-13 * m0.mass);
    assert!((m1.energy - m0.energy).abs() < 1e-13 * m0.energy);
    for w in s.primitives() {
        assert!(w.rho > 0.0 && w.p > 0.0);
    }
}

#[test]
fn euler_input_is_validated() {
    let mesh = Mesh::<1>::unit(10).unwrap();
    for g in [1.0, 0.5, f64::NAN] {
        let e = Euler::new(mesh, g, EulerScheme::default(), OUT1).unwrap_err();
        assert!(e.to_string().starts_with("invalid gamma = "), "{e}");
    }
    let e = Euler::new(mesh, GAMMA, EulerScheme::default(), OUT1).unwrap();
    let err = e
        .state(|[x]| Primitive {
            rho: if x > 0.5 { -1.0 } else { 1.0 },
            v: [0.0],
            p: 1.0,
        })
        .unwrap_err();
    assert_eq!(
        err.to_string(),
        "invalid initial rho = -1 in cell [5]: density and pressure must be finite and > 0, velocity finite"
    );
    let s = e
        .state(|_| Primitive {
            rho: 1.0,
            v: [0.0],
            p: 1.0,
        })
        .unwrap();
    assert!(matches!(
        e.dt(&s, 0.0),
        Err(MeshError::Parameter { name: "cfl", .. })
    ));
}

#[test]
fn three_dimensional_periodic_runs_conserve() {
    let mesh = Mesh::<3>::new([10, 8, 6], [0.0; 3], [1.0, 0.8, 0.6]).unwrap();
    let mut euler =
        Euler::new(mesh, GAMMA, EulerScheme::default(), [Boundary::Periodic; 3]).unwrap();
    let mut state = euler
        .state(|[x, y, z]| Primitive {
            rho: 1.0 + 0.3 * (TAU * x).sin() * (TAU * z / 0.6).cos(),
            v: [0.2, -0.1 * (TAU * y / 0.8).sin(), 0.3],
            p: 1.0 + if x < 0.5 { 0.5 } else { 0.0 },
        })
        .unwrap();
    let t0 = state.totals();
    euler.run(&mut state, 0.0, 0.1, 0.6).unwrap();
    let t1 = state.totals();
    assert!((t1.mass - t0.mass).abs() < 1e-13 * t0.mass);
    assert!((t1.energy - t0.energy).abs() < 1e-13 * t0.energy);
    for d in 0..3 {
        assert!(
            (t1.momentum[d] - t0.momentum[d]).abs() < 1e-13 * t0.mass,
            "axis {d}"
        );
    }
}

#[test]
fn a_state_and_progress_restored_mid_run_continue_bit_for_bit() {
    let mesh = Mesh::<2>::new([24, 24], [-0.5; 2], [0.5; 2]).unwrap();
    let scheme = EulerScheme::default();
    let bc = [Boundary::Outflow; 2];
    let init = |x: [f64; 2]| Primitive {
        rho: 1.0,
        v: [0.0; 2],
        p: if x[0] * x[0] + x[1] * x[1] < 0.01 {
            10.0
        } else {
            0.1
        },
    };
    let mut a = Euler::new(mesh, GAMMA, scheme, bc).unwrap();
    let mut sa = a.state(init).unwrap();
    for _ in 0..5 {
        let dt = a.dt(&sa, 0.8).unwrap();
        a.step(&mut sa, dt).unwrap();
    }
    // A fresh solver and state given the storage and counters.
    let mut b = Euler::new(mesh, GAMMA, scheme, bc).unwrap();
    let mut sb = b.state(init).unwrap();
    sb.set_data(sa.data()).unwrap();
    b.set_progress(a.progress());
    assert_eq!(b.steps(), 5);
    for _ in 0..5 {
        let dt = a.dt(&sa, 0.8).unwrap();
        assert_eq!(dt.to_bits(), b.dt(&sb, 0.8).unwrap().to_bits());
        a.step(&mut sa, dt).unwrap();
        b.step(&mut sb, dt).unwrap();
    }
    assert!(sa
        .data()
        .iter()
        .zip(sb.data())
        .all(|(x, y)| x.to_bits() == y.to_bits()));
    assert_eq!(a.progress(), b.progress());
    // Storage of another length, or a non-finite value, is refused.
    let e = sb.set_data(&sa.data()[1..]).unwrap_err();
    assert!(matches!(e, MeshError::Length { .. }), "{e}");
    assert!(e.to_string().contains("Euler state storage"), "{e}");
    let mut bad = sa.data().to_vec();
    bad[7] = f64::NAN;
    let e = sb.set_data(&bad).unwrap_err();
    assert!(matches!(e, MeshError::NonFiniteValue { .. }), "{e}");
}

#[test]
fn what_a_step_caches_follows_the_state_it_was_computed_from() {
    // The solver keeps the primitives and the CFL rate of the state its
    // last step produced; every other state (a clone from before the step,
    // one restored through set_data) must get the same answers as from a
    // solver that never saw it.
    let mesh = Mesh::<2>::new([20, 16], [-0.5; 2], [0.5; 2]).unwrap();
    let bc = [Boundary::Outflow, Boundary::Reflecting];
    let init = |[x, y]: [f64; 2]| Primitive {
        rho: 1.0 + 0.2 * x,
        v: [0.1, -0.2 * y],
        p: if x * x + y * y < 0.02 { 5.0 } else { 0.5 },
    };
    // Interior bits (ghost cells hold whatever the solver's spare buffer
    // held, which depends on its history, not on the physics).
    let interior = |s: &EulerState<2>| -> Vec<u64> {
        (0..mesh.cells())
            .flat_map(|k| s.conserved(mesh.unflatten(k)))
            .map(f64::to_bits)
            .collect()
    };
    let solver = || Euler::new(mesh, GAMMA, EulerScheme::default(), bc).unwrap();
    let mut e = solver();
    let mut s = e.state(init).unwrap();
    let before = s.clone();
    let dt = e.dt(&s, 0.8).unwrap();
    e.step(&mut s, dt).unwrap();
    // The stepped state's Δt comes from the cache; a copy of its values
    // restored into another state is computed afresh: same bits.
    let cached = e.dt(&s, 0.8).unwrap();
    let mut restored = before.clone();
    restored.set_data(s.data()).unwrap();
    assert_eq!(cached.to_bits(), e.dt(&restored, 0.8).unwrap().to_bits());
    assert_eq!(
        cached.to_bits(),
        solver().dt(&restored, 0.8).unwrap().to_bits()
    );
    // The clone from before the step is not the cached state.
    assert_eq!(
        e.dt(&before, 0.8).unwrap().to_bits(),
        solver().dt(&before, 0.8).unwrap().to_bits()
    );
    // Stepping a state the caches do not describe, then the cached one.
    let (mut a, mut b) = (before.clone(), before.clone());
    e.step(&mut a, dt).unwrap();
    solver().step(&mut b, dt).unwrap();
    assert_eq!(interior(&a), interior(&b));
    assert_eq!(interior(&a), interior(&s));
    let dt2 = e.dt(&s, 0.8).unwrap();
    let mut s2 = s.clone();
    e.step(&mut s, dt2).unwrap();
    let mut fresh = solver();
    fresh.step(&mut s2, dt2).unwrap();
    assert_eq!(interior(&s), interior(&s2));
    assert_eq!(
        e.dt(&s, 0.8).unwrap().to_bits(),
        fresh.dt(&s2, 0.8).unwrap().to_bits()
    );
}
