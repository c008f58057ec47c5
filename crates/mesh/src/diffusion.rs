//! Heat diffusion u_t = λ ∇²u by the method of lines (seed, "Eulerian
//! hydrodynamics methods"): each cell obeys the ODE
//! du_i/dt = λ Σ_d (u_(i+1) + u_(i−1) − 2u_i)/Δx_d², stepped explicitly
//! (forward Euler or a Runge–Kutta method of hydrokit-time) or implicitly
//! (backward Euler, Crank–Nicolson: hydrokit-time's θ-method with faer's
//! sparse LU). The seed writes the equation as u_t + λ u_xx = 0; here λ ≥ 0
//! is the diffusivity, so its λ is our −λ.

use hydrokit_time::{System, ThetaMethod, TimeError};

use crate::advection::{MolIntegrator, Steppers, DEFAULT_GROWTH_LIMIT};
use crate::mesh::{fill_ghosts, Boundary, Field, Mesh};
use crate::stencil::{apply, Geom};
use crate::MeshError;

/// How the diffusion ODEs are stepped.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum DiffusionMethod {
    /// An explicit integrator, limited to Δt ≤ 1/(2λ Σ_d Δx_d⁻²)
    /// (Δx²/(2dλ) on a cubic mesh).
    Explicit(MolIntegrator),
    /// Backward Euler: first order, L-stable, any Δt.
    BackwardEuler,
    /// Crank–Nicolson: second order, A-stable, any Δt (oscillatory
    /// damping of the shortest modes at Δt far above the explicit limit).
    CrankNicolson,
}

/// A heat-diffusion solver on one mesh.
pub struct Diffusion<const D: usize> {
    mesh: Mesh<D>,
    lambda: f64,
    method: DiffusionMethod,
    boundaries: [Boundary; D],
    allow_unstable: bool,
    steps: u64,
    reference: Option<f64>,
    theta: Option<ThetaMethod>,
    interior: Vec<f64>,
    scratch: Vec<f64>,
    prev: Vec<f64>,
    steppers: Steppers,
}

impl<const D: usize> std::fmt::Debug for Diffusion<D> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Diffusion")
            .field("mesh", &self.mesh)
            .field("lambda", &self.lambda)
            .field("method", &self.method)
            .field("boundaries", &self.boundaries)
            .field("steps", &self.steps)
            .finish()
    }
}

impl<const D: usize> Diffusion<D> {
    /// A solver for diffusivity λ > 0 (finite). Outflow and reflecting
    /// boundaries are both zero-flux for a scalar (the ghost equals the
    /// edge cell), periodic wraps.
    ///
    /// ```
    /// use hydrokit_mesh::{Boundary, Diffusion, DiffusionMethod, Field, Mesh};
    /// use std::f64::consts::PI;
    ///
    /// // A sine mode decays as e^(−λk²t), k = 2π.
    /// let (lambda, t_end) = (0.1, 0.05);
    /// let mesh = Mesh::<1>::unit(100)?;
    /// let mut u = Field::from_fn(mesh, 1, |[x]| (2.0 * PI * x).sin())?;
    /// let u0 = u.get([24]);
    /// let mut heat = Diffusion::new(mesh, lambda, DiffusionMethod::CrankNicolson, [Boundary::Periodic])?;
    /// // Crank–Nicolson is stable far above the explicit limit Δx²/(2λ).
    /// let dt = 10.0 * heat.explicit_limit();
    /// let steps = (t_end / dt).ceil() as usize;
    /// for _ in 0..steps {
    ///     heat.step(&mut u, t_end / steps as f64)?;
    /// }
    /// let exact = (-lambda * 4.0 * PI * PI * t_end).exp();
    /// assert!((u.get([24]) / u0 - exact).abs() < 1e-3);
    /// # Ok::<(), hydrokit_mesh::MeshError>(())
    /// ```
    pub fn new(
        mesh: Mesh<D>,
        lambda: f64,
        method: DiffusionMethod,
        boundaries: [Boundary; D],
    ) -> Result<Self, MeshError> {
        if !(lambda.is_finite() && lambda > 0.0) {
            return Err(MeshError::Parameter {
                name: "lambda",
                value: lambda,
                reason: "must be finite and > 0",
            });
        }
        Ok(Self {
            mesh,
            lambda,
            method,
            boundaries,
            allow_unstable: false,
            steps: 0,
            reference: None,
            theta: None,
            interior: Vec::new(),
            scratch: Vec::new(),
            prev: Vec::new(),
            steppers: Steppers::default(),
        })
    }

