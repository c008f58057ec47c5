//! Mesh pipelines: the Euler equations (shock tube, Sedov), linear
//! advection and heat diffusion, each a [`Simulation`].

use crate::input::{file_format, read_mesh};
use crate::scene::{BoundaryKind, Initial, Profile, Scene};
use crate::sim::{
    Comparison, Conserved, Geometry, Series, SimError, SimState, Simulation, StateError,
};
use hydrokit_exact::riemann::{solve, Primitive as P1};
use hydrokit_exact::sedov::Sedov;
use hydrokit_mesh::{
    Advection, Boundary, Diffusion, DiffusionMethod, Euler, EulerScheme, EulerState, Field,
    Limiter, Mesh, MeshError, MolIntegrator, Primitive, Reconstruction, RiemannSolver, Scheme,
    SolverProgress, Stepping,
};

fn build_error(e: impl std::fmt::Display) -> SimError {
    SimError::Build(e.to_string())
}

fn state_error(key: &str, e: impl std::fmt::Display) -> StateError {
    StateError::Invalid {
        key: key.to_string(),
        reason: e.to_string(),
    }
}

/// Saves a scalar-field run: time, the field's storage, the solver's
/// progress.
fn save_field(t: f64, u: &Field<1>, progress: SolverProgress) -> SimState {
    let mut s = SimState::default();
    s.put_scalar("t", t);
    s.put_array("field", u.data().to_vec());
    s.put_counter("steps", progress.steps);
    if let Some(r) = progress.reference {
        s.put_scalar("growth-reference", r);
    }
    s
}

/// The inverse of [`save_field`]: (time, progress), the field overwritten.
fn restore_field(s: &SimState, u: &mut Field<1>) -> Result<(f64, SolverProgress), StateError> {
    let t = s.time("t")?;
    let data = s.array("field", u.data().len())?;
    if let Some(v) = data.iter().find(|v| !v.is_finite()) {
        return Err(state_error("field", format!("non-finite value {v}")));
    }
    u.data_mut().copy_from_slice(data);
    let progress = SolverProgress {
        steps: s.counter("steps")?,
        reference: s.scalars.get("growth-reference").copied(),
        fallback_cells: 0,
    };
    Ok((t, progress))
}

fn limiter(name: Option<&str>) -> Result<Limiter, SimError> {
    match name.unwrap_or("mc") {
        "minmod" => Ok(Limiter::Minmod),
        "mc" => Ok(Limiter::Mc),
        "van-leer" => Ok(Limiter::VanLeer),
        "superbee" => Ok(Limiter::Superbee),
        other => Err(SimError::Build(format!(
            "unknown physics.limiter = {other:?}: expected minmod, mc, van-leer or superbee"
        ))),
    }
}

/// A mesh crate's error as the pipeline's, at `step` (starting at `time`),
/// on a mesh of `n` cells per axis (a cell is named by its flat index,
/// x fastest, as the snapshots order cells).
pub fn mesh_error(step: u64, time: f64, e: MeshError, n: &[usize]) -> SimError {
    let flat = |cell: &[usize]| {
        let mut stride = 1;
        cell.iter().zip(n).fold(0, |acc, (&c, &m)| {
            let v = acc + c * stride;
            stride *= m;
            v
        })
    };
    match e {
        MeshError::Positivity {
            cell,
            quantity,
            value,
            ..
        }
        | MeshError::Unstable {
            cell,
            quantity,
            value,
            ..
        } => SimError::Unstable {
            step,
            time,
            element: "cell",
            index: flat(&cell),
            quantity,
            value,
        },
        other => SimError::Physics {
            step,
            time,
            message: other.to_string(),
        },
    }
}

