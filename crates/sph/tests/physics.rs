//! Density on lattices, the h–ρ iteration across a 1000:1 contrast, and the
//! energy formulation against the entropy formulation in a homologous
//! compression.

use hydrokit_grid::SimBox;
use hydrokit_kernel::{CubicSpline, Kernel, QuarticSpline, QuinticSpline};
use hydrokit_sph::*;
use nalgebra::{SVector, Vector1, Vector2};

/// ρ/ρ0 on an infinite 1-D lattice of spacing Δ for the B-spline M_p with
/// smoothing length h, by Poisson summation: M_p is p convolved boxes of
/// width h, so its Fourier transform is sinc^p(kh/2) and
/// Σ_n W(nΔ) Δ = Σ_m sinc^p(π m h/Δ). Independent of the SPH code.
fn lattice_density_1d(p: i32, h_over_dx: f64) -> f64 {
    let mut sum = 1.0;
    for m in 1..200_000 {
        let x = std::f64::consts::PI * m as f64 * h_over_dx;
        sum += 2.0 * (x.sin() / x).powi(p);
    }
    sum
}

/// Ω on the same lattice: Ω = 1 + (h/ρ) ∂ρ/∂h with ∂ρ/∂h from the
/// derivative of the Poisson sum, d/dh sinc^p(x) = p sinc^(p−1)(x) sinc'(x)
/// π m/Δ, sinc'(x) = (x cos x − sin x)/x².
fn lattice_omega_1d(p: i32, h_over_dx: f64) -> f64 {
    let mut drho_dh_dx = 0.0; // Δ · ∂(ρ/ρ0)/∂h
    for m in 1..200_000 {
        let c = std::f64::consts::PI * m as f64;
        let x = c * h_over_dx;
        let sinc = x.sin() / x;
        let dsinc = (x * x.cos() - x.sin()) / (x * x);
        drho_dh_dx += 2.0 * p as f64 * sinc.powi(p - 1) * dsinc * c;
    }
    1.0 + h_over_dx * drho_dh_dx / lattice_density_1d(p, h_over_dx)
}

fn lattice_1d<K: Kernel<1>>(k: K, order: i32) {
    let n = 100;
    let dx = 1.0 / n as f64;
    let x = (0..n)
        .map(|i| Vector1::new((i as f64 + 0.5) * dx))
        .collect();
    let mut p = Particles::new(
        x,
        vec![Vector1::zeros(); n],
        vec![dx; n],
        vec![dx; n],
        vec![1.0; n],
        Formulation::Energy,
    )
    .unwrap();
    let b = SimBox::periodic([0.0], [1.0]).unwrap();
    let cfg = DensityConfig {
        tolerance: 1e-12,
        ..DensityConfig::for_kernel::<K, 1>(&k)
    };
    compute_density(&k, &b, &mut p, &cfg).unwrap();
    compute_forces(&k, &b, &Eos::adiabatic(1.4).unwrap(), &mut p, &()).unwrap();
    let exact = lattice_density_1d(order, p.h[0] / dx);
    for i in 0..n {
        assert!(
            (p.rho[i] - exact).abs() < 1e-12,
            "{}: rho {} vs Poisson sum {}",
            K::NAME,
            p.rho[i],
            exact
        );
        assert!(p.dvdt[i].norm() < 1e-12 * p.p[i] / (p.rho[i] * p.h[i]));
        let f_exact = 1.0 / lattice_omega_1d(order, p.h[0] / dx);
        assert!(
            (p.f[i] - f_exact).abs() < 1e-10,
            "{}: f {} vs {}",
            K::NAME,
            p.f[i],
            f_exact
        );
    }
    println!(
        "{}: rho/rho0 - 1 = {:.3e}, f - 1 = {:.3e}",
        K::NAME,
        p.rho[0] - 1.0,
        p.f[0] - 1.0
    );
}

#[test]
fn lattice_density_matches_the_poisson_sum_in_1d() {
    lattice_1d(CubicSpline, 4);
    lattice_1d(QuarticSpline, 5);
    lattice_1d(QuinticSpline, 6);
}

fn lattice_nd<const D: usize>(side: usize) -> (Particles<D>, SimBox<D>) {
    let dx = 1.0 / side as f64;
    let n = side.pow(D as u32);
    let x: Vec<SVector<f64, D>> = (0..n)
        .map(|k| {
            let mut rest = k;
            SVector::from_fn(|_, _| {
                let c = rest % side;
                rest /= side;
                (c as f64 + 0.5) * dx
            })
        })
        .collect();
    let m = dx.powi(D as i32);
    let p = Particles::new(
        x,
        vec![SVector::zeros(); n],
        vec![m; n],
        vec![dx; n],
        vec![1.0; n],
        Formulation::Energy,
    )
    .unwrap();
    (p, SimBox::periodic([0.0; D], [1.0; D]).unwrap())
}

