//! Sedov–Taylor blast against published constants, its own energy and the
//! strong-shock jump conditions.

mod common;

use hydrokit_exact::sedov::Sedov;
use std::f64::consts::PI;

/// ∫ (½ρv² + P/(γ−1)) dV of the profile at time t, dV = σ_d r^(d−1) dr,
/// by composite 16-point Gauss–Legendre on 400 panels of [0, R] (the
/// profile is smooth inside the shock; the rule is exact to degree 31 per
/// panel, and the result changes by < 1e-12 when the panels are doubled).
fn energy_of_profile(s: &Sedov, t: f64) -> f64 {
    let d = s.dimension();
    let gamma = s.gamma();
    let big_r = s.shock_radius(t).unwrap();
    let sigma = [2.0, 2.0 * PI, 4.0 * PI][d - 1];
    let f = |r: f64| {
        let w = s.profile(r, t).unwrap();
        (0.5 * w.rho * w.v * w.v + w.p / (gamma - 1.0)) * sigma * r.powi(d as i32 - 1)
    };
    common::integrate(f, 0.0, big_r, 400, 16)
}

/// The profile's energy integral reproduces E to 1e-6 relative for every
/// geometry and several γ, at two times and with E, ρ0 ≠ 1.
#[test]
fn energy_integral_reproduces_e() {
    for d in 1..=3 {
        for gamma in [1.1, 1.4, 5.0 / 3.0, 3.0] {
            let (e, rho0) = (2.5, 0.7);
            let s = Sedov::new(d, gamma, e, rho0).unwrap();
            for t in [0.3, 1.7] {
                let err = (energy_of_profile(&s, t) / e - 1.0).abs();
                println!("d = {d}, gamma = {gamma:.4}: xi0 = {:.7}, alpha = {:.7}, energy error {err:.2e}", s.xi0(), s.alpha());
                assert!(
                    err < 1e-6,
                    "d {d} gamma {gamma} t {t}: relative energy error {err}"
                );
            }
        }
    }
}

/// ξ0 and α against published figures:
/// * Kamm (2000, LA-UR-00-6055) / ExactPack's standard spherical γ = 1.4
///   case: E = 0.851072 puts the shock at R = 1 at t = 1 (ρ0 = 1), i.e.
///   α = 0.851072 (6 digits);
/// * the same source's cylindrical and planar cases, E = 0.311357 and
///   0.0673185 for R = 0.75 and 0.5 at t = 1 (planar: Kamm integrates one
///   half, dV = dr). This crate reproduces R = 0.749993 and 0.499940: the
///   published E carry 6 digits but give R only to 1e-5 and 1.2e-4 relative
///   (α differs by 3.4e-5 and 3.6e-4), while the spherical case agrees to
///   all 6 digits; the planar and cylindrical profiles are checked
///   independently against the Euler equations in `profile_satisfies_euler`.
///   The asserted bounds are those differences rounded up (2e-5, 2e-4);
/// * ξ0 ≈ 1.033 (3-D, γ = 1.4) and ≈ 1.152 (3-D, γ = 5/3), the commonly
///   quoted values (e.g. Sedov 1959, ch. IV table; Kamm & Timmes 2007), to
///   their 4 digits.
#[test]
fn xi0_against_published_values() {
    let s3 = Sedov::new(3, 1.4, 1.0, 1.0).unwrap();
    assert!(
        (s3.alpha() / 0.851072 - 1.0).abs() < 1e-6,
        "alpha = {}",
        s3.alpha()
    );
    assert!((s3.xi0() - 1.033).abs() < 5e-4, "xi0 = {}", s3.xi0());
    let s3 = Sedov::new(3, 5.0 / 3.0, 1.0, 1.0).unwrap();
    assert!((s3.xi0() - 1.152).abs() < 5e-4, "xi0 = {}", s3.xi0());
    let r = Sedov::new(3, 1.4, 0.851072, 1.0)
        .unwrap()
        .shock_radius(1.0)
        .unwrap();
    assert!((r - 1.0).abs() < 1e-6, "R = {r}");
    let r = Sedov::new(2, 1.4, 0.311357, 1.0)
        .unwrap()
        .shock_radius(1.0)
        .unwrap();
    assert!((r / 0.75 - 1.0).abs() < 2e-5, "R = {r}");
    // Whole-slab energy is twice Kamm's half-space energy.
    let r = Sedov::new(1, 1.4, 2.0 * 0.0673185, 1.0)
        .unwrap()
        .shock_radius(1.0)
        .unwrap();
    assert!((r / 0.5 - 1.0).abs() < 2e-4, "R = {r}");
}

