//! The SPH pipeline: the stages a scene needs, decided once when it is
//! built, stepped with kick-drift-kick leapfrog.
//!
//! Stages and when they exist:
//! * `neighbour-grid`: rebuilt only when a particle has moved (or a search
//!   radius grown) by more than the skin since the last build
//!   ([`hydrokit_grid::GridCache`]); the summary counts builds and reuses;
//! * `density`: ρ, h, f, ∇·v, ∇×v every step;
//! * `forces`: the pair loop, with the viscosity term only when the scene
//!   has viscosity (`()` otherwise, which compiles to nothing);
//! * `energy-equation`: du/dt inside the force loop, only in the energy
//!   and pressure–energy formulations of an adiabatic gas (the latter
//!   also gathers the smoothed pressure P̄ at the start of each force
//!   pass; no other formulation computes it);
//! * `thermal-update`: kicks of u or A, only when something changes them
//!   (the energy equation, or viscous heating); an inviscid entropy run
//!   leaves A constant and never runs it;
//! * `viscosity-switch`: the Balsara limiter or the time-dependent α,
//!   only when the viscosity has such a switch;
//! * `gather` (only with `physics.scheme = "sphenix"`): the pass between
//!   density and forces that sums ∇²u, the neighbours' largest α_V and the
//!   pair signal speed ([`hydrokit_sph::gather_neighbours`]), after which
//!   the SPHENIX switches are advanced over the step just taken and the
//!   force loop runs with [`hydrokit_viscosity::Sphenix`] as its pair term.
//!   The switches thus use this step's sums, as SWIFT's gradient loop
//!   does, at the cost of one more neighbour pass per step.
//!
//! The summary also counts `particle-force-evaluations` (particles whose
//! density and forces were evaluated, summed over passes), next to
//! `particle-force-evaluations (global equivalent)` (particles × passes,
//! what updating everyone at every pass costs) and `sub-steps` (force
//! passes after the initial one); the two counts differ only with block
//! timesteps.
//!
//! # Block timesteps (`numerics.block_timesteps = true`)
//!
//! Hierarchical power-of-two steps ([`hydrokit_time::BlockSteps`]). One
//! call of [`Simulation::step`]`(dt)` is one big step with Δt_max = dt,
//! made of sub-steps. Each particle's criterion is the global step's
//! Courant condition C h_i / max(v_sig,i, c_i); [`Simulation::dt`] offers
//! Δt_max = min(max_i Δt_i, 2^3 min_i Δt_i) (the run driver shortens it to
//! land on output times), and the scheduler keeps 7 more bins below the
//! smallest, so a criterion may fall 128x within a big step before the run
//! stops with a timestep collapse. A big step:
//! 1. bins from the criteria (forces are current for everyone: the last
//!    sub-step of a big step has every particle active), the 4x neighbour
//!    limiter, opening half-kicks v_i + (Δt_i/2) a_i for everyone;
//! 2. per sub-step: drift every position by the sub-step with its
//!    half-kicked velocity; predict every velocity and thermal variable
//!    from its last kick, v_i(t) = v_i(t_i) + (t − t_i) a_i (for the
//!    active ones that is the global step's v^(n+½) + Δt/2 a); density for
//!    the active particles and their inactive neighbours (the limiter's
//!    lists), forces for the active particles only
//!    ([`hydrokit_sph::compute_density_active`],
//!    [`hydrokit_sph::compute_forces_active`]; P and c for everyone), so an
//!    active particle's force sees its neighbours' ρ_j, h_j and f_j at the
//!    current positions, as the global step does;
//!    closing half-kicks and new bins for the active ones; the neighbour
//!    limiter, which may shorten the new steps and wake up running ones;
//!    the active particles' opening half-kicks; and for each woken
//!    particle the correction of its opening half-kick to the shortened
//!    step (v −= a (Δt_old − Δt_new)/2, likewise the thermal variable) and
//!    of its drift since that kick (x −= (t − t_i) a (Δt_old − Δt_new)/2),
//!    so its step is exactly a KDK step of the shortened length;
//! 3. a time-dependent viscosity switch (Morris–Monaghan, Cullen–Dehnen)
//!    is advanced once per big step, by Δt_max, when every particle is
//!    synchronised; the Balsara limiter is re-evaluated at every sub-step.
//!
//! The limiter's neighbours are Verlet lists: pairs closer than
//! 1.3 × max(support h_i, support h_j) (wider than the density pass's
//! search radius, 1.05 × support, so a grid built for the lists serves the
//! density pass too), listed at the start of each big step
//! and listed again within it whenever a particle has drifted more than
//! 0.15 × the smallest support radius since, so every pair inside the
//! kernel support stays on the lists.

use crate::ic::{file_particles, particles, ParticleSetup};
use crate::input::Thermal;
use crate::scene::{EosKind, Initial, Scene, SPHENIX};
use crate::sim::{
    Comparison, Conserved, Geometry, Series, SimError, SimState, Simulation, StateError,
};
use hydrokit_exact::riemann::{solve, Primitive as P1};
use hydrokit_exact::sedov::Sedov;
use hydrokit_grid::{permuted, Axis, GridBuild, GridCache, GridCacheState, SimBox};
use hydrokit_kernel::{Kernel, KernelKind, KernelVisitor};
use hydrokit_sph::{
    compute_density_active, compute_density_cached, compute_forces_active, compute_forces_cached,
    gather_neighbours, DensityConfig, Eos, ForceReport, Formulation, PairTerm, Particles, SphError,
};
use hydrokit_time::{BlockKick, BlockSteps, Kick, TimeError};
use hydrokit_viscosity::{AnySwitch, ConfiguredViscosity, Sphenix, SphenixParams, SphenixState};
use nalgebra::SVector;
use rayon::prelude::*;

#[path = "sph_spread.rs"]
mod spread;
pub use spread::{lead, serve};

/// Builds the SPH pipeline of a scene.
pub fn build(scene: &Scene) -> Result<Box<dyn Simulation>, SimError> {
    let kernel = scene.physics.kernel_or_default();
    match scene.dimension {
        1 => kernel.dispatch::<1, _>(Builder(scene)),
        2 => kernel.dispatch::<2, _>(Builder(scene)),
        3 => kernel.dispatch::<3, _>(Builder(scene)),
        d => Err(SimError::Build(format!("dimension {d}"))),
    }
}

struct Builder<'a>(&'a Scene);

/// Whether the scene asks for SPHENIX (`physics.scheme = "sphenix"`).
fn is_sphenix(scene: &Scene) -> bool {
    scene.physics.scheme.as_deref() == Some(SPHENIX)
}

/// SWIFT's `resolution_eta` = 1.2348 (its usual value: 48 neighbours with
/// the cubic spline in 3-D), defined with SWIFT's smoothing length
/// h_S = 2σ (Dehnen & Aly 2012; σ² = ∫ r² W dV / d, the kernel's variance)
/// and support H = γ_K h_S. hydrokit's h is H/SUPPORT, so the same support
/// (the same neighbours) needs η = η_S γ_K/SUPPORT = η_S/(2σ), σ in units
/// of hydrokit's h: for m6 σ² = SECOND_MOMENT/d, giving η = 0.8731 (1-D),
/// 0.8883 (2-D), 0.9038 (3-D) against SWIFT's 1.2348 (γ_K = 2.195775 in
/// 3-D: 1.2348 × 2.195775 / 3 = 0.9038).
fn sphenix_eta<K: Kernel<D>, const D: usize>() -> f64 {
    const SWIFT_ETA: f64 = 1.2348;
    SWIFT_ETA / swift_h_per_h::<K, D>()
}

/// SWIFT's smoothing length per hydrokit h for kernel `K`: SWIFT's h is
/// 2σ with σ² = ∫ r² W dV / d the kernel's variance (Dehnen & Aly 2012,
/// §2.1), so 2 (SECOND_MOMENT/d)^½.
fn swift_h_per_h<K: Kernel<D>, const D: usize>() -> f64 {
    2.0 * (K::SECOND_MOMENT / D as f64).sqrt()
}

