//! The kick, drift and predict operations of kick-drift-kick leapfrog,
//! over columns of any per-element value: the one implementation behind
//! [`crate::Leapfrog`], [`crate::block_leapfrog`] and the SPH pipeline of
//! the facade (which stores vectors per particle, not flat components).
//!
//! Every operation is element-wise, so the parallel loops give the same
//! bits on any thread count.

use crate::TimeError;
use rayon::prelude::*;

/// Elements per parallel task: below this a loop runs inline (the kick
/// is a few flops per element, less than the cost of a split).
const MIN_LEN: usize = 4096;

/// A per-element value the leapfrog kicks and drifts: a scalar (a thermal
/// variable, one component of a flat state) or a fixed-size vector.
pub trait Phase: Copy + Send + Sync {
    /// `self + s · rate`, component by component (the product first, so a
    /// vector and its flat components give the same bits).
    fn add_scaled(self, s: f64, rate: Self) -> Self;
    /// The Euclidean length, for distances drifted.
    fn magnitude(self) -> f64;
}

impl Phase for f64 {
    #[inline(always)]
    fn add_scaled(self, s: f64, rate: Self) -> Self {
        self + s * rate
    }
    #[inline(always)]
    fn magnitude(self) -> f64 {
        self.abs()
    }
}

impl<const D: usize> Phase for nalgebra::SVector<f64, D> {
    #[inline(always)]
    fn add_scaled(self, s: f64, rate: Self) -> Self {
        self + s * rate
    }
    #[inline(always)]
    fn magnitude(self) -> f64 {
        self.norm()
    }
}

/// Refuses columns of different lengths.
fn same_len<E>(name: &'static str, len: usize, n: usize) -> Result<(), TimeError<E>> {
    if len == n {
        Ok(())
    } else {
        Err(TimeError::InvalidParameter {
            name,
            value: len as f64,
            reason: "must equal the number of elements",
        })
    }
}

/// The half-kicked values of one variable over a global step Δt (every
/// element on the same step): the state between the opening and the
/// closing half-kick. The buffer is kept and reused from step to step.
#[derive(Debug, Clone)]
pub struct Kick<T> {
    half: Vec<T>,
}

// By hand: a derive would ask T: Default, which vectors of const length lack.
impl<T> Default for Kick<T> {
    fn default() -> Self {
        Self { half: Vec::new() }
    }
}

impl<T: Phase> Kick<T> {
    /// The half-kicked values y^(n+½) of the last opening kick.
    pub fn half(&self) -> &[T] {
        &self.half
    }

    /// A kick between its opening and closing half-kicks with the
    /// half-kicked values `half` (the [`Kick::half`] of elements that
    /// moved between the two, as the particles of one rank of a
    /// distributed run do).
    pub fn from_half(half: Vec<T>) -> Self {
        Self { half }
    }

    /// Opening half-kick without a drift (a thermal variable):
    /// y^(n+½) = y^n + ½Δt ẏ^n is kept, and `y` becomes the prediction of
    /// the step's end y^(n+½) + ½Δt ẏ^n, at which the rates of the end are
    /// evaluated (as SPH codes predict v for the viscosity).
    pub fn open<E>(&mut self, dt: f64, y: &mut [T], rate: &[T]) -> Result<(), TimeError<E>> {
        same_len("rate.len()", rate.len(), y.len())?;
        let half = 0.5 * dt;
        fit(&mut self.half, y);
        self.half
            .par_iter_mut()
            .zip(y.par_iter_mut())
            .zip(rate.par_iter())
            .with_min_len(MIN_LEN)
            .for_each(|((h, y), &r)| {
                *h = y.add_scaled(half, r);
                *y = h.add_scaled(half, r);
            });
        Ok(())
    }

    /// Opening half-kick and drift: v^(n+½) = v^n + ½Δt a^n (kept),
    /// x^(n+1) = x^n + Δt v^(n+½), and `v` becomes the predicted
    /// v^(n+½) + ½Δt a^n of the step's end (velocity Verlet; Swope et al.
    /// 1982, J. Chem. Phys. 76, 637).
    pub fn open_drift<E>(
        &mut self,
        dt: f64,
        x: &mut [T],
        v: &mut [T],
        a: &[T],
    ) -> Result<(), TimeError<E>> {
        same_len("v.len()", v.len(), x.len())?;
        same_len("a.len()", a.len(), x.len())?;
        let half = 0.5 * dt;
        fit(&mut self.half, v);
        self.half
            .par_iter_mut()
            .zip(x.par_iter_mut())
            .zip(v.par_iter_mut())
            .zip(a.par_iter())
            .with_min_len(MIN_LEN)
            .for_each(|(((h, x), v), &a)| {
                *h = v.add_scaled(half, a);
                *x = x.add_scaled(dt, *h);
                *v = h.add_scaled(half, a);
            });
        Ok(())
    }

