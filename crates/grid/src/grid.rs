//! The neighbour grid: a hierarchy of nested cell grids over one
//! Morton-ordered particle array.

use crate::morton::{decode, encode, spread};
use crate::{GridError, SimBox};
use nalgebra::SVector;
use rayon::prelude::*;

/// Ratio of the cell width at the query level to the search radius: a query
/// of reach R scans the finest level whose cells are at least κR wide, so
/// it visits 3 or 4 cells per axis when κ = 1. Measured on the 3-D uniform
/// sweep of the bench (N = 1e5, ~58 neighbours, one thread): κ = 1/2 halves
/// the distance evaluations (2.9 instead of 6.2 per neighbour) but takes
/// 1.4 µs per query against 1.0 µs, the extra cell look-ups costing more
/// than the candidates they save; pruning the children of κ = 1 cells
/// instead was slower for the same reason.
const KAPPA: f64 = 1.0;

/// Particles per cell of the dense offset table on average (at least): the
/// table then costs at most 4/DENSE_FILL bytes per particle.
const DENSE_FILL: usize = 2;

/// A cell-linked-list neighbour grid for fixed-radius queries with a
/// per-particle radius, in a box periodic or open per axis.
///
/// # Strategy for variable radii
/// Level ℓ divides the box into 2^ℓ cells per axis. All particles are sorted
/// once by their Morton key at the finest level needed (cells at least
/// κ·min R wide); because Morton keys nest, every cell at every coarser level
/// is a contiguous run of that one array. A query of reach R scans the
/// level whose cells are about R/2 wide, so a particle with a large radius
/// in a sparse region looks at a few large cells and a particle with a small
/// radius in a dense region at a few small ones: the work per query stays a
/// small multiple of its own neighbour count however much h varies across
/// the box (see the test `variable_h_work_stays_proportional`). Cell runs
/// are found in O(1) from a dense offset table at level ℓ_d (about N/2
/// cells); finer cells are found by binary search of the Morton sub-keys
/// inside their level-ℓ_d parent.
///
/// Symmetric queries (|r_ij| < max(r_i, r_j)) also need the particles j
/// whose own radius reaches i. Each cell at levels ≤ ℓ_d stores the largest
/// reach in it; the query starts at the level of the largest reach in the
/// box and descends only into cells whose largest reach can touch i.
///
/// # Memory
/// Beyond the caller's positions: 4 bytes per particle for the cell-order
/// index, ≤ 2 bytes for the offset table, ≤ 2.3 bytes for the pyramid of
/// largest reaches (f32), and 4 more for the Morton sub-keys only when radii
/// vary enough to need levels finer than ℓ_d. See [`NeighbourGrid::bytes`].
///
/// # Verlet skin
/// Built with a skin s, the grid answers queries exactly for positions that
/// moved, and radii that grew, by a total of at most s since the build
/// (see [`crate::Skin`]); the distance test always uses the positions and
/// radii passed to the query.
#[derive(Debug, Clone)]
pub struct NeighbourGrid<const D: usize> {
    simbox: SimBox<D>,
    n: usize,
    /// Period per axis, 0 on open axes.
    period: [f64; D],
    origin: [f64; D],
    extent: [f64; D],
    skin: f64,
    level_max: u32,
    level_dense: u32,
    /// Particle indices in cell (Morton) order.
    order: Vec<u32>,
    /// Whether `order` is the identity (particles numbered in cell order):
    /// scans then read positions as contiguous runs.
    identity: bool,
    /// Morton key below the dense level, aligned with `order`; empty when
    /// `level_max == level_dense`.
    sub: Vec<u32>,
    /// Start of each dense cell's run in `order`, plus the end.
    offsets: Vec<u32>,
    /// Largest reach (radius + skin, rounded up) per cell, levels 0..=ℓ_d.
    reach_max: Vec<Vec<f32>>,
}

/// The cells of one query at one level: first unwrapped coordinate and
/// count per axis.
#[derive(Clone, Copy)]
struct Stencil<const D: usize> {
    level: u32,
    start: [i64; D],
    count: [i64; D],
}

/// A query point: its position, its offset from the grid origin, and the
/// periodic axes on which the stencil covers the whole box (there the image
/// is chosen per pair; everywhere else per cell).
#[derive(Clone, Copy)]
struct Probe<const D: usize> {
    x: SVector<f64, D>,
    rel: [f64; D],
    full: [bool; D],
    any_full: bool,
}

/// A stencil cell, located: wrapped coordinates, the periodic image shift
/// (x_i − x_j − shift is the separation of the nearest image), and the
/// squared distance from the query point.
#[derive(Clone, Copy)]
struct Located<const D: usize> {
    cell: [u32; D],
    /// Morton key of `cell` at its level.
    key: u64,
    shift: SVector<f64, D>,
    d2: f64,
}

/// Candidates per pass of the two-pass scan.
const CHUNK: usize = 32;

/// Scratch space of the two-pass scan.
struct ScanBuf<const D: usize> {
    idx: [u32; CHUNK],
    sep: [SVector<f64, D>; CHUNK],
    d2: [f64; CHUNK],
}

impl<const D: usize> ScanBuf<D> {
    #[inline(always)]
    fn new() -> Self {
        Self {
            idx: [0; CHUNK],
            sep: [SVector::zeros(); CHUNK],
            d2: [0.0; CHUNK],
        }
    }
}

/// Most pairs a [`PairChunk`] holds: two scan chunks, so the accepted
/// candidates of one more scan chunk always fit after those it holds.
pub const PAIR_CHUNK: usize = 2 * CHUNK;

/// One particle's pairs handed over together by
/// [`CellPairs::after_chunks`], in structure-of-arrays form: the
/// neighbours' indices, the separations r_i − r_j axis by axis and the
/// distances |r_ij|, each a slice of [`PairChunk::len`] entries. A pair
/// loop evaluates its kernel over these slices in a loop without branches
/// or index look-ups, which the compiler vectorises, before the scalar
/// part that reads the neighbours' fields and adds to their sums.
#[derive(Debug, Clone)]
pub struct PairChunk<const D: usize> {
    len: usize,
    j: [u32; PAIR_CHUNK],
    dx: [[f64; PAIR_CHUNK]; D],
    /// |r_ij|², made |r_ij| by [`PairChunk::emit_squared`].
    r: [f64; PAIR_CHUNK],
}

impl<const D: usize> PairChunk<D> {
    fn new() -> Self {
        Self {
            len: 0,
            j: [0; PAIR_CHUNK],
            dx: [[0.0; PAIR_CHUNK]; D],
            r: [0.0; PAIR_CHUNK],
        }
    }

    /// Pairs held.
    #[inline(always)]
    pub fn len(&self) -> usize {
        self.len
    }

    /// Whether no pair is held.
    #[inline(always)]
    pub fn is_empty(&self) -> bool {
        self.len == 0
    }

    /// The neighbours' particle indices.
    #[inline(always)]
    pub fn j(&self) -> &[u32] {
        &self.j[..self.len]
    }

    /// Component `axis` of the separations r_i − r_j (nearest image).
    ///
    /// # Panics
    /// If `axis` ≥ D.
    #[inline(always)]
    pub fn dx(&self, axis: usize) -> &[f64] {
        &self.dx[axis][..self.len]
    }

    /// The distances |r_ij|.
    #[inline(always)]
    pub fn r(&self) -> &[f64] {
        &self.r[..self.len]
    }

    /// The separation r_i − r_j of pair `k`.
    ///
    /// # Panics
    /// If `k` ≥ [`PairChunk::len`].
    #[inline(always)]
    pub fn separation(&self, k: usize) -> SVector<f64, D> {
        assert!(k < self.len, "pair {k} of a chunk of {}", self.len);
        SVector::from_fn(|a, _| self.dx[a][k])
    }

    /// Hands the pairs, their `r` still squared, to `f` with distances,
    /// and empties the chunk.
    #[inline(always)]
    fn emit_squared(&mut self, f: &mut impl FnMut(&PairChunk<D>)) {
        // Over the chunk at once: vectorised square roots.
        for r in &mut self.r[..self.len] {
            *r = r.sqrt();
        }
        f(self);
        self.len = 0;
    }
}

/// The bounding box and largest radius of every dense cell's particles at
/// one set of positions and radii (see [`NeighbourGrid::pruned`]). Stored
/// as f32 rounded outwards, so a box is never smaller than its particles'
/// and pruning by it never drops a neighbour.
#[derive(Debug, Clone)]
struct Bounds<const D: usize> {
    lo: Vec<[f32; D]>,
    hi: Vec<[f32; D]>,
    r_max: Vec<f32>,
    /// How far any dense cell's box reaches past the cell's own extent
    /// (the particles' motion since the build).
    spill: f64,
    /// The largest radius.
    r_top: f64,
}

#[inline(always)]
fn round_down_f32(x: f64) -> f32 {
    let f = x as f32;
    if (f as f64) > x {
        f.next_down()
    } else {
        f
    }
}

/// Most dense cells tested one by one inside a coarser stencil cell; a
/// coarser cell is scanned whole (as without bounds).
const MAX_CHILDREN: usize = 64;

/// Most cells per axis in a stencil handled by the table-driven loop:
/// ⌈2/κ⌉ + 2 for any query at its own level.
const MAX_SPAN: usize = 8;

#[inline(always)]
fn round_up_f32(x: f64) -> f32 {
    let f = x as f32;
    if (f as f64) < x {
        f.next_up()
    } else {
        f
    }
}

/// Largest level usable for Morton keys in D dimensions.
pub(crate) const fn max_bits(d: usize) -> u32 {
    match d {
        1 | 2 => 31,
        3 => 21,
        _ => (63 / d) as u32,
    }
}

/// The finest level, at most `cap`, whose cells of a grid of `extent` are
/// at least κ·reach wide on every axis.
fn level_for<const D: usize>(extent: &[f64; D], reach: f64, cap: u32) -> u32 {
    let e_min = extent.iter().copied().fold(f64::INFINITY, f64::min);
    let mut level = 0;
    let mut w = e_min;
    while level < cap && 0.5 * w >= KAPPA * reach {
        w *= 0.5;
        level += 1;
    }
    level
}

/// What a grid's layout depends on, taken from one set of particles
/// ([`GridSummary::of`]). Summaries merge exactly ([`GridSummary::merge`]:
/// a sum and minima and maxima), so ranks that each summarise their own
/// particles and merge the summaries (an MPI all-reduce) all get the
/// summary, and from it the [`GridLayout`], of every rank's particles
/// together: the layout [`NeighbourGrid::build`] gives the whole set.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GridSummary<const D: usize> {
    /// The number of particles.
    pub count: u64,
    /// The smallest positive reach (radius plus skin); ∞ if none.
    pub reach_min: f64,
    /// The largest reach; 0 if none.
    pub reach_max: f64,
    /// The smallest coordinate per open axis (the grid spans the particles
    /// there); ∞ on a periodic axis (the box is the span) or without
    /// particles.
    pub lo: [f64; D],
    /// The largest coordinate per open axis; −∞ on a periodic axis or
    /// without particles.
    pub hi: [f64; D],
}

