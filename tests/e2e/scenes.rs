//! Every built-in scene parses and runs; the pipeline holds only the
//! stages a scene needs; bad input gives one-line errors naming the key.

use crate::common;
use hydrokit::run::{run, RunOptions};
use hydrokit::scene::{Source, BUILT_IN};

fn options(max_steps: u64) -> RunOptions {
    RunOptions {
        out: None,
        progress: false,
        max_steps: Some(max_steps),
        ..RunOptions::default()
    }
}

fn stage(summary: &hydrokit::output::Summary, name: &str) -> u64 {
    summary
        .stages
        .iter()
        .find(|s| s.name == name)
        .unwrap_or_else(|| panic!("no stage {name}"))
        .calls
}

#[test]
fn every_built_in_scene_parses_and_runs_a_few_steps() {
    for (name, _) in BUILT_IN {
        let scene = Source::resolve(name).unwrap().scene().unwrap();
        // The 3-D blast at a smaller resolution keeps the debug build quick.
        let scene = if name == "sedov-3d" {
            Source::resolve(name)
                .unwrap()
                .with_overrides(&["initial.resolution=12".into()])
                .unwrap()
                .scene()
                .unwrap()
        } else {
            scene
        };
        let report = run(&scene, &options(3)).unwrap_or_else(|e| panic!("{name}: {e}"));
        let s = &report.summary;
        assert_eq!(s.steps, 3, "{name}");
        assert!(s.final_time > 0.0, "{name}");
        assert!(
            s.conservation.mass.relative_change.abs() < 1e-12,
            "{name}: mass"
        );
    }
}

#[test]
fn an_inviscid_entropy_run_has_no_viscosity_and_no_energy_equation() {
    let scene = Source::resolve("isentropic-compression")
        .unwrap()
        .scene()
        .unwrap();
    let s = run(&scene, &options(20)).unwrap().summary;
    assert_eq!(stage(&s, "viscosity"), 0);
    assert_eq!(stage(&s, "energy-equation"), 0);
    assert_eq!(stage(&s, "thermal-update"), 0);
    assert_eq!(stage(&s, "viscosity-switch"), 0);
    assert_eq!(stage(&s, "density"), 21);
    assert_eq!(stage(&s, "forces"), 21);
    // Small displacements: the neighbour grid is reused, not rebuilt.
    assert!(
        stage(&s, "neighbour-grid builds") < 5,
        "{}",
        stage(&s, "neighbour-grid builds")
    );
    // Entropy is constant, so the energy is conserved to the integrator's
    // error only through the reversible forces.
    assert!(s.conservation.energy.relative_change.abs() < 1e-6);

    // The same scene in the energy formulation integrates du/dt.
    let scene = Source::resolve("isentropic-compression")
        .unwrap()
        .with_overrides(&["physics.formulation=\"energy\"".into()])
        .unwrap()
        .scene()
        .unwrap();
    let s = run(&scene, &options(20)).unwrap().summary;
    assert_eq!(stage(&s, "viscosity"), 0);
    assert_eq!(stage(&s, "energy-equation"), 21);
    assert_eq!(stage(&s, "thermal-update"), 40);

    // A viscous entropy run (Sod) heats: viscosity and thermal updates
    // run, the energy equation still does not.
    let scene = Source::resolve("sod").unwrap().scene().unwrap();
    let s = run(&scene, &options(10)).unwrap().summary;
    assert_eq!(stage(&s, "viscosity"), 11);
    assert_eq!(stage(&s, "energy-equation"), 0);
    assert_eq!(stage(&s, "thermal-update"), 20);
}

#[test]
fn the_sod_scenes_match_the_exact_solution() {
    // SPH at 400 particles per unit length on the dense side, the mesh at
    // 256 cells, to t = 0.2: L1(ρ) against the exact Riemann solution.
    for (name, bound) in [("sod", 0.01), ("sod-mesh", 0.003)] {
        let scene = Source::resolve(name).unwrap().scene().unwrap();
        let s = run(&scene, &RunOptions::default()).unwrap().summary;
        let l1 = s.errors.iter().find(|e| e.quantity == "rho").unwrap().l1;
        eprintln!("{name}: L1(rho) = {l1:.4e}");
        assert!(l1 < bound, "{name}: L1(rho) = {l1}");
        assert!((s.final_time - 0.2).abs() < 1e-12);
    }
}

