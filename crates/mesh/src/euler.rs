//! The ideal-gas Euler equations on the mesh, in conservative finite-volume
//! form: U_t + Σ_d ∂_d F_d(U) = 0 with U = (ρ, ρv, E),
//! E = P/(γ−1) + ½ρ|v|² (Toro 2009, eqs. 3.1–3.4).
//!
//! A step is unsplit: the face fluxes of every axis come from one state and
//! are differenced in one update, U_i ← U_i − Δt Σ_d (F_(i+½) − F_(i−½))/Δx_d.
//! Face fluxes come from a Riemann solver ([`RiemannSolver`]: the exact
//! solver of hydrokit-exact, HLLC, HLLE) between face states reconstructed
//! in primitive variables (ρ, v, P) ([`Reconstruction`]: piecewise constant,
//! or piecewise linear with a [`Limiter`]). Time stepping ([`Stepping`]) is
//! van Leer's predictor–corrector (a first-order half step, then the full
//! step with the reconstructed fluxes of the half-step state; Falle 1991,
//! Stone & Gardiner 2009 "VL2") or a Runge–Kutta method of lines through
//! hydrokit-time.
//!
//! Storage is cell-major: the D + 2 conserved values of a cell are
//! contiguous, so a face flux reads its two cells from two short runs.

use hydrokit_exact::riemann::{godunov_flux, Primitive as Prim1};
use hydrokit_time::{System, TimeError};
use rayon::prelude::*;

use crate::advection::{MolIntegrator, Steppers};
use crate::limiter::Limiter;
use crate::mesh::{Boundary, Mesh};
use crate::stencil::Geom;
use crate::MeshError;

/// Largest number of conserved variables (3-D: ρ, ρv_x, ρv_y, ρv_z, E).
const NV_MAX: usize = 5;
type Vars = [f64; NV_MAX];

/// The approximate or exact Riemann solver at cell faces.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum RiemannSolver {
    /// Toro's exact solver (hydrokit-exact), sampled at ξ = 0 (Godunov 1959).
    Exact,
    /// HLLC (Toro, Spruce & Speares 1994; Toro 2009 §10.4) with Einfeldt's
    /// Roe-averaged wave-speed bounds: resolves contacts.
    Hllc,
    /// HLLE (Harten, Lax & van Leer 1983; Einfeldt 1988): two waves,
    /// positively conservative, diffuses contacts.
    Hlle,
}

impl RiemannSolver {
    /// The solver's name.
    pub fn name(self) -> &'static str {
        match self {
            RiemannSolver::Exact => "exact",
            RiemannSolver::Hllc => "hllc",
            RiemannSolver::Hlle => "hlle",
        }
    }
}

/// Reconstruction of face states from cell averages, in primitive variables.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Reconstruction {
    /// Piecewise constant (Godunov's first-order scheme).
    Constant,
    /// Piecewise linear with a slope limiter on each primitive variable
    /// (MUSCL, van Leer 1979); face states stay between neighbouring cell
    /// values, so positive densities and pressures give positive faces.
    Linear(Limiter),
}

/// Time stepping of the Euler solver.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Stepping {
    /// Van Leer's predictor–corrector: U* = U − (Δt/2) L₁(U) with
    /// first-order fluxes, then U ← U − Δt L(U*) with the reconstruction.
    /// Second order with linear reconstruction; two flux passes per step.
    VanLeer,
    /// Method of lines: the reconstructed flux divergence as the rate of a
    /// hydrokit-time integrator.
    Mol(MolIntegrator),
}

/// A complete Euler scheme. [`EulerScheme::default`] is HLLC, linear
/// reconstruction with the MC limiter, van Leer predictor–corrector.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct EulerScheme {
    /// Face Riemann solver.
    pub riemann: RiemannSolver,
    /// Face-state reconstruction.
    pub reconstruction: Reconstruction,
    /// Time stepping.
    pub stepping: Stepping,
}

impl Default for EulerScheme {
    fn default() -> Self {
        Self {
            riemann: RiemannSolver::Hllc,
            reconstruction: Reconstruction::Linear(Limiter::Mc),
            stepping: Stepping::VanLeer,
        }
    }
}

impl EulerScheme {
    /// First-order Godunov: piecewise constant, forward Euler.
    pub fn godunov(riemann: RiemannSolver) -> Self {
        Self {
            riemann,
            reconstruction: Reconstruction::Constant,
            stepping: Stepping::Mol(MolIntegrator::Euler),
        }
    }

    /// Ghost layers the scheme needs (2 with linear reconstruction).
    pub fn ghosts(&self) -> usize {
        match self.reconstruction {
            Reconstruction::Constant => 1,
            Reconstruction::Linear(_) => 2,
        }
    }
}

/// Primitive state of one cell: density, velocity, pressure.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Primitive<const D: usize> {
    /// Density ρ.
    pub rho: f64,
    /// Velocity v.
    pub v: [f64; D],
    /// Pressure P.
    pub p: f64,
}

/// Mass, momentum and total energy summed over the interior (times the
/// cell volume), in a fixed order.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Totals<const D: usize> {
    /// Σ ρ ΔV.
    pub mass: f64,
    /// Σ ρv ΔV.
    pub momentum: [f64; D],
    /// Σ E ΔV.
    pub energy: f64,
}