impl<const D: usize> KernelVisitor<D> for Builder<'_> {
    type Output = Result<Box<dyn Simulation>, SimError>;
    fn visit<K: Kernel<D>>(self, kernel: K) -> Self::Output {
        Ok(Box::new(SphPipeline::<K, D>::new(kernel, self.0)?))
    }
}

#[derive(Debug, Clone, Default)]
struct Counts {
    density: u64,
    forces: u64,
    viscosity: u64,
    energy_equation: u64,
    thermal: u64,
    switch: u64,
    /// Gather passes (SPHENIX only; saved only then, so the state of
    /// every other scene keeps its keys).
    gather: u64,
    kicks: u64,
    drifts: u64,
    force_evaluations: u64,
    global_equivalent: u64,
    sub_steps: u64,
    woken: u64,
    relists: u64,
}

impl Counts {
    /// Every counter with its name in a saved state.
    fn fields(&mut self) -> [(&'static str, &mut u64); 13] {
        [
            ("density", &mut self.density),
            ("forces", &mut self.forces),
            ("viscosity", &mut self.viscosity),
            ("energy-equation", &mut self.energy_equation),
            ("thermal", &mut self.thermal),
            ("switch", &mut self.switch),
            ("kicks", &mut self.kicks),
            ("drifts", &mut self.drifts),
            ("force-evaluations", &mut self.force_evaluations),
            ("global-equivalent", &mut self.global_equivalent),
            ("sub-steps", &mut self.sub_steps),
            ("woken", &mut self.woken),
            ("relists", &mut self.relists),
        ]
    }
}

/// Vectors as one flat array, components fastest.
fn flatten<const D: usize>(v: &[SVector<f64, D>]) -> Vec<f64> {
    v.iter().flat_map(|x| x.iter().copied()).collect()
}

/// The inverse of [`flatten`] for `n` vectors.
fn unflatten<const D: usize>(
    state: &SimState,
    key: &str,
    n: usize,
) -> Result<Vec<SVector<f64, D>>, StateError> {
    let flat = state.array(key, n * D)?;
    Ok(flat
        .chunks_exact(D)
        .map(SVector::<f64, D>::from_column_slice)
        .collect())
}

/// A box as 3 numbers per axis: (0, 0, 0) open, (1, lo, hi) periodic.
fn box_to_array<const D: usize>(simbox: &SimBox<D>) -> Vec<f64> {
    simbox
        .axes()
        .iter()
        .flat_map(|a| match *a {
            Axis::Open => [0.0, 0.0, 0.0],
            Axis::Periodic { lo, hi } => [1.0, lo, hi],
        })
        .collect()
}

/// The inverse of [`box_to_array`].
fn box_from_array<const D: usize>(state: &SimState, key: &str) -> Result<SimBox<D>, StateError> {
    let a = state.array(key, 3 * D)?;
    let mut axes = [Axis::Open; D];
    for (k, axis) in axes.iter_mut().enumerate() {
        *axis = match a[3 * k] {
            0.0 => Axis::Open,
            1.0 => Axis::Periodic {
                lo: a[3 * k + 1],
                hi: a[3 * k + 2],
            },
            other => {
                return Err(StateError::Invalid {
                    key: key.to_string(),
                    reason: format!("axis {k} has kind {other}, expected 0 (open) or 1 (periodic)"),
                })
            }
        };
    }
    SimBox::new(axes).map_err(|e| StateError::Invalid {
        key: key.to_string(),
        reason: e.to_string(),
    })
}

/// Δt_max offered by [`Simulation::dt`] in block mode is at most
/// 2^`CAP_BIN` times the smallest particle step.
/// Deeper hierarchies save few more force evaluations (on the 2-D Sedov
/// test of `tests/e2e/block.rs`, 24% of the global step's at 2^3, 21% at
/// 2^6) while each big step re-lists and re-bins every particle.
const CAP_BIN: u32 = 3;
/// Bins the scheduler keeps below 2^-`CAP_BIN` Δt_max, for criteria that
/// fall within a big step.
const SPARE_BINS: u32 = 7;
/// Search radius of the limiter's Verlet lists in units of the support
/// radius: 0.3 of the support covers both particles of a pair drifting
/// 0.15 × support before a relist.
const LIST_MARGIN: f64 = 1.3;

/// The per-particle state of block timesteps.
#[derive(Debug, Clone, Default)]
struct Block<const D: usize> {
    /// Half-kicked velocities and the velocities of each particle's last
    /// kick.
    vel: BlockKick<SVector<f64, D>>,
    /// The same for the thermal variable.
    thermal: BlockKick<f64>,
    /// The last kick time, from the start of the big step.
    t_kick: Vec<f64>,
    /// Each particle's criterion.
    dt_crit: Vec<f64>,
    /// The active particles of the sub-step.
    active: Vec<usize>,
    /// The active particles and their inactive limiter-list neighbours:
    /// the particles whose density is evaluated at the sub-step.
    refresh: Vec<usize>,
    /// Membership marks of `refresh`.
    marked: Vec<bool>,
    /// Verlet lists of the limiter (CSR: `start[i]..start[i+1]`).
    start: Vec<usize>,
    list: Vec<u32>,
    /// Distance drifted by each particle since the lists were made.
    moved: Vec<f64>,
    /// Relist when a particle has drifted this far.
    relist_at: f64,
}

/// The assembled SPH pipeline for kernel `K` in `D` dimensions.
pub struct SphPipeline<K: Kernel<D>, const D: usize> {
    kernel: K,
    eos: Eos,
    gamma: f64,
    density: DensityConfig,
    viscosity: Option<ConfiguredViscosity>,
    /// SPHENIX's switches and pair term (`physics.scheme = "sphenix"`).
    sphenix: Option<Sphenix>,
    cache: GridCache<D>,
    cfl: f64,
    thermal_changes: bool,
    particles: Particles<D>,
    /// Each particle's number in the scene's initial conditions (its
    /// stable id): the particles are kept in the neighbour grid's cell
    /// order, and outputs, errors and checkpoints speak of ids.
    ids: Vec<usize>,
    simbox: SimBox<D>,
    initial: Initial,
    t: f64,
    steps: u64,
    counts: Counts,
    /// The global step's half-kicked velocities ([`hydrokit_time::Kick`]).
    kick_v: Kick<SVector<f64, D>>,
    /// The global step's half-kicked thermal variable.
    kick_thermal: Kick<f64>,
    block: Option<Block<D>>,
    /// The copy of the particles that keeps a step's starting state.
    saved: Option<Particles<D>>,
    /// The particle IDs of a file's initial conditions, in scene order
    /// (written as the `id` column).
    file_ids: Option<Vec<u64>>,
    /// One rank's part of a distributed run ([`lead`], [`serve`]): the
    /// particles are then this rank's own and its halo copies.
    spread: Option<Box<spread::Spread<D>>>,
}

fn physics_error(step: u64, time: f64, e: impl std::fmt::Display) -> SimError {
    SimError::Physics {
        step,
        time,
        message: e.to_string(),
    }
}

impl<K: Kernel<D>, const D: usize> SphPipeline<K, D> {
    /// Builds the particles and the stages, and evaluates the initial
    /// densities and forces.
    pub fn new(kernel: K, scene: &Scene) -> Result<Self, SimError> {
        let ph = &scene.physics;
        let eta = Self::eta(scene)?;
        let formulation = Self::formulation(scene);
        let swift_h_per_h = swift_h_per_h::<K, D>();
        let (setup, given, file_ids): (ParticleSetup<D>, _, _) = match &scene.initial {
            Initial::File { .. } => {
                let f = file_particles::<D>(&scene.initial, eta, swift_h_per_h)
                    .map_err(SimError::Build)?;
                (f.setup, Some(f.thermal), f.ids)
            }
            _ => (
                particles(&scene.initial, ph.gamma, &kernel, eta).map_err(SimError::Build)?,
                None,
                None,
            ),
        };
        let gamma = ph.gamma;
        let isothermal = ph.eos == EosKind::Isothermal;
        // The thermal variable from the intended density and pressure; a
        // file's is taken as it is where it is the formulation's own
        // variable, else converted below once the SPH density is known.
        let thermal: Vec<f64> = match &given {
            None => setup
                .rho
                .iter()
                .zip(&setup.p)
                .map(|(&rho, &p)| match (ph.eos, formulation) {
                    (EosKind::Isothermal, _) => 0.0,
                    (_, Formulation::Entropy) => p / rho.powf(gamma),
                    (_, Formulation::Energy | Formulation::PressureEnergy) => {
                        p / ((gamma - 1.0) * rho)
                    }
                })
                .collect(),
            Some(_) if isothermal => vec![0.0; setup.x.len()],
            Some(t) => t.values().to_vec(),
        };
        let convert = given.filter(|t| {
            !isothermal
                && !matches!(
                    (formulation, t),
                    (Formulation::Entropy, Thermal::Entropy(_))
                        | (
                            Formulation::Energy | Formulation::PressureEnergy,
                            Thermal::InternalEnergy(_)
                        )
                )
        });
        let particles = Particles::new(setup.x, setup.v, setup.m, setup.h, thermal, formulation)
            .map_err(|e| SimError::Build(e.to_string()))?;
        let h_max = particles.h.iter().copied().fold(0.0, f64::max);
        let skin = scene.numerics.skin.unwrap_or(0.3) * K::SUPPORT * h_max;
        let mut pipeline = Self::with_particles(kernel, scene, particles, setup.simbox, skin)?;
        pipeline.evaluate(0.0)?;
        if let Some(t) = convert {
            // The file's variable to the formulation's with the SPH density
            // (as SWIFT converts u to A after its first density pass), and
            // the densities and forces again with it.
            let rho = &pipeline.particles.rho;
            let thermal: Vec<f64> = t
                .values()
                .iter()
                .zip(rho)
                .map(|(&value, &rho)| match (&t, formulation) {
                    (Thermal::InternalEnergy(_), _) => {
                        (gamma - 1.0) * value / rho.powf(gamma - 1.0)
                    }
                    (Thermal::Entropy(_), _) => value * rho.powf(gamma - 1.0) / (gamma - 1.0),
                    (Thermal::Pressure(_), Formulation::Entropy) => value / rho.powf(gamma),
                    (Thermal::Pressure(_), _) => value / ((gamma - 1.0) * rho),
                })
                .collect();
            pipeline.particles.thermal = thermal;
            pipeline.evaluate(0.0)?;
        }
        pipeline.file_ids = file_ids;
        pipeline.adopt_cell_order();
        Ok(pipeline)
    }

