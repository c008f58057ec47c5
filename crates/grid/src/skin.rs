//! Verlet-skin bookkeeping: when must the grid be rebuilt?

use crate::{GridError, SimBox};
use nalgebra::SVector;
use rayon::prelude::*;

/// Tracks how far particles may have moved, and radii grown, since the last
/// build, against the skin the grid was built with.
///
/// A grid built with skin s answers every query exactly while
/// (largest displacement of any particle) + (largest growth of any radius)
/// ≤ s, because each particle's cell was chosen from its position at the
/// build and every stencil is widened by s. Record each step's largest
/// displacement (|v|_max Δt is a valid bound) and radius growth; the sum of
/// per-step maxima bounds the largest total, as in SWIFT's and Gadget's
/// drift bookkeeping. Steps where nothing moved far skip the rebuild.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Skin {
    skin: f64,
    drift: f64,
    growth: f64,
}

impl Skin {
    /// A tracker for a grid built with `skin` ≥ 0.
    pub fn new(skin: f64) -> Result<Self, GridError> {
        if !(skin.is_finite() && skin >= 0.0) {
            return Err(GridError::InvalidSkin { value: skin });
        }
        Ok(Self {
            skin,
            drift: 0.0,
            growth: 0.0,
        })
    }

    /// Records one step: the largest displacement of any particle and the
    /// largest increase of any search radius (negative growth counts as 0).
    /// NaN is recorded as infinity, forcing a rebuild.
    pub fn record(&mut self, max_displacement: f64, max_radius_growth: f64) {
        let clean = |v: f64| {
            if v.is_nan() {
                f64::INFINITY
            } else {
                v.max(0.0)
            }
        };
        self.drift += clean(max_displacement);
        self.growth += clean(max_radius_growth);
    }

    /// Whether the accumulated drift and growth exceed the skin.
    pub fn needs_rebuild(&self) -> bool {
        self.drift + self.growth > self.skin
    }

    /// The part of the skin still unused (negative once a rebuild is due).
    pub fn remaining(&self) -> f64 {
        self.skin - self.drift - self.growth
    }

    /// Call after a rebuild.
    pub fn reset(&mut self) {
        self.drift = 0.0;
        self.growth = 0.0;
    }
}

/// Largest minimum-image displacement between two position sets, for
/// callers that keep the positions of the last build.
pub fn max_displacement<const D: usize>(
    simbox: &SimBox<D>,
    old: &[SVector<f64, D>],
    new: &[SVector<f64, D>],
) -> Result<f64, GridError> {
    if old.len() != new.len() {
        return Err(GridError::LengthMismatch {
            positions: old.len(),
            radii: new.len(),
        });
    }
    Ok(old
        .iter()
        .zip(new)
        .map(|(a, b)| simbox.separation(b, a).norm())
        .fold(0.0, f64::max))
}

/// A neighbour grid kept between steps and rebuilt only when the particles
/// have moved, or their search radii grown, by more than the skin since the
/// last build (the Verlet-list rule of [`Skin`], measured exactly from the
/// positions and radii of the build rather than from per-step bounds).
///
/// Between builds positions must move continuously: a particle wrapped
/// across a periodic boundary is binned where it was, so the displacement
/// is measured without the minimum image and a wrap forces a rebuild.
/// [`GridCache::get_wrapping`] lets positions drift past the boundary and
/// wraps them only when it rebuilds, as SWIFT and Gadget do.
#[derive(Debug, Clone)]
pub struct GridCache<const D: usize> {
    skin: f64,
    grid: Option<crate::NeighbourGrid<D>>,
    simbox: Option<SimBox<D>>,
    positions: Vec<SVector<f64, D>>,
    radii: Vec<f64>,
    /// The layout of every rank's particles when a distributed run built
    /// the held grid ([`GridCache::build_in`]): the cache then never
    /// rebuilds on its own.
    pinned: Option<crate::GridLayout<D>>,
    builds: u64,
    reuses: u64,
}

