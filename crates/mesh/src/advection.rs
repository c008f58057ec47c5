//! Linear advection u_t + v·∇u = 0 with constant v (seed, "The advection
//! problem"), in conservative form: each scheme is a face flux F, and
//! u_i^(n+1) = u_i^n − Δt Σ_d (F_(i+½) − F_(i−½)) / Δx_d.
//!
//! In 2-D and 3-D every scheme is **unsplit**: the fluxes of all axes are
//! differenced in one update from the same state (no dimensional
//! splitting). The one-step schemes (FTCS, upwind, Lax–Friedrichs,
//! Lax–Wendroff, MUSCL–Hancock) carry their own multi-dimensional
//! time-centring terms (see each variant); the method-of-lines schemes
//! (MUSCL, WENO5) sum the per-axis flux divergences into one rate for a
//! Runge–Kutta integrator of hydrokit-time. The Courant number is
//! C = Δt Σ_d |v_d|/Δx_d, so a diagonal flow at C = 1 moves ½ a cell per
//! axis per step in 2-D; no scheme here uses corner-transport upwinding.

use hydrokit_time::{Euler, Integrator, Rk4, SspRk2, SspRk3, System, TimeError};

use crate::limiter::{weno5, Limiter};
use crate::mesh::{fill_ghosts, Boundary, Field, Mesh};
use crate::stencil::{apply, par_copy, Geom};
use crate::MeshError;

/// The time integrator of a method-of-lines scheme.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum MolIntegrator {
    /// Forward Euler (first order).
    Euler,
    /// SSP-RK2 (Heun; second order, SSP coefficient 1).
    SspRk2,
    /// SSP-RK3 (Shu & Osher 1988; third order, SSP coefficient 1).
    SspRk3,
    /// Classical RK4 (fourth order, not SSP).
    Rk4,
}

impl MolIntegrator {
    /// The integrator's name.
    pub fn name(self) -> &'static str {
        match self {
            MolIntegrator::Euler => "euler",
            MolIntegrator::SspRk2 => "ssp-rk2",
            MolIntegrator::SspRk3 => "ssp-rk3",
            MolIntegrator::Rk4 => "rk4",
        }
    }
}

/// One stage-buffer set per integrator, kept between steps, and the
/// dispatch every method-of-lines solver of this crate shares.
#[derive(Debug, Clone, Default)]
pub(crate) struct Steppers {
    euler: Euler,
    rk2: SspRk2,
    rk3: SspRk3,
    rk4: Rk4,
}

impl Steppers {
    /// One step of `system` with the chosen integrator.
    pub(crate) fn step<S: System>(
        &mut self,
        which: MolIntegrator,
        system: &mut S,
        y: &mut [f64],
        dt: f64,
    ) -> Result<(), TimeError<S::Error>> {
        match which {
            MolIntegrator::Euler => self.euler.step(system, 0.0, y, dt),
            MolIntegrator::SspRk2 => self.rk2.step(system, 0.0, y, dt),
            MolIntegrator::SspRk3 => self.rk3.step(system, 0.0, y, dt),
            MolIntegrator::Rk4 => self.rk4.step(system, 0.0, y, dt),
        }
    }
}

/// A restored growth-check reference must be finite and > 0.
pub(crate) fn check_reference(reference: Option<f64>) -> Result<(), MeshError> {
    match reference {
        Some(r) if !(r.is_finite() && r > 0.0) => Err(MeshError::Parameter {
            name: "growth reference",
            value: r,
            reason: "must be finite and > 0",
        }),
        _ => Ok(()),
    }
}

