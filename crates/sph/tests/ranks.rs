//! The density and force passes on the ranks of a distributed run give
//! each rank's own particles the one-process passes' bits.
//!
//! The ranks are threads of this process, each with a rayon pool of its
//! own, joined by shared mailboxes ([`hydrokit_sph::on_local_ranks`]). Each
//! rank holds a [`Domain`]: cut along the Morton curve, with the halo the
//! others export to it, its grid pinned to the whole set's layout and cut
//! again when the largest excess over the ranks passes the skin, its halo
//! widened when a pass finds it too narrow, and its halo copies refreshed
//! from their owners after every update. Over several steps (drifts,
//! kicks, grid reuses and rebuilds, the first-pass sweep on and off, an
//! active subset) every own particle's h, ρ, f, ∇·v, ∇×v, dv/dt,
//! dthermal/dt, v_sig and x are compared bit for bit with one process's,
//! and the reports' counts summed over the ranks with its counts.

use hydrokit_grid::{GridBuild, GridCache, SimBox};
use hydrokit_kernel::{CubicSpline, Kernel};
use hydrokit_sph::{
    compute_density_active, compute_density_cached, compute_density_held, compute_forces_active,
    compute_forces_cached, compute_forces_held, density_search_radii, on_local_ranks,
    sum_over_ranks, DensityConfig, Domain, DomainConfig, Eos, Formulation, LocalTransport,
    Particles, SphError, Transport,
};
use nalgebra::SVector;

/// `f(q, transport)` on `ranks` threads at once, each with a one-thread
/// pool; the results in rank order.
fn on_ranks<T: Send>(ranks: usize, f: impl Fn(usize, &mut LocalTransport) -> T + Sync) -> Vec<T> {
    on_local_ranks(ranks, 1, f).unwrap()
}

/// Every own particle's compared fields after one pass: (order, bits).
type Snapshot = Vec<(u64, Vec<u64>)>;

/// The compared fields of particle `i`.
fn fields<const D: usize>(p: &Particles<D>, i: usize) -> Vec<u64> {
    let mut f = vec![
        p.h[i],
        p.rho[i],
        p.f[i],
        p.div_v[i],
        p.curl_v[i],
        p.dthermal_dt[i],
        p.v_sig[i],
    ];
    f.extend(p.dvdt[i].iter());
    f.extend(p.x[i].iter());
    f.into_iter().map(f64::to_bits).collect()
}

const NAMES: [&str; 7] = ["h", "rho", "f", "div_v", "curl_v", "dthermal_dt", "v_sig"];

/// One process's run or one rank's: after every pass, the snapshot of its
/// (own) particles and the pass's counts (iterations, converged at the
/// start, interactions), summed over the ranks.
struct Record<const D: usize> {
    snapshots: Vec<Snapshot>,
    counts: Vec<[u64; 3]>,
    cuts: u64,
    widenings: u64,
    /// One process: its particles, grid build and passes made after
    /// [`Scenario::capture`] steps.
    start: Option<(Particles<D>, GridBuild<D>, usize)>,
    /// Grid builds and reuses (one process: after the capture).
    grid: (u64, u64),
}

/// The scenario: `steps` steps of density (with the first-pass sweep on
/// even steps only, and an active subset every third step), forces and a
/// symplectic Euler update of `dt`, on a grid with a skin of `skin`
/// supports at the largest h.
#[derive(Clone, Copy)]
struct Scenario<const D: usize> {
    simbox: SimBox<D>,
    steps: usize,
    dt: f64,
    skin: f64,
    /// The ranks start after this many one-process steps, from its
    /// particles and the inputs of its last grid build
    /// ([`Domain::cut_as_built`]); 0: from the start, with a cut.
    capture: usize,
}

impl<const D: usize> Scenario<D> {
    fn skin(&self, p: &Particles<D>) -> f64 {
        self.skin * <CubicSpline as Kernel<D>>::SUPPORT * p.h.iter().copied().fold(0.0, f64::max)
    }

    fn config(step: usize) -> DensityConfig {
        let mut c = DensityConfig::for_kernel::<_, D>(&CubicSpline);
        c.first_pass = step.is_multiple_of(2);
        c
    }

    fn update(p: &mut Particles<D>, dt: f64) {
        for i in 0..p.len() {
            p.v[i] += p.dvdt[i] * dt;
            p.thermal[i] += p.dthermal_dt[i] * dt;
            p.x[i] += p.v[i] * dt;
        }
    }

