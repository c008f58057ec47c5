//! Every error variant of the facade triggered, and its message checked
//! (the checkpoint and state errors are triggered in `checkpoint.rs`, the
//! schedule errors there too, the interrupt in `signal.rs` and
//! `checkpoint.rs`, the timestep collapse in `pathological.rs`, the
//! unstable run in `cli.rs`; the scene errors of the parser and the
//! validator in `scenes.rs`).

use crate::common;
use common::scene;
use hydrokit::checkpoint::CheckpointError;
use hydrokit::output::OutputError;
use hydrokit::run::{build, run, RunError, RunOptions};
use hydrokit::scene::{SceneError, Source};
use hydrokit::sim::{SimError, SimState, StateError};

fn build_error(name: &str, sets: &[&str]) -> SimError {
    match build(&scene(name, sets)) {
        Err(e) => e,
        Ok(_) => panic!("{name} {sets:?} built"),
    }
}

#[test]
fn sim_error_build_names_the_key() {
    let e = build_error("sod-mesh", &["physics.limiter=\"nope\""]);
    assert!(matches!(e, SimError::Build(_)));
    assert_eq!(
        e.to_string(),
        "cannot build the pipeline: unknown physics.limiter = \"nope\": expected minmod, mc, van-leer or superbee"
    );
}

#[test]
fn sim_error_physics_names_the_step_and_the_particle() {
    // Six particles per axis of a 3-D box: the kernel would reach past
    // half the periodic box.
    let e = build_error("sedov-3d", &["initial.resolution=6"]);
    let SimError::Physics { step, .. } = &e else {
        panic!("{e}")
    };
    assert_eq!(*step, 0);
    let m = e.to_string();
    assert!(m.starts_with("step 0 (t = 0): "), "{m}");
    assert!(
        m.contains("particle ") && m.contains("search radius"),
        "{m}"
    );
    assert!(!m.contains(&usize::MAX.to_string()), "{m}");
    assert!(
        m.ends_with("is not below half the periodic box length 0.5 on axis 0"),
        "{m}"
    );
}

#[test]
fn sim_error_unstable_names_the_step_cell_and_quantity() {
    let s = scene("advection", &["physics.scheme=\"ftcs\""]);
    let e = run(&s, &RunOptions::default()).unwrap_err();
    let RunError::Sim {
        error: SimError::Unstable {
            element, quantity, ..
        },
        snapshot,
    } = &e
    else {
        panic!("{e}")
    };
    assert_eq!((*element, *quantity), ("cell", "u"));
    assert!(snapshot.is_none(), "no output directory, no snapshot");
    let m = e.to_string();
    assert!(m.starts_with("unstable at step "), "{m}");
    assert!(m.contains(": cell ") && m.contains(" has u = "), "{m}");
}

#[test]
fn run_error_output_names_the_path() {
    // The output directory is a file.
    let file = std::env::temp_dir().join(format!("hydrokit-err-file-{}", std::process::id()));
    std::fs::write(&file, "not a directory").unwrap();
    let s = scene("sod-mesh", &["initial.resolution=16", "t_end=0.01"]);
    let e = run(
        &s,
        &RunOptions {
            out: Some(file.clone()),
            ..RunOptions::default()
        },
    )
    .unwrap_err();
    assert!(matches!(e, RunError::Output(OutputError::Io { .. })), "{e}");
    let m = e.to_string();
    assert!(m.starts_with("cannot create directory `"), "{m}");
    assert!(m.contains(&file.display().to_string()), "{m}");
}

#[test]
fn scene_error_set_names_the_argument() {
    let source = Source::resolve("sod").unwrap();
    let e = source
        .clone()
        .with_overrides(&["novalue".into()])
        .unwrap_err();
    assert!(matches!(e, SceneError::Set { .. }));
    assert_eq!(e.to_string(), "--set \"novalue\": expected key=value");
    let e = source
        .clone()
        .with_overrides(&["a..b=1".into()])
        .unwrap_err();
    assert_eq!(e.to_string(), "--set \"a..b=1\": empty key");
    let e = source.with_overrides(&["name.x=1".into()]).unwrap_err();
    assert_eq!(e.to_string(), "--set \"name.x=1\": name is not a table");
}

#[test]
fn state_errors_name_the_key() {
    let mut sim = build(&scene("sod-mesh", &["initial.resolution=16"])).unwrap();
    let good = sim.save_state();
    let mut s = good.clone();
    s.counters.remove("steps");
    let e = sim.restore_state(&s).unwrap_err();
    assert_eq!(
        e,
        StateError::Missing {
            kind: "counter",
            key: "steps".into()
        }
    );
    assert_eq!(e.to_string(), "the saved state has no counter \"steps\"");
    let mut s = good.clone();
    s.scalars.clear();
    assert_eq!(
        sim.restore_state(&s).unwrap_err().to_string(),
        "the saved state has no scalar \"t\""
    );
    let mut s = good.clone();
    s.arrays.get_mut("state").unwrap().pop();
    let e = sim.restore_state(&s).unwrap_err();
    assert!(matches!(e, StateError::Length { .. }));
    assert!(
        e.to_string().starts_with("the saved array \"state\" has "),
        "{e}"
    );
    let e = sim.restore_state(&SimState::default()).unwrap_err();
    assert!(matches!(e, StateError::Missing { .. }), "{e}");
    // An SPH state given to a mesh pipeline, and the reverse.
    let sph = build(&scene("sod", &["initial.resolution=50"])).unwrap();
    let e = sim.restore_state(&sph.save_state()).unwrap_err();
    assert!(e.to_string().contains("no array \"state\""), "{e}");
    let mut sph = sph;
    let e = sph.restore_state(&good).unwrap_err();
    assert!(e.to_string().contains("no counter \"particles\""), "{e}");
    // A particle count that does not fit.
    let other = build(&scene("sod", &["initial.resolution=60"])).unwrap();
    let e = sph.restore_state(&other.save_state()).unwrap_err();
    assert!(matches!(e, StateError::Invalid { .. }));
    assert!(
        e.to_string()
            .starts_with("the saved \"particles\" does not fit: "),
        "{e}"
    );
}

#[test]
fn checkpoint_error_encode_has_a_message() {
    // Neither postcard nor the TOML writer fails on a checkpoint's types;
    // the variant exists because both are fallible interfaces. Its
    // message, built by hand:
    let e = CheckpointError::Encode {
        message: "out of memory".into(),
    };
    assert_eq!(e.to_string(), "cannot encode the checkpoint: out of memory");
}

#[test]
fn sim_error_unstable_catches_an_energy_that_overflows() {
    // Found by the fuzz test: β = 1e300 heats by more than f64 can hold
    // while A stays finite; the run used to end "successfully" with an
    // infinite total energy in its summary.
    let s = scene(
        "sedov",
        &[
            "initial.resolution=8",
            "initial.rho=1000.0",
            "physics.viscosity.law={ name = \"monaghan\", beta = 1e300 }",
        ],
    );
    let e = run(&s, &RunOptions::default()).unwrap_err();
    let RunError::Sim {
        error: SimError::Unstable {
            element, quantity, ..
        },
        ..
    } = &e
    else {
        panic!("{e}")
    };
    assert_eq!((*element, *quantity), ("particle", "energy m (v^2/2 + u)"));
    assert!(
        e.to_string().contains("has energy m (v^2/2 + u) = inf"),
        "{e}"
    );
}