/// An advection scheme.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Scheme {
    /// Forward time, centred space (the seed's first scheme):
    /// F = v (u_i + u_(i+1))/2 with forward Euler. Unconditionally
    /// unstable — its amplification factor is sqrt(1 + C² sin²θ) > 1 —
    /// and kept on purpose to show it. No CFL is refused for it.
    Ftcs,
    /// First-order upwind (donor cell, the seed's upwind differencing):
    /// F = v u_upwind for either sign of v, with forward Euler. Monotone
    /// for C ≤ 1; its modified equation has the diffusion
    /// D = |v| Δx (1 − C)/2 (the seed's vh/2 at C → 0).
    Upwind,
    /// Lax–Friedrichs: F = v (u_i + u_(i+1))/2 − Δx/(2 D Δt) (u_(i+1) − u_i);
    /// in 1-D u_i^(n+1) = (u_(i−1) + u_(i+1))/2 − C (u_(i+1) − u_(i−1))/2,
    /// in D dimensions the average is over the 2D neighbours. First order.
    LaxFriedrichs,
    /// Lax–Wendroff: F = v (u_i + u_(i+1))/2 − v² Δt/(2Δx) (u_(i+1) − u_i),
    /// the second-order Taylor step u − Δt v·∇u + Δt²/2 (v·∇)² u; in 2-D/3-D
    /// the mixed terms Δt² v_d v_e ∂_d∂_e u are added with the centred
    /// four-point stencil (without them the scheme would be first order).
    /// Second order, oscillates at discontinuities.
    LaxWendroff,
    /// Van Leer's (1979) one-step MUSCL–Hancock: a limited linear
    /// reconstruction, evolved half a step by the Hancock predictor
    /// u − (Δt/2) Σ_e v_e Δ_e/Δx_e, extrapolated to the upwind side of
    /// each face. Second order on smooth data, TVD in 1-D for C ≤ 1.
    MusclHancock(Limiter),
    /// Method of lines with a limited piecewise-linear reconstruction
    /// (face value u_i ± Δ_i/2 on the upwind side).
    Muscl {
        /// The slope limiter.
        limiter: Limiter,
        /// The time integrator.
        integrator: MolIntegrator,
    },
    /// Method of lines with the fifth-order WENO reconstruction of Jiang &
    /// Shu (1996). Use [`Scheme::weno5`] for the standard SSP-RK3 pairing.
    Weno5 {
        /// The time integrator.
        integrator: MolIntegrator,
    },
}

impl Scheme {
    /// WENO5 with SSP-RK3, the standard pairing.
    pub const fn weno5() -> Self {
        Scheme::Weno5 {
            integrator: MolIntegrator::SspRk3,
        }
    }

    /// A name for tables and errors.
    pub fn name(&self) -> &'static str {
        match self {
            Scheme::Ftcs => "ftcs",
            Scheme::Upwind => "upwind",
            Scheme::LaxFriedrichs => "lax-friedrichs",
            Scheme::LaxWendroff => "lax-wendroff",
            Scheme::MusclHancock(l) => match l {
                Limiter::Minmod => "muscl-hancock-minmod",
                Limiter::Mc => "muscl-hancock-mc",
                Limiter::VanLeer => "muscl-hancock-van-leer",
                Limiter::Superbee => "muscl-hancock-superbee",
            },
            Scheme::Muscl { limiter, .. } => match limiter {
                Limiter::Minmod => "muscl-mol-minmod",
                Limiter::Mc => "muscl-mol-mc",
                Limiter::VanLeer => "muscl-mol-van-leer",
                Limiter::Superbee => "muscl-mol-superbee",
            },
            Scheme::Weno5 { .. } => "weno5",
        }
    }

    /// Ghost layers the stencil reaches.
    pub fn ghosts(&self) -> usize {
        match self {
            Scheme::Ftcs | Scheme::Upwind | Scheme::LaxFriedrichs | Scheme::LaxWendroff => 1,
            Scheme::MusclHancock(_) | Scheme::Muscl { .. } => 2,
            Scheme::Weno5 { .. } => 3,
        }
    }

    /// The largest stable Courant number C = Δt Σ_d |v_d|/Δx_d in `dim`
    /// dimensions where linear (von Neumann) theory gives a sharp bound:
    /// 1 for upwind (donor cell) and MUSCL–Hancock; 1 in 1-D and 1/√D in D
    /// dimensions for Lax–Friedrichs (stable for Σ_d C_d² ≤ 1/D, worst for
    /// flow along an axis) and unsplit Lax–Wendroff (worst on the
    /// diagonal); ½ for method-of-lines MUSCL with forward Euler (its TVD
    /// bound). `None` for FTCS (unstable at every C) and for the other
    /// method-of-lines schemes, whose limits depend on the integrator and
    /// are measured by `cargo xtask verify`'s stability sweep.
    pub fn cfl_limit(&self, dim: usize) -> Option<f64> {
        let axis_bound = 1.0 / (dim.max(1) as f64).sqrt();
        match self {
            Scheme::Upwind | Scheme::MusclHancock(_) => Some(1.0),
            Scheme::LaxFriedrichs | Scheme::LaxWendroff => Some(axis_bound),
            Scheme::Muscl {
                integrator: MolIntegrator::Euler,
                ..
            } => Some(0.5),
            _ => None,
        }
    }

    /// The formal order of accuracy on smooth data.
    pub fn order(&self) -> u32 {
        match self {
            Scheme::Ftcs | Scheme::Upwind | Scheme::LaxFriedrichs => 1,
            Scheme::LaxWendroff | Scheme::MusclHancock(_) => 2,
            Scheme::Muscl { integrator, .. } => match integrator {
                MolIntegrator::Euler => 1,
                _ => 2,
            },
            Scheme::Weno5 { integrator } => match integrator {
                MolIntegrator::Euler => 1,
                MolIntegrator::SspRk2 => 2,
                MolIntegrator::SspRk3 => 3,
                MolIntegrator::Rk4 => 4,
            },
        }
    }
}

