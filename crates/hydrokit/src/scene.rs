//! Scenes: what to run, as TOML. A scene names the method, the dimension,
//! the initial conditions (a built-in generator with its parameters), the
//! physics, the numerics, the end time and the outputs. Unknown keys and
//! wrong types are refused by the parser with the file, line and column;
//! out-of-range values by [`Scene::validate`] with the key, the value and,
//! where it can be found, the line.

use hydrokit_kernel::KernelKind;
use hydrokit_sph::Formulation;
use hydrokit_viscosity::ViscosityConfig;
use serde::{Deserialize, Serialize};
use std::fmt;
use thiserror::Error;

/// A scene could not be read or makes no sense.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum SceneError {
    /// TOML syntax, an unknown key or a wrong type (the message gives the
    /// line and column).
    #[error("{source_name}: {message}")]
    Parse {
        /// File name or `built-in scene NAME`.
        source_name: String,
        /// The parser's message.
        message: String,
    },
    /// A value out of its range.
    #[error("{source_name}{line}: invalid {key} = {value}: {reason}", line = .line.map(|l| format!(":{l}")).unwrap_or_default())]
    Invalid {
        /// File name or `built-in scene NAME`.
        source_name: String,
        /// Line of the key, when found.
        line: Option<usize>,
        /// Dotted key.
        key: String,
        /// The value as written.
        value: String,
        /// What it must be.
        reason: String,
    },
    /// A name that is neither a built-in scene nor a readable file.
    #[error(
        "unknown scene {name:?}: not a built-in scene ({available}) and not a readable .toml file"
    )]
    Unknown {
        /// The name given.
        name: String,
        /// The built-in names.
        available: String,
    },
    /// A malformed `--set key=value`.
    #[error("--set {arg:?}: {reason}")]
    Set {
        /// The argument.
        arg: String,
        /// What is wrong.
        reason: String,
    },
}

/// Particles or mesh.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Method {
    /// Smoothed particle hydrodynamics.
    Sph,
    /// Finite volumes on a uniform mesh.
    Mesh,
}

/// A 1-D state (ρ, v, P) for shock tubes.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TubeState {
    /// Density.
    pub rho: f64,
    /// Velocity.
    #[serde(default)]
    pub v: f64,
    /// Pressure.
    pub p: f64,
}

/// An advected or diffused profile.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Profile {
    /// 1 on [0.25, 0.5), 0 elsewhere.
    TopHat,
    /// exp(−(x − 0.5)²/(2σ²)) with σ = `width`.
    Gaussian,
    /// sin(2πx).
    Sine,
}

/// How a uniform region's particles are placed.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Lattice {
    /// A simple cubic lattice, cell centres of the box's `resolution`^d
    /// cells (SWIFT's `UniformBox` initial conditions).
    #[default]
    Cubic,
    /// The cubic lattice with every point displaced by a deterministic
    /// pseudo-random 5% of the spacing (what the other lattice generators
    /// use when `lattice` is not given).
    Jittered,
    /// A glass: equal-mass particles relaxed to uniform density in a
    /// periodic tile of at most 4096 particles that divides `resolution`
    /// (the whole box where none does), copied over the region, with the
    /// scene's kernel and η ([`hydrokit_sph::relax_glass`]). Isotropic like
    /// the jittered lattice but in pressure equilibrium, with a lower
    /// density noise (M4: rms δρ/ρ ≈ 2e-3 in 2-D, 2.6e-3 in 3-D, against
    /// 8e-3 and 7e-3 jittered). Building one costs up to a few hundred
    /// density and force passes on the tile (about 1-2 s at 128² or 48³).
    Glass,
}

/// The boundary of every axis of a mesh read from a file.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum BoundaryKind {
    /// The axis wraps.
    #[default]
    Periodic,
    /// Zero gradient: waves leave.
    Outflow,
    /// A mirror (a wall).
    Reflecting,
}

