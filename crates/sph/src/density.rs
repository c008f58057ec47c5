//! Density, smoothing length and the grad-h terms, with ∇·v and ∇×v in
//! the same pass.

use crate::forces::Sums;
use crate::ranks::failed_before_sweep;
use crate::{Held, Particles, SphError};
use hydrokit_grid::{GridCache, Pruned, SimBox, PAIR_CHUNK};
use hydrokit_kernel::{select, Kernel};
use nalgebra::SVector;
use rayon::prelude::*;

/// Settings of the h–ρ iteration.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DensityConfig {
    /// η in h = η (m/ρ)^(1/d).
    pub eta: f64,
    /// Relative tolerance on h: |h − η (m/ρ(h))^(1/d)| / h.
    pub tolerance: f64,
    /// Iterations allowed per particle before it is reported.
    pub max_iterations: usize,
    /// Whether a pass over every particle starts with one pair-once sweep
    /// at the current h (each pair evaluated once for both particles), so
    /// that only the particles it leaves unconverged iterate on their own.
    /// It pays where most h are already converged (a box at rest, the
    /// uniform states of a shock tube); where most are not, the sweep is
    /// wasted (the 2-D Gresho vortex at 48^2 leaves 75% of its particles
    /// unconverged, and its step then ran 1.25x slower with the sweep).
    /// [`DensityReport::converged_at_start`] tells a caller which case it
    /// is in. Either way the results agree to round-off.
    pub first_pass: bool,
}

impl DensityConfig {
    /// The kernel's recommended η, tolerance 1e-4, 50 iterations.
    pub fn for_kernel<K: Kernel<D>, const D: usize>(_kernel: &K) -> Self {
        Self {
            eta: K::DEFAULT_ETA,
            tolerance: 1e-4,
            max_iterations: 50,
            first_pass: true,
        }
    }

    fn validate(&self) -> Result<(), SphError> {
        let bad = |name, value, reason| {
            Err(SphError::InvalidParameter {
                name,
                value,
                reason,
            })
        };
        if !(self.eta.is_finite() && self.eta > 0.0) {
            return bad("eta", self.eta, "must be finite and > 0");
        }
        if !(self.tolerance.is_finite() && self.tolerance > 0.0) {
            return bad("tolerance", self.tolerance, "must be finite and > 0");
        }
        if self.max_iterations == 0 {
            return bad("max_iterations", 0.0, "must be >= 1");
        }
        Ok(())
    }
}

/// What the density pass did.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DensityReport {
    /// Most iterations any particle needed.
    pub max_iterations: usize,
    /// Iterations summed over particles.
    pub total_iterations: usize,
    /// Mean number of neighbours inside the support (self included).
    pub mean_neighbours: f64,
    /// Particles whose starting h met the tolerance at the first
    /// iteration: those a [`DensityConfig::first_pass`] sweep would
    /// finish on its own.
    pub converged_at_start: usize,
}

/// Search radius of the first neighbour gather, in units of the support
/// radius at the current h: room for h to grow by 5% without a new search
/// (only a particle whose h outgrows it gathers again). Every candidate
/// costs a kernel evaluation per iteration, so the margin is kept small:
/// on the 3-D glass bench (`benches/sph_levers.rs`, M4, η = 1.2) 1.05
/// ran 1.9x faster than 1.3 from converged h and 2.0x from h off by ±5%
/// (1.1: 1.7x, 1.7x); 1.0 ran 2.0x from converged h but only 1.5x from
/// perturbed h, losing the rest to second gathers.
const SEARCH_MARGIN: f64 = 1.05;

/// One candidate neighbour, cached for the h iteration.
#[derive(Clone, Copy)]
struct Candidate<const D: usize> {
    j: usize,
    dx: SVector<f64, D>,
    r: f64,
}

/// What one particle's solve produces.
#[derive(Clone, Copy)]
struct Solved {
    h: f64,
    rho: f64,
    f: f64,
    div_v: f64,
    curl_v: f64,
    iterations: usize,
    neighbours: usize,
}

