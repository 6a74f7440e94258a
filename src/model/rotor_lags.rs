//! The rotor's own dynamics that the report's quasi-static model leaves out:
//! the `flapping` and `inflow` structure extensions ([`crate::coeffs::structure`]),
//! off by default.
//!
//! | field | symbol | unit | what | source |
//! |---|---|---|---|---|
//! | `tau_flap_s` | τ_f | s | the tip-path plane's first-order lag behind the flapping of eqs. 6-7 (the regressing flapping mode) | Heffley & Mnich, NASA CR-177476 |
//! | `tau_inflow_s` | τ_λ | s | the induced inflow's first-order lag behind eq. 10's (uniform dynamic inflow) | Pitt & Peters 1981; Carpenter & Fridovich, NACA TN-3044 |
//!
//! ```text
//! d/dt [a1f, b1f] = ([a1, b1]_qs − [a1f, b1f]) / τ_f        (control axes)
//! d/dt λ_i        = (λ_i,qs − λ_i) / τ_λ,   λ = −R7·w_C + λ_i
//! ```
//!
//! The flapping is lagged as a tilt of the tip-path plane in the (non-rotating)
//! control axes, not in the wind axes of eqs. 6-7, whose direction swings
//! with the hub wind near hover.  A time constant of zero is the report's
//! model: the states are then held and unused.

use super::ModelError;
use crate::coeffs::Coefficients;

/// The `flapping` and `inflow` extensions' time constants (0: off).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct RotorLags {
    pub tau_flap_s: f64,
    pub tau_inflow_s: f64,
}

impl RotorLags {
    pub fn from_coeffs(c: &Coefficients) -> Result<Self, ModelError> {
        let s = c.structure();
        Ok(Self { tau_flap_s: s.tau_flap_s.unwrap_or(0.0), tau_inflow_s: s.tau_inflow_s.unwrap_or(0.0) })
    }

    /// Whether the tip-path plane is a state.
    #[inline]
    pub fn flapping(&self) -> bool {
        self.tau_flap_s > 0.0
    }

    /// Whether the induced inflow is a state.
    #[inline]
    pub fn inflow(&self) -> bool {
        self.tau_inflow_s > 0.0
    }

    /// Whether any rotor state is integrated.
    #[inline]
    pub fn any(&self) -> bool {
        self.flapping() || self.inflow()
    }

    /// The derivatives of (a1f, b1f, λ_i) towards their quasi-static values;
    /// zero for an extension that is off.
    #[inline]
    pub fn derivatives(&self, flap: [f64; 2], flap_qs: [f64; 2], lambda_i: f64, lambda_i_qs: f64) -> [f64; 3] {
        let lag = |tau: f64, x: f64, target: f64| if tau > 0.0 { (target - x) / tau } else { 0.0 };
        [
            lag(self.tau_flap_s, flap[0], flap_qs[0]),
            lag(self.tau_flap_s, flap[1], flap_qs[1]),
            lag(self.tau_inflow_s, lambda_i, lambda_i_qs),
        ]
    }
}