/// The initial-condition generators and their parameters: the built-in
/// ones, and `file` for a user's own.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "generator", rename_all = "kebab-case", deny_unknown_fields)]
pub enum Initial {
    /// A shock tube on [0, 1] with the diaphragm at `x0`. SPH: equal-mass
    /// particles, the density jump made by the spacing, `resolution`
    /// particles per unit length on the denser side, in a periodic box
    /// [0, 2] mirrored about x = 1 (so the second interface at 1 + (1 − x0)
    /// stays away from [0, 1]). Mesh: `resolution` cells on [0, 1],
    /// outflow ends.
    ShockTube {
        /// Left state.
        left: TubeState,
        /// Right state.
        right: TubeState,
        /// Diaphragm position.
        #[serde(default = "half")]
        x0: f64,
        /// Particles per unit length on the denser side, or cells.
        resolution: usize,
    },
    /// Sedov–Taylor blast: energy `energy` deposited at the centre of
    /// [−½, ½]^d in gas of density `rho` and pressure `p_ambient`.
    Sedov {
        /// Blast energy.
        energy: f64,
        /// Ambient density.
        #[serde(default = "one")]
        rho: f64,
        /// Ambient pressure.
        #[serde(default = "tiny_pressure")]
        p_ambient: f64,
        /// The arrangement of the particles (SPH only): `jittered` when
        /// left out, or `cubic` or `glass` (see [`Lattice`]).
        #[serde(default, skip_serializing_if = "Option::is_none")]
        lattice: Option<Lattice>,
        /// Particles or cells per axis.
        resolution: usize,
    },
    /// Noh's implosion: cold gas of density `rho` falling on the origin at
    /// `speed`, on [−1, 1]^d with open boundaries.
    Noh {
        /// Density.
        #[serde(default = "one")]
        rho: f64,
        /// Inflow speed.
        #[serde(default = "one")]
        speed: f64,
        /// The arrangement of the particles (SPH only): `jittered` when
        /// left out, or `cubic` or `glass` (see [`Lattice`]).
        #[serde(default, skip_serializing_if = "Option::is_none")]
        lattice: Option<Lattice>,
        /// Particles per axis.
        resolution: usize,
    },
    /// The Gresho–Chan vortex on the periodic unit square.
    Gresho {
        /// The arrangement of the particles (SPH only): `jittered` when
        /// left out, or `cubic` or `glass` (see [`Lattice`]).
        #[serde(default, skip_serializing_if = "Option::is_none")]
        lattice: Option<Lattice>,
        /// Particles per axis.
        resolution: usize,
    },
    /// Kelvin–Helmholtz: a dense band |y − ½| < ¼ moving at +`shear`/2
    /// through lighter gas moving at −`shear`/2, interfaces smoothed over
    /// `smoothing` (McNally et al. 2012), seeded with a v_y perturbation of
    /// amplitude `amplitude` and wavelength ½, in the periodic unit square.
    KelvinHelmholtz {
        /// Density of the band.
        #[serde(default = "two")]
        rho_band: f64,
        /// Density outside it.
        #[serde(default = "one")]
        rho_outer: f64,
        /// Velocity difference across the interfaces.
        #[serde(default = "one")]
        shear: f64,
        /// Uniform pressure.
        #[serde(default = "two_and_half")]
        pressure: f64,
        /// Width of the smoothed interfaces.
        #[serde(default = "smoothing")]
        smoothing: f64,
        /// Amplitude of the v_y seed.
        #[serde(default = "seed_amplitude")]
        amplitude: f64,
        /// The arrangement of the particles (SPH only): `jittered` when
        /// left out, or `cubic` or `glass` (see [`Lattice`]).
        #[serde(default, skip_serializing_if = "Option::is_none")]
        lattice: Option<Lattice>,
        /// Particles per axis.
        resolution: usize,
    },
    /// A uniform gas at rest in the periodic unit box [0, 1]^d, as SWIFT's
    /// `UniformBox` examples set it up: density `rho`, pressure `p`,
    /// `resolution` equal-mass particles per axis on a `lattice`. Nothing
    /// should move: the scene measures the speed of a whole step and the
    /// noise a particle arrangement makes.
    UniformBox {
        /// Density.
        #[serde(default = "one")]
        rho: f64,
        /// Pressure.
        #[serde(default = "one")]
        p: f64,
        /// The arrangement of the particles: `cubic` (the default),
        /// `jittered` or `glass` (see [`Lattice`]).
        #[serde(default)]
        lattice: Lattice,
        /// Particles per axis.
        resolution: usize,
    },
    /// An isentropic compression: a periodic 1-D sound wave of velocity
    /// amplitude `amplitude` (in units of the sound speed) in gas of
    /// density `rho` and pressure `p`, run before it steepens into a shock,
    /// so entropy is conserved exactly by the equations.
    IsentropicCompression {
        /// Density.
        #[serde(default = "one")]
        rho: f64,
        /// Pressure.
        #[serde(default = "one")]
        p: f64,
        /// Velocity amplitude over the sound speed.
        #[serde(default = "tenth")]
        amplitude: f64,
        /// Particles per unit length.
        resolution: usize,
    },
    /// Linear advection of a profile on the periodic unit interval at
    /// `velocity`.
    Advection {
        /// The profile.
        profile: Profile,
        /// Advection speed.
        #[serde(default = "one")]
        velocity: f64,
        /// Gaussian width.
        #[serde(default = "gauss_width")]
        width: f64,
        /// Cells.
        resolution: usize,
    },
    /// Initial conditions read from a file (see [`crate::input`]): SPH
    /// particles from CSV with named columns (`x`…, `vx`…, `m`, and `u`,
    /// `A` or `p`) or from HDF5 in the SWIFT/GADGET layout; mesh cells from
    /// CSV of cell centres (`x`…, `rho`, `vx`…, `p`) or from an Athena++
    /// `.athdf` file. Any hydrokit snapshot of the same method is valid
    /// input.
    File {
        /// The file. A relative path is taken from the scene file's
        /// directory (from the working directory for a scene given as a
        /// built-in name).
        path: String,
        /// `csv` or `hdf5`; by default from the extension (`.csv`;
        /// `.hdf5`, `.h5`, `.athdf`).
        #[serde(default, skip_serializing_if = "Option::is_none")]
        format: Option<crate::input::InputFormat>,
        /// SPH: the periodic box's extent L per axis, overriding the file's
        /// `BoxSize`; the box is [origin, origin + L).
        #[serde(default, rename = "box", skip_serializing_if = "Option::is_none")]
        box_size: Option<Vec<f64>>,
        /// SPH: the periodic box's lower corner (default 0 on every axis,
        /// as in SWIFT; `[-0.5, -0.5]` for a snapshot of the built-in
        /// Sedov blast, whose box is [-½, ½)²).
        #[serde(default, skip_serializing_if = "Option::is_none")]
        origin: Option<Vec<f64>>,
        /// SPH: whether the box is periodic. Default: periodic when the
        /// scene gives `box`; else the file's `InitialConditions:periodic`
        /// where it has one; else periodic when the file has a box and
        /// open without.
        #[serde(default, skip_serializing_if = "Option::is_none")]
        periodic: Option<bool>,
        /// Mesh: the boundary of every axis, `periodic` (the default),
        /// `outflow` or `reflecting`.
        #[serde(default, skip_serializing_if = "Option::is_none")]
        boundary: Option<BoundaryKind>,
    },
    /// Heat diffusion of a profile on the periodic unit interval with
    /// diffusivity `lambda`.
    HeatDiffusion {
        /// The profile.
        profile: Profile,
        /// Diffusivity λ.
        #[serde(default = "tenth")]
        lambda: f64,
        /// Gaussian width.
        #[serde(default = "gauss_width")]
        width: f64,
        /// Cells.
        resolution: usize,
    },
}

