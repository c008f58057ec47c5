//! SPH scenes on the ranks of a distributed run: [`lead`] on rank 0 and
//! [`serve`] on the others, over any [`Transport`] (MPI in the CLI,
//! threads in the tests).
//!
//! Rank 0 builds the whole pipeline ([`SphPipeline::new`]: the initial
//! conditions, made or read on rank 0 only, and their first passes) and
//! scatters its particles in runs of their cell order, with the inputs of
//! the grid's last build; each rank holds its particles in a
//! [`Domain`] cut along that build ([`Domain::cut_as_built`]), so its grid
//! has the one-process grid's cells and order and rebuilds where one
//! process rebuilds. A step is the one-process kick-drift-kick step
//! ([`SphPipeline`]'s own code) with its two passes run as held passes on
//! every rank ([`hydrokit_sph::compute_density_held`],
//! [`hydrokit_sph::compute_forces_held`]), the halo copies refreshed after
//! the drift and after the density pass, and the reductions (the timestep,
//! the first-pass vote, the first unphysical particle) made of exact
//! values: every own particle gets the one-process bits.
//!
//! Rank 0 runs the ordinary driver on a [`Simulation`] that broadcasts each
//! call as a command (the timestep, a step, a gather, a scatter), so the
//! schedule of outputs and checkpoints is decided in one place. Outputs:
//! rank 0 gathers every particle into its whole pipeline and writes with
//! the one-process writers, so the files are the one-process files (at the
//! cost of the whole state's memory on rank 0, as one machine held before
//! the run was cut). A checkpoint holds the whole set and resumes on any
//! number of ranks. A failure is agreed by every rank inside the step's
//! collectives; the rank that met it sends its message, and rank 0 reports
//! it once, naming the rank.
//!
//! Not distributed yet (refused on more than one rank, named): block
//! timesteps, SPHENIX and the pressure–energy formulation.

use super::{box_from_array, box_to_array, Counts, SphPipeline};
use crate::scene::Scene;
use crate::sim::{Comparison, Conserved, Geometry, SimError, SimState, Simulation, StateError};
use hydrokit_grid::SimBox;
use hydrokit_kernel::{Kernel, KernelVisitor};
use hydrokit_sph::{
    compute_density_held, compute_forces_held, density_search_radii, sum_over_ranks, Domain,
    DomainConfig, ForceReport, Formulation, Particles, SphError, Transport,
};
use hydrokit_time::Kick;
use hydrokit_viscosity::{ConfiguredViscosity, SwitchState, ViscosityConfig};
use nalgebra::SVector;
use std::cell::{Cell, RefCell};
use std::sync::{Mutex, PoisonError};

/// Halo width at a cut, in supports beyond twice the skin: room for h to
/// grow before a widening.
const HALO: f64 = 1.3;
/// Most halo widenings per pass.
const MAX_WIDENINGS: usize = 6;

/// The part of a distributed run one rank holds, beside its pipeline.
pub(super) struct Spread<const D: usize> {
    /// The held particles' domain; its `particles` are the pipeline's
    /// while the pipeline steps them (they are swapped in for each
    /// collective step).
    domain: Domain<D>,
    /// In a mutex only to make the pipeline `Sync` (its parallel loops
    /// share it); a rank uses it from one thread at a time.
    transport: Mutex<Box<dyn Transport>>,
    /// Particles in the whole set.
    total: usize,
    skin: f64,
    /// One process's grid builds and reuses at the scatter.
    grid_base: (u64, u64),
    /// Which switch arrays the columns carry: α, the Balsara factor, the
    /// last ∇·v.
    present: [bool; 3],
    viscosity: Option<ViscosityConfig>,
    /// Before a step: the held particles' order and halo marks, ids and
    /// switch, put back if the step fails (with the step's saved copy of
    /// the particles).
    good: Option<Good<D>>,
    /// A step failed: the domain no longer fits the particles.
    broken: bool,
}

struct Good<const D: usize> {
    order: Vec<u64>,
    halo: Vec<bool>,
    ids: Vec<usize>,
    switch: Option<ConfiguredViscosity>,
}

/// The transport of a part.
fn link(m: &mut Mutex<Box<dyn Transport>>) -> &mut dyn Transport {
    &mut **link_box(m)
}

fn link_box(m: &mut Mutex<Box<dyn Transport>>) -> &mut Box<dyn Transport> {
    m.get_mut().unwrap_or_else(PoisonError::into_inner)
}

/// A message of a failed step, to be reported once.
fn message_of<T>(r: &Result<T, SimError>) -> Vec<u8> {
    match r {
        Ok(_) | Err(SimError::Elsewhere(_)) => Vec::new(),
        Err(e) => e.to_string().into_bytes(),
    }
}

fn ranks_error(e: SphError) -> SimError {
    SimError::Elsewhere(e.to_string())
}

fn bytes_to_words(b: &[u8]) -> Vec<u64> {
    let mut w = vec![b.len() as u64];
    w.extend(b.chunks(8).map(|c| {
        let mut a = [0u8; 8];
        a[..c.len()].copy_from_slice(c);
        u64::from_le_bytes(a)
    }));
    w
}

