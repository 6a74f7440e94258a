//! The filter-error method's filtered prediction of a maneuver, and its
//! forward sensitivities by the variational equations of the filter.
//!
//! The prediction ([`fly_filtered`]): at each sample the outputs of the
//! predicted state x (biases added, the gust of the shaping states s), the
//! innovation ν = z − y where the sample is measured, the correction
//! x⁺ = x + K_x ν, s⁺ = s + K_s ν, then the model flown to the next sample by
//! RK4 with the gust of s⁺ held, and s carried by the shaping filters'
//! transition Φ_s.
//!
//! Its sensitivities to a parameter θ ([`filtered_sensitivities`]), S = dx/dθ
//! and G = ds/dθ, follow the same steps linearised about the filtered flight:
//!
//! ```text
//! dy/dθ = C S + D du/dθ + D_g W G + ∂g/∂θ (+ 1 on a bias's own output),
//! S⁺ = S − K_x dy/dθ + (∂K_x/∂θ) ν,   G⁺ = G − K_s dy/dθ + (∂K_s/∂θ) ν,
//! S(next) = M S⁺ + P du/dθ + Q (∂f/∂θ + B_g W G⁺),   G(next) = Φ_s G⁺,
//! ```
//!
//! (dy/dθ enters the correction only at measured samples), with W the
//! shaping states' mix into the gust; C, D, D_g = ∂g/∂(x, u, gust) and the
//! coefficients' ∂g/∂θ by forward differences of the model at each predicted
//! state, with its gust, where the outputs are evaluated; A, B, B_g =
//! ∂f/∂(x, u, gust) and ∂f/∂θ at the middle of each step (the mean of the
//! corrected state it starts from and the next predicted one, the controls
//! half a step on, the gust held as the step holds it), and M, P, Q the RK4
//! propagators of [`super::variational`] with them held over the step.  At
//! the predicted states alone (one set of differences a sample) the columns
//! were 2-6 % off in hover, where the corrections are large; with the
//! Jacobians at the step's two ends, the end's gust not the one held, 1-3 % at
//! 60 kt.  A coefficient's ∂K/∂θ is the caller's (a difference of the gains
//! solved at θ ± ε); so is a turbulence intensity's, which moves nothing else.
//! One pass costs about 73 model evaluations a sample (23 differences and one
//! per coefficient column, at two points, and the step's middle), about as
//! much as 15 filtered predictions, where differences fly one per column (the
//! check: the unit test against central differences of [`fly_filtered`]).

use nalgebra::{DMatrix, SMatrix};

use super::gust_filter::{Gain, N_GUST, gust_mix};
use super::integrate::Method;
use super::linearize::state_step;
use super::sim::{InputSource, SampledInputs, SimError, check_state, outputs};
use super::variational::{
    CONTROL_STEP_IN, Column, FEED, FEED_EXT, FORWARD_STEP_FRACTION, InputChange, NF, NF_EXT, Propagator, mul_small,
};
use crate::model::{Environment, Uh1h};
use crate::record::channels::Outputs;
use crate::state::{Controls, N_STATES, State, StateDot, StateId};

/// A maneuver's filtered flight: the model, its filter, where it starts, what
/// it is flown through and what it is corrected by.
#[derive(Clone, Copy)]
pub struct FilteredFlight<'a> {
    pub model: &'a Uh1h,
    pub gain: &'a Gain,
    pub x0: &'a State,
    /// The inflow at the start (the solver's first hint).
    pub lambda0: f64,
    pub inputs: &'a SampledInputs,
    /// The environment, its gust replaced by the shaping states'.
    pub env: Environment,
    pub t0_s: f64,
    pub dt_s: f64,
    /// Samples.
    pub n: usize,
    /// The outputs fitted, as indices into an [`Outputs`] row; per output its
    /// measured values, which samples are measured, and its bias.
    pub chosen: &'a [usize],
    pub measured: &'a [Vec<f64>],
    pub is_measured: &'a [Vec<bool>],
    pub bias: &'a [f64],
}

/// One sample of the filtered flight, as the sensitivities need it.
struct Sample {
    t_s: f64,
    /// The predicted state, where the outputs are evaluated (with the inflow
    /// hint it was evaluated from and the gust of the predicted shaping states).
    at: Point,
    /// The innovations (zero where not measured).
    nu: Vec<f64>,
    /// The middle of the step to the next sample (the last sample's is its
    /// own point): the mean of the corrected state it starts from and the next
    /// predicted one, with the gust of the corrected shaping states, held over
    /// the step.
    mid: Point,
}