/// The conserved state on a mesh, with ghost layers; D + 2 values per
/// cell (ρ, ρv, E), cell-major, x fastest.
#[derive(Debug, Clone, PartialEq)]
pub struct EulerState<const D: usize> {
    mesh: Mesh<D>,
    geom: Geom<D>,
    gamma: f64,
    u: Vec<f64>,
}

/// Interior cells along x per parallel task of the scans over the
/// interior ([`Euler::dt`], the search for the first non-physical cell).
const SCAN_SEGMENT: usize = 4096;

/// The parallel tasks of a scan over the interior: every interior row
/// along x, cut into segments of [`SCAN_SEGMENT`] cells.
fn interior_segments<const D: usize>(geom: &Geom<D>) -> usize {
    let rows: usize = geom.n[1..].iter().product();
    rows * geom.n[0].div_ceil(SCAN_SEGMENT)
}

/// The storage offsets (cells, not values) of task `task` of
/// [`interior_segments`], in increasing order.
fn interior_segment<const D: usize>(geom: &Geom<D>, task: usize) -> std::ops::Range<usize> {
    let segments = geom.n[0].div_ceil(SCAN_SEGMENT);
    let (row, seg) = (task / segments, task % segments);
    let mut c = geom.g * geom.strides[0];
    let mut rest = row;
    for d in 1..D {
        c += (rest % geom.n[d] + geom.g) * geom.strides[d];
        rest /= geom.n[d];
    }
    let (lo, hi) = (
        seg * SCAN_SEGMENT,
        ((seg + 1) * SCAN_SEGMENT).min(geom.n[0]),
    );
    c + lo..c + hi
}

const fn nv(d: usize) -> usize {
    d + 2
}

fn check_gamma(gamma: f64) -> Result<f64, MeshError> {
    if gamma.is_finite() && gamma > 1.0 {
        Ok(gamma)
    } else {
        Err(MeshError::Parameter {
            name: "gamma",
            value: gamma,
            reason: "must be finite and > 1",
        })
    }
}

impl<const D: usize> EulerState<D> {
    /// A state from primitive values f(centre) with `ghosts` layers. Every
    /// density and pressure must be finite and > 0, velocities finite.
    pub fn from_primitive(
        mesh: Mesh<D>,
        ghosts: usize,
        gamma: f64,
        f: impl Fn([f64; D]) -> Primitive<D>,
    ) -> Result<Self, MeshError> {
        check_gamma(gamma)?;
        let shape = crate::Field::zeros(mesh, ghosts)?;
        let geom = Geom::of(&shape);
        let total: usize = geom.dims.iter().product();
        let mut state = Self {
            mesh,
            geom,
            gamma,
            u: vec![0.0; total * nv(D)],
        };
        for flat in 0..mesh.cells() {
            let idx = mesh.unflatten(flat);
            let w = f(mesh.centre(idx));
            for (name, value, positive) in [("rho", w.rho, true), ("p", w.p, true)]
                .into_iter()
                .chain(w.v.iter().map(|&v| ("v", v, false)))
            {
                if !value.is_finite() || (positive && value <= 0.0) {
                    return Err(MeshError::InitialState {
                        cell: idx.to_vec(),
                        quantity: name,
                        value,
                    });
                }
            }
            let o = state.offset(idx) * nv(D);
            let mut wv = [0.0; NV_MAX];
            wv[0] = w.rho;
            wv[1..=D].copy_from_slice(&w.v);
            wv[D + 1] = w.p;
            let c = prim_to_cons::<D>(&wv, gamma);
            state.u[o..o + nv(D)].copy_from_slice(&c[..nv(D)]);
        }
        Ok(state)
    }

    /// The mesh.
    pub fn mesh(&self) -> &Mesh<D> {
        &self.mesh
    }
    /// The ratio of specific heats.
    pub fn gamma(&self) -> f64 {
        self.gamma
    }
    /// Ghost layers.
    pub fn ghosts(&self) -> usize {
        self.geom.g
    }

    fn offset(&self, idx: [usize; D]) -> usize {
        (0..D)
            .map(|d| (idx[d] + self.geom.g) * self.geom.strides[d])
            .sum()
    }

    /// The conserved values (ρ, ρv, E) of interior cell `idx`.
    pub fn conserved(&self, idx: [usize; D]) -> Vec<f64> {
        let o = self.offset(idx) * nv(D);
        self.u[o..o + nv(D)].to_vec()
    }

    /// The primitive state of interior cell `idx`.
    pub fn primitive(&self, idx: [usize; D]) -> Primitive<D> {
        let o = self.offset(idx) * nv(D);
        let mut c = [0.0; NV_MAX];
        c[..nv(D)].copy_from_slice(&self.u[o..o + nv(D)]);
        let w = cons_to_prim::<D>(&c, self.gamma);
        Primitive {
            rho: w[0],
            v: std::array::from_fn(|d| w[1 + d]),
            p: w[D + 1],
        }
    }

    /// Primitive states of all interior cells, x fastest.
    pub fn primitives(&self) -> Vec<Primitive<D>> {
        (0..self.mesh.cells())
            .map(|k| self.primitive(self.mesh.unflatten(k)))
            .collect()
    }

    /// The flat conserved storage, ghosts included: D + 2 values per
    /// cell, cell-major, x fastest (for checkpoints).
    pub fn data(&self) -> &[f64] {
        &self.u
    }

