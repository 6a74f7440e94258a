//! The steady-state Kalman filter of the model flown through turbulence (the
//! filter-error method's, [`crate::fit::filter`]): the Dryden shaping filters
//! ([`crate::turbulence`]) beside the model's states that feed back, the model
//! linearised at a trim with the gusts as its wind input, the filter's Riccati
//! equation solved by doubling ([`super::riccati`]), and the gain bounded
//! (diag(KC) ≤ 1).

use nalgebra::{DMatrix, DVector};

use crate::dynamics::linearize::{gust_jacobians, linear_system};
use crate::dynamics::riccati::{RiccatiError, expm, filter_riccati, kalman_gain};
use crate::dynamics::trim::TrimResult;
use crate::model::{ModelError, Uh1h};
use crate::record::channels::Channel;
use crate::state::StateId;

/// The model states the filter corrects: those that feed back, and the heading
/// (measured); the horizontal position and the altitude are left alone.
pub const FILTER_STATES: [StateId; 15] = [
    StateId::U,
    StateId::V,
    StateId::W,
    StateId::P,
    StateId::Q,
    StateId::R,
    StateId::Phi,
    StateId::Theta,
    StateId::Psi,
    StateId::A1s,
    StateId::B1s,
    StateId::A1cb,
    StateId::B1cb,
    StateId::Theta0,
    StateId::ThetaTr,
];
/// The Dryden shaping filters' states: u's one, v's and w's two each (as
/// [`crate::turbulence::Gust`] flies them).
pub const N_GUST: usize = 5;
/// The model states a filter of `model` corrects: [`FILTER_STATES`], and the
/// rotor states of the structure extensions where the model integrates them.
pub fn filter_states(model: &Uh1h) -> Vec<StateId> {
    let mut v = FILTER_STATES.to_vec();
    if model.has_rotor_states() {
        v.extend([StateId::A1f, StateId::B1f, StateId::LambdaI]);
    }
    v
}

/// The gust velocities (u, v, w) of the shaping states: u = x_u;
/// v = √3 x_v1 + (1 − √3) x_v2, and w alike.
pub fn gust_mix() -> [[f64; N_GUST]; 3] {
    let s3 = 3f64.sqrt();
    [[1.0, 0.0, 0.0, 0.0, 0.0], [0.0, s3, 1.0 - s3, 0.0, 0.0], [0.0, 0.0, 0.0, s3, 1.0 - s3]]
}

/// The shaping filters' dynamics with time constants `tc` (u, v, w):
/// x_u' = −x_u/T_u; x_1' = −x_1/T, x_2' = (x_1 − x_2)/T; and the continuous
/// white-noise density on each state's derivative for intensities `sigma`
/// (2σ_u²/T_u on x_u, σ²/T on x_1: the field's σ², see `Gust::step`).
fn gust_dynamics(tc: [f64; 3], sigma: [f64; 3]) -> (DMatrix<f64>, [f64; N_GUST]) {
    let mut a = DMatrix::<f64>::zeros(N_GUST, N_GUST);
    a[(0, 0)] = -1.0 / tc[0];
    for (k, t) in [(1usize, tc[1]), (3, tc[2])] {
        a[(k, k)] = -1.0 / t;
        a[(k + 1, k)] = 1.0 / t;
        a[(k + 1, k + 1)] = -1.0 / t;
    }
    let q = [2.0 * sigma[0].powi(2) / tc[0], sigma[1].powi(2) / tc[1], 0.0, sigma[2].powi(2) / tc[2], 0.0];
    (a, q)
}

/// A maneuver's steady-state filter.
#[derive(Debug, Clone)]
pub struct Gain {
    /// The model states it corrects ([`filter_states`]), in its rows' order;
    /// the gusts' shaping states follow them.
    pub states: Vec<StateId>,
    /// (states + N_GUST) × outputs.
    pub k: DMatrix<f64>,
    /// outputs × (states + N_GUST) (the linearised outputs).
    pub c: DMatrix<f64>,
    /// The shaping states' transition over one sample (N_GUST × N_GUST).
    pub gust_phi: DMatrix<f64>,
    /// The largest diag(KC) before the bound, and how many states it bound.
    pub max_kc: f64,
    pub bound: usize,
    /// diag(C P Cᵀ): the predicted state's share of each output's innovation
    /// variance.
    pub cpc: Vec<f64>,
}

