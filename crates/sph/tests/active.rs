//! The active-subset passes (block timesteps) against the full passes:
//! with every particle active they agree bit for bit; with a subset the
//! active particles agree with a full evaluation to round-off (a subset
//! sums each particle's pairs from its own side, the full pass each pair
//! once for both) and the others keep their values.

use hydrokit_grid::{GridCache, SimBox};
use hydrokit_kernel::CubicSpline;
use hydrokit_sph::*;
use nalgebra::Vector2;

/// A deterministic generator in [0, 1) (64-bit LCG, top 53 bits).
struct Lcg(u64);
impl Lcg {
    fn next(&mut self) -> f64 {
        self.0 = self
            .0
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        (self.0 >> 11) as f64 / (1u64 << 53) as f64
    }
}

/// A simple viscosity-like term that reads its neighbour's fields (c, ρ),
/// so a stale or fresh neighbour shows in the active particle's sum.
struct Visc;
impl PairTerm<2> for Visc {
    fn rates(&self, pair: &Pair<'_, 2>) -> PairRates<2> {
        let p = pair.particles;
        let (i, j) = (pair.i, pair.j);
        let w = pair.v_ij.dot(&pair.dx) / pair.r.max(1e-12);
        let c_ij = 0.5 * (p.c[i] + p.c[j]);
        let rho_ij = 0.5 * (p.rho[i] + p.rho[j]);
        let mut out = PairRates::zero();
        out.signal = p.c[i] + p.c[j] - 2.0 * w.min(0.0);
        if w < 0.0 {
            let pi_ij = -c_ij * w / rho_ij;
            let grad = 0.5 * (pair.grad_i + pair.grad_j);
            out.dvdt = -grad * (p.m[j] * pi_ij);
            out.dthermal_dt = 0.5 * p.m[j] * pi_ij * pair.v_ij.dot(&grad);
        }
        out
    }
}

/// A perturbed periodic 2-D lattice with random velocities and energies.
fn setup(n_side: usize) -> (Particles<2>, SimBox<2>) {
    let mut rng = Lcg(7);
    let dx = 1.0 / n_side as f64;
    let mut x = Vec::new();
    let mut v = Vec::new();
    let mut u = Vec::new();
    for a in 0..n_side {
        for b in 0..n_side {
            x.push(Vector2::new(
                (a as f64 + 0.5 + 0.2 * (rng.next() - 0.5)) * dx,
                (b as f64 + 0.5 + 0.2 * (rng.next() - 0.5)) * dx,
            ));
            v.push(Vector2::new(rng.next() - 0.5, rng.next() - 0.5));
            u.push(1.0 + rng.next());
        }
    }
    let n = x.len();
    let p = Particles::new(
        x,
        v,
        vec![dx * dx; n],
        vec![1.2 * dx; n],
        u,
        Formulation::Energy,
    )
    .unwrap();
    (p, SimBox::periodic([0.0, 0.0], [1.0, 1.0]).unwrap())
}

fn config() -> DensityConfig {
    DensityConfig::for_kernel::<_, 2>(&CubicSpline)
}

fn eos() -> Eos {
    Eos::adiabatic(5.0 / 3.0).unwrap()
}

fn full(p: &mut Particles<2>, b: &SimBox<2>, cache: &mut GridCache<2>) {
    compute_density_cached(&CubicSpline, b, p, &config(), cache).unwrap();
    compute_forces_cached(&CubicSpline, b, &eos(), p, &Visc, cache).unwrap();
}

fn active_pass(p: &mut Particles<2>, b: &SimBox<2>, cache: &mut GridCache<2>, active: &[usize]) {
    compute_density_active(&CubicSpline, b, p, &config(), cache, active).unwrap();
    compute_forces_active(&CubicSpline, b, &eos(), p, &Visc, cache, active).unwrap();
}

/// Every field the passes write, of particle i, as bits.
fn outputs(p: &Particles<2>, i: usize) -> Vec<u64> {
    let mut out = vec![
        p.h[i].to_bits(),
        p.rho[i].to_bits(),
        p.f[i].to_bits(),
        p.div_v[i].to_bits(),
        p.curl_v[i].to_bits(),
        p.dthermal_dt[i].to_bits(),
        p.v_sig[i].to_bits(),
    ];
    out.extend(p.dvdt[i].iter().map(|a| a.to_bits()));
    out
}