fn words_to_string(w: &[u64]) -> String {
    let len = w.first().copied().unwrap_or(0) as usize;
    let bytes: Vec<u8> = w.iter().skip(1).flat_map(|x| x.to_le_bytes()).collect();
    String::from_utf8_lossy(&bytes[..len.min(bytes.len())]).into_owned()
}

/// The viscosity of `n` particles with its switch state from the columns
/// (α, Balsara factor, last ∇·v in columns 1–3).
fn switch_from(
    config: &ViscosityConfig,
    gamma: f64,
    columns: &[Vec<f64>],
    present: [bool; 3],
) -> Result<ConfiguredViscosity, String> {
    let n = columns[0].len();
    let mut v = config.build(n, gamma).map_err(|e| e.to_string())?;
    let pick = |k: usize| {
        if present[k - 1] {
            columns[k].clone()
        } else {
            Vec::new()
        }
    };
    v.viscosity
        .switch
        .set_state(SwitchState {
            alpha: pick(1),
            factor: pick(2),
            previous_div: present[2].then(|| columns[3].clone()),
        })
        .map_err(|e| e.to_string())?;
    Ok(v)
}

/// Words of one particle record of a scatter or gather: order, x, v,
/// dv/dt, 11 scalars, id, 3 switch values, the build's position and
/// radius.
const fn record_words(d: usize) -> usize {
    1 + 3 * d + 11 + 1 + 3 + d + 1
}

/// The scalar fields of a record, in its order (after x, v and dv/dt).
const SCALARS: [&str; 11] = [
    "m",
    "h",
    "rho",
    "thermal",
    "p",
    "c",
    "f",
    "dthermal_dt",
    "div_v",
    "curl_v",
    "v_sig",
];

/// Words of a scatter's header before the records.
const HEAD: usize = 10;

/// What is refused on more than one rank.
fn check_distributable(scene: &Scene) -> Result<(), SimError> {
    let what = if scene.numerics.block_timesteps {
        Some("block timesteps (numerics.block_timesteps)")
    } else if super::is_sphenix(scene) {
        Some("SPHENIX (physics.scheme = \"sphenix\")")
    } else if scene.physics.formulation == Some(Formulation::PressureEnergy) {
        Some("the pressure-energy formulation")
    } else {
        None
    };
    match what {
        Some(what) => Err(SimError::Build(format!(
            "scene {:?}: SPH with {what} runs on one rank only (run it without mpirun, or with -np 1)",
            scene.name
        ))),
        None => Ok(()),
    }
}

impl<K: Kernel<D>, const D: usize> SphPipeline<K, D> {
    fn spread(&mut self) -> &mut Spread<D> {
        self.spread.as_deref_mut().expect("a rank's pipeline")
    }

    /// Hands the held particles, ids and switch state to the domain for a
    /// collective step.
    fn lend(&mut self) {
        let sw = self
            .viscosity
            .as_ref()
            .map(|v| v.viscosity.switch.state())
            .unwrap_or_default();
        let ids: Vec<f64> = self.ids.iter().map(|&k| k as f64).collect();
        let s = self.spread.as_deref_mut().expect("a rank's pipeline");
        std::mem::swap(&mut self.particles, &mut s.domain.particles);
        let n = s.domain.particles.len();
        s.present = [
            !sw.alpha.is_empty(),
            !sw.factor.is_empty(),
            sw.previous_div.is_some(),
        ];
        let mut columns = vec![ids];
        for a in [sw.alpha, sw.factor, sw.previous_div.unwrap_or_default()] {
            columns.push(if a.is_empty() { vec![0.0; n] } else { a });
        }
        // The step's half-kicked velocities and thermal variables, which
        // the closing kick needs after the passes (zeros outside a step).
        let (hv, ht) = (self.kick_v.half(), self.kick_thermal.half());
        for a in 0..D {
            columns.push(if hv.len() == n {
                hv.iter().map(|v| v[a]).collect()
            } else {
                vec![0.0; n]
            });
        }
        columns.push(if ht.len() == n {
            ht.to_vec()
        } else {
            vec![0.0; n]
        });
        s.domain.columns = columns;
    }

    /// Takes the held particles back after a collective step (they may be
    /// others now), with their ids and switch state.
    fn take_back(&mut self) -> Result<(), SimError> {
        let gamma = self.gamma;
        let s = self.spread.as_deref_mut().expect("a rank's pipeline");
        std::mem::swap(&mut self.particles, &mut s.domain.particles);
        let columns = &s.domain.columns;
        self.ids = columns[0].iter().map(|&k| k as usize).collect();
        let n = self.ids.len();
        self.kick_v = Kick::from_half(
            (0..n)
                .map(|k| SVector::from_fn(|a, _| columns[4 + a][k]))
                .collect(),
        );
        self.kick_thermal = Kick::from_half(columns[4 + D].clone());
        if let Some(config) = &s.viscosity {
            self.viscosity =
                Some(switch_from(config, gamma, columns, s.present).map_err(SimError::Build)?);
        }
        Ok(())
    }

