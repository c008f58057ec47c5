//! A mesh cut into blocks, each stepped on its own thread with the ghost
//! exchange over channels: every block ends with the bits the whole mesh
//! has in its cells, for each stepping scheme, with the positivity fallback
//! at work across block faces, and a failure on one block leaves every
//! block's state unchanged.

use hydrokit_mesh::{
    Block, Boundary, Decomposition, Euler, EulerScheme, EulerState, Halo, Limiter, Mesh, MeshError,
    MolIntegrator, Primitive, Reconstruction, RiemannSolver, Stepping,
};
use std::collections::{HashMap, VecDeque};
use std::sync::mpsc::{channel, Receiver, Sender};
use std::sync::{Arc, Barrier, Mutex};

/// A message between blocks: (from block, axis, side of the sender).
type Message = (usize, usize, usize, Vec<f64>);

/// Shared slots of the global minimum.
struct Reduce {
    slots: Mutex<Vec<u64>>,
    barrier: Barrier,
}

struct ThreadHalo<const D: usize> {
    me: usize,
    dec: Decomposition<D>,
    to: Vec<Sender<Message>>,
    from: Receiver<Message>,
    /// Messages that came before they were wanted, in order per sender
    /// and face (a fast block may send the next exchange's slab first).
    early: HashMap<(usize, usize, usize), VecDeque<Vec<f64>>>,
    reduce: Arc<Reduce>,
}

impl<const D: usize> Halo<D> for ThreadHalo<D> {
    fn block(&self) -> Block<D> {
        self.dec.block(self.me)
    }
    fn exchange(
        &mut self,
        axis: usize,
        send: [&[f64]; 2],
        recv: [&mut [f64]; 2],
    ) -> Result<(), MeshError> {
        for (side, data) in send.into_iter().enumerate() {
            if let Some(o) = self.dec.neighbour(self.me, axis, side) {
                self.to[o]
                    .send((self.me, axis, side, data.to_vec()))
                    .unwrap();
            }
        }
        for (side, r) in recv.into_iter().enumerate() {
            let Some(o) = self.dec.neighbour(self.me, axis, side) else {
                continue;
            };
            // What the block beyond side `side` sent across its other side.
            let key = (o, axis, 1 - side);
            let data = loop {
                if let Some(d) = self.early.get_mut(&key).and_then(|q| q.pop_front()) {
                    break d;
                }
                let (f, a, s, d) = self.from.recv().unwrap();
                self.early.entry((f, a, s)).or_default().push_back(d);
            };
            r.copy_from_slice(&data);
        }
        Ok(())
    }
    fn min(&mut self, value: u64) -> Result<u64, MeshError> {
        self.reduce.slots.lock().unwrap()[self.me] = value;
        self.reduce.barrier.wait();
        let m = *self.reduce.slots.lock().unwrap().iter().min().unwrap();
        self.reduce.barrier.wait();
        Ok(m)
    }
}

/// One block's run: the whole mesh's state cut to the block, stepped
/// `steps` times with the halo's timestep; returns its interior and the
/// timesteps, or the first error.
type BlockResult = Result<(Vec<f64>, Vec<f64>, u64), (MeshError, Vec<f64>)>;

