//! The uniform Cartesian mesh, its boundaries, and cell fields with ghosts.

use crate::MeshError;

/// What lies beyond one end of an axis, realised by filling ghost cells.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Boundary {
    /// The axis wraps: ghost cells copy the cells at the far end.
    Periodic,
    /// Zero gradient: ghost cells copy the edge cell, so waves leave
    /// without reflection (to first order).
    Outflow,
    /// A mirror: ghost cell k copies interior cell k counted from the wall.
    /// For a scalar this is the even reflection; vector fields (the Euler
    /// solver's normal momentum) flip sign on top of it. On an axis with
    /// fewer cells than ghost layers the outer ghosts repeat the far cell.
    Reflecting,
}

/// A uniform Cartesian mesh of `n[d]` cells on `[lo[d], hi[d]]` in `D`
/// dimensions (1, 2 or 3). Cell (i, j, k) has centre lo + (i + ½) Δx.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Mesh<const D: usize> {
    n: [usize; D],
    lo: [f64; D],
    hi: [f64; D],
    dx: [f64; D],
}

/// Largest number of cells a mesh may hold, and of stored values (ghosts
/// included) a field may allocate: keeps index arithmetic far from
/// overflow and a typo from allocating the machine.
pub const MAX_CELLS: usize = 1 << 34;

impl<const D: usize> Mesh<D> {
    /// A mesh of `n` cells per axis on the box [lo, hi]. Every axis needs
    /// at least one cell and a finite extent hi > lo.
    pub fn new(n: [usize; D], lo: [f64; D], hi: [f64; D]) -> Result<Self, MeshError> {
        if !(1..=3).contains(&D) {
            return Err(MeshError::Dimension(D));
        }
        let mut dx = [0.0; D];
        let mut total: usize = 1;
        for d in 0..D {
            if n[d] == 0 {
                return Err(MeshError::Cells { axis: d, n: n[d] });
            }
            total = total.saturating_mul(n[d]);
            let width = hi[d] - lo[d];
            if !(lo[d].is_finite() && hi[d].is_finite() && width > 0.0 && width.is_finite()) {
                return Err(MeshError::Extent {
                    axis: d,
                    lo: lo[d],
                    hi: hi[d],
                });
            }
            dx[d] = width / n[d] as f64;
            if !(dx[d] > 0.0) {
                return Err(MeshError::Extent {
                    axis: d,
                    lo: lo[d],
                    hi: hi[d],
                });
            }
        }
        if total > MAX_CELLS {
            return Err(MeshError::TooManyCells {
                cells: total,
                max: MAX_CELLS,
            });
        }
        Ok(Self { n, lo, hi, dx })
    }

    /// The mesh of one block of this one: `n` cells from cell `offset` on,
    /// with this mesh's cell widths to the bit (a block's solver must take
    /// the same Δx as the whole mesh's; see [`crate::Decomposition`]). Its
    /// corners are lo + offset·Δx and lo + (offset + n)·Δx.
    pub fn block(&self, offset: [usize; D], n: [usize; D]) -> Result<Self, MeshError> {
        for d in 0..D {
            if n[d] == 0 || offset[d] + n[d] > self.n[d] {
                return Err(MeshError::Decomposition(format!(
                    "block of {n:?} cells at {offset:?} does not fit a mesh of {:?}",
                    self.n
                )));
            }
        }
        let lo = std::array::from_fn(|d| self.lo[d] + offset[d] as f64 * self.dx[d]);
        let hi = std::array::from_fn(|d| self.lo[d] + (offset[d] + n[d]) as f64 * self.dx[d]);
        Ok(Self {
            n,
            lo,
            hi,
            dx: self.dx,
        })
    }

    /// The unit box [0, 1]^D with `n` cells per axis.
    pub fn unit(n: usize) -> Result<Self, MeshError> {
        Self::new([n; D], [0.0; D], [1.0; D])
    }