/// Where the model is evaluated: state, controls, inflow hint, gust, and
/// the model's derivative and outputs there.
#[derive(Clone, Copy)]
struct Point {
    x: State,
    u: Controls,
    hint: f64,
    gust: [f64; 3],
    xdot: [f64; N_STATES],
    out: Outputs,
}

/// The filtered (one-step) predictions of the chosen outputs, `[output][sample]`.
pub fn fly_filtered(f: &FilteredFlight) -> Result<Vec<Vec<f64>>, SimError> {
    fly(f, None)
}

/// [`fly_filtered`], keeping the samples in `keep`.
// (a sample's index is its time, and indexes every output's series)
#[allow(clippy::needless_range_loop)]
fn fly(f: &FilteredFlight, mut keep: Option<&mut Vec<Sample>>) -> Result<Vec<Vec<f64>>, SimError> {
    let (model, gain) = (f.model, f.gain);
    let n_out = f.chosen.len();
    let mut x = *f.x0;
    let mut y = vec![vec![0.0; f.n]; n_out];
    let mut env = f.env;
    let mix = gust_mix();
    let gust_of =
        |s: &[f64; N_GUST]| -> [f64; 3] { std::array::from_fn(|g| (0..N_GUST).map(|j| mix[g][j] * s[j]).sum()) };
    let mut shaping = [0.0f64; N_GUST];
    let mut hint = f.lambda0;
    let mut nu = vec![0.0; n_out];
    for k in 0..f.n {
        let tk = f.t0_s + k as f64 * f.dt_s;
        let u = f.inputs.controls_at(tk);
        env.gust_body_ft_s = gust_of(&shaping);
        let hint_k = hint;
        let e = model.evaluate(&x, &u, &env, hint).map_err(|source| SimError::Model { t_s: tk, source })?;
        hint = e.main_rotor.lambda;
        let out = outputs(&x, &e);
        for o in 0..n_out {
            y[o][k] = out[f.chosen[o]] + f.bias[o];
            nu[o] = if f.is_measured[o][k] { f.measured[o][k] - y[o][k] } else { 0.0 };
        }
        if let Some(keep) = keep.as_deref_mut() {
            let at = Point { x, u, hint: hint_k, gust: env.gust_body_ft_s, xdot: e.xdot.to_array(), out };
            keep.push(Sample { t_s: tk, at, nu: nu.clone(), mid: at });
        }
        if k + 1 == f.n {
            break;
        }
        // The correction.
        for (i, s) in gain.states.iter().enumerate() {
            let d: f64 = (0..n_out).map(|o| gain.k[(i, o)] * nu[o]).sum();
            x[*s] += d;
        }
        for (s, v) in shaping.iter_mut().enumerate() {
            *v += (0..n_out).map(|o| gain.k[(gain.states.len() + s, o)] * nu[o]).sum::<f64>();
        }
        env.gust_body_ft_s = gust_of(&shaping);
        let e1 = model.evaluate(&x, &u, &env, hint).map_err(|source| SimError::Model { t_s: tk, source })?;
        let corrected = x;
        let mut deriv = |ts: f64, xs: &State| -> Result<StateDot, SimError> {
            let (xdot, lambda) = model
                .derivatives(xs, &f.inputs.controls_at(ts), &env, hint)
                .map_err(|source| SimError::Model { t_s: ts, source })?;
            hint = lambda;
            Ok(xdot)
        };
        x = Method::Rk4.advance(&e1.xdot, &mut deriv, tk, &x, f.dt_s)?;
        check_state(&x, tk + f.dt_s)?;
        if let Some(last) = keep.as_deref_mut().and_then(|k| k.last_mut()) {
            // The step's middle: between the corrected state and the next
            // predicted one, the controls half a step on, the gust held.
            let (a, b) = (corrected.to_array(), x.to_array());
            let xm = State::from_array(&std::array::from_fn(|i| 0.5 * (a[i] + b[i])));
            let t_mid = tk + 0.5 * f.dt_s;
            let um = f.inputs.controls_at(t_mid);
            let em = model.evaluate(&xm, &um, &env, hint).map_err(|source| SimError::Model { t_s: t_mid, source })?;
            last.mid = Point {
                x: xm,
                u: um,
                hint,
                gust: env.gust_body_ft_s,
                xdot: em.xdot.to_array(),
                out: outputs(&xm, &em),
            };
        }
        let prev = shaping;
        for (r, v) in shaping.iter_mut().enumerate() {
            *v = (0..N_GUST).map(|s| gain.gust_phi[(r, s)] * prev[s]).sum();
        }
    }
    Ok(y)
}

