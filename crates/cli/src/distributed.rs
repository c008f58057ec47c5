//! Distributed runs over MPI (this crate's `mpi` feature): `mpirun -np N hydrokit
//! run SCENE` cuts a mesh scene's Euler run into N blocks, one per rank,
//! and writes the same files as one rank, to the byte.
//!
//! Rank 0 runs the ordinary driver ([`hydrokit::run`]) on a [`Simulation`]
//! whose every call it broadcasts to the other ranks as a command (the
//! timestep, a step, a gather, a scatter), so the schedule of outputs,
//! checkpoints, interrupts and stops is decided in one place and the other
//! ranks can never fall out of step with it. Each rank steps its own block
//! with [`Euler::step_in`]: the ghost cells across block faces travel as MPI
//! messages before every sweep, and the timestep and the agreement on
//! failures are MPI reductions of exact values, so every block's cells get
//! the bits they get on one rank.
//!
//! Outputs: rank 0 gathers the blocks into the whole mesh and writes it
//! with the one-rank writers (snapshots in every format, the summary, the
//! plot, checkpoints), so the files are the one-rank files. Gathering costs
//! rank 0 the memory of the whole state (D + 2 values per cell), which is
//! what one machine already held before the run was cut; a parallel HDF5
//! writer that lets each rank write its part is the way past that, not
//! built yet. Initial conditions are made (or read) on rank 0 and scattered,
//! so only rank 0 reads files. A checkpoint holds the whole mesh's interior
//! and resumes on any number of ranks.
//!
//! Errors: a failing step is agreed by all blocks (see
//! [`hydrokit_mesh::Halo`]), the rank that met it sends its message to
//! rank 0, and rank 0 reports it once, naming the rank. A rank that dies is
//! reported by `mpirun`, which ends the job.
//!
//! SPH scenes go to [`hydrokit::sph_run::lead`] and
//! [`hydrokit::sph_run::serve`] over [`MpiTransport`] (the same scheme:
//! rank 0 drives and gathers; see there).
//!
//! Not distributed yet: scalar advection and diffusion (whose implicit
//! solve would need a distributed linear solver), and SPH with block
//! timesteps, SPHENIX or pressure–energy; they are refused on more than
//! one rank with an error naming what.

use crate::transport::MpiTransport;
use hydrokit::mesh_run::{euler_fallback, euler_scheme, EulerRun};
use hydrokit::run::{RunError, RunOptions, RunReport};
use hydrokit::scene::{Initial, Method, Scene};
use hydrokit::sim::{Comparison, Conserved, Geometry, SimError, SimState, Simulation, StateError};
use hydrokit_mesh::{Block, Boundary, Decomposition, Euler, EulerState, Halo, Mesh, MeshError};
use mpi::collective::SystemOperation;
use mpi::datatype::Equivalence;
use mpi::topology::SimpleCommunicator;
use mpi::traits::*;
use std::cell::{Cell, RefCell};
use std::path::Path;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Mutex;

/// The MPI environment of the process (MPI is finalised when it drops).
pub struct Mpi {
    _universe: mpi::environment::Universe,
}

impl Mpi {
    /// Initialises MPI; None if it was initialised before. It asks for
    /// MPI_THREAD_SERIALIZED: the SPH passes make their reductions from a
    /// thread of rayon's pool (one at a time), not from the main thread.
    pub fn init() -> Option<Self> {
        mpi::initialize_with_threading(mpi::Threading::Serialized)
            .map(|(u, _)| Self { _universe: u })
    }
    /// This process's rank.
    pub fn rank(&self) -> usize {
        world().rank() as usize
    }
    /// The number of ranks.
    pub fn size(&self) -> usize {
        world().size() as usize
    }
}

/// The CLI's runs on every rank: [`hydrokit::cli::main_with`] hands the
/// command to rank 0 and the others serve it.
impl hydrokit::cli::Distribution for Mpi {
    fn ranks(&self) -> usize {
        self.size()
    }
    fn serves(&self) -> bool {
        self.rank() > 0
    }
    fn serve(&self) {
        serve();
    }
    fn release(&self) {
        release();
    }
    fn run(&self, scene: &Scene, options: &RunOptions) -> Result<RunReport, RunError> {
        run(scene, options)
    }
    fn resume(&self, path: &Path, options: &RunOptions) -> Result<RunReport, RunError> {
        resume(path, options)
    }
}

