//! Sensitivities of a fit's predictions to its parameters, dy/dθ, held block-sparse
//! by maneuver; the weighted normal equations they give; and the one inverse of a
//! symmetric positive semi-definite matrix that the solver and the statistics share.
//!
//! Sensitivities come from the variational equations (one pass per maneuver, in
//! parallel; [`crate::dynamics::variational`]) or, on request and for the
//! filter-error method, from finite differences of the simulation in parallel
//! over parameters and maneuvers.  Forward ones steer the iterations; the
//! statistics take forward variational ones, or central finite differences;
//! those of the biases are exact (a bias moves its channel one for one).

use nalgebra::{DMatrix, DVector};
use rayon::prelude::*;

use super::FitError;
use super::params::ParamKind;
use super::problem::Models;
use super::problem::OutputErrorProblem;
use super::spec::SensitivityMethod;
use crate::dynamics::sim::SampledInputs;
use crate::dynamics::trim::TrimResult;
use crate::dynamics::variational::{Column, InputChange, simulate_sensitivities};
use crate::model::Uh1h;
use crate::state::N_STATES;
use std::sync::atomic::Ordering;

/// Integration steps between refreshes of the model's Jacobians in the
/// variational sensitivities (0.04 s at 100 Hz).  The suite's
/// `variational_sensitivities_match_central_differences_...` holds every
/// column within 1 % of central differences of whole simulations (forward) and
/// 0.5 % (centred); at 8 steps the centred R6 column was 0.65 % off.
pub const VARIATIONAL_REFRESH_STEPS: usize = 4;

/// How `perturbed` inputs differ from `nominal` ones, per unit of a parameter
/// stepped by `eps`: `Some(None)` not at all, `Some(Some(du))` by the same amount
/// at every time, `None` otherwise (a delay, or a change that varies).
fn input_shift(nominal: &SampledInputs, perturbed: &SampledInputs, eps: f64) -> Option<Option<[f64; 4]>> {
    if nominal.delay_s != perturbed.delay_s || nominal.samples.len() != perturbed.samples.len() {
        return None;
    }
    let diff = |a: &crate::state::Controls,
                b: &crate::state::Controls,
                oa: &crate::state::Controls,
                ob: &crate::state::Controls| {
        let (a, b, oa, ob) = (a.to_array(), b.to_array(), oa.to_array(), ob.to_array());
        std::array::from_fn::<f64, 4, _>(|k| (b[k] + ob[k]) - (a[k] + oa[k]))
    };
    let first = match (nominal.samples.first(), perturbed.samples.first()) {
        (Some(a), Some(b)) => diff(a, b, &nominal.offset, &perturbed.offset),
        _ => return Some(None),
    };
    for (a, b) in nominal.samples.iter().zip(&perturbed.samples) {
        let d = diff(a, b, &nominal.offset, &perturbed.offset);
        let scale = a.to_array().iter().map(|v| v.abs()).fold(1.0, f64::max);
        if d.iter().zip(&first).any(|(x, y)| (x - y).abs() > 1e-12 * scale) {
            return None;
        }
    }
    if first.iter().all(|v| *v == 0.0) { Some(None) } else { Some(Some(first.map(|v| v / eps))) }
}

/// Sensitivities dy/dθ held by maneuver: a maneuver's block has a column only for
/// the parameters that move it (its own biases and initial conditions, and every
/// shared one), so per-maneuver parameters cost no dense storage.
#[derive(Debug, Clone)]
pub struct BlockJacobian {
    pub n_params: usize,
    pub blocks: Vec<JacBlock>,
    /// Rows beyond the maneuvers' (priors, penalties): (row, parameter,
    /// d(row)/d(parameter)), the entries of one row consecutive.
    pub priors: Vec<(usize, usize, f64)>,
}

/// The sensitivities of one maneuver's rows.
#[derive(Debug, Clone)]
pub struct JacBlock {
    pub maneuver: usize,
    pub first_row: usize,
    /// Parameter index of each column.
    pub cols: Vec<usize>,
    /// rows × cols.
    pub j: DMatrix<f64>,
}

