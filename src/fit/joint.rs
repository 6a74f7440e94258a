//! A fit in both domains (`fit --domain both`): the time histories of the steps
//! and multisteps and the sweeps' on-axis frequency responses in one cost.
//!
//! The frequency rows are those of the frequency-domain fit
//! ([`super::frequency::FrequencyProblem`]: per on-axis response with a coherent
//! band, √W_γ·Δ|H|_dB and √(W_γ W_p)·Δ∠H_deg at 20 frequencies, so that their
//! sum of squares is the sum of the responses' cost J).  They follow the time
//! rows (and the prior rows) of the output-error problem as one more channel of
//! its noise model, which weights every channel by the inverse of its residuals'
//! RMS (maximum likelihood).  Left at that, the 40 rows per response would count
//! for nothing against the time histories' tens of thousands of samples.  So
//! their weight carries a factor e, with e² = w/(1 − w) · N_t/N_f (N_t time rows,
//! N_f frequency rows): the frequency rows then make up the share w of the cost
//! (`[fit] frequency_weight`, 0.5 by default), the time rows the rest.
//!
//! [`JointProblem`] is its own problem beside the output-error one: it wraps an
//! [`OutputErrorProblem`] (the time rows) and a [`FrequencyTerm`] (the
//! frequency rows after them).
//!
//! A weight other than the likelihood's is not an efficient estimator, and the
//! inverse of its information matrix understates the spread.  The statistics
//! ([`super::stats::analyze`]) take the sandwich form Cov = M⁻¹ B M⁻¹ for every
//! row: the time rows' colored-residual B as in a time-domain fit, and for the
//! frequency rows the products of their scores w²·r·∂y/∂θ (which hold the
//! emphasis to the fourth power against the bread's second), a response's
//! frequencies with their neighbours' (Bartlett weights over
//! [`SCORE_LAG_POINTS`]): the points come from smoothed composite spectra, and
//! neighbours share their errors.

use std::sync::Mutex;

use nalgebra::DVector;

use super::error::FitError;
use super::estimator::{Estimator, ExtraScores, PER_SCALE, measured_scale_change};
use super::frequency::FrequencyProblem;
use super::params::{Param, ParamKind};
use super::problem::{OutputErrorProblem, Predictions};
use super::spec::FitSpec;
use super::summary::{FrequencyRows, MethodSummary};
use crate::freq::analysis::Analysis;
use crate::freq::model::SweepModel;
use crate::lsq::jacobian::{BlockJacobian, Difference};
use crate::lsq::noise::NoiseModel;
use crate::lsq::solver::LeastSquaresProblem;
use crate::record::FlightRecord;
use crate::record::maneuver::Maneuver;
use crate::system::ParameterSet;

/// The sweeps a fit in both domains matches: their record (the fit's own, or a
/// companion), the maneuvers found in it, their analysis (the flight's
/// responses), and the loading to fly them at.
#[derive(Debug, Clone)]
pub struct Sweeps<M: SweepModel> {
    pub record: FlightRecord,
    pub maneuvers: Vec<Maneuver>,
    pub analysis: Analysis,
    /// Gross weight (lb) and c.g. station (in) given on the command line; else
    /// the sweep record's metadata, else the starting set's.
    pub weight_lb: Option<f64>,
    pub cg_station_in: Option<f64>,
    /// The model flown where the sweeps were.
    pub model: M,
}

impl<M: SweepModel> Sweeps<M> {
    /// `set` at the sweeps' loading.
    pub fn at_loading(&self, set: &M::Set) -> Result<M::Set, FitError> {
        let md = &self.record.metadata;
        Ok(set.with_loading(self.weight_lb.or(md.gross_weight_lb), self.cg_station_in.or(md.cg_station_in))?)
    }
}

/// (see [`crate::fit::frequency::SCORE_LAG_POINTS`])
pub use crate::fit::frequency::SCORE_LAG_POINTS;

/// The frequency rows of a fit in both domains.
#[derive(Debug)]
pub struct FrequencyTerm<M: SweepModel> {
    pub problem: FrequencyProblem<M>,
    /// The fit's parameter index of each of the frequency problem's coefficients.
    pub cols: Vec<usize>,
    /// The share of the cost the rows carry, and the factor on their
    /// maximum-likelihood weight that gives it them.
    pub share: f64,
    pub emphasis: f64,
    /// The sweeps' record, and its SHA-256.
    pub source: String,
    pub source_sha256: Option<String>,
    /// The last coefficients the rows were computed at, and the rows.
    last: Mutex<Option<(DVector<f64>, DVector<f64>)>>,
}