fn world() -> SimpleCommunicator {
    SimpleCommunicator::world()
}

/// The number of ranks of the run (1 without mpirun).
pub fn ranks() -> usize {
    world().size() as usize
}

/// Whether rank 0 has sent the other ranks a set-up (they wait for one).
static SET_UP: AtomicBool = AtomicBool::new(false);

/// Rank 0, at the end of a command: if no pipeline was built (the scene or
/// the checkpoint could not be read), tells the waiting ranks to stop.
pub fn release() {
    if ranks() > 1 && world().rank() == 0 && !SET_UP.swap(true, Ordering::SeqCst) {
        broadcast_vec(&mut Vec::<u8>::new());
    }
}

/// Commands rank 0 broadcasts: [code, argument].
const QUIT: u64 = 0;
const DT: u64 = 1;
const STEP: u64 = 2;
const GATHER: u64 = 3;
const SCATTER: u64 = 4;

/// Message tags: the halo uses 0..6 (axis·2 + side of the sender).
const TAG_ERROR: i32 = 100;
const TAG_STATE: i32 = 101;
const TAG_TRAFFIC: i32 = 102;

/// Broadcasts rank 0's `v` (its length first; an empty one is not sent:
/// MPI refuses the dangling pointer of an empty buffer).
fn broadcast_vec<T: Equivalence + Default + Clone>(v: &mut Vec<T>) {
    let w = world();
    let root = w.process_at_rank(0);
    let mut len = v.len() as u64;
    root.broadcast_into(&mut len);
    v.resize(len as usize, T::default());
    if len > 0 {
        root.broadcast_into(&mut v[..]);
    }
}

/// What one rank's halo sent and received over a run, counted as it
/// goes (the `communication` lines a distributed run prints at its end).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Traffic {
    /// The rank.
    pub rank: u64,
    /// Cells of its block (without ghosts).
    pub cells: u64,
    /// Exchange rounds: one before each sweep, every cut axis in turn.
    pub rounds: u64,
    /// Ghost messages sent.
    pub messages: u64,
    /// Bytes of ghost values sent.
    pub bytes_sent: u64,
    /// Bytes of ghost values received.
    pub bytes_received: u64,
    /// Global reductions (timestep, fallback rounds, agreements).
    pub reductions: u64,
}

impl Traffic {
    fn to_words(self) -> [u64; 7] {
        [
            self.rank,
            self.cells,
            self.rounds,
            self.messages,
            self.bytes_sent,
            self.bytes_received,
            self.reductions,
        ]
    }
    fn from_words(w: &[u64]) -> Self {
        let at = |k: usize| w.get(k).copied().unwrap_or(0);
        Self {
            rank: at(0),
            cells: at(1),
            rounds: at(2),
            messages: at(3),
            bytes_sent: at(4),
            bytes_received: at(5),
            reductions: at(6),
        }
    }

    /// Ghost cells received per round over the block's cells: the halo
    /// fraction (each ghost cell carries D + 2 values of 8 bytes).
    pub fn halo_fraction(&self, dimension: usize) -> f64 {
        if self.rounds == 0 || self.cells == 0 {
            return 0.0;
        }
        let per_cell = 8 * (dimension as u64 + 2);
        self.bytes_received as f64 / (per_cell * self.rounds) as f64 / self.cells as f64
    }
}

/// Every rank's [`Traffic`] of the last distributed run, gathered by rank
/// 0 when the run ends.
static TRAFFIC: Mutex<Vec<Traffic>> = Mutex::new(Vec::new());

/// The ghost exchange and reductions of one rank's block over MPI.
struct MpiHalo<const D: usize> {
    dec: Decomposition<D>,
    rank: usize,
    /// The first axis on which this block has a neighbour: its exchange
    /// starts a round (an axis with no neighbour is not exchanged).
    first_cut: Option<usize>,
    traffic: Traffic,
}

impl<const D: usize> Halo<D> for MpiHalo<D> {
    fn block(&self) -> Block<D> {
        self.dec.block(self.rank)
    }