/// One parameter's column of a filtered flight's sensitivities.
pub struct FilteredColumn<'a> {
    /// Its effect on the open-loop flight: the initial state, the flown
    /// controls, the model ([`Column`]).
    pub column: Column<'a>,
    /// A bias: the output (index into the flight's chosen outputs) it adds to.
    pub bias: Option<usize>,
    /// ∂K/∂θ, (the gain's states + [`N_GUST`]) × outputs, where the parameter
    /// moves the gain.
    pub gain: Option<DMatrix<f64>>,
}

/// A filtered flight's predictions and their sensitivities.
#[derive(Debug, Clone)]
pub struct FilteredSensitivities {
    /// The predictions, `[output][sample]` (as [`fly_filtered`]'s).
    pub y: Vec<Vec<f64>>,
    /// dy/dθ, `[column][output][sample]`, flat.
    dy: Vec<f64>,
    n: usize,
    n_outputs: usize,
}

impl FilteredSensitivities {
    /// d(output `o`)/d(column `c`), one value per sample.
    pub fn series(&self, c: usize, o: usize) -> &[f64] {
        let start = (c * self.n_outputs + o) * self.n;
        &self.dy[start..start + self.n]
    }
}

/// The filtered flight `f` and the sensitivities of its predictions to each of
/// `columns` (see the module's doc).
pub fn filtered_sensitivities(
    f: &FilteredFlight,
    columns: &[FilteredColumn],
) -> Result<FilteredSensitivities, SimError> {
    if f.model.input_delay_s != [0.0; 4] {
        return Err(SimError::Setup(
            "the filtered variational pass flies input delays in the sampled inputs, not the model".into(),
        ));
    }
    if f.n == 0 {
        return Err(SimError::Setup("a filtered flight of no samples".into()));
    }
    if let Some(c) = columns.iter().find(|c| !(c.column.eps != 0.0 && c.column.eps.is_finite())) {
        return Err(SimError::Setup(format!("sensitivity column with step {}", c.column.eps)));
    }
    if f.model.has_rotor_states() { pass::<NF_EXT>(&FEED_EXT, f, columns) } else { pass::<NF>(&FEED, f, columns) }
}

/// The model's Jacobians and the coefficients' forcing at one sample, column-major.
struct Local<const N: usize> {
    a: SMatrix<f64, N, N>,
    b: SMatrix<f64, N, 4>,
    /// ∂f/∂gust (N × 3).
    bg: Vec<f64>,
    /// ∂g/∂x, ∂g/∂u, ∂g/∂gust of the chosen outputs (outputs × N, × 4, × 3).
    c: Vec<f64>,
    d: Vec<f64>,
    dg: Vec<f64>,
    /// ∂f/∂θ (N × coefficient columns) and ∂g/∂θ (outputs × coefficient columns).
    f_theta: Vec<f64>,
    g_theta: Vec<f64>,
}

/// The coefficient columns' models: (upper, lower, step).
type ColumnModels<'a> = Vec<(&'a Uh1h, Option<&'a Uh1h>, f64)>;

