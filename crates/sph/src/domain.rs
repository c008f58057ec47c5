//! The particles one rank of a distributed run holds, and the collective
//! steps that keep them fit for the held passes ([`Domain`], [`Transport`]).

use crate::{Held, Particles, Ranks, SphError};
use hydrokit_grid::{
    merge_histograms, Domains, GridCache, GridLayout, GridSummary, HaloMap, KeySpace, SimBox,
};
use nalgebra::SVector;

/// Moves words between the ranks of a distributed run: MPI collectives in
/// a real run, channels or shared memory between threads in a test. Every
/// rank calls the methods in the same order. Words are `u64`, so an `f64`
/// travels as its bits and arrives unchanged.
pub trait Transport: Send {
    /// This rank's number, 0..[`Transport::ranks`].
    fn rank(&self) -> usize;
    /// The number of ranks.
    fn ranks(&self) -> usize;
    /// Every rank's `mine`, in rank order (an all-gather with varying
    /// lengths).
    ///
    /// # Errors
    /// The transport's failure ([`SphError::Ranks`]).
    fn all_gather(&mut self, mine: &[u64]) -> Result<Vec<Vec<u64>>, SphError>;
    /// Sends `send[q]` to rank q and returns what every rank sent this
    /// one, in rank order (an all-to-all with varying lengths).
    ///
    /// # Errors
    /// The transport's failure ([`SphError::Ranks`]).
    fn all_to_all(&mut self, send: Vec<Vec<u64>>) -> Result<Vec<Vec<u64>>, SphError>;
}

/// Element-wise maxima of `values` over the ranks (exact in any order).
pub fn max_over_ranks(t: &mut dyn Transport, values: &mut [f64]) -> Result<(), SphError> {
    let words: Vec<u64> = values.iter().map(|v| v.to_bits()).collect();
    for other in t.all_gather(&words)? {
        for (v, w) in values.iter_mut().zip(other) {
            let w = f64::from_bits(w);
            // NaN wins, so that every rank sees it.
            *v = if v.is_nan() || w.is_nan() {
                f64::NAN
            } else {
                v.max(w)
            };
        }
    }
    Ok(())
}

/// Element-wise sums of `values` over the ranks (integers: exact).
pub fn sum_over_ranks(t: &mut dyn Transport, values: &mut [u64]) -> Result<(), SphError> {
    let all = t.all_gather(values)?;
    for (k, v) in values.iter_mut().enumerate() {
        *v = all.iter().map(|o| o[k]).sum();
    }
    Ok(())
}

/// The error of a rank whose collective step failed elsewhere.
fn another_rank() -> SphError {
    SphError::Ranks("another rank failed in the same step".into())
}

/// A [`Transport`] as the [`Ranks`] of the held passes.
struct Link<'a>(&'a mut dyn Transport);

impl Ranks for Link<'_> {
    fn max(&mut self, values: &mut [f64], failed: bool) -> Result<bool, SphError> {
        let mut v: Vec<f64> = values.to_vec();
        v.push(if failed { 1.0 } else { 0.0 });
        max_over_ranks(self.0, &mut v)?;
        values.copy_from_slice(&v[..values.len()]);
        Ok(v[values.len()] > 0.0)
    }
}

/// How a [`Domain`] cuts and widens.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DomainConfig {
    /// The neighbour grid's Verlet skin.
    pub skin: f64,
    /// The kernel's support in units of h.
    pub support: f64,
    /// A particle's halo width at a cut, in supports (beyond twice the
    /// skin): room for h to grow before the halo is widened.
    pub halo: f64,
    /// Most halo widenings per pass.
    pub max_widenings: usize,
}

