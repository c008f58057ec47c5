//! The density and force passes on the ranks of a distributed run give
//! each rank's own particles the one-process passes' bits.
//!
//! The ranks are threads of this process, each with a pool of its own,
//! joined by a barrier for the passes' reduction ([`Ranks`]). A driver
//! here does what a distributed run does between passes: it cuts the
//! particles along the Morton curve, sends each rank the halo the others
//! export to it, rebuilds every rank's grid in the whole set's layout when
//! the largest excess over the ranks passes the skin, and refreshes the
//! halo copies from their owners after every update. Over several steps
//! (drifts, kicks, grid reuses and rebuilds, the first-pass sweep on and
//! off, an active subset) every own particle's h, ρ, f, ∇·v, ∇×v, dv/dt,
//! dthermal/dt and v_sig are compared bit for bit with one process's, and
//! the reports' counts summed over the ranks with its counts.

mod common;

use std::collections::HashMap;
use std::sync::{Arc, Barrier, Mutex};

use hydrokit_grid::{merge_histograms, Domains, GridCache, GridSummary, HaloMap, KeySpace, SimBox};
use hydrokit_kernel::{CubicSpline, Kernel};
use hydrokit_sph::{
    compute_density_active, compute_density_cached, compute_density_held, compute_forces_cached,
    compute_forces_held, density_search_radii, DensityConfig, DensityReport, Eos, ForceReport,
    Formulation, Held, Particles, Ranks, SphError,
};
use nalgebra::SVector;

/// What the rank threads share: the running maxima and failure flag of
/// a reduction, and the barrier they meet at.
type Link = Arc<(Mutex<(Vec<f64>, bool)>, Barrier)>;

/// The maximum over threads, through a barrier.
struct ThreadRanks {
    shared: Link,
}

impl Ranks for ThreadRanks {
    fn max(&mut self, values: &mut [f64], failed: bool) -> Result<bool, SphError> {
        let (data, barrier) = &*self.shared;
        {
            let mut g = data.lock().unwrap();
            if g.0.len() < values.len() {
                g.0.resize(values.len(), f64::NEG_INFINITY);
            }
            for (a, b) in g.0.iter_mut().zip(values.iter()) {
                *a = a.max(*b);
            }
            g.1 |= failed;
        }
        barrier.wait();
        let any = {
            let g = data.lock().unwrap();
            values.copy_from_slice(&g.0[..values.len()]);
            g.1
        };
        if barrier.wait().is_leader() {
            let mut g = data.lock().unwrap();
            g.0.clear();
            g.1 = false;
        }
        barrier.wait();
        Ok(any)
    }
}

/// What one rank holds.
struct Rank<const D: usize> {
    /// Global numbers of the held particles, ascending.
    ids: Vec<usize>,
    halo: Vec<bool>,
    p: Particles<D>,
    cache: GridCache<D>,
    /// The halo width of each held particle at the last split, and the
    /// positions then.
    width: Vec<f64>,
    x_split: Vec<SVector<f64, D>>,
}

/// Copies of particles `which` of `p`, every field.
fn subset<const D: usize>(p: &Particles<D>, which: &[usize]) -> Particles<D> {
    let pick = |v: &[f64]| which.iter().map(|&i| v[i]).collect::<Vec<_>>();
    let pickv = |v: &[SVector<f64, D>]| which.iter().map(|&i| v[i]).collect::<Vec<_>>();
    let mut q = Particles::new(
        pickv(&p.x),
        pickv(&p.v),
        pick(&p.m),
        pick(&p.h),
        pick(&p.thermal),
        p.formulation,
    )
    .unwrap();
    q.rho = pick(&p.rho);
    q.p = pick(&p.p);
    q.c = pick(&p.c);
    q.f = pick(&p.f);
    q.dvdt = pickv(&p.dvdt);
    q.dthermal_dt = pick(&p.dthermal_dt);
    q.div_v = pick(&p.div_v);
    q.curl_v = pick(&p.curl_v);
    q.v_sig = pick(&p.v_sig);
    q
}