    /// The one-process run.
    fn one(&self, mut p: Particles<D>) -> Record<D> {
        let (k, b) = (CubicSpline, self.simbox);
        let eos = Eos::adiabatic(5.0 / 3.0).unwrap();
        let mut cache = GridCache::new(self.skin(&p)).unwrap();
        let all = |p: &Particles<D>| -> Snapshot {
            (0..p.len()).map(|i| (i as u64, fields(p, i))).collect()
        };
        let mut rec = Record {
            snapshots: Vec::new(),
            counts: Vec::new(),
            cuts: 0,
            widenings: 0,
            start: None,
            grid: (0, 0),
        };
        let mut at_capture = (0, 0);
        for step in 0..self.steps {
            if step == self.capture && step > 0 {
                let built = cache.state().built.unwrap();
                rec.start = Some((p.clone(), built, rec.snapshots.len()));
                at_capture = (cache.builds(), cache.reuses());
            }
            let config = Self::config(step);
            let d = compute_density_cached(&k, &b, &mut p, &config, &mut cache).unwrap();
            rec.counts
                .push([d.total_iterations as u64, d.converged_at_start as u64, 0]);
            rec.snapshots.push(all(&p));
            if step % 3 == 2 {
                let active: Vec<usize> = (0..p.len()).filter(|i| i % 3 == 0).collect();
                let d =
                    compute_density_active(&k, &b, &mut p, &config, &mut cache, &active).unwrap();
                rec.counts
                    .push([d.total_iterations as u64, d.converged_at_start as u64, 0]);
                rec.snapshots.push(all(&p));
            }
            let f = compute_forces_cached(&k, &b, &eos, &mut p, &(), &mut cache).unwrap();
            rec.counts.push([0, 0, f.interactions]);
            rec.snapshots.push(all(&p));
            if step % 3 == 2 {
                // The force pass of a subset (each pair from its own side).
                let active: Vec<usize> = (0..p.len()).filter(|i| i % 3 == 1).collect();
                let f =
                    compute_forces_active(&k, &b, &eos, &mut p, &(), &mut cache, &active).unwrap();
                rec.counts.push([0, 0, f.interactions]);
                rec.snapshots.push(all(&p));
            }
            Self::update(&mut p, self.dt);
            // As the pipeline does after a step: into the grid's cell order.
            if let Some(perm) = cache.adopt_cell_order() {
                p.permute(&perm).unwrap();
            }
        }
        rec.grid = (cache.builds() - at_capture.0, cache.reuses() - at_capture.1);
        rec
    }

