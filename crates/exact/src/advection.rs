//! Exact solutions of linear advection q_t + v q_x = 0 on a periodic
//! interval [lo, lo + L): q(x, t) = q0(x − v t) with periodic wrap, and
//! exact cell averages (1/(b−a)) ∫_a^b q(x, t) dx in closed form (the
//! Gaussian through erf), as finite-volume convergence tests compare.
//!
//! Each profile is the periodic extension of its restriction to one period
//! (a Gaussian is cut at the period edges; choose σ ≪ L). [`Product`] builds
//! q(x) = Π_i q_i(x_i) in 2-D/3-D: its cell averages over boxes are products
//! of 1-D averages, and it translates exactly under any constant velocity
//! (a diagonal advection test uses the same velocity on every axis).

use crate::error::{self, ExactError};
use std::f64::consts::PI;

/// An initial profile on one period.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Shape {
    /// background + amplitude · exp(−(x − centre)²/(2 σ²)).
    Gaussian {
        /// Centre.
        centre: f64,
        /// Standard deviation σ > 0.
        sigma: f64,
    },
    /// background + amplitude on |x − centre| ≤ width/2.
    TopHat {
        /// Centre.
        centre: f64,
        /// Full width > 0.
        width: f64,
    },
    /// background + amplitude · sin(2π k (x − lo)/L + phase).
    Sine {
        /// Whole number of wavelengths per period, k ≥ 1.
        modes: u32,
        /// Phase in radians.
        phase: f64,
    },
}

/// A 1-D profile advected at constant speed on a periodic interval.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Advected {
    shape: Shape,
    background: f64,
    amplitude: f64,
    lo: f64,
    length: f64,
    velocity: f64,
}

/// erf(x) for |x| < 3 by the everywhere-positive series
/// erf x = (2/√π) e^(−x²) Σ 2ⁿ x^(2n+1)/(1·3···(2n+1)) (Abramowitz & Stegun
/// 7.1.6), relative error a few ulp.
fn erf_series(x: f64) -> f64 {
    let x2 = x * x;
    let mut term = x;
    let mut sum = x;
    let mut n = 0.0;
    while term.abs() > 1e-17 * sum.abs() {
        n += 1.0;
        term *= 2.0 * x2 / (2.0 * n + 1.0);
        sum += term;
    }
    2.0 / PI.sqrt() * (-x2).exp() * sum
}

/// erfc(x) for x ≥ 3 by the continued fraction (A&S 7.1.14)
/// erfc x = e^(−x²)/√π · 1/(x + (1/2)/(x + 1/(x + (3/2)/(x + ...)))),
/// evaluated bottom-up with 60 terms (converged to round-off for x ≥ 3).
fn erfc_cf(x: f64) -> f64 {
    let mut f = x;
    for k in (1..=60).rev() {
        f = x + 0.5 * k as f64 / f;
    }
    (-x * x).exp() / (PI.sqrt() * f)
}

/// The error function, relative error ≲ 1e-15 (series below 3, continued
/// fraction for erfc above).
pub fn erf(x: f64) -> f64 {
    if x.abs() < 3.0 {
        erf_series(x)
    } else if x > 0.0 {
        1.0 - erfc_cf(x)
    } else {
        erfc_cf(-x) - 1.0
    }
}

/// The complementary error function 1 − erf(x): relative error ~1e-15 for
/// x ≥ 3 (continued fraction), absolute error ~1e-16 below (so relative
/// ≲ 1e-11 just under 3).
pub fn erfc(x: f64) -> f64 {
    if x >= 3.0 {
        erfc_cf(x)
    } else {
        1.0 - erf(x)
    }
}

/// erf(b) − erf(a) without cancellation when both lie in the same tail.
fn erf_diff(a: f64, b: f64) -> f64 {
    if a > 0.5 && b > 0.5 {
        erfc(a) - erfc(b)
    } else if a < -0.5 && b < -0.5 {
        erfc(-b) - erfc(-a)
    } else {
        erf(b) - erf(a)
    }
}

impl Advected {
    /// `shape` with `background` and `amplitude`, on the period
    /// [lo, lo + length), moving at `velocity`.
    ///
    /// ```
    /// use hydrokit_exact::advection::{Advected, Shape};
    ///
    /// // A top hat on [0.2, 0.4] of the unit period, moving at v = 1.
    /// let hat = Advected::new(Shape::TopHat { centre: 0.3, width: 0.2 }, 0.0, 1.0, 0.0, 1.0, 1.0)?;
    /// assert_eq!(hat.value(0.85, 0.5), 1.0); // moved to [0.7, 0.9]
    /// assert_eq!(hat.value(0.3, 3.0), 1.0); // back after three periods
    /// // Exact cell averages: the cell [0.85, 0.95] is half covered at t = 0.5.
    /// assert!((hat.cell_average(0.85, 0.95, 0.5)? - 0.5).abs() < 1e-12);
    /// // A sine's average over one whole period is its background.
    /// let wave = Advected::new(Shape::Sine { modes: 2, phase: 0.0 }, 1.0, 0.5, 0.0, 1.0, -0.3)?;
    /// assert!((wave.cell_average(0.1, 1.1, 0.7)? - 1.0).abs() < 1e-12);
    /// # Ok::<(), hydrokit_exact::ExactError>(())
    /// ```
    pub fn new(
        shape: Shape,
        background: f64,
        amplitude: f64,
        lo: f64,
        length: f64,
        velocity: f64,
    ) -> Result<Self, ExactError> {
        error::finite("background", background)?;
        error::finite("amplitude", amplitude)?;
        error::finite("lo", lo)?;
        error::positive("length", length)?;
        error::finite("velocity", velocity)?;
        match shape {
            Shape::Gaussian { centre, sigma } => {
                error::finite("centre", centre)?;
                error::positive("sigma", sigma)?;
            }
            Shape::TopHat { centre, width } => {
                error::finite("centre", centre)?;
                error::positive("width", width)?;
            }
            Shape::Sine { modes, phase } => {
                if modes == 0 {
                    return Err(ExactError::InvalidParameter {
                        field: "modes",
                        value: 0.0,
                        requirement: ">= 1",
                    });
                }
                error::finite("phase", phase)?;
            }
        }
        Ok(Self {
            shape,
            background,
            amplitude,
            lo,
            length,
            velocity,
        })
    }