    /// Overwrites the flat storage with one of the same length from
    /// [`EulerState::data`] (a restart); every value must be finite.
    pub fn set_data(&mut self, data: &[f64]) -> Result<(), MeshError> {
        if data.len() != self.u.len() {
            return Err(MeshError::Length {
                what: "Euler state storage",
                got: data.len(),
                expected: self.u.len(),
            });
        }
        if let Some(k) = data.iter().position(|v| !v.is_finite()) {
            return Err(MeshError::NonFiniteValue {
                cell: cell_index(&self.geom, k / nv(D)),
                value: data[k],
            });
        }
        self.u.copy_from_slice(data);
        Ok(())
    }

    /// Mass, momentum and energy over the interior.
    pub fn totals(&self) -> Totals<D> {
        let mut s = [0.0; NV_MAX];
        for k in 0..self.mesh.cells() {
            let o = self.offset(self.mesh.unflatten(k)) * nv(D);
            for (acc, v) in s.iter_mut().zip(&self.u[o..o + nv(D)]) {
                *acc += v;
            }
        }
        let dv = self.mesh.cell_volume();
        Totals {
            mass: s[0] * dv,
            momentum: std::array::from_fn(|d| s[1 + d] * dv),
            energy: s[D + 1] * dv,
        }
    }
}

/// Conserved from primitive: (ρ, ρv, P/(γ−1) + ½ρ|v|²).
#[inline(always)]
fn prim_to_cons<const D: usize>(w: &Vars, gamma: f64) -> Vars {
    let mut u = [0.0; NV_MAX];
    let rho = w[0];
    u[0] = rho;
    let mut v2 = 0.0;
    for d in 1..=D {
        u[d] = rho * w[d];
        v2 += w[d] * w[d];
    }
    u[D + 1] = w[D + 1] / (gamma - 1.0) + 0.5 * rho * v2;
    u
}

/// Primitive from conserved: P = (γ−1)(E − ½|ρv|²/ρ).
#[inline(always)]
fn cons_to_prim<const D: usize>(u: &Vars, gamma: f64) -> Vars {
    let mut w = [0.0; NV_MAX];
    let rho = u[0];
    w[0] = rho;
    let mut m2 = 0.0;
    for d in 1..=D {
        w[d] = u[d] / rho;
        m2 += u[d] * u[d];
    }
    w[D + 1] = (gamma - 1.0) * (u[D + 1] - 0.5 * m2 / rho);
    w
}

/// The physical flux F_d(W) along axis `d` (Toro eq. 3.4 rotated).
#[inline(always)]
fn physical_flux<const D: usize>(w: &Vars, u: &Vars, d: usize) -> Vars {
    let vn = w[1 + d];
    let p = w[D + 1];
    let mut f = [0.0; NV_MAX];
    for k in 0..nv(D) {
        f[k] = u[k] * vn;
    }
    f[1 + d] += p;
    f[D + 1] += p * vn;
    f
}

/// Einfeldt's (1988) wave-speed bounds from the Roe averages:
/// S_L = min(u_L − c_L, ũ − c̃), S_R = max(u_R + c_R, ũ + c̃).
#[inline(always)]
fn einfeldt<const D: usize>(
    wl: &Vars,
    ul: &Vars,
    wr: &Vars,
    ur: &Vars,
    d: usize,
    gamma: f64,
) -> (f64, f64) {
    let (rl, rr) = (wl[0], wr[0]);
    let (pl, pr) = (wl[D + 1], wr[D + 1]);
    let cl = (gamma * pl / rl).sqrt();
    let cr = (gamma * pr / rr).sqrt();
    let (sl, sr) = (rl.sqrt(), rr.sqrt());
    let inv = 1.0 / (sl + sr);
    let mut q2 = 0.0;
    for e in 1..=D {
        let ve = (sl * wl[e] + sr * wr[e]) * inv;
        q2 += ve * ve;
    }
    let un = (sl * wl[1 + d] + sr * wr[1 + d]) * inv;
    let hl = (ul[D + 1] + pl) / rl;
    let hr = (ur[D + 1] + pr) / rr;
    let h = (sl * hl + sr * hr) * inv;
    let c = ((gamma - 1.0) * (h - 0.5 * q2)).max(0.0).sqrt();
    ((wl[1 + d] - cl).min(un - c), (wr[1 + d] + cr).max(un + c))
}

