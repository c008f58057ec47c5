//! The Euler solver's sweeps as loops over pencils: 1-D runs of cells along
//! x, with the variables of each run in structure-of-arrays lanes (the
//! layout of Athena++'s `Reconstruct`/`RiemannSolver` over `il..iu`, Stone
//! et al. 2020 §3). Primitive variables and face fluxes are stored
//! *row-interleaved*: for each storage row along x, the `nvar` variables
//! one after another, each `nx` values long, so a row of every variable is
//! one contiguous block a parallel task owns, and the cells c − s, c, c + s
//! of a face stencil along any axis are three shifted slices of the same
//! length.
//!
//! Work inside a pencil goes in chunks of [`CH`] cells or faces through
//! stack lanes: reconstruction into face-state lanes, then the Riemann
//! solver over the lanes, then one copy out. The loops have no dispatch
//! (the limiter, the solver and the axis are type or const parameters
//! chosen once per pass), no bounds checks (every index is below a length
//! the loop has checked) and no branches (selects), so the compiler
//! vectorises them. Every value is the same expression, in the same order,
//! as the cell-by-cell formulation of `euler.rs` uses, so the results are
//! the same to the bit.

use rayon::prelude::*;

use crate::euler::{cons_to_prim, side_aux, signal_rate, AUX, NV_MAX};
use crate::limiter::Slope;
use crate::mesh::{ghost_sources, Boundary};
use crate::simd::{kernel, Isa};
use crate::stencil::Geom;

/// Cells or faces per chunk of a pencil: the lanes of one chunk stay in the
/// first-level cache.
pub(crate) const CH: usize = 64;

/// Structure-of-arrays lanes of one chunk: variable-major.
pub(crate) type Lanes = [[f64; CH]; NV_MAX];

/// Lanes of the per-cell side values E, c, √ρ, h of the predictor's faces.
pub(crate) type AuxLanes = [[f64; CH]; AUX];

/// Cells per parallel task along x in 1-D (each row is a task in 2-D and
/// 3-D).
const SEGMENT: usize = 4096;

/// The row-interleaved layout of per-cell variables over the ghosted mesh:
/// value (cell c, variable v) at ((c / nx)·nvar + v)·nx + c % nx.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Rows {
    /// Stored cells along x (ghosts included).
    pub nx: usize,
    /// Variables per cell.
    pub nvar: usize,
}

impl Rows {
    /// The index of variable `v` of cell `c`.
    #[inline(always)]
    pub fn at(&self, c: usize, v: usize) -> usize {
        ((c / self.nx) * self.nvar + v) * self.nx + c % self.nx
    }

    /// Variable `v` of the `n` cells from `c` on (one row).
    #[inline(always)]
    pub fn run<'a>(&self, data: &'a [f64], c: usize, v: usize, n: usize) -> &'a [f64] {
        let a = self.at(c, v);
        &data[a..a + n]
    }

    /// The values of one stored row (all variables).
    fn row_len(&self) -> usize {
        self.nx * self.nvar
    }
}

/// The cell values of lanes `l` at position `i` as one state.
#[inline(always)]
pub(crate) fn gather<const D: usize>(l: &Lanes, i: usize) -> [f64; NV_MAX] {
    let mut w = [0.0; NV_MAX];
    for k in 0..D + 2 {
        w[k] = l[k][i];
    }
    w
}

/// Stores `w` at position `i` of lanes `l`.
#[inline(always)]
pub(crate) fn scatter<const D: usize>(l: &mut Lanes, i: usize, w: &[f64; NV_MAX]) {
    for k in 0..D + 2 {
        l[k][i] = w[k];
    }
}

/// Ghost filling on a row-interleaved array: the same sources, axis order
/// and reflecting-wall flip of the normal component 1 + d as
/// `mesh::fill_ghosts` on the cell-major state, so the primitive variables
/// of ghost cells are those of the ghost-filled conserved state (a copy or
/// a sign flip of a cell commutes with the conversion, exactly).
pub(crate) fn fill_ghosts_rows<const D: usize>(
    w: &mut [f64],
    geom: &Geom<D>,
    rows: Rows,
    boundaries: &[Boundary; D],
) {
    for d in 0..D {
        fill_axis_rows(w, geom, rows, d, boundaries[d], [false; 2]);
    }
}