/// Default growth limit: a step whose result exceeds this many times the
/// largest |u| of the first field stepped is reported as unstable.
pub const DEFAULT_GROWTH_LIMIT: f64 = 1e3;

/// A linear-advection solver on one mesh: scheme, constant velocity,
/// boundaries, and the buffers its steps reuse.
#[derive(Debug, Clone)]
pub struct Advection<const D: usize> {
    mesh: Mesh<D>,
    velocity: [f64; D],
    scheme: Scheme,
    boundaries: [Boundary; D],
    allow_unstable: bool,
    growth_limit: f64,
    reference: Option<f64>,
    steps: u64,
    next: Vec<f64>,
    mol: MolState,
}

#[derive(Debug, Clone, Default)]
struct MolState {
    scratch: Vec<f64>,
    prev: Vec<f64>,
    steppers: Steppers,
}

impl<const D: usize> Advection<D> {
    /// A solver for velocity `v` (finite components) on `mesh`.
    pub fn new(
        mesh: Mesh<D>,
        velocity: [f64; D],
        scheme: Scheme,
        boundaries: [Boundary; D],
    ) -> Result<Self, MeshError> {
        for &v in &velocity {
            if !v.is_finite() {
                return Err(MeshError::Parameter {
                    name: "velocity",
                    value: v,
                    reason: "must be finite",
                });
            }
        }
        Ok(Self {
            mesh,
            velocity,
            scheme,
            boundaries,
            allow_unstable: false,
            growth_limit: DEFAULT_GROWTH_LIMIT,
            reference: None,
            steps: 0,
            next: Vec::new(),
            mol: MolState::default(),
        })
    }

    /// Allows Courant numbers above the scheme's stability limit (for
    /// stability stress tests). Off by default: such a CFL is refused.
    pub fn allow_unstable(mut self, allow: bool) -> Self {
        self.allow_unstable = allow;
        self
    }

    /// Sets the growth limit (> 1): a step producing |u| above this many
    /// times the reference max|u| is stopped as unstable. `f64::INFINITY`
    /// keeps only the non-finite check.
    pub fn growth_limit(mut self, limit: f64) -> Result<Self, MeshError> {
        if !(limit > 1.0) {
            return Err(MeshError::Parameter {
                name: "growth_limit",
                value: limit,
                reason: "must be > 1",
            });
        }
        self.growth_limit = limit;
        Ok(self)
    }

    /// Forgets the reference max|u| (taken again from the next field
    /// stepped) and the step counter.
    pub fn reset(&mut self) {
        self.reference = None;
        self.steps = 0;
    }

    /// The scheme.
    pub fn scheme(&self) -> Scheme {
        self.scheme
    }
    /// The velocity.
    pub fn velocity(&self) -> [f64; D] {
        self.velocity
    }
    /// The mesh.
    pub fn mesh(&self) -> &Mesh<D> {
        &self.mesh
    }
    /// Steps taken since construction or [`Advection::reset`].
    pub fn steps(&self) -> u64 {
        self.steps
    }
    /// The step counter and the growth check's reference (checkpoints).
    pub fn progress(&self) -> crate::SolverProgress {
        crate::SolverProgress {
            steps: self.steps,
            reference: self.reference,
            fallback_cells: 0,
        }
    }
    /// Restores [`Advection::progress`] (a restart); a reference must be
    /// finite and > 0.
    pub fn set_progress(&mut self, progress: crate::SolverProgress) -> Result<(), MeshError> {
        check_reference(progress.reference)?;
        self.steps = progress.steps;
        self.reference = progress.reference;
        Ok(())
    }

    /// A field on the solver's mesh with the ghost layers its scheme
    /// needs, from point values f(centre).
    pub fn field(&self, f: impl Fn([f64; D]) -> f64) -> Result<Field<D>, MeshError> {
        Field::from_fn(self.mesh, self.scheme.ghosts(), f)
    }