/// The particles one rank of a distributed run holds: its own, cut from
/// the whole set along the Morton curve in pieces of equal count, and halo
/// copies of the other ranks' particles within reach of them, all in the
/// whole set's relative order (each particle's place in it, `order`, is a
/// number that travels with it); with the grid they are binned in,
/// pinned to the whole set's layout. Per-particle columns of the caller's
/// (a viscosity switch's α, the scene's particle numbers) travel with the
/// particles.
///
/// The collective steps ([`Domain::cut`], [`Domain::prepare`],
/// [`Domain::exchange`], [`Domain::attempt`], [`Domain::renumber`]) are
/// called by every rank in the same order, [`Domain::cut`] first. With
/// them, [`crate::compute_density_held`] and
/// [`crate::compute_forces_held`] give every rank's own particles the
/// one-process passes' bits (see [`Held`]). After the caller updates the
/// particles (a kick, a drift), the halo copies are stale until
/// [`Domain::exchange`] refreshes them; the next
/// [`Domain::prepare`] or [`Domain::attempt`] must come after it. The
/// `order` numbers are the particles' indices in the one-process arrays,
/// each on one rank; `halo`, `order` and `cache` are for reading (the
/// steps keep them consistent). A collective step that fails on one rank
/// fails on every rank (the others with [`SphError::Ranks`]), so none waits
/// for another. The cut balances particle counts in whole dense cells of
/// the grid, so with few particles per rank the pieces are uneven (some
/// may be empty).
pub struct Domain<const D: usize> {
    simbox: SimBox<D>,
    config: DomainConfig,
    /// The held particles: own and halo copies, in `order`.
    pub particles: Particles<D>,
    /// Each held particle's place in the whole set's order (ascending).
    pub order: Vec<u64>,
    /// The caller's per-particle columns (each as long as `particles`).
    pub columns: Vec<Vec<f64>>,
    /// Whether each held particle is a halo copy.
    pub halo: Vec<bool>,
    width: Vec<f64>,
    x_cut: Vec<SVector<f64, D>>,
    /// Per rank, the held indices of the own particles it has copies of.
    exports: Vec<Vec<usize>>,
    /// Per rank, the held slots of the copies it sends, in its order.
    imports: Vec<Vec<usize>>,
    /// The grid of the held particles.
    pub cache: GridCache<D>,
    cuts: u64,
    widenings: u64,
    /// Cuts made by [`Domain::prepare`]: where one process rebuilds.
    rebuilds: u64,
    /// Reuses counted by the grids replaced so far.
    reuses_before: u64,
}

/// The fields the held passes write, kept to put back when a pass is
/// run again.
struct Outputs<const D: usize> {
    scalars: [Vec<f64>; 9],
    dvdt: Vec<SVector<f64, D>>,
}

impl<const D: usize> Outputs<D> {
    fn of(p: &Particles<D>) -> Self {
        Self {
            scalars: [
                p.h.clone(),
                p.rho.clone(),
                p.f.clone(),
                p.div_v.clone(),
                p.curl_v.clone(),
                p.p.clone(),
                p.c.clone(),
                p.dthermal_dt.clone(),
                p.v_sig.clone(),
            ],
            dvdt: p.dvdt.clone(),
        }
    }

    fn restore(self, p: &mut Particles<D>) {
        let [h, rho, f, div_v, curl_v, pr, c, dth, v_sig] = self.scalars;
        (p.h, p.rho, p.f, p.div_v, p.curl_v) = (h, rho, f, div_v, curl_v);
        (p.p, p.c, p.dthermal_dt, p.v_sig) = (pr, c, dth, v_sig);
        p.dvdt = self.dvdt;
    }
}

/// Words per particle record beyond the columns: order, x, v, m, h,
/// thermal, ρ, P, c, f, dv/dt, dthermal/dt, ∇·v, ∇×v, v_sig, width.
const fn record_words(d: usize) -> usize {
    1 + 4 * d + 12
}

impl<const D: usize> Domain<D> {
    /// A rank's start: `particles` (with `order` and `columns`) are its
    /// own, any share of the whole set; [`Domain::cut`] then cuts the set
    /// and gives each rank its halo.
    ///
    /// # Errors
    /// Columns or orders of the wrong length ([`SphError::LengthMismatch`]).
    pub fn new(
        simbox: SimBox<D>,
        config: DomainConfig,
        particles: Particles<D>,
        order: Vec<u64>,
        columns: Vec<Vec<f64>>,
    ) -> Result<Self, SphError> {
        let n = particles.len();
        for (field, got) in std::iter::once(("order", order.len()))
            .chain(columns.iter().map(|c| ("columns", c.len())))
        {
            if got != n {
                return Err(SphError::LengthMismatch {
                    field,
                    got,
                    expected: n,
                });
            }
        }
        let cache = GridCache::new(config.skin)?;
        Ok(Self {
            simbox,
            config,
            halo: vec![false; n],
            width: vec![0.0; n],
            x_cut: particles.x.clone(),
            particles,
            order,
            columns,
            exports: Vec::new(),
            imports: Vec::new(),
            cache,
            cuts: 0,
            widenings: 0,
            rebuilds: 0,
            reuses_before: 0,
        })
    }

    /// Cuts made so far.
    pub fn cuts(&self) -> u64 {
        self.cuts
    }

