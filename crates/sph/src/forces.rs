//! The fused pair loop: pressure force with grad-h terms, the energy
//! equation, and any extra pair term (artificial viscosity) in one pass.

use crate::ranks::failed_before_sweep;
use crate::{Eos, Formulation, Held, Particles, SphError};
use hydrokit_grid::{GridCache, Pruned, SimBox, PAIR_CHUNK};
use hydrokit_kernel::Kernel;
use nalgebra::SVector;
use rayon::prelude::*;
use std::sync::atomic::{AtomicU64, Ordering::Relaxed};

/// One interacting pair as an extra pair term sees it. Gradients are with
/// respect to r_i; `grad_i` uses h_i, `grad_j` uses h_j, so the symmetrised
/// kernel gradient is their mean.
#[derive(Debug, Clone, Copy)]
pub struct Pair<'a, const D: usize> {
    /// The particle whose rates are being summed.
    pub i: usize,
    /// Its neighbour.
    pub j: usize,
    /// r_ij = r_i − r_j (minimum image).
    pub dx: SVector<f64, D>,
    /// |r_ij|.
    pub r: f64,
    /// v_ij = v_i − v_j.
    pub v_ij: SVector<f64, D>,
    /// ∇_i W_ij(h_i).
    pub grad_i: SVector<f64, D>,
    /// ∇_i W_ij(h_j).
    pub grad_j: SVector<f64, D>,
    /// Every particle field (ρ, P, c, h, ∇·v, ...).
    pub particles: &'a Particles<D>,
}

/// What an extra pair term adds to particle i.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PairRates<const D: usize> {
    /// Contribution to dv_i/dt.
    pub dvdt: SVector<f64, D>,
    /// Contribution to du_i/dt or dA_i/dt (the formulation's variable).
    pub dthermal_dt: f64,
    /// The pair's signal speed; particle i keeps the largest, with c_i as
    /// the floor, in [`Particles::v_sig`] for the timestep criterion.
    pub signal: f64,
}

impl<const D: usize> PairRates<D> {
    /// Nothing.
    pub fn zero() -> Self {
        Self {
            dvdt: SVector::zeros(),
            dthermal_dt: 0.0,
            signal: 0.0,
        }
    }
}

/// An extra term evaluated inside the force pair loop (artificial
/// viscosity, conductivity, a user's own law). It must be antisymmetric in
/// its force for momentum to be conserved. `()` is the empty term: it
/// inlines to nothing, so a scene without shocks pays nothing.
///
/// A user's term, a linear pair drag dv_i/dt = −κ Σ_j m_j v_ij W̄_ij with
/// W̄_ij = ½[W_ij(h_i) + W_ij(h_j)] (antisymmetric, so momentum is kept):
///
/// ```
/// use hydrokit_grid::SimBox;
/// use hydrokit_kernel::{CubicSpline, Kernel};
/// use hydrokit_sph::*;
/// use nalgebra::Vector1;
///
/// struct Drag {
///     kappa: f64,
/// }
/// impl PairTerm<1> for Drag {
///     fn rates(&self, pair: &Pair<'_, 1>) -> PairRates<1> {
///         let p = pair.particles;
///         let w = |h| Kernel::<1>::w(&CubicSpline, pair.r, h);
///         let w_bar = 0.5 * (w(p.h[pair.i]) + w(p.h[pair.j]));
///         PairRates { dvdt: pair.v_ij * (-self.kappa * p.m[pair.j] * w_bar), ..PairRates::zero() }
///     }
/// }
///
/// let n = 100;
/// let d = 1.0 / n as f64;
/// let x: Vec<Vector1<f64>> = (0..n).map(|k| Vector1::new((k as f64 + 0.5) * d)).collect();
/// let v = x.iter().map(|x| Vector1::new((6.0 * x[0]).sin())).collect();
/// let mut p = Particles::new(x, v, vec![d; n], vec![1.2 * d; n], vec![1.0; n], Formulation::Entropy)?;
/// let simbox = SimBox::<1>::periodic([0.0], [1.0])?;
/// compute_density(&CubicSpline, &simbox, &mut p, &DensityConfig::for_kernel::<_, 1>(&CubicSpline))?;
/// let eos = Eos::adiabatic(1.4)?;
/// compute_forces(&CubicSpline, &simbox, &eos, &mut p, &())?;
/// let without = p.dvdt.clone();
/// compute_forces(&CubicSpline, &simbox, &eos, &mut p, &Drag { kappa: 1.0 })?;
/// let drag: Vec<f64> = (0..n).map(|i| (p.dvdt[i] - without[i])[0]).collect();
/// assert!(drag.iter().any(|a| a.abs() > 1e-3)); // it acts on each particle...
/// let net: f64 = (0..n).map(|i| p.m[i] * drag[i]).sum();
/// assert!(net.abs() < 1e-12); // ...with no net force
/// # Ok::<(), SphError>(())
/// ```
pub trait PairTerm<const D: usize>: Sync {
    /// The rates this term adds to particle `pair.i` from `pair.j`.
    fn rates(&self, pair: &Pair<'_, D>) -> PairRates<D>;

    /// The rates this term adds to both particles of the pair, (to i from
    /// j, to j from i), for the force loop that evaluates each pair once.
    /// The default calls [`PairTerm::rates`] from each side (the pair seen
    /// from j: r_ji = −r_ij, v_ji = −v_ij, ∇_j W_ji(h_j) = −∇_i W_ij(h_j));
    /// a term overrides it to share the work of the two sides, and must
    /// agree with the default to round-off.
    #[inline(always)]
    fn rates_both(&self, pair: &Pair<'_, D>) -> (PairRates<D>, PairRates<D>) {
        (self.rates(pair), self.rates(&pair.swapped()))
    }
}

impl<const D: usize> PairTerm<D> for () {
    #[inline(always)]
    fn rates(&self, _pair: &Pair<'_, D>) -> PairRates<D> {
        PairRates::zero()
    }