fn check_lattice<const D: usize>(side: usize) {
    let (mut p, b) = lattice_nd::<D>(side);
    let k = CubicSpline;
    let cfg = DensityConfig {
        tolerance: 1e-10,
        ..DensityConfig::for_kernel::<CubicSpline, D>(&k)
    };
    compute_density(&k, &b, &mut p, &cfg).unwrap();
    compute_forces(&k, &b, &Eos::adiabatic(1.4).unwrap(), &mut p, &()).unwrap();
    let rho0 = p.rho[0];
    for i in 0..p.len() {
        // Every lattice site is equivalent: equal to round-off.
        assert!((p.rho[i] - rho0).abs() < 1e-12 * rho0);
        assert!(
            p.dvdt[i].norm() < 1e-12 * p.p[i] / (p.rho[i] * p.h[i]),
            "{D}-D a = {}",
            p.dvdt[i].norm()
        );
    }
    // M4 at η = 1.2 samples a lattice to a few 1e-3 in ρ and to a few 1e-2
    // in Ω = 1 + (h/dρ) ∂ρ/∂h: the 1-D Poisson sums above give 1.8e-3 and
    // 2.0e-2 exactly; 2-D and 3-D are held to the same orders.
    assert!((rho0 - 1.0).abs() < 5e-3, "{D}-D rho = {rho0}");
    assert!((p.f[0] - 1.0).abs() < 5e-2, "{D}-D f = {}", p.f[0]);
    println!(
        "{D}-D lattice: rho/rho0 - 1 = {:.3e}, f - 1 = {:.3e}",
        rho0 - 1.0,
        p.f[0] - 1.0
    );
}

#[test]
fn uniform_lattices_in_2d_and_3d() {
    check_lattice::<2>(32);
    check_lattice::<3>(16);
}

/// A dense cube [0,1)³ of spacing 0.05 inside a periodic box [0,4)³ filled
/// at spacing 0.5: equal masses, density contrast 1000:1.
fn two_lattices() -> (Particles<3>, SimBox<3>) {
    let mut x = Vec::new();
    for i in 0..20 {
        for j in 0..20 {
            for k in 0..20 {
                x.push(
                    SVector::<f64, 3>::new(i as f64, j as f64, k as f64) * 0.05
                        + SVector::repeat(0.025),
                );
            }
        }
    }
    for i in 0..8 {
        for j in 0..8 {
            for k in 0..8 {
                let c = SVector::<f64, 3>::new(i as f64, j as f64, k as f64) * 0.5
                    + SVector::repeat(0.25);
                if c.iter().all(|&v| v < 1.0) {
                    continue;
                }
                x.push(c);
            }
        }
    }
    let n = x.len();
    let m = 0.05f64.powi(3);
    let p = Particles::new(
        x,
        vec![SVector::zeros(); n],
        vec![m; n],
        vec![0.2; n], // a poor guess for both regions
        vec![1.0; n],
        Formulation::Entropy,
    )
    .unwrap();
    (p, SimBox::periodic([0.0; 3], [4.0; 3]).unwrap())
}

#[test]
fn h_iteration_converges_across_a_1000_to_1_contrast() {
    let (mut p, b) = two_lattices();
    let k = CubicSpline;
    let cfg = DensityConfig::for_kernel::<_, 3>(&k);
    let report = compute_density(&k, &b, &mut p, &cfg).unwrap();
    let (mut lo, mut hi) = (f64::INFINITY, 0.0f64);
    for i in 0..p.len() {
        let h_rho = cfg.eta * (p.m[i] / p.rho[i]).cbrt();
        assert!(
            (p.h[i] - h_rho).abs() <= cfg.tolerance * p.h[i],
            "particle {i}"
        );
        lo = lo.min(p.rho[i]);
        hi = hi.max(p.rho[i]);
    }
    assert!(hi / lo > 900.0, "contrast {}", hi / lo);
    println!(
        "contrast {:.0}, iterations max {} mean {:.1}",
        hi / lo,
        report.max_iterations,
        report.total_iterations as f64 / p.len() as f64
    );
}

#[test]
fn non_convergence_is_reported_with_the_particle() {
    let (mut p, b) = two_lattices();
    let before = p.clone();
    let cfg = DensityConfig {
        max_iterations: 1,
        ..DensityConfig::for_kernel::<_, 3>(&CubicSpline)
    };
    let err = compute_density(&CubicSpline, &b, &mut p, &cfg).unwrap_err();
    match &err {
        SphError::NotConverged {
            particle,
            h,
            rho,
            iterations,
            ..
        } => {
            assert_eq!(*iterations, 1);
            assert_eq!(*h, 0.2);
            assert!(*rho > 0.0 && *particle < p.len());
        }
        other => panic!("expected NotConverged, got {other:?}"),
    }
    assert!(err.to_string().contains("did not converge"), "{err}");
    assert_eq!(p, before, "a failed pass leaves the particles unchanged");
}