impl Solved {
    /// The result at an accepted h from its sums: Ω = 1 + h/(dρ) ∂ρ/∂h,
    /// f = 1/Ω, ∇·v = `div`/(Ωρ) and |∇×v| = √`curl2`/(Ωρ), with `div` and
    /// `curl2` the un-normalised sum and squared curl sum of [`compute_density`].
    #[allow(clippy::too_many_arguments)]
    fn at<const D: usize>(
        h: f64,
        rho: f64,
        drho_dh: f64,
        div: f64,
        curl2: f64,
        iterations: usize,
        neighbours: usize,
    ) -> Self {
        let omega = 1.0 + h / (D as f64 * rho) * drho_dh;
        let norm = 1.0 / (omega * rho);
        Self {
            h,
            rho,
            f: 1.0 / omega,
            div_v: div * norm,
            curl_v: f64::sqrt(curl2) * norm,
            iterations,
            neighbours,
        }
    }
}

/// Density and smoothing length for every particle by Newton–Raphson on
/// F(h) = ρ(h) − m (η/h)^d with a bisection fallback inside a bracket
/// (Price 2012; as in Phantom's `dens`), then
/// Ω_i = 1 − (∂h_i/∂ρ_i) Σ_j m_j ∂W_ij(h_i)/∂h_i with ∂h/∂ρ = −h/(dρ),
/// f_i = 1/Ω_i (Springel & Hernquist 2002), and
/// ∇·v_i = −(1/(Ω_i ρ_i)) Σ_j m_j v_ij·∇_i W_ij(h_i),
/// ∇×v_i = (1/(Ω_i ρ_i)) Σ_j m_j v_ij × ∇_i W_ij(h_i).
///
/// The current `h` is the starting guess. A particle that does not meet the
/// tolerance within `max_iterations` is an error naming it, its h and ρ;
/// the particles are then left unchanged. With [`DensityConfig::first_pass`]
/// the first iteration is one pass over every pair, evaluated once for both
/// particles on the grid's colour schedule
/// ([`hydrokit_grid::Pruned::par_pairs_once`]), and a particle whose h it
/// does not confirm iterates over its own cached neighbours; without it,
/// every particle iterates over its own neighbours from the start. Every
/// sum is added in a fixed order, so results do not depend on the thread
/// count.
///
/// ```
/// use hydrokit_grid::SimBox;
/// use hydrokit_kernel::CubicSpline;
/// use hydrokit_sph::{compute_density, DensityConfig, Formulation, Particles};
/// use nalgebra::Vector2;
///
/// // A 20 x 20 lattice of spacing 0.05 (ρ = 1) in an open box, expanding
/// // as v = r, so ∇·v = 2; h starts a little off.
/// let (side, d) = (20, 0.05);
/// let x: Vec<Vector2<f64>> = (0..side * side)
///     .map(|k| Vector2::new((k % side) as f64, (k / side) as f64) * d)
///     .collect();
/// let (v, n) = (x.clone(), x.len());
/// let mut p = Particles::new(x, v, vec![d * d; n], vec![d; n], vec![1.0; n], Formulation::Entropy)?;
/// let config = DensityConfig::for_kernel::<_, 2>(&CubicSpline);
/// let report = compute_density(&CubicSpline, &SimBox::<2>::open(), &mut p, &config)?;
/// assert!(report.max_iterations <= config.max_iterations);
/// // Every h is consistent with its density, h = η (m/ρ)^(1/2), to the tolerance.
/// for i in 0..n {
///     let h = config.eta * (p.m[i] / p.rho[i]).sqrt();
///     assert!((p.h[i] - h).abs() <= 2.0 * config.tolerance * h);
/// }
/// // Away from the open edges: the lattice density and the divergence.
/// let centre = side / 2 * side + side / 2;
/// assert!((p.rho[centre] - 1.0).abs() < 1e-2);
/// assert!((p.div_v[centre] - 2.0).abs() < 1e-2);
/// # Ok::<(), hydrokit_sph::SphError>(())
/// ```
pub fn compute_density<K: Kernel<D>, const D: usize>(
    kernel: &K,
    simbox: &SimBox<D>,
    particles: &mut Particles<D>,
    config: &DensityConfig,
) -> Result<DensityReport, SphError> {
    compute_density_cached(kernel, simbox, particles, config, &mut GridCache::new(0.0)?)
}