    #[inline(always)]
    fn rates_both(&self, _pair: &Pair<'_, D>) -> (PairRates<D>, PairRates<D>) {
        (PairRates::zero(), PairRates::zero())
    }
}

impl<'a, const D: usize> Pair<'a, D> {
    /// The same pair seen from j.
    #[inline(always)]
    pub fn swapped(&self) -> Pair<'a, D> {
        Pair {
            i: self.j,
            j: self.i,
            dx: -self.dx,
            r: self.r,
            v_ij: -self.v_ij,
            grad_i: -self.grad_j,
            grad_j: -self.grad_i,
            particles: self.particles,
        }
    }
}

/// What the force pass did.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ForceReport {
    /// Pair interactions (each pair counted once per particle of it, so a
    /// pair evaluated once for both counts 2).
    pub interactions: u64,
    /// Whether the energy equation was evaluated.
    pub energy_equation: bool,
}

/// Pressure, sound speed, accelerations and thermal rates.
///
/// First P_i and c_i from `eos` (P = (γ−1)ρu, P = Aρ^γ or P = c_s²ρ), then,
/// over every pair with |r_ij| < max(SUPPORT h_i, SUPPORT h_j):
///
/// dv_i/dt = −Σ_j m_j [f_i P_i/ρ_i² ∇_i W_ij(h_i) + f_j P_j/ρ_j² ∇_i W_ij(h_j)]
/// (Springel & Hernquist 2002; Price 2012), and in the energy formulation
/// du_i/dt = f_i P_i/ρ_i² Σ_j m_j v_ij·∇_i W_ij(h_i) (seed). In the entropy
/// formulation, and for an isothermal gas, no energy-equation work is done;
/// dA/dt (or du/dt) is then only what `extra` adds. Needs ρ and f from
/// [`crate::compute_density`].
///
/// In the pressure–energy formulation ([`Formulation::PressureEnergy`],
/// Hopkins 2013, MNRAS 428, 2840; the equations as in SWIFT's
/// `src/hydro/PressureEnergy/hydro_iact.h` and `hydro.h`, which is the
/// source checked) a gather at the converged h first gives
/// P̄_i = (γ − 1) Σ_j m_j u_j W_ij(h_i) (self included) and
/// ∂P̄_i/∂h_i = (γ − 1) Σ_j m_j u_j ∂W_ij(h_i)/∂h_i; P_i is set to P̄_i and
/// c_i = sqrt(γ P̄_i/ρ_i) (SWIFT's sound speed for the scheme). Then
///
/// dv_i/dt = −(γ−1)² Σ_j m_j u_i u_j [f_ij/P̄_i ∇_i W_ij(h_i) + f_ji/P̄_j ∇_i W_ij(h_j)],
/// du_i/dt = (γ−1)² Σ_j m_j u_i u_j f_ij/P̄_i v_ij·∇_i W_ij(h_i),
///
/// with the grad-h term f_ij = 1 − h_i f_i ∂P̄_i/∂h_i / (d (γ−1) ρ_i u_j),
/// f_i = 1/Ω_i the density pass's factor. SWIFT writes the same term with
/// the number density n_i (its h follows n); here h follows ρ, so ρ_i
/// takes n_i's place (the two are the same for equal masses). The sums are
/// evaluated as u_i u_j f_ij = u_i (u_j − g_i), g_i = h_i f_i ∂P̄_i/∂h_i /
/// (d (γ−1) ρ_i), so no u_j is divided by; a particle with P̄_i ≤ 0 gets
/// no pressure–energy terms. Each pair's force is equal and opposite and
/// the energy equation is the work it does, so momentum and energy are
/// conserved pairwise. An isothermal `eos` is refused
/// ([`SphError::InvalidParameter`] naming `formulation`). Each pair is evaluated once and applied to
/// both particles, on the grid's colour schedule
/// ([`hydrokit_grid::Pruned::par_pairs_once`]): every particle's sums are
/// written by one thread at a time in a fixed order, so results do not
/// depend on the thread count.
pub fn compute_forces<K: Kernel<D>, T: PairTerm<D>, const D: usize>(
    kernel: &K,
    simbox: &SimBox<D>,
    eos: &Eos,
    particles: &mut Particles<D>,
    extra: &T,
) -> Result<ForceReport, SphError> {
    compute_forces_cached(
        kernel,
        simbox,
        eos,
        particles,
        extra,
        &mut GridCache::new(0.0)?,
    )
}

