//! Block timesteps in the SPH pipeline against the global step, on the
//! 2-D Sedov blast (32² particles to t = 0.02): both conserve energy, the
//! block run's density error against the exact solution is within 20% of
//! the global run's, and the block run evaluates fewer particle forces.

use hydrokit::output::Summary;
use hydrokit::run::{run, RunOptions};
use hydrokit::scene::Source;
use std::sync::OnceLock;

fn sedov(block: bool) -> Summary {
    let sets = [
        "initial.resolution=32".to_string(),
        "t_end=0.02".to_string(),
        format!("numerics.block_timesteps={block}"),
    ];
    let scene = Source::resolve("sedov")
        .unwrap()
        .with_overrides(&sets)
        .unwrap()
        .scene()
        .unwrap();
    let options = RunOptions {
        out: None,
        progress: false,
        max_steps: None,
        ..RunOptions::default()
    };
    run(&scene, &options).unwrap().summary
}

/// (global, block), run once for all tests.
fn runs() -> &'static (Summary, Summary) {
    static RUNS: OnceLock<(Summary, Summary)> = OnceLock::new();
    RUNS.get_or_init(|| {
        let global = sedov(false);
        let block = sedov(true);
        for (name, s) in [("global", &global), ("block", &block)] {
            eprintln!(
                "{name}: steps {}, wall {:.2} s, energy drift {:.3e}, L1(rho) {:.4e}, \
                 force evaluations {} (global equivalent {}), sub-steps {}, wake-ups {}",
                s.steps,
                s.wall_seconds,
                s.conservation.energy.relative_change,
                l1(s),
                stage(s, "particle-force-evaluations"),
                stage(s, "particle-force-evaluations (global equivalent)"),
                stage(s, "sub-steps"),
                stage(s, "block-limiter wake-ups"),
            );
        }
        (global, block)
    })
}

fn stage(s: &Summary, name: &str) -> u64 {
    s.stages
        .iter()
        .find(|c| c.name == name)
        .unwrap_or_else(|| panic!("no stage {name}"))
        .calls
}

fn l1(s: &Summary) -> f64 {
    s.errors
        .iter()
        .find(|e| e.quantity == "rho")
        .expect("a density comparison")
        .l1
}

#[test]
fn both_runs_reach_the_end_and_conserve_energy() {
    let (global, block) = runs();
    for (name, s) in [("global", global), ("block", block)] {
        assert!(
            (s.final_time - 0.02).abs() < 1e-12,
            "{name}: {}",
            s.final_time
        );
        let drift = s.conservation.energy.relative_change;
        assert!(drift.abs() < 1e-3, "{name}: energy drift {drift:e}");
        assert!(s.conservation.mass.relative_change.abs() < 1e-12, "{name}");
    }
}

/// The global run's L1 is the reference: block steps only change how
/// often each particle is updated, each within its own Courant limit, so
/// the blast's resolution-limited error should barely move; 20% allows for
/// the different time sampling of the shock front's particles.
#[test]
fn the_block_density_error_is_within_20_percent_of_the_global_one() {
    let (global, block) = runs();
    let (g, b) = (l1(global), l1(block));
    assert!(g.is_finite() && g > 0.0, "{g}");
    let rel = (b - g).abs() / g;
    eprintln!("L1(rho): global {g:.4e}, block {b:.4e}, relative difference {rel:.3}");
    assert!(rel < 0.2, "global {g}, block {b}");
}

#[test]
fn block_steps_evaluate_fewer_particle_forces() {
    let (global, block) = runs();
    let g = stage(global, "particle-force-evaluations");
    let b = stage(block, "particle-force-evaluations");
    let ratio = b as f64 / g as f64;
    eprintln!(
        "particle force evaluations: global {g}, block {b}, ratio {ratio:.3}; wall {:.2} s / {:.2} s = {:.3}",
        block.wall_seconds,
        global.wall_seconds,
        block.wall_seconds / global.wall_seconds
    );
    // In the global run every pass updates everyone.
    assert_eq!(
        g,
        stage(global, "particle-force-evaluations (global equivalent)")
    );
    // The blast's hot centre needs steps far shorter than the cold gas:
    // most particles sit in the longest bins.
    assert!(ratio < 0.5, "ratio {ratio}");
    // A big step is several sub-steps.
    assert!(stage(block, "sub-steps") > block.steps);
}

#[test]
fn block_timesteps_are_refused_for_a_mesh_scene() {
    let e = Source::resolve("sod-mesh")
        .unwrap()
        .with_overrides(&["numerics.block_timesteps=true".into()])
        .and_then(|s| s.scene())
        .unwrap_err()
        .to_string();
    assert!(e.contains("numerics.block_timesteps"), "{e}");
    assert!(e.contains("SPH pipeline only"), "{e}");
}
