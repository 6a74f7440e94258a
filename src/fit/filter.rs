//! The filter-error method (`[fit] method = "filter_error"`): output error's
//! remedy for flight in turbulence (Jategaonkar, *Flight Vehicle System
//! Identification*, 2nd ed., ch. 5; FVSysID's `ml_fem2`, `gainmat`, `kcle1`,
//! `fcompn`).
//!
//! Output error flies the model open loop and calls every deviation
//! measurement noise.  In turbulence the aircraft is pushed by forces the model
//! does not see; the deviations accumulate, the residuals are colored, and the
//! estimates are poor.  Here the model's nonlinear prediction is corrected at
//! every sample by a steady-state Kalman gain, and the innovations (measured
//! minus predicted, before the correction) are what the fit matches.
//!
//! - **The turbulence model.** Each axis' gust is the Dryden shaping filter
//!   with the time constant L/V of the maneuver's altitude and airspeed
//!   ([`crate::turbulence`]), as `synth` flies it: u first order, v and w second
//!   order, five more states of the filter, driven by white noise whose density
//!   gives each axis its stationary σ.  The model sees them as its wind input
//!   ([`crate::model::Environment::gust_body_ft_s`]).  Their intensities σ_u,
//!   σ_v, σ_w (ft/s, per condition: hover's recirculation is not forward
//!   flight's gusts) are the process noise's distribution, diagonal, estimated
//!   with the coefficients.  A control-position sensor's noise enters the same
//!   states the gusts do, through the same forces, and is absorbed there.
//! - **The gain.** At each maneuver's trim the model is linearised (A, C; the
//!   gust columns by differences of the wind input), the 15 states that feed
//!   back (the horizontal position and the altitude do not) with the five gust
//!   states, discretised (Φ = e^(AΔt); Q = 2σ_u²Δt/T_u on u's state and σ²Δt/T
//!   on v's and w's first stages), and the
//!   filter's Riccati equation is solved by doubling ([`crate::dynamics::riccati`]);
//!   K = P Cᵀ (C P Cᵀ + R_m)⁻¹ with R_m the measurement noise: the innovations'
//!   covariance R less the predicted state's share diag(C P Cᵀ) (a fixed point,
//!   since P depends on R_m; Jategaonkar's continuous-time form takes R for both,
//!   which in discrete time counts the state's uncertainty twice and overstated
//!   σ_w by half in moderate turbulence).  A state whose diag(KC) exceeds 1 (a
//!   gain that over-corrects) has its row of K scaled to 1 (FVSysID's `kcle1`
//!   imposes the same bound as a constraint on the step).
//! - **The sensitivities** are finite differences of the filtered predictions,
//!   each with its own gain: the gain's dependence on the parameters is in them.
//! - **The relaxation.** R is fixed within four Gauss-Newton (bounded
//!   Levenberg-Marquardt) iterations, then estimated in closed form from the
//!   innovations, R = diag(mean ν²) (the time-domain fit's channel weights), and
//!   R_m with it.  The method may take [`ITERATION_FACTOR`] times the spec's
//!   `max_iterations`.
//!   After each new R the turbulence intensities are compensated by
//!   Jategaonkar's heuristic (eq. 5.41): σ_i ← σ_i Σ_k C_ki²/R_k · √(R'_k/R_k) /
//!   Σ_k C_ki²/R_k, kept only where it lowers the cost, and dropped for good
//!   once det R rises from one estimate to the next (from there it only rocks
//!   R and the intensities back and forth).  The fit has converged
//!   when det R changes by less than 1e-4 of itself from one estimate to the
//!   next (with R at its estimate, ln det R is the cost less a constant, so
//!   this is the cost's change too; FVSysID's `tolR`).  The screening before
//!   the fit (what the record can see) is output error's; the variational
//!   sensitivities are not used; fixed weights are refused (R is the weights).
//!   Progress reaches no observer during the relaxation (no progress bar).
//! - **Statistics**: the Cramér-Rao bounds from the innovations' sensitivities,
//!   with the colored-residual correction as in output error (white innovations
//!   leave it at the Cramér-Rao bound); the innovations' whiteness per channel.

use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Mutex, RwLock};

