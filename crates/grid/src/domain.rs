//! Domains of a distributed run: the Morton curve over the region cut into
//! one contiguous piece per rank, of equal measured work, and the halo
//! (ghost) particles each rank must send the others.
//!
//! Each rank knows only its own particles. The decomposition needs two
//! small messages between ranks, both gathered in rank order so every rank
//! computes the same answer:
//!
//! 1. a work histogram per rank ([`KeySpace::histogram`]: the work of its
//!    particles summed per cell of the curve, in integer units such as
//!    neighbour interactions, so the sums are exact), merged with
//!    [`merge_histograms`] and cut by [`Domains::balance`];
//! 2. each rank's reach ([`KeySpace::reach`]: the cells its particles
//!    occupy at a coarse level, each with the largest support radius in
//!    it), from which [`HaloMap::exports`] lists the particles a rank must
//!    send to each other rank.
//!
//! The exports are a superset of the true halo: every particle j of
//! another rank within max(H_i, H_j) of one of a rank's particles i (the
//! gather pass needs H_i, the symmetric force pass either), with the
//! minimum image on periodic axes.

use crate::morton::encode;
use crate::{Axis, GridError, SimBox};
use nalgebra::SVector;
use std::collections::HashMap;

// The largest level of a key space is the grid's own Morton limit.
use crate::grid::max_bits as max_level;

fn invalid(what: &'static str, value: f64, reason: &'static str) -> GridError {
    GridError::InvalidDecomposition {
        what,
        value,
        reason,
    }
}

/// A region of 2^level cells per axis with the Morton key of each cell:
/// the periodic box on periodic axes and given bounds (those of every
/// rank's particles) on open axes.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct KeySpace<const D: usize> {
    simbox: SimBox<D>,
    lo: [f64; D],
    hi: [f64; D],
    level: u32,
}

impl<const D: usize> KeySpace<D> {
    /// The key space of `simbox` with 2^`level` cells per axis; `lo`, `hi`
    /// bound the open axes (periodic axes take the box's bounds and ignore
    /// them). Every particle given to its methods must lie within the
    /// bounds.
    pub fn new(
        simbox: &SimBox<D>,
        lo: [f64; D],
        hi: [f64; D],
        level: u32,
    ) -> Result<Self, GridError> {
        if level > max_level(D) {
            return Err(invalid(
                "level",
                level as f64,
                "exceeds the largest level of 63-bit Morton keys",
            ));
        }
        let (mut l, mut h) = (lo, hi);
        for a in 0..D {
            if let Axis::Periodic { lo, hi } = simbox.axes()[a] {
                (l[a], h[a]) = (lo, hi);
            }
            if !(l[a].is_finite() && h[a].is_finite() && l[a] < h[a]) {
                return Err(GridError::InvalidBox {
                    axis: a,
                    lo: l[a],
                    hi: h[a],
                });
            }
        }
        Ok(Self {
            simbox: *simbox,
            lo: l,
            hi: h,
            level,
        })
    }

    /// The deepest key space whose cells are at least `reach` wide on every
    /// axis (so a particle's reach spans at most its cell's neighbours),
    /// with at most `max` levels.
    pub fn for_reach(
        simbox: &SimBox<D>,
        lo: [f64; D],
        hi: [f64; D],
        reach: f64,
        max: u32,
    ) -> Result<Self, GridError> {
        if !(reach.is_finite() && reach >= 0.0) {
            return Err(invalid("reach", reach, "must be finite and >= 0"));
        }
        let coarse = Self::new(simbox, lo, hi, 0)?;
        let mut level = 0;
        while level < max.min(max_level(D)) {
            let next = level + 1;
            let fits = (0..D).all(|a| coarse.width(a) / (1u64 << next) as f64 >= reach);
            if !fits {
                break;
            }
            level = next;
        }
        Self::new(simbox, lo, hi, level)
    }

    /// Cells per axis: 2^level.
    pub fn cells_per_axis(&self) -> u64 {
        1u64 << self.level
    }

    /// The level.
    pub fn level(&self) -> u32 {
        self.level
    }

    fn width(&self, a: usize) -> f64 {
        self.hi[a] - self.lo[a]
    }

    fn cell_width(&self, a: usize) -> f64 {
        self.width(a) / self.cells_per_axis() as f64
    }