/// The Jacobians at sample `s` by forward differences (the steps of
/// [`super::variational`]; the gust's a hundredth of u's), and the coefficient
/// columns' forcing from their models.
fn local_at<const N: usize>(
    feed: &[usize; N],
    model: &Uh1h,
    s: &Point,
    t_s: f64,
    env: &Environment,
    chosen: &[usize],
    models: &ColumnModels,
) -> Result<Local<N>, SimError> {
    let no = chosen.len();
    let env = Environment { gust_body_ft_s: s.gust, ..*env };
    let err = |source| SimError::Model { t_s, source };
    let eval = |m: &Uh1h, x: &State, u: &Controls, env: &Environment| -> Result<([f64; N_STATES], Outputs), SimError> {
        let e = m.evaluate(x, u, env, s.hint).map_err(err)?;
        Ok((e.xdot.to_array(), outputs(x, &e)))
    };
    let mut a = SMatrix::<f64, N, N>::zeros();
    let mut b = SMatrix::<f64, N, 4>::zeros();
    let mut bg = vec![0.0; N * 3];
    let mut c = vec![0.0; no * N];
    let mut d = vec![0.0; no * 4];
    let mut dg = vec![0.0; no * 3];
    let fill = |m: &mut [f64], g: &mut [f64], j: usize, p: &([f64; N_STATES], Outputs), h: f64| {
        for (ir, &i) in feed.iter().enumerate() {
            m[j * N + ir] = (p.0[i] - s.xdot[i]) / h;
        }
        for (oi, &o) in chosen.iter().enumerate() {
            g[j * no + oi] = (p.1[o] - s.out[o]) / h;
        }
    };
    let base = s.x.to_array();
    for (jr, &j) in feed.iter().enumerate() {
        let h = FORWARD_STEP_FRACTION * state_step(StateId::ALL[j]);
        let mut plus = base;
        plus[j] += h;
        let p = eval(model, &State::from_array(&plus), &s.u, &env)?;
        fill(a.as_mut_slice(), &mut c, jr, &p, h);
    }
    for k in 0..4 {
        let mut plus = s.u.to_array();
        plus[k] += CONTROL_STEP_IN;
        let p = eval(model, &s.x, &Controls::from_array(plus), &env)?;
        fill(b.as_mut_slice(), &mut d, k, &p, CONTROL_STEP_IN);
    }
    let hg = FORWARD_STEP_FRACTION * state_step(StateId::U);
    for g in 0..3 {
        let mut e = env;
        e.gust_body_ft_s[g] += hg;
        let p = eval(model, &s.x, &s.u, &e)?;
        fill(&mut bg, &mut dg, g, &p, hg);
    }
    let nm = models.len();
    let mut f_theta = vec![0.0; N * nm];
    let mut g_theta = vec![0.0; no * nm];
    for (j, (upper, lower, eps)) in models.iter().enumerate() {
        let p = eval(upper, &s.x, &s.u, &env)?;
        let q = match lower {
            Some(l) => eval(l, &s.x, &s.u, &env)?,
            None => (s.xdot, s.out),
        };
        for (ir, &i) in feed.iter().enumerate() {
            f_theta[j * N + ir] = (p.0[i] - q.0[i]) / eps;
        }
        for (oi, &o) in chosen.iter().enumerate() {
            g_theta[j * no + oi] = (p.1[o] - q.1[o]) / eps;
        }
    }
    Ok(Local { a, b, bg, c, d, dg, f_theta, g_theta })
}

