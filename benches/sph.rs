//! The SPH density+h and force loops, 3-D periodic, M4 with η = 1.2
//! (~58 neighbours): on a lattice and on a glass, with 1 and 2 threads.
//!
//! The glass is made here: 15 625 random particles relaxed by damped
//! isothermal SPH pressure forces until the density scatter is below 1%,
//! then tiled periodically (2³ copies: N = 125 000; 4³: N = 1 000 000), as
//! Gadget and Phantom users tile glass cubes. Particle arrays are put in the
//! grid's cell order first, as a code does at each rebuild.

mod common;

use common::{config, glass, lattice, prepared, tile, unit_box, K};
use criterion::{criterion_group, criterion_main, BatchSize, BenchmarkId, Criterion, Throughput};
use hydrokit_sph::*;
use std::hint::black_box;

fn bench_sph(c: &mut Criterion) {
    let b = unit_box();
    let eos = Eos::adiabatic(5.0 / 3.0).expect("eos");
    let base = glass(15_625);
    let mut group = c.benchmark_group("sph_3d_m4");
    group.sample_size(10);
    for (label, x) in [
        ("lattice", lattice(50)),
        ("glass", tile(&base, 2)),
        ("lattice", lattice(100)),
        ("glass", tile(&base, 4)),
    ] {
        let n = x.len();
        let (p, ngb) = prepared(x);
        eprintln!("{label} N = {n}: {ngb:.1} neighbours per particle");
        // Throughput in neighbour interactions (pairs within the support).
        group.throughput(Throughput::Elements((n as f64 * ngb) as u64));
        for threads in [1usize, 2] {
            let pool = rayon::ThreadPoolBuilder::new()
                .num_threads(threads)
                .build()
                .expect("pool");
            let id = format!("{label}-{n}-{threads}t");
            group.bench_function(BenchmarkId::new("density", &id), |bch| {
                bch.iter_batched(
                    || p.clone(),
                    |mut q| {
                        pool.install(|| {
                            compute_density(&K, &b, black_box(&mut q), &config()).expect("density")
                        })
                    },
                    BatchSize::LargeInput,
                )
            });
            group.bench_function(BenchmarkId::new("forces", &id), |bch| {
                bch.iter_batched(
                    || p.clone(),
                    |mut q| {
                        pool.install(|| {
                            compute_forces(&K, &b, &eos, black_box(&mut q), &()).expect("forces")
                        })
                    },
                    BatchSize::LargeInput,
                )
            });
        }
    }
    group.finish();
}

criterion_group!(benches, bench_sph);
criterion_main!(benches);
