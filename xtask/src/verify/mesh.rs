//! Mesh cases: advection orders and numerical diffusion, FTCS instability,
//! stability limits by bisection, the Sod table of the Euler schemes,
//! Toro's tests, the 2-D Sedov blast and conservation.

use super::report::{convergence_panel, Plot};
use super::{slope, Extras, Figure, Mode, Runnable, Simple, Threshold, Tol};
use hydrokit::output::{Curve, Panel, Scale, Style};
use hydrokit_exact::riemann::{solve, Primitive as P1};
use hydrokit_exact::sedov::Sedov;
use hydrokit_mesh::{
    Advection, Boundary, Euler, EulerScheme, Field, Limiter, Mesh, MeshError, MolIntegrator,
    Primitive, Reconstruction, RiemannSolver, Scheme, Stepping,
};

pub fn register(cases: &mut Vec<Box<dyn Runnable>>) {
    cases.push(Box::new(Simple::new(
        "mesh/advection-orders",
        &[ORDER_1, ORDER_2, ORDER_2_LIMITED, ORDER_5],
        advection_orders,
    )));
    cases.push(Box::new(Simple::new(
        "mesh/upwind-diffusion",
        &[UPWIND_D, D_PROPORTIONAL],
        upwind_diffusion,
    )));
    cases.push(Box::new(Simple::new(
        "mesh/ftcs-instability",
        &[FTCS],
        ftcs_instability,
    )));
    cases.push(Box::new(Simple::new(
        "mesh/stability-limits",
        &[
            VON_NEUMANN_1,
            TVD_LIMIT,
            WENO_LIMIT,
            WENO_LINEAR,
            CLEAN_STOP,
            EULER_DEFAULT_CFL,
        ],
        stability_limits,
    )));
    cases.push(Box::new(Simple::new(
        "mesh/sod",
        &[ATHENA_SOD, SOD_SLOPE_2, SOD_SLOPE_1, PLATEAU],
        sod_table,
    )));
    cases.push(Box::new(Simple::new(
        "mesh/toro-tests",
        &[TORO],
        toro_tests,
    )));
    cases.push(Box::new(Simple::new(
        "mesh/sedov-2d",
        &[SEDOV_RADIUS, ROUND_OFF_ENERGY],
        sedov_2d,
    )));
}

const ORDER_1: Tol = Tol::new(
    "L1 slope of a first-order scheme",
    Threshold::Within {
        expected: 1.0,
        tol: 0.15,
    },
    "first order (exact theory)",
);
const ORDER_2: Tol = Tol::new(
    "L1 slope of Lax-Wendroff",
    Threshold::Within {
        expected: 2.0,
        tol: 0.15,
    },
    "second order (exact theory)",
);
const ORDER_2_LIMITED: Tol = Tol::new(
    "L1 slope of a limited second-order scheme",
    Threshold::AtLeast(1.8),
    "second order, limiter clips extrema",
);
const ORDER_5: Tol = Tol::new(
    "L1 slope of WENO5",
    Threshold::AtLeast(4.5),
    "fifth order in space (Jiang & Shu 1996)",
);
const UPWIND_D: Tol = Tol::new(
    "measured D / (v h (1 - C)/2)",
    Threshold::Within {
        expected: 1.0,
        tol: 0.05,
    },
    "modified equation of donor cell (seed: vh/2 as C -> 0)",
);
const D_PROPORTIONAL: Tol = Tol::new(
    "D(h/2) / D(h) * 2",
    Threshold::Within {
        expected: 1.0,
        tol: 0.05,
    },
    "D proportional to h",
);
const FTCS: Tol = Tol::new(
    "FTCS stopped by the instability check",
    Threshold::AtLeast(1.0),
    "|g| = sqrt(1 + C^2 sin^2) > 1: unconditionally unstable (seed)",
);
const VON_NEUMANN_1: Tol = Tol::new(
    "largest stable C of upwind, Lax-Wendroff, Lax-Friedrichs",
    Threshold::Within {
        expected: 1.0,
        tol: 0.02,
    },
    "von Neumann: C <= 1",
);
const TVD_LIMIT: Tol = Tol::new(
    "largest stable C of MUSCL-Hancock",
    Threshold::AtLeast(0.98),
    "TVD for C <= 1 (Sweby 1984)",
);
const WENO_LIMIT: Tol = Tol::new(
    "largest stable C of WENO5 + SSP-RK3",
    Threshold::AtLeast(1.4),
    "at least the linear upwind-5 + SSP-RK3 limit (below)",
);
const WENO_LINEAR: Tol = Tol::new(
    "von Neumann limit of linear upwind-5 + SSP-RK3",
    Threshold::Within {
        expected: 1.43,
        tol: 0.01,
    },
    "WENO5 with its linear weights; Wang & Spiteri (2007) 1.43",
);
const CLEAN_STOP: Tol = Tol::new(
    "unstable runs that did not end in the instability error with a finite state",
    Threshold::AtMost(0.0),
    "an unstable run must stop cleanly, never panic or write NaN",
);
const EULER_DEFAULT_CFL: Tol = Tol::new(
    "largest stable CFL of an Euler stepper / its default CFL",
    Threshold::AtLeast(1.0),
    "the scene default must be stable; theory ~1 (Courant)",
);
const ATHENA_SOD: Tol = Tol::new(
    "Sod L1(rho), default scheme, N = 128",
    Threshold::AtMost(0.011),
    "Athena++ Sod regression threshold",
);
const SOD_SLOPE_2: Tol = Tol::new(
    "Sod L1(rho) slope, second-order schemes",
    Threshold::Within {
        expected: 0.8,
        tol: 0.2,
    },
    "between contact h^(p/(p+1)) and shock h^1 (Harten 1983)",
);
const SOD_SLOPE_1: Tol = Tol::new(
    "Sod L1(rho) slope, first-order Godunov",
    Threshold::Within {
        expected: 0.7,
        tol: 0.25,
    },
    "contact h^(1/2), shock h^1 for first order (Harten 1983)",
);
/// Shared with the SPH Sod table: the 2 % plateau.
pub const PLATEAU: Tol = Tol::new(
    "post-shock plateau rho and P / exact - 1",
    Threshold::Within {
        expected: 0.0,
        tol: 0.02,
    },
    "issue: post-shock plateau within 2%",
);
const TORO: Tol = Tol::new(
    "Toro tests 1-5: L1(rho)/rho_max at 200 cells",
    Threshold::AtMost(0.1),
    "runs clean (no positivity error or NaN); coarse-grid error",
);
const SEDOV_RADIUS: Tol = Tol::new(
    "R_shock / R(t) - 1",
    Threshold::Within {
        expected: 0.0,
        tol: 0.01,
    },
    "issue: mesh within 1%; Sedov (1959) via hydrokit-exact",
);
const ROUND_OFF_ENERGY: Tol = Tol::new(
    "|total energy relative change|",
    Threshold::AtMost(1e-12),
    "conservative update, closed box (round-off)",
);