impl<M: SweepModel> Clone for FrequencyTerm<M> {
    fn clone(&self) -> Self {
        Self {
            problem: self.problem.clone(),
            cols: self.cols.clone(),
            share: self.share,
            emphasis: self.emphasis,
            source: self.source.clone(),
            source_sha256: self.source_sha256.clone(),
            last: Mutex::new(None),
        }
    }
}

impl<M: SweepModel> FrequencyTerm<M> {
    /// The frequency rows of `sweeps` for the free coefficients of `spec` (the
    /// coefficients among `params`), from `base`, beside `n_time_rows` time rows.
    pub fn new(
        sweeps: &Sweeps<M>,
        base: &M::Set,
        spec: &FitSpec,
        params: &[Param],
        n_time_rows: usize,
    ) -> Result<Self, FitError> {
        if spec.options.weights != super::spec::Weights::Ml {
            return Err(FitError::Refused {
                what: "fit in both domains".into(),
                detail: "needs maximum-likelihood weights (`weights = \"ml\"`): the share of the sweeps is set \
                         against the time rows' estimated noise"
                    .into(),
            });
        }
        let at_loading = sweeps.at_loading(base)?;
        let problem = FrequencyProblem::new(
            &sweeps.analysis,
            &sweeps.record,
            &sweeps.maneuvers,
            &sweeps.model,
            &at_loading,
            spec,
        )?;
        let cols = problem
            .names
            .iter()
            .map(|n| {
                params
                    .iter()
                    .position(|p| matches!(&p.kind, ParamKind::Coefficient { name, .. } if name == n))
                    .ok_or_else(|| FitError::Refused {
                        what: "fit in both domains".into(),
                        detail: format!("`{n}` is free in the frequency rows but not among the fit's parameters"),
                    })
            })
            .collect::<Result<Vec<_>, _>>()?;
        let n_freq = problem.n_rows();
        let share = spec.options.frequency_weight;
        let emphasis = (share / (1.0 - share) * n_time_rows as f64 / n_freq as f64).sqrt();
        Ok(Self {
            problem,
            cols,
            share,
            emphasis,
            source: sweeps.record.source.clone(),
            source_sha256: sweeps.record.provenance.file_sha256.clone(),
            last: Mutex::new(None),
        })
    }

    /// The number of rows.
    pub fn n_rows(&self) -> usize {
        self.problem.n_rows()
    }

    /// The frequency problem's coefficients in the fit's parameters `theta`.
    pub fn coefficients_of(&self, theta: &DVector<f64>) -> DVector<f64> {
        DVector::from_iterator(self.cols.len(), self.cols.iter().map(|&c| theta[c]))
    }

    /// The rows (flight minus model, weighted) at the fit's parameters `theta`.
    pub fn residuals(&self, theta: &DVector<f64>) -> Result<DVector<f64>, FitError> {
        let x = self.coefficients_of(theta);
        if let Ok(last) = self.last.lock()
            && let Some((at, r)) = last.as_ref()
            && *at == x
        {
            return Ok(r.clone());
        }
        let r = self.problem.residuals(&x)?;
        if let Ok(mut last) = self.last.lock() {
            *last = Some((x, r.clone()));
        }
        Ok(r)
    }

    /// Each response's J at the fit's parameters `theta`.
    pub fn costs(&self, theta: &DVector<f64>) -> Result<Vec<f64>, FitError> {
        let r = self.residuals(theta)?;
        Ok(self.problem.costs_of(&r))
    }

    /// The rows' sensitivities dy/dθ as (row, parameter, value) entries, a row's
    /// consecutive, the rows numbered from `first_row`.
    pub fn sensitivities(
        &self,
        theta: &DVector<f64>,
        difference: Difference,
        first_row: usize,
    ) -> Result<Vec<(usize, usize, f64)>, FitError> {
        let x = self.coefficients_of(theta);
        // (forward differences start from the cached residuals)
        let r0 = self.residuals(theta)?;
        let j = self.problem.sensitivities_from(&x, &r0, difference)?;
        let Some(block) = j.blocks.first() else { return Ok(Vec::new()) };
        let mut out = Vec::with_capacity(block.j.nrows() * block.cols.len());
        for i in 0..block.j.nrows() {
            for (k, &c) in block.cols.iter().enumerate() {
                let d = block.j[(i, k)];
                if d != 0.0 {
                    out.push((first_row + i, self.cols[c], d));
                }
            }
        }
        Ok(out)
    }

    /// A summary of the rows at the start and at the estimate.
    pub fn summary(&self, theta_start: &DVector<f64>, theta: &DVector<f64>) -> Result<FrequencyRows, FitError> {
        let (before, after) = (self.costs(theta_start)?, self.costs(theta)?);
        Ok(FrequencyRows {
            record: self.source.clone(),
            record_sha256: self.source_sha256.clone(),
            share: self.share,
            emphasis: self.emphasis,
            share_at_estimate: f64::NAN,
            model: self.problem.path,
            costs: self
                .problem
                .targets
                .iter()
                .zip(before.iter().zip(&after))
                .map(|(t, (b, a))| (t.label.clone(), *b, *a))
                .collect(),
            fitted: self.problem.targets.iter().map(|t| t.used).collect(),
            left_out: self.problem.left_out.clone(),
        })
    }
}