/// Builds the mesh pipeline of a scene.
pub fn build(scene: &Scene) -> Result<Box<dyn Simulation>, SimError> {
    let ph = &scene.physics;
    match (&scene.initial, scene.dimension) {
        (Initial::ShockTube { .. }, 1) => Ok(Box::new(EulerRun::<1>::new(scene)?)),
        (Initial::Sedov { .. }, 2) => Ok(Box::new(EulerRun::<2>::new(scene)?)),
        (Initial::Sedov { .. }, 3) => Ok(Box::new(EulerRun::<3>::new(scene)?)),
        (Initial::KelvinHelmholtz { .. }, 2) => Ok(Box::new(EulerRun::<2>::new(scene)?)),
        (Initial::File { .. }, 1) => Ok(Box::new(EulerRun::<1>::new(scene)?)),
        (Initial::File { .. }, 2) => Ok(Box::new(EulerRun::<2>::new(scene)?)),
        (Initial::File { .. }, 3) => Ok(Box::new(EulerRun::<3>::new(scene)?)),
        (Initial::Advection { .. }, 1) => Ok(Box::new(AdvectionRun::new(scene)?)),
        (Initial::HeatDiffusion { .. }, 1) => Ok(Box::new(DiffusionRun::new(scene)?)),
        (i, d) => Err(SimError::Build(format!(
            "no mesh pipeline for {:?} in {d}-D (physics: {:?})",
            i, ph.scheme
        ))),
    }
}

/// The Euler scheme a scene's physics names (`physics.scheme`,
/// `physics.riemann`, `physics.limiter`).
pub fn euler_scheme(ph: &crate::scene::Physics) -> Result<EulerScheme, SimError> {
    let riemann = match ph.riemann.as_deref().unwrap_or("hllc") {
        "hllc" => RiemannSolver::Hllc,
        "hlle" => RiemannSolver::Hlle,
        "exact" => RiemannSolver::Exact,
        other => {
            return Err(SimError::Build(format!(
                "unknown physics.riemann = {other:?}: expected hllc, hlle or exact"
            )))
        }
    };
    let lim = limiter(ph.limiter.as_deref())?;
    let scheme = match ph.scheme.as_deref().unwrap_or("van-leer") {
        "van-leer" => EulerScheme {
            riemann,
            reconstruction: Reconstruction::Linear(lim),
            stepping: Stepping::VanLeer,
        },
        "ssp-rk2" | "ssp-rk3" => EulerScheme {
            riemann,
            reconstruction: Reconstruction::Linear(lim),
            stepping: Stepping::Mol(if ph.scheme.as_deref() == Some("ssp-rk2") {
                MolIntegrator::SspRk2
            } else {
                MolIntegrator::SspRk3
            }),
        },
        "godunov" => EulerScheme::godunov(riemann),
        other => {
            return Err(SimError::Build(format!(
                "unknown physics.scheme = {other:?} for the Euler equations: expected van-leer, ssp-rk2, ssp-rk3 or godunov"
            )))
        }
    };
    Ok(scheme)
}

/// The flux passes one step of `scheme` makes.
pub fn flux_passes(scheme: EulerScheme) -> u64 {
    match scheme.stepping {
        Stepping::VanLeer => 2,
        Stepping::Mol(MolIntegrator::Euler) => 1,
        Stepping::Mol(MolIntegrator::SspRk2) => 2,
        Stepping::Mol(MolIntegrator::SspRk3) => 3,
        Stepping::Mol(MolIntegrator::Rk4) => 4,
    }
}

/// Whether a scene's Euler run takes the positivity fallback: the Sedov
/// blast's 10⁸ pressure jump needs it; a shock tube runs without it.
pub fn euler_fallback(initial: &Initial) -> bool {
    matches!(initial, Initial::Sedov { .. })
}

/// The Euler equations on the mesh.
pub struct EulerRun<const D: usize> {
    /// The solver (scheme, γ, fallback).
    pub euler: Euler<D>,
    /// The boundary of each axis.
    pub bc: [Boundary; D],
    /// The conserved state on the mesh.
    pub state: EulerState<D>,
    initial: Initial,
    /// The adiabatic index γ.
    pub gamma: f64,
    /// The Courant number.
    pub cfl: f64,
    /// The simulation time.
    pub t: f64,
    /// Flux passes made so far (the stage counter of the summary).
    pub flux_passes: u64,
}