    /// The integer cell coordinates of `x` (particle `i`, for the error).
    fn coords(&self, i: usize, x: &SVector<f64, D>) -> Result<[u32; D], GridError> {
        let n = self.cells_per_axis();
        let mut c = [0u32; D];
        for a in 0..D {
            let v = x[a];
            if !v.is_finite() {
                return Err(GridError::NonFinitePosition {
                    particle: i,
                    axis: a,
                    value: v,
                });
            }
            let periodic = matches!(self.simbox.axes()[a], Axis::Periodic { .. });
            let inside = if periodic {
                v >= self.lo[a] && v < self.hi[a]
            } else {
                v >= self.lo[a] && v <= self.hi[a]
            };
            if !inside {
                return Err(GridError::OutsideBounds {
                    particle: i,
                    axis: a,
                    value: v,
                    lo: self.lo[a],
                    hi: self.hi[a],
                });
            }
            let k = ((v - self.lo[a]) / self.width(a) * n as f64).floor();
            c[a] = (k.max(0.0) as u64).min(n - 1) as u32;
        }
        Ok(c)
    }

    /// The key of the cell holding `x` (particle `i`, for the error).
    pub fn key(&self, i: usize, x: &SVector<f64, D>) -> Result<u64, GridError> {
        Ok(encode::<D>(&self.coords(i, x)?))
    }

    /// Every particle's work summed per cell, as (key, work) in key order.
    pub fn histogram(
        &self,
        positions: &[SVector<f64, D>],
        work: &[u64],
    ) -> Result<Vec<(u64, u64)>, GridError> {
        if positions.len() != work.len() {
            return Err(GridError::LengthMismatch {
                positions: positions.len(),
                radii: work.len(),
            });
        }
        let mut keyed = Vec::with_capacity(positions.len());
        for (i, (x, &w)) in positions.iter().zip(work).enumerate() {
            keyed.push((self.key(i, x)?, w));
        }
        Ok(sum_by_key(keyed))
    }

    /// The cells `positions` occupy, each with the largest of `support`
    /// in it, in key order: what a rank tells the others of where its
    /// particles reach.
    pub fn reach(
        &self,
        positions: &[SVector<f64, D>],
        support: &[f64],
    ) -> Result<Vec<(u64, f64)>, GridError> {
        self.check_support(positions, support)?;
        let mut cells: HashMap<u64, f64> = HashMap::new();
        for (i, (x, &s)) in positions.iter().zip(support).enumerate() {
            let r = cells.entry(self.key(i, x)?).or_insert(0.0);
            *r = r.max(s);
        }
        let mut out: Vec<(u64, f64)> = cells.into_iter().collect();
        out.sort_unstable_by_key(|&(k, _)| k);
        Ok(out)
    }

    fn check_support(
        &self,
        positions: &[SVector<f64, D>],
        support: &[f64],
    ) -> Result<(), GridError> {
        if positions.len() != support.len() {
            return Err(GridError::LengthMismatch {
                positions: positions.len(),
                radii: support.len(),
            });
        }
        for (i, &s) in support.iter().enumerate() {
            if !(s.is_finite() && s >= 0.0) {
                return Err(GridError::InvalidRadius {
                    particle: i,
                    value: s,
                });
            }
            for a in 0..D {
                if let Some(l) = self.simbox.period(a) {
                    if s >= 0.5 * l {
                        return Err(GridError::RadiusTooLarge {
                            particle: i,
                            radius: s,
                            axis: a,
                            half: 0.5 * l,
                        });
                    }
                }
            }
        }
        Ok(())
    }

    /// The distance from `x` to the box of cell `c` (integer coordinates),
    /// with the minimum image on periodic axes.
    fn distance_to_cell(&self, x: &SVector<f64, D>, c: &[u32; D]) -> f64 {
        let mut d2 = 0.0;
        for a in 0..D {
            let w = self.cell_width(a);
            let half = 0.5 * w;
            let centre = self.lo[a] + (c[a] as f64 + 0.5) * w;
            let mut dx = x[a] - centre;
            if let Some(l) = self.simbox.period(a) {
                dx -= l * (dx / l).round();
            }
            let gap = (dx.abs() - half).max(0.0);
            d2 += gap * gap;
        }
        d2.sqrt()
    }

