//! The performance levers of the SPH hot loops (issue 11), each measured
//! against a copy of the loop it changes, in the same run: 3-D periodic
//! glass, M4 with η = 1.2 (~58 neighbours), one thread unless named.
//!
//! * `order-*`: the library's density and force passes on the same
//!   particles in random order (N = 1.25·10⁵ only), as tiled (random inside
//!   each tile), and in the grid's cell (Morton) order; and a jittered
//!   lattice in row-major order (x fastest, as the pipeline's initial
//!   conditions come).
//! * `density/*`: prototypes of the density + h pass, `ref` being a copy of
//!   the library's loop before issue 11 (search margin 1.3):
//!   structure-of-arrays candidate buffers (`soa`), a tighter search margin
//!   (`margin1.2` ... `margin1.0`, the search radius in units of the
//!   support at the starting h; the library now uses 1.05), trimming the
//!   candidate list once h is known better (`trim`), from converged h and
//!   from h perturbed by ±5% (`-perturbed`, several Newton iterations).
//! * `forces/*`: prototypes of the force loop, `ref` a copy of the
//!   library's: a_j = f_j P_j/ρ_j² computed once per particle instead of
//!   per pair (`a_once`), the neighbour's fields packed in one array of
//!   structs (`packed`, one bounds check and one cache line per pair),
//!   and the density pass's candidate lists reused for the force pass
//!   instead of a second grid query (`density+forces/reuse`, timed with
//!   its density pass against `density+forces/ref`).
//!
//! Measured (2-core machine shared with other work, ratios to `ref` in the
//! same run), converged / perturbed h: margin 1.05 1.86x / 2.05x, 1.1
//! 1.66x / 1.69x, 1.2 1.57x / 1.48x, 1.0 2.04x / 1.46x; `soa` 0.98x /
//! 1.05x, `trim` (a no-op from converged h, so a gauge of the noise)
//! 1.10x / 1.01x; `a_once` 0.97x, `packed` 0.90x, `reuse` 1.00x (and 4
//! bytes per candidate per particle). Only the margin was kept.
//!
//! Throughput is neighbour interactions (pairs inside the support) per
//! second; compare each prototype with its `ref` from the same run.

mod common;

use common::{cell_order, converged, glass, permuted, tile, uniform, unit_box, K};
use criterion::{criterion_group, criterion_main, BatchSize, BenchmarkId, Criterion, Throughput};
use hydrokit_grid::{NeighbourGrid, SimBox};
use hydrokit_kernel::Kernel;
use hydrokit_sph::*;
use nalgebra::Vector3;
use rayon::prelude::*;
use std::hint::black_box;

type V3 = Vector3<f64>;
const SUPPORT: f64 = <common::Kernel3 as Kernel<3>>::SUPPORT;
/// Largest search radius in the unit periodic cube (no skin).
const CAP: f64 = 0.5 * (1.0 - 1e-9);
const ETA: f64 = 1.2;
const TOL: f64 = 1e-4;

#[derive(Clone, Copy)]
struct Candidate {
    j: usize,
    dx: V3,
    r: f64,
}

#[derive(Default)]
struct Scratch {
    c: Vec<Candidate>,
    r: Vec<f64>,
    m: Vec<f64>,
}

/// (h, ρ, f, ∇·v, |∇×v|, iterations) of one particle.
type Solved = (f64, f64, f64, f64, f64, usize);

/// Which density prototype.
#[derive(Clone, Copy)]
struct DensityLever {
    margin: f64,
    soa: bool,
    trim: bool,
}

const REF: DensityLever = DensityLever {
    margin: 1.3,
    soa: false,
    trim: false,
};

