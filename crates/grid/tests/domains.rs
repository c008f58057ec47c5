//! Domain decomposition along the Morton curve: every particle has one
//! owner, the cut balances the work, and the exports each rank computes
//! from its own particles and the others' reach contain the true halo
//! (checked against O(N²) brute force) in periodic and open boxes.

mod common;
use common::pick;

use hydrokit_grid::{merge_histograms, Axis, Domains, HaloMap, KeySpace, SimBox};
use nalgebra::SVector;
use proptest::prelude::*;

/// Positions in [0, 1)^D (clustered toward the origin when `cluster`),
/// supports in [0.01, 0.2), integer work in [1, 100].
fn cloud<const D: usize>(
    seed: u64,
    n: usize,
    cluster: bool,
) -> (Vec<SVector<f64, D>>, Vec<f64>, Vec<u64>) {
    let mut next = common::uniform(seed);
    let mut x = Vec::with_capacity(n);
    let mut h = Vec::with_capacity(n);
    let mut w = Vec::with_capacity(n);
    for _ in 0..n {
        x.push(SVector::<f64, D>::from_fn(|_, _| {
            let u = next();
            if cluster {
                u * u * u
            } else {
                u
            }
        }));
        h.push(0.01 + 0.19 * next());
        w.push(1 + (100.0 * next()) as u64);
    }
    (x, h, w)
}

/// Splits the particles among the ranks of a cut, as each rank would hold
/// them, and checks the halo each rank receives against brute force.
fn check<const D: usize>(simbox: &SimBox<D>, seed: u64, n: usize, ranks: usize, cluster: bool) {
    let (x, h, w) = cloud::<D>(seed, n, cluster);
    let (lo, hi) = ([0.0; D], [1.0; D]);
    // The cut: at a fine level, from every rank's histogram merged. Start
    // from an arbitrary split of the particles among the ranks (as after
    // the drift, before a re-balance).
    let fine = KeySpace::new(simbox, lo, hi, 8.min(63 / D as u32)).unwrap();
    let parts: Vec<Vec<usize>> = (0..ranks)
        .map(|r| (0..n).filter(|i| i % ranks == r).collect())
        .collect();
    let histograms: Vec<Vec<(u64, u64)>> = parts
        .iter()
        .map(|p| fine.histogram(&pick(p, &x), &pick(p, &w)).unwrap())
        .collect();
    let merged = merge_histograms(&histograms);
    let whole = fine.histogram(&x, &w).unwrap();
    assert_eq!(
        merged, whole,
        "merging the ranks' histograms gives the whole's"
    );
    let domains = Domains::balance(&merged, ranks).unwrap();
    assert_eq!(domains.ranks(), ranks);
    // Balanced to within one cell's work of the ideal.
    let total: u64 = w.iter().sum();
    let heaviest = merged.iter().map(|&(_, x)| x).max().unwrap_or(0);
    for (r, wr) in domains.work(&merged).into_iter().enumerate() {
        assert!(
            wr as f64 <= total as f64 / ranks as f64 + heaviest as f64,
            "rank {r}: work {wr} of {total} over {ranks} ranks (heaviest cell {heaviest})"
        );
    }
    // Owners after the cut: one each, contiguous along the curve.
    let owner: Vec<usize> = x
        .iter()
        .enumerate()
        .map(|(i, xi)| domains.owner(fine.key(i, xi).unwrap()))
        .collect();
    for (i, xi) in x.iter().enumerate() {
        let k = fine.key(i, xi).unwrap();
        assert!(domains.range(owner[i]).contains(&k));
    }
    let owned: Vec<Vec<usize>> = (0..ranks)
        .map(|r| (0..n).filter(|&i| owner[i] == r).collect())
        .collect();
    // Reach at the level whose cells are as wide as the largest support.
    let largest = h.iter().copied().fold(0.0, f64::max);
    let coarse = KeySpace::for_reach(simbox, lo, hi, largest, 10).unwrap();
    let reaches: Vec<Vec<(u64, f64)>> = owned
        .iter()
        .map(|p| coarse.reach(&pick(p, &x), &pick(p, &h)).unwrap())
        .collect();
    let map = HaloMap::new(coarse, &reaches).unwrap();
    // What each rank receives, from every other rank's exports.
    let mut received: Vec<Vec<usize>> = vec![Vec::new(); ranks];
    for (p, mine) in owned.iter().enumerate() {
        let ex = map.exports(p, &pick(mine, &x), &pick(mine, &h)).unwrap();
        assert_eq!(ex.len(), ranks);
        assert!(ex[p].is_empty(), "rank {p} exports to itself");
        for (q, list) in ex.iter().enumerate() {
            assert!(list.windows(2).all(|w| w[0] < w[1]), "ascending, once each");
            received[q].extend(list.iter().map(|&k| mine[k]));
        }
    }
    // Brute force: every j of another rank within max(h_i, h_j) of an i.
    for (q, mine) in owned.iter().enumerate() {
        let got: std::collections::HashSet<usize> = received[q].iter().copied().collect();
        for &i in mine {
            for j in 0..n {
                if owner[j] == q {
                    continue;
                }
                let d = simbox.separation(&x[i], &x[j]).norm();
                if d < h[i].max(h[j]) {
                    assert!(
                        got.contains(&j),
                        "rank {q} lacks particle {j} (rank {}) at {d} from its {i}",
                        owner[j]
                    );
                }
            }
        }
        // Nothing from far away: every received particle is within the
        // coarse cells' reach of one of q's particles (cell diagonal plus
        // the largest support).
        let diagonal = (D as f64).sqrt() / coarse.cells_per_axis() as f64;
        for &j in &received[q] {
            let near = mine
                .iter()
                .any(|&i| simbox.separation(&x[i], &x[j]).norm() < diagonal + 2.0 * largest);
            assert!(
                near,
                "rank {q} received particle {j}, far from all of its own"
            );
        }
    }
}

fn periodic<const D: usize>() -> SimBox<D> {
    SimBox::periodic([0.0; D], [1.0; D]).unwrap()
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(24))]

    #[test]
    fn halo_contains_every_neighbour_periodic_2d(seed in any::<u64>(), n in 1usize..300, ranks in 1usize..6, cluster in any::<bool>()) {
        check::<2>(&periodic(), seed, n, ranks, cluster);
    }

    #[test]
    fn halo_contains_every_neighbour_open_2d(seed in any::<u64>(), n in 1usize..300, ranks in 1usize..6) {
        check::<2>(&SimBox::open(), seed, n, ranks, true);
    }

    #[test]
    fn halo_contains_every_neighbour_3d(seed in any::<u64>(), n in 1usize..200, ranks in 1usize..5, wrap in any::<bool>()) {
        let b = if wrap {
            periodic::<3>()
        } else {
            // Periodic in x only (a slab).
            SimBox::new([Axis::Periodic { lo: 0.0, hi: 1.0 }, Axis::Open, Axis::Open]).unwrap()
        };
        check::<3>(&b, seed, n, ranks, false);
    }

    #[test]
    fn halo_contains_every_neighbour_1d(seed in any::<u64>(), n in 1usize..200, ranks in 1usize..8) {
        check::<1>(&periodic(), seed, n, ranks, false);
    }
}
