//! The groundwork of bit-identical distributed SPH: a rank that holds its
//! own particles and the halo the others export to it, binned in the
//! layout of all particles together (`GridSummary` merged over the ranks,
//! `NeighbourGrid::build_in`) and swept with the whole set's pair extent
//! (`Pruned::with_pair_extent`), meets each of its own particles'
//! neighbours in exactly the order the one-process sweep does. A pass that
//! adds pair terms in sweep order (the density and force passes) then
//! gives its own particles the same bits on any number of ranks.

mod common;
use common::pick;

use std::sync::Mutex;

use hydrokit_grid::{
    merge_histograms, Axis, Domains, GridSummary, HaloMap, KeySpace, NeighbourGrid, SimBox,
};
use nalgebra::SVector;

/// Positions in [0, 1)^D, clustered toward the origin when `cluster`;
/// radii in [0.03, 0.12) where x < 1/4, in [0.02, 0.04) elsewhere (so the
/// ranks' largest radii differ); and the positions after a drift of up to
/// 0.004 per axis (toward the origin, staying in the box), at which the
/// sweeps run on the grids binned before it.
fn cloud<const D: usize>(
    seed: u64,
    n: usize,
    cluster: bool,
) -> (Vec<SVector<f64, D>>, Vec<f64>, Vec<SVector<f64, D>>) {
    let mut next = common::uniform(seed);
    let mut x = Vec::with_capacity(n);
    let mut r = Vec::with_capacity(n);
    let mut moved = Vec::with_capacity(n);
    for _ in 0..n {
        let xi = SVector::<f64, D>::from_fn(|_, _| {
            let u = next();
            if cluster {
                u * u
            } else {
                u
            }
        });
        r.push(if xi[0] < 0.25 {
            0.03 + 0.09 * next()
        } else {
            0.02 + 0.02 * next()
        });
        moved.push(xi.map(|c| (c - 0.004 * next()).max(0.0)));
        x.push(xi);
    }
    (x, r, moved)
}

/// Every particle's pair partners in the order a pair-once sweep meets
/// them (both sides of each pair, as the passes add them), as global
/// indices through `global`.
fn sweep_order<const D: usize>(
    view: &hydrokit_grid::Pruned<'_, D>,
    n: usize,
    global: &[usize],
) -> Vec<Vec<usize>> {
    let seen: Vec<Mutex<Vec<usize>>> = (0..n).map(|_| Mutex::new(Vec::new())).collect();
    view.par_pairs_once(|cell, rank, i| {
        cell.after(rank, |j, _, _| {
            seen[i].lock().unwrap().push(global[j]);
            seen[j].lock().unwrap().push(global[i]);
        }) as u64
    });
    seen.into_iter().map(|m| m.into_inner().unwrap()).collect()
}

/// [`sweep_order`] through [`hydrokit_grid::CellPairs::after_chunks_marked`]:
/// a particle whose `marked_only(i)` holds meets only partners in cells
/// that hold a marked particle. Returns the orders and the pairs met.
fn sweep_order_marked<const D: usize>(
    view: &hydrokit_grid::Pruned<'_, D>,
    n: usize,
    global: &[usize],
    marked_only: &(dyn Fn(usize) -> bool + Sync),
) -> (Vec<Vec<usize>>, u64) {
    let seen: Vec<Mutex<Vec<usize>>> = (0..n).map(|_| Mutex::new(Vec::new())).collect();
    let mut pairs = 0u64;
    let total = view.par_pairs_once(|cell, rank, i| {
        let mut met = 0u64;
        cell.after_chunks_marked(rank, marked_only(i), |c| {
            for &j in c.j() {
                let j = j as usize;
                seen[i].lock().unwrap().push(global[j]);
                seen[j].lock().unwrap().push(global[i]);
                met += 1;
            }
        });
        met
    });
    pairs += total;
    (
        seen.into_iter().map(|m| m.into_inner().unwrap()).collect(),
        pairs,
    )
}

