//! The neighbour grid: a hierarchy of nested cell grids over one
//! Morton-ordered particle array.

use crate::morton::encode;
use crate::{GridError, SimBox};
use nalgebra::SVector;
use rayon::prelude::*;

/// Ratio of the cell width at the query level to the search radius: a query
/// of reach R scans the finest level whose cells are at least κR wide, so
/// it visits at most ⌈2/κ⌉ + 1 cells per axis. κ = 1/2 trades a 4–5 cell
/// stencil per axis (pruned by distance) for a candidate volume near
/// (2R + R/2)^d instead of (3R)^d.
const KAPPA: f64 = 0.5;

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
    origin: [f64; D],
    extent: [f64; D],
    skin: f64,
    level_max: u32,
    level_dense: u32,
    /// Particle indices in cell (Morton) order.
    order: Vec<u32>,
    /// Morton key below the dense level, aligned with `order`; empty when
    /// `level_max == level_dense`.
    sub: Vec<u32>,
    /// Start of each dense cell's run in `order`, plus the end.
    offsets: Vec<u32>,
    /// Largest reach (radius + skin, rounded up) per cell, levels 0..=ℓ_d.
    reach_max: Vec<Vec<f32>>,
}

/// The cell runs of one query: level, wrapped coordinates per axis.
#[derive(Clone, Copy)]
struct Stencil<const D: usize> {
    level: u32,
    start: [i64; D],
    count: [i64; D],
}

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
const fn max_bits(d: usize) -> u32 {
    match d {
        1 | 2 => 31,
        3 => 21,
        _ => (63 / d) as u32,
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

        // The grid's extent: the periodic box, or the particles' span.
        let mut origin = [0.0; D];
        let mut extent = [0.0; D];
        for a in 0..D {
            match simbox.axes()[a] {
                crate::Axis::Periodic { lo, hi } => {
                    origin[a] = lo;
                    extent[a] = hi - lo;
                }
                crate::Axis::Open => {
                    let (lo, hi) = positions
                        .iter()
                        .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), x| {
                            (lo.min(x[a]), hi.max(x[a]))
                        });
                    let span = hi - lo;
                    origin[a] = if n == 0 { 0.0 } else { lo };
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

        let mut grid = NeighbourGrid {
            simbox: *simbox,
            n,
            origin,
            extent,
            skin,
            level_max: max_bits(D),
            level_dense: 0,
            order: Vec::new(),
            sub: Vec::new(),
            offsets: Vec::new(),
            reach_max: Vec::new(),
        };
        let dense_cells = (n / DENSE_FILL).max(1);
        let mut level_dense = 0;
        while level_dense < max_bits(D) && (1usize << (D as u32 * (level_dense + 1))) <= dense_cells
        {
            level_dense += 1;
        }
        let wanted = if r_min.is_finite() {
            grid.level_for(r_min)
        } else {
            0
        };
        // Sub-keys below the dense level must fit in 31 bits.
        let level_max = wanted.min(level_dense + 31 / D as u32);
        grid.level_dense = level_dense.min(level_max);
        grid.level_max = level_max;
        grid.bin(positions, radii);
        Ok(grid)
    }

    /// Counting sort into the dense cells, then Morton order inside them.
    fn bin(&mut self, positions: &[SVector<f64, D>], radii: &[f64]) {
        let shift = self.level_max - self.level_dense;
        let cells_axis = 1u64 << self.level_max;
        let sub_mask = (1u32 << shift) - 1;
        // Keys in parallel: (dense key, sub-key).
        let keys: Vec<(u32, u32)> = positions
            .par_iter()
            .with_min_len(4096)
            .map(|x| {
                let mut c = [0u32; D];
                for a in 0..D {
                    let u = (x[a] - self.origin[a]) / self.extent[a] * cells_axis as f64;
                    c[a] = (u.max(0.0) as u64).min(cells_axis - 1) as u32;
                }
                let dense = encode::<D>(&c.map(|v| v >> shift)) as u32;
                let sub = encode::<D>(&c.map(|v| v & sub_mask)) as u32;
                (dense, sub)
            })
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

    /// `data` permuted into cell order.
    pub fn reorder<T: Clone>(&self, data: &[T]) -> Vec<T> {
        self.order
            .iter()
            .map(|&i| data[i as usize].clone())
            .collect()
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
        let e_min = self.extent.iter().copied().fold(f64::INFINITY, f64::min);
        let mut level = 0;
        let mut w = e_min;
        while level < self.level_max && 0.5 * w >= KAPPA * reach {
            w *= 0.5;
            level += 1;
        }
        level
    }

    /// The cells that a ball of radius `reach` around `x` can touch at
    /// `level`, per axis: first coordinate (unwrapped) and count.
    #[inline]
    fn stencil(&self, x: &SVector<f64, D>, reach: f64, level: u32) -> Stencil<D> {
        let n = 1i64 << level;
        let mut start = [0i64; D];
        let mut count = [0i64; D];
        for a in 0..D {
            let inv_w = n as f64 / self.extent[a];
            let u = (x[a] - self.origin[a]) * inv_w;
            let lo = (u - reach * inv_w).floor() as i64;
            let hi = (u + reach * inv_w).floor() as i64;
            if self.simbox.period(a).is_some() {
                if hi - lo + 1 >= n {
                    start[a] = 0;
                    count[a] = n;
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
        Stencil {
            level,
            start,
            count,
        }
    }

    /// Squared distance from `x` to cell `c` (wrapped coordinates) at
    /// `level`, with the minimum image on periodic axes.
    #[inline(always)]
    fn cell_distance2(&self, x: &SVector<f64, D>, c: &[u32; D], level: u32) -> f64 {
        let n = (1u64 << level) as f64;
        let mut d2 = 0.0;
        for a in 0..D {
            let w = self.extent[a] / n;
            let periodic = self.simbox.period(a).is_some();
            let mut u = (x[a] - self.origin[a]) / w;
            if periodic {
                // A drifted position may sit just outside the box.
                u = u.rem_euclid(n);
            }
            let c0 = c[a] as f64;
            let d = if u >= c0 && u <= c0 + 1.0 {
                0.0
            } else if periodic {
                let up = (c0 - u).rem_euclid(n);
                let down = (u - c0 - 1.0).rem_euclid(n);
                up.min(down)
            } else if u < c0 {
                c0 - u
            } else {
                u - c0 - 1.0
            };
            d2 += (d * w) * (d * w);
        }
        d2
    }

    /// The run of `order` holding cell `c` (wrapped coordinates) at `level`.
    #[inline(always)]
    fn cell_run(&self, c: &[u32; D], level: u32) -> (usize, usize) {
        let d = D as u32;
        if level <= self.level_dense {
            let shift = d * (self.level_dense - level);
            let key = (encode::<D>(c) << shift) as usize;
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
    fn cell_reach(&self, c: &[u32; D], level: u32) -> f64 {
        let (c, level) = if level > self.level_dense {
            let s = level - self.level_dense;
            (c.map(|v| v >> s), self.level_dense)
        } else {
            (*c, level)
        };
        self.reach_max[level as usize][encode::<D>(&c) as usize] as f64
    }

    /// Calls `f` with the wrapped coordinates and squared distance of every
    /// stencil cell closer than `reach` to `x`.
    #[inline(always)]
    fn for_each_cell(
        &self,
        x: &SVector<f64, D>,
        reach: f64,
        st: &Stencil<D>,
        mut f: impl FnMut(&[u32; D], f64),
    ) {
        if st.count.contains(&0) {
            return;
        }
        let n = 1i64 << st.level;
        let reach2 = reach * reach;
        let mut idx = [0i64; D];
        loop {
            let c: [u32; D] = std::array::from_fn(|a| (st.start[a] + idx[a]).rem_euclid(n) as u32);
            let d2 = self.cell_distance2(x, &c, st.level);
            if d2 < reach2 {
                f(&c, d2);
            }
            // Odometer over the stencil.
            let mut a = 0;
            loop {
                idx[a] += 1;
                if idx[a] < st.count[a] {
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
    /// the current `positions` and `radii`. Returns the number of distance
    /// evaluations, the measure of the query's work.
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

    #[inline]
    fn gather_unchecked<F>(
        &self,
        positions: &[SVector<f64, D>],
        radii: &[f64],
        i: usize,
        mut f: F,
    ) -> usize
    where
        F: FnMut(usize, &SVector<f64, D>, f64),
    {
        let x = positions[i];
        let r = radii[i];
        let reach = r + self.skin;
        let r2 = r * r;
        let st = self.stencil(&x, reach, self.level_for(reach));
        let mut evaluated = 0;
        self.for_each_cell(&x, reach, &st, |c, _| {
            let (lo, hi) = self.cell_run(c, st.level);
            evaluated += hi - lo;
            for &j in &self.order[lo..hi] {
                let j = j as usize;
                let dx = self.simbox.separation(&x, &positions[j]);
                let d2 = dx.norm_squared();
                if d2 < r2 {
                    f(j, &dx, d2.sqrt());
                }
            }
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
        Ok(self.symmetric_unchecked(positions, radii, i, f))
    }

    #[inline]
    fn symmetric_unchecked<F>(
        &self,
        positions: &[SVector<f64, D>],
        radii: &[f64],
        i: usize,
        mut f: F,
    ) -> usize
    where
        F: FnMut(usize, &SVector<f64, D>, f64),
    {
        let x = positions[i];
        let r_i = radii[i];
        let reach_i = r_i + self.skin;
        let top_reach = reach_i.max(self.reach_max[0][0] as f64);
        let level = self.level_for(top_reach).min(self.level_dense);
        let st = self.stencil(&x, top_reach, level);
        let mut evaluated = 0;
        let mut visit = |c: &[u32; D], level: u32| {
            let (lo, hi) = self.cell_run(c, level);
            evaluated += hi - lo;
            for &j in &self.order[lo..hi] {
                let j = j as usize;
                let dx = self.simbox.separation(&x, &positions[j]);
                let d2 = dx.norm_squared();
                let r = r_i.max(radii[j]);
                if d2 < r * r {
                    f(j, &dx, d2.sqrt());
                }
            }
        };
        self.for_each_cell(&x, top_reach, &st, |c, d2| {
            self.descend(&x, reach_i, c, level, d2, &mut visit);
        });
        evaluated
    }

    /// Scans cell `c` if it is as fine as the querying particle's reach calls
    /// for, else recurses into those of its 2^D children that can hold a
    /// symmetric neighbour.
    fn descend(
        &self,
        x: &SVector<f64, D>,
        reach_i: f64,
        c: &[u32; D],
        level: u32,
        d2: f64,
        visit: &mut impl FnMut(&[u32; D], u32),
    ) {
        let reach = reach_i.max(self.cell_reach(c, level));
        if d2 >= reach * reach {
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
            visit(c, level);
            return;
        }
        for bits in 0..(1u32 << D) {
            let child: [u32; D] = std::array::from_fn(|a| 2 * c[a] + ((bits >> a) & 1));
            let d2c = self.cell_distance2(x, &child, level + 1);
            self.descend(x, reach_i, &child, level + 1, d2c, visit);
        }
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
        self.check_query(positions, radii)?;
        self.check_output(out.len())?;
        Ok(out
            .par_iter_mut()
            .enumerate()
            .with_min_len(256)
            .map(|(i, acc)| {
                self.gather_unchecked(positions, radii, i, |j, dx, r| f(i, acc, j, dx, r)) as u64
            })
            .sum())
    }

    /// Symmetric query over every particle in parallel, as
    /// [`NeighbourGrid::par_gather`] with |r_ij| < max(r_i, r_j).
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
        self.check_query(positions, radii)?;
        self.check_output(out.len())?;
        Ok(out
            .par_iter_mut()
            .enumerate()
            .with_min_len(256)
            .map(|(i, acc)| {
                self.symmetric_unchecked(positions, radii, i, |j, dx, r| f(i, acc, j, dx, r)) as u64
            })
            .sum())
    }
}