    /// The scene's η (h = η (m/ρ)^(1/D)).
    fn eta(scene: &Scene) -> Result<f64, SimError> {
        let ph = &scene.physics;
        Ok(match (ph.eta, &ph.neighbours) {
            (Some(eta), _) => eta,
            // `neighbours` names a kernel recommendation: only the built-in
            // kernels, found by name, have one.
            (None, Some(n)) => K::NAME
                .parse::<KernelKind>()
                .map_err(|e| e.to_string())
                .and_then(|kind| n.eta(kind, D))
                .map_err(|why| SimError::Build(format!("physics.neighbours = {n}: {why}")))?,
            (None, None) if is_sphenix(scene) => sphenix_eta::<K, D>(),
            (None, None) => K::DEFAULT_ETA,
        })
    }

    /// The scene's formulation (SPHENIX evolves u; entropy otherwise).
    fn formulation(scene: &Scene) -> Formulation {
        scene.physics.formulation.unwrap_or(if is_sphenix(scene) {
            Formulation::Energy
        } else {
            Formulation::Entropy
        })
    }

    /// The stages of `scene` around `particles` in `simbox`, with a grid
    /// skin of `skin`; nothing evaluated yet.
    fn with_particles(
        kernel: K,
        scene: &Scene,
        particles: Particles<D>,
        simbox: SimBox<D>,
        skin: f64,
    ) -> Result<Self, SimError> {
        let ph = &scene.physics;
        let (gamma, formulation) = (ph.gamma, Self::formulation(scene));
        let eos = match ph.eos {
            EosKind::Adiabatic => Eos::adiabatic(ph.gamma),
            EosKind::Isothermal => Eos::isothermal(ph.sound_speed.unwrap_or(1.0)),
        }
        .map_err(|e| SimError::Build(e.to_string()))?;
        let n = particles.len();
        let viscosity = ph
            .viscosity
            .map(|v| v.build(n, gamma))
            .transpose()
            .map_err(|e| SimError::Build(e.to_string()))?;
        let sphenix = is_sphenix(scene)
            .then(|| Sphenix::new(n, K::SUPPORT, gamma, SphenixParams::default()))
            .transpose()
            .map_err(|e| SimError::Build(e.to_string()))?;
        let adiabatic = ph.eos == EosKind::Adiabatic;
        let thermal_changes = adiabatic && (formulation.evolves_u() || viscosity.is_some());
        let mut density = DensityConfig::for_kernel::<K, D>(&kernel);
        density.eta = Self::eta(scene)?;
        Ok(Self {
            kernel,
            eos,
            gamma,
            density,
            viscosity,
            sphenix,
            cache: GridCache::new(skin).map_err(|e| SimError::Build(e.to_string()))?,
            cfl: scene.numerics.cfl.unwrap_or(0.3),
            thermal_changes,
            particles,
            ids: (0..n).collect(),
            simbox,
            initial: scene.initial.clone(),
            t: 0.0,
            steps: 0,
            counts: Counts::default(),
            kick_v: Kick::default(),
            kick_thermal: Kick::default(),
            block: scene.numerics.block_timesteps.then(Block::default),
            saved: None,
            file_ids: None,
            spread: None,
        })
    }

    /// After a grid build: renumbers the particles (and every per-particle
    /// state) into the grid's cell order, so the pair loops read their
    /// neighbours' fields nearly sequentially. The grid answers for the
    /// new numbering; `ids` keeps each particle's scene number.
    fn adopt_cell_order(&mut self) {
        let Some(perm) = self.cache.adopt_cell_order() else {
            return;
        };
        self.particles
            .permute(&perm)
            .expect("the grid's order is a permutation of the particles");
        self.ids = permuted(&self.ids, &perm);
        if let Some(v) = &mut self.viscosity {
            // Each array is per particle when present (empty otherwise).
            let pick = |a: Vec<f64>| if a.is_empty() { a } else { permuted(&a, &perm) };
            let mut sw = v.viscosity.switch.state();
            sw.alpha = pick(sw.alpha);
            sw.factor = pick(sw.factor);
            sw.previous_div = sw.previous_div.map(pick);
            v.viscosity
                .switch
                .set_state(sw)
                .expect("a permuted state has the particle count");
        }
        if let Some(s) = &mut self.sphenix {
            let pick = |a: Vec<f64>| if a.is_empty() { a } else { permuted(&a, &perm) };
            let st = s.state();
            s.set_state(SphenixState {
                alpha_v: pick(st.alpha_v),
                alpha_d: pick(st.alpha_d),
                previous_div: st.previous_div.map(pick),
                balsara: pick(st.balsara),
            })
            .expect("a permuted state has the particle count");
        }
    }

    /// Speaks of particle `i` by its scene number.
    fn id(&self, i: usize) -> usize {
        self.ids.get(i).copied().unwrap_or(i)
    }

    /// A pass's error with its particle named by scene number.
    fn user_error(&self, e: SphError) -> SphError {
        e.renumbered(|i| self.id(i))
    }