#[test]
fn bad_particles_are_refused_with_the_field_named() {
    let x = vec![Vector2::new(0.0, 0.0), Vector2::new(1.0, 0.0)];
    let v = vec![Vector2::zeros(); 2];
    let e = Particles::new(
        x.clone(),
        v.clone(),
        vec![1.0, -1.0],
        vec![1.0; 2],
        vec![1.0; 2],
        Formulation::Energy,
    )
    .unwrap_err();
    assert!(
        matches!(
            e,
            SphError::InvalidField {
                particle: 1,
                field: "m",
                ..
            }
        ),
        "{e}"
    );
    let e = Particles::new(
        x.clone(),
        v.clone(),
        vec![1.0; 2],
        vec![0.0, 1.0],
        vec![1.0; 2],
        Formulation::Energy,
    )
    .unwrap_err();
    assert!(matches!(
        e,
        SphError::InvalidField {
            particle: 0,
            field: "h",
            ..
        }
    ));
    let e = Particles::new(
        x.clone(),
        v.clone(),
        vec![1.0; 2],
        vec![1.0; 2],
        vec![1.0, -2.0],
        Formulation::Entropy,
    )
    .unwrap_err();
    assert!(e.to_string().contains("A = -2"), "{e}");
    let bad_x = vec![Vector2::new(f64::NAN, 0.0), Vector2::new(1.0, 0.0)];
    assert!(Particles::new(
        bad_x,
        v.clone(),
        vec![1.0; 2],
        vec![1.0; 2],
        vec![1.0; 2],
        Formulation::Energy
    )
    .is_err());
    let e = Particles::new(
        x,
        v,
        vec![1.0; 3],
        vec![1.0; 2],
        vec![1.0; 2],
        Formulation::Energy,
    )
    .unwrap_err();
    assert!(matches!(e, SphError::LengthMismatch { field: "m", .. }));
}

/// Homologous compression x(t) = s(t) x0 of an open 2-D lattice with the
/// energy formulation integrated by Heun's method (RK2): interior particles
/// must follow u = A ρ^(γ−1)/(γ−1) of the entropy formulation, with an error
/// that falls as dt².
#[test]
fn energy_formulation_converges_to_the_entropy_solution() {
    let gamma = 5.0 / 3.0;
    let eos = Eos::adiabatic(gamma).unwrap();
    let side = 24;
    let dx = 1.0 / side as f64;
    let x0: Vec<Vector2<f64>> = (0..side * side)
        .map(|k| {
            Vector2::new((k % side) as f64 + 0.5, (k / side) as f64 + 0.5) * dx
                - Vector2::repeat(0.5)
        })
        .collect();
    let n = x0.len();
    let s = |t: f64| 1.0 - 0.25 * t;
    let s_dot = -0.25;
    let k = CubicSpline;
    let cfg = DensityConfig {
        tolerance: 1e-12,
        ..DensityConfig::for_kernel::<_, 2>(&k)
    };
    let b = SimBox::<2>::open();
    let mut p = Particles::new(
        x0.clone(),
        vec![Vector2::zeros(); n],
        vec![dx * dx; n],
        vec![1.2 * dx; n],
        vec![1.0; n],
        Formulation::Energy,
    )
    .unwrap();
    // du/dt at time t for thermal state u.
    let rate = |t: f64, u: &[f64], p: &mut Particles<2>| -> Vec<f64> {
        for i in 0..n {
            p.x[i] = x0[i] * s(t);
            p.v[i] = x0[i] * s_dot;
            p.thermal[i] = u[i];
        }
        compute_density(&k, &b, p, &cfg).unwrap();
        compute_forces(&k, &b, &eos, p, &()).unwrap();
        p.dthermal_dt.clone()
    };
    // A from the initial SPH density.
    rate(0.0, &vec![1.0; n], &mut p);
    let a0: Vec<f64> = (0..n)
        .map(|i| eos.entropy_from_u(1.0, p.rho[i]).unwrap())
        .collect();
    let interior: Vec<usize> = (0..n).filter(|&i| x0[i].amax() < 0.5 - 3.0 * dx).collect();
    assert!(interior.len() > 100);
    let mut errors = Vec::new();
    for steps in [8, 16, 32] {
        let dt = 1.0 / steps as f64;
        let mut u = vec![1.0; n];
        for step in 0..steps {
            let t = step as f64 * dt;
            let k1 = rate(t, &u, &mut p);
            let guess: Vec<f64> = (0..n).map(|i| u[i] + dt * k1[i]).collect();
            let k2 = rate(t + dt, &guess, &mut p);
            for i in 0..n {
                u[i] += 0.5 * dt * (k1[i] + k2[i]);
            }
        }
        rate(1.0, &u, &mut p);
        let err = interior
            .iter()
            .map(|&i| {
                let exact = eos.u_from_entropy(a0[i], p.rho[i]).unwrap();
                (u[i] - exact).abs() / exact
            })
            .fold(0.0, f64::max);
        errors.push(err);
    }
    let order1 = (errors[0] / errors[1]).log2();
    let order2 = (errors[1] / errors[2]).log2();
    println!("homologous compression: errors {errors:?}, orders {order1:.3} {order2:.3}");
    assert!(
        (1.8..2.2).contains(&order1) && (1.8..2.2).contains(&order2),
        "{errors:?}"
    );
}