fn half() -> f64 {
    0.5
}
fn one() -> f64 {
    1.0
}
fn two() -> f64 {
    2.0
}
fn two_and_half() -> f64 {
    2.5
}
fn tenth() -> f64 {
    0.1
}
fn tiny_pressure() -> f64 {
    1e-5
}
fn smoothing() -> f64 {
    0.025
}
fn seed_amplitude() -> f64 {
    0.01
}
fn gauss_width() -> f64 {
    0.05
}
fn gamma_default() -> f64 {
    1.4
}

/// The equation of state by name.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum EosKind {
    /// Ideal gas P = (γ−1) ρ u.
    #[default]
    Adiabatic,
    /// P = c_s² ρ (needs `sound_speed`).
    Isothermal,
}

/// The value of `physics.scheme` that selects SPHENIX for an SPH scene.
pub const SPHENIX: &str = "sphenix";

/// Physics: the gas, and for SPH the kernel, formulation and viscosity,
/// for the mesh the scheme.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Physics {
    /// Ratio of specific heats (adiabatic gas).
    #[serde(default = "gamma_default")]
    pub gamma: f64,
    /// Equation of state.
    #[serde(default)]
    pub eos: EosKind,
    /// Isothermal sound speed.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub sound_speed: Option<f64>,
    /// SPH kernel (default m4).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub kernel: Option<KernelKind>,
    /// SPH η in h = η (m/ρ)^(1/d) (default: the kernel's).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub eta: Option<f64>,
    /// SPH η given as a neighbour number instead of `eta` (GADGET's
    /// `DesNumNgb`): a number N > 0, the mean count inside the support,
    /// N = V_d (support·η)^d in the scene's dimension; or `"dehnen-aly"`,
    /// Dehnen & Aly's (2012) N_H for a Wendland kernel (C2 100, C4 200,
    /// C6 400 in 3-D; in 2-D the same h = 2σ per spacing, 25, 40, 64:
    /// [`KernelKind::recommended_eta`]). Not together with `eta`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub neighbours: Option<Neighbours>,
    /// SPH formulation, `entropy`, `energy` or `pressure-energy` (default
    /// entropy). `pressure-energy` (Hopkins 2013, MNRAS 428, 2840; SWIFT's
    /// `PressureEnergy`) needs an adiabatic gas and does not combine with
    /// `scheme = "sphenix"` or artificial conductivity.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub formulation: Option<Formulation>,
    /// SPH artificial viscosity (absent: inviscid, no viscosity stage).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub viscosity: Option<ViscosityConfig>,
    /// Mesh scheme: for the Euler equations `van-leer`, `ssp-rk2`,
    /// `ssp-rk3` or `godunov`; for advection `ftcs`, `upwind`,
    /// `lax-friedrichs`, `lax-wendroff`, `muscl-hancock`, `muscl`,
    /// `weno5`; for diffusion `explicit`, `crank-nicolson`,
    /// `backward-euler`.
    ///
    /// SPH: `sphenix` (absent: the scene's own formulation and viscosity
    /// table), SPHENIX of Borrow et al. (2022, MNRAS 511, 2367) with
    /// SWIFT's default parameters ([`hydrokit_viscosity::Sphenix`]): the
    /// energy formulation; viscosity Π_ij = −½ ᾱ_V v_sig μ_ij B̄_ij/ρ̄_ij
    /// with a Cullen & Dehnen (2010)-type α_V (source H² max(0, −d(∇·v)/dt)
    /// in compression, α_V,max = 2, decay time H/(0.05 c), start 0.8) and
    /// the Balsara factor B in the pair; conduction with α_D driven by
    /// β_D H ∇²u/√u (β_D = 1), decaying over H/v_sig and capped by
    /// α_D,max (1 − max_ngb α_V/α_V,max), α_D,max = 1. The kernel defaults
    /// to `m6` (SWIFT's quintic spline) and η to SWIFT's 1.2348 in units of
    /// SWIFT's h = 2σ, converted to hydrokit's h: η = 1.2348/(2σ), σ the
    /// kernel's standard deviation in units of h (0.888 for m6 in 2-D).
    /// A scene with `sphenix` may set `kernel` and `eta` but not
    /// `formulation = "entropy"`, a `viscosity` table, an isothermal `eos`
    /// or block timesteps.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub scheme: Option<String>,
    /// Mesh slope limiter: `minmod`, `mc`, `van-leer`, `superbee`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub limiter: Option<String>,
    /// Mesh Riemann solver: `hllc`, `hlle`, `exact`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub riemann: Option<String>,
}

/// The value of `physics.neighbours`: a count or a named recommendation.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(untagged)]
pub enum Neighbours {
    /// A mean neighbour count inside the support.
    Count(f64),
    /// A named recommendation: [`DEHNEN_ALY`] is the only one.
    Named(String),
}

/// The value of `physics.neighbours` that asks for Dehnen & Aly's (2012)
/// neighbour number ([`KernelKind::recommended_eta`]).
pub const DEHNEN_ALY: &str = "dehnen-aly";

impl Neighbours {
    /// The η these neighbours give with `kernel` in `dim` dimensions, or
    /// why they give none (the reason for a scene error).
    pub fn eta(&self, kernel: KernelKind, dim: usize) -> Result<f64, String> {
        match self {
            Neighbours::Count(n) => kernel.eta_for_neighbours(dim, *n),
            Neighbours::Named(name) if name == DEHNEN_ALY => kernel.recommended_eta(dim),
            Neighbours::Named(_) => {
                return Err(format!(
                    "must be a neighbour number > 0 or \"{DEHNEN_ALY}\""
                ))
            }
        }
        .map_err(|e| e.to_string())
    }
}

