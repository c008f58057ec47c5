//! Choosing a law, a switch and conductivity by name, as a scene does.

use crate::{
    Balsara, ConductionLimiter, Conductivity, ConstantAlpha, CullenDehnen, Law, Monaghan,
    MorrisMonaghan, PairState, SignalVelocity, Switch, Viscosity, ViscosityError,
};
use hydrokit_sph::{Pair, PairRates, PairTerm, Particles};
use serde::{Deserialize, Serialize};

/// A law by name: `{ name = "monaghan", beta = 2.0, epsilon = 0.01 }` or
/// `{ name = "signal-velocity", beta = 3.0 }`; omitted parameters take the
/// defaults.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(tag = "name", rename_all = "kebab-case", deny_unknown_fields)]
pub enum LawConfig {
    /// [`Monaghan`].
    Monaghan {
        /// β (default 2).
        #[serde(default = "two")]
        beta: f64,
        /// ε (default 0.01).
        #[serde(default = "hundredth")]
        epsilon: f64,
    },
    /// [`SignalVelocity`].
    SignalVelocity {
        /// β (default 3).
        #[serde(default = "three")]
        beta: f64,
    },
}

/// A switch by name: `{ name = "constant", alpha = 1.0 }`,
/// `{ name = "balsara", alpha = 1.0 }` or
/// `{ name = "morris-monaghan", alpha_min = 0.1, alpha_max = 1.5, sigma = 0.1 }` or
/// `{ name = "cullen-dehnen", alpha_min = 0.0, alpha_max = 1.0, sigma = 0.1 }`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(tag = "name", rename_all = "kebab-case", deny_unknown_fields)]
pub enum SwitchConfig {
    /// [`ConstantAlpha`].
    Constant {
        /// α (default 1).
        #[serde(default = "one")]
        alpha: f64,
    },
    /// [`Balsara`].
    Balsara {
        /// α (default 1).
        #[serde(default = "one")]
        alpha: f64,
    },
    /// [`MorrisMonaghan`]; α starts at α_max, as after a shock.
    MorrisMonaghan {
        /// α_min (default 0.1).
        #[serde(default = "tenth")]
        alpha_min: f64,
        /// α_max (default 1.5).
        #[serde(default = "one_and_half")]
        alpha_max: f64,
        /// σ in τ = h/(σc) (default 0.1).
        #[serde(default = "tenth")]
        sigma: f64,
    },
    /// [`CullenDehnen`]; α starts at α_min.
    CullenDehnen {
        /// α_min (default 0).
        #[serde(default)]
        alpha_min: f64,
        /// α_max (default 1).
        #[serde(default = "one")]
        alpha_max: f64,
        /// σ in the decay time τ = h/(σc) (default 0.1).
        #[serde(default = "tenth")]
        sigma: f64,
    },
}

/// The viscosity block of a scene: a law, a switch, optional conductivity α_u.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ViscosityConfig {
    /// The law.
    pub law: LawConfig,
    /// The switch.
    pub switch: SwitchConfig,
    /// Price (2008) conductivity α_u, if any.
    #[serde(default)]
    pub conductivity: Option<f64>,
    /// Where the conductivity is off: `"none"` (default: nowhere) or
    /// `"compression"` (pairs with ∇·v < 0, i.e. shocks). Needs
    /// `conductivity`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub conductivity_limiter: Option<ConductionLimiter>,
}

fn one() -> f64 {
    1.0
}
fn two() -> f64 {
    2.0
}
fn three() -> f64 {
    3.0
}
fn tenth() -> f64 {
    0.1
}
fn hundredth() -> f64 {
    0.01
}
fn one_and_half() -> f64 {
    1.5
}

/// A law chosen at run time (the match is on a constant per run, so it
/// predicts perfectly; the static types avoid even that).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum AnyLaw {
    /// [`Monaghan`].
    Monaghan(Monaghan),
    /// [`SignalVelocity`].
    SignalVelocity(SignalVelocity),
}