const TAU: f64 = std::f64::consts::TAU;
const P1D: [Boundary; 1] = [Boundary::Periodic];

fn e<T: std::fmt::Display>(x: T) -> String {
    x.to_string()
}

/// L1 error after one period of the cell averages of sin 2πx.
fn sine_error(scheme: Scheme, n: usize, dt_of_h: impl Fn(f64) -> f64) -> Result<f64, String> {
    let mesh = Mesh::<1>::unit(n).map_err(e)?;
    let mut adv = Advection::new(mesh, [1.0], scheme, P1D).map_err(e)?;
    let h = 1.0 / n as f64;
    let init: Vec<f64> = (0..n)
        .map(|i| ((TAU * i as f64 * h).cos() - (TAU * (i + 1) as f64 * h).cos()) / (TAU * h))
        .collect();
    let mut u = Field::from_interior(mesh, scheme.ghosts(), &init).map_err(e)?;
    let steps = (1.0 / dt_of_h(h)).ceil() as usize;
    for _ in 0..steps {
        adv.step(&mut u, 1.0 / steps as f64).map_err(e)?;
    }
    Ok(u.interior()
        .iter()
        .zip(&init)
        .map(|(a, b)| (a - b).abs())
        .sum::<f64>()
        * h)
}

fn advection_orders(_mode: Mode, extras: &mut Extras) -> Result<Vec<Figure>, String> {
    let mc_mol = Scheme::Muscl {
        limiter: Limiter::Mc,
        integrator: MolIntegrator::SspRk2,
    };
    let first = vec![256, 512, 1024, 2048];
    let second = vec![32, 64, 128, 256];
    let cases: Vec<(&str, Scheme, Vec<usize>, Tol)> = vec![
        ("upwind", Scheme::Upwind, first.clone(), ORDER_1),
        ("lax-friedrichs", Scheme::LaxFriedrichs, first, ORDER_1),
        ("lax-wendroff", Scheme::LaxWendroff, second.clone(), ORDER_2),
        (
            "muscl-hancock-mc",
            Scheme::MusclHancock(Limiter::Mc),
            second.clone(),
            ORDER_2_LIMITED,
        ),
        ("muscl-mol-mc ssp-rk2", mc_mol, second, ORDER_2_LIMITED),
    ];
    let mut figures = Vec::new();
    let mut series = Vec::new();
    for (name, scheme, ns, tol) in cases {
        let errs = ns
            .iter()
            .map(|&n| sine_error(scheme, n, |h| 0.5 * h))
            .collect::<Result<Vec<_>, _>>()?;
        let p = slope(&ns, &errs);
        figures.push(tol.figure(
            format!("{name}: L1 slope, sine, C = 0.5, N = {}..{}", ns[0], ns[3]),
            p,
        ));
        series.push((name.to_string(), ns, errs, p));
    }
    // WENO5 + SSP-RK3 with Δt ∝ h^(5/3) (Jiang & Shu 1996 §4).
    let ns = [20, 40, 80, 160];
    let errs = ns
        .iter()
        .map(|&n| sine_error(Scheme::weno5(), n, |h| 0.5 * h * (20.0 * h).powf(2.0 / 3.0)))
        .collect::<Result<Vec<_>, _>>()?;
    let p = slope(&ns, &errs);
    figures.push(ORDER_5.figure("weno5 ssp-rk3: L1 slope, dt ~ h^(5/3), N = 20..160", p));
    series.push(("weno5 ssp-rk3".into(), ns.to_vec(), errs, p));
    extras.plots.push(Plot {
        case: String::new(),
        file: "mesh-advection-orders-convergence.svg".into(),
        title: "Advection of sin 2πx, one period: L1 error against N".into(),
        x_label: "cells N".into(),
        panels: vec![convergence_panel("L1 error", &series)],
        caption: "Markers: measured L1 error; thin lines: the fitted power law N^-p.".into(),
    });
    Ok(figures)
}