/// The ghosts of axis `d` of a row-interleaved array from boundary `b`,
/// except on the sides (0 below, 1 above) marked in `skip` (those another
/// block fills, see [`crate::halo`]). Axis 0 is filled on every stored row,
/// axis d > 0 row by row over every stored row of the other axes, so the
/// axes filled first reach the corners.
pub(crate) fn fill_axis_rows<const D: usize>(
    w: &mut [f64],
    geom: &Geom<D>,
    rows: Rows,
    d: usize,
    b: Boundary,
    skip: [bool; 2],
) {
    let (g, nx, nvar) = (geom.g, rows.nx, rows.nvar);
    let rl = rows.row_len();
    let stored_rows = w.len() / rl;
    if d == 0 {
        let n0 = geom.n[0];
        for row in w.chunks_exact_mut(rl) {
            for (v, a) in row.chunks_exact_mut(nx).enumerate() {
                for k in 0..g {
                    let (lo, hi, flip) = ghost_sources(b, g, n0, k);
                    let sign = if flip && v == 1 { -1.0 } else { 1.0 };
                    if !skip[0] {
                        a[g - 1 - k] = sign * a[lo];
                    }
                    if !skip[1] {
                        a[g + n0 + k] = sign * a[hi];
                    }
                }
            }
        }
        return;
    }
    let step = geom.strides[d] / nx;
    let nd = geom.n[d];
    for base in line_bases(geom, rows, d, stored_rows) {
        for k in 0..g {
            let (lo, hi, flip) = ghost_sources(b, g, nd, k);
            for (side, dst, src) in [(0, g - 1 - k, lo), (1, g + nd + k, hi)] {
                if skip[side] {
                    continue;
                }
                let (dst, src) = (base + dst * step, base + src * step);
                w.copy_within(src * rl..(src + 1) * rl, dst * rl);
                if flip {
                    let a = (dst * nvar + 1 + d) * nx;
                    for x in &mut w[a..a + nx] {
                        *x = -*x;
                    }
                }
            }
        }
    }
}

/// The first stored row of every line of rows along axis `d` > 0 (the
/// rows at coordinate 0 on `d`, over every stored coordinate of the other
/// axes above 0), in increasing order.
fn line_bases<const D: usize>(
    geom: &Geom<D>,
    rows: Rows,
    d: usize,
    stored_rows: usize,
) -> impl Iterator<Item = usize> + '_ {
    let nx = rows.nx;
    (0..stored_rows / geom.dims[d]).map(move |line| {
        let mut rest = line;
        let mut base = 0;
        for e in 1..D {
            if e == d {
                continue;
            }
            base += (rest % geom.dims[e]) * (geom.strides[e] / nx);
            rest /= geom.dims[e];
        }
        base
    })
}

/// The contiguous runs (start, length) of a row-interleaved array that hold
/// the cells at coordinates `coords` on axis `d`, over the extent
/// [`fill_axis_rows`] fills, in a fixed order: the layout of one slab of
/// a ghost exchange. Both ends of an exchange walk the same order over
/// the same extent of the other axes, so a slab lands cell for cell.
pub(crate) fn slab_runs<const D: usize>(
    geom: &Geom<D>,
    rows: Rows,
    len: usize,
    d: usize,
    coords: std::ops::Range<usize>,
) -> Vec<(usize, usize)> {
    let (nx, nvar) = (rows.nx, rows.nvar);
    let rl = rows.row_len();
    let stored_rows = len / rl;
    if d == 0 {
        return (0..stored_rows * nvar)
            .map(|rv| (rv * nx + coords.start, coords.len()))
            .collect();
    }
    let step = geom.strides[d] / nx;
    line_bases(geom, rows, d, stored_rows)
        .flat_map(|base| coords.clone().map(move |c| ((base + c * step) * rl, rl)))
        .collect()
}