/// The face flux between primitive states `wl` | `wr` along axis `d`.
#[inline(always)]
fn riemann_flux<const D: usize>(
    solver: RiemannSolver,
    wl: &Vars,
    wr: &Vars,
    d: usize,
    gamma: f64,
) -> Result<Vars, String> {
    let ul = prim_to_cons::<D>(wl, gamma);
    let ur = prim_to_cons::<D>(wr, gamma);
    match solver {
        RiemannSolver::Hlle => {
            let (s_l, s_r) = einfeldt::<D>(wl, &ul, wr, &ur, d, gamma);
            if s_l >= 0.0 {
                return Ok(physical_flux::<D>(wl, &ul, d));
            }
            if s_r <= 0.0 {
                return Ok(physical_flux::<D>(wr, &ur, d));
            }
            let fl = physical_flux::<D>(wl, &ul, d);
            let fr = physical_flux::<D>(wr, &ur, d);
            let inv = 1.0 / (s_r - s_l);
            let mut f = [0.0; NV_MAX];
            for k in 0..nv(D) {
                f[k] = (s_r * fl[k] - s_l * fr[k] + s_l * s_r * (ur[k] - ul[k])) * inv;
            }
            Ok(f)
        }
        RiemannSolver::Hllc => {
            let (s_l, s_r) = einfeldt::<D>(wl, &ul, wr, &ur, d, gamma);
            if s_l >= 0.0 {
                return Ok(physical_flux::<D>(wl, &ul, d));
            }
            if s_r <= 0.0 {
                return Ok(physical_flux::<D>(wr, &ur, d));
            }
            let (rl, rr) = (wl[0], wr[0]);
            let (vl, vr) = (wl[1 + d], wr[1 + d]);
            let (pl, pr) = (wl[D + 1], wr[D + 1]);
            // Contact speed, Toro eq. 10.37.
            let s_star = (pr - pl + rl * vl * (s_l - vl) - rr * vr * (s_r - vr))
                / (rl * (s_l - vl) - rr * (s_r - vr));
            // Star state of side K, Toro eq. 10.39.
            let star = |w: &Vars, u: &Vars, s: f64| -> Vars {
                let (r, vn, p) = (w[0], w[1 + d], w[D + 1]);
                let rs = r * (s - vn) / (s - s_star);
                let mut us = [0.0; NV_MAX];
                us[0] = rs;
                for e in 1..=D {
                    us[e] = rs * w[e];
                }
                us[1 + d] = rs * s_star;
                us[D + 1] = rs * (u[D + 1] / r + (s_star - vn) * (s_star + p / (r * (s - vn))));
                us
            };
            let (w, u, s) = if s_star >= 0.0 {
                (wl, &ul, s_l)
            } else {
                (wr, &ur, s_r)
            };
            let f = physical_flux::<D>(w, u, d);
            let us = star(w, u, s);
            let mut out = [0.0; NV_MAX];
            for k in 0..nv(D) {
                out[k] = f[k] + s * (us[k] - u[k]);
            }
            Ok(out)
        }
        RiemannSolver::Exact => {
            let l = Prim1::new(wl[0], wl[1 + d], wl[D + 1]);
            let r = Prim1::new(wr[0], wr[1 + d], wr[D + 1]);
            let f1 = godunov_flux(l, r, gamma).map_err(|e| e.to_string())?;
            let mut f = [0.0; NV_MAX];
            f[0] = f1.mass;
            f[1 + d] = f1.momentum;
            f[D + 1] = f1.energy;
            // Transverse velocities are carried by the mass flux from the
            // upwind side of the contact.
            let w = if f1.mass >= 0.0 { wl } else { wr };
            for e in 1..=D {
                if e != 1 + d {
                    f[e] = f1.mass * w[e];
                    f[D + 1] += 0.5 * f1.mass * w[e] * w[e];
                }
            }
            Ok(f)
        }
    }
}

/// An Euler solver: γ, scheme, boundaries, and the buffers steps reuse.
#[derive(Debug, Clone)]
pub struct Euler<const D: usize> {
    mesh: Mesh<D>,
    gamma: f64,
    scheme: EulerScheme,
    boundaries: [Boundary; D],
    fallback: bool,
    steps: u64,
    fallback_cells: u64,
    work: Work,
}

#[derive(Debug, Clone, Default)]
struct Work {
    w: Vec<f64>,
    flux: Vec<Vec<f64>>,
    half: Vec<f64>,
    next: Vec<f64>,
    scratch: Vec<f64>,
    prev: Vec<f64>,
    steppers: Steppers,
}

impl<const D: usize> Euler<D> {
    /// A solver for an ideal gas with ratio of specific heats γ > 1.
    /// Reflecting boundaries mirror the state and flip the normal momentum.
    pub fn new(
        mesh: Mesh<D>,
        gamma: f64,
        scheme: EulerScheme,
        boundaries: [Boundary; D],
    ) -> Result<Self, MeshError> {
        check_gamma(gamma)?;
        Ok(Self {
            mesh,
            gamma,
            scheme,
            boundaries,
            fallback: false,
            steps: 0,
            fallback_cells: 0,
            work: Work::default(),
        })
    }

    /// Switches on the positivity fallback (off by default): a cell whose
    /// update would have ρ ≤ 0 or P ≤ 0 has the fluxes on all its faces
    /// replaced by first-order HLLE fluxes of the step's start state (which
    /// is positivity-preserving under the CFL condition, Einfeldt et al.
    /// 1991), and it and its neighbours are updated again — conservation is
    /// kept. Only for van Leer stepping; a cell that still fails is an
    /// error. Without it a negative density or pressure is an error naming
    /// the cell and the step.
    pub fn positivity_fallback(mut self, on: bool) -> Self {
        self.fallback = on;
        self
    }

    /// A state on the solver's mesh with the ghost layers its scheme needs.
    pub fn state(&self, f: impl Fn([f64; D]) -> Primitive<D>) -> Result<EulerState<D>, MeshError> {
        EulerState::from_primitive(self.mesh, self.scheme.ghosts(), self.gamma, f)
    }

    /// The scheme.
    pub fn scheme(&self) -> EulerScheme {
        self.scheme
    }
    /// Steps taken.
    pub fn steps(&self) -> u64 {
        self.steps
    }
    /// Cells the positivity fallback has repaired so far.
    pub fn fallback_cells(&self) -> u64 {
        self.fallback_cells
    }
    /// The step and fallback counters (checkpoints).
    pub fn progress(&self) -> crate::SolverProgress {
        crate::SolverProgress {
            steps: self.steps,
            reference: None,
            fallback_cells: self.fallback_cells,
        }
    }
    /// Restores the counters of [`Euler::progress`] (a restart).
    pub fn set_progress(&mut self, progress: crate::SolverProgress) {
        self.steps = progress.steps;
        self.fallback_cells = progress.fallback_cells;
    }

