//! The grid's answers against O(N²) brute force, in 1, 2 and 3 D, for
//! random, clustered, lattice (points exactly on cell faces), periodic-wrap
//! and degenerate configurations.

use hydrokit_grid::{Axis, GridError, NeighbourGrid, SimBox, PAIR_CHUNK};
use nalgebra::SVector;
use proptest::prelude::*;

type Found = Vec<(usize, Vec<f64>, f64)>;

fn brute<const D: usize>(
    simbox: &SimBox<D>,
    x: &[SVector<f64, D>],
    r: &[f64],
    i: usize,
    symmetric: bool,
) -> Found {
    let mut out = Vec::new();
    for j in 0..x.len() {
        let dx = simbox.separation(&x[i], &x[j]);
        let d = dx.norm();
        let reach = if symmetric { r[i].max(r[j]) } else { r[i] };
        if d * d < reach * reach {
            out.push((j, dx.iter().copied().collect(), d));
        }
    }
    out
}

/// [`check_set`] on the particles as given and renumbered into the grid's
/// cell order (where scans read positions as contiguous runs).
fn check<const D: usize>(simbox: &SimBox<D>, x: &[SVector<f64, D>], r: &[f64], skin: f64) {
    check_set(simbox, x, r, skin);
    let grid = NeighbourGrid::build(simbox, x, r, skin).expect("valid input");
    let (xs, rs) = (grid.reorder(x), grid.reorder(r));
    let sorted = NeighbourGrid::build(simbox, &xs, &rs, skin).expect("valid input");
    assert!(sorted
        .order()
        .iter()
        .enumerate()
        .all(|(k, &i)| k == i as usize));
    check_set(simbox, &xs, &rs, skin);
}

