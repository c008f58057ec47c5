//! Particle initial conditions for the built-in SPH scenes.
//!
//! 2-D and 3-D scenes place their particles on a [`Lattice`]: by default a
//! cubic lattice whose points are displaced by a deterministic
//! pseudo-random 5% of the spacing (enough to break the lattice's alignment
//! with the axes, which a shock would otherwise pick up, without a
//! relaxation run; the uniform box defaults to the plain cubic lattice),
//! or, with `initial.lattice = "glass"`, a glass relaxed by
//! [`hydrokit_sph::relax_glass`] on a periodic tile with the scene's kernel
//! and η and copied over the region ([`hydrokit_sph::tile_glass`]). Either
//! way the particles have the lattice's number density, and each
//! generator then sets masses, velocities and pressures from the positions
//! in the same way. The 1-D shock tube uses equal-mass particles whose
//! spacing makes the density jump (Price 2012, §5.1), so no particle
//! carries a mass discontinuity.

use crate::input::{file_format, position_location, read_particles, InputError, Thermal};
use crate::scene::{Initial, Lattice, TubeState};
use hydrokit_exact::gresho::GreshoChan;
use hydrokit_grid::SimBox;
use hydrokit_kernel::Kernel;
use hydrokit_sph::{glass_tile_side, relax_glass, tile_glass, GlassConfig};
use nalgebra::SVector;
use std::path::Path;

/// Particle positions, velocities, masses and the intended density and
/// pressure per particle (from which the thermal variable is set), with
/// the box and an initial smoothing length.
#[derive(Debug, Clone)]
pub struct ParticleSetup<const D: usize> {
    /// Positions.
    pub x: Vec<SVector<f64, D>>,
    /// Velocities.
    pub v: Vec<SVector<f64, D>>,
    /// Masses.
    pub m: Vec<f64>,
    /// Intended density at each particle.
    pub rho: Vec<f64>,
    /// Intended pressure at each particle.
    pub p: Vec<f64>,
    /// Initial smoothing length guess (η times the local spacing).
    pub h: Vec<f64>,
    /// The box.
    pub simbox: SimBox<D>,
}

/// Relative displacement of lattice points (of the spacing).
pub const LATTICE_JITTER: f64 = 0.05;

/// `n` points per axis on [lo, hi]^D: cell centres, jittered.
fn lattice<const D: usize>(n: usize, lo: f64, hi: f64, jitter: f64) -> Vec<SVector<f64, D>> {
    let dx = (hi - lo) / n as f64;
    let total = n.pow(D as u32);
    let mut rng = hydrokit_sph::SplitMix(0x5EED_0000 + D as u64);
    (0..total)
        .map(|k| {
            let mut rest = k;
            SVector::<f64, D>::from_fn(|_, _| {
                let i = rest % n;
                rest /= n;
                lo + (i as f64 + 0.5 + jitter * (rng.next_f64() - 0.5)) * dx
            })
        })
        .collect()
}

/// `n` points per axis on [lo, hi]^D arranged as `kind`: the cubic
/// lattice's cell centres, jittered or not, or a glass relaxed with
/// `kernel` and `eta` on the largest periodic tile of at most 4096
/// particles that divides `n` ([`glass_tile_side`]) and copied over the
/// region.
fn positions<K: Kernel<D>, const D: usize>(
    kind: Lattice,
    n: usize,
    lo: f64,
    hi: f64,
    kernel: &K,
    eta: f64,
) -> Result<Vec<SVector<f64, D>>, String> {
    match kind {
        Lattice::Cubic => Ok(lattice::<D>(n, lo, hi, 0.0)),
        Lattice::Jittered => Ok(lattice::<D>(n, lo, hi, LATTICE_JITTER)),
        Lattice::Glass => {
            let glass = |e: hydrokit_sph::SphError| format!("initial.lattice = \"glass\": {e}");
            let side = glass_tile_side(n, D).map_err(glass)?;
            let (tile, _) =
                relax_glass::<K, D>(kernel, side, eta, &GlassConfig::default()).map_err(glass)?;
            tile_glass(&tile, side, n, lo, hi).map_err(glass)
        }
    }
}