/// Where a grid's cells lie and how fine they go: the origin and extent of
/// its root cell and its finest and dense-table levels.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GridLayout<const D: usize> {
    origin: [f64; D],
    extent: [f64; D],
    level_max: u32,
    level_dense: u32,
    /// The largest reach (radius plus skin) of the set, rounded up to f32:
    /// the top of the grid's reach pyramid, which sets the stencil of a
    /// symmetric query.
    reach_top: f32,
}

impl<const D: usize> GridLayout<D> {
    /// The root cell's lower corner.
    pub fn origin(&self) -> [f64; D] {
        self.origin
    }
    /// The root cell's extent per axis.
    pub fn extent(&self) -> [f64; D] {
        self.extent
    }
    /// The levels: (finest, dense-table level).
    pub fn levels(&self) -> (u32, u32) {
        (self.level_max, self.level_dense)
    }

    /// The (dense-table, finer) keys of the cell a build in this layout
    /// bins position `x` in (a position beyond an open axis's extent goes
    /// to the edge cell). A build orders particles by them, ties in the
    /// particles' order: a distributed run cuts its particles along the
    /// dense keys, so each dense cell lies on one rank.
    #[inline]
    pub fn cell_keys(&self, x: &SVector<f64, D>) -> (u32, u32) {
        let shift = self.level_max - self.level_dense;
        let cells_axis = 1u64 << self.level_max;
        let sub_mask = (1u32 << shift) - 1;
        let mut c = [0u32; D];
        for a in 0..D {
            let u = (x[a] - self.origin[a]) / self.extent[a] * cells_axis as f64;
            c[a] = (u.max(0.0) as u64).min(cells_axis - 1) as u32;
        }
        let dense = encode::<D>(&c.map(|v| v >> shift)) as u32;
        let sub = encode::<D>(&c.map(|v| v & sub_mask)) as u32;
        (dense, sub)
    }
}

impl<const D: usize> GridSummary<D> {
    /// The summary of no particles (the identity of [`GridSummary::merge`]).
    pub fn empty() -> Self {
        GridSummary {
            count: 0,
            reach_min: f64::INFINITY,
            reach_max: 0.0,
            lo: [f64::INFINITY; D],
            hi: [f64::NEG_INFINITY; D],
        }
    }

    /// Checks `positions` and `radii` as [`NeighbourGrid::build`] does and
    /// summarises them.
    ///
    /// # Errors
    /// As [`NeighbourGrid::build`].
    pub fn of(
        simbox: &SimBox<D>,
        positions: &[SVector<f64, D>],
        radii: &[f64],
        skin: f64,
    ) -> Result<Self, GridError> {
        let n = positions.len();
        if radii.len() != n {
            return Err(GridError::LengthMismatch {
                positions: n,
                radii: radii.len(),
            });
        }
        if n >= u32::MAX as usize {
            return Err(GridError::TooManyParticles { count: n });
        }
        if !(skin.is_finite() && skin >= 0.0) {
            return Err(GridError::InvalidSkin { value: skin });
        }
        simbox.check(positions)?;
        let mut r_min = f64::INFINITY;
        let mut r_max = 0.0_f64;
        let mut i_max = 0;
        for (particle, &r) in radii.iter().enumerate() {
            if !(r.is_finite() && r >= 0.0) {
                return Err(GridError::InvalidRadius { particle, value: r });
            }
            let reach = r + skin;
            if reach > 0.0 {
                r_min = r_min.min(reach);
            }
            if reach > r_max {
                r_max = reach;
                i_max = particle;
            }
        }
        for axis in 0..D {
            if let Some(l) = simbox.period(axis) {
                if r_max >= 0.5 * l {
                    return Err(GridError::RadiusTooLarge {
                        particle: i_max,
                        radius: r_max,
                        axis,
                        half: 0.5 * l,
                    });
                }
            }
        }
        // The span only where the layout uses it: a periodic box costs no
        // pass over the positions.
        let mut lo = [f64::INFINITY; D];
        let mut hi = [f64::NEG_INFINITY; D];
        for a in (0..D).filter(|&a| simbox.period(a).is_none()) {
            for x in positions {
                lo[a] = lo[a].min(x[a]);
                hi[a] = hi[a].max(x[a]);
            }
        }
        Ok(GridSummary {
            count: n as u64,
            reach_min: r_min,
            reach_max: r_max,
            lo,
            hi,
        })
    }

    /// The summary of both sets together.
    pub fn merge(&self, other: &Self) -> Self {
        GridSummary {
            count: self.count + other.count,
            reach_min: self.reach_min.min(other.reach_min),
            reach_max: self.reach_max.max(other.reach_max),
            lo: std::array::from_fn(|a| self.lo[a].min(other.lo[a])),
            hi: std::array::from_fn(|a| self.hi[a].max(other.hi[a])),
        }
    }

    /// The layout [`NeighbourGrid::build`] gives the summarised particles:
    /// the periodic box or the particles' span, a dense table as fine as
    /// its memory budget allows, and keys finer only where small radii need
    /// them.
    pub fn layout(&self, simbox: &SimBox<D>) -> GridLayout<D> {
        let n = self.count as usize;
        let r_max = self.reach_max;
        let mut origin = [0.0; D];
        let mut extent = [0.0; D];
        for a in 0..D {
            match simbox.axes()[a] {
                crate::Axis::Periodic { lo, hi } => {
                    origin[a] = lo;
                    extent[a] = hi - lo;
                }
                crate::Axis::Open => {
                    let span = self.hi[a] - self.lo[a];
                    origin[a] = if n == 0 { 0.0 } else { self.lo[a] };
                    // Pad so that the largest coordinate falls inside the
                    // last cell; a zero span gets one reach.
                    extent[a] = if span > 0.0 {
                        span * (1.0 + 1e-9)
                    } else if r_max > 0.0 {
                        r_max
                    } else {
                        1.0
                    };
                }
            }
        }
        let dense_cells = (n / DENSE_FILL).max(1);
        let mut level_dense = 0;
        while level_dense < max_bits(D) && (1usize << (D as u32 * (level_dense + 1))) <= dense_cells
        {
            level_dense += 1;
        }
        let wanted = if self.reach_min.is_finite() {
            level_for(&extent, self.reach_min, max_bits(D))
        } else {
            0
        };
        // The dense table is always as fine as its memory budget allows
        // (queries prune the children of their stencil cells with it); keys
        // go finer only where small radii need it, and the sub-keys below
        // the dense level must fit in 31 bits.
        GridLayout {
            origin,
            extent,
            level_max: wanted.max(level_dense).min(level_dense + 31 / D as u32),
            level_dense,
            reach_top: round_up_f32(r_max),
        }
    }
}

impl<const D: usize> NeighbourGrid<D> {
    /// Bins `positions` with search radii `radii` (and a Verlet `skin` ≥ 0
    /// added to every radius) into the grid.
    ///
    /// Errors name the particle and the coordinate: a NaN or infinite
    /// coordinate, a coordinate outside a periodic axis (positions are never
    /// wrapped silently: see [`SimBox::wrap`]), a negative or NaN radius, or
    /// a radius plus skin not below half a periodic box length.
    pub fn build(
        simbox: &SimBox<D>,
        positions: &[SVector<f64, D>],
        radii: &[f64],
        skin: f64,
    ) -> Result<Self, GridError> {
        let summary = GridSummary::of(simbox, positions, radii, skin)?;
        Ok(Self::bin_in(
            &summary.layout(simbox),
            simbox,
            positions,
            radii,
            skin,
        ))
    }

    /// [`NeighbourGrid::build`] in a given layout: the layout of a larger
    /// set of particles these are part of (one rank's particles and its
    /// halo, in the layout of every rank's together: [`GridSummary`]).
    /// With the particles in the larger set's relative order, each keeps
    /// its cell and its place in the cell, so a pair-once sweep over
    /// [`NeighbourGrid::pruned`] with the larger set's
    /// [`Pruned::pair_extent`] meets a particle's neighbours in the same
    /// order as the larger set's sweep does.
    ///
    /// A particle outside the layout's extent on an open axis is binned in
    /// the edge cell, as one that moved after a build (queries stay exact).
    ///
    /// # Errors
    /// As [`NeighbourGrid::build`].
    pub fn build_in(
        layout: &GridLayout<D>,
        simbox: &SimBox<D>,
        positions: &[SVector<f64, D>],
        radii: &[f64],
        skin: f64,
    ) -> Result<Self, GridError> {
        GridSummary::of(simbox, positions, radii, skin)?;
        Ok(Self::bin_in(layout, simbox, positions, radii, skin))
    }

    /// The layout this grid was built in.
    pub fn layout(&self) -> GridLayout<D> {
        GridLayout {
            origin: self.origin,
            extent: self.extent,
            level_max: self.level_max,
            level_dense: self.level_dense,
            reach_top: self
                .reach_max
                .first()
                .and_then(|top| top.first())
                .copied()
                .unwrap_or(0.0),
        }
    }

    /// The grid of checked input in `layout`.
    fn bin_in(
        layout: &GridLayout<D>,
        simbox: &SimBox<D>,
        positions: &[SVector<f64, D>],
        radii: &[f64],
        skin: f64,
    ) -> Self {
        let mut grid = NeighbourGrid {
            simbox: *simbox,
            n: positions.len(),
            period: std::array::from_fn(|a| simbox.period(a).unwrap_or(0.0)),
            origin: layout.origin,
            extent: layout.extent,
            skin,
            level_max: layout.level_max,
            level_dense: layout.level_dense,
            order: Vec::new(),
            sub: Vec::new(),
            offsets: Vec::new(),
            reach_max: Vec::new(),
            identity: false,
        };
        grid.bin(positions, radii);
        // A symmetric query's stencil follows the largest reach: the whole
        // set's, so that a rank's queries walk the cells in its order (for
        // the whole set itself this is the pyramid's own top).
        let top = &mut grid.reach_max[0][0];
        *top = top.max(layout.reach_top);
        grid
    }

