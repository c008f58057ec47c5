//! Pathological states, each handled without a panic: coincident
//! particles, all particles in one cell, a particle escaping an open box,
//! zero velocity everywhere, a vacuum in a Riemann problem, and a timestep
//! collapsing below the floor (an error naming the particle or cell).

use crate::common;
use common::scene;
use hydrokit::exact::riemann::{solve, Primitive as P1};
use hydrokit::grid::SimBox;
use hydrokit::kernel::CubicSpline;
use hydrokit::run::{run, RunError, RunOptions};
use hydrokit::sim::SimError;
use hydrokit::sph::{
    compute_density, compute_forces, DensityConfig, Eos, Formulation, Particles, SphError,
};
use nalgebra::SVector;

fn steps(n: u64) -> RunOptions {
    RunOptions {
        max_steps: Some(n),
        ..RunOptions::default()
    }
}

/// Density and forces on `x`; either finite results or a typed error.
fn density_and_forces<const D: usize>(
    x: Vec<SVector<f64, D>>,
    v: Vec<SVector<f64, D>>,
    simbox: &SimBox<D>,
) -> Result<Particles<D>, SphError> {
    let n = x.len();
    let mut p = Particles::new(
        x,
        v,
        vec![1.0 / n as f64; n],
        vec![0.1; n],
        vec![1.0; n],
        Formulation::Entropy,
    )?;
    compute_density(
        &CubicSpline,
        simbox,
        &mut p,
        &DensityConfig::for_kernel::<_, D>(&CubicSpline),
    )?;
    compute_forces(&CubicSpline, simbox, &Eos::adiabatic(1.4)?, &mut p, &())?;
    Ok(p)
}

fn all_finite<const D: usize>(p: &Particles<D>) -> bool {
    let scalars = [&p.rho, &p.h, &p.p, &p.c, &p.f, &p.dthermal_dt, &p.v_sig];
    scalars.iter().all(|a| a.iter().all(|v| v.is_finite()))
        && p.dvdt.iter().all(|a| a.iter().all(|v| v.is_finite()))
}

#[test]
fn coincident_particles_give_finite_densities_and_no_force_between_them() {
    // Pairs of particles on the same spot in a periodic box.
    let simbox = SimBox::<2>::periodic([0.0; 2], [1.0; 2]).unwrap();
    let mut x = Vec::new();
    for k in 0..64 {
        let c = SVector::<f64, 2>::new((k % 8) as f64 / 8.0 + 0.06, (k / 8) as f64 / 8.0 + 0.06);
        x.push(c);
        x.push(c);
    }
    let n = x.len();
    let p = density_and_forces(x, vec![SVector::zeros(); n], &simbox).unwrap();
    assert!(all_finite(&p));
    // The pair members are alike: the same density, the same force.
    for k in 0..64 {
        assert_eq!(p.rho[2 * k], p.rho[2 * k + 1]);
        assert_eq!(p.dvdt[2 * k], p.dvdt[2 * k + 1]);
    }
}

#[test]
fn all_particles_in_one_cell_is_finite_or_a_typed_error() {
    // 100 particles inside a 1e-6 square of a unit periodic box: h wants
    // to be tiny; the result is finite (or refused by name), never a panic.
    let simbox = SimBox::<2>::periodic([0.0; 2], [1.0; 2]).unwrap();
    let x: Vec<SVector<f64, 2>> = (0..100)
        .map(|k| SVector::<f64, 2>::new(0.5 + 1e-7 * (k % 10) as f64, 0.5 + 1e-7 * (k / 10) as f64))
        .collect();
    match density_and_forces(x.clone(), vec![SVector::zeros(); 100], &simbox) {
        Ok(p) => assert!(all_finite(&p)),
        Err(e) => assert!(!e.to_string().is_empty()),
    }
    // Literally one point: every particle at the same position.
    let x = vec![SVector::<f64, 2>::new(0.25, 0.75); 50];
    match density_and_forces(x, vec![SVector::zeros(); 50], &simbox) {
        Ok(p) => {
            assert!(all_finite(&p));
            assert!(
                p.dvdt.iter().all(|a| a.norm() == 0.0),
                "no direction to push"
            );
        }
        Err(e) => assert!(!e.to_string().is_empty()),
    }
}

