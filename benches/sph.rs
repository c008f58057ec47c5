//! The SPH density+h and force loops, 3-D periodic, M4 with η = 1.2
//! (~58 neighbours): on a lattice and on a glass, with 1 and 2 threads.
//!
//! The glass is made here: 15 625 random particles relaxed by damped
//! isothermal SPH pressure forces until the density scatter is below 1%,
//! then tiled periodically (2³ copies: N = 125 000; 4³: N = 1 000 000), as
//! Gadget and Phantom users tile glass cubes. Particle arrays are put in the
//! grid's cell order first, as a code does at each rebuild.

use criterion::{criterion_group, criterion_main, BatchSize, BenchmarkId, Criterion, Throughput};
use hydrokit_grid::{NeighbourGrid, SimBox};
use hydrokit_kernel::CubicSpline;
use hydrokit_sph::*;
use nalgebra::Vector3;
use std::hint::black_box;

const K: CubicSpline = CubicSpline;

fn config() -> DensityConfig {
    DensityConfig::for_kernel::<_, 3>(&K)
}

fn particles(x: Vec<Vector3<f64>>) -> Particles<3> {
    let n = x.len();
    let dx = (1.0 / n as f64).cbrt();
    Particles::new(
        x,
        vec![Vector3::zeros(); n],
        vec![1.0 / n as f64; n],
        vec![1.2 * dx; n],
        vec![1.0; n],
        Formulation::Energy,
    )
    .expect("valid particles")
}

fn lattice(side: usize) -> Vec<Vector3<f64>> {
    let d = 1.0 / side as f64;
    (0..side * side * side)
        .map(|k| {
            Vector3::new(
                (k % side) as f64 + 0.5,
                ((k / side) % side) as f64 + 0.5,
                (k / (side * side)) as f64 + 0.5,
            ) * d
        })
        .collect()
}

/// A relaxed glass of `n` particles in the unit periodic cube.
fn glass(n: usize) -> Vec<Vector3<f64>> {
    let mut s = 0x2545_f491_4f6c_dd1d_u64;
    let mut next = || {
        s = s
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        (s >> 11) as f64 / (1u64 << 53) as f64
    };
    let b = SimBox::<3>::periodic([0.0; 3], [1.0; 3]).expect("box");
    let mut p = particles(
        (0..n)
            .map(|_| Vector3::new(next(), next(), next()))
            .collect(),
    );
    let eos = Eos::isothermal(1.0).expect("eos");
    let dx = (1.0 / n as f64).cbrt();
    for _ in 0..300 {
        compute_density(&K, &b, &mut p, &config()).expect("density");
        let mean = p.rho.iter().sum::<f64>() / n as f64;
        let var = p.rho.iter().map(|r| (r - mean) * (r - mean)).sum::<f64>() / n as f64;
        if var.sqrt() / mean < 0.01 {
            eprintln!("glass: density scatter {:.2e}", var.sqrt() / mean);
            break;
        }
        compute_forces(&K, &b, &eos, &mut p, &()).expect("forces");
        // Damped relaxation: move down the pressure gradient, at most 0.05Δ.
        let a_max = p.dvdt.iter().map(|a| a.norm()).fold(0.0, f64::max);
        let scale = 0.05 * dx / a_max;
        for i in 0..n {
            let mut x = p.x[i] + p.dvdt[i] * scale;
            b.wrap(&mut x);
            p.x[i] = x;
        }
    }
    p.x
}

fn tile(base: &[Vector3<f64>], copies: usize) -> Vec<Vector3<f64>> {
    let c = copies as f64;
    let mut out = Vec::with_capacity(base.len() * copies.pow(3));
    for i in 0..copies {
        for j in 0..copies {
            for k in 0..copies {
                let shift = Vector3::new(i as f64, j as f64, k as f64);
                out.extend(base.iter().map(|x| (x + shift) / c));
            }
        }
    }
    out
}

/// Converged particles in cell order, and their mean neighbour count.
fn prepared(x: Vec<Vector3<f64>>) -> (Particles<3>, f64) {
    let b = SimBox::<3>::periodic([0.0; 3], [1.0; 3]).expect("box");
    let mut p = particles(x);
    compute_density(&K, &b, &mut p, &config()).expect("density");
    let radii: Vec<f64> = p.h.iter().map(|h| 2.0 * h).collect();
    let grid = NeighbourGrid::build(&b, &p.x, &radii, 0.0).expect("grid");
    let mut q = particles(grid.reorder(&p.x));
    q.h = grid.reorder(&p.h);
    let report = compute_density(&K, &b, &mut q, &config()).expect("density");
    (q, report.mean_neighbours)
}

fn bench_sph(c: &mut Criterion) {
    let b = SimBox::<3>::periodic([0.0; 3], [1.0; 3]).expect("box");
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