/// [`filtered_sensitivities`] on the `N` states of `feed`.
fn pass<const N: usize>(
    feed: &[usize; N],
    f: &FilteredFlight,
    columns: &[FilteredColumn],
) -> Result<FilteredSensitivities, SimError> {
    let (n, nc, no) = (f.n, columns.len(), f.chosen.len());
    let gain = f.gain;
    let mut samples = Vec::with_capacity(n);
    let y = fly(f, Some(&mut samples))?;
    // The gain's rows on the propagated states (a corrected state that does not
    // feed back would be a filter this pass does not know).
    let ns = gain.states.len();
    let rows: Vec<usize> = gain
        .states
        .iter()
        .map(|s| feed.iter().position(|&i| i == s.index()))
        .collect::<Option<_>>()
        .ok_or_else(|| SimError::Setup("the filter corrects a state the variational pass does not carry".into()))?;
    if gain.k.nrows() != ns + N_GUST || gain.k.ncols() != no {
        return Err(SimError::Setup(format!("a gain of shape {:?} for {no} outputs", gain.k.shape())));
    }
    // K on the propagated states (N × outputs) and the shaping states (N_GUST × outputs).
    let split = |k: &DMatrix<f64>| -> (Vec<f64>, Vec<f64>) {
        let (mut kx, mut ks) = (vec![0.0; N * no], vec![0.0; N_GUST * no]);
        for o in 0..no {
            for (i, &r) in rows.iter().enumerate() {
                kx[o * N + r] = k[(i, o)];
            }
            for s in 0..N_GUST {
                ks[o * N_GUST + s] = k[(ns + s, o)];
            }
        }
        (kx, ks)
    };
    let (kx, ks) = split(&gain.k);
    let mut dks = Vec::with_capacity(nc);
    for c in columns {
        match &c.gain {
            Some(dk) if dk.shape() != gain.k.shape() => {
                return Err(SimError::Setup(format!("a gain's derivative of shape {:?}", dk.shape())));
            }
            Some(dk) => dks.push(Some(split(dk))),
            None => dks.push(None),
        }
    }
    let models: ColumnModels =
        columns.iter().filter_map(|c| c.column.model.map(|m| (m, c.column.lower, c.column.eps))).collect();
    let model_cols: Vec<usize> = (0..nc).filter(|&j| columns[j].column.model.is_some()).collect();
    let mut du_const = vec![0.0; 4 * nc];
    for (j, c) in columns.iter().enumerate() {
        if let InputChange::Constant(du) = c.column.inputs {
            du_const[j * 4..(j + 1) * 4].copy_from_slice(&du);
        }
    }
    let varying: Vec<(usize, &SampledInputs, f64)> = columns
        .iter()
        .enumerate()
        .filter_map(|(j, c)| match c.column.inputs {
            InputChange::Perturbed(p) => Some((j, p, c.column.eps)),
            _ => None,
        })
        .collect();
    let du_at = |p: &SampledInputs, eps: f64, t: f64, u: &Controls| -> [f64; 4] {
        let (a, b) = (p.controls_at(t).to_array(), u.to_array());
        std::array::from_fn(|k| (a[k] - b[k]) / eps)
    };
    // W: the shaping states' mix into the gust (3 × N_GUST, column-major).
    let mix = gust_mix();
    let mut w = vec![0.0; 3 * N_GUST];
    for s in 0..N_GUST {
        for g in 0..3 {
            w[s * 3 + g] = mix[g][s];
        }
    }
    let mut phi_s = vec![0.0; N_GUST * N_GUST];
    for s in 0..N_GUST {
        for r in 0..N_GUST {
            phi_s[s * N_GUST + r] = gain.gust_phi[(r, s)];
        }
    }
    // S (N × columns) and G (N_GUST × columns).
    let mut s = vec![0.0; N * nc];
    for (j, c) in columns.iter().enumerate() {
        for (sv, &i) in s[j * N..(j + 1) * N].iter_mut().zip(feed) {
            *sv = c.column.dx0[i];
        }
    }
    let mut g = vec![0.0; N_GUST * nc];
    let (mut s_next, mut g_next) = (s.clone(), g.clone());
    let (mut dy, mut wg, mut fg) = (vec![0.0; no * nc], vec![0.0; 3 * nc], vec![0.0; N * nc]);
    let mut tmp4 = vec![0.0; no * nc];
    // dy/dθ sample by sample (contiguous), turned into series at the end.
    let nq = no * nc;
    let mut rows = vec![0.0; n * nq];
    let mut dnu = vec![0.0; nq];
    let mut inputs_part = vec![0.0; N * nc];
    let h = f.dt_s;
    let local = |p: &Point, t_s: f64| local_at::<N>(feed, f.model, p, t_s, &f.env, f.chosen, &models);
    let mut here = local(&samples[0].at, samples[0].t_s)?;
    for k in 0..n {
        let smp = &samples[k];
        // dy/dθ at this sample.
        mul_small(&mut dy, &here.c, no, &s, N, None);
        mul_small(&mut tmp4, &here.d, no, &du_const, 4, None);
        mul_small(&mut wg, &w, 3, &g, N_GUST, None);
        for (v, t) in dy.iter_mut().zip(&tmp4) {
            *v += t;
        }
        mul_small(&mut tmp4, &here.dg, no, &wg, 3, None);
        for (v, t) in dy.iter_mut().zip(&tmp4) {
            *v += t;
        }
        for (m, &j) in model_cols.iter().enumerate() {
            for (v, &gm) in dy[j * no..(j + 1) * no].iter_mut().zip(&here.g_theta[m * no..(m + 1) * no]) {
                *v += gm;
            }
        }
        for &(j, p, eps) in &varying {
            let du = du_at(p, eps, smp.t_s, &smp.at.u);
            for o in 0..no {
                dy[j * no + o] += (0..4).map(|c| here.d[c * no + o] * du[c]).sum::<f64>();
            }
        }
        for (j, c) in columns.iter().enumerate() {
            if let Some(o) = c.bias {
                dy[j * no + o] += 1.0;
            }
        }
        rows[k * nq..(k + 1) * nq].copy_from_slice(&dy);
        if k + 1 == n {
            break;
        }
        // The correction: dν = −dy where measured; S⁺ = S + K_x dν (+ ∂K_x/∂θ ν), G alike.
        for (q, (d, v)) in dnu.iter_mut().zip(&dy).enumerate() {
            *d = if f.is_measured[q % no][k] { -v } else { 0.0 };
        }
        mul_small(&mut s_next, &kx, N, &dnu, no, Some(&s));
        mul_small(&mut g_next, &ks, N_GUST, &dnu, no, Some(&g));
        std::mem::swap(&mut s, &mut s_next);
        std::mem::swap(&mut g, &mut g_next);
        for (j, dk) in dks.iter().enumerate() {
            if let Some((dkx, dks)) = dk {
                mul_small(&mut s_next[..N], dkx, N, &smp.nu, no, Some(&s[j * N..(j + 1) * N]));
                s[j * N..(j + 1) * N].copy_from_slice(&s_next[..N]);
                mul_small(&mut g_next[..N_GUST], dks, N_GUST, &smp.nu, no, Some(&g[j * N_GUST..(j + 1) * N_GUST]));
                g[j * N_GUST..(j + 1) * N_GUST].copy_from_slice(&g_next[..N_GUST]);
            }
        }
        // On to the next sample, with the mean of the step's ends.
        let next = local(&samples[k + 1].at, samples[k + 1].t_s)?;
        let mid = local(&smp.mid, smp.t_s + 0.5 * h)?;
        let prop = Propagator::<N>::new(&mid.a, &mid.b, h);
        // The forcing held over the step: the gust's (B_g W G⁺) and the coefficients'.
        mul_small(&mut wg, &w, 3, &g, N_GUST, None);
        mul_small(&mut fg, &mid.bg, N, &wg, 3, None);
        for (m, &j) in model_cols.iter().enumerate() {
            for (v, &a) in fg[j * N..(j + 1) * N].iter_mut().zip(&mid.f_theta[m * N..(m + 1) * N]) {
                *v += a;
            }
        }
        let psum = prop.p0 + prop.pm + prop.p1;
        mul_small(&mut inputs_part, psum.as_slice(), N, &du_const, 4, None);
        mul_small(&mut s_next, prop.q.as_slice(), N, &fg, N, Some(&inputs_part));
        mul_small(&mut inputs_part, prop.m.as_slice(), N, &s, N, Some(&s_next));
        std::mem::swap(&mut s_next, &mut inputs_part);
        if !varying.is_empty() {
            let (um, u1) = (f.inputs.controls_at(smp.t_s + 0.5 * h), samples[k + 1].at.u);
            for &(j, p, eps) in &varying {
                let du = |t: f64, u: &Controls| nalgebra::SVector::<f64, 4>::from(du_at(p, eps, t, u));
                let v = prop.p0 * du(smp.t_s, &smp.at.u)
                    + prop.pm * du(smp.t_s + 0.5 * h, &um)
                    + prop.p1 * du(smp.t_s + h, &u1);
                for (sv, x) in s_next[j * N..(j + 1) * N].iter_mut().zip(v.iter()) {
                    *sv += x;
                }
            }
        }
        mul_small(&mut g_next, &phi_s, N_GUST, &g, N_GUST, None);
        std::mem::swap(&mut s, &mut s_next);
        std::mem::swap(&mut g, &mut g_next);
        here = next;
    }
    // `[column][output][sample]`, sixteen samples at a time.
    let mut series = vec![0.0; n * nq];
    for k0 in (0..n).step_by(16) {
        let k1 = (k0 + 16).min(n);
        for (q, sq) in series.chunks_exact_mut(n).enumerate() {
            for (v, row) in sq[k0..k1].iter_mut().zip(rows[k0 * nq..k1 * nq].chunks_exact(nq)) {
                *v = row[q];
            }
        }
    }
    Ok(FilteredSensitivities { y, dy: series, n, n_outputs: no })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::coeffs::Coefficients;
    use crate::dynamics::gust_filter::steady_gain;
    use crate::dynamics::sim::{SimOptions, simulate_outputs};
    use crate::dynamics::trim::{TrimRequest, trim};
    use crate::dynamics::variational::tests::doublet;
    use crate::record::channels::Channel;

    /// Every column kind (an initial state, a control offset, a delay, a
    /// coefficient forward and centred, a bias, a gain's change with a
    /// turbulence intensity) against central differences of the filtered
    /// prediction, in hover and at 60 kt, with innovations from a flight the
    /// model does not fly (another yaw damping, gusts) and every fifth sample
    /// unmeasured.
    #[test]
    fn columns_match_central_differences_of_the_filtered_prediction() {
        for req in [TrimRequest::hover(), TrimRequest::level(60.0 * 1.687_81)] {
            columns_match_at(&req, &Coefficients::baseline().unwrap());
        }
    }

    /// The same with the rotor's structure extensions on: the filter corrects
    /// their states too, and the pass propagates them (the 19-state pass).
    #[test]
    fn columns_match_with_the_rotor_extensions() {
        let s = crate::coeffs::Structure { tau_flap_s: Some(0.1), tau_inflow_s: Some(0.08), delay_s: None };
        let base = Coefficients::baseline().unwrap().with_structure(s).unwrap();
        assert!(Uh1h::from_coeffs(&base).unwrap().has_rotor_states());
        for req in [TrimRequest::hover(), TrimRequest::level(60.0 * 1.687_81)] {
            columns_match_at(&req, &base);
        }
    }

    fn columns_match_at(req: &TrimRequest, base: &Coefficients) {
        let model = Uh1h::from_coeffs(base).unwrap();
        let t = trim(&model, req).unwrap();
        let inputs = doublet(&t);
        let lambda = t.evaluation.main_rotor.lambda;
        let n = 301;
        let channels = [
            Channel::P,
            Channel::Q,
            Channel::R,
            Channel::Phi,
            Channel::Theta,
            Channel::Psi,
            Channel::Ax,
            Channel::Ay,
            Channel::Az,
            Channel::Airspeed,
        ];
        let chosen: Vec<usize> = channels.iter().map(|c| c.output_index().unwrap()).collect();
        let r_m = [1e-5, 1e-5, 1e-5, 1e-6, 1e-6, 1e-6, 0.05, 0.05, 0.05, 0.5];
        let with = |name: &str, v: f64| {
            let mut c = base.clone();
            c.set_scalar(name, v).unwrap();
            Uh1h::from_coeffs(&c).unwrap()
        };
        // The "measurements": another fuselage yaw moment flown through a gust.
        let n1 = base.scalar("fuselage.N1").unwrap();
        let truth = with("fuselage.N1", 1.3 * n1);
        let mut env = t.environment;
        env.gust_body_ft_s = [1.5, -2.0, 1.0];
        let opts = SimOptions { dt_s: 0.01, env, ..SimOptions::default() };
        let mut rows = Vec::new();
        simulate_outputs(&truth, &t.state, lambda, &inputs, 0.0, n - 1, &opts, &mut rows).unwrap();
        let measured: Vec<Vec<f64>> = chosen.iter().map(|&o| rows.iter().map(|r| r[o]).collect()).collect();
        let is_measured: Vec<Vec<bool>> = chosen.iter().map(|_| (0..n).map(|k| k % 5 != 3).collect()).collect();
        let tc = [1.2, 1.5, 0.4];
        let sigma = [3.0, 2.5, 2.0];
        let gain_of = |s: [f64; 3]| steady_gain(&model, &t, &channels, tc, s, &r_m, 0.01).unwrap();
        let gain = gain_of(sigma);
        let bias = vec![0.0; chosen.len()];
        let flight = FilteredFlight {
            model: &model,
            gain: &gain,
            x0: &t.state,
            lambda0: lambda,
            inputs: &inputs,
            env: t.environment,
            t0_s: 0.0,
            dt_s: 0.01,
            n,
            chosen: &chosen,
            measured: &measured,
            is_measured: &is_measured,
            bias: &bias,
        };
        // The columns' perturbations.
        let mut dq = [0.0; N_STATES];
        dq[StateId::Q.index()] = 1.0;
        let mut delayed = inputs.clone();
        delayed.delay_s[2] = 2e-4;
        let eps_n1 = 1e-3 * n1;
        let (m_n1, m_n1_lo) = (with("fuselage.N1", n1 + eps_n1), with("fuselage.N1", n1 - eps_n1));
        let eps_s = 1e-3 * sigma[0];
        let (g_hi, g_lo) =
            (gain_of([sigma[0] + eps_s, sigma[1], sigma[2]]), gain_of([sigma[0] - eps_s, sigma[1], sigma[2]]));
        let dk = (&g_hi.k - &g_lo.k) / (2.0 * eps_s);
        let plain = |dx0: [f64; N_STATES], inputs: InputChange<'static>| Column {
            dx0,
            inputs,
            model: None,
            lower: None,
            eps: 1e-3,
        };
        let zero = [0.0; N_STATES];
        let columns = [
            FilteredColumn { column: plain(dq, InputChange::None), bias: None, gain: None },
            FilteredColumn { column: plain(zero, InputChange::Constant([0.0, 0.0, 0.0, 1.0])), bias: None, gain: None },
            FilteredColumn {
                column: Column {
                    inputs: InputChange::Perturbed(&delayed),
                    eps: 2e-4,
                    ..plain(zero, InputChange::None)
                },
                bias: None,
                gain: None,
            },
            FilteredColumn {
                column: Column { model: Some(&m_n1), eps: eps_n1, ..plain(zero, InputChange::None) },
                bias: None,
                gain: None,
            },
            FilteredColumn {
                column: Column {
                    model: Some(&m_n1),
                    lower: Some(&m_n1_lo),
                    eps: 2.0 * eps_n1,
                    ..plain(zero, InputChange::None)
                },
                bias: None,
                gain: None,
            },
            FilteredColumn { column: plain(zero, InputChange::None), bias: Some(2), gain: None },
            FilteredColumn { column: plain(zero, InputChange::None), bias: None, gain: Some(dk) },
        ];
        let sens = filtered_sensitivities(&flight, &columns).unwrap();
        assert_eq!(sens.y, fly_filtered(&flight).unwrap(), "the pass flies the filtered prediction itself");
        // Central differences of whole filtered predictions, per column.
        let fly_with = |f: FilteredFlight| fly_filtered(&f).unwrap();
        let mut bad = Vec::new();
        for (j, _) in columns.iter().enumerate() {
            let (hp, hm, h) = match j {
                0 => {
                    // (small steps: in hover the filter answers an initial q
                    // or a bias strongly, 100 ft/s of airspeed a unit of ay
                    // bias, and steps of 1e-4 and 1e-3 were past their
                    // linear range, 2-6 % off the tangent)
                    let h = 1e-5;
                    let (mut xp, mut xm) = (t.state, t.state);
                    xp.q_rad_s += h;
                    xm.q_rad_s -= h;
                    (
                        fly_with(FilteredFlight { x0: &xp, ..flight }),
                        fly_with(FilteredFlight { x0: &xm, ..flight }),
                        2.0 * h,
                    )
                }
                1 => {
                    let (mut a, mut b) = (inputs.clone(), inputs.clone());
                    a.offset.pedal_in = 1e-3;
                    b.offset.pedal_in = -1e-3;
                    (
                        fly_with(FilteredFlight { inputs: &a, ..flight }),
                        fly_with(FilteredFlight { inputs: &b, ..flight }),
                        2e-3,
                    )
                }
                2 => (fly_with(FilteredFlight { inputs: &delayed, ..flight }), fly_filtered(&flight).unwrap(), 2e-4),
                3 | 4 => (
                    fly_with(FilteredFlight { model: &m_n1, ..flight }),
                    fly_with(FilteredFlight { model: &m_n1_lo, ..flight }),
                    2.0 * eps_n1,
                ),
                5 => {
                    let (mut bp, mut bm) = (bias.clone(), bias.clone());
                    bp[2] = 1e-4;
                    bm[2] = -1e-4;
                    (
                        fly_with(FilteredFlight { bias: &bp, ..flight }),
                        fly_with(FilteredFlight { bias: &bm, ..flight }),
                        2e-4,
                    )
                }
                _ => (
                    fly_with(FilteredFlight { gain: &g_hi, ..flight }),
                    fly_with(FilteredFlight { gain: &g_lo, ..flight }),
                    2.0 * eps_s,
                ),
            };
            for o in 0..chosen.len() {
                let cd: Vec<f64> = hp[o].iter().zip(&hm[o]).map(|(a, b)| (a - b) / h).collect();
                let peak = cd.iter().map(|v| v.abs()).fold(0.0, f64::max);
                let worst = cd.iter().zip(sens.series(j, o)).map(|(a, b)| (a - b).abs()).fold(0.0, f64::max);
                if worst > 0.01 * peak + 1e-9 {
                    bad.push(format!(
                        "{}: column {j}, output {:?}: worst error {worst:.3e} of peak {peak:.3e}",
                        req.describe(),
                        channels[o]
                    ));
                }
            }
        }
        assert!(bad.is_empty(), "{}", bad.join("\n"));
    }
}