/// The pair-once machinery of `grid` queried at `x`, `r` (positions and
/// radii within the skin of the build): [`Pruned::symmetric_after`] visits
/// every symmetric pair once, from the side first in cell order, in the
/// order of the full query; the sweep's blocks cover every rank once, and
/// no two blocks of a phase touch the same particle (as i or as j).
fn check_sweep<const D: usize>(
    simbox: &SimBox<D>,
    grid: &NeighbourGrid<D>,
    x: &[SVector<f64, D>],
    r: &[f64],
) {
    let n = x.len();
    let view = grid.pruned(x, r).unwrap();
    let order = grid.order();
    let mut rank = vec![0; n];
    for (k, &i) in order.iter().enumerate() {
        rank[i as usize] = k;
    }
    let neighbours: Vec<Vec<usize>> = (0..n)
        .map(|i| {
            brute(simbox, x, r, i, true)
                .iter()
                .map(|g| g.0)
                .filter(|&j| j != i)
                .collect()
        })
        .collect();
    let mut pairs = 0;
    for (k, &i) in order.iter().enumerate() {
        let (mut after, mut full) = (Vec::new(), Vec::new());
        view.symmetric_after(k, |j, dx, d| after.push((j, *dx, d)))
            .unwrap();
        view.symmetric_one(i as usize, |j, dx, d| {
            if rank[j] > k {
                full.push((j, *dx, d))
            }
        })
        .unwrap();
        assert_eq!(after, full, "rank {k}");
        pairs += after.len();
    }
    let want: usize = (0..n)
        .map(|i| neighbours[i].iter().filter(|&&j| rank[j] > rank[i]).count())
        .sum();
    assert_eq!(pairs, want);
    let sweep = view.pair_sweep();
    let mut covered = vec![false; n];
    for phase in 0..sweep.phases() {
        let mut touched = vec![usize::MAX; n];
        for b in sweep.blocks(phase) {
            let mut last = 0;
            for &key in sweep.block(b) {
                let run = grid.dense_cell(key);
                assert!(
                    run.start < run.end && run.start >= last,
                    "cells of block {b} in cell order"
                );
                last = run.end;
                for k in run {
                    assert!(!covered[k], "rank {k} twice");
                    covered[k] = true;
                    let i = order[k] as usize;
                    for &j in std::iter::once(&i).chain(&neighbours[i]) {
                        assert!(
                            touched[j] == usize::MAX || touched[j] == b,
                            "particle {j} touched by blocks {} and {b} of phase {phase}",
                            touched[j]
                        );
                        touched[j] = b;
                    }
                }
            }
        }
    }
    assert!(covered.iter().all(|&c| c), "every rank in a block");
    assert!(sweep.phases() <= 5usize.pow(D as u32));
    // The waits: two blocks that touch one particle are linked, the one of
    // the earlier phase first, and each block waits for exactly the blocks
    // that list it.
    let mut phase_of = vec![0; sweep.block_count()];
    let mut touching: Vec<Vec<usize>> = vec![Vec::new(); n];
    for phase in 0..sweep.phases() {
        for b in sweep.blocks(phase) {
            phase_of[b] = phase;
            for &key in sweep.block(b) {
                for k in grid.dense_cell(key) {
                    let i = order[k] as usize;
                    for &j in std::iter::once(&i).chain(&neighbours[i]) {
                        if touching[j].last() != Some(&b) {
                            touching[j].push(b);
                        }
                    }
                }
            }
        }
    }
    for (j, blocks) in touching.iter().enumerate() {
        for &b1 in blocks {
            for &b2 in blocks {
                if phase_of[b1] < phase_of[b2] {
                    assert!(
                        sweep.after(b1).contains(&(b2 as u32)),
                        "particle {j}: block {b2} does not wait for block {b1}"
                    );
                }
            }
        }
    }
    let mut listed = vec![0u32; sweep.block_count()];
    for b in 0..sweep.block_count() {
        for &q in sweep.after(b) {
            assert!(phase_of[q as usize] > phase_of[b], "block {q} after {b}");
            listed[q as usize] += 1;
        }
    }
    for (b, &l) in listed.iter().enumerate() {
        assert_eq!(sweep.waits(b), l, "waits of block {b}");
    }
    // The sweep itself: every rank once, with the pairs of
    // `symmetric_after` (in cell order of j with cell pairs, else in the
    // query's order).
    let seen = std::sync::Mutex::new(vec![None; n]);
    let visited = view.par_pairs_once(|cell, k, i| {
        assert_eq!(order[k] as usize, i);
        let mut got = Vec::new();
        cell.after(k, |j, dx, d| got.push((j, *dx, d)));
        let old = seen.lock().unwrap()[k].replace(got);
        assert!(old.is_none(), "rank {k} twice");
        1
    });
    assert_eq!(visited, n as u64);
    // The same pairs in chunks: never empty, never over capacity, the
    // distances those of the separations.
    let chunked = std::sync::Mutex::new(vec![None; n]);
    view.par_pairs_once(|cell, k, _| {
        let mut got = Vec::new();
        cell.after_chunks(k, |c| {
            assert!(
                !c.is_empty() && c.len() <= PAIR_CHUNK,
                "chunk of {}",
                c.len()
            );
            assert_eq!((c.j().len(), c.r().len()), (c.len(), c.len()));
            for (q, (&j, &d)) in c.j().iter().zip(c.r()).enumerate() {
                let dx = c.separation(q);
                for a in 0..D {
                    assert_eq!(c.dx(a)[q], dx[a]);
                }
                assert!((dx.norm() - d).abs() <= 1e-15 * d, "{d} against {dx}");
                got.push((j as usize, dx, d));
            }
        });
        chunked.lock().unwrap()[k] = Some(got);
        0
    });
    let chunked = chunked.into_inner().unwrap();
    for (k, got) in seen.into_inner().unwrap().into_iter().enumerate() {
        assert_eq!(chunked[k], got, "rank {k}: chunks against pairs");
        let mut want = Vec::new();
        view.symmetric_after(k, |j, dx, d| want.push((j, *dx, d)))
            .unwrap();
        want.sort_by_key(|w| rank[w.0]);
        let mut got = got.expect("every rank");
        got.sort_by_key(|g| rank[g.0]);
        assert_eq!(got, want, "rank {k}");
    }
    // The order in which each particle is touched (as i or as a partner)
    // is the same on 1 and 8 threads: what makes the sums' bits the same.
    let touches = |threads: usize| {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap();
        let log: Vec<std::sync::Mutex<Vec<u32>>> =
            (0..n).map(|_| std::sync::Mutex::new(Vec::new())).collect();
        pool.install(|| {
            view.par_pairs_once(|cell, k, i| {
                log[i].lock().unwrap().push(k as u32);
                cell.after(k, |j, _, _| log[j].lock().unwrap().push(k as u32));
                0
            })
        });
        log.into_iter()
            .map(|m| m.into_inner().unwrap())
            .collect::<Vec<_>>()
    };
    assert_eq!(touches(1), touches(8), "order of touches per particle");
}