impl Law for AnyLaw {
    #[inline(always)]
    fn pi(&self, s: &PairState) -> (f64, f64) {
        match self {
            AnyLaw::Monaghan(l) => l.pi(s),
            AnyLaw::SignalVelocity(l) => l.pi(s),
        }
    }
}

/// A switch chosen at run time.
#[derive(Debug, Clone, PartialEq)]
pub enum AnySwitch {
    /// [`ConstantAlpha`].
    Constant(ConstantAlpha),
    /// [`Balsara`].
    Balsara(Balsara),
    /// [`MorrisMonaghan`].
    MorrisMonaghan(MorrisMonaghan),
    /// [`CullenDehnen`].
    CullenDehnen(CullenDehnen),
}

impl AnySwitch {
    /// Refreshes what the switch derives from the particles (the Balsara
    /// factors); the Morris–Monaghan α is advanced with [`AnySwitch::advance`].
    pub fn update<const D: usize>(&mut self, p: &Particles<D>) {
        if let AnySwitch::Balsara(b) = self {
            b.update(p);
        }
    }

    /// Advances a time-dependent α over `dt` (no-op for the others).
    pub fn advance<const D: usize>(&mut self, p: &Particles<D>, dt: f64) {
        match self {
            AnySwitch::MorrisMonaghan(m) => m.advance(p, dt),
            AnySwitch::CullenDehnen(c) => c.advance(p, dt),
            _ => {}
        }
    }
}

/// What a switch carries from step to step, as plain data (checkpoints):
/// empty vectors for what a switch does not keep.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct SwitchState {
    /// α_i of a time-dependent switch.
    pub alpha: Vec<f64>,
    /// The Cullen–Dehnen switch's ∇·v_i of the last step.
    pub previous_div: Option<Vec<f64>>,
    /// The Balsara factors f_i.
    pub factor: Vec<f64>,
}

impl AnySwitch {
    /// The per-particle state ([`AnySwitch::set_state`] restores it).
    pub fn state(&self) -> SwitchState {
        match self {
            AnySwitch::Constant(_) => SwitchState::default(),
            AnySwitch::Balsara(b) => SwitchState {
                factor: b.factors().to_vec(),
                ..SwitchState::default()
            },
            AnySwitch::MorrisMonaghan(m) => SwitchState {
                alpha: m.alphas().to_vec(),
                ..SwitchState::default()
            },
            AnySwitch::CullenDehnen(c) => SwitchState {
                alpha: c.alphas().to_vec(),
                previous_div: c.previous_div().map(<[f64]>::to_vec),
                factor: Vec::new(),
            },
        }
    }

    /// Restores a [`AnySwitch::state`] of the same kind of switch for the
    /// same particle count; an error names the field that does not fit.
    pub fn set_state(&mut self, state: SwitchState) -> Result<(), ViscosityError> {
        match self {
            AnySwitch::Constant(_) => Ok(()),
            AnySwitch::Balsara(b) => b.set_factors(state.factor),
            AnySwitch::MorrisMonaghan(m) => m.set_alphas(state.alpha),
            AnySwitch::CullenDehnen(c) => c.set_state(state.alpha, state.previous_div),
        }
    }
}

impl Switch for AnySwitch {
    #[inline(always)]
    fn alpha(&self, i: usize) -> f64 {
        match self {
            AnySwitch::Constant(s) => s.alpha(i),
            AnySwitch::Balsara(s) => s.alpha(i),
            AnySwitch::MorrisMonaghan(s) => s.alpha(i),
            AnySwitch::CullenDehnen(s) => s.alpha(i),
        }
    }
    #[inline(always)]
    fn limiter(&self, i: usize) -> f64 {
        match self {
            AnySwitch::Balsara(s) => s.limiter(i),
            _ => 1.0,
        }
    }
}

/// Viscosity built from a [`ViscosityConfig`], with optional conductivity,
/// as one pair term.
#[derive(Debug, Clone, PartialEq)]
pub struct ConfiguredViscosity {
    /// Law and switch.
    pub viscosity: Viscosity<AnyLaw, AnySwitch>,
    /// Conductivity, if configured.
    pub conductivity: Option<Conductivity>,
}