impl<const D: usize> EulerRun<D> {
    /// The run a scene describes, with its initial state.
    ///
    /// # Errors
    /// [`SimError::Build`] for a scene the Euler pipeline cannot run.
    pub fn new(scene: &Scene) -> Result<Self, SimError> {
        let ph = &scene.physics;
        let scheme = euler_scheme(ph)?;
        let gamma = ph.gamma;
        let (mesh, bc, state) = match scene.initial.clone() {
            Initial::File {
                path,
                format,
                boundary,
                ..
            } => {
                let path = std::path::Path::new(&path);
                let data = file_format(path, format)
                    .and_then(|kind| read_mesh(path, kind, D))
                    .map_err(build_error)?;
                let mut n = [0; D];
                let mut lo = [0.0; D];
                let mut hi = [0.0; D];
                n.copy_from_slice(&data.cells);
                lo.copy_from_slice(&data.lower);
                hi.copy_from_slice(&data.upper);
                let mesh = Mesh::<D>::new(n, lo, hi).map_err(build_error)?;
                let bc = [match boundary.unwrap_or_default() {
                    BoundaryKind::Periodic => Boundary::Periodic,
                    BoundaryKind::Outflow => Boundary::Outflow,
                    BoundaryKind::Reflecting => Boundary::Reflecting,
                }; D];
                let euler = Euler::new(mesh, gamma, scheme, bc).map_err(build_error)?;
                let dx = mesh.dx();
                // Each centre's cell, x fastest (the files' order).
                let cell = |x: [f64; D]| {
                    let mut flat = 0;
                    let mut stride = 1;
                    for a in 0..D {
                        let i = ((x[a] - lo[a]) / dx[a])
                            .floor()
                            .clamp(0.0, (n[a] - 1) as f64);
                        flat += i as usize * stride;
                        stride *= n[a];
                    }
                    flat
                };
                let state = euler
                    .state(|x| {
                        let c = cell(x);
                        let mut v = [0.0; D];
                        v.copy_from_slice(&data.v[c * D..(c + 1) * D]);
                        Primitive {
                            rho: data.rho[c],
                            v,
                            p: data.p[c],
                        }
                    })
                    .map_err(build_error)?;
                (mesh, bc, state)
            }
            Initial::ShockTube {
                left,
                right,
                x0,
                resolution,
            } => {
                let mesh = Mesh::<D>::unit(resolution).map_err(build_error)?;
                let euler =
                    Euler::new(mesh, gamma, scheme, [Boundary::Outflow; D]).map_err(build_error)?;
                let state = euler
                    .state(|x| {
                        let s = if x[0] < x0 { left } else { right };
                        let mut v = [0.0; D];
                        v[0] = s.v;
                        Primitive {
                            rho: s.rho,
                            v,
                            p: s.p,
                        }
                    })
                    .map_err(build_error)?;
                (mesh, [Boundary::Outflow; D], state)
            }
            Initial::Sedov {
                energy,
                rho,
                p_ambient,
                resolution,
                ..
            } => {
                let mesh =
                    Mesh::<D>::new([resolution; D], [-0.5; D], [0.5; D]).map_err(build_error)?;
                let h = mesh.dx()[0];
                let r0 = 3.5 * h;
                let inside = |x: [f64; D]| x.iter().map(|c| c * c).sum::<f64>().sqrt() < r0;
                let count = (0..mesh.cells())
                    .filter(|&k| inside(mesh.centre(mesh.unflatten(k))))
                    .count()
                    .max(1);
                let p_blast = (gamma - 1.0) * energy / (count as f64 * mesh.cell_volume());
                let euler =
                    Euler::new(mesh, gamma, scheme, [Boundary::Outflow; D]).map_err(build_error)?;
                let state = euler
                    .state(|x| Primitive {
                        rho,
                        v: [0.0; D],
                        p: if inside(x) { p_blast } else { p_ambient },
                    })
                    .map_err(build_error)?;
                (mesh, [Boundary::Outflow; D], state)
            }
            Initial::KelvinHelmholtz {
                rho_band,
                rho_outer,
                shear,
                pressure,
                smoothing,
                amplitude,
                resolution,
                ..
            } => {
                // The same set-up as the SPH scene, sampled at cell centres
                // of the periodic unit square.
                let mesh = Mesh::<D>::unit(resolution).map_err(build_error)?;
                let bc = [Boundary::Periodic; D];
                let euler = Euler::new(mesh, gamma, scheme, bc).map_err(build_error)?;
                let (u1, u2) = (0.5 * shear, -0.5 * shear);
                let state = euler
                    .state(|x| {
                        let y = x[1.min(D - 1)];
                        let mut v = [0.0; D];
                        v[0] = crate::ic::kh_profile(y, u1, u2, 0.5 * (u1 - u2), smoothing);
                        if D > 1 {
                            v[1] = amplitude * (4.0 * std::f64::consts::PI * x[0]).sin();
                        }
                        Primitive {
                            rho: crate::ic::kh_profile(
                                y,
                                rho_outer,
                                rho_band,
                                0.5 * (rho_outer - rho_band),
                                smoothing,
                            ),
                            v,
                            p: pressure,
                        }
                    })
                    .map_err(build_error)?;
                (mesh, bc, state)
            }
            other => return Err(SimError::Build(format!("{other:?} is not an Euler scene"))),
        };
        let fallback = euler_fallback(&scene.initial);
        let euler = Euler::new(mesh, gamma, scheme, bc)
            .map_err(build_error)?
            .positivity_fallback(fallback);
        Ok(Self {
            euler,
            bc,
            state,
            initial: scene.initial.clone(),
            gamma,
            cfl: scene.numerics.cfl.unwrap_or(0.8),
            t: 0.0,
            flux_passes: 0,
        })
    }
}