impl BlockJacobian {
    /// The weighted normal equations: H = JᵀW²J and b = JᵀW²r, with row weights `w`.
    pub fn normal_equations(&self, w: &DVector<f64>, r: &DVector<f64>) -> (DMatrix<f64>, DVector<f64>) {
        self.normal_equations_of(w, r, |_| true, true)
    }

    /// [`Self::normal_equations`] of the maneuver blocks `keep` selects, with the
    /// extra rows (priors, penalties) or without.
    pub fn normal_equations_of(
        &self,
        w: &DVector<f64>,
        r: &DVector<f64>,
        keep: impl Fn(&JacBlock) -> bool,
        extra_rows: bool,
    ) -> (DMatrix<f64>, DVector<f64>) {
        let n = self.n_params;
        let kept: Vec<&JacBlock> = self.blocks.iter().filter(|b| keep(b)).collect();
        let parts: Vec<(DMatrix<f64>, DVector<f64>)> = kept
            .par_iter()
            .map(|b| {
                // Jᵀ (one copy), its columns (J's rows, contiguous) scaled by
                // w², then JᵀW²J by one blocked product and JᵀW²r.
                let nr = b.j.nrows();
                let wb = w.rows(b.first_row, nr);
                let mut jt = b.j.transpose();
                for (mut col, &wi) in jt.column_iter_mut().zip(wb.iter()) {
                    col *= wi * wi;
                }
                let h = &jt * &b.j;
                let g = jt * r.rows(b.first_row, nr);
                (h, g)
            })
            .collect();
        let mut h = DMatrix::zeros(n, n);
        let mut g = DVector::zeros(n);
        for (b, (hb, gb)) in kept.iter().zip(parts) {
            for (a, &ca) in b.cols.iter().enumerate() {
                g[ca] += gb[a];
                for (c, &cc) in b.cols.iter().enumerate() {
                    h[(ca, cc)] += hb[(a, c)];
                }
            }
        }
        // Extra rows: a prior's touches one parameter; a penalty row (see
        // `pareto`) may touch many, and adds their cross terms.
        let extra: &[(usize, usize, f64)] = if extra_rows { &self.priors } else { &[] };
        for (k, &(row, p, d)) in extra.iter().enumerate() {
            let wi = w[row];
            g[p] += wi * wi * d * r[row];
            for &(_, q, d2) in extra[k..].iter().take_while(|x| x.0 == row) {
                h[(p, q)] += wi * wi * d * d2;
                if q != p {
                    h[(q, p)] += wi * wi * d * d2;
                }
            }
        }
        (h, g)
    }
}

impl BlockJacobian {
    /// Schubert's sparse Broyden update after a step `s` that changed the
    /// predictions by `dy` (data rows): each block's columns that are not
    /// `exact` get the rank-one correction that makes the block reproduce the
    /// change, J_b += (dy_b − J_b s_b) s̃_bᵀ / ‖s̃_b‖², in parameters scaled by
    /// `scale` (so that units do not weigh in).  Exact columns (a bias moves its
    /// channel one for one) and the prior rows are left as they are.
    pub fn secant_update(&mut self, s: &DVector<f64>, dy: &DVector<f64>, scale: &DVector<f64>, exact: &[bool]) {
        self.blocks.par_iter_mut().for_each(|b| {
            let sc: Vec<f64> = b.cols.iter().map(|&c| s[c]).collect();
            // s̃/scale: the update's direction in the unscaled parameters.
            let dir: Vec<f64> = b
                .cols
                .iter()
                .zip(&sc)
                .map(|(&c, &sv)| if exact[c] { 0.0 } else { sv / (scale[c] * scale[c]) })
                .collect();
            let denom: f64 =
                b.cols.iter().zip(&sc).filter(|(c, _)| !exact[**c]).map(|(&c, &sv)| (sv / scale[c]).powi(2)).sum();
            if !(denom > 0.0 && denom.is_finite()) {
                return;
            }
            let sv = DVector::from_vec(sc);
            let predicted = &b.j * &sv;
            let nr = b.j.nrows();
            let miss = DVector::from_fn(nr, |i, _| (dy[b.first_row + i] - predicted[i]) / denom);
            if !miss.iter().all(|m| m.is_finite()) {
                return;
            }
            for (c, &d) in dir.iter().enumerate() {
                if d != 0.0 {
                    b.j.column_mut(c).axpy(d, &miss, 1.0);
                }
            }
        });
    }
}