    /// Density, switch, forces at the current positions and velocities,
    /// for every particle; `dt` is the step that led here (0 at the
    /// start), over which the SPHENIX switches are advanced.
    fn evaluate(&mut self, dt: f64) -> Result<(), SimError> {
        self.evaluate_set(None, self.t, dt)
    }

    /// [`Self::evaluate`] for the active particles of a block sub-step at
    /// `time`: density for the particles of `refresh` (the active ones
    /// and their neighbours), forces for the `active` ones; the others
    /// keep their ρ, h and forces (P and c are new for all).
    fn evaluate_active(
        &mut self,
        active: &[usize],
        refresh: &[usize],
        time: f64,
    ) -> Result<(), SimError> {
        self.evaluate_set(Some((active, refresh)), time, 0.0)
    }

    /// The shared pass: every particle when `set` is `None`, else the
    /// (active, refresh) sets of a block sub-step.
    fn evaluate_set(
        &mut self,
        set: Option<(&[usize], &[usize])>,
        time: f64,
        dt: f64,
    ) -> Result<(), SimError> {
        if self.spread.is_some() {
            // Global steps only (block timesteps are refused on ranks).
            return self.evaluate_spread(time);
        }
        let step = self.steps;
        let (k, b, p, d, c) = (
            &self.kernel,
            &self.simbox,
            &mut self.particles,
            &self.density,
            &mut self.cache,
        );
        let density = match set {
            None => compute_density_cached(k, b, p, d, c),
            Some((_, refresh)) => compute_density_active(k, b, p, d, c, refresh),
        };
        let report = density.map_err(|e| physics_error(step, time, self.user_error(e)))?;
        if set.is_none() {
            // The next full pass sweeps pairs first only if at least half
            // the particles met the tolerance at their starting h in this
            // one (the sweep finishes those and is wasted on the rest).
            self.density.first_pass = 2 * report.converged_at_start >= self.particles.len();
        }
        self.counts.density += 1;
        self.update_balsara();
        if self.sphenix.is_some() {
            // P and c for the Balsara factors and the gather pass.
            self.update_eos();
        }
        if let Some(s) = &mut self.sphenix {
            let p = &mut self.particles;
            s.update_balsara(p);
            let sums =
                gather_neighbours(&self.kernel, &self.simbox, p, &s.gather(), &mut self.cache)
                    .map_err(|e| {
                        let e = e.renumbered(|i| self.ids.get(i).copied().unwrap_or(i));
                        physics_error(step, time, e)
                    })?;
            s.advance(p, &sums, dt);
            self.counts.gather += 1;
            self.counts.switch += 1;
        }
        fn forces<K: Kernel<D>, T: PairTerm<D>, const D: usize>(
            k: &K,
            b: &SimBox<D>,
            eos: &Eos,
            p: &mut Particles<D>,
            term: &T,
            c: &mut GridCache<D>,
            active: Option<&[usize]>,
        ) -> Result<ForceReport, SphError> {
            match active {
                None => compute_forces_cached(k, b, eos, p, term, c),
                Some(a) => compute_forces_active(k, b, eos, p, term, c, a),
            }
        }
        let active = set.map(|s| s.0);
        let (k, b, e, p, c) = (
            &self.kernel,
            &self.simbox,
            &self.eos,
            &mut self.particles,
            &mut self.cache,
        );
        let report = match (&self.viscosity, &self.sphenix) {
            (_, Some(s)) => {
                self.counts.viscosity += 1;
                forces(k, b, e, p, s, c, active)
            }
            (Some(v), None) => {
                self.counts.viscosity += 1;
                forces(k, b, e, p, v, c, active)
            }
            (None, None) => forces(k, b, e, p, &(), c, active),
        };
        let report = report.map_err(|e| physics_error(step, time, self.user_error(e)))?;
        self.counts.forces += 1;
        let n = self.particles.len() as u64;
        self.counts.force_evaluations += active.map_or(n, |a| a.len() as u64);
        self.counts.global_equivalent += n;
        if report.energy_equation {
            self.counts.energy_equation += 1;
        }
        Ok(())
    }

    /// The Balsara limiter's factors from the density pass just made (P
    /// and c first: the limiter needs c_i); nothing for other switches.
    fn update_balsara(&mut self) {
        let balsara = self
            .viscosity
            .as_ref()
            .is_some_and(|v| matches!(v.viscosity.switch, AnySwitch::Balsara(_)));
        if balsara {
            self.update_eos();
            if let Some(v) = &mut self.viscosity {
                v.viscosity.switch.update(&self.particles);
            }
            self.counts.switch += 1;
        }
    }

    /// P and c of every particle from its ρ and thermal variable.
    fn update_eos(&mut self) {
        let (p, eos) = (&mut self.particles, &self.eos);
        let formulation = p.formulation;
        p.p.par_iter_mut()
            .zip(p.c.par_iter_mut())
            .zip(p.rho.par_iter().zip(p.thermal.par_iter()))
            .with_min_len(1024)
            .for_each(|((pi, ci), (&rho, &thermal))| {
                *pi = eos.pressure(formulation, rho, thermal);
                *ci = eos.sound_speed(rho, *pi);
            });
    }