    /// A pass's error on this rank, its particle (numbered by its place in
    /// the whole set's order) named by scene number.
    fn spread_error(&self, time: f64, e: SphError) -> SimError {
        if let SphError::Ranks(m) = e {
            return SimError::Elsewhere(m);
        }
        let s = self.spread.as_deref().expect("a rank's pipeline");
        let order = &s.domain.order;
        let ids = &self.ids;
        let e = e.renumbered(|g| {
            order
                .binary_search(&(g as u64))
                .ok()
                .and_then(|k| ids.get(k).copied())
                .unwrap_or(g)
        });
        super::physics_error(self.steps, time, e)
    }

    /// The density and force passes of a global step on this rank's
    /// particles ([`SphPipeline::evaluate_set`] on one rank).
    pub(super) fn evaluate_spread(&mut self, time: f64) -> Result<(), SimError> {
        if self.spread().broken {
            return Err(SimError::Elsewhere("an earlier step failed".into()));
        }
        self.lend();
        let density = self.spread_density();
        self.take_back()?;
        let converged = density.map_err(|e| self.spread_error(time, e))?;
        // The vote of one process over the whole set.
        self.density.first_pass = 2 * converged as usize >= self.spread().total;
        self.counts.density += 1;
        self.update_balsara();
        self.lend();
        let forces = self.spread_forces();
        self.take_back()?;
        let report = forces.map_err(|e| self.spread_error(time, e))?;
        self.counts.forces += 1;
        if self.viscosity.is_some() {
            self.counts.viscosity += 1;
        }
        let n = self.spread().total as u64;
        self.counts.force_evaluations += n;
        self.counts.global_equivalent += n;
        if report.energy_equation {
            self.counts.energy_equation += 1;
        }
        Ok(())
    }

    /// Halo refreshed after the drift, the density pass, its vote, the
    /// halo refreshed again: the particles converged at their starting h,
    /// summed over the ranks.
    fn spread_density(&mut self) -> Result<u64, SphError> {
        let (k, b, d) = (&self.kernel, &self.simbox, &self.density);
        let s = self.spread.as_deref_mut().expect("a rank's pipeline");
        let skin = s.skin;
        let search = |h: &[f64]| density_search_radii(k, b, h, skin);
        let t = link(&mut s.transport);
        s.domain.exchange(t)?;
        s.domain.prepare(t, &search)?;
        let report = s.domain.attempt(t, |_, _, p, c, held| {
            compute_density_held(k, b, p, d, c, None, held)
        })?;
        let mut converged = [report.converged_at_start as u64];
        sum_over_ranks(t, &mut converged)?;
        s.domain.exchange(t)?;
        Ok(converged[0])
    }

    /// The force pass; after a widening its switch is read from the
    /// columns of the particles then held.
    fn spread_forces(&mut self) -> Result<ForceReport, SphError> {
        let (k, b, e, gamma) = (&self.kernel, &self.simbox, &self.eos, self.gamma);
        let viscosity = &self.viscosity;
        let s = self.spread.as_deref_mut().expect("a rank's pipeline");
        let supports = |h: &[f64]| h.iter().map(|h| K::SUPPORT * h).collect();
        let t = link(&mut s.transport);
        s.domain.prepare(t, &supports)?;
        let (config, present) = (&s.viscosity, s.present);
        let mut calls = 0;
        s.domain.attempt(t, |_, columns, p, c, held| {
            calls += 1;
            let rebuilt;
            let term = match (calls, config) {
                (1, _) | (_, None) => viscosity.as_ref(),
                (_, Some(config)) => {
                    rebuilt = switch_from(config, gamma, columns, present).map_err(|e| {
                        SphError::Ranks(format!("the switch of the widened halo: {e}"))
                    })?;
                    Some(&rebuilt)
                }
            };
            match term {
                Some(v) => compute_forces_held(k, b, e, p, v, c, None, held),
                None => compute_forces_held(k, b, e, p, &(), c, None, held),
            }
        })
    }

    /// The global step's Δt over every rank's particles (the smallest
    /// criterion, exact in any order); an invalid criterion is reported by
    /// the first particle in the whole set's order that has it.
    pub(super) fn dt_spread(&mut self) -> Result<f64, SimError> {
        if self.spread().broken {
            return Err(SimError::Elsewhere("an earlier step failed".into()));
        }
        let (mut lo, mut bad) = (f64::INFINITY, u64::MAX);
        let s = self.spread.as_deref().expect("a rank's pipeline");
        for k in (0..s.domain.halo.len()).filter(|&k| !s.domain.halo[k]) {
            match self.criterion(k) {
                Ok(d) => lo = lo.min(d),
                Err(_) => bad = bad.min(s.domain.order[k]),
            }
        }
        let s = self.spread();
        let all = link(&mut s.transport)
            .all_gather(&[lo.to_bits(), bad])
            .map_err(ranks_error)?;
        let lo = all
            .iter()
            .map(|w| f64::from_bits(w[0]))
            .fold(f64::INFINITY, f64::min);
        let bad = all.iter().map(|w| w[1]).min().unwrap_or(u64::MAX);
        if bad != u64::MAX {
            let s = self.spread.as_deref().expect("a rank's pipeline");
            return match s.domain.order.binary_search(&bad) {
                Ok(k) if !s.domain.halo[k] => self.criterion(k).map(|_| lo),
                _ => Err(SimError::Elsewhere("an invalid timestep criterion".into())),
            };
        }
        if lo.is_finite() {
            Ok(lo)
        } else {
            Err(super::physics_error(
                self.steps,
                self.t,
                "every signal speed is zero: no timestep (a cold gas at rest)",
            ))
        }
    }

