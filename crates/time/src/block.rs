//! Hierarchical block timesteps (power-of-two bins, as in GADGET and SWIFT).

use thiserror::Error;

/// What can go wrong in the block scheduler.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum BlockError {
    /// An element's criterion asks for a step below the smallest bin.
    #[error("element {element}: timestep {dt} is below the smallest block step {min} (dt_max / 2^{max_bin})")]
    TimestepCollapse {
        /// The element.
        element: usize,
        /// Its criterion.
        dt: f64,
        /// The smallest step available.
        min: f64,
        /// The deepest bin.
        max_bin: u32,
    },
    /// A parameter or criterion outside its domain (NaN, ≤ 0).
    #[error("invalid {name} = {value}: {reason}")]
    InvalidParameter {
        /// The parameter.
        name: &'static str,
        /// Its value.
        value: f64,
        /// What it must be.
        reason: &'static str,
    },
}

/// A step shortened by the neighbour limiter while it was running: the
/// driver corrects the element's opening half-kick from `old_dt/2` to
/// `new_dt/2` (v −= a (old_dt − new_dt)/2) and its drift since that kick
/// (q −= (τ − t_i) a (old_dt − new_dt)/2; [`crate::BlockKick::wake_drifted`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct WokenUp {
    /// The element.
    pub element: usize,
    /// The step it was on.
    pub old_dt: f64,
    /// The step it now ends with.
    pub new_dt: f64,
}

/// Scheduler of hierarchical block timesteps over one big step Δt_max.
///
/// Element i sits in bin b_i with step Δt_max / 2^(b_i); time is counted in
/// integer ticks of Δt_max / 2^max_bin, so every step boundary is exact.
/// Each sub-step ([`BlockSteps::advance`]) moves to the next step end of any
/// element; the elements ending there are active: only they get new forces,
/// their closing and opening kicks, and a new bin ([`BlockSteps::restart`]).
/// A bin may shrink the step at any boundary, and grow it only where the
/// current tick is aligned with the longer step, so steps stay nested.
/// [`BlockSteps::limit`] enforces that no element's step exceeds 4x a
/// neighbour's (Saitoh & Makino 2009), waking up running elements that a
/// short-stepped neighbour reaches.
#[derive(Debug, Clone, PartialEq)]
pub struct BlockSteps {
    dt_max: f64,
    max_bin: u32,
    bin: Vec<u32>,
    begin: Vec<u64>,
    end: Vec<u64>,
    now: u64,
}

impl BlockSteps {
    /// A scheduler for `n` elements with largest step `dt_max` and bins
    /// 0..=`max_bin` (max_bin ≤ 60).
    ///
    /// ```
    /// use hydrokit_time::BlockSteps;
    ///
    /// // Three elements whose criteria allow 1, 0.3 and 0.1 of Δt_max = 1:
    /// // bins 0, 2 and 4, steps 1, 1/4 and 1/16.
    /// let limits = [1.0, 0.3, 0.1];
    /// let mut blocks = BlockSteps::new(3, 1.0, 8)?;
    /// blocks.start(&limits)?;
    /// assert_eq!((blocks.bin(0), blocks.bin(1), blocks.bin(2)), (0, 2, 4));
    /// let (mut t, mut updates, mut active) = (0.0, [0; 3], Vec::new());
    /// while let Some(drift) = blocks.advance() {
    ///     t += drift; // drift everyone, then kick and restart the active ones
    ///     blocks.active_into(&mut active);
    ///     for &i in &active {
    ///         updates[i] += 1;
    ///         blocks.restart(i, limits[i])?;
    ///     }
    /// }
    /// assert!(blocks.is_done() && (t - 1.0).abs() < 1e-15);
    /// assert_eq!(updates, [1, 4, 16]); // 21 force evaluations instead of 48
    /// # Ok::<(), hydrokit_time::BlockError>(())
    /// ```
    pub fn new(n: usize, dt_max: f64, max_bin: u32) -> Result<Self, BlockError> {
        if !(dt_max.is_finite() && dt_max > 0.0) {
            return Err(BlockError::InvalidParameter {
                name: "dt_max",
                value: dt_max,
                reason: "must be finite and > 0",
            });
        }
        if max_bin > 60 {
            return Err(BlockError::InvalidParameter {
                name: "max_bin",
                value: max_bin as f64,
                reason: "must be <= 60",
            });
        }
        Ok(Self {
            dt_max,
            max_bin,
            bin: vec![0; n],
            begin: vec![0; n],
            end: vec![0; n],
            now: 0,
        })
    }

