//! The work of a query, counted in distance evaluations, and the Verlet-skin
//! bookkeeping.

use hydrokit_grid::{max_displacement, NeighbourGrid, SimBox, Skin};
use nalgebra::{SVector, Vector2};

fn lcg(seed: u64) -> impl FnMut() -> f64 {
    let mut s = seed;
    move || {
        s = s
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        (s >> 11) as f64 / (1u64 << 53) as f64
    }
}

/// ~N particles in [0, X] × [0, 1] (open box) whose smoothing length grows
/// as h(x) = h0 e^(a x/2) by `ratio` across the box, with number density
/// n = η²/h² as in SPH (η = 1.2): a density contrast of ratio² in 2-D.
/// Search radius 2h (M4). Returns positions and radii.
fn stratified(ratio: f64, n: usize) -> (Vec<Vector2<f64>>, Vec<f64>) {
    let x_len = 1.84;
    let eta2 = 1.44;
    let a = 2.0 * ratio.ln() / x_len;
    // ∫ n dx dy = η² (1 − e^(−aX)) / (h0² a) for a unit-height strip.
    let integral = if a > 0.0 {
        (1.0 - (-a * x_len).exp()) / a
    } else {
        x_len
    };
    let h0 = (eta2 * integral / n as f64).sqrt();
    let mut u = lcg(42);
    let mut x = Vec::with_capacity(n);
    let mut r = Vec::with_capacity(n);
    for _ in 0..n {
        // Inverse CDF of the density e^(−a x) on [0, X].
        let v = u();
        let xi = if a > 0.0 {
            -(1.0 - v * (1.0 - (-a * x_len).exp())).ln() / a
        } else {
            v * x_len
        };
        x.push(Vector2::new(xi, u()));
        r.push(2.0 * h0 * (0.5 * a * xi).exp());
    }
    (x, r)
}

/// (distance evaluations, neighbours found) over every particle.
fn work(grid: &NeighbourGrid<2>, x: &[Vector2<f64>], r: &[f64], symmetric: bool) -> (u64, u64) {
    let mut found = vec![0u64; x.len()];
    let evals = if symmetric {
        grid.par_symmetric(x, r, &mut found, |_, c, _, _, _| *c += 1)
    } else {
        grid.par_gather(x, r, &mut found, |_, c, _, _, _| *c += 1)
    }
    .unwrap();
    (evals, found.iter().sum())
}

#[test]
fn variable_h_work_stays_proportional() {
    // Work per neighbour found must not grow with the spread of h: with h
    // varying 100x (density 10^4x) a gather stays within 1.25x of the
    // uniform case. A symmetric query also scans whole dense-level cells
    // that hold a particle reaching farther than i (the largest reach is
    // stored per dense cell, not below), which costs up to 2x.
    let simbox = SimBox::<2>::open();
    let mut per_ngb = Vec::new();
    for ratio in [1.0, 10.0, 100.0] {
        let (x, r) = stratified(ratio, 20_000);
        let grid = NeighbourGrid::build(&simbox, &x, &r, 0.0).unwrap();
        let (eg, ng) = work(&grid, &x, &r, false);
        let (es, ns) = work(&grid, &x, &r, true);
        let mean_ngb = ng as f64 / x.len() as f64;
        println!(
            "h ratio {ratio:>5}: {mean_ngb:.1} neighbours, gather {:.2} evals/neighbour, symmetric {:.2}, levels {:?}",
            eg as f64 / ng as f64,
            es as f64 / ns as f64,
            grid.levels()
        );
        // SPH-like neighbour numbers: π (2η)² ≈ 18 in the interior.
        assert!((12.0..20.0).contains(&mean_ngb), "{mean_ngb}");
        per_ngb.push((eg as f64 / ng as f64, es as f64 / ns as f64));
    }
    let (g1, s1) = per_ngb[0];
    for &(g, s) in &per_ngb[1..] {
        assert!(
            g <= 1.25 * g1,
            "gather work per neighbour {g:.2} vs uniform {g1:.2}"
        );
        assert!(
            s <= 2.0 * s1,
            "symmetric work per neighbour {s:.2} vs uniform {s1:.2}"
        );
    }
    // Candidates are bounded by the stencil area: cells at the query level
    // are at least R and less than 2R wide on the shorter axis (1.84x that
    // on x, whose extent is 1.84), so at most (2R + w_x)(2R + w_y) of area
    // is scanned against the πR² of the disc.
    let bound = (2.0 + 2.0 * 1.84) * (2.0 + 2.0) / std::f64::consts::PI;
    assert!(g1 < bound, "{g1} vs {bound}");
}