impl ViscosityConfig {
    /// Builds the configured term for `n` particles of a gas with index γ,
    /// validating every parameter.
    ///
    /// ```
    /// use hydrokit_viscosity::ViscosityConfig;
    ///
    /// let config: ViscosityConfig = toml::from_str(
    ///     r#"
    ///     law = { name = "signal-velocity" }
    ///     switch = { name = "morris-monaghan", alpha_min = 0.1, alpha_max = 1.5 }
    ///     conductivity = 1.0
    ///     "#,
    /// )
    /// .unwrap();
    /// let term = config.build(1000, 5.0 / 3.0)?; // a PairTerm for compute_forces
    /// assert!(term.conductivity.is_some());
    /// // Unknown names are refused when parsing, bad values when building.
    /// assert!(toml::from_str::<ViscosityConfig>(
    ///     r#"law = { name = "monaghan", gamma = 2.0 }
    ///     switch = { name = "constant" }"#
    /// )
    /// .is_err());
    /// let bad: ViscosityConfig =
    ///     toml::from_str(r#"law = { name = "monaghan" }
    ///     switch = { name = "constant", alpha = -1.0 }"#).unwrap();
    /// assert!(bad.build(1000, 1.4).unwrap_err().to_string().contains("alpha = -1"));
    /// # Ok::<(), hydrokit_viscosity::ViscosityError>(())
    /// ```
    pub fn build(&self, n: usize, gamma: f64) -> Result<ConfiguredViscosity, ViscosityError> {
        let law = match self.law {
            LawConfig::Monaghan { beta, epsilon } => {
                AnyLaw::Monaghan(Monaghan::new(beta, epsilon)?)
            }
            LawConfig::SignalVelocity { beta } => {
                AnyLaw::SignalVelocity(SignalVelocity::new(beta)?)
            }
        };
        let switch = match self.switch {
            SwitchConfig::Constant { alpha } => AnySwitch::Constant(ConstantAlpha::new(alpha)?),
            SwitchConfig::Balsara { alpha } => AnySwitch::Balsara(Balsara::new(alpha)?),
            SwitchConfig::MorrisMonaghan {
                alpha_min,
                alpha_max,
                sigma,
            } => AnySwitch::MorrisMonaghan(MorrisMonaghan::new(
                n, alpha_min, alpha_max, sigma, alpha_max,
            )?),
            SwitchConfig::CullenDehnen {
                alpha_min,
                alpha_max,
                sigma,
            } => AnySwitch::CullenDehnen(CullenDehnen::new(
                n, alpha_min, alpha_max, sigma, alpha_min,
            )?),
        };
        let conductivity = match (self.conductivity, self.conductivity_limiter) {
            (Some(alpha_u), limiter) => {
                Some(Conductivity::new(alpha_u)?.with_limiter(limiter.unwrap_or_default()))
            }
            (None, None) => None,
            (None, Some(_)) => {
                return Err(ViscosityError::Missing {
                    name: "conductivity_limiter",
                    needs: "conductivity",
                    reason: "give conductivity = alpha_u, the conductivity to limit",
                })
            }
        };
        Ok(ConfiguredViscosity {
            viscosity: Viscosity::new(law, switch, gamma)?,
            conductivity,
        })
    }
}

impl<const D: usize> PairTerm<D> for ConfiguredViscosity {
    #[inline(always)]
    fn rates(&self, pair: &Pair<'_, D>) -> PairRates<D> {
        self.rates_both(pair).0
    }

    #[inline(always)]
    fn rates_both(&self, pair: &Pair<'_, D>) -> (PairRates<D>, PairRates<D>) {
        let v = self.viscosity.rates_both(pair);
        match &self.conductivity {
            Some(c) => {
                let c = PairTerm::<D>::rates_both(c, pair);
                let add = |v: PairRates<D>, c: PairRates<D>| PairRates {
                    dvdt: v.dvdt,
                    dthermal_dt: v.dthermal_dt + c.dthermal_dt,
                    signal: v.signal.max(c.signal),
                };
                (add(v.0, c.0), add(v.1, c.1))
            }
            None => v,
        }
    }
}