    /// The neighbour-grid builds and reuses one process counts over the
    /// same passes since this domain was made: a cut by
    /// [`Domain::prepare`] is a build (the pass after it, which reuses the
    /// new grid here, is the one-process call that built it), and every
    /// other call of a grid a reuse. Cuts made otherwise (the first,
    /// widenings, [`Domain::cut_as_built`]) are not one-process builds.
    pub fn grid_counts(&self) -> (u64, u64) {
        let reuses = self.reuses_before + self.cache.reuses();
        (self.rebuilds, reuses.saturating_sub(self.rebuilds))
    }

    /// Halo widenings made so far.
    pub fn widenings(&self) -> u64 {
        self.widenings
    }

    /// The number of own particles.
    pub fn owned(&self) -> usize {
        self.halo.iter().filter(|&&h| !h).count()
    }

    /// The largest halo width: just below half the shortest periodic box
    /// (a wider one would meet a particle's own images).
    fn width_cap(&self) -> f64 {
        (0..D)
            .filter_map(|a| self.simbox.period(a))
            .fold(f64::INFINITY, |c, l| c.min(0.5 * l * (1.0 - 1e-9)))
    }

    /// Particle k's record: its fields, halo width and columns.
    fn record(&self, k: usize, out: &mut Vec<u64>) {
        let p = &self.particles;
        out.push(self.order[k]);
        let mut f = |v: f64| out.push(v.to_bits());
        for a in 0..D {
            f(p.x[k][a]);
        }
        for a in 0..D {
            f(p.v[k][a]);
        }
        for v in [
            p.m[k],
            p.h[k],
            p.thermal[k],
            p.rho[k],
            p.p[k],
            p.c[k],
            p.f[k],
        ] {
            f(v);
        }
        for a in 0..D {
            f(p.dvdt[k][a]);
        }
        for a in 0..D {
            f(self.x_cut[k][a]);
        }
        for v in [
            p.dthermal_dt[k],
            p.div_v[k],
            p.curl_v[k],
            p.v_sig[k],
            self.width[k],
        ] {
            f(v);
        }
        for c in &self.columns {
            f(c[k]);
        }
    }

    /// Writes a record into held slot k.
    fn put(&mut self, k: usize, r: &[u64]) {
        let p = &mut self.particles;
        let mut at = 1;
        let mut g = || {
            at += 1;
            f64::from_bits(r[at - 1])
        };
        self.order[k] = r[0];
        for a in 0..D {
            p.x[k][a] = g();
        }
        for a in 0..D {
            p.v[k][a] = g();
        }
        p.m[k] = g();
        p.h[k] = g();
        p.thermal[k] = g();
        p.rho[k] = g();
        p.p[k] = g();
        p.c[k] = g();
        p.f[k] = g();
        for a in 0..D {
            p.dvdt[k][a] = g();
        }
        for a in 0..D {
            self.x_cut[k][a] = g();
        }
        p.dthermal_dt[k] = g();
        p.div_v[k] = g();
        p.curl_v[k] = g();
        p.v_sig[k] = g();
        self.width[k] = g();
        for c in 0..self.columns.len() {
            self.columns[c][k] = g();
        }
    }

    /// Holds the own particles only (their records kept as they are).
    fn drop_halo(&mut self) {
        let stride = self.stride();
        let mut words = Vec::with_capacity(self.owned() * stride);
        for k in (0..self.halo.len()).filter(|&k| !self.halo[k]) {
            self.record(k, &mut words);
        }
        self.hold(words.chunks(stride).map(|r| (r.to_vec(), false)).collect());
    }

    /// Words per record.
    fn stride(&self) -> usize {
        record_words(D) + self.columns.len()
    }

    /// Replaces the held particles by `records` (each with whether it is a
    /// halo copy), held in order.
    fn hold(&mut self, mut records: Vec<(Vec<u64>, bool)>) {
        records.sort_by_key(|(r, _)| r[0]);
        let n = records.len();
        let zero = SVector::<f64, D>::zeros();
        let p = &mut self.particles;
        p.x = vec![zero; n];
        p.v = vec![zero; n];
        p.dvdt = vec![zero; n];
        for v in [
            &mut p.m,
            &mut p.h,
            &mut p.thermal,
            &mut p.rho,
            &mut p.p,
            &mut p.c,
            &mut p.f,
            &mut p.dthermal_dt,
            &mut p.div_v,
            &mut p.curl_v,
            &mut p.v_sig,
        ] {
            *v = vec![0.0; n];
        }
        self.order = vec![0; n];
        self.x_cut = vec![zero; n];
        self.width = vec![0.0; n];
        for c in &mut self.columns {
            *c = vec![0.0; n];
        }
        self.halo = records.iter().map(|(_, h)| *h).collect();
        for (k, (r, _)) in records.iter().enumerate() {
            self.put(k, r);
        }
    }