/// Runs the whole mesh and its blocks for `steps` steps (or until the
/// first error, `fixed_dt` forcing the timestep) and returns both.
#[allow(clippy::too_many_arguments)]
fn whole_and_blocks<const D: usize>(
    mesh: Mesh<D>,
    scheme: EulerScheme,
    bc: [Boundary; D],
    fallback: bool,
    blocks: usize,
    steps: usize,
    fixed_dt: Option<f64>,
    ic: impl Fn([f64; D]) -> Primitive<D> + Sync,
) -> (BlockResult, Vec<BlockResult>) {
    let gamma = 1.4;
    let g = scheme.ghosts();
    let solver = |m: Mesh<D>| {
        Euler::new(m, gamma, scheme, bc)
            .unwrap()
            .positivity_fallback(fallback)
    };
    // The whole mesh.
    let whole = {
        let mut e = solver(mesh);
        let mut s = EulerState::from_primitive(mesh, g, gamma, &ic).unwrap();
        let mut dts = Vec::new();
        let mut out = Ok(());
        for _ in 0..steps {
            let dt = fixed_dt.unwrap_or_else(|| e.dt(&s, 0.8).unwrap());
            dts.push(dt);
            if let Err(err) = e.step(&mut s, dt) {
                out = Err(err);
                break;
            }
        }
        match out {
            Ok(()) => Ok((s.interior(), dts, e.fallback_cells())),
            Err(err) => Err((err, s.interior())),
        }
    };
    let periodic = bc.map(|b| b == Boundary::Periodic);
    let dec = Decomposition::new(mesh.n(), blocks, periodic, g).unwrap();
    let (to, from): (Vec<_>, Vec<_>) = (0..blocks).map(|_| channel::<Message>()).unzip();
    let reduce = Arc::new(Reduce {
        slots: Mutex::new(vec![0; blocks]),
        barrier: Barrier::new(blocks),
    });
    let results: Vec<BlockResult> = std::thread::scope(|scope| {
        let handles: Vec<_> = from
            .into_iter()
            .enumerate()
            .map(|(me, rx)| {
                let mut halo = ThreadHalo {
                    me,
                    dec,
                    to: to.clone(),
                    from: rx,
                    early: HashMap::new(),
                    reduce: reduce.clone(),
                };
                let ic = &ic;
                scope.spawn(move || {
                    let b = dec.block(me);
                    let local = mesh.block(b.offset, b.n).unwrap();
                    let mut e = solver(local);
                    let mut s = EulerState::from_cells(local, g, gamma, |idx| {
                        ic(mesh.centre(std::array::from_fn(|d| idx[d] + b.offset[d])))
                    })
                    .unwrap();
                    let mut dts = Vec::new();
                    for _ in 0..steps {
                        let dt = match fixed_dt {
                            Some(dt) => dt,
                            None => e.dt_in(&s, 0.8, &mut halo).unwrap(),
                        };
                        dts.push(dt);
                        if let Err(err) = e.step_in(&mut s, dt, &mut halo) {
                            return Err((err, s.interior()));
                        }
                    }
                    Ok((s.interior(), dts, e.fallback_cells()))
                })
            })
            .collect();
        handles.into_iter().map(|h| h.join().unwrap()).collect()
    });
    (whole, results)
}

/// The whole mesh's interior values of block `b` (x fastest).
fn cut<const D: usize>(whole: &[f64], b: &Block<D>) -> Vec<f64> {
    let nv = D + 2;
    let cells: usize = b.n.iter().product();
    let mut out = Vec::with_capacity(cells * nv);
    for k in 0..cells {
        let mut rest = k;
        let idx: [usize; D] = std::array::from_fn(|d| {
            let i = rest % b.n[d];
            rest /= b.n[d];
            i
        });
        let o = b.global_flat(idx) as usize * nv;
        out.extend_from_slice(&whole[o..o + nv]);
    }
    out
}

fn assert_same<const D: usize>(
    mesh: Mesh<D>,
    bc: [Boundary; D],
    g: usize,
    whole: BlockResult,
    blocks: Vec<BlockResult>,
) -> u64 {
    let (w, dts, fallback) = whole.unwrap();
    let periodic = bc.map(|b| b == Boundary::Periodic);
    let dec = Decomposition::new(mesh.n(), blocks.len(), periodic, g).unwrap();
    for (k, r) in blocks.into_iter().enumerate() {
        let (u, bdts, bfallback) = r.unwrap();
        let expect = cut(&w, &dec.block(k));
        assert_eq!(bdts, dts, "block {k}: timesteps");
        assert_eq!(bfallback, fallback, "block {k}: fallback cells");
        let first = u
            .iter()
            .zip(&expect)
            .position(|(a, b)| a.to_bits() != b.to_bits());
        assert!(first.is_none(), "block {k} differs at value {first:?}");
    }
    fallback
}

fn plm(stepping: Stepping) -> EulerScheme {
    EulerScheme {
        riemann: RiemannSolver::Hllc,
        reconstruction: Reconstruction::Linear(Limiter::Mc),
        stepping,
    }
}

fn sod(x: [f64; 1]) -> Primitive<1> {
    if x[0] < 0.5 {
        Primitive {
            rho: 1.0,
            v: [0.0],
            p: 1.0,
        }
    } else {
        Primitive {
            rho: 0.125,
            v: [0.0],
            p: 0.1,
        }
    }
}

#[test]
fn sod_on_three_blocks_is_the_whole_mesh_to_the_bit() {
    let mesh = Mesh::<1>::unit(200).unwrap();
    let bc = [Boundary::Outflow];
    for scheme in [
        plm(Stepping::VanLeer),
        plm(Stepping::Mol(MolIntegrator::SspRk3)),
    ] {
        let (w, b) = whole_and_blocks(mesh, scheme, bc, false, 3, 60, None, sod);
        assert_same(mesh, bc, scheme.ghosts(), w, b);
    }
}