/// Builds the particles of a scene's initial conditions; a glass is
/// relaxed with `kernel` and `eta`.
pub fn particles<K: Kernel<D>, const D: usize>(
    initial: &Initial,
    gamma: f64,
    kernel: &K,
    eta: f64,
) -> Result<ParticleSetup<D>, String> {
    let lattice_setup = |kind: Option<Lattice>, n: usize, lo: f64, hi: f64, periodic: bool| {
        let kind = kind.unwrap_or(Lattice::Jittered);
        let x = positions::<K, D>(kind, n, lo, hi, kernel, eta)?;
        let dx = (hi - lo) / n as f64;
        let simbox = if periodic {
            SimBox::periodic([lo; D], [hi; D])
        } else {
            Ok(SimBox::open())
        }
        .map_err(|e| e.to_string())?;
        Ok::<_, String>((x, dx, simbox))
    };
    match *initial {
        Initial::ShockTube {
            left,
            right,
            x0,
            resolution,
        } => {
            if D != 1 {
                return Err("the shock tube is 1-D".into());
            }
            shock_tube(left, right, x0, resolution, eta)
        }
        Initial::Sedov {
            energy,
            rho,
            p_ambient,
            lattice,
            resolution,
        } => {
            let (x, dx, simbox) = lattice_setup(lattice, resolution, -0.5, 0.5, true)?;
            let n = x.len();
            let m = rho * dx.powi(D as i32);
            // Top-hat deposit in the particles within 2 spacings of the
            // centre: P = (γ−1) ρ u with u = E/(N_inj m).
            let r_inj = 2.0 * dx;
            let inside: Vec<bool> = x.iter().map(|xi| xi.norm() < r_inj).collect();
            let n_inj = inside.iter().filter(|&&b| b).count().max(1);
            let u_blast = energy / (n_inj as f64 * m);
            let p: Vec<f64> = inside
                .iter()
                .map(|&b| {
                    if b {
                        (gamma - 1.0) * rho * u_blast
                    } else {
                        p_ambient
                    }
                })
                .collect();
            Ok(ParticleSetup {
                v: vec![SVector::zeros(); n],
                m: vec![m; n],
                rho: vec![rho; n],
                p,
                h: vec![eta * dx; n],
                x,
                simbox,
            })
        }
        Initial::Noh {
            rho,
            speed,
            lattice,
            resolution,
        } => {
            // A periodic glass tile serves the open box too: its copies
            // meet without seams, and the box's edges are free either way.
            let (x, dx, simbox) = lattice_setup(lattice, resolution, -1.0, 1.0, false)?;
            let n = x.len();
            let v = x
                .iter()
                .map(|xi| {
                    let r = xi.norm();
                    if r > 0.0 {
                        -speed * xi / r
                    } else {
                        SVector::zeros()
                    }
                })
                .collect();
            // Cold gas: a pressure 1e-6 of the inflow ram pressure.
            Ok(ParticleSetup {
                v,
                m: vec![rho * dx.powi(D as i32); n],
                rho: vec![rho; n],
                p: vec![1e-6 * rho * speed * speed; n],
                h: vec![eta * dx; n],
                x,
                simbox,
            })
        }
        Initial::Gresho {
            lattice,
            resolution,
        } => {
            let (x, dx, simbox) = lattice_setup(lattice, resolution, 0.0, 1.0, true)?;
            let n = x.len();
            let vortex = GreshoChan::default();
            let mut v = Vec::with_capacity(n);
            let mut p = Vec::with_capacity(n);
            for xi in &x {
                let s = vortex.state(xi[0], xi[1]);
                v.push(SVector::<f64, D>::from_fn(
                    |k, _| if k == 0 { s.vx } else { s.vy },
                ));
                p.push(s.p);
            }
            Ok(ParticleSetup {
                v,
                m: vec![dx.powi(D as i32); n],
                rho: vec![1.0; n],
                p,
                h: vec![eta * dx; n],
                x,
                simbox,
            })
        }
        Initial::KelvinHelmholtz {
            rho_band,
            rho_outer,
            shear,
            pressure,
            smoothing,
            amplitude,
            lattice,
            resolution,
        } => {
            // One arrangement for both densities, as on the lattice: the
            // number density is uniform and the band's density comes from
            // the masses, m = ρ(y) dx^d, so a glass serves both layers.
            let (x, dx, simbox) = lattice_setup(lattice, resolution, 0.0, 1.0, true)?;
            // McNally, Lyra & Passy (2012) eqs. 1–4: outer (1) at +U/2, band
            // (2) at −U/2, smoothed over Δ.
            let (r1, r2, u1, u2) = (rho_outer, rho_band, 0.5 * shear, -0.5 * shear);
            let (rm, um) = (0.5 * (r1 - r2), 0.5 * (u1 - u2));
            let profile = |y: f64, a: f64, b: f64, m: f64| kh_profile(y, a, b, m, smoothing);
            let n = x.len();
            let area = dx.powi(D as i32);
            let mut m = Vec::with_capacity(n);
            let mut rho = Vec::with_capacity(n);
            let mut v = Vec::with_capacity(n);
            for xi in &x {
                let y = xi[1];
                let r = profile(y, r1, r2, rm);
                rho.push(r);
                m.push(r * area);
                let vx = profile(y, u1, u2, um);
                let vy = amplitude * (4.0 * std::f64::consts::PI * xi[0]).sin();
                v.push(SVector::<f64, D>::from_fn(
                    |k, _| if k == 0 { vx } else { vy },
                ));
            }
            Ok(ParticleSetup {
                v,
                m,
                rho,
                p: vec![pressure; n],
                h: vec![eta * dx; n],
                x,
                simbox,
            })
        }
        Initial::UniformBox {
            rho,
            p,
            lattice: kind,
            resolution,
        } => {
            let x = positions::<K, D>(kind, resolution, 0.0, 1.0, kernel, eta)?;
            let dx = 1.0 / resolution as f64;
            let simbox = SimBox::periodic([0.0; D], [1.0; D]).map_err(|e| e.to_string())?;
            let n = x.len();
            Ok(ParticleSetup {
                v: vec![SVector::zeros(); n],
                m: vec![rho * dx.powi(D as i32); n],
                rho: vec![rho; n],
                p: vec![p; n],
                h: vec![eta * dx; n],
                x,
                simbox,
            })
        }
        Initial::IsentropicCompression {
            rho,
            p,
            amplitude,
            resolution,
        } => {
            if D != 1 {
                return Err("the isentropic compression is 1-D".into());
            }
            // Equal masses placed by inverting the mass coordinate of
            // ρ0 (1 + a sin 2πx) on [0, 1): M(x) = x + a (1 − cos 2πx)/(2π).
            let tau = std::f64::consts::TAU;
            let n = resolution;
            let c = (gamma * p / rho).sqrt();
            let mut x = Vec::with_capacity(n);
            let mut v = Vec::with_capacity(n);
            let mut rs = Vec::with_capacity(n);
            let mut ps = Vec::with_capacity(n);
            for k in 0..n {
                let target = (k as f64 + 0.5) / n as f64;
                let mut xi = target;
                for _ in 0..50 {
                    let f = xi + amplitude * (1.0 - (tau * xi).cos()) / tau - target;
                    let df = 1.0 + amplitude * (tau * xi).sin();
                    xi -= f / df;
                }
                let s = (tau * xi).sin();
                let r = rho * (1.0 + amplitude * s);
                x.push(SVector::<f64, D>::from_element(xi));
                // A right-moving simple wave to first order: δv = c δρ/ρ.
                v.push(SVector::<f64, D>::from_element(c * amplitude * s));
                rs.push(r);
                ps.push(p * (r / rho).powf(gamma));
            }
            let simbox = SimBox::periodic([0.0; D], [1.0; D]).map_err(|e| e.to_string())?;
            Ok(ParticleSetup {
                h: vec![eta / n as f64; n],
                m: vec![rho / n as f64; n],
                rho: rs,
                p: ps,
                x,
                v,
                simbox,
            })
        }
        Initial::Advection { .. } | Initial::HeatDiffusion { .. } => {
            Err("advection and heat diffusion are mesh scenes".into())
        }
        Initial::File { .. } => Err("file initial conditions are read by file_particles".into()),
    }
}