    /// Maps y into [lo, lo + L) and returns (wrapped, number of periods).
    fn wrap(&self, y: f64) -> (f64, f64) {
        let k = ((y - self.lo) / self.length).floor();
        let w = y - k * self.length;
        // Round-off can land exactly on lo + L.
        if w >= self.lo + self.length {
            (self.lo, k + 1.0)
        } else if w < self.lo {
            (self.lo, k)
        } else {
            (w, k)
        }
    }

    /// q0 on one period, y ∈ [lo, lo + L).
    fn q0(&self, y: f64) -> f64 {
        let shape = match self.shape {
            Shape::Gaussian { centre, sigma } => {
                (-(y - centre).powi(2) / (2.0 * sigma * sigma)).exp()
            }
            Shape::TopHat { centre, width } => {
                if (y - centre).abs() <= 0.5 * width {
                    1.0
                } else {
                    0.0
                }
            }
            Shape::Sine { modes, phase } => {
                (2.0 * PI * modes as f64 * (y - self.lo) / self.length + phase).sin()
            }
        };
        self.background + self.amplitude * shape
    }

    /// ∫_{y1}^{y2} q0 for lo ≤ y1 ≤ y2 ≤ lo + L, in closed form.
    fn integral_in_period(&self, y1: f64, y2: f64) -> f64 {
        let shape = match self.shape {
            Shape::Gaussian { centre, sigma } => {
                let s = sigma * std::f64::consts::SQRT_2;
                0.5 * PI.sqrt() * s * erf_diff((y1 - centre) / s, (y2 - centre) / s)
            }
            Shape::TopHat { centre, width } => {
                let (a, b) = (centre - 0.5 * width, centre + 0.5 * width);
                (y2.min(b) - y1.max(a)).max(0.0)
            }
            Shape::Sine { modes, phase } => {
                let k = 2.0 * PI * modes as f64 / self.length;
                let arg = |y: f64| k * (y - self.lo) + phase;
                (arg(y1).cos() - arg(y2).cos()) / k
            }
        };
        self.background * (y2 - y1) + self.amplitude * shape
    }

    /// ∫_A^B of the periodic extension, A ≤ B.
    fn periodic_integral(&self, a: f64, b: f64) -> f64 {
        let (ya, ka) = self.wrap(a);
        let (yb, kb) = self.wrap(b);
        let top = self.lo + self.length;
        if ka == kb {
            self.integral_in_period(ya, yb)
        } else {
            self.integral_in_period(ya, top)
                + (kb - ka - 1.0) * self.integral_in_period(self.lo, top)
                + self.integral_in_period(self.lo, yb)
        }
    }

    /// q(x, t) = q0(x − v t), wrapped periodically.
    pub fn value(&self, x: f64, t: f64) -> f64 {
        self.q0(self.wrap(x - self.velocity * t).0)
    }

    /// Exact average of q(·, t) over the cell [a, b], a < b (closed form;
    /// the Gaussian's to the accuracy of [`erf`], ~1e-15 of amplitude·σ/(b−a)).
    pub fn cell_average(&self, a: f64, b: f64, t: f64) -> Result<f64, ExactError> {
        error::finite("a", a)?;
        error::finite("b", b)?;
        error::finite("t", t)?;
        if b <= a {
            return Err(ExactError::InvalidParameter {
                field: "b",
                value: b,
                requirement: "> a (cell bounds)",
            });
        }
        let shift = self.velocity * t;
        Ok(self.periodic_integral(a - shift, b - shift) / (b - a))
    }
}

/// Tensor-product profile q(x) = Π_i q_i(x_i) in D dimensions, each factor
/// advected along its own axis.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Product<const D: usize> {
    /// One 1-D factor per axis.
    pub factors: [Advected; D],
}

impl<const D: usize> Product<D> {
    /// q(x, t) = Π_i q_i(x_i, t).
    pub fn value(&self, x: [f64; D], t: f64) -> f64 {
        self.factors
            .iter()
            .zip(x)
            .map(|(f, xi)| f.value(xi, t))
            .product()
    }

    /// Exact average over the box [lo, hi] (product of 1-D averages).
    pub fn cell_average(&self, lo: [f64; D], hi: [f64; D], t: f64) -> Result<f64, ExactError> {
        let mut avg = 1.0;
        for i in 0..D {
            avg *= self.factors[i].cell_average(lo[i], hi[i], t)?;
        }
        Ok(avg)
    }
}
