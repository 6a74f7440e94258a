//! The hover / forward-flight trade-off front (`uh1h-fit pareto`).
//!
//! Each condition is first fitted alone: its own best fit, whose noise estimate
//! σ*_c per channel measures that condition's cost from then on,
//! `price_c(θ) = mean over c's rows of (r / σ*_c)²`, which is 1 at the
//! condition's own optimum.  The price of one model for a condition is its price
//! at a compromise.
//!
//! The front is traced with the fit's own bounded Levenberg-Marquardt solver on
//! the weighted sum `w·price_hover + (1 − w)·price_forward`, `w` from 0 (all
//! forward flight) to 1 (all hover), each point warm-started from its
//! neighbour.  A weighted sum reaches only the convex part of a front; where two
//! neighbouring points leave a gap (more than twice the median step along the
//! front), ε-constraint points fill it: the hover price minimised with the
//! forward price at most ε, between the two, by a quadratic penalty on the
//! excess added to the least-squares problem as one more row, stiffened in
//! stages.  Gauss-
//! Newton does not see the penalty's curvature through the price (the price is
//! itself a sum of squares), so such a point may stop short of its bound: it is
//! then reported as not converged, with the prices it reached.  A gap where the
//! front only bends sharply is refined by the weighted sum at the middle weight
//! instead.  The front's ends are the two separate fits, with the other
//! condition's own maneuver parameters (initial states, control offsets,
//! per-maneuver biases) fitted to its maneuvers with everything else held.
//! An end whose coefficients cannot fly the other condition's maneuvers at all
//! (its trim or its flight fails: a condition fitted alone leaves the terms it
//! cannot see where they may be, and a hover fit's model may have no level trim
//! at 60 kt) is reported as such, its price for that condition infinite; the
//! gap beside it is refined by the weighted sum from the neighbour that flies.
//! Every point reports whether its fit converged.

use nalgebra::DVector;

use crate::coeffs::Coefficients;
use crate::fit::error::FitError;
use crate::fit::params::ParamKind;
use crate::fit::problem::OutputErrorProblem;
use crate::fit::result::FitResult;
use crate::fit::spec::FitSpec;
use crate::lsq::jacobian::{BlockJacobian, Difference};
use crate::lsq::noise::NoiseModel;
use crate::lsq::solver::{BoundedLm, LeastSquaresProblem, Outcome};
use crate::record::FlightRecord;
use crate::record::maneuver::{Condition, Maneuver};
use crate::system::Model;

/// The forward rows' weight in an ε-constraint point's objective (the penalty
/// holds their price; a little weight keeps their own parameters fitted).
const EPSILON_OTHER_WEIGHT: f64 = 0.01;

/// One point of the front.
#[derive(Debug, Clone)]
pub struct ParetoPoint {
    /// The hover weight of the weighted sum (for an ε-constraint point: that of
    /// the neighbours' midpoint, for orientation).
    pub weight_hover: f64,
    /// The bound on the forward price, for an ε-constraint point.
    pub epsilon: Option<f64>,
    /// The conditions' prices at the point (1: as good as that condition fitted alone).
    pub price_hover: f64,
    pub price_forward: f64,
    /// Each coefficient's value at the point (label, value).
    pub coefficients: Vec<(String, f64)>,
    /// Part 60 step-response checks passed / checked, per condition group.
    pub part60_hover: (usize, usize),
    pub part60_forward: (usize, usize),
    pub converged: bool,
    pub termination: &'static str,
    pub iterations: u64,
    /// Another point of the front is at least as good for both conditions and
    /// better for one (an end whose own fit left a coefficient it cannot see
    /// where the other condition pays for it, say).
    pub dominated: bool,
    /// Why the point's coefficients cannot fly one condition's maneuvers (its
    /// trim or its flight fails), whose price is then infinite: a hover fit
    /// alone leaves the forward-flight terms to a record that cannot see them,
    /// and the model it gives may not trim at 60 kt.
    pub unflown: Option<String>,
}

impl ParetoPoint {
    /// The condition whose maneuvers the point cannot fly, if any.
    pub fn unflown_condition<'a>(&self, forward_name: &'a str) -> Option<&'a str> {
        self.unflown.as_ref()?;
        Some(if self.price_hover.is_finite() { forward_name } else { "hover" })
    }
}

/// The front, ordered from all-forward to all-hover; its separate fits' sets
/// are `S`s.
#[derive(Debug, Clone)]
pub struct Front<S = Coefficients> {
    /// The forward-flight conditions' name (`60kt`, or `60kt+90kt`).
    pub forward_name: String,
    pub points: Vec<ParetoPoint>,
    /// Each condition fitted alone.
    pub hover_alone: Box<FitResult<S>>,
    pub forward_alone: Box<FitResult<S>>,
    /// The knee: the point nearest the utopia point (1, 1) in prices.
    pub knee: usize,
}