    /// The cells within `r` of `x` on each axis (wrapped on periodic axes,
    /// clipped on open ones), as inclusive coordinate ranges per axis; a
    /// periodic axis the range covers whole gives every cell once.
    fn cells_near(&self, x: &SVector<f64, D>, r: f64) -> [Vec<u32>; D] {
        let n = self.cells_per_axis() as i64;
        std::array::from_fn(|a| {
            let w = self.cell_width(a);
            let lo = ((x[a] - r - self.lo[a]) / w).floor() as i64 - 1;
            let hi = ((x[a] + r - self.lo[a]) / w).floor() as i64 + 1;
            if self.simbox.period(a).is_some() {
                if hi - lo + 1 >= n {
                    (0..n as u32).collect()
                } else {
                    (lo..=hi).map(|k| k.rem_euclid(n) as u32).collect()
                }
            } else {
                (lo.max(0)..=hi.min(n - 1)).map(|k| k as u32).collect()
            }
        })
    }
}

/// Merges the ranks' histograms (each in key order) into one, summing the
/// work of a cell over the ranks that have particles in it.
pub fn merge_histograms(parts: &[Vec<(u64, u64)>]) -> Vec<(u64, u64)> {
    sum_by_key(parts.iter().flatten().copied().collect())
}

/// (key, work) pairs in key order with the work of equal keys summed
/// (integers, so the order of the sum does not matter).
fn sum_by_key(mut pairs: Vec<(u64, u64)>) -> Vec<(u64, u64)> {
    pairs.sort_unstable_by_key(|&(k, _)| k);
    let mut out: Vec<(u64, u64)> = Vec::with_capacity(pairs.len());
    for (k, w) in pairs {
        match out.last_mut() {
            Some((last, sum)) if *last == k => *sum += w,
            _ => out.push((k, w)),
        }
    }
    out
}

/// The curve cut into one contiguous key range per rank.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Domains {
    /// Rank r owns the keys `cuts[r] .. cuts[r + 1]`.
    cuts: Vec<u64>,
}

impl Domains {
    /// Cuts the curve of the whole run's work `histogram` (key order, as
    /// [`merge_histograms`] gives it) into `ranks` ranges of work as equal
    /// as whole cells allow: each cut is placed at the cell boundary where
    /// the work before it comes closest to r/ranks of the total. Ranks may
    /// get no cell when there are fewer cells than ranks.
    pub fn balance(histogram: &[(u64, u64)], ranks: usize) -> Result<Self, GridError> {
        if ranks == 0 {
            return Err(invalid("ranks", 0.0, "must be at least 1"));
        }
        if let Some(k) = histogram.windows(2).position(|w| w[0].0 >= w[1].0) {
            return Err(invalid(
                "histogram key",
                histogram[k + 1].0 as f64,
                "is not after the one before it (keys must increase)",
            ));
        }
        let total: u128 = histogram.iter().map(|&(_, w)| w as u128).sum();
        let p = ranks as u128;
        let mut cuts = vec![0u64; ranks + 1];
        cuts[ranks] = u64::MAX;
        // prefix[e]: work before entry e.
        let mut prefix = Vec::with_capacity(histogram.len() + 1);
        let mut s = 0u128;
        prefix.push(0u128);
        for &(_, w) in histogram {
            s += w as u128;
            prefix.push(s);
        }
        let mut e = 0usize;
        for (r, cut) in cuts.iter_mut().enumerate().take(ranks).skip(1) {
            // Scaled by ranks so the target r·total/ranks stays an integer.
            let target = r as u128 * total;
            while e < histogram.len() && prefix[e + 1] * p <= target {
                e += 1;
            }
            // Cut before entry e, or after it if that is closer.
            let before = target - prefix[e] * p;
            let cut_at = if e < histogram.len() && prefix[e + 1] * p - target < before {
                e + 1
            } else {
                e
            };
            *cut = histogram.get(cut_at).map_or(u64::MAX, |&(k, _)| k);
        }
        // Non-decreasing by construction; keep it so on ties.
        for r in 1..=ranks {
            cuts[r] = cuts[r].max(cuts[r - 1]);
        }
        Ok(Self { cuts })
    }

    /// The number of ranks.
    pub fn ranks(&self) -> usize {
        self.cuts.len() - 1
    }