    /// Counting sort into the dense cells, then Morton order inside them.
    fn bin(&mut self, positions: &[SVector<f64, D>], radii: &[f64]) {
        let shift = self.level_max - self.level_dense;
        // Keys in parallel: (dense key, sub-key).
        let layout = self.layout();
        let keys: Vec<(u32, u32)> = positions
            .par_iter()
            .with_min_len(4096)
            .map(|x| layout.cell_keys(x))
            .collect();
        // O(N) counting sort into CSR arrays.
        let n_dense = 1usize << (D as u32 * self.level_dense);
        let mut offsets = vec![0u32; n_dense + 1];
        for &(k, _) in &keys {
            offsets[k as usize + 1] += 1;
        }
        for c in 0..n_dense {
            offsets[c + 1] += offsets[c];
        }
        let mut fill = offsets.clone();
        let mut order = vec![0u32; self.n];
        for (i, &(k, _)) in keys.iter().enumerate() {
            let slot = &mut fill[k as usize];
            order[*slot as usize] = i as u32;
            *slot += 1;
        }
        if shift > 0 {
            // Morton order below the dense level, cell by cell, in parallel.
            let mut pairs: Vec<(u32, u32)> =
                order.iter().map(|&i| (keys[i as usize].1, i)).collect();
            let mut slices = Vec::with_capacity(n_dense);
            let mut rest: &mut [(u32, u32)] = &mut pairs;
            for c in 0..n_dense {
                let len = (offsets[c + 1] - offsets[c]) as usize;
                let (head, tail) = rest.split_at_mut(len);
                if len > 1 {
                    slices.push(head);
                }
                rest = tail;
            }
            slices.par_iter_mut().for_each(|s| s.sort_unstable());
            self.sub = pairs.iter().map(|p| p.0).collect();
            order = pairs.iter().map(|p| p.1).collect();
        }
        // Largest reach per dense cell, then up the pyramid.
        let skin = self.skin;
        let dense: Vec<f32> = (0..n_dense)
            .into_par_iter()
            .with_min_len(1024)
            .map(|c| {
                let run = &order[offsets[c] as usize..offsets[c + 1] as usize];
                let r = run
                    .iter()
                    .fold(0.0_f64, |m, &j| m.max(radii[j as usize] + skin));
                round_up_f32(r)
            })
            .collect();
        let mut pyramid = vec![dense];
        while pyramid.len() <= self.level_dense as usize {
            let child = pyramid.last().expect("non-empty");
            let parent: Vec<f32> = child
                .chunks(1 << D)
                .map(|ch| ch.iter().copied().fold(0.0, f32::max))
                .collect();
            pyramid.push(parent);
        }
        pyramid.reverse();
        self.reach_max = pyramid;
        self.offsets = offsets;
        self.identity = order.iter().enumerate().all(|(k, &i)| k == i as usize);
        self.order = order;
    }

    /// Number of particles binned.
    pub fn len(&self) -> usize {
        self.n
    }

    /// Whether the grid holds no particles.
    pub fn is_empty(&self) -> bool {
        self.n == 0
    }

    /// The box the grid was built for.
    pub fn simbox(&self) -> &SimBox<D> {
        &self.simbox
    }

    /// The Verlet skin added to every radius.
    pub fn skin(&self) -> f64 {
        self.skin
    }

    /// Particle indices in cell order: reorder the caller's arrays by it
    /// (`new[k] = old[order[k]]`, see [`NeighbourGrid::reorder`]) and
    /// rebuild, and the pair loops then walk memory nearly sequentially.
    pub fn order(&self) -> &[u32] {
        &self.order
    }

    /// Makes the grid answer for particles renumbered into its cell order
    /// (particle k is the one it held at `order[k]`): returns the old
    /// order, the permutation to apply to the caller's arrays, or `None`
    /// when the order is already the identity. Cells, keys and reaches
    /// belong to the slots of the order, so only the order changes.
    pub(crate) fn renumber(&mut self) -> Option<Vec<u32>> {
        if self.identity {
            return None;
        }
        self.identity = true;
        let identity = (0..self.n as u32).collect();
        Some(std::mem::replace(&mut self.order, identity))
    }

    /// `data` permuted into cell order.
    pub fn reorder<T: Clone>(&self, data: &[T]) -> Vec<T> {
        permuted(data, &self.order)
    }

    /// The grid levels in use: (finest, dense-table level).
    pub fn levels(&self) -> (u32, u32) {
        (self.level_max, self.level_dense)
    }

    /// Bytes held by the grid beyond the caller's positions and radii.
    pub fn bytes(&self) -> usize {
        4 * (self.order.len() + self.sub.len() + self.offsets.len())
            + 4 * self.reach_max.iter().map(Vec::len).sum::<usize>()
    }

    /// The finest level whose cells are at least κ·reach wide on every
    /// axis (never finer than the keys resolve).
    #[inline]
    fn level_for(&self, reach: f64) -> u32 {
        level_for(&self.extent, reach, self.level_max)
    }

    /// The cells that a ball of radius `reach` around `x` can touch at
    /// `level`: per axis the first unwrapped coordinate and the count, and
    /// which periodic axes it covers whole.
    #[inline(always)]
    fn stencil(&self, x: &SVector<f64, D>, reach: f64, level: u32) -> (Stencil<D>, Probe<D>) {
        let n = 1i64 << level;
        let mut start = [0i64; D];
        let mut count = [0i64; D];
        let mut probe = Probe {
            x: *x,
            rel: std::array::from_fn(|a| x[a] - self.origin[a]),
            full: [false; D],
            any_full: false,
        };
        for a in 0..D {
            let inv_w = n as f64 / self.extent[a];
            let u = probe.rel[a] * inv_w;
            let lo = (u - reach * inv_w).floor() as i64;
            let hi = (u + reach * inv_w).floor() as i64;
            if self.period[a] > 0.0 {
                if hi - lo + 1 >= n {
                    start[a] = 0;
                    count[a] = n;
                    probe.full[a] = true;
                    probe.any_full = true;
                } else {
                    start[a] = lo;
                    count[a] = hi - lo + 1;
                }
            } else {
                let lo = lo.clamp(0, n - 1);
                let hi = hi.clamp(0, n - 1);
                start[a] = lo;
                count[a] = hi - lo + 1;
            }
        }
        (
            Stencil {
                level,
                start,
                count,
            },
            probe,
        )
    }

    /// Wraps the unwrapped cell `unw` at `level`, with its image shift and
    /// its squared distance from the probe. Distances use the unwrapped
    /// geometry, which is the nearest image whenever the stencil does not
    /// cover the whole axis; on axes it covers whole the distance is taken
    /// as 0 (no pruning) and the image is chosen per pair.
    #[inline(always)]
    fn locate(&self, p: &Probe<D>, level: u32, unw: &[i64; D]) -> Located<D> {
        let n = 1i64 << level;
        let inv_n = 1.0 / n as f64;
        let mut cell = [0u32; D];
        let mut shift = SVector::<f64, D>::zeros();
        let mut d2 = 0.0;
        for a in 0..D {
            let w = self.extent[a] * inv_n;
            if !p.full[a] {
                let c = unw[a] as f64 * w;
                let d = (c - p.rel[a]).max(p.rel[a] - c - w).max(0.0);
                d2 += d * d;
            } else {
                // The top stencil covered this periodic axis whole, so the
                // unwrapped geometry says nothing: take the distance to the
                // nearest image of the cell (children of a symmetric descent
                // must still be pruned along this axis).
                let nf = n as f64;
                let u = (p.rel[a] / w).rem_euclid(nf);
                let c = unw[a].rem_euclid(n) as f64;
                let d = if u >= c && u <= c + 1.0 {
                    0.0
                } else {
                    (c - u).rem_euclid(nf).min((u - c - 1.0).rem_euclid(nf))
                };
                d2 += (d * w) * (d * w);
            }
            let mut k = unw[a];
            if k < 0 {
                k += n;
                shift[a] = -self.period[a];
            } else if k >= n {
                k -= n;
                shift[a] = self.period[a];
            }
            cell[a] = k as u32;
        }
        Located {
            cell,
            key: encode::<D>(&cell),
            shift,
            d2,
        }
    }

    /// The run of `order` holding cell `c` (wrapped coordinates, Morton key
    /// `key`) at `level`.
    #[inline(always)]
    fn cell_run(&self, c: &[u32; D], key: u64, level: u32) -> (usize, usize) {
        let d = D as u32;
        if level <= self.level_dense {
            let shift = d * (self.level_dense - level);
            let key = (key << shift) as usize;
            let span = 1usize << shift;
            (
                self.offsets[key] as usize,
                self.offsets[key + span] as usize,
            )
        } else {
            let s = level - self.level_dense;
            let parent = encode::<D>(&c.map(|v| v >> s)) as usize;
            let (a, b) = (
                self.offsets[parent] as usize,
                self.offsets[parent + 1] as usize,
            );
            let local = encode::<D>(&c.map(|v| v & ((1 << s) - 1)));
            let below = d * (self.level_max - level);
            let lo_key = local << below;
            let hi_key = (local + 1) << below;
            let keys = &self.sub[a..b];
            let lo = keys.partition_point(|&k| (k as u64) < lo_key);
            let hi = lo + keys[lo..].partition_point(|&k| (k as u64) < hi_key);
            (a + lo, a + hi)
        }
    }

    /// Largest reach of any particle in cell `c` at `level` (levels below
    /// the dense one use their dense parent, an upper bound).
    #[inline(always)]
    fn cell_reach(&self, c: &[u32; D], key: u64, level: u32) -> f64 {
        if level > self.level_dense {
            let s = level - self.level_dense;
            let parent = encode::<D>(&c.map(|v| v >> s));
            self.reach_max[self.level_dense as usize][parent as usize] as f64
        } else {
            self.reach_max[level as usize][key as usize] as f64
        }
    }

    /// Calls `f` with every stencil cell closer than `reach` to the probe,
    /// located, and its unwrapped coordinates.
    ///
    /// The per-axis parts of each cell (wrapped coordinate, spread Morton
    /// bits, image shift, squared distance) are tabulated once per query,
    /// so a cell costs a few adds and two table reads.
    #[inline(always)]
    fn for_each_cell(
        &self,
        p: &Probe<D>,
        reach: f64,
        st: &Stencil<D>,
        mut f: impl FnMut(&Located<D>, &[i64; D]),
    ) {
        if st.count.contains(&0) {
            return;
        }
        let reach2 = reach * reach;
        if st.count.iter().any(|&c| c as usize > MAX_SPAN) {
            // Whole-box stencils at coarse levels: locate cell by cell.
            self.odometer(&st.count, |idx| {
                let unw: [i64; D] = std::array::from_fn(|a| st.start[a] + idx[a]);
                let loc = self.locate(p, st.level, &unw);
                if loc.d2 < reach2 {
                    f(&loc, &unw);
                }
            });
            return;
        }
        let n = 1i64 << st.level;
        let inv_n = 1.0 / n as f64;
        let mut coord = [[0u32; MAX_SPAN]; D];
        let mut bits = [[0u64; MAX_SPAN]; D];
        let mut shift = [[0.0f64; MAX_SPAN]; D];
        let mut dist2 = [[0.0f64; MAX_SPAN]; D];
        for a in 0..D {
            let w = self.extent[a] * inv_n;
            for k in 0..st.count[a] as usize {
                let unw = st.start[a] + k as i64;
                if !p.full[a] {
                    let c = unw as f64 * w;
                    let d = (c - p.rel[a]).max(p.rel[a] - c - w).max(0.0);
                    dist2[a][k] = d * d;
                }
                let mut wrapped = unw;
                if wrapped < 0 {
                    wrapped += n;
                    shift[a][k] = -self.period[a];
                } else if wrapped >= n {
                    wrapped -= n;
                    shift[a][k] = self.period[a];
                }
                coord[a][k] = wrapped as u32;
                bits[a][k] = spread::<D>(wrapped as u32) << a;
            }
        }
        self.odometer(&st.count, |idx| {
            let mut d2 = 0.0;
            for a in 0..D {
                d2 += dist2[a][idx[a] as usize];
            }
            if d2 < reach2 {
                let mut key = 0;
                for a in 0..D {
                    key |= bits[a][idx[a] as usize];
                }
                let loc = Located {
                    cell: std::array::from_fn(|a| coord[a][idx[a] as usize]),
                    key,
                    shift: SVector::from_fn(|a, _| shift[a][idx[a] as usize]),
                    d2,
                };
                let unw: [i64; D] = std::array::from_fn(|a| st.start[a] + idx[a]);
                f(&loc, &unw);
            }
        });
    }