impl fmt::Display for Neighbours {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Neighbours::Count(n) => write!(f, "{n}"),
            Neighbours::Named(s) => write!(f, "{s:?}"),
        }
    }
}

impl Physics {
    /// The SPH kernel: `kernel`, or when none is given `m6` for SPHENIX
    /// (SWIFT configures SPHENIX with its quintic spline,
    /// `--with-kernel=quintic-spline`, SWIFT's SPHENIX documentation), else
    /// `m4`.
    pub fn kernel_or_default(&self) -> KernelKind {
        self.kernel
            .unwrap_or(if self.scheme.as_deref() == Some(SPHENIX) {
                KernelKind::M6
            } else {
                KernelKind::M4
            })
    }

    /// The η the scene asks for with `kernel` in `dim` dimensions: `eta`,
    /// or the one `neighbours` gives; `None` when neither is set (the
    /// kernel's or the scheme's default applies).
    pub fn explicit_eta(&self, kernel: KernelKind, dim: usize) -> Result<Option<f64>, String> {
        match (&self.eta, &self.neighbours) {
            (Some(eta), _) => Ok(Some(*eta)),
            (None, Some(n)) => n.eta(kernel, dim).map(Some),
            (None, None) => Ok(None),
        }
    }
}

impl Default for Physics {
    fn default() -> Self {
        Self {
            gamma: gamma_default(),
            eos: EosKind::Adiabatic,
            sound_speed: None,
            kernel: None,
            eta: None,
            neighbours: None,
            formulation: None,
            viscosity: None,
            scheme: None,
            limiter: None,
            riemann: None,
        }
    }
}

/// Numerics: timestep and neighbour bookkeeping.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Numerics {
    /// Courant number (default 0.3 for SPH, 0.8 for the Euler mesh, 0.5
    /// for advection and diffusion).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub cfl: Option<f64>,
    /// Integrator: SPH `leapfrog` (the only one); the mesh takes its
    /// stepping from `physics.scheme`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub integrator: Option<String>,
    /// Hierarchical block timesteps (SPH only; see `hydrokit::sph_run`).
    #[serde(default)]
    pub block_timesteps: bool,
    /// Verlet skin of the SPH neighbour grid in units of the largest
    /// initial smoothing length (default 0.3).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub skin: Option<f64>,
    /// Stop after this many steps even before `t_end`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub max_steps: Option<u64>,
    /// The timestep floor: a run whose next stable step is shorter stops
    /// with an error naming the particle or cell that forces it (default
    /// 1e-12 × `t_end`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub dt_min: Option<f64>,
}

/// A snapshot file format (`output.formats`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Format {
    /// `snapshot_NNNN.csv`: one named column per field, full precision
    /// ([`crate::output::write_snapshot_csv`]); pandas, numpy, gnuplot.
    Csv,
    /// HDF5 (`hydrokit-cli`'s `hdf5` feature, system HDF5 library; see
    /// [`crate::formats`]): SPH as
    /// `snapshot_NNNN.hdf5` in the SWIFT layout (swiftsimio, yt's SWIFT
    /// frontend), the mesh as `snapshot_NNNN.athdf` in the Athena++ layout
    /// (yt's Athena++ frontend) with `snapshot_NNNN.athdf.xdmf` beside it
    /// (ParaView, VisIt).
    Hdf5,
    /// VTK XML (ParaView, VisIt): particles as `snapshot_NNNN.vtp`
    /// poly-data vertices, the mesh as `snapshot_NNNN.vti` image data, and
    /// `snapshots.pvd` listing them with their times.
    Vtk,
}

impl Format {
    /// The name as written in a scene.
    pub fn name(self) -> &'static str {
        match self {
            Format::Csv => "csv",
            Format::Hdf5 => "hdf5",
            Format::Vtk => "vtk",
        }
    }
}

/// Outputs.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Output {
    /// Snapshots at evenly spaced times, the initial and final state
    /// included (≥ 1: 1 writes only the final state).
    #[serde(default = "two_snapshots")]
    pub snapshots: usize,
    /// The formats each snapshot is written in (default `["csv"]`).
    #[serde(default = "csv_only", skip_serializing_if = "is_csv_only")]
    pub formats: Vec<Format>,
    /// An SVG plot of the final state against the exact solution where
    /// one exists.
    #[serde(default = "yes")]
    pub plot: bool,
}

fn two_snapshots() -> usize {
    2
}
fn yes() -> bool {
    true
}
fn csv_only() -> Vec<Format> {
    vec![Format::Csv]
}
fn is_csv_only(formats: &[Format]) -> bool {
    formats == [Format::Csv]
}

impl Default for Output {
    fn default() -> Self {
        Self {
            snapshots: two_snapshots(),
            formats: csv_only(),
            plot: true,
        }
    }
}

/// A complete scene.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Scene {
    /// Name (used in outputs).
    pub name: String,
    /// What it shows.
    #[serde(default)]
    pub description: String,
    /// `sph` or `mesh`.
    pub method: Method,
    /// 1, 2 or 3.
    pub dimension: usize,
    /// End time.
    pub t_end: f64,
    /// Initial conditions.
    pub initial: Initial,
    /// Physics.
    #[serde(default)]
    pub physics: Physics,
    /// Numerics.
    #[serde(default)]
    pub numerics: Numerics,
    /// Outputs.
    #[serde(default)]
    pub output: Output,
}

