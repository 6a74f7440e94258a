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

use nalgebra::DMatrix;

use super::gust_filter::Gain;
use super::integrate::{Method, Stages};
use super::sim::{InputSource, SampledInputs, SimError, check_state};
use super::variational::{Column, Differencer, InputChange, Propagator, add_product, mul_small};
use crate::system::{Dynamics, Rows};

/// A maneuver's filtered flight: the model, its filter, where it starts, what
/// it is flown through and what it is corrected by.
pub struct FilteredFlight<'a, D: ?Sized> {
    pub model: &'a D,
    pub gain: &'a Gain,
    pub x0: &'a [f64],
    /// The model's hint at the start.
    pub hint0: f64,
    pub inputs: &'a SampledInputs,
    pub t0_s: f64,
    pub dt_s: f64,
    /// Samples.
    pub n: usize,
    /// The outputs fitted, as indices into the model's outputs; per output its
    /// measured values, which samples are measured, and its bias.
    pub chosen: &'a [usize],
    pub measured: &'a [Vec<f64>],
    pub is_measured: &'a [Vec<bool>],
    pub bias: &'a [f64],
}

impl<D: ?Sized> Clone for FilteredFlight<'_, D> {
    fn clone(&self) -> Self {
        *self
    }
}

impl<D: ?Sized> Copy for FilteredFlight<'_, D> {}

/// Points of the filtered flight where the model is evaluated: state,
/// inputs, hint, disturbances, and the model's derivative and outputs there,
/// one row per sample.
struct Points {
    x: Rows,
    u: Rows,
    hint: Vec<f64>,
    gust: Rows,
    xdot: Rows,
    out: Rows,
}

impl Points {
    fn new(ns: usize, nu: usize, nd: usize, ny: usize, n: usize) -> Self {
        Self {
            x: Rows::with_capacity(ns, n),
            u: Rows::with_capacity(nu, n),
            hint: Vec::with_capacity(n),
            gust: Rows::with_capacity(nd, n),
            xdot: Rows::with_capacity(ns, n),
            out: Rows::with_capacity(ny, n),
        }
    }

    fn push(&mut self, p: &Point) {
        self.x.push(p.x);
        self.u.push(p.u);
        self.hint.push(p.hint);
        self.gust.push(p.gust);
        self.xdot.push(p.xdot);
        self.out.push(p.out);
    }

    /// Overwrite the last point.
    fn set_last(&mut self, p: &Point) {
        let k = self.hint.len() - 1;
        self.x.row_mut(k).copy_from_slice(p.x);
        self.u.row_mut(k).copy_from_slice(p.u);
        self.hint[k] = p.hint;
        self.gust.row_mut(k).copy_from_slice(p.gust);
        self.xdot.row_mut(k).copy_from_slice(p.xdot);
        self.out.row_mut(k).copy_from_slice(p.out);
    }

    fn at(&self, k: usize) -> Point<'_> {
        Point {
            x: self.x.row(k),
            u: self.u.row(k),
            hint: self.hint[k],
            gust: self.gust.row(k),
            xdot: self.xdot.row(k),
            out: self.out.row(k),
        }
    }
}

/// The samples of the filtered flight, as the sensitivities need them: at each
/// its time, the predicted state (where the outputs are evaluated, with the
/// hint it was evaluated from and the gust of the predicted shaping states),
/// the innovations (zero where not measured), and the middle of the step to
/// the next sample (the last sample's is its own point): the mean of the
/// corrected state it starts from and the next predicted one, with the gust of
/// the corrected shaping states, held over the step.
struct Kept {
    t_s: Vec<f64>,
    at: Points,
    nu: Rows,
    mid: Points,
}

/// Where the model is evaluated: state, inputs, hint, disturbances, and the
/// model's derivative and outputs there.
#[derive(Clone, Copy)]
struct Point<'a> {
    x: &'a [f64],
    u: &'a [f64],
    hint: f64,
    gust: &'a [f64],
    xdot: &'a [f64],
    out: &'a [f64],
}

/// The filtered (one-step) predictions of the chosen outputs, `[output][sample]`.
pub fn fly_filtered<D: Dynamics + ?Sized>(f: &FilteredFlight<D>) -> Result<Vec<Vec<f64>>, SimError> {
    fly(f, None)
}

/// The disturbances of the shaping states `s`, by the mix `mix`
/// (disturbances × shaping states, row major), into `out`.
fn gust_of(mix: &[f64], s: &[f64], out: &mut [f64]) {
    let n = s.len();
    for (g, o) in out.iter_mut().enumerate() {
        *o = (0..n).map(|j| mix[g * n + j] * s[j]).sum();
    }
}

