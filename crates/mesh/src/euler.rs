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
//! The state is stored cell-major: the D + 2 conserved values of a cell are
//! contiguous (the checkpoint layout). The sweeps work on row-interleaved
//! copies of the primitive variables and fluxes, pencil by pencil
//! (`pencil.rs`), and fuse the positivity check and the CFL rate into the
//! update, so a step makes no separate pass for either.

use hydrokit_exact::riemann::{godunov_flux, Primitive as Prim1};
use hydrokit_time::{System, TimeError};
use std::collections::BTreeSet;

use rayon::prelude::*;

use crate::advection::{MolIntegrator, Steppers};
use crate::halo::{skip_of, Halo};
use crate::limiter::{Limiter, McSlope, MinmodSlope, SuperbeeSlope, VanLeerSlope};
use crate::mesh::{Boundary, Mesh};
use crate::pencil::{
    combine, earliest, face_task, face_task_sides, fill_axis_rows, fill_ghosts_rows, gather,
    primitive_task, run_tasks, scatter, side_values, slab_runs, update_task, ChunkSolver,
    ConstantRecon, Lanes, LinearRecon, Recon, Rows, Settle, Settled, SidesSolver, CH,
};
use crate::simd::{kernel, Isa};
use crate::stencil::Geom;
use crate::MeshError;

/// `$body` with `$R` the [`Recon`] type of the reconstruction `$recon`.
macro_rules! with_recon {
    ($recon:expr, $R:ident => $body:expr) => {
        match $recon {
            Reconstruction::Constant => {
                type $R = ConstantRecon;
                $body
            }
            Reconstruction::Linear(Limiter::Minmod) => {
                type $R = LinearRecon<MinmodSlope>;
                $body
            }
            Reconstruction::Linear(Limiter::Mc) => {
                type $R = LinearRecon<McSlope>;
                $body
            }
            Reconstruction::Linear(Limiter::VanLeer) => {
                type $R = LinearRecon<VanLeerSlope>;
                $body
            }
            Reconstruction::Linear(Limiter::Superbee) => {
                type $R = LinearRecon<SuperbeeSlope>;
                $body
            }
        }
    };
}

/// Largest number of conserved variables (3-D: ρ, ρv_x, ρv_y, ρv_z, E).
pub(crate) const NV_MAX: usize = 5;
/// The variables of one cell or face (the first D + 2 used).
pub(crate) type Vars = [f64; NV_MAX];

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
#[derive(Debug, Clone)]
pub struct EulerState<const D: usize> {
    mesh: Mesh<D>,
    geom: Geom<D>,
    gamma: f64,
    u: Vec<f64>,
    /// Which values `u` holds: a new number whenever they change, so a
    /// solver can reuse what it derived from them (the primitives and the
    /// CFL rate its last step computed) while the number is unchanged.
    stamp: u64,
}

/// Two states are equal when their meshes, γ and values are (the stamps
/// only tell a solver whether its caches still hold).
impl<const D: usize> PartialEq for EulerState<D> {
    fn eq(&self, other: &Self) -> bool {
        self.mesh == other.mesh
            && self.geom == other.geom
            && self.gamma == other.gamma
            && self.u == other.u
    }
}