/// Particles read from a file, with what the built-in generators do not
/// give: the thermal variable as the file has it (converted by the
/// pipeline once it knows the SPH density) and the file's particle IDs.
#[derive(Debug, Clone)]
pub struct FileParticles<const D: usize> {
    /// Positions, velocities, masses, smoothing lengths and box (the
    /// intended density and pressure are empty).
    pub setup: ParticleSetup<D>,
    /// The thermal variable per particle.
    pub thermal: Thermal,
    /// The file's particle IDs, if it has them.
    pub ids: Option<Vec<u64>>,
}

/// Reads `initial = { generator = "file", ... }` for a `D`-D SPH scene.
///
/// The box is the scene's `box` (from `origin`, by default 0), else the
/// file's `BoxSize` from 0; it is periodic as the scene's `periodic` says,
/// else when the scene gives a box, else as the file says, else whenever
/// the file has a box. A particle outside a periodic box [0, L) is an error
/// naming its row. Without smoothing lengths in the file, each particle's
/// first guess is η (V/N)^(1/d) over the box's volume (the particles'
/// bounding box when open), which the h–ρ iteration then converges.
/// `swift_h_per_h` converts an HDF5 file's SWIFT smoothing lengths.
pub fn file_particles<const D: usize>(
    initial: &Initial,
    eta: f64,
    swift_h_per_h: f64,
) -> Result<FileParticles<D>, String> {
    let Initial::File {
        path,
        format,
        box_size,
        origin,
        periodic,
        ..
    } = initial
    else {
        return Err("not a file generator".into());
    };
    let path = Path::new(path);
    let kind = file_format(path, *format).map_err(|e| e.to_string())?;
    let data = read_particles(path, kind, D, swift_h_per_h).map_err(|e| e.to_string())?;
    let n = data.len();
    let from_file = box_size.is_none() && data.box_size.is_some();
    let lengths = box_size.clone().or(data.box_size.clone());
    let periodic = periodic
        .or(box_size.is_some().then_some(true))
        .or(data.periodic)
        .unwrap_or(lengths.is_some());
    let mut lo = [0.0; D];
    if let Some(o) = origin {
        lo.copy_from_slice(&o[..D]);
    }
    let x: Vec<SVector<f64, D>> = (0..n)
        .map(|k| SVector::<f64, D>::from_fn(|a, _| data.x[k * D + a]))
        .collect();
    let v: Vec<SVector<f64, D>> = (0..n)
        .map(|k| SVector::<f64, D>::from_fn(|a, _| data.v[k * D + a]))
        .collect();
    let simbox = match (periodic, &lengths) {
        (false, _) => SimBox::open(),
        (true, None) => return Err(InputError::new(
            path,
            None,
            "initial.periodic = true needs a box: give initial.box, or a file with /Header BoxSize",
        )
        .to_string()),
        (true, Some(l)) => {
            let hi: [f64; D] = std::array::from_fn(|a| lo[a] + l[a]);
            for (k, xk) in x.iter().enumerate() {
                if let Some(a) = (0..D).find(|&a| !(xk[a] >= lo[a] && xk[a] < hi[a])) {
                    let source = if from_file {
                        "the file's BoxSize"
                    } else {
                        "initial.box"
                    };
                    return Err(InputError::new(
                        path,
                        Some(position_location(kind, k, a)),
                        format!(
                            "{} lies outside the periodic box [{}, {}) ({source}); wrap the particles into the box, give initial.origin, or set initial.periodic = false",
                            xk[a], lo[a], hi[a]
                        ),
                    )
                    .to_string());
                }
            }
            SimBox::periodic(lo, hi).map_err(|e| e.to_string())?
        }
    };
    let h = match &data.h {
        Some(h) => h.clone(),
        None => {
            let volume: f64 = match (periodic, &lengths) {
                (true, Some(l)) => l.iter().product(),
                _ => (0..D)
                    .map(|a| {
                        let (lo, hi) = x.iter().fold((f64::MAX, f64::MIN), |(lo, hi), p| {
                            (lo.min(p[a]), hi.max(p[a]))
                        });
                        (hi - lo).max(f64::MIN_POSITIVE)
                    })
                    .product(),
            };
            let spacing = (volume / n as f64).powf(1.0 / D as f64);
            vec![eta * spacing; n]
        }
    };
    Ok(FileParticles {
        setup: ParticleSetup {
            x,
            v,
            m: data.m,
            rho: Vec::new(),
            p: Vec::new(),
            h,
            simbox,
        },
        thermal: data.thermal,
        ids: data.ids,
    })
}

