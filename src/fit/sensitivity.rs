//! Sensitivities of the output-error problem's predictions to its parameters,
//! dy/dθ, held block-sparse by maneuver ([`BlockJacobian`]).
//!
//! Sensitivities come from the variational equations (one pass per maneuver, in
//! parallel; [`crate::dynamics::variational`]) or, on request, from finite
//! differences of the simulation in parallel over parameters and maneuvers;
//! the finite differences take any prediction of a maneuver, so that the
//! filter-error method differences its filtered ones with them.  Forward ones
//! steer the iterations; the statistics take forward variational ones, or
//! central finite differences; those of the biases are exact in output error
//! (a bias moves its channel one for one).

use std::sync::Arc;

use nalgebra::{DMatrix, DVector};
use rayon::prelude::*;

use super::error::FitError;
use super::params::ParamKind;
use super::problem::{DynamicsOf, Models, OutputErrorProblem, Predictions};
use super::spec::SensitivityMethod;
use crate::dynamics::sim::SampledInputs;
use crate::dynamics::variational::{Column, InputChange, simulate_sensitivities};
use crate::lsq::jacobian::{BlockJacobian, Difference, JacBlock};
use crate::system::{Dynamics, Model, TrimPoint};
use std::sync::atomic::Ordering;

/// How `perturbed` inputs differ from `nominal` ones, per unit of a parameter
/// stepped by `eps`: `Some(None)` not at all, `Some(Some(du))` by the same amount
/// at every time, `None` otherwise (a delay, or a change that varies).
fn input_shift(nominal: &SampledInputs, perturbed: &SampledInputs, eps: f64) -> Option<Option<Vec<f64>>> {
    if nominal.delay_s != perturbed.delay_s || nominal.samples.len() != perturbed.samples.len() {
        return None;
    }
    let (oa, ob) = (&nominal.offset, &perturbed.offset);
    let diff = |a: &[f64], b: &[f64], k: usize| (b[k] + ob[k]) - (a[k] + oa[k]);
    let first: Vec<f64> = match (nominal.samples.first(), perturbed.samples.first()) {
        (Some(a), Some(b)) => (0..a.len()).map(|k| diff(a, b, k)).collect(),
        _ => return Some(None),
    };
    for (a, b) in nominal.samples.iter().zip(perturbed.samples.iter()) {
        let scale = a.iter().map(|v| v.abs()).fold(1.0, f64::max);
        if first.iter().enumerate().any(|(k, y)| (diff(a, b, k) - y).abs() > 1e-12 * scale) {
            return None;
        }
    }
    if first.iter().all(|v| *v == 0.0) { Some(None) } else { Some(Some(first.iter().map(|v| v / eps).collect())) }
}

/// The models of the differenced coefficients: (parameter, upper, lower;
/// `None` where it is the nominal one).
pub(crate) type CoefficientModels<D> = Vec<(usize, Option<Models<D>>, Option<Models<D>>)>;

/// One simulated column's setup for a variational pass: its parameter, the
/// parameters it is differenced between, its initial state's change, how it
/// shifts the flown controls (`None`: it varies, a delay; then `perturbed` are
/// the inputs differenced to), the coefficient's models and the signed step.
pub(crate) struct ColumnSetup<'a, D> {
    pub param: usize,
    pub hi: DVector<f64>,
    pub lo: DVector<f64>,
    pub dx0: Vec<f64>,
    pub shift: Option<Option<Vec<f64>>>,
    pub perturbed: SampledInputs,
    pub upper: Option<&'a D>,
    pub lower: Option<&'a D>,
    pub eps: f64,
}

impl<D> ColumnSetup<'_, D> {
    /// The pass's column.
    pub fn column(&self) -> Column<'_, D> {
        Column {
            dx0: self.dx0.clone(),
            inputs: match &self.shift {
                Some(None) => InputChange::None,
                Some(Some(du)) => InputChange::Constant(du.clone()),
                // (a delay: differenced forward, from the nominal inputs)
                None => InputChange::Perturbed(&self.perturbed),
            },
            model: self.upper,
            lower: self.lower,
            eps: self.eps,
        }
    }
}