/// [`compute_forces`] with the neighbour grid kept in `cache` (shared with
/// [`crate::compute_density_cached`], whose larger search radii let the
/// force pass reuse the density pass's grid).
pub fn compute_forces_cached<K: Kernel<D>, T: PairTerm<D>, const D: usize>(
    kernel: &K,
    simbox: &SimBox<D>,
    eos: &Eos,
    particles: &mut Particles<D>,
    extra: &T,
    cache: &mut GridCache<D>,
) -> Result<ForceReport, SphError> {
    crate::error::on_pool(|| forces_core(kernel, simbox, eos, particles, extra, cache, None, None))
}

/// [`compute_forces_cached`] for the `active` particles only (block
/// timesteps): P and c are evaluated for every particle (from its current
/// ρ and thermal variable), then only the active ones get new dv/dt,
/// dthermal/dt and v_sig; the others keep theirs but act as neighbours
/// with their current positions, velocities, h, ρ, f, P and c. A subset
/// sums each active particle's pairs from its own side (the pair-once
/// sweep would visit every particle), so it agrees with
/// [`compute_forces_cached`] to round-off; with every particle active,
/// in order, it is that pass, bit for bit. `interactions` counts the
/// active particles' pairs. An index out of range is
/// [`SphError::ActiveIndex`].
pub fn compute_forces_active<K: Kernel<D>, T: PairTerm<D>, const D: usize>(
    kernel: &K,
    simbox: &SimBox<D>,
    eos: &Eos,
    particles: &mut Particles<D>,
    extra: &T,
    cache: &mut GridCache<D>,
    active: &[usize],
) -> Result<ForceReport, SphError> {
    crate::error::on_pool(|| {
        forces_core(
            kernel,
            simbox,
            eos,
            particles,
            extra,
            cache,
            Some(active),
            None,
        )
    })
}

/// [`compute_forces_cached`] (`active` = `None`) or
/// [`compute_forces_active`] on one rank of a distributed run
/// (see [`Held`](crate::Held)): `particles` are the rank's own and its
/// halo copies (with their owners' h, ρ, f and thermal variable), in the
/// relative order of every rank's particles, and `cache` holds their grid
/// in the whole set's layout. The own particles (with `active`, the own
/// ones it lists) get the one-process pass's dv/dt, dthermal/dt and v_sig,
/// bit for bit; what the pass leaves in a halo copy's rates is not its
/// owner's. The pair-once sweep (`active` = `None`) agrees its pair extent
/// through `held.ranks`; `interactions` counts the own particles' side of
/// each pair, so its sum over ranks is the one-process count. The
/// pressure–energy formulation, whose P̄ needs a second exchange between
/// its gather and its forces, is refused.
///
/// # Errors
/// As [`compute_forces_cached`]; [`SphError::HaloTooNarrow`] when an own
/// particle's support reaches beyond `held.covered`; a grid due for a
/// rebuild is [`hydrokit_grid::GridError::RebuildDue`]; another rank's
/// failure in the sweep is [`SphError::Ranks`].
#[allow(clippy::too_many_arguments)]
pub fn compute_forces_held<K: Kernel<D>, T: PairTerm<D>, const D: usize>(
    kernel: &K,
    simbox: &SimBox<D>,
    eos: &Eos,
    particles: &mut Particles<D>,
    extra: &T,
    cache: &mut GridCache<D>,
    active: Option<&[usize]>,
    held: &mut Held<'_>,
) -> Result<ForceReport, SphError> {
    crate::error::on_pool(|| {
        forces_core(
            kernel,
            simbox,
            eos,
            particles,
            extra,
            cache,
            active,
            Some(held),
        )
    })
}