/// Finite-difference scheme of the sensitivities.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Difference {
    Forward,
    Central,
}

/// The inverse of a symmetric positive semi-definite matrix: Cholesky of the
/// Jacobi-scaled matrix (unit diagonal, so that parameters of different units
/// do not spoil the conditioning), else its pseudo-inverse, which drops the
/// directions with singular values below 1e-12 of the largest.  A matrix with a
/// non-positive diagonal element gets that row and column as NaN.
pub fn spd_inverse(m: &DMatrix<f64>) -> DMatrix<f64> {
    let n = m.nrows();
    let s: Vec<f64> = (0..n).map(|i| 1.0 / m[(i, i)].abs().sqrt().max(1e-150)).collect();
    let scaled = DMatrix::from_fn(n, n, |i, j| m[(i, j)] * s[i] * s[j]);
    let inv = match scaled.clone().cholesky() {
        Some(c) => c.inverse(),
        None => {
            let svd = scaled.svd(true, true);
            let eps = 1e-12 * svd.singular_values.max();
            svd.pseudo_inverse(eps).unwrap_or_else(|_| DMatrix::from_element(n, n, f64::NAN))
        }
    };
    // A parameter the matrix holds no information on has no variance to give.
    let void: Vec<bool> = (0..n).map(|i| m[(i, i)].is_nan() || m[(i, i)] <= 0.0).collect();
    DMatrix::from_fn(n, n, |i, j| if void[i] || void[j] { f64::NAN } else { inv[(i, j)] * s[i] * s[j] })
}

/// The diagonal of [`spd_inverse`] where `which` asks (NaN elsewhere): from the
/// Cholesky factor L, (M⁻¹)_ii = ‖L⁻¹ e_i‖², one triangular solve per entry
/// asked for, in place of the whole inverse (the fit's step test needs the
/// coefficients' variances alone: 13 of 229 parameters by default).  A matrix
/// that is not positive definite takes the pseudo-inverse's diagonal, as
/// [`spd_inverse`] does.
pub fn spd_inverse_diagonal(m: &DMatrix<f64>, which: &[bool]) -> Vec<f64> {
    let n = m.nrows();
    let s: Vec<f64> = (0..n).map(|i| 1.0 / m[(i, i)].abs().sqrt().max(1e-150)).collect();
    let scaled = DMatrix::from_fn(n, n, |i, j| m[(i, j)] * s[i] * s[j]);
    let Some(chol) = scaled.cholesky() else {
        let inv = spd_inverse(m);
        return (0..n).map(|i| if which[i] { inv[(i, i)] } else { f64::NAN }).collect();
    };
    let l = chol.l_dirty();
    let mut y = vec![0.0; n];
    (0..n)
        .map(|i| {
            if !which[i] || m[(i, i)].is_nan() || m[(i, i)] <= 0.0 {
                return f64::NAN;
            }
            // L y = e_i by forward substitution: y is zero above i.
            y[i] = 1.0 / l[(i, i)];
            for k in i + 1..n {
                let acc: f64 = (i..k).map(|j| l[(k, j)] * y[j]).sum();
                y[k] = -acc / l[(k, k)];
            }
            y[i..].iter().map(|v| v * v).sum::<f64>() * s[i] * s[i]
        })
        .collect()
}