/// The fit in both domains: the output-error problem's time rows, then the
/// sweeps' frequency-response rows (after the prior rows, as channel
/// `outputs.len()` of the noise model).
pub struct JointProblem<M: SweepModel> {
    pub time: OutputErrorProblem<M>,
    pub frequency: FrequencyTerm<M>,
}

impl<M: SweepModel> JointProblem<M> {
    /// The time rows of `time` and the frequency rows of `sweeps` for its free
    /// coefficients.
    pub fn new(time: OutputErrorProblem<M>, sweeps: &Sweeps<M>) -> Result<Self, FitError> {
        if time.spec.options.method == super::spec::Method::FilterError {
            return Err(FitError::Refused {
                what: "fit in both domains".into(),
                detail: format!(
                    "is an output-error fit; the filter-error method (asked for by {} or --method) does not take \
                     frequency responses",
                    time.spec.origin
                ),
            });
        }
        let frequency = FrequencyTerm::new(sweeps, &time.base, &time.spec, &time.params, time.n_data_rows)?;
        Ok(Self { time, frequency })
    }

    /// The first frequency-response row (after the data and prior rows).
    pub fn frequency_first_row(&self) -> usize {
        self.time.n_rows()
    }

    /// The noise-model channel of the frequency rows.
    pub fn frequency_channel(&self) -> usize {
        self.time.outputs.len()
    }

    /// The time and prior rows `r`, then the frequency rows at `theta`.
    fn with_frequency_rows(&self, r: DVector<f64>, theta: &DVector<f64>) -> Result<DVector<f64>, FitError> {
        let rf = self.frequency.residuals(theta)?;
        let n = r.len();
        let mut out = DVector::zeros(n + rf.len());
        out.rows_mut(0, n).copy_from(&r);
        out.rows_mut(n, rf.len()).copy_from(&rf);
        Ok(out)
    }

    /// The time rows' sensitivities `j` with the frequency rows' entries after
    /// their priors, by `difference`.
    fn with_frequency_sensitivities(
        &self,
        mut j: BlockJacobian,
        theta: &DVector<f64>,
        difference: Difference,
    ) -> Result<BlockJacobian, FitError> {
        j.priors.extend(self.frequency.sensitivities(theta, difference, self.frequency_first_row())?);
        Ok(j)
    }
}

impl<M: SweepModel> LeastSquaresProblem for JointProblem<M> {
    type Error = FitError;

    fn bounds(&self) -> (DVector<f64>, DVector<f64>) {
        self.time.bounds()
    }

    fn scales(&self) -> DVector<f64> {
        self.time.scales()
    }

    fn step_tested(&self) -> Vec<bool> {
        self.time.step_tested()
    }

    fn residuals(&self, theta: &DVector<f64>) -> Result<DVector<f64>, FitError> {
        self.with_frequency_rows(self.time.residuals(theta)?, theta)
    }

    fn sensitivities(&self, theta: &DVector<f64>, difference: Difference) -> Result<BlockJacobian, FitError> {
        self.with_frequency_sensitivities(self.time.jacobian_with(theta, difference)?, theta, difference)
    }

    fn exact_params(&self) -> Vec<bool> {
        self.time.exact_params()
    }

    fn simulations(&self) -> u64 {
        self.time.simulations()
    }
}

impl<M: SweepModel> Estimator for JointProblem<M> {
    type Model = M;
    const METHOD: crate::fit::spec::Method = crate::fit::spec::Method::OutputError;
    const DOMAIN: crate::fit::spec::Domain = crate::fit::spec::Domain::Both;

    fn output_error(&self) -> &OutputErrorProblem<M> {
        &self.time
    }

    fn output_error_mut(&mut self) -> &mut OutputErrorProblem<M> {
        &mut self.time
    }

    fn n_rows(&self) -> usize {
        self.time.n_rows() + self.frequency.n_rows()
    }

    /// The time rows' channels, then the frequency rows' one.
    fn row_channels(&self) -> Vec<Option<usize>> {
        let mut v = self.time.row_channels();
        v.extend(std::iter::repeat_n(Some(self.frequency_channel()), self.frequency.n_rows()));
        v
    }