/// A number no state has held before (see [`EulerState`]'s stamp).
fn fresh_stamp() -> u64 {
    use std::sync::atomic::{AtomicU64, Ordering};
    static NEXT: AtomicU64 = AtomicU64::new(1);
    NEXT.fetch_add(1, Ordering::Relaxed)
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
        Self::from_cells(mesh, ghosts, gamma, |idx| f(mesh.centre(idx)))
    }

    /// A state from primitive values f(cell index) with `ghosts` layers
    /// (a block of a larger mesh takes its values from the whole mesh's
    /// cells, so they are the same bits as there). Every density and
    /// pressure must be finite and > 0, velocities finite.
    pub fn from_cells(
        mesh: Mesh<D>,
        ghosts: usize,
        gamma: f64,
        f: impl Fn([usize; D]) -> Primitive<D>,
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
            stamp: fresh_stamp(),
        };
        for flat in 0..mesh.cells() {
            let idx = mesh.unflatten(flat);
            let w = f(idx);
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
            wv[1..D + 1].copy_from_slice(&w.v);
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
        self.stamp = fresh_stamp();
        Ok(())
    }

    /// The conserved values of the interior cells, D + 2 per cell,
    /// x fastest: the state without its ghosts (what checkpoints keep, and
    /// what the blocks of a cut mesh gather).
    pub fn interior(&self) -> Vec<f64> {
        let nvar = nv(D);
        let mut out = Vec::with_capacity(self.mesh.cells() * nvar);
        for task in 0..interior_segments(&self.geom) {
            let cells = interior_segment(&self.geom, task);
            out.extend_from_slice(&self.u[cells.start * nvar..cells.end * nvar]);
        }
        out
    }

    /// Overwrites the interior with values laid out as
    /// [`EulerState::interior`] returns them (a restart); every value must
    /// be finite. Ghosts are filled by the next step.
    pub fn set_interior(&mut self, data: &[f64]) -> Result<(), MeshError> {
        let nvar = nv(D);
        if data.len() != self.mesh.cells() * nvar {
            return Err(MeshError::Length {
                what: "Euler state interior",
                got: data.len(),
                expected: self.mesh.cells() * nvar,
            });
        }
        if let Some(k) = data.iter().position(|v| !v.is_finite()) {
            return Err(MeshError::NonFiniteValue {
                cell: self.mesh.unflatten(k / nvar).to_vec(),
                value: data[k],
            });
        }
        let mut at = 0;
        for task in 0..interior_segments(&self.geom) {
            let cells = interior_segment(&self.geom, task);
            let len = (cells.end - cells.start) * nvar;
            self.u[cells.start * nvar..cells.end * nvar].copy_from_slice(&data[at..at + len]);
            at += len;
        }
        self.stamp = fresh_stamp();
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

// Loops over velocity components run over `1..D + 1`, not `1..=D`: an
// inclusive range carries an exhaustion flag that stops LLVM from unrolling
// it inside the flux loops, and they then do not vectorise.

/// Conserved from primitive: (ρ, ρv, P/(γ−1) + ½ρ|v|²).
#[inline(always)]
pub(crate) fn prim_to_cons<const D: usize>(w: &Vars, gamma: f64) -> Vars {
    let mut u = [0.0; NV_MAX];
    let rho = w[0];
    u[0] = rho;
    let mut v2 = 0.0;
    for d in 1..D + 1 {
        u[d] = rho * w[d];
        v2 += w[d] * w[d];
    }
    u[D + 1] = w[D + 1] / (gamma - 1.0) + 0.5 * rho * v2;
    u
}

/// Primitive from conserved: P = (γ−1)(E − ½|ρv|²/ρ).
#[inline(always)]
pub(crate) fn cons_to_prim<const D: usize>(u: &Vars, gamma: f64) -> Vars {
    let mut w = [0.0; NV_MAX];
    let rho = u[0];
    w[0] = rho;
    let mut m2 = 0.0;
    for d in 1..D + 1 {
        w[d] = u[d] / rho;
        m2 += u[d] * u[d];
    }
    w[D + 1] = (gamma - 1.0) * (u[D + 1] - 0.5 * m2 / rho);
    w
}

/// The signal rate Σ_d (|v_d| + c)/Δx_d of a primitive state, c = √(γP/ρ):
/// the inverse of the cell's CFL timestep for the unsplit update
/// (hydrokit-time's mesh criterion summed over axes).
#[inline(always)]
pub(crate) fn signal_rate<const D: usize>(w: &Vars, gamma: f64, dx: &[f64; D]) -> f64 {
    let c = (gamma * w[D + 1] / w[0]).sqrt();
    (0..D).map(|d| (w[1 + d].abs() + c) / dx[d]).sum::<f64>()
}

/// `a` if `c`, else `b`, as a select of bits: the compiler keeps it a
/// compare and bitwise operations (or a blend) and does not turn it back
/// into a branch, so the flux loops vectorise.
#[inline(always)]
fn pick(c: bool, a: f64, b: f64) -> f64 {
    let mask = (c as u64).wrapping_neg();
    f64::from_bits((a.to_bits() & mask) | (b.to_bits() & !mask))
}

/// [`pick`] for every variable.
#[inline(always)]
fn pick_vars(c: bool, a: &Vars, b: &Vars) -> Vars {
    std::array::from_fn(|k| pick(c, a[k], b[k]))
}

/// The physical flux F_A(W) along axis `A` (Toro eq. 3.4 rotated).
#[inline(always)]
fn physical_flux<const D: usize, const A: usize>(w: &Vars, u: &Vars) -> Vars {
    let vn = w[1 + A];
    let p = w[D + 1];
    let mut f = [0.0; NV_MAX];
    for k in 0..nv(D) {
        f[k] = u[k] * vn;
    }
    f[1 + A] += p;
    f[D + 1] += p * vn;
    f
}

/// What the HLL-family solvers need of one side of a face besides its
/// primitives W: the conserved state U = (ρ, ρv, E) from W, the sound speed
/// c = √(γP/ρ), √ρ (for the Roe averages) and the enthalpy h = (E + P)/ρ.
/// With piecewise-constant face states these are a cell's own, computed
/// once per cell ([`side_aux`]) and shared by its 2D faces.
#[derive(Clone, Copy)]
struct Side {
    u: Vars,
    c: f64,
    sqrt_rho: f64,
    h: f64,
}

/// The per-cell values a [`Side`] adds to the primitives and momenta: E,
/// c, √ρ, h, in that order (the layout of the predictor's auxiliary lanes).
pub(crate) const AUX: usize = 4;

/// E, c, √ρ and h of a primitive state (see [`Side`]).
#[inline(always)]
pub(crate) fn side_aux<const D: usize>(w: &Vars, gamma: f64) -> [f64; AUX] {
    let e = prim_to_cons::<D>(w, gamma)[D + 1];
    let (rho, p) = (w[0], w[D + 1]);
    [e, (gamma * p / rho).sqrt(), rho.sqrt(), (e + p) / rho]
}

/// The [`Side`] of primitive state `w` given its [`side_aux`] values.
#[inline(always)]
fn side_from<const D: usize>(w: &Vars, aux: &[f64; AUX]) -> Side {
    let mut u = [0.0; NV_MAX];
    u[0] = w[0];
    for d in 1..D + 1 {
        u[d] = w[0] * w[d];
    }
    u[D + 1] = aux[0];
    Side {
        u,
        c: aux[1],
        sqrt_rho: aux[2],
        h: aux[3],
    }
}

/// The [`Side`] of primitive state `w`.
#[inline(always)]
fn side<const D: usize>(w: &Vars, gamma: f64) -> Side {
    side_from::<D>(w, &side_aux::<D>(w, gamma))
}

/// Einfeldt's (1988) wave-speed bounds from the Roe averages:
/// S_L = min(u_L − c_L, ũ − c̃), S_R = max(u_R + c_R, ũ + c̃).
#[inline(always)]
fn einfeldt<const D: usize, const A: usize>(
    wl: &Vars,
    l: &Side,
    wr: &Vars,
    r: &Side,
    gamma: f64,
) -> (f64, f64) {
    let (sl, sr) = (l.sqrt_rho, r.sqrt_rho);
    let inv = 1.0 / (sl + sr);
    let mut q2 = 0.0;
    for e in 1..D + 1 {
        let ve = (sl * wl[e] + sr * wr[e]) * inv;
        q2 += ve * ve;
    }
    let un = (sl * wl[1 + A] + sr * wr[1 + A]) * inv;
    let h = (sl * l.h + sr * r.h) * inv;
    let c = ((gamma - 1.0) * (h - 0.5 * q2)).max(0.0).sqrt();
    ((wl[1 + A] - l.c).min(un - c), (wr[1 + A] + r.c).max(un + c))
}

/// The HLLE flux (Harten, Lax & van Leer 1983; Einfeldt 1988) along axis
/// `A`: F_L if S_L ≥ 0, F_R if S_R ≤ 0, else
/// (S_R F_L − S_L F_R + S_L S_R (U_R − U_L))/(S_R − S_L) (Toro eq. 10.21).
/// Every case is computed and one selected, without branches.
#[inline(always)]
fn hlle_sides<const D: usize, const A: usize>(
    wl: &Vars,
    l: &Side,
    wr: &Vars,
    r: &Side,
    gamma: f64,
) -> Vars {
    let (ul, ur) = (&l.u, &r.u);
    let (s_l, s_r) = einfeldt::<D, A>(wl, l, wr, r, gamma);
    let fl = physical_flux::<D, A>(wl, ul);
    let fr = physical_flux::<D, A>(wr, ur);
    let inv = 1.0 / (s_r - s_l);
    let mut f = [0.0; NV_MAX];
    for k in 0..nv(D) {
        let hll = (s_r * fl[k] - s_l * fr[k] + s_l * s_r * (ur[k] - ul[k])) * inv;
        f[k] = pick(s_l >= 0.0, fl[k], pick(s_r <= 0.0, fr[k], hll));
    }
    f
}

/// The HLLC flux (Toro, Spruce & Speares 1994; Toro 2009 §10.4) along axis
/// `A` with Einfeldt's bounds: F_L if S_L ≥ 0, F_R if S_R ≤ 0, else the
/// star flux F_K + S_K (U*_K − U_K) of the side K of the contact S*. The
/// side is selected first (K = L when S_L ≥ 0, or S_R > 0 and S* ≥ 0),
/// then its flux and star state computed once, without branches.
#[inline(always)]
fn hllc_sides<const D: usize, const A: usize>(
    wl: &Vars,
    l: &Side,
    wr: &Vars,
    r: &Side,
    gamma: f64,
) -> Vars {
    let (ul, ur) = (&l.u, &r.u);
    let (s_l, s_r) = einfeldt::<D, A>(wl, l, wr, r, gamma);
    let (rl, rr) = (wl[0], wr[0]);
    let (vl, vr) = (wl[1 + A], wr[1 + A]);
    let (pl, pr) = (wl[D + 1], wr[D + 1]);
    // Contact speed, Toro eq. 10.37.
    let s_star = (pr - pl + rl * vl * (s_l - vl) - rr * vr * (s_r - vr))
        / (rl * (s_l - vl) - rr * (s_r - vr));
    let left = (s_l >= 0.0) | (!(s_r <= 0.0) & (s_star >= 0.0));
    let w = pick_vars(left, wl, wr);
    let u = pick_vars(left, ul, ur);
    let s = pick(left, s_l, s_r);
    let f = physical_flux::<D, A>(&w, &u);
    // Star state of side K, Toro eq. 10.39.
    let (r, vn, p) = (w[0], w[1 + A], w[D + 1]);
    let rs = r * (s - vn) / (s - s_star);
    let mut us = [0.0; NV_MAX];
    us[0] = rs;
    for e in 1..D + 1 {
        us[e] = rs * w[e];
    }
    us[1 + A] = rs * s_star;
    us[D + 1] = rs * (u[D + 1] / r + (s_star - vn) * (s_star + p / (r * (s - vn))));
    let outside = (s_l >= 0.0) | (s_r <= 0.0);
    let mut out = [0.0; NV_MAX];
    for k in 0..nv(D) {
        out[k] = pick(outside, f[k], f[k] + s * (us[k] - u[k]));
    }
    out
}

/// HLLC (or, with `HLLC` false, HLLE) along axis `A` given both sides.
#[inline(always)]
fn hll_sides<const D: usize, const A: usize, const HLLC: bool>(
    wl: &Vars,
    l: &Side,
    wr: &Vars,
    r: &Side,
    gamma: f64,
) -> Vars {
    if HLLC {
        hllc_sides::<D, A>(wl, l, wr, r, gamma)
    } else {
        hlle_sides::<D, A>(wl, l, wr, r, gamma)
    }
}

/// [`hll_sides`] from the primitive states alone.
#[inline(always)]
fn hll<const D: usize, const A: usize, const HLLC: bool>(wl: &Vars, wr: &Vars, gamma: f64) -> Vars {
    hll_sides::<D, A, HLLC>(wl, &side::<D>(wl, gamma), wr, &side::<D>(wr, gamma), gamma)
}

/// The exact solver's flux along axis `d` (Godunov 1959, hydrokit-exact):
/// normal mass, momentum and energy fluxes, with the transverse velocities
/// carried by the mass flux from the upwind side of the contact.
fn exact_flux<const D: usize>(wl: &Vars, wr: &Vars, d: usize, gamma: f64) -> Result<Vars, String> {
    let l = Prim1::new(wl[0], wl[1 + d], wl[D + 1]);
    let r = Prim1::new(wr[0], wr[1 + d], wr[D + 1]);
    let f1 = godunov_flux(l, r, gamma).map_err(|e| e.to_string())?;
    let mut f = [0.0; NV_MAX];
    f[0] = f1.mass;
    f[1 + d] = f1.momentum;
    f[D + 1] = f1.energy;
    let w = if f1.mass >= 0.0 { wl } else { wr };
    for e in 1..D + 1 {
        if e != 1 + d {
            f[e] = f1.mass * w[e];
            f[D + 1] += 0.5 * f1.mass * w[e] * w[e];
        }
    }
    Ok(f)
}

/// The HLLE flux along axis `d`, one face at a time (the positivity
/// fallback's repairs).
fn hlle_flux<const D: usize>(wl: &Vars, wr: &Vars, d: usize, gamma: f64) -> Vars {
    match d {
        0 => hll::<D, 0, false>(wl, wr, gamma),
        1 => hll::<D, 1, false>(wl, wr, gamma),
        _ => hll::<D, 2, false>(wl, wr, gamma),
    }
}

/// HLLC (or, with `HLLC` false, HLLE) over a chunk of faces along axis `A`:
/// a loop without branches or bounds checks, which the compiler vectorises.
#[inline(always)]
fn hll_chunk<const D: usize, const A: usize, const HLLC: bool>(
    l: &Lanes,
    r: &Lanes,
    n: usize,
    gamma: f64,
    out: &mut Lanes,
) -> Result<(), (usize, String)> {
    for i in 0..n.min(CH) {
        let f = hll::<D, A, HLLC>(&gather::<D>(l, i), &gather::<D>(r, i), gamma);
        scatter::<D>(out, i, &f);
    }
    Ok(())
}

/// [`hll_chunk`] compiled with AVX2 (chosen only where [`Isa::detect`]
/// found it).
fn hll_chunk_avx2<const D: usize, const A: usize, const HLLC: bool>(
    l: &Lanes,
    r: &Lanes,
    n: usize,
    gamma: f64,
    out: &mut Lanes,
) -> Result<(), (usize, String)> {
    crate::simd::avx2(|| hll_chunk::<D, A, HLLC>(l, r, n, gamma, out))
}

/// The exact solver over a chunk of faces along axis `A`, face by face (it
/// iterates, and can fail).
fn exact_chunk<const D: usize, const A: usize>(
    l: &Lanes,
    r: &Lanes,
    n: usize,
    gamma: f64,
    out: &mut Lanes,
) -> Result<(), (usize, String)> {
    for i in 0..n.min(CH) {
        let f = exact_flux::<D>(&gather::<D>(l, i), &gather::<D>(r, i), A, gamma)
            .map_err(|m| (i, m))?;
        scatter::<D>(out, i, &f);
    }
    Ok(())
}

/// An HLL-family solver over a chunk of faces whose states are cells
/// (piecewise constant), with the cells' [`side_aux`] values in `la`, `ra`
/// (E, c, √ρ, h): the predictor's faces, which then compute no square root
/// or division per side.
#[inline(always)]
fn sides_chunk<const D: usize, const A: usize, const HLLC: bool>(
    l: &[&[f64]; NV_MAX],
    la: &[&[f64]; AUX],
    r: &[&[f64]; NV_MAX],
    ra: &[&[f64]; AUX],
    n: usize,
    gamma: f64,
    out: &mut Lanes,
) {
    let n = n.min(CH);
    // Every slice cut to n here, so the loop below needs no bounds checks.
    let (l, r) = (l.map(|x| &x[..n]), r.map(|x| &x[..n]));
    let (la, ra) = (la.map(|x| &x[..n]), ra.map(|x| &x[..n]));
    for i in 0..n {
        let wl: Vars = std::array::from_fn(|k| l[k][i]);
        let wr: Vars = std::array::from_fn(|k| r[k][i]);
        let al: [f64; AUX] = std::array::from_fn(|k| la[k][i]);
        let ar: [f64; AUX] = std::array::from_fn(|k| ra[k][i]);
        let (sl, sr) = (side_from::<D>(&wl, &al), side_from::<D>(&wr, &ar));
        let f = hll_sides::<D, A, HLLC>(&wl, &sl, &wr, &sr, gamma);
        scatter::<D>(out, i, &f);
    }
}

/// [`sides_chunk`] compiled with AVX2 (chosen only where [`Isa::detect`]
/// found it).
fn sides_chunk_avx2<const D: usize, const A: usize, const HLLC: bool>(
    l: &[&[f64]; NV_MAX],
    la: &[&[f64]; AUX],
    r: &[&[f64]; NV_MAX],
    ra: &[&[f64]; AUX],
    n: usize,
    gamma: f64,
    out: &mut Lanes,
) {
    crate::simd::avx2(|| sides_chunk::<D, A, HLLC>(l, la, r, ra, n, gamma, out))
}

/// The side solver of `solver` along axis `d` (None for the exact solver,
/// which takes the general path).
fn sides_solver<const D: usize>(solver: RiemannSolver, d: usize, isa: Isa) -> Option<SidesSolver> {
    if isa.avx2() {
        return Some(match (solver, d) {
            (RiemannSolver::Hllc, 0) => sides_chunk_avx2::<D, 0, true>,
            (RiemannSolver::Hllc, 1) => sides_chunk_avx2::<D, 1, true>,
            (RiemannSolver::Hllc, _) => sides_chunk_avx2::<D, 2, true>,
            (RiemannSolver::Hlle, 0) => sides_chunk_avx2::<D, 0, false>,
            (RiemannSolver::Hlle, 1) => sides_chunk_avx2::<D, 1, false>,
            (RiemannSolver::Hlle, _) => sides_chunk_avx2::<D, 2, false>,
            (RiemannSolver::Exact, _) => return None,
        });
    }
    Some(match (solver, d) {
        (RiemannSolver::Hllc, 0) => sides_chunk::<D, 0, true>,
        (RiemannSolver::Hllc, 1) => sides_chunk::<D, 1, true>,
        (RiemannSolver::Hllc, _) => sides_chunk::<D, 2, true>,
        (RiemannSolver::Hlle, 0) => sides_chunk::<D, 0, false>,
        (RiemannSolver::Hlle, 1) => sides_chunk::<D, 1, false>,
        (RiemannSolver::Hlle, _) => sides_chunk::<D, 2, false>,
        (RiemannSolver::Exact, _) => return None,
    })
}

/// The chunk solver of `solver` along axis `d`, chosen once per pass.
fn chunk_solver<const D: usize>(solver: RiemannSolver, d: usize, isa: Isa) -> ChunkSolver {
    match (solver, d, isa.avx2()) {
        (RiemannSolver::Hllc, 0, true) => hll_chunk_avx2::<D, 0, true>,
        (RiemannSolver::Hllc, 1, true) => hll_chunk_avx2::<D, 1, true>,
        (RiemannSolver::Hllc, _, true) => hll_chunk_avx2::<D, 2, true>,
        (RiemannSolver::Hlle, 0, true) => hll_chunk_avx2::<D, 0, false>,
        (RiemannSolver::Hlle, 1, true) => hll_chunk_avx2::<D, 1, false>,
        (RiemannSolver::Hlle, _, true) => hll_chunk_avx2::<D, 2, false>,
        (RiemannSolver::Hllc, 0, _) => hll_chunk::<D, 0, true>,
        (RiemannSolver::Hllc, 1, _) => hll_chunk::<D, 1, true>,
        (RiemannSolver::Hllc, _, _) => hll_chunk::<D, 2, true>,
        (RiemannSolver::Hlle, 0, _) => hll_chunk::<D, 0, false>,
        (RiemannSolver::Hlle, 1, _) => hll_chunk::<D, 1, false>,
        (RiemannSolver::Hlle, _, _) => hll_chunk::<D, 2, false>,
        (RiemannSolver::Exact, 0, _) => exact_chunk::<D, 0>,
        (RiemannSolver::Exact, 1, _) => exact_chunk::<D, 1>,
        (RiemannSolver::Exact, _, _) => exact_chunk::<D, 2>,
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
    isa: Isa,
    work: Work,
}

/// The buffers steps reuse, and what the last step derived from its result.
#[derive(Debug, Clone, Default)]
struct Work {
    /// Primitives of the step's start state (row-interleaved, ghosts
    /// filled each step).
    w0: Vec<f64>,
    /// Primitives of the half-step state (van Leer) or of a stage (method
    /// of lines).
    wh: Vec<f64>,
    /// Primitives of the new state, from the corrector's update.
    wn: Vec<f64>,
    /// The start state's side values E, c, √ρ, h per cell (row-interleaved)
    /// for the predictor's faces.
    aux: Vec<f64>,
    /// Face fluxes per axis (row-interleaved, by the cell below the face).
    flux: Vec<Vec<f64>>,
    /// The new conserved state.
    next: Vec<f64>,
    /// The start state, restored if a method-of-lines step fails.
    prev: Vec<f64>,
    steppers: Steppers,
    /// The stamp of the state whose interior primitives `w0` holds.
    w0_stamp: Option<u64>,
    /// The stamp of the state the last step ended in, and its largest
    /// signal rate (the CFL timestep's denominator).
    rate: Option<(u64, f64)>,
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
            isa: Isa::detect(true),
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

    /// Allows (the default) or forbids the AVX2 versions of the sweep
    /// kernels, used when the CPU has AVX2. Both versions give the same
    /// results to the bit; forbidding them is for checking that, or for
    /// timing the portable SSE2 kernels.
    pub fn allow_avx2(mut self, allow: bool) -> Self {
        self.isa = Isa::detect(allow);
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
        let rate = match self.work.rate {
            // The rate the last step computed from this very state.
            Some((stamp, rate)) if stamp == state.stamp && state.gamma == self.gamma => rate,
            _ => self.fresh_rate(state),
        };
        hydrokit_time::criteria::mesh_cfl(cfl, 1.0, rate).map_err(|e| MeshError::Parameter {
            name: e.name,
            value: e.value,
            reason: e.reason,
        })
    }

    /// The largest signal rate over the interior of `state`, computed anew.
    /// Parallel over segments of interior rows: the maxima combine to the
    /// same bits in any order (a maximum is exact).
    fn fresh_rate(&self, state: &EulerState<D>) -> f64 {
        let dx = self.mesh.dx();
        let (gamma, geom, nvar) = (self.gamma, &state.geom, nv(D));
        (0..interior_segments(geom))
            .into_par_iter()
            .map(|task| {
                let cells = interior_segment(geom, task);
                state.u[cells.start * nvar..cells.end * nvar]
                    .chunks_exact(nvar)
                    .map(|u| {
                        let mut v = [0.0; NV_MAX];
                        v[..nvar].copy_from_slice(u);
                        signal_rate::<D>(&cons_to_prim::<D>(&v, gamma), gamma, &dx)
                    })
                    .fold(0.0_f64, f64::max)
            })
            .reduce(|| 0.0, f64::max)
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
        self.advance(state, dt, None)
    }

    /// Advances block `state` by `dt` as one block of a mesh cut into
    /// several (see [`Halo`]): the same step as [`Euler::step`], with the
    /// sides that border other blocks exchanged through `halo` before every
    /// sweep. Every block calls it with the same `dt`; each ends with the
    /// same steps taken, and a failure anywhere leaves every block's state
    /// unchanged (the failing block returns its error, naming the cell in
    /// the whole mesh's indices, the others [`MeshError::Remote`]). The
    /// solver's mesh must be the block's (see [`Mesh::block`]).
    pub fn step_in(
        &mut self,
        state: &mut EulerState<D>,
        dt: f64,
        halo: &mut dyn Halo<D>,
    ) -> Result<(), MeshError> {
        self.check_block(halo)?;
        self.advance(state, dt, Some(halo))
    }

    /// The CFL timestep of the whole mesh from one of its blocks: the
    /// smallest of the blocks' [`Euler::dt`] (a global reduction, exact).
    pub fn dt_in(
        &self,
        state: &EulerState<D>,
        cfl: f64,
        halo: &mut dyn Halo<D>,
    ) -> Result<f64, MeshError> {
        self.check_block(halo)?;
        let local = self.dt(state, cfl);
        // Positive finite timesteps order as their bit patterns; 0 stands
        // for a block whose own timestep failed.
        let mine = local.as_ref().map_or(0, |dt| dt.to_bits());
        let least = halo.min(mine)?;
        match local {
            Err(e) => Err(e),
            Ok(_) if least == 0 => Err(MeshError::Remote { step: self.steps }),
            Ok(_) => Ok(f64::from_bits(least)),
        }
    }

    fn check_block(&self, halo: &dyn Halo<D>) -> Result<(), MeshError> {
        let block = halo.block();
        if block.n != self.mesh.n() {
            return Err(MeshError::Halo(format!(
                "the block has {:?} cells, the solver's mesh {:?}",
                block.n,
                self.mesh.n()
            )));
        }
        let g = self.scheme.ghosts();
        if let Some(d) = (0..D).find(|&d| block.neighbour[d] != [false; 2] && block.n[d] < g) {
            return Err(MeshError::Halo(format!(
                "the block has {} cells on axis {d}, fewer than the scheme's {g} ghost layers",
                block.n[d]
            )));
        }
        Ok(())
    }

    fn advance(
        &mut self,
        state: &mut EulerState<D>,
        dt: f64,
        halo: Option<&mut dyn Halo<D>>,
    ) -> Result<(), MeshError> {
        match self.scheme.stepping {
            Stepping::VanLeer => self.van_leer(state, dt, halo)?,
            Stepping::Mol(integrator) => self.mol(state, integrator, dt, halo)?,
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

    fn van_leer(
        &mut self,
        state: &mut EulerState<D>,
        dt: f64,
        mut halo: Option<&mut dyn Halo<D>>,
    ) -> Result<(), MeshError> {
        let geom = state.geom;
        let (gamma, dx, step, isa) = (self.gamma, self.mesh.dx(), self.steps, self.isa);
        let rows = Rows {
            nx: geom.dims[0],
            nvar: nv(D),
        };
        let len = state.u.len();
        // The caller's ghost cells are filled as before (checkpoints store
        // them); the sweeps read the ghosts of the primitive arrays.
        fill_ghosts_euler::<D>(&mut state.u, &geom, &self.boundaries, &skip_of(&halo));
        let work = &mut self.work;
        for buf in [&mut work.w0, &mut work.wh, &mut work.wn, &mut work.next] {
            buf.resize(len, 0.0);
        }
        work.flux.resize(D, Vec::new());
        for f in &mut work.flux {
            f.resize(len, 0.0);
        }
        // The start state's primitives: those the last step's corrector
        // computed, if the state is what that step left.
        if work.w0_stamp != Some(state.stamp) {
            let how = Settle {
                check: false,
                rate: false,
            };
            primitives::<D>(&geom, rows, isa, gamma, &dx, &state.u, &mut work.w0, how);
            work.w0_stamp = Some(state.stamp);
        }
        fill_rows::<D>(
            &mut work.w0,
            &geom,
            rows,
            &self.boundaries,
            reborrow(&mut halo),
        )?;
        let flux_error = |(o, d, m)| riemann_error(&geom, step, o, d, m);
        // A block's failure does not end its step early: the other blocks
        // wait for its exchanges. It finishes them, then all agree.
        // The failure and the stage it came in (0, 1: predictor fluxes and
        // update; 2, 3: corrector), the order a whole-mesh step meets them.
        let mut failed: Option<(u64, MeshError)> = None;
        // Predictor: first-order fluxes, half step, straight to primitives.
        // The face states are cells, so an HLL-family solver takes each
        // cell's E, c, √ρ, h computed once rather than per face.
        let solver = self.scheme.riemann;
        if sides_solver::<D>(solver, 0, isa).is_some() {
            side_values::<D>(&work.w0, rows, isa, gamma, &mut work.aux);
            let sides = (&work.w0[..], &work.aux[..]);
            sides_faces::<D>(&geom, rows, isa, gamma, solver, sides, &mut work.flux);
        } else {
            let recon = Reconstruction::Constant;
            let w0 = &work.w0;
            if let Err(e) = faces::<D>(&geom, rows, isa, gamma, solver, recon, w0, &mut work.flux) {
                failed = Some((0, flux_error(e)));
            }
        }
        if failed.is_none() {
            let coef: [f64; D] = std::array::from_fn(|d| 0.5 * dt / dx[d]);
            let how = Settle {
                check: true,
                rate: false,
            };
            let consts = (gamma, &dx, coef);
            let (flux, wh) = (&work.flux, &mut work.wh);
            let (bad, _) = update::<D>(&geom, rows, isa, consts, &state.u, flux, wh, &mut [], how);
            if let Some((o, q, v)) = bad {
                failed = Some((1, negative(&geom, step, o, q, v)));
            }
        }
        if halo.is_none() {
            if let Some((_, e)) = failed.take() {
                return Err(e);
            }
        }
        // Corrector: reconstructed fluxes of the half-step state, full step,
        // with the check and the CFL rate of the new state.
        fill_rows::<D>(
            &mut work.wh,
            &geom,
            rows,
            &self.boundaries,
            reborrow(&mut halo),
        )?;
        let recon = self.scheme.reconstruction;
        let coef: [f64; D] = std::array::from_fn(|d| dt / dx[d]);
        let (mut bad, mut rate) = (None, 0.0);
        if failed.is_none() {
            let wh = &work.wh;
            if let Err(e) = faces::<D>(&geom, rows, isa, gamma, solver, recon, wh, &mut work.flux) {
                failed = Some((2, flux_error(e)));
            }
        }
        if halo.is_none() {
            if let Some((_, e)) = failed.take() {
                return Err(e);
            }
        }
        if failed.is_none() {
            let how = Settle {
                check: true,
                rate: true,
            };
            let consts = (gamma, &dx, coef);
            let (flux, wn, next) = (&work.flux, &mut work.wn, &mut work.next);
            (bad, rate) = update::<D>(&geom, rows, isa, consts, &state.u, flux, wn, next, how);
        }
        let mut repaired_any = false;
        if let Some(h) = reborrow(&mut halo) {
            if self.fallback {
                let (repaired, still) = repair_halo::<D>(
                    &geom,
                    rows,
                    (gamma, coef),
                    (&work.w0, &state.u),
                    &mut work.flux,
                    &mut work.next,
                    failed.is_some(),
                    h,
                )?;
                self.fallback_cells += repaired;
                repaired_any = repaired > 0;
                bad = still;
            }
        } else if bad.is_some() && self.fallback {
            let (repaired, still) = repair_all::<D>(
                &geom,
                rows,
                (gamma, coef),
                &work.w0,
                &state.u,
                &mut work.flux,
                &mut work.next,
                self.mesh.cells(),
            );
            self.fallback_cells += repaired;
            bad = still;
            repaired_any = bad.is_none();
        }
        if repaired_any && bad.is_none() && failed.is_none() {
            // Repaired cells changed: their primitives and the rate anew.
            let how = Settle {
                check: false,
                rate: true,
            };
            let next = &work.next;
            rate = primitives::<D>(&geom, rows, isa, gamma, &dx, next, &mut work.wn, how).1;
        }
        if let Some((o, q, v)) = bad {
            failed = failed.or(Some((3, negative(&geom, step, o, q, v))));
        }
        agree(halo, failed, step)?;
        std::mem::swap(&mut state.u, &mut work.next);
        state.stamp = fresh_stamp();
        std::mem::swap(&mut work.w0, &mut work.wn);
        work.w0_stamp = Some(state.stamp);
        work.rate = Some((state.stamp, rate));
        Ok(())
    }

    fn mol(
        &mut self,
        state: &mut EulerState<D>,
        integrator: MolIntegrator,
        dt: f64,
        mut halo: Option<&mut dyn Halo<D>>,
    ) -> Result<(), MeshError> {
        let geom = state.geom;
        // Finite ghosts for the integrator's whole-state check.
        fill_ghosts_euler::<D>(&mut state.u, &geom, &self.boundaries, &skip_of(&halo));
        // The values change (or are restored): nothing derived from them
        // before holds.
        state.stamp = fresh_stamp();
        let work = &mut self.work;
        work.prev.clear();
        work.prev.extend_from_slice(&state.u);
        work.wh.resize(state.u.len(), 0.0);
        work.flux.resize(D, Vec::new());
        for f in &mut work.flux {
            f.resize(state.u.len(), 0.0);
        }
        let mut rate = EulerRate::<D> {
            geom,
            rows: Rows {
                nx: geom.dims[0],
                nvar: nv(D),
            },
            isa: self.isa,
            gamma: self.gamma,
            scheme: self.scheme,
            boundaries: self.boundaries,
            dx: self.mesh.dx(),
            w: &mut work.wh,
            flux: &mut work.flux,
            halo: reborrow(&mut halo),
            failed: None,
            stage: 0,
        };
        let result = work.steppers.step(integrator, &mut rate, &mut state.u, dt);
        let step = self.steps;
        // With a halo the stages ran to the end; the first failing one,
        // then the state's own check, as a whole-mesh step meets them.
        let mut failed = match (rate.failed.take(), result) {
            (Some((_, HaloFailure::Halo(e))), _) => return Err(e),
            (Some((stage, HaloFailure::Flux((o, d, m)))), _) => {
                Some((stage, riemann_error(&geom, step, o, d, m)))
            }
            (None, Err(TimeError::Rate { error, .. })) => {
                let (o, d, m) = error.0;
                Some((0, riemann_error(&geom, step, o, d, m)))
            }
            (None, Err(TimeError::NonFinite { index, value, .. })) => Some((
                u64::from(u32::MAX),
                negative(&geom, step, index / nv(D), "state", value),
            )),
            (None, Err(e)) => Some((u64::from(u32::MAX), MeshError::Time(e.to_string()))),
            (None, Ok(())) => None,
        };
        if failed.is_none() {
            if let Some((o, q, v)) = first_bad::<D>(&geom, self.gamma, &state.u) {
                failed = Some((u64::from(u32::MAX) + 1, negative(&geom, step, o, q, v)));
            }
        }
        if let Err(e) = agree(halo, failed, step) {
            state.u.copy_from_slice(&work.prev);
            return Err(e);
        }
        Ok(())
    }
}

/// A shorter borrow of an optional halo (for each sweep of a step).
fn reborrow<'s, const D: usize>(
    h: &'s mut Option<&mut dyn Halo<D>>,
) -> Option<&'s mut dyn Halo<D>> {
    match h {
        Some(h) => Some(&mut **h),
        None => None,
    }
}

/// The end of a step: without a halo the block's own outcome. With one,
/// the blocks agree (one global reduction) on the failure a whole-mesh step
/// would have met first: the earliest stage, then the lowest cell in the
/// whole mesh's order. That block returns its error, naming the cell in the
/// whole mesh's indices; every other block returns [`MeshError::Remote`],
/// so the failure is reported once.
fn agree<const D: usize>(
    halo: Option<&mut dyn Halo<D>>,
    failed: Option<(u64, MeshError)>,
    step: u64,
) -> Result<(), MeshError> {
    let Some(h) = halo else {
        return failed.map_or(Ok(()), |(_, e)| Err(e));
    };
    let block = h.block();
    let cells: u64 = block.whole.iter().map(|&n| n as u64).product();
    let failed = failed.map(|(stage, e)| (stage, globalise(e, block.offset)));
    let mine = failed.as_ref().map_or(u64::MAX, |(stage, e)| {
        let flat = match e {
            MeshError::Positivity { cell, .. } | MeshError::Riemann { cell, .. } => {
                let mut flat = 0u64;
                let mut stride = 1u64;
                for (c, n) in cell.iter().zip(block.whole) {
                    flat += *c as u64 * stride;
                    stride *= n as u64;
                }
                flat
            }
            _ => 0,
        };
        stage * cells + flat
    });
    let first = h.min(mine)?;
    match failed {
        Some((_, e)) if mine == first => Err(e),
        _ if first != u64::MAX => Err(MeshError::Remote { step }),
        _ => Ok(()),
    }
}

/// `e` with its cell index moved from a block's to the whole mesh's.
fn globalise<const D: usize>(e: MeshError, offset: [usize; D]) -> MeshError {
    let shift = |cell: Vec<usize>| cell.iter().zip(offset).map(|(c, o)| c + o).collect();
    match e {
        MeshError::Positivity {
            step,
            cell,
            quantity,
            value,
        } => MeshError::Positivity {
            step,
            cell: shift(cell),
            quantity,
            value,
        },
        MeshError::Riemann {
            step,
            cell,
            axis,
            message,
        } => MeshError::Riemann {
            step,
            cell: shift(cell),
            axis,
            message,
        },
        other => other,
    }
}

/// The ghosts of a row-interleaved array: the boundary conditions, and with
/// a halo the sides that border other blocks exchanged, axis by axis (see
/// `crate::halo`).
fn fill_rows<const D: usize>(
    w: &mut [f64],
    geom: &Geom<D>,
    rows: Rows,
    boundaries: &[Boundary; D],
    halo: Option<&mut dyn Halo<D>>,
) -> Result<(), MeshError> {
    let Some(h) = halo else {
        fill_ghosts_rows::<D>(w, geom, rows, boundaries);
        return Ok(());
    };
    let nb = h.block().neighbour;
    let g = geom.g;
    for d in 0..D {
        fill_axis_rows(w, geom, rows, d, boundaries[d], nb[d]);
        if nb[d] == [false; 2] {
            continue;
        }
        let n = geom.n[d];
        // Own cells next to each side go out; the ghosts beyond come in.
        let (out, into) = ([g..2 * g, n..n + g], [0..g, g + n..2 * g + n]);
        let send: [Vec<f64>; 2] = std::array::from_fn(|side| {
            if !nb[d][side] {
                return Vec::new();
            }
            slab_runs(geom, rows, w.len(), d, out[side].clone())
                .into_iter()
                .flat_map(|(s, l)| w[s..s + l].iter().copied())
                .collect()
        });
        let mut recv = [vec![0.0; send[0].len()], vec![0.0; send[1].len()]];
        let [r0, r1] = &mut recv;
        h.exchange(d, [&send[0], &send[1]], [r0, r1])?;
        for side in 0..2 {
            if !nb[d][side] {
                continue;
            }
            let mut at = 0;
            for (s, l) in slab_runs(geom, rows, w.len(), d, into[side].clone()) {
                w[s..s + l].copy_from_slice(&recv[side][at..at + l]);
                at += l;
            }
        }
    }
    Ok(())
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
/// reflecting walls. Sides that border another block (`skip`) keep their
/// values: the sweeps never read the conserved ghosts there (they read the
/// exchanged ghosts of the primitive arrays).
fn fill_ghosts_euler<const D: usize>(
    u: &mut [f64],
    geom: &Geom<D>,
    boundaries: &[Boundary; D],
    skip: &[[bool; 2]; D],
) {
    crate::mesh::fill_ghosts(
        u,
        nv(D),
        &geom.n,
        &geom.dims,
        &geom.strides,
        geom.g,
        boundaries,
        true,
        skip,
    );
}

type FluxError = (usize, usize, String);

/// An unphysical cell: its storage offset, the quantity and its value.
type BadCell = (usize, &'static str, f64);

/// Primitives of the interior cells of the cell-major `u` into the
/// row-interleaved `w`, with the check and rate of `how`.
#[allow(clippy::too_many_arguments)]
fn primitives<const D: usize>(
    geom: &Geom<D>,
    rows: Rows,
    isa: Isa,
    gamma: f64,
    dx: &[f64; D],
    u: &[f64],
    w: &mut [f64],
    how: Settle,
) -> Settled {
    run_tasks::<D, _, _, _, _>(
        geom,
        rows,
        None,
        w,
        &mut [],
        || (None, 0.0),
        combine,
        |task| kernel!(isa, primitive_task::<D>(u, gamma, dx, how, task)),
    )
}

/// Face fluxes of every axis from the row-interleaved primitives `w`
/// (ghosts filled) into `flux[d]`, indexed by the cell below the face.
/// The reconstruction and solver are chosen here, once per pass.
#[allow(clippy::too_many_arguments)]
fn faces<const D: usize>(
    geom: &Geom<D>,
    rows: Rows,
    isa: Isa,
    gamma: f64,
    solver: RiemannSolver,
    reconstruction: Reconstruction,
    w: &[f64],
    flux: &mut [Vec<f64>],
) -> Result<(), FluxError> {
    let args = (geom, rows, isa, gamma, solver, w);
    with_recon!(reconstruction, R => faces_with::<D, R>(args, flux))
}

/// [`faces`] for piecewise-constant states with an HLL-family solver and
/// the cells' side values `aux` (see [`side_values`]).
fn sides_faces<const D: usize>(
    geom: &Geom<D>,
    rows: Rows,
    isa: Isa,
    gamma: f64,
    solver: RiemannSolver,
    (w, aux): (&[f64], &[f64]),
    flux: &mut [Vec<f64>],
) {
    for (d, fd) in flux.iter_mut().enumerate() {
        let s = geom.strides[d];
        let Some(solve) = sides_solver::<D>(solver, d, isa) else {
            return;
        };
        run_tasks::<D, _, _, _, _>(
            geom,
            rows,
            Some(d),
            fd,
            &mut [],
            || (),
            |(), ()| (),
            |task| {
                kernel!(
                    isa,
                    face_task_sides::<D>((w, aux), rows, s, gamma, solve, task)
                )
            },
        );
    }
}

/// [`faces`] with the reconstruction as a type. A failing face is the one
/// with the smallest offset on the first axis that has one.
fn faces_with<const D: usize, R: Recon>(
    (geom, rows, isa, gamma, solver, w): (&Geom<D>, Rows, Isa, f64, RiemannSolver, &[f64]),
    flux: &mut [Vec<f64>],
) -> Result<(), FluxError> {
    for (d, fd) in flux.iter_mut().enumerate() {
        let s = geom.strides[d];
        let solve: ChunkSolver = chunk_solver::<D>(solver, d, isa);
        let failed = run_tasks::<D, _, _, _, _>(
            geom,
            rows,
            Some(d),
            fd,
            &mut [],
            || None,
            |a, b| earliest(a, b, |x: &(usize, String)| x.0),
            |task| kernel!(isa, face_task::<D, R>(w, rows, s, gamma, solve, task).err()),
        );
        if let Some((c, m)) = failed {
            return Err((c, d, m));
        }
    }
    Ok(())
}

/// The update u = base − Σ_d coef_d (F_d(c) − F_d(c − s_d)) over the
/// interior: primitives into `w` (row-interleaved), conserved values into
/// `out` (cell-major, unless empty), with the check and rate of `how`.
#[allow(clippy::too_many_arguments)]
fn update<const D: usize>(
    geom: &Geom<D>,
    rows: Rows,
    isa: Isa,
    (gamma, dx, coef): (f64, &[f64; D], [f64; D]),
    base: &[f64],
    flux: &[Vec<f64>],
    w: &mut [f64],
    out: &mut [f64],
    how: Settle,
) -> Settled {
    run_tasks::<D, _, _, _, _>(
        geom,
        rows,
        None,
        w,
        out,
        || (None, 0.0),
        combine,
        |task| {
            kernel!(
                isa,
                update_task::<D>(
                    base,
                    flux,
                    rows,
                    &geom.strides,
                    coef,
                    gamma,
                    dx,
                    how,
                    false,
                    task,
                )
            )
        },
    )
}

/// Is the conserved cell state physical? Returns the failing quantity.
#[inline(always)]
pub(crate) fn unphysical<const D: usize>(cell: &[f64], gamma: f64) -> Option<(&'static str, f64)> {
    let mut c = [0.0; NV_MAX];
    c[..nv(D)].copy_from_slice(&cell[..nv(D)]);
    let w = cons_to_prim::<D>(&c, gamma);
    if !(w[0] > 0.0 && w[0].is_finite()) {
        return Some(("density", w[0]));
    }
    if !(w[D + 1] > 0.0 && w[D + 1].is_finite()) {
        return Some(("pressure", w[D + 1]));
    }
    if let Some(k) = (1..D + 1).find(|&k| !c[k].is_finite()) {
        return Some(("momentum", c[k]));
    }
    None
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

/// Every interior cell of the cell-major `u` with a non-physical state.
fn all_bad<const D: usize>(geom: &Geom<D>, gamma: f64, u: &[f64]) -> BTreeSet<usize> {
    let nvar = nv(D);
    (0..interior_segments(geom))
        .into_par_iter()
        .flat_map_iter(|task| {
            interior_segment(geom, task)
                .filter(move |&o| unphysical::<D>(&u[o * nvar..(o + 1) * nvar], gamma).is_some())
        })
        .collect::<Vec<_>>()
        .into_iter()
        .collect()
}

/// The positivity fallback over the non-physical cells of `out`, smallest
/// offset first: the sequence a rescan of the interior after each repair
/// would give, kept in an ordered set that only a repaired cell and its
/// neighbours (the cells a repair changes) update. Stops when a repaired
/// cell is still the first bad one, or after `cap` repairs. Returns the
/// cells repaired and the first cell still bad.
#[allow(clippy::too_many_arguments)]
fn repair_all<const D: usize>(
    geom: &Geom<D>,
    rows: Rows,
    (gamma, coef): (f64, [f64; D]),
    w: &[f64],
    base: &[f64],
    flux: &mut [Vec<f64>],
    out: &mut [f64],
    cap: usize,
) -> (u64, Option<(usize, &'static str, f64)>) {
    let nvar = nv(D);
    let mut bad = all_bad::<D>(geom, gamma, out);
    let mut repaired = 0;
    while let Some(&o) = bad.first() {
        if repaired >= cap {
            break;
        }
        repair::<D>(geom, rows, gamma, w, base, flux, coef, out, o);
        repaired += 1;
        recheck::<D>(geom, gamma, out, o, &mut bad);
        if bad.first() == Some(&o) {
            break;
        }
    }
    let first = bad.first().map(|&o| {
        let (q, v) =
            unphysical::<D>(&out[o * nvar..(o + 1) * nvar], gamma).unwrap_or(("state", f64::NAN));
        (o, q, v)
    });
    (repaired as u64, first)
}

/// After a repair around cell `o`: its interior neighbourhood in or out of
/// the set of unphysical cells as each cell now is.
fn recheck<const D: usize>(
    geom: &Geom<D>,
    gamma: f64,
    out: &[f64],
    o: usize,
    bad: &mut BTreeSet<usize>,
) {
    let nvar = nv(D);
    for cell in neighbourhood(geom, o) {
        if !is_interior(geom, cell) {
            continue;
        }
        if unphysical::<D>(&out[cell * nvar..(cell + 1) * nvar], gamma).is_some() {
            bad.insert(cell);
        } else {
            bad.remove(&cell);
        }
    }
}

/// Cell `c` and its 2D face neighbours that lie in storage (some may be
/// ghosts).
fn neighbourhood<const D: usize>(geom: &Geom<D>, c: usize) -> impl Iterator<Item = usize> {
    let (strides, dims) = (geom.strides, geom.dims);
    std::iter::once(c).chain((0..D).flat_map(move |d| {
        let k = (c / strides[d]) % dims[d];
        let below = (k > 0).then(|| c - strides[d]);
        let above = (k + 1 < dims[d]).then(|| c + strides[d]);
        below.into_iter().chain(above)
    }))
}

/// The positivity fallback for one cell: first-order HLLE fluxes of the
/// start state `w` (row-interleaved, ghosts filled) on its 2D faces, then
/// the cell and its interior neighbours updated again from `base`. `c` may
/// be a ghost next to the interior (a cell of another block): its faces
/// inside storage are set, and this block's cells beside it updated.
#[allow(clippy::too_many_arguments)]
fn repair<const D: usize>(
    geom: &Geom<D>,
    rows: Rows,
    gamma: f64,
    w: &[f64],
    base: &[f64],
    flux: &mut [Vec<f64>],
    coef: [f64; D],
    out: &mut [f64],
    c: usize,
) {
    let nvar = nv(D);
    let cell = |o: usize| -> Vars {
        std::array::from_fn(|v| if v < nvar { w[rows.at(o, v)] } else { 0.0 })
    };
    for d in 0..D {
        let s = geom.strides[d];
        let k = (c / s) % geom.dims[d];
        let below = (k > 0).then(|| c - s);
        let above = (k + 1 < geom.dims[d]).then_some(c);
        for face in below.into_iter().chain(above) {
            let f = hlle_flux::<D>(&cell(face), &cell(face + s), d, gamma);
            for (v, &x) in f.iter().enumerate().take(nvar) {
                flux[d][rows.at(face, v)] = x;
            }
        }
    }
    for cell in neighbourhood(geom, c) {
        // Only interior cells are updated; ghosts are refilled next step.
        if !is_interior(geom, cell) {
            continue;
        }
        for v in 0..nvar {
            let mut div = 0.0;
            for d in 0..D {
                let s = geom.strides[d];
                div += coef[d] * (flux[d][rows.at(cell, v)] - flux[d][rows.at(cell - s, v)]);
            }
            out[cell * nvar + v] = base[cell * nvar + v] - div;
        }
    }
}

/// The positivity fallback of one block of a cut mesh: the same repairs in
/// the same order as [`repair_all`] makes on the whole mesh (the whole
/// mesh's cell order). Each round the blocks agree on the first unphysical
/// cell anywhere (one global reduction); the block that owns it and every
/// block with a cell beside it repair their side of it. Returns the cells
/// repaired in the whole mesh, and this block's cell the repairs stopped
/// at, if they stopped at one of its own. A block whose step has already
/// failed takes part without cells of its own.
#[allow(clippy::too_many_arguments)]
fn repair_halo<const D: usize>(
    geom: &Geom<D>,
    rows: Rows,
    (gamma, coef): (f64, [f64; D]),
    (w, base): (&[f64], &[f64]),
    flux: &mut [Vec<f64>],
    out: &mut [f64],
    failed: bool,
    halo: &mut dyn Halo<D>,
) -> Result<(u64, Option<BadCell>), MeshError> {
    let nvar = nv(D);
    let block = halo.block();
    let cap = block.whole.iter().product::<usize>() as u64;
    let mut bad = if failed {
        BTreeSet::new()
    } else {
        all_bad::<D>(geom, gamma, out)
    };
    let g = geom.g;
    let key = |o: usize| -> u64 {
        block.global_flat(std::array::from_fn(|d| {
            (o / geom.strides[d]) % geom.dims[d] - g
        }))
    };
    // The storage offset of a whole-mesh cell that is this block's or a
    // face neighbour of one of its cells.
    let local = |cell: u64| -> Option<usize> {
        let at = block.local_of(cell);
        let outside = (0..D)
            .filter(|&d| at[d] < 0 || at[d] >= block.n[d] as i64)
            .count();
        let near = (0..D).all(|d| at[d] >= -1 && at[d] <= block.n[d] as i64);
        (near && outside <= 1).then(|| {
            (0..D)
                .map(|d| (at[d] + g as i64) as usize * geom.strides[d])
                .sum()
        })
    };
    let mut repaired = 0u64;
    let mut last = None;
    loop {
        let first = halo.min(bad.first().map_or(u64::MAX, |&o| key(o)))?;
        if first == u64::MAX {
            return Ok((repaired, None));
        }
        if last == Some(first) || repaired >= cap {
            let mine = bad.first().copied().filter(|&o| key(o) == first).map(|o| {
                let (q, v) = unphysical::<D>(&out[o * nvar..(o + 1) * nvar], gamma)
                    .unwrap_or(("state", f64::NAN));
                (o, q, v)
            });
            return Ok((repaired, mine));
        }
        if let Some(o) = local(first) {
            repair::<D>(geom, rows, gamma, w, base, flux, coef, out, o);
            recheck::<D>(geom, gamma, out, o, &mut bad);
        }
        repaired += 1;
        last = Some(first);
    }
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
    rows: Rows,
    isa: Isa,
    gamma: f64,
    scheme: EulerScheme,
    boundaries: [Boundary; D],
    dx: [f64; D],
    w: &'a mut Vec<f64>,
    flux: &'a mut Vec<Vec<f64>>,
    /// The other blocks, if the mesh is cut.
    halo: Option<&'a mut dyn Halo<D>>,
    /// A block's first failure and the stage it came in: with a halo a
    /// stage does not stop at it (the other blocks wait for this one's
    /// exchanges), the step does.
    failed: Option<(u64, HaloFailure)>,
    /// Stages computed so far in this step.
    stage: u64,
}

/// Why a block's stage failed.
enum HaloFailure {
    Flux(FluxError),
    Halo(MeshError),
}

impl<const D: usize> System for EulerRate<'_, D> {
    type Error = FluxErrorDisplay;
    fn rate(&mut self, _t: f64, y: &[f64], dydt: &mut [f64]) -> Result<(), Self::Error> {
        let (geom, rows, isa, gamma, dx) = (self.geom, self.rows, self.isa, self.gamma, self.dx);
        // The stage's primitives from its interior; ghosts on them.
        let how = Settle {
            check: false,
            rate: false,
        };
        primitives::<D>(&geom, rows, isa, gamma, &dx, y, self.w, how);
        let halo = reborrow(&mut self.halo);
        let stage = self.stage;
        self.stage += 1;
        if let Err(e) = fill_rows::<D>(self.w, &geom, rows, &self.boundaries, halo) {
            self.failed.get_or_insert((stage, HaloFailure::Halo(e)));
        }
        let (solver, recon) = (self.scheme.riemann, self.scheme.reconstruction);
        if let Err(e) = faces::<D>(&geom, rows, isa, gamma, solver, recon, self.w, self.flux) {
            if self.halo.is_none() {
                return Err(FluxErrorDisplay(e));
            }
            self.failed.get_or_insert((stage, HaloFailure::Flux(e)));
        }
        let coef: [f64; D] = std::array::from_fn(|d| 1.0 / dx[d]);
        let flux: &[Vec<f64>] = self.flux;
        // The rate may be unphysical as a state; no check here.
        run_tasks::<D, _, _, _, _>(
            &geom,
            rows,
            None,
            &mut [],
            dydt,
            || (None, 0.0),
            combine,
            |task| {
                kernel!(
                    isa,
                    update_task::<D>(
                        &[],
                        flux,
                        rows,
                        &geom.strides,
                        coef,
                        gamma,
                        &dx,
                        how,
                        true,
                        task,
                    )
                )
            },
        );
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