/// [`fly_filtered`], keeping the samples in `keep`.
// (a sample's index is its time, and indexes every output's series)
#[allow(clippy::needless_range_loop)]
fn fly<D: Dynamics + ?Sized>(f: &FilteredFlight<D>, mut keep: Option<&mut Kept>) -> Result<Vec<Vec<f64>>, SimError> {
    let (model, gain) = (f.model, f.gain);
    let sig = model.signals();
    let (n_states, n_in, n_y) = (sig.states.len(), sig.inputs.len(), sig.outputs.len());
    let n_out = f.chosen.len();
    let n_gust = gain.shaping.n;
    let nd = gain.shaping.states.len();
    let mix = gain.shaping.mix();
    let mut x = f.x0.to_vec();
    let mut y = vec![vec![0.0; f.n]; n_out];
    let mut shaping = vec![0.0f64; n_gust];
    let mut gust = vec![0.0; nd];
    let mut hint = f.hint0;
    let mut nu = vec![0.0; n_out];
    let (mut u, mut us) = (vec![0.0; n_in], vec![0.0; n_in]);
    let (mut xdot, mut out) = (vec![0.0; n_states], vec![0.0; n_y]);
    let mut stages = Stages::new(n_states);
    let (mut corrected, mut xm, mut um) = (vec![0.0; n_states], vec![0.0; n_states], vec![0.0; n_in]);
    let (mut xdot_m, mut out_m) = (vec![0.0; n_states], vec![0.0; n_y]);
    let mut prev = vec![0.0; n_gust];
    let model_err = |t_s: f64| move |source| SimError::Model { t_s, source };
    for k in 0..f.n {
        let tk = f.t0_s + k as f64 * f.dt_s;
        f.inputs.inputs_at(tk, &mut u);
        gust_of(&mix, &shaping, &mut gust);
        let hint_k = hint;
        hint = model.evaluate(&x, &u, &gust, hint, &mut xdot, &mut out).map_err(model_err(tk))?;
        for o in 0..n_out {
            y[o][k] = out[f.chosen[o]] + f.bias[o];
            nu[o] = if f.is_measured[o][k] { f.measured[o][k] - y[o][k] } else { 0.0 };
        }
        if let Some(keep) = keep.as_deref_mut() {
            let at = Point { x: &x, u: &u, hint: hint_k, gust: &gust, xdot: &xdot, out: &out };
            keep.t_s.push(tk);
            keep.at.push(&at);
            keep.nu.push(&nu);
            // The last sample's middle is its own point; the step below overwrites it.
            keep.mid.push(&at);
        }
        if k + 1 == f.n {
            break;
        }
        // The correction.
        for (i, &s) in gain.states.iter().enumerate() {
            let d: f64 = (0..n_out).map(|o| gain.k[(i, o)] * nu[o]).sum();
            x[s] += d;
        }
        for (s, v) in shaping.iter_mut().enumerate() {
            *v += (0..n_out).map(|o| gain.k[(gain.states.len() + s, o)] * nu[o]).sum::<f64>();
        }
        gust_of(&mix, &shaping, &mut gust);
        model.evaluate(&x, &u, &gust, hint, &mut xdot, &mut out).map_err(model_err(tk))?;
        corrected.copy_from_slice(&x);
        let mut deriv = |ts: f64, xs: &[f64], d: &mut [f64]| -> Result<(), SimError> {
            f.inputs.inputs_at(ts, &mut us);
            hint = model.derivative(xs, &us, &gust, hint, d).map_err(model_err(ts))?;
            Ok(())
        };
        Method::Rk4.advance_slices(&xdot, &mut deriv, tk, &mut x, f.dt_s, &mut stages)?;
        check_state(model, &x, tk + f.dt_s)?;
        if let Some(keep) = keep.as_deref_mut() {
            // The step's middle: between the corrected state and the next
            // predicted one, the inputs half a step on, the gust held.
            for ((m, a), b) in xm.iter_mut().zip(&corrected).zip(&x) {
                *m = 0.5 * (a + b);
            }
            let t_mid = tk + 0.5 * f.dt_s;
            f.inputs.inputs_at(t_mid, &mut um);
            model.evaluate(&xm, &um, &gust, hint, &mut xdot_m, &mut out_m).map_err(model_err(t_mid))?;
            keep.mid.set_last(&Point { x: &xm, u: &um, hint, gust: &gust, xdot: &xdot_m, out: &out_m });
        }
        prev.copy_from_slice(&shaping);
        for (r, v) in shaping.iter_mut().enumerate() {
            *v = (0..n_gust).map(|s| gain.gust_phi[(r, s)] * prev[s]).sum();
        }
    }
    Ok(y)
}

