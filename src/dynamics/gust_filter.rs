//! The steady-state Kalman filter of a model flown through turbulence (the
//! filter-error method's, [`crate::fit::filter`]): the Dryden shaping filters
//! ([`crate::turbulence`]) of the model's gust disturbances beside the states
//! it corrects, the model linearised at a trim with the gusts as its
//! disturbance inputs, the filter's Riccati equation solved by doubling
//! ([`super::riccati`]), and the gain bounded (diag(KC) ≤ 1).

use nalgebra::{DMatrix, DVector};

use crate::dynamics::linearize::{disturbance_jacobians, linear_system};
use crate::dynamics::riccati::{RiccatiError, expm, filter_riccati, kalman_gain};
use crate::system::{Disturbance, Dynamics, Fault, TrimPoint};

/// The shaping filters of a model's disturbances: a gust along the body's x
/// axis is one state's, a gust along y or z two states' (as
/// [`crate::turbulence::Gust`] flies them).
#[derive(Debug, Clone, PartialEq)]
pub struct Shaping {
    /// Each disturbance's first shaping state and its number of them.
    pub states: Vec<(usize, usize)>,
    /// The body axis of each disturbance's gust.
    pub axes: Vec<usize>,
    /// Shaping states in all.
    pub n: usize,
}

impl Shaping {
    /// The shaping filters of `disturbances`.
    pub fn of(disturbances: &[Disturbance]) -> Self {
        let (mut states, mut axes, mut n) = (Vec::new(), Vec::new(), 0);
        for d in disturbances {
            match *d {
                Disturbance::Gust { axis } => {
                    let k = if axis == 0 { 1 } else { 2 };
                    states.push((n, k));
                    axes.push(axis);
                    n += k;
                }
            }
        }
        Self { states, axes, n }
    }

    /// The disturbances of the shaping states (disturbances × shaping states,
    /// row major): u = x_u; v = √3 x_v1 + (1 − √3) x_v2, and w alike.
    pub fn mix(&self) -> Vec<f64> {
        let s3 = 3f64.sqrt();
        let mut m = vec![0.0; self.states.len() * self.n];
        for (d, &(first, count)) in self.states.iter().enumerate() {
            let row = &mut m[d * self.n..(d + 1) * self.n];
            if count == 1 {
                row[first] = 1.0;
            } else {
                row[first] = s3;
                row[first + 1] = 1.0 - s3;
            }
        }
        m
    }

    /// The shaping filters' dynamics with the field's time constants `tc`
    /// (u, v, w; s): x_u' = −x_u/T_u; x_1' = −x_1/T, x_2' = (x_1 − x_2)/T; and
    /// the continuous white-noise density on each state's derivative for each
    /// disturbance's intensity `sigma` (2σ_u²/T_u on x_u, σ²/T on x_1: the
    /// field's σ², see `Gust::step`).
    pub fn dynamics(&self, tc: [f64; 3], sigma: &[f64]) -> (DMatrix<f64>, Vec<f64>) {
        let mut a = DMatrix::<f64>::zeros(self.n, self.n);
        let mut q = vec![0.0; self.n];
        for (d, &(k, count)) in self.states.iter().enumerate() {
            let t = tc[self.axes[d].min(2)];
            let s = sigma.get(d).copied().unwrap_or(0.0);
            if count == 1 {
                a[(k, k)] = -1.0 / t;
                q[k] = 2.0 * s.powi(2) / t;
            } else {
                a[(k, k)] = -1.0 / t;
                a[(k + 1, k)] = 1.0 / t;
                a[(k + 1, k + 1)] = -1.0 / t;
                q[k] = s.powi(2) / t;
            }
        }
        (a, q)
    }
}

/// A maneuver's steady-state filter.
#[derive(Debug, Clone)]
pub struct Gain {
    /// The model states it corrects ([`Dynamics::filtered`]), in its rows'
    /// order; the shaping states follow them.
    pub states: Vec<usize>,
    /// The shaping filters of the model's disturbances.
    pub shaping: Shaping,
    /// (states + shaping states) × outputs.
    pub k: DMatrix<f64>,
    /// outputs × (states + shaping states) (the linearised outputs).
    pub c: DMatrix<f64>,
    /// The shaping states' transition over one sample.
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
    Linearisation(#[source] Fault),
    #[error("the filter's {what}")]
    Riccati {
        what: &'static str,
        #[source]
        source: RiccatiError,
    },
}

/// What a maneuver's filter is solved for: the fit's outputs (indices into
/// the model's outputs), the gusts' time constants `tc` (u, v, w; s) and each
/// disturbance's intensity `sigma` (ft/s), the measurement noise `r_m` (per
/// output, model units²) and the sampling step.
#[derive(Debug, Clone, Copy)]
pub struct FilterDesign<'a> {
    pub chosen: &'a [usize],
    pub tc: [f64; 3],
    pub sigma: &'a [f64],
    pub r_m: &'a [f64],
    pub dt_s: f64,
}

/// The steady-state filter of a maneuver flown by `model` from its trim `t`.
pub fn steady_gain<D: Dynamics + ?Sized>(model: &D, t: &TrimPoint, design: &FilterDesign) -> Result<Gain, GainError> {
    let (x, u) = (t.state.as_slice(), t.inputs.as_slice());
    let ls = linear_system(model, x, u, t.hint).map_err(GainError::Linearisation)?;
    let (bg, dg) = disturbance_jacobians(model, x, u, t.hint).map_err(GainError::Linearisation)?;
    let states = model.filtered().to_vec();
    let shaping = Shaping::of(&model.signals().disturbances);
    let (nd, n_gust) = (shaping.states.len(), shaping.n);
    let nf = states.len();
    let n_filter = nf + n_gust;
    let mut a = DMatrix::<f64>::zeros(n_filter, n_filter);
    let mix = shaping.mix();
    let (ag, qg) = shaping.dynamics(design.tc, design.sigma);
    for (i, &si) in states.iter().enumerate() {
        for (j, &sj) in states.iter().enumerate() {
            a[(i, j)] = ls.a[(si, sj)];
        }
        for s in 0..n_gust {
            a[(i, nf + s)] = (0..nd).map(|g| bg[(si, g)] * mix[g * n_gust + s]).sum();
        }
    }
    for r in 0..n_gust {
        for s in 0..n_gust {
            a[(nf + r, nf + s)] = ag[(r, s)];
        }
    }
    let n_out = design.chosen.len();
    let mut c = DMatrix::<f64>::zeros(n_out, n_filter);
    for (o, &k) in design.chosen.iter().enumerate() {
        for (j, &sj) in states.iter().enumerate() {
            c[(o, j)] = ls.c[(k, sj)];
        }
        for s in 0..n_gust {
            c[(o, nf + s)] = (0..nd).map(|g| dg[(k, g)] * mix[g * n_gust + s]).sum();
        }
    }
    let dt = design.dt_s;
    let phi = expm(&a, dt);
    let mut q = DMatrix::<f64>::zeros(n_filter, n_filter);
    for s in 0..n_gust {
        q[(nf + s, nf + s)] = qg[s] * dt;
    }
    let r = DMatrix::from_diagonal(&DVector::from_column_slice(design.r_m));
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
    Ok(Gain { states, shaping, k, c, gust_phi: expm(&ag, dt), max_kc, bound, cpc })
}
