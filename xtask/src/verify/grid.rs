//! Neighbour-grid cases: the optimised queries against O(N²) brute force.

use super::{Case, Figure, Mode, Runnable, Threshold, Tol};

const EXACT: Tol = Tol::new(
    "particles with a wrong gather or symmetric list",
    Threshold::AtMost(0.0),
    "exact: the same lists as the O(N²) search",
);
use hydrokit_grid::{Axis, NeighbourGrid, SimBox};
use nalgebra::SVector;

pub fn register(cases: &mut Vec<Box<dyn Runnable>>) {
    cases.push(Box::new(BruteForce::<1>));
    cases.push(Box::new(BruteForce::<2>));
    cases.push(Box::new(BruteForce::<3>));
}

/// Random particles with radii spread log-uniformly over 10x, in a fully
/// periodic and in an open unit box: every gather and symmetric neighbour
/// list must equal the brute-force one.
struct BruteForce<const D: usize>;

struct Setup<const D: usize> {
    x: Vec<SVector<f64, D>>,
    r: Vec<f64>,
}

struct Outcome {
    /// (box, particles whose gather list differs, ... symmetric, evaluations per neighbour)
    rows: Vec<(&'static str, usize, usize, f64)>,
}

impl<const D: usize> Case for BruteForce<D> {
    type Setup = Setup<D>;
    type Outcome = Outcome;

    fn name(&self) -> String {
        format!("grid/brute-force-{D}d")
    }

    fn prepare(&self, mode: Mode) -> Setup<D> {
        let n = match mode {
            Mode::Quick => 3000,
            Mode::Full => 8000,
        };
        let mut s = 0x5851_f42d_4c95_7f2d_u64 ^ D as u64;
        let mut next = move || {
            s = s
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            (s >> 11) as f64 / (1u64 << 53) as f64
        };
        // ~30 neighbours at the median radius in every dimension; the largest
        // radius (3.2x the median) stays below half the box for N >= 3000.
        let base = match D {
            1 => 15.0 / n as f64,
            2 => (30.0 / (std::f64::consts::PI * n as f64)).sqrt(),
            _ => (30.0 * 3.0 / (4.0 * std::f64::consts::PI * n as f64)).cbrt(),
        };
        let x = (0..n).map(|_| SVector::from_fn(|_, _| next())).collect();
        let r = (0..n).map(|_| base * 10f64.powf(next() - 0.5)).collect();
        Setup { x, r }
    }

    fn run(&self, s: Setup<D>) -> Result<Outcome, String> {
        let mut rows = Vec::new();
        for (label, axis) in [
            ("periodic", Axis::Periodic { lo: 0.0, hi: 1.0 }),
            ("open", Axis::Open),
        ] {
            let simbox = SimBox::new([axis; D]).map_err(|e| e.to_string())?;
            let grid = NeighbourGrid::build(&simbox, &s.x, &s.r, 0.0).map_err(|e| e.to_string())?;
            let (mut bad_g, mut bad_s, mut evals, mut found) = (0, 0, 0usize, 0usize);
            for i in 0..s.x.len() {
                for symmetric in [false, true] {
                    let mut got = Vec::new();
                    let visit = |j: usize, _: &SVector<f64, D>, _: f64| got.push(j);
                    let e = if symmetric {
                        grid.symmetric_one(&s.x, &s.r, i, visit)
                    } else {
                        grid.gather_one(&s.x, &s.r, i, visit)
                    }
                    .map_err(|e| e.to_string())?;
                    got.sort_unstable();
                    let want: Vec<usize> = (0..s.x.len())
                        .filter(|&j| {
                            let d = simbox.separation(&s.x[i], &s.x[j]).norm_squared();
                            let reach = if symmetric {
                                s.r[i].max(s.r[j])
                            } else {
                                s.r[i]
                            };
                            d < reach * reach
                        })
                        .collect();
                    if got != want {
                        if symmetric {
                            bad_s += 1;
                        } else {
                            bad_g += 1;
                        }
                    }
                    if !symmetric {
                        evals += e;
                        found += got.len();
                    }
                }
            }
            rows.push((label, bad_g, bad_s, evals as f64 / found.max(1) as f64));
        }
        Ok(Outcome { rows })
    }

    fn tolerances(&self) -> Vec<Tol> {
        vec![EXACT]
    }

    fn analyse(&self, o: &Outcome) -> Vec<Figure> {
        let mut figs = Vec::new();
        for &(label, bad_g, bad_s, per) in &o.rows {
            figs.push(EXACT.figure(
                format!("{label}: particles with a wrong gather list"),
                bad_g as f64,
            ));
            figs.push(EXACT.figure(
                format!("{label}: particles with a wrong symmetric list"),
                bad_s as f64,
            ));
            figs.push(Figure::report(
                format!("{label}: gather distance evaluations per neighbour"),
                per,
                "work of the cell stencil, radii spread 10x",
            ));
        }
        figs
    }
}