    /// The error of particle `index` (by number) whose `quantity` is not
    /// physical ([`Self::check_one`]).
    fn unstable(&self, (index, quantity, value): (usize, &'static str, f64)) -> SimError {
        SimError::Unstable {
            step: self.steps,
            time: self.t,
            element: "particle",
            index: self.id(index),
            quantity,
            value,
        }
    }

    /// Particle i's step: the Courant condition C h_i / v_sig,i with
    /// v_sig ≥ c_i from the force pass (Monaghan 1997 signal speed).
    fn criterion(&self, i: usize) -> Result<f64, SimError> {
        let p = &self.particles;
        let v_sig = p.v_sig[i].max(p.c[i]);
        hydrokit_time::criteria::sph_courant(self.cfl, p.h[i], v_sig).map_err(|e| {
            let id = self.id(i);
            physics_error(self.steps, self.t, format!("particle {id}: {e}"))
        })
    }

    /// The limiter's Verlet lists from the current positions and h.
    fn relist(&mut self) -> Result<(), SimError> {
        let (step, time) = (self.steps, self.t);
        let Some(b) = &mut self.block else {
            return Ok(());
        };
        let p = &mut self.particles;
        let n = p.len();
        let half_box = (0..D)
            .filter_map(|a| self.simbox.period(a).map(|l| 0.5 * l))
            .fold(f64::INFINITY, f64::min);
        // The density pass's cap (room left for the grid's skin); the
        // radii are wider than its search, so the density pass reuses a
        // grid built here.
        let cap = (half_box - self.cache.skin()).max(0.0) * (1.0 - 1e-9);
        let radii: Vec<f64> =
            p.h.iter()
                .map(|&h| (K::SUPPORT * h * LIST_MARGIN).min(cap))
                .collect();
        let grid = self
            .cache
            .get_wrapping(&self.simbox, &mut p.x, &radii)
            .map_err(|e| physics_error(step, time, e))?;
        b.start.clear();
        b.list.clear();
        for i in 0..n {
            b.start.push(b.list.len());
            let list = &mut b.list;
            grid.symmetric_one(&p.x, &radii, i, |j, _, _| {
                if j != i {
                    list.push(j as u32);
                }
            })
            .map_err(|e| physics_error(step, time, e))?;
        }
        b.start.push(b.list.len());
        let h_min = p.h.iter().copied().fold(f64::INFINITY, f64::min);
        b.relist_at = 0.15 * K::SUPPORT * h_min;
        b.moved.clear();
        b.moved.resize(n, 0.0);
        self.counts.relists += 1;
        Ok(())
    }

    /// One big step of block timesteps with Δt_max = `dt` (module docs).
    fn block_step(&mut self, dt: f64) -> Result<(), SimError> {
        let n = self.particles.len();
        let (step, t0) = (self.steps, self.t);
        let mut sched =
            BlockSteps::new(n, dt, CAP_BIN + SPARE_BINS).map_err(|e| physics_error(step, t0, e))?;
        let dt_crit = (0..n)
            .map(|i| self.criterion(i))
            .collect::<Result<Vec<_>, _>>()?;
        sched
            .start(&dt_crit)
            .map_err(|e| physics_error(step, t0, e))?;
        self.relist()?;
        let mut b = self.block.take().expect("block mode");
        b.dt_crit = dt_crit;
        let result = self.block_substeps(dt, &mut sched, &mut b);
        self.block = Some(b);
        result
    }

    fn block_substeps(
        &mut self,
        dt: f64,
        sched: &mut BlockSteps,
        b: &mut Block<D>,
    ) -> Result<(), SimError> {
        let n = self.particles.len();
        let step = self.steps;
        let thermal = self.thermal_changes;
        let limit = |sched: &mut BlockSteps, b: &Block<D>| {
            sched.limit(|i, f| {
                for &j in &b.list[b.start[i]..b.start[i + 1]] {
                    f(j as usize)
                }
            })
        };
        limit(sched, b);
        // Opening half-kicks of everyone.
        let p = &mut self.particles;
        let t0 = self.t;
        let kick_error = |e: TimeError<std::convert::Infallible>| physics_error(step, t0, e);
        let step_dt = |i| sched.step_dt(i);
        b.vel.open_all(step_dt, &p.v, &p.dvdt).map_err(kick_error)?;
        if thermal {
            b.thermal
                .open_all(step_dt, &p.thermal, &p.dthermal_dt)
                .map_err(kick_error)?;
        }
        b.t_kick.clear();
        b.t_kick.resize(n, 0.0);
        self.counts.kicks += 1;
        let mut tau = 0.0;
        while let Some(dt_sub) = sched.advance() {
            tau += dt_sub;
            if sched.is_done() {
                tau = dt;
            }
            let time = self.t + tau;
            // Drift everyone; predict velocities and thermal variables
            // from each particle's last kick.
            let p = &mut self.particles;
            b.vel
                .drift_predict(
                    dt_sub,
                    tau,
                    &b.t_kick,
                    &mut p.x,
                    &mut p.v,
                    &p.dvdt,
                    &mut b.moved,
                )
                .map_err(kick_error)?;
            if thermal {
                b.thermal
                    .predict(tau, &b.t_kick, &mut p.thermal, &p.dthermal_dt)
                    .map_err(kick_error)?;
            }
            self.counts.drifts += 1;
            sched.active_into(&mut b.active);
            let active = std::mem::take(&mut b.active);
            // The active particles' forces need the density, h and f of
            // every neighbour at the current positions. A neighbour's
            // stale values (from its last kick) are a first-order error:
            // on the 2-D Sedov blast the energy error then fell only as
            // CFL^0.7 and stayed at -2.7e-3 at C = 0.3, 64^2. Predicting
            // them from ∇·v (as GADGET-2 drifts inactive particles) misses
            // the onset of compression at an arriving shock (+3.3e-3,
            // order 1.5); evaluating them restores order 2.
            b.marked.resize(n, false);
            b.refresh.clear();
            for &i in &active {
                if !b.marked[i] {
                    b.marked[i] = true;
                    b.refresh.push(i);
                }
                for &j in &b.list[b.start[i]..b.start[i + 1]] {
                    let j = j as usize;
                    if !b.marked[j] {
                        b.marked[j] = true;
                        b.refresh.push(j);
                    }
                }
            }
            for &i in &b.refresh {
                b.marked[i] = false;
            }
            let refresh = std::mem::take(&mut b.refresh);
            let evaluated = self.evaluate_active(&active, &refresh, time);
            b.refresh = refresh;
            evaluated?;
            self.counts.sub_steps += 1;
            // Closing half-kicks and new bins of the active particles.
            for &i in &active {
                let p = &mut self.particles;
                let half = 0.5 * sched.step_dt(i);
                b.vel.close(i, half, &mut p.v, &p.dvdt);
                if thermal {
                    b.thermal.close(i, half, &mut p.thermal, &p.dthermal_dt);
                }
                b.t_kick[i] = tau;
                let crit = self.criterion(i)?;
                b.dt_crit[i] = crit;
                sched
                    .restart(i, crit)
                    .map_err(|e| physics_error(step, time, e))?;
            }
            self.counts.kicks += 1;
            if thermal {
                self.counts.thermal += 1;
            }
            if b.moved.iter().copied().fold(0.0, f64::max) > b.relist_at {
                self.block = Some(std::mem::take(b));
                self.relist()?;
                *b = self.block.take().expect("block mode");
            }
            let woken = limit(sched, b);
            self.counts.woken += woken.len() as u64;
            // Opening half-kicks of the new steps (none at the end), and
            // the woken particles' corrections to their shortened steps.
            let p = &self.particles;
            for &i in &active {
                let half = 0.5 * sched.step_dt(i);
                b.vel.open(i, half, &p.v, &p.dvdt);
                if thermal {
                    b.thermal.open(i, half, &p.thermal, &p.dthermal_dt);
                }
            }
            let p = &mut self.particles;
            for w in woken {
                let i = w.element;
                let cut = 0.5 * (w.old_dt - w.new_dt);
                // The drift since its kick used the longer half-kick too.
                b.vel
                    .wake_drifted(i, cut, tau - b.t_kick[i], &mut p.x, &p.dvdt);
                if thermal {
                    b.thermal.wake(i, cut, &p.dthermal_dt);
                }
            }
            b.active = active;
        }
        if let Some(v) = &mut self.viscosity {
            if matches!(
                v.viscosity.switch,
                AnySwitch::MorrisMonaghan(_) | AnySwitch::CullenDehnen(_)
            ) {
                v.viscosity.switch.advance(&self.particles, dt);
                self.counts.switch += 1;
            }
        }
        Ok(())
    }

    /// The first particle (by number) whose state is not physical, with
    /// the quantity and its value; the scan is parallel.
    fn check(&self) -> Result<(), (usize, &'static str, f64)> {
        let first = (0..self.particles.len())
            .into_par_iter()
            .with_min_len(4096)
            .position_first(|i| self.check_one(i).is_err());
        match first {
            Some(i) => self.check_one(i),
            None => Ok(()),
        }
    }

    fn check_one(&self, i: usize) -> Result<(), (usize, &'static str, f64)> {
        let p = &self.particles;
        if !(p.rho[i].is_finite() && p.rho[i] > 0.0) {
            return Err((i, "rho", p.rho[i]));
        }
        if !(p.thermal[i].is_finite() && p.thermal[i] >= 0.0) {
            let q = match p.formulation {
                Formulation::Entropy => "entropy A",
                Formulation::Energy | Formulation::PressureEnergy => "u",
            };
            return Err((i, q, p.thermal[i]));
        }
        if let Some(k) = (0..D).find(|&k| !(p.x[i][k].is_finite() && p.v[i][k].is_finite())) {
            return Err((i, "position or velocity", p.v[i][k]));
        }
        if !p.p[i].is_finite() {
            return Err((i, "pressure", p.p[i]));
        }
        // Finite fields can still overflow the energy (a huge entropy
        // or velocity): the totals of the summary must stay finite.
        let e = p.m[i] * (0.5 * p.v[i].norm_squared() + self.internal_energy(i));
        if !e.is_finite() {
            return Err((i, "energy m (v^2/2 + u)", e));
        }
        Ok(())
    }

    fn internal_energy(&self, i: usize) -> f64 {
        let p = &self.particles;
        match (self.eos, p.formulation) {
            (Eos::Isothermal { .. }, _) => 0.0,
            (_, Formulation::Energy | Formulation::PressureEnergy) => p.thermal[i],
            (_, Formulation::Entropy) => {
                p.thermal[i] * p.rho[i].powf(self.gamma - 1.0) / (self.gamma - 1.0)
            }
        }
    }

    /// [`Simulation::step`] on a thread of the pool.
    fn step_on_pool(&mut self, dt: f64) -> Result<(), SimError> {
        // The last good state, kept in a copy whose arrays are reused.
        let mut saved = self.saved.take().unwrap_or_else(|| self.particles.clone());
        saved.clone_from(&self.particles);
        let first_pass = self.density.first_pass;
        if self.spread.is_some() {
            return self.step_spread(dt, saved, first_pass);
        }
        let stepped = if self.block.is_some() {
            self.block_step(dt)
        } else {
            self.kdk(dt)
        };
        let result = stepped.and_then(|()| self.check().map_err(|e| self.unstable(e)));
        match result {
            Ok(()) => {
                self.saved = Some(saved);
                self.t += dt;
                self.steps += 1;
                self.adopt_cell_order();
                Ok(())
            }
            Err(e) => {
                self.particles = saved;
                self.density.first_pass = first_pass;
                Err(e)
            }
        }
    }

    /// [`Self::step_on_pool`] on one rank of a distributed run: every
    /// rank's particles checked, renumbered together; a failure puts this
    /// rank's particles back as they were before the step.
    fn step_spread(
        &mut self,
        dt: f64,
        saved: Particles<D>,
        first_pass: bool,
    ) -> Result<(), SimError> {
        self.keep_spread();
        // The check is collective: a rank whose step failed joins it too.
        let stepped = self.kdk(dt);
        let checked = self.check_spread(stepped.is_err());
        let result = stepped.and(checked);
        match result {
            Ok(()) => {
                self.saved = Some(saved);
                self.t += dt;
                self.steps += 1;
                self.renumber_spread()
            }
            Err(e) => {
                self.restore_spread(saved);
                self.density.first_pass = first_pass;
                Err(e)
            }
        }
    }

    /// One global kick-drift-kick step with the leapfrog of
    /// `hydrokit-time` ([`Kick`]): the opening half-kick, the drift and
    /// the velocity (and thermal variable) predicted at the step's end for
    /// the forces, then the closing half-kick with the new rates.
    fn kdk(&mut self, dt: f64) -> Result<(), SimError> {
        let (step, t) = (self.steps, self.t);
        let kick_error = |e: TimeError<std::convert::Infallible>| physics_error(step, t, e);
        let p = &mut self.particles;
        self.kick_v
            .open_drift(dt, &mut p.x, &mut p.v, &p.dvdt)
            .map_err(kick_error)?;
        self.counts.kicks += 1;
        self.counts.drifts += 1;
        self.counts.sub_steps += 1;
        if self.thermal_changes {
            self.kick_thermal
                .open(dt, &mut p.thermal, &p.dthermal_dt)
                .map_err(kick_error)?;
            self.counts.thermal += 1;
        }
        self.evaluate(dt)?;
        if let Some(v) = &mut self.viscosity {
            if matches!(
                v.viscosity.switch,
                AnySwitch::MorrisMonaghan(_) | AnySwitch::CullenDehnen(_)
            ) {
                v.viscosity.switch.advance(&self.particles, dt);
                self.counts.switch += 1;
            }
        }
        let p = &mut self.particles;
        self.kick_v
            .close(dt, &mut p.v, &p.dvdt)
            .map_err(kick_error)?;
        self.counts.kicks += 1;
        if self.thermal_changes {
            self.kick_thermal
                .close(dt, &mut p.thermal, &p.dthermal_dt)
                .map_err(kick_error)?;
            self.counts.thermal += 1;
        }
        Ok(())
    }

    /// Volume-weighted L1 of `f(i)` against `exact(i)` over particles
    /// where `inside(i)`.
    fn l1(
        &self,
        inside: impl Fn(usize) -> bool,
        f: impl Fn(usize) -> f64,
        exact: impl Fn(usize) -> f64,
    ) -> f64 {
        let p = &self.particles;
        let (mut e, mut vol) = (0.0, 0.0);
        for i in 0..p.rho.len() {
            if inside(i) {
                let dv = p.m[i] / p.rho[i];
                e += (f(i) - exact(i)).abs() * dv;
                vol += dv;
            }
        }
        if vol > 0.0 {
            e / vol
        } else {
            f64::NAN
        }
    }
}

impl<K: Kernel<D>, const D: usize> Simulation for SphPipeline<K, D> {
    fn method(&self) -> &'static str {
        "sph"
    }
    fn dimension(&self) -> usize {
        D
    }
    fn elements(&self) -> usize {
        self.particles.x.len()
    }
    fn time(&self) -> f64 {
        self.t
    }
    fn steps(&self) -> u64 {
        self.steps
    }