#[test]
fn all_active_equals_the_full_passes_bit_for_bit() {
    let (p0, b) = setup(24);
    let mut a = p0.clone();
    let mut c = p0.clone();
    // Skin 0: both build the same grid from the same arrays.
    full(&mut a, &b, &mut GridCache::new(0.0).unwrap());
    let all: Vec<usize> = (0..p0.len()).collect();
    active_pass(&mut c, &b, &mut GridCache::new(0.0).unwrap(), &all);
    assert_eq!(a, c);
    // A cache with a skin, reused across calls, as the pipeline does.
    let mut cache_a = GridCache::new(0.05).unwrap();
    let mut cache_c = GridCache::new(0.05).unwrap();
    let (mut a, mut c) = (p0.clone(), p0);
    for _ in 0..2 {
        full(&mut a, &b, &mut cache_a);
        active_pass(&mut c, &b, &mut cache_c, &all);
        assert_eq!(a, c);
    }
}

#[test]
fn a_subset_matches_the_full_pass_and_leaves_the_rest_alone() {
    let (mut s, b) = setup(24);
    // Converge h and fill every field, then change velocities and
    // energies (not positions, so h stays converged for everyone). Twice:
    // the second pass searches with the converged h, as every later one
    // does, so later sums visit neighbours in the same order.
    for _ in 0..2 {
        full(&mut s, &b, &mut GridCache::new(0.0).unwrap());
    }
    let mut rng = Lcg(99);
    for i in 0..s.len() {
        s.v[i] += Vector2::new(rng.next() - 0.5, rng.next() - 0.5);
        s.thermal[i] *= 1.0 + 0.5 * rng.next();
    }
    let mut want = s.clone();
    full(&mut want, &b, &mut GridCache::new(0.0).unwrap());
    let active: Vec<usize> = (0..s.len()).filter(|i| i % 7 == 3 || i % 11 == 0).collect();
    let mut got = s.clone();
    active_pass(&mut got, &b, &mut GridCache::new(0.0).unwrap(), &active);
    let mut changed = 0;
    let fields = |p: &Particles<2>, i: usize| {
        vec![
            p.h[i],
            p.rho[i],
            p.f[i],
            p.div_v[i],
            p.curl_v[i],
            p.dthermal_dt[i],
            p.v_sig[i],
            p.dvdt[i][0],
            p.dvdt[i][1],
        ]
    };
    // Each field's scale: its largest magnitude in the full pass.
    let scale: Vec<f64> = (0..9)
        .map(|f| {
            (0..s.len())
                .map(|i| fields(&want, i)[f].abs())
                .fold(0.0, f64::max)
        })
        .collect();
    for i in 0..s.len() {
        if active.contains(&i) {
            let (g, w) = (fields(&got, i), fields(&want, i));
            for f in 0..9 {
                assert!(
                    (g[f] - w[f]).abs() <= 1e-12 * scale[f],
                    "active particle {i}, field {f}: {} vs {}",
                    g[f],
                    w[f]
                );
            }
        } else {
            assert_eq!(outputs(&got, i), outputs(&s, i), "inactive particle {i}");
            if outputs(&want, i) != outputs(&s, i) {
                changed += 1;
            }
        }
    }
    // The inactive particles' values would have changed in a full pass:
    // the comparison above can tell "untouched" from "updated".
    assert!(changed > s.len() / 2, "{changed}");
    // P and c are evaluated for everyone (from ρ that agrees to round-off).
    for i in 0..s.len() {
        assert!(
            (got.p[i] - want.p[i]).abs() <= 1e-12 * want.p[i],
            "P of {i}"
        );
        assert!(
            (got.c[i] - want.c[i]).abs() <= 1e-12 * want.c[i],
            "c of {i}"
        );
    }
}

#[test]
fn an_index_out_of_range_is_named() {
    let (mut p, b) = setup(8);
    let n = p.len();
    let before = p.clone();
    let e = compute_density_active(
        &CubicSpline,
        &b,
        &mut p,
        &config(),
        &mut GridCache::new(0.0).unwrap(),
        &[0, 5, n],
    )
    .unwrap_err();
    assert_eq!(
        e,
        SphError::ActiveIndex {
            position: 2,
            index: n,
            particles: n
        }
    );
    assert!(e.to_string().contains("active[2] = 64"), "{e}");
    let e = compute_forces_active(
        &CubicSpline,
        &b,
        &eos(),
        &mut p,
        &(),
        &mut GridCache::new(0.0).unwrap(),
        &[usize::MAX],
    )
    .unwrap_err();
    assert!(
        matches!(e, SphError::ActiveIndex { position: 0, .. }),
        "{e}"
    );
    assert_eq!(p, before);
}