    fn exchange(
        &mut self,
        axis: usize,
        send: [&[f64]; 2],
        recv: [&mut [f64]; 2],
    ) -> Result<(), MeshError> {
        let w = world();
        let (dec, rank) = (self.dec, self.rank);
        let t = &mut self.traffic;
        if self.first_cut == Some(axis) {
            t.rounds += 1;
        }
        mpi::request::scope(|scope| {
            let mut sends = Vec::new();
            for (side, data) in send.into_iter().enumerate() {
                if let Some(o) = dec.neighbour(rank, axis, side) {
                    t.messages += 1;
                    t.bytes_sent += 8 * data.len() as u64;
                    let tag = (2 * axis + side) as i32;
                    let p = w.process_at_rank(o as i32);
                    sends.push(p.immediate_send_with_tag(scope, data, tag));
                }
            }
            let mut recvs = Vec::new();
            for (side, data) in recv.into_iter().enumerate() {
                if let Some(o) = dec.neighbour(rank, axis, side) {
                    t.bytes_received += 8 * data.len() as u64;
                    // What the neighbour sent across its other side.
                    let tag = (2 * axis + 1 - side) as i32;
                    let p = w.process_at_rank(o as i32);
                    recvs.push(p.immediate_receive_into_with_tag(scope, data, tag));
                }
            }
            for r in recvs {
                r.wait();
            }
            for s in sends {
                s.wait();
            }
        });
        Ok(())
    }

    fn min(&mut self, value: u64) -> Result<u64, MeshError> {
        self.traffic.reductions += 1;
        let mut out = 0u64;
        world().all_reduce_into(&value, &mut out, SystemOperation::min());
        Ok(out)
    }
}

/// One rank's block: its solver, state and halo, and the counters every
/// rank keeps alike.
struct Part<const D: usize> {
    euler: Euler<D>,
    state: EulerState<D>,
    halo: MpiHalo<D>,
    cfl: f64,
    t: f64,
    flux_passes: u64,
}

impl<const D: usize> Part<D> {
    fn dt(&mut self) -> Result<f64, MeshError> {
        self.euler.dt_in(&self.state, self.cfl, &mut self.halo)
    }

    fn step(&mut self, dt: f64) -> Result<(), MeshError> {
        self.euler.step_in(&mut self.state, dt, &mut self.halo)?;
        self.flux_passes += hydrokit::mesh_run::flux_passes(self.euler.scheme());
        self.t += dt;
        Ok(())
    }

    /// This rank's message for rank 0: the error a step met here, none for
    /// success or another block's failure.
    fn message<T>(&self, r: &Result<T, MeshError>) -> Vec<u8> {
        match r {
            Err(MeshError::Remote { .. }) | Ok(_) => Vec::new(),
            Err(e) => hydrokit::mesh_run::mesh_error(
                self.euler.steps(),
                self.t,
                e.clone(),
                &self.halo.block().whole,
            )
            .to_string()
            .into_bytes(),
        }
    }

    /// Sets the block from the whole mesh's interior and counters.
    fn set(&mut self, interior: &[f64], counters: &[u64]) -> Result<(), MeshError> {
        self.state.set_interior(interior)?;
        self.t = f64::from_bits(counters[0]);
        self.euler.set_progress(hydrokit_mesh::SolverProgress {
            steps: counters[1],
            reference: None,
            fallback_cells: counters[2],
        });
        self.flux_passes = counters[3];
        Ok(())
    }
}

/// The values of block `b` cut from the whole mesh's interior (x fastest).
fn cut<const D: usize>(whole: &[f64], b: &Block<D>) -> Vec<f64> {
    let nv = D + 2;
    let cells: usize = b.n.iter().product();
    let mut out = Vec::with_capacity(cells * nv);
    for k in 0..cells {
        let idx = unflatten(k, b.n);
        let o = b.global_flat(idx) as usize * nv;
        out.extend_from_slice(&whole[o..o + nv]);
    }
    out
}

/// Block `b`'s values put into the whole mesh's interior.
fn paste<const D: usize>(whole: &mut [f64], b: &Block<D>, part: &[f64]) {
    let nv = D + 2;
    let cells: usize = b.n.iter().product();
    for k in 0..cells {
        let o = b.global_flat(unflatten(k, b.n)) as usize * nv;
        whole[o..o + nv].copy_from_slice(&part[k * nv..(k + 1) * nv]);
    }
}

fn unflatten<const D: usize>(mut k: usize, n: [usize; D]) -> [usize; D] {
    std::array::from_fn(|d| {
        let i = k % n[d];
        k /= n[d];
        i
    })
}