/// Solve `a x = b` for a symmetric positive (semi-)definite `a`, scaled as
/// [`spd_inverse`] scales it: Cholesky, else the least-squares solution through
/// the SVD.  `None` when no finite solution comes out.
pub fn spd_solve(a: &DMatrix<f64>, b: &DVector<f64>) -> Option<DVector<f64>> {
    let n = a.nrows();
    let s: Vec<f64> = (0..n).map(|i| 1.0 / a[(i, i)].abs().sqrt().max(1e-150)).collect();
    let scaled = DMatrix::from_fn(n, n, |i, j| a[(i, j)] * s[i] * s[j]);
    let bs = DVector::from_fn(n, |i, _| b[i] * s[i]);
    let x = match scaled.clone().cholesky() {
        Some(ch) => ch.solve(&bs),
        None => scaled.svd(true, true).solve(&bs, 1e-12).ok()?,
    };
    let x = DVector::from_fn(n, |i, _| x[i] * s[i]);
    x.iter().all(|v| v.is_finite()).then_some(x)
}

impl OutputErrorProblem {
    /// Sensitivities of the predictions, dy/dθ, by maneuver, for the statistics
    /// (the residuals' Jacobian is the negative; prior rows hold 1/sigma): by
    /// the variational equations, forward (a coefficient's forcing and an
    /// initial condition's setup differenced over a step of the parameter, the
    /// propagation itself linear); by finite differences of whole simulations,
    /// central.  On the sample record's default fit (2026-12-14) the forward
    /// standard errors are within 0.04 % of those of the centred pass before
    /// the passes' forcing was interpolated (and within 0.01 % of a centred pass
    /// of the same passes, measured with a refresh every 8 samples), at half
    /// the cost.
    pub fn jacobian(&self, theta: &DVector<f64>) -> Result<BlockJacobian, FitError> {
        let variational = self.spec.options.sensitivities == SensitivityMethod::Variational && self.filter.is_none();
        self.jacobian_with(theta, if variational { Difference::Forward } else { Difference::Central })
    }

    /// Sensitivities by the spec's method ([`SensitivityMethod`]) and the chosen
    /// differences: forward ones steer the iterations; for finite differences
    /// central ones give the statistics.  The variational equations can be
    /// centred too (a coefficient's forcing from the models on either side);
    /// the filter-error method's filtered predictions are differenced.
    pub fn jacobian_with(&self, theta: &DVector<f64>, difference: Difference) -> Result<BlockJacobian, FitError> {
        // (the filter's predictions have no variational equations here)
        if self.spec.options.sensitivities == SensitivityMethod::Variational && self.filter.is_none() {
            return self.jacobian_variational(theta, difference);
        }
        self.jacobian_by_differences(theta, difference)
    }