/// The built-in scenes: (name, TOML), embedded in the binary.
pub const BUILT_IN: [(&str, &str); 13] = [
    ("sod", include_str!("../scenes/sod.toml")),
    ("sod-mesh", include_str!("../scenes/sod-mesh.toml")),
    ("sedov", include_str!("../scenes/sedov.toml")),
    ("sedov-3d", include_str!("../scenes/sedov-3d.toml")),
    ("sedov-mesh", include_str!("../scenes/sedov-mesh.toml")),
    ("noh", include_str!("../scenes/noh.toml")),
    ("gresho", include_str!("../scenes/gresho.toml")),
    (
        "kelvin-helmholtz",
        include_str!("../scenes/kelvin-helmholtz.toml"),
    ),
    (
        "kelvin-helmholtz-mesh",
        include_str!("../scenes/kelvin-helmholtz-mesh.toml"),
    ),
    (
        "isentropic-compression",
        include_str!("../scenes/isentropic-compression.toml"),
    ),
    ("uniform-box", include_str!("../scenes/uniform-box.toml")),
    ("advection", include_str!("../scenes/advection.toml")),
    (
        "heat-diffusion",
        include_str!("../scenes/heat-diffusion.toml"),
    ),
];

/// The TOML text of a built-in scene.
pub fn built_in(name: &str) -> Option<&'static str> {
    BUILT_IN.iter().find(|(n, _)| *n == name).map(|(_, t)| *t)
}

/// The table `hydrokit list` prints: name, method, dimension, what it is.
pub fn list_text() -> String {
    let mut out = String::from("scene                   method  dim  description\n");
    for (name, text) in BUILT_IN {
        let source = Source {
            name: format!("built-in scene {name}"),
            text: text.to_string(),
            rewritten: false,
            dir: None,
        };
        match source.scene() {
            Ok(s) => {
                let method = match s.method {
                    Method::Sph => "sph",
                    Method::Mesh => "mesh",
                };
                let first = s.description.split(": ").next().unwrap_or("");
                out += &format!("{name:<23} {method:<7} {:<4} {first}\n", s.dimension);
            }
            Err(e) => out += &format!("{name:<23} (invalid: {e})\n"),
        }
    }
    out
}

/// Where a scene came from, for messages.
#[derive(Debug, Clone)]
pub struct Source {
    /// `built-in scene NAME` or the file path.
    pub name: String,
    /// The TOML text, after `--set` overrides.
    pub text: String,
    /// Whether `--set` rewrote the text (its line numbers are then not the
    /// file's, and are left out of messages).
    pub rewritten: bool,
    /// The directory of the scene file, against which a relative
    /// `initial.path` is taken (None: the working directory).
    pub dir: Option<std::path::PathBuf>,
}

impl Source {
    /// A built-in scene by name, or a TOML file by path.
    pub fn resolve(name_or_path: &str) -> Result<Self, SceneError> {
        if let Some(text) = built_in(name_or_path) {
            return Ok(Self {
                name: format!("built-in scene {name_or_path}"),
                text: text.to_string(),
                rewritten: false,
                dir: None,
            });
        }
        match std::fs::read_to_string(name_or_path) {
            Ok(text) if name_or_path.ends_with(".toml") => Ok(Self {
                name: name_or_path.to_string(),
                text,
                rewritten: false,
                dir: std::path::Path::new(name_or_path)
                    .parent()
                    .map(std::path::Path::to_path_buf),
            }),
            _ => Err(SceneError::Unknown {
                name: name_or_path.to_string(),
                available: BUILT_IN
                    .iter()
                    .map(|(n, _)| *n)
                    .collect::<Vec<_>>()
                    .join(", "),
            }),
        }
    }

    /// Applies `key=value` overrides (dotted keys, TOML values; a value
    /// that is not valid TOML is taken as a string).
    ///
    /// An override `physics.scheme = "sphenix"` on an SPH scene first drops
    /// the scene's own `physics.formulation`, `physics.viscosity`,
    /// `physics.kernel`, `physics.eta` and `physics.neighbours`: SPHENIX
    /// brings its own, so `--set physics.scheme=sphenix` switches any SPH
    /// scene over. Other overrides, in any order, may set `kernel`, `eta`,
    /// `neighbours` or `formulation = "energy"` again.
    pub fn with_overrides(mut self, sets: &[String]) -> Result<Self, SceneError> {
        if sets.is_empty() {
            return Ok(self);
        }
        let mut table: toml::Table = toml::from_str(&self.text).map_err(|e| SceneError::Parse {
            source_name: self.name.clone(),
            message: e.to_string(),
        })?;
        let sphenix_override = sets.iter().any(|arg| {
            arg.split_once('=').is_some_and(|(k, v)| {
                k.trim() == "physics.scheme" && v.trim().trim_matches('"') == SPHENIX
            })
        });
        let sph = table.get("method").and_then(toml::Value::as_str) == Some("sph");
        if sphenix_override && sph {
            if let Some(physics) = table.get_mut("physics").and_then(toml::Value::as_table_mut) {
                for key in ["formulation", "viscosity", "kernel", "eta", "neighbours"] {
                    physics.remove(key);
                }
            }
        }
        for arg in sets {
            let (key, value) = arg.split_once('=').ok_or_else(|| SceneError::Set {
                arg: arg.clone(),
                reason: "expected key=value".into(),
            })?;
            let key = key.trim();
            if key.is_empty() || key.split('.').any(str::is_empty) {
                return Err(SceneError::Set {
                    arg: arg.clone(),
                    reason: "empty key".into(),
                });
            }
            let value: toml::Value =
                toml::from_str::<toml::Table>(&format!("v = {}", value.trim()))
                    .ok()
                    .and_then(|mut t| t.remove("v"))
                    .unwrap_or_else(|| toml::Value::String(value.trim().to_string()));
            let mut node = &mut table;
            let parts: Vec<&str> = key.split('.').collect();
            for part in &parts[..parts.len() - 1] {
                node = node
                    .entry(part.to_string())
                    .or_insert_with(|| toml::Value::Table(toml::Table::new()))
                    .as_table_mut()
                    .ok_or_else(|| SceneError::Set {
                        arg: arg.clone(),
                        reason: format!("{part} is not a table"),
                    })?;
            }
            node.insert(parts[parts.len() - 1].to_string(), value);
        }
        self.text = toml::to_string(&table).map_err(|e| SceneError::Set {
            arg: sets.join(" "),
            reason: e.to_string(),
        })?;
        self.name = format!("{} (with --set)", self.name);
        self.rewritten = true;
        Ok(self)
    }