    /// [`SphPipeline::check`] over every rank: the first unphysical
    /// particle in the whole set's order, reported by its rank. A rank
    /// whose step `failed` (its error is its own) joins with a flag.
    pub(super) fn check_spread(&mut self, failed: bool) -> Result<(), SimError> {
        let s = self.spread.as_deref().expect("a rank's pipeline");
        let first = (!failed)
            .then(|| {
                (0..s.domain.halo.len())
                    .filter(|&k| !s.domain.halo[k])
                    .find(|&k| self.check_one(k).is_err())
            })
            .flatten();
        let mine = first.map_or(u64::MAX, |k| s.domain.order[k]);
        let all = link(&mut self.spread().transport)
            .all_gather(&[mine, u64::from(failed)])
            .map_err(ranks_error)?;
        let worst = all.iter().map(|w| w[0]).min().unwrap_or(u64::MAX);
        if failed {
            return Ok(());
        }
        if all.iter().any(|w| w[1] == 1) {
            return Err(SimError::Elsewhere("another rank's step failed".into()));
        }
        match first {
            _ if worst == u64::MAX => Ok(()),
            Some(k) if mine == worst => {
                Err(self.unstable(self.check_one(k).expect_err("failed above")))
            }
            _ => Err(SimError::Elsewhere("an unphysical particle".into())),
        }
    }

    /// Before a step: what to put back if it fails.
    pub(super) fn keep_spread(&mut self) {
        let good = Good {
            order: self.spread().domain.order.clone(),
            halo: self.spread().domain.halo.clone(),
            ids: self.ids.clone(),
            switch: self.viscosity.clone(),
        };
        self.spread().good = Some(good);
    }

    /// After a failed step: the particles before it, `saved` (the domain
    /// is left unfit for more steps; a gather still finds every particle).
    pub(super) fn restore_spread(&mut self, saved: Particles<D>) {
        if let Some(g) = self.spread().good.take() {
            self.particles = saved;
            self.ids = g.ids;
            self.viscosity = g.switch;
            let s = self.spread();
            s.domain.order = g.order;
            s.domain.halo = g.halo;
        }
        self.spread().broken = true;
    }

    /// After a step: into the whole set's cell order, as one process
    /// renumbers ([`Domain::renumber`]).
    pub(super) fn renumber_spread(&mut self) -> Result<(), SimError> {
        self.lend();
        let s = self.spread();
        let r = s.domain.renumber(link(&mut s.transport));
        self.take_back()?;
        r.map_err(ranks_error)
    }

    /// Every rank's particles as one process's saved state, on rank 0
    /// (`None` on the others): every rank calls it.
    fn gather_state(&mut self) -> Result<Option<SimState>, SimError> {
        let stride = record_words(D);
        let s = self.spread.as_deref().expect("a rank's pipeline");
        let built = s.domain.cache.state().built;
        let built = built.filter(|b| b.positions.len() == self.particles.len());
        let sw = self
            .viscosity
            .as_ref()
            .map(|v| v.viscosity.switch.state())
            .unwrap_or_default();
        let at = |a: &[f64], k: usize| a.get(k).copied().unwrap_or(0.0);
        let prev = sw.previous_div.clone().unwrap_or_default();
        let p = &self.particles;
        let mut words = vec![u64::from(built.is_some())];
        for k in (0..s.domain.halo.len()).filter(|&k| !s.domain.halo[k]) {
            words.push(s.domain.order[k]);
            let mut f = |v: f64| words.push(v.to_bits());
            for v in [&p.x[k], &p.v[k], &p.dvdt[k]] {
                v.iter().for_each(|&c| f(c));
            }
            for v in [
                p.m[k],
                p.h[k],
                p.rho[k],
                p.thermal[k],
                p.p[k],
                p.c[k],
                p.f[k],
                p.dthermal_dt[k],
                p.div_v[k],
                p.curl_v[k],
                p.v_sig[k],
                self.ids[k] as f64,
                at(&sw.alpha, k),
                at(&sw.factor, k),
                at(&prev, k),
            ] {
                f(v);
            }
            match &built {
                Some(b) => {
                    b.positions[k].iter().for_each(|&c| f(c));
                    f(b.radii[k]);
                }
                None => (0..=D).for_each(|_| f(0.0)),
            }
        }
        let present = [
            !sw.alpha.is_empty(),
            !sw.factor.is_empty(),
            sw.previous_div.is_some(),
        ];
        let (total, grid) = (s.total, s.domain.grid_counts());
        let base = s.grid_base;
        let ranks = s.domain_ranks();
        let mut send = vec![Vec::new(); ranks];
        send[0] = words;
        let t = link(&mut self.spread().transport);
        let got = t.all_to_all(send).map_err(ranks_error)?;
        if t.rank() != 0 {
            return Ok(None);
        }
        let mut st = SimState::default();
        st.put_scalar("t", self.t);
        st.put_counter("steps", self.steps);
        st.put_counter("particles", total as u64);
        for (name, value) in self.counts.clone().fields() {
            st.put_counter(&format!("count.{name}"), *value);
        }
        st.put_counter("density.first-pass", self.density.first_pass as u64);
        let mut cols = vec![vec![0.0; total]; 3 * D + 15 + D + 1];
        let mut all_built = true;
        for msg in &got {
            all_built &= msg.first() == Some(&1);
            for r in msg.get(1..).unwrap_or(&[]).chunks_exact(stride) {
                let g = r[0] as usize;
                for (c, &w) in cols.iter_mut().zip(&r[1..]) {
                    if let Some(slot) = c.get_mut(g) {
                        *slot = f64::from_bits(w);
                    }
                }
            }
        }
        let vector = |first: usize| -> Vec<f64> {
            (0..total)
                .flat_map(|g| (0..D).map(move |a| (first + a, g)))
                .map(|(c, g)| cols[c][g])
                .collect()
        };
        st.put_array("x", vector(0));
        st.put_array("v", vector(D));
        st.put_array("dvdt", vector(2 * D));
        for (k, name) in SCALARS.iter().enumerate() {
            st.put_array(name, cols[3 * D + k].clone());
        }
        st.put_array("ids", cols[3 * D + 11].clone());
        st.put_scalar("grid.skin", self.spread().skin);
        st.put_counter("grid.builds", base.0 + grid.0);
        st.put_counter("grid.reuses", base.1 + grid.1);
        if all_built {
            st.put_array("grid.box", box_to_array(&self.simbox));
            st.put_counter("grid.built-particles", total as u64);
            st.put_array("grid.positions", vector(3 * D + 15));
            st.put_array("grid.radii", cols[4 * D + 15].clone());
        }
        if self.viscosity.is_some() {
            for (k, name) in ["switch.alpha", "switch.factor", "switch.previous_div"]
                .iter()
                .enumerate()
            {
                if present[k] {
                    st.put_array(name, cols[3 * D + 12 + k].clone());
                }
            }
        }
        Ok(Some(st))
    }