    /// Runs `f` over every index in the box [0, count) (axis 0 fastest).
    #[inline(always)]
    fn odometer(&self, count: &[i64; D], mut f: impl FnMut(&[i64; D])) {
        let mut idx = [0i64; D];
        loop {
            f(&idx);
            let mut a = 0;
            loop {
                idx[a] += 1;
                if idx[a] < count[a] {
                    break;
                }
                idx[a] = 0;
                a += 1;
                if a == D {
                    return;
                }
            }
        }
    }

    /// Calls `accept(j, r_i − r_j, |r_ij|²)` for every particle j of a
    /// located cell with |r_ij|² < `limit2(j)`; returns the number of
    /// distance evaluations.
    ///
    /// Two passes over chunks of the run: distances first, compacting the
    /// accepted candidates without a data-dependent branch (which would
    /// mispredict for a third of them), then the visitor on those alone.
    #[inline(always)]
    #[allow(clippy::too_many_arguments)]
    fn scan(
        &self,
        p: &Probe<D>,
        loc: &Located<D>,
        level: u32,
        positions: &[SVector<f64, D>],
        min_rank: usize,
        limit2: impl Fn(usize) -> f64,
        accept: impl FnMut(usize, &SVector<f64, D>, f64),
    ) -> usize {
        let (lo, hi) = self.cell_run(&loc.cell, loc.key, level);
        self.scan_run(
            p,
            &loc.shift,
            lo.max(min_rank),
            hi,
            positions,
            limit2,
            accept,
        )
    }

    /// [`Self::scan`] of a cell coarser than the dense level, one dense
    /// child at a time: a child whose particles' bounding box lies at
    /// least sqrt(`cell2(child)`) from the probe (in the cell's image) is
    /// skipped without a distance evaluation. Cells at or below the dense
    /// level, and stencils that cover a periodic axis whole, are scanned
    /// as by [`Self::scan`].
    #[allow(clippy::too_many_arguments)]
    #[inline(always)]
    fn scan_pruned(
        &self,
        p: &Probe<D>,
        loc: &Located<D>,
        level: u32,
        positions: &[SVector<f64, D>],
        min_rank: usize,
        bounds: &Bounds<D>,
        cell2: impl Fn(usize) -> f64,
        limit2: impl Fn(usize) -> f64,
        mut accept: impl FnMut(usize, &SVector<f64, D>, f64),
    ) -> usize {
        let depth = D as u32 * self.level_dense.saturating_sub(level);
        if level >= self.level_dense || p.any_full || (1usize << depth) > MAX_CHILDREN {
            return self.scan(p, loc, level, positions, min_rank, limit2, accept);
        }
        let first = (loc.key << depth) as usize;
        // The probe in the image of this cell.
        let x = p.x - loc.shift;
        // Children are consecutive runs of `order`: the kept ones that
        // touch are scanned as one run, in the order of the whole cell.
        let (mut start, mut end) = (self.offsets[first] as usize, self.offsets[first] as usize);
        let mut evaluated = 0;
        for k in first..first + (1usize << depth) {
            let (lo, hi) = (self.offsets[k] as usize, self.offsets[k + 1] as usize);
            let lo = lo.max(min_rank);
            if lo >= hi {
                continue;
            }
            let (b_lo, b_hi) = (&bounds.lo[k], &bounds.hi[k]);
            let mut d2 = 0.0;
            for a in 0..D {
                let d = (b_lo[a] as f64 - x[a]).max(x[a] - b_hi[a] as f64).max(0.0);
                d2 += d * d;
            }
            // A hair of slack for the rounding of d2 itself.
            if d2 * (1.0 - 1e-12) >= cell2(k) {
                continue;
            }
            if lo != end {
                if end > start {
                    evaluated +=
                        self.scan_run(p, &loc.shift, start, end, positions, &limit2, &mut accept);
                }
                start = lo;
            }
            end = hi;
        }
        if end > start {
            evaluated += self.scan_run(p, &loc.shift, start, end, positions, &limit2, &mut accept);
        }
        evaluated
    }

    /// [`Self::scan`] over the run `order[lo..hi]` with image `shift`.
    #[allow(clippy::too_many_arguments)]
    #[inline(always)]
    fn scan_run(
        &self,
        p: &Probe<D>,
        shift: &SVector<f64, D>,
        lo: usize,
        hi: usize,
        positions: &[SVector<f64, D>],
        limit2: impl Fn(usize) -> f64,
        mut accept: impl FnMut(usize, &SVector<f64, D>, f64),
    ) -> usize {
        if lo >= hi {
            return 0;
        }
        // Local scratch: the compiler keeps it out of memory traffic better
        // than a buffer hoisted out of the cell loop (measured).
        let mut buf = ScanBuf::<D>::new();
        if self.identity && !p.any_full {
            // Particles numbered in cell order: the run is a contiguous
            // slice of positions, read without the index indirection.
            for (c, chunk) in positions[lo..hi].chunks(CHUNK).enumerate() {
                let base = lo + c * CHUNK;
                let mut m = 0;
                for (k, xj) in chunk.iter().enumerate() {
                    let mut dx = p.x - xj;
                    dx -= shift;
                    let d2 = dx.norm_squared();
                    let j = base + k;
                    buf.idx[m] = j as u32;
                    buf.sep[m] = dx;
                    buf.d2[m] = d2;
                    m += (d2 < limit2(j)) as usize;
                }
                for k in 0..m {
                    accept(buf.idx[k] as usize, &buf.sep[k], buf.d2[k]);
                }
            }
            return hi - lo;
        }
        for chunk in self.order[lo..hi].chunks(CHUNK) {
            let mut m = 0;
            for &j in chunk {
                let dx = if p.any_full {
                    self.simbox.separation(&p.x, &positions[j as usize])
                } else {
                    let mut dx = p.x - positions[j as usize];
                    dx -= shift;
                    dx
                };
                let d2 = dx.norm_squared();
                buf.idx[m] = j;
                buf.sep[m] = dx;
                buf.d2[m] = d2;
                m += (d2 < limit2(j as usize)) as usize;
            }
            for k in 0..m {
                accept(buf.idx[k] as usize, &buf.sep[k], buf.d2[k]);
            }
        }
        hi - lo
    }

    /// The distance test of [`Self::scan_run`] over the run
    /// `order[lo..hi]` with image `shift` (the probe's image shift is never
    /// whole-box here), compacting the accepted candidates into `chunk`
    /// with their squared distances and handing it to `f` whenever another
    /// scan chunk might not fit. Returns the distance evaluations.
    #[allow(clippy::too_many_arguments)]
    #[inline(always)]
    fn scan_run_chunk(
        &self,
        x: &SVector<f64, D>,
        shift: &SVector<f64, D>,
        lo: usize,
        hi: usize,
        positions: &[SVector<f64, D>],
        limit2: impl Fn(usize) -> f64,
        chunk: &mut PairChunk<D>,
        f: &mut impl FnMut(&PairChunk<D>),
    ) -> usize {
        #[inline(always)]
        fn test<const D: usize>(
            chunk: &mut PairChunk<D>,
            m: usize,
            x: &SVector<f64, D>,
            xj: &SVector<f64, D>,
            shift: &SVector<f64, D>,
            j: usize,
            limit2: f64,
        ) -> usize {
            // The separation as in `scan_run`, for the same bits.
            let mut dx = x - xj;
            dx -= shift;
            let d2 = dx.norm_squared();
            chunk.j[m] = j as u32;
            for a in 0..D {
                chunk.dx[a][m] = dx[a];
            }
            chunk.r[m] = d2;
            m + (d2 < limit2) as usize
        }
        let mut start = lo;
        while start < hi {
            if chunk.len > PAIR_CHUNK - CHUNK {
                chunk.emit_squared(f);
            }
            let end = (start + CHUNK).min(hi);
            let mut m = chunk.len;
            if self.identity {
                // Particles numbered in cell order: a contiguous slice.
                for (k, xj) in positions[start..end].iter().enumerate() {
                    let j = start + k;
                    m = test(chunk, m, x, xj, shift, j, limit2(j));
                }
            } else {
                for &j in &self.order[start..end] {
                    let j = j as usize;
                    m = test(chunk, m, x, &positions[j], shift, j, limit2(j));
                }
            }
            chunk.len = m;
            start = end;
        }
        hi.saturating_sub(lo)
    }

    /// Checks a query point and radius of [`NeighbourGrid::gather_point`].
    fn check_point(&self, point: &SVector<f64, D>, radius: f64) -> Result<(), GridError> {
        for (axis, value) in point.iter().enumerate() {
            if !value.is_finite() {
                return Err(GridError::NonFinitePosition {
                    particle: usize::MAX,
                    axis,
                    value: *value,
                });
            }
        }
        if !(radius.is_finite() && radius >= 0.0) {
            return Err(GridError::InvalidRadius {
                particle: usize::MAX,
                value: radius,
            });
        }
        for axis in 0..D {
            if self.period[axis] > 0.0 && radius + self.skin >= 0.5 * self.period[axis] {
                return Err(GridError::RadiusTooLarge {
                    particle: usize::MAX,
                    radius: radius + self.skin,
                    axis,
                    half: 0.5 * self.period[axis],
                });
            }
        }
        Ok(())
    }

    fn check_query(&self, positions: &[SVector<f64, D>], radii: &[f64]) -> Result<(), GridError> {
        if positions.len() != self.n || radii.len() != self.n {
            return Err(GridError::LengthMismatch {
                positions: positions.len(),
                radii: radii.len(),
            });
        }
        Ok(())
    }

    fn check_index(&self, i: usize) -> Result<(), GridError> {
        if i < self.n {
            Ok(())
        } else {
            Err(GridError::IndexOutOfRange {
                index: i,
                len: self.n,
            })
        }
    }

    fn check_output(&self, len: usize) -> Result<(), GridError> {
        if len == self.n {
            Ok(())
        } else {
            Err(GridError::OutputLength {
                expected: self.n,
                got: len,
            })
        }
    }

    /// Gather query for particle `i`: calls `f(j, r_i − r_j, |r_ij|)` for
    /// every j (i itself included, when r_i > 0) with |r_ij| < r_i, using
    /// the current `positions` and `radii`; r_i − r_j is the minimum-image
    /// separation. Returns the number of distance evaluations, the measure
    /// of the query's work.
    ///
    /// `positions` and `radii` must have the length the grid was built
    /// with and `i` must index them.
    pub fn gather_one<F>(
        &self,
        positions: &[SVector<f64, D>],
        radii: &[f64],
        i: usize,
        f: F,
    ) -> Result<usize, GridError>
    where
        F: FnMut(usize, &SVector<f64, D>, f64),
    {
        self.check_query(positions, radii)?;
        self.check_index(i)?;
        Ok(self.gather_unchecked(positions, radii, i, f))
    }