    /// Allows explicit steps above the stability limit (stress tests).
    pub fn allow_unstable(mut self, allow: bool) -> Self {
        self.allow_unstable = allow;
        self
    }

    /// Steps taken.
    pub fn steps(&self) -> u64 {
        self.steps
    }
    /// The step counter and the growth check's reference (checkpoints).
    pub fn progress(&self) -> crate::SolverProgress {
        crate::SolverProgress {
            steps: self.steps,
            reference: self.reference,
            fallback_cells: 0,
        }
    }
    /// Restores [`Diffusion::progress`] (a restart); a reference must be
    /// finite and > 0.
    pub fn set_progress(&mut self, progress: crate::SolverProgress) -> Result<(), MeshError> {
        crate::advection::check_reference(progress.reference)?;
        self.steps = progress.steps;
        self.reference = progress.reference;
        Ok(())
    }

    /// The forward-Euler stability limit 1/(2λ Σ_d Δx_d⁻²) — for a cubic
    /// mesh hydrokit-time's `criteria::diffusion_limit`, Δx²/(2dλ). SSP-RK2
    /// shares it; SSP-RK3 and RK4 reach slightly further along the negative
    /// real axis (2.51 and 2.79 against 2) but are held to it too.
    pub fn explicit_limit(&self) -> f64 {
        let dx = self.mesh.dx();
        let s: f64 = dx.iter().map(|h| 1.0 / (h * h)).sum();
        1.0 / (2.0 * self.lambda * s)
    }

    /// Advances `field` by `dt`. On error the field keeps its state.
    pub fn step(&mut self, field: &mut Field<D>, dt: f64) -> Result<(), MeshError> {
        if !(dt.is_finite() && dt > 0.0) {
            return Err(MeshError::Parameter {
                name: "dt",
                value: dt,
                reason: "must be finite and > 0",
            });
        }
        if field.mesh() != &self.mesh {
            return Err(MeshError::MeshMismatch {
                got: format!("{:?}", field.mesh().n()),
                expected: format!("{:?}", self.mesh.n()),
            });
        }
        match self.method {
            DiffusionMethod::Explicit(integrator) => self.explicit(field, integrator, dt)?,
            DiffusionMethod::BackwardEuler | DiffusionMethod::CrankNicolson => {
                self.implicit(field, dt)?
            }
        }
        self.steps += 1;
        Ok(())
    }

    fn explicit(
        &mut self,
        field: &mut Field<D>,
        integrator: MolIntegrator,
        dt: f64,
    ) -> Result<(), MeshError> {
        let limit = self.explicit_limit();
        if !self.allow_unstable && dt > limit * (1.0 + 1e-12) {
            return Err(MeshError::UnstableCfl {
                scheme: "explicit diffusion",
                cfl: dt / limit,
                limit: 1.0,
            });
        }
        let reference = *self
            .reference
            .get_or_insert_with(|| field.max_abs().max(f64::MIN_POSITIVE));
        let bound = DEFAULT_GROWTH_LIMIT * reference;
        // Finite ghosts for the integrator's whole-state check.
        field.fill_ghosts(&self.boundaries);
        self.prev.clear();
        self.prev.extend_from_slice(field.data());
        self.scratch.resize(field.data().len(), 0.0);
        let mut rate = DiffusionRate {
            geom: Geom::of(field),
            lambda: self.lambda,
            dx: self.mesh.dx(),
            boundaries: self.boundaries,
            scratch: &mut self.scratch,
        };
        let y = field.data_mut();
        let result = self.steppers.step(integrator, &mut rate, y, dt);
        let bad = match result {
            Ok(()) => {
                let over = field
                    .interior()
                    .iter()
                    .position(|v| !v.is_finite() || v.abs() > bound)
                    .map(|k| (self.mesh.unflatten(k), field.interior()[k]));
                if over.is_some() {
                    field.data_mut().copy_from_slice(&self.prev);
                }
                over
            }
            Err(TimeError::NonFinite { index, value, .. }) => {
                Some((field.nearest_cell(index), value))
            }
            Err(e) => return Err(MeshError::Time(e.to_string())),
        };
        if let Some((cell, value)) = bad {
            return Err(MeshError::Unstable {
                step: self.steps,
                cell: cell.to_vec(),
                quantity: "u",
                value,
                limit: bound,
            });
        }
        Ok(())
    }