impl<S> Front<S> {
    /// The coefficients that move along the front by more than three of their
    /// standard errors (the larger of the two separate fits'): those the
    /// conditions fight over, largest move first (label, move in s.e.).
    pub fn contested(&self) -> Vec<(String, f64)> {
        let se = |r: &FitResult<S>, l: &str| r.coefficients().find(|p| p.label == l).map_or(f64::NAN, |p| p.std_error);
        let mut out = Vec::new();
        let Some(first) = self.points.first() else { return out };
        for (label, _) in &first.coefficients {
            let vals: Vec<f64> =
                self.points.iter().filter_map(|p| p.coefficients.iter().find(|c| &c.0 == label).map(|c| c.1)).collect();
            let span = vals.iter().cloned().fold(f64::NEG_INFINITY, f64::max)
                - vals.iter().cloned().fold(f64::INFINITY, f64::min);
            let s = se(&self.hover_alone, label).max(se(&self.forward_alone, label));
            let z = span / s;
            if z.is_finite() && z > 3.0 {
                out.push((label.clone(), z));
            }
        }
        out.sort_by(|a, b| b.1.total_cmp(&a.1));
        out
    }
}

/// The trade-off problem: the fit's problem over every maneuver, with each
/// condition's rows weighted by its own noise, and (for an ε-constraint point)
/// one row more, the penalty on the forward price's excess over ε.
struct Traded<'a, M: Model> {
    inner: &'a OutputErrorProblem<M>,
    /// Per data row: hover (0) or forward (1).
    group: Vec<usize>,
    /// Every row's output channel (the problem's, kept: the penalty asks per evaluation).
    channels: Vec<Option<usize>>,
    /// The weights of each group's channels, 1/σ* (model units).
    weights: [Vec<f64>; 2],
    /// (ε, the forward price held, and √ρ of the penalty), for an ε-constraint point.
    constraint: Option<(f64, f64)>,
    /// Parameters held at these values (the front's ends: a condition's own fit,
    /// with only the other condition's maneuvers' parameters free).
    pinned: Option<(Vec<bool>, DVector<f64>)>,
}

impl<'a, M: Model> Traded<'a, M> {
    /// The weighted sum of `inner`'s two conditions (rows grouped by
    /// [`row_groups`]) with each condition's channel weights, no ε-constraint
    /// and nothing pinned.
    fn new(inner: &'a OutputErrorProblem<M>, weights: [Vec<f64>; 2]) -> Self {
        Traded {
            inner,
            group: row_groups(inner),
            channels: inner.row_channels(),
            weights,
            constraint: None,
            pinned: None,
        }
    }

    /// The price of group `g` (0 hover, 1 forward) at residuals `r`.
    fn price(&self, g: usize, r: &DVector<f64>) -> f64 {
        let (mut sum, mut n) = (0.0, 0usize);
        for (i, ch) in self.channels.iter().enumerate().take(self.inner.n_data_rows) {
            if let Some(c) = ch
                && self.group[i] == g
            {
                sum += (self.weights[g][*c] * r[i]).powi(2);
                n += 1;
            }
        }
        if n > 0 { sum / n as f64 } else { f64::NAN }
    }

    fn rows_of(&self, g: usize) -> usize {
        self.group.iter().filter(|&&x| x == g).count().max(1)
    }

    /// The noise model of the weighted sum with hover weight `w` (row groups:
    /// condition × channel; the penalty row, a prior-like row of weight 1).
    fn noise(&self, w: f64) -> NoiseModel {
        let n_out = self.inner.outputs.len();
        let mut rows: Vec<Option<usize>> = self
            .channels
            .iter()
            .enumerate()
            .map(|(i, c)| c.map(|c| if i < self.group.len() { self.group[i] * n_out + c } else { c }))
            .collect();
        if self.constraint.is_some() {
            rows.push(None);
        }
        // Weights of √(N/N_g) make each group's sum its price times the number of
        // rows N of both, so that w trades price for price while the information
        // keeps the scale of the record's (the solver's step test reads its steps
        // in standard errors).
        let (nh, nf) = (self.rows_of(0) as f64, self.rows_of(1) as f64);
        let n = nh + nf;
        let mut weights = Vec::with_capacity(2 * n_out);
        weights.extend(self.weights[0].iter().map(|x| x * (w * n / nh).sqrt()));
        weights.extend(self.weights[1].iter().map(|x| x * ((1.0 - w) * n / nf).sqrt()));
        NoiseModel::new(rows, weights, false)
    }
}