    /// Closing half-kick with the rates of the step's end:
    /// y^(n+1) = y^(n+½) + ½Δt ẏ^(n+1).
    pub fn close<E>(&self, dt: f64, y: &mut [T], rate: &[T]) -> Result<(), TimeError<E>> {
        same_len("y.len()", y.len(), self.half.len())?;
        same_len("rate.len()", rate.len(), self.half.len())?;
        let half = 0.5 * dt;
        y.par_iter_mut()
            .zip(self.half.par_iter())
            .zip(rate.par_iter())
            .with_min_len(MIN_LEN)
            .for_each(|((y, h), &r)| *y = h.add_scaled(half, r));
        Ok(())
    }
}

/// Gives `buf` the length of `like` (its values are overwritten next);
/// after the first step of a given size nothing is allocated or copied.
fn fit<T: Copy>(buf: &mut Vec<T>, like: &[T]) {
    if buf.len() != like.len() {
        buf.clear();
        buf.extend_from_slice(like);
    }
}

/// One variable of kick-drift-kick leapfrog on block timesteps
/// ([`crate::BlockSteps`]): each element's half-kicked value (its step's
/// opening kick) and its value at its last kick. The kick times are the
/// caller's (one column shared by every variable of an element).
///
/// Within a big step every element drifts at every sub-step with its
/// half-kicked velocity, and an inactive element's value is predicted
/// from its last kick, y_i(τ) = y_i(t_i) + (τ − t_i) ẏ_i, so the active
/// elements' rates see their neighbours at the current time (as GADGET-2
/// and SWIFT drift inactive particles).
#[derive(Debug, Clone)]
pub struct BlockKick<T> {
    half: Vec<T>,
    kicked: Vec<T>,
}

impl<T> Default for BlockKick<T> {
    fn default() -> Self {
        Self {
            half: Vec::new(),
            kicked: Vec::new(),
        }
    }
}

impl<T: Phase> BlockKick<T> {
    /// The half-kicked values.
    pub fn half(&self) -> &[T] {
        &self.half
    }

    /// Each element's value at its last kick.
    pub fn kicked(&self) -> &[T] {
        &self.kicked
    }

    /// The start of a big step (every element synchronised, rates
    /// current): each element's opening half-kick by its own step,
    /// y_i^(½) = y_i + ½Δt_i ẏ_i, with Δt_i = `step_dt(i)`; the kicked
    /// values are the current ones.
    pub fn open_all<E>(
        &mut self,
        step_dt: impl Fn(usize) -> f64 + Sync,
        y: &[T],
        rate: &[T],
    ) -> Result<(), TimeError<E>> {
        same_len("rate.len()", rate.len(), y.len())?;
        self.kicked.clear();
        self.kicked.extend_from_slice(y);
        self.half.clear();
        self.half.extend_from_slice(y);
        self.half
            .par_iter_mut()
            .zip(rate.par_iter())
            .enumerate()
            .with_min_len(MIN_LEN)
            .for_each(|(i, (h, &r))| *h = h.add_scaled(0.5 * step_dt(i), r));
        Ok(())
    }

    /// Every element's prediction at `tau`: y_i = y_i(t_i) + (τ − t_i) ẏ_i
    /// with t_i = `t_kick[i]`.
    pub fn predict<E>(
        &self,
        tau: f64,
        t_kick: &[f64],
        y: &mut [T],
        rate: &[T],
    ) -> Result<(), TimeError<E>> {
        self.check(t_kick.len(), y.len(), rate.len())?;
        y.par_iter_mut()
            .zip(self.kicked.par_iter())
            .zip(t_kick.par_iter().zip(rate.par_iter()))
            .with_min_len(MIN_LEN)
            .for_each(|((y, k), (&tk, &r))| *y = k.add_scaled(tau - tk, r));
        Ok(())
    }