impl<const D: usize> Simulation for EulerRun<D> {
    fn method(&self) -> &'static str {
        "mesh"
    }
    fn dimension(&self) -> usize {
        D
    }
    fn elements(&self) -> usize {
        self.state.mesh().cells()
    }
    fn time(&self) -> f64 {
        self.t
    }
    fn steps(&self) -> u64 {
        self.euler.steps()
    }
    fn dt(&mut self) -> Result<f64, SimError> {
        self.euler
            .dt(&self.state, self.cfl)
            .map_err(|e| mesh_error(self.euler.steps(), self.t, e, &self.state.mesh().n()))
    }
    fn step(&mut self, dt: f64) -> Result<(), SimError> {
        let (step, t, n) = (self.euler.steps(), self.t, self.state.mesh().n());
        self.euler
            .step(&mut self.state, dt)
            .map_err(|e| mesh_error(step, t, e, &n))?;
        self.flux_passes += flux_passes(self.euler.scheme());
        self.t += dt;
        Ok(())
    }
    fn columns(&self) -> Vec<(String, Vec<f64>)> {
        let mesh = *self.state.mesh();
        let w = self.state.primitives();
        let mut cols = Vec::new();
        for (k, name) in ["x", "y", "z"].iter().enumerate().take(D) {
            cols.push((
                name.to_string(),
                (0..mesh.cells())
                    .map(|c| mesh.centre(mesh.unflatten(c))[k])
                    .collect(),
            ));
        }
        cols.push(("rho".into(), w.iter().map(|s| s.rho).collect()));
        for (k, name) in ["vx", "vy", "vz"].iter().enumerate().take(D) {
            cols.push((name.to_string(), w.iter().map(|s| s.v[k]).collect()));
        }
        cols.push(("p".into(), w.iter().map(|s| s.p).collect()));
        cols.push((
            "u".into(),
            w.iter()
                .map(|s| s.p / ((self.gamma - 1.0) * s.rho))
                .collect(),
        ));
        cols
    }
    fn geometry(&self) -> Geometry {
        mesh_geometry(self.state.mesh(), self.bc.map(|b| b == Boundary::Periodic))
    }
    fn conserved(&self) -> Conserved {
        let t = self.state.totals();
        Conserved {
            mass: t.mass,
            momentum: t.momentum.to_vec(),
            energy: t.energy,
        }
    }
    fn dt_limiter(&self) -> (&'static str, usize) {
        // The cell with the largest Σ_d (|v_d| + c)/Δx_d, as Euler::dt.
        let mesh = *self.state.mesh();
        let dx = mesh.dx();
        let mut best = (f64::NEG_INFINITY, 0);
        for (k, w) in self.state.primitives().iter().enumerate() {
            let c = (self.gamma * w.p / w.rho).sqrt();
            let r: f64 = (0..D).map(|d| (w.v[d].abs() + c) / dx[d]).sum();
            if r > best.0 {
                best = (r, k);
            }
        }
        ("cell", best.1)
    }
    fn save_state(&self) -> SimState {
        let mut s = SimState::default();
        s.put_scalar("t", self.t);
        // The interior only: ghosts are refilled before a step reads them,
        // so a checkpoint is the same bytes whatever wrote it (one block or
        // many).
        s.put_array("state", self.state.interior());
        let progress = self.euler.progress();
        s.put_counter("steps", progress.steps);
        s.put_counter("fallback-cells", progress.fallback_cells);
        s.put_counter("flux-passes", self.flux_passes);
        s
    }
    fn restore_state(&mut self, s: &SimState) -> Result<(), StateError> {
        let t = s.time("t")?;
        let data = s.array("state", self.state.mesh().cells() * (D + 2))?;
        self.state
            .set_interior(data)
            .map_err(|e| state_error("state", e))?;
        self.euler.set_progress(SolverProgress {
            steps: s.counter("steps")?,
            reference: None,
            fallback_cells: s.counter("fallback-cells")?,
        });
        self.flux_passes = s.counter("flux-passes")?;
        self.t = t;
        Ok(())
    }
    fn stages(&self) -> Vec<(String, u64)> {
        vec![
            ("flux-pass".into(), self.flux_passes),
            ("update".into(), self.euler.steps()),
            (
                "positivity-fallback cells".into(),
                self.euler.fallback_cells(),
            ),
        ]
    }
    fn compare(&self) -> Vec<Comparison> {
        let mesh = *self.state.mesh();
        let w = self.state.primitives();
        let t = self.t;
        if t <= 0.0 {
            return Vec::new();
        }
        match self.initial {
            Initial::ShockTube {
                left, right, x0, ..
            } if D == 1 => {
                let Ok(sol) = solve(
                    P1::new(left.rho, left.v, left.p),
                    P1::new(right.rho, right.v, right.p),
                    self.gamma,
                ) else {
                    return Vec::new();
                };
                let xs: Vec<f64> = (0..mesh.cells())
                    .map(|c| mesh.centre(mesh.unflatten(c))[0])
                    .collect();
                let fine: Vec<f64> = (0..=1000).map(|k| k as f64 / 1000.0).collect();
                let exact = |x: f64| sol.sample((x - x0) / t);
                let h = mesh.dx()[0];
                type Pick<const D: usize> =
                    (&'static str, fn(&Primitive<D>) -> f64, fn(&P1) -> f64);
                let q: [Pick<D>; 3] = [
                    ("rho", |s| s.rho, |e| e.rho),
                    ("v", |s| s.v[0], |e| e.u),
                    ("p", |s| s.p, |e| e.p),
                ];
                q.iter()
                    .map(|(name, num, ex)| {
                        let y: Vec<f64> = w.iter().map(num).collect();
                        let l1 = xs
                            .iter()
                            .zip(&y)
                            .map(|(&x, v)| (v - ex(&exact(x))).abs())
                            .sum::<f64>()
                            * h;
                        Comparison {
                            quantity: name.to_string(),
                            abscissa: "x".into(),
                            numerical: Series { x: xs.clone(), y },
                            exact: Series {
                                x: fine.clone(),
                                y: fine.iter().map(|&x| ex(&exact(x))).collect(),
                            },
                            l1,
                        }
                    })
                    .collect()
            }
            Initial::Sedov { energy, rho, .. } => {
                let Ok(sedov) = Sedov::new(D, self.gamma, energy, rho) else {
                    return Vec::new();
                };
                let r: Vec<f64> = (0..mesh.cells())
                    .map(|c| {
                        mesh.centre(mesh.unflatten(c))
                            .iter()
                            .map(|x| x * x)
                            .sum::<f64>()
                            .sqrt()
                    })
                    .collect();
                let exact_rho = |r: f64| sedov.profile(r, t).map(|s| s.rho).unwrap_or(rho);
                let (mut e, mut n) = (0.0, 0usize);
                for (ri, s) in r.iter().zip(&w) {
                    if *ri < 0.5 {
                        e += (s.rho - exact_rho(*ri)).abs();
                        n += 1;
                    }
                }
                let fine: Vec<f64> = (1..=1000).map(|k| k as f64 * 0.5 / 1000.0).collect();
                vec![Comparison {
                    quantity: "rho".into(),
                    abscissa: "r".into(),
                    numerical: Series {
                        x: r,
                        y: w.iter().map(|s| s.rho).collect(),
                    },
                    exact: Series {
                        x: fine.clone(),
                        y: fine.iter().map(|&r| exact_rho(r)).collect(),
                    },
                    l1: e / n.max(1) as f64,
                }]
            }
            _ => Vec::new(),
        }
    }
}