/// The shared pass: every particle when `active` is `None`; callers run it
/// on a thread of the pool ([`crate::error::on_pool`]).
#[allow(clippy::too_many_arguments)]
fn forces_core<K: Kernel<D>, T: PairTerm<D>, const D: usize>(
    kernel: &K,
    simbox: &SimBox<D>,
    eos: &Eos,
    particles: &mut Particles<D>,
    extra: &T,
    cache: &mut GridCache<D>,
    active: Option<&[usize]>,
    mut held: Option<&mut Held<'_>>,
) -> Result<ForceReport, SphError> {
    let n = particles.len();
    // A subset makes no reduction: it may fail alone.
    if let Some(a) = active {
        crate::error::check_active(a, n)?;
    }
    let every = crate::error::every_particle(active, n);
    // The pair-once sweep, whose one reduction every rank makes: on ranks
    // for every particle (`active` = None).
    let sweep = match &held {
        Some(_) => active.is_none(),
        None => every,
    };
    let formulation = particles.formulation;
    let pressure_energy = formulation == Formulation::PressureEnergy;
    let checked = eos.validate().and_then(|()| {
        if held.is_some() && pressure_energy {
            return Err(SphError::InvalidParameter {
                name: "formulation",
                value: f64::NAN,
                reason: "pressure-energy is not distributed over ranks yet (its smoothed pressure needs a second halo exchange)",
            });
        }
        particles.validate()?;
        if let Some(h) = &held {
            h.check(n)?;
        }
        // Checked in order first, so the error names the first bad particle.
        if let Some(i) = particles
            .rho
            .par_iter()
            .with_min_len(4096)
            .position_first(|rho| !(rho.is_finite() && *rho > 0.0))
        {
            return Err(SphError::InvalidField {
                particle: i,
                field: "rho",
                value: particles.rho[i],
                reason: "must be > 0: run compute_density first",
            });
        }
        Ok(())
    });
    if let Err(e) = checked {
        return Err(failed_before_sweep(&mut held, sweep, e));
    }
    // Parallel: in the entropy form P = A ρ^γ is a powf per particle. The
    // pressure–energy formulation sets P = P̄ below instead.
    if !pressure_energy {
        particles
            .p
            .par_iter_mut()
            .zip(particles.c.par_iter_mut())
            .zip(particles.rho.par_iter().zip(particles.thermal.par_iter()))
            .with_min_len(1024)
            .for_each(|((p, c), (&rho, &thermal))| {
                *p = eos.pressure(formulation, rho, thermal);
                *c = eos.sound_speed(rho, *p);
            });
    }
    let gamma = match (*eos, pressure_energy) {
        (Eos::Adiabatic { gamma }, _) => gamma,
        (Eos::Isothermal { sound_speed }, true) => {
            return Err(SphError::InvalidParameter {
                name: "formulation",
                value: sound_speed,
                reason: "pressure-energy needs an adiabatic ideal gas, not an isothermal eos (value: its sound speed)",
            })
        }
        (Eos::Isothermal { .. }, false) => 1.0,
    };
    let energy =
        particles.formulation == Formulation::Energy && matches!(eos, Eos::Adiabatic { .. });
    let radii: Vec<f64> = particles
        .h
        .par_iter()
        .with_min_len(4096)
        .map(|&h| K::SUPPORT * h)
        .collect();
    // On a rank: every own particle's support within its halo.
    if let Some(h) = &held {
        if let Err(e) = h.check_radii(&radii) {
            return Err(failed_before_sweep(&mut held, sweep, e));
        }
    }
    let grid = match cache.get_wrapping(simbox, &mut particles.x, &radii) {
        Ok(grid) => grid.pruned(&particles.x, &radii).map_err(SphError::from),
        Err(e) => Err(e.into()),
    };
    let grid = match held.as_mut() {
        Some(h) if sweep => {
            let local = grid.as_ref().map(|v| v.pair_extent()).map_err(Clone::clone);
            let (r, s) = h.agree_extent(local)?;
            grid?.with_pair_extent(r, s).with_marked(&h.own_mask())?
        }
        _ => grid?,
    };
    let halo: Option<&[bool]> = held.as_ref().map(|h| h.halo);
    if pressure_energy {
        let (pbar, dpbar_dh) = smoothed_pressure(kernel, &grid, particles, gamma);
        particles.p = pbar;
        particles
            .c
            .par_iter_mut()
            .zip(particles.p.par_iter().zip(particles.rho.par_iter()))
            .with_min_len(1024)
            .for_each(|(c, (&pbar, &rho))| *c = eos.sound_speed(rho, pbar));
        let terms = PressureEnergyTerms::new::<D>(particles, gamma, &dpbar_dh);
        if every {
            let (sums, interactions) = pairs_once::<K, T, D, true, true>(
                kernel,
                &grid,
                particles,
                extra,
                Some(&terms),
                None,
            );
            write_sums(particles, &sums);
            return Ok(ForceReport {
                interactions,
                energy_equation: true,
            });
        }
        let rates =
            pair_loop::<K, T, D, true, true>(kernel, &grid, particles, extra, active, Some(&terms));
        return Ok(write_rates(particles, rates, active, true));
    }
    if sweep {
        let (sums, interactions) = if energy {
            pairs_once::<K, T, D, true, false>(kernel, &grid, particles, extra, None, halo)
        } else {
            pairs_once::<K, T, D, false, false>(kernel, &grid, particles, extra, None, halo)
        };
        write_sums(particles, &sums);
        return Ok(ForceReport {
            interactions,
            energy_equation: energy,
        });
    }
    // A rank's subset: its own listed particles; every own particle.
    let owned: Option<Vec<usize>> = halo.map(|h| match active {
        Some(a) => a.iter().copied().filter(|&i| !h[i]).collect(),
        None => (0..n).filter(|&i| !h[i]).collect(),
    });
    let active = owned.as_deref().or(active);
    let rates: Vec<LoopOut<D>> = if energy {
        pair_loop::<K, T, D, true, false>(kernel, &grid, particles, extra, active, None)
    } else {
        pair_loop::<K, T, D, false, false>(kernel, &grid, particles, extra, active, None)
    };
    Ok(write_rates(particles, rates, active, energy))
}