impl<const D: usize> GridCache<D> {
    /// An empty cache whose grids are built with `skin` ≥ 0 (0: rebuild at
    /// every call).
    pub fn new(skin: f64) -> Result<Self, GridError> {
        Skin::new(skin)?;
        Ok(Self {
            skin,
            grid: None,
            simbox: None,
            positions: Vec::new(),
            radii: Vec::new(),
            pinned: None,
            builds: 0,
            reuses: 0,
        })
    }

    /// The grid for the current `positions` and search `radii`: the cached
    /// one while (largest displacement since its build) + (largest radius
    /// growth) ≤ skin, otherwise a new one. Queries on the returned grid
    /// take the caller's current positions and radii.
    ///
    /// ```
    /// use hydrokit_grid::{GridCache, SimBox};
    /// use nalgebra::Vector2;
    ///
    /// let simbox = SimBox::<2>::periodic([0.0; 2], [1.0; 2])?;
    /// let mut x: Vec<Vector2<f64>> = (0..100)
    ///     .map(|k| Vector2::new((k % 10) as f64 + 0.5, (k / 10) as f64 + 0.5) / 10.0)
    ///     .collect();
    /// let r = vec![0.12; x.len()];
    /// let mut cache = GridCache::new(0.02)?;
    /// for _ in 0..10 {
    ///     let grid = cache.get(&simbox, &x, &r)?;
    ///     let mut n = 0;
    ///     grid.gather_one(&x, &r, 0, |_, _, _| n += 1)?;
    ///     assert_eq!(n, 5); // itself and 4 lattice neighbours, exact every time
    ///     x.iter_mut().for_each(|xi| xi.x += 0.003); // drift inside the box
    /// }
    /// // Drifts of 0.003 use up the skin of 0.02 after six moves.
    /// assert_eq!((cache.builds(), cache.reuses()), (2, 8));
    /// # Ok::<(), hydrokit_grid::GridError>(())
    /// ```
    pub fn get(
        &mut self,
        simbox: &SimBox<D>,
        positions: &[SVector<f64, D>],
        radii: &[f64],
    ) -> Result<&crate::NeighbourGrid<D>, GridError> {
        if self.reusable(simbox, positions, radii) {
            self.reuses += 1;
        } else if self.pinned.is_some() {
            return Err(GridError::RebuildDue {
                excess: self.excess(simbox, positions, radii),
                skin: self.skin,
            });
        } else {
            self.grid = Some(crate::NeighbourGrid::build(
                simbox, positions, radii, self.skin,
            )?);
            self.simbox = Some(*simbox);
            self.positions.clear();
            self.positions.extend_from_slice(positions);
            self.radii.clear();
            self.radii.extend_from_slice(radii);
            self.builds += 1;
        }
        Ok(self.grid.as_ref().expect("built above"))
    }

    /// Like [`GridCache::get`], but when a rebuild is due the positions are
    /// first wrapped into the periodic box (the grid needs them inside);
    /// between rebuilds they may drift past the boundary.
    pub fn get_wrapping(
        &mut self,
        simbox: &SimBox<D>,
        positions: &mut [SVector<f64, D>],
        radii: &[f64],
    ) -> Result<&crate::NeighbourGrid<D>, GridError> {
        if !self.reusable(simbox, positions, radii) && self.pinned.is_none() {
            for x in positions.iter_mut() {
                simbox.wrap(x);
            }
            self.grid = None;
        }
        self.get(simbox, positions, radii)
    }

    fn reusable(&self, simbox: &SimBox<D>, positions: &[SVector<f64, D>], radii: &[f64]) -> bool {
        // NaN compares false: rebuild (and let the build report it).
        self.excess(simbox, positions, radii) <= self.skin
    }