/// [`compute_density`] with a neighbour grid kept in `cache` between calls:
/// the grid is rebuilt only when particles have moved, or search radii
/// grown, by more than the cache's skin since its last build. The grid is
/// exact within its skin, so the neighbours are the same as
/// [`compute_density`]'s; a skinned grid may visit them in another order,
/// so sums agree to round-off. Still independent of the thread count.
pub fn compute_density_cached<K: Kernel<D>, const D: usize>(
    kernel: &K,
    simbox: &SimBox<D>,
    particles: &mut Particles<D>,
    config: &DensityConfig,
    cache: &mut GridCache<D>,
) -> Result<DensityReport, SphError> {
    crate::error::on_pool(|| density_core(kernel, simbox, particles, config, cache, None, None))
}

/// [`compute_density_cached`] for the `active` particles only (block
/// timesteps): they get new h, ρ, f, ∇·v and ∇×v; every other particle
/// keeps its values but is a neighbour at its current position and
/// velocity (its current h sets its search radius for the grid). A subset
/// iterates each active particle over its own neighbours from the start,
/// so it agrees with [`compute_density_cached`] to round-off; with every
/// particle active, in order, it is that pass, bit for bit. The report
/// counts active particles only. An index out of range is
/// [`SphError::ActiveIndex`]; a repeated index is solved twice, harmlessly.
pub fn compute_density_active<K: Kernel<D>, const D: usize>(
    kernel: &K,
    simbox: &SimBox<D>,
    particles: &mut Particles<D>,
    config: &DensityConfig,
    cache: &mut GridCache<D>,
    active: &[usize],
) -> Result<DensityReport, SphError> {
    crate::error::on_pool(|| {
        density_core(kernel, simbox, particles, config, cache, Some(active), None)
    })
}

/// [`compute_density_cached`] (`active` = `None`) or
/// [`compute_density_active`] on one rank of a distributed run
/// (see [`Held`](crate::Held)): `particles` are the rank's own and
/// its halo copies, in the relative order of every rank's particles, and
/// `cache` holds their grid built in the whole set's layout
/// ([`GridCache::build_in`]). The own particles (and, with `active`, the
/// own ones it lists) get the values the one-process pass gives them, bit
/// for bit; halo particles keep theirs. The pair-once sweep of
/// [`DensityConfig::first_pass`] runs only when `active` is `None`, as on
/// every rank then, and agrees its pair extent through `held.ranks` (an
/// `active` list, even of every particle, iterates each particle on its
/// own: the one-process [`compute_density_active`] with a proper subset).
/// The report counts own particles only: its iteration counts summed over
/// the ranks, and its `max_iterations` maximised, are the one-process
/// report's; `mean_neighbours` is the rank's own mean. Every rank must
/// make the same held calls in the same order.
///
/// # Errors
/// As [`compute_density_cached`]; [`SphError::HaloTooNarrow`] when an own
/// particle's search would reach beyond `held.covered`; a grid due for a
/// rebuild is [`hydrokit_grid::GridError::RebuildDue`]; another rank's
/// failure in the sweep is [`SphError::Ranks`].
pub fn compute_density_held<K: Kernel<D>, const D: usize>(
    kernel: &K,
    simbox: &SimBox<D>,
    particles: &mut Particles<D>,
    config: &DensityConfig,
    cache: &mut GridCache<D>,
    active: Option<&[usize]>,
    held: &mut Held<'_>,
) -> Result<DensityReport, SphError> {
    crate::error::on_pool(|| {
        density_core(kernel, simbox, particles, config, cache, active, Some(held))
    })
}

/// The search radius cap of the density pass on a grid with `skin`, with
/// the periodic axis and half-length that set it: the grid widens every
/// query by its skin, and a query may not reach half a periodic box.
fn search_cap<const D: usize>(simbox: &SimBox<D>, skin: f64) -> (f64, usize, f64) {
    // The periodic axis with the shortest period limits the support.
    let (tight_axis, half_box) = (0..D)
        .filter_map(|a| simbox.period(a).map(|l| (a, 0.5 * l)))
        .fold(
            (0, f64::INFINITY),
            |best, c| if c.1 < best.1 { c } else { best },
        );
    let cap = (half_box - skin).max(0.0) * (1.0 - 1e-9);
    (cap, tight_axis, half_box)
}