    /// The CFL timestep Δt = C / max_i Σ_d (|v_d| + c)/Δx_d
    /// (hydrokit-time's mesh criterion per cell, summed over axes as the
    /// unsplit update needs).
    pub fn dt(&self, state: &EulerState<D>, cfl: f64) -> Result<f64, MeshError> {
        if !(cfl.is_finite() && cfl > 0.0) {
            return Err(MeshError::Parameter {
                name: "cfl",
                value: cfl,
                reason: "must be finite and > 0",
            });
        }
        if state.mesh != self.mesh {
            return Err(MeshError::MeshMismatch {
                got: format!("{:?}", state.mesh.n()),
                expected: format!("{:?}", self.mesh.n()),
            });
        }
        let dx = self.mesh.dx();
        let (gamma, geom, nvar) = (self.gamma, &state.geom, nv(D));
        // Parallel over segments of interior rows: the maxima combine to
        // the same bits in any order (a maximum is exact).
        let rate = (0..interior_segments(geom))
            .into_par_iter()
            .map(|task| {
                let cells = interior_segment(geom, task);
                state.u[cells.start * nvar..cells.end * nvar]
                    .chunks_exact(nvar)
                    .map(|u| {
                        let mut v = [0.0; NV_MAX];
                        v[..nvar].copy_from_slice(u);
                        let w = cons_to_prim::<D>(&v, gamma);
                        let c = (gamma * w[D + 1] / w[0]).sqrt();
                        (0..D).map(|d| (w[1 + d].abs() + c) / dx[d]).sum::<f64>()
                    })
                    .fold(0.0_f64, f64::max)
            })
            .reduce(|| 0.0, f64::max);
        hydrokit_time::criteria::mesh_cfl(cfl, 1.0, rate).map_err(|e| MeshError::Parameter {
            name: e.name,
            value: e.value,
            reason: e.reason,
        })
    }

    /// Advances `state` by `dt`. On error the state is unchanged.
    pub fn step(&mut self, state: &mut EulerState<D>, dt: f64) -> Result<(), MeshError> {
        if !(dt.is_finite() && dt > 0.0) {
            return Err(MeshError::Parameter {
                name: "dt",
                value: dt,
                reason: "must be finite and > 0",
            });
        }
        if state.mesh != self.mesh {
            return Err(MeshError::MeshMismatch {
                got: format!("{:?}", state.mesh.n()),
                expected: format!("{:?}", self.mesh.n()),
            });
        }
        if state.gamma != self.gamma {
            return Err(MeshError::Parameter {
                name: "state gamma",
                value: state.gamma,
                reason: "must equal the solver's gamma",
            });
        }
        if state.geom.g < self.scheme.ghosts() {
            return Err(MeshError::TooFewGhosts {
                scheme: "euler",
                got: state.geom.g,
                needed: self.scheme.ghosts(),
            });
        }
        match self.scheme.stepping {
            Stepping::VanLeer => self.van_leer(state, dt)?,
            Stepping::Mol(integrator) => self.mol(state, integrator, dt)?,
        }
        self.steps += 1;
        Ok(())
    }

    /// Steps from `t` to `t_end` at Courant number `cfl` (Δt recomputed
    /// every step, the last one shortened). Returns the steps taken.
    pub fn run(
        &mut self,
        state: &mut EulerState<D>,
        t: f64,
        t_end: f64,
        cfl: f64,
    ) -> Result<u64, MeshError> {
        let mut now = t;
        let mut steps = 0;
        while now < t_end {
            let dt = self.dt(state, cfl)?;
            let h = dt.min(t_end - now);
            self.step(state, h)?;
            now = if h < dt { t_end } else { now + h };
            steps += 1;
        }
        Ok(steps)
    }

    fn van_leer(&mut self, state: &mut EulerState<D>, dt: f64) -> Result<(), MeshError> {
        let geom = state.geom;
        let gamma = self.gamma;
        let len = state.u.len();
        let work = &mut self.work;
        // Predictor: first-order fluxes, half step.
        fill_ghosts_euler::<D>(&mut state.u, &geom, &self.boundaries);
        fluxes::<D>(
            &geom,
            gamma,
            self.scheme.riemann,
            Reconstruction::Constant,
            &state.u,
            &mut work.w,
            &mut work.flux,
        )
        .map_err(|(o, d, m)| riemann_error(&geom, self.steps, o, d, m))?;
        work.half.resize(len, 0.0);
        let coef: [f64; D] = std::array::from_fn(|d| 0.5 * dt / self.mesh.dx()[d]);
        let bad = update::<D>(&geom, gamma, &state.u, &work.flux, coef, &mut work.half);
        if let Some((o, q, v)) = bad {
            return Err(negative(&geom, self.steps, o, q, v));
        }
        // Corrector: reconstructed fluxes of the half-step state, full step.
        fill_ghosts_euler::<D>(&mut work.half, &geom, &self.boundaries);
        fluxes::<D>(
            &geom,
            gamma,
            self.scheme.riemann,
            self.scheme.reconstruction,
            &work.half,
            &mut work.w,
            &mut work.flux,
        )
        .map_err(|(o, d, m)| riemann_error(&geom, self.steps, o, d, m))?;
        work.next.resize(len, 0.0);
        let coef: [f64; D] = std::array::from_fn(|d| dt / self.mesh.dx()[d]);
        let mut bad = update::<D>(&geom, gamma, &state.u, &work.flux, coef, &mut work.next);
        if bad.is_some() && self.fallback {
            // Primitive state at the start of the step for the
            // first-order fluxes of the repaired faces.
            primitives::<D>(gamma, &state.u, &mut work.w);
            let mut repaired = 0;
            while let Some((o, _, _)) = bad {
                if repaired >= self.mesh.cells() {
                    break;
                }
                repair::<D>(
                    &geom,
                    gamma,
                    &work.w,
                    &state.u,
                    &mut work.flux,
                    coef,
                    &mut work.next,
                    o,
                )
                .map_err(|(o, d, m)| riemann_error(&geom, self.steps, o, d, m))?;
                repaired += 1;
                let again = first_bad::<D>(&geom, gamma, &work.next);
                if again.map(|(a, _, _)| a) == Some(o) {
                    bad = again;
                    break;
                }
                bad = again;
            }
            self.fallback_cells += repaired as u64;
        }
        if let Some((o, q, v)) = bad {
            return Err(negative(&geom, self.steps, o, q, v));
        }
        std::mem::swap(&mut state.u, &mut work.next);
        Ok(())
    }