/// Copies particle `k` of `from` into slot `i` of `to`.
fn copy_one<const D: usize>(from: &Particles<D>, k: usize, to: &mut Particles<D>, i: usize) {
    to.x[i] = from.x[k];
    to.v[i] = from.v[k];
    to.m[i] = from.m[k];
    to.h[i] = from.h[k];
    to.thermal[i] = from.thermal[k];
    to.rho[i] = from.rho[k];
    to.p[i] = from.p[k];
    to.c[i] = from.c[k];
    to.f[i] = from.f[k];
    to.dvdt[i] = from.dvdt[k];
    to.dthermal_dt[i] = from.dthermal_dt[k];
    to.div_v[i] = from.div_v[k];
    to.curl_v[i] = from.curl_v[k];
    to.v_sig[i] = from.v_sig[k];
}

/// A distributed run's driver over threads, beside the one-process run.
struct World<const D: usize> {
    simbox: SimBox<D>,
    skin: f64,
    ranks: Vec<Rank<D>>,
    link: Link,
    link_ranks: usize,
    /// The first halo width in supports (beyond twice the skin).
    halo: f64,
    splits: usize,
    widened: usize,
}

impl<const D: usize> World<D> {
    fn new(simbox: SimBox<D>, skin: f64, ranks: usize, halo: f64) -> Self {
        Self {
            simbox,
            skin,
            ranks: Vec::new(),
            link: Arc::new((Mutex::new((Vec::new(), false)), Barrier::new(ranks))),
            link_ranks: ranks,
            halo,
            splits: 0,
            widened: 0,
        }
    }

    /// Every rank's own particles, in global order (the one-process state).
    fn gather(&self, n: usize) -> Particles<D> {
        let r0 = &self.ranks[0];
        let mut all = subset(&r0.p, &vec![0; n]);
        for r in &self.ranks {
            for (k, &g) in r.ids.iter().enumerate() {
                if !r.halo[k] {
                    copy_one(&r.p, k, &mut all, g);
                }
            }
        }
        all
    }

    /// Each rank's held particles, ascending: its own (by `owner`) and
    /// those the others export to it for halo widths `width` at the
    /// (wrapped) positions `x`.
    fn held_lists(&self, x: &[SVector<f64, D>], owner: &[usize], width: &[f64]) -> Vec<Vec<usize>> {
        let ranks = self.link_ranks;
        let n = x.len();
        let owned: Vec<Vec<usize>> = (0..ranks)
            .map(|q| (0..n).filter(|&i| owner[i] == q).collect())
            .collect();
        let (lo, hi) = bounds(x);
        let largest = width.iter().copied().fold(0.0, f64::max);
        let coarse = KeySpace::for_reach(&self.simbox, lo, hi, largest, 10).unwrap();
        let pick = |which: &[usize], v: &[f64]| which.iter().map(|&i| v[i]).collect::<Vec<_>>();
        let pickx = |which: &[usize]| which.iter().map(|&i| x[i]).collect::<Vec<_>>();
        let reaches: Vec<_> = owned
            .iter()
            .map(|o| coarse.reach(&pickx(o), &pick(o, width)).unwrap())
            .collect();
        let map = HaloMap::new(coarse, &reaches).unwrap();
        let mut held = owned.clone();
        for (q, mine) in owned.iter().enumerate() {
            let exports = map.exports(q, &pickx(mine), &pick(mine, width)).unwrap();
            for (to, list) in exports.iter().enumerate() {
                held[to].extend(list.iter().map(|&k| mine[k]));
            }
        }
        for h in &mut held {
            h.sort_unstable();
        }
        held
    }