/// The pair-once sweep's sums into dv/dt, dthermal/dt and v_sig.
fn write_sums<const D: usize>(p: &mut Particles<D>, sums: &Sums) {
    p.dvdt
        .par_iter_mut()
        .zip(p.dthermal_dt.par_iter_mut())
        .zip(p.v_sig.par_iter_mut())
        .enumerate()
        .with_min_len(4096)
        .for_each(|(i, ((dv, dth), v_sig))| {
            *dv = SVector::from_fn(|d, _| sums.get(i, d));
            *dth = sums.get(i, D);
            *v_sig = sums.get(i, D + 1);
        });
}

/// A subset's (or every particle's) own-side sums into the particles.
fn write_rates<const D: usize>(
    particles: &mut Particles<D>,
    rates: Vec<LoopOut<D>>,
    active: Option<&[usize]>,
    energy: bool,
) -> ForceReport {
    let mut interactions = 0;
    for (k, out) in rates.into_iter().enumerate() {
        let i = active.map_or(k, |a| a[k]);
        particles.dvdt[i] = out.dvdt;
        particles.dthermal_dt[i] = out.dthermal_dt;
        particles.v_sig[i] = out.v_sig;
        interactions += out.pairs;
    }
    ForceReport {
        interactions,
        energy_equation: energy,
    }
}

/// P̄_i = (γ − 1) Σ_j m_j u_j W_ij(h_i) and ∂P̄_i/∂h_i =
/// (γ − 1) Σ_j m_j u_j ∂W_ij(h_i)/∂h_i, self included, for every particle
/// (SWIFT, `src/hydro/PressureEnergy/hydro_iact.h`, `runner_iact_density`,
/// and `hydro_end_density` in `hydro.h`). Each particle gathers its own
/// neighbours in the grid's fixed order: the same bits on any thread count.
fn smoothed_pressure<K: Kernel<D>, const D: usize>(
    kernel: &K,
    grid: &Pruned<'_, D>,
    p: &Particles<D>,
    gamma: f64,
) -> (Vec<f64>, Vec<f64>) {
    let g1 = gamma - 1.0;
    (0..p.len())
        .into_par_iter()
        .with_min_len(64)
        .map(|i| {
            let s = kernel.scale(p.h[i]);
            let (mut sum, mut dsum) = (0.0, 0.0);
            // The grid has been built from these arrays: the query cannot fail.
            let _ = grid.symmetric_one(i, |j, _dx, r| {
                let kv = kernel.eval_at(r, s);
                let mu = p.m[j] * p.thermal[j];
                sum += mu * kv.w;
                dsum += mu * kv.dw_dh;
            });
            (g1 * sum, g1 * dsum)
        })
        .unzip()
}

