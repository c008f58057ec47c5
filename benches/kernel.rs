//! Kernel value + gradient evaluations per second, 3-D, for every kernel.
//!
//! Each iteration evaluates W and ∇W for a fixed set of pair separations with
//! q spread over the support (and 10% beyond it, as in a real neighbour
//! list), so the figure is the throughput of the kernel part of a pair loop.

use criterion::{criterion_group, criterion_main, Criterion, Throughput};
use hydrokit_kernel::{
    CubicSpline, Kernel, KernelKind, QuarticSpline, QuinticSpline, WendlandC2, WendlandC4,
    WendlandC6,
};
use nalgebra::Vector3;
use std::hint::black_box;

const PAIRS: usize = 4096;

/// Deterministic pair separations (a small LCG; no rand dependency).
fn separations(support: f64) -> Vec<(Vector3<f64>, f64)> {
    let mut state = 0x2545_f491_4f6c_dd1d_u64;
    let mut next = || {
        state = state
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        (state >> 11) as f64 / (1u64 << 53) as f64 * 2.0 - 1.0
    };
    (0..PAIRS)
        .map(|_| {
            let dir = Vector3::new(next(), next(), next()).normalize();
            let q = 1.1 * support * 0.5 * (next() + 1.0);
            let dx = dir * q;
            (dx, dx.norm())
        })
        .collect()
}

fn sweep<K: Kernel<3>>(k: K, pairs: &[(Vector3<f64>, f64)], h: f64) -> (f64, Vector3<f64>) {
    let mut w_sum = 0.0;
    let mut g_sum = Vector3::zeros();
    for (dx, r) in pairs {
        let (w, g) = k.w_and_grad(dx, *r, h);
        w_sum += w;
        g_sum += g;
    }
    (w_sum, g_sum)
}

fn bench_kernels(c: &mut Criterion) {
    let mut group = c.benchmark_group("kernel_w_grad_3d");
    group.throughput(Throughput::Elements(PAIRS as u64));
    macro_rules! kernel {
        ($name:literal, $k:expr) => {{
            let k = $k;
            let pairs = separations(<_ as Kernel<3>>::support_radius(&k, 1.0));
            group.bench_function($name, |b| {
                b.iter(|| sweep(black_box(k), black_box(&pairs), black_box(1.0)))
            });
        }};
    }
    kernel!("m4", CubicSpline);
    kernel!("m5", QuarticSpline);
    kernel!("m6", QuinticSpline);
    kernel!("wendland-c2", WendlandC2);
    kernel!("wendland-c4", WendlandC4);
    kernel!("wendland-c6", WendlandC6);
    // Baseline for the cost of run-time dispatch and checks: the checked
    // KernelKind::evaluate per pair instead of the monomorphised trait.
    let pairs = separations(2.0);
    group.bench_function("m4-checked-runtime", |b| {
        b.iter(|| {
            let mut sum = 0.0;
            for (dx, r) in black_box(&pairs) {
                let v =
                    KernelKind::M4
                        .evaluate(3, *r, 1.0)
                        .unwrap_or(hydrokit_kernel::KernelValue {
                            w: 0.0,
                            dw_dr: 0.0,
                            dw_dh: 0.0,
                        });
                sum += v.w + v.dw_dr * dx.x / r.max(f64::MIN_POSITIVE);
            }
            sum
        })
    });
    group.finish();
}

criterion_group!(benches, bench_kernels);
criterion_main!(benches);