    /// The global step: the smallest particle criterion. With block
    /// timesteps: Δt_max = min(max_i Δt_i, 2^3 min_i Δt_i), the longest
    /// step any particle may take, capped so the hierarchy starts a big
    /// step at most 3 bins deep.
    fn dt(&mut self) -> Result<f64, SimError> {
        if self.spread.is_some() {
            return self.dt_spread();
        }
        // The smallest and largest criterion in parallel (min and max do
        // not depend on the order); an invalid one is reported by the
        // first particle that has it.
        let n = self.particles.len();
        let (mut dt, dt_largest) = (0..n)
            .into_par_iter()
            .with_min_len(4096)
            .map(|i| self.criterion(i).map_or((f64::NAN, f64::NAN), |d| (d, d)))
            .reduce(
                || (f64::INFINITY, 0.0_f64),
                |a, b| {
                    if a.0.is_nan() || b.0.is_nan() {
                        (f64::NAN, f64::NAN)
                    } else {
                        (a.0.min(b.0), a.1.max(b.1))
                    }
                },
            );
        if dt.is_nan() {
            for i in 0..n {
                self.criterion(i)?;
            }
        }
        if self.block.is_some() {
            dt = dt_largest.min(dt * (1u64 << CAP_BIN) as f64);
        }
        if dt.is_finite() {
            Ok(dt)
        } else {
            Err(physics_error(
                self.steps,
                self.t,
                "every signal speed is zero: no timestep (a cold gas at rest)",
            ))
        }
    }

    fn dt_limiter(&self) -> (&'static str, usize) {
        let mut best = (f64::INFINITY, 0);
        for i in 0..self.particles.len() {
            if let Ok(d) = self.criterion(i) {
                if d < best.0 {
                    best = (d, i);
                }
            }
        }
        ("particle", self.id(best.1))
    }

    fn save_state(&self) -> SimState {
        let p = &self.particles;
        let mut s = SimState::default();
        s.put_scalar("t", self.t);
        s.put_counter("steps", self.steps);
        s.put_counter("particles", p.len() as u64);
        // The particles in their cell order, with each one's scene number.
        s.put_array("ids", self.ids.iter().map(|&k| k as f64).collect());
        for (name, value) in self.counts.clone().fields() {
            s.put_counter(&format!("count.{name}"), *value);
        }
        // Which way the next full density pass starts (it decides bits).
        s.put_counter("density.first-pass", self.density.first_pass as u64);
        for (name, v) in [("x", &p.x), ("v", &p.v), ("dvdt", &p.dvdt)] {
            s.put_array(name, flatten(v));
        }
        for (name, v) in [
            ("m", &p.m),
            ("h", &p.h),
            ("rho", &p.rho),
            ("thermal", &p.thermal),
            ("p", &p.p),
            ("c", &p.c),
            ("f", &p.f),
            ("dthermal_dt", &p.dthermal_dt),
            ("div_v", &p.div_v),
            ("curl_v", &p.curl_v),
            ("v_sig", &p.v_sig),
        ] {
            s.put_array(name, v.clone());
        }
        // The neighbour grid: its build inputs, so a restart rebuilds the
        // same grid and visits neighbours in the same order.
        let cache = self.cache.state();
        s.put_scalar("grid.skin", cache.skin);
        s.put_counter("grid.builds", cache.builds);
        s.put_counter("grid.reuses", cache.reuses);
        if let Some(b) = cache.built {
            s.put_array("grid.box", box_to_array(&b.simbox));
            s.put_counter("grid.built-particles", b.positions.len() as u64);
            s.put_array("grid.positions", flatten(&b.positions));
            s.put_array("grid.radii", b.radii);
        }
        if let Some(sx) = &self.sphenix {
            let st = sx.state();
            s.put_counter("count.gather", self.counts.gather);
            s.put_array("sphenix.alpha_v", st.alpha_v);
            s.put_array("sphenix.alpha_d", st.alpha_d);
            s.put_array("sphenix.balsara", st.balsara);
            if let Some(prev) = st.previous_div {
                s.put_array("sphenix.previous_div", prev);
            }
        }
        if let Some(v) = &self.viscosity {
            let sw = v.viscosity.switch.state();
            s.put_array("switch.alpha", sw.alpha);
            s.put_array("switch.factor", sw.factor);
            if let Some(prev) = sw.previous_div {
                s.put_array("switch.previous_div", prev);
            }
        }
        s
    }