    /// Cuts `all` along the Morton curve and gives each rank its own
    /// particles and the halo the others export to it, each particle's
    /// halo width `halo` supports plus twice the skin; every rank's grid
    /// is then built in the whole set's layout for `radii` (a function of
    /// the held particles' h), as the one-process cache rebuilds.
    fn split(&mut self, all: &Particles<D>, radii: &dyn Fn(&[f64]) -> Vec<f64>) {
        let n = all.len();
        let mut all = all.clone();
        for xi in &mut all.x {
            self.simbox.wrap(xi);
        }
        let x = &all.x;
        let (lo, hi) = bounds(x);
        let fine = KeySpace::new(&self.simbox, lo, hi, 6).unwrap();
        let ones = vec![1u64; n];
        let domains = Domains::balance(
            &merge_histograms(&[fine.histogram(x, &ones).unwrap()]),
            self.link_ranks,
        )
        .unwrap();
        let owner: Vec<usize> = (0..n)
            .map(|i| domains.owner(fine.key(i, &x[i]).unwrap()))
            .collect();
        let width: Vec<f64> = all
            .h
            .iter()
            .map(|h| self.halo * <CubicSpline as Kernel<D>>::SUPPORT * h + 2.0 * self.skin)
            .collect();
        let held = self.held_lists(x, &owner, &width);
        // The layout of every particle, from each rank's summary of its own.
        let all_radii = radii(&all.h);
        let summary = (0..self.link_ranks)
            .map(|q| {
                let o: Vec<usize> = (0..n).filter(|&i| owner[i] == q).collect();
                let xo: Vec<_> = o.iter().map(|&i| x[i]).collect();
                let ro: Vec<_> = o.iter().map(|&i| all_radii[i]).collect();
                GridSummary::of(&self.simbox, &xo, &ro, self.skin).unwrap()
            })
            .fold(GridSummary::empty(), |a, b| a.merge(&b));
        let layout = summary.layout(&self.simbox);
        self.ranks = held
            .into_iter()
            .enumerate()
            .map(|(q, ids)| {
                let halo: Vec<bool> = ids.iter().map(|&g| owner[g] != q).collect();
                let mut p = subset(&all, &ids);
                let mut cache = GridCache::new(self.skin).unwrap();
                let r = radii(&p.h);
                cache.build_in(&layout, &self.simbox, &mut p.x, &r).unwrap();
                Rank {
                    width: ids.iter().map(|&g| width[g]).collect(),
                    x_split: p.x.clone(),
                    ids,
                    halo,
                    p,
                    cache,
                }
            })
            .collect();
        self.splits += 1;
    }

    /// A wider halo, without a rebuild: every halo width grows so that
    /// particle g's covers `wanted[g]` with room to spare, every rank receives what it now needs, and
    /// its grid is binned again from every held particle's position and
    /// radius at the last build, in the same layout (the same cells and
    /// order as before, with more particles).
    fn widen(&mut self, n: usize, wanted: &HashMap<usize, f64>) {
        let all = self.gather(n);
        let moved = self.moved();
        let layout = self.ranks[0].cache.pinned_layout().unwrap();
        let mut owner = vec![0; n];
        let mut width = vec![0.0; n];
        let mut x_build = vec![SVector::<f64, D>::zeros(); n];
        let mut r_build = vec![0.0; n];
        for (q, r) in self.ranks.iter().enumerate() {
            let built = r.cache.state().built.unwrap();
            for (k, &g) in r.ids.iter().enumerate() {
                if !r.halo[k] {
                    owner[g] = q;
                    width[g] = r.width[k] - 2.0 * moved;
                    x_build[g] = built.positions[k];
                    r_build[g] = built.radii[k];
                }
            }
        }
        // Every width grows by the largest shortfall a rank reported (the
        // passes report each rank's first only), with a quarter to spare.
        let grow = wanted
            .iter()
            .map(|(&g, &radius)| radius / width[g])
            .fold(1.0, f64::max);
        for w in &mut width {
            *w *= 1.25 * grow;
        }
        let mut x = all.x.clone();
        for xi in &mut x {
            self.simbox.wrap(xi);
        }
        let held = self.held_lists(&x, &owner, &width);
        self.ranks = held
            .into_iter()
            .enumerate()
            .map(|(q, ids)| {
                let mut xb: Vec<_> = ids.iter().map(|&g| x_build[g]).collect();
                let rb: Vec<_> = ids.iter().map(|&g| r_build[g]).collect();
                let mut cache = GridCache::new(self.skin).unwrap();
                cache.build_in(&layout, &self.simbox, &mut xb, &rb).unwrap();
                let p = subset(&all, &ids);
                Rank {
                    width: ids.iter().map(|&g| width[g]).collect(),
                    x_split: p.x.clone(),
                    halo: ids.iter().map(|&g| owner[g] != q).collect(),
                    ids,
                    p,
                    cache,
                }
            })
            .collect();
        self.widened += 1;
    }