    fn implicit(&mut self, field: &mut Field<D>, dt: f64) -> Result<(), MeshError> {
        if self.theta.is_none() {
            let a = self.laplacian();
            let n = self.mesh.cells();
            let theta = match self.method {
                DiffusionMethod::BackwardEuler => ThetaMethod::backward_euler(n, &a, vec![0.0; n])?,
                _ => ThetaMethod::crank_nicolson(n, &a, vec![0.0; n])?,
            };
            self.theta = Some(theta);
        }
        self.interior = field.interior();
        let theta = self.theta.as_mut().expect("built above");
        theta.step(&mut self.interior, dt)?;
        if let Some(k) = self.interior.iter().position(|v| !v.is_finite()) {
            return Err(MeshError::Unstable {
                step: self.steps,
                cell: self.mesh.unflatten(k).to_vec(),
                quantity: "u",
                value: self.interior[k],
                limit: f64::INFINITY,
            });
        }
        field.set_interior(&self.interior)
    }

    /// λ∇² on the interior cells as (row, col, value) triplets, with the
    /// boundaries: periodic wraps, outflow and reflecting are zero flux.
    fn laplacian(&self) -> Vec<(usize, usize, f64)> {
        let n = self.mesh.n();
        let dx = self.mesh.dx();
        let cells = self.mesh.cells();
        let mut stride = [1usize; D];
        for d in 1..D {
            stride[d] = stride[d - 1] * n[d - 1];
        }
        let mut a = Vec::with_capacity(cells * (2 * D + 1));
        for i in 0..cells {
            let idx = self.mesh.unflatten(i);
            for d in 0..D {
                let k = self.lambda / (dx[d] * dx[d]);
                a.push((i, i, -2.0 * k));
                for up in [false, true] {
                    let inside = if up { idx[d] + 1 < n[d] } else { idx[d] > 0 };
                    let j = if inside {
                        if up {
                            i + stride[d]
                        } else {
                            i - stride[d]
                        }
                    } else if self.boundaries[d] == Boundary::Periodic {
                        if up {
                            i + stride[d] - n[d] * stride[d]
                        } else {
                            i + (n[d] - 1) * stride[d]
                        }
                    } else {
                        // Zero-gradient ghost: the edge cell itself.
                        i
                    };
                    a.push((i, j, k));
                }
            }
        }
        a
    }
}

/// The semi-discrete rate λ Σ_d (u_(i+1) − 2u_i + u_(i−1))/Δx_d², written
/// as a flux difference with F = −λ (u_(i+1) − u_i)/Δx_d so that Σ u is
/// conserved to round-off.
struct DiffusionRate<'a, const D: usize> {
    geom: Geom<D>,
    lambda: f64,
    dx: [f64; D],
    boundaries: [Boundary; D],
    scratch: &'a mut Vec<f64>,
}

impl<const D: usize> System for DiffusionRate<'_, D> {
    type Error = std::convert::Infallible;
    fn rate(&mut self, _t: f64, y: &[f64], dydt: &mut [f64]) -> Result<(), Self::Error> {
        self.scratch.copy_from_slice(y);
        let g = &self.geom;
        fill_ghosts(
            self.scratch,
            1,
            &g.n,
            &g.dims,
            &g.strides,
            g.g,
            &self.boundaries,
            false,
            &[[false; 2]; D],
        );
        let coef: [f64; D] = std::array::from_fn(|d| 1.0 / self.dx[d]);
        let k: [f64; D] = std::array::from_fn(|d| self.lambda / self.dx[d]);
        let s = g.strides;
        let face = move |u: &[f64], c: usize, d: usize| -k[d] * (u[c + s[d]] - u[c]);
        apply(
            g,
            self.scratch,
            dydt,
            0.0,
            coef,
            face,
            |_: &[f64], _: usize| 0.0,
            f64::INFINITY,
        );
        Ok(())
    }
}