    /// The record's noise per output channel; the frequency rows have no noise
    /// of their own apart from the model's error: their RMS at the start, with
    /// their share's factor.
    fn probe_sigma(&self, r0: &DVector<f64>) -> Vec<f64> {
        let mut sigma = self.time.noise_sigma.clone();
        let rf = r0.rows(self.frequency_first_row(), self.frequency.n_rows());
        sigma.push((rf.norm_squared() / rf.len().max(1) as f64).sqrt() / self.frequency.emphasis);
        sigma
    }

    /// The frequency rows as one more channel, its weight's factor the
    /// emphasis that gives them their share.
    fn noise_model(&self, weights: Vec<f64>, ml: bool) -> NoiseModel {
        let mut w = weights;
        w.push(1.0);
        NoiseModel::new(self.row_channels(), w, ml).with_emphasis(self.frequency_channel(), self.frequency.emphasis)
    }

    fn predict_all(&self, theta: &DVector<f64>) -> Result<Predictions, FitError> {
        self.time.predict_all(theta)
    }

    fn residuals_of(&self, y: &[Vec<Vec<f64>>], theta: &DVector<f64>) -> Result<DVector<f64>, FitError> {
        self.with_frequency_rows(self.time.residuals_of(y, theta)?, theta)
    }

    /// Output error's change on the time rows; on the frequency rows, a channel
    /// read [`PER_SCALE`] high raises the flight's magnitude of every response
    /// it is the output of by 20·log10(1 + PER_SCALE) dB (0.086 dB), its
    /// phase unchanged.
    fn scale_residual_change(
        &self,
        _theta: &DVector<f64>,
        _y: &[Vec<Vec<f64>>],
        oi: usize,
    ) -> Result<DVector<f64>, FitError> {
        let mut v = measured_scale_change(&self.time, self.n_rows(), oi);
        let channel = self.time.outputs[oi];
        let db = 20.0 * (1.0 + PER_SCALE).log10();
        let p = &self.frequency.problem;
        // (the rows of each target: its magnitudes, then its phases)
        let mut row = self.time.n_rows();
        for t in &p.targets {
            if p.pairs.get(t.pair).is_some_and(|pair| pair.output == channel) {
                for (i, w) in t.weight.iter().enumerate() {
                    // (the rows `residuals` makes: within the frequency rows' count)
                    if let Some(x) = v.get_mut(row + i) {
                        *x += w * db;
                    }
                }
            }
            row += 2 * t.weight.len();
        }
        Ok(v)
    }

    fn statistics_jacobian(&self, theta: &DVector<f64>) -> Result<BlockJacobian, FitError> {
        let difference = self.time.statistics_difference();
        self.with_frequency_sensitivities(self.time.jacobian_with(theta, difference)?, theta, difference)
    }

    /// The frequency rows' scores (see the module).
    fn extra_scores(&self, jac: &BlockJacobian, w: &DVector<f64>, r: &DVector<f64>) -> Option<ExtraScores> {
        let first_row = self.frequency_first_row();
        let entries: Vec<(usize, usize, f64)> = jac.priors.iter().copied().filter(|e| e.0 >= first_row).collect();
        let problem = &self.frequency.problem;
        let meat = problem.score_covariance(&entries, w, r, first_row, jac.n_params);
        let white_meat = Some(problem.white_score_covariance(&entries, w, r, first_row, jac.n_params));
        Some(ExtraScores { first_row, meat, white_meat })
    }

    /// The time rows' sensitivities by [`OutputErrorProblem::reuse_jacobian`],
    /// and the frequency rows' entries in this problem's rows and parameters (a
    /// dropped coefficient's go with it).
    fn reuse_jacobian(&self, j: &BlockJacobian, from: &Self) -> Option<BlockJacobian> {
        let mut out = self.time.reuse_jacobian(j, &from.time)?;
        let (old_first, new_first) = (from.frequency_first_row(), self.frequency_first_row());
        for &(row, p, d) in j.priors.iter().filter(|e| e.0 >= old_first) {
            if let Some(q) = self.time.reused_parameter(p, &from.time) {
                out.priors.push((row - old_first + new_first, q, d));
            }
        }
        Some(out)
    }

    fn summary(
        &self,
        theta_start: &DVector<f64>,
        theta: &DVector<f64>,
        r: &DVector<f64>,
        noise: &NoiseModel,
        _std_errors: &[f64],
    ) -> Result<MethodSummary, FitError> {
        let mut rows = self.frequency.summary(theta_start, theta)?;
        // The share of the cost the frequency rows carry at the estimate, with
        // the final weights.
        let w = noise.row_weights();
        let part = |a: usize, b: usize| (a..b).map(|i| (w[i] * r[i]).powi(2)).sum::<f64>();
        rows.share_at_estimate = part(self.frequency_first_row(), r.len()) / part(0, r.len());
        Ok(MethodSummary::Joint(rows))
    }
}