    /// Sensitivities by finite differences of whole simulations, whatever the spec
    /// asks for: one or two perturbed simulations per parameter and maneuver (the
    /// filter-error method's, and the check of the variational ones).
    pub fn jacobian_by_differences(
        &self,
        theta: &DVector<f64>,
        difference: Difference,
    ) -> Result<BlockJacobian, FitError> {
        let nm = self.maneuvers.len();
        let cols: Vec<Vec<usize>> = (0..nm).map(|m| self.maneuver_params(m)).collect();
        // Tasks: the (parameter, maneuver) pairs that need simulations.  A bias
        // moves its channel one for one in output error; through a filter it
        // enters the innovations and with them every corrected state, and is
        // differenced like the rest.
        let filtered = self.filter.is_some();
        let mut tasks = Vec::new();
        for (m, cs) in cols.iter().enumerate() {
            for &j in cs {
                if filtered || !matches!(self.params[j].kind, ParamKind::Bias { .. }) {
                    tasks.push((j, m));
                }
            }
        }
        let nominal = self.models_at(theta)?;
        // Parameters that are not coefficients leave the trim alone: trim once.
        let trims: Vec<TrimResult> =
            (0..nm).into_par_iter().map(|m| self.trim_maneuver(nominal.of(m), m)).collect::<Result<_, _>>()?;
        let base = match difference {
            Difference::Forward => Some(self.predictions(theta)?),
            Difference::Central => None,
        };
        // ((parameter, maneuver), d(outputs)/d(parameter) per output and sample)
        type Column = ((usize, usize), Vec<Vec<f64>>);
        let columns: Vec<Column> = tasks
            .par_iter()
            .map(|&(j, m)| {
                let p = &self.params[j];
                let (mut lo, mut hi) = (theta.clone(), theta.clone());
                // (a bias has no step of its own: it is exact in output error)
                let step = if p.step > 0.0 { p.step } else { 1e-2 * p.scale };
                // Stay inside the bounds (one-sided at a bound).
                hi[j] = (theta[j] + step).min(p.upper.max(theta[j]));
                lo[j] = (theta[j] - step).max(p.lower.min(theta[j]));
                if base.is_some() {
                    // Forward: one side only, the one inside the bounds.
                    if hi[j] > theta[j] {
                        lo[j] = theta[j];
                    } else {
                        hi[j] = theta[j];
                    }
                }
                let span = hi[j] - lo[j];
                let predict = |x: &DVector<f64>| -> Result<Vec<Vec<f64>>, FitError> {
                    if let Some(b) = &base
                        && x[j] == theta[j]
                    {
                        return Ok(b[m].clone());
                    }
                    if matches!(p.kind, ParamKind::Coefficient { .. }) {
                        self.predict_maneuver(&self.model_for(x, m)?, x, m)
                    } else {
                        self.predict_trimmed(nominal.of(m), &trims[m], x, m)
                    }
                };
                let (yh, yl) = (predict(&hi)?, predict(&lo)?);
                let d =
                    yh.iter().zip(&yl).map(|(a, b)| a.iter().zip(b).map(|(x, y)| (x - y) / span).collect()).collect();
                Ok(((j, m), d))
            })
            .collect::<Result<_, FitError>>()?;
        let mut blocks = self.empty_blocks(&cols);
        for ((j, m), d) in columns {
            let blk = &mut blocks[m];
            let Some(c) = blk.cols.iter().position(|&x| x == j) else { continue };
            for b in self.blocks.iter().filter(|b| b.maneuver == m) {
                for (i, &k) in b.samples.iter().enumerate() {
                    blk.j[(b.first_row - blk.first_row + i, c)] = d[b.output][k];
                }
            }
        }
        if !filtered {
            self.exact_bias_columns(&mut blocks);
        }
        Ok(BlockJacobian { n_params: self.params.len(), blocks, priors: self.extra_rows(theta, difference)? })
    }