/// Rank 0's view of the run: its own block, the whole mesh gathered for
/// the outputs, and the commands to the other ranks.
struct Leader<const D: usize> {
    part: Part<D>,
    /// The whole mesh as one run (the one-rank code for every output).
    whole: RefCell<EulerRun<D>>,
    /// Whether `whole` holds the blocks' current state.
    synced: Cell<bool>,
    ranks: usize,
}

fn command(code: u64, arg: u64) {
    let mut c = [code, arg];
    world().process_at_rank(0).broadcast_into(&mut c[..]);
}

/// Rank 0: the first error any rank met (lowest rank first), from its own
/// result and the others' messages.
fn first_error(own: Vec<u8>, ranks: usize) -> Option<(usize, String)> {
    let w = world();
    let mut found = (!own.is_empty()).then(|| (0, String::from_utf8_lossy(&own).into_owned()));
    for r in 1..ranks {
        let (msg, _) = w
            .process_at_rank(r as i32)
            .receive_vec_with_tag::<u8>(TAG_ERROR);
        if found.is_none() && !msg.is_empty() {
            found = Some((r, String::from_utf8_lossy(&msg).into_owned()));
        }
    }
    found
}

fn send_error(msg: Vec<u8>) {
    world()
        .process_at_rank(0)
        .send_with_tag(&msg[..], TAG_ERROR);
}

impl<const D: usize> Leader<D> {
    /// The outcome of a command every rank ran: rank 0's own error as the
    /// one-rank run would give it, another rank's named with its rank.
    fn outcome<T>(&self, own: Result<T, MeshError>) -> Result<T, SimError> {
        let msg = self.part.message(&own);
        let first = first_error(msg, self.ranks);
        match (own, first) {
            (Err(e), Some((0, _))) | (Err(e), None) => Err(hydrokit::mesh_run::mesh_error(
                self.part.euler.steps(),
                self.part.t,
                e,
                &self.part.halo.block().whole,
            )),
            (_, Some((rank, message))) => Err(SimError::Rank { rank, message }),
            (Ok(v), None) => Ok(v),
        }
    }

    /// Gathers the blocks into `whole` (once per state).
    fn sync(&self) {
        if self.synced.get() {
            return;
        }
        command(GATHER, 0);
        let w = world();
        let mut whole = self.whole.borrow_mut();
        let mut all = whole.state.interior();
        let dec = self.part.halo.dec;
        paste(&mut all, &dec.block(0), &self.part.state.interior());
        for r in 1..self.ranks {
            let (v, _) = w
                .process_at_rank(r as i32)
                .receive_vec_with_tag::<f64>(TAG_STATE);
            paste(&mut all, &dec.block(r), &v);
        }
        // The whole mesh took its values from finite blocks: cannot fail.
        let _ = whole.state.set_interior(&all);
        whole.t = self.part.t;
        whole.euler.set_progress(self.part.euler.progress());
        whole.flux_passes = self.part.flux_passes;
        self.synced.set(true);
    }

    /// Sends every rank its block of `whole` and the counters.
    fn scatter(&mut self) -> Result<(), SimError> {
        command(SCATTER, 0);
        let whole = self.whole.borrow();
        let all = whole.state.interior();
        let p = whole.euler.progress();
        let counters = [
            whole.t.to_bits(),
            p.steps,
            p.fallback_cells,
            whole.flux_passes,
        ];
        let w = world();
        let dec = self.part.halo.dec;
        for r in 1..self.ranks {
            let mut msg = counters.to_vec();
            msg.extend(cut(&all, &dec.block(r)).into_iter().map(f64::to_bits));
            w.process_at_rank(r as i32)
                .send_with_tag(&msg[..], TAG_STATE);
        }
        let own = self.part.set(&cut(&all, &dec.block(0)), &counters);
        drop(whole);
        self.synced.set(true);
        self.outcome(own)
    }
}

impl<const D: usize> Drop for Leader<D> {
    fn drop(&mut self) {
        command(QUIT, 0);
        // The other ranks answer QUIT with their traffic.
        let mut all = vec![self.part.halo.traffic];
        for r in 1..self.ranks {
            let (w, _) = world()
                .process_at_rank(r as i32)
                .receive_vec_with_tag::<u64>(TAG_TRAFFIC);
            all.push(Traffic::from_words(&w));
        }
        *TRAFFIC.lock().unwrap_or_else(|e| e.into_inner()) = all;
    }
}

