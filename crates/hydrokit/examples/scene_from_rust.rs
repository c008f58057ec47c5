//! A built-in scene driven from Rust rather than the CLI: resolve the
//! scene, change it in code, build its pipeline, step it with your own
//! loop, and read the state back.
//!
//! The scene is `sod`: Sod's (1978) shock tube with SPH (M4 kernel, entropy
//! formulation, Monaghan viscosity with α = 1, β = 2). At t = 0.2 the
//! particle state read back through `Simulation::columns` is compared with
//! Toro's exact Riemann solution (hydrokit-exact, Toro 2009 ch. 4):
//!
//! * the volume-weighted L1 error of ρ over the tube [0, 1], computed here
//!   from the columns, must match the pipeline's own `compare()` figure;
//! * the post-shock plateau (between contact and shock, 0.03 clear of
//!   each) must hold ρ and P within 2% of the exact star state;
//! * mass is conserved exactly and energy to 1e-3 (`Simulation::conserved`).
//!
//! Run with `cargo run --release -p hydrokit --example scene_from_rust`.
//! It exits non-zero if a check fails.

use hydrokit::exact::riemann::{solve, Primitive, Wave};
use hydrokit::run::build;
use hydrokit::scene::Source;
use std::error::Error;

fn check(ok: bool, what: &str) -> Result<(), Box<dyn Error>> {
    if ok {
        Ok(())
    } else {
        Err(format!("check failed: {what}").into())
    }
}

/// One named column of the state.
fn column<'a>(cols: &'a [(String, Vec<f64>)], name: &str) -> Result<&'a [f64], String> {
    cols.iter()
        .find(|(n, _)| n == name)
        .map(|(_, v)| v.as_slice())
        .ok_or_else(|| format!("no column {name}"))
}

fn main() -> Result<(), Box<dyn Error>> {
    // The built-in scene, with `--set`-style overrides...
    let source = Source::resolve("sod")?.with_overrides(&["initial.resolution=500".into()])?;
    let mut scene = source.scene()?;
    // ...and changed as a plain struct, then checked again.
    scene.numerics.cfl = Some(0.25);
    scene.output.plot = false;
    scene.validate(&source)?;
    let t_end = scene.t_end;

    let mut sim = build(&scene)?;
    println!(
        "{}: {} in {}-D, {} particles",
        scene.name,
        sim.method(),
        sim.dimension(),
        sim.elements()
    );
    let before = sim.conserved();
    while sim.time() < t_end {
        let dt = sim.dt()?.min(t_end - sim.time());
        sim.step(dt)?;
    }
    let after = sim.conserved();
    println!("t = {:.4} after {} steps", sim.time(), sim.steps());
    for (stage, count) in sim.stages() {
        println!("  {stage}: {count}");
    }

    // The state, read back column by column.
    let cols = sim.columns();
    let (x, rho, p, m) = (
        column(&cols, "x")?,
        column(&cols, "rho")?,
        column(&cols, "p")?,
        column(&cols, "m")?,
    );
    let sod = solve(
        Primitive::new(1.0, 0.0, 1.0),
        Primitive::new(0.125, 0.0, 0.1),
        scene.physics.gamma,
    )?;
    let star = sod.star().ok_or("Sod has a star region")?;
    let exact = |x: f64| sod.sample((x - 0.5) / t_end);

    // The tube is [0, 1]; the box [0, 2) holds its mirror image.
    let (mut e, mut vol) = (0.0, 0.0);
    for i in (0..x.len()).filter(|&i| (0.0..=1.0).contains(&x[i])) {
        let dv = m[i] / rho[i];
        e += (rho[i] - exact(x[i]).rho).abs() * dv;
        vol += dv;
    }
    let l1 = e / vol;
    let reported = sim
        .compare()
        .into_iter()
        .find(|c| c.quantity == "rho")
        .map(|c| c.l1)
        .ok_or("no rho comparison")?;
    println!("L1(rho) from the columns = {l1:.4e}, from compare() = {reported:.4e}");
    check(
        (l1 - reported).abs() <= 1e-12 * reported,
        "the columns give the pipeline's own L1",
    )?;
    check(l1 < 0.02, "L1(rho) below 0.02")?;

    let x_contact = 0.5 + star.u * t_end;
    let x_shock = match sod.right_wave() {
        Wave::Shock { speed } => 0.5 + speed * t_end,
        _ => return Err("Sod's right wave is a shock".into()),
    };
    let plateau: Vec<usize> = (0..x.len())
        .filter(|&i| x[i] > x_contact + 0.03 && x[i] < x_shock - 0.03)
        .collect();
    check(!plateau.is_empty(), "particles on the plateau")?;
    let mean = |v: &[f64]| plateau.iter().map(|&i| v[i]).sum::<f64>() / plateau.len() as f64;
    let (rho_err, p_err) = (mean(rho) / star.rho_right - 1.0, mean(p) / star.p - 1.0);
    println!(
        "plateau ({} particles, {x_contact:.3} < x < {x_shock:.3}): rho/rho* - 1 = {rho_err:+.2e}, \
         P/P* - 1 = {p_err:+.2e}",
        plateau.len()
    );
    check(rho_err.abs() < 0.02, "plateau density within 2%")?;
    check(p_err.abs() < 0.02, "plateau pressure within 2%")?;

    let dm = (after.mass - before.mass) / before.mass;
    let de = (after.energy - before.energy) / before.energy;
    println!("mass change {dm:.1e}, energy change {de:.2e}");
    check(dm.abs() < 1e-14, "mass conserved")?;
    check(de.abs() < 1e-3, "energy conserved to 1e-3")?;
    println!("scene_from_rust: all checks passed");
    Ok(())
}