    /// Sensitivities by the variational equations
    /// ([`crate::dynamics::variational`]): one pass per maneuver flies its
    /// simulation and the sensitivities to every parameter that moves it.  Each
    /// parameter's effect on the flight's setup (the initial state through the trim
    /// and the lag history, the flown controls, the model) is a difference of the
    /// setup, which costs no simulation: forward, as for forward differences, or
    /// central (the statistics), where a coefficient's forcing too comes from the
    /// models on either side.  A delay is differenced forward either way.
    pub fn jacobian_variational(
        &self,
        theta: &DVector<f64>,
        difference: Difference,
    ) -> Result<BlockJacobian, FitError> {
        let nm = self.maneuvers.len();
        let cols: Vec<Vec<usize>> = (0..nm).map(|m| self.maneuver_params(m)).collect();
        let nominal_models = self.models_at(theta)?;
        let centred = difference == Difference::Central;
        // The parameters a column is differenced between, (upper, lower), inside
        // the bounds: forward (backward at the upper bound), or to either side
        // (one-sided at a bound) when centred; a delay always forward.
        let between = |j: usize| -> (DVector<f64>, DVector<f64>) {
            let p = &self.params[j];
            let step = if p.step > 0.0 { p.step } else { 1e-2 * p.scale };
            let (mut hi, mut lo) = (theta.clone(), theta.clone());
            hi[j] = (theta[j] + step).min(p.upper.max(theta[j]));
            lo[j] = (theta[j] - step).max(p.lower.min(theta[j]));
            // (only the kinds whose setups shift the flown controls by a constant,
            // if at all, are centred: a delay's shift varies, and is measured from
            // the nominal inputs)
            let centres = matches!(
                p.kind,
                ParamKind::Coefficient { .. } | ParamKind::InitialCondition { .. } | ParamKind::ControlOffset { .. }
            );
            if !centred || !centres {
                if hi[j] > theta[j] {
                    lo[j] = theta[j];
                } else {
                    hi[j] = theta[j];
                }
            }
            (hi, lo)
        };
        // The models of the differenced coefficients, shared by every maneuver:
        // (parameter, upper model, lower model; `None` where it is the nominal one).
        let coefficient_models: Vec<(usize, Option<Models>, Option<Models>)> = (0..self.params.len())
            .filter(|&j| self.params[j].kind.is_coefficient())
            .collect::<Vec<_>>()
            .into_par_iter()
            .map(|j| {
                let (hi, lo) = between(j);
                let at = |x: &DVector<f64>| -> Result<Option<Models>, FitError> {
                    if x[j] == theta[j] { Ok(None) } else { Ok(Some(self.models_at(x)?)) }
                };
                Ok((j, at(&hi)?, at(&lo)?))
            })
            .collect::<Result<_, FitError>>()?;
        let chosen: Vec<usize> = self.outputs.iter().map(|c| c.output_index().unwrap_or(0)).collect();
        let blocks: Vec<JacBlock> = (0..nm)
            .into_par_iter()
            .map(|m| {
                self.simulations.fetch_add(1, Ordering::Relaxed);
                let md = &self.maneuvers[m];
                let sim_err = |source| FitError::Simulation { maneuver: md.maneuver.name.clone(), source };
                let nominal = nominal_models.of(m);
                let trim = self.trim_maneuver(nominal, m)?;
                let (x0, inputs, opts) = self.flight(nominal, &trim, theta, m);
                // The flight's setup at other parameters, with their model: the
                // initial state and the inputs as flown.
                let setup = |x: &DVector<f64>, model: &Uh1h| -> Result<([f64; N_STATES], SampledInputs), FitError> {
                    if std::ptr::eq(model, nominal) {
                        let (x0j, ij, _) = self.flight(nominal, &trim, x, m);
                        return Ok((x0j.to_array(), ij));
                    }
                    let tj = self.trim_maneuver(model, m)?;
                    let (x0j, ij, _) = self.flight(model, &tj, x, m);
                    Ok((x0j.to_array(), ij))
                };
                // Each simulated column's setup: (parameter, dx0, input shift,
                // perturbed inputs, upper model, lower model, span or step).
                let mut setups = Vec::new();
                for &j in cols[m].iter().filter(|&&j| !matches!(self.params[j].kind, ParamKind::Bias { .. })) {
                    let (hi, lo) = between(j);
                    let span = hi[j] - lo[j];
                    if span == 0.0 {
                        // (no room between the bounds: the column stays zero)
                        continue;
                    }
                    let models = coefficient_models.iter().find(|(k, _, _)| *k == j);
                    let upper = models.and_then(|(_, mu, _)| mu.as_ref()).map_or(nominal, |mu| mu.of(m));
                    let lower = models.and_then(|(_, _, ml)| ml.as_ref()).map_or(nominal, |ml| ml.of(m));
                    let (xh, ih) = setup(&hi, upper)?;
                    let (xl, il) = if lo[j] == theta[j] { (x0.to_array(), inputs.clone()) } else { setup(&lo, lower)? };
                    let dx0: [f64; N_STATES] = std::array::from_fn(|i| (xh[i] - xl[i]) / span);
                    let shift = input_shift(&il, &ih, span);
                    // A delay's inputs vary from the nominal ones: those that
                    // differ, with the signed step (backward at the upper bound).
                    let (perturbed, mut eps) =
                        if shift.is_none() && hi[j] == theta[j] { (il, -span) } else { (ih, span) };
                    // A coefficient's forcing: from the nominal model forward, or
                    // backward at the upper bound (one model evaluated per sample,
                    // with a negative step), or between the two sides.
                    let (upper, lower) = match (models.is_some(), lo[j] == theta[j], hi[j] == theta[j]) {
                        (false, _, _) => (None, None),
                        (true, true, _) => (Some(upper), None),
                        (true, false, true) => {
                            eps = -span;
                            (Some(lower), None)
                        }
                        (true, false, false) => (Some(upper), Some(lower)),
                    };
                    setups.push((j, dx0, shift, perturbed, upper, lower, eps));
                }
                let columns: Vec<Column> = setups
                    .iter()
                    .map(|(_, dx0, shift, perturbed, upper, lower, eps)| Column {
                        dx0: *dx0,
                        inputs: match shift {
                            Some(None) => InputChange::None,
                            Some(Some(du)) => InputChange::Constant(*du),
                            // (a delay: differenced forward, from the nominal inputs)
                            None => InputChange::Perturbed(perturbed),
                        },
                        model: *upper,
                        lower: *lower,
                        eps: *eps,
                    })
                    .collect();
                let sens = simulate_sensitivities(
                    nominal,
                    &x0,
                    trim.evaluation.main_rotor.lambda,
                    &inputs,
                    md.t0_s,
                    md.n - 1,
                    &opts,
                    &columns,
                    &chosen,
                    VARIATIONAL_REFRESH_STEPS,
                )
                .map_err(sim_err)?;
                // The maneuver's block, filled here, beside its pass.
                let mut blk = self.empty_block(m, &cols[m]);
                for (sc, &(j, ..)) in setups.iter().enumerate() {
                    let Some(c) = blk.cols.iter().position(|&x| x == j) else { continue };
                    for b in self.blocks.iter().filter(|b| b.maneuver == m) {
                        let series = sens.series(sc, b.output);
                        let offset = b.first_row - blk.first_row;
                        let mut col = blk.j.column_mut(c);
                        for (i, &k) in b.samples.iter().enumerate() {
                            col[offset + i] = series[k];
                        }
                    }
                }
                self.exact_bias_columns(std::slice::from_mut(&mut blk));
                Ok(blk)
            })
            .collect::<Result<_, FitError>>()?;
        Ok(BlockJacobian { n_params: self.params.len(), blocks, priors: self.extra_rows(theta, difference)? })
    }