    fn mol(
        &mut self,
        state: &mut EulerState<D>,
        integrator: MolIntegrator,
        dt: f64,
    ) -> Result<(), MeshError> {
        let geom = state.geom;
        // Finite ghosts for the integrator's whole-state check.
        fill_ghosts_euler::<D>(&mut state.u, &geom, &self.boundaries);
        let work = &mut self.work;
        work.prev.clear();
        work.prev.extend_from_slice(&state.u);
        work.scratch.resize(state.u.len(), 0.0);
        let mut rate = EulerRate::<D> {
            geom,
            gamma: self.gamma,
            scheme: self.scheme,
            boundaries: self.boundaries,
            dx: self.mesh.dx(),
            scratch: &mut work.scratch,
            w: &mut work.w,
            flux: &mut work.flux,
        };
        let result = work.steppers.step(integrator, &mut rate, &mut state.u, dt);
        match result {
            Ok(()) => {}
            Err(TimeError::Rate { error, .. }) => {
                let (o, d, m) = error.0;
                return Err(riemann_error(&geom, self.steps, o, d, m));
            }
            Err(TimeError::NonFinite { index, value, .. }) => {
                return Err(negative(&geom, self.steps, index / nv(D), "state", value));
            }
            Err(e) => return Err(MeshError::Time(e.to_string())),
        }
        if let Some((o, q, v)) = first_bad::<D>(&geom, self.gamma, &state.u) {
            state.u.copy_from_slice(&work.prev);
            return Err(negative(&geom, self.steps, o, q, v));
        }
        Ok(())
    }
}

fn cell_index<const D: usize>(geom: &Geom<D>, mut offset: usize) -> Vec<usize> {
    let mut idx = Vec::with_capacity(D);
    for d in 0..D {
        let k = offset % geom.dims[d];
        offset /= geom.dims[d];
        idx.push(k.saturating_sub(geom.g).min(geom.n[d] - 1));
    }
    idx
}

fn negative<const D: usize>(
    geom: &Geom<D>,
    step: u64,
    cell: usize,
    q: &'static str,
    v: f64,
) -> MeshError {
    MeshError::Positivity {
        step,
        cell: cell_index(geom, cell),
        quantity: q,
        value: v,
    }
}

fn riemann_error<const D: usize>(
    geom: &Geom<D>,
    step: u64,
    cell: usize,
    axis: usize,
    message: String,
) -> MeshError {
    MeshError::Riemann {
        step,
        cell: cell_index(geom, cell),
        axis,
        message,
    }
}

/// Ghost filling for the cell-major conserved state: the shared scalar
/// mechanism with D + 2 values per cell and the normal momentum flipped at
/// reflecting walls.
fn fill_ghosts_euler<const D: usize>(u: &mut [f64], geom: &Geom<D>, boundaries: &[Boundary; D]) {
    crate::mesh::fill_ghosts(
        u,
        nv(D),
        &geom.n,
        &geom.dims,
        &geom.strides,
        geom.g,
        boundaries,
        true,
    );
}

/// Primitive variables of every stored cell (ghosts included).
fn primitives<const D: usize>(gamma: f64, u: &[f64], w: &mut Vec<f64>) {
    let nvar = nv(D);
    w.resize(u.len(), 0.0);
    w.par_chunks_mut(nvar * 1024)
        .zip(u.par_chunks(nvar * 1024))
        .for_each(|(wc, uc)| {
            for (wi, ui) in wc.chunks_exact_mut(nvar).zip(uc.chunks_exact(nvar)) {
                let mut c = [0.0; NV_MAX];
                c[..nvar].copy_from_slice(ui);
                let p = cons_to_prim::<D>(&c, gamma);
                wi.copy_from_slice(&p[..nvar]);
            }
        });
}

/// Cells per parallel task along x in 1-D.
const SEGMENT: usize = 2048;