    /// Cells per axis.
    pub fn n(&self) -> [usize; D] {
        self.n
    }
    /// Lower corner.
    pub fn lo(&self) -> [f64; D] {
        self.lo
    }
    /// Upper corner.
    pub fn hi(&self) -> [f64; D] {
        self.hi
    }
    /// Cell widths Δx_d.
    pub fn dx(&self) -> [f64; D] {
        self.dx
    }
    /// Total number of cells.
    pub fn cells(&self) -> usize {
        self.n.iter().product()
    }
    /// Volume (length, area) of one cell.
    pub fn cell_volume(&self) -> f64 {
        self.dx.iter().product()
    }
    /// Centre of cell `idx`.
    pub fn centre(&self, idx: [usize; D]) -> [f64; D] {
        std::array::from_fn(|d| self.lo[d] + (idx[d] as f64 + 0.5) * self.dx[d])
    }
    /// The cell's multi-index for a flat interior index (x fastest).
    pub fn unflatten(&self, mut flat: usize) -> [usize; D] {
        let mut idx = [0; D];
        for d in 0..D {
            idx[d] = flat % self.n[d];
            flat /= self.n[d];
        }
        idx
    }
}

/// A scalar on the cells of a mesh, stored with `ghosts` layers of ghost
/// cells on every side of every axis: row-major with x fastest, so a line
/// along x is contiguous. Interior cell `idx` lives at
/// `Σ_d (idx[d] + ghosts) stride[d]`.
#[derive(Debug, Clone, PartialEq)]
pub struct Field<const D: usize> {
    mesh: Mesh<D>,
    ghosts: usize,
    dims: [usize; D],
    strides: [usize; D],
    data: Vec<f64>,
}

impl<const D: usize> Field<D> {
    /// A field of zeros with `ghosts` ghost layers (1 to 8).
    pub fn zeros(mesh: Mesh<D>, ghosts: usize) -> Result<Self, MeshError> {
        if !(1..=8).contains(&ghosts) {
            return Err(MeshError::Ghosts(ghosts));
        }
        let dims: [usize; D] = std::array::from_fn(|d| mesh.n[d] + 2 * ghosts);
        let mut strides = [1; D];
        for d in 1..D {
            strides[d] = strides[d - 1] * dims[d - 1];
        }
        // The storage, ghosts included, must stay within the cell limit.
        let len = dims
            .iter()
            .try_fold(1usize, |acc, &n| acc.checked_mul(n))
            .filter(|&len| len <= MAX_CELLS)
            .ok_or(MeshError::TooManyCells {
                cells: dims.iter().fold(1usize, |a, &n| a.saturating_mul(n)),
                max: MAX_CELLS,
            })?;
        Ok(Self {
            mesh,
            ghosts,
            dims,
            strides,
            data: vec![0.0; len],
        })
    }

    /// A field whose cell values are `f(centre)` (point values; for
    /// high-order convergence studies give cell averages with
    /// [`Field::from_interior`]).
    pub fn from_fn(
        mesh: Mesh<D>,
        ghosts: usize,
        f: impl Fn([f64; D]) -> f64,
    ) -> Result<Self, MeshError> {
        let mut field = Self::zeros(mesh, ghosts)?;
        for flat in 0..mesh.cells() {
            let idx = mesh.unflatten(flat);
            let o = field.offset(idx);
            field.data[o] = f(mesh.centre(idx));
        }
        field.check_finite()?;
        Ok(field)
    }

    /// A field from interior values in row-major order, x fastest
    /// (`values.len()` must equal the number of cells; values must be finite).
    pub fn from_interior(mesh: Mesh<D>, ghosts: usize, values: &[f64]) -> Result<Self, MeshError> {
        if values.len() != mesh.cells() {
            return Err(MeshError::Length {
                what: "interior values",
                got: values.len(),
                expected: mesh.cells(),
            });
        }
        let mut field = Self::zeros(mesh, ghosts)?;
        field.set_interior(values)?;
        Ok(field)
    }

    /// Overwrites the interior from values in row-major order, x fastest.
    pub fn set_interior(&mut self, values: &[f64]) -> Result<(), MeshError> {
        if values.len() != self.mesh.cells() {
            return Err(MeshError::Length {
                what: "interior values",
                got: values.len(),
                expected: self.mesh.cells(),
            });
        }
        let n0 = self.mesh.n[0];
        for (row, chunk) in values.chunks(n0).enumerate() {
            let start = self.row_start(row);
            self.data[start..start + n0].copy_from_slice(chunk);
        }
        self.check_finite()
    }

    /// The interior values in row-major order, x fastest.
    pub fn interior(&self) -> Vec<f64> {
        let n0 = self.mesh.n[0];
        let mut out = Vec::with_capacity(self.mesh.cells());
        for row in 0..self.rows() {
            let start = self.row_start(row);
            out.extend_from_slice(&self.data[start..start + n0]);
        }
        out
    }