/// The mirrored tube on the periodic [0, 2): left state on [0, x0) and
/// (2 − x0, 2), right state between; velocities mirror about x = 1.
fn shock_tube<const D: usize>(
    left: TubeState,
    right: TubeState,
    x0: f64,
    resolution: usize,
    eta: f64,
) -> Result<ParticleSetup<D>, String> {
    let dense = left.rho.max(right.rho);
    let m = dense / resolution as f64;
    let mut setup = ParticleSetup::<D> {
        x: Vec::new(),
        v: Vec::new(),
        m: Vec::new(),
        rho: Vec::new(),
        p: Vec::new(),
        h: Vec::new(),
        simbox: SimBox::periodic([0.0; D], [2.0; D]).map_err(|e| e.to_string())?,
    };
    // (start, length, state, sign of v): the left region wraps through 0.
    let regions = [(2.0 - x0, 2.0 * x0, left), (x0, 2.0 * (1.0 - x0), right)];
    for (start, length, s) in regions {
        let count = ((s.rho * length / m).round() as usize).max(1);
        let spacing = length / count as f64;
        for k in 0..count {
            let mut xi = start + (k as f64 + 0.5) * spacing;
            if xi >= 2.0 {
                xi -= 2.0;
            }
            // Mirror symmetry about x = 1: v(2 − x) = −v(x).
            let v = if xi > 1.0 { -s.v } else { s.v };
            setup.x.push(SVector::from_element(xi));
            setup.v.push(SVector::from_element(v));
            setup.m.push(s.rho * spacing);
            setup.rho.push(s.rho);
            setup.p.push(s.p);
            setup.h.push(eta * spacing);
        }
    }
    Ok(setup)
}

/// McNally, Lyra & Passy (2012) eqs. 1–4: the smoothed two-interface
/// profile of density or shear velocity at height y in [0, 1): `outer`
/// outside the band 1/4 < y < 3/4, `band` inside, `m` = (outer − band)/2,
/// smoothed over `smoothing`. Shared by the SPH and mesh set-ups.
pub(crate) fn kh_profile(y: f64, outer: f64, band: f64, m: f64, smoothing: f64) -> f64 {
    if y < 0.25 {
        outer - m * ((y - 0.25) / smoothing).exp()
    } else if y < 0.5 {
        band + m * ((0.25 - y) / smoothing).exp()
    } else if y < 0.75 {
        band + m * ((y - 0.75) / smoothing).exp()
    } else {
        outer - m * ((0.75 - y) / smoothing).exp()
    }
}
