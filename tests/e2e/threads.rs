//! Results do not depend on the number of threads: short 2-D runs built and
//! stepped inside a 1-thread and a 2-thread rayon pool end bit for bit the
//! same (every evolving array of the state and every output column), for
//! SPH with viscosity and each switch, with and without block timesteps,
//! and for the mesh.

use crate::common;
use common::scene;
use hydrokit::run::build;
use hydrokit::scene::Scene;
use hydrokit::sim::SimState;

/// The state and output columns after `steps` steps on `threads` threads.
fn run_on(threads: usize, scene: &Scene, steps: usize) -> (SimState, Vec<(String, Vec<f64>)>) {
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .expect("pool");
    pool.install(|| {
        let mut sim = build(scene).expect("build");
        for _ in 0..steps {
            let dt = sim.dt().expect("dt");
            sim.step(dt).expect("step");
        }
        (sim.save_state(), sim.columns())
    })
}

/// The first difference between two lists of named arrays, by bits.
fn first_difference<'a>(
    a: impl IntoIterator<Item = (&'a String, &'a Vec<f64>)>,
    b: impl IntoIterator<Item = (&'a String, &'a Vec<f64>)>,
) -> Option<String> {
    let (a, b): (Vec<_>, Vec<_>) = (a.into_iter().collect(), b.into_iter().collect());
    if a.len() != b.len() {
        return Some(format!("{} arrays vs {}", a.len(), b.len()));
    }
    for ((ka, va), (kb, vb)) in a.iter().zip(&b) {
        if ka != kb || va.len() != vb.len() {
            return Some(format!("{ka} ({}) vs {kb} ({})", va.len(), vb.len()));
        }
        if let Some(i) = (0..va.len()).find(|&i| va[i].to_bits() != vb[i].to_bits()) {
            return Some(format!("{ka}[{i}]: {:e} vs {:e}", va[i], vb[i]));
        }
    }
    None
}

/// Borrowed (name, values) pairs of a list of named arrays.
fn pairs(v: &[(String, Vec<f64>)]) -> Vec<(&String, &Vec<f64>)> {
    v.iter().map(|(k, a)| (k, a)).collect()
}

/// (label, built-in scene, overrides). At least 1024 particles or cells, so
/// that every parallel loop (split no finer than 64 items) is really split.
const CASES: [(&str, &str, &[&str]); 8] = [
    (
        "sph sedov, constant alpha",
        "sedov",
        &["initial.resolution=32"],
    ),
    (
        "sph sedov, block timesteps",
        "sedov",
        &["initial.resolution=32", "numerics.block_timesteps=true"],
    ),
    (
        "sph sedov, energy formulation",
        "sedov",
        &["initial.resolution=32", "physics.formulation=\"energy\""],
    ),
    (
        "sph kelvin-helmholtz, pressure-energy",
        "kelvin-helmholtz",
        &[
            "initial.resolution=32",
            "physics.formulation=\"pressure-energy\"",
        ],
    ),
    (
        "sph kelvin-helmholtz, balsara",
        "kelvin-helmholtz",
        &["initial.resolution=32"],
    ),
    (
        "sph noh, morris-monaghan, block timesteps",
        "noh",
        &[
            "initial.resolution=32",
            "numerics.block_timesteps=true",
            "physics.viscosity.switch={ name = \"morris-monaghan\", alpha_min = 0.1, alpha_max = 1.5, sigma = 0.1 }",
        ],
    ),
    (
        "sph gresho, cullen-dehnen",
        "gresho",
        &[
            "initial.resolution=32",
            "physics.viscosity.switch={ name = \"cullen-dehnen\", alpha_min = 0.0, alpha_max = 1.0, sigma = 0.1 }",
        ],
    ),
    ("mesh sedov", "sedov-mesh", &["initial.resolution=48"]),
];

#[test]
fn one_and_two_threads_give_the_same_bits() {
    for (label, name, sets) in CASES {
        let scene = scene(name, sets);
        let steps = 30;
        let (state_1, columns_1) = run_on(1, &scene, steps);
        let (state_2, columns_2) = run_on(2, &scene, steps);
        assert_eq!(state_1.counters, state_2.counters, "{label}: counters");
        let scalars = |s: &SimState| -> Vec<(String, Vec<f64>)> {
            s.scalars
                .iter()
                .map(|(k, v)| (k.clone(), vec![*v]))
                .collect()
        };
        let (s1, s2) = (scalars(&state_1), scalars(&state_2));
        for (what, diff) in [
            ("scalar", first_difference(pairs(&s1), pairs(&s2))),
            (
                "state array",
                first_difference(&state_1.arrays, &state_2.arrays),
            ),
            (
                "column",
                first_difference(pairs(&columns_1), pairs(&columns_2)),
            ),
        ] {
            if let Some(d) = diff {
                panic!("{label}: {what} differs between 1 and 2 threads: {d}");
            }
        }
        assert!(!state_1.arrays.is_empty(), "{label}: the state has arrays");
    }
}