/// The radii the density pass gives its neighbour grid for smoothing
/// lengths `h` on a grid with `skin`: the support at h with room for h to
/// grow by a few per cent, capped below half the shortest periodic box.
/// A distributed run's ranks summarise and test their grids with these
/// ([`hydrokit_grid::GridSummary::of`], [`GridCache::excess`]) before the
/// pass, so they rebuild where the one-process pass would.
pub fn density_search_radii<K: Kernel<D>, const D: usize>(
    _kernel: &K,
    simbox: &SimBox<D>,
    h: &[f64],
    skin: f64,
) -> Vec<f64> {
    let cap = search_cap(simbox, skin).0;
    h.par_iter()
        .with_min_len(4096)
        .map(|&h| (K::SUPPORT * h * SEARCH_MARGIN).min(cap))
        .collect()
}

/// The shared pass: every particle when `active` is `None`; callers run it
/// on a thread of the pool ([`crate::error::on_pool`]).
fn density_core<K: Kernel<D>, const D: usize>(
    kernel: &K,
    simbox: &SimBox<D>,
    particles: &mut Particles<D>,
    config: &DensityConfig,
    cache: &mut GridCache<D>,
    active: Option<&[usize]>,
    mut held: Option<&mut Held<'_>>,
) -> Result<DensityReport, SphError> {
    let n = particles.len();
    // A subset makes no reduction: it may fail alone.
    if let Some(a) = active {
        crate::error::check_active(a, n)?;
    }
    let every = crate::error::every_particle(active, n);
    // The pair-once sweep: on ranks only for every particle, as every rank
    // then takes it (its one reduction must be made by all).
    let sweep = match (&held, active) {
        (Some(_), a) => a.is_none() && config.first_pass,
        (None, Some(_)) if !every => false,
        (None, _) => config.first_pass,
    };
    let checked = config
        .validate()
        .and_then(|()| particles.validate())
        .and_then(|()| held.as_ref().map_or(Ok(()), |h| h.check(n)));
    if let Err(e) = checked {
        return Err(failed_before_sweep(&mut held, sweep, e));
    }
    let skin = cache.skin();
    let (cap, tight_axis, half_box) = search_cap(simbox, skin);
    let search = density_search_radii(kernel, simbox, &particles.h, skin);
    // On a rank: the first search of every own particle within its halo.
    if let Some(h) = &held {
        if let Err(e) = h.check_radii(&search) {
            return Err(failed_before_sweep(&mut held, sweep, e));
        }
    }
    let grid = match cache.get_wrapping(simbox, &mut particles.x, &search) {
        Ok(grid) => grid,
        Err(e) => return Err(failed_before_sweep(&mut held, sweep, e.into())),
    };
    let p = &*particles;
    // The rank's own particles (every particle in one process).
    let halo: Option<&[bool]> = held.as_ref().map(|h| h.halo);
    let owns = |i: usize| halo.is_none_or(|h| !h[i]);
    let owned = halo.map_or(n, |h| h.iter().filter(|&&x| !x).count());
    // Every particle: one pair-once pass at the current h, and the
    // particles it leaves unconverged iterate on their own below; a subset
    // iterates on its own from the start (and so does every particle when
    // the last pass showed the sweep to be wasted).
    let (first, own): (Option<Sums>, Vec<usize>) = if sweep {
        let support: Vec<f64> =
            p.h.par_iter()
                .with_min_len(4096)
                .map(|&h| K::SUPPORT * h)
                .collect();
        let view = grid.pruned(&p.x, &support).map_err(SphError::from);
        let view = match held.as_mut() {
            Some(h) => {
                let local = view.as_ref().map(|v| v.pair_extent()).map_err(Clone::clone);
                let (r, s) = h.agree_extent(local)?;
                view?.with_pair_extent(r, s).with_marked(&h.own_mask())?
            }
            None => view?,
        };
        let sums = first_pass(kernel, &view, p, halo);
        let own = (0..n)
            .into_par_iter()
            .with_min_len(4096)
            .filter(|&i| owns(i) && !confirmed::<D>(p.h[i], p.m[i], config, &sums, i))
            .collect();
        (Some(sums), own)
    } else {
        match active {
            Some(active) => (None, active.iter().copied().filter(|&i| owns(i)).collect()),
            None => (None, (0..n).filter(|&i| owns(i)).collect()),
        }
    };
    let view = grid.pruned(&p.x, &search)?;
    let held_covered: Option<&[f64]> = held.as_ref().map(|h| h.covered);
    let solved: Vec<Result<Solved, SphError>> = own
        .par_iter()
        .with_min_len(64)
        .map_init(Vec::new, |buf, &i| {
            solve_one(
                kernel,
                &view,
                p,
                &search,
                config,
                (cap, tight_axis, half_box, skin),
                held_covered.map(|c| c[i]),
                i,
                buf,
            )
        })
        .collect();
    // The first failure in order leaves the particles unchanged.
    if let Some(k) = solved.iter().position(|s| s.is_err()) {
        return Err(solved[k]
            .as_ref()
            .map_err(Clone::clone)
            .err()
            .expect("an error"));
    }
    let solved: Vec<Solved> = solved.into_iter().flatten().collect();
    // Integer sums and maxima: the same in any order.
    let (mut max_iterations, mut total_iterations, mut neighbours, mut at_start) =
        solved.iter().fold((0, 0, 0, 0), |a, s| {
            (
                a.0.max(s.iterations),
                a.1 + s.iterations,
                a.2 + s.neighbours,
                a.3 + (s.iterations == 1) as usize,
            )
        });
    let mut count = solved.len();
    if let Some(sums) = &first {
        let done = owned - own.len();
        if done > 0 {
            max_iterations = max_iterations.max(1);
        }
        total_iterations += done;
        at_start += done;
        count += done;
        neighbours += (0..n)
            .into_par_iter()
            .with_min_len(4096)
            .filter(|&i| owns(i) && own.binary_search(&i).is_err())
            .map(|i| sums.get(i, COUNT) as usize)
            .sum::<usize>();
    }
    let report = DensityReport {
        max_iterations,
        total_iterations,
        mean_neighbours: if count == 0 {
            0.0
        } else {
            neighbours as f64 / count as f64
        },
        converged_at_start: at_start,
    };
    drop(view);
    let set =
        |s: &Solved, h: &mut f64, rho: &mut f64, f: &mut f64, div: &mut f64, curl: &mut f64| {
            (*h, *rho, *f, *div, *curl) = (s.h, s.rho, s.f, s.div_v, s.curl_v);
        };
    match &first {
        None if every && halo.is_none() => {
            // Every particle, in order: written back in parallel.
            let p = particles;
            p.h.par_iter_mut()
                .zip(p.rho.par_iter_mut())
                .zip(p.f.par_iter_mut())
                .zip(p.div_v.par_iter_mut().zip(p.curl_v.par_iter_mut()))
                .zip(solved.par_iter())
                .with_min_len(4096)
                .for_each(|((((h, rho), f), (div, curl)), s)| set(s, h, rho, f, div, curl));
        }
        None => {
            let p = particles;
            for (&i, s) in own.iter().zip(&solved) {
                set(
                    s,
                    &mut p.h[i],
                    &mut p.rho[i],
                    &mut p.f[i],
                    &mut p.div_v[i],
                    &mut p.curl_v[i],
                );
            }
        }
        Some(sums) => {
            let p = particles;
            p.h.par_iter_mut()
                .zip(p.rho.par_iter_mut())
                .zip(p.f.par_iter_mut())
                .zip(p.div_v.par_iter_mut().zip(p.curl_v.par_iter_mut()))
                .enumerate()
                .with_min_len(4096)
                .for_each(|(i, (((h, rho), f), (div, curl)))| {
                    if !owns(i) {
                        // A halo copy keeps its owner's values.
                        return;
                    }
                    let s = match own.binary_search(&i) {
                        Ok(k) => solved[k],
                        Err(_) => from_first::<D>(*h, sums, i),
                    };
                    set(&s, h, rho, f, div, curl);
                });
        }
    }
    Ok(report)
}

