//! The Gresho–Chan vortex (Gresho & Chan 1990, Int. J. Numer. Meth. Fluids
//! 11, 621; in the set-up of Liska & Wendroff 2003, SIAM J. Sci. Comput.
//! 25, 995, and Springel 2010, MNRAS 401, 791): a steady
//! triangular vortex whose centrifugal force is balanced by the pressure
//! gradient, dP/dr = ρ v_φ²/r.

use crate::error::{self, ExactError};

/// Density, velocity and pressure at one point of the 2-D plane.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct VortexState {
    /// Density.
    pub rho: f64,
    /// Velocity x-component.
    pub vx: f64,
    /// Velocity y-component.
    pub vy: f64,
    /// Pressure.
    pub p: f64,
}

/// The Gresho–Chan vortex with configurable centre, density and
/// background pressure. [`Default`] is the standard set-up: centre (0.5,
/// 0.5), ρ = 1, P = 3 + 4 ln 2 for r ≥ 0.4 (P = 5 at the centre).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GreshoChan {
    centre: [f64; 2],
    rho: f64,
    p_background: f64,
}

/// Standard background pressure 3 + 4 ln 2.
fn standard_background() -> f64 {
    3.0 + 4.0 * std::f64::consts::LN_2
}

/// The standard pressure profile for ρ = 1 (Liska & Wendroff 2003):
/// 5 + 12.5 r², 9 + 12.5 r² − 20 r + 4 ln(5r), 3 + 4 ln 2.
fn standard_pressure(r: f64) -> f64 {
    if r < 0.2 {
        5.0 + 12.5 * r * r
    } else if r < 0.4 {
        9.0 + 12.5 * r * r - 20.0 * r + 4.0 * (5.0 * r).ln()
    } else {
        standard_background()
    }
}

impl Default for GreshoChan {
    fn default() -> Self {
        Self {
            centre: [0.5, 0.5],
            rho: 1.0,
            p_background: standard_background(),
        }
    }
}

impl GreshoChan {
    /// A vortex centred at `centre` with uniform density `rho` > 0 and
    /// pressure `p_background` for r ≥ 0.4. The pressure inside is
    /// p_background + ρ (P_std(r) − 3 − 4 ln 2), which keeps
    /// dP/dr = ρ v_φ²/r; it must stay positive, i.e.
    /// p_background > ρ (4 ln 2 − 2) (the minimum, at the centre).
    ///
    /// ```
    /// use hydrokit_exact::gresho::GreshoChan;
    ///
    /// let g = GreshoChan::default();
    /// assert_eq!(g.v_phi(0.2), 1.0); // the peak of the triangular profile
    /// assert!((g.pressure(0.0) - 5.0).abs() < 1e-12);
    /// // Centrifugal balance dP/dr = ρ v_φ²/r, by central difference.
    /// for r in [0.1, 0.3] {
    ///     let dp = (g.pressure(r + 1e-6) - g.pressure(r - 1e-6)) / 2e-6;
    ///     assert!((dp - g.v_phi(r).powi(2) / r).abs() < 1e-6);
    /// }
    /// # Ok::<(), hydrokit_exact::ExactError>(())
    /// ```
    pub fn new(centre: [f64; 2], rho: f64, p_background: f64) -> Result<Self, ExactError> {
        error::finite("centre x", centre[0])?;
        error::finite("centre y", centre[1])?;
        let rho = error::positive("rho", rho)?;
        let p_background = error::finite("p_background", p_background)?;
        if p_background - rho * (standard_background() - 5.0) <= 0.0 {
            return Err(ExactError::InvalidParameter {
                field: "p_background",
                value: p_background,
                requirement: "> rho (4 ln 2 - 2) so that the central pressure is positive",
            });
        }
        Ok(Self {
            centre,
            rho,
            p_background,
        })
    }

    /// Azimuthal velocity v_φ(r): 5r (r < 0.2), 2 − 5r (0.2 ≤ r < 0.4),
    /// 0 beyond (Gresho & Chan 1990).
    pub fn v_phi(&self, r: f64) -> f64 {
        if r < 0.2 {
            5.0 * r
        } else if r < 0.4 {
            2.0 - 5.0 * r
        } else {
            0.0
        }
    }

    /// Pressure P(r) in hydrostatic (centrifugal) balance dP/dr = ρ v_φ²/r.
    pub fn pressure(&self, r: f64) -> f64 {
        self.p_background + self.rho * (standard_pressure(r) - standard_background())
    }

    /// The state at the point (x, y) (the vortex is steady: no time).
    pub fn state(&self, x: f64, y: f64) -> VortexState {
        let (dx, dy) = (x - self.centre[0], y - self.centre[1]);
        let r = dx.hypot(dy);
        let v = self.v_phi(r);
        let (vx, vy) = if r > 0.0 {
            (-v * dy / r, v * dx / r)
        } else {
            (0.0, 0.0)
        };
        VortexState {
            rho: self.rho,
            vx,
            vy,
            p: self.pressure(r),
        }
    }
}