    /// One zero block per maneuver, with the columns `cols[m]`.
    fn empty_blocks(&self, cols: &[Vec<usize>]) -> Vec<JacBlock> {
        cols.iter().enumerate().map(|(m, c)| self.empty_block(m, c)).collect()
    }

    /// Maneuver `m`'s zero block, with the columns `cols`.
    fn empty_block(&self, m: usize, cols: &[usize]) -> JacBlock {
        let (first_row, n_rows) = self.maneuver_rows(m);
        JacBlock { maneuver: m, first_row, cols: cols.to_vec(), j: DMatrix::zeros(n_rows, cols.len()) }
    }

    /// The bias columns, exact: a bias moves its channel one for one.
    fn exact_bias_columns(&self, blocks: &mut [JacBlock]) {
        for blk in blocks.iter_mut() {
            for (c, &j) in blk.cols.clone().iter().enumerate() {
                if let ParamKind::Bias { channel, .. } = self.params[j].kind {
                    for b in
                        self.blocks.iter().filter(|b| b.maneuver == blk.maneuver && self.outputs[b.output] == channel)
                    {
                        for i in 0..b.samples.len() {
                            blk.j[(b.first_row - blk.first_row + i, c)] = 1.0;
                        }
                    }
                }
            }
        }
    }

    /// The rows after the maneuvers' in the sensitivities: the priors' and the
    /// frequency responses' (a fit in both domains, by `difference`).
    fn extra_rows(&self, theta: &DVector<f64>, difference: Difference) -> Result<Vec<(usize, usize, f64)>, FitError> {
        let mut rows = self.prior_rows();
        if let Some(f) = &self.frequency {
            rows.extend(f.sensitivities(theta, difference, self.frequency_first_row())?);
        }
        Ok(rows)
    }