fn error_of(scene: &str, sets: &[&str]) -> String {
    let sets: Vec<String> = sets.iter().map(|s| s.to_string()).collect();
    match Source::resolve(scene)
        .and_then(|s| s.with_overrides(&sets))
        .and_then(|s| s.scene())
    {
        Ok(scene) => match run(&scene, &options(50)) {
            Ok(_) => panic!("{scene:?} ran"),
            Err(e) => e.to_string(),
        },
        Err(e) => e.to_string(),
    }
}

#[test]
fn typical_error_messages() {
    let cases: Vec<String> = [
        ("nosuch", vec![]),
        ("sod", vec!["physics.gamma=1"]),
        ("sod", vec!["physics.kernel=\"m7\""]),
        ("sod", vec!["bogus=1"]),
        ("sod", vec!["numerics.cfl=-1"]),
        ("sod", vec!["initial.left.rho=nan"]),
        ("sod", vec!["dimension=2"]),
        ("sod", vec!["physics.limiter=\"mc\""]),
        ("sod-mesh", vec!["physics.kernel=\"m4\""]),
        ("sod", vec!["physics.viscosity.switch.alpha=-1"]),
        ("sod-mesh", vec!["numerics.block_timesteps=true"]),
        ("sod", vec!["output.snapshots=0"]),
        (
            "advection",
            vec!["physics.scheme=\"upwind\"", "numerics.cfl=1.5"],
        ),
        ("sod", vec!["noequals"]),
        (
            "sedov",
            vec![
                "physics.formulation=\"energy\"",
                "physics.viscosity.conductivity_limiter=\"compression\"",
            ],
        ),
    ]
    .iter()
    .map(|(scene, sets)| {
        format!(
            "{scene} {sets:?}\n  {}",
            error_of(scene, sets).replace('\n', "\n  ")
        )
    })
    .collect();
    insta::assert_snapshot!(cases.join("\n"));
}

/// `conductivity_limiter` set from a scene key reaches the force loop:
/// on the 2-D blast the limited run differs from the unlimited one, both
/// conserve energy, and the unlimited one, which conducts heat through the
/// shock, ends with less kinetic energy (48², t = 0.02: 0.139 against
/// 0.185 limited).
#[test]
fn the_conductivity_limiter_key_reaches_the_force_loop() {
    let blast = |limiter: &str| {
        let limit = format!("physics.viscosity.conductivity_limiter=\"{limiter}\"");
        let mut sets = vec![
            "initial.resolution=48",
            "t_end=0.02",
            "physics.formulation=\"energy\"",
            "physics.viscosity.conductivity=1.0",
        ];
        if !limiter.is_empty() {
            sets.push(&limit);
        }
        let scene = common::scene("sedov", &sets);
        let mut sim = hydrokit::run::build(&scene).unwrap();
        let e0 = sim.conserved().energy;
        while sim.time() < scene.t_end {
            let dt = sim.dt().unwrap();
            let h = dt.min(scene.t_end - sim.time());
            sim.step(h).unwrap();
            if h < dt {
                break;
            }
        }
        let cols = sim.columns();
        let col = |n: &str| cols.iter().find(|c| c.0 == n).unwrap().1.clone();
        let (m, vx, vy) = (col("m"), col("vx"), col("vy"));
        let kinetic: f64 = (0..m.len())
            .map(|i| 0.5 * m[i] * (vx[i] * vx[i] + vy[i] * vy[i]))
            .sum();
        let drift = (sim.conserved().energy - e0) / e0;
        (kinetic, drift)
    };
    let (k_all, d_all) = blast("");
    let (k_none, d_none) = blast("none");
    let (k_lim, d_lim) = blast("compression");
    eprintln!(
        "kinetic energy: everywhere {k_all:.5}, limited {k_lim:.5}; drift {d_all:.2e}, {d_lim:.2e}"
    );
    assert_eq!(k_all, k_none, "\"none\" is the default");
    assert!(d_all.abs() < 1e-3 && d_lim.abs() < 1e-3 && d_none.abs() < 1e-3);
    assert!(k_lim > 1.01 * k_all, "limited {k_lim}, everywhere {k_all}");
}