    /// This rank's pipeline of a distributed run, from rank 0's `whole`
    /// state (its [`Simulation::save_state`]; `None` on the other ranks):
    /// each rank gets a run of the particles in their order with the
    /// inputs of the last grid build, and cuts along that build. Every
    /// rank calls it.
    fn scatter(
        kernel: K,
        scene: &Scene,
        whole: Option<&SimState>,
        mut transport: Box<dyn Transport>,
    ) -> Result<Self, SimError> {
        let ranks = transport.ranks();
        let stride = record_words(D);
        let send = match whole {
            Some(st) => Self::split(st, ranks).map_err(|e| SimError::Build(e.to_string()))?,
            None => vec![Vec::new(); ranks],
        };
        let got = transport.all_to_all(send).map_err(ranks_error)?;
        let msg = &got[0];
        let head = msg.get(..HEAD + 3 * D + 14).ok_or_else(|| {
            SimError::Build("rank 0 sent no particles (its pipeline failed)".into())
        })?;
        let f = |k: usize| f64::from_bits(head[k]);
        let (t, steps, first_pass, skin) = (f(0), head[1], head[2] != 0, f(3));
        let grid_base = (head[4], head[5]);
        let present = [head[6] != 0, head[7] != 0, head[8] != 0];
        let total = head[9] as usize;
        let mut state = SimState::default();
        state.put_array("box", (0..3 * D).map(|k| f(HEAD + k)).collect::<Vec<f64>>());
        let simbox: SimBox<D> =
            box_from_array(&state, "box").map_err(|e| SimError::Build(e.to_string()))?;
        let mut counts = Counts::default();
        for (k, (_, value)) in counts.fields().into_iter().enumerate() {
            *value = head[HEAD + 3 * D + k];
        }
        counts.gather = head[HEAD + 3 * D + 13];
        let records: Vec<&[u64]> = msg[HEAD + 3 * D + 14..].chunks_exact(stride).collect();
        let col =
            |c: usize| -> Vec<f64> { records.iter().map(|r| f64::from_bits(r[1 + c])).collect() };
        let vec_col = |first: usize| -> Vec<SVector<f64, D>> {
            records
                .iter()
                .map(|r| SVector::from_fn(|a, _| f64::from_bits(r[1 + first + a])))
                .collect()
        };
        let formulation = Self::formulation(scene);
        let mut p = Particles::new(
            vec_col(0),
            vec_col(D),
            col(3 * D),
            col(3 * D + 1),
            col(3 * D + 3),
            formulation,
        )
        .map_err(|e| SimError::Build(e.to_string()))?;
        p.dvdt = vec_col(2 * D);
        (p.rho, p.p, p.c, p.f) = (
            col(3 * D + 2),
            col(3 * D + 4),
            col(3 * D + 5),
            col(3 * D + 6),
        );
        (p.dthermal_dt, p.div_v, p.curl_v, p.v_sig) = (
            col(3 * D + 7),
            col(3 * D + 8),
            col(3 * D + 9),
            col(3 * D + 10),
        );
        let order: Vec<u64> = records.iter().map(|r| r[0]).collect();
        let mut columns: Vec<Vec<f64>> = (0..4).map(|k| col(3 * D + 11 + k)).collect();
        // No step is under way: no half-kicked values yet.
        columns.extend((0..=D).map(|_| vec![0.0; records.len()]));
        let x_built = vec_col(3 * D + 15);
        let r_built = col(4 * D + 15);
        let config = DomainConfig {
            skin,
            support: K::SUPPORT,
            halo: HALO,
            max_widenings: MAX_WIDENINGS,
        };
        let empty = Particles::new(
            Vec::new(),
            Vec::new(),
            Vec::new(),
            Vec::new(),
            Vec::new(),
            formulation,
        )
        .map_err(|e| SimError::Build(e.to_string()))?;
        let mut part = Self::with_particles(kernel, scene, empty, simbox, skin)?;
        let domain = Domain::new(simbox, config, p, order, columns)
            .map_err(|e| SimError::Build(e.to_string()))?;
        part.spread = Some(Box::new(Spread {
            domain,
            transport: Mutex::new(transport),
            total,
            skin,
            grid_base,
            present,
            viscosity: scene.physics.viscosity,
            good: None,
            broken: false,
        }));
        let s = part.spread();
        let cut = s
            .domain
            .cut_as_built(link(&mut s.transport), &x_built, &r_built);
        part.take_back()?;
        part.t = t;
        part.steps = steps;
        cut.map_err(|e| part.spread_error(t, e))?;
        part.steps = steps;
        part.counts = counts;
        part.density.first_pass = first_pass;
        Ok(part)
    }