    /// Each rank's held particles are its own plus, for every own particle
    /// of another rank within its halo width (at the positions `x`, wrapped),
    /// a copy: the export lists (own held indices) per rank.
    fn exports_for(
        &self,
        t: &mut dyn Transport,
        x: &[SVector<f64, D>],
    ) -> Result<Vec<Vec<usize>>, SphError> {
        let own: Vec<usize> = (0..self.halo.len()).filter(|&k| !self.halo[k]).collect();
        let xo: Vec<_> = own.iter().map(|&k| x[k]).collect();
        let wo: Vec<_> = own.iter().map(|&k| self.width[k]).collect();
        let (lo, hi) = self.bounds(t, &xo)?;
        let mut largest = [wo.iter().copied().fold(0.0, f64::max)];
        max_over_ranks(t, &mut largest)?;
        let coarse = KeySpace::for_reach(&self.simbox, lo, hi, largest[0], 10)?;
        // A rank whose reach failed still takes part, flagged by a first
        // word of 1 (an odd length).
        let reach = coarse.reach(&xo, &wo);
        let words: Vec<u64> = match &reach {
            Ok(reach) => reach
                .iter()
                .flat_map(|&(key, r)| [key, r.to_bits()])
                .collect(),
            Err(_) => vec![1],
        };
        let all = t.all_gather(&words)?;
        reach?;
        if all.iter().any(|w| w.len() % 2 == 1) {
            return Err(another_rank());
        }
        let reaches: Vec<Vec<(u64, f64)>> = all
            .into_iter()
            .map(|w| w.chunks(2).map(|c| (c[0], f64::from_bits(c[1]))).collect())
            .collect();
        let map = HaloMap::new(coarse, &reaches)?;
        let lists = map.exports(t.rank(), &xo, &wo)?;
        let mut out = vec![Vec::new(); t.ranks()];
        for (q, list) in lists.into_iter().enumerate() {
            out[q] = list.into_iter().map(|i| own[i]).collect();
        }
        Ok(out)
    }

    /// The bounds of every rank's `x` together (a hair wider above, so a
    /// key space holds them all).
    fn bounds(
        &self,
        t: &mut dyn Transport,
        x: &[SVector<f64, D>],
    ) -> Result<([f64; D], [f64; D]), SphError> {
        let mut v = vec![f64::NEG_INFINITY; 2 * D];
        for xi in x {
            for a in 0..D {
                v[a] = v[a].max(-xi[a]);
                v[D + a] = v[D + a].max(xi[a]);
            }
        }
        max_over_ranks(t, &mut v)?;
        let lo = std::array::from_fn(|a| -v[a]);
        let hi = std::array::from_fn(|a| {
            let h: f64 = v[D + a];
            h + 1e-9 * h.abs().max(1.0)
        });
        Ok((lo, hi))
    }

    /// Sends copies of the exported particles (`exports`) and holds the own
    /// particles and the copies received.
    fn take_halo(
        &mut self,
        t: &mut dyn Transport,
        exports: Vec<Vec<usize>>,
    ) -> Result<(), SphError> {
        let stride = self.stride();
        let send: Vec<Vec<u64>> = exports
            .iter()
            .map(|list| {
                let mut w = Vec::with_capacity(list.len() * stride);
                for &k in list {
                    self.record(k, &mut w);
                }
                w
            })
            .collect();
        let got = t.all_to_all(send)?;
        let export_orders: Vec<Vec<u64>> = exports
            .iter()
            .map(|list| list.iter().map(|&k| self.order[k]).collect())
            .collect();
        let mut records: Vec<(Vec<u64>, bool)> = Vec::new();
        let mut w = Vec::with_capacity(stride);
        for k in (0..self.halo.len()).filter(|&k| !self.halo[k]) {
            w.clear();
            self.record(k, &mut w);
            records.push((w.clone(), false));
        }
        // Which rank each copy came from, in its order.
        let mut from: Vec<(u64, usize)> = Vec::new();
        for (q, words) in got.iter().enumerate() {
            for r in words.chunks(stride) {
                from.push((r[0], q));
                records.push((r.to_vec(), true));
            }
        }
        self.hold(records);
        // The held slots of each rank's copies and of the own exports.
        let slot = |o: u64, order: &[u64]| order.binary_search(&o).expect("held");
        self.imports = vec![Vec::new(); t.ranks()];
        for (o, q) in from {
            self.imports[q].push(slot(o, &self.order));
        }
        self.exports = export_orders
            .iter()
            .map(|os| os.iter().map(|&o| slot(o, &self.order)).collect())
            .collect();
        Ok(())
    }