/// Cuts the cloud among `ranks` ranks along the Morton curve, gives each
/// its halo, and checks that every rank's sweep meets its own particles'
/// neighbours as the one-process sweep does, with and without the halo
/// particles' pairs among themselves ([`hydrokit_grid::Pruned::with_marked`]).
/// Returns the pairs the ranks met with marking and without.
fn check<const D: usize>(
    simbox: &SimBox<D>,
    seed: u64,
    n: usize,
    ranks: usize,
    cluster: bool,
) -> (u64, u64) {
    let (x, r, moved) = cloud::<D>(seed, n, cluster);
    let everyone: Vec<usize> = (0..n).collect();
    let grid = NeighbourGrid::build(simbox, &x, &r, 0.0).unwrap();
    let view = grid.pruned(&moved, &r).unwrap();
    let whole = sweep_order(&view, n, &everyone);

    // Owners: the Morton cut balanced on one unit of work per particle.
    let (lo, hi) = ([0.0; D], [1.0; D]);
    let fine = KeySpace::new(simbox, lo, hi, 8.min(63 / D as u32)).unwrap();
    let ones = vec![1u64; n];
    let domains = Domains::balance(
        &merge_histograms(&[fine.histogram(&x, &ones).unwrap()]),
        ranks,
    )
    .unwrap();
    let owned: Vec<Vec<usize>> = (0..ranks)
        .map(|q| {
            (0..n)
                .filter(|&i| domains.owner(fine.key(i, &x[i]).unwrap()) == q)
                .collect()
        })
        .collect();
    // Each rank receives what the others export to it, at the positions
    // of the build and with a skin over the radii that covers the drift
    // (each of two particles moves at most 0.004·√3), as a run keeps one
    // halo from one grid build to the next.
    let skinned: Vec<f64> = r.iter().map(|ri| ri + 0.015).collect();
    let largest = skinned.iter().copied().fold(0.0, f64::max);
    let coarse = KeySpace::for_reach(simbox, lo, hi, largest, 10).unwrap();
    let reaches: Vec<_> = owned
        .iter()
        .map(|p| coarse.reach(&pick(p, &x), &pick(p, &skinned)).unwrap())
        .collect();
    let map = HaloMap::new(coarse, &reaches).unwrap();
    let mut held: Vec<Vec<usize>> = owned.clone();
    for (p, mine) in owned.iter().enumerate() {
        let exports = map
            .exports(p, &pick(mine, &x), &pick(mine, &skinned))
            .unwrap();
        for (q, list) in exports.iter().enumerate() {
            held[q].extend(list.iter().map(|&k| mine[k]));
        }
    }
    // A rank keeps what it holds in global order (the order of the IDs);
    // each particle reaches it once (from its one owner).
    for h in &mut held {
        h.sort_unstable();
        assert!(h.windows(2).all(|w| w[0] < w[1]), "a particle held twice");
    }
    // The layout: every rank summarises its own particles; the merge is
    // the whole set's summary, whatever the order of the ranks.
    let summaries: Vec<GridSummary<D>> = owned
        .iter()
        .map(|p| GridSummary::of(simbox, &pick(p, &x), &pick(p, &r), 0.0).unwrap())
        .collect();
    let merged = summaries
        .iter()
        .fold(GridSummary::empty(), |a, b| a.merge(b));
    let reversed = summaries
        .iter()
        .rev()
        .fold(GridSummary::empty(), |a, b| a.merge(b));
    assert_eq!(merged, reversed);
    assert_eq!(merged, GridSummary::of(simbox, &x, &r, 0.0).unwrap());
    let layout = merged.layout(simbox);
    assert_eq!(
        layout,
        grid.layout(),
        "the merged layout is the whole set's"
    );

    let xs: Vec<Vec<_>> = held.iter().map(|h| pick(h, &x)).collect();
    let ms: Vec<Vec<_>> = held.iter().map(|h| pick(h, &moved)).collect();
    let rs: Vec<Vec<_>> = held.iter().map(|h| pick(h, &r)).collect();
    let grids: Vec<NeighbourGrid<D>> = (0..ranks)
        .map(|q| NeighbourGrid::build_in(&layout, simbox, &xs[q], &rs[q], 0.0).unwrap())
        .collect();
    let views: Vec<_> = (0..ranks)
        .map(|q| grids[q].pruned(&ms[q], &rs[q]).unwrap())
        .collect();
    // The pair extent, maximised over the ranks, is the whole set's.
    let (radius, spill) = views
        .iter()
        .map(|v| v.pair_extent())
        .fold((0.0_f64, 0.0_f64), |(a, b), (c, d)| (a.max(c), b.max(d)));
    assert_eq!((radius, spill), view.pair_extent());
    let (mut met_marked, mut met_all) = (0, 0);
    for (q, v) in views.into_iter().enumerate() {
        let v = v.with_pair_extent(radius, spill);
        // Halo particles meet only partners in cells holding own ones: the
        // own particles' orders stay, with fewer pairs met.
        let own: Vec<bool> = held[q].iter().map(|i| owned[q].contains(i)).collect();
        let (all_pairs, every) = sweep_order_marked(&v, held[q].len(), &held[q], &|_| false);
        let marked = v.clone().with_marked(&own).unwrap();
        let (fewer, some) = sweep_order_marked(&marked, held[q].len(), &held[q], &|k| !own[k]);
        assert!(some <= every, "rank {q}: marking met more pairs");
        (met_marked, met_all) = (met_marked + some, met_all + every);
        for (k, i) in held[q].iter().enumerate() {
            if own[k] {
                assert_eq!(
                    fewer[k], all_pairs[k],
                    "rank {q}: particle {i} (marked sweep)"
                );
                assert_eq!(
                    all_pairs[k], whole[*i],
                    "rank {q}: particle {i} (chunked sweep)"
                );
            }
        }
        let got = sweep_order(&v, held[q].len(), &held[q]);
        let mut owned_here = 0;
        for (k, &i) in held[q].iter().enumerate() {
            if !owned[q].contains(&i) {
                continue;
            }
            owned_here += 1;
            assert_eq!(
                got[k], whole[i],
                "rank {q} of {ranks}: particle {i} meets its neighbours in another order"
            );
        }
        assert_eq!(owned_here, owned[q].len());
    }
    (met_marked, met_all)
}