fn solve_one(
    grid: &NeighbourGrid<3>,
    p: &Particles<3>,
    lever: DensityLever,
    i: usize,
    s: &mut Scratch,
) -> Solved {
    let m_i = p.m[i];
    let eta_d = ETA.powi(3);
    let mut radius = (SUPPORT * p.h[i] * lever.margin).min(CAP);
    let gather = |s: &mut Scratch, radius: f64| {
        s.c.clear();
        s.r.clear();
        s.m.clear();
        grid.gather_point(&p.x, &p.x[i], radius, |j, dx, r| {
            s.c.push(Candidate { j, dx: *dx, r });
            if lever.soa {
                s.r.push(r);
                s.m.push(p.m[j]);
            }
        })
        .expect("gather");
    };
    gather(s, radius);
    let (mut lo, mut hi) = (0.0_f64, f64::INFINITY);
    let mut h = p.h[i];
    for iteration in 1..=50 {
        if SUPPORT * h > radius {
            radius = (SUPPORT * h * lever.margin).min(CAP);
            gather(s, radius);
        }
        let (mut rho, mut drho_dh) = (0.0, 0.0);
        if lever.soa {
            for (&r, &m) in s.r.iter().zip(&s.m) {
                let v = Kernel::<3>::eval(&K, r, h);
                rho += m * v.w;
                drho_dh += m * v.dw_dh;
            }
        } else {
            for c in &s.c {
                let v = Kernel::<3>::eval(&K, c.r, h);
                rho += p.m[c.j] * v.w;
                drho_dh += p.m[c.j] * v.dw_dh;
            }
        }
        let h_rho = ETA * (m_i / rho).powf(1.0 / 3.0);
        if (h - h_rho).abs() / h < TOL {
            return finish(p, i, h, rho, drho_dh, iteration, &s.c);
        }
        let target = m_i * eta_d / h.powi(3);
        let f_h = rho - target;
        let df = drho_dh + 3.0 * target / h;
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
        h = next.min(CAP / SUPPORT);
        if lever.trim {
            // Keep only the candidates a slightly larger h could need.
            let keep = (SUPPORT * h * 1.05).min(CAP);
            if keep < radius {
                radius = keep;
                s.c.retain(|c| c.r < keep);
                if lever.soa {
                    let mut k = 0;
                    for t in 0..s.r.len() {
                        if s.r[t] < keep {
                            s.r[k] = s.r[t];
                            s.m[k] = s.m[t];
                            k += 1;
                        }
                    }
                    s.r.truncate(k);
                    s.m.truncate(k);
                }
            }
        }
    }
    panic!("particle {i} did not converge");
}

fn finish(
    p: &Particles<3>,
    i: usize,
    h: f64,
    rho: f64,
    drho_dh: f64,
    iterations: usize,
    c: &[Candidate],
) -> Solved {
    let omega = 1.0 + h / (3.0 * rho) * drho_dh;
    let mut div = 0.0;
    let mut curl = [0.0; 3];
    for c in c {
        if c.r >= SUPPORT * h {
            continue;
        }
        let grad = K.grad_w(&c.dx, c.r, h);
        let v_ij = p.v[i] - p.v[c.j];
        let m_j = p.m[c.j];
        div -= m_j * v_ij.dot(&grad);
        curl[0] += m_j * (v_ij[1] * grad[2] - v_ij[2] * grad[1]);
        curl[1] += m_j * (v_ij[2] * grad[0] - v_ij[0] * grad[2]);
        curl[2] += m_j * (v_ij[0] * grad[1] - v_ij[1] * grad[0]);
    }
    let norm = 1.0 / (omega * rho);
    let curl_mag = (curl[0] * curl[0] + curl[1] * curl[1] + curl[2] * curl[2]).sqrt();
    (h, rho, 1.0 / omega, div * norm, curl_mag * norm, iterations)
}