impl<M: Model> LeastSquaresProblem for Traded<'_, M> {
    type Error = FitError;

    fn bounds(&self) -> (DVector<f64>, DVector<f64>) {
        let (mut lo, mut hi) = self.inner.bounds();
        if let Some((pinned, at)) = &self.pinned {
            for (k, &p) in pinned.iter().enumerate() {
                if p {
                    lo[k] = at[k];
                    hi[k] = at[k];
                }
            }
        }
        (lo, hi)
    }
    fn scales(&self) -> DVector<f64> {
        self.inner.scales()
    }
    fn step_tested(&self) -> Vec<bool> {
        self.inner.step_tested()
    }
    fn exact_params(&self) -> Vec<bool> {
        self.inner.exact_params()
    }
    fn simulations(&self) -> u64 {
        self.inner.simulations()
    }

    fn residuals(&self, theta: &DVector<f64>) -> Result<DVector<f64>, FitError> {
        let r = self.inner.residuals(theta)?;
        let Some((eps, sqrt_rho)) = self.constraint else { return Ok(r) };
        // A penalty on the excess only: the bound is an upper one.
        let excess = (self.price(1, &r) - eps).max(0.0);
        let mut out = DVector::zeros(r.len() + 1);
        out.rows_mut(0, r.len()).copy_from(&r);
        out[r.len()] = -sqrt_rho * excess;
        Ok(out)
    }

    fn sensitivities(&self, theta: &DVector<f64>, difference: Difference) -> Result<BlockJacobian, FitError> {
        // At the front's ends the held parameters' columns are not computed: the
        // solver would hold them anyway (it moves no parameter without a column),
        // and most of the passes, those of the condition whose fit is held, go
        // (the suite checks these columns against the full pass's, bit for bit).
        let mut j = match &self.pinned {
            Some((pinned, _)) => self.inner.jacobian_holding(theta, difference, pinned)?,
            None => self.inner.sensitivities(theta, difference)?,
        };
        let Some((eps, sqrt_rho)) = self.constraint else { return Ok(j) };
        let r = self.inner.residuals(theta)?;
        let row = self.inner.n_rows();
        if self.price(1, &r) <= eps {
            return Ok(j);
        }
        // The penalty row is −√ρ·(price_f − ε); as a "prediction" its sensitivity
        // is √ρ·∂price_f/∂θ = −√ρ·(2/N_f) Σ w² r dy/dθ over the forward rows.
        let channels = &self.channels;
        let nf = self.rows_of(1) as f64;
        let mut grad = vec![0.0; self.inner.n_params()];
        for blk in &j.blocks {
            for local in 0..blk.j.nrows() {
                let i = blk.first_row + local;
                let (Some(c), 1) = (channels[i], self.group[i]) else { continue };
                let wr = self.weights[1][c].powi(2) * r[i];
                for (k, &p) in blk.cols.iter().enumerate() {
                    grad[p] += wr * blk.j[(local, k)];
                }
            }
        }
        for (p, g) in grad.into_iter().enumerate() {
            if g != 0.0 {
                j.priors.push((row, p, -sqrt_rho * 2.0 / nf * g));
            }
        }
        Ok(j)
    }
}

/// Solve `problem` with fixed row weights `noise` from `theta`.
fn solve<M: Model>(
    problem: &Traded<'_, M>,
    noise: NoiseModel,
    theta: &DVector<f64>,
    max_iters: u64,
) -> Result<(DVector<f64>, Outcome, u64), FitError> {
    let mut solver = BoundedLm::new(problem, noise);
    if problem.constraint.is_some() {
        // A penalty row is a stiff rank-one term: let the damping grow further
        // before a step is given up.
        solver.tol.max_lambda_increases = 10;
    }
    crate::lsq::solve::solve_with(problem, solver, theta, max_iters)
}

/// [`solve`], restarted (with the damping reset) while a restart still lowers
/// the cost by more than 1e-5 of it, at most three times: warm-started from a
/// neighbouring weight, the damped steps can crawl along the valley of the
/// weight trade until each passes the step test; a fresh start takes the
/// Gauss-Newton step there.
fn solve_settled<M: Model>(
    problem: &Traded<'_, M>,
    w: f64,
    theta: &DVector<f64>,
    max_iters: u64,
) -> Result<(DVector<f64>, Outcome, u64), FitError> {
    let noise = problem.noise(w);
    let cost = |t: &DVector<f64>| -> Result<f64, FitError> { Ok(noise.cost(&problem.residuals(t)?)) };
    let (mut t, mut outcome, mut iterations) = solve(problem, problem.noise(w), theta, max_iters)?;
    let mut c = cost(&t)?;
    for _ in 0..3 {
        if !outcome.converged() {
            break;
        }
        let (t2, o2, it2) = solve(problem, problem.noise(w), &t, max_iters)?;
        let c2 = cost(&t2)?;
        iterations += it2;
        let gain = (c - c2) / c.max(1e-300);
        if c2 < c {
            t = t2;
            outcome = o2;
            c = c2;
        }
        if gain < 1e-5 {
            break;
        }
    }
    Ok((t, outcome, iterations))
}

/// Relative tolerance on the forward price at an ε-constraint point.
pub const EPSILON_TOLERANCE: f64 = 0.01;