/// The exact profile of an advection or diffusion scene at time t, on
/// the periodic unit interval: (value at x, average over [a, b]).
fn profile_value(profile: Profile, width: f64, shift: f64, spread: f64, x: f64) -> f64 {
    match profile {
        Profile::TopHat => {
            let y = (x - shift).rem_euclid(1.0);
            if (0.25..0.5).contains(&y) {
                1.0
            } else {
                0.0
            }
        }
        Profile::Sine => (std::f64::consts::TAU * (x - shift)).sin() * spread,
        Profile::Gaussian => {
            // A sum over periodic images; `spread` is the extra variance
            // 2λt of diffusion (amplitude σ0/σ in 1-D).
            let s2 = width * width + spread;
            let amp = width / s2.sqrt();
            (-3..=3)
                .map(|k| {
                    let d = x - shift - 0.5 + k as f64;
                    amp * (-0.5 * d * d / s2).exp()
                })
                .sum()
        }
    }
}

/// Cell averages by 8-point Gauss–Legendre per cell (exact for the top
/// hat's cell-aligned edges at the resolutions used, 15th order otherwise).
fn averages(n: usize, f: impl Fn(f64) -> f64) -> Vec<f64> {
    const X: [f64; 4] = [
        0.183_434_642_495_65,
        0.525_532_409_916_329,
        0.796_666_477_413_627,
        0.960_289_856_497_536,
    ];
    const W: [f64; 4] = [
        0.362_683_783_378_362,
        0.313_706_645_877_887,
        0.222_381_034_453_374,
        0.101_228_536_290_376,
    ];
    let h = 1.0 / n as f64;
    (0..n)
        .map(|i| {
            let c = (i as f64 + 0.5) * h;
            let mut s = 0.0;
            for k in 0..4 {
                s += W[k] * (f(c - 0.5 * h * X[k]) + f(c + 0.5 * h * X[k]));
            }
            0.5 * s
        })
        .collect()
}