    /// A sub-step of length `dt_sub` ending at `tau` for the variable that
    /// drives the positions: x_i += Δt_sub v_i^(½), `moved[i]` grows by
    /// the distance drifted, and v_i is predicted at τ as in
    /// [`Self::predict`]. One pass over the columns.
    #[allow(clippy::too_many_arguments)]
    pub fn drift_predict<E>(
        &self,
        dt_sub: f64,
        tau: f64,
        t_kick: &[f64],
        x: &mut [T],
        v: &mut [T],
        a: &[T],
        moved: &mut [f64],
    ) -> Result<(), TimeError<E>> {
        self.check(t_kick.len(), v.len(), a.len())?;
        same_len("x.len()", x.len(), self.half.len())?;
        same_len("moved.len()", moved.len(), self.half.len())?;
        x.par_iter_mut()
            .zip(moved.par_iter_mut())
            .zip(v.par_iter_mut())
            .zip(self.half.par_iter())
            .zip(self.kicked.par_iter().zip(t_kick.par_iter()))
            .zip(a.par_iter())
            .with_min_len(MIN_LEN)
            .for_each(|(((((x, moved), v), &h), (&k, &tk)), &a)| {
                *x = x.add_scaled(dt_sub, h);
                *moved += dt_sub * h.magnitude();
                *v = k.add_scaled(tau - tk, a);
            });
        Ok(())
    }

    /// Element i's closing half-kick at the end of its step,
    /// y_i = y_i^(½) + ½Δt_i ẏ_i (`half_dt` = ½Δt_i), which is also its
    /// new kicked value. The caller sets its kick time.
    ///
    /// # Panics
    ///
    /// If `i` is not an element of the last [`Self::open_all`], or of `y`
    /// or `rate` (this, [`Self::open`], [`Self::wake`] and
    /// [`Self::wake_drifted`] index one element of a driver's own columns).
    pub fn close(&mut self, i: usize, half_dt: f64, y: &mut [T], rate: &[T]) {
        y[i] = self.half[i].add_scaled(half_dt, rate[i]);
        self.kicked[i] = y[i];
    }

    /// Element i's opening half-kick of its new step,
    /// y_i^(½) = y_i + ½Δt_i ẏ_i (`half_dt` = ½Δt_i).
    ///
    /// # Panics
    ///
    /// As [`Self::close`].
    pub fn open(&mut self, i: usize, half_dt: f64, y: &[T], rate: &[T]) {
        self.half[i] = y[i].add_scaled(half_dt, rate[i]);
    }

    /// A running step shortened by the neighbour limiter
    /// ([`crate::WokenUp`]): the opening half-kick is corrected from
    /// ½Δt_old to ½Δt_new, y^(½) −= `cut` ẏ with cut = (Δt_old − Δt_new)/2.
    ///
    /// # Panics
    ///
    /// As [`Self::close`].
    pub fn wake(&mut self, i: usize, cut: f64, rate: &[T]) {
        self.half[i] = self.half[i].add_scaled(-cut, rate[i]);
    }

    /// [`Self::wake`] for the variable that drives the positions: the
    /// drift since the kick (`since` = τ − t_i) used the longer half-kick
    /// too, so x_i −= since · cut · a_i, and the step is exactly a KDK step
    /// of the shortened length.
    ///
    /// # Panics
    ///
    /// As [`Self::close`].
    pub fn wake_drifted(&mut self, i: usize, cut: f64, since: f64, x: &mut [T], a: &[T]) {
        self.wake(i, cut, a);
        x[i] = x[i].add_scaled(-(since * cut), a[i]);
    }