#[test]
fn results_do_not_depend_on_the_thread_count() {
    let (x, r) = stratified(10.0, 5000);
    let grid = NeighbourGrid::build(&SimBox::<2>::open(), &x, &r, 0.01).unwrap();
    let density = |threads: usize| {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap();
        pool.install(|| {
            let mut rho = vec![0.0f64; x.len()];
            let evals = grid
                .par_gather(&x, &r, &mut rho, |i, acc, _, _, d| {
                    *acc += (1.0 - d / r[i]).powi(3)
                })
                .unwrap();
            (rho, evals)
        })
    };
    let (a, ea) = density(1);
    let (b, eb) = density(2);
    assert_eq!(ea, eb);
    assert!(a.iter().zip(&b).all(|(p, q)| p.to_bits() == q.to_bits()));
    // Rebuilding with the same input gives the same order.
    let again = NeighbourGrid::build(&SimBox::<2>::open(), &x, &r, 0.01).unwrap();
    assert_eq!(grid.order(), again.order());
}

#[test]
fn memory_beyond_positions_is_small() {
    let (x, r) = stratified(1.0, 50_000);
    let grid = NeighbourGrid::build(&SimBox::<2>::open(), &x, &r, 0.0).unwrap();
    let per = grid.bytes() as f64 / x.len() as f64;
    assert!(per <= 16.0, "{per} bytes per particle");
    let (x, r) = stratified(100.0, 50_000);
    let grid = NeighbourGrid::build(&SimBox::<2>::open(), &x, &r, 0.0).unwrap();
    let per = grid.bytes() as f64 / x.len() as f64;
    assert!(per <= 16.0, "{per} bytes per particle with varying h");
}

#[test]
fn reordering_gives_the_same_neighbours() {
    let (x, r) = stratified(10.0, 3000);
    let simbox = SimBox::<2>::open();
    let grid = NeighbourGrid::build(&simbox, &x, &r, 0.0).unwrap();
    let xs = grid.reorder(&x);
    let rs = grid.reorder(&r);
    let sorted = NeighbourGrid::build(&simbox, &xs, &rs, 0.0).unwrap();
    let count = |g: &NeighbourGrid<2>, x: &[Vector2<f64>], r: &[f64]| {
        let mut c = vec![0usize; x.len()];
        g.par_symmetric(x, r, &mut c, |_, c, _, _, _| *c += 1)
            .unwrap();
        c
    };
    let before = count(&grid, &x, &r);
    let after = count(&sorted, &xs, &rs);
    for (k, &i) in grid.order().iter().enumerate() {
        assert_eq!(after[k], before[i as usize]);
    }
    // After reordering the cell order is the identity.
    assert!(sorted
        .order()
        .iter()
        .enumerate()
        .all(|(k, &i)| k == i as usize));
}

#[test]
fn skin_says_when_to_rebuild() {
    let mut skin = Skin::new(0.1).unwrap();
    assert!(!skin.needs_rebuild());
    skin.record(0.03, 0.0);
    skin.record(0.03, 0.01);
    assert!(!skin.needs_rebuild());
    assert!((skin.remaining() - 0.03).abs() < 1e-15);
    skin.record(0.04, 0.0);
    assert!(skin.needs_rebuild());
    skin.reset();
    assert!(!skin.needs_rebuild());
    skin.record(f64::NAN, 0.0);
    assert!(skin.needs_rebuild());
    assert!(Skin::new(-1.0).is_err());
    assert!(Skin::new(f64::NAN).is_err());

    let simbox = SimBox::<1>::periodic([0.0], [1.0]).unwrap();
    let old = [SVector::<f64, 1>::new(0.99), SVector::<f64, 1>::new(0.5)];
    let new = [SVector::<f64, 1>::new(0.01), SVector::<f64, 1>::new(0.51)];
    let d = max_displacement(&simbox, &old, &new).unwrap();
    assert!((d - 0.02).abs() < 1e-12, "{d}");
}