/// A 2-D blast at the meeting point of four blocks, with the pressure
/// jump that needs the positivity fallback (the Sedov scene's set-up).
#[test]
fn blast_on_four_blocks_repairs_across_block_faces() {
    let mesh = Mesh::<2>::new([48, 48], [-0.5; 2], [0.5; 2]).unwrap();
    let bc = [Boundary::Outflow; 2];
    let r0 = 3.5 * mesh.dx()[0];
    let blast = |x: [f64; 2]| Primitive {
        rho: 1.0,
        v: [0.0; 2],
        p: if (x[0] * x[0] + x[1] * x[1]).sqrt() < r0 {
            4.0e5
        } else {
            1.0e-5
        },
    };
    let scheme = plm(Stepping::VanLeer);
    let (w, b) = whole_and_blocks(mesh, scheme, bc, true, 4, 30, None, blast);
    let repaired = assert_same(mesh, bc, scheme.ghosts(), w, b);
    assert!(repaired > 0, "the fallback was not exercised");
}

#[test]
fn periodic_shear_on_three_blocks_with_runge_kutta() {
    let mesh = Mesh::<2>::unit(30).unwrap();
    let bc = [Boundary::Periodic; 2];
    let kh = |x: [f64; 2]| Primitive {
        rho: if (x[1] - 0.5).abs() < 0.25 { 2.0 } else { 1.0 },
        v: [
            if (x[1] - 0.5).abs() < 0.25 { 0.5 } else { -0.5 },
            0.01 * (4.0 * std::f64::consts::PI * x[0]).sin(),
        ],
        p: 2.5,
    };
    for blocks in [2, 3] {
        let scheme = plm(Stepping::Mol(MolIntegrator::SspRk2));
        let (w, b) = whole_and_blocks(mesh, scheme, bc, false, blocks, 25, None, kh);
        assert_same(mesh, bc, scheme.ghosts(), w, b);
    }
}

#[test]
fn three_d_godunov_and_reflecting_walls_on_four_blocks() {
    let mesh = Mesh::<3>::new([12, 10, 8], [0.0; 3], [1.0; 3]).unwrap();
    let bc = [Boundary::Reflecting; 3];
    let ic = |x: [f64; 3]| Primitive {
        rho: 1.0 + 0.5 * x[0],
        v: [0.3, -0.2 * x[2], 0.1],
        p: if x[0] + x[1] < 0.8 { 2.0 } else { 0.5 },
    };
    for scheme in [
        EulerScheme::godunov(RiemannSolver::Hlle),
        plm(Stepping::VanLeer),
    ] {
        let (w, b) = whole_and_blocks(mesh, scheme, bc, false, 4, 12, None, ic);
        assert_same(mesh, bc, scheme.ghosts(), w, b);
    }
}

/// Too long a step makes a cell of one block unphysical: that block names
/// the cell in the whole mesh's indices, as the whole mesh does, the
/// others answer that another block failed, and no state moved.
#[test]
fn a_failure_on_one_block_leaves_every_state_unchanged() {
    let mesh = Mesh::<1>::unit(60).unwrap();
    let bc = [Boundary::Outflow];
    let scheme = plm(Stepping::VanLeer);
    let strong = |x: [f64; 1]| Primitive {
        rho: 1.0,
        v: [0.0],
        p: if x[0] > 0.8 { 1.0e4 } else { 1.0e-4 },
    };
    let (w, blocks) = whole_and_blocks(mesh, scheme, bc, false, 3, 1, Some(0.05), strong);
    let (whole_err, whole_u) = w.unwrap_err();
    let MeshError::Positivity { cell, .. } = &whole_err else {
        panic!("whole mesh: {whole_err}");
    };
    let dec = Decomposition::new(mesh.n(), 3, [false], scheme.ghosts()).unwrap();
    let mut named = 0;
    for (k, r) in blocks.into_iter().enumerate() {
        let (err, u) = r.unwrap_err();
        assert_eq!(u, cut(&whole_u, &dec.block(k)), "block {k} state moved");
        match err {
            MeshError::Positivity { cell: c, .. } => {
                assert_eq!(&c, cell, "block {k} names another cell");
                named += 1;
            }
            MeshError::Remote { step } => assert_eq!(step, 0),
            other => panic!("block {k}: {other}"),
        }
    }
    assert_eq!(named, 1, "exactly one block reports the cell");
}
