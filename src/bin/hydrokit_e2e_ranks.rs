//! The SPH density and force passes over MPI (the `mpi` feature), checked
//! against one process on every rank: `mpirun -np N hydrokit-e2e-ranks`.
//!
//! Each rank runs the one-process passes on the whole set itself (the
//! reference), then its share of the same steps through a
//! [`hydrokit_sph::Domain`] over [`hydrokit_cli::transport::MpiTransport`]:
//! a 2-D periodic jittered lattice, density (first-pass sweep on even
//! steps), forces, a kick and drift, and the renumbering into cell order,
//! with the grid cut again where one process rebuilds it. Every own
//! particle's h, ρ, f, ∇·v, ∇×v, dv/dt, dthermal/dt, v_sig and x must have
//! the reference's bits after every pass, and each particle one owner. Rank
//! 0 prints one line, `ranks R passes P cuts C identical`, and the process
//! exits non-zero on any difference. The end-to-end tests run it on 2-4
//! ranks (`tests/e2e/mpi.rs`).

#![forbid(unsafe_code)]

use hydrokit_cli::distributed::Mpi;
use hydrokit_cli::transport::MpiTransport;
use hydrokit_grid::{GridCache, SimBox};
use hydrokit_kernel::{CubicSpline, Kernel};
use hydrokit_sph::{
    compute_density_cached, compute_density_held, compute_forces_cached, compute_forces_held,
    density_search_radii, sum_over_ranks, DensityConfig, Domain, DomainConfig, Eos, Formulation,
    Particles, SplitMix, Transport,
};
use nalgebra::Vector2;
use std::process::ExitCode;

const SIDE: usize = 32;
const STEPS: usize = 8;
const DT: f64 = 0.006;

