//! Implicit θ-method steps for linear(ised) stiff systems y' = A y + b,
//! with faer's sparse LU.

use faer::linalg::solvers::Solve;
use faer::sparse::{SparseColMat, Triplet};
use thiserror::Error;

/// What can go wrong in an implicit step.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum ImplicitError {
    /// A matrix entry outside the n × n system or not finite.
    #[error("matrix entry ({row}, {col}) = {value} is outside the {n}x{n} system or not finite")]
    BadEntry {
        /// Row.
        row: usize,
        /// Column.
        col: usize,
        /// Value.
        value: f64,
        /// System size.
        n: usize,
    },
    /// A vector of the wrong length.
    #[error("{what} has length {got}, the system {n}")]
    Length {
        /// Which vector.
        what: &'static str,
        /// Its length.
        got: usize,
        /// The system size.
        n: usize,
    },
    /// dt ≤ 0 or not finite.
    #[error("invalid dt = {0}: must be finite and > 0")]
    Dt(f64),
    /// The matrix I − θ Δt A could not be built or factorised (singular).
    #[error("factorising I - theta*dt*A failed: {0}")]
    Factorisation(String),
}

/// One-step θ-method for y' = A y + b with a constant sparse A:
/// (I − θΔt A) y^(n+1) = (I + (1−θ)Δt A) y^n + Δt b.
/// θ = 1 is backward Euler (first order, L-stable); θ = ½ is Crank–Nicolson
/// (second order, A-stable). Both are unconditionally stable, so the
/// diffusion limit Δx²/(2dλ) does not bind them. The factorisation is kept
/// and reused while Δt does not change.
pub struct ThetaMethod {
    n: usize,
    theta: f64,
    /// A in compressed rows, for the explicit part.
    row_ptr: Vec<usize>,
    cols: Vec<usize>,
    vals: Vec<f64>,
    b: Vec<f64>,
    rhs: Vec<f64>,
    lu: Option<(f64, faer::sparse::linalg::solvers::Lu<usize, f64>)>,
}

impl std::fmt::Debug for ThetaMethod {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("ThetaMethod")
            .field("n", &self.n)
            .field("theta", &self.theta)
            .field("nonzeros", &self.vals.len())
            .finish()
    }
}

impl ThetaMethod {
    /// Backward Euler for y' = A y + b, A given as (row, col, value)
    /// triplets (duplicates add).
    pub fn backward_euler(
        n: usize,
        a: &[(usize, usize, f64)],
        b: Vec<f64>,
    ) -> Result<Self, ImplicitError> {
        Self::new(n, a, b, 1.0)
    }

    /// Crank–Nicolson for y' = A y + b.
    ///
    /// ```
    /// use hydrokit_time::ThetaMethod;
    ///
    /// // A stiff pair y' = −1000 y, z' = −z + 1, at Δt = 0.01: ten times the
    /// // explicit stability limit 2/1000, and still stable.
    /// let a = [(0, 0, -1000.0), (1, 1, -1.0)];
    /// let mut cn = ThetaMethod::crank_nicolson(2, &a, vec![0.0, 1.0])?;
    /// let mut be = ThetaMethod::backward_euler(2, &a, vec![0.0, 1.0])?;
    /// let (mut y_cn, mut y_be) = ([1.0, 0.0], [1.0, 0.0]);
    /// for _ in 0..100 {
    ///     cn.step(&mut y_cn, 0.01)?;
    ///     be.step(&mut y_be, 0.01)?;
    /// }
    /// // Amplification factors per step: (1 − kΔt/2)/(1 + kΔt/2) and 1/(1 + kΔt).
    /// assert!((y_cn[0] - (-4.0f64 / 6.0).powi(100)).abs() < 1e-12);
    /// assert!((y_be[0] - (1.0f64 / 11.0).powi(100)).abs() < 1e-12);
    /// // z → 1 − e^(−t): Crank–Nicolson to second order, backward Euler to first.
    /// let z = 1.0 - (-1.0f64).exp();
    /// assert!((y_cn[1] - z).abs() < 1e-5 && (y_be[1] - z).abs() < 3e-3);
    /// # Ok::<(), hydrokit_time::ImplicitError>(())
    /// ```
    pub fn crank_nicolson(
        n: usize,
        a: &[(usize, usize, f64)],
        b: Vec<f64>,
    ) -> Result<Self, ImplicitError> {
        Self::new(n, a, b, 0.5)
    }