    /// Gather query around an arbitrary `point` with an arbitrary `radius`
    /// (not necessarily a particle's): calls `f(j, point − r_j, distance)`
    /// for every j closer than `radius`. Used to widen a search while
    /// iterating h. The radius must be finite, ≥ 0 and, on periodic axes,
    /// below half the box.
    pub fn gather_point<F>(
        &self,
        positions: &[SVector<f64, D>],
        point: &SVector<f64, D>,
        radius: f64,
        f: F,
    ) -> Result<usize, GridError>
    where
        F: FnMut(usize, &SVector<f64, D>, f64),
    {
        if positions.len() != self.n {
            return Err(GridError::LengthMismatch {
                positions: positions.len(),
                radii: self.n,
            });
        }
        self.check_point(point, radius)?;
        Ok(self.gather_around(positions, None, point, radius, f))
    }

    #[inline(always)]
    fn gather_unchecked<F>(
        &self,
        positions: &[SVector<f64, D>],
        radii: &[f64],
        i: usize,
        f: F,
    ) -> usize
    where
        F: FnMut(usize, &SVector<f64, D>, f64),
    {
        self.gather_around(positions, None, &positions[i], radii[i], f)
    }

    /// The gather itself: every j closer than `radius` to `point`; with
    /// `bounds`, dense cells whose particles all lie beyond `radius` are
    /// skipped unscanned.
    #[inline(always)]
    fn gather_around<F>(
        &self,
        positions: &[SVector<f64, D>],
        bounds: Option<&Bounds<D>>,
        point: &SVector<f64, D>,
        radius: f64,
        mut f: F,
    ) -> usize
    where
        F: FnMut(usize, &SVector<f64, D>, f64),
    {
        let reach = radius + self.skin;
        let r2 = radius * radius;
        let (st, probe) = self.stencil(point, reach, self.level_for(reach));
        let mut evaluated = 0;
        self.for_each_cell(&probe, reach, &st, |loc, _| {
            let mut visit = |j: usize, dx: &SVector<f64, D>, d2: f64| f(j, dx, d2.sqrt());
            evaluated += match bounds {
                Some(b) => self.scan_pruned(
                    &probe,
                    loc,
                    st.level,
                    positions,
                    0,
                    b,
                    |_| r2,
                    |_| r2,
                    &mut visit,
                ),
                None => self.scan(&probe, loc, st.level, positions, 0, |_| r2, &mut visit),
            };
        });
        evaluated
    }

    /// Symmetric query for particle `i`: calls `f(j, r_i − r_j, |r_ij|)` for
    /// every j with |r_ij| < max(r_i, r_j) (SPH forces need both h_i and
    /// h_j). Returns the number of distance evaluations. Checked like
    /// [`NeighbourGrid::gather_one`].
    pub fn symmetric_one<F>(
        &self,
        positions: &[SVector<f64, D>],
        radii: &[f64],
        i: usize,
        f: F,
    ) -> Result<usize, GridError>
    where
        F: FnMut(usize, &SVector<f64, D>, f64),
    {
        self.check_query(positions, radii)?;
        self.check_index(i)?;
        Ok(self.symmetric_unchecked(positions, radii, None, i, 0, f))
    }

    /// The symmetric query of particle `i`, visiting only the particles
    /// at cell-order ranks ≥ `min_rank` (0: all of them).
    #[inline]
    #[allow(clippy::too_many_arguments)]
    fn symmetric_unchecked<F>(
        &self,
        positions: &[SVector<f64, D>],
        radii: &[f64],
        bounds: Option<&Bounds<D>>,
        i: usize,
        min_rank: usize,
        mut f: F,
    ) -> usize
    where
        F: FnMut(usize, &SVector<f64, D>, f64),
    {
        let r_i = radii[i];
        let reach_i = r_i + self.skin;
        let top_reach = reach_i.max(self.reach_max[0][0] as f64);
        let level = self.level_for(top_reach).min(self.level_dense);
        let (st, probe) = self.stencil(&positions[i], top_reach, level);
        let mut evaluated = 0;
        let mut visit = |loc: &Located<D>, level: u32| {
            let limit2 = |j: usize| {
                let r = r_i.max(radii[j]);
                r * r
            };
            let accept = |j, dx: &SVector<f64, D>, d2: f64| f(j, dx, d2.sqrt());
            evaluated += match bounds {
                Some(b) => {
                    // A dense cell can hold a symmetric neighbour only
                    // within max(r_i, its largest radius).
                    let cell2 = |k: usize| {
                        let r = r_i.max(b.r_max[k] as f64);
                        r * r
                    };
                    self.scan_pruned(
                        &probe, loc, level, positions, min_rank, b, cell2, limit2, accept,
                    )
                }
                None => self.scan(&probe, loc, level, positions, min_rank, limit2, accept),
            };
        };
        self.for_each_cell(&probe, top_reach, &st, |loc, unw| {
            self.descend(&probe, reach_i, loc, unw, level, &mut visit);
        });
        evaluated
    }

    /// Scans a cell if it is as fine as the querying particle's reach calls
    /// for, else recurses into those of its 2^D children that can hold a
    /// symmetric neighbour.
    fn descend(
        &self,
        p: &Probe<D>,
        reach_i: f64,
        loc: &Located<D>,
        unw: &[i64; D],
        level: u32,
        visit: &mut impl FnMut(&Located<D>, u32),
    ) {
        let reach = reach_i.max(self.cell_reach(&loc.cell, loc.key, level));
        if loc.d2 >= reach * reach {
            return;
        }
        // Descend to the querying particle's own level, so that one
        // large-reach particle does not make a whole coarse cell a candidate;
        // cells are pruned by their largest reach on the way down. Below the
        // dense level the reach is only known per dense cell: a dense cell
        // that holds a particle reaching farther than i is scanned whole
        // (its children would all inherit that reach), otherwise its
        // children are pruned by i's own reach, as in a gather.
        if level >= self.level_for(reach_i) || (level >= self.level_dense && reach > reach_i) {
            visit(loc, level);
            return;
        }
        for bits in 0..(1u32 << D) {
            let child: [i64; D] = std::array::from_fn(|a| 2 * unw[a] + ((bits >> a) & 1) as i64);
            let loc = self.locate(p, level + 1, &child);
            self.descend(p, reach_i, &loc, &child, level + 1, visit);
        }
    }

    /// A view of the grid for many queries at one set of `positions` and
    /// `radii`: it measures the bounding box and the largest radius of
    /// every dense cell's particles once (O(N), parallel), so that its
    /// queries skip the dense cells inside a stencil cell that hold no
    /// neighbour, instead of testing every particle of the stencil cell.
    /// The answers are exactly those of [`NeighbourGrid::gather_point`]
    /// and [`NeighbourGrid::symmetric_one`], neighbours in the same order
    /// (the kept children are scanned in the order of the whole cell), so
    /// a sum over them has the same bits.
    ///
    /// ```
    /// use hydrokit_grid::{NeighbourGrid, SimBox};
    /// use nalgebra::Vector2;
    ///
    /// let simbox = SimBox::<2>::periodic([0.0; 2], [1.0; 2])?;
    /// let x: Vec<Vector2<f64>> = (0..400)
    ///     .map(|k| Vector2::new((k % 20) as f64 + 0.5, (k / 20) as f64 + 0.5) / 20.0)
    ///     .collect();
    /// let r = vec![0.12; x.len()];
    /// let grid = NeighbourGrid::build(&simbox, &x, &r, 0.02)?;
    /// let view = grid.pruned(&x, &r)?;
    /// let (mut plain, mut pruned) = (Vec::new(), Vec::new());
    /// let tested_plain = grid.symmetric_one(&x, &r, 7, |j, _, _| plain.push(j))?;
    /// let tested_pruned = view.symmetric_one(7, |j, _, _| pruned.push(j))?;
    /// assert_eq!(plain, pruned);
    /// assert!(tested_pruned <= tested_plain);
    /// # Ok::<(), hydrokit_grid::GridError>(())
    /// ```
    pub fn pruned<'a>(
        &'a self,
        positions: &'a [SVector<f64, D>],
        radii: &'a [f64],
    ) -> Result<Pruned<'a, D>, GridError> {
        self.check_query(positions, radii)?;
        let n_dense = self.offsets.len() - 1;
        let mut bounds = Bounds {
            lo: vec![[0.0; D]; n_dense],
            hi: vec![[0.0; D]; n_dense],
            r_max: vec![0.0; n_dense],
            spill: 0.0,
            r_top: 0.0,
        };
        bounds
            .lo
            .par_iter_mut()
            .zip(bounds.hi.par_iter_mut())
            .zip(bounds.r_max.par_iter_mut())
            .enumerate()
            .with_min_len(1024)
            .for_each(|(c, ((lo, hi), r_max))| {
                let run = &self.order[self.offsets[c] as usize..self.offsets[c + 1] as usize];
                let mut l = [f64::INFINITY; D];
                let mut h = [f64::NEG_INFINITY; D];
                let mut r = 0.0_f64;
                for &j in run {
                    let x = &positions[j as usize];
                    for a in 0..D {
                        l[a] = l[a].min(x[a]);
                        h[a] = h[a].max(x[a]);
                    }
                    r = r.max(radii[j as usize]);
                }
                *lo = l.map(round_down_f32);
                *hi = h.map(round_up_f32);
                *r_max = round_up_f32(r);
            });
        let n_d = 1u64 << self.level_dense;
        bounds.spill = (0..n_dense)
            .into_par_iter()
            .with_min_len(1024)
            .filter(|&c| self.offsets[c] < self.offsets[c + 1])
            .map(|c| {
                let cell = decode::<D>(c as u64);
                let mut spill = 0.0_f64;
                for (a, &ca) in cell.iter().enumerate() {
                    let w = self.extent[a] / n_d as f64;
                    let lo = self.origin[a] + ca as f64 * w;
                    spill = spill
                        .max(lo - bounds.lo[c][a] as f64)
                        .max(bounds.hi[c][a] as f64 - (lo + w));
                }
                spill
            })
            .reduce(|| 0.0, f64::max);
        bounds.r_top = bounds.r_max.iter().copied().fold(0.0, f32::max) as f64;
        Ok(Pruned {
            grid: self,
            positions,
            radii,
            bounds,
            marked: None,
        })
    }

    /// Gather over every particle in parallel: `f(i, &mut out[i], j, r_ij,
    /// |r_ij|)` for each gather neighbour j of each i. Each i owns `out[i]`,
    /// so no locks are taken. Returns the total number of distance
    /// evaluations.
    pub fn par_gather<T, F>(
        &self,
        positions: &[SVector<f64, D>],
        radii: &[f64],
        out: &mut [T],
        f: F,
    ) -> Result<u64, GridError>
    where
        T: Send,
        F: Fn(usize, &mut T, usize, &SVector<f64, D>, f64) + Sync,
    {
        self.par_query::<T, F, false>(positions, radii, out, f)
    }

    /// Symmetric query over every particle in parallel, as
    /// [`NeighbourGrid::par_gather`] with |r_ij| < max(r_i, r_j).
    ///
    /// The pair relation is symmetric even with unequal radii, which is
    /// what an SPH force loop summing both sides of a pair needs:
    ///
    /// ```
    /// use hydrokit_grid::{NeighbourGrid, SimBox};
    /// use nalgebra::Vector1;
    ///
    /// let simbox = SimBox::<1>::open();
    /// let x: Vec<Vector1<f64>> = (0..50).map(|k| Vector1::new(0.1 * k as f64)).collect();
    /// // Radii from 0.05 (no other particle in reach) up to 0.3.
    /// let r: Vec<f64> = (0..50).map(|k| if k % 2 == 0 { 0.05 } else { 0.3 }).collect();
    /// let grid = NeighbourGrid::build(&simbox, &x, &r, 0.0)?;
    /// let mut lists = vec![Vec::new(); x.len()];
    /// grid.par_symmetric(&x, &r, &mut lists, |i, list, j, _dx, _r| {
    ///     if j != i {
    ///         list.push(j)
    ///     }
    /// })?;
    /// for (i, list) in lists.iter().enumerate() {
    ///     assert!(list.iter().all(|&j| lists[j].contains(&i)));
    /// }
    /// assert_eq!(lists[0], vec![1]); // reached by particle 1's radius only
    /// # Ok::<(), hydrokit_grid::GridError>(())
    /// ```
    pub fn par_symmetric<T, F>(
        &self,
        positions: &[SVector<f64, D>],
        radii: &[f64],
        out: &mut [T],
        f: F,
    ) -> Result<u64, GridError>
    where
        T: Send,
        F: Fn(usize, &mut T, usize, &SVector<f64, D>, f64) + Sync,
    {
        self.par_query::<T, F, true>(positions, radii, out, f)
    }

    /// The parallel sweep behind both, monomorphised on the query kind.
    fn par_query<T, F, const SYMMETRIC: bool>(
        &self,
        positions: &[SVector<f64, D>],
        radii: &[f64],
        out: &mut [T],
        f: F,
    ) -> Result<u64, GridError>
    where
        T: Send,
        F: Fn(usize, &mut T, usize, &SVector<f64, D>, f64) + Sync,
    {
        self.check_query(positions, radii)?;
        self.check_output(out.len())?;
        Ok(out
            .par_iter_mut()
            .enumerate()
            .with_min_len(256)
            .map(|(i, acc)| {
                let visit = |j: usize, dx: &SVector<f64, D>, r: f64| f(i, acc, j, dx, r);
                let evaluated = if SYMMETRIC {
                    self.symmetric_unchecked(positions, radii, None, i, 0, visit)
                } else {
                    self.gather_unchecked(positions, radii, i, visit)
                };
                evaluated as u64
            })
            .sum())
    }
}