/// The compared fields of particle `i`, as bits.
fn fields(p: &Particles<2>, i: usize) -> Vec<u64> {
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

/// A jittered lattice with varying masses, h, velocities and energies.
fn cloud() -> Particles<2> {
    let mut rng = SplitMix(17);
    let dx = 1.0 / SIDE as f64;
    let two_pi = 2.0 * std::f64::consts::PI;
    let mut jitter = || 0.4 * (rng.next_f64() - 0.5);
    let x: Vec<Vector2<f64>> = (0..SIDE * SIDE)
        .map(|k| {
            let (a, b) = ((k % SIDE) as f64, (k / SIDE) as f64);
            Vector2::new((a + 0.5 + jitter()) * dx, (b + 0.5 + jitter()) * dx)
        })
        .collect();
    let n = x.len();
    let m = x
        .iter()
        .map(|x| dx * dx * (1.0 + 0.3 * (two_pi * x[0]).sin()))
        .collect();
    let h = (0..n)
        .map(|k| 1.2 * dx * (1.0 + 0.02 * (k % 7) as f64))
        .collect();
    let v = x
        .iter()
        .map(|x| Vector2::new((two_pi * x[1]).sin(), 0.5 * (two_pi * x[0]).cos()))
        .collect();
    let u = (0..n).map(|k| 1.0 + 0.1 * (k % 5) as f64).collect();
    Particles::new(x, v, m, h, u, Formulation::Energy).expect("valid particles")
}

fn update(p: &mut Particles<2>) {
    for i in 0..p.len() {
        p.v[i] += p.dvdt[i] * DT;
        p.thermal[i] += p.dthermal_dt[i] * DT;
        p.x[i] += p.v[i] * DT;
    }
}

fn main() -> ExitCode {
    let Some(_mpi) = Mpi::init() else {
        eprintln!("MPI was initialised before");
        return ExitCode::FAILURE;
    };
    let mut t = MpiTransport::new();
    let (rank, ranks) = (t.rank(), t.ranks());
    let (k, b) = (
        CubicSpline,
        SimBox::<2>::periodic([0.0; 2], [1.0; 2]).expect("a box"),
    );
    let eos = Eos::adiabatic(5.0 / 3.0).expect("gamma");
    let mut one = cloud();
    let n = one.len();
    let support = <CubicSpline as Kernel<2>>::SUPPORT;
    let skin = 0.3 * support * one.h.iter().copied().fold(0.0, f64::max);
    let mut cache = GridCache::new(skin).expect("skin");
    let search = move |h: &[f64]| density_search_radii(&k, &b, h, skin);
    let supports = |h: &[f64]| h.iter().map(|h| support * h).collect();
    // Rank q starts with every ranks-th particle; the first cut moves them.
    let mine: Vec<usize> = (rank..n).step_by(ranks).collect();
    let start = {
        let pick = |v: &[f64]| mine.iter().map(|&i| v[i]).collect::<Vec<_>>();
        let x = mine.iter().map(|&i| one.x[i]).collect();
        let v = mine.iter().map(|&i| one.v[i]).collect();
        Particles::new(
            x,
            v,
            pick(&one.m),
            pick(&one.h),
            pick(&one.thermal),
            one.formulation,
        )
        .expect("valid particles")
    };
    let config = DomainConfig {
        skin,
        support,
        halo: 1.3,
        max_widenings: 6,
    };
    let order = mine.iter().map(|&i| i as u64).collect();
    let mut dom = Domain::new(b, config, start, order, Vec::new()).expect("a domain");
    let mut differences = 0u64;
    let mut passes = 0u64;
    let mut check = |dom: &Domain<2>, one: &Particles<2>, what: &str, t: &mut MpiTransport| {
        let mut owned = vec![0u64; n];
        for i in (0..dom.particles.len()).filter(|&i| !dom.halo[i]) {
            let g = dom.order[i] as usize;
            owned[g] = 1;
            if fields(&dom.particles, i) != fields(one, g) {
                if differences == 0 {
                    eprintln!("rank {rank}: {what}: particle {g} differs from one process");
                }
                differences += 1;
            }
        }
        sum_over_ranks(t, &mut owned).expect("MPI");
        if rank == 0 && owned.iter().any(|&c| c != 1) {
            eprintln!("{what}: a particle has no owner or two");
            differences += 1;
        }
        passes += 1;
    };
    if let Err(e) = dom.cut(&mut t, &search) {
        eprintln!("rank {rank}: {e}");
        return ExitCode::FAILURE;
    }
    for step in 0..STEPS {
        let mut density = DensityConfig::for_kernel::<_, 2>(&k);
        density.first_pass = step % 2 == 0;
        compute_density_cached(&k, &b, &mut one, &density, &mut cache).expect("density");
        let held = dom.prepare(&mut t, &search).and_then(|_| {
            dom.attempt(&mut t, |_, _, p, c, held| {
                compute_density_held(&k, &b, p, &density, c, None, held)
            })
        });
        if let Err(e) = held.and_then(|_| dom.exchange(&mut t)) {
            eprintln!("rank {rank}: step {step}: density: {e}");
            return ExitCode::FAILURE;
        }
        check(&dom, &one, &format!("step {step}: density"), &mut t);
        compute_forces_cached(&k, &b, &eos, &mut one, &(), &mut cache).expect("forces");
        let held = dom.prepare(&mut t, &supports).and_then(|_| {
            dom.attempt(&mut t, |_, _, p, c, held| {
                compute_forces_held(&k, &b, &eos, p, &(), c, None, held)
            })
        });
        if let Err(e) = held {
            eprintln!("rank {rank}: step {step}: forces: {e}");
            return ExitCode::FAILURE;
        }
        check(&dom, &one, &format!("step {step}: forces"), &mut t);
        update(&mut one);
        if let Some(perm) = cache.adopt_cell_order() {
            one.permute(&perm).expect("a permutation");
        }
        update(&mut dom.particles);
        if let Err(e) = dom.exchange(&mut t).and_then(|()| dom.renumber(&mut t)) {
            eprintln!("rank {rank}: step {step}: renumbering: {e}");
            return ExitCode::FAILURE;
        }
    }
    let mut total = [differences];
    if sum_over_ranks(&mut t, &mut total).is_err() {
        return ExitCode::FAILURE;
    }
    if rank == 0 {
        let verdict = if total[0] == 0 {
            "identical"
        } else {
            "different"
        };
        println!(
            "ranks {ranks} passes {passes} cuts {} {verdict}",
            dom.cuts()
        );
    }
    if total[0] == 0 {
        ExitCode::SUCCESS
    } else {
        ExitCode::FAILURE
    }
}