    /// Cuts the whole set again (every rank calls it): the own particles
    /// are wrapped into the periodic box and cut along the Morton curve of
    /// the grid's dense cells (in the layout of every rank's particles for
    /// grid radii `radii(h)`) in pieces of equal count, so that each dense
    /// cell lies on one rank; each particle goes to its new rank, every rank takes
    /// the halo the others export to it for halo widths of
    /// [`DomainConfig::halo`] supports plus twice the skin, and the grids
    /// are built in that layout (as the one-process cache builds).
    ///
    /// # Errors
    /// The transport's failure, or a position the grid refuses.
    pub fn cut(
        &mut self,
        t: &mut dyn Transport,
        radii: &dyn Fn(&[f64]) -> Vec<f64>,
    ) -> Result<(), SphError> {
        // Own particles only, wrapped.
        self.drop_halo();
        for x in &mut self.particles.x {
            self.simbox.wrap(x);
        }
        // The layout of every rank's particles together, as the
        // one-process cache builds for these radii.
        let r = radii(&self.particles.h);
        let summary = GridSummary::of(&self.simbox, &self.particles.x, &r, self.config.skin);
        let layout = merged_layout(t, &self.simbox, summary.map_err(SphError::from))?;
        let x = self.particles.x.clone();
        self.migrate(t, &layout, &x)?;
        self.take_fresh_halo(t)?;
        // The grid in that layout.
        let r = radii(&self.particles.h);
        self.fresh_grid(&layout, None, &r)?;
        self.cuts += 1;
        Ok(())
    }

    /// The first cut of a run that goes on from one process's state (its
    /// particles scattered, or a checkpoint resumed): the grid is built
    /// where that process's grid was, at `x_built` with search radii
    /// `r_built` (the own particles' positions and radii at its last build,
    /// [`GridCache::state`]), so its cells, its order and its reuse until
    /// the next rebuild are that grid's. The particles keep their current
    /// positions (one process wraps them only at a build). Otherwise as
    /// [`Domain::cut`].
    ///
    /// # Errors
    /// As [`Domain::cut`]; build inputs of the wrong length
    /// ([`SphError::LengthMismatch`], on every rank).
    pub fn cut_as_built(
        &mut self,
        t: &mut dyn Transport,
        x_built: &[SVector<f64, D>],
        r_built: &[f64],
    ) -> Result<(), SphError> {
        self.drop_halo();
        let n = self.particles.len();
        // A rank whose inputs do not fit still joins the collectives.
        let summary = if x_built.len() != n || r_built.len() != n {
            let got = if x_built.len() != n {
                x_built.len()
            } else {
                r_built.len()
            };
            Err(SphError::LengthMismatch {
                field: "the positions and radii of the build",
                got,
                expected: n,
            })
        } else {
            GridSummary::of(&self.simbox, x_built, r_built, self.config.skin)
                .map_err(SphError::from)
        };
        let layout = merged_layout(t, &self.simbox, summary)?;
        // The build's positions and radii travel as columns.
        let extra = self.columns.len();
        for a in 0..D {
            self.columns.push(x_built.iter().map(|x| x[a]).collect());
        }
        self.columns.push(r_built.to_vec());
        self.migrate(t, &layout, x_built)?;
        self.take_fresh_halo(t)?;
        let r = self.columns.pop().expect("pushed above");
        let x_cols: Vec<Vec<f64>> = self.columns.drain(extra..).collect();
        let mut x: Vec<SVector<f64, D>> = (0..self.particles.len())
            .map(|k| SVector::from_fn(|a, _| x_cols[a][k]))
            .collect();
        self.fresh_grid(&layout, Some(&mut x), &r)?;
        self.cuts += 1;
        Ok(())
    }