    fn new(
        n: usize,
        a: &[(usize, usize, f64)],
        b: Vec<f64>,
        theta: f64,
    ) -> Result<Self, ImplicitError> {
        if b.len() != n {
            return Err(ImplicitError::Length {
                what: "b",
                got: b.len(),
                n,
            });
        }
        for &(row, col, value) in a {
            if row >= n || col >= n || !value.is_finite() {
                return Err(ImplicitError::BadEntry { row, col, value, n });
            }
        }
        let mut sorted = a.to_vec();
        sorted.sort_by_key(|&(r, c, _)| (r, c));
        let mut row_ptr = vec![0usize; n + 1];
        let mut cols = Vec::with_capacity(sorted.len());
        let mut vals = Vec::with_capacity(sorted.len());
        for &(r, c, v) in &sorted {
            row_ptr[r + 1] += 1;
            cols.push(c);
            vals.push(v);
        }
        for r in 0..n {
            row_ptr[r + 1] += row_ptr[r];
        }
        Ok(Self {
            n,
            theta,
            row_ptr,
            cols,
            vals,
            b,
            rhs: vec![0.0; n],
            lu: None,
        })
    }

    /// The method's order: 1 (backward Euler) or 2 (Crank–Nicolson).
    pub fn order(&self) -> u32 {
        if self.theta == 1.0 {
            1
        } else {
            2
        }
    }

    /// Advances `y` by `dt`. On error `y` is unchanged.
    pub fn step(&mut self, y: &mut [f64], dt: f64) -> Result<(), ImplicitError> {
        if !(dt.is_finite() && dt > 0.0) {
            return Err(ImplicitError::Dt(dt));
        }
        if y.len() != self.n {
            return Err(ImplicitError::Length {
                what: "y",
                got: y.len(),
                n: self.n,
            });
        }
        if self.lu.as_ref().is_none_or(|(f, _)| *f != dt) {
            let mut entries: Vec<Triplet<usize, usize, f64>> =
                (0..self.n).map(|i| Triplet::new(i, i, 1.0)).collect();
            for r in 0..self.n {
                for k in self.row_ptr[r]..self.row_ptr[r + 1] {
                    entries.push(Triplet::new(
                        r,
                        self.cols[k],
                        -self.theta * dt * self.vals[k],
                    ));
                }
            }
            let m = SparseColMat::<usize, f64>::try_new_from_triplets(self.n, self.n, &entries)
                .map_err(|e| ImplicitError::Factorisation(format!("{e:?}")))?;
            let lu = m
                .sp_lu()
                .map_err(|e| ImplicitError::Factorisation(format!("{e:?}")))?;
            self.lu = Some((dt, lu));
        }
        // rhs = y + (1 − θ) Δt A y + Δt b.
        let explicit = (1.0 - self.theta) * dt;
        for r in 0..self.n {
            let mut ay = 0.0;
            for k in self.row_ptr[r]..self.row_ptr[r + 1] {
                ay += self.vals[k] * y[self.cols[k]];
            }
            self.rhs[r] = y[r] + explicit * ay + dt * self.b[r];
        }
        let (_, lu) = self.lu.as_ref().expect("factorised above");
        lu.solve_in_place(faer::ColMut::from_slice_mut(&mut self.rhs));
        if let Some(index) = self.rhs.iter().position(|v| !v.is_finite()) {
            return Err(ImplicitError::Factorisation(format!(
                "solution component {index} is {}",
                self.rhs[index]
            )));
        }
        y.copy_from_slice(&self.rhs);
        Ok(())
    }
}