fn check_set<const D: usize>(simbox: &SimBox<D>, x: &[SVector<f64, D>], r: &[f64], skin: f64) {
    let grid = NeighbourGrid::build(simbox, x, r, skin).expect("valid input");
    check_sweep(simbox, &grid, x, r);
    // `order` is a permutation.
    let mut seen = vec![false; x.len()];
    for &k in grid.order() {
        assert!(!seen[k as usize]);
        seen[k as usize] = true;
    }
    for symmetric in [false, true] {
        for i in 0..x.len() {
            let mut got: Found = Vec::new();
            let visit = |j: usize, dx: &SVector<f64, D>, d: f64| {
                got.push((j, dx.iter().copied().collect(), d));
            };
            if symmetric {
                grid.symmetric_one(x, r, i, visit).unwrap();
            } else {
                grid.gather_one(x, r, i, visit).unwrap();
            }
            got.sort_by_key(|g| g.0);
            let want = brute(simbox, x, r, i, symmetric);
            let ids = |v: &Found| v.iter().map(|g| g.0).collect::<Vec<_>>();
            assert_eq!(
                ids(&got),
                ids(&want),
                "i = {i}, symmetric = {symmetric}, x_i = {:?}",
                x[i]
            );
            for (g, w) in got.iter().zip(&want) {
                assert_eq!(g.1, w.1);
                assert_eq!(g.2, w.2);
            }
        }
    }
    // The pruned view gives the same neighbours in the same order (so
    // sums over them are the same bits), testing no more candidates.
    let view = grid.pruned(x, r).unwrap();
    for i in 0..x.len() {
        for symmetric in [false, true] {
            let (mut plain, mut pruned) = (Vec::new(), Vec::new());
            let (tested_plain, tested_pruned) = if symmetric {
                (
                    grid.symmetric_one(x, r, i, |j, dx, d| plain.push((j, *dx, d)))
                        .unwrap(),
                    view.symmetric_one(i, |j, dx, d| pruned.push((j, *dx, d)))
                        .unwrap(),
                )
            } else {
                (
                    grid.gather_point(x, &x[i], r[i], |j, dx, d| plain.push((j, *dx, d)))
                        .unwrap(),
                    view.gather_point(&x[i], r[i], |j, dx, d| pruned.push((j, *dx, d)))
                        .unwrap(),
                )
            };
            assert_eq!(plain, pruned, "i = {i}, symmetric = {symmetric}");
            assert!(tested_pruned <= tested_plain);
        }
    }
    // The parallel sweeps agree with the single queries.
    let mut counts = vec![0usize; x.len()];
    grid.par_gather(x, r, &mut counts, |_, c, _, _, _| *c += 1)
        .unwrap();
    for (i, &c) in counts.iter().enumerate() {
        assert_eq!(c, brute(simbox, x, r, i, false).len());
    }
    let mut counts = vec![0usize; x.len()];
    grid.par_symmetric(x, r, &mut counts, |_, c, _, _, _| *c += 1)
        .unwrap();
    for (i, &c) in counts.iter().enumerate() {
        assert_eq!(c, brute(simbox, x, r, i, true).len());
    }
}

fn to_vecs<const D: usize>(pts: &[[f64; 3]]) -> Vec<SVector<f64, D>> {
    pts.iter().map(|p| SVector::from_fn(|a, _| p[a])).collect()
}

/// A box of side 1 per axis, periodic where the mask says.
fn unit_box<const D: usize>(periodic: [bool; 3]) -> SimBox<D> {
    SimBox::new(std::array::from_fn(|a| {
        if periodic[a] {
            Axis::Periodic { lo: 0.0, hi: 1.0 }
        } else {
            Axis::Open
        }
    }))
    .unwrap()
}

fn run_dims(pts: &[[f64; 3]], radii: &[f64], periodic: [bool; 3], skin: f64) {
    check::<1>(&unit_box(periodic), &to_vecs::<1>(pts), radii, skin);
    check::<2>(&unit_box(periodic), &to_vecs::<2>(pts), radii, skin);
    check::<3>(&unit_box(periodic), &to_vecs::<3>(pts), radii, skin);
}

fn point() -> impl Strategy<Value = [f64; 3]> {
    prop::array::uniform3(0.0..1.0f64)
}