    /// Rank 0's messages of a scatter of `st` over `ranks`: each a header
    /// and a run of the particles.
    fn split(st: &SimState, ranks: usize) -> Result<Vec<Vec<u64>>, StateError> {
        let n = st.counter("particles")? as usize;
        let array = |key: &str, len: usize| st.array(key, len);
        let x = array("x", n * D)?;
        let v = array("v", n * D)?;
        let dvdt = array("dvdt", n * D)?;
        let scalars = SCALARS
            .iter()
            .map(|k| array(k, n))
            .collect::<Result<Vec<_>, _>>()?;
        let ids = array("ids", n)?;
        let opt = |key: &str| st.arrays.get(key).filter(|a| a.len() == n);
        let switch = [
            opt("switch.alpha"),
            opt("switch.factor"),
            opt("switch.previous_div"),
        ];
        let built = st.counters.get("grid.built-particles") == Some(&(n as u64));
        if !built {
            return Err(StateError::Invalid {
                key: "grid".into(),
                reason: "a distributed run starts from a state with a grid build".into(),
            });
        }
        let xb = array("grid.positions", n * D)?;
        let rb = array("grid.radii", n)?;
        let mut head = vec![
            st.time("t")?.to_bits(),
            st.counter("steps")?,
            st.counters.get("density.first-pass").map_or(1, |&c| c),
            st.scalar("grid.skin")?.to_bits(),
            st.counter("grid.builds")?,
            st.counter("grid.reuses")?,
            switch[0].is_some() as u64,
            switch[1].is_some() as u64,
            switch[2].is_some() as u64,
            n as u64,
        ];
        head.extend(array("grid.box", 3 * D)?.iter().map(|v| v.to_bits()));
        let mut counts = Counts::default();
        for (name, value) in counts.fields() {
            *value = st.counter(&format!("count.{name}"))?;
        }
        for (_, value) in counts.fields() {
            head.push(*value);
        }
        head.push(st.counters.get("count.gather").copied().unwrap_or(0));
        let mut out = Vec::with_capacity(ranks);
        for q in 0..ranks {
            let (a, b) = (q * n / ranks, (q + 1) * n / ranks);
            let mut w = head.clone();
            for g in a..b {
                w.push(g as u64);
                let mut f = |v: f64| w.push(v.to_bits());
                for arr in [x, v, dvdt] {
                    arr[g * D..(g + 1) * D].iter().for_each(|&c| f(c));
                }
                for s in &scalars {
                    f(s[g]);
                }
                f(ids[g]);
                for s in &switch {
                    f(s.map_or(0.0, |a| a[g]));
                }
                xb[g * D..(g + 1) * D].iter().for_each(|&c| f(c));
                f(rb[g]);
            }
            out.push(w);
        }
        Ok(out)
    }
}

/// Commands rank 0 sends the others: [code, argument].
const QUIT: u64 = 0;
const DT: u64 = 1;
const STEP: u64 = 2;
const GATHER: u64 = 3;
const SCATTER: u64 = 4;

/// Rank 0's command to every rank (the others pass `None` and learn it).
fn command(t: &mut dyn Transport, c: Option<[u64; 2]>) -> Result<[u64; 2], SimError> {
    let mine: Vec<u64> = c.map(|c| c.to_vec()).unwrap_or_default();
    let all = t.all_gather(&mine).map_err(ranks_error)?;
    match all.first().map(|w| w.as_slice()) {
        Some(&[code, arg]) => Ok([code, arg]),
        _ => Err(SimError::Elsewhere("rank 0 sent no command".into())),
    }
}