impl<const D: usize> Simulation for Leader<D> {
    fn method(&self) -> &'static str {
        "mesh"
    }
    fn dimension(&self) -> usize {
        D
    }
    fn elements(&self) -> usize {
        self.whole.borrow().elements()
    }
    fn time(&self) -> f64 {
        self.part.t
    }
    fn steps(&self) -> u64 {
        self.part.euler.steps()
    }
    fn dt(&mut self) -> Result<f64, SimError> {
        command(DT, 0);
        let own = self.part.dt();
        self.outcome(own)
    }
    fn step(&mut self, dt: f64) -> Result<(), SimError> {
        command(STEP, dt.to_bits());
        let own = self.part.step(dt);
        self.synced.set(false);
        self.outcome(own)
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
        self.whole.borrow_mut().restore_state(s)?;
        self.scatter().map_err(|e| StateError::Invalid {
            key: "state".into(),
            reason: e.to_string(),
        })
    }
}

/// What the other ranks need to build their blocks: the scene (for the
/// scheme, γ, CFL), the whole mesh and its boundaries.
fn setup_message<const D: usize>(scene: &Scene, run: &EulerRun<D>) -> Vec<u8> {
    let mesh = run.state.mesh();
    let mut head: Vec<u64> = vec![D as u64];
    head.extend(mesh.n().iter().map(|&n| n as u64));
    head.extend(mesh.lo().iter().map(|x| x.to_bits()));
    head.extend(mesh.hi().iter().map(|x| x.to_bits()));
    head.extend(run.bc.iter().map(|b| match b {
        Boundary::Periodic => 0,
        Boundary::Outflow => 1,
        Boundary::Reflecting => 2,
    }));
    let text = toml::to_string(scene).unwrap_or_default();
    let mut msg = Vec::new();
    msg.extend((head.len() as u64).to_le_bytes());
    for h in head {
        msg.extend(h.to_le_bytes());
    }
    msg.extend(text.into_bytes());
    msg
}

/// A rank's block of the whole mesh, built from the setup.
fn part<const D: usize>(
    scene: &Scene,
    mesh: Mesh<D>,
    bc: [Boundary; D],
    rank: usize,
    ranks: usize,
) -> Result<Part<D>, SimError> {
    let build = |e: MeshError| SimError::Build(e.to_string());
    let scheme = euler_scheme(&scene.physics)?;
    let periodic = bc.map(|b| b == Boundary::Periodic);
    let dec = Decomposition::new(mesh.n(), ranks, periodic, scheme.ghosts()).map_err(build)?;
    let block = dec.block(rank);
    let local = mesh.block(block.offset, block.n).map_err(build)?;
    let gamma = scene.physics.gamma;
    let euler = Euler::new(local, gamma, scheme, bc)
        .map_err(build)?
        .positivity_fallback(euler_fallback(&scene.initial));
    // A placeholder state until rank 0 scatters the initial conditions.
    let state = euler
        .state(|_| hydrokit_mesh::Primitive {
            rho: 1.0,
            v: [0.0; D],
            p: 1.0,
        })
        .map_err(build)?;
    Ok(Part {
        euler,
        state,
        halo: MpiHalo {
            dec,
            rank,
            first_cut: block.neighbour.iter().position(|s| *s != [false; 2]),
            traffic: Traffic {
                rank: rank as u64,
                cells: block.n.iter().product::<usize>() as u64,
                ..Traffic::default()
            },
        },
        cfl: scene.numerics.cfl.unwrap_or(0.8),
        t: 0.0,
        flux_passes: 0,
    })
}

/// Refuses what is not distributed yet, naming it (SPH's own refusals are
/// [`hydrokit::sph_run::lead`]'s).
fn check_distributable(scene: &Scene, ranks: usize) -> Result<(), SimError> {
    let mesh_scalar = scene.method == Method::Mesh
        && matches!(
            scene.initial,
            Initial::Advection { .. } | Initial::HeatDiffusion { .. }
        );
    if !mesh_scalar {
        return Ok(());
    }
    Err(SimError::Build(format!(
        "scene {:?}: scalar advection and diffusion on the mesh run on one rank only; started on {ranks} ranks (run it without mpirun, or with -np 1)",
        scene.name
    )))
}

/// The first word of an SPH scene's set-up message (a mesh's is its
/// dimension).
const SPH_SETUP: u64 = 100;