/// The per-particle factors of the pressure–energy force: with
/// g_i = h_i f_i ∂P̄_i/∂h_i / (d (γ−1) ρ_i), the pair weight of particle i
/// is (γ−1)² u_i f_ij/P̄_i u_j = a_i u_j − b_i, a_i = (γ−1)² u_i/P̄_i,
/// b_i = a_i g_i (both 0 where P̄_i ≤ 0).
pub(crate) struct PressureEnergyTerms {
    a: Vec<f64>,
    b: Vec<f64>,
}

impl PressureEnergyTerms {
    /// From the particles with P = P̄ already set and ∂P̄/∂h.
    fn new<const D: usize>(p: &Particles<D>, gamma: f64, dpbar_dh: &[f64]) -> Self {
        let g1 = gamma - 1.0;
        let pbar = &p.p;
        let (a, b) = (0..p.len())
            .into_par_iter()
            .with_min_len(4096)
            .map(|i| {
                if pbar[i].is_nan() || pbar[i] <= 0.0 {
                    return (0.0, 0.0);
                }
                let a = g1 * g1 * p.thermal[i] / pbar[i];
                let g = p.h[i] * p.f[i] * dpbar_dh[i] / (D as f64 * g1 * p.rho[i]);
                (a, a * g)
            })
            .unzip();
        Self { a, b }
    }
}

/// Particle i's own energy-equation rate from its pair sum `work`: the
/// pressure–energy pair weights already hold f_ij/P̄_i (`work` is du_i/dt),
/// the energy formulation factors f_i P_i/ρ_i² = `a_i` out of the sum, and
/// the entropy formulation has none.
#[inline(always)]
fn own_thermal_rate<const ENERGY: bool, const PE: bool>(a_i: f64, work: f64) -> f64 {
    if PE {
        work
    } else if ENERGY {
        a_i * work
    } else {
        0.0
    }
}

/// Per-particle sums of a pair-once sweep, `width` f64 slots per particle.
/// The sweep's schedule lets one thread at a time touch a particle, and
/// hands a block the writes of the blocks it waited for (acquire-release
/// counters in [`hydrokit_grid::Pruned::par_pairs_once`]), so relaxed loads
/// and stores suffice: the atomics only make the sharing expressible safely
/// (on x86-64 they compile to plain moves).
pub(crate) struct Sums {
    width: usize,
    data: Vec<AtomicU64>,
}

impl Sums {
    /// `n` particles, slot s of particle i starting at `init(i, s)`.
    pub(crate) fn new(n: usize, width: usize, init: impl Fn(usize, usize) -> f64 + Sync) -> Self {
        let data = (0..n * width)
            .into_par_iter()
            .with_min_len(4096)
            .map(|k| AtomicU64::new(init(k / width, k % width).to_bits()))
            .collect();
        Self { width, data }
    }

    /// Slot `s` of particle `i`.
    #[inline(always)]
    pub(crate) fn get(&self, i: usize, s: usize) -> f64 {
        f64::from_bits(self.data[i * self.width + s].load(Relaxed))
    }

    /// Adds `v` to slot `s` of particle `i`.
    #[inline(always)]
    pub(crate) fn add(&self, i: usize, s: usize, v: f64) {
        let a = &self.data[i * self.width + s];
        a.store((f64::from_bits(a.load(Relaxed)) + v).to_bits(), Relaxed);
    }

    /// Raises slot `s` of particle `i` to at least `v`.
    #[inline(always)]
    pub(crate) fn max(&self, i: usize, s: usize, v: f64) {
        let a = &self.data[i * self.width + s];
        a.store(f64::from_bits(a.load(Relaxed)).max(v).to_bits(), Relaxed);
    }
}

/// A block's scratch for the force loop over one [`hydrokit_grid::PairChunk`]: h_j, and
/// the gradient factors ∂W/∂r / |r_ij| at h_i and at h_j.
struct ChunkTerms {
    h_j: [f64; PAIR_CHUNK],
    f_i: [f64; PAIR_CHUNK],
    f_j: [f64; PAIR_CHUNK],
}

impl ChunkTerms {
    fn new() -> Self {
        Self {
            h_j: [0.0; PAIR_CHUNK],
            f_i: [0.0; PAIR_CHUNK],
            f_j: [0.0; PAIR_CHUNK],
        }
    }
}