    fn restore_state(&mut self, s: &SimState) -> Result<(), StateError> {
        let n = self.particles.len();
        let saved_n = s.counter("particles")?;
        if saved_n != n as u64 {
            return Err(StateError::Invalid {
                key: "particles".into(),
                reason: format!("{saved_n} saved, the scene makes {n}"),
            });
        }
        let t = s.time("t")?;
        let ids = s.array("ids", n)?;
        let mut seen = vec![false; n];
        for &id in ids {
            let k = id as usize;
            if !(id >= 0.0 && id.fract() == 0.0 && k < n && !seen[k]) {
                return Err(StateError::Invalid {
                    key: "ids".into(),
                    reason: format!("{id} is not a particle number below {n}, or repeats"),
                });
            }
            seen[k] = true;
        }
        self.ids = ids.iter().map(|&k| k as usize).collect();
        let p = &mut self.particles;
        p.x = unflatten(s, "x", n)?;
        p.v = unflatten(s, "v", n)?;
        p.dvdt = unflatten(s, "dvdt", n)?;
        for (name, v) in [
            ("m", &mut p.m),
            ("h", &mut p.h),
            ("rho", &mut p.rho),
            ("thermal", &mut p.thermal),
            ("p", &mut p.p),
            ("c", &mut p.c),
            ("f", &mut p.f),
            ("dthermal_dt", &mut p.dthermal_dt),
            ("div_v", &mut p.div_v),
            ("curl_v", &mut p.curl_v),
            ("v_sig", &mut p.v_sig),
        ] {
            *v = s.array(name, n)?.to_vec();
        }
        p.validate().map_err(|e| StateError::Invalid {
            key: "particles".into(),
            reason: e.to_string(),
        })?;
        let built = match s.counters.get("grid.built-particles") {
            Some(&m) => {
                let m = usize::try_from(m).map_err(|_| StateError::Invalid {
                    key: "grid.built-particles".into(),
                    reason: format!("{m} is too large"),
                })?;
                Some(GridBuild {
                    simbox: box_from_array(s, "grid.box")?,
                    positions: unflatten(s, "grid.positions", m)?,
                    radii: s.array("grid.radii", m)?.to_vec(),
                })
            }
            None => None,
        };
        self.cache = GridCache::from_state(GridCacheState {
            skin: s.scalar("grid.skin")?,
            built,
            builds: s.counter("grid.builds")?,
            reuses: s.counter("grid.reuses")?,
        })
        .map_err(|e| StateError::Invalid {
            key: "grid".into(),
            reason: e.to_string(),
        })?;
        if let Some(v) = &mut self.viscosity {
            // The switch checks the counts against its particles.
            let sw = hydrokit_viscosity::SwitchState {
                alpha: s.arrays.get("switch.alpha").cloned().unwrap_or_default(),
                previous_div: s.arrays.get("switch.previous_div").cloned(),
                factor: s.arrays.get("switch.factor").cloned().unwrap_or_default(),
            };
            v.viscosity
                .switch
                .set_state(sw)
                .map_err(|e| StateError::Invalid {
                    key: "switch".into(),
                    reason: e.to_string(),
                })?;
        }
        for (name, value) in self.counts.fields() {
            *value = s.counter(&format!("count.{name}"))?;
        }
        if let Some(sx) = &mut self.sphenix {
            self.counts.gather = s.counter("count.gather")?;
            let st = SphenixState {
                alpha_v: s.array("sphenix.alpha_v", n)?.to_vec(),
                alpha_d: s.array("sphenix.alpha_d", n)?.to_vec(),
                balsara: s.arrays.get("sphenix.balsara").cloned().unwrap_or_default(),
                previous_div: s.arrays.get("sphenix.previous_div").cloned(),
            };
            sx.set_state(st).map_err(|e| StateError::Invalid {
                key: "sphenix".into(),
                reason: e.to_string(),
            })?;
        }
        // Saved since the key was added to format 2; earlier files start
        // with the sweep on, as a new run does.
        self.density.first_pass = s.counters.get("density.first-pass").is_none_or(|&c| c != 0);
        self.t = t;
        self.steps = s.counter("steps")?;
        Ok(())
    }

    /// The step runs on a thread of rayon's pool: its many short parallel
    /// loops then start from a worker instead of each being injected into
    /// the pool and waited for (on small sets that cost more than the loops).
    fn step(&mut self, dt: f64) -> Result<(), SimError> {
        rayon::scope(|_| self.step_on_pool(dt))
    }

    fn columns(&self) -> Vec<(String, Vec<f64>)> {
        let p = &self.particles;
        let n = p.x.len();
        let axes = ["x", "y", "z"];
        let mut cols = Vec::new();
        for (k, name) in axes.iter().enumerate().take(D) {
            let mut xs: Vec<f64> = p.x.iter().map(|x| x[k]).collect();
            // Positions drift past periodic edges between grid rebuilds:
            // report them wrapped.
            if let Some(l) = self.simbox.period(k) {
                let lo = match self.simbox.axes()[k] {
                    hydrokit_grid::Axis::Periodic { lo, .. } => lo,
                    hydrokit_grid::Axis::Open => 0.0,
                };
                for x in &mut xs {
                    *x = lo + (*x - lo).rem_euclid(l);
                    // rem_euclid of a tiny negative offset rounds to l.
                    if *x >= lo + l {
                        *x = lo;
                    }
                }
            }
            cols.push((name.to_string(), xs));
        }
        cols.push(("rho".into(), p.rho.clone()));
        for (k, name) in ["vx", "vy", "vz"].iter().enumerate().take(D) {
            cols.push((name.to_string(), p.v.iter().map(|v| v[k]).collect()));
        }
        cols.push(("p".into(), p.p.clone()));
        cols.push((
            "u".into(),
            (0..n).map(|i| self.internal_energy(i)).collect(),
        ));
        cols.push(("m".into(), p.m.clone()));
        cols.push(("h".into(), p.h.clone()));
        // In the scene's particle order, whatever the order inside.
        for (_, col) in &mut cols {
            let mut user = vec![0.0; n];
            for (k, &id) in self.ids.iter().enumerate() {
                user[id] = col[k];
            }
            *col = user;
        }
        if let Some(ids) = &self.file_ids {
            cols.push(("id".into(), ids.iter().map(|&i| i as f64).collect()));
        }
        cols
    }