use nalgebra::{DMatrix, DVector};

use super::FitError;
use super::noise::NoiseModel;
use super::params::ParamKind;
use super::problem::OutputErrorProblem;
use super::solver::{BoundedLm, Outcome};
use crate::dynamics::integrate::Method;
use crate::dynamics::linearize::{gust_jacobians, linear_system};
use crate::dynamics::riccati::{expm, filter_riccati, kalman_gain};
use crate::dynamics::sim::{InputSource, SimError, outputs};
use crate::dynamics::trim::TrimResult;
use crate::model::Uh1h;
use crate::state::{State, StateDot, StateId};
use crate::turbulence::{Dryden, Level};

/// Where a turbulence intensity starts, ft/s.
pub const START_SIGMA_FT_S: f64 = 1.0;
/// Its lower bound, ft/s (at zero the cost is flat in it: Q goes with σ²).
pub const MIN_SIGMA_FT_S: f64 = 0.01;
/// Gauss-Newton iterations between two estimates of R (measured on the light
/// turbulence record: 2 creep along the R-F valley for 60 iterations, 1 longer
/// still; 4 settle det R in 7 estimates).
pub const INNER_ITERATIONS: u64 = 4;
/// The filter-error method may take this many times the spec's
/// `max_iterations` Gauss-Newton iterations: its relaxation moves R and the
/// intensities together along their valley (measured: 25 to 40 on light and
/// moderate records where output error takes about 10).
pub const ITERATION_FACTOR: u64 = 3;
/// The relative change of det R below which the relaxation has converged.
pub const TOL_DET_R: f64 = 1e-4;
/// Passes of the fixed point that takes the measurement noise out of the
/// innovations' covariance (see `relax`).
const MEASUREMENT_FIXED_POINT: usize = 3;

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
/// The filter's states: [`FILTER_STATES`] and the gusts' shaping states.
pub const N_FILTER: usize = FILTER_STATES.len() + N_GUST;