    /// One rank's run of the same, starting from the particles of `p`
    /// numbered `mine`, with first halo widths of `halo` supports.
    /// With [`Scenario::capture`] > 0, `p` and `built` are one process's
    /// particles and grid build after the captured steps.
    fn rank(
        &self,
        p: &Particles<D>,
        built: Option<&GridBuild<D>>,
        mine: Vec<usize>,
        halo: f64,
        t: &mut dyn Transport,
    ) -> Record<D> {
        let (k, b) = (CubicSpline, self.simbox);
        let eos = Eos::adiabatic(5.0 / 3.0).unwrap();
        let skin = self.skin(p);
        let start = pick(p, &mine);
        let order = mine.iter().map(|&i| i as u64).collect();
        let config = DomainConfig {
            skin,
            support: <CubicSpline as Kernel<D>>::SUPPORT,
            halo,
            max_widenings: 6,
        };
        let mut dom = Domain::new(b, config, start, order, Vec::new()).unwrap();
        let search = move |h: &[f64]| density_search_radii(&k, &b, h, skin);
        let support = |h: &[f64]| {
            h.iter()
                .map(|h| <CubicSpline as Kernel<D>>::SUPPORT * h)
                .collect()
        };
        match built {
            None => dom.cut(t, &search).unwrap(),
            Some(b) => {
                let x: Vec<_> = mine.iter().map(|&i| b.positions[i]).collect();
                let r: Vec<_> = mine.iter().map(|&i| b.radii[i]).collect();
                dom.cut_as_built(t, &x, &r).unwrap();
            }
        }
        let own = |dom: &Domain<D>| -> Snapshot {
            (0..dom.particles.len())
                .filter(|&i| !dom.halo[i])
                .map(|i| (dom.order[i], fields(&dom.particles, i)))
                .collect()
        };
        let mut rec = Record {
            snapshots: Vec::new(),
            counts: Vec::new(),
            cuts: 0,
            widenings: 0,
            start: None,
            grid: (0, 0),
        };
        let summed = |t: &mut dyn Transport, c: [u64; 3]| {
            let mut c = c;
            sum_over_ranks(t, &mut c).unwrap();
            c
        };
        for step in self.capture..self.steps {
            let config = Self::config(step);
            dom.prepare(t, &search).unwrap();
            let d = dom
                .attempt(t, |_, _, p, c, held| {
                    compute_density_held(&k, &b, p, &config, c, None, held)
                })
                .unwrap();
            dom.exchange(t).unwrap();
            rec.counts.push(summed(
                t,
                [d.total_iterations as u64, d.converged_at_start as u64, 0],
            ));
            rec.snapshots.push(own(&dom));
            if step % 3 == 2 {
                dom.prepare(t, &search).unwrap();
                let d = dom
                    .attempt(t, |order, _, p, c, held| {
                        // The subset: every third particle by its number.
                        let active: Vec<usize> =
                            (0..order.len()).filter(|&i| order[i] % 3 == 0).collect();
                        compute_density_held(&k, &b, p, &config, c, Some(&active), held)
                    })
                    .unwrap();
                dom.exchange(t).unwrap();
                rec.counts.push(summed(
                    t,
                    [d.total_iterations as u64, d.converged_at_start as u64, 0],
                ));
                rec.snapshots.push(own(&dom));
            }
            dom.prepare(t, &support).unwrap();
            let f = dom
                .attempt(t, |_, _, p, c, held| {
                    compute_forces_held(&k, &b, &eos, p, &(), c, None, held)
                })
                .unwrap();
            rec.counts.push(summed(t, [0, 0, f.interactions]));
            rec.snapshots.push(own(&dom));
            if step % 3 == 2 {
                dom.prepare(t, &support).unwrap();
                let f = dom
                    .attempt(t, |order, _, p, c, held| {
                        let active: Vec<usize> =
                            (0..order.len()).filter(|&i| order[i] % 3 == 1).collect();
                        compute_forces_held(&k, &b, &eos, p, &(), c, Some(&active), held)
                    })
                    .unwrap();
                rec.counts.push(summed(t, [0, 0, f.interactions]));
                rec.snapshots.push(own(&dom));
            }
            Self::update(&mut dom.particles, self.dt);
            dom.exchange(t).unwrap();
            dom.renumber(t).unwrap();
        }
        rec.cuts = dom.cuts();
        rec.widenings = dom.widenings();
        rec.grid = dom.grid_counts();
        rec
    }
}

/// Copies of particles `which` of `p`, every field.
fn pick<const D: usize>(p: &Particles<D>, which: &[usize]) -> Particles<D> {
    let f = |v: &[f64]| which.iter().map(|&i| v[i]).collect::<Vec<_>>();
    let fv = |v: &[SVector<f64, D>]| which.iter().map(|&i| v[i]).collect::<Vec<_>>();
    let mut q = Particles::new(
        fv(&p.x),
        fv(&p.v),
        f(&p.m),
        f(&p.h),
        f(&p.thermal),
        p.formulation,
    )
    .unwrap();
    q.rho = f(&p.rho);
    q.f = f(&p.f);
    (q.p, q.c, q.div_v, q.curl_v) = (f(&p.p), f(&p.c), f(&p.div_v), f(&p.curl_v));
    (q.dthermal_dt, q.v_sig, q.dvdt) = (f(&p.dthermal_dt), f(&p.v_sig), fv(&p.dvdt));
    q
}