/// Rank 0's pipeline for an SPH scene on all ranks: the other ranks learn
/// the scene, then [`hydrokit::sph_run::lead`] and
/// [`hydrokit::sph_run::serve`] run it over [`MpiTransport`].
fn build_sph(scene: &Scene) -> Result<Box<dyn Simulation>, SimError> {
    let text = toml::to_string(scene).map_err(|e| SimError::Build(e.to_string()))?;
    let mut msg = Vec::new();
    msg.extend(1u64.to_le_bytes());
    msg.extend(SPH_SETUP.to_le_bytes());
    msg.extend(text.into_bytes());
    broadcast_vec(&mut msg);
    hydrokit::sph_run::lead(scene, Box::new(MpiTransport::new()))
}

/// Rank 0's pipeline for a scene on all ranks: checks it can be cut, builds
/// the whole mesh, sends the other ranks their set-up and initial state.
fn build_root<const D: usize>(
    scene: &Scene,
    ranks: usize,
) -> Result<Box<dyn Simulation>, SimError> {
    let whole = EulerRun::<D>::new(scene);
    let setup = whole.as_ref().map(|w| setup_message(scene, w));
    // The other ranks learn whether rank 0 built the whole mesh.
    let mut msg = match &setup {
        Ok(m) => m.clone(),
        Err(_) => Vec::new(),
    };
    broadcast_vec(&mut msg);
    let whole = whole?;
    let mesh = *whole.state.mesh();
    let own = part(scene, mesh, whole.bc, 0, ranks);
    // Every rank reports whether its block was built.
    let own_msg = match &own {
        Ok(_) => Vec::new(),
        Err(e) => e.to_string().into_bytes(),
    };
    let first = first_error(own_msg, ranks);
    let mut ok = vec![u64::from(first.is_none())];
    broadcast_vec(&mut ok);
    match first {
        Some((0, _)) => {
            return Err(own
                .err()
                .unwrap_or_else(|| SimError::Build("rank 0".into())))
        }
        Some((rank, message)) => return Err(SimError::Rank { rank, message }),
        None => {}
    }
    let mut root = Leader {
        part: own?,
        whole: RefCell::new(whole),
        synced: Cell::new(false),
        ranks,
    };
    root.scatter()?;
    Ok(Box::new(root))
}

/// The pipeline of `scene` on all ranks, from rank 0 (the builder the
/// driver calls, in a run and in a resume).
pub fn build(scene: &Scene) -> Result<Box<dyn Simulation>, SimError> {
    let ranks = ranks();
    SET_UP.store(true, Ordering::SeqCst);
    let checked = check_distributable(scene, ranks);
    if let Err(e) = checked {
        // The other ranks wait for the set-up: an empty one ends them.
        broadcast_vec(&mut Vec::<u8>::new());
        return Err(e);
    }
    if scene.method == Method::Sph {
        return build_sph(scene);
    }
    match scene.dimension {
        1 => build_root::<1>(scene, ranks),
        2 => build_root::<2>(scene, ranks),
        3 => build_root::<3>(scene, ranks),
        d => {
            broadcast_vec(&mut Vec::<u8>::new());
            Err(SimError::Build(format!("invalid dimension {d}")))
        }
    }
}

/// Runs `scene` on all ranks from rank 0.
pub fn run(scene: &Scene, options: &RunOptions) -> Result<RunReport, RunError> {
    let report = hydrokit::run::run_with(scene, options, &build);
    print_traffic(scene.dimension, options);
    report
}

/// Resumes a checkpoint on all ranks from rank 0.
pub fn resume(path: &Path, options: &RunOptions) -> Result<RunReport, RunError> {
    let report = hydrokit::run::resume_with(path, options, &build);
    let dimension = report.as_ref().map_or(0, |r| r.summary.dimension);
    print_traffic(dimension, options);
    report
}

/// Every rank's [`Traffic`] of the last distributed run (empty before one
/// has ended), rank 0 first.
pub fn traffic() -> Vec<Traffic> {
    TRAFFIC.lock().unwrap_or_else(|e| e.into_inner()).clone()
}