    /// Sends every own particle to the rank of its dense cell (at `at`, one
    /// position per own particle) in `layout`: equal counts along the
    /// grid's dense cells, so that each cell, and so a run of the whole
    /// set's cell order, is one rank's.
    fn migrate(
        &mut self,
        t: &mut dyn Transport,
        layout: &GridLayout<D>,
        at: &[SVector<f64, D>],
    ) -> Result<(), SphError> {
        let ranks = t.ranks();
        let stride = self.stride();
        let keys: Vec<u64> = at.iter().map(|x| layout.cell_keys(x).0 as u64).collect();
        let mut counts = std::collections::BTreeMap::new();
        for &k in &keys {
            *counts.entry(k).or_insert(0u64) += 1;
        }
        let words: Vec<u64> = counts.iter().flat_map(|(&k, &w)| [k, w]).collect();
        let parts: Vec<Vec<(u64, u64)>> = t
            .all_gather(&words)?
            .into_iter()
            .map(|w| w.chunks(2).map(|c| (c[0], c[1])).collect())
            .collect();
        let domains = Domains::balance(&merge_histograms(&parts), ranks)?;
        let mut send = vec![Vec::new(); ranks];
        let mut w = Vec::with_capacity(stride);
        for (k, &key) in keys.iter().enumerate() {
            w.clear();
            self.record(k, &mut w);
            send[domains.owner(key)].extend_from_slice(&w);
        }
        let got = t.all_to_all(send)?;
        let records: Vec<(Vec<u64>, bool)> = got
            .iter()
            .flat_map(|words| words.chunks(stride).map(|r| (r.to_vec(), false)))
            .collect();
        self.hold(records);
        Ok(())
    }

    /// The own particles' halo widths from their h ([`DomainConfig::halo`]
    /// supports plus twice the skin), then the halo at their positions
    /// (wrapped), and the cut positions.
    fn take_fresh_halo(&mut self, t: &mut dyn Transport) -> Result<(), SphError> {
        let (support, halo, skin) = (self.config.support, self.config.halo, self.config.skin);
        let cap = self.width_cap();
        self.width = self
            .particles
            .h
            .iter()
            .map(|h| (halo * support * h + 2.0 * skin).min(cap))
            .collect();
        let mut x = self.particles.x.clone();
        for xi in &mut x {
            self.simbox.wrap(xi);
        }
        let exports = self.exports_for(t, &x)?;
        self.take_halo(t, exports)?;
        self.x_cut = self.particles.x.clone();
        Ok(())
    }

    /// A new grid of the held particles in `layout`, binned at `x` (the
    /// held positions when `None`) with search radii `r`; the replaced
    /// grid's reuses stay counted ([`Domain::grid_counts`]).
    fn fresh_grid(
        &mut self,
        layout: &GridLayout<D>,
        x: Option<&mut [SVector<f64, D>]>,
        r: &[f64],
    ) -> Result<(), SphError> {
        self.reuses_before += self.cache.reuses();
        self.cache = GridCache::new(self.config.skin)?;
        let x = match x {
            Some(x) => x,
            None => &mut self.particles.x[..],
        };
        self.cache.build_in(layout, &self.simbox, x, r)?;
        Ok(())
    }

    /// Before a pass whose grid radii are `radii(h)`: cuts again when the
    /// largest [`GridCache::excess`] over the ranks passes the skin, where
    /// the one-process cache would rebuild. Returns whether it cut.
    ///
    /// # Errors
    /// As [`Domain::cut`].
    pub fn prepare(
        &mut self,
        t: &mut dyn Transport,
        radii: &dyn Fn(&[f64]) -> Vec<f64>,
    ) -> Result<bool, SphError> {
        let mut excess =
            [self
                .cache
                .excess(&self.simbox, &self.particles.x, &radii(&self.particles.h))];
        max_over_ranks(t, &mut excess)?;
        if excess[0] <= self.config.skin {
            return Ok(false);
        }
        self.cut(t, radii)?;
        self.rebuilds += 1;
        Ok(true)
    }

    /// Refreshes every halo copy from its owner (all fields and columns).
    ///
    /// # Errors
    /// The transport's failure.
    pub fn exchange(&mut self, t: &mut dyn Transport) -> Result<(), SphError> {
        let stride = self.stride();
        let send: Vec<Vec<u64>> = self
            .exports
            .iter()
            .map(|list| {
                let mut w = Vec::with_capacity(list.len() * stride);
                for &k in list {
                    self.record(k, &mut w);
                }
                w
            })
            .collect();
        let got = t.all_to_all(send)?;
        for (q, words) in got.iter().enumerate() {
            // The owner's record holds the copy's cut position too: both
            // were set from the same position at the cut.
            let slots = std::mem::take(&mut self.imports[q]);
            for (r, &k) in words.chunks(stride).zip(&slots) {
                self.put(k, r);
            }
            self.imports[q] = slots;
        }
        Ok(())
    }