/// Every rank's outcome of the same command: rank 0 gets the first
/// failure's message by rank (its own error as it is).
fn agree<T>(t: &mut dyn Transport, own: Result<T, SimError>) -> Result<T, SimError> {
    let all = match t.all_gather(&bytes_to_words(&message_of(&own))) {
        Ok(all) => all,
        Err(e) => return own.and(Err(ranks_error(e))),
    };
    let first = all
        .iter()
        .enumerate()
        .find(|(_, w)| w.first().is_some_and(|&len| len > 0));
    match (own, first) {
        (Err(e), Some((r, _))) if r == t.rank() => Err(e),
        (_, Some((rank, w))) => Err(SimError::Rank {
            rank,
            message: words_to_string(w),
        }),
        (Err(e), None) => Err(e),
        (Ok(v), None) => Ok(v),
    }
}

/// Rank 0's [`Simulation`] of a distributed run.
struct Leader<K: Kernel<D>, const D: usize> {
    part: RefCell<SphPipeline<K, D>>,
    whole: RefCell<SphPipeline<K, D>>,
    synced: Cell<bool>,
    /// Whether the other ranks still serve commands.
    live: Cell<bool>,
    kernel: K,
    scene: Scene,
}

impl<K: Kernel<D>, const D: usize> Leader<K, D> {
    fn order(&self, code: u64, arg: u64) -> Result<(), SimError> {
        let mut part = self.part.borrow_mut();
        command(link(&mut part.spread().transport), Some([code, arg])).map(|_| ())
    }

    fn agree<T>(&self, own: Result<T, SimError>) -> Result<T, SimError> {
        let mut part = self.part.borrow_mut();
        agree(link(&mut part.spread().transport), own)
    }

    fn sync(&self) {
        if self.synced.get() || self.order(GATHER, 0).is_err() {
            return;
        }
        let state = self.part.borrow_mut().gather_state();
        if let Ok(Some(state)) = state {
            let restored = self.whole.borrow_mut().restore_state(&state);
            self.synced.set(restored.is_ok());
        }
    }
}

impl<K: Kernel<D>, const D: usize> Drop for Leader<K, D> {
    fn drop(&mut self) {
        if self.live.get() {
            let _ = self.order(QUIT, 0);
        }
    }
}

impl<K: Kernel<D>, const D: usize> Simulation for Leader<K, D> {
    fn method(&self) -> &'static str {
        "sph"
    }
    fn dimension(&self) -> usize {
        D
    }
    fn elements(&self) -> usize {
        self.whole.borrow().elements()
    }
    fn time(&self) -> f64 {
        self.part.borrow().t
    }
    fn steps(&self) -> u64 {
        self.part.borrow().steps
    }
    fn dt(&mut self) -> Result<f64, SimError> {
        self.order(DT, 0)?;
        let own = self.part.borrow_mut().dt_spread();
        self.agree(own)
    }
    fn step(&mut self, dt: f64) -> Result<(), SimError> {
        self.order(STEP, dt.to_bits())?;
        self.synced.set(false);
        let own = self.part.borrow_mut().step(dt);
        self.agree(own)
    }
    fn columns(&self) -> Vec<(String, Vec<f64>)> {
        self.sync();
        self.whole.borrow().columns()
    }
    fn geometry(&self) -> Geometry {
        self.whole.borrow().geometry()
    }
    fn conserved(&self) -> Conserved {
        self.sync();
        self.whole.borrow().conserved()
    }
    fn stages(&self) -> Vec<(String, u64)> {
        self.sync();
        self.whole.borrow().stages()
    }
    fn compare(&self) -> Vec<Comparison> {
        self.sync();
        self.whole.borrow().compare()
    }
    fn dt_limiter(&self) -> (&'static str, usize) {
        self.sync();
        self.whole.borrow().dt_limiter()
    }
    fn save_state(&self) -> SimState {
        self.sync();
        self.whole.borrow().save_state()
    }
    fn restore_state(&mut self, s: &SimState) -> Result<(), StateError> {
        let invalid = |e: SimError| StateError::Invalid {
            key: "state".into(),
            reason: e.to_string(),
        };
        let restored = self.whole.borrow_mut().restore_state(s);
        self.order(SCATTER, u64::from(restored.is_ok()))
            .map_err(invalid)?;
        if let Err(e) = restored {
            // The others wait for the outcome only.
            let _ = self.agree(Ok(()));
            return Err(e);
        }
        let state = self.whole.borrow().save_state();
        let transport = self.part.borrow_mut().spread().transport_taken();
        self.synced.set(false);
        // A failed scatter failed on every rank (its cut is collective).
        let part = SphPipeline::scatter(self.kernel, &self.scene, Some(&state), transport)
            .map_err(|e| {
                self.live.set(false);
                invalid(e)
            })?;
        *self.part.borrow_mut() = part;
        self.agree(Ok(())).map_err(invalid)
    }
}

impl<const D: usize> Spread<D> {
    /// The transport, for the part that replaces this one (a placeholder
    /// that fails every collective is left behind).
    fn transport_taken(&mut self) -> Box<dyn Transport> {
        std::mem::replace(link_box(&mut self.transport), Box::new(Detached))
    }

    /// The number of ranks.
    fn domain_ranks(&self) -> usize {
        self.transport
            .lock()
            .unwrap_or_else(PoisonError::into_inner)
            .ranks()
    }
}

/// The transport of a part that has handed its own on.
struct Detached;