/// Slots of the first pass's sums: ρ, ∂ρ/∂h, Σ m v_ij·∇W (for ∇·v), the
/// neighbour count, then the components of Σ m v_ij × ∇W (for ∇×v: none in
/// 1-D, z in 2-D, three in 3-D).
const RHO: usize = 0;
const DRHO_DH: usize = 1;
const DIV: usize = 2;
const COUNT: usize = 3;
const CURL: usize = 4;

/// Components of ∇×v in D dimensions.
const fn curl_components(d: usize) -> usize {
    match d {
        2 => 1,
        3 => 3,
        _ => 0,
    }
}

/// m v × ∇W: the kept components of [`curl_components`] first (z in 2-D;
/// x, y, z in 3-D).
#[inline(always)]
fn curl_terms<const D: usize>(m: f64, v: &SVector<f64, D>, g: &SVector<f64, D>) -> [f64; 3] {
    match D {
        2 => [m * (v[0] * g[1] - v[1] * g[0]), 0.0, 0.0],
        3 => [
            m * (v[1] * g[2] - v[2] * g[1]),
            m * (v[2] * g[0] - v[0] * g[2]),
            m * (v[0] * g[1] - v[1] * g[0]),
        ],
        _ => [0.0; 3],
    }
}

/// A block's scratch for the first pass over one
/// [`hydrokit_grid::PairChunk`]: h_j, and W, ∂W/∂h and ∂W/∂r / |r_ij| at
/// h_i and at h_j.
struct ChunkValues {
    h_j: [f64; PAIR_CHUNK],
    w_i: [f64; PAIR_CHUNK],
    dh_i: [f64; PAIR_CHUNK],
    f_i: [f64; PAIR_CHUNK],
    w_j: [f64; PAIR_CHUNK],
    dh_j: [f64; PAIR_CHUNK],
    f_j: [f64; PAIR_CHUNK],
}