    fn geometry(&self) -> Geometry {
        Geometry::Particles {
            axes: self
                .simbox
                .axes()
                .iter()
                .map(|a| match *a {
                    Axis::Periodic { lo, hi } => Some((lo, hi)),
                    Axis::Open => None,
                })
                .collect(),
            swift_h_per_h: swift_h_per_h::<K, D>(),
        }
    }
    fn conserved(&self) -> Conserved {
        let p = &self.particles;
        let mut momentum = vec![0.0; D];
        let (mut mass, mut energy) = (0.0, 0.0);
        for i in 0..p.m.len() {
            mass += p.m[i];
            for (k, m) in momentum.iter_mut().enumerate() {
                *m += p.m[i] * p.v[i][k];
            }
            energy += p.m[i] * (0.5 * p.v[i].norm_squared() + self.internal_energy(i));
        }
        Conserved {
            mass,
            momentum,
            energy,
        }
    }

    fn stages(&self) -> Vec<(String, u64)> {
        let c = &self.counts;
        let mut stages = vec![
            ("neighbour-grid builds".into(), self.cache.builds()),
            ("neighbour-grid reuses".into(), self.cache.reuses()),
            ("density".into(), c.density),
            ("forces".into(), c.forces),
            ("viscosity".into(), c.viscosity),
            ("energy-equation".into(), c.energy_equation),
            ("thermal-update".into(), c.thermal),
            ("viscosity-switch".into(), c.switch),
            ("kick".into(), c.kicks),
            ("drift".into(), c.drifts),
            ("particle-force-evaluations".into(), c.force_evaluations),
            (
                "particle-force-evaluations (global equivalent)".into(),
                c.global_equivalent,
            ),
            ("sub-steps".into(), c.sub_steps),
            ("block-limiter wake-ups".into(), c.woken),
            ("block-limiter relists".into(), c.relists),
        ];
        if self.sphenix.is_some() {
            stages.insert(8, ("gather (sphenix)".into(), c.gather));
        }
        stages
    }

    fn compare(&self) -> Vec<Comparison> {
        let p = &self.particles;
        let t = self.t;
        let n = p.x.len();
        match self.initial {
            Initial::ShockTube {
                left, right, x0, ..
            } if D == 1 && t > 0.0 => {
                let Ok(sol) = solve(
                    P1::new(left.rho, left.v, left.p),
                    P1::new(right.rho, right.v, right.p),
                    self.gamma,
                ) else {
                    return Vec::new();
                };
                // The main tube lives on [0, 1] of the mirrored box.
                let xs: Vec<f64> = p.x.iter().map(|x| x[0].rem_euclid(2.0)).collect();
                let inside = |i: usize| (0.0..=1.0).contains(&xs[i]);
                let exact_at = |x: f64| sol.sample((x - x0) / t);
                let fine: Vec<f64> = (0..=1000).map(|k| k as f64 / 1000.0).collect();
                let mut out = Vec::new();
                type Getter<'a> = Box<dyn Fn(usize) -> f64 + 'a>;
                type Quantity<'a> = (&'static str, Getter<'a>, fn(&P1) -> f64);
                let quantities: [Quantity; 3] = [
                    ("rho", Box::new(|i| p.rho[i]), |w| w.rho),
                    ("v", Box::new(|i| p.v[i][0]), |w| w.u),
                    ("p", Box::new(|i| p.p[i]), |w| w.p),
                ];
                for (name, get, pick) in quantities {
                    let l1 = self.l1(inside, &get, |i| pick(&exact_at(xs[i])));
                    let mut idx: Vec<usize> = (0..n).filter(|&i| inside(i)).collect();
                    idx.sort_by(|&a, &b| xs[a].total_cmp(&xs[b]));
                    out.push(Comparison {
                        quantity: name.into(),
                        abscissa: "x".into(),
                        numerical: Series {
                            x: idx.iter().map(|&i| xs[i]).collect(),
                            y: idx.iter().map(|&i| get(i)).collect(),
                        },
                        exact: Series {
                            x: fine.clone(),
                            y: fine.iter().map(|&x| pick(&exact_at(x))).collect(),
                        },
                        l1,
                    });
                }
                out
            }
            Initial::Sedov { energy, rho, .. } if D >= 2 && t > 0.0 => {
                let Ok(sedov) = Sedov::new(D, self.gamma, energy, rho) else {
                    return Vec::new();
                };
                let r: Vec<f64> = (0..n)
                    .map(|i| self.simbox.separation(&p.x[i], &SVector::zeros()).norm())
                    .collect();
                let exact_rho = |r: f64| sedov.profile(r, t).map(|s| s.rho).unwrap_or(rho);
                let l1 = self.l1(|i| r[i] < 0.5, |i| p.rho[i], |i| exact_rho(r[i]));
                let r_max = 0.5;
                let fine: Vec<f64> = (1..=1000).map(|k| k as f64 * r_max / 1000.0).collect();
                vec![Comparison {
                    quantity: "rho".into(),
                    abscissa: "r".into(),
                    numerical: Series {
                        x: r.clone(),
                        y: p.rho.clone(),
                    },
                    exact: Series {
                        x: fine.clone(),
                        y: fine.iter().map(|&r| exact_rho(r)).collect(),
                    },
                    l1,
                }]
            }
            Initial::Noh { rho, speed, .. } if D >= 2 && t > 0.0 => {
                let Ok(noh) = hydrokit_exact::noh::Noh::new(D, self.gamma, rho, speed) else {
                    return Vec::new();
                };
                let r: Vec<f64> = p.x.iter().map(|x| x.norm()).collect();
                let exact_rho = |r: f64| noh.profile(r, t).map(|s| s.rho).unwrap_or(f64::NAN);
                // Gas now inside r came from r + speed t ≤ 1 (the box's
                // inscribed radius): beyond, the box edge is felt.
                let valid = (1.0 - speed * t).max(0.0);
                let l1 = self.l1(|i| r[i] < valid, |i| p.rho[i], |i| exact_rho(r[i]));
                let fine: Vec<f64> = (1..=1000).map(|k| k as f64 * valid / 1000.0).collect();
                vec![Comparison {
                    quantity: "rho".into(),
                    abscissa: "r".into(),
                    numerical: Series {
                        x: r.clone(),
                        y: p.rho.clone(),
                    },
                    exact: Series {
                        x: fine.clone(),
                        y: fine.iter().map(|&r| exact_rho(r)).collect(),
                    },
                    l1,
                }]
            }
            Initial::UniformBox { rho, .. } => {
                // The state should stay uniform: ρ against its initial
                // value, along x (the noise of the arrangement).
                let l1 = self.l1(|_| true, |i| p.rho[i], |_| rho);
                vec![Comparison {
                    quantity: "rho".into(),
                    abscissa: "x".into(),
                    numerical: Series {
                        x: p.x.iter().map(|x| x[0]).collect(),
                        y: p.rho.clone(),
                    },
                    exact: Series {
                        x: vec![0.0, 1.0],
                        y: vec![rho, rho],
                    },
                    l1,
                }]
            }
            Initial::Gresho { .. } if D == 2 => {
                let vortex = hydrokit_exact::gresho::GreshoChan::default();
                let centre = SVector::<f64, D>::from_element(0.5);
                let mut r = Vec::with_capacity(n);
                let mut vphi = Vec::with_capacity(n);
                for i in 0..n {
                    let d = self.simbox.separation(&p.x[i], &centre);
                    let rr = d.norm();
                    r.push(rr);
                    // v_φ = (x v_y − y v_x)/r.
                    vphi.push(if rr > 0.0 {
                        (d[0] * p.v[i][1] - d[1] * p.v[i][0]) / rr
                    } else {
                        0.0
                    });
                }
                let l1 = self.l1(|i| r[i] < 0.5, |i| vphi[i], |i| vortex.v_phi(r[i]));
                let fine: Vec<f64> = (0..=1000).map(|k| k as f64 * 0.5 / 1000.0).collect();
                vec![Comparison {
                    quantity: "v_phi".into(),
                    abscissa: "r".into(),
                    numerical: Series { x: r, y: vphi },
                    exact: Series {
                        x: fine.clone(),
                        y: fine.iter().map(|&r| vortex.v_phi(r)).collect(),
                    },
                    l1,
                }]
            }
            _ => Vec::new(),
        }
    }
}