    /// The mesh.
    pub fn mesh(&self) -> &Mesh<D> {
        &self.mesh
    }
    /// Ghost layers per side.
    pub fn ghosts(&self) -> usize {
        self.ghosts
    }
    /// Strides of the flat storage per axis.
    pub fn strides(&self) -> [usize; D] {
        self.strides
    }
    /// Extents of the storage per axis (cells plus ghosts).
    pub fn dims(&self) -> [usize; D] {
        self.dims
    }
    /// The flat storage, ghosts included.
    pub fn data(&self) -> &[f64] {
        &self.data
    }
    /// The flat storage, mutable (ghosts are refilled before every use).
    pub fn data_mut(&mut self) -> &mut [f64] {
        &mut self.data
    }

    /// The storage vector itself, for swapping in a step's result.
    pub(crate) fn data_mut_vec(&mut self) -> &mut Vec<f64> {
        &mut self.data
    }

    /// Flat offset of interior cell `idx`.
    pub fn offset(&self, idx: [usize; D]) -> usize {
        (0..D)
            .map(|d| (idx[d] + self.ghosts) * self.strides[d])
            .sum()
    }

    /// Value of interior cell `idx`.
    pub fn get(&self, idx: [usize; D]) -> f64 {
        self.data[self.offset(idx)]
    }

    /// Number of interior rows (lines along x).
    pub(crate) fn rows(&self) -> usize {
        self.mesh.n[1..].iter().product()
    }

    /// Flat offset of the first interior cell of interior row `row`.
    pub(crate) fn row_start(&self, mut row: usize) -> usize {
        let mut o = self.ghosts;
        for d in 1..D {
            o += (row % self.mesh.n[d] + self.ghosts) * self.strides[d];
            row /= self.mesh.n[d];
        }
        o
    }

    /// The interior multi-index of a flat storage offset (None for ghosts).
    pub fn cell_of_offset(&self, mut offset: usize) -> Option<[usize; D]> {
        let mut idx = [0; D];
        for d in 0..D {
            let k = offset % self.dims[d];
            offset /= self.dims[d];
            if k < self.ghosts || k >= self.ghosts + self.mesh.n[d] {
                return None;
            }
            idx[d] = k - self.ghosts;
        }
        Some(idx)
    }

    /// The interior cell nearest to a storage offset (the cell itself for
    /// an interior offset, the edge cell a ghost copies otherwise).
    pub fn nearest_cell(&self, mut offset: usize) -> [usize; D] {
        let mut idx = [0; D];
        for d in 0..D {
            let k = offset % self.dims[d];
            offset /= self.dims[d];
            idx[d] = k.saturating_sub(self.ghosts).min(self.mesh.n[d] - 1);
        }
        idx
    }

    /// Σ u ΔV over the interior (the conserved "mass"), summed row by row
    /// in a fixed order so the result does not depend on threads.
    pub fn total(&self) -> f64 {
        let n0 = self.mesh.n[0];
        let mut s = 0.0;
        for row in 0..self.rows() {
            let start = self.row_start(row);
            s += self.data[start..start + n0].iter().sum::<f64>();
        }
        s * self.mesh.cell_volume()
    }

    /// Largest |u| over the interior.
    pub fn max_abs(&self) -> f64 {
        self.fold_interior(0.0, |m, v| m.max(v.abs()))
    }
    /// Smallest value over the interior.
    pub fn min(&self) -> f64 {
        self.fold_interior(f64::INFINITY, f64::min)
    }
    /// Largest value over the interior.
    pub fn max(&self) -> f64 {
        self.fold_interior(f64::NEG_INFINITY, f64::max)
    }

    fn fold_interior(&self, init: f64, f: impl Fn(f64, f64) -> f64) -> f64 {
        let n0 = self.mesh.n[0];
        let mut acc = init;
        for row in 0..self.rows() {
            let start = self.row_start(row);
            for &v in &self.data[start..start + n0] {
                acc = f(acc, v);
            }
        }
        acc
    }