/// Runs `f(out_run, first_cell)` over runs of cells along x, in parallel:
/// interior lines of the axes other than `ext` and, along `ext`, one extra
/// layer below the interior (the faces below the first interior cell). The
/// results (first failing offset) are reduced to the smallest.
fn par_runs<const D: usize, F>(
    geom: &Geom<D>,
    nvar: usize,
    out: &mut [f64],
    ext: Option<usize>,
    f: F,
) -> Option<usize>
where
    F: Fn(&mut [f64], usize) -> Option<usize> + Sync,
{
    let g = geom.g;
    let below = |d: usize| usize::from(ext == Some(d));
    let x0 = g - below(0);
    let x1 = g + geom.n[0];
    let min_some = |a: Option<usize>, b: Option<usize>| match (a, b) {
        (Some(x), Some(y)) => Some(x.min(y)),
        (x, None) => x,
        (None, y) => y,
    };
    if D == 1 {
        out[x0 * nvar..x1 * nvar]
            .par_chunks_mut(SEGMENT * nvar)
            .enumerate()
            .map(|(k, run)| f(run, x0 + k * SEGMENT))
            .reduce(|| None, min_some)
    } else {
        let s1 = geom.strides[1];
        out.par_chunks_mut(s1 * nvar)
            .enumerate()
            .map(|(l, chunk)| {
                let mut rest = l;
                for d in 1..D {
                    let k = rest % geom.dims[d];
                    rest /= geom.dims[d];
                    if k + below(d) < g || k >= g + geom.n[d] {
                        return None;
                    }
                }
                f(&mut chunk[x0 * nvar..x1 * nvar], l * s1 + x0)
            })
            .reduce(|| None, min_some)
    }
}

/// Face states along axis `d` at the upper face of cell `c`: the left
/// state from c, the right from c + s_d, each reconstructed.
#[inline(always)]
fn face_states<const D: usize>(
    w: &[f64],
    c: usize,
    s: usize,
    reconstruction: Reconstruction,
) -> (Vars, Vars) {
    let nvar = nv(D);
    let mut wl = [0.0; NV_MAX];
    let mut wr = [0.0; NV_MAX];
    let (a, b) = (c * nvar, (c + s) * nvar);
    wl[..nvar].copy_from_slice(&w[a..a + nvar]);
    wr[..nvar].copy_from_slice(&w[b..b + nvar]);
    if let Reconstruction::Linear(limiter) = reconstruction {
        let (am, bp) = ((c - s) * nvar, (c + 2 * s) * nvar);
        for k in 0..nvar {
            let (um, u0, u1, u2) = (w[am + k], w[a + k], w[b + k], w[bp + k]);
            wl[k] = u0 + 0.5 * limiter.slope(u0 - um, u1 - u0);
            wr[k] = u1 - 0.5 * limiter.slope(u1 - u0, u2 - u1);
        }
    }
    (wl, wr)
}

type FluxError = (usize, usize, String);

/// Face fluxes of every axis from conserved `u` (ghosts filled) into
/// `flux[d]`, indexed by the cell below the face.
fn fluxes<const D: usize>(
    geom: &Geom<D>,
    gamma: f64,
    solver: RiemannSolver,
    reconstruction: Reconstruction,
    u: &[f64],
    w: &mut Vec<f64>,
    flux: &mut Vec<Vec<f64>>,
) -> Result<(), FluxError> {
    let nvar = nv(D);
    primitives::<D>(gamma, u, w);
    flux.resize(D, Vec::new());
    let w: &[f64] = w;
    for (d, fd) in flux.iter_mut().enumerate() {
        fd.resize(u.len(), 0.0);
        let s = geom.strides[d];
        let failed = par_runs::<D, _>(geom, nvar, fd, Some(d), |run, first| {
            for (k, out) in run.chunks_exact_mut(nvar).enumerate() {
                let c = first + k;
                let (wl, wr) = face_states::<D>(w, c, s, reconstruction);
                match riemann_flux::<D>(solver, &wl, &wr, d, gamma) {
                    Ok(f) => out.copy_from_slice(&f[..nvar]),
                    Err(_) => return Some(c),
                }
            }
            None
        });
        if let Some(c) = failed {
            let (wl, wr) = face_states::<D>(w, c, s, reconstruction);
            let message = riemann_flux::<D>(solver, &wl, &wr, d, gamma)
                .err()
                .unwrap_or_default();
            return Err((c, d, message));
        }
    }
    Ok(())
}

/// Is the conserved cell state physical? Returns the failing quantity.
#[inline(always)]
fn unphysical<const D: usize>(cell: &[f64], gamma: f64) -> Option<(&'static str, f64)> {
    let mut c = [0.0; NV_MAX];
    c[..nv(D)].copy_from_slice(cell);
    let w = cons_to_prim::<D>(&c, gamma);
    if !(w[0] > 0.0 && w[0].is_finite()) {
        return Some(("density", w[0]));
    }
    if !(w[D + 1] > 0.0 && w[D + 1].is_finite()) {
        return Some(("pressure", w[D + 1]));
    }
    if let Some(k) = (1..=D).find(|&k| !c[k].is_finite()) {
        return Some(("momentum", c[k]));
    }
    None
}

/// out = base − Σ_d coef_d (F_d[c] − F_d[c − s_d]) over the interior;
/// returns the first cell with a non-physical result.
fn update<const D: usize>(
    geom: &Geom<D>,
    gamma: f64,
    base: &[f64],
    flux: &[Vec<f64>],
    coef: [f64; D],
    out: &mut [f64],
) -> Option<(usize, &'static str, f64)> {
    let nvar = nv(D);
    par_runs::<D, _>(geom, nvar, out, None, |run, first| {
        let mut bad = None;
        for (k, o) in run.chunks_exact_mut(nvar).enumerate() {
            let c = first + k;
            for v in 0..nvar {
                let mut div = 0.0;
                for d in 0..D {
                    let s = geom.strides[d];
                    div += coef[d] * (flux[d][c * nvar + v] - flux[d][(c - s) * nvar + v]);
                }
                o[v] = base[c * nvar + v] - div;
            }
            if bad.is_none() && unphysical::<D>(o, gamma).is_some() {
                bad = Some(c);
            }
        }
        bad
    })
    .map(|c| {
        let (q, v) =
            unphysical::<D>(&out[c * nvar..(c + 1) * nvar], gamma).unwrap_or(("state", f64::NAN));
        (c, q, v)
    })
}