    /// The keys rank `r` owns: `start..end` (the last rank's end is
    /// `u64::MAX`).
    pub fn range(&self, r: usize) -> std::ops::Range<u64> {
        self.cuts[r]..self.cuts[r + 1]
    }

    /// The rank owning `key`.
    pub fn owner(&self, key: u64) -> usize {
        // The last range also owns u64::MAX itself.
        let inner = &self.cuts[1..self.ranks()];
        inner.partition_point(|&c| c <= key)
    }

    /// Each rank's work under this cut.
    pub fn work(&self, histogram: &[(u64, u64)]) -> Vec<u64> {
        let mut w = vec![0u64; self.ranks()];
        for &(k, x) in histogram {
            w[self.owner(k)] += x;
        }
        w
    }

    /// The imbalance of this cut: the largest rank's work over the mean
    /// (1 is perfect; 1 for no work at all).
    pub fn imbalance(&self, histogram: &[(u64, u64)]) -> f64 {
        let w = self.work(histogram);
        let total: u64 = w.iter().sum();
        if total == 0 {
            return 1.0;
        }
        let max = *w.iter().max().unwrap_or(&0);
        max as f64 * w.len() as f64 / total as f64
    }

    /// Whether the imbalance has passed `threshold` (> 1): the moment to
    /// cut again from the current work.
    pub fn needs_rebalance(
        &self,
        histogram: &[(u64, u64)],
        threshold: f64,
    ) -> Result<bool, GridError> {
        if !(threshold.is_finite() && threshold > 1.0) {
            return Err(invalid("threshold", threshold, "must be finite and > 1"));
        }
        Ok(self.imbalance(histogram) > threshold)
    }
}

/// Every rank's reach, for finding what each rank must send the others.
#[derive(Debug, Clone)]
pub struct HaloMap<const D: usize> {
    space: KeySpace<D>,
    /// For each occupied cell, the ranks with particles in it and their
    /// largest support there, in rank order.
    cells: HashMap<u64, Vec<(usize, f64)>>,
    /// The largest support of every rank.
    largest: f64,
    /// The number of ranks.
    ranks: usize,
}

impl<const D: usize> HaloMap<D> {
    /// The map of `reaches[r]` (rank r's [`KeySpace::reach`] in `space`).
    pub fn new(space: KeySpace<D>, reaches: &[Vec<(u64, f64)>]) -> Result<Self, GridError> {
        let mut cells: HashMap<u64, Vec<(usize, f64)>> = HashMap::new();
        let mut largest = 0.0f64;
        for (r, reach) in reaches.iter().enumerate() {
            for &(k, s) in reach {
                if !(s.is_finite() && s >= 0.0) {
                    return Err(invalid("reach radius", s, "must be finite and >= 0"));
                }
                largest = largest.max(s);
                cells.entry(k).or_default().push((r, s));
            }
        }
        Ok(Self {
            space,
            cells,
            largest,
            ranks: reaches.len(),
        })
    }

    /// For each rank, the indices (ascending) of the particles of rank
    /// `own` it needs: particle j goes to rank q if one of q's cells lies
    /// within max(q's largest support in that cell, support_j) of x_j.
    /// The list for `own` itself is empty.
    pub fn exports(
        &self,
        own: usize,
        positions: &[SVector<f64, D>],
        support: &[f64],
    ) -> Result<Vec<Vec<usize>>, GridError> {
        self.space.check_support(positions, support)?;
        let ranks = self.ranks.max(own + 1);
        let mut out = vec![Vec::new(); ranks];
        // Rounding in the cell boxes must only ever add particles.
        let slack = 1e-12 * (0..D).map(|a| self.space.width(a)).fold(0.0f64, f64::max);
        let mut seen = vec![usize::MAX; ranks];
        for (j, (x, &s)) in positions.iter().zip(support).enumerate() {
            self.space.coords(j, x)?;
            let r = s.max(self.largest);
            let near = self.space.cells_near(x, r);
            let mut c = [0u32; D];
            let mut at = [0usize; D];
            if near.iter().any(|v| v.is_empty()) {
                continue;
            }
            'cells: loop {
                for a in 0..D {
                    c[a] = near[a][at[a]];
                }
                if let Some(holders) = self.cells.get(&encode::<D>(&c)) {
                    let d = self.space.distance_to_cell(x, &c);
                    for &(q, sq) in holders {
                        if q != own && seen[q] != j && d < sq.max(s) + slack {
                            seen[q] = j;
                            out[q].push(j);
                        }
                    }
                }
                // The next cell of the odometer over `near`.
                for a in 0..D {
                    at[a] += 1;
                    if at[a] < near[a].len() {
                        continue 'cells;
                    }
                    at[a] = 0;
                }
                break;
            }
        }
        Ok(out)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::Vector2;