/// The force loop over each pair once, applied to both particles: the
/// same sums as [`pair_loop`], each pair's terms added to i's running sum
/// and to j's slots (dv/dt, then the thermal rate, then v_sig). Returns
/// the sums and the interactions (2 per pair; with `halo`, a rank's, the
/// sides of its own particles only). `PE`: the pressure–energy
/// weights of `pe` (with `ENERGY`) instead of f P/ρ².
fn pairs_once<K: Kernel<D>, T: PairTerm<D>, const D: usize, const ENERGY: bool, const PE: bool>(
    kernel: &K,
    grid: &Pruned<'_, D>,
    p: &Particles<D>,
    extra: &T,
    pe: Option<&PressureEnergyTerms>,
    halo: Option<&[bool]>,
) -> (Sums, u64) {
    let (th, vs) = (D, D + 1);
    let sums = Sums::new(p.len(), D + 2, |i, s| if s == vs { p.c[i] } else { 0.0 });
    let q = p;
    // f P/ρ² once per particle, not per pair.
    let own: Vec<f64>;
    let (a, b): (&[f64], &[f64]) = match pe {
        Some(t) if PE => (&t.a, &t.b),
        _ => {
            own = (0..q.len())
                .into_par_iter()
                .with_min_len(4096)
                .map(|i| q.f[i] * q.p[i] / (q.rho[i] * q.rho[i]))
                .collect();
            (&own, &[])
        }
    };
    let pairs = grid.par_pairs_once_with(ChunkTerms::new, |cell, t, rank, i| {
        let (a_i, s_i, m_i, v_i) = (a[i], kernel.scale(q.h[i]), q.m[i], q.v[i]);
        let (u_i, b_i) = if PE { (q.thermal[i], b[i]) } else { (0.0, 0.0) };
        let mut acc = SVector::<f64, D>::zeros();
        let mut work = 0.0;
        let mut extra_thermal = 0.0;
        let mut v_sig = 0.0_f64;
        let mut count = 0u64;
        // A rank's halo particle: its pairs with the rank's own only.
        let foreign = halo.is_some_and(|h| h[i]);
        cell.after_chunks_marked(rank, foreign, |c| {
            let n = c.len();
            // Each pair's two sides; a rank counts its own particles' only.
            count += match halo {
                None => 2 * n as u64,
                Some(h) => {
                    (!h[i] as u64) * n as u64
                        + c.j().iter().filter(|&&j| !h[j as usize]).count() as u64
                }
            };
            for (h_j, &j) in t.h_j.iter_mut().zip(c.j()) {
                *h_j = q.h[j as usize];
            }
            // Over the chunk, without branches or look-ups (vectorised):
            // ∂W/∂r / r at h_i and h_j, the factors of ∇_i W_ij(h) =
            // r_ij ∂W/∂r / |r_ij| (Kernel::grad_w, the same bits).
            let (r, h_j) = (c.r(), &t.h_j[..n]);
            let (f_i, f_j) = (&mut t.f_i[..n], &mut t.f_j[..n]);
            for k in 0..n {
                f_i[k] = kernel.grad_factor_at(r[k], s_i);
                f_j[k] = kernel.grad_factor_at(r[k], kernel.scale(h_j[k]));
            }
            for (k, (&j, &r)) in c.j().iter().zip(c.r()).enumerate() {
                let j = j as usize;
                let dx = c.separation(k);
                let grad_i = dx * t.f_i[k];
                let grad_j = dx * t.f_j[k];
                // Pressure–energy: the pair weights a_i u_j − b_i and
                // a_j u_i − b_j; otherwise the particles' f P/ρ².
                let (w_i, w_j) = if PE {
                    (a_i * q.thermal[j] - b_i, a[j] * u_i - b[j])
                } else {
                    (a_i, a[j])
                };
                // ∇_j = −∇_i for both kernels: the pressure force is equal
                // and opposite, weighted by the other particle's mass.
                let force = grad_i * w_i + grad_j * w_j;
                acc -= force * q.m[j];
                let mut acc_j = force * m_i;
                let v_ij = v_i - q.v[j];
                let mut thermal_j = 0.0;
                if ENERGY && PE {
                    work += q.m[j] * w_i * v_ij.dot(&grad_i);
                    thermal_j = w_j * m_i * v_ij.dot(&grad_j);
                } else if ENERGY {
                    work += q.m[j] * v_ij.dot(&grad_i);
                    // du_j/dt: a_j m_i v_ji·∇_j W_ji(h_j) = a_j m_i v_ij·∇_i W_ij(h_j).
                    thermal_j = w_j * m_i * v_ij.dot(&grad_j);
                }
                let pair = Pair {
                    i,
                    j,
                    dx,
                    r,
                    v_ij,
                    grad_i,
                    grad_j,
                    particles: q,
                };
                let (to_i, to_j) = extra.rates_both(&pair);
                acc += to_i.dvdt;
                extra_thermal += to_i.dthermal_dt;
                v_sig = v_sig.max(to_i.signal);
                acc_j += to_j.dvdt;
                thermal_j += to_j.dthermal_dt;
                for d in 0..D {
                    sums.add(j, d, acc_j[d]);
                }
                sums.add(j, th, thermal_j);
                sums.max(j, vs, to_j.signal);
            }
        });
        for d in 0..D {
            sums.add(i, d, acc[d]);
        }
        let dthermal = own_thermal_rate::<ENERGY, PE>(a_i, work) + extra_thermal;
        sums.add(i, th, dthermal);
        sums.max(i, vs, v_sig);
        count
    });
    (sums, pairs)
}