/// α against an independent high-precision computation: the full
/// three-variable similarity system (continuity, momentum, entropy, Z
/// carried as a variable, no energy-integral reduction) integrated with
/// mpmath's Taylor-series ODE solver at 30 digits to ξ = e^-8 plus the
/// centre tail. That reference is good to ~1e-12 (tail truncation); this
/// crate's RK4 table claims 1e-9.
#[test]
fn alpha_against_independent_high_precision_integration() {
    let reference = [
        (1, 1.4, 1.077_485_584_735_05),
        (2, 1.4, 0.984_074_016_880_045),
        (3, 1.4, 0.851_071_854_758_229),
        (1, 5.0 / 3.0, 0.602_935_237_919_945),
        (2, 5.0 / 3.0, 0.564_283_436_898_998),
        (3, 5.0 / 3.0, 0.493_590_149_582_568),
    ];
    for (d, gamma, alpha) in reference {
        let s = Sedov::new(d, gamma, 1.0, 1.0).unwrap();
        let err = (s.alpha() / alpha - 1.0).abs();
        println!(
            "d = {d}, gamma = {gamma:.4}: alpha = {:.12}, xi0 = {:.8}, rel. error {err:.1e}",
            s.alpha(),
            s.xi0()
        );
        assert!(err < 1e-9, "d {d} gamma {gamma}: {} vs {alpha}", s.alpha());
    }
}

/// Just behind the shock the profile is the strong-shock Rankine–Hugoniot
/// state: ρ2 = ρ0 (γ+1)/(γ−1), v2 = 2Ṙ/(γ+1), P2 = 2ρ0Ṙ²/(γ+1)
/// (Zel'dovich & Raizer 1967, eq. 1.112); at r − R = 1e-9 R the profile
/// slope (|d ln ρ/d ln r| ≤ 3d/(γ−1) ≈ 25) allows a 1e-7 relative change.
#[test]
fn post_shock_state_is_strong_shock_rankine_hugoniot() {
    for d in 1..=3 {
        for gamma in [1.2, 1.4, 5.0 / 3.0, 2.5] {
            let (e, rho0, t) = (3.0, 0.5, 0.8);
            let s = Sedov::new(d, gamma, e, rho0).unwrap();
            let big_r = s.shock_radius(t).unwrap();
            let r_dot = s.shock_speed(t).unwrap();
            assert!((r_dot - 2.0 / (d as f64 + 2.0) * big_r / t).abs() < 1e-14 * r_dot);
            let w = s.profile(big_r * (1.0 - 1e-9), t).unwrap();
            let rho2 = rho0 * (gamma + 1.0) / (gamma - 1.0);
            let v2 = 2.0 * r_dot / (gamma + 1.0);
            let p2 = 2.0 * rho0 * r_dot * r_dot / (gamma + 1.0);
            for (a, b, what) in [(w.rho, rho2, "rho"), (w.v, v2, "v"), (w.p, p2, "p")] {
                assert!(
                    (a / b - 1.0).abs() < 1e-7,
                    "d {d} gamma {gamma} {what}: {a} vs {b}"
                );
            }
            // Ahead: undisturbed.
            let w = s.profile(big_r * (1.0 + 1e-12), t).unwrap();
            assert_eq!((w.rho, w.v, w.p), (rho0, 0.0, 0.0));
        }
    }
}

/// Centre: ρ → 0, v → 0, P → finite; v/r → Ṙ/(γR) (u = r/(γ t)·n(d+2)/2,
/// the centre asymptotics U → ξ/γ); density decreasing inward.
#[test]
fn centre_limit_and_monotone_density() {
    for d in 1..=3 {
        let s = Sedov::new(d, 1.4, 1.0, 1.0).unwrap();
        let t = 1.0;
        let big_r = s.shock_radius(t).unwrap();
        let c = s.profile(0.0, t).unwrap();
        assert_eq!(c.rho, 0.0);
        assert_eq!(c.v, 0.0);
        assert!(c.p > 0.0 && c.p.is_finite());
        let near = s.profile(1e-6 * big_r, t).unwrap();
        assert!((near.p / c.p - 1.0).abs() < 1e-9);
        let slope = near.v / (1e-6 * big_r);
        let expect = s.shock_speed(t).unwrap() / (1.4 * big_r);
        assert!((slope / expect - 1.0).abs() < 1e-9, "{slope} vs {expect}");
        let mut prev = 0.0;
        for k in 1..=2000 {
            let w = s.profile(big_r * k as f64 / 2000.0, t).unwrap();
            assert!(w.rho >= prev && w.rho.is_finite() && w.p.is_finite());
            prev = w.rho;
        }
    }
}

/// Construction cost (one RK4 table), reported; it must stay well under a
/// second even in an unoptimised build.
#[test]
fn construction_is_cheap() {
    let start = std::time::Instant::now();
    for d in 1..=3 {
        let _ = Sedov::new(d, 1.4, 1.0, 1.0).unwrap();
    }
    let per = start.elapsed().as_secs_f64() / 3.0;
    println!("Sedov::new: {:.2} ms per construction", per * 1e3);
    assert!(per < 1.0);
}