/// The density prototype over every particle; with `lists`, also each
/// particle's final candidate indices (for `reuse`). Returns iterations.
fn density(
    b: &SimBox<3>,
    p: &mut Particles<3>,
    lever: DensityLever,
    lists: Option<&mut Vec<Vec<u32>>>,
) -> usize {
    let search: Vec<f64> =
        p.h.iter()
            .map(|&h| (SUPPORT * h * lever.margin).min(CAP))
            .collect();
    let grid = NeighbourGrid::build(b, &p.x, &search, 0.0).expect("grid");
    let q = &*p;
    let keep = lists.is_some();
    let out: Vec<(Solved, Vec<u32>)> = (0..q.len())
        .into_par_iter()
        .with_min_len(64)
        .map_init(Scratch::default, |s, i| {
            let solved = solve_one(&grid, q, lever, i, s);
            let list = if keep {
                s.c.iter().map(|c| c.j as u32).collect()
            } else {
                Vec::new()
            };
            (solved, list)
        })
        .collect();
    let mut iterations = 0;
    let mut all = Vec::with_capacity(if keep { out.len() } else { 0 });
    for (i, (s, list)) in out.into_iter().enumerate() {
        (p.h[i], p.rho[i], p.f[i], p.div_v[i], p.curl_v[i]) = (s.0, s.1, s.2, s.3, s.4);
        iterations += s.5;
        if keep {
            all.push(list);
        }
    }
    if let Some(lists) = lists {
        *lists = all;
    }
    iterations
}

/// Which force prototype (a const parameter, so each is its own loop).
mod lever {
    pub const REF: u8 = 0;
    pub const A_ONCE: u8 = 1;
    pub const PACKED: u8 = 2;
}

#[derive(Clone, Copy)]
struct Hot {
    v: V3,
    h: f64,
    a: f64,
    m: f64,
}

fn eos_pass(eos: &Eos, p: &mut Particles<3>) {
    for i in 0..p.len() {
        p.p[i] = eos.pressure(p.formulation, p.rho[i], p.thermal[i]);
        p.c[i] = eos.sound_speed(p.rho[i], p.p[i]);
    }
}

/// The energy-formulation force loop with no extra term; `lists` replaces
/// the grid's symmetric query by the density pass's candidates.
fn forces<const L: u8>(
    b: &SimBox<3>,
    eos: &Eos,
    p: &mut Particles<3>,
    lists: Option<&[Vec<u32>]>,
) -> u64 {
    eos_pass(eos, p);
    let radii: Vec<f64> = p.h.iter().map(|&h| SUPPORT * h).collect();
    let a: Vec<f64> = if L == lever::REF {
        Vec::new()
    } else {
        (0..p.len())
            .map(|i| p.f[i] * p.p[i] / (p.rho[i] * p.rho[i]))
            .collect()
    };
    let hot: Vec<Hot> = if L == lever::PACKED {
        (0..p.len())
            .map(|i| Hot {
                v: p.v[i],
                h: p.h[i],
                a: a[i],
                m: p.m[i],
            })
            .collect()
    } else {
        Vec::new()
    };
    let grid = if lists.is_none() {
        Some(NeighbourGrid::build(b, &p.x, &radii, 0.0).expect("grid"))
    } else {
        None
    };
    let q = &*p;
    let out: Vec<(V3, f64, u64)> = (0..q.len())
        .into_par_iter()
        .with_min_len(64)
        .map(|i| {
            let a_i = q.f[i] * q.p[i] / (q.rho[i] * q.rho[i]);
            let h_i = q.h[i];
            let (mut acc, mut work, mut count) = (V3::zeros(), 0.0, 0u64);
            let mut pair = |j: usize, dx: &V3, r: f64| {
                if j == i {
                    return;
                }
                count += 1;
                let grad_i = K.grad_w(dx, r, h_i);
                let (h_j, a_j, m_j, v_j) = match L {
                    lever::REF => (
                        q.h[j],
                        q.f[j] * q.p[j] / (q.rho[j] * q.rho[j]),
                        q.m[j],
                        q.v[j],
                    ),
                    lever::A_ONCE => (q.h[j], a[j], q.m[j], q.v[j]),
                    _ => {
                        let t = &hot[j];
                        (t.h, t.a, t.m, t.v)
                    }
                };
                let grad_j = K.grad_w(dx, r, h_j);
                acc -= (grad_i * a_i + grad_j * a_j) * m_j;
                work += m_j * (q.v[i] - v_j).dot(&grad_i);
            };
            match (lists, &grid) {
                (Some(lists), _) => {
                    for &j in &lists[i] {
                        let j = j as usize;
                        let dx = b.separation(&q.x[i], &q.x[j]);
                        let r2 = dx.norm_squared();
                        let lim = radii[i].max(radii[j]);
                        if r2 < lim * lim {
                            pair(j, &dx, r2.sqrt());
                        }
                    }
                }
                (None, Some(grid)) => {
                    grid.symmetric_one(&q.x, &radii, i, pair).expect("query");
                }
                (None, None) => unreachable!(),
            }
            (acc, a_i * work, count)
        })
        .collect();
    let mut total = 0;
    for (i, (acc, du, count)) in out.into_iter().enumerate() {
        p.dvdt[i] = acc;
        p.dthermal_dt[i] = du;
        total += count;
    }
    total
}