fn mesh_columns(u: &Field<1>) -> Vec<(String, Vec<f64>)> {
    let mesh = *u.mesh();
    let x: Vec<f64> = (0..mesh.cells()).map(|c| mesh.centre([c])[0]).collect();
    let v = u.interior();
    let n = v.len();
    vec![
        ("x".into(), x),
        ("rho".into(), v.clone()),
        ("vx".into(), vec![0.0; n]),
        ("p".into(), vec![0.0; n]),
        ("u".into(), v),
    ]
}

/// A mesh's cells, corners and per-axis periodicity.
fn mesh_geometry<const D: usize>(mesh: &Mesh<D>, periodic: [bool; D]) -> Geometry {
    Geometry::Mesh {
        cells: mesh.n().to_vec(),
        lower: mesh.lo().to_vec(),
        upper: mesh.hi().to_vec(),
        periodic: periodic.to_vec(),
    }
}

/// Linear advection of a profile.
pub struct AdvectionRun {
    adv: Advection<1>,
    u: Field<1>,
    profile: Profile,
    width: f64,
    velocity: f64,
    cfl: f64,
    t: f64,
}

impl AdvectionRun {
    fn new(scene: &Scene) -> Result<Self, SimError> {
        let Initial::Advection {
            profile,
            velocity,
            width,
            resolution,
        } = scene.initial
        else {
            return Err(SimError::Build("not an advection scene".into()));
        };
        let ph = &scene.physics;
        let lim = limiter(ph.limiter.as_deref())?;
        let scheme = match ph.scheme.as_deref().unwrap_or("muscl-hancock") {
            "ftcs" => Scheme::Ftcs,
            "upwind" => Scheme::Upwind,
            "lax-friedrichs" => Scheme::LaxFriedrichs,
            "lax-wendroff" => Scheme::LaxWendroff,
            "muscl-hancock" => Scheme::MusclHancock(lim),
            "muscl" => Scheme::Muscl {
                limiter: lim,
                integrator: MolIntegrator::SspRk2,
            },
            "weno5" => Scheme::weno5(),
            other => {
                return Err(SimError::Build(format!(
                    "unknown physics.scheme = {other:?} for advection: expected ftcs, upwind, lax-friedrichs, lax-wendroff, muscl-hancock, muscl or weno5"
                )))
            }
        };
        let mesh = Mesh::<1>::unit(resolution).map_err(build_error)?;
        let adv =
            Advection::new(mesh, [velocity], scheme, [Boundary::Periodic]).map_err(build_error)?;
        let init = averages(resolution, |x| profile_value(profile, width, 0.0, 1.0, x));
        let u = Field::from_interior(mesh, scheme.ghosts(), &init).map_err(build_error)?;
        let cfl = scene.numerics.cfl.unwrap_or(0.5);
        adv.dt(cfl).map_err(build_error)?;
        Ok(Self {
            adv,
            u,
            profile,
            width,
            velocity,
            cfl,
            t: 0.0,
        })
    }
}