    #[test]
    fn balance_cuts_equal_work_at_cell_boundaries() {
        let h: Vec<(u64, u64)> = (0..8).map(|k| (k, 10)).collect();
        let d = Domains::balance(&h, 4).unwrap();
        assert_eq!(d.work(&h), vec![20, 20, 20, 20]);
        assert_eq!(d.imbalance(&h), 1.0);
        assert_eq!(d.owner(0), 0);
        assert_eq!(d.owner(7), 3);
        assert_eq!(d.owner(u64::MAX), 3);
        // One heavy cell cannot be split: it is one rank's.
        let h = vec![(0, 1), (1, 100), (2, 1), (3, 1)];
        let d = Domains::balance(&h, 2).unwrap();
        assert_eq!(d.work(&h).iter().sum::<u64>(), 103);
        assert!(d.work(&h).contains(&100) || d.work(&h).contains(&101));
        assert!(d.needs_rebalance(&h, 1.5).unwrap());
        assert!(Domains::balance(&h, 0).is_err());
        assert!(Domains::balance(&[(2, 1), (1, 1)], 2).is_err());
        assert!(d.needs_rebalance(&h, 1.0).is_err());
    }

    #[test]
    fn more_ranks_than_cells_leaves_ranks_empty() {
        let h = vec![(5, 3), (9, 3)];
        let d = Domains::balance(&h, 4).unwrap();
        assert_eq!(d.work(&h).iter().sum::<u64>(), 6);
        assert_eq!(d.work(&h).iter().filter(|&&w| w > 0).count(), 2);
    }

    #[test]
    fn key_space_refuses_bad_input() {
        let b = SimBox::<2>::periodic([0.0; 2], [1.0; 2]).unwrap();
        let s = KeySpace::new(&b, [0.0; 2], [1.0; 2], 4).unwrap();
        let e = s.key(3, &Vector2::new(1.0, 0.5)).unwrap_err();
        assert!(
            matches!(e, GridError::OutsideBounds { particle: 3, .. }),
            "{e}"
        );
        let e = s.key(1, &Vector2::new(f64::NAN, 0.5)).unwrap_err();
        assert!(matches!(
            e,
            GridError::NonFinitePosition { particle: 1, .. }
        ));
        assert!(KeySpace::new(&b, [0.0; 2], [1.0; 2], 40).is_err());
        let open = SimBox::<2>::open();
        assert!(KeySpace::new(&open, [0.0, 1.0], [1.0, 1.0], 2).is_err());
        // Open axes include their upper bound.
        let s = KeySpace::new(&open, [0.0; 2], [1.0; 2], 2).unwrap();
        assert_eq!(s.key(0, &Vector2::new(1.0, 1.0)).unwrap(), 15);
        let e = s.reach(&[Vector2::new(0.5, 0.5)], &[-1.0]).unwrap_err();
        assert!(matches!(e, GridError::InvalidRadius { particle: 0, .. }));
        let e = KeySpace::new(&b, [0.0; 2], [1.0; 2], 2)
            .unwrap()
            .reach(&[Vector2::new(0.5, 0.5)], &[0.5])
            .unwrap_err();
        assert!(matches!(e, GridError::RadiusTooLarge { .. }));
    }

    #[test]
    fn for_reach_picks_cells_at_least_the_reach_wide() {
        let b = SimBox::<2>::periodic([0.0; 2], [1.0, 2.0]).unwrap();
        let s = KeySpace::for_reach(&b, [0.0; 2], [1.0; 2], 0.1, 20).unwrap();
        // 1/8 = 0.125 >= 0.1 > 1/16 on the shorter axis.
        assert_eq!(s.level(), 3);
        assert_eq!(s.cells_per_axis(), 8);
        let s = KeySpace::for_reach(&b, [0.0; 2], [1.0; 2], 0.0, 5).unwrap();
        assert_eq!(s.level(), 5);
    }
}