/// Radii log-uniform over 100x, all below half the unit box.
fn radii(n: usize) -> impl Strategy<Value = Vec<f64>> {
    prop::collection::vec((0.0..1.0f64).prop_map(|u| 0.004 * 100f64.powf(u)), n)
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 48, failure_persistence: None, ..ProptestConfig::default() })]

    #[test]
    fn random_points(
        (pts, r) in (0usize..120).prop_flat_map(|n| (prop::collection::vec(point(), n), radii(n))),
        periodic in prop::array::uniform3(any::<bool>()),
        skin in prop_oneof![Just(0.0), 0.0..0.02f64],
    ) {
        run_dims(&pts, &r, periodic, skin);
    }

    /// Tight clusters (a dense blob inside a sparse background) with radii
    /// scaled to the local density, as h is in SPH.
    #[test]
    fn clustered_points(
        centre in point(), spread in 1e-3..5e-2f64,
        blob in prop::collection::vec(prop::array::uniform3(-1.0..1.0f64), 1..80),
        background in prop::collection::vec(point(), 0..40),
        periodic in prop::array::uniform3(any::<bool>()),
    ) {
        let mut pts = Vec::new();
        let mut r = Vec::new();
        for b in &blob {
            pts.push(std::array::from_fn(|a| (centre[a] + spread * b[a]).rem_euclid(1.0).min(0.999_999)));
            r.push(2.0 * spread);
        }
        for p in &background {
            pts.push(*p);
            r.push(0.3);
        }
        run_dims(&pts, &r, periodic, 0.0);
    }

    /// Points exactly on a lattice of spacing 1/2^k, so many sit exactly on
    /// cell faces at every level, with radii equal to lattice multiples
    /// (distances exactly equal to the radius must be excluded).
    #[test]
    fn lattice_points(k in 1u32..4, mult in 1u32..4, periodic in prop::array::uniform3(any::<bool>())) {
        let m = 1usize << k;
        let s = 1.0 / m as f64;
        let radius = (mult as f64 * s).min(0.49);
        for d in 1..=3usize {
            let mut pts = Vec::new();
            let count = m.pow(d as u32);
            for idx in 0..count {
                let mut p = [0.0; 3];
                let mut rest = idx;
                for c in p.iter_mut().take(d) {
                    *c = (rest % m) as f64 * s;
                    rest /= m;
                }
                pts.push(p);
            }
            let r = vec![radius; pts.len()];
            match d {
                1 => check::<1>(&unit_box(periodic), &to_vecs::<1>(&pts), &r, 0.0),
                2 => check::<2>(&unit_box(periodic), &to_vecs::<2>(&pts), &r, 0.0),
                _ => check::<3>(&unit_box(periodic), &to_vecs::<3>(&pts), &r, 0.0),
            }
        }
    }

    /// Points hugging the faces of a fully periodic box, where every
    /// neighbour relation crosses a face.
    #[test]
    fn periodic_wrap(
        pts in prop::collection::vec(prop::array::uniform3(prop_oneof![0.0..0.03f64, 0.97..1.0f64]), 1..60),
        r in 0.01..0.2f64,
    ) {
        let radii = vec![r; pts.len()];
        run_dims(&pts, &radii, [true; 3], 0.0);
    }
}

#[test]
fn empty_one_and_two_particles() {
    for periodic in [[false; 3], [true; 3]] {
        run_dims(&[], &[], periodic, 0.0);
        run_dims(&[[0.3, 0.4, 0.5]], &[0.1], periodic, 0.0);
        run_dims(
            &[[0.3, 0.4, 0.5], [0.35, 0.4, 0.5]],
            &[0.1, 0.01],
            periodic,
            0.0,
        );
        run_dims(
            &[[0.3, 0.4, 0.5], [0.3, 0.4, 0.5]],
            &[0.1, 0.1],
            periodic,
            0.0,
        );
        // A zero radius finds nothing, not even itself, but is found by others.
        run_dims(
            &[[0.3, 0.4, 0.5], [0.31, 0.4, 0.5]],
            &[0.0, 0.1],
            periodic,
            0.0,
        );
    }
}

#[test]
fn every_particle_in_one_cell() {
    let pts: Vec<[f64; 3]> = (0..300)
        .map(|k| {
            let t = k as f64 / 300.0;
            [0.5 + 1e-6 * t, 0.5 + 1e-6 * (1.0 - t), 0.5]
        })
        .collect();
    run_dims(&pts, &vec![0.3; 300], [true; 3], 0.0);
    run_dims(&pts, &vec![1e-7; 300], [false; 3], 0.0);
}