    /// How much of the skin `positions` and `radii` use up: the largest
    /// displacement since the held grid's build plus the largest growth of
    /// a radius (∞ without a held grid, for another box or another number
    /// of particles; NaN for a NaN input). The grid is reused while it is
    /// at most the skin. Both terms are maxima, the same in any order: the
    /// ranks of a distributed run take the maximum of theirs to decide
    /// together whether to rebuild ([`GridCache::build_in`]).
    pub fn excess(&self, simbox: &SimBox<D>, positions: &[SVector<f64, D>], radii: &[f64]) -> f64 {
        if self.grid.is_none()
            || self.simbox.as_ref() != Some(simbox)
            || self.positions.len() != positions.len()
            || self.radii.len() != radii.len()
        {
            return f64::INFINITY;
        }
        // Plain distance, not the minimum image: a wrap is a jump.
        // Maxima: the same in any order, so reduced in parallel.
        let nan_max = |a: f64, b: f64| {
            if a.is_nan() || b.is_nan() {
                f64::NAN
            } else {
                a.max(b)
            }
        };
        let moved = self
            .positions
            .par_iter()
            .zip(positions)
            .with_min_len(4096)
            .map(|(a, b)| (b - a).norm())
            .reduce(|| 0.0, nan_max);
        let grown = self
            .radii
            .par_iter()
            .zip(radii)
            .with_min_len(4096)
            .map(|(a, b)| b - a)
            .reduce(|| 0.0, nan_max);
        moved + grown
    }

    /// Builds the grid now, in `layout`, for one rank of a distributed run:
    /// `positions` and `radii` are the rank's own particles and its halo,
    /// in the relative order of every rank's particles together, and
    /// `layout` is that whole set's (its [`crate::GridSummary`]s merged
    /// over the ranks). The positions are wrapped into the periodic box
    /// first, as [`GridCache::get_wrapping`] does at a rebuild. The ranks
    /// rebuild together, when the maximum over ranks of
    /// [`GridCache::excess`] passes the skin, so each rebuilds where the
    /// one-process cache would and their grids keep its cells and order
    /// ([`crate::NeighbourGrid::build_in`]).
    ///
    /// From then on the cache is pinned: [`GridCache::get`] and
    /// [`GridCache::get_wrapping`] answer with this grid while it is within
    /// its skin and, rather than build in a layout of their own, return
    /// [`GridError::RebuildDue`] when it is not (after
    /// [`GridCache::invalidate`] too, until the next `build_in`). The pin
    /// is not part of [`GridCache::state`]: a cache restored with
    /// [`GridCache::from_state`] builds in its own layout, so a distributed
    /// run that restarts cuts its particles again.
    pub fn build_in(
        &mut self,
        layout: &crate::GridLayout<D>,
        simbox: &SimBox<D>,
        positions: &mut [SVector<f64, D>],
        radii: &[f64],
    ) -> Result<&crate::NeighbourGrid<D>, GridError> {
        for x in positions.iter_mut() {
            simbox.wrap(x);
        }
        self.grid = None;
        let grid = crate::NeighbourGrid::build_in(layout, simbox, positions, radii, self.skin)?;
        self.grid = Some(grid);
        self.simbox = Some(*simbox);
        self.positions.clear();
        self.positions.extend_from_slice(positions);
        self.radii.clear();
        self.radii.extend_from_slice(radii);
        self.pinned = Some(*layout);
        self.builds += 1;
        Ok(self.grid.as_ref().expect("built above"))
    }

    /// The layout a distributed run's ranks built the held grid in
    /// ([`GridCache::build_in`]); `None` for a cache that builds its own.
    pub fn pinned_layout(&self) -> Option<crate::GridLayout<D>> {
        self.pinned
    }

    /// Grids built so far.
    pub fn builds(&self) -> u64 {
        self.builds
    }
    /// Calls answered by the cached grid.
    pub fn reuses(&self) -> u64 {
        self.reuses
    }
    /// The skin.
    pub fn skin(&self) -> f64 {
        self.skin
    }
    /// Forgets the cached grid (the next call rebuilds).
    pub fn invalidate(&mut self) {
        self.grid = None;
    }