/// `data` renumbered by `perm`: entry k of the result is `data[perm[k]]`
/// (the convention of [`NeighbourGrid::order`] and
/// [`crate::GridCache::adopt_cell_order`]). `perm` must index `data`.
pub fn permuted<T: Clone>(data: &[T], perm: &[u32]) -> Vec<T> {
    perm.iter().map(|&k| data[k as usize].clone()).collect()
}

/// The schedule of a loop that evaluates each pair once and writes to
/// both particles ([`Pruned::par_pairs_once`]): the non-empty dense cells,
/// grouped into blocks at least as wide as any pair can reach, and the
/// blocks coloured into phases.
///
/// A block spans at least ⌈w/Δ⌉ dense cells (of width Δ) on every axis,
/// where w = R + 2σ, R the largest radius and σ how far any particle has
/// left its dense cell since the build: two particles that are symmetric
/// neighbours sit in dense cells at most ⌈w/Δ⌉ apart, so in the same block
/// or in adjacent ones. Colours repeat with period 3 along each axis, so two
/// blocks of one colour are at least 3 blocks apart on some axis and their
/// neighbourhoods (the block and its adjacent blocks) are disjoint; on a
/// periodic axis whose block count is not a multiple of 3 the last one or
/// two blocks get colours of their own, so the wrap keeps the distance.
/// Hence at most 5^D phases.
///
/// Two blocks can touch one particle only if they are at most 2 blocks
/// apart on every axis; those are the block's *conflicts*.
/// [`Pruned::par_pairs_once`] runs a block as soon as its conflicts of
/// earlier phases are done ([`PairSweep::waits`], [`PairSweep::after`])
/// instead of closing every phase with a barrier, which gives every
/// particle's sums the same order as the phase-by-phase sweep.
#[derive(Debug, Clone)]
pub struct PairSweep {
    /// Dense cells (Morton keys), block after block, each block's in key
    /// order (so its particles in cell order).
    cells: Vec<u32>,
    /// Start of each block in `cells`, plus the end.
    blocks: Vec<u32>,
    /// Start of each phase in `blocks`, plus the end.
    phases: Vec<u32>,
    /// Per block, its conflicts of earlier phases.
    waits: Vec<u32>,
    /// Per block, the start of its conflicts of later phases in `later`,
    /// plus the end.
    later_start: Vec<u32>,
    /// The conflicts of later phases, block after block, in block order.
    later: Vec<u32>,
}

impl PairSweep {
    /// Number of phases.
    pub fn phases(&self) -> usize {
        self.phases.len() - 1
    }

    /// The blocks of `phase`, as indices for [`PairSweep::block`].
    pub fn blocks(&self, phase: usize) -> std::ops::Range<usize> {
        self.phases[phase] as usize..self.phases[phase + 1] as usize
    }

    /// Number of blocks in every phase together.
    pub fn block_count(&self) -> usize {
        self.blocks.len() - 1
    }

    /// The dense cells (keys at the grid's dense level) of block `b`, in
    /// cell order.
    pub fn block(&self, b: usize) -> &[u32] {
        &self.cells[self.blocks[b] as usize..self.blocks[b + 1] as usize]
    }

    /// How many blocks of earlier phases block `b` conflicts with (may
    /// touch a particle of): it may run once they are done.
    pub fn waits(&self, b: usize) -> u32 {
        self.waits[b]
    }

    /// The blocks of later phases that block `b` conflicts with, in block
    /// order: each waits for `b`.
    pub fn after(&self, b: usize) -> &[u32] {
        &self.later[self.later_start[b] as usize..self.later_start[b + 1] as usize]
    }

    /// Fills `waits` and `later` from each block's position in the block
    /// lattice (`coord`, with `n_blocks` per axis and the periodic axes):
    /// two blocks conflict when they are at most 2 apart on every axis,
    /// across the wrap of a periodic axis.
    fn link<const D: usize>(
        &mut self,
        coord: &[[usize; D]],
        n_blocks: [usize; D],
        periodic: [bool; D],
    ) {
        let count = self.block_count();
        // Block lattice index -> block, or MAX where the block is empty.
        let total: usize = n_blocks.iter().product();
        let mut at = vec![u32::MAX; total];
        let index = |c: &[usize; D]| {
            c.iter()
                .zip(&n_blocks)
                .rev()
                .fold(0, |acc, (&x, &n)| acc * n + x)
        };
        for (b, c) in coord.iter().enumerate() {
            at[index(c)] = b as u32;
        }
        let mut phase_of = vec![0u32; count];
        for p in 0..self.phases() {
            for b in self.blocks(p) {
                phase_of[b] = p as u32;
            }
        }
        self.waits = vec![0; count];
        self.later_start = Vec::with_capacity(count + 1);
        self.later.clear();
        let mut near: Vec<u32> = Vec::new();
        for (b, c) in coord.iter().enumerate() {
            self.later_start.push(self.later.len() as u32);
            near.clear();
            for o in 0..5usize.pow(D as u32) {
                let mut rest = o;
                let mut other = [0usize; D];
                let mut inside = true;
                for a in 0..D {
                    let step = (rest % 5) as i64 - 2;
                    rest /= 5;
                    let (n, x) = (n_blocks[a] as i64, c[a] as i64 + step);
                    if periodic[a] {
                        other[a] = x.rem_euclid(n) as usize;
                    } else if (0..n).contains(&x) {
                        other[a] = x as usize;
                    } else {
                        inside = false;
                    }
                }
                if inside {
                    let q = at[index(&other)];
                    if q != u32::MAX && q as usize != b {
                        near.push(q);
                    }
                }
            }
            near.sort_unstable();
            near.dedup();
            for &q in &near {
                if phase_of[q as usize] > phase_of[b] {
                    self.later.push(q);
                    self.waits[q as usize] += 1;
                }
            }
        }
        self.later_start.push(self.later.len() as u32);
    }
}

/// The dependency-driven run of a [`PairSweep`] in
/// [`Pruned::par_pairs_once`]: each block's count of unfinished conflicts
/// of earlier phases; a block whose count reaches zero is started.
struct Schedule<'a, R> {
    sweep: &'a PairSweep,
    waiting: Vec<std::sync::atomic::AtomicU32>,
    total: std::sync::atomic::AtomicU64,
    run: &'a R,
}

impl<'a, R: Fn(usize) -> u64 + Sync> Schedule<'a, R> {
    /// Runs block `b` on the pool, then the blocks it leaves with nothing
    /// to wait for: the first of them on the same job, the rest spawned.
    fn spawn<'s>(&'s self, s: &rayon::Scope<'s>, b: usize)
    where
        'a: 's,
    {
        use std::sync::atomic::Ordering;
        s.spawn(move |s| {
            let mut next = Some(b);
            while let Some(b) = next.take() {
                let sum = (self.run)(b);
                self.total.fetch_add(sum, Ordering::Relaxed);
                for &q in self.sweep.after(b) {
                    // AcqRel: the last of q's conflicts to finish sees the
                    // others' writes (a release sequence on the counter) and
                    // hands them to q.
                    if self.waiting[q as usize].fetch_sub(1, Ordering::AcqRel) == 1 {
                        if next.is_none() {
                            next = Some(q as usize);
                        } else {
                            self.spawn(s, q as usize);
                        }
                    }
                }
            }
        });
    }
}

/// Colour of block `b` of `n` along one axis (see [`PairSweep`]).
fn axis_colour(b: usize, n: usize, periodic: bool) -> usize {
    let whole = 3 * (n / 3);
    if !periodic || b < whole {
        b % 3
    } else {
        3 + (b - whole)
    }
}

impl<const D: usize> NeighbourGrid<D> {
    /// The cell-order ranks of the particles in dense cell `key` (a key of
    /// [`PairSweep::block`]); empty for a key past the table.
    ///
    /// The dense level's cells are the atoms of [`Pruned::pair_sweep`].
    pub fn dense_cell(&self, key: u32) -> std::ops::Range<usize> {
        let k = key as usize;
        if k + 1 >= self.offsets.len() {
            return 0..0;
        }
        self.offsets[k] as usize..self.offsets[k + 1] as usize
    }