fn upwind_diffusion(_mode: Mode, _extras: &mut Extras) -> Result<Vec<Figure>, String> {
    // Variance growth of an advected Gaussian: 2 D t, D = v h (1 − C)/2.
    let measure = |n: usize, c: f64| -> Result<f64, String> {
        let mesh = Mesh::<1>::unit(n).map_err(e)?;
        let mut adv = Advection::new(mesh, [1.0], Scheme::Upwind, P1D).map_err(e)?;
        let mut u = adv
            .field(|[x]| (-0.5 * ((x - 0.5) / 0.03).powi(2)).exp())
            .map_err(e)?;
        let h = 1.0 / n as f64;
        let var = |u: &Field<1>, centre: f64| {
            let (mut m0, mut m1, mut m2) = (0.0, 0.0, 0.0);
            for (i, w) in u.interior().iter().enumerate() {
                let mut d = (i as f64 + 0.5) * h - centre;
                d -= d.round();
                m0 += w;
                m1 += w * d;
                m2 += w * d * d;
            }
            m2 / m0 - (m1 / m0).powi(2)
        };
        let v0 = var(&u, 0.5);
        let dt = adv.dt(c).map_err(e)?;
        let steps = (0.3 / dt).round() as usize;
        for _ in 0..steps {
            adv.step(&mut u, dt).map_err(e)?;
        }
        let t = steps as f64 * dt;
        Ok((var(&u, 0.5 + t) - v0) / (2.0 * t) / (h * (1.0 - c) / 2.0))
    };
    let mut figures = Vec::new();
    for c in [0.1, 0.25, 0.5, 0.75, 0.9] {
        figures.push(UPWIND_D.figure(
            format!("measured D / (v h (1 - C)/2), C = {c}, N = 400"),
            measure(400, c)?,
        ));
    }
    // Halving h halves D: the ratio of normalised D at N = 800 and 400 is 1.
    figures.push(D_PROPORTIONAL.figure(
        "D(h/2) / D(h) * 2, C = 0.5",
        measure(800, 0.5)? / measure(400, 0.5)?,
    ));
    Ok(figures)
}

fn ftcs_instability(_mode: Mode, _extras: &mut Extras) -> Result<Vec<Figure>, String> {
    let mesh = Mesh::<1>::unit(100).map_err(e)?;
    let mut adv = Advection::new(mesh, [1.0], Scheme::Ftcs, P1D).map_err(e)?;
    let mut u = adv
        .field(|[x]| (-0.5 * ((x - 0.5) / 0.05).powi(2)).exp())
        .map_err(e)?;
    let dt = adv.dt(0.5).map_err(e)?;
    let mut steps = 0u64;
    let detected = loop {
        match adv.step(&mut u, dt) {
            Ok(()) => steps += 1,
            Err(MeshError::Unstable { .. }) => break true,
            Err(other) => return Err(other.to_string()),
        }
        if steps > 1_000_000 {
            break false;
        }
    };
    Ok(vec![
        FTCS.figure(
            "FTCS at C = 0.5 stopped by the instability check (1 = yes)",
            f64::from(u8::from(
                detected && u.interior().iter().all(|v| v.is_finite()),
            )),
        ),
        Figure::report(
            "FTCS steps before the growth limit (1e3 x max|u0|)",
            steps as f64,
            "growth of the least stable mode",
        ),
    ])
}

/// How a stability probe ended.
struct Probe {
    /// Bounded for the whole run.
    stable: bool,
    /// Unstable, but the run did not end in the instability error with a
    /// finite state (blown up silently, or NaN left behind).
    unclean: bool,
    /// max|u| at the end over max|u| at the start (∞ when stopped).
    growth: f64,
}

