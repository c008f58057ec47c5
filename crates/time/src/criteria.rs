//! Timestep criteria. Each validates its inputs: a Courant number ≤ 0, a
//! negative or NaN length or speed is an error naming the argument; a zero
//! speed, acceleration or diffusivity imposes no limit and returns
//! `f64::INFINITY` (documented, never a silent 0).
//!
//! ```
//! use hydrokit_time::criteria;
//!
//! // The step of a run is the smallest limit over its elements and criteria.
//! let h = [0.01, 0.02, 0.005];
//! let v_sig = [1.0, 3.0, 0.5];
//! let a = [10.0, 0.0, 400.0];
//! let mut dt = f64::INFINITY;
//! for i in 0..3 {
//!     dt = dt
//!         .min(criteria::sph_courant(0.3, h[i], v_sig[i])?)
//!         .min(criteria::acceleration(0.25, h[i], a[i])?); // a = 0: no limit
//! }
//! assert!((dt - 0.25 * (0.005f64 / 400.0).sqrt()).abs() < 1e-15);
//! // Explicit diffusion in 2-D: Δx²/(4λ).
//! assert!((criteria::diffusion_limit(0.1, 2, 0.5)? - 0.005).abs() < 1e-15);
//! // A bad argument is named in the error.
//! assert_eq!(criteria::mesh_cfl(0.8, -0.1, 1.0).unwrap_err().name, "dx");
//! # Ok::<(), hydrokit_time::criteria::CriterionError>(())
//! ```

use thiserror::Error;

/// An argument of a timestep criterion outside its domain.
#[derive(Debug, Clone, PartialEq, Error)]
#[error("timestep criterion: invalid {name} = {value}: {reason}")]
pub struct CriterionError {
    /// The argument.
    pub name: &'static str,
    /// Its value.
    pub value: f64,
    /// What it must be.
    pub reason: &'static str,
}

fn positive(name: &'static str, value: f64) -> Result<f64, CriterionError> {
    if value.is_finite() && value > 0.0 {
        Ok(value)
    } else {
        Err(CriterionError {
            name,
            value,
            reason: "must be finite and > 0",
        })
    }
}

fn non_negative(name: &'static str, value: f64) -> Result<f64, CriterionError> {
    if value.is_finite() && value >= 0.0 {
        Ok(value)
    } else {
        Err(CriterionError {
            name,
            value,
            reason: "must be finite and >= 0",
        })
    }
}

/// SPH Courant condition dt_i = C h_i / v_sig,i (v_sig from the force
/// pass, ≥ c_i); infinite for v_sig = 0.
pub fn sph_courant(courant: f64, h: f64, v_sig: f64) -> Result<f64, CriterionError> {
    let c = positive("courant", courant)?;
    let h = positive("h", h)?;
    let v = non_negative("v_sig", v_sig)?;
    Ok(if v > 0.0 { c * h / v } else { f64::INFINITY })
}

/// Monaghan's (1992) viscous form dt = C h / (c + 1.2 (α c + β max_j |μ_ij|));
/// infinite when the denominator is 0.
pub fn monaghan_viscous(
    courant: f64,
    h: f64,
    sound_speed: f64,
    alpha: f64,
    beta: f64,
    mu_max: f64,
) -> Result<f64, CriterionError> {
    let cfl = positive("courant", courant)?;
    let h = positive("h", h)?;
    let c = non_negative("sound_speed", sound_speed)?;
    let alpha = non_negative("alpha", alpha)?;
    let beta = non_negative("beta", beta)?;
    let mu = non_negative("mu_max", mu_max.abs())?;
    let denom = c + 1.2 * (alpha * c + beta * mu);
    Ok(if denom > 0.0 {
        cfl * h / denom
    } else {
        f64::INFINITY
    })
}

/// Acceleration criterion dt = C_a sqrt(h/|a|); infinite for a = 0.
pub fn acceleration(c_a: f64, h: f64, a_norm: f64) -> Result<f64, CriterionError> {
    let c = positive("c_a", c_a)?;
    let h = positive("h", h)?;
    let a = non_negative("|a|", a_norm)?;
    Ok(if a > 0.0 {
        c * (h / a).sqrt()
    } else {
        f64::INFINITY
    })
}

/// Mesh CFL condition dt = C Δx / max(|v| + c); infinite for a fluid at rest
/// with c = 0.
pub fn mesh_cfl(courant: f64, dx: f64, max_speed: f64) -> Result<f64, CriterionError> {
    let c = positive("courant", courant)?;
    let dx = positive("dx", dx)?;
    let s = non_negative("max_speed", max_speed)?;
    Ok(if s > 0.0 { c * dx / s } else { f64::INFINITY })
}

/// Explicit diffusion limit dt = Δx² / (2 d λ) for u_t = λ ∇²u in d
/// dimensions (the FTCS stability bound); infinite for λ = 0.
pub fn diffusion_limit(dx: f64, dim: usize, lambda: f64) -> Result<f64, CriterionError> {
    let dx = positive("dx", dx)?;
    if !(1..=3).contains(&dim) {
        return Err(CriterionError {
            name: "dim",
            value: dim as f64,
            reason: "must be 1, 2 or 3",
        });
    }
    let l = non_negative("lambda", lambda)?;
    Ok(if l > 0.0 {
        dx * dx / (2.0 * dim as f64 * l)
    } else {
        f64::INFINITY
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn values() {
        assert_eq!(sph_courant(0.3, 0.1, 2.0), Ok(0.015));
        assert_eq!(sph_courant(0.3, 0.1, 0.0), Ok(f64::INFINITY));
        let dt = monaghan_viscous(0.3, 0.1, 1.0, 1.0, 2.0, 0.5).unwrap();
        assert!((dt - 0.03 / (1.0 + 1.2 * 2.0)).abs() < 1e-15);
        assert!((acceleration(0.25, 0.04, 1.0).unwrap() - 0.05).abs() < 1e-15);
        assert_eq!(mesh_cfl(0.5, 0.01, 2.0), Ok(0.0025));
        assert!((diffusion_limit(0.1, 1, 1.0).unwrap() - 0.005).abs() < 1e-15);
        assert!((diffusion_limit(0.1, 3, 1.0).unwrap() - 0.01 / 6.0).abs() < 1e-15);
        assert_eq!(diffusion_limit(0.1, 2, 0.0), Ok(f64::INFINITY));
    }

    #[test]
    fn bad_inputs_name_the_argument() {
        for (r, name) in [
            (sph_courant(0.0, 0.1, 1.0), "courant"),
            (sph_courant(-0.3, 0.1, 1.0), "courant"),
            (sph_courant(0.3, f64::NAN, 1.0), "h"),
            (sph_courant(0.3, 0.1, -1.0), "v_sig"),
            (
                monaghan_viscous(0.3, 0.1, -1.0, 1.0, 2.0, 0.0),
                "sound_speed",
            ),
            (acceleration(0.3, 0.1, f64::INFINITY), "|a|"),
            (mesh_cfl(0.3, 0.0, 1.0), "dx"),
            (diffusion_limit(0.1, 4, 1.0), "dim"),
            (diffusion_limit(0.1, 1, -1.0), "lambda"),
        ] {
            let e = r.unwrap_err();
            assert_eq!(e.name, name);
            assert!(e.to_string().contains(name));
        }
    }
}