#[test]
fn a_rank_sweeps_its_particles_pairs_in_the_one_process_order_2d() {
    let periodic = SimBox::<2>::periodic([0.0; 2], [1.0; 2]).unwrap();
    let open = SimBox::<2>::open();
    let (mut marked, mut all) = (0, 0);
    for (seed, ranks) in [(1, 2), (2, 3), (3, 4)] {
        for (m, a) in [
            check(&periodic, seed, 1500, ranks, false),
            check(&open, seed, 1500, ranks, true),
        ] {
            (marked, all) = (marked + m, all + a);
        }
    }
    // Pairs of two halo particles were skipped (the 1-D and 3-D clouds'
    // radii span too many dense cells for cell pairs: their sweeps fall
    // back to per-particle queries, which do not skip).
    assert!(marked < all, "no pair of two halo particles skipped");
}

#[test]
fn a_rank_sweeps_its_particles_pairs_in_the_one_process_order_1d_and_3d() {
    let mixed = SimBox::<3>::new([
        Axis::Periodic { lo: 0.0, hi: 1.0 },
        Axis::Open,
        Axis::Periodic { lo: 0.0, hi: 1.0 },
    ])
    .unwrap();
    check(&mixed, 7, 3000, 2, false);
    check(&mixed, 8, 3000, 3, true);
    let line = SimBox::<1>::periodic([0.0], [1.0]).unwrap();
    check(&line, 9, 400, 2, false);
    check(&SimBox::<1>::open(), 10, 400, 3, true);
}