/// Minimise the hover price with the forward price at most `eps`: a quadratic
/// penalty on the excess, ρ raised tenfold per stage from about the hover cost's
/// own size, each stage warm-started from the last; the point's outcome is the
/// last stage's, and `Stalled` if the bound is exceeded by more than
/// [`EPSILON_TOLERANCE`].
fn epsilon_point<M: Model>(
    traded: &mut Traded<'_, M>,
    from: &DVector<f64>,
    eps: f64,
    max_iters: u64,
) -> Result<(DVector<f64>, Outcome, u64), FitError> {
    let w = 1.0 - EPSILON_OTHER_WEIGHT;
    let r0 = traded.inner.residuals(from)?;
    let excess0 = (traded.price(1, &r0) - eps).abs().max(1e-3 * eps);
    // The data cost is N/2 times the weighted prices (see `Traded::noise`).
    let n = (traded.rows_of(0) + traded.rows_of(1)) as f64;
    let mut rho = (n * w * traded.price(0, &r0) / (excess0 * excess0)).clamp(1e-3, 1e12);
    let (mut theta, mut outcome, mut iterations) = (from.clone(), Outcome::Stalled, 0);
    for _ in 0..5 {
        traded.constraint = Some((eps, rho.sqrt()));
        let (t, o, it) = solve(traded, traded.noise(w), &theta, max_iters)?;
        theta = t;
        outcome = o;
        iterations += it;
        let r = traded.inner.residuals(&theta)?;
        if traded.price(1, &r) <= (1.0 + EPSILON_TOLERANCE) * eps && o.converged() {
            break;
        }
        rho *= 10.0;
    }
    let r = traded.inner.residuals(&theta)?;
    traded.constraint = None;
    if traded.price(1, &r) > (1.0 + EPSILON_TOLERANCE) * eps {
        outcome = Outcome::Stalled;
    }
    Ok((theta, outcome, iterations))
}

/// The weights 1/σ* (model units) of a separate fit's noise estimate.
fn weights_of<S>(r: &FitResult<S>, outputs: &[crate::record::channels::Channel]) -> Vec<f64> {
    outputs
        .iter()
        .map(|c| {
            let k = r.outputs.iter().position(|o| o == c);
            k.map_or(1.0, |k| c.record_per_model() / r.noise_sigma[k])
        })
        .collect()
}

/// Each data row's condition group: 0 hover, 1 forward flight.
fn row_groups<M: Model>(problem: &OutputErrorProblem<M>) -> Vec<usize> {
    let mut group = vec![0usize; problem.n_data_rows];
    for b in &problem.blocks {
        let g = usize::from(!problem.maneuvers[b.maneuver].maneuver.condition.is_hover());
        for i in 0..b.samples.len() {
            group[b.first_row + i] = g;
        }
    }
    group
}

/// Why `theta` cannot fly `problem`'s maneuvers (a trim, a flight or the model
/// itself fails: the message with its causes), `None` if it flies them all;
/// any other error is the caller's.
fn unflyable<M: Model>(problem: &OutputErrorProblem<M>, theta: &DVector<f64>) -> Result<Option<String>, FitError> {
    match problem.residuals(theta) {
        Ok(_) => Ok(None),
        Err(e) => e.unflown().map(Some).ok_or(e),
    }
}

/// The first of `starts` that flies every maneuver, if any.
fn first_flyable<M: Model>(
    problem: &OutputErrorProblem<M>,
    starts: &[&DVector<f64>],
) -> Result<Option<DVector<f64>>, FitError> {
    for &t in starts {
        if unflyable(problem, t)?.is_none() {
            return Ok(Some(t.clone()));
        }
    }
    Ok(None)
}

/// A front's end whose coefficients cannot fly the other condition's maneuvers
/// (`other`: 0 hover, 1 forward; `why`, what failed): its own condition's price
/// and Part 60 checks from its own maneuvers alone, the other's price infinite.
fn unflown_point<M: Model>(
    traded: &Traded<'_, M>,
    theta: &DVector<f64>,
    w: f64,
    other: usize,
    why: String,
) -> Result<ParetoPoint, FitError> {
    let own = 1 - other;
    let (mut sum, mut rows, mut p60) = (0.0, 0usize, (0usize, 0usize));
    for (mi, md) in traded.inner.maneuvers.iter().enumerate() {
        if usize::from(!md.maneuver.condition.is_hover()) != own {
            continue;
        }
        let model = traded.inner.model_for(theta, mi)?;
        let y = traded.inner.predict_maneuver(&model, theta, mi)?;
        for b in traded.inner.blocks.iter().filter(|b| b.maneuver == mi) {
            let z = &md.measured[b.output];
            for &k in &b.samples {
                sum += (traded.weights[own][b.output] * (z[k] - y[b.output][k])).powi(2);
                rows += 1;
            }
        }
        for (oi, ch) in traded.inner.outputs.iter().enumerate() {
            for c in crate::fit::result::channel_fit(md, oi, *ch, &y[oi]).part60 {
                p60.1 += 1;
                p60.0 += usize::from(c.pass);
            }
        }
    }
    let own_price = if rows > 0 { sum / rows as f64 } else { f64::NAN };
    let (price_hover, price_forward) = if own == 0 { (own_price, f64::INFINITY) } else { (f64::INFINITY, own_price) };
    let (part60_hover, part60_forward) = if own == 0 { (p60, (0, 0)) } else { ((0, 0), p60) };
    Ok(ParetoPoint {
        weight_hover: w,
        epsilon: None,
        price_hover,
        price_forward,
        coefficients: crate::fit::run::coefficient_values(&traded.inner.params, theta),
        part60_hover,
        part60_forward,
        converged: false,
        termination: "cannot fly the other condition's maneuvers",
        iterations: 0,
        dominated: false,
        unflown: Some(why),
    })
}