/// Why a maneuver's filter cannot be solved.
#[derive(Debug, thiserror::Error)]
pub enum GainError {
    #[error("linearisation for the filter")]
    Linearisation(#[source] ModelError),
    #[error("the filter's {what}")]
    Riccati {
        what: &'static str,
        #[source]
        source: RiccatiError,
    },
}

/// The steady-state filter of a maneuver flown by `model` from its trim `t`,
/// sampled every `dt_s`, with the fit's `outputs`, the gusts' time constants
/// `tc` (u, v, w; s) and intensities `sigma` (ft/s), and the measurement noise
/// `r_m` (per output, model units²).
pub fn steady_gain(
    model: &Uh1h,
    t: &TrimResult,
    outputs: &[Channel],
    tc: [f64; 3],
    sigma: [f64; 3],
    r_m: &[f64],
    dt_s: f64,
) -> Result<Gain, GainError> {
    let lambda = t.evaluation.main_rotor.lambda;
    let env = t.environment;
    let ls = linear_system(model, &t.state, &t.controls, &env, lambda).map_err(GainError::Linearisation)?;
    let (bg, dg) = gust_jacobians(model, &t.state, &t.controls, &env, lambda).map_err(GainError::Linearisation)?;
    let states = filter_states(model);
    let nf = states.len();
    let n_filter = nf + N_GUST;
    let mut a = DMatrix::<f64>::zeros(n_filter, n_filter);
    let mix = gust_mix();
    let (ag, qg) = gust_dynamics(tc, sigma);
    for (i, si) in states.iter().enumerate() {
        for (j, sj) in states.iter().enumerate() {
            a[(i, j)] = ls.a[(si.index(), sj.index())];
        }
        for s in 0..N_GUST {
            a[(i, nf + s)] = (0..3).map(|g| bg[(si.index(), g)] * mix[g][s]).sum();
        }
    }
    for r in 0..N_GUST {
        for s in 0..N_GUST {
            a[(nf + r, nf + s)] = ag[(r, s)];
        }
    }
    let n_out = outputs.len();
    let mut c = DMatrix::<f64>::zeros(n_out, n_filter);
    for (o, ch) in outputs.iter().enumerate() {
        let Some(k) = ch.output_index() else { continue };
        for (j, sj) in states.iter().enumerate() {
            c[(o, j)] = ls.c[(k, sj.index())];
        }
        for s in 0..N_GUST {
            c[(o, nf + s)] = (0..3).map(|g| dg[(k, g)] * mix[g][s]).sum();
        }
    }
    let dt = dt_s;
    let phi = expm(&a, dt);
    let mut q = DMatrix::<f64>::zeros(n_filter, n_filter);
    for s in 0..N_GUST {
        q[(nf + s, nf + s)] = qg[s] * dt;
    }
    let r = DMatrix::from_diagonal(&DVector::from_column_slice(r_m));
    let p =
        filter_riccati(&phi, &c, &q, &r).map_err(|source| GainError::Riccati { what: "Riccati equation", source })?;
    let cpc_m = &c * &p * c.transpose();
    let cpc = (0..n_out).map(|o| cpc_m[(o, o)]).collect();
    let mut k = kalman_gain(&p, &c, &r).map_err(|source| GainError::Riccati { what: "gain", source })?;
    // diag(KC) ≤ 1: a gain that over-corrects a state is scaled back to 1.
    let kc = &k * &c;
    let (mut max_kc, mut bound) = (0.0f64, 0);
    for i in 0..n_filter {
        let d = kc[(i, i)];
        max_kc = max_kc.max(d);
        if d > 1.0 {
            k.row_mut(i).scale_mut(1.0 / d);
            bound += 1;
        }
    }
    Ok(Gain { states, k, c, gust_phi: expm(&ag, dt), max_kc, bound, cpc })
}