    /// After a step, as the one-process pipeline renumbers its particles
    /// into the grid's cell order ([`GridCache::adopt_cell_order`]): the
    /// held particles and columns go into their grid's cell order (the
    /// whole set's, restricted to them), each own particle's place in the
    /// whole set's order becomes its new number there (the ranks' own
    /// particles are runs of dense cells, so a count of the ranks before
    /// and of the own particles before it), and the halo copies take
    /// theirs from their owners (their numbers alone travel: call
    /// [`Domain::exchange`] too after an update the copies have not seen).
    /// Every rank calls it.
    ///
    /// # Errors
    /// The transport's failure.
    pub fn renumber(&mut self, t: &mut dyn Transport) -> Result<(), SphError> {
        if let Some(perm) = self.cache.adopt_cell_order() {
            self.particles
                .permute(&perm)
                .expect("the grid's order is a permutation of the held particles");
            let pick = |v: &[f64]| hydrokit_grid::permuted(v, &perm);
            self.order = hydrokit_grid::permuted(&self.order, &perm);
            self.halo = hydrokit_grid::permuted(&self.halo, &perm);
            self.width = pick(&self.width);
            self.x_cut = hydrokit_grid::permuted(&self.x_cut, &perm);
            for c in &mut self.columns {
                *c = pick(c);
            }
            // Held index k now holds what was at perm[k].
            let mut new_of = vec![0; perm.len()];
            for (k, &old) in perm.iter().enumerate() {
                new_of[old as usize] = k;
            }
            for list in self.exports.iter_mut().chain(self.imports.iter_mut()) {
                for k in list.iter_mut() {
                    *k = new_of[*k];
                }
            }
        }
        let own = self.owned() as u64;
        let counts = t.all_gather(&[own])?;
        let mut next: u64 = counts[..t.rank()].iter().map(|c| c[0]).sum();
        for k in 0..self.order.len() {
            if !self.halo[k] {
                self.order[k] = next;
                next += 1;
            }
        }
        // The copies' fields are unchanged: only their numbers travel.
        let send: Vec<Vec<u64>> = self
            .exports
            .iter()
            .map(|list| list.iter().map(|&k| self.order[k]).collect())
            .collect();
        let got = t.all_to_all(send)?;
        for (q, numbers) in got.iter().enumerate() {
            for (&o, &k) in numbers.iter().zip(&self.imports[q]) {
                self.order[k] = o;
            }
        }
        Ok(())
    }

    /// The largest drift of any particle since its halo width was set.
    fn moved(&self, t: &mut dyn Transport) -> Result<f64, SphError> {
        let mut m = [self
            .particles
            .x
            .iter()
            .zip(&self.x_cut)
            .map(|(a, b)| (a - b).norm())
            .fold(0.0, f64::max)];
        max_over_ranks(t, &mut m)?;
        Ok(m[0])
    }

    /// The halo widths grown by the largest shortfall `wanted` (radius over
    /// width; 1 where none) over the ranks, with a quarter to spare: the
    /// ranks take the new halo, binned from the held particles' positions
    /// and radii at the last build in the same layout, so the grid keeps
    /// its cells and order with more particles.
    fn widen(&mut self, t: &mut dyn Transport, shortfall: f64) -> Result<(), SphError> {
        let moved = self.moved(t)?;
        let mut grow = [shortfall];
        max_over_ranks(t, &mut grow)?;
        let layout = self
            .cache
            .pinned_layout()
            .expect("a cut pins the grid's layout");
        let built = self.cache.state().built.expect("a cut builds a grid");
        // The build's positions and radii travel as two more columns.
        let extra = self.columns.len();
        for a in 0..D {
            self.columns
                .push(built.positions.iter().map(|x| x[a]).collect());
        }
        self.columns.push(built.radii);
        let cap = self.width_cap();
        for w in &mut self.width {
            *w = ((*w - 2.0 * moved) * 1.25 * grow[0].max(1.0)).min(cap);
        }
        // Own particles only, then the new halo.
        self.drop_halo();
        let mut x = self.particles.x.clone();
        for xi in &mut x {
            self.simbox.wrap(xi);
        }
        let exports = self.exports_for(t, &x)?;
        self.take_halo(t, exports)?;
        self.x_cut = self.particles.x.clone();
        let r_build = self.columns.pop().expect("pushed above");
        let x_cols: Vec<Vec<f64>> = self.columns.drain(extra..).collect();
        let mut x_build: Vec<SVector<f64, D>> = (0..self.particles.len())
            .map(|k| SVector::from_fn(|a, _| x_cols[a][k]))
            .collect();
        self.fresh_grid(&layout, Some(&mut x_build), &r_build)?;
        self.widenings += 1;
        Ok(())
    }