    fn ticks(&self, bin: u32) -> u64 {
        1u64 << (self.max_bin - bin)
    }

    fn total(&self) -> u64 {
        1u64 << self.max_bin
    }

    fn tick_dt(&self) -> f64 {
        self.dt_max / self.total() as f64
    }

    /// The bin whose step is the largest not above `dt`.
    pub fn bin_for(&self, element: usize, dt: f64) -> Result<u32, BlockError> {
        if dt.is_nan() || dt <= 0.0 {
            return Err(BlockError::InvalidParameter {
                name: "dt",
                value: dt,
                reason: "must be > 0 (infinity means no limit)",
            });
        }
        let mut b = 0;
        let mut step = self.dt_max;
        while step > dt {
            if b == self.max_bin {
                return Err(BlockError::TimestepCollapse {
                    element,
                    dt,
                    min: step,
                    max_bin: self.max_bin,
                });
            }
            b += 1;
            step *= 0.5;
        }
        Ok(b)
    }

    /// Starts a big step with every element synchronised, each in the bin of
    /// its criterion `dt[i]`.
    pub fn start(&mut self, dt: &[f64]) -> Result<(), BlockError> {
        let bins = dt
            .iter()
            .enumerate()
            .map(|(i, &d)| self.bin_for(i, d))
            .collect::<Result<Vec<_>, _>>()?;
        self.now = 0;
        for (i, b) in bins.into_iter().enumerate() {
            self.bin[i] = b;
            self.begin[i] = 0;
            self.end[i] = self.ticks(b);
        }
        Ok(())
    }

    /// Moves to the next step end; returns the drift duration, or `None`
    /// once the big step is complete.
    pub fn advance(&mut self) -> Option<f64> {
        if self.now >= self.total() {
            return None;
        }
        let next = self.end.iter().copied().min().unwrap_or(self.total());
        let dt = (next - self.now) as f64 * self.tick_dt();
        self.now = next;
        Some(dt)
    }

    /// Whether the big step is complete (every element synchronised at Δt_max).
    pub fn is_done(&self) -> bool {
        self.now >= self.total()
    }

    /// Whether element i's step ends at the current tick.
    pub fn is_active(&self, i: usize) -> bool {
        self.end[i] == self.now
    }

    /// The active elements, into `out` (cleared first).
    pub fn active_into(&self, out: &mut Vec<usize>) {
        out.clear();
        out.extend((0..self.end.len()).filter(|&i| self.end[i] == self.now));
    }

    /// The duration of element i's current step.
    pub fn step_dt(&self, i: usize) -> f64 {
        (self.end[i] - self.begin[i]) as f64 * self.tick_dt()
    }

    /// The bin of element i.
    pub fn bin(&self, i: usize) -> u32 {
        self.bin[i]
    }

    /// Starts active element i's next step from its criterion `dt`: the bin
    /// of `dt`, made shorter where the current tick is not aligned with it;
    /// the step never runs past the end of the big step. Returns the new
    /// step's duration (0 at the end of the big step: no opening kick).
    pub fn restart(&mut self, i: usize, dt: f64) -> Result<f64, BlockError> {
        if self.now >= self.total() {
            self.begin[i] = self.now;
            return Ok(0.0);
        }
        let mut b = self.bin_for(i, dt)?;
        while !self.now.is_multiple_of(self.ticks(b)) {
            b += 1;
        }
        self.bin[i] = b;
        self.begin[i] = self.now;
        self.end[i] = self.now + self.ticks(b);
        Ok(self.step_dt(i))
    }

    /// The neighbour limiter: no element's bin more than 2 below (step more
    /// than 4x longer than) a neighbour's. `neighbours(i, f)` calls `f(j)`
    /// for each neighbour j of i. Elements starting a step now simply take
    /// the shorter bin; running ones are woken up: their step now ends at
    /// the first boundary of the shorter bin after the current tick, and
    /// the returned list tells the driver to correct their opening kick.
    pub fn limit(&mut self, neighbours: impl Fn(usize, &mut dyn FnMut(usize))) -> Vec<WokenUp> {
        let mut woken = Vec::new();
        if self.now >= self.total() {
            // The big step is over: no step starts or runs.
            return woken;
        }
        let mut changed = true;
        while changed {
            changed = false;
            for i in 0..self.bin.len() {
                let mut need = 0u32;
                neighbours(i, &mut |j| need = need.max(self.bin[j].saturating_sub(2)));
                if need <= self.bin[i] {
                    continue;
                }
                changed = true;
                let old_dt = self.step_dt(i);
                self.bin[i] = need;
                let t = self.ticks(need);
                if self.begin[i] == self.now {
                    self.end[i] = self.now + t;
                } else {
                    // First boundary of the shorter bin after now (begin is
                    // aligned to it, as to every longer bin).
                    let new_end = (self.now / t + 1) * t;
                    if new_end < self.end[i] {
                        self.end[i] = new_end;
                        woken.push(WokenUp {
                            element: i,
                            old_dt,
                            new_dt: self.step_dt(i),
                        });
                    }
                }
            }
        }
        woken
    }
}