impl Transport for Detached {
    fn rank(&self) -> usize {
        0
    }
    fn ranks(&self) -> usize {
        1
    }
    fn all_gather(&mut self, _: &[u64]) -> Result<Vec<Vec<u64>>, SphError> {
        Err(SphError::Ranks("the transport was handed on".into()))
    }
    fn all_to_all(&mut self, _: Vec<Vec<u64>>) -> Result<Vec<Vec<u64>>, SphError> {
        Err(SphError::Ranks("the transport was handed on".into()))
    }
}

struct Lead<'a> {
    scene: &'a Scene,
    transport: Box<dyn Transport>,
}

impl<const D: usize> KernelVisitor<D> for Lead<'_> {
    type Output = Result<Box<dyn Simulation>, SimError>;
    fn visit<K: Kernel<D>>(self, kernel: K) -> Self::Output {
        let Lead {
            scene,
            mut transport,
        } = self;
        let whole =
            check_distributable(scene).and_then(|()| SphPipeline::<K, D>::new(kernel, scene));
        // The others learn whether rank 0 built the whole set.
        let flag = u64::from(whole.is_ok());
        transport.all_gather(&[flag]).map_err(ranks_error)?;
        let whole = whole?;
        let state = whole.save_state();
        // A failed scatter failed on every rank (its cut is collective).
        let part = SphPipeline::scatter(kernel, scene, Some(&state), transport)?;
        let leader = Leader {
            part: RefCell::new(part),
            whole: RefCell::new(whole),
            synced: Cell::new(true),
            live: Cell::new(true),
            kernel,
            scene: scene.clone(),
        };
        if let Err(e) = leader.agree(Ok(())) {
            leader.live.set(false);
            return Err(e);
        }
        Ok(Box::new(leader))
    }
}

/// Rank 0 of a distributed run: the pipeline of an SPH `scene` on every
/// rank of `transport` (the other ranks call [`serve`] with the same
/// scene), for the run driver ([`crate::run::run_with`]).
///
/// # Errors
/// What one process's build meets, or what is not distributed yet
/// (block timesteps, SPHENIX, pressure–energy), named; a rank's failure
/// with the rank named.
pub fn lead(scene: &Scene, transport: Box<dyn Transport>) -> Result<Box<dyn Simulation>, SimError> {
    let kernel = scene.physics.kernel_or_default();
    let lead = Lead { scene, transport };
    match scene.dimension {
        1 => kernel.dispatch::<1, _>(lead),
        2 => kernel.dispatch::<2, _>(lead),
        3 => kernel.dispatch::<3, _>(lead),
        d => Err(SimError::Build(format!("dimension {d}"))),
    }
}

struct Serve<'a> {
    scene: &'a Scene,
    transport: Box<dyn Transport>,
}

impl<const D: usize> KernelVisitor<D> for Serve<'_> {
    type Output = bool;
    fn visit<K: Kernel<D>>(self, kernel: K) -> bool {
        let Serve {
            scene,
            mut transport,
        } = self;
        // Did rank 0 build the whole set?
        match transport.all_gather(&[]) {
            Ok(all) if all.first().map(|w| w.as_slice()) == Some(&[1]) => {}
            _ => return false,
        }
        let part = SphPipeline::<K, D>::scatter(kernel, scene, None, transport);
        // A failed scatter failed on every rank (its cut is collective).
        let Ok(mut part) = part else {
            return false;
        };
        if agree(link(&mut part.spread().transport), Ok(())).is_err() {
            return false;
        }
        let mut clean = true;
        loop {
            let Ok([code, arg]) = command(link(&mut part.spread().transport), None) else {
                return false;
            };
            match code {
                DT => {
                    let r = part.dt_spread();
                    clean &= agree(link(&mut part.spread().transport), r).is_ok();
                }
                STEP => {
                    let r = part.step(f64::from_bits(arg));
                    clean &= agree(link(&mut part.spread().transport), r).is_ok();
                }
                GATHER => {
                    if part.gather_state().is_err() {
                        return false;
                    }
                }
                SCATTER => {
                    if arg == 0 {
                        // Rank 0 could not read the state: nothing comes.
                        if agree(link(&mut part.spread().transport), Ok(())).is_err() {
                            return false;
                        }
                        continue;
                    }
                    let transport = part.spread().transport_taken();
                    match SphPipeline::<K, D>::scatter(kernel, scene, None, transport) {
                        Ok(p) => part = p,
                        Err(_) => return false,
                    }
                    if agree(link(&mut part.spread().transport), Ok(())).is_err() {
                        return false;
                    }
                }
                _ => return clean,
            }
        }
    }
}

/// A rank other than 0 of a distributed run of an SPH `scene`: serves
/// rank 0's commands ([`lead`]) until it quits. Returns false when the run
/// ended in an error (rank 0 reports it).
pub fn serve(scene: &Scene, transport: Box<dyn Transport>) -> bool {
    let kernel = scene.physics.kernel_or_default();
    let serve = Serve { scene, transport };
    match scene.dimension {
        1 => kernel.dispatch::<1, _>(serve),
        2 => kernel.dispatch::<2, _>(serve),
        3 => kernel.dispatch::<3, _>(serve),
        _ => false,
    }
}