impl Simulation for AdvectionRun {
    fn method(&self) -> &'static str {
        "mesh"
    }
    fn dimension(&self) -> usize {
        1
    }
    fn elements(&self) -> usize {
        self.u.mesh().cells()
    }
    fn time(&self) -> f64 {
        self.t
    }
    fn steps(&self) -> u64 {
        self.adv.steps()
    }
    fn dt(&mut self) -> Result<f64, SimError> {
        self.adv
            .dt(self.cfl)
            .map_err(|e| mesh_error(self.adv.steps(), self.t, e, &self.u.mesh().n()))
    }
    fn step(&mut self, dt: f64) -> Result<(), SimError> {
        let (s, t, n) = (self.adv.steps(), self.t, self.u.mesh().n());
        self.adv
            .step(&mut self.u, dt)
            .map_err(|e| mesh_error(s, t, e, &n))?;
        self.t += dt;
        Ok(())
    }
    fn columns(&self) -> Vec<(String, Vec<f64>)> {
        mesh_columns(&self.u)
    }
    fn geometry(&self) -> Geometry {
        mesh_geometry(self.u.mesh(), [true])
    }
    fn conserved(&self) -> Conserved {
        Conserved {
            mass: self.u.total(),
            momentum: vec![0.0],
            energy: 0.0,
        }
    }
    fn stages(&self) -> Vec<(String, u64)> {
        vec![("advection-step".into(), self.adv.steps())]
    }
    fn dt_limiter(&self) -> (&'static str, usize) {
        // Uniform velocity and cells: every cell limits alike.
        ("cell", 0)
    }
    fn save_state(&self) -> SimState {
        save_field(self.t, &self.u, self.adv.progress())
    }
    fn restore_state(&mut self, s: &SimState) -> Result<(), StateError> {
        let (t, progress) = restore_field(s, &mut self.u)?;
        self.adv
            .set_progress(progress)
            .map_err(|e| state_error("growth-reference", e))?;
        self.t = t;
        Ok(())
    }
    fn compare(&self) -> Vec<Comparison> {
        let n = self.u.mesh().cells();
        let shift = self.velocity * self.t;
        let exact = averages(n, |x| {
            profile_value(self.profile, self.width, shift, 1.0, x)
        });
        let num = self.u.interior();
        let l1 = num
            .iter()
            .zip(&exact)
            .map(|(a, b)| (a - b).abs())
            .sum::<f64>()
            / n as f64;
        let xs: Vec<f64> = (0..n).map(|c| (c as f64 + 0.5) / n as f64).collect();
        let fine: Vec<f64> = (0..=2000).map(|k| k as f64 / 2000.0).collect();
        vec![Comparison {
            quantity: "u".into(),
            abscissa: "x".into(),
            numerical: Series { x: xs, y: num },
            exact: Series {
                x: fine.clone(),
                y: fine
                    .iter()
                    .map(|&x| profile_value(self.profile, self.width, shift, 1.0, x))
                    .collect(),
            },
            l1,
        }]
    }
}

/// Heat diffusion of a profile.
pub struct DiffusionRun {
    diff: Diffusion<1>,
    u: Field<1>,
    profile: Profile,
    width: f64,
    lambda: f64,
    dt: f64,
    t: f64,
}

impl DiffusionRun {
    fn new(scene: &Scene) -> Result<Self, SimError> {
        let Initial::HeatDiffusion {
            profile,
            lambda,
            width,
            resolution,
        } = scene.initial
        else {
            return Err(SimError::Build("not a heat-diffusion scene".into()));
        };
        let method = match scene.physics.scheme.as_deref().unwrap_or("crank-nicolson") {
            "explicit" => DiffusionMethod::Explicit(MolIntegrator::Euler),
            "crank-nicolson" => DiffusionMethod::CrankNicolson,
            "backward-euler" => DiffusionMethod::BackwardEuler,
            other => {
                return Err(SimError::Build(format!(
                    "unknown physics.scheme = {other:?} for diffusion: expected explicit, crank-nicolson or backward-euler"
                )))
            }
        };
        let mesh = Mesh::<1>::unit(resolution).map_err(build_error)?;
        let diff =
            Diffusion::new(mesh, lambda, method, [Boundary::Periodic]).map_err(build_error)?;
        // numerics.cfl is Δt in units of the explicit limit Δx²/(2λ).
        let cfl = scene.numerics.cfl.unwrap_or(0.5);
        if matches!(method, DiffusionMethod::Explicit(_)) && cfl > 1.0 {
            return Err(SimError::Build(format!(
                "numerics.cfl = {cfl} exceeds the explicit diffusion limit 1 (use crank-nicolson or backward-euler)"
            )));
        }
        let dt = cfl * diff.explicit_limit();
        let init = averages(resolution, |x| {
            profile_value(profile, width, 0.0, profile_spread(profile, lambda, 0.0), x)
        });
        let u = Field::from_interior(mesh, 1, &init).map_err(build_error)?;
        Ok(Self {
            diff,
            u,
            profile,
            width,
            lambda,
            dt,
            t: 0.0,
        })
    }
}