#[test]
fn list_snapshot() {
    insta::assert_snapshot!(hydrokit::scene::list_text());
}

/// The mesh Kelvin–Helmholtz scene: the SPH scene's McNally et al. (2012)
/// profile at the cell centres (ρ = 2 in the band, 1 outside, shear ±½)
/// in a doubly periodic box, so mass, momentum and energy are conserved
/// to round-off.
#[test]
fn the_mesh_kelvin_helmholtz_scene_is_the_mcnally_set_up_and_conserves() {
    let scene = Source::resolve("kelvin-helmholtz-mesh")
        .unwrap()
        .with_overrides(&["initial.resolution=32".into()])
        .unwrap()
        .scene()
        .unwrap();
    let mut sim = hydrokit::run::build(&scene).unwrap();
    let cols = sim.columns();
    let col = |n: &str| cols.iter().find(|c| c.0 == n).unwrap().1.clone();
    let (y, rho, vx) = (col("y"), col("rho"), col("vx"));
    for k in 0..y.len() {
        let (band, far) = (y[k] > 0.25 && y[k] < 0.75, (y[k] - 0.5).abs());
        if far < 0.15 {
            assert!(band && (rho[k] - 2.0).abs() < 2e-2 && (vx[k] + 0.5).abs() < 2e-2);
        } else if far > 0.35 {
            assert!((rho[k] - 1.0).abs() < 2e-2 && (vx[k] - 0.5).abs() < 2e-2);
        }
    }
    let c0 = sim.conserved();
    for _ in 0..20 {
        let dt = sim.dt().unwrap();
        sim.step(dt).unwrap();
    }
    let c1 = sim.conserved();
    assert!(((c1.mass - c0.mass) / c0.mass).abs() < 1e-13);
    assert!(((c1.energy - c0.energy) / c0.energy).abs() < 1e-13);
    for (a, b) in c0.momentum.iter().zip(&c1.momentum) {
        assert!((b - a).abs() < 1e-13 * c0.mass, "momentum {a} -> {b}");
    }
}

/// The uniform box (SWIFT's `UniformBox` set-up) in 1-, 2- and 3-D: a
/// cubic lattice is an equilibrium, so nothing moves and every density is
/// the scene's to the kernel's lattice error; the jittered lattice starts
/// noisy, with forces that move it.
#[test]
fn the_uniform_box_stays_uniform_on_a_lattice() {
    for (dim, side) in [(1usize, 64usize), (2, 16), (3, 8)] {
        let scene = Source::resolve("uniform-box")
            .unwrap()
            .with_overrides(&[
                format!("dimension={dim}"),
                format!("initial.resolution={side}"),
            ])
            .unwrap()
            .scene()
            .unwrap();
        let mut sim = hydrokit::run::build(&scene).unwrap();
        assert_eq!(sim.elements(), side.pow(dim as u32), "{dim}-D");
        for _ in 0..5 {
            let dt = sim.dt().unwrap();
            sim.step(dt).unwrap();
        }
        let cols = sim.columns();
        let col = |n: &str| cols.iter().find(|c| c.0 == n).unwrap().1.clone();
        let rho = col("rho");
        // M4 at 48 neighbours in 3-D (the same η in 1-D and 2-D): the
        // lattice sum is within 1% of the continuum density.
        assert!(rho.iter().all(|r| (r - 2.0).abs() < 2e-2), "{dim}-D rho");
        let spread = rho.iter().copied().fold(f64::NEG_INFINITY, f64::max)
            - rho.iter().copied().fold(f64::INFINITY, f64::min);
        assert!(spread < 1e-12, "{dim}-D: rho spread {spread:e}");
        for axis in ["vx", "vy", "vz"].iter().take(dim) {
            let v_max = col(axis).iter().map(|v| v.abs()).fold(0.0, f64::max);
            assert!(v_max < 1e-10, "{dim}-D: max |{axis}| = {v_max:e}");
        }
    }
    let jittered = Source::resolve("uniform-box")
        .unwrap()
        .with_overrides(&[
            "initial.resolution=8".into(),
            "initial.lattice=\"jittered\"".into(),
        ])
        .unwrap()
        .scene()
        .unwrap();
    let sim = hydrokit::run::build(&jittered).unwrap();
    let cols = sim.columns();
    let rho = &cols.iter().find(|c| c.0 == "rho").unwrap().1;
    let spread = rho.iter().copied().fold(f64::NEG_INFINITY, f64::max)
        - rho.iter().copied().fold(f64::INFINITY, f64::min);
    assert!(spread > 1e-3, "jittered: rho spread {spread:e}");
}