/// The forward-flight conditions of the maneuvers `spec` selects of `record`'s
/// (sorted), an error unless hover is among them too: a front needs both.
pub fn forward_conditions(
    record: &FlightRecord,
    maneuvers: &[Maneuver],
    spec: &FitSpec,
) -> Result<Vec<Condition>, FitError> {
    let selected = crate::fit::run::select(maneuvers, spec);
    let mut forward: Vec<Condition> =
        selected.iter().filter(|m| m.condition.is_forward()).map(|m| m.condition).collect();
    forward.sort();
    forward.dedup();
    let has_hover = selected.iter().any(|m| m.condition.is_hover());
    if !has_hover || forward.is_empty() {
        let found = if has_hover {
            "hover".into()
        } else {
            forward.iter().map(|c| c.to_string()).collect::<Vec<_>>().join(", ")
        };
        return Err(FitError::OneCondition { record: record.source.clone(), found });
    }
    Ok(forward)
}

/// Trace the front of `record`'s maneuvers by `spec` from `base` with `n_points`
/// weights (at least 3), calling `progress(what)` before each fit.
// Long: The front's stages in order (the two ends, the swept points, the gaps' refinements), sharing the warm starts.
#[allow(clippy::too_many_lines)]
pub fn front<M: Model>(
    record: &FlightRecord,
    maneuvers: &[Maneuver],
    model: &M,
    base: &M::Set,
    spec: &FitSpec,
    n_points: usize,
    mut progress: impl FnMut(&str),
) -> Result<Front<M::Set>, FitError> {
    if !spec.options.method.is_output_error() {
        return Err(FitError::Refused {
            what: "trade-off front".into(),
            detail: format!(
                "the front is traced by output error; the spec {} asks for `method = \"{}\"`",
                spec.origin,
                spec.options.method.name()
            ),
        });
    }
    let selected: Vec<Maneuver> = crate::fit::run::select(maneuvers, spec).into_iter().cloned().collect();
    let forward = forward_conditions(record, maneuvers, spec)?;
    let names = |cs: &[Condition], sep: &str| cs.iter().map(|c| c.to_string()).collect::<Vec<_>>().join(sep);
    let alone = |conditions: Vec<Condition>, what: &str, progress: &mut dyn FnMut(&str)| {
        progress(what);
        let mut s = spec.clone();
        s.maneuvers.conditions = conditions;
        crate::fit::run::run(record, &selected, model, base, &s, Vec::new())
    };
    let hover = alone(vec![Condition::Hover], "hover alone", &mut progress)?;
    let fwd = alone(forward.clone(), &format!("{} alone", names(&forward, "+")), &mut progress)?;
    // The front's coefficients: those either condition can see.
    let dropped_by = |r: &FitResult<M::Set>| -> Vec<String> {
        r.parameters
            .iter()
            .filter(|p| p.status == crate::fit::result::ParamStatus::InsensitiveFixed)
            .map(|p| p.label.clone())
            .collect()
    };
    let (dh, df) = (dropped_by(&hover), dropped_by(&fwd));
    let mut fit_spec = spec.clone();
    fit_spec.free.retain(|f| !(dh.contains(&f.name) && df.contains(&f.name)));
    let problem = OutputErrorProblem::new(record, &selected, model.clone(), base.clone(), &fit_spec)?;
    let weights = [weights_of(&hover, &problem.outputs), weights_of(&fwd, &problem.outputs)];
    // Start from the forward fit, each maneuver's nuisance from its own condition's fit.
    let mut theta = problem.initial();
    for (k, p) in problem.params.iter().enumerate() {
        let from = |r: &FitResult<M::Set>| r.parameters.iter().find(|q| q.label == p.label).map(|q| q.estimate);
        let own = if p.kind.is_model() { from(&fwd) } else { from(&fwd).or_else(|| from(&hover)) };
        if let Some(v) = own.or_else(|| from(&hover)) {
            theta[k] = v.clamp(p.lower, p.upper);
        }
    }
    let max_iters = spec.options.max_iterations;
    let mut traded = Traded::new(&problem, weights);
    let point = |traded: &Traded<'_, M>, theta: &DVector<f64>, w: f64, eps: Option<f64>, outcome: Outcome, it: u64| {
        let r = traded.inner.residuals(theta)?;
        let y = traded.inner.predict_all(theta)?;
        let mut p60 = [(0usize, 0usize); 2];
        for (mi, md) in traded.inner.maneuvers.iter().enumerate() {
            let g = usize::from(!md.maneuver.condition.is_hover());
            for (oi, ch) in traded.inner.outputs.iter().enumerate() {
                for c in crate::fit::result::channel_fit(md, oi, *ch, &y[mi][oi]).part60 {
                    p60[g].1 += 1;
                    p60[g].0 += usize::from(c.pass);
                }
            }
        }
        Ok::<_, FitError>(ParetoPoint {
            weight_hover: w,
            epsilon: eps,
            price_hover: traded.price(0, &r),
            price_forward: traded.price(1, &r),
            coefficients: crate::fit::run::coefficient_values(&traded.inner.params, theta),
            part60_hover: p60[0],
            part60_forward: p60[1],
            converged: outcome.converged(),
            termination: outcome.text(),
            iterations: it,
            dominated: false,
            unflown: None,
        })
    };
    let n = n_points.max(3);
    let mut points = Vec::with_capacity(n);
    let mut thetas: Vec<DVector<f64>> = Vec::with_capacity(n);
    // The ends: each condition's own fit, the other condition's maneuvers'
    // parameters (initial states, offsets, biases of their own) fitted to them
    // with its coefficients held, so that its price is that of the other
    // condition's model.  In between, the weighted sums.
    let own_of = |k: usize, g: usize| {
        let p = &problem.params[k];
        let m = match p.kind {
            ParamKind::InitialCondition { maneuver, .. } | ParamKind::ControlOffset { maneuver, .. } => Some(maneuver),
            ParamKind::Bias { maneuver, .. } => maneuver,
            _ => None,
        };
        m.is_some_and(|m| usize::from(!problem.maneuvers[m].maneuver.condition.is_hover()) == g)
    };
    let theta_seed = theta.clone();
    let seeded = |r: &FitResult<M::Set>, other: &FitResult<M::Set>| {
        DVector::from_iterator(
            problem.params.len(),
            problem.params.iter().enumerate().map(|(k, p)| {
                let from = |r: &FitResult<M::Set>| r.parameters.iter().find(|q| q.label == p.label).map(|q| q.estimate);
                from(r).or_else(|| from(other)).unwrap_or(theta_seed[k]).clamp(p.lower, p.upper)
            }),
        )
    };
    for k in 0..n {
        crate::interrupt::check()?;
        let w = k as f64 / (n - 1) as f64;
        progress(&format!("point {}/{n}, hover weight {w:.3}", k + 1));
        let end = if k == 0 {
            Some((&fwd, &hover, 0usize))
        } else if k == n - 1 {
            Some((&hover, &fwd, 1))
        } else {
            None
        };
        let (t, outcome, it) = match end {
            Some((own, other, other_group)) => {
                // The other condition's own parameters free, everything else held.
                let at = seeded(own, other);
                if let Some(why) = unflyable(&problem, &at)? {
                    progress(&format!("point {}/{n}: the model cannot fly the other condition's maneuvers", k + 1));
                    points.push(unflown_point(&traded, &at, w, other_group, why)?);
                    thetas.push(at);
                    continue;
                }
                let pinned: Vec<bool> = (0..problem.params.len()).map(|k| !own_of(k, other_group)).collect();
                traded.pinned = Some((pinned, at.clone()));
                let solved = solve(&traded, traded.noise(0.5), &at, max_iters);
                traded.pinned = None;
                solved?
            }
            None => {
                // From the last point; after an end that could not be flown, from
                // the other end's coefficients, or midway between the two.
                let (a, b) = (seeded(&fwd, &hover), seeded(&hover, &fwd));
                let mid = 0.5 * (&a + &b);
                let Some(start) = first_flyable(&problem, &[&theta, &b, &mid, &a])? else {
                    progress(&format!("point {}/{n}: no start flies every maneuver; left out", k + 1));
                    continue;
                };
                solve_settled(&traded, w, &start, max_iters)?
            }
        };
        points.push(point(&traded, &t, w, None, outcome, it)?);
        thetas.push(t.clone());
        theta = t;
    }
    // Gaps the weighted sum jumped: fill them with ε-constraint points.
    let dist = |a: &ParetoPoint, b: &ParetoPoint| {
        ((a.price_hover - b.price_hover).powi(2) + (a.price_forward - b.price_forward).powi(2)).sqrt()
    };
    let mut steps: Vec<f64> = points.windows(2).map(|w| dist(&w[0], &w[1])).collect();
    steps.sort_by(f64::total_cmp);
    let median = steps.get(steps.len() / 2).copied().unwrap_or(0.0);
    let gaps: Vec<usize> = (0..points.len() - 1).filter(|&i| dist(&points[i], &points[i + 1]) > 2.0 * median).collect();
    let mut extra = Vec::new();
    for i in gaps {
        let (a, b) = (&points[i], &points[i + 1]);
        let w = 0.5 * (a.weight_hover + b.weight_hover);
        // A gap where the front only bends sharply is refined by the weighted sum
        // at the middle weight; where that lands on one side (the weighted sum
        // jumps a non-convex stretch), an ε-constraint point fills it.
        // Started between the neighbours, every parameter (their nuisance
        // parameters too: those of the last point swept, an end, fit the other
        // condition's maneuvers to the other condition's model); on the sample
        // record this takes the three refinements 12 iterations for 26 (the
        // ε-constraint point 5 for 7).
        // Next to an end that cannot fly the other condition, from the neighbour
        // that can, and no ε-constraint point: the other price has no bound to
        // halve.
        let toward_unflown = a.unflown.is_some() || b.unflown.is_some();
        let midpoint = 0.5 * (&thetas[i] + &thetas[i + 1]);
        let starts: Vec<&DVector<f64>> = match (a.unflown.is_some(), b.unflown.is_some()) {
            (true, true) => continue,
            (true, false) => vec![&thetas[i + 1]],
            (false, true) => vec![&thetas[i]],
            (false, false) => vec![&midpoint, &thetas[i], &thetas[i + 1]],
        };
        let Some(start) = first_flyable(&problem, &starts)? else { continue };
        progress(&format!("refining the gap between hover weights {:.3} and {:.3}", a.weight_hover, b.weight_hover));
        let (t, outcome, it) = solve_settled(&traded, w, &start, max_iters)?;
        let mid = point(&traded, &t, w, None, outcome, it)?;
        if toward_unflown {
            extra.push(mid);
            continue;
        }
        let span = b.price_forward - a.price_forward;
        let f = (mid.price_forward - a.price_forward) / span;
        if f.is_finite() && (0.1..=0.9).contains(&f) {
            extra.push(mid);
            continue;
        }
        let eps = 0.5 * (a.price_forward + b.price_forward);
        progress(&format!("ε-constraint point, {} price ≤ {eps:.3}", names(&forward, "+")));
        let (t, outcome, it) = epsilon_point(&mut traded, &start, eps, max_iters)?;
        extra.push(point(&traded, &t, w, Some(eps), outcome, it)?);
    }
    points.extend(extra);
    points
        .sort_by(|a, b| a.weight_hover.total_cmp(&b.weight_hover).then(a.epsilon.is_some().cmp(&b.epsilon.is_some())));
    let prices: Vec<(f64, f64)> = points.iter().map(|p| (p.price_hover, p.price_forward)).collect();
    for (k, p) in points.iter_mut().enumerate() {
        let (h, f) = prices[k];
        p.dominated = prices
            .iter()
            .enumerate()
            .any(|(j, &(h2, f2))| j != k && h2 <= h && f2 <= f && (h2 < h - 1e-9 || f2 < f - 1e-9));
    }
    let knee = (0..points.len())
        .filter(|&k| !points[k].dominated && points[k].unflown.is_none())
        .min_by(|&a, &b| {
            let d = |p: &ParetoPoint| (p.price_hover - 1.0).hypot(p.price_forward - 1.0);
            d(&points[a]).total_cmp(&d(&points[b]))
        })
        .unwrap_or(0);
    Ok(Front {
        forward_name: names(&forward, "+"),
        points,
        hover_alone: Box::new(hover),
        forward_alone: Box::new(fwd),
        knee,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::synth::{Plan, SynthOptions, generate};

    /// The default plan flown by `truth` at `seed`, read back, and its two
    /// maneuvers whose names start with `names` (one 60 kt, one hover).
    fn flown(truth: &Coefficients, seed: u64, names: [&str; 2]) -> (FlightRecord, Vec<Maneuver>) {
        let s = generate(truth, &Plan::default_plan().unwrap(), &SynthOptions::new(seed)).unwrap();
        let bytes = crate::record::export::to_mcap(&s.streams, &s.metadata, &s.markers).unwrap();
        let record =
            crate::ingest::read_bytes(bytes, crate::ingest::Format::Mcap, "t.mcap", &Default::default()).unwrap();
        let maneuvers: Vec<Maneuver> = crate::record::maneuver::detect(&record)
            .into_iter()
            .filter(|m| names.iter().any(|n| m.name.starts_with(n)))
            .collect();
        assert_eq!(maneuvers.len(), 2);
        (record, maneuvers)
    }

    /// The penalty row's sensitivities are those of its residual: checked against
    /// central differences of the residual itself, at a point where it binds.
    #[test]
    fn the_penalty_row_has_the_sensitivities_of_its_residual() {
        // A truth whose tail-rotor damping differs between the conditions.
        let truth = Coefficients::baseline()
            .unwrap()
            .with_schedule(crate::coeffs::Schedule::new("tail_rotor.T4", vec![0.0, 60.0], vec![12.0, 17.5]).unwrap())
            .unwrap();
        let (record, maneuvers) = flown(&truth, 3, ["m03-", "m07-"]);
        let spec = FitSpec::from_toml_str(
            // (finite differences of whole simulations: the check is of the
            // penalty row's chain rule, not of the sensitivities' accuracy)
            "[fit]\noutputs = [\"p_rad_s\", \"r_rad_s\", \"phi_rad\"]\nsensitivities = \"differences\"\n[[free]]\nname = \"tail_rotor.T4\"\nmin = 3.0\nmax = 60.0\n[initial_conditions]\nfree = [\"r_rad_s\"]\n",
            "t",
        )
        .unwrap();
        let mut base = Coefficients::baseline().unwrap();
        base.set_scalar("tail_rotor.T4", 14.0).unwrap();
        let problem =
            OutputErrorProblem::new(&record, &maneuvers, crate::tm73254::Tm73254::for_record(&record), base, &spec)
                .unwrap();
        let n_out = problem.outputs.len();
        let traded =
            Traded { constraint: Some((0.5, 30.0)), ..Traded::new(&problem, [vec![100.0; n_out], vec![100.0; n_out]]) };
        let theta = problem.initial();
        let row = problem.n_rows();
        // The penalty binds here (else its row is empty and there is nothing to check).
        let r = problem.residuals(&theta).unwrap();
        assert!(traded.price(1, &r) > 0.5, "forward price {}", traded.price(1, &r));
        let j = traded.sensitivities(&theta, Difference::Central).unwrap();
        assert!(j.priors.iter().filter(|e| e.0 == row && e.2 != 0.0).count() >= 2, "the penalty row has entries");
        for (k, p) in problem.params.iter().enumerate() {
            let h = 10.0 * p.step.max(1e-6);
            let (mut hi, mut lo) = (theta.clone(), theta.clone());
            hi[k] += h;
            lo[k] -= h;
            // "prediction" = −residual of the penalty row
            let fd = -(traded.residuals(&hi).unwrap()[row] - traded.residuals(&lo).unwrap()[row]) / (2.0 * h);
            let got: f64 = j.priors.iter().filter(|e| e.0 == row && e.1 == k).map(|e| e.2).sum();
            assert!((got - fd).abs() <= 1e-3 * fd.abs().max(1e-6), "{}: {got} vs central difference {fd}", p.label);
        }
    }

    /// An end whose coefficients cannot trim at the other condition (a hover fit
    /// alone may leave `fuselage.M1` where 60 kt has no level trim: between
    /// about 4.5 and 6.5 the model's does not exist) is a point of its own: what
    /// failed named, its own condition's price and Part 60 checks from its own
    /// maneuvers (the same numbers as the whole problem's where every maneuver
    /// flies), the other price infinite; and the first start that flies is
    /// found.
    #[test]
    fn coefficients_that_cannot_trim_the_other_condition_make_an_unflown_end() {
        let truth = Coefficients::baseline().unwrap();
        let (record, maneuvers) = flown(&truth, 5, ["m01-", "m05-"]);
        let spec = FitSpec::from_toml_str(
            "[fit]\noutputs = [\"q_rad_s\", \"theta_rad\", \"az_m_s2\"]\n[[free]]\nname = \"fuselage.M1\"\nmin = 0.0\nmax = 20.0\n",
            "t",
        )
        .unwrap();
        let problem =
            OutputErrorProblem::new(&record, &maneuvers, crate::tm73254::Tm73254::for_record(&record), truth, &spec)
                .unwrap();
        let n_out = problem.outputs.len();
        let traded = Traded::new(&problem, [vec![50.0; n_out], vec![80.0; n_out]]);
        let flies = problem.initial();
        let k = problem.params.iter().position(|p| p.label == "fuselage.M1").unwrap();
        let mut fails = flies.clone();
        fails[k] = 5.0;
        assert_eq!(unflyable(&problem, &flies).unwrap(), None);
        let why = unflyable(&problem, &fails).unwrap().expect("no level trim at 60 kt with M1 = 5");
        assert!(why.contains("m01-") && why.contains("cannot be trimmed"), "{why}");
        assert_eq!(first_flyable(&problem, &[&fails, &flies]).unwrap(), Some(flies.clone()));
        assert_eq!(first_flyable(&problem, &[&fails]).unwrap(), None);

        let end = unflown_point(&traded, &fails, 1.0, 1, why.clone()).unwrap();
        assert!(end.price_hover.is_finite() && end.price_hover > 0.0, "{end:?}");
        assert_eq!(end.price_forward, f64::INFINITY);
        assert!(end.part60_hover.1 > 0 && end.part60_forward == (0, 0), "{end:?}");
        assert_eq!(end.unflown.as_deref(), Some(why.as_str()));
        assert_eq!(end.unflown_condition("60kt"), Some("60kt"));
        assert!(!end.converged);
        // Where both conditions fly, the own condition's price is the problem's.
        let both = unflown_point(&traded, &flies, 1.0, 1, String::new()).unwrap();
        let r = problem.residuals(&flies).unwrap();
        assert!((both.price_hover - traded.price(0, &r)).abs() <= 1e-12 * traded.price(0, &r), "{both:?}");
        let other = unflown_point(&traded, &flies, 0.0, 0, String::new()).unwrap();
        assert!((other.price_forward - traded.price(1, &r)).abs() <= 1e-12 * traded.price(1, &r), "{other:?}");
        assert_eq!(other.unflown_condition("60kt"), Some("hover"));
    }
}