/// The diffusion spread parameter of a profile at time t: extra variance
/// 2λt for the Gaussian, the decay factor e^(−λ(2π)²t) for the sine.
fn profile_spread(profile: Profile, lambda: f64, t: f64) -> f64 {
    match profile {
        Profile::Gaussian => 2.0 * lambda * t,
        Profile::Sine => (-lambda * std::f64::consts::TAU.powi(2) * t).exp(),
        Profile::TopHat => 1.0,
    }
}

impl Simulation for DiffusionRun {
    fn method(&self) -> &'static str {
        "mesh"
    }
    fn dimension(&self) -> usize {
        1
    }
    fn elements(&self) -> usize {
        self.u.mesh().cells()
    }
    fn time(&self) -> f64 {
        self.t
    }
    fn steps(&self) -> u64 {
        self.diff.steps()
    }
    fn dt(&mut self) -> Result<f64, SimError> {
        Ok(self.dt)
    }
    fn step(&mut self, dt: f64) -> Result<(), SimError> {
        let (s, t, n) = (self.diff.steps(), self.t, self.u.mesh().n());
        self.diff
            .step(&mut self.u, dt)
            .map_err(|e| mesh_error(s, t, e, &n))?;
        self.t += dt;
        Ok(())
    }
    fn columns(&self) -> Vec<(String, Vec<f64>)> {
        mesh_columns(&self.u)
    }
    fn geometry(&self) -> Geometry {
        mesh_geometry(self.u.mesh(), [true])
    }
    fn conserved(&self) -> Conserved {
        Conserved {
            mass: self.u.total(),
            momentum: vec![0.0],
            energy: 0.0,
        }
    }
    fn stages(&self) -> Vec<(String, u64)> {
        vec![("diffusion-step".into(), self.diff.steps())]
    }
    fn dt_limiter(&self) -> (&'static str, usize) {
        // A fixed step on uniform cells: every cell limits alike.
        ("cell", 0)
    }
    fn save_state(&self) -> SimState {
        save_field(self.t, &self.u, self.diff.progress())
    }
    fn restore_state(&mut self, s: &SimState) -> Result<(), StateError> {
        let (t, progress) = restore_field(s, &mut self.u)?;
        self.diff
            .set_progress(progress)
            .map_err(|e| state_error("growth-reference", e))?;
        self.t = t;
        Ok(())
    }
    fn compare(&self) -> Vec<Comparison> {
        // The top hat has no closed form here (an erf sum): no comparison.
        if self.profile == Profile::TopHat {
            return Vec::new();
        }
        let n = self.u.mesh().cells();
        let spread = profile_spread(self.profile, self.lambda, self.t);
        let f = |x: f64| profile_value(self.profile, self.width, 0.0, spread, x);
        let exact = averages(n, f);
        let num = self.u.interior();
        let l1 = num
            .iter()
            .zip(&exact)
            .map(|(a, b)| (a - b).abs())
            .sum::<f64>()
            / n as f64;
        let xs: Vec<f64> = (0..n).map(|c| (c as f64 + 0.5) / n as f64).collect();
        let fine: Vec<f64> = (0..=2000).map(|k| k as f64 / 2000.0).collect();
        vec![Comparison {
            quantity: "u".into(),
            abscissa: "x".into(),
            numerical: Series { x: xs, y: num },
            exact: Series {
                x: fine.clone(),
                y: fine.iter().map(|&x| f(x)).collect(),
            },
            l1,
        }]
    }
}