/// The first interior cell with a non-physical state (smallest storage
/// offset, which is the first in x-fastest order). Parallel over segments
/// of interior rows; the smallest offset found is the same on any number
/// of threads.
fn first_bad<const D: usize>(
    geom: &Geom<D>,
    gamma: f64,
    u: &[f64],
) -> Option<(usize, &'static str, f64)> {
    let nvar = nv(D);
    (0..interior_segments(geom))
        .into_par_iter()
        .filter_map(|task| {
            interior_segment(geom, task).find_map(|o| {
                unphysical::<D>(&u[o * nvar..(o + 1) * nvar], gamma).map(|(q, v)| (o, q, v))
            })
        })
        .min_by_key(|&(o, _, _)| o)
}

/// The positivity fallback for one cell: first-order HLLE fluxes of the
/// start state `w` on its 2D faces, then the cell and its neighbours
/// updated again from `base`.
#[allow(clippy::too_many_arguments)]
fn repair<const D: usize>(
    geom: &Geom<D>,
    gamma: f64,
    w: &[f64],
    base: &[f64],
    flux: &mut [Vec<f64>],
    coef: [f64; D],
    out: &mut [f64],
    c: usize,
) -> Result<(), FluxError> {
    let nvar = nv(D);
    for d in 0..D {
        let s = geom.strides[d];
        for face in [c - s, c] {
            let (wl, wr) = face_states::<D>(w, face, s, Reconstruction::Constant);
            let f = riemann_flux::<D>(RiemannSolver::Hlle, &wl, &wr, d, gamma)
                .map_err(|m| (face, d, m))?;
            flux[d][face * nvar..(face + 1) * nvar].copy_from_slice(&f[..nvar]);
        }
    }
    let mut cells = vec![c];
    for d in 0..D {
        cells.push(c - geom.strides[d]);
        cells.push(c + geom.strides[d]);
    }
    for cell in cells {
        // Only interior cells are updated; ghosts are refilled next step.
        if !is_interior(geom, cell) {
            continue;
        }
        for v in 0..nvar {
            let mut div = 0.0;
            for d in 0..D {
                let s = geom.strides[d];
                div += coef[d] * (flux[d][cell * nvar + v] - flux[d][(cell - s) * nvar + v]);
            }
            out[cell * nvar + v] = base[cell * nvar + v] - div;
        }
    }
    Ok(())
}

fn is_interior<const D: usize>(geom: &Geom<D>, mut offset: usize) -> bool {
    for d in 0..D {
        let k = offset % geom.dims[d];
        offset /= geom.dims[d];
        if k < geom.g || k >= geom.g + geom.n[d] {
            return false;
        }
    }
    true
}

/// The semi-discrete Euler rate −Σ_d ΔF_d/Δx_d for method-of-lines stepping.
struct EulerRate<'a, const D: usize> {
    geom: Geom<D>,
    gamma: f64,
    scheme: EulerScheme,
    boundaries: [Boundary; D],
    dx: [f64; D],
    scratch: &'a mut Vec<f64>,
    w: &'a mut Vec<f64>,
    flux: &'a mut Vec<Vec<f64>>,
}

impl<const D: usize> System for EulerRate<'_, D> {
    type Error = FluxErrorDisplay;
    fn rate(&mut self, _t: f64, y: &[f64], dydt: &mut [f64]) -> Result<(), Self::Error> {
        self.scratch.copy_from_slice(y);
        fill_ghosts_euler::<D>(self.scratch, &self.geom, &self.boundaries);
        fluxes::<D>(
            &self.geom,
            self.gamma,
            self.scheme.riemann,
            self.scheme.reconstruction,
            self.scratch,
            self.w,
            self.flux,
        )
        .map_err(FluxErrorDisplay)?;
        let coef: [f64; D] = std::array::from_fn(|d| 1.0 / self.dx[d]);
        let nvar = nv(D);
        let flux: &[Vec<f64>] = self.flux;
        let geom = self.geom;
        // The rate may be unphysical as a state; no check here.
        par_runs::<D, _>(&geom, nvar, dydt, None, |run, first| {
            for (k, o) in run.chunks_exact_mut(nvar).enumerate() {
                let c = first + k;
                for v in 0..nvar {
                    let mut div = 0.0;
                    for d in 0..D {
                        let s = geom.strides[d];
                        div += coef[d] * (flux[d][c * nvar + v] - flux[d][(c - s) * nvar + v]);
                    }
                    o[v] = -div;
                }
            }
            None
        });
        Ok(())
    }
}

/// A face-flux failure (cell offset, axis, message) as a displayable error.
#[derive(Debug)]
struct FluxErrorDisplay(FluxError);

impl std::fmt::Display for FluxErrorDisplay {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "face flux at offset {} axis {}: {}",
            self.0 .0, self.0 .1, self.0 .2
        )
    }
}