    /// Renumbers the particles into the held grid's cell (Morton) order,
    /// so that the pair loops walk memory nearly sequentially: returns the
    /// permutation `perm` (the particle now numbered k was numbered
    /// `perm[k]`), after which the held grid and the positions and radii of
    /// its build use the new numbers. The caller must permute every
    /// particle array the same way, `new[k] = old[perm[k]]`, before the next
    /// query. `None` when no grid is held or the numbering is already the
    /// cell order (then nothing changes).
    ///
    /// A grid rebuilt from the renumbered build inputs (as
    /// [`GridCache::from_state`] does) has the identity order: a
    /// checkpointed cache comes back already renumbered.
    ///
    /// ```
    /// use hydrokit_grid::{GridCache, SimBox};
    /// use nalgebra::Vector1;
    ///
    /// let simbox = SimBox::<1>::periodic([0.0], [1.0])?;
    /// let mut x: Vec<Vector1<f64>> = [0.9, 0.1, 0.5, 0.3].map(Vector1::new).to_vec();
    /// let r = vec![0.25; 4];
    /// let mut cache = GridCache::new(0.05)?;
    /// cache.get(&simbox, &x, &r)?;
    /// let perm = cache.adopt_cell_order().expect("not yet in cell order");
    /// x = hydrokit_grid::permuted(&x, &perm);
    /// // Cell by cell ([0, ½) then [½, 1)), the old order inside a cell.
    /// assert_eq!(x, [0.1, 0.3, 0.9, 0.5].map(Vector1::new).to_vec());
    /// assert!(cache.adopt_cell_order().is_none());
    /// // The same grid answers for the renumbered particles.
    /// let mut found = Vec::new();
    /// cache.get(&simbox, &x, &r)?.gather_one(&x, &r, 0, |j, _, _| found.push(j))?;
    /// found.sort();
    /// assert_eq!(found, [0, 1, 2]); // 0.1 itself, 0.3, and 0.9 across the edge
    /// assert_eq!(cache.builds(), 1);
    /// # Ok::<(), hydrokit_grid::GridError>(())
    /// ```
    pub fn adopt_cell_order(&mut self) -> Option<Vec<u32>> {
        let grid = self.grid.as_mut()?;
        let perm = grid.renumber()?;
        self.positions = crate::permuted(&self.positions, &perm);
        self.radii = crate::permuted(&self.radii, &perm);
        Some(perm)
    }

    /// What [`GridCache::from_state`] needs to rebuild this cache exactly:
    /// the skin, the counters and, when a grid is held, the box, positions
    /// and radii it was built from (for checkpoints; the grid itself is
    /// not stored, since a build is a deterministic function of them).
    pub fn state(&self) -> GridCacheState<D> {
        GridCacheState {
            skin: self.skin,
            built: match (&self.grid, &self.simbox) {
                (Some(_), Some(simbox)) => Some(GridBuild {
                    simbox: *simbox,
                    positions: self.positions.clone(),
                    radii: self.radii.clone(),
                }),
                _ => None,
            },
            builds: self.builds,
            reuses: self.reuses,
        }
    }

    /// A cache from a [`GridCache::state`]: the held grid is rebuilt from
    /// the positions and radii of its build, so it is the same grid (the
    /// same cells, the same particle order) and later queries give the
    /// same neighbours in the same order as the cache the state came from.
    pub fn from_state(state: GridCacheState<D>) -> Result<Self, GridError> {
        let mut cache = Self::new(state.skin)?;
        if let Some(b) = state.built {
            cache.grid = Some(crate::NeighbourGrid::build(
                &b.simbox,
                &b.positions,
                &b.radii,
                state.skin,
            )?);
            cache.simbox = Some(b.simbox);
            cache.positions = b.positions;
            cache.radii = b.radii;
        }
        cache.builds = state.builds;
        cache.reuses = state.reuses;
        Ok(cache)
    }
}