    /// Runs `pass` on the held particles (every rank at once; it is given
    /// their places in the whole set's order and the caller's columns too,
    /// which a pass run again after a widening must read its per-particle
    /// inputs from, as the held particles are then others; it may write the fields
    /// the held passes write: h, ρ, f, ∇·v, ∇×v, P, c, dv/dt, dthermal/dt
    /// and v_sig) and, when a
    /// rank's halo proves too narrow for it ([`SphError::HaloTooNarrow`]),
    /// puts every rank's particles back as they were, widens the halo and
    /// runs it again, up to [`DomainConfig::max_widenings`] times. A
    /// failure of another kind on any rank ends the pass on every rank:
    /// the rank that met it returns its error (naming the particle by its
    /// place in the whole set's order), the others [`SphError::Ranks`].
    ///
    /// # Errors
    /// As `pass`, or a halo still too narrow after the widenings.
    pub fn attempt<T>(
        &mut self,
        t: &mut dyn Transport,
        mut pass: impl FnMut(
            &[u64],
            &[Vec<f64>],
            &mut Particles<D>,
            &mut GridCache<D>,
            &mut Held<'_>,
        ) -> Result<T, SphError>,
    ) -> Result<T, SphError> {
        let mut tries = 0;
        loop {
            let moved = self.moved(t)?;
            let covered: Vec<f64> = self.width.iter().map(|w| w - 2.0 * moved).collect();
            let saved = Outputs::of(&self.particles);
            let result = {
                let mut link = Link(&mut *t);
                let mut held = Held {
                    halo: &self.halo,
                    covered: &covered,
                    ranks: &mut link,
                };
                pass(
                    &self.order,
                    &self.columns,
                    &mut self.particles,
                    &mut self.cache,
                    &mut held,
                )
            };
            // Every rank's outcome: 0 done, 1 halo too narrow (with the
            // shortfall), 2 failed.
            let (status, shortfall) = match &result {
                Ok(_) => (0.0, 1.0),
                // A NaN radius is no halo's fault: a failure like any other.
                Err(SphError::HaloTooNarrow {
                    radius, covered, ..
                }) if radius.is_finite() => (1.0, radius / covered.max(f64::MIN_POSITIVE)),
                Err(SphError::Ranks(_)) => (0.0, 1.0),
                Err(_) => (2.0, 1.0),
            };
            let mut worst = [status];
            max_over_ranks(t, &mut worst)?;
            if worst[0] == 0.0 {
                return result;
            }
            if worst[0] >= 2.0 {
                return match result {
                    // Named by its place in the whole set's order.
                    Err(e) if status >= 2.0 => Err(e.renumbered(|k| self.order[k] as usize)),
                    _ => Err(SphError::Ranks(
                        "another rank failed in the same pass".into(),
                    )),
                };
            }
            tries += 1;
            if tries > self.config.max_widenings {
                return match result {
                    Err(e @ SphError::HaloTooNarrow { .. }) => {
                        Err(e.renumbered(|k| self.order[k] as usize))
                    }
                    _ => Err(SphError::Ranks(
                        "another rank's halo stayed too narrow".into(),
                    )),
                };
            }
            saved.restore(&mut self.particles);
            self.widen(t, shortfall)?;
        }
    }
}

/// The layout of every rank's particles: the rank's `summary` merged with
/// every other's.
fn merged_layout<const D: usize>(
    t: &mut dyn Transport,
    simbox: &SimBox<D>,
    summary: Result<GridSummary<D>, SphError>,
) -> Result<GridLayout<D>, SphError> {
    // A rank whose summary failed still takes part, flagged.
    let s = summary.as_ref().map_or(GridSummary::empty(), |s| *s);
    let mut words = vec![s.count, s.reach_min.to_bits(), s.reach_max.to_bits()];
    words.extend(s.lo.iter().map(|v| v.to_bits()));
    words.extend(s.hi.iter().map(|v| v.to_bits()));
    words.push(summary.is_err() as u64);
    let all = t.all_gather(&words)?;
    summary?;
    if all.iter().any(|w| w.last() == Some(&1)) {
        return Err(another_rank());
    }
    let merged = all
        .into_iter()
        .map(|w| {
            let f = |k: usize| f64::from_bits(w[k]);
            GridSummary {
                count: w[0],
                reach_min: f(1),
                reach_max: f(2),
                lo: std::array::from_fn(|a| f(3 + a)),
                hi: std::array::from_fn(|a| f(3 + D + a)),
            }
        })
        .fold(GridSummary::empty(), |a, b| a.merge(&b));
    Ok(merged.layout(simbox))
}