    /// Parses and validates the scene. A relative `initial.path` is made
    /// absolute from the scene file's directory, so the scene (and a
    /// checkpoint holding it) names the same file from anywhere.
    pub fn scene(&self) -> Result<Scene, SceneError> {
        let mut scene: Scene = toml::from_str(&self.text).map_err(|e| SceneError::Parse {
            source_name: self.name.clone(),
            message: e.to_string().trim_end().to_string(),
        })?;
        scene.validate(self)?;
        if let Initial::File { path, .. } = &mut scene.initial {
            let given = std::path::Path::new(path.as_str());
            if given.is_relative() {
                let joined = match &self.dir {
                    Some(dir) => dir.join(given),
                    None => given.to_path_buf(),
                };
                let absolute = std::path::absolute(&joined).unwrap_or(joined);
                *path = absolute.to_string_lossy().into_owned();
            }
        }
        Ok(scene)
    }
}

/// The line of `key` (its last dotted part) in `text`, if written there.
fn line_of(text: &str, key: &str) -> Option<usize> {
    let last = key.rsplit('.').next()?;
    text.lines()
        .position(|l| {
            let l = l.trim_start();
            l.starts_with(last) && l[last.len()..].trim_start().starts_with('=')
        })
        .map(|i| i + 1)
}

