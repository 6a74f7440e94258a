//! A fit in both domains (`fit --domain both`): the time histories of the steps
//! and multisteps and the sweeps' on-axis frequency responses in one cost.
//!
//! The frequency rows are those of the frequency-domain fit
//! ([`crate::freq::fit::FrequencyProblem`]: per on-axis response with a coherent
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

use super::FitError;
use super::params::{Param, ParamKind};
use super::sensitivity::Difference;
use super::solver::LeastSquaresProblem;
use super::spec::FitSpec;
use crate::coeffs::Coefficients;
use crate::freq::analysis::Analysis;
use crate::freq::fit::FrequencyProblem;
use crate::record::FlightRecord;
use crate::record::maneuver::Maneuver;

/// The sweeps a fit in both domains matches: their record (the fit's own, or a
/// companion), the maneuvers found in it, their analysis (the flight's
/// responses), and the loading to fly them at.
#[derive(Debug, Clone)]
pub struct Sweeps {
    pub record: FlightRecord,
    pub maneuvers: Vec<Maneuver>,
    pub analysis: Analysis,
    /// Gross weight (lb) and c.g. station (in) given on the command line; else
    /// the sweep record's metadata, else the starting set's.
    pub weight_lb: Option<f64>,
    pub cg_station_in: Option<f64>,
}

/// Neighbouring frequencies of a response whose scores the sandwich's B
/// correlates (Bartlett weights): over 20 points log-spaced across a band of about
/// a decade, three neighbours span about 0.1 Hz at 0.3 Hz and 0.8 Hz at 2 Hz,
/// the resolution of the composite's longest and shortest Hann windows there.
pub const SCORE_LAG_POINTS: usize = 3;

/// The frequency rows of a fit in both domains.
#[derive(Debug)]
pub struct FrequencyTerm {
    pub problem: FrequencyProblem,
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

impl Clone for FrequencyTerm {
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

impl FrequencyTerm {
    /// The frequency rows of `sweeps` for the free coefficients of `spec` (the
    /// coefficients among `params`), from `base`, beside `n_time_rows` time rows.
    pub fn new(
        sweeps: &Sweeps,
        base: &Coefficients,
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
        let md = &sweeps.record.metadata;
        let at_loading = crate::coeffs::loading::with_loading(
            base,
            sweeps.weight_lb.or(md.gross_weight_lb),
            sweeps.cg_station_in.or(md.cg_station_in),
        )?;
        let problem = FrequencyProblem::new(&sweeps.analysis, &sweeps.record, &sweeps.maneuvers, &at_loading, spec)?;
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

    /// The frequency rows' part of the sandwich's B (see the module): the score
    /// of each of a response's frequencies, g_i = Σ w²·r·∂y/∂θ over its magnitude
    /// and phase rows, with the Bartlett-weighted products of neighbours up to
    /// [`SCORE_LAG_POINTS`] apart, as the time rows' are over their lag window:
    /// the points come from smoothed spectra, and neighbours share their errors.
    /// `entries` are the rows' sensitivities, numbered from `first_row`.
    pub fn score_covariance(
        &self,
        entries: &[(usize, usize, f64)],
        w: &DVector<f64>,
        r: &DVector<f64>,
        first_row: usize,
        n_params: usize,
    ) -> nalgebra::DMatrix<f64> {
        let n_points = crate::freq::metrics::N_COST;
        let n_targets = self.problem.targets.len();
        // g[target][point] as a dense vector over the parameters.
        let mut g = vec![DVector::<f64>::zeros(n_params); n_targets * n_points];
        for &(row, p, d) in entries {
            let local = row - first_row;
            let (t, within) = (local / (2 * n_points), local % (2 * n_points));
            if t >= n_targets {
                continue;
            }
            g[t * n_points + within % n_points][p] += w[row] * w[row] * r[row] * d;
        }
        let mut b = nalgebra::DMatrix::<f64>::zeros(n_params, n_params);
        for t in 0..n_targets {
            let pts = &g[t * n_points..(t + 1) * n_points];
            for i in 0..n_points {
                b += &pts[i] * pts[i].transpose();
                for lag in (1..=SCORE_LAG_POINTS).take_while(|l| i + l < n_points) {
                    let c = 1.0 - lag as f64 / (SCORE_LAG_POINTS as f64 + 1.0);
                    let x = &pts[i] * pts[i + lag].transpose();
                    b += c * (&x + x.transpose());
                }
            }
        }
        b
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
        })
    }
}

/// What the frequency rows of a fit in both domains came to.
#[derive(Debug, Clone, PartialEq)]
pub struct FrequencyRows {
    /// The sweeps' record, and its SHA-256.
    pub record: String,
    pub record_sha256: Option<String>,
    /// The share of the cost they carry, and their weight's factor.
    pub share: f64,
    pub emphasis: f64,
    /// The share they carry at the estimate, with the final weights.
    pub share_at_estimate: f64,
    pub model: super::spec::FrequencyModel,
    /// Each response: label, J at the start, J at the estimate.
    pub costs: Vec<(String, f64, f64)>,
}

impl FrequencyRows {
    /// The sums of J at the start and at the estimate.
    pub fn totals(&self) -> (f64, f64) {
        self.costs.iter().fold((0.0, 0.0), |(a, b), c| (a + c.1, b + c.2))
    }
}
