//! Neighbour finding: hydrokit-grid against the kiddo k-d tree.
//!
//! N uniformly random particles in a periodic unit cube, one search radius
//! giving ~58 neighbours each (M4 with η = 1.2). Each measurement is a build
//! plus a full sweep that counts every particle's neighbours, in parallel
//! over particles for both codes. kiddo has no periodic boxes, so its tree
//! also holds the periodic images within one radius of the faces (the usual
//! ghost-particle approach), built in the same measurement.

use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion, Throughput};
use hydrokit_grid::{NeighbourGrid, SimBox};
use kiddo::{ImmutableKdTree, SquaredEuclidean};
use nalgebra::Vector3;
use rayon::prelude::*;
use std::hint::black_box;

fn particles(n: usize) -> (Vec<Vector3<f64>>, f64) {
    let mut s = 0x9e37_79b9_7f4a_7c15_u64;
    let mut next = || {
        s = s
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        (s >> 11) as f64 / (1u64 << 53) as f64
    };
    let x = (0..n)
        .map(|_| Vector3::new(next(), next(), next()))
        .collect();
    // 4/3 π R³ N = 58 neighbours.
    let r = (58.0 * 3.0 / (4.0 * std::f64::consts::PI * n as f64)).cbrt();
    (x, r)
}

fn grid_sweep(simbox: &SimBox<3>, x: &[Vector3<f64>], r: &[f64], symmetric: bool) -> u64 {
    let grid = NeighbourGrid::build(simbox, x, r, 0.0).expect("valid");
    let mut count = vec![0u32; x.len()];
    let visit = |_: usize, c: &mut u32, _: usize, _: &Vector3<f64>, _: f64| *c += 1;
    if symmetric {
        grid.par_symmetric(x, r, &mut count, visit).expect("valid");
    } else {
        grid.par_gather(x, r, &mut count, visit).expect("valid");
    }
    count.iter().map(|&c| c as u64).sum()
}

fn kiddo_sweep(x: &[Vector3<f64>], r: f64) -> u64 {
    // Points plus their periodic images within r of a face.
    let mut pts: Vec<[f64; 3]> = Vec::with_capacity(x.len() * 13 / 10);
    pts.extend(x.iter().map(|p| [p.x, p.y, p.z]));
    for p in x {
        let shifts = |c: f64| -> &'static [f64] {
            if c < r {
                &[0.0, 1.0]
            } else if c > 1.0 - r {
                &[0.0, -1.0]
            } else {
                &[0.0]
            }
        };
        for &sx in shifts(p.x) {
            for &sy in shifts(p.y) {
                for &sz in shifts(p.z) {
                    if sx != 0.0 || sy != 0.0 || sz != 0.0 {
                        pts.push([p.x + sx, p.y + sy, p.z + sz]);
                    }
                }
            }
        }
    }
    let tree: ImmutableKdTree<f64, 3> = ImmutableKdTree::new_from_slice(&pts);
    x.par_iter()
        .map(|p| {
            tree.within_unsorted::<SquaredEuclidean>(&[p.x, p.y, p.z], r * r)
                .len() as u64
        })
        .sum()
}

fn bench_grid(c: &mut Criterion) {
    let simbox = SimBox::<3>::periodic([0.0; 3], [1.0; 3]).expect("valid box");
    let mut group = c.benchmark_group("neighbours_3d_58");
    group.sample_size(10);
    for n in [100_000usize, 1_000_000] {
        let (x, r) = particles(n);
        let radii = vec![r; n];
        // Both codes must find the same pairs (kiddo's ≤ is < here: no exact ties).
        let ours = grid_sweep(&simbox, &x, &radii, false);
        let theirs = kiddo_sweep(&x, r);
        assert_eq!(ours, theirs, "neighbour totals differ");
        let grid = NeighbourGrid::build(&simbox, &x, &radii, 0.0).expect("valid");
        eprintln!(
            "N = {n}: {:.1} neighbours per particle, grid memory {:.2} bytes/particle, levels {:?}",
            ours as f64 / n as f64,
            grid.bytes() as f64 / n as f64,
            grid.levels()
        );
        group.throughput(Throughput::Elements(n as u64));
        group.bench_with_input(BenchmarkId::new("hydrokit-gather", n), &n, |b, _| {
            b.iter(|| grid_sweep(&simbox, black_box(&x), &radii, false))
        });
        group.bench_with_input(BenchmarkId::new("hydrokit-symmetric", n), &n, |b, _| {
            b.iter(|| grid_sweep(&simbox, black_box(&x), &radii, true))
        });
        // As an SPH code keeps them: particle arrays in the grid's cell order
        // (reordered at an earlier rebuild, outside the timing).
        let sorted = grid.reorder(&x);
        group.bench_with_input(
            BenchmarkId::new("hydrokit-gather-cell-order", n),
            &n,
            |b, _| b.iter(|| grid_sweep(&simbox, black_box(&sorted), &radii, false)),
        );
        group.bench_with_input(
            BenchmarkId::new("hydrokit-symmetric-cell-order", n),
            &n,
            |b, _| b.iter(|| grid_sweep(&simbox, black_box(&sorted), &radii, true)),
        );
        group.bench_with_input(BenchmarkId::new("kiddo", n), &n, |b, _| {
            b.iter(|| kiddo_sweep(black_box(&x), r))
        });
    }
    group.finish();
}

criterion_group!(benches, bench_grid);
criterion_main!(benches);