#[test]
fn a_dense_lattice_on_cell_faces_is_found_by_the_pruned_view_too() {
    // 16^3 points at k/16, on the faces of the dense cells (1/8 wide),
    // with ~50 neighbours each: queries scan stencil cells one level
    // coarser than the dense level, so the pruned view tests children.
    let side = 16;
    let pts: Vec<[f64; 3]> = (0..side * side * side)
        .map(|k| {
            [
                (k % side) as f64 / side as f64,
                ((k / side) % side) as f64 / side as f64,
                (k / (side * side)) as f64 / side as f64,
            ]
        })
        .collect();
    let x = to_vecs::<3>(&pts);
    let r: Vec<f64> = (0..x.len())
        .map(|k| if k % 7 == 0 { 3.1 } else { 2.25 } / side as f64)
        .collect();
    for skin in [0.0, 0.01] {
        check::<3>(&unit_box([true; 3]), &x, &r, skin);
    }
}

#[test]
fn a_lattice_sweep_has_phases_of_many_blocks() {
    // 64 x 64 in a periodic unit square: 16 blocks per axis (not a
    // multiple of 3, so the wrap needs a colour of its own), moved by up
    // to the skin after the build.
    let side = 64;
    let simbox = SimBox::<2>::periodic([0.0; 2], [1.0; 2]).unwrap();
    let x0: Vec<SVector<f64, 2>> = (0..side * side)
        .map(|k| SVector::from([(k % side) as f64 + 0.5, (k / side) as f64 + 0.5]) / side as f64)
        .collect();
    let r = vec![0.03; x0.len()];
    let skin = 0.005;
    let grid = NeighbourGrid::build(&simbox, &x0, &r, skin).unwrap();
    // At the build positions w = R = 0.03, under one dense cell (1/32):
    // blocks of one cell, 32 per axis, 5 colours per axis (30 in period
    // 3, and two of their own for the wrap).
    let sweep = grid.pruned(&x0, &r).unwrap().pair_sweep();
    assert_eq!(sweep.phases(), 25);
    assert_eq!(sweep.block_count(), 1024);
    let x1: Vec<SVector<f64, 2>> = x0
        .iter()
        .enumerate()
        .map(|(k, x)| x + SVector::from([(k as f64).sin(), (k as f64).cos()]) * (0.7 * skin))
        .collect();
    check_sweep(&simbox, &grid, &x0, &r);
    check_sweep(&simbox, &grid, &x1, &r);
}

#[test]
fn moved_particles_within_the_skin_are_still_found() {
    // Build at x0, query at x1 = x0 + displacement ≤ skin.
    let mut s = 7u64;
    let mut next = || {
        s = s
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        (s >> 11) as f64 / (1u64 << 53) as f64
    };
    let simbox = SimBox::<3>::periodic([0.0; 3], [1.0; 3]).unwrap();
    // Dense enough (3000) that queries scan cells coarser than the dense
    // level, where the pruned view skips children.
    let x0: Vec<SVector<f64, 3>> = (0..3000).map(|_| SVector::from_fn(|_, _| next())).collect();
    let r = vec![0.12; 3000];
    let skin = 0.02;
    let grid = NeighbourGrid::build(&simbox, &x0, &r, skin).unwrap();
    let mut x1 = x0.clone();
    for x in &mut x1 {
        let dir = SVector::<f64, 3>::from_fn(|_, _| next() - 0.5).normalize();
        *x += dir * skin;
        // Wrapping is the caller's choice; leave some outside the box.
    }
    check_sweep(&simbox, &grid, &x1, &r);
    // The pruned view measures its boxes at the moved positions (some
    // outside the periodic box, so dense cells' boxes cross its edges).
    let view = grid.pruned(&x1, &r).unwrap();
    for i in 0..x1.len() {
        for symmetric in [false, true] {
            let (mut got, mut pruned) = (Vec::new(), Vec::new());
            if symmetric {
                grid.symmetric_one(&x1, &r, i, |j, _, _| got.push(j))
                    .unwrap();
                view.symmetric_one(i, |j, _, _| pruned.push(j)).unwrap();
            } else {
                grid.gather_one(&x1, &r, i, |j, _, _| got.push(j)).unwrap();
                view.gather_point(&x1[i], r[i], |j, _, _| pruned.push(j))
                    .unwrap();
            }
            assert_eq!(got, pruned, "i = {i}, symmetric = {symmetric}");
            got.sort();
            let want: Vec<usize> = brute(&simbox, &x1, &r, i, symmetric)
                .iter()
                .map(|g| g.0)
                .collect();
            assert_eq!(got, want, "i = {i}, symmetric = {symmetric}");
        }
    }
}