impl<M: Model> OutputErrorProblem<M> {
    /// Sensitivities of the predictions, dy/dθ, by maneuver, for the statistics
    /// (the residuals' Jacobian is the negative; prior rows hold 1/sigma): by
    /// the variational equations, forward (a coefficient's forcing and an
    /// initial condition's setup differenced over a step of the parameter, the
    /// propagation itself linear); by finite differences of whole simulations,
    /// central.  The forward standard errors of the default fit are within a
    /// few hundredths of a per cent of those of the centred pass, at half the
    /// cost.
    pub fn jacobian(&self, theta: &DVector<f64>) -> Result<BlockJacobian, FitError> {
        self.jacobian_with(theta, self.statistics_difference())
    }

    /// The differences of the statistics' sensitivities: forward by the
    /// variational equations, central by finite differences.
    pub fn statistics_difference(&self) -> Difference {
        match self.spec.options.sensitivities {
            SensitivityMethod::Variational => Difference::Forward,
            SensitivityMethod::Differences => Difference::Central,
        }
    }

    /// Sensitivities by the spec's method ([`SensitivityMethod`]) and the chosen
    /// differences: forward ones steer the iterations; for finite differences
    /// central ones give the statistics.  The variational equations can be
    /// centred too (a coefficient's forcing from the models on either side).
    pub fn jacobian_with(&self, theta: &DVector<f64>, difference: Difference) -> Result<BlockJacobian, FitError> {
        if self.spec.options.sensitivities == SensitivityMethod::Variational {
            return self.jacobian_variational(theta, difference);
        }
        self.jacobian_by_differences(theta, difference)
    }

    /// [`Self::jacobian_with`] for a solver that holds the parameters `held`: by
    /// the variational equations without their columns
    /// ([`Self::jacobian_variational_holding`]); by differences, every column.
    pub fn jacobian_holding(
        &self,
        theta: &DVector<f64>,
        difference: Difference,
        held: &[bool],
    ) -> Result<BlockJacobian, FitError> {
        if self.spec.options.sensitivities == SensitivityMethod::Variational {
            return self.jacobian_variational_holding(theta, difference, Some(held));
        }
        self.jacobian_by_differences(theta, difference)
    }

    /// Sensitivities by finite differences of whole simulations, whatever the spec
    /// asks for: one or two perturbed simulations per parameter and maneuver (the
    /// check of the variational ones).
    pub fn jacobian_by_differences(
        &self,
        theta: &DVector<f64>,
        difference: Difference,
    ) -> Result<BlockJacobian, FitError> {
        let base = match difference {
            Difference::Forward => Some(self.predictions(theta)?),
            Difference::Central => None,
        };
        let predict = |m: &DynamicsOf<M>, t: &TrimPoint, x: &DVector<f64>, mi: usize| self.predict_trimmed(m, t, x, mi);
        self.differences_of(theta, base, predict, true)
    }

    /// Sensitivities of any prediction of the maneuvers (`predict`, from a
    /// maneuver's model and trim) by finite differences: forward from the
    /// predictions `base` at `theta`, else central.  A bias moves its channel
    /// one for one where `exact_biases` (output error), and is differenced like
    /// the rest otherwise (through a filter it enters the innovations and with
    /// them every corrected state).
    pub fn differences_of<F>(
        &self,
        theta: &DVector<f64>,
        base: Option<Arc<Predictions>>,
        predict: F,
        exact_biases: bool,
    ) -> Result<BlockJacobian, FitError>
    where
        F: Fn(&DynamicsOf<M>, &TrimPoint, &DVector<f64>, usize) -> Result<Vec<Vec<f64>>, FitError> + Sync,
    {
        let nm = self.maneuvers.len();
        let cols: Vec<Vec<usize>> = (0..nm).map(|m| self.maneuver_params(m)).collect();
        // Tasks: the (parameter, maneuver) pairs that need simulations.
        let mut tasks = Vec::new();
        for (m, cs) in cols.iter().enumerate() {
            for &j in cs {
                if !exact_biases || !matches!(self.params[j].kind, ParamKind::Bias { .. }) {
                    tasks.push((j, m));
                }
            }
        }
        let nominal = self.models_at(theta)?;
        // Parameters that are not coefficients leave the trim alone: trim once.
        let trims: Vec<TrimPoint> =
            (0..nm).into_par_iter().map(|m| self.trim_maneuver(nominal.of(m), m)).collect::<Result<_, _>>()?;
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
                        let model = self.model_for(x, m)?;
                        let t = self.trim_maneuver(&model, m)?;
                        predict(&model, &t, x, m)
                    } else {
                        predict(nominal.of(m), &trims[m], x, m)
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
        if exact_biases {
            self.exact_bias_columns(&mut blocks);
        }
        Ok(BlockJacobian { n_params: self.params.len(), blocks, priors: self.prior_rows() })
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
        self.jacobian_variational_holding(theta, difference, None)
    }