#[test]
fn a_particle_escaping_an_open_box_is_followed() {
    // An open box follows its particles: one of them far away and leaving
    // fast is simply a lone particle.
    let simbox = SimBox::<2>::open();
    let mut x: Vec<SVector<f64, 2>> = (0..100)
        .map(|k| SVector::<f64, 2>::new((k % 10) as f64 / 10.0, (k / 10) as f64 / 10.0))
        .collect();
    let mut v = vec![SVector::zeros(); 100];
    x[99] = SVector::<f64, 2>::new(1e6, -3e5);
    v[99] = SVector::<f64, 2>::new(1e3, 0.0);
    let p = density_and_forces(x, v, &simbox).unwrap();
    assert!(all_finite(&p));
    // Alone, its h grows until the kernel reaches the others 10^6 away:
    // a positive density, next to no force.
    assert!(p.dvdt[99].norm() < 1e-6, "{}", p.dvdt[99]);
    assert!(p.rho[99] > 0.0);
    // Through the pipeline: Noh's open box with fast inflow; the corner
    // particles run past the origin and out the far side.
    let s = scene(
        "noh",
        &["initial.resolution=12", "initial.speed=50", "t_end=0.2"],
    );
    match run(&s, &steps(200)) {
        Ok(r) => assert!(r.summary.conservation.energy.final_.is_finite()),
        Err(e) => assert!(
            matches!(e, RunError::Sim { .. }),
            "a typed simulation error: {e}"
        ),
    }
}

#[test]
fn zero_velocity_everywhere_stays_at_rest() {
    // A uniform gas at rest: the SPH run stays nearly at rest (the
    // jittered lattice relaxes a little) and keeps its momentum.
    let s = scene(
        "kelvin-helmholtz",
        &[
            "initial.resolution=12",
            "initial.shear=0.0",
            "initial.amplitude=0.0",
            "initial.rho_band=1.0",
            "t_end=0.05",
        ],
    );
    let r = run(&s, &RunOptions::default()).unwrap();
    let e = &r.summary.conservation.energy;
    assert!(e.relative_change.abs() < 1e-4, "{e:?}");
    for d in &r.summary.conservation.momentum {
        assert!(d.final_.abs() < 1e-10, "{d:?}");
    }
    // On the mesh, a tube with equal states at rest.
    let s = scene(
        "sod-mesh",
        &[
            "initial.resolution=32",
            "initial.right={ rho = 1.0, v = 0.0, p = 1.0 }",
            "t_end=0.05",
        ],
    );
    let r = run(&s, &RunOptions::default()).unwrap();
    assert_eq!(r.summary.conservation.momentum[0].final_, 0.0);
    assert_eq!(
        r.summary.conservation.energy.final_,
        r.summary.conservation.energy.initial
    );
}

/// Two rarefactions running apart faster than sound can follow:
/// 2(c_L + c_R)/(γ − 1) = 7.5 < u_R − u_L = 10 opens a vacuum.
const VACUUM: [&str; 2] = [
    "initial.left={ rho = 1.0, v = -5.0, p = 0.4 }",
    "initial.right={ rho = 1.0, v = 5.0, p = 0.4 }",
];