#[test]
fn bad_input_is_refused_with_the_particle_named() {
    let simbox = SimBox::<2>::periodic([0.0; 2], [1.0; 2]).unwrap();
    let x = |a: f64, b: f64| SVector::<f64, 2>::new(a, b);
    let err = NeighbourGrid::build(&simbox, &[x(0.1, 0.1), x(0.2, f64::NAN)], &[0.1, 0.1], 0.0)
        .unwrap_err();
    assert!(
        matches!(
            err,
            GridError::NonFinitePosition {
                particle: 1,
                axis: 1,
                ..
            }
        ),
        "{err}"
    );
    let err = NeighbourGrid::build(&simbox, &[x(1.0, 0.1)], &[0.1], 0.0).unwrap_err();
    assert!(
        matches!(
            err,
            GridError::OutsidePeriodicBox {
                particle: 0,
                axis: 0,
                ..
            }
        ),
        "{err}"
    );
    assert!(err.to_string().contains("outside the periodic box"));
    let err = NeighbourGrid::build(&simbox, &[x(0.1, 0.1)], &[-0.1], 0.0).unwrap_err();
    assert!(matches!(err, GridError::InvalidRadius { particle: 0, .. }));
    let err =
        NeighbourGrid::build(&simbox, &[x(0.1, 0.1), x(0.5, 0.5)], &[0.1, 0.45], 0.05).unwrap_err();
    assert!(
        matches!(err, GridError::RadiusTooLarge { particle: 1, .. }),
        "{err}"
    );
    assert!(matches!(
        NeighbourGrid::build(&simbox, &[x(0.1, 0.1)], &[0.1, 0.2], 0.0),
        Err(GridError::LengthMismatch { .. })
    ));
    assert!(matches!(
        NeighbourGrid::build(&simbox, &[x(0.1, 0.1)], &[0.1], -1.0),
        Err(GridError::InvalidSkin { .. })
    ));
    assert!(SimBox::<1>::periodic([1.0], [1.0]).is_err());
    // Open boxes take any finite coordinate.
    let open = SimBox::<2>::open();
    let g = NeighbourGrid::build(&open, &[x(-1e6, 3.0), x(1e6, 3.0)], &[1.0, 1.0], 0.0).unwrap();
    let q = [x(-1e6, 3.0), x(1e6, 3.0)];
    assert_eq!(
        g.gather_one(&q, &[1.0, 1.0], 5, |_, _, _| {}),
        Err(GridError::IndexOutOfRange { index: 5, len: 2 })
    );
    let mut out = vec![0; 3];
    assert!(matches!(
        g.par_gather(&q, &[1.0, 1.0], &mut out, |_, _, _, _, _| {}),
        Err(GridError::OutputLength {
            expected: 2,
            got: 3
        })
    ));
}

#[test]
fn point_queries_match_brute_force() {
    let mut s = 17u64;
    let mut next = || {
        s = s
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        (s >> 11) as f64 / (1u64 << 53) as f64
    };
    for periodic in [true, false] {
        let simbox = unit_box::<3>([periodic; 3]);
        let x: Vec<SVector<f64, 3>> = (0..500).map(|_| SVector::from_fn(|_, _| next())).collect();
        let r: Vec<f64> = (0..500).map(|_| 0.02 + 0.1 * next()).collect();
        let grid = NeighbourGrid::build(&simbox, &x, &r, 0.0).unwrap();
        for _ in 0..200 {
            let point = SVector::<f64, 3>::from_fn(|_, _| next());
            let radius = 0.3 * next();
            let mut got = Vec::new();
            grid.gather_point(&x, &point, radius, |j, dx, d| got.push((j, *dx, d)))
                .unwrap();
            got.sort_by_key(|g| g.0);
            let want: Vec<usize> = (0..x.len())
                .filter(|&j| simbox.separation(&point, &x[j]).norm_squared() < radius * radius)
                .collect();
            assert_eq!(got.iter().map(|g| g.0).collect::<Vec<_>>(), want);
            for (j, dx, d) in got {
                assert_eq!(dx, simbox.separation(&point, &x[j]));
                assert_eq!(d, dx.norm());
            }
        }
        if periodic {
            assert!(matches!(
                grid.gather_point(&x, &SVector::repeat(0.5), 0.5, |_, _, _| {}),
                Err(GridError::RadiusTooLarge { .. })
            ));
        }
        assert!(grid
            .gather_point(&x, &SVector::repeat(f64::NAN), 0.1, |_, _, _| {})
            .is_err());
    }
}