/// The pipeline keeps its particles in the neighbour grid's cell order,
/// but snapshots list them in the scene's order: particle k of the
/// jittered 2-D lattice is still the k-th lattice point (x fastest), before
/// and after steps that renumber them.
#[test]
fn columns_keep_the_scenes_particle_order() {
    let side = 16usize;
    let scene = Source::resolve("uniform-box")
        .unwrap()
        .with_overrides(&[
            "dimension=2".into(),
            format!("initial.resolution={side}"),
            "initial.lattice=\"jittered\"".into(),
        ])
        .unwrap()
        .scene()
        .unwrap();
    let mut sim = hydrokit::run::build(&scene).unwrap();
    let dx = 1.0 / side as f64;
    let check = |sim: &dyn hydrokit::sim::Simulation| {
        let cols = sim.columns();
        let col = |n: &str| cols.iter().find(|c| c.0 == n).unwrap().1.clone();
        let (x, y) = (col("x"), col("y"));
        for k in 0..side * side {
            let (ix, iy) = ((k % side) as f64, (k / side) as f64);
            assert!(
                (x[k] - (ix + 0.5) * dx).abs() < 0.05 * dx,
                "x[{k}] = {}",
                x[k]
            );
            assert!(
                (y[k] - (iy + 0.5) * dx).abs() < 0.05 * dx,
                "y[{k}] = {}",
                y[k]
            );
        }
    };
    check(sim.as_ref());
    for _ in 0..3 {
        let dt = sim.dt().unwrap();
        sim.step(dt).unwrap();
    }
    check(sim.as_ref());
}

/// `initial.lattice = "glass"`: every lattice generator takes it and
/// builds the scene's particle count; the uniform box's glass is quieter
/// than the jittered lattice; a mesh scene and a generator without a
/// lattice refuse it, naming the key; and a scene that leaves the key out
/// serialises as before.
#[test]
fn a_glass_lattice_parses_and_builds_for_every_lattice_generator() {
    let build = |scene: &str, sets: &[&str]| {
        let sets: Vec<String> = sets.iter().map(|s| s.to_string()).collect();
        let scene = Source::resolve(scene)
            .unwrap()
            .with_overrides(&sets)
            .unwrap()
            .scene()
            .unwrap_or_else(|e| panic!("{e}"));
        hydrokit::run::build(&scene).unwrap_or_else(|e| panic!("{e}"))
    };
    for (scene, dim, side) in [
        ("sedov", 2usize, 24usize),
        ("sedov-3d", 3, 12),
        ("noh", 2, 24),
        ("gresho", 2, 24),
        ("kelvin-helmholtz", 2, 24),
        ("uniform-box", 2, 24),
    ] {
        let sim = build(
            scene,
            &[
                &format!("dimension={dim}"),
                &format!("initial.resolution={side}"),
                "initial.lattice=\"glass\"",
            ],
        );
        assert_eq!(sim.elements(), side.pow(dim as u32), "{scene}");
    }
    let rms = |lattice: &str| {
        let sim = build(
            "uniform-box",
            &[
                "dimension=2",
                "initial.resolution=32",
                &format!("initial.lattice=\"{lattice}\""),
            ],
        );
        let cols = sim.columns();
        let rho = &cols.iter().find(|c| c.0 == "rho").unwrap().1;
        let mean = rho.iter().sum::<f64>() / rho.len() as f64;
        (rho.iter().map(|r| (r / mean - 1.0).powi(2)).sum::<f64>() / rho.len() as f64).sqrt()
    };
    let (glass, jittered) = (rms("glass"), rms("jittered"));
    assert!(
        glass < 0.5 * jittered,
        "glass {glass:e}, jittered {jittered:e}"
    );
    for (scene, sets) in [
        ("sedov-mesh", vec!["initial.lattice=\"glass\""]),
        ("sod", vec!["initial.lattice=\"glass\""]),
    ] {
        let e = error_of(scene, &sets);
        assert!(e.contains("lattice"), "{scene}: {e}");
    }
    let sedov = Source::resolve("sedov").unwrap().scene().unwrap();
    assert!(
        !sedov.to_toml().contains("lattice ="),
        "{}",
        sedov.to_toml()
    );
}