/// Whether `scheme` at Courant number `c` stays bounded for 4000 steps of a
/// smooth wave with 1e-6 noise (an error is the clean instability stop).
/// Smooth data keep WENO's weights near the linear ones, so its linear
/// stability limit is what is measured; the noise seeds every mode.
fn stable(scheme: Scheme, c: f64) -> Result<Probe, String> {
    let mesh = Mesh::<1>::unit(64).map_err(e)?;
    let mut adv = Advection::new(mesh, [1.0], scheme, P1D)
        .map_err(e)?
        .allow_unstable(true);
    let mut s = 12345u64;
    let values: Vec<f64> = (0..64)
        .map(|_| {
            s = s
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            (s >> 11) as f64 / (1u64 << 53) as f64
        })
        .enumerate()
        .map(|(i, r)| (TAU * (i as f64 + 0.5) / 64.0).sin() + 1e-6 * (r - 0.5))
        .collect();
    let mut u = Field::from_interior(mesh, scheme.ghosts(), &values).map_err(e)?;
    let u0 = u.max_abs();
    let dt = adv.dt(c).map_err(e)?;
    for _ in 0..4000 {
        match adv.step(&mut u, dt) {
            Ok(()) => {}
            Err(MeshError::Unstable { .. }) => {
                // The stop must leave a finite field behind.
                return Ok(Probe {
                    stable: false,
                    unclean: u.interior().iter().any(|v| !v.is_finite()),
                    growth: f64::INFINITY,
                });
            }
            Err(other) => return Err(other.to_string()),
        }
    }
    // Bounded: max|u| (1 at the start) may not have grown past 2.
    let growth = u.max_abs() / u0;
    let stable = growth < 2.0;
    Ok(Probe {
        stable,
        unclean: !stable && !growth.is_finite(),
        growth,
    })
}