/// The inputs of a [`GridCache`]'s last build.
#[derive(Debug, Clone, PartialEq)]
pub struct GridBuild<const D: usize> {
    /// The box.
    pub simbox: SimBox<D>,
    /// Positions at the build.
    pub positions: Vec<SVector<f64, D>>,
    /// Search radii at the build.
    pub radii: Vec<f64>,
}

/// A [`GridCache`] as plain data ([`GridCache::state`],
/// [`GridCache::from_state`]).
#[derive(Debug, Clone, PartialEq)]
pub struct GridCacheState<const D: usize> {
    /// The skin.
    pub skin: f64,
    /// The last build, when a grid is held.
    pub built: Option<GridBuild<D>>,
    /// Grids built so far.
    pub builds: u64,
    /// Calls answered by the cached grid.
    pub reuses: u64,
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Neighbour lists in visiting order, for every particle.
    fn lists(grid: &crate::NeighbourGrid<2>, x: &[SVector<f64, 2>], r: &[f64]) -> Vec<Vec<usize>> {
        (0..x.len())
            .map(|i| {
                let mut l = Vec::new();
                grid.gather_one(x, r, i, |j, _, _| l.push(j)).unwrap();
                l
            })
            .collect()
    }

    #[test]
    fn a_cache_rebuilt_from_its_state_visits_neighbours_in_the_same_order() {
        let simbox = SimBox::<2>::periodic([0.0; 2], [1.0; 2]).unwrap();
        let n = 20;
        let at = |k: usize, shift: f64| {
            SVector::<f64, 2>::new(
                ((k % n) as f64 + 0.5 + 0.3 * ((k * 7919) % 13) as f64 / 13.0) / n as f64,
                ((k / n) as f64 + 0.5) / n as f64 + shift,
            )
        };
        let x0: Vec<_> = (0..n * n).map(|k| at(k, 0.0)).collect();
        let r = vec![0.12; n * n];
        let mut cache = GridCache::new(0.05).unwrap();
        cache.get(&simbox, &x0, &r).unwrap();
        // Particles drift within the skin: the cached grid stays.
        let x1: Vec<_> = (0..n * n).map(|k| at(k, 0.01)).collect();
        let expected = lists(cache.get(&simbox, &x1, &r).unwrap(), &x1, &r);
        let state = cache.state();
        assert!(state.built.is_some());
        assert_eq!((state.builds, state.reuses), (1, 1));
        let mut restored = GridCache::from_state(state.clone()).unwrap();
        assert_eq!(restored.state(), state);
        let got = lists(restored.get(&simbox, &x1, &r).unwrap(), &x1, &r);
        assert_eq!(got, expected);
        assert_eq!((restored.builds(), restored.reuses()), (1, 2));
        // A fresh grid at the drifted positions may visit in another order,
        // which is why the state keeps the build's positions.
        let fresh = crate::NeighbourGrid::build(&simbox, &x1, &r, 0.05).unwrap();
        let mut fresh_sorted = lists(&fresh, &x1, &r);
        let mut got_sorted = got;
        for l in fresh_sorted.iter_mut().chain(got_sorted.iter_mut()) {
            l.sort_unstable();
        }
        assert_eq!(fresh_sorted, got_sorted);
    }

    #[test]
    fn an_empty_cache_state_round_trips_and_a_bad_skin_is_refused() {
        let cache = GridCache::<3>::new(0.0).unwrap();
        let state = cache.state();
        assert!(state.built.is_none());
        assert_eq!(GridCache::from_state(state).unwrap().builds(), 0);
        let bad = GridCacheState::<3> {
            skin: f64::NAN,
            built: None,
            builds: 0,
            reuses: 0,
        };
        assert!(GridCache::from_state(bad).is_err());
    }
}