    /// Total variation Σ_d Σ |u_{i+1} − u_i| over interior neighbours,
    /// plus the wrap-around pair on periodic axes.
    pub fn total_variation(&self, boundaries: &[Boundary; D]) -> f64 {
        let mut tv = 0.0;
        for flat in 0..self.mesh.cells() {
            let idx = self.mesh.unflatten(flat);
            let o = self.offset(idx);
            for d in 0..D {
                let next = if idx[d] + 1 < self.mesh.n[d] {
                    o + self.strides[d]
                } else if boundaries[d] == Boundary::Periodic {
                    o + self.strides[d] - self.mesh.n[d] * self.strides[d]
                } else {
                    continue;
                };
                tv += (self.data[next] - self.data[o]).abs();
            }
        }
        tv
    }

    /// Refuses non-finite interior values, naming the first such cell.
    pub(crate) fn check_finite(&self) -> Result<(), MeshError> {
        for flat in 0..self.mesh.cells() {
            let idx = self.mesh.unflatten(flat);
            let v = self.get(idx);
            if !v.is_finite() {
                return Err(MeshError::NonFiniteValue {
                    cell: idx.to_vec(),
                    value: v,
                });
            }
        }
        Ok(())
    }

    /// Fills the ghost layers from the interior by the boundary of each
    /// axis. Axes are filled in order over the full extent of the axes
    /// before them, so edge and corner ghosts are consistent.
    pub fn fill_ghosts(&mut self, boundaries: &[Boundary; D]) {
        fill_ghosts(
            &mut self.data,
            1,
            &self.mesh.n,
            &self.dims,
            &self.strides,
            self.ghosts,
            boundaries,
            false,
            &[[false; 2]; D],
        );
    }
}

/// The interior cells (coordinates along the axis, ghosts counted) that
/// ghost layer k (0 next to the interior) copies below and above an axis of
/// `nd` cells with `g` ghost layers, and whether a reflecting wall flips the
/// normal component. Sources are always interior, so the order in which an
/// axis's ghosts are filled does not matter.
#[inline]
pub(crate) fn ghost_sources(b: Boundary, g: usize, nd: usize, k: usize) -> (usize, usize, bool) {
    match b {
        Boundary::Periodic => (g + nd - 1 - k % nd, g + k % nd, false),
        Boundary::Outflow => (g, g + nd - 1, false),
        Boundary::Reflecting => {
            let k = k.min(nd - 1);
            (g + k, g + nd - 1 - k, true)
        }
    }
}

/// Ghost filling on raw storage, shared by scalar fields (`nvar` = 1) and
/// the Euler solver's cell-major state (`nvar` = D + 2). With
/// `flip_normal`, a reflecting wall on axis d also negates component
/// 1 + d of each ghost (the momentum normal to the wall). The sides marked
/// in `skip` (axis, then 0 below and 1 above) are left alone: another block
/// of the mesh lies there (see `crate::halo`).
#[allow(clippy::too_many_arguments)]
pub(crate) fn fill_ghosts<const D: usize>(
    data: &mut [f64],
    nvar: usize,
    n: &[usize; D],
    dims: &[usize; D],
    strides: &[usize; D],
    g: usize,
    boundaries: &[Boundary; D],
    flip_normal: bool,
    skip: &[[bool; 2]; D],
) {
    for d in 0..D {
        let s = strides[d];
        let nd = n[d];
        // Every line along axis d: all offsets whose coordinate on d is 0.
        let lines: usize = dims.iter().product::<usize>() / dims[d];
        for line in 0..lines {
            // Decompose `line` over the other axes.
            let mut rest = line;
            let mut base = 0;
            for e in 0..D {
                if e == d {
                    continue;
                }
                base += (rest % dims[e]) * strides[e];
                rest /= dims[e];
            }
            for k in 0..g {
                let lo_ghost = base + (g - 1 - k) * s;
                let hi_ghost = base + (g + nd + k) * s;
                let (lo, hi, flip) = ghost_sources(boundaries[d], g, nd, k);
                let (lo_src, hi_src, flip) = (base + lo * s, base + hi * s, flip && flip_normal);
                for (side, dst, src) in [(0, lo_ghost, lo_src), (1, hi_ghost, hi_src)] {
                    if skip[d][side] {
                        continue;
                    }
                    for v in 0..nvar {
                        data[dst * nvar + v] = data[src * nvar + v];
                    }
                    if flip {
                        data[dst * nvar + 1 + d] = -data[dst * nvar + 1 + d];
                    }
                }
            }
        }
    }
}