    /// The schedule of a pair-once sweep whose pairs span less than `w`
    /// (see [`Pruned::pair_sweep`]); its waits only if `linked` (one
    /// thread runs the phases in order and needs none).
    fn sweep_for(&self, w: f64, linked: bool) -> PairSweep {
        let n_d = 1usize << self.level_dense;
        let mut per_block = [1usize; D];
        let mut n_blocks = [1usize; D];
        for a in 0..D {
            let dense_w = self.extent[a] / n_d as f64;
            let q = ((w / dense_w).ceil() as usize).max(1);
            per_block[a] = q;
            n_blocks[a] = (n_d / q).max(1);
        }
        // (phase, block, dense key) of every non-empty dense cell.
        let mut cells: Vec<(u32, u32, u32)> = (0..n_d.pow(D as u32))
            .filter(|&k| self.offsets[k] < self.offsets[k + 1])
            .map(|k| {
                let c = decode::<D>(k as u64);
                let (mut block, mut phase) = (0usize, 0usize);
                for a in (0..D).rev() {
                    let b = (c[a] as usize / per_block[a]).min(n_blocks[a] - 1);
                    block = block * n_blocks[a] + b;
                    phase = phase * 5 + axis_colour(b, n_blocks[a], self.period[a] > 0.0);
                }
                (phase as u32, block as u32, k as u32)
            })
            .collect();
        cells.sort_unstable();
        let mut sweep = PairSweep {
            cells: Vec::with_capacity(cells.len()),
            blocks: Vec::new(),
            phases: Vec::new(),
            waits: Vec::new(),
            later_start: Vec::new(),
            later: Vec::new(),
        };
        // Each block's position in the block lattice.
        let mut coord: Vec<[usize; D]> = Vec::new();
        let mut last: Option<(u32, u32)> = None;
        for &(phase, block, k) in &cells {
            if last.map(|l| l.0) != Some(phase) {
                sweep.phases.push(sweep.blocks.len() as u32);
            }
            if last != Some((phase, block)) {
                sweep.blocks.push(sweep.cells.len() as u32);
                let mut rest = block as usize;
                coord.push(std::array::from_fn(|a| {
                    let x = rest % n_blocks[a];
                    rest /= n_blocks[a];
                    x
                }));
            }
            sweep.cells.push(k);
            last = Some((phase, block));
        }
        sweep.blocks.push(sweep.cells.len() as u32);
        sweep.phases.push(sweep.blocks.len() as u32 - 1);
        if linked {
            let periodic = std::array::from_fn(|a| self.period[a] > 0.0);
            sweep.link(&coord, n_blocks, periodic);
        }
        sweep
    }
}

/// The grid with the bounding boxes of its dense cells at one set of
/// positions and radii ([`NeighbourGrid::pruned`]): queries that skip
/// cells holding no neighbour. It borrows the positions and radii, so they
/// cannot change under it.
#[derive(Debug, Clone)]
pub struct Pruned<'a, const D: usize> {
    grid: &'a NeighbourGrid<D>,
    positions: &'a [SVector<f64, D>],
    radii: &'a [f64],
    bounds: Bounds<D>,
    /// Per dense cell, whether it holds a marked particle
    /// ([`Pruned::with_marked`]).
    marked: Option<Vec<bool>>,
}

/// Most dense cells in the stencil of a cell-pair sweep; beyond it each
/// particle queries on its own. The 64^3 uniform box needs 5^3 = 125.
const MAX_CELL_PAIRS: i64 = 1000;

/// Most dense cells per axis in the stencil of a cell-pair sweep.
const MAX_STENCIL_SPAN: usize = 16;

/// A dense cell near the one being swept: its run of ranks, its key and
/// the image shift that brings it next to the swept cell.
#[derive(Debug, Clone, Copy)]
struct NearCell<const D: usize> {
    lo: u32,
    hi: u32,
    cell: u32,
    shift: SVector<f64, D>,
}

/// The pair partners of one dense cell's particles in a pair-once sweep
/// ([`Pruned::par_pairs_once`]): the dense cells at or after it in cell
/// order whose bounding boxes come within a pair's reach of its own, found
/// once for all its particles (the cell pairs of SWIFT's tasks), so each
/// particle tests only those cells' boxes and particles.
#[derive(Debug)]
pub struct CellPairs<'a, const D: usize> {
    view: &'a Pruned<'a, D>,
    kept: Vec<NearCell<D>>,
    /// The stencil is too wide for cell pairs: each particle queries alone.
    fallback: bool,
    /// The pairs being gathered for the caller, reused from particle to
    /// particle of the block.
    chunk: PairChunk<D>,
}

impl<const D: usize> CellPairs<'_, D> {
    /// Calls `f(j, r_i − r_j, |r_ij|)` for every symmetric neighbour j
    /// (|r_ij| < max(r_i, r_j)) of the particle at cell-order `rank` (a
    /// particle of this cell) that comes after it in cell order: the pairs
    /// of [`Pruned::symmetric_after`], in cell order of j (in that query's
    /// order where the stencil is too wide for cell pairs). The pairs of
    /// [`CellPairs::after_chunks`] one at a time. Returns the distance
    /// evaluations.
    #[inline]
    pub fn after<F>(&mut self, rank: usize, mut f: F) -> usize
    where
        F: FnMut(usize, &SVector<f64, D>, f64),
    {
        self.after_chunks(rank, |c| {
            for (k, (&j, &r)) in c.j().iter().zip(c.r()).enumerate() {
                f(j as usize, &c.separation(k), r);
            }
        })
    }

    /// The pairs of [`CellPairs::after`], in the same order, handed to `f`
    /// a [`PairChunk`] at a time (at most [`PAIR_CHUNK`] pairs, never
    /// empty): the distance test runs over a scan chunk of candidates
    /// without a data-dependent branch, and the accepted ones gather in the
    /// chunk until another scan chunk might not fit. Returns the distance
    /// evaluations.
    #[inline]
    pub fn after_chunks<F>(&mut self, rank: usize, f: F) -> usize
    where
        F: FnMut(&PairChunk<D>),
    {
        self.after_chunks_marked(rank, false, f)
    }

    /// [`CellPairs::after_chunks`], with `marked_only` only the partners in
    /// dense cells that hold a particle marked by [`Pruned::with_marked`]
    /// (all of them in a view without marks, or when the sweep falls back
    /// to per-particle queries): a rank's halo particle needs its pairs
    /// with the rank's own particles only. The pairs it does give come in
    /// the same order.
    pub fn after_chunks_marked<F>(&mut self, rank: usize, marked_only: bool, mut f: F) -> usize
    where
        F: FnMut(&PairChunk<D>),
    {
        let view = self.view;
        let chunk = &mut self.chunk;
        chunk.len = 0;
        if self.fallback {
            let evaluated = view.symmetric_after_unchecked(rank, |j, dx, r| {
                let m = chunk.len;
                chunk.j[m] = j as u32;
                for a in 0..D {
                    chunk.dx[a][m] = dx[a];
                }
                chunk.r[m] = r;
                chunk.len = m + 1;
                if chunk.len == PAIR_CHUNK {
                    f(chunk);
                    chunk.len = 0;
                }
            });
            if chunk.len > 0 {
                f(chunk);
                chunk.len = 0;
            }
            return evaluated;
        }
        let g = view.grid;
        let (positions, radii, b) = (view.positions, view.radii, &view.bounds);
        let i = g.order[rank] as usize;
        let (x, r_i) = (positions[i], radii[i]);
        let limit2 = |j: usize| {
            let r = r_i.max(radii[j]);
            r * r
        };
        let mut evaluated = 0;
        let marked = view.marked.as_deref().filter(|_| marked_only);
        for near in &self.kept {
            let lo = (near.lo as usize).max(rank + 1);
            let hi = near.hi as usize;
            if lo >= hi {
                continue;
            }
            let k = near.cell as usize;
            if marked.is_some_and(|m| !m[k]) {
                continue;
            }
            let xs = x - near.shift;
            let mut d2 = 0.0;
            for a in 0..D {
                let d = (b.lo[k][a] as f64 - xs[a])
                    .max(xs[a] - b.hi[k][a] as f64)
                    .max(0.0);
                d2 += d * d;
            }
            let reach = r_i.max(b.r_max[k] as f64);
            if d2 * (1.0 - 1e-12) >= reach * reach {
                continue;
            }
            evaluated +=
                g.scan_run_chunk(&x, &near.shift, lo, hi, positions, limit2, chunk, &mut f);
        }
        if chunk.len > 0 {
            chunk.emit_squared(&mut f);
        }
        evaluated
    }
}