/// Runs `scenario` on one process and on `ranks` threads, rank q starting
/// with the particles numbered q, q + ranks, ... (the cut moves them), and
/// compares every pass. Returns the cuts and widenings the ranks made.
fn compare<const D: usize>(
    scenario: Scenario<D>,
    p: Particles<D>,
    ranks: usize,
    halo: f64,
) -> (u64, u64) {
    let n = p.len();
    let one = scenario.one(p.clone());
    let (p, built, skip) = match &one.start {
        Some((p, b, skip)) => (p.clone(), Some(b), *skip),
        None => (p, None, 0),
    };
    let records: Vec<Record<D>> = on_ranks(ranks, |q, t| {
        let mine = (q..n).step_by(ranks).collect();
        scenario.rank(&p, built, mine, halo, t)
    });
    for (pass, whole) in one.snapshots.iter().enumerate().skip(skip) {
        let at = pass - skip;
        let what = format!("{D}-D, {ranks} ranks, pass {pass}");
        let mut seen = vec![0; n];
        for (q, rec) in records.iter().enumerate() {
            assert_eq!(
                rec.counts[at], one.counts[pass],
                "{what}: counts (rank {q})"
            );
            for (order, bits) in &rec.snapshots[at] {
                let i = *order as usize;
                seen[i] += 1;
                for (c, (a, b)) in bits.iter().zip(&whole[i].1).enumerate() {
                    let name =
                        NAMES
                            .get(c)
                            .copied()
                            .unwrap_or(if c < 7 + D { "dv/dt" } else { "x" });
                    assert_eq!(
                        a,
                        b,
                        "{what}: rank {q}, particle {i}: {name} {:e} against {:e}",
                        f64::from_bits(*a),
                        f64::from_bits(*b)
                    );
                }
            }
        }
        assert!(
            seen.iter().all(|&s| s == 1),
            "{what}: a particle owned by no rank or by two"
        );
    }
    assert_eq!(
        records.iter().map(|r| r.snapshots.len()).max(),
        Some(one.snapshots.len() - skip)
    );
    if skip > 0 {
        // From a capture the ranks rebuild and reuse where one process does.
        for (q, rec) in records.iter().enumerate() {
            assert_eq!(
                rec.grid, one.grid,
                "{D}-D, {ranks} ranks: rank {q}'s grid counts"
            );
        }
    }
    (records[0].cuts, records[0].widenings)
}

/// A jittered lattice of `side`^D particles in the unit box with masses,
/// smoothing lengths, velocities and thermal variables that vary.
fn cloud<const D: usize>(side: usize, seed: u64) -> Particles<D> {
    cloud_with(side, seed, 1.0)
}

/// [`cloud`] with masses `contrast` times larger where the last
/// coordinate passes 1/2 (so h there is larger by the d-th root once the
/// density pass converges).
fn cloud_with<const D: usize>(side: usize, seed: u64, contrast: f64) -> Particles<D> {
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
        .map(|xi| {
            let heavy = if xi[D - 1] > 0.5 { contrast } else { 1.0 };
            vol * heavy * (1.0 + 0.3 * (two_pi * xi[0]).sin())
        })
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
    Particles::new(x, v, m, h, thermal, Formulation::Energy).unwrap()
}

#[test]
fn ranks_give_their_particles_the_one_process_bits_2d() {
    let simbox = SimBox::<2>::periodic([0.0; 2], [1.0; 2]).unwrap();
    let scenario = Scenario {
        simbox,
        steps: 10,
        dt: 0.006,
        skin: 0.3,
        capture: 0,
    };
    for ranks in [2, 3, 4] {
        let (cuts, _) = compare(scenario, cloud::<2>(24, ranks as u64), ranks, 1.3);
        assert!(
            cuts >= 2,
            "{ranks} ranks: the grid was never rebuilt ({cuts} cuts)"
        );
    }
    // An open box, masses 16:1 across y = 1/2, four ranks cut along y: the
    // lowest rank holds no heavy particle, its largest radius is a quarter
    // of the whole set's, and the subset force pass's symmetric queries
    // still walk the cells in the one-process order (a grid's top reach is
    // the whole set's).
    let short = Scenario {
        simbox: SimBox::<2>::open(),
        steps: 3,
        dt: 0.002,
        skin: 0.3,
        capture: 0,
    };
    compare(short, cloud_with::<2>(48, 11, 16.0), 4, 1.3);
}

#[test]
fn ranks_go_on_from_one_process_state_with_its_grid() {
    // One process runs the first steps (its grid built and reused, h
    // grown since the build); the ranks take its particles and the inputs
    // of its last build, and every later pass, rebuild and reuse matches.
    let simbox = SimBox::<2>::periodic([0.0; 2], [1.0; 2]).unwrap();
    for (capture, ranks) in [(1, 2), (3, 3), (4, 4)] {
        let scenario = Scenario {
            simbox,
            steps: 10,
            dt: 0.006,
            skin: 0.3,
            capture,
        };
        compare(scenario, cloud::<2>(24, 5), ranks, 1.3);
    }
    let cube = Scenario {
        simbox: SimBox::<3>::periodic([0.0; 3], [1.0; 3]).unwrap(),
        steps: 4,
        dt: 0.008,
        skin: 0.3,
        capture: 2,
    };
    compare(cube, cloud::<3>(10, 9), 3, 1.3);
}