    /// `pass` on every rank; when a rank's halo is too narrow for it, every
    /// rank's particles go back to their state before it, the halo is
    /// widened and the pass runs again.
    fn attempt<T: Send>(
        &mut self,
        n: usize,
        pass: impl Fn(&[usize], &mut Particles<D>, &mut GridCache<D>, &mut Held<'_>) -> Result<T, SphError>
            + Sync,
    ) -> Vec<T> {
        for _ in 0..4 {
            let saved: Vec<Particles<D>> = self.ranks.iter().map(|r| r.p.clone()).collect();
            let results = self.on_ranks(&pass);
            if results.iter().all(Result::is_ok) {
                return results.into_iter().map(Result::unwrap).collect();
            }
            let mut wanted = HashMap::new();
            for (r, result) in self.ranks.iter().zip(&results) {
                match result {
                    Err(SphError::HaloTooNarrow {
                        particle, radius, ..
                    }) => {
                        wanted.insert(r.ids[*particle], *radius);
                    }
                    Err(SphError::Ranks(_)) | Ok(_) => {}
                    Err(e) => panic!("a pass failed: {e}"),
                }
            }
            assert!(
                !wanted.is_empty(),
                "ranks failed without a rank's own error"
            );
            for (r, p) in self.ranks.iter_mut().zip(saved) {
                r.p = p;
            }
            self.widen(n, &wanted);
        }
        panic!("the halo did not cover the pass after four widenings");
    }

    /// Before a pass with grid radii `radii`: the ranks rebuild together
    /// (cut again, new halos, grids in the new layout) when the largest
    /// excess over the ranks passes the skin, as the one-process cache
    /// rebuilds.
    fn prepare(&mut self, n: usize, radii: &dyn Fn(&[f64]) -> Vec<f64>) {
        let excess = self
            .ranks
            .iter()
            .map(|r| r.cache.excess(&self.simbox, &r.p.x, &radii(&r.p.h)))
            .fold(0.0, f64::max);
        if excess > self.skin || excess.is_nan() {
            let all = self.gather(n);
            self.split(&all, radii);
        }
    }

    /// Each halo copy refreshed from its owner (the exchange of a run).
    fn exchange(&mut self) {
        let mut home: HashMap<usize, (usize, usize)> = HashMap::new();
        for (q, r) in self.ranks.iter().enumerate() {
            for (k, &g) in r.ids.iter().enumerate() {
                if !r.halo[k] {
                    home.insert(g, (q, k));
                }
            }
        }
        let copies: Vec<Particles<D>> = self.ranks.iter().map(|r| r.p.clone()).collect();
        for r in &mut self.ranks {
            for (i, &g) in r.ids.iter().enumerate() {
                if r.halo[i] {
                    let (q, k) = home[&g];
                    copy_one(&copies[q], k, &mut r.p, i);
                }
            }
        }
    }

    /// The radius within which each rank holds every particle around each
    /// of its own: the split's width less twice the largest drift since.
    fn covered(&self) -> Vec<Vec<f64>> {
        let moved = self.moved();
        self.ranks
            .iter()
            .map(|r| r.width.iter().map(|w| w - 2.0 * moved).collect())
            .collect()
    }

    /// The largest drift since the halo widths were set.
    fn moved(&self) -> f64 {
        self.ranks
            .iter()
            .flat_map(|r| r.p.x.iter().zip(&r.x_split).map(|(a, b)| (a - b).norm()))
            .fold(0.0, f64::max)
    }

    /// `pass` on every rank at once, each on a thread with a one-thread
    /// pool, joined through [`ThreadRanks`].
    fn on_ranks<T: Send>(
        &mut self,
        pass: impl Fn(&[usize], &mut Particles<D>, &mut GridCache<D>, &mut Held<'_>) -> T + Sync,
    ) -> Vec<T> {
        let covered = self.covered();
        let link = &self.link;
        let pass = &pass;
        std::thread::scope(|s| {
            let jobs: Vec<_> = self
                .ranks
                .iter_mut()
                .zip(&covered)
                .map(|(r, cov)| {
                    s.spawn(move || {
                        common::on_threads(1, || {
                            let mut link = ThreadRanks {
                                shared: Arc::clone(link),
                            };
                            let mut held = Held {
                                halo: &r.halo,
                                covered: cov,
                                ranks: &mut link,
                            };
                            pass(&r.ids, &mut r.p, &mut r.cache, &mut held)
                        })
                    })
                })
                .collect();
            jobs.into_iter().map(|j| j.join().unwrap()).collect()
        })
    }

    /// Every rank's own particles against `one`, bit for bit.
    fn compare(&self, one: &Particles<D>, what: &str) {
        for (q, r) in self.ranks.iter().enumerate() {
            for (k, &g) in r.ids.iter().enumerate() {
                if r.halo[k] {
                    continue;
                }
                let (a, b) = (&r.p, one);
                let same = |x: f64, y: f64| x.to_bits() == y.to_bits();
                let fields = [
                    ("h", a.h[k], b.h[g]),
                    ("rho", a.rho[k], b.rho[g]),
                    ("f", a.f[k], b.f[g]),
                    ("div_v", a.div_v[k], b.div_v[g]),
                    ("curl_v", a.curl_v[k], b.curl_v[g]),
                    ("dthermal_dt", a.dthermal_dt[k], b.dthermal_dt[g]),
                    ("v_sig", a.v_sig[k], b.v_sig[g]),
                ];
                for (name, x, y) in fields {
                    assert!(
                        same(x, y),
                        "{what}, rank {q} of {}: particle {g}: {name} {x:e} against {y:e}",
                        self.ranks.len()
                    );
                }
                for d in 0..D {
                    assert!(
                        same(a.dvdt[k][d], b.dvdt[g][d]) && same(a.x[k][d], b.x[g][d]),
                        "{what}, rank {q}: particle {g}: dv/dt or x differs"
                    );
                }
            }
        }
    }
}

/// The bounds of positions `x` (a hair wider above).
fn bounds<const D: usize>(x: &[SVector<f64, D>]) -> ([f64; D], [f64; D]) {
    let (mut lo, mut hi) = ([f64::INFINITY; D], [f64::NEG_INFINITY; D]);
    for xi in x {
        for a in 0..D {
            lo[a] = lo[a].min(xi[a]);
            hi[a] = hi[a].max(xi[a]);
        }
    }
    (lo, hi.map(|h| h + 1e-6))
}

/// The density report's counts summed (and maximised) over ranks.
fn summed(reports: &[DensityReport]) -> (usize, usize, usize) {
    reports.iter().fold((0, 0, 0), |a, r| {
        (
            a.0.max(r.max_iterations),
            a.1 + r.total_iterations,
            a.2 + r.converged_at_start,
        )
    })
}

/// Runs `steps` steps of the one-process passes and the same on `ranks`
/// ranks (a symplectic Euler update between them), comparing every pass,
/// with a grid skin of `skin` supports at the largest h and first halo
/// widths of `halo` supports.
/// Returns the number of splits (grid rebuilds) and halo widenings the
/// ranks made.
fn run<const D: usize>(
    simbox: SimBox<D>,
    mut one: Particles<D>,
    ranks: usize,
    steps: usize,
    dt: f64,
    (skin, halo): (f64, f64),
) -> (usize, usize) {
    let kernel = CubicSpline;
    let eos = Eos::adiabatic(5.0 / 3.0).unwrap();
    let n = one.len();
    let h_max = one.h.iter().copied().fold(0.0, f64::max);
    let skin = skin * <CubicSpline as Kernel<D>>::SUPPORT * h_max;
    let mut cache = GridCache::new(skin).unwrap();
    let mut config = DensityConfig::for_kernel::<_, D>(&kernel);
    let search = move |h: &[f64]| density_search_radii(&kernel, &simbox, h, skin);
    let support = |h: &[f64]| {
        h.iter()
            .map(|h| <CubicSpline as Kernel<D>>::SUPPORT * h)
            .collect()
    };
    let mut world = World::new(simbox, skin, ranks, halo);
    world.split(&one, &search);
    for step in 0..steps {
        // Odd steps: the first-pass sweep off; every third, a subset too.
        config.first_pass = step % 2 == 0;
        let what = format!("step {step}, {ranks} ranks, {D}-D");
        let report =
            compute_density_cached(&kernel, &simbox, &mut one, &config, &mut cache).unwrap();
        world.prepare(n, &search);
        let reports: Vec<DensityReport> = world.attempt(n, |_, p, c, held| {
            compute_density_held(&kernel, &simbox, p, &config, c, None, held)
        });
        assert_eq!(
            summed(&reports),
            (
                report.max_iterations,
                report.total_iterations,
                report.converged_at_start
            ),
            "{what}: the density reports"
        );
        world.exchange();
        world.compare(&one, &format!("{what}: density"));
        if step % 3 == 2 {
            // Block timesteps: a subset, every third particle by number.
            let active: Vec<usize> = (0..n).filter(|i| i % 3 == 0).collect();
            compute_density_active(&kernel, &simbox, &mut one, &config, &mut cache, &active)
                .unwrap();
            world.prepare(n, &search);
            world.attempt(n, |ids, p, c, held| {
                let mine: Vec<usize> = (0..ids.len()).filter(|&k| ids[k] % 3 == 0).collect();
                compute_density_held(&kernel, &simbox, p, &config, c, Some(&mine), held)
            });
            world.exchange();
            world.compare(&one, &format!("{what}: density of a subset"));
        }
        let forces: ForceReport =
            compute_forces_cached(&kernel, &simbox, &eos, &mut one, &(), &mut cache).unwrap();
        world.prepare(n, &support);
        let reports: Vec<ForceReport> = world.attempt(n, |_, p, c, held| {
            compute_forces_held(&kernel, &simbox, &eos, p, &(), c, None, held)
        });
        assert_eq!(
            reports.iter().map(|r| r.interactions).sum::<u64>(),
            forces.interactions,
            "{what}: interactions"
        );
        world.compare(&one, &format!("{what}: forces"));
        // The update, on one process and on every rank's particles.
        let update = |p: &mut Particles<D>| {
            for i in 0..p.len() {
                p.v[i] += p.dvdt[i] * dt;
                p.thermal[i] += p.dthermal_dt[i] * dt;
                p.x[i] += p.v[i] * dt;
            }
        };
        update(&mut one);
        for r in &mut world.ranks {
            update(&mut r.p);
        }
        world.exchange();
    }
    (world.splits, world.widened)
}

/// A jittered lattice of `side`^D particles in the unit box with masses,
/// smoothing lengths, velocities and thermal variables that vary.
fn cloud<const D: usize>(side: usize, seed: u64, formulation: Formulation) -> Particles<D> {
    let mut next = uniform(seed);
    let dx = 1.0 / side as f64;
    let n = side.pow(D as u32);
    let two_pi = 2.0 * std::f64::consts::PI;
    let mut x = Vec::with_capacity(n);
    for k in 0..n {
        let mut c = k;
        x.push(SVector::<f64, D>::from_fn(|_, _| {
            let a = c % side;
            c /= side;
            ((a as f64 + 0.5 + 0.4 * (next() - 0.5)) * dx).clamp(0.0, 1.0 - 1e-12)
        }));
    }
    let vol = dx.powi(D as i32);
    let m = x
        .iter()
        .map(|xi| vol * (1.0 + 0.3 * (two_pi * xi[0]).sin()))
        .collect();
    let h = (0..n)
        .map(|_| 1.2 * dx * (1.0 + 0.16 * (next() - 0.5)))
        .collect();
    let v = x
        .iter()
        .map(|xi| {
            SVector::<f64, D>::from_fn(|a, _| {
                (two_pi * xi[(a + 1) % D]).sin() + 0.1 * (next() - 0.5)
            })
        })
        .collect();
    let thermal = (0..n).map(|_| 1.0 + 0.2 * next()).collect();
    Particles::new(x, v, m, h, thermal, formulation).unwrap()
}

#[test]
fn ranks_give_their_particles_the_one_process_bits_2d() {
    let simbox = SimBox::<2>::periodic([0.0; 2], [1.0; 2]).unwrap();
    for ranks in [2, 3, 4] {
        let (splits, _) = run(
            simbox,
            cloud::<2>(24, ranks as u64, Formulation::Energy),
            ranks,
            10,
            0.006,
            (0.3, 1.3),
        );
        assert!(
            splits >= 2,
            "{ranks} ranks: the grid was never rebuilt ({splits} splits)"
        );
    }
}

#[test]
fn ranks_give_their_particles_the_one_process_bits_1d_and_3d() {
    // 1-D, open: a tube whose halves differ 4:1 in spacing.
    let n = 240;
    let xs: Vec<f64> = (0..n)
        .map(|k| {
            if k < 192 {
                0.5 * (k as f64 + 0.5) / 192.0
            } else {
                0.5 + 0.5 * ((k - 192) as f64 + 0.5) / 48.0
            }
        })
        .collect();
    let dx = |k: usize| if k < 192 { 0.5 / 192.0 } else { 0.5 / 48.0 };
    let p = Particles::<1>::new(
        xs.iter().map(|&x| SVector::<f64, 1>::new(x)).collect(),
        vec![SVector::<f64, 1>::zeros(); n],
        vec![0.5 / 192.0; n],
        (0..n).map(|k| 1.3 * dx(k)).collect(),
        (0..n).map(|k| if k < 192 { 1.0 } else { 0.6 }).collect(),
        Formulation::Entropy,
    )
    .unwrap();
    // A thin skin and a first halo of one support: the density pass's
    // search (5 % beyond the support) and the h iteration reach past it.
    let (splits, widened) = run(SimBox::<1>::open(), p, 3, 8, 5e-4, (0.02, 1.0));
    assert!(widened >= 1, "the 1-D halo was never widened");
    assert!(splits >= 2, "the 1-D grid was never rebuilt");
    // 3-D, periodic.
    let simbox = SimBox::<3>::periodic([0.0; 3], [1.0; 3]).unwrap();
    for ranks in [2, 4] {
        run(
            simbox,
            cloud::<3>(12, 7 + ranks as u64, Formulation::Energy),
            ranks,
            6,
            0.008,
            (0.3, 1.3),
        );
    }
}

/// A xorshift stream of uniform numbers in [0, 1) from `seed`.
pub fn uniform(seed: u64) -> impl FnMut() -> f64 {
    let mut s = seed.wrapping_mul(0x9E37_79B9_7F4A_7C15) | 1;
    move || {
        s ^= s << 13;
        s ^= s >> 7;
        s ^= s << 17;
        (s >> 11) as f64 / (1u64 << 53) as f64
    }
}