    /// The prior rows of the sensitivities: (row, parameter, 1/sigma).
    fn prior_rows(&self) -> Vec<(usize, usize, f64)> {
        self.prior_params
            .iter()
            .enumerate()
            .filter_map(|(i, &pi)| self.params[pi].prior.map(|pr| (self.n_data_rows + i, pi, 1.0 / pr.sigma)))
            .collect()
    }

    /// Sensitivities computed for `from`, a problem on the same maneuvers and
    /// outputs whose parameters include all of this one's (matched by label), as
    /// this problem's: the screening's sensitivities at the start serve the first
    /// iteration of a fit that fixed some coefficients.  `None` if they do not fit.
    pub fn reuse_jacobian(&self, j: &BlockJacobian, from: &OutputErrorProblem) -> Option<BlockJacobian> {
        if from.n_data_rows != self.n_data_rows || j.blocks.len() != self.maneuvers.len() {
            return None;
        }
        let old_index: Vec<usize> = self
            .params
            .iter()
            .map(|p| from.params.iter().position(|q| q.label == p.label && q.kind == p.kind))
            .collect::<Option<_>>()?;
        let blocks = j
            .blocks
            .iter()
            .enumerate()
            .map(|(m, b)| {
                let (first_row, n_rows) = self.maneuver_rows(m);
                let cols = self.maneuver_params(m);
                if first_row != b.first_row || n_rows != b.j.nrows() {
                    return None;
                }
                let mut jm = DMatrix::zeros(n_rows, cols.len());
                for (c, &p) in cols.iter().enumerate() {
                    let old = b.cols.iter().position(|&q| q == old_index[p])?;
                    jm.set_column(c, &b.j.column(old));
                }
                Some(JacBlock { maneuver: m, first_row, cols, j: jm })
            })
            .collect::<Option<Vec<_>>>()?;
        let mut priors = self.prior_rows();
        // The frequency rows' entries, in this problem's rows and parameters (a
        // dropped coefficient's go with it).
        if self.frequency.is_some() != from.frequency.is_some() {
            return None;
        }
        if self.frequency.is_some() {
            let (old_first, new_first) = (from.frequency_first_row(), self.frequency_first_row());
            for &(row, p, d) in j.priors.iter().filter(|e| e.0 >= old_first) {
                if let Some(q) = old_index.iter().position(|&o| o == p) {
                    priors.push((row - old_first + new_first, q, d));
                }
            }
        }
        Some(BlockJacobian { n_params: self.params.len(), blocks, priors })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A symmetric positive definite matrix of badly mixed scales, and one with a
    /// parameter the information misses.
    fn spd(n: usize) -> DMatrix<f64> {
        let a =
            DMatrix::from_fn(n + 3, n, |i, j| ((i * 7 + j * 13) % 11) as f64 - 5.0 + if i == j { 9.0 } else { 0.0 });
        let s = DMatrix::from_diagonal(&DVector::from_fn(n, |i, _| 10f64.powi(i as i32 % 5 - 2)));
        &s * a.transpose() * a * &s
    }

    #[test]
    fn the_inverse_diagonal_is_that_of_the_inverse() {
        let m = spd(12);
        let which: Vec<bool> = (0..12).map(|i| i % 3 != 1).collect();
        let inv = spd_inverse(&m);
        let d = spd_inverse_diagonal(&m, &which);
        for i in 0..12 {
            if which[i] {
                assert!((d[i] / inv[(i, i)] - 1.0).abs() < 1e-10, "{i}: {} vs {}", d[i], inv[(i, i)]);
            } else {
                assert!(d[i].is_nan());
            }
        }
        // Not positive definite (a parameter without information): the
        // pseudo-inverse's, NaN for the blind one.
        let mut blind = m.clone();
        blind.row_mut(4).fill(0.0);
        blind.column_mut(4).fill(0.0);
        let all = vec![true; 12];
        let (d, inv) = (spd_inverse_diagonal(&blind, &all), spd_inverse(&blind));
        assert!(d[4].is_nan());
        for i in (0..12).filter(|&i| i != 4) {
            assert!((d[i] / inv[(i, i)] - 1.0).abs() < 1e-10, "{i}");
        }
    }
}