/// A separable system whose accelerations can be evaluated for a subset
/// of its elements (element i owns components `k*i..k*i+k` of q, v, a).
pub trait ActiveSeparable {
    /// The error an evaluation can return.
    type Error: std::fmt::Debug + std::fmt::Display;
    /// Components per element (k).
    fn components(&self) -> usize;
    /// Writes the accelerations of the `active` elements into `a` (other
    /// entries are left alone), from the current q and v.
    fn accelerations(
        &mut self,
        active: &[usize],
        q: &[f64],
        v: &[f64],
        a: &mut [f64],
    ) -> Result<(), Self::Error>;
    /// Each element's timestep criterion from the current state.
    fn criteria(&self, q: &[f64], v: &[f64], a: &[f64], dt: &mut [f64]);
    /// Calls `f(j)` for each neighbour j of element i, for the 4x neighbour
    /// limiter; the default (no neighbours) switches the limiter off.
    fn neighbours(&self, _i: usize, _f: &mut dyn FnMut(usize)) {}
}

/// Kick-drift-kick leapfrog on block timesteps, with the operations of
/// [`crate::BlockKick`] (the ones the facade's SPH pipeline uses): every
/// sub-step drifts all elements with their half-kicked velocities and
/// predicts every velocity from its last kick, v_i(τ) = v_i(t_i) +
/// (τ − t_i) a_i, so the active elements' accelerations see the others at
/// the current time; forces, kicks and new bins are computed only for the
/// active ones. After the new bins the neighbour limiter runs, and a woken
/// element's opening kick and its drift since are corrected to its
/// shortened step (v −= a (Δt_old − Δt_new)/2, q −= (τ − t_i) a
/// (Δt_old − Δt_new)/2), so each step is exactly a KDK step. Returns the
/// number of element force evaluations.
// Component ranges k*i..k*i+k index several columns at once.
#[allow(clippy::needless_range_loop)]
pub fn block_leapfrog<S: ActiveSeparable>(
    system: &mut S,
    sched: &mut BlockSteps,
    q: &mut [f64],
    v: &mut [f64],
    a: &mut [f64],
) -> Result<u64, crate::TimeError<S::Error>> {
    let k = system.components();
    let n = sched.bin.len();
    for (name, len) in [
        ("q.len()", q.len()),
        ("v.len()", v.len()),
        ("a.len()", a.len()),
    ] {
        if len != k * n {
            return Err(crate::TimeError::InvalidParameter {
                name,
                value: len as f64,
                reason: "must be components × the scheduler's elements",
            });
        }
    }
    let mut dt = vec![0.0; n];
    system.criteria(q, v, a, &mut dt);
    let bad = |e: BlockError| crate::TimeError::InvalidParameter {
        name: "timestep",
        value: match e {
            BlockError::TimestepCollapse { dt, .. } => dt,
            BlockError::InvalidParameter { value, .. } => value,
        },
        reason: "outside the block-step range",
    };
    sched.start(&dt).map_err(bad)?;
    sched.limit(|i, f| system.neighbours(i, f));
    // Component c belongs to element c / k.
    let mut kick = crate::BlockKick::default();
    kick.open_all(|c| sched.step_dt(c / k), v, a)?;
    let mut t_kick = vec![0.0; k * n];
    let mut moved = vec![0.0; k * n];
    let mut active = Vec::new();
    let mut evals = 0u64;
    let mut tau = 0.0;
    while let Some(dt_sub) = sched.advance() {
        tau += dt_sub;
        if sched.is_done() {
            tau = sched.dt_max;
        }
        kick.drift_predict(dt_sub, tau, &t_kick, q, v, a, &mut moved)?;
        sched.active_into(&mut active);
        system
            .accelerations(&active, q, v, a)
            .map_err(|error| crate::TimeError::Rate { t: tau, error })?;
        evals += active.len() as u64;
        system.criteria(q, v, a, &mut dt);
        // Closing half-kicks of the steps that end, then the new bins.
        for &i in &active {
            let h = 0.5 * sched.step_dt(i);
            for c in k * i..k * i + k {
                kick.close(c, h, v, a);
                t_kick[c] = tau;
            }
            sched.restart(i, dt[i]).map_err(bad)?;
        }
        // The limiter may shorten the new steps (before their opening kicks)
        // and running ones (whose opening kicks are corrected).
        let woken = sched.limit(|i, f| system.neighbours(i, f));
        for &i in &active {
            let h = 0.5 * sched.step_dt(i);
            for c in k * i..k * i + k {
                kick.open(c, h, v, a);
            }
        }
        for w in woken {
            let i = w.element;
            let cut = 0.5 * (w.old_dt - w.new_dt);
            for c in k * i..k * i + k {
                kick.wake_drifted(c, cut, tau - t_kick[c], q, a);
            }
        }
    }
    Ok(evals)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn bins_follow_the_criteria_and_collapse_is_reported() {
        let s = BlockSteps::new(3, 1.0, 5).unwrap();
        assert_eq!(s.bin_for(0, 1.0), Ok(0));
        assert_eq!(s.bin_for(0, 0.99), Ok(1));
        assert_eq!(s.bin_for(0, 0.25), Ok(2));
        assert_eq!(s.bin_for(0, f64::INFINITY), Ok(0));
        let e = s.bin_for(7, 0.01).unwrap_err();
        assert!(
            matches!(e, BlockError::TimestepCollapse { element: 7, .. }),
            "{e}"
        );
        assert!(e.to_string().contains("element 7"));
        assert!(s.bin_for(0, f64::NAN).is_err());
        assert!(BlockSteps::new(1, 0.0, 3).is_err());
    }

    #[test]
    fn substeps_visit_every_boundary_and_end_synchronised() {
        let mut s = BlockSteps::new(3, 1.0, 3).unwrap();
        s.start(&[1.0, 0.5, 0.125]).unwrap();
        let mut t = 0.0;
        let mut kicks = [0; 3];
        while let Some(dt) = s.advance() {
            t += dt;
            for i in 0..3 {
                if s.is_active(i) {
                    kicks[i] += 1;
                    let want = [1.0, 0.5, 0.125][i];
                    s.restart(i, want).unwrap();
                }
            }
        }
        assert!(s.is_done());
        assert!((t - 1.0).abs() < 1e-15);
        assert_eq!(kicks, [1, 2, 8]);
    }

    #[test]
    fn limiter_wakes_running_neighbours() {
        // A chain 0-1-2-3; all on the big step, then 0 drops to bin 6.
        let mut s = BlockSteps::new(4, 1.0, 8).unwrap();
        s.start(&[1.0; 4]).unwrap();
        let chain = |i: usize, f: &mut dyn FnMut(usize)| {
            if i > 0 {
                f(i - 1)
            }
            if i < 3 {
                f(i + 1)
            }
        };
        // Pretend 0 restarts at tick 0 with a tiny step.
        s.restart(0, 1.0 / 64.0).unwrap();
        let woken = s.limit(chain);
        assert_eq!(s.bin(0), 6);
        assert_eq!(s.bin(1), 4);
        assert_eq!(s.bin(2), 2);
        assert_eq!(s.bin(3), 0);
        // At tick 0 everyone is starting: nobody is woken mid-step.
        assert!(woken.is_empty());
        // Later, mid-step: element 3 on the big step, 2 drops to bin 6.
        let mut s = BlockSteps::new(4, 1.0, 8).unwrap();
        s.start(&[1.0, 1.0, 1.0 / 64.0, 1.0]).unwrap();
        s.limit(chain);
        // Advance to the first boundary: only 2 (and its limited neighbours) act.
        s.advance().unwrap();
        assert!(s.is_active(2));
        s.restart(2, 1.0 / 256.0).unwrap();
        let woken = s.limit(chain);
        assert_eq!(s.bin(2), 8);
        assert!(woken.iter().any(|w| w.element == 1 || w.element == 3));
        for w in &woken {
            assert!(w.new_dt < w.old_dt);
            let b = s.bin(w.element);
            assert!(b + 2 >= 8 || w.element == 0);
        }
    }
}