    fn check<E>(&self, t_kick: usize, y: usize, rate: usize) -> Result<(), TimeError<E>> {
        let n = self.half.len();
        same_len("t_kick.len()", t_kick, n)?;
        same_len("y.len()", y, n)?;
        same_len("rate.len()", rate, n)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::SVector;
    use std::convert::Infallible;

    type V2 = SVector<f64, 2>;

    #[test]
    fn vectors_and_their_flat_components_give_the_same_bits() {
        let x: Vec<V2> = (0..9)
            .map(|i| V2::new(0.1 * i as f64, -0.3 * i as f64))
            .collect();
        let v: Vec<V2> = (0..9).map(|i| V2::new((i as f64).sin(), 0.7)).collect();
        let a: Vec<V2> = (0..9).map(|i| V2::new(1.3, (i as f64).cos())).collect();
        let flat = |c: &[V2]| c.iter().flat_map(|p| [p.x, p.y]).collect::<Vec<f64>>();
        let (mut xv, mut vv) = (x.clone(), v.clone());
        let (mut xf, mut vf) = (flat(&x), flat(&v));
        let (mut kv, mut kf) = (Kick::<V2>::default(), Kick::<f64>::default());
        kv.open_drift::<Infallible>(0.37, &mut xv, &mut vv, &a)
            .unwrap();
        kf.open_drift::<Infallible>(0.37, &mut xf, &mut vf, &flat(&a))
            .unwrap();
        assert_eq!(flat(&xv), xf);
        assert_eq!(flat(&vv), vf);
        kv.close::<Infallible>(0.37, &mut vv, &v).unwrap();
        kf.close::<Infallible>(0.37, &mut vf, &flat(&v)).unwrap();
        assert_eq!(flat(&vv), vf);
    }

    #[test]
    fn a_constant_acceleration_is_integrated_exactly() {
        // x(t) = x0 + v0 t + a t^2 / 2 is a polynomial leapfrog gets exactly.
        let (mut x, mut v, a) = (vec![1.0], vec![2.0], vec![-0.5]);
        let mut kick = Kick::default();
        for _ in 0..8 {
            kick.open_drift::<Infallible>(0.25, &mut x, &mut v, &a)
                .unwrap();
            kick.close::<Infallible>(0.25, &mut v, &a).unwrap();
        }
        assert!((x[0] - (1.0 + 2.0 * 2.0 - 0.25 * 4.0)).abs() < 1e-14);
        assert!((v[0] - (2.0 - 0.5 * 2.0)).abs() < 1e-14);
    }

    #[test]
    fn mismatched_columns_are_refused() {
        let mut kick = Kick::<f64>::default();
        let e = kick
            .open_drift::<Infallible>(0.1, &mut [0.0; 3], &mut [0.0; 2], &[0.0; 3])
            .unwrap_err();
        assert!(e.to_string().contains("v.len()"), "{e}");
        let e = kick
            .open::<Infallible>(0.1, &mut [0.0; 3], &[0.0; 4])
            .unwrap_err();
        assert!(e.to_string().contains("rate.len()"), "{e}");
        let block = BlockKick::<f64>::default();
        let e = block
            .predict::<Infallible>(0.1, &[0.0], &mut [0.0], &[0.0])
            .unwrap_err();
        assert!(e.to_string().contains("t_kick.len()"), "{e}");
    }

    #[test]
    fn a_woken_step_is_a_kdk_step_of_the_shorter_length() {
        // Opened for Δt = 1, woken at τ = 0.25 to end at 0.5: the state at
        // τ = 0.5 must be the KDK step of length 0.5 from the start.
        let (x0, v0, a) = (0.3, 1.1, vec![0.8]);
        let mut block = BlockKick::default();
        let (mut x, mut v) = (vec![x0], vec![v0]);
        let mut t_kick = vec![0.0];
        let mut moved = vec![0.0];
        block.open_all::<Infallible>(|_| 1.0, &v, &a).unwrap();
        block
            .drift_predict::<Infallible>(0.25, 0.25, &t_kick, &mut x, &mut v, &a, &mut moved)
            .unwrap();
        block.wake_drifted(0, 0.5 * (1.0 - 0.5), 0.25 - t_kick[0], &mut x, &a);
        block
            .drift_predict::<Infallible>(0.25, 0.5, &t_kick, &mut x, &mut v, &a, &mut moved)
            .unwrap();
        block.close(0, 0.25, &mut v, &a);
        t_kick[0] = 0.5;
        let (mut xs, mut vs) = (vec![x0], vec![v0]);
        let mut kick = Kick::default();
        kick.open_drift::<Infallible>(0.5, &mut xs, &mut vs, &a)
            .unwrap();
        kick.close::<Infallible>(0.5, &mut vs, &a).unwrap();
        assert!((x[0] - xs[0]).abs() < 1e-15, "{} {}", x[0], xs[0]);
        assert!((v[0] - vs[0]).abs() < 1e-15);
        assert_eq!(block.kicked(), &v[..]);
        assert!((moved[0] - 0.25 * (v0 + 0.5 * a[0] + v0 + 0.25 * a[0])).abs() < 1e-15);
    }
}