impl<const D: usize> Pruned<'_, D> {
    /// [`NeighbourGrid::gather_point`] on the view's positions.
    pub fn gather_point<F>(
        &self,
        point: &SVector<f64, D>,
        radius: f64,
        f: F,
    ) -> Result<usize, GridError>
    where
        F: FnMut(usize, &SVector<f64, D>, f64),
    {
        self.grid.check_point(point, radius)?;
        Ok(self
            .grid
            .gather_around(self.positions, Some(&self.bounds), point, radius, f))
    }

    /// [`NeighbourGrid::symmetric_one`] for particle `i` on the view's
    /// positions and radii.
    pub fn symmetric_one<F>(&self, i: usize, f: F) -> Result<usize, GridError>
    where
        F: FnMut(usize, &SVector<f64, D>, f64),
    {
        self.grid.check_index(i)?;
        Ok(self
            .grid
            .symmetric_unchecked(self.positions, self.radii, Some(&self.bounds), i, 0, f))
    }

    /// The pairs of the particle at cell-order rank `rank` (particle
    /// `order()[rank]`) with the particles after it in cell order: calls
    /// `f(j, r_i − r_j, |r_ij|)` for every symmetric neighbour j
    /// (|r_ij| < max(r_i, r_j)) whose rank is greater, in the order of
    /// [`Pruned::symmetric_one`]. Over every rank this visits each pair
    /// exactly once, from the side that comes first in cell order: the
    /// query behind a loop that evaluates a pair once and applies it to
    /// both particles (see [`Pruned::pair_sweep`]). Returns the
    /// number of distance evaluations.
    pub fn symmetric_after<F>(&self, rank: usize, f: F) -> Result<usize, GridError>
    where
        F: FnMut(usize, &SVector<f64, D>, f64),
    {
        self.grid.check_index(rank)?;
        Ok(self.symmetric_after_unchecked(rank, f))
    }

    /// [`Self::symmetric_after`] for a rank known to be in range.
    #[inline]
    fn symmetric_after_unchecked<F>(&self, rank: usize, f: F) -> usize
    where
        F: FnMut(usize, &SVector<f64, D>, f64),
    {
        let i = self.grid.order[rank] as usize;
        self.grid.symmetric_unchecked(
            self.positions,
            self.radii,
            Some(&self.bounds),
            i,
            rank + 1,
            f,
        )
    }

    /// Runs `body(cell, rank, i)` for the particle i at every cell-order
    /// rank, on the grid's [`Pruned::pair_sweep`] schedule: the particles
    /// of a block one after another in cell order, and a block started as
    /// soon as the blocks of earlier phases it conflicts with are done
    /// (without a barrier between phases, so a thread that finishes early
    /// moves on to later phases). `cell.after(rank, f)` calls
    /// `f(j, r_i − r_j, |r_ij|)` for i's pairs with the particles after it
    /// in cell order ([`CellPairs::after`]). Blocks that may touch the same
    /// particle, as i or as a neighbour, never run at once and run in phase
    /// order, so a body that adds each pair's terms to both particles' sums
    /// writes every sum from one thread at a time, in the same order on any
    /// number of threads (the order of the phase-by-phase sweep). Returns
    /// the sum of what the bodies return (e.g. their distance evaluations).
    pub fn par_pairs_once<B>(&self, body: B) -> u64
    where
        B: Fn(&mut CellPairs<'_, D>, usize, usize) -> u64 + Sync,
    {
        self.par_pairs_once_with(|| (), |cell, (), rank, i| body(cell, rank, i))
    }

    /// [`Pruned::par_pairs_once`] with scratch state: `body(cell, state,
    /// rank, i)`, `state` made by `init` once per block and reused for its
    /// particles (as rayon's `map_init`), e.g. the per-chunk arrays of a
    /// loop over [`CellPairs::after_chunks`].
    pub fn par_pairs_once_with<S, I, B>(&self, init: I, body: B) -> u64
    where
        I: Fn() -> S + Sync,
        B: Fn(&mut CellPairs<'_, D>, &mut S, usize, usize) -> u64 + Sync,
    {
        use std::sync::atomic::{AtomicU32, AtomicU64};
        let threads = rayon::current_num_threads();
        let sweep = self.grid.sweep_for(self.pair_width(), threads > 1);
        let stencil = self.cell_stencil();
        let order = &self.grid.order;
        let run = |b: usize| {
            let mut sum = 0;
            let mut cell = CellPairs {
                view: self,
                kept: Vec::new(),
                fallback: stencil.is_none(),
                chunk: PairChunk::new(),
            };
            let mut state = init();
            for &key in sweep.block(b) {
                if let Some(st) = &stencil {
                    self.near_cells(key, st, &mut cell.kept);
                }
                let (lo, hi) = (
                    self.grid.offsets[key as usize] as usize,
                    self.grid.offsets[key as usize + 1] as usize,
                );
                for (k, &i) in order[lo..hi].iter().enumerate() {
                    sum += body(&mut cell, &mut state, lo + k, i as usize);
                }
            }
            sum
        };
        if threads == 1 {
            // The phase order itself satisfies every wait.
            return (0..sweep.block_count()).map(run).sum();
        }
        let schedule = Schedule {
            sweep: &sweep,
            waiting: (0..sweep.block_count())
                .map(|b| AtomicU32::new(sweep.waits(b)))
                .collect(),
            total: AtomicU64::new(0),
            run: &run,
        };
        rayon::scope(|s| {
            for b in 0..sweep.block_count() {
                if sweep.waits(b) == 0 {
                    schedule.spawn(s, b);
                }
            }
        });
        // Every spawned job has ended when the scope returns.
        schedule.total.into_inner()
    }

    /// What sets the pair-once sweep's schedule: (R, σ), the largest radius
    /// (rounded up to f32) and how far particles have left their dense
    /// cells since the build. Both are maxima over particles, so the
    /// maxima over ranks of their views (of their particles and halos, in
    /// one [`GridLayout`]) are the values of the view of every particle.
    pub fn pair_extent(&self) -> (f64, f64) {
        (self.bounds.r_top, self.bounds.spill)
    }

    /// This view with the dense cells that hold a particle with `mark[i]`
    /// set noted, for [`CellPairs::after_chunks_marked`] (a rank marks its
    /// own particles). `mark` has one entry per particle.
    ///
    /// # Errors
    /// [`GridError::OutputLength`] for a `mark` of another length.
    pub fn with_marked(mut self, mark: &[bool]) -> Result<Self, GridError> {
        let g = self.grid;
        if mark.len() != g.n {
            return Err(GridError::OutputLength {
                expected: g.n,
                got: mark.len(),
            });
        }
        let cells = g.offsets.len() - 1;
        self.marked = Some(
            (0..cells)
                .into_par_iter()
                .with_min_len(1024)
                .map(|c| {
                    g.order[g.offsets[c] as usize..g.offsets[c + 1] as usize]
                        .iter()
                        .any(|&i| mark[i as usize])
                })
                .collect(),
        );
        Ok(self)
    }

    /// This view with its pair extent raised to (`radius`, `spill`) where
    /// they exceed its own (see [`Pruned::pair_extent`]): given the maxima
    /// over all ranks, every rank's sweep gets the blocks and phases of the
    /// whole set's, and each particle meets its neighbours in the same
    /// order. Larger values only coarsen the schedule; pairs stay exact.
    pub fn with_pair_extent(mut self, radius: f64, spill: f64) -> Self {
        self.bounds.r_top = self.bounds.r_top.max(radius);
        self.bounds.spill = self.bounds.spill.max(spill);
        self
    }

    /// The width w = R + 2σ that no pair spans in dense cells: R the largest
    /// radius, σ how far particles have left their dense cells since the
    /// build. Two particles in dense cells more than ⌈w/Δ⌉ apart along an
    /// axis (Δ the dense cell width) are farther apart than R.
    fn pair_width(&self) -> f64 {
        // A hair of slack over the f32 rounding of the bounds.
        (self.bounds.r_top + 2.0 * self.bounds.spill) * (1.0 + 1e-9)
    }

    /// The schedule of [`Pruned::par_pairs_once`] (see [`PairSweep`]) for
    /// this view's positions and radii: O(dense cells), no per-particle
    /// storage.
    pub fn pair_sweep(&self) -> PairSweep {
        self.grid.sweep_for(self.pair_width(), true)
    }

    /// Half-width in dense cells, per axis, of the stencil of dense cells
    /// that can hold a pair partner of a dense cell's particles (see
    /// [`Pruned::pair_width`]); `None` where cell
    /// pairs do not pay (more than [`MAX_CELL_PAIRS`] stencil cells or
    /// [`MAX_STENCIL_SPAN`] on an axis, as with widely varying radii) or the
    /// stencil would wrap a periodic axis onto itself.
    fn cell_stencil(&self) -> Option<[i64; D]> {
        let g = self.grid;
        let n_d = 1i64 << g.level_dense;
        let w = self.pair_width();
        let mut half = [0i64; D];
        let mut cells = 1i64;
        for (a, h) in half.iter_mut().enumerate() {
            let s = (w / (g.extent[a] / n_d as f64)).ceil();
            // NaN (no radius) fails the test too.
            if s.is_nan() || s > ((MAX_STENCIL_SPAN - 1) / 2) as f64 {
                return None;
            }
            let s = s as i64;
            if g.period[a] > 0.0 && 2 * s + 1 > n_d {
                return None;
            }
            *h = s;
            cells = cells.saturating_mul(2 * s + 1);
        }
        (cells <= MAX_CELL_PAIRS).then_some(half)
    }

    /// The dense cells after dense cell `key` in cell order (and `key`
    /// itself) whose particles' bounding box comes within a pair's reach of
    /// its own: (run, cell, image shift), in cell order, into `kept`.
    fn near_cells(&self, key: u32, half: &[i64; D], kept: &mut Vec<NearCell<D>>) {
        kept.clear();
        let g = self.grid;
        let b = &self.bounds;
        let a = key as usize;
        if g.offsets[a] == g.offsets[a + 1] {
            return;
        }
        let n_d = 1i64 << g.level_dense;
        let c = decode::<D>(key as u64);
        let count: [i64; D] = std::array::from_fn(|ax| 2 * half[ax] + 1);
        // Per axis, once per cell: each stencil offset's Morton bits, image
        // shift, whether it exists (open axes end), and the gap between
        // this cell's box and the other cell's extent widened by the spill
        // (no particle of it lies closer), so that most stencil cells are
        // dismissed by a few table reads, before their bounds are loaded.
        let mut bits = [[0u64; MAX_STENCIL_SPAN]; D];
        let mut shift = [[0.0f64; MAX_STENCIL_SPAN]; D];
        let mut gap2 = [[0.0f64; MAX_STENCIL_SPAN]; D];
        let mut exists = [[true; MAX_STENCIL_SPAN]; D];
        for ax in 0..D {
            let w = g.extent[ax] / n_d as f64;
            let (lo_a, hi_a) = (b.lo[a][ax] as f64, b.hi[a][ax] as f64);
            for t in 0..count[ax] as usize {
                let u = c[ax] as i64 + t as i64 - half[ax];
                let mut wrapped = u;
                if u < 0 || u >= n_d {
                    if g.period[ax] == 0.0 {
                        exists[ax][t] = false;
                        continue;
                    }
                    shift[ax][t] = if u < 0 { -g.period[ax] } else { g.period[ax] };
                    wrapped = u.rem_euclid(n_d);
                }
                bits[ax][t] = spread::<D>(wrapped as u32) << ax;
                let cell_lo = g.origin[ax] + u as f64 * w - b.spill;
                let cell_hi = g.origin[ax] + (u + 1) as f64 * w + b.spill;
                let d = (cell_lo - hi_a).max(lo_a - cell_hi).max(0.0);
                gap2[ax][t] = d * d;
            }
        }
        let reach_top2 = b.r_top * b.r_top;
        g.odometer(&count, |idx| {
            let mut k = 0u64;
            let mut d2 = 0.0;
            for ax in 0..D {
                let t = idx[ax] as usize;
                if !exists[ax][t] {
                    return;
                }
                k |= bits[ax][t];
                d2 += gap2[ax][t];
            }
            let k = k as usize;
            // Cells before this one in cell order pair with it from their
            // side; cells beyond any radius hold no partner.
            if k < a || d2 * (1.0 - 1e-9) >= reach_top2 {
                return;
            }
            let (lo, hi) = (g.offsets[k], g.offsets[k + 1]);
            if lo == hi {
                return;
            }
            let sh = SVector::<f64, D>::from_fn(|ax, _| shift[ax][idx[ax] as usize]);
            // Box-to-box distance, the other cell in its image.
            let mut d2 = 0.0;
            for ax in 0..D {
                let (lo_b, hi_b) = (b.lo[k][ax] as f64 + sh[ax], b.hi[k][ax] as f64 + sh[ax]);
                let (lo_a, hi_a) = (b.lo[a][ax] as f64, b.hi[a][ax] as f64);
                let d = (lo_b - hi_a).max(lo_a - hi_b).max(0.0);
                d2 += d * d;
            }
            let reach = b.r_max[a].max(b.r_max[k]) as f64;
            if d2 * (1.0 - 1e-12) < reach * reach {
                kept.push(NearCell {
                    lo,
                    hi,
                    cell: k as u32,
                    shift: sh,
                });
            }
        });
        kept.sort_unstable_by_key(|n| n.lo);
    }

    /// The grid this view queries.
    pub fn grid(&self) -> &NeighbourGrid<D> {
        self.grid
    }

    /// Bytes held by the bounding boxes.
    pub fn bytes(&self) -> usize {
        (8 * D + 4) * self.bounds.r_max.len()
    }
}
