//! `physics.formulation = "pressure-energy"` end to end: a contact in
//! pressure equilibrium stays quieter than with the density–energy
//! formulation, Sod still converges to the exact solution, and the scene
//! refuses the combinations the scheme does not support, naming the key.

use crate::common;
use common::scene;
use hydrokit::run::{build, run, RunOptions};
use hydrokit::scene::Source;

/// The largest |v| after `steps` steps of `scene`.
fn max_speed(scene: &hydrokit::scene::Scene, steps: usize) -> f64 {
    let mut sim = build(scene).expect("build");
    for _ in 0..steps {
        let dt = sim.dt().expect("dt");
        sim.step(dt).expect("step");
    }
    let cols = sim.columns();
    let col = |name: &str| {
        cols.iter()
            .find(|(k, _)| k == name)
            .unwrap_or_else(|| panic!("no column {name}"))
            .1
            .clone()
    };
    let (vx, vy) = (col("vx"), col("vy"));
    vx.iter()
        .zip(&vy)
        .map(|(a, b)| (a * a + b * b).sqrt())
        .fold(0.0, f64::max)
}

/// A 4:1 density jump at equal pressure, at rest, in the periodic unit
/// square (the Kelvin–Helmholtz generator with no shear and no seed: a
/// dense band |y − ½| < ¼, sharp interfaces, one cubic lattice with the
/// density set by the masses). The density–energy formulation feels the
/// "pressure blip" (P = (γ−1) ρ u with ρ smoothed and u sharp) and
/// starts moving; pressure–energy smooths P̄ = (γ−1) Σ m u W itself, which
/// is uniform here, so the contact moves less than a third as fast.
#[test]
fn a_contact_in_pressure_equilibrium_stays_at_rest() {
    let contact = |formulation: &str| {
        scene(
            "kelvin-helmholtz",
            &[
                "initial.resolution=32",
                "initial.shear=0.0",
                "initial.amplitude=0.0",
                "initial.rho_band=4.0",
                "initial.rho_outer=1.0",
                "initial.smoothing=1e-4",
                "initial.lattice=\"cubic\"",
                &format!("physics.formulation=\"{formulation}\""),
            ],
        )
    };
    let steps = 60;
    let energy = max_speed(&contact("energy"), steps);
    let pe = max_speed(&contact("pressure-energy"), steps);
    // Measured (32², 60 steps): energy 4.05e-2, pressure-energy 1.15e-2
    // (0.28x). Not zero: P̄ is uniform here, but h follows ρ (not the
    // number density, as in SWIFT and Hopkins 2013), so h jumps where the
    // masses do and Σ_j m_j u_j ∇W_ij(h_j) leaves a force at the contact.
    eprintln!(
        "contact max |v|: energy {energy:.3e}, pressure-energy {pe:.3e}, ratio {:.3e}",
        pe / energy
    );
    assert!(
        energy > 1e-3,
        "the density-energy blip is visible: {energy:e}"
    );
    assert!(
        pe < 0.4 * energy,
        "pressure-energy {pe:e} vs energy {energy:e}"
    );
}

/// Sod's tube (the built-in scene: 400 particles per unit length on the
/// dense side, t = 0.2) converges to the exact Riemann solution with the
/// pressure–energy formulation within the bound of the scene's test, and
/// no worse than 1.5x the density–energy formulation.
#[test]
fn sod_converges_to_the_exact_solution() {
    let l1 = |formulation: &str| {
        let scene = scene("sod", &[&format!("physics.formulation=\"{formulation}\"")]);
        let s = run(&scene, &RunOptions::default()).unwrap().summary;
        assert!((s.final_time - 0.2).abs() < 1e-12);
        let get = |q: &str| s.errors.iter().find(|e| e.quantity == q).unwrap().l1;
        (get("rho"), s)
    };
    let (energy, _) = l1("energy");
    let (pe, summary) = l1("pressure-energy");
    eprintln!("sod L1(rho): energy {energy:.4e}, pressure-energy {pe:.4e}");
    assert!(pe < 0.01, "L1(rho) = {pe}");
    assert!(pe < 1.5 * energy, "pressure-energy {pe} vs energy {energy}");
    // Energy is conserved by the scheme (and the viscous heating).
    let e = &summary.conservation.energy;
    assert!(e.relative_change.abs() < 1e-3, "energy change {e:?}");
}

fn error_of(name: &str, sets: &[&str]) -> String {
    let sets: Vec<String> = sets.iter().map(|s| s.to_string()).collect();
    match Source::resolve(name)
        .and_then(|s| s.with_overrides(&sets))
        .and_then(|s| s.scene())
    {
        Ok(scene) => match build(&scene) {
            Ok(_) => panic!("{name} {sets:?} built"),
            Err(e) => e.to_string(),
        },
        Err(e) => e.to_string(),
    }
}

#[test]
fn the_scene_parses_the_key_and_refuses_what_the_scheme_does_not_support() {
    let s = scene("sod", &["physics.formulation=\"pressure-energy\""]);
    assert_eq!(
        s.physics.formulation,
        Some(hydrokit_sph::Formulation::PressureEnergy)
    );
    for (sets, words) in [
        (
            vec![
                "physics.formulation=\"pressure-energy\"",
                "physics.eos=\"isothermal\"",
                "physics.sound_speed=1.0",
            ],
            &["physics.formulation", "pressure-energy", "isothermal"][..],
        ),
        (
            vec![
                "physics.formulation=\"pressure-energy\"",
                "physics.scheme=\"sphenix\"",
            ],
            &["physics.formulation", "pressure-energy", "sphenix"][..],
        ),
        (
            vec![
                "physics.formulation=\"pressure-energy\"",
                "physics.viscosity.conductivity=1.0",
            ],
            &["physics.viscosity.conductivity", "energy"][..],
        ),
    ] {
        let e = error_of("sod", &sets);
        for w in words {
            assert!(e.contains(w), "{sets:?}: {e:?} lacks {w:?}");
        }
    }
}