#[test]
fn invalid_input_is_an_error() {
    assert_eq!(
        Sedov::new(4, 1.4, 1.0, 1.0).unwrap_err().to_string(),
        "invalid dimension d = 4: must be 1, 2 or 3"
    );
    assert!(Sedov::new(3, 1.0, 1.0, 1.0).is_err());
    // γ just above 1 would need billions of integration steps: refused
    // (it used to abort on a 150 GB allocation).
    let e = Sedov::new(2, 1.000_000_1, 1.0, 1.0)
        .unwrap_err()
        .to_string();
    assert!(
        e.starts_with("invalid gamma = 1.0000001: must be far enough above 1"),
        "{e}"
    );
    assert!(Sedov::new(3, 1.01, 1.0, 1.0).is_ok());
    assert!(Sedov::new(3, 1.4, -1.0, 1.0)
        .unwrap_err()
        .to_string()
        .contains("e = -1"));
    assert!(Sedov::new(3, 1.4, 1.0, 0.0).is_err());
    let s = Sedov::new(3, 1.4, 1.0, 1.0).unwrap();
    assert!(s
        .profile(0.5, 0.0)
        .unwrap_err()
        .to_string()
        .contains("t = 0"));
    assert!(s.profile(-0.5, 1.0).is_err());
}

/// The profile satisfies the Euler equations in d-dimensional radial
/// symmetry (continuity, momentum, entropy), checked by fourth-order
/// centred differences in r and t with step δ = 1e-3 (of R and t):
/// truncation O(δ⁴) ≈ 1e-10 relative; round-off ~1e-16/δ ≈ 1e-13, times
/// 1/ρ in the pressure-gradient term where ρ ∝ ξ^(d/(γ−1)) is small near
/// the centre (≤ 1e-8 relative at ξ = 0.2). Residuals must be < 1e-6 of the
/// largest term. This tests the similarity equations themselves, not only
/// their integration.
#[test]
fn profile_satisfies_euler() {
    use hydrokit_exact::RadialState;
    fn ddx(f: impl Fn(f64) -> f64, x: f64, h: f64) -> f64 {
        (8.0 * (f(x + h) - f(x - h)) - (f(x + 2.0 * h) - f(x - 2.0 * h))) / (12.0 * h)
    }
    for d in 1..=3 {
        for gamma in [1.4, 5.0 / 3.0] {
            let s = Sedov::new(d, gamma, 1.3, 0.9).unwrap();
            let t = 1.0;
            let big_r = s.shock_radius(t).unwrap();
            let dm1 = d as f64 - 1.0;
            let w = |r: f64, t: f64| -> RadialState { s.profile(r, t).unwrap() };
            let a = |w: RadialState| (w.p / w.rho.powf(gamma)).ln();
            for xi in [0.2, 0.5, 0.8, 0.95] {
                let r = xi * big_r;
                let (hr, ht) = (1e-3 * big_r, 1e-3 * t);
                let c = w(r, t);
                let cont = [
                    ddx(|t| w(r, t).rho, t, ht),
                    ddx(|r| w(r, t).rho * w(r, t).v, r, hr),
                    dm1 * c.rho * c.v / r,
                ];
                let mom = [
                    ddx(|t| w(r, t).v, t, ht),
                    c.v * ddx(|r| w(r, t).v, r, hr),
                    ddx(|r| w(r, t).p, r, hr) / c.rho,
                ];
                let ent = [ddx(|t| a(w(r, t)), t, ht), c.v * ddx(|r| a(w(r, t)), r, hr)];
                for (name, terms) in [
                    ("continuity", &cont[..]),
                    ("momentum", &mom[..]),
                    ("entropy", &ent[..]),
                ] {
                    let res: f64 = terms.iter().sum();
                    let scale = terms.iter().fold(0.0f64, |m, x| m.max(x.abs()));
                    assert!(
                        res.abs() < 1e-6 * scale,
                        "d {d} gamma {gamma} xi {xi} {name}: residual {res:e}, scale {scale:e}"
                    );
                }
            }
        }
    }
}

/// The profile holds the swept-up mass: ∫ρ dV over the blast equals
/// ρ0 V(R) to 1e-6 for every geometry (the density profile is checked by
/// the energy integral only through ρv²; this checks ρ itself, which the
/// Lagrangian shock radius of `cargo xtask verify` integrates).
#[test]
fn mass_integral_is_the_swept_up_mass() {
    for d in 1..=3 {
        for gamma in [1.4, 5.0 / 3.0] {
            let s = Sedov::new(d, gamma, 1.0, 1.0).unwrap();
            let t = 0.03;
            let big_r = s.shock_radius(t).unwrap();
            let sigma = [2.0, 2.0 * PI, 4.0 * PI][d - 1];
            let mass = common::integrate(
                |r| s.profile(r, t).unwrap().rho * sigma * r.powi(d as i32 - 1),
                0.0,
                big_r,
                400,
                16,
            );
            let swept = sigma * big_r.powi(d as i32) / d as f64;
            let moment = common::integrate(
                |r| (s.profile(r, t).unwrap().rho - 1.0) * r * sigma * r.powi(d as i32 - 1),
                0.0,
                big_r,
                400,
                16,
            ) / big_r.powi(d as i32 + 1);
            println!("d = {d}, gamma = {gamma:.4}: mass / swept-up = {:.9}, moment / R^(d+1) = {moment:.6}", mass / swept);
            assert!(
                (mass / swept - 1.0).abs() < 1e-6,
                "d {d} gamma {gamma}: {}",
                mass / swept
            );
        }
    }
}