/// One parameter's column of a filtered flight's sensitivities.
pub struct FilteredColumn<'a, D: ?Sized> {
    /// Its effect on the open-loop flight: the initial state, the flown
    /// inputs, the model ([`Column`]).
    pub column: Column<'a, D>,
    /// A bias: the output (index into the flight's chosen outputs) it adds to.
    pub bias: Option<usize>,
    /// ∂K/∂θ, (the gain's states + its shaping states) × outputs, where the
    /// parameter moves the gain.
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
pub fn filtered_sensitivities<D: Dynamics + ?Sized>(
    f: &FilteredFlight<D>,
    columns: &[FilteredColumn<D>],
) -> Result<FilteredSensitivities, SimError> {
    if f.model.input_delay_s().is_some_and(|d| d.iter().any(|v| *v != 0.0)) {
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
    pass(f.model.propagated(), f, columns)
}

/// The model's Jacobians and the coefficients' forcing at one sample, column-major.
struct Local {
    a: Vec<f64>,
    b: Vec<f64>,
    /// ∂f/∂w (N × disturbances).
    bg: Vec<f64>,
    /// ∂g/∂x, ∂g/∂u, ∂g/∂w of the chosen outputs (outputs × N, × inputs, × disturbances).
    c: Vec<f64>,
    d: Vec<f64>,
    dg: Vec<f64>,
    /// ∂f/∂θ (N × coefficient columns) and ∂g/∂θ (outputs × coefficient columns).
    f_theta: Vec<f64>,
    g_theta: Vec<f64>,
}

/// The coefficient columns' models: (upper, lower, step).
type ColumnModels<'a, D> = Vec<(&'a D, Option<&'a D>, f64)>;

/// The Jacobians at point `s` by forward differences (the steps of
/// [`super::variational`]), and the coefficient columns' forcing from their
/// models.
fn local_at<D: Dynamics + ?Sized>(
    diff: &mut Differencer<D>,
    s: &Point,
    t_s: f64,
    models: &ColumnModels<D>,
    l: &mut Local,
) -> Result<(), SimError> {
    let (n, no) = (diff.feed.len(), diff.chosen.len());
    let (nu, nd) = (s.u.len(), s.gust.len());
    let err = |source| SimError::Model { t_s, source };
    let base = (s.xdot, s.out);
    debug_assert_eq!((l.a.len(), l.b.len(), l.dg.len()), (n * n, n * nu, no * nd));
    diff.states(s.x, s.u, s.gust, s.hint, base, &mut l.a, &mut l.c).map_err(err)?;
    diff.inputs(s.x, s.u, s.gust, s.hint, base, &mut l.b, &mut l.d).map_err(err)?;
    diff.disturbances(s.x, s.u, s.gust, s.hint, base, &mut l.bg, &mut l.dg).map_err(err)?;
    let all = vec![true; models.len()];
    diff.forcing(s.x, s.u, s.gust, s.hint, base, models, &all, &mut l.f_theta, &mut l.g_theta).map_err(err)?;
    Ok(())
}

impl Local {
    /// Zeros for N = `n` propagated states, `nu` inputs, `nd` disturbances,
    /// `no` outputs and `nm` coefficient columns.
    fn new(n: usize, nu: usize, nd: usize, no: usize, nm: usize) -> Self {
        Self {
            a: vec![0.0; n * n],
            b: vec![0.0; n * nu],
            bg: vec![0.0; n * nd],
            c: vec![0.0; no * n],
            d: vec![0.0; no * nu],
            dg: vec![0.0; no * nd],
            f_theta: vec![0.0; n * nm],
            g_theta: vec![0.0; no * nm],
        }
    }
}

/// [`filtered_sensitivities`] on the states of `feed`.
// Long: the filtered pass, its gains and their derivatives share the buffers allocated once.
#[allow(clippy::too_many_lines)]
fn pass<D: Dynamics + ?Sized>(
    feed: &[usize],
    f: &FilteredFlight<D>,
    columns: &[FilteredColumn<D>],
) -> Result<FilteredSensitivities, SimError> {
    let (n, nc, no) = (f.n, columns.len(), f.chosen.len());
    let nn = feed.len();
    let nu = f.model.signals().inputs.len();
    let gain = f.gain;
    let n_gust = gain.shaping.n;
    let nd = gain.shaping.states.len();
    let sig = f.model.signals();
    let (n_states, n_y) = (sig.states.len(), sig.outputs.len());
    let mut samples = Kept {
        t_s: Vec::with_capacity(n),
        at: Points::new(n_states, nu, nd, n_y, n),
        nu: Rows::with_capacity(no, n),
        mid: Points::new(n_states, nu, nd, n_y, n),
    };
    let y = fly(f, Some(&mut samples))?;
    // The gain's rows on the propagated states (a corrected state that does not
    // feed back would be a filter this pass does not know).
    let ns = gain.states.len();
    let rows: Vec<usize> = gain
        .states
        .iter()
        .map(|s| feed.iter().position(|i| i == s))
        .collect::<Option<_>>()
        .ok_or_else(|| SimError::Setup("the filter corrects a state the variational pass does not carry".into()))?;
    if gain.k.nrows() != ns + n_gust || gain.k.ncols() != no {
        return Err(SimError::Setup(format!("a gain of shape {:?} for {no} outputs", gain.k.shape())));
    }
    // K on the propagated states (N × outputs) and the shaping states (n_gust × outputs).
    let split = |k: &DMatrix<f64>| -> (Vec<f64>, Vec<f64>) {
        let (mut kx, mut ks) = (vec![0.0; nn * no], vec![0.0; n_gust * no]);
        for o in 0..no {
            for (i, &r) in rows.iter().enumerate() {
                kx[o * nn + r] = k[(i, o)];
            }
            for s in 0..n_gust {
                ks[o * n_gust + s] = k[(ns + s, o)];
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
    let models: ColumnModels<D> =
        columns.iter().filter_map(|c| c.column.model.map(|m| (m, c.column.lower, c.column.eps))).collect();
    let model_cols: Vec<usize> = (0..nc).filter(|&j| columns[j].column.model.is_some()).collect();
    let mut du_const = vec![0.0; nu * nc];
    for (j, c) in columns.iter().enumerate() {
        if let InputChange::Constant(du) = &c.column.inputs {
            du_const[j * nu..(j + 1) * nu].copy_from_slice(du);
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
    let mut perturbed_u = vec![0.0; nu];
    let mut du_at = |p: &SampledInputs, eps: f64, t: f64, u: &[f64], out: &mut [f64]| {
        p.inputs_at(t, &mut perturbed_u);
        for ((o, a), b) in out.iter_mut().zip(&perturbed_u).zip(u) {
            *o = (a - b) / eps;
        }
    };
    let (mut du0, mut dum, mut du1, mut um) = (vec![0.0; nu], vec![0.0; nu], vec![0.0; nu], vec![0.0; nu]);
    let (mut va, mut vb, mut vc) = (vec![0.0; nn], vec![0.0; nn], vec![0.0; nn]);
    // W: the shaping states' mix into the disturbances (nd × n_gust, column-major).
    let mix = gain.shaping.mix();
    let mut w = vec![0.0; nd * n_gust];
    for s in 0..n_gust {
        for g in 0..nd {
            w[s * nd + g] = mix[g * n_gust + s];
        }
    }
    let mut phi_s = vec![0.0; n_gust * n_gust];
    for s in 0..n_gust {
        for r in 0..n_gust {
            phi_s[s * n_gust + r] = gain.gust_phi[(r, s)];
        }
    }
    // S (N × columns) and G (n_gust × columns).
    let mut s = vec![0.0; nn * nc];
    for (j, c) in columns.iter().enumerate() {
        for (sv, &i) in s[j * nn..(j + 1) * nn].iter_mut().zip(feed) {
            *sv = c.column.dx0[i];
        }
    }
    let mut g = vec![0.0; n_gust * nc];
    let (mut s_next, mut g_next) = (s.clone(), g.clone());
    let (mut dy, mut wg, mut fg) = (vec![0.0; no * nc], vec![0.0; nd * nc], vec![0.0; nn * nc]);
    let mut tmp4 = vec![0.0; no * nc];
    // dy/dθ sample by sample (contiguous), turned into series at the end.
    let nq = no * nc;
    let mut rows = vec![0.0; n * nq];
    let mut dnu = vec![0.0; nq];
    let mut inputs_part = vec![0.0; nn * nc];
    let mut psum = vec![0.0; nn * nu];
    let mut prop = Propagator::new(nn, nu);
    let h = f.dt_s;
    let mut diff = Differencer::new(f.model, feed, f.chosen);
    let nm = models.len();
    let (mut here, mut next, mut mid) =
        (Local::new(nn, nu, nd, no, nm), Local::new(nn, nu, nd, no, nm), Local::new(nn, nu, nd, no, nm));
    local_at(&mut diff, &samples.at.at(0), samples.t_s[0], &models, &mut here)?;
    for k in 0..n {
        let (t_k, at_k) = (samples.t_s[k], samples.at.at(k));
        // dy/dθ at this sample.
        mul_small(&mut dy, &here.c, no, &s, nn, None);
        mul_small(&mut tmp4, &here.d, no, &du_const, nu, None);
        mul_small(&mut wg, &w, nd, &g, n_gust, None);
        for (v, t) in dy.iter_mut().zip(&tmp4) {
            *v += t;
        }
        mul_small(&mut tmp4, &here.dg, no, &wg, nd, None);
        for (v, t) in dy.iter_mut().zip(&tmp4) {
            *v += t;
        }
        for (m, &j) in model_cols.iter().enumerate() {
            for (v, &gm) in dy[j * no..(j + 1) * no].iter_mut().zip(&here.g_theta[m * no..(m + 1) * no]) {
                *v += gm;
            }
        }
        for &(j, p, eps) in &varying {
            du_at(p, eps, t_k, at_k.u, &mut du0);
            for o in 0..no {
                dy[j * no + o] += (0..nu).map(|c| here.d[c * no + o] * du0[c]).sum::<f64>();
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
        mul_small(&mut s_next, &kx, nn, &dnu, no, Some(&s));
        mul_small(&mut g_next, &ks, n_gust, &dnu, no, Some(&g));
        std::mem::swap(&mut s, &mut s_next);
        std::mem::swap(&mut g, &mut g_next);
        let nu_k = samples.nu.row(k);
        for (j, dk) in dks.iter().enumerate() {
            if let Some((dkx, dks)) = dk {
                mul_small(&mut s_next[..nn], dkx, nn, nu_k, no, Some(&s[j * nn..(j + 1) * nn]));
                s[j * nn..(j + 1) * nn].copy_from_slice(&s_next[..nn]);
                mul_small(&mut g_next[..n_gust], dks, n_gust, nu_k, no, Some(&g[j * n_gust..(j + 1) * n_gust]));
                g[j * n_gust..(j + 1) * n_gust].copy_from_slice(&g_next[..n_gust]);
            }
        }
        // On to the next sample, with the mean of the step's ends.
        local_at(&mut diff, &samples.at.at(k + 1), samples.t_s[k + 1], &models, &mut next)?;
        local_at(&mut diff, &samples.mid.at(k), t_k + 0.5 * h, &models, &mut mid)?;
        prop.update(&mid.a, &mid.b, h);
        // The forcing held over the step: the gust's (B_g W G⁺) and the coefficients'.
        mul_small(&mut wg, &w, nd, &g, n_gust, None);
        mul_small(&mut fg, &mid.bg, nn, &wg, nd, None);
        for (m, &j) in model_cols.iter().enumerate() {
            for (v, &a) in fg[j * nn..(j + 1) * nn].iter_mut().zip(&mid.f_theta[m * nn..(m + 1) * nn]) {
                *v += a;
            }
        }
        for (e, v) in psum.iter_mut().enumerate() {
            *v = prop.p0[e] + prop.pm[e] + prop.p1[e];
        }
        mul_small(&mut inputs_part, &psum, nn, &du_const, nu, None);
        mul_small(&mut s_next, &prop.q, nn, &fg, nn, Some(&inputs_part));
        mul_small(&mut inputs_part, &prop.m, nn, &s, nn, Some(&s_next));
        std::mem::swap(&mut s_next, &mut inputs_part);
        if !varying.is_empty() {
            let u1 = samples.at.u.row(k + 1);
            f.inputs.inputs_at(t_k + 0.5 * h, &mut um);
            for &(j, p, eps) in &varying {
                du_at(p, eps, t_k, at_k.u, &mut du0);
                du_at(p, eps, t_k + 0.5 * h, &um, &mut dum);
                du_at(p, eps, t_k + h, u1, &mut du1);
                for v in [&mut va, &mut vb, &mut vc] {
                    v.fill(0.0);
                }
                add_product(&mut va, &prop.p0, &du0);
                add_product(&mut vb, &prop.pm, &dum);
                add_product(&mut vc, &prop.p1, &du1);
                for (((sv, a), b), c) in s_next[j * nn..(j + 1) * nn].iter_mut().zip(&va).zip(&vb).zip(&vc) {
                    *sv += a + b + c;
                }
            }
        }
        mul_small(&mut g_next, &phi_s, n_gust, &g, n_gust, None);
        std::mem::swap(&mut s, &mut s_next);
        std::mem::swap(&mut g, &mut g_next);
        std::mem::swap(&mut here, &mut next);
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