#[test]
fn a_vacuum_in_a_riemann_problem_is_solved_or_refused_by_name() {
    // The exact solver knows the vacuum: zero density in the middle.
    let sol = solve(P1::new(1.0, -5.0, 0.4), P1::new(1.0, 5.0, 0.4), 1.4).unwrap();
    let mid = sol.sample(0.0);
    assert!(mid.rho == 0.0 && mid.p == 0.0, "{mid:?}");
    // Every mesh scheme: finite positive outputs, or a typed error naming
    // the cell (a positivity failure), never a panic.
    for scheme in ["van-leer", "godunov", "ssp-rk2", "ssp-rk3"] {
        for riemann in ["hllc", "hlle", "exact"] {
            let mut sets = vec![
                "initial.resolution=64".to_string(),
                "t_end=0.05".to_string(),
                format!("physics.scheme=\"{scheme}\""),
                format!("physics.riemann=\"{riemann}\""),
            ];
            sets.extend(VACUUM.iter().map(|s| s.to_string()));
            let sets: Vec<&str> = sets.iter().map(String::as_str).collect();
            let s = scene("sod-mesh", &sets);
            match run(&s, &RunOptions::default()) {
                Ok(r) => assert!(r.summary.conservation.mass.final_.is_finite()),
                Err(RunError::Sim { error, .. }) => {
                    let m = error.to_string();
                    assert!(
                        matches!(
                            error,
                            SimError::Unstable {
                                element: "cell",
                                ..
                            }
                        ) || matches!(error, SimError::Physics { .. }),
                        "{scheme}/{riemann}: {m}"
                    );
                }
                Err(e) => panic!("{scheme}/{riemann}: {e}"),
            }
        }
    }
    // SPH: the particles simply part.
    let mut sets = vec!["initial.resolution=100", "t_end=0.02"];
    sets.extend(VACUUM);
    let r = run(&scene("sod", &sets), &RunOptions::default());
    match r {
        Ok(r) => assert!(r.summary.conservation.energy.final_.is_finite()),
        Err(e) => assert!(matches!(e, RunError::Sim { .. }), "{e}"),
    }
}

#[test]
fn a_timestep_below_the_floor_stops_naming_the_particle_or_cell() {
    // SPH: the floor above any step; the error names the particle with the
    // smallest criterion (the blast's centre in a Sedov run).
    let s = scene("sedov", &["initial.resolution=16", "numerics.dt_min=1.0"]);
    let err = run(&s, &steps(10)).unwrap_err();
    let RunError::Sim {
        error:
            SimError::TimestepCollapse {
                step,
                element,
                index,
                floor,
                dt,
                ..
            },
        ..
    } = &err
    else {
        panic!("{err}")
    };
    assert_eq!((*step, *element, *floor), (0, "particle", 1.0));
    assert!(*dt < 1.0);
    let centre = hydrokit::run::build(&s).unwrap();
    let cols = centre.columns();
    let (x, y) = (&cols[0].1, &cols[1].1);
    let r = (x[*index].powi(2) + y[*index].powi(2)).sqrt();
    assert!(r < 0.15, "particle {index} at r = {r} is not in the blast");
    let message = err.to_string();
    assert!(
        message.starts_with("timestep collapse at step 0 (t = 0): dt = "),
        "{message}"
    );
    assert!(
        message.contains(&format!(
            "is below the floor 1e0, forced by particle {index}"
        )),
        "{message}"
    );
    // The mesh: the cell with the fastest signal.
    let s = scene(
        "sedov-mesh",
        &["initial.resolution=16", "numerics.dt_min=1.0"],
    );
    let err = run(&s, &steps(10)).unwrap_err();
    let message = err.to_string();
    assert!(message.contains("forced by cell"), "{message}");
    let RunError::Sim {
        error: SimError::TimestepCollapse { index, .. },
        ..
    } = err
    else {
        panic!("{message}")
    };
    // A cell of the blast: within 3.5 cells of the centre of [-½, ½]².
    let centre = |k: usize| -0.5 + (k as f64 + 0.5) / 16.0;
    let r = centre(index % 16).hypot(centre(index / 16));
    assert!(r < 3.5 / 16.0, "cell {index} at r = {r}");
    // A step too short to move the time collapses too, whatever the floor
    // (the run would otherwise never end): SPH Sod at 8 times the Courant
    // limit, whose signal speeds blow up.
    let s = scene(
        "sod",
        &[
            "numerics.cfl=8",
            "numerics.dt_min=1e-300",
            "initial.resolution=200",
        ],
    );
    let err = run(&s, &steps(1000)).unwrap_err();
    let RunError::Sim {
        error: SimError::TimestepCollapse {
            time, floor, dt, ..
        },
        ..
    } = err
    else {
        panic!("{err}")
    };
    assert!(time + dt == time, "dt = {dt} at t = {time}");
    assert_eq!(floor, f64::EPSILON * time);
}