    /// The Courant number C = Δt Σ_d |v_d|/Δx_d of a timestep.
    pub fn courant(&self, dt: f64) -> f64 {
        dt * self.rate_sum()
    }

    fn rate_sum(&self) -> f64 {
        let dx = self.mesh.dx();
        (0..D).map(|d| self.velocity[d].abs() / dx[d]).sum()
    }

    /// The timestep Δt = C / Σ_d (|v_d|/Δx_d) for Courant number `cfl`
    /// (through hydrokit-time's mesh CFL criterion). A CFL above the
    /// scheme's [`Scheme::cfl_limit`] in `D` dimensions is refused unless
    /// [`Advection::allow_unstable`] was set; zero velocity gives ∞.
    pub fn dt(&self, cfl: f64) -> Result<f64, MeshError> {
        if !(cfl.is_finite() && cfl > 0.0) {
            return Err(MeshError::Parameter {
                name: "cfl",
                value: cfl,
                reason: "must be finite and > 0",
            });
        }
        self.check_cfl(cfl)?;
        // Σ_d |v_d|/Δx_d written as a speed over the unit length.
        hydrokit_time::criteria::mesh_cfl(cfl, 1.0, self.rate_sum()).map_err(|e| {
            MeshError::Parameter {
                name: e.name,
                value: e.value,
                reason: e.reason,
            }
        })
    }

    fn check_cfl(&self, cfl: f64) -> Result<(), MeshError> {
        if let Some(limit) = self.scheme.cfl_limit(D) {
            // A relative slack of 1e-12 lets dt(limit) through.
            if !self.allow_unstable && cfl > limit * (1.0 + 1e-12) {
                return Err(MeshError::UnstableCfl {
                    scheme: self.scheme.name(),
                    cfl,
                    limit,
                });
            }
        }
        Ok(())
    }

    /// Advances `field` by `dt`. On error the field keeps its state from
    /// before the step (the ghost layers may have been refilled).
    pub fn step(&mut self, field: &mut Field<D>, dt: f64) -> Result<(), MeshError> {
        if !(dt.is_finite() && dt > 0.0) {
            return Err(MeshError::Parameter {
                name: "dt",
                value: dt,
                reason: "must be finite and > 0",
            });
        }
        if field.mesh() != &self.mesh {
            return Err(MeshError::MeshMismatch {
                got: format!("{:?}", field.mesh().n()),
                expected: format!("{:?}", self.mesh.n()),
            });
        }
        let needed = self.scheme.ghosts();
        if field.ghosts() < needed {
            return Err(MeshError::TooFewGhosts {
                scheme: self.scheme.name(),
                got: field.ghosts(),
                needed,
            });
        }
        self.check_cfl(self.courant(dt))?;
        let reference = *self
            .reference
            .get_or_insert_with(|| field.max_abs().max(f64::MIN_POSITIVE));
        let limit = self.growth_limit * reference;
        let geom = Geom::of(field);
        let bad = match self.scheme {
            Scheme::Weno5 { integrator } | Scheme::Muscl { integrator, .. } => {
                self.mol_step(field, integrator, dt, limit)?
            }
            _ => {
                field.fill_ghosts(&self.boundaries);
                self.next.resize(field.data().len(), 0.0);
                let bad = one_step(
                    &geom,
                    self.scheme,
                    self.velocity,
                    self.mesh.dx(),
                    dt,
                    field.data(),
                    &mut self.next,
                    limit,
                );
                if bad.is_none() {
                    // Ghosts of `next` are stale; they are refilled before use.
                    std::mem::swap(field.data_mut_vec(), &mut self.next);
                }
                bad.map(|o| (o, self.next[o]))
            }
        };
        if let Some((offset, value)) = bad {
            return Err(MeshError::Unstable {
                step: self.steps,
                cell: field.nearest_cell(offset).to_vec(),
                quantity: "u",
                value,
                limit,
            });
        }
        self.steps += 1;
        Ok(())
    }

    /// Steps `field` from time `t` to `t_end` at Courant number `cfl`, the
    /// last step shortened to land on `t_end`. Returns the steps taken.
    pub fn run(
        &mut self,
        field: &mut Field<D>,
        t: f64,
        t_end: f64,
        cfl: f64,
    ) -> Result<u64, MeshError> {
        let dt = self.dt(cfl)?;
        let mut now = t;
        let mut steps = 0;
        while now < t_end {
            let h = dt.min(t_end - now);
            self.step(field, h)?;
            // Land exactly on t_end rather than leaving a round-off sliver.
            now = if h < dt { t_end } else { now + h };
            steps += 1;
        }
        Ok(steps)
    }