/// The gust velocities (u, v, w) of the shaping states: u = x_u;
/// v = √3 x_v1 + (1 − √3) x_v2, and w alike.
fn gust_mix() -> [[f64; N_GUST]; 3] {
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

/// The filter's part of a fit: the innovations' covariance the gains take.
#[derive(Debug)]
pub struct FilterSetup {
    /// Per fit output, model units².
    r_model: RwLock<Vec<f64>>,
    /// Off: the predictions are output error's (the relaxation's start).
    active: AtomicBool,
    /// The last few gains of each maneuver, by what they depend on (the
    /// coefficients, the maneuver's intensities, R): the sensitivities to a
    /// maneuver's initial state, offsets and biases, most of the columns, fly
    /// with the nominal gain and need not solve it again.
    gains: Mutex<Vec<Vec<KeptGain>>>,
}

/// A kept gain and what it was solved for.
type KeptGain = (Vec<f64>, Gain);

/// Gains kept per maneuver.
const GAINS_KEPT: usize = 32;

impl FilterSetup {
    pub fn new(n_outputs: usize) -> Self {
        Self {
            r_model: RwLock::new(vec![1.0; n_outputs]),
            active: AtomicBool::new(false),
            gains: Mutex::new(Vec::new()),
        }
    }

    fn cached(&self, mi: usize, key: &[f64]) -> Option<Gain> {
        let g = self.gains.lock().ok()?;
        g.get(mi)?.iter().find(|(k, _)| k.as_slice() == key).map(|(_, g)| g.clone())
    }

    fn keep(&self, mi: usize, key: Vec<f64>, gain: &Gain) {
        if let Ok(mut g) = self.gains.lock() {
            if g.len() <= mi {
                g.resize_with(mi + 1, Vec::new);
            }
            let slot = &mut g[mi];
            if slot.len() >= GAINS_KEPT {
                slot.remove(0);
            }
            slot.push((key, gain.clone()));
        }
    }

    /// The innovations' covariance (diagonal, model units²).
    pub fn r(&self) -> Vec<f64> {
        self.r_model.read().map(|r| r.clone()).unwrap_or_default()
    }

    pub fn is_active(&self) -> bool {
        self.active.load(Ordering::Relaxed)
    }
}

/// A maneuver's steady-state filter.
#[derive(Debug, Clone)]
pub struct Gain {
    /// N_FILTER × outputs.
    pub k: DMatrix<f64>,
    /// outputs × N_FILTER (the linearised outputs).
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

impl OutputErrorProblem {
    /// The turbulence intensities (u, v, w; ft/s) of maneuver `mi` at `theta`.
    pub fn turbulence_sigma(&self, theta: &DVector<f64>, mi: usize) -> [f64; 3] {
        let mut s = [0.0; 3];
        for (p, v) in self.params.iter().zip(theta.iter()) {
            if let ParamKind::Turbulence { maneuvers, axis, .. } = &p.kind
                && maneuvers.contains(&mi)
            {
                s[*axis] = *v;
            }
        }
        s
    }

    /// Set the innovations' covariance the gains take (and drop the kept
    /// predictions, which were filtered with the old one).
    pub fn set_filter_noise(&self, r: &[f64], active: bool) {
        if let Some(f) = &self.filter {
            if let Ok(mut w) = f.r_model.write() {
                w.clear();
                w.extend_from_slice(r);
            }
            f.active.store(active, Ordering::Relaxed);
            self.forget_predictions();
        }
    }

    /// The steady-state filter of maneuver `mi` with `model` at its trim `t`
    /// (kept, and taken again while the coefficients, the maneuver's intensities
    /// and R are the same).
    pub fn filter_gain(&self, model: &Uh1h, t: &TrimResult, theta: &DVector<f64>, mi: usize) -> Result<Gain, FitError> {
        let Some(setup) = &self.filter else { return self.solve_gain(model, t, theta, mi) };
        let mut key: Vec<f64> = self
            .params
            .iter()
            .zip(theta.iter())
            .filter(|(p, _)| {
                p.kind.is_coefficient()
                    || matches!(&p.kind, ParamKind::Turbulence { maneuvers, .. } if maneuvers.contains(&mi))
            })
            .map(|(_, v)| *v)
            .collect();
        key.extend(setup.r());
        if let Some(g) = setup.cached(mi, &key) {
            return Ok(g);
        }
        let g = self.solve_gain(model, t, theta, mi)?;
        setup.keep(mi, key, &g);
        Ok(g)
    }

    /// [`Self::filter_gain`] solved afresh.
    pub fn solve_gain(&self, model: &Uh1h, t: &TrimResult, theta: &DVector<f64>, mi: usize) -> Result<Gain, FitError> {
        let md = &self.maneuvers[mi];
        let bad = |detail: String| FitError::Maneuver { name: md.maneuver.name.clone(), detail };
        let lambda = t.evaluation.main_rotor.lambda;
        let env = t.environment;
        let ls = linear_system(model, &t.state, &t.controls, &env, lambda)
            .map_err(|e| bad(format!("linearisation for the filter: {e}")))?;
        let (bg, dg) = gust_jacobians(model, &t.state, &t.controls, &env, lambda)
            .map_err(|e| bad(format!("linearisation for the filter: {e}")))?;
        let nf = FILTER_STATES.len();
        let tc = Dryden::at(Level::Light, md.request.altitude_ft, md.request.airspeed_ft_s).time_constants_s();
        let mut a = DMatrix::<f64>::zeros(N_FILTER, N_FILTER);
        let mix = gust_mix();
        let sigma = self.turbulence_sigma(theta, mi);
        let (ag, qg) = gust_dynamics(tc, sigma);
        for (i, si) in FILTER_STATES.iter().enumerate() {
            for (j, sj) in FILTER_STATES.iter().enumerate() {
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
        let n_out = self.outputs.len();
        let mut c = DMatrix::<f64>::zeros(n_out, N_FILTER);
        for (o, ch) in self.outputs.iter().enumerate() {
            let Some(k) = ch.output_index() else { continue };
            for (j, sj) in FILTER_STATES.iter().enumerate() {
                c[(o, j)] = ls.c[(k, sj.index())];
            }
            for s in 0..N_GUST {
                c[(o, nf + s)] = (0..3).map(|g| dg[(k, g)] * mix[g][s]).sum();
            }
        }
        let dt = md.dt_s;
        let phi = expm(&a, dt);
        let mut q = DMatrix::<f64>::zeros(N_FILTER, N_FILTER);
        for s in 0..N_GUST {
            q[(nf + s, nf + s)] = qg[s] * dt;
        }
        // The measurement noise R_m (see `relax`: the innovations' covariance
        // less the predicted state's share).
        let r_m = self.filter.as_ref().map(|f| f.r()).unwrap_or_else(|| vec![1.0; n_out]);
        let r = DMatrix::from_diagonal(&DVector::from_vec(r_m));
        let p = filter_riccati(&phi, &c, &q, &r).map_err(|e| bad(format!("the filter's Riccati equation: {e}")))?;
        let cpc_m = &c * &p * c.transpose();
        let cpc = (0..n_out).map(|o| cpc_m[(o, o)]).collect();
        let mut k = kalman_gain(&p, &c, &r).map_err(|e| bad(format!("the filter's gain: {e}")))?;
        // diag(KC) ≤ 1: a gain that over-corrects a state is scaled back to 1.
        let kc = &k * &c;
        let (mut max_kc, mut bound) = (0.0f64, 0);
        for i in 0..N_FILTER {
            let d = kc[(i, i)];
            max_kc = max_kc.max(d);
            if d > 1.0 {
                k.row_mut(i).scale_mut(1.0 / d);
                bound += 1;
            }
        }
        Ok(Gain { k, c, gust_phi: expm(&ag, dt), max_kc, bound, cpc })
    }

    /// The filtered (one-step) predictions of maneuver `mi` at `theta` from its
    /// trim `t` with `model`: at each sample the outputs of the predicted state
    /// (biases added), then the state and gusts corrected by the gain times the
    /// innovation, then flown to the next sample with the gusts held.
    pub fn predict_filtered(
        &self,
        model: &Uh1h,
        t: &TrimResult,
        theta: &DVector<f64>,
        mi: usize,
    ) -> Result<Vec<Vec<f64>>, FitError> {
        let md = &self.maneuvers[mi];
        let gain = self.filter_gain(model, t, theta, mi)?;
        let (mut x, inputs, opts) = self.flight(model, t, theta, mi);
        let n_out = self.outputs.len();
        let index: Vec<usize> = self.outputs.iter().map(|c| c.output_index().unwrap_or(0)).collect();
        let bias = self.output_biases(theta, mi);
        // The samples that are measurements (rows of the fit).
        let mut measured = vec![vec![false; md.n]; n_out];
        for b in self.blocks.iter().filter(|b| b.maneuver == mi) {
            for &k in &b.samples {
                measured[b.output][k] = true;
            }
        }
        let sim_err = |source: SimError| FitError::Simulation { maneuver: md.maneuver.name.clone(), source };
        let mut y = vec![vec![0.0; md.n]; n_out];
        let mut env = opts.env;
        let mix = gust_mix();
        let gust_of =
            |s: &[f64; N_GUST]| -> [f64; 3] { std::array::from_fn(|g| (0..N_GUST).map(|j| mix[g][j] * s[j]).sum()) };
        let mut shaping = [0.0f64; N_GUST];
        let mut hint = t.evaluation.main_rotor.lambda;
        let mut nu = vec![0.0; n_out];
        for k in 0..md.n {
            let tk = md.t0_s + k as f64 * md.dt_s;
            let u = inputs.controls_at(tk);
            env.gust_body_ft_s = gust_of(&shaping);
            let e =
                model.evaluate(&x, &u, &env, hint).map_err(|source| sim_err(SimError::Model { t_s: tk, source }))?;
            hint = e.main_rotor.lambda;
            let out = outputs(&x, &e);
            for o in 0..n_out {
                y[o][k] = out[index[o]] + bias[o];
                nu[o] = if measured[o][k] { md.measured[o][k] - y[o][k] } else { 0.0 };
            }
            if k + 1 == md.n {
                break;
            }
            // The correction.
            for (i, s) in FILTER_STATES.iter().enumerate() {
                let d: f64 = (0..n_out).map(|o| gain.k[(i, o)] * nu[o]).sum();
                x[*s] += d;
            }
            for (s, v) in shaping.iter_mut().enumerate() {
                *v += (0..n_out).map(|o| gain.k[(FILTER_STATES.len() + s, o)] * nu[o]).sum::<f64>();
            }
            env.gust_body_ft_s = gust_of(&shaping);
            let e1 =
                model.evaluate(&x, &u, &env, hint).map_err(|source| sim_err(SimError::Model { t_s: tk, source }))?;
            let mut f = |ts: f64, xs: &State| -> Result<StateDot, SimError> {
                let (xdot, lambda) = model
                    .derivatives(xs, &inputs.controls_at(ts), &env, hint)
                    .map_err(|source| SimError::Model { t_s: ts, source })?;
                hint = lambda;
                Ok(xdot)
            };
            x = Method::Rk4.advance(&e1.xdot, &mut f, tk, &x, md.dt_s).map_err(sim_err)?;
            crate::dynamics::sim::check_state(&x, tk + md.dt_s).map_err(sim_err)?;
            let prev = shaping;
            for (r, v) in shaping.iter_mut().enumerate() {
                *v = (0..N_GUST).map(|s| gain.gust_phi[(r, s)] * prev[s]).sum();
            }
        }
        Ok(y)
    }
}

/// What the relaxation came to.
#[derive(Debug, Clone)]
pub struct Relaxed {
    pub theta: DVector<f64>,
    pub outcome: Outcome,
    /// Gauss-Newton iterations in all, and estimates of R.
    pub iterations: u64,
    pub updates: usize,
    /// The final weights (1/√R per channel).
    pub noise: NoiseModel,
    /// ln det R after each estimate.
    pub ln_det_r: Vec<f64>,
    pub profile: super::profile::Profile,
}

/// Each channel's mean square over the data rows of `r`.
fn mean_squares(problem: &OutputErrorProblem, r: &DVector<f64>) -> Vec<f64> {
    let n = problem.outputs.len();
    let (mut s, mut c) = (vec![0.0; n], vec![0usize; n]);
    for b in &problem.blocks {
        for i in 0..b.samples.len() {
            s[b.output] += r[b.first_row + i].powi(2);
            c[b.output] += 1;
        }
    }
    (0..n).map(|o| if c[o] > 0 { (s[o] / c[o] as f64).max(1e-16) } else { 1.0 }).collect()
}

/// The filter-error fit of `problem` from `theta0`: the relaxation of R and the
/// Gauss-Newton iterations (see the module), at most `max_iterations` of them.
pub fn relax(problem: &OutputErrorProblem, theta0: &DVector<f64>, max_iterations: u64) -> Result<Relaxed, FitError> {
    let n_out = problem.outputs.len();
    // R (the innovations' covariance S, the weights) from the output-error
    // residuals at the start.
    problem.set_filter_noise(&vec![1.0; n_out], false);
    let r0 = problem.residuals(theta0)?;
    let mut r = mean_squares(problem, &r0);
    problem.set_filter_noise(&r, true);
    // The filter takes the measurement noise R_m = S − C P Cᵀ (per channel, the
    // maneuvers' C P Cᵀ averaged by their rows; held above a twentieth of S where
    // the process noise would claim more of the innovations than there is), by a
    // fixed point, since P depends on R_m.  Taking S itself would count the
    // predicted state's uncertainty twice and shrink the gain, which the
    // likelihood then buys back with larger intensities (it overstated σ_w by
    // half in moderate turbulence).
    // (each pass moves R_m halfway, in ratio, to S − C P Cᵀ: where the predicted
    // state claims much of the innovations, as in moderate turbulence, the
    // undamped map overshoots and R and the estimates rock from one estimate to
    // the next)
    let measurement = |theta: &DVector<f64>, s: &[f64]| -> Result<(), FitError> {
        for _ in 0..MEASUREMENT_FIXED_POINT {
            let cpc = mean_cpc(problem, theta)?;
            let old = problem.filter.as_ref().map(|f| f.r()).unwrap_or_else(|| s.to_vec());
            let r_m: Vec<f64> =
                (0..n_out).map(|o| ((s[o] - cpc[o]).max(0.05 * s[o]) * old[o].min(s[o])).sqrt()).collect();
            problem.set_filter_noise(&r_m, true);
        }
        Ok(())
    };
    let weights = |r: &[f64]| r.iter().map(|v| 1.0 / v.sqrt()).collect::<Vec<f64>>();
    let ln_det = |r: &[f64]| r.iter().map(|v| v.ln()).sum::<f64>();
    let mut theta = theta0.clone();
    let mut iterations = 0;
    let mut outcome = Outcome::IterationLimit;
    let mut history = Vec::new();
    let mut profile = super::profile::Profile::new();
    let mut updates = 0;
    // (one estimate of R from the filtered innovations before any step)
    let rf = problem.residuals(&theta)?;
    r = mean_squares(problem, &rf);
    measurement(&theta, &r)?;
    let rf = problem.residuals(&theta)?;
    r = mean_squares(problem, &rf);
    let mut last = ln_det(&r);
    history.push(last);
    let mut carried: Option<super::sensitivity::BlockJacobian> = None;
    // The compensation speeds the early descent; once det R rises again it only
    // rocks R and the intensities back and forth (a two-cycle that decays
    // slowly), and is dropped.
    let mut compensating = true;
    while iterations < max_iterations {
        let noise = NoiseModel::new(problem.row_channels(), weights(&r), false);
        let mut solver = BoundedLm::new(problem, noise);
        // (the last solve's sensitivities start this one: R moved, the
        // sensitivities little)
        if let Some(j) = carried.take() {
            solver = solver.with_jacobian(j, theta.clone());
        }
        let steps = INNER_ITERATIONS.min(max_iterations - iterations);
        let (t, inner, it, j) = super::solve_with_profile(problem, solver, &theta, steps, &mut profile)?;
        theta = t;
        carried = j;
        iterations += it.max(1);
        if inner == Outcome::Diverged {
            outcome = inner;
            break;
        }
        // R in closed form from the innovations; then the intensities compensated.
        let resid = problem.residuals(&theta)?;
        let r_new = mean_squares(problem, &resid);
        let compensated = if compensating { compensate(problem, &theta, &r, &r_new)? } else { None };
        measurement(&theta, &r_new)?;
        let cost = |th: &DVector<f64>| -> Result<f64, FitError> {
            Ok(ln_det(&mean_squares(problem, &problem.residuals(th)?)))
        };
        let plain = cost(&theta)?;
        if let Some(c) = compensated
            && cost(&c)? < plain
        {
            theta = c;
            carried = None;
        }
        let resid = problem.residuals(&theta)?;
        r = mean_squares(problem, &resid);
        updates += 1;
        let now = ln_det(&r);
        history.push(now);
        // Converged: det R (with R at its estimate, the cost less a constant)
        // has settled.
        let settled = (now - last).abs() < TOL_DET_R;
        if now > last {
            compensating = false;
        }
        last = now;
        if settled {
            outcome = Outcome::Converged;
            break;
        }
        outcome = if inner == Outcome::Stalled { Outcome::Stalled } else { Outcome::IterationLimit };
        crate::interrupt::check()?;
    }
    Ok(Relaxed {
        theta,
        outcome,
        iterations,
        updates,
        noise: NoiseModel::new(problem.row_channels(), weights(&r), false),
        ln_det_r: history,
        profile,
    })
}

/// The turbulence intensity a filter-error fit estimated on one axis of one
/// condition.
#[derive(Debug, Clone, PartialEq)]
pub struct Intensity {
    pub condition: String,
    /// `u`, `v` or `w`.
    pub axis: &'static str,
    pub sigma_ft_s: f64,
    pub std_error_ft_s: f64,
    /// The Dryden category it lies nearest at the condition's altitude and
    /// airspeed (`none` below a tenth of light).
    pub category: &'static str,
}

/// What a filter-error fit reports beyond an output-error one.
#[derive(Debug, Clone, PartialEq)]
pub struct FilterSummary {
    /// Estimates of R, and ln det R after each.
    pub updates: usize,
    pub ln_det_r: Vec<f64>,
    pub intensities: Vec<Intensity>,
    /// The largest diag(KC) over the maneuvers' gains at the estimate (before
    /// the bound), and how many of their states the bound held.
    pub max_kc: f64,
    pub bound_states: usize,
}

/// The summary of a filter-error fit `rx` of `problem` whose result is `result`.
pub fn summary(problem: &OutputErrorProblem, rx: &Relaxed, result: &super::FitResult) -> FilterSummary {
    let mut intensities = Vec::new();
    for (j, p) in problem.params.iter().enumerate() {
        let ParamKind::Turbulence { condition, maneuvers, axis } = &p.kind else { continue };
        let se = result.parameters.get(j).map_or(f64::NAN, |r| r.std_error);
        let (h, v) = maneuvers
            .first()
            .map(|&m| (problem.maneuvers[m].request.altitude_ft, problem.maneuvers[m].request.airspeed_ft_s))
            .unwrap_or((0.0, 0.0));
        let sigma = rx.theta[j];
        intensities.push(Intensity {
            condition: condition.clone(),
            axis: ["u", "v", "w"][(*axis).min(2)],
            sigma_ft_s: sigma,
            std_error_ft_s: se,
            category: crate::turbulence::category(sigma, *axis, h, v),
        });
    }
    let (mut max_kc, mut bound_states) = (0.0f64, 0);
    if let Ok(models) = problem.models_at(&rx.theta) {
        for mi in 0..problem.maneuvers.len() {
            let Ok(t) = problem.trim_maneuver(models.of(mi), mi) else { continue };
            if let Ok(g) = problem.filter_gain(models.of(mi), &t, &rx.theta, mi) {
                max_kc = max_kc.max(g.max_kc);
                bound_states += g.bound;
            }
        }
    }
    FilterSummary { updates: rx.updates, ln_det_r: rx.ln_det_r.clone(), intensities, max_kc, bound_states }
}

/// diag(C P Cᵀ) of the maneuvers' gains at `theta`, averaged by their rows.
fn mean_cpc(problem: &OutputErrorProblem, theta: &DVector<f64>) -> Result<Vec<f64>, FitError> {
    let n_out = problem.outputs.len();
    let models = problem.models_at(theta)?;
    let (mut sum, mut rows) = (vec![0.0; n_out], vec![0usize; n_out]);
    for mi in 0..problem.maneuvers.len() {
        let t = problem.trim_maneuver(models.of(mi), mi)?;
        let g = problem.filter_gain(models.of(mi), &t, theta, mi)?;
        for b in problem.blocks.iter().filter(|b| b.maneuver == mi) {
            sum[b.output] += g.cpc[b.output] * b.samples.len() as f64;
            rows[b.output] += b.samples.len();
        }
    }
    Ok((0..n_out).map(|o| if rows[o] > 0 { sum[o] / rows[o] as f64 } else { 0.0 }).collect())
}

/// Jategaonkar's F-compensation (eq. 5.41) of the turbulence intensities in
/// `theta` after R went from `r_old` to `r_new`; `None` if there are none.
fn compensate(
    problem: &OutputErrorProblem,
    theta: &DVector<f64>,
    r_old: &[f64],
    r_new: &[f64],
) -> Result<Option<DVector<f64>>, FitError> {
    let mut out = theta.clone();
    let mut any = false;
    let models = problem.models_at(theta)?;
    for (j, p) in problem.params.iter().enumerate() {
        let ParamKind::Turbulence { maneuvers, axis, .. } = &p.kind else { continue };
        let Some(&mi) = maneuvers.first() else { continue };
        let t = problem.trim_maneuver(models.of(mi), mi)?;
        let gain = problem.filter_gain(models.of(mi), &t, theta, mi)?;
        // (the outputs' column of the axis' first shaping state: a multiple of
        // the gust's own, which the ratio below does not see)
        let col = FILTER_STATES.len() + [0, 1, 3][(*axis).min(2)];
        let (mut num, mut den) = (0.0, 0.0);
        for o in 0..problem.outputs.len() {
            let w = gain.c[(o, col)].powi(2) / r_old[o];
            num += w * (r_new[o] / r_old[o]).sqrt();
            den += w;
        }
        if den > 0.0 && num.is_finite() {
            out[j] = (theta[j] * num / den).clamp(p.lower, p.upper);
            any = true;
        }
    }
    Ok(any.then_some(out))
}