/// One line per rank on stderr, unless the run is quiet: what its halo
/// sent, and the halo fraction.
fn print_traffic(dimension: usize, options: &RunOptions) {
    if !options.progress {
        return;
    }
    for t in traffic() {
        eprintln!(
            "communication: rank {} ({} cells): {} ghost messages, {} B sent, {} B received in {} rounds (halo fraction {:.4}), {} reductions",
            t.rank,
            t.cells,
            t.messages,
            t.bytes_sent,
            t.bytes_received,
            t.rounds,
            t.halo_fraction(dimension),
            t.reductions
        );
    }
}

/// Ranks other than 0: wait for rank 0's set-up, then serve its commands
/// until it quits. Returns false when the run ended in an error (rank 0
/// reports it).
pub fn serve() -> bool {
    let rank = world().rank() as usize;
    let ranks = world().size() as usize;
    // A run and a resume each build once: one set-up (empty when rank 0
    // could not build), then commands until QUIT.
    let mut msg = Vec::<u8>::new();
    broadcast_vec(&mut msg);
    if msg.is_empty() {
        return false;
    }
    let head_len = u64::from_le_bytes(msg[..8].try_into().unwrap_or([0; 8])) as usize;
    let head: Vec<u64> = (0..head_len)
        .map(|k| u64::from_le_bytes(msg[8 + 8 * k..16 + 8 * k].try_into().unwrap_or([0; 8])))
        .collect();
    let text = String::from_utf8_lossy(&msg[8 + 8 * head_len..]).into_owned();
    if head.first() == Some(&SPH_SETUP) {
        return match toml::from_str::<Scene>(&text) {
            Ok(scene) => hydrokit::sph_run::serve(&scene, Box::new(MpiTransport::new())),
            Err(_) => false,
        };
    }
    match head[0] {
        1 => serve_block::<1>(&head, &text, rank, ranks),
        2 => serve_block::<2>(&head, &text, rank, ranks),
        _ => serve_block::<3>(&head, &text, rank, ranks),
    }
}

fn serve_block<const D: usize>(head: &[u64], text: &str, rank: usize, ranks: usize) -> bool {
    let n: [usize; D] = std::array::from_fn(|d| head[1 + d] as usize);
    let lo: [f64; D] = std::array::from_fn(|d| f64::from_bits(head[1 + D + d]));
    let hi: [f64; D] = std::array::from_fn(|d| f64::from_bits(head[1 + 2 * D + d]));
    let bc: [Boundary; D] = std::array::from_fn(|d| match head[1 + 3 * D + d] {
        0 => Boundary::Periodic,
        1 => Boundary::Outflow,
        _ => Boundary::Reflecting,
    });
    let built = toml::from_str::<Scene>(text)
        .map_err(|e| SimError::Build(format!("the scene rank 0 sent: {e}")))
        .and_then(|scene| {
            let mesh = Mesh::new(n, lo, hi).map_err(|e| SimError::Build(e.to_string()))?;
            part::<D>(&scene, mesh, bc, rank, ranks)
        });
    send_error(match &built {
        Ok(_) => Vec::new(),
        Err(e) => e.to_string().into_bytes(),
    });
    let mut ok = Vec::<u64>::new();
    broadcast_vec(&mut ok);
    let (Ok(mut part), Some(1)) = (built, ok.first().copied()) else {
        return false;
    };
    let w = world();
    let mut clean = true;
    loop {
        let mut c = [0u64; 2];
        w.process_at_rank(0).broadcast_into(&mut c[..]);
        match c[0] {
            DT => {
                let r = part.dt();
                send_error(part.message(&r));
                clean &= r.is_ok();
            }
            STEP => {
                let r = part.step(f64::from_bits(c[1]));
                send_error(part.message(&r));
                clean &= r.is_ok();
            }
            GATHER => {
                let v = part.state.interior();
                w.process_at_rank(0).send_with_tag(&v[..], TAG_STATE);
            }
            SCATTER => {
                let (msg, _) = w.process_at_rank(0).receive_vec_with_tag::<u64>(TAG_STATE);
                let values: Vec<f64> = msg[4..].iter().map(|&b| f64::from_bits(b)).collect();
                let r = part.set(&values, &msg[..4]);
                send_error(match &r {
                    Ok(()) => Vec::new(),
                    Err(e) => e.to_string().into_bytes(),
                });
            }
            _ => {
                let words = part.halo.traffic.to_words();
                w.process_at_rank(0).send_with_tag(&words[..], TAG_TRAFFIC);
                return clean;
            }
        }
    }
}