    /// One method-of-lines step; returns the offending cell, if any.
    fn mol_step(
        &mut self,
        field: &mut Field<D>,
        integrator: MolIntegrator,
        dt: f64,
        limit: f64,
    ) -> Result<Option<(usize, f64)>, MeshError> {
        let geom = Geom::of(field);
        // The integrator checks the whole state, ghosts included: give it
        // finite ghosts (the rate refills its own copy at every stage).
        field.fill_ghosts(&self.boundaries);
        let mol = &mut self.mol;
        mol.prev.resize(field.data().len(), 0.0);
        par_copy(&mut mol.prev, field.data());
        mol.scratch.resize(field.data().len(), 0.0);
        let mut rate = MolRate {
            geom,
            scheme: self.scheme,
            velocity: self.velocity,
            dx: self.mesh.dx(),
            boundaries: self.boundaries,
            scratch: &mut mol.scratch,
        };
        let y = field.data_mut();
        let result = mol.steppers.step(integrator, &mut rate, y, dt);
        match result {
            Ok(()) => {}
            Err(TimeError::NonFinite { index, value, .. }) => return Ok(Some((index, value))),
            Err(e) => return Err(MeshError::Time(e.to_string())),
        }
        // The growth check over the interior; on failure restore.
        let bad = first_over(field, limit);
        if bad.is_some() {
            par_copy(field.data_mut(), &mol.prev);
        }
        Ok(bad)
    }
}

/// The first interior offset whose value is non-finite or above `limit`.
fn first_over<const D: usize>(field: &Field<D>, limit: f64) -> Option<(usize, f64)> {
    let n0 = field.mesh().n()[0];
    let data = field.data();
    for row in 0..field.rows() {
        let start = field.row_start(row);
        for (k, &v) in data[start..start + n0].iter().enumerate() {
            if !v.is_finite() || v.abs() > limit {
                return Some((start + k, v));
            }
        }
    }
    None
}

/// The semi-discrete rate −Σ_d ∂_d(v_d u) of a method-of-lines scheme.
struct MolRate<'a, const D: usize> {
    geom: Geom<D>,
    scheme: Scheme,
    velocity: [f64; D],
    dx: [f64; D],
    boundaries: [Boundary; D],
    scratch: &'a mut Vec<f64>,
}

impl<const D: usize> System for MolRate<'_, D> {
    type Error = std::convert::Infallible;
    fn rate(&mut self, _t: f64, y: &[f64], dydt: &mut [f64]) -> Result<(), Self::Error> {
        // The integrator's stage state has stale ghosts: refill a copy.
        par_copy(self.scratch, y);
        let g = &self.geom;
        fill_ghosts(
            self.scratch,
            1,
            &g.n,
            &g.dims,
            &g.strides,
            g.g,
            &self.boundaries,
            false,
            &[[false; 2]; D],
        );
        let coef: [f64; D] = std::array::from_fn(|d| 1.0 / self.dx[d]);
        let v = self.velocity;
        let s = g.strides;
        let none = |_: &[f64], _: usize| 0.0;
        match self.scheme {
            Scheme::Weno5 { .. } => {
                let face = move |u: &[f64], c: usize, d: usize| {
                    let s = s[d];
                    if v[d] >= 0.0 {
                        v[d] * weno5(u[c - 2 * s], u[c - s], u[c], u[c + s], u[c + 2 * s])
                    } else {
                        v[d] * weno5(u[c + 3 * s], u[c + 2 * s], u[c + s], u[c], u[c - s])
                    }
                };
                apply(g, self.scratch, dydt, 0.0, coef, face, none, f64::INFINITY);
            }
            Scheme::Muscl { limiter, .. } => {
                let face = move |u: &[f64], c: usize, d: usize| {
                    let s = s[d];
                    if v[d] >= 0.0 {
                        let slope = limiter.slope(u[c] - u[c - s], u[c + s] - u[c]);
                        v[d] * (u[c] + 0.5 * slope)
                    } else {
                        let w = c + s;
                        let slope = limiter.slope(u[w] - u[w - s], u[w + s] - u[w]);
                        v[d] * (u[w] - 0.5 * slope)
                    }
                };
                apply(g, self.scratch, dydt, 0.0, coef, face, none, f64::INFINITY);
            }
            _ => unreachable!("one-step schemes do not use the method of lines"),
        }
        Ok(())
    }
}

