//! `physics.scheme = "sphenix"` for SPH: the key parses, keys that
//! contradict the scheme are refused with the key named, and a short run
//! is bit-identical on 1 and 2 threads and across a checkpoint/resume.

use hydrokit::run::build;
use hydrokit::scene::{Scene, SceneError, Source};
use hydrokit::sim::SimState;

/// A 2-D Kelvin–Helmholtz scene (32² = 1024 particles, so every parallel
/// loop is split) with SPHENIX and `extra` lines added to `[physics]`.
fn text(extra: &str) -> String {
    format!(
        r#"name = "kh-sphenix"
description = "test"
method = "sph"
dimension = 2
t_end = 1.0

[initial]
generator = "kelvin-helmholtz"
resolution = 32

[physics]
gamma = 1.6666666666666667
scheme = "sphenix"
{extra}
"#
    )
}

fn parse(text: String) -> Result<Scene, SceneError> {
    Source {
        name: "test scene".into(),
        text,
        rewritten: false,
        dir: None,
    }
    .scene()
}

#[test]
fn the_sphenix_scheme_parses_for_sph() {
    let scene = parse(text("")).unwrap();
    assert_eq!(scene.physics.scheme.as_deref(), Some("sphenix"));
    // Consistent keys are accepted: the energy formulation, a kernel, η.
    parse(text("formulation = \"energy\"\nkernel = \"m4\"\neta = 1.2")).unwrap();
    let sim = build(&scene).unwrap();
    let stages = sim.stages();
    assert!(
        stages.iter().any(|(name, _)| name == "gather (sphenix)"),
        "{stages:?}"
    );
}

#[test]
fn keys_that_contradict_sphenix_are_refused_naming_the_key() {
    let cases = [
        ("formulation = \"entropy\"", "physics.formulation"),
        (
            "viscosity = { law = { name = \"monaghan\" }, switch = { name = \"constant\" } }",
            "physics.viscosity",
        ),
        ("eos = \"isothermal\"\nsound_speed = 1.0", "physics.eos"),
    ];
    for (extra, key) in cases {
        let e = parse(text(extra)).unwrap_err().to_string();
        assert!(e.contains(key) && e.contains("sphenix"), "{extra}: {e}");
    }
    let e = parse(text("") + "\n[numerics]\nblock_timesteps = true\n")
        .unwrap_err()
        .to_string();
    assert!(e.contains("numerics.block_timesteps"), "{e}");
    // Another value of the key is still refused for SPH, naming it.
    let e = parse(text("").replace("\"sphenix\"", "\"van-leer\""))
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("physics.scheme") && e.contains("van-leer"),
        "{e}"
    );
}

#[test]
fn set_scheme_sphenix_switches_a_built_in_scene_over() {
    // gresho sets kernel, formulation = "entropy" and a viscosity table,
    // which SPHENIX refuses in a scene file; `--set` drops them first.
    let over = |sets: &[&str]| {
        Source::resolve("gresho")
            .unwrap()
            .with_overrides(&sets.iter().map(|s| s.to_string()).collect::<Vec<_>>())
            .unwrap()
            .scene()
    };
    let scene = over(&["physics.scheme=sphenix"]).unwrap();
    assert_eq!(scene.physics.scheme.as_deref(), Some("sphenix"));
    assert!(scene.physics.viscosity.is_none());
    assert!(scene.physics.formulation.is_none() && scene.physics.kernel.is_none());
    // Later overrides may set the kernel and η again.
    let scene = over(&[
        "physics.scheme=\"sphenix\"",
        "physics.kernel=\"wendland-c4\"",
        "physics.eta=2.0",
    ])
    .unwrap();
    assert_eq!(scene.physics.kernel.map(|k| k.name()), Some("wendland-c4"));
    assert_eq!(scene.physics.eta, Some(2.0));
    // A contradicting key given as an override is still refused, named.
    let e = over(&["physics.scheme=sphenix", "physics.formulation=entropy"])
        .unwrap_err()
        .to_string();
    assert!(e.contains("physics.formulation"), "{e}");
    // A mesh scene keeps its keys; the value is judged as a mesh scheme
    // when the run is built, naming the key.
    let scene = Source::resolve("sod-mesh")
        .unwrap()
        .with_overrides(&["physics.scheme=sphenix".to_string()])
        .unwrap()
        .scene()
        .unwrap();
    assert_eq!(scene.physics.limiter.as_deref(), Some("mc"));
    let e = build(&scene)
        .err()
        .expect("a mesh run refuses sphenix")
        .to_string();
    assert!(e.contains("physics.scheme") && e.contains("sphenix"), "{e}");
}

fn steps(sim: &mut dyn hydrokit::sim::Simulation, n: usize) {
    for _ in 0..n {
        let dt = sim.dt().unwrap();
        sim.step(dt).unwrap();
    }
}

fn run_on(threads: usize, scene: &Scene, n: usize) -> (SimState, Vec<(String, Vec<f64>)>) {
    rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .unwrap()
        .install(|| {
            let mut sim = build(scene).unwrap();
            steps(sim.as_mut(), n);
            (sim.save_state(), sim.columns())
        })
}

fn same(a: &SimState, b: &SimState) {
    assert_eq!(a.counters, b.counters);
    assert_eq!(
        a.arrays.keys().collect::<Vec<_>>(),
        b.arrays.keys().collect::<Vec<_>>()
    );
    for (k, v) in &a.arrays {
        let w = &b.arrays[k];
        assert_eq!(v.len(), w.len(), "{k}");
        if let Some(i) = (0..v.len()).find(|&i| v[i].to_bits() != w[i].to_bits()) {
            panic!("{k}[{i}]: {} vs {}", v[i], w[i]);
        }
    }
    for (k, v) in &a.scalars {
        assert_eq!(v.to_bits(), b.scalars[k].to_bits(), "{k}");
    }
}

#[test]
fn a_sphenix_run_is_bit_identical_on_one_and_two_threads() {
    let scene = parse(text("")).unwrap();
    let (a, ca) = run_on(1, &scene, 8);
    let (b, cb) = run_on(2, &scene, 8);
    same(&a, &b);
    assert!(a.arrays.contains_key("sphenix.alpha_v"));
    for ((ka, va), (kb, vb)) in ca.iter().zip(&cb) {
        assert_eq!(ka, kb);
        assert!(
            va.iter().zip(vb).all(|(x, y)| x.to_bits() == y.to_bits()),
            "{ka}"
        );
    }
}

#[test]
fn a_sphenix_run_resumed_from_its_state_continues_bit_for_bit() {
    let scene = parse(text("")).unwrap();
    let mut a = build(&scene).unwrap();
    steps(a.as_mut(), 6);
    let saved = a.save_state();
    let mut b = build(&scene).unwrap();
    b.restore_state(&saved).unwrap();
    steps(a.as_mut(), 6);
    steps(b.as_mut(), 6);
    same(&a.save_state(), &b.save_state());
    assert_eq!(a.columns(), b.columns());
    assert_eq!(a.stages(), b.stages());
    // The switches moved: α_V is no longer its start value everywhere,
    // and some α_D is on (the shear layers are contacts).
    let st = a.save_state();
    let alpha_v = &st.arrays["sphenix.alpha_v"];
    assert!(alpha_v.iter().any(|&x| x != 0.8));
    assert!(st.arrays["sphenix.alpha_d"].iter().any(|&x| x > 0.0));
}
