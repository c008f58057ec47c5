//! Block timesteps against one global step, on 10 000 independent
//! oscillators whose frequencies spread over 1..1000 with most elements
//! slow (quiescent), over two big steps. Both runs use the same driver
//! (`block_leapfrog`); the global one puts every element in the smallest
//! bin. A force costs `work` multiply-adds, to show where the scheduler's
//! per-sub-step overhead stops mattering.

use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion};
use hydrokit_time::{block_leapfrog, ActiveSeparable, BlockSteps};
use std::hint::black_box;

struct Oscillators {
    omega: Vec<f64>,
    global_dt: Option<f64>,
    work: usize,
}

impl ActiveSeparable for Oscillators {
    type Error = std::convert::Infallible;
    fn components(&self) -> usize {
        1
    }
    fn accelerations(
        &mut self,
        active: &[usize],
        q: &[f64],
        _v: &[f64],
        a: &mut [f64],
    ) -> Result<(), Self::Error> {
        for &i in active {
            // A force of adjustable cost (a short dependent chain).
            let mut x = q[i];
            for _ in 0..self.work {
                x = x.mul_add(1.0 - 1e-12, 1e-15);
            }
            a[i] = -self.omega[i] * self.omega[i] * black_box(x);
        }
        Ok(())
    }
    fn criteria(&self, _q: &[f64], _v: &[f64], _a: &[f64], dt: &mut [f64]) {
        for (d, &w) in dt.iter_mut().zip(&self.omega) {
            *d = self.global_dt.unwrap_or(0.02 / w);
        }
    }
}

fn run(sys: &mut Oscillators) -> u64 {
    let n = sys.omega.len();
    let (mut q, mut v, mut a) = (vec![1.0; n], vec![0.0; n], vec![0.0; n]);
    let mut sched = BlockSteps::new(n, 0.02, 20).expect("scheduler");
    let mut evals = 0;
    for _ in 0..2 {
        evals += block_leapfrog(sys, &mut sched, &mut q, &mut v, &mut a).expect("step");
    }
    evals
}

fn bench_block(c: &mut Criterion) {
    let n = 10_000;
    let omega: Vec<f64> = (0..n)
        .map(|i| 1000f64.powf((i as f64 / (n - 1) as f64).powi(3)))
        .collect();
    let dt_min = 0.02 / 1000.0;
    let mut group = c.benchmark_group("block_timesteps");
    group.sample_size(10);
    for work in [0usize, 100] {
        let mut block = Oscillators {
            omega: omega.clone(),
            global_dt: None,
            work,
        };
        let mut global = Oscillators {
            omega: omega.clone(),
            global_dt: Some(dt_min),
            work,
        };
        eprintln!(
            "work {work}: force evaluations block {} vs global {}",
            run(&mut block),
            run(&mut global)
        );
        group.bench_function(BenchmarkId::new("block", work), |b| {
            b.iter(|| run(&mut block))
        });
        group.bench_function(BenchmarkId::new("global", work), |b| {
            b.iter(|| run(&mut global))
        });
    }
    group.finish();
}

criterion_group!(benches, bench_block);
criterion_main!(benches);