impl Scene {
    /// Checks every value's range and that each key fits the method.
    pub fn validate(&self, source: &Source) -> Result<(), SceneError> {
        let bad = |key: &str, value: String, reason: &str| SceneError::Invalid {
            source_name: source.name.clone(),
            line: if source.rewritten {
                None
            } else {
                line_of(&source.text, key)
            },
            key: key.to_string(),
            value,
            reason: reason.to_string(),
        };
        let positive = |key: &str, v: f64| {
            if v.is_finite() && v > 0.0 {
                Ok(())
            } else {
                Err(bad(key, v.to_string(), "must be finite and > 0"))
            }
        };
        if self.name.trim().is_empty() {
            return Err(bad("name", format!("{:?}", self.name), "must not be empty"));
        }
        if !(1..=3).contains(&self.dimension) {
            return Err(bad(
                "dimension",
                self.dimension.to_string(),
                "must be 1, 2 or 3",
            ));
        }
        positive("t_end", self.t_end)?;
        let p = &self.physics;
        if !(p.gamma.is_finite() && p.gamma > 1.0) {
            return Err(bad(
                "physics.gamma",
                p.gamma.to_string(),
                "must be finite and > 1",
            ));
        }
        if p.eos == EosKind::Isothermal {
            match p.sound_speed {
                Some(c) => positive("physics.sound_speed", c)?,
                None => {
                    return Err(bad(
                        "physics.sound_speed",
                        "(missing)".into(),
                        "an isothermal gas needs a sound speed",
                    ))
                }
            }
        }
        if let Some(eta) = p.eta {
            positive("physics.eta", eta)?;
        }
        if let Some(n) = &p.neighbours {
            if p.eta.is_some() {
                return Err(bad(
                    "physics.neighbours",
                    n.to_string(),
                    "give eta or neighbours, not both",
                ));
            }
            if let Neighbours::Count(c) = n {
                positive("physics.neighbours", *c)?;
            }
            if self.method == Method::Sph {
                n.eta(p.kernel_or_default(), self.dimension)
                    .map_err(|why| bad("physics.neighbours", n.to_string(), &why))?;
            }
        }
        if p.formulation == Some(Formulation::PressureEnergy) && p.eos != EosKind::Adiabatic {
            return Err(bad(
                "physics.formulation",
                "pressure-energy".into(),
                "the smoothed pressure P = (gamma - 1) sum m u W needs an adiabatic ideal gas, not eos = \"isothermal\"",
            ));
        }
        if let Some(v) = &p.viscosity {
            if v.conductivity.is_some() && p.formulation != Some(Formulation::Energy) {
                return Err(bad(
                    "physics.viscosity.conductivity",
                    v.conductivity.unwrap_or_default().to_string(),
                    "artificial conductivity acts on u: it needs formulation = \"energy\"",
                ));
            }
            // The viscosity crate validates its parameters; name the table.
            if let Err(e) = v.build(1, p.gamma) {
                return Err(bad("physics.viscosity", "(table)".into(), &e.to_string()));
            }
        }
        let n = &self.numerics;
        if let Some(c) = n.cfl {
            positive("numerics.cfl", c)?;
        }
        if let Some(d) = n.dt_min {
            positive("numerics.dt_min", d)?;
        }
        if let Some(s) = n.skin {
            if !(s.is_finite() && s >= 0.0) {
                return Err(bad(
                    "numerics.skin",
                    s.to_string(),
                    "must be finite and >= 0",
                ));
            }
        }
        if self.output.snapshots == 0 || self.output.snapshots > 10_000 {
            return Err(bad(
                "output.snapshots",
                self.output.snapshots.to_string(),
                "must be 1 to 10000",
            ));
        }
        let formats = &self.output.formats;
        let listed = || {
            format!(
                "[{}]",
                formats
                    .iter()
                    .map(|f| format!("{:?}", f.name()))
                    .collect::<Vec<_>>()
                    .join(", ")
            )
        };
        if formats.is_empty() {
            return Err(bad(
                "output.formats",
                "[]".into(),
                "give at least one of \"csv\", \"hdf5\", \"vtk\"",
            ));
        }
        if let Some(f) = formats
            .iter()
            .enumerate()
            .find_map(|(k, f)| formats[..k].contains(f).then_some(f))
        {
            return Err(bad(
                "output.formats",
                listed(),
                &format!("{:?} is listed twice", f.name()),
            ));
        }
        if crate::formats::hdf5().is_none() && formats.contains(&Format::Hdf5) {
            return Err(bad("output.formats", listed(), crate::formats::NO_HDF5));
        }
        let sphenix = self.method == Method::Sph && p.scheme.as_deref() == Some(SPHENIX);
        if let (Method::Sph, Some(other)) = (self.method, p.scheme.as_deref()) {
            if other != SPHENIX {
                return Err(bad(
                    "physics.scheme",
                    format!("{other:?}"),
                    "an sph scene takes scheme = \"sphenix\" or none",
                ));
            }
        }
        if sphenix {
            let why = "scheme = \"sphenix\" brings its own";
            if let Some(f @ (Formulation::Entropy | Formulation::PressureEnergy)) = p.formulation {
                let name = if f == Formulation::Entropy {
                    "entropy"
                } else {
                    "pressure-energy"
                };
                return Err(bad(
                    "physics.formulation",
                    name.into(),
                    &format!("{why} formulation (density-energy): give \"energy\" or leave it out"),
                ));
            }
            if p.viscosity.is_some() {
                return Err(bad(
                    "physics.viscosity",
                    "(table)".into(),
                    &format!("{why} viscosity and conduction switches: remove the table"),
                ));
            }
            if p.eos != EosKind::Adiabatic {
                return Err(bad(
                    "physics.eos",
                    "isothermal".into(),
                    &format!(
                        "{why} energy equation and conduction on u: it needs an adiabatic gas"
                    ),
                ));
            }
            if self.numerics.block_timesteps {
                return Err(bad(
                    "numerics.block_timesteps",
                    "true".into(),
                    "scheme = \"sphenix\" steps with global timesteps (its switches are advanced every step for every particle)",
                ));
            }
        }
        // Keys that belong to the other method.
        let (sph_keys, mesh_keys) = (
            [
                ("physics.kernel", p.kernel.is_some()),
                ("physics.eta", p.eta.is_some()),
                ("physics.neighbours", p.neighbours.is_some()),
                ("physics.formulation", p.formulation.is_some()),
                ("physics.viscosity", p.viscosity.is_some()),
                ("numerics.skin", n.skin.is_some()),
                ("numerics.integrator", n.integrator.is_some()),
            ],
            [
                ("physics.scheme", p.scheme.is_some() && !sphenix),
                ("physics.limiter", p.limiter.is_some()),
                ("physics.riemann", p.riemann.is_some()),
            ],
        );
        let (foreign, method): (&[(&str, bool)], &str) = match self.method {
            Method::Sph => (&mesh_keys, "an sph"),
            Method::Mesh => (&sph_keys, "a mesh"),
        };
        if let Some((key, _)) = foreign.iter().find(|(_, set)| *set) {
            return Err(bad(
                key,
                "(set)".into(),
                &format!("is not used by {method} scene"),
            ));
        }
        if self.method == Method::Sph {
            if let Some(i) = &n.integrator {
                if i != "leapfrog" {
                    return Err(bad(
                        "numerics.integrator",
                        i.clone(),
                        "SPH steps with leapfrog",
                    ));
                }
            }
        }
        if n.block_timesteps && self.method != Method::Sph {
            return Err(bad(
                "numerics.block_timesteps",
                "true".into(),
                "block timesteps are implemented in the SPH pipeline only",
            ));
        }
        let res_limit = match self.dimension {
            1 => 10_000_000,
            2 => 8192,
            _ => 512,
        };
        let resolution = |r: usize| {
            if r >= 2 && r <= res_limit {
                Ok(())
            } else {
                Err(bad(
                    "initial.resolution",
                    r.to_string(),
                    &format!("must be 2 to {res_limit} in {}-D", self.dimension),
                ))
            }
        };
        let needs_dim = |dims: &[usize], what: &str| {
            if dims.contains(&self.dimension) {
                Ok(())
            } else {
                Err(bad(
                    "dimension",
                    self.dimension.to_string(),
                    &format!("the {what} generator supports dimensions {dims:?}"),
                ))
            }
        };
        let needs_method = |m: Method, what: &str| {
            if self.method == m {
                Ok(())
            } else {
                Err(bad(
                    "method",
                    format!("{:?}", self.method).to_lowercase(),
                    &format!(
                        "the {what} generator runs with method {}",
                        format!("{m:?}").to_lowercase()
                    ),
                ))
            }
        };
        // A lattice places particles: a mesh scene has none.
        let lattice_for_sph = |lattice: Option<Lattice>| match (lattice, self.method) {
            (Some(l), Method::Mesh) => Err(bad(
                "initial.lattice",
                format!("{l:?}").to_lowercase(),
                "places SPH particles: a mesh scene has no lattice",
            )),
            _ => Ok(()),
        };
        match self.initial.clone() {
            Initial::File {
                path,
                box_size,
                origin,
                periodic,
                boundary,
                ..
            } => {
                if let Some(o) = &origin {
                    if o.len() != self.dimension || o.iter().any(|c| !c.is_finite()) {
                        return Err(bad(
                            "initial.origin",
                            format!("{o:?}"),
                            &format!(
                                "must be {} finite coordinates (the periodic box's lower corner)",
                                self.dimension
                            ),
                        ));
                    }
                }
                if path.trim().is_empty() {
                    return Err(bad("initial.path", format!("{path:?}"), "must name a file"));
                }
                if let Some(b) = &box_size {
                    if b.len() != self.dimension || b.iter().any(|l| !(l.is_finite() && *l > 0.0)) {
                        return Err(bad(
                            "initial.box",
                            format!("{b:?}"),
                            &format!(
                                "must be {} finite lengths > 0 (the periodic box [0, L) per axis)",
                                self.dimension
                            ),
                        ));
                    }
                }
                let sph_only = [
                    ("initial.box", box_size.is_some()),
                    ("initial.origin", origin.is_some()),
                    ("initial.periodic", periodic.is_some()),
                ];
                match self.method {
                    Method::Mesh => {
                        if let Some((key, _)) = sph_only.iter().find(|(_, set)| *set) {
                            return Err(bad(
                                key,
                                "(set)".into(),
                                "a mesh read from a file takes its extent from the file and its boundary from initial.boundary",
                            ));
                        }
                    }
                    Method::Sph => {
                        if boundary.is_some() {
                            return Err(bad(
                                "initial.boundary",
                                "(set)".into(),
                                "is for a mesh: SPH particles take initial.box and initial.periodic",
                            ));
                        }
                    }
                }
            }
            Initial::ShockTube {
                left,
                right,
                x0,
                resolution: r,
            } => {
                needs_dim(&[1], "shock-tube")?;
                resolution(r)?;
                for (side, s) in [("left", left), ("right", right)] {
                    positive(&format!("initial.{side}.rho"), s.rho)?;
                    positive(&format!("initial.{side}.p"), s.p)?;
                    if !s.v.is_finite() {
                        return Err(bad(
                            &format!("initial.{side}.v"),
                            s.v.to_string(),
                            "must be finite",
                        ));
                    }
                }
                if !(x0 > 0.0 && x0 < 1.0) {
                    return Err(bad("initial.x0", x0.to_string(), "must lie in (0, 1)"));
                }
            }
            Initial::Sedov {
                energy,
                rho,
                p_ambient,
                lattice,
                resolution: r,
            } => {
                lattice_for_sph(lattice)?;
                needs_dim(&[2, 3], "sedov")?;
                resolution(r)?;
                positive("initial.energy", energy)?;
                positive("initial.rho", rho)?;
                positive("initial.p_ambient", p_ambient)?;
            }
            Initial::Noh {
                rho,
                speed,
                resolution: r,
                ..
            } => {
                needs_method(Method::Sph, "noh")?;
                needs_dim(&[2, 3], "noh")?;
                resolution(r)?;
                positive("initial.rho", rho)?;
                positive("initial.speed", speed)?;
            }
            Initial::Gresho { resolution: r, .. } => {
                needs_method(Method::Sph, "gresho")?;
                needs_dim(&[2], "gresho")?;
                resolution(r)?;
            }
            Initial::KelvinHelmholtz {
                rho_band,
                rho_outer,
                shear,
                pressure,
                smoothing,
                amplitude,
                lattice,
                resolution: r,
            } => {
                lattice_for_sph(lattice)?;
                needs_dim(&[2], "kelvin-helmholtz")?;
                resolution(r)?;
                positive("initial.rho_band", rho_band)?;
                positive("initial.rho_outer", rho_outer)?;
                positive("initial.pressure", pressure)?;
                positive("initial.smoothing", smoothing)?;
                for (k, v) in [("initial.shear", shear), ("initial.amplitude", amplitude)] {
                    if !v.is_finite() {
                        return Err(bad(k, v.to_string(), "must be finite"));
                    }
                }
            }
            Initial::UniformBox {
                rho,
                p,
                resolution: r,
                ..
            } => {
                needs_method(Method::Sph, "uniform-box")?;
                resolution(r)?;
                positive("initial.rho", rho)?;
                positive("initial.p", p)?;
            }
            Initial::IsentropicCompression {
                rho,
                p,
                amplitude,
                resolution: r,
            } => {
                needs_method(Method::Sph, "isentropic-compression")?;
                needs_dim(&[1], "isentropic-compression")?;
                resolution(r)?;
                positive("initial.rho", rho)?;
                positive("initial.p", p)?;
                if !(amplitude.is_finite() && amplitude.abs() < 0.5) {
                    return Err(bad(
                        "initial.amplitude",
                        amplitude.to_string(),
                        "must satisfy |a| < 0.5",
                    ));
                }
            }
            Initial::Advection {
                velocity,
                width,
                resolution: r,
                ..
            } => {
                needs_method(Method::Mesh, "advection")?;
                needs_dim(&[1], "advection")?;
                resolution(r)?;
                if !velocity.is_finite() || velocity == 0.0 {
                    return Err(bad(
                        "initial.velocity",
                        velocity.to_string(),
                        "must be finite and non-zero",
                    ));
                }
                positive("initial.width", width)?;
            }
            Initial::HeatDiffusion {
                lambda,
                width,
                resolution: r,
                ..
            } => {
                needs_method(Method::Mesh, "heat-diffusion")?;
                needs_dim(&[1], "heat-diffusion")?;
                resolution(r)?;
                positive("initial.lambda", lambda)?;
                positive("initial.width", width)?;
            }
        }
        Ok(())
    }

    /// The scene as TOML (what `hydrokit show` prints).
    pub fn to_toml(&self) -> String {
        toml::to_string(self).unwrap_or_default()
    }
}