    /// [`Self::jacobian_variational`] without the columns of the parameters
    /// `held` (the solver moves no parameter whose column is zero): a maneuver
    /// that no free parameter moves flies no pass, and a held coefficient's
    /// models are not built.  The free columns are those of the full pass bit
    /// for bit, each propagated on its own; the normal equations built from
    /// them agree with the full ones' free part to rounding (nalgebra sums a
    /// block of five columns or fewer in another order).
    pub fn jacobian_variational_holding(
        &self,
        theta: &DVector<f64>,
        difference: Difference,
        held: Option<&[bool]>,
    ) -> Result<BlockJacobian, FitError> {
        let nm = self.maneuvers.len();
        let is_held = |j: usize| held.is_some_and(|h| h.get(j).copied().unwrap_or(false));
        let cols: Vec<Vec<usize>> =
            (0..nm).map(|m| self.maneuver_params(m).into_iter().filter(|&j| !is_held(j)).collect()).collect();
        let nominal_models = self.models_at(theta)?;
        let centred = difference == Difference::Central;
        let coefficient_models = self.coefficient_models_of(theta, centred, &|j| !is_held(j))?;
        let chosen = self.output_index.clone();
        let blocks: Vec<JacBlock> = (0..nm)
            .into_par_iter()
            .map(|m| {
                if cols[m].is_empty() {
                    return Ok(self.empty_block(m, &cols[m]));
                }
                self.simulations.fetch_add(1, Ordering::Relaxed);
                let md = &self.maneuvers[m];
                let sim_err = |source| FitError::Simulation { maneuver: md.maneuver.name.clone(), source };
                let nominal = nominal_models.of(m);
                let trim = self.trim_maneuver(nominal, m)?;
                let (x0, inputs) = self.flight(nominal, &trim, theta, m);
                let opts = self.sim_options(m);
                let simulated: Vec<usize> = cols[m]
                    .iter()
                    .copied()
                    .filter(|&j| !matches!(self.params[j].kind, ParamKind::Bias { .. }))
                    .collect();
                let setups = self.column_setups(
                    theta,
                    m,
                    centred,
                    nominal,
                    &trim,
                    (&x0, &inputs),
                    &coefficient_models,
                    &simulated,
                )?;
                let columns: Vec<Column<DynamicsOf<M>>> = setups.iter().map(ColumnSetup::column).collect();
                let sens = simulate_sensitivities(
                    nominal,
                    &x0,
                    trim.hint,
                    &inputs,
                    md.t0_s,
                    md.n - 1,
                    &opts,
                    &columns,
                    &chosen,
                    nominal.refresh_steps(),
                )
                .map_err(sim_err)?;
                // The maneuver's block, filled here, beside its pass.
                let mut blk = self.empty_block(m, &cols[m]);
                for (sc, j) in setups.iter().map(|c| c.param).enumerate() {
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
        Ok(BlockJacobian { n_params: self.params.len(), blocks, priors: self.prior_rows() })
    }

    /// The parameters a variational column is differenced between, (upper,
    /// lower), inside the bounds: forward (backward at the upper bound), or to
    /// either side (one-sided at a bound) when `centred`; a delay always forward.
    pub(crate) fn difference_between(
        &self,
        theta: &DVector<f64>,
        j: usize,
        centred: bool,
    ) -> (DVector<f64>, DVector<f64>) {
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
    }

    /// The models of the differenced coefficients, shared by every maneuver:
    /// (parameter, upper model, lower model; `None` where it is the nominal one).
    pub(crate) fn coefficient_models(
        &self,
        theta: &DVector<f64>,
        centred: bool,
    ) -> Result<CoefficientModels<DynamicsOf<M>>, FitError> {
        self.coefficient_models_of(theta, centred, &|_| true)
    }

    /// [`Self::coefficient_models`] of the coefficients `wanted`.
    fn coefficient_models_of(
        &self,
        theta: &DVector<f64>,
        centred: bool,
        wanted: &(dyn Fn(usize) -> bool + Sync),
    ) -> Result<CoefficientModels<DynamicsOf<M>>, FitError> {
        (0..self.params.len())
            .filter(|&j| self.params[j].kind.is_coefficient() && wanted(j))
            .collect::<Vec<_>>()
            .into_par_iter()
            .map(|j| {
                let (hi, lo) = self.difference_between(theta, j, centred);
                let at = |x: &DVector<f64>| -> Result<Option<Models<DynamicsOf<M>>>, FitError> {
                    if x[j] == theta[j] { Ok(None) } else { Ok(Some(self.models_at(x)?)) }
                };
                Ok((j, at(&hi)?, at(&lo)?))
            })
            .collect()
    }

    /// The setups of maneuver `m`'s variational columns of the parameters
    /// `simulated`, flown by `nominal` from its `trim` with the initial state and
    /// inputs `flight`: each parameter's effect on the flight's setup (the
    /// initial state through the trim and the lag history, the flown controls,
    /// the model) as a difference of the setup, which costs no simulation.  A
    /// parameter with no room between its bounds has no column.
    // Arguments: a hot inner routine over borrowed slices and buffers; a struct would be built per call.
    #[allow(clippy::too_many_arguments)]
    pub(crate) fn column_setups<'a>(
        &self,
        theta: &DVector<f64>,
        m: usize,
        centred: bool,
        nominal: &'a DynamicsOf<M>,
        trim: &TrimPoint,
        flight: (&[f64], &SampledInputs),
        coefficient_models: &'a CoefficientModels<DynamicsOf<M>>,
        simulated: &[usize],
    ) -> Result<Vec<ColumnSetup<'a, DynamicsOf<M>>>, FitError> {
        let (x0, inputs) = flight;
        // The flight's setup at other parameters, with their model: the
        // initial state and the inputs as flown.
        let setup = |x: &DVector<f64>, model: &DynamicsOf<M>| -> Result<(Vec<f64>, SampledInputs), FitError> {
            if std::ptr::eq(model, nominal) {
                return Ok(self.flight(nominal, trim, x, m));
            }
            let tj = self.trim_maneuver(model, m)?;
            Ok(self.flight(model, &tj, x, m))
        };
        let mut setups = Vec::new();
        for &j in simulated {
            let (hi, lo) = self.difference_between(theta, j, centred);
            let span = hi[j] - lo[j];
            if span == 0.0 {
                // (no room between the bounds: the column stays zero)
                continue;
            }
            let models = coefficient_models.iter().find(|(k, _, _)| *k == j);
            let upper = models.and_then(|(_, mu, _)| mu.as_ref()).map_or(nominal, |mu| mu.of(m));
            let lower = models.and_then(|(_, _, ml)| ml.as_ref()).map_or(nominal, |ml| ml.of(m));
            let (xh, ih) = setup(&hi, upper)?;
            let (xl, il) = if lo[j] == theta[j] { (x0.to_vec(), inputs.clone()) } else { setup(&lo, lower)? };
            let dx0: Vec<f64> = xh.iter().zip(&xl).map(|(h, l)| (h - l) / span).collect();
            let shift = input_shift(&il, &ih, span);
            // A delay's inputs vary from the nominal ones: those that
            // differ, with the signed step (backward at the upper bound).
            let (perturbed, mut eps) = if shift.is_none() && hi[j] == theta[j] { (il, -span) } else { (ih, span) };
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
            setups.push(ColumnSetup { param: j, hi, lo, dx0, shift, perturbed, upper, lower, eps });
        }
        Ok(setups)
    }

    /// One zero block per maneuver, with the columns `cols[m]`.
    fn empty_blocks(&self, cols: &[Vec<usize>]) -> Vec<JacBlock> {
        cols.iter().enumerate().map(|(m, c)| self.empty_block(m, c)).collect()
    }

    /// Maneuver `m`'s zero block, with the columns `cols`.
    pub(crate) fn empty_block(&self, m: usize, cols: &[usize]) -> JacBlock {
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

    /// The prior rows of the sensitivities: (row, parameter, 1/sigma).
    pub fn prior_rows(&self) -> Vec<(usize, usize, f64)> {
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
    /// (Rows after the priors are the wrapping problem's to carry over: see
    /// [`Self::reused_parameter`].)
    pub fn reuse_jacobian(&self, j: &BlockJacobian, from: &OutputErrorProblem<M>) -> Option<BlockJacobian> {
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
        Some(BlockJacobian { n_params: self.params.len(), blocks, priors: self.prior_rows() })
    }

    /// This problem's index of parameter `p` of `from` (matched by label and
    /// kind), if it has it.
    pub fn reused_parameter(&self, p: usize, from: &OutputErrorProblem<M>) -> Option<usize> {
        let q = from.params.get(p)?;
        self.params.iter().position(|x| x.label == q.label && x.kind == q.kind)
    }
}