/// `physics.neighbours` sets η: a count through V_d (2η)^d, or
/// `"dehnen-aly"` through the kernel's recommendation; the densities are
/// then solved at that η (h = η (m/ρ)^(1/d) on every particle).
#[test]
fn the_neighbours_key_sets_eta() {
    use hydrokit::kernel::KernelKind;
    // Every particle's h/(m/ρ)^(1/2) is the η asked for, to within the
    // density pass's tolerance (1e-4 on h, so 3e-4 leaves room for the
    // ρ that goes with it); the η values compared below differ by > 1 %.
    let check = |sets: &[&str], want: f64| {
        let mut all = vec!["initial.resolution=16"];
        all.extend_from_slice(sets);
        let sim = hydrokit::run::build(&common::scene("gresho", &all)).unwrap();
        let cols = sim.columns();
        let col = |n: &str| cols.iter().find(|c| c.0 == n).unwrap().1.clone();
        let (h, m, rho) = (col("h"), col("m"), col("rho"));
        let worst = (0..h.len())
            .map(|i| (h[i] / (m[i] / rho[i]).sqrt() / want - 1.0).abs())
            .fold(0.0, f64::max);
        assert!(worst < 3e-4, "{sets:?}: eta off {want} by {worst:e}");
    };
    let c4 = KernelKind::WendlandC4;
    check(
        &["physics.neighbours=\"dehnen-aly\""],
        c4.recommended_eta(2).unwrap(),
    );
    check(
        &[
            "physics.kernel=\"wendland-c6\"",
            "physics.neighbours=\"dehnen-aly\"",
        ],
        KernelKind::WendlandC6.recommended_eta(2).unwrap(),
    );
    // An integer count is a count: 50 neighbours inside 2h in 2-D.
    check(
        &["physics.neighbours=50"],
        c4.eta_for_neighbours(2, 50.0).unwrap(),
    );
    // The default is untouched.
    check(&[], c4.default_eta());

    let errors: Vec<String> = [
        vec!["physics.kernel=\"m4\"", "physics.neighbours=\"dehnen-aly\""],
        vec!["physics.neighbours=\"recommended\""],
        vec!["physics.neighbours=-3"],
        vec!["physics.eta=1.5", "physics.neighbours=40"],
    ]
    .iter()
    .map(|sets| error_of("gresho", sets))
    .collect();
    assert_eq!(
        errors,
        [
            "built-in scene gresho (with --set): invalid physics.neighbours = \"dehnen-aly\": \
             no Dehnen & Aly (2012) neighbour number for kernel `m4`; they give one for \
             wendland-c2, wendland-c4, wendland-c6",
            "built-in scene gresho (with --set): invalid physics.neighbours = \"recommended\": \
             must be a neighbour number > 0 or \"dehnen-aly\"",
            "built-in scene gresho (with --set): invalid physics.neighbours = -3: \
             must be finite and > 0",
            "built-in scene gresho (with --set): invalid physics.neighbours = 40: \
             give eta or neighbours, not both",
        ]
    );
}