/// One task of a pass: cells [first, first + len) of one storage row, with
/// that range's slices of the pass's outputs (a row-interleaved array's
/// variables, a cell-major array), either of which may be empty.
pub(crate) struct Task<'a> {
    /// Storage offset of the first cell.
    pub first: usize,
    /// Cells in the task.
    pub len: usize,
    /// The range of each variable of the row-interleaved output.
    pub vars: [&'a mut [f64]; NV_MAX],
    /// The range of the cell-major output (D + 2 values per cell).
    pub aos: &'a mut [f64],
}

/// Runs `f` over the tasks of a pass, in parallel, and reduces the results
/// (the reduction must not depend on the order, as minima and maxima do
/// not). The cells are the interior, with one extra layer below it on axis
/// `ext` (the faces below the first interior cell). In 2-D and 3-D a task
/// is a row; in 1-D a segment of [`SEGMENT`] cells, and a single segment
/// runs inline, without the pool. `vars` (row-interleaved) and `aos`
/// (cell-major) are the outputs; either may be empty.
#[allow(clippy::too_many_arguments)]
pub(crate) fn run_tasks<const D: usize, R, I, Red, F>(
    geom: &Geom<D>,
    rows: Rows,
    ext: Option<usize>,
    vars: &mut [f64],
    aos: &mut [f64],
    identity: I,
    reduce: Red,
    f: F,
) -> R
where
    R: Send,
    I: Fn() -> R + Sync + Send,
    Red: Fn(R, R) -> R + Sync + Send,
    F: Fn(Task<'_>) -> R + Sync + Send,
{
    let (g, nx, nvar) = (geom.g, rows.nx, rows.nvar);
    let below = |d: usize| usize::from(ext == Some(d));
    let (x0, x1) = (g - below(0), g + geom.n[0]);
    let len = x1 - x0;

    if D == 1 {
        let segments = len.div_ceil(SEGMENT);
        let mut tasks: Vec<Task<'_>> = Vec::new();
        if segments == 1 {
            let aos = if aos.is_empty() {
                aos
            } else {
                &mut aos[x0 * nvar..x1 * nvar]
            };
            return f(Task {
                first: x0,
                len,
                vars: split_vars(vars, nx, x0, x1),
                aos,
            });
        }
        tasks.extend((0..segments).map(|k| Task {
            first: x0 + k * SEGMENT,
            len: SEGMENT.min(len - k * SEGMENT),
            vars: Default::default(),
            aos: Default::default(),
        }));
        for (v, var) in vars.chunks_exact_mut(nx).enumerate() {
            for (task, piece) in tasks.iter_mut().zip(var[x0..x1].chunks_mut(SEGMENT)) {
                task.vars[v] = piece;
            }
        }
        if !aos.is_empty() {
            for (task, piece) in tasks
                .iter_mut()
                .zip(aos[x0 * nvar..x1 * nvar].chunks_mut(SEGMENT * nvar))
            {
                task.aos = piece;
            }
        }
        return tasks.into_par_iter().map(f).reduce(identity, reduce);
    }
    // The first cell of stored row `l` if the row belongs to the pass.
    let first = |l: usize| -> Option<usize> {
        let mut rest = l;
        for d in 1..D {
            let k = rest % geom.dims[d];
            rest /= geom.dims[d];
            if k + below(d) < g || k >= g + geom.n[d] {
                return None;
            }
        }
        Some(l * nx + x0)
    };
    let body = |l: usize, v: &mut [f64], a: &mut [f64]| -> R {
        let Some(first) = first(l) else {
            return identity();
        };
        let aos = if a.is_empty() {
            a
        } else {
            &mut a[x0 * nvar..x1 * nvar]
        };
        f(Task {
            first,
            len,
            vars: split_vars(v, nx, x0, x1),
            aos,
        })
    };
    let rl = rows.row_len();
    match (vars.is_empty(), aos.is_empty()) {
        (false, false) => vars
            .par_chunks_mut(rl)
            .zip(aos.par_chunks_mut(rl))
            .enumerate()
            .map(|(l, (v, a))| body(l, v, a))
            .reduce(&identity, &reduce),
        (false, true) => vars
            .par_chunks_mut(rl)
            .enumerate()
            .map(|(l, v)| body(l, v, &mut []))
            .reduce(&identity, &reduce),
        (true, false) => aos
            .par_chunks_mut(rl)
            .enumerate()
            .map(|(l, a)| body(l, &mut [], a))
            .reduce(&identity, &reduce),
        (true, true) => identity(),
    }
}

/// The range [x0, x1) of every variable of a row-interleaved row (none if
/// the row is empty).
fn split_vars(row: &mut [f64], nx: usize, x0: usize, x1: usize) -> [&mut [f64]; NV_MAX] {
    let mut out: [&mut [f64]; NV_MAX] = Default::default();
    for (slot, var) in out.iter_mut().zip(row.chunks_exact_mut(nx)) {
        *slot = &mut var[x0..x1];
    }
    out
}

/// Face-state reconstruction as a type, chosen once per pass.
pub(crate) trait Recon: Copy + Send + Sync {
    /// Whether the stencil reaches c − s and c + 2s (linear) or only the
    /// two cells of the face (constant).
    const LINEAR: bool;
    /// Left and right states of `n` faces of one variable from the cells
    /// c − s, c, c + s, c + 2s (`um` and `u2` are empty when not LINEAR).
    fn faces(um: &[f64], u0: &[f64], u1: &[f64], u2: &[f64], l: &mut [f64; CH], r: &mut [f64; CH]);

    /// [`Recon::faces`] along x, where the faces' cells are consecutive:
    /// `u` holds the n + 3 cells c − 1 … c + n + 1 of n faces, so each
    /// cell's limited slope is computed once for its two faces (the same
    /// arguments, so the same bits as [`Recon::faces`]).
    fn faces_x(u: &[f64], l: &mut [f64; CH], r: &mut [f64; CH]);
}

/// Piecewise constant: the face states are the cell values.
#[derive(Debug, Clone, Copy)]
pub(crate) struct ConstantRecon;

impl Recon for ConstantRecon {
    const LINEAR: bool = false;
    #[inline(always)]
    fn faces(_: &[f64], u0: &[f64], u1: &[f64], _: &[f64], l: &mut [f64; CH], r: &mut [f64; CH]) {
        let n = u0.len();
        l[..n].copy_from_slice(u0);
        r[..n].copy_from_slice(u1);
    }
    #[inline(always)]
    fn faces_x(u: &[f64], l: &mut [f64; CH], r: &mut [f64; CH]) {
        let n = u.len() - 3;
        l[..n].copy_from_slice(&u[1..n + 1]);
        r[..n].copy_from_slice(&u[2..n + 2]);
    }
}

/// Piecewise linear with limiter `S`: w_L = u0 + ½Δ(c), w_R = u1 − ½Δ(c+s)
/// (MUSCL, van Leer 1979).
#[derive(Debug, Clone, Copy)]
pub(crate) struct LinearRecon<S: Slope>(pub S);

impl<S: Slope> Recon for LinearRecon<S> {
    const LINEAR: bool = true;
    #[inline(always)]
    fn faces(um: &[f64], u0: &[f64], u1: &[f64], u2: &[f64], l: &mut [f64; CH], r: &mut [f64; CH]) {
        let n = u0.len().min(CH);
        let (um, u0, u1, u2) = (&um[..n], &u0[..n], &u1[..n], &u2[..n]);
        for i in 0..n {
            l[i] = u0[i] + 0.5 * S::slope(u0[i] - um[i], u1[i] - u0[i]);
            r[i] = u1[i] - 0.5 * S::slope(u1[i] - u0[i], u2[i] - u1[i]);
        }
    }
    #[inline(always)]
    fn faces_x(u: &[f64], l: &mut [f64; CH], r: &mut [f64; CH]) {
        let n = (u.len() - 3).min(CH);
        let u = &u[..n + 3];
        // Slopes of the cells c … c + n.
        let mut d = [0.0_f64; CH + 1];
        for i in 0..n + 1 {
            d[i] = S::slope(u[i + 1] - u[i], u[i + 2] - u[i + 1]);
        }
        for i in 0..n {
            l[i] = u[i + 1] + 0.5 * d[i];
            r[i] = u[i + 2] - 0.5 * d[i + 1];
        }
    }
}

/// A Riemann solver over the first `n` faces of chunk lanes: left states,
/// right states, the fluxes out. An error names the face (its position in
/// the chunk) and the solver's message.
pub(crate) type ChunkSolver =
    fn(&Lanes, &Lanes, usize, f64, &mut Lanes) -> Result<(), (usize, String)>;

/// Face fluxes along axis `d` (cell stride `s`) of the task's faces, whose
/// lower cells are the task's cells, from the primitives `w`, into the
/// task's variable slices.
#[inline(always)]
pub(crate) fn face_task<const D: usize, R: Recon>(
    w: &[f64],
    rows: Rows,
    s: usize,
    gamma: f64,
    solve: ChunkSolver,
    task: Task<'_>,
) -> Result<(), (usize, String)> {
    let mut l: Lanes = [[0.0; CH]; NV_MAX];
    let mut r: Lanes = [[0.0; CH]; NV_MAX];
    let mut f: Lanes = [[0.0; CH]; NV_MAX];
    let Task {
        first,
        len,
        mut vars,
        ..
    } = task;
    // Plain loops, no closures: a closure would be compiled on its own,
    // outside the AVX2 kernel that calls this (see `simd.rs`).
    for (c, start, n) in chunks(first, len) {
        recon_chunk::<D, R>(w, rows, s, c, n, &mut l, &mut r);
        solve(&l, &r, n, gamma, &mut f).map_err(|(i, m)| (c + i, m))?;
        store_faces::<D>(&f, start, n, &mut vars);
    }
    Ok(())
}

/// Left and right states of the `n` ≤ [`CH`] faces along the axis of
/// stride `s` whose lower cells are c … c + n − 1, reconstructed by `R`
/// from the row-interleaved primitives `w`.
#[inline(always)]
fn recon_chunk<const D: usize, R: Recon>(
    w: &[f64],
    rows: Rows,
    s: usize,
    c: usize,
    n: usize,
    l: &mut Lanes,
    r: &mut Lanes,
) {
    for v in 0..D + 2 {
        if s == 1 && R::LINEAR {
            R::faces_x(rows.run(w, c - 1, v, n + 3), &mut l[v], &mut r[v]);
            continue;
        }
        let u0 = rows.run(w, c, v, n);
        let u1 = rows.run(w, c + s, v, n);
        let (um, u2) = if R::LINEAR {
            (rows.run(w, c - s, v, n), rows.run(w, c + 2 * s, v, n))
        } else {
            (&[][..], &[][..])
        };
        R::faces(um, u0, u1, u2, &mut l[v], &mut r[v]);
    }
}

/// The chunks of a task of `len` cells or faces from storage offset
/// `first`: (offset, position in the task, length).
#[inline(always)]
fn chunks(first: usize, len: usize) -> impl Iterator<Item = (usize, usize, usize)> {
    (0..len)
        .step_by(CH)
        .map(move |start| (first + start, start, CH.min(len - start)))
}

/// The fluxes of `n` faces in lanes `f` into the task's variable slices
/// from position `start`.
#[inline(always)]
fn store_faces<const D: usize>(f: &Lanes, start: usize, n: usize, vars: &mut [&mut [f64]; NV_MAX]) {
    for (out, lane) in vars.iter_mut().zip(f).take(D + 2) {
        out[start..start + n].copy_from_slice(&lane[..n]);
    }
}

/// An HLL-family solver over the first `n` faces of a chunk whose face
/// states are cells, read in place: their primitives and side values
/// (E, c, √ρ, h) left and right, each variable a slice of `n` values (the
/// unused variables repeat the density); the fluxes out. It cannot fail.
pub(crate) type SidesSolver = fn(
    &[&[f64]; NV_MAX],
    &[&[f64]; AUX],
    &[&[f64]; NV_MAX],
    &[&[f64]; AUX],
    usize,
    f64,
    &mut Lanes,
);

/// [`face_task`] for piecewise-constant face states with the cells' side
/// values `aux` (row-interleaved, [`AUX`] variables, every stored cell):
/// the solver reads both in place, without staging copies.
#[inline(always)]
pub(crate) fn face_task_sides<const D: usize>(
    (w, aux): (&[f64], &[f64]),
    rows: Rows,
    s: usize,
    gamma: f64,
    solve: SidesSolver,
    task: Task<'_>,
) {
    let aux_rows = Rows {
        nx: rows.nx,
        nvar: AUX,
    };
    let mut f: Lanes = [[0.0; CH]; NV_MAX];
    let Task {
        first,
        len,
        mut vars,
        ..
    } = task;
    for (c, start, n) in chunks(first, len) {
        let at = |c: usize| -> [&[f64]; NV_MAX] {
            std::array::from_fn(|v| rows.run(w, c, v.min(D + 1), n))
        };
        let aux_at =
            |c: usize| -> [&[f64]; AUX] { std::array::from_fn(|k| aux_rows.run(aux, c, k, n)) };
        solve(
            &at(c),
            &aux_at(c),
            &at(c + s),
            &aux_at(c + s),
            n,
            gamma,
            &mut f,
        );
        store_faces::<D>(&f, start, n, &mut vars);
    }
}

/// The side values E, c, √ρ, h ([`side_aux`]) of every stored cell of the
/// primitives `w` into `aux` (row-interleaved, [`AUX`] variables), in
/// parallel over rows.
pub(crate) fn side_values<const D: usize>(
    w: &[f64],
    rows: Rows,
    isa: Isa,
    gamma: f64,
    aux: &mut Vec<f64>,
) {
    let nx = rows.nx;
    aux.resize(w.len() / rows.nvar * AUX, 0.0);
    aux.par_chunks_mut(AUX * nx)
        .zip(w.par_chunks(rows.row_len()))
        .for_each(|(a, row)| kernel!(isa, side_row::<D>(a, row, nx, gamma)));
}

/// [`side_values`] of one stored row.
#[inline(always)]
fn side_row<const D: usize>(a: &mut [f64], row: &[f64], nx: usize, gamma: f64) {
    let mut lw: Lanes = [[0.0; CH]; NV_MAX];
    let mut la: AuxLanes = [[0.0; CH]; AUX];
    let mut start = 0;
    while start < nx {
        let n = CH.min(nx - start);
        for v in 0..D + 2 {
            lw[v][..n].copy_from_slice(&row[v * nx + start..v * nx + start + n]);
        }
        for i in 0..n {
            let x = side_aux::<D>(&gather::<D>(&lw, i), gamma);
            for k in 0..AUX {
                la[k][i] = x[k];
            }
        }
        for k in 0..AUX {
            a[k * nx + start..k * nx + start + n].copy_from_slice(&la[k][..n]);
        }
        start += n;
    }
}

/// What an update pass finds: the first non-physical cell (storage offset,
/// quantity, value) and the largest signal rate Σ_d (|v_d| + c)/Δx_d.
pub(crate) type Settled = (Option<(usize, &'static str, f64)>, f64);

/// Combines two [`Settled`]: the smaller offset, the larger rate (both
/// exact, so the order of combination does not matter).
pub(crate) fn combine(a: Settled, b: Settled) -> Settled {
    (earliest(a.0, b.0, |x| x.0), a.1.max(b.1))
}

/// Of two optional findings, the one at the smaller storage offset `at`
/// (the first in x-fastest order, whatever order the tasks ran in).
pub(crate) fn earliest<T>(a: Option<T>, b: Option<T>, at: impl Fn(&T) -> usize) -> Option<T> {
    match (a, b) {
        (Some(x), Some(y)) => Some(if at(&x) <= at(&y) { x } else { y }),
        (x, None) => x,
        (None, y) => y,
    }
}

/// What a conserved chunk turns into.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Settle {
    /// Check ρ, P > 0 and finite, momenta finite.
    pub check: bool,
    /// Compute the signal rate.
    pub rate: bool,
}

/// Primitives of the conserved chunk `u` (first `n` cells, starting at
/// storage offset `c`) into `w`, with the check and the rate of `how`.
#[inline(always)]
fn settle<const D: usize>(
    u: &Lanes,
    w: &mut Lanes,
    n: usize,
    c: usize,
    gamma: f64,
    dx: &[f64; D],
    how: Settle,
) -> Settled {
    let n = n.min(CH);
    // Per-cell verdicts and rates in lanes, reduced after the loop: a
    // reduction inside it would keep the loop from vectorising.
    let mut good = [true; CH];
    let mut rates = [0.0_f64; CH];
    if how.rate {
        for i in 0..n {
            let ui = gather::<D>(u, i);
            let wi = cons_to_prim::<D>(&ui, gamma);
            scatter::<D>(w, i, &wi);
            good[i] = physical::<D>(&ui, &wi);
            rates[i] = signal_rate::<D>(&wi, gamma, dx);
        }
    } else {
        for i in 0..n {
            let ui = gather::<D>(u, i);
            let wi = cons_to_prim::<D>(&ui, gamma);
            scatter::<D>(w, i, &wi);
            good[i] = physical::<D>(&ui, &wi);
        }
    }
    let ok = !how.check || good[..n].iter().all(|&g| g);
    let rate = rates[..n].iter().fold(0.0_f64, |a, &b| a.max(b));
    let mut bad = None;
    if !ok {
        bad = (0..n).find_map(|i| {
            crate::euler::unphysical::<D>(&gather::<D>(u, i), gamma).map(|(q, v)| (c + i, q, v))
        });
    }
    (bad, rate)
}

/// ρ > 0 and P > 0, both finite, and finite momenta (conserved `u`,
/// primitive `w`), without branches.
#[inline(always)]
fn physical<const D: usize>(u: &[f64; NV_MAX], w: &[f64; NV_MAX]) -> bool {
    let mut good = (w[0] > 0.0) & w[0].is_finite();
    good &= (w[D + 1] > 0.0) & w[D + 1].is_finite();
    for k in 1..D + 1 {
        good &= u[k].is_finite();
    }
    good
}

/// [`settle`] of the conserved chunk `u` (n cells from storage offset c,
/// at position `start` of the task), its primitives stored in the task's
/// variable slices `vars`.
#[inline(always)]
fn settle_into<const D: usize>(
    u: &Lanes,
    w: &mut Lanes,
    (c, start, n): (usize, usize, usize),
    (gamma, dx, how): (f64, &[f64; D], Settle),
    vars: &mut [&mut [f64]; NV_MAX],
) -> Settled {
    let got = settle::<D>(u, w, n, c, gamma, dx, how);
    for (out, lane) in vars.iter_mut().zip(w.iter()).take(D + 2) {
        out[start..start + n].copy_from_slice(&lane[..n]);
    }
    got
}

/// Writes the first `n` cells of chunk lanes `u` into the cell-major slice
/// `out` (D + 2 values per cell).
#[inline(always)]
fn store_cells<const D: usize>(u: &Lanes, n: usize, out: &mut [f64]) {
    for (i, cell) in out.chunks_exact_mut(D + 2).take(n).enumerate() {
        for (k, x) in cell.iter_mut().enumerate() {
            *x = u[k][i];
        }
    }
}

/// The conserved update of the task's cells, u = base − Σ_d coef_d
/// (F_d(c) − F_d(c − s_d)), from the face fluxes `flux[d]`
/// (row-interleaved, indexed by the cell below the face), settled: the
/// primitives into the task's variable slices, the conserved values into
/// its cell-major slice (if not empty), the check and rate of `how`. With
/// `negate`, the output is the rate −Σ_d coef_d ΔF_d instead (no base).
#[allow(clippy::too_many_arguments)]
#[inline(always)]
pub(crate) fn update_task<const D: usize>(
    base: &[f64],
    flux: &[Vec<f64>],
    rows: Rows,
    strides: &[usize; D],
    coef: [f64; D],
    gamma: f64,
    dx: &[f64; D],
    how: Settle,
    negate: bool,
    task: Task<'_>,
) -> Settled {
    let nvar = D + 2;
    let mut u: Lanes = [[0.0; CH]; NV_MAX];
    let mut w: Lanes = [[0.0; CH]; NV_MAX];
    let mut div = [0.0_f64; CH];
    let Task {
        first,
        len,
        mut vars,
        aos,
    } = task;
    let mut found: Settled = (None, 0.0);
    let mut start = 0;
    while start < len {
        let n = CH.min(len - start);
        let c = first + start;
        for (v, lane) in u.iter_mut().enumerate().take(nvar) {
            // Σ_d in axis order from 0.0 (which turns a −0 first term into
            // +0, as a sum started at zero does).
            let hi = rows.run(&flux[0], c, v, n);
            let lo = rows.run(&flux[0], c - 1, v, n);
            for ((acc, a), b) in div[..n].iter_mut().zip(hi).zip(lo) {
                *acc = 0.0 + coef[0] * (a - b);
            }
            for d in 1..D {
                let hi = rows.run(&flux[d], c, v, n);
                let lo = rows.run(&flux[d], c - strides[d], v, n);
                let k = coef[d];
                for ((acc, a), b) in div[..n].iter_mut().zip(hi).zip(lo) {
                    *acc += k * (a - b);
                }
            }
            if negate {
                for (x, dv) in lane[..n].iter_mut().zip(&div[..n]) {
                    *x = -dv;
                }
            } else {
                let cells = base[c * nvar..(c + n) * nvar].chunks_exact(nvar);
                for ((x, dv), cell) in lane[..n].iter_mut().zip(&div[..n]).zip(cells) {
                    *x = cell[v] - dv;
                }
            }
        }
        if !aos.is_empty() {
            store_cells::<D>(&u, n, &mut aos[start * nvar..(start + n) * nvar]);
        }
        if negate {
            start += n;
            continue;
        }
        found = combine(
            found,
            settle_into::<D>(&u, &mut w, (c, start, n), (gamma, dx, how), &mut vars),
        );
        start += n;
    }
    found
}

/// Primitives (and the check and rate of `how`) of the task's cells from
/// the cell-major conserved array `u`, into the task's variable slices.
#[allow(clippy::too_many_arguments)]
#[inline(always)]
pub(crate) fn primitive_task<const D: usize>(
    u: &[f64],
    gamma: f64,
    dx: &[f64; D],
    how: Settle,
    task: Task<'_>,
) -> Settled {
    let nvar = D + 2;
    let mut cons: Lanes = [[0.0; CH]; NV_MAX];
    let mut w: Lanes = [[0.0; CH]; NV_MAX];
    let Task {
        first,
        len,
        mut vars,
        ..
    } = task;
    let mut found: Settled = (None, 0.0);
    let mut start = 0;
    while start < len {
        let n = CH.min(len - start);
        let c = first + start;
        for (i, cell) in u[c * nvar..(c + n) * nvar].chunks_exact(nvar).enumerate() {
            for (k, &x) in cell.iter().enumerate() {
                cons[k][i] = x;
            }
        }
        found = combine(
            found,
            settle_into::<D>(&cons, &mut w, (c, start, n), (gamma, dx, how), &mut vars),
        );
        start += n;
    }
    found
}