/// One fully discrete step of a one-step scheme from `u` (ghosts filled)
/// into `out`; returns the first offending offset.
#[allow(clippy::too_many_arguments)]
fn one_step<const D: usize>(
    geom: &Geom<D>,
    scheme: Scheme,
    v: [f64; D],
    dx: [f64; D],
    dt: f64,
    u: &[f64],
    out: &mut [f64],
    limit: f64,
) -> Option<usize> {
    let coef: [f64; D] = std::array::from_fn(|d| dt / dx[d]);
    let s = geom.strides;
    let none = |_: &[f64], _: usize| 0.0;
    match scheme {
        Scheme::Ftcs => {
            let face = move |u: &[f64], c: usize, d: usize| 0.5 * v[d] * (u[c] + u[c + s[d]]);
            apply(geom, u, out, 1.0, coef, face, none, limit)
        }
        Scheme::Upwind => {
            let face = move |u: &[f64], c: usize, d: usize| {
                if v[d] >= 0.0 {
                    v[d] * u[c]
                } else {
                    v[d] * u[c + s[d]]
                }
            };
            apply(geom, u, out, 1.0, coef, face, none, limit)
        }
        Scheme::LaxFriedrichs => {
            // Δx_d/(2 D Δt): the average over all 2D neighbours.
            let k: [f64; D] = std::array::from_fn(|d| dx[d] / (2.0 * D as f64 * dt));
            let face = move |u: &[f64], c: usize, d: usize| {
                let (a, b) = (u[c], u[c + s[d]]);
                0.5 * v[d] * (a + b) - k[d] * (b - a)
            };
            apply(geom, u, out, 1.0, coef, face, none, limit)
        }
        Scheme::LaxWendroff => {
            // Written with the signed Courant numbers c_d = v_d Δt/Δx_d so
            // that no v² (which overflows for huge |v|) is formed:
            // F = v (u_i + u_(i+1))/2 − v c_d (u_(i+1) − u_i)/2.
            let c_ax: [f64; D] = std::array::from_fn(|d| v[d] * dt / dx[d]);
            let face = move |u: &[f64], c: usize, d: usize| {
                let (a, b) = (u[c], u[c + s[d]]);
                0.5 * v[d] * (a + b) - 0.5 * v[d] * c_ax[d] * (b - a)
            };
            // Mixed second derivatives: Δt²/2 · 2 v_d v_e ∂_d∂_e u with the
            // centred four-point stencil, = c_d c_e/4 · (stencil).
            let mut m = [[0.0; D]; D];
            for d in 0..D {
                for e in d + 1..D {
                    m[d][e] = 0.25 * c_ax[d] * c_ax[e];
                }
            }
            let cross = move |u: &[f64], c: usize| {
                let mut x = 0.0;
                for d in 0..D {
                    for e in d + 1..D {
                        let (sd, se) = (s[d], s[e]);
                        x += m[d][e]
                            * (u[c + sd + se] - u[c + sd - se] - u[c - sd + se] + u[c - sd - se]);
                    }
                }
                x
            };
            apply(geom, u, out, 1.0, coef, face, cross, limit)
        }
        Scheme::MusclHancock(limiter) => {
            // Signed Courant numbers per axis.
            let c_ax: [f64; D] = std::array::from_fn(|d| v[d] * dt / dx[d]);
            let face = move |u: &[f64], c: usize, d: usize| {
                let (w, side) = if v[d] >= 0.0 {
                    (c, 1.0)
                } else {
                    (c + s[d], -1.0)
                };
                let slope = |e: usize| {
                    let se = s[e];
                    limiter.slope(u[w] - u[w - se], u[w + se] - u[w])
                };
                // Hancock predictor to t + Δt/2, then to the face.
                let mut value = u[w] + side * 0.5 * (1.0 - c_ax[d].abs()) * slope(d);
                for e in 0..D {
                    if e != d {
                        value -= 0.5 * c_ax[e] * slope(e);
                    }
                }
                v[d] * value
            };
            apply(geom, u, out, 1.0, coef, face, none, limit)
        }
        Scheme::Muscl { .. } | Scheme::Weno5 { .. } => {
            unreachable!("method-of-lines schemes step through hydrokit-time")
        }
    }
}