impl ChunkValues {
    fn new() -> Self {
        let z = [0.0; PAIR_CHUNK];
        Self {
            h_j: z,
            w_i: z,
            dh_i: z,
            f_i: z,
            w_j: z,
            dh_j: z,
            f_j: z,
        }
    }
}

/// The sums of the h iteration's first step for every particle at its
/// current h, each pair evaluated once for both particles on the grid's
/// colour schedule (see [`hydrokit_grid::Pruned::par_pairs_once`]):
/// ρ_i = Σ_j m_j W_ij(h_i) with the self term, ∂ρ_i/∂h_i, and the ∇·v and
/// ∇×v sums of [`compute_density`] (their normalisation by Ω_i ρ_i is
/// applied once h is accepted). `grid` must hold radii SUPPORT·h.
fn first_pass<K: Kernel<D>, const D: usize>(
    kernel: &K,
    grid: &Pruned<'_, D>,
    p: &Particles<D>,
    halo: Option<&[bool]>,
) -> Sums {
    let width = CURL + curl_components(D);
    let sums = Sums::new(p.len(), width, |i, s| {
        let h = p.h[i];
        match s {
            RHO => p.m[i] * kernel.self_contribution(h),
            DRHO_DH => p.m[i] * kernel.eval(0.0, h).dw_dh,
            COUNT => 1.0,
            _ => 0.0,
        }
    });
    let curls = curl_components(D);
    grid.par_pairs_once_with(ChunkValues::new, |cell, t, rank, i| {
        let (s_i, m_i, v_i, x_support) =
            (kernel.scale(p.h[i]), p.m[i], p.v[i], K::SUPPORT * p.h[i]);
        let (mut rho, mut drho, mut div, mut count) = (0.0, 0.0, 0.0, 0.0);
        let mut curl = [0.0; 3];
        let mut pairs = 0;
        // A rank's halo particle: its pairs with the rank's own only.
        let foreign = halo.is_some_and(|h| h[i]);
        cell.after_chunks_marked(rank, foreign, |c| {
            let n = c.len();
            pairs += n;
            for (h_j, &j) in t.h_j.iter_mut().zip(c.j()) {
                *h_j = p.h[j as usize];
            }
            // Over the chunk, without branches or look-ups (vectorised):
            // W, ∂W/∂h and ∂W/∂r / |r_ij| at h_i and at h_j (Kernel::eval,
            // the same bits).
            // Slices of one length: the loop's indexing needs no checks.
            let (r, h_j) = (c.r(), &t.h_j[..n]);
            let (w_i, dh_i, f_i) = (&mut t.w_i[..n], &mut t.dh_i[..n], &mut t.f_i[..n]);
            let (w_j, dh_j, f_j) = (&mut t.w_j[..n], &mut t.dh_j[..n], &mut t.f_j[..n]);
            for k in 0..n {
                let k_i = kernel.eval_at(r[k], s_i);
                let k_j = kernel.eval(r[k], h_j[k]);
                // ∇_i W_ij(h) = r_ij/|r_ij| ∂W/∂r, and r > 0 for two particles.
                let inv_r = select(r[k] > 0.0, 1.0 / r[k], 0.0);
                w_i[k] = k_i.w;
                dh_i[k] = k_i.dw_dh;
                f_i[k] = k_i.dw_dr * inv_r;
                w_j[k] = k_j.w;
                dh_j[k] = k_j.dw_dh;
                f_j[k] = k_j.dw_dr * inv_r;
            }
            for (k, (&j, &r)) in c.j().iter().zip(c.r()).enumerate() {
                let j = j as usize;
                let dx = c.separation(k);
                let (h_j, m_j) = (t.h_j[k], p.m[j]);
                let v_ij = v_i - p.v[j];
                rho += m_j * t.w_i[k];
                drho += m_j * t.dh_i[k];
                let g_i = dx * t.f_i[k];
                let g_j = dx * t.f_j[k];
                div -= m_j * v_ij.dot(&g_i);
                let c_i = curl_terms(m_j, &v_ij, &g_i);
                for (c, v) in curl.iter_mut().zip(c_i) {
                    *c += v;
                }
                count += (r < x_support) as u8 as f64;
                // j's side: v_ji = −v_ij and ∇_j W_ji(h_j) = −g_j, so the
                // products keep their sign.
                sums.add(j, RHO, m_i * t.w_j[k]);
                sums.add(j, DRHO_DH, m_i * t.dh_j[k]);
                sums.add(j, DIV, -m_i * v_ij.dot(&g_j));
                if r < K::SUPPORT * h_j {
                    sums.add(j, COUNT, 1.0);
                }
                let c_j = curl_terms(m_i, &v_ij, &g_j);
                for (c, &v) in c_j.iter().take(curls).enumerate() {
                    sums.add(j, CURL + c, v);
                }
            }
        });
        sums.add(i, RHO, rho);
        sums.add(i, DRHO_DH, drho);
        sums.add(i, DIV, div);
        sums.add(i, COUNT, count);
        for (c, &v) in curl.iter().take(curls).enumerate() {
            sums.add(i, CURL + c, v);
        }
        pairs as u64
    });
    sums
}