fn pool(threads: usize) -> rayon::ThreadPool {
    rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .expect("pool")
}

fn bench_levers(c: &mut Criterion) {
    let b = unit_box();
    let eos = Eos::adiabatic(5.0 / 3.0).expect("eos");
    let base = glass(15_625);
    let one = pool(1);
    let two = pool(2);
    let mut group = c.benchmark_group("sph_levers");
    group.sample_size(10);

    // Particle order, on the library's passes.
    for copies in [2, 4] {
        let tiled = converged(tile(&base, copies));
        let n = tiled.len();
        let mut next = uniform(7);
        let mut shuffle: Vec<usize> = (0..n).collect();
        for k in (1..n).rev() {
            shuffle.swap(k, (next() * (k + 1) as f64) as usize % (k + 1));
        }
        let random = permuted(&tiled, &shuffle);
        let cells = permuted(&tiled, &cell_order(&tiled));
        // A jittered lattice in its generator's order (x fastest), as the
        // pipeline's initial conditions come.
        let side = (n as f64).cbrt().round() as usize;
        let mut jitter = uniform(5);
        let rows = converged(
            common::lattice(side)
                .into_iter()
                .map(|x| {
                    let j = Vector3::new(jitter(), jitter(), jitter()) - Vector3::repeat(0.5);
                    let mut y = x + j * (0.2 / side as f64);
                    b.wrap(&mut y);
                    y
                })
                .collect(),
        );
        let ngb = 57.0; // measured mean inside the support, for the throughput
        group.throughput(Throughput::Elements((n as f64 * ngb) as u64));
        let mut orders = vec![("tiled", &tiled), ("cell", &cells), ("rowmajor", &rows)];
        if copies == 2 {
            // Random order at 10⁶ takes half a minute a pass: 1.25·10⁵ shows it.
            orders.insert(0, ("random", &random));
        }
        for (label, p) in orders {
            let id = format!("{label}-{n}");
            group.bench_function(BenchmarkId::new("order-density", &id), |bch| {
                bch.iter_batched(
                    || p.clone(),
                    |mut q| {
                        one.install(|| {
                            compute_density(&K, &b, black_box(&mut q), &common::config())
                                .expect("density")
                        })
                    },
                    BatchSize::LargeInput,
                )
            });
            group.bench_function(BenchmarkId::new("order-forces", &id), |bch| {
                bch.iter_batched(
                    || p.clone(),
                    |mut q| {
                        one.install(|| {
                            compute_forces(&K, &b, &eos, black_box(&mut q), &()).expect("forces")
                        })
                    },
                    BatchSize::LargeInput,
                )
            });
        }
    }

    // Loop prototypes on the 125k glass in cell order.
    let p = {
        let t = converged(tile(&base, 2));
        let mut q = permuted(&t, &cell_order(&t));
        compute_density(&K, &b, &mut q, &common::config()).expect("density");
        eos_pass(&eos, &mut q);
        q
    };
    let n = p.len();
    let mut perturbed = p.clone();
    let mut next = uniform(11);
    for h in &mut perturbed.h {
        *h *= 1.0 + 0.1 * (next() - 0.5);
    }
    group.throughput(Throughput::Elements((n as f64 * 57.0) as u64));
    let levers = [
        ("ref", REF),
        ("soa", DensityLever { soa: true, ..REF }),
        ("trim", DensityLever { trim: true, ..REF }),
        ("margin1.2", DensityLever { margin: 1.2, ..REF }),
        ("margin1.1", DensityLever { margin: 1.1, ..REF }),
        (
            "margin1.05",
            DensityLever {
                margin: 1.05,
                ..REF
            },
        ),
        ("margin1.0", DensityLever { margin: 1.0, ..REF }),
    ];
    for (start, p0) in [("converged", &p), ("perturbed", &perturbed)] {
        let mut q = p0.clone();
        let it = density(&b, &mut q, REF, None);
        eprintln!(
            "density from {start} h: {:.2} iterations per particle",
            it as f64 / n as f64
        );
        for (label, lever) in levers {
            let id = format!("{label}-{start}");
            group.bench_function(BenchmarkId::new("density", &id), |bch| {
                bch.iter_batched(
                    || p0.clone(),
                    |mut q| one.install(|| density(&b, black_box(&mut q), lever, None)),
                    BatchSize::LargeInput,
                )
            });
        }
    }
    type ForceFn = fn(&SimBox<3>, &Eos, &mut Particles<3>, Option<&[Vec<u32>]>) -> u64;
    let protos: [(&str, ForceFn); 3] = [
        ("ref", forces::<{ lever::REF }>),
        ("a_once", forces::<{ lever::A_ONCE }>),
        ("packed", forces::<{ lever::PACKED }>),
    ];
    for (label, force) in protos {
        for (threads, pool) in [(1, &one), (2, &two)] {
            let id = format!("{label}-{threads}t");
            group.bench_function(BenchmarkId::new("forces", &id), |bch| {
                bch.iter_batched(
                    || p.clone(),
                    |mut q| pool.install(|| force(&b, &eos, black_box(&mut q), None)),
                    BatchSize::LargeInput,
                )
            });
        }
    }
    {
        // The reused lists must find exactly the grid's pairs.
        let (mut q, mut lists) = (p.clone(), Vec::new());
        density(&b, &mut q, REF, Some(&mut lists));
        let grid = forces::<{ lever::A_ONCE }>(&b, &eos, &mut q.clone(), None);
        let reused = forces::<{ lever::A_ONCE }>(&b, &eos, &mut q, Some(&lists));
        eprintln!("pairs: grid {grid}, reused lists {reused}");
    }
    // Pair reuse: density + forces with a second grid query, against
    // density keeping its candidate lists + forces over them.
    group.bench_function(BenchmarkId::new("density+forces", "ref"), |bch| {
        bch.iter_batched(
            || p.clone(),
            |mut q| {
                one.install(|| {
                    density(&b, &mut q, REF, None);
                    forces::<{ lever::A_ONCE }>(&b, &eos, black_box(&mut q), None)
                })
            },
            BatchSize::LargeInput,
        )
    });
    group.bench_function(BenchmarkId::new("density+forces", "reuse"), |bch| {
        bch.iter_batched(
            || p.clone(),
            |mut q| {
                one.install(|| {
                    let mut lists = Vec::new();
                    density(&b, &mut q, REF, Some(&mut lists));
                    forces::<{ lever::A_ONCE }>(&b, &eos, black_box(&mut q), Some(&lists))
                })
            },
            BatchSize::LargeInput,
        )
    });
    group.finish();
}

criterion_group!(benches, bench_levers);
criterion_main!(benches);