/// One particle's sums.
struct LoopOut<const D: usize> {
    dvdt: SVector<f64, D>,
    dthermal_dt: f64,
    v_sig: f64,
    pairs: u64,
}

/// The loop itself, monomorphised on whether the energy equation is
/// needed and on the pressure–energy weights (`PE`, from `pe`).
fn pair_loop<K: Kernel<D>, T: PairTerm<D>, const D: usize, const ENERGY: bool, const PE: bool>(
    kernel: &K,
    grid: &Pruned<'_, D>,
    p: &Particles<D>,
    extra: &T,
    active: Option<&[usize]>,
    pe: Option<&PressureEnergyTerms>,
) -> Vec<LoopOut<D>> {
    let weight = |i: usize| -> f64 {
        match pe {
            Some(t) if PE => t.a[i],
            _ => p.f[i] * p.p[i] / (p.rho[i] * p.rho[i]),
        }
    };
    let b = |i: usize| -> f64 {
        match pe {
            Some(t) if PE => t.b[i],
            _ => 0.0,
        }
    };
    let one = |i: usize| {
        let a_i = weight(i);
        let (u_i, b_i) = (p.thermal[i], b(i));
        let h_i = p.h[i];
        let mut acc = SVector::<f64, D>::zeros();
        let mut work = 0.0;
        let mut extra_thermal = 0.0;
        let mut v_sig = p.c[i];
        let mut count = 0u64;
        // The grid has been built from these arrays: the query cannot fail.
        let _ = grid.symmetric_one(i, |j, dx, r| {
            if j == i {
                return;
            }
            count += 1;
            let grad_i = kernel.grad_w(dx, r, h_i);
            let grad_j = kernel.grad_w(dx, r, p.h[j]);
            let a_j = weight(j);
            let (w_i, w_j) = if PE {
                (a_i * p.thermal[j] - b_i, a_j * u_i - b(j))
            } else {
                (a_i, a_j)
            };
            let m_j = p.m[j];
            acc -= (grad_i * w_i + grad_j * w_j) * m_j;
            let v_ij = p.v[i] - p.v[j];
            if ENERGY && PE {
                work += m_j * w_i * v_ij.dot(&grad_i);
            } else if ENERGY {
                work += m_j * v_ij.dot(&grad_i);
            }
            let pair = Pair {
                i,
                j,
                dx: *dx,
                r,
                v_ij,
                grad_i,
                grad_j,
                particles: p,
            };
            let extra_rates = extra.rates(&pair);
            acc += extra_rates.dvdt;
            extra_thermal += extra_rates.dthermal_dt;
            v_sig = v_sig.max(extra_rates.signal);
        });
        let dthermal = own_thermal_rate::<ENERGY, PE>(a_i, work) + extra_thermal;
        LoopOut {
            dvdt: acc,
            dthermal_dt: dthermal,
            v_sig,
            pairs: count,
        }
    };
    match active {
        None => (0..p.len())
            .into_par_iter()
            .with_min_len(64)
            .map(one)
            .collect(),
        Some(active) => active
            .par_iter()
            .with_min_len(64)
            .map(|&i| one(i))
            .collect(),
    }
}

/// Two extra terms in the same loop (e.g. viscosity and conductivity):
/// rates add, signal speeds combine by the maximum.
impl<const D: usize, A: PairTerm<D>, B: PairTerm<D>> PairTerm<D> for (A, B) {
    #[inline(always)]
    fn rates(&self, pair: &Pair<'_, D>) -> PairRates<D> {
        combine(self.0.rates(pair), self.1.rates(pair))
    }

    #[inline(always)]
    fn rates_both(&self, pair: &Pair<'_, D>) -> (PairRates<D>, PairRates<D>) {
        let (a, b) = (self.0.rates_both(pair), self.1.rates_both(pair));
        (combine(a.0, b.0), combine(a.1, b.1))
    }
}

/// Two terms' rates together: rates add, signal speeds by the maximum.
#[inline(always)]
fn combine<const D: usize>(a: PairRates<D>, b: PairRates<D>) -> PairRates<D> {
    PairRates {
        dvdt: a.dvdt + b.dvdt,
        dthermal_dt: a.dthermal_dt + b.dthermal_dt,
        signal: a.signal.max(b.signal),
    }
}