#[test]
fn ranks_give_their_particles_the_one_process_bits_1d_and_3d() {
    // 1-D, open: a tube whose halves differ 4:1 in spacing.
    let n = 240;
    let dx = |k: usize| if k < 192 { 0.5 / 192.0 } else { 0.5 / 48.0 };
    let xs: Vec<f64> = (0..n)
        .map(|k| {
            if k < 192 {
                (k as f64 + 0.5) * dx(k)
            } else {
                0.5 + ((k - 192) as f64 + 0.5) * dx(k)
            }
        })
        .collect();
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
    let line = Scenario {
        simbox: SimBox::<1>::open(),
        steps: 8,
        dt: 5e-4,
        skin: 0.02,
        capture: 0,
    };
    let (cuts, widenings) = compare(line, p, 3, 1.0);
    assert!(widenings >= 1, "the 1-D halo was never widened");
    assert!(cuts >= 2, "the 1-D grid was never rebuilt");
    // 3-D, periodic.
    let simbox = SimBox::<3>::periodic([0.0; 3], [1.0; 3]).unwrap();
    let cube = Scenario {
        simbox,
        steps: 6,
        dt: 0.008,
        skin: 0.3,
        capture: 0,
    };
    for ranks in [2, 4] {
        compare(cube, cloud::<3>(12, 7 + ranks as u64), ranks, 1.3);
    }
}

/// A xorshift stream of uniform numbers in [0, 1) from `seed`.
fn uniform(seed: u64) -> impl FnMut() -> f64 {
    let mut s = seed.wrapping_mul(0x9E37_79B9_7F4A_7C15) | 1;
    move || {
        s ^= s << 13;
        s ^= s >> 7;
        s ^= s << 17;
        (s >> 11) as f64 / (1u64 << 53) as f64
    }
}

#[test]
fn a_failure_on_one_rank_ends_the_pass_on_every_rank() {
    // Particle 100's h is NaN: its owner reports it, the other ranks hear
    // of a failure elsewhere, and none waits for another.
    let simbox = SimBox::<2>::periodic([0.0; 2], [1.0; 2]).unwrap();
    let p = cloud::<2>(16, 5);
    let ranks = 3;
    let scenario = Scenario {
        simbox,
        steps: 1,
        dt: 0.0,
        skin: 0.3,
        capture: 0,
    };
    let skin = scenario.skin(&p);
    let both: Vec<(SphError, SphError)> = on_ranks(ranks, |q, t| {
        let mine: Vec<usize> = (q..p.len()).step_by(ranks).collect();
        let config = DomainConfig {
            skin,
            support: 2.0,
            halo: 1.3,
            max_widenings: 2,
        };
        let order = mine.iter().map(|&i| i as u64).collect();
        let mut dom = Domain::new(simbox, config, pick(&p, &mine), order, Vec::new()).unwrap();
        let radii = |h: &[f64]| h.iter().map(|h| 2.0 * h).collect();
        dom.cut(t, &radii).unwrap();
        // After the cut, on its owner only.
        if let Some(k) = (0..dom.order.len()).find(|&k| dom.order[k] == 100 && !dom.halo[k]) {
            dom.particles.h[k] = f64::NAN;
        }
        let config = Scenario::<2>::config(0);
        let pass = dom
            .attempt(t, |_, _, p, c, held| {
                compute_density_held(&CubicSpline, &simbox, p, &config, c, None, held)
            })
            .unwrap_err();
        // A cut with the NaN fails on every rank too.
        let cut = dom.cut(t, &radii).unwrap_err();
        (pass, cut)
    });
    let cuts: Vec<&SphError> = both.iter().map(|b| &b.1).collect();
    assert_eq!(
        cuts.iter()
            .filter(|e| !matches!(e, SphError::Ranks(_)))
            .count(),
        1,
        "one rank reports the cut's failure: {cuts:?}"
    );
    let errors: Vec<SphError> = both.into_iter().map(|b| b.0).collect();
    let own: Vec<_> = errors
        .iter()
        .filter(|e| {
            matches!(
                e,
                SphError::InvalidField {
                    field: "h",
                    particle: 100,
                    ..
                }
            )
        })
        .collect();
    assert_eq!(own.len(), 1, "one rank names the particle: {errors:?}");
    assert!(
        errors
            .iter()
            .filter(|e| !matches!(e, SphError::InvalidField { .. }))
            .all(|e| matches!(e, SphError::Ranks(_))),
        "{errors:?}"
    );
}