/// Bisection for the largest stable parameter in [lo, hi] to `tol`;
/// `probe` says whether a value is stable. Returns the limit and every
/// probed (value, stable) pair.
fn bisect(
    mut lo: f64,
    mut hi: f64,
    tol: f64,
    mut probe: impl FnMut(f64) -> Result<bool, String>,
) -> Result<(f64, Vec<(f64, bool)>), String> {
    let mut probed = Vec::new();
    if !probe(lo)? {
        return Err(format!("unstable at the lower end {lo}"));
    }
    probed.push((lo, true));
    while hi - lo > tol {
        let mid = 0.5 * (lo + hi);
        let ok = probe(mid)?;
        probed.push((mid, ok));
        if ok {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    Ok((lo, probed))
}

/// Whether the Euler scheme at `cfl` keeps a periodic sound wave of
/// amplitude 1e-3 bounded for 1000 steps; `unclean` counts unstable runs
/// that did not end in the clean error.
fn euler_stable(scheme: EulerScheme, cfl: f64, unclean: &mut usize) -> Result<bool, String> {
    let n = 64;
    let mesh = Mesh::<1>::unit(n).map_err(e)?;
    let gamma = 1.4;
    let mut euler = Euler::new(mesh, gamma, scheme, [Boundary::Periodic]).map_err(e)?;
    let amp = 1e-3;
    // A right-going acoustic wave: δv = c δρ/ρ, δp = c² δρ.
    let c0 = 1.0;
    let mut s = euler
        .state(|[x]| {
            let d = amp * (TAU * x).sin();
            Primitive {
                rho: 1.0 + d,
                v: [c0 * d],
                p: 1.0 / gamma + c0 * c0 * d,
            }
        })
        .map_err(e)?;
    let dev = |s: &hydrokit_mesh::EulerState<1>| {
        s.primitives()
            .iter()
            .map(|w| (w.rho - 1.0).abs())
            .fold(0.0, f64::max)
    };
    let d0 = dev(&s);
    let dt = euler.dt(&s, cfl).map_err(e)?;
    for _ in 0..1000 {
        match euler.step(&mut s, dt) {
            Ok(()) => {}
            Err(MeshError::Unstable { .. }) | Err(MeshError::Positivity { .. }) => {
                if s.primitives()
                    .iter()
                    .any(|w| !(w.rho.is_finite() && w.p.is_finite()))
                {
                    *unclean += 1;
                }
                return Ok(false);
            }
            Err(other) => return Err(other.to_string()),
        }
    }
    let grown = dev(&s) / d0;
    if !grown.is_finite() {
        *unclean += 1;
    }
    Ok(grown < 2.0)
}

fn stability_limits(_mode: Mode, extras: &mut Extras) -> Result<Vec<Figure>, String> {
    let schemes: [(&str, Scheme, Tol); 5] = [
        ("upwind", Scheme::Upwind, VON_NEUMANN_1),
        ("lax-wendroff", Scheme::LaxWendroff, VON_NEUMANN_1),
        ("lax-friedrichs", Scheme::LaxFriedrichs, VON_NEUMANN_1),
        (
            "muscl-hancock-mc",
            Scheme::MusclHancock(Limiter::Mc),
            TVD_LIMIT,
        ),
        ("weno5 ssp-rk3", Scheme::weno5(), WENO_LIMIT),
    ];
    let mut figures = Vec::new();
    let (mut unstable_runs, mut unclean) = (0usize, 0usize);
    let mut curves = Vec::new();
    for (name, scheme, tol) in schemes {
        let (limit, _) = bisect(0.2, 3.0, 0.005, |c| {
            let p = stable(scheme, c)?;
            if !p.stable {
                unstable_runs += 1;
                unclean += usize::from(p.unclean);
            }
            Ok(p.stable)
        })
        .map_err(|m| format!("{name}: {m}"))?;
        figures.push(tol.figure(
            format!("{name}: largest stable C (bisection, 4000 steps)"),
            limit,
        ));
        // The stability curve: growth of max|u| over the run against C,
        // capped at 10 (an instability stop counts as the cap).
        let cs: Vec<f64> = (0..=24).map(|k| 0.2 + 0.075 * k as f64).collect();
        let growth = cs
            .iter()
            .map(|&c| stable(scheme, c).map(|p| p.growth.min(10.0)))
            .collect::<Result<Vec<_>, _>>()?;
        curves.push(Curve::new(name, cs, growth, Style::LineMarkers));
    }
    figures.push(WENO_LINEAR.figure(
        "linear upwind-5 + SSP-RK3: largest C with |G(theta)| <= 1 (von Neumann)",
        upwind5_rk3_limit(),
    ));
    // The Euler steppers on a sound wave, against their scene defaults.
    let euler_schemes = [
        ("euler hllc plm-mc van-leer", EulerScheme::default(), 0.8),
        (
            "euler hllc plm-mc ssp-rk2",
            EulerScheme {
                stepping: Stepping::Mol(MolIntegrator::SspRk2),
                ..EulerScheme::default()
            },
            0.5,
        ),
        (
            "euler hllc plm-mc ssp-rk3",
            EulerScheme {
                stepping: Stepping::Mol(MolIntegrator::SspRk3),
                ..EulerScheme::default()
            },
            0.5,
        ),
        (
            "euler godunov hllc",
            EulerScheme::godunov(RiemannSolver::Hllc),
            0.8,
        ),
    ];
    for (name, scheme, default) in euler_schemes {
        let mut euler_unclean = 0;
        let (limit, probed) = bisect(0.1, 3.0, 0.01, |c| {
            euler_stable(scheme, c, &mut euler_unclean)
        })
        .map_err(|m| format!("{name}: {m}"))?;
        unstable_runs += probed.iter().filter(|p| !p.1).count();
        unclean += euler_unclean;
        figures.push(Figure::report(
            format!("{name}: largest stable CFL (sound wave, 1000 steps)"),
            limit,
            "theory ~1 (Courant); MOL-MUSCL TVD only to 1/2",
        ));
        figures.push(EULER_DEFAULT_CFL.figure(
            format!("{name}: largest stable CFL / default {default}"),
            limit / default,
        ));
    }
    figures.push(Figure::report(
        "unstable runs met in the sweeps",
        unstable_runs as f64,
        "advection bisections and the Euler steppers",
    ));
    figures.push(CLEAN_STOP.figure(
        "of which did not end in the instability error with a finite state",
        unclean as f64,
    ));
    extras.plots.push(Plot {
        case: String::new(),
        file: "mesh-stability-limits-curves.svg".into(),
        title: "Advection stability: growth over 4000 steps".into(),
        x_label: "Courant number C".into(),
        panels: vec![Panel::new("max|u| / max|u0|", curves)
            .with_scales(Scale::Linear, Scale::Log)],
        caption: "max|u|/max|u0| after 4000 steps of a smooth wave plus 1e-6 noise on 64 cells, capped at 10 (10 marks a blow-up or an instability stop)."
            .into(),
    });
    Ok(figures)
}

/// The von Neumann limit of the linear fifth-order upwind scheme (WENO5's
/// linear weights) with SSP-RK3: bisection on max_θ |G| ≤ 1 with
/// G = 1 + z + z²/2 + z³/6, z = −C (1 − e^(−iθ)) F(θ).
fn upwind5_rk3_limit() -> f64 {
    let g_max = |c: f64| {
        (1..2000)
            .map(|k| {
                let t = std::f64::consts::PI * k as f64 / 2000.0;
                let e = |m: f64| (m * t).cos();
                let s = |m: f64| (m * t).sin();
                // F(θ) = (2e^{−2iθ} − 13e^{−iθ} + 47 + 27e^{iθ} − 3e^{2iθ})/60.
                let fr =
                    (2.0 * e(2.0) - 13.0 * e(1.0) + 47.0 + 27.0 * e(1.0) - 3.0 * e(2.0)) / 60.0;
                let fi = (-2.0 * s(2.0) + 13.0 * s(1.0) + 27.0 * s(1.0) - 3.0 * s(2.0)) / 60.0;
                // 1 − e^{−iθ} = (1 − cos θ) + i sin θ.
                let (ar, ai) = (1.0 - e(1.0), s(1.0));
                let (zr, zi) = (-c * (fr * ar - fi * ai), -c * (fr * ai + fi * ar));
                // G = 1 + z + z²/2 + z³/6.
                let (z2r, z2i) = (zr * zr - zi * zi, 2.0 * zr * zi);
                let (z3r, z3i) = (z2r * zr - z2i * zi, z2r * zi + z2i * zr);
                let (gr, gi) = (1.0 + zr + z2r / 2.0 + z3r / 6.0, zi + z2i / 2.0 + z3i / 6.0);
                gr.hypot(gi)
            })
            .fold(0.0, f64::max)
    };
    let (mut lo, mut hi) = (0.1, 3.0);
    while hi - lo > 1e-5 {
        let mid = 0.5 * (lo + hi);
        if g_max(mid) <= 1.0 + 1e-12 {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    lo
}

/// What one shock-tube run gives the tables: L1 errors of ρ, v and P, the
/// final profiles and the exact ones.
struct Tube {
    l1_rho: f64,
    l1_v: f64,
    l1_p: f64,
    x: Vec<f64>,
    rho: Vec<f64>,
    v: Vec<f64>,
    p: Vec<f64>,
}

fn tube(scheme: EulerScheme, n: usize, l: P1, r: P1, t: f64) -> Result<Tube, String> {
    let mesh = Mesh::<1>::unit(n).map_err(e)?;
    let mut euler = Euler::new(mesh, 1.4, scheme, [Boundary::Outflow]).map_err(e)?;
    let mut s = euler
        .state(|[x]| {
            let w = if x < 0.5 { l } else { r };
            Primitive {
                rho: w.rho,
                v: [w.u],
                p: w.p,
            }
        })
        .map_err(e)?;
    let cfl = if scheme.stepping == Stepping::VanLeer {
        0.8
    } else {
        0.5
    };
    euler.run(&mut s, 0.0, t, cfl).map_err(e)?;
    let exact = solve(l, r, 1.4).map_err(e)?;
    let h = 1.0 / n as f64;
    let w = s.primitives();
    let x: Vec<f64> = (0..n).map(|i| (i as f64 + 0.5) * h).collect();
    let ex: Vec<P1> = x.iter().map(|&xi| exact.sample((xi - 0.5) / t)).collect();
    let l1 = |f: &dyn Fn(usize) -> f64| (0..n).map(f).sum::<f64>() * h;
    Ok(Tube {
        l1_rho: l1(&|i| (w[i].rho - ex[i].rho).abs()),
        l1_v: l1(&|i| (w[i].v[0] - ex[i].u).abs()),
        l1_p: l1(&|i| (w[i].p - ex[i].p).abs()),
        rho: w.iter().map(|s| s.rho).collect(),
        v: w.iter().map(|s| s.v[0]).collect(),
        p: w.iter().map(|s| s.p).collect(),
        x,
    })
}

/// A run's profile for [`SodExact::profile_plot`]: label, x, ρ, v, P.
pub type Profile<'a> = (String, &'a [f64], &'a [f64], &'a [f64], &'a [f64]);

/// Sod's exact solution at t = 0.2 on [0, 1] (interface at ½): the
/// Riemann solution, the contact and shock positions.
pub struct SodExact {
    /// The exact Riemann solution.
    pub solution: hydrokit_exact::riemann::RiemannSolution,
    /// Star-region density right of the contact, and pressure.
    pub rho_star_right: f64,
    /// Star pressure.
    pub p_star: f64,
    /// Contact and shock positions at t.
    pub x_contact: f64,
    /// Shock position at t.
    pub x_shock: f64,
    /// The time.
    pub t: f64,
}

impl SodExact {
    /// γ = 1.4, (1, 0, 1 | 0.125, 0, 0.1), t = 0.2.
    pub fn new() -> Result<Self, String> {
        let t = 0.2;
        let solution = solve(P1::new(1.0, 0.0, 1.0), P1::new(0.125, 0.0, 0.1), 1.4).map_err(e)?;
        let star = solution.star().ok_or("no star state")?;
        let hydrokit_exact::riemann::Wave::Shock { speed } = solution.right_wave() else {
            return Err("Sod's right wave is not a shock".into());
        };
        Ok(Self {
            rho_star_right: star.rho_right,
            p_star: star.p,
            x_contact: 0.5 + star.u * t,
            x_shock: 0.5 + speed * t,
            solution,
            t,
        })
    }

    /// Indices of the points on the post-shock plateau, 0.03 clear of the
    /// contact and the shock.
    pub fn plateau(&self, x: &[f64]) -> Vec<usize> {
        (0..x.len())
            .filter(|&i| x[i] > self.x_contact + 0.03 && x[i] < self.x_shock - 0.03)
            .collect()
    }

    /// The profile figure: ρ, v, P of a run (markers) against exact (lines).
    pub fn profile_plot(&self, file: &str, title: &str, runs: &[Profile<'_>]) -> Plot {
        let fine: Vec<f64> = (0..=1000).map(|k| k as f64 / 1000.0).collect();
        let sample: Vec<P1> = fine
            .iter()
            .map(|&x| self.solution.sample((x - 0.5) / self.t))
            .collect();
        let pick = |k: usize| -> Vec<f64> {
            sample
                .iter()
                .map(|s| [s.rho, s.u, s.p][k])
                .collect::<Vec<f64>>()
        };
        let panels = ["density", "velocity", "pressure"]
            .iter()
            .enumerate()
            .map(|(k, label)| {
                let mut curves: Vec<Curve> = runs
                    .iter()
                    .map(|(name, x, rho, v, p)| {
                        let y = [rho, v, p][k];
                        Curve::new(name, x.to_vec(), y.to_vec(), Style::Markers)
                    })
                    .collect();
                curves.push(Curve::new("exact", fine.clone(), pick(k), Style::Line));
                Panel::new(label, curves)
            })
            .collect();
        Plot {
            case: String::new(),
            file: file.into(),
            title: title.into(),
            x_label: "x".into(),
            panels,
            caption: format!(
                "t = 0.2; exact Riemann solution (line), contact at x = {:.4}, shock at x = {:.4}.",
                self.x_contact, self.x_shock
            ),
        }
    }
}

fn sod_table(mode: Mode, extras: &mut Extras) -> Result<Vec<Figure>, String> {
    let ns: Vec<usize> = match mode {
        Mode::Quick => vec![128, 256, 512],
        Mode::Full => vec![128, 256, 512, 1024],
    };
    let sod = SodExact::new()?;
    let (l, r) = (P1::new(1.0, 0.0, 1.0), P1::new(0.125, 0.0, 0.1));
    let schemes = [
        ("hllc plm-mc van-leer (default)", EulerScheme::default()),
        (
            "exact plm-mc van-leer",
            EulerScheme {
                riemann: RiemannSolver::Exact,
                ..EulerScheme::default()
            },
        ),
        (
            "hlle plm-van-leer ssp-rk2",
            EulerScheme {
                riemann: RiemannSolver::Hlle,
                reconstruction: Reconstruction::Linear(Limiter::VanLeer),
                stepping: Stepping::Mol(MolIntegrator::SspRk2),
            },
        ),
        (
            "godunov hllc (first order)",
            EulerScheme::godunov(RiemannSolver::Hllc),
        ),
    ];
    let mut figures = Vec::new();
    let mut series = Vec::new();
    let mut profiles = Vec::new();
    for (k, (name, scheme)) in schemes.iter().enumerate() {
        let mut runs = ns
            .iter()
            .map(|&n| tube(*scheme, n, l, r, 0.2))
            .collect::<Result<Vec<_>, _>>()?;
        for (n, run) in ns.iter().zip(&runs) {
            let basis = "t = 0.2, exact Riemann solution";
            if k == 0 && *n == 128 {
                figures.push(ATHENA_SOD.figure(format!("{name}: L1 rho, N = {n}"), run.l1_rho));
            } else {
                figures.push(Figure::report(
                    format!("{name}: L1 rho, N = {n}"),
                    run.l1_rho,
                    basis,
                ));
            }
            figures.push(Figure::report(
                format!("{name}: L1 v, N = {n}"),
                run.l1_v,
                basis,
            ));
            figures.push(Figure::report(
                format!("{name}: L1 P, N = {n}"),
                run.l1_p,
                basis,
            ));
        }
        let errs: Vec<f64> = runs.iter().map(|r| r.l1_rho).collect();
        let p = slope(&ns, &errs);
        let tol = if k < 3 { SOD_SLOPE_2 } else { SOD_SLOPE_1 };
        figures.push(tol.figure(format!("{name}: fitted L1 rho slope"), p));
        series.push((name.to_string(), ns.clone(), errs, p));
        // The plateau at the coarsest resolution, where smearing is worst.
        let run = &runs[0];
        let inside = sod.plateau(&run.x);
        if inside.is_empty() {
            return Err(format!("{name}: no cells on the post-shock plateau"));
        }
        let mean = |v: &[f64]| inside.iter().map(|&i| v[i]).sum::<f64>() / inside.len() as f64;
        figures.push(PLATEAU.figure(
            format!("{name}: plateau rho / exact - 1, N = {}", ns[0]),
            mean(&run.rho) / sod.rho_star_right - 1.0,
        ));
        figures.push(PLATEAU.figure(
            format!("{name}: plateau P / exact - 1, N = {}", ns[0]),
            mean(&run.p) / sod.p_star - 1.0,
        ));
        figures.push(Figure::report(
            format!(
                "{name}: post-shock ringing max |rho/rho* - 1|, N = {}",
                ns[0]
            ),
            inside
                .iter()
                .map(|&i| (run.rho[i] / sod.rho_star_right - 1.0).abs())
                .fold(0.0, f64::max),
            "oscillation behind the shock",
        ));
        if k == 0 || k == 3 {
            profiles.push((name.to_string(), runs.swap_remove(0)));
        }
    }
    let runs: Vec<_> = profiles
        .iter()
        .map(|(name, t)| {
            (
                format!("{name}, N = {}", ns[0]),
                t.x.as_slice(),
                t.rho.as_slice(),
                t.v.as_slice(),
                t.p.as_slice(),
            )
        })
        .collect();
    extras.plots.push(sod.profile_plot(
        "mesh-sod-profile.svg",
        "Sod shock tube on the mesh, t = 0.2",
        &runs,
    ));
    extras.plots.push(Plot {
        case: String::new(),
        file: "mesh-sod-convergence.svg".into(),
        title: "Sod on the mesh: L1(ρ) against N".into(),
        x_label: "cells N".into(),
        panels: vec![convergence_panel("L1(rho)", &series)],
        caption: "Discontinuities bound the rate below 1 for every scheme.".into(),
    });
    Ok(figures)
}

fn toro_tests(_mode: Mode, _extras: &mut Extras) -> Result<Vec<Figure>, String> {
    let tests = [
        (P1::new(1.0, 0.0, 1.0), P1::new(0.125, 0.0, 0.1), 0.25),
        (P1::new(1.0, -2.0, 0.4), P1::new(1.0, 2.0, 0.4), 0.15),
        (P1::new(1.0, 0.0, 1000.0), P1::new(1.0, 0.0, 0.01), 0.012),
        (P1::new(1.0, 0.0, 0.01), P1::new(1.0, 0.0, 100.0), 0.035),
        (
            P1::new(5.99924, 19.5975, 460.894),
            P1::new(5.99242, -6.19633, 46.0950),
            0.035,
        ),
    ];
    let mut figures = Vec::new();
    for (k, (l, r, t)) in tests.iter().enumerate() {
        let err = tube(EulerScheme::default(), 200, *l, *r, *t)?;
        figures.push(TORO.figure(
            format!(
                "Toro test {}: L1(rho)/rho_max, 200 cells, default scheme",
                k + 1
            ),
            err.l1_rho / l.rho.max(r.rho),
        ));
    }
    Ok(figures)
}

fn sedov_2d(mode: Mode, _extras: &mut Extras) -> Result<Vec<Figure>, String> {
    // A quadrant of the blast with reflecting symmetry walls: n² cells on
    // [0, ½]² are the (2n)² blast on [−½, ½]².
    let n = match mode {
        Mode::Quick => 128,
        Mode::Full => 256,
    };
    let h = 0.5 / n as f64;
    let gamma = 1.4;
    let mesh = Mesh::<2>::new([n, n], [0.0; 2], [0.5; 2]).map_err(e)?;
    let mut euler = Euler::new(
        mesh,
        gamma,
        EulerScheme::default(),
        [Boundary::Reflecting; 2],
    )
    .map_err(e)?
    .positivity_fallback(true);
    let r0 = 3.5 * h * (n as f64 / 128.0);
    let inside = |x: f64, y: f64| (x * x + y * y).sqrt() < r0;
    let count = (0..mesh.cells())
        .filter(|&k| {
            let [x, y] = mesh.centre(mesh.unflatten(k));
            inside(x, y)
        })
        .count();
    let p_blast = (gamma - 1.0) * 0.25 / (count as f64 * h * h);
    let mut s = euler
        .state(|[x, y]| Primitive {
            rho: 1.0,
            v: [0.0; 2],
            p: if inside(x, y) { p_blast } else { 1e-5 },
        })
        .map_err(e)?;
    let e0 = s.totals().energy;
    let t = 0.08;
    euler.run(&mut s, 0.0, t, 0.8).map_err(e)?;
    let bins = n * 2;
    let (mut sum, mut num) = (vec![0.0; bins], vec![0usize; bins]);
    for k in 0..mesh.cells() {
        let idx = mesh.unflatten(k);
        let [x, y] = mesh.centre(idx);
        let b = ((x * x + y * y).sqrt() / (0.5 * h)) as usize;
        if b < bins {
            sum[b] += s.primitive(idx).rho;
            num[b] += 1;
        }
    }
    let prof: Vec<(f64, f64)> = (0..bins)
        .filter(|&b| num[b] > 0)
        .map(|b| ((b as f64 + 0.5) * 0.5 * h, sum[b] / num[b] as f64))
        .collect();
    let peak = prof.iter().map(|p| p.1).fold(0.0, f64::max);
    let half = 0.5 * (1.0 + (gamma + 1.0) / (gamma - 1.0));
    let k = prof
        .iter()
        .rposition(|p| p.1 >= half)
        .ok_or("no shock found")?;
    let (a, b) = (prof[k], prof[k + 1]);
    let r_shock = a.0 + (a.1 - half) / (a.1 - b.1) * (b.0 - a.0);
    let r_exact = Sedov::new(2, gamma, 1.0, 1.0)
        .map_err(e)?
        .shock_radius(t)
        .map_err(e)?;
    Ok(vec![
        SEDOV_RADIUS.figure(
            format!("R_shock / R(t) - 1, {}^2 equivalent, t = {t}", 2 * n),
            r_shock / r_exact - 1.0,
        ),
        Figure::report(
            "peak density / strong-shock value 6",
            peak / 6.0,
            "smeared over a few cells",
        ),
        ROUND_OFF_ENERGY.figure(
            "|total energy relative change|",
            ((s.totals().energy - e0) / e0).abs(),
        ),
        Figure::report(
            "cells repaired by the positivity fallback",
            euler.fallback_cells() as f64,
            "first-order HLLE on the faces of those cells",
        ),
    ])
}