/// Whether the first pass confirms particle i's h (given with its mass):
/// the tolerance test of [`solve_one`]'s first iteration.
fn confirmed<const D: usize>(
    h: f64,
    m: f64,
    config: &DensityConfig,
    sums: &Sums,
    i: usize,
) -> bool {
    let h_rho = config.eta * (m / sums.get(i, RHO)).powf(1.0 / D as f64);
    (h - h_rho).abs() / h < config.tolerance
}

/// Particle i's result from the first pass at its h ([`finish`]'s sums).
fn from_first<const D: usize>(h: f64, sums: &Sums, i: usize) -> Solved {
    let curl2 = (0..curl_components(D))
        .map(|c| sums.get(i, CURL + c).powi(2))
        .sum();
    Solved::at::<D>(
        h,
        sums.get(i, RHO),
        sums.get(i, DRHO_DH),
        sums.get(i, DIV),
        curl2,
        1,
        sums.get(i, COUNT) as usize,
    )
}

#[allow(clippy::too_many_arguments)]
fn solve_one<K: Kernel<D>, const D: usize>(
    kernel: &K,
    grid: &Pruned<'_, D>,
    p: &Particles<D>,
    search: &[f64],
    config: &DensityConfig,
    (cap, tight_axis, half_box, skin): (f64, usize, f64, f64),
    covered: Option<f64>,
    i: usize,
    buf: &mut Vec<Candidate<D>>,
) -> Result<Solved, SphError> {
    let d = D as f64;
    let m_i = p.m[i];
    let eta_d = config.eta.powi(D as i32);
    let mut radius = search[i];
    let gather = |buf: &mut Vec<Candidate<D>>, radius: f64| -> Result<(), SphError> {
        // On a rank, a search beyond the halo would miss neighbours.
        if let Some(c) = covered {
            crate::ranks::within_halo(i, radius, c)?;
        }
        buf.clear();
        grid.gather_point(&p.x[i], radius, |j, dx, r| {
            buf.push(Candidate { j, dx: *dx, r })
        })?;
        Ok(())
    };
    gather(buf, radius)?;
    let (mut lo, mut hi) = (0.0_f64, f64::INFINITY);
    let mut h = p.h[i];
    let mut last = (h, 0.0, f64::INFINITY);
    for iteration in 1..=config.max_iterations {
        if K::SUPPORT * h > radius {
            radius = (K::SUPPORT * h * SEARCH_MARGIN).min(cap);
            gather(buf, radius)?;
        }
        let (mut rho, mut drho_dh) = (0.0, 0.0);
        for c in buf.iter() {
            let v = kernel.eval(c.r, h);
            rho += p.m[c.j] * v.w;
            drho_dh += p.m[c.j] * v.dw_dh;
        }
        let h_rho = config.eta * (m_i / rho).powf(1.0 / d);
        let residual = (h - h_rho).abs() / h;
        last = (h, rho, residual);
        if residual < config.tolerance {
            return Ok(finish(kernel, p, i, h, rho, drho_dh, iteration, buf));
        }
        // Newton on F(h) = ρ(h) − m η^d / h^d inside the bracket [lo, hi].
        let target = m_i * eta_d / h.powi(D as i32);
        let f_h = rho - target;
        let df = drho_dh + d * target / h;
        if f_h < 0.0 {
            lo = lo.max(h);
        } else {
            hi = hi.min(h);
        }
        let newton = h - f_h / df;
        let mut next = if df > 0.0 && newton.is_finite() {
            newton.clamp(0.5 * h, 2.0 * h)
        } else {
            f64::NAN
        };
        if !(next > lo && next < hi) {
            next = if hi.is_finite() {
                0.5 * (lo + hi)
            } else {
                2.0 * h.max(lo)
            };
        }
        // The support may not reach half a periodic box: the largest h.
        let h_max = cap / K::SUPPORT;
        if next > h_max {
            if h >= h_max {
                return Err(SphError::Grid(hydrokit_grid::GridError::RadiusTooLarge {
                    particle: i,
                    radius: K::SUPPORT * next + skin,
                    axis: tight_axis,
                    half: half_box,
                }));
            }
            next = h_max;
        }
        h = next;
    }
    Err(SphError::NotConverged {
        particle: i,
        h: last.0,
        rho: last.1,
        residual: last.2,
        iterations: config.max_iterations,
    })
}

/// Ω, f = 1/Ω, ∇·v and ∇×v at the converged h.
#[allow(clippy::too_many_arguments)]
fn finish<K: Kernel<D>, const D: usize>(
    kernel: &K,
    p: &Particles<D>,
    i: usize,
    h: f64,
    rho: f64,
    drho_dh: f64,
    iterations: usize,
    buf: &[Candidate<D>],
) -> Solved {
    let mut div = 0.0;
    let mut curl = [0.0; 3];
    let mut neighbours = 0;
    for c in buf {
        if c.r >= K::SUPPORT * h {
            continue;
        }
        neighbours += 1;
        let grad = kernel.grad_w(&c.dx, c.r, h);
        let v_ij = p.v[i] - p.v[c.j];
        let m_j = p.m[c.j];
        div -= m_j * v_ij.dot(&grad);
        for (c, v) in curl.iter_mut().zip(curl_terms(m_j, &v_ij, &grad)) {
            *c += v;
        }
    }
    let curl2 = curl.iter().map(|c| c * c).sum();
    Solved::at::<D>(h, rho, drho_dh, div, curl2, iterations, neighbours)
}
