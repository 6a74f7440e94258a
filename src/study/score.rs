//! The score (Lagrange-multiplier) test of a fit's extensions at its optimum:
//! how much an added parameter would lower the likelihood, from the
//! sensitivities at the fit's estimate alone, without refitting.
//!
//! At the optimum θ̂ of a fit, with the residuals r, the sensitivities J
//! (dy/dθ) of the fit's parameters and of the added ones, and each channel's
//! maximum-likelihood weight w_c² = 1/σ̂_c² (the mean squared residual), the
//! Gauss-Newton model of the concentrated negative log-likelihood
//! ([`crate::lsq::significance`]) gives the statistic
//!
//! `LM = gᵀ M⁻¹ g − g_Nᵀ M_NN⁻¹ g_N`,  g = JᵀW²r, M = JᵀW²J,
//!
//! over the extended parameters and over the fit's own (N) alone: twice the
//! fall of the negative log-likelihood that one Gauss-Newton step of the
//! extended model promises beyond one of the fit's own (zero when the fit has
//! converged; the second term keeps a fit that stopped a little short from
//! being credited to the extension).  It is the likelihood-ratio statistic's
//! first-order equivalent (Rao 1948; Jategaonkar, *Flight Vehicle System
//! Identification*, 2nd ed., sec. 6.4 on model structure determination; Morelli
//! & Klein, *Aircraft System Identification*, sec. 5.4), and is corrected for
//! colored residuals as the likelihood ratio is: divided by the added
//! direction's colored-residual (sandwich) variance over its Cramér-Rao one,
//! with the meat of the residuals the step promises (as the likelihood ratio
//! takes it from the extended fit's): the residuals at the fit hold what the
//! extension would explain, systematic and slow, and their meat would
//! inflate the variance of exactly the direction under test (on a record whose
//! tail-rotor damping differs between hover and 60 kt, 730 times its
//! Cramér-Rao variance against 1.0 at the extended fit).
//!
//! The extensions are given as columns of one problem that carries them all
//! ([`Column`]): a parameter of that problem (a structure switch freed, at the
//! fit's value), or a parameter's sensitivity over the maneuvers of one
//! condition only (a coefficient's value at one point of a schedule on airspeed,
//! whose other points keep the fit's value: every maneuver flies its own
//! condition's point).  One sensitivity pass of that problem serves every
//! candidate; each candidate then costs a few dense products of the size of the
//! problem.
//!
//! An added parameter at one of its bounds whose promised step leaves the box
//! promises nothing (statistic 0: the constrained optimum stays at the bound);
//! a scheduled coefficient at a bound is not screened ([`ScoreTest::at_bound`]:
//! its points may move apart only one way, which a refit settles).

use nalgebra::{DMatrix, DVector};

use crate::fit::error::FitError;
use crate::fit::problem::OutputErrorProblem;
use crate::fit::result::Likelihood;
use crate::fit::spec::FitSpec;
use crate::fit::stats;
use crate::lsq::jacobian::{BlockJacobian, spd_inverse};
use crate::lsq::noise::NoiseModel;
use crate::lsq::significance::LikelihoodRatio;
use crate::record::FlightRecord;
use crate::record::maneuver::{Condition, Maneuver};
use crate::system::Model;

/// An added column of a score test.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Column {
    /// A parameter of the base problem, over every row.
    Param(usize),
    /// A parameter's sensitivity over the rows of the maneuvers at one
    /// condition (its index in [`ScoreBase::condition_kt`]) only.
    AtCondition { param: usize, condition: usize },
}

/// The normal equations of one condition's maneuvers (no prior rows).
struct Part {
    h: DMatrix<f64>,
    g: DVector<f64>,
}

/// A fit's point, its sensitivities and their products, for the score tests of
/// extensions.
pub struct ScoreBase<M: Model> {
    pub problem: OutputErrorProblem<M>,
    pub theta: DVector<f64>,
    r: DVector<f64>,
    jac: BlockJacobian,
    /// The fit's own parameters: every one but the `extensions`.
    null: Vec<usize>,
    /// The row weights (each channel's maximum-likelihood weight at the point).
    w: DVector<f64>,
    /// The whole problem's normal equations (priors in), and the priors' meat.
    h: DMatrix<f64>,
    g: DVector<f64>,
    prior_meat: DMatrix<f64>,
    /// Each condition's airspeed (the maneuvers' `condition_kt`), and its part.
    pub condition_kt: Vec<f64>,
    parts: Vec<Part>,
    /// g_Nᵀ M_NN⁻¹ g_N: what one step of the fit's own parameters promises.
    null_gain: f64,
    /// The concentrated likelihood at the point.
    pub likelihood: Likelihood,
}

/// One extension's score test.
#[derive(Debug, Clone)]
pub struct ScoreTest {
    /// The test: `statistic` the score statistic, `corrected` by the colored
    /// residuals, its p-value and ΔBIC as the likelihood ratio's.
    pub test: LikelihoodRatio,
    /// The one Gauss-Newton step of the extended model: the change of each of
    /// the fit's own parameters (in [`ScoreBase::null_params`] order), then of
    /// each added column.
    pub step: DVector<f64>,
    /// The extended model's covariance at the point (the colored-residual
    /// sandwich, in the same order).
    pub covariance: DMatrix<f64>,
    /// Its Cramér-Rao covariance.
    pub covariance_cr: DMatrix<f64>,
    /// Per condition: the residual variance fall the step promises.
    pub variance_fall: Vec<(Condition, f64)>,
    /// A scheduled coefficient at one of its bounds: the test is not to be
    /// trusted (a refit settles it).
    pub at_bound: bool,
}

impl ScoreTest {
    /// The one-step change and standard error of a combination of the extended
    /// parameters (positions in the step's order, weights): the larger of its
    /// sandwich and Cramér-Rao standard errors, as a fit reports them.
    pub fn combination(&self, terms: &[(usize, f64)]) -> (f64, f64) {
        let change: f64 = terms.iter().map(|&(i, x)| x * self.step[i]).sum();
        let var = crate::lsq::significance::quad_form(&self.covariance, terms);
        let var_cr = crate::lsq::significance::quad_form(&self.covariance_cr, terms);
        (change, var.max(var_cr).max(0.0).sqrt())
    }
}

impl<M: Model> ScoreBase<M> {
    /// The problem of `record`'s `maneuvers` by `spec` (which frees every
    /// extension's parameter, labels `extensions`) from `base`, at the parameters
    /// `warm` (by label: the fit's estimate; an extension's parameter absent
    /// there starts at its value in `base`): one simulation and one sensitivity
    /// pass.
    // Arguments: the fit's inputs as `fit::run` takes them, the warm start and the extensions; see `fit::run_both`.
    #[allow(clippy::too_many_arguments)]
    pub fn new(
        record: &FlightRecord,
        maneuvers: &[Maneuver],
        model: &M,
        base: &M::Set,
        spec: &FitSpec,
        warm: &[(String, f64)],
        extensions: &[String],
    ) -> Result<ScoreBase<M>, FitError> {
        let selected: Vec<Maneuver> = crate::fit::run::select(maneuvers, spec).into_iter().cloned().collect();
        let base = spec.structured_start(base)?;
        let mut problem = OutputErrorProblem::new(record, &selected, model.clone(), base, spec)?;
        crate::fit::run::apply_warm(&mut problem, warm);
        let theta = problem.initial();
        let r = problem.residuals(&theta)?;
        let jac = problem.jacobian(&theta)?;
        // Each channel's maximum-likelihood weight at the point: the
        // concentrated likelihood's curvature.
        let mut noise = NoiseModel::new(problem.row_channels(), vec![1.0; problem.outputs.len()], true);
        noise.estimate(&r);
        let w = noise.row_weights();
        let channels = problem.row_channels();
        let (h, g) = jac.normal_equations(&w, &r);
        let prior_meat = stats::prior_meat(&jac, &w, &r, &channels, usize::MAX);
        let mut condition_kt: Vec<f64> = Vec::new();
        for md in &problem.maneuvers {
            let kt = md.condition_kt();
            if !condition_kt.contains(&kt) {
                condition_kt.push(kt);
            }
        }
        let parts = condition_kt
            .iter()
            .map(|&kt| {
                let at = |blk: &crate::lsq::jacobian::JacBlock| problem.maneuvers[blk.maneuver].condition_kt() == kt;
                let (h, g) = jac.normal_equations_of(&w, &r, at, false);
                Part { h, g }
            })
            .collect();
        let null: Vec<usize> =
            (0..problem.params.len()).filter(|&i| !extensions.contains(&problem.params[i].label)).collect();
        let m_nn = DMatrix::from_fn(null.len(), null.len(), |a, c| h[(null[a], null[c])]);
        let g_n = DVector::from_fn(null.len(), |a, _| g[null[a]]);
        let null_gain = g_n.dot(&(spd_inverse(&m_nn) * &g_n));
        let likelihood = crate::fit::run::likelihood_of(&problem, &r);
        Ok(ScoreBase { problem, theta, r, jac, null, w, h, g, prior_meat, condition_kt, parts, null_gain, likelihood })
    }

    /// The fit's own parameters (the base problem's indices), in the order of a
    /// test's step.
    pub fn null_params(&self) -> &[usize] {
        &self.null
    }

    /// The index of a parameter of the base problem by its label.
    pub fn param(&self, label: &str) -> Option<usize> {
        self.problem.params.iter().position(|p| p.label == label)
    }

    /// The index of the condition flown at `kt`.
    pub fn condition(&self, kt: f64) -> Option<usize> {
        self.condition_kt.iter().position(|&c| c == kt)
    }

    /// The score test of the fit extended by `added`.
    pub fn test(&self, added: &[Column]) -> ScoreTest {
        let cols: Vec<Column> = self.null.iter().map(|&p| Column::Param(p)).chain(added.iter().copied()).collect();
        let n = cols.len();
        let hs: Vec<&DMatrix<f64>> = self.parts.iter().map(|p| &p.h).collect();
        let m = DMatrix::from_fn(n, n, |a, c| entry(&self.h, &hs, cols[a], cols[c]));
        let g = DVector::from_fn(n, |a, _| match cols[a] {
            Column::Param(p) => self.g[p],
            Column::AtCondition { param, condition } => self.parts[condition].g[param],
        });
        let cov_cr = spd_inverse(&m);
        let mut step = &cov_cr * &g;
        let mut statistic = (g.dot(&step) - self.null_gain).max(0.0);
        // An added parameter at a bound, the step leaving the box: nothing to gain.
        let mut at_bound = false;
        for (a, col) in cols.iter().enumerate().skip(self.null.len()) {
            let (p, whole) = match *col {
                Column::Param(p) => (p, true),
                Column::AtCondition { param, .. } => (param, false),
            };
            let par = &self.problem.params[p];
            let v = self.theta[p];
            let tol = 1e-9 * par.scale.max(v.abs()).max(1e-12);
            let (low, high) = (v - par.lower <= tol, par.upper - v <= tol);
            if whole {
                if (low && step[a] < 0.0) || (high && step[a] > 0.0) {
                    statistic = 0.0;
                    step.fill(0.0);
                }
            } else if low || high {
                at_bound = true;
            }
        }
        // The residuals the step promises: r − J·step.
        let mut r = self.r.clone();
        let mut position = vec![None; self.problem.params.len()];
        for (a, &p) in self.null.iter().enumerate() {
            position[p] = Some(a);
        }
        for blk in &self.jac.blocks {
            let kt = self.problem.maneuvers[blk.maneuver].condition_kt();
            let mut s = DVector::zeros(blk.cols.len());
            for (c, &p) in blk.cols.iter().enumerate() {
                s[c] = position[p].map_or(0.0, |a| step[a]);
                for (a, col) in cols.iter().enumerate().skip(self.null.len()) {
                    match *col {
                        Column::Param(q) if q == p => s[c] += step[a],
                        Column::AtCondition { param, condition }
                            if param == p && self.condition_kt[condition] == kt =>
                        {
                            s[c] += step[a];
                        }
                        _ => {}
                    }
                }
            }
            let dy = &blk.j * s;
            for (i, d) in dy.iter().enumerate() {
                r[blk.first_row + i] -= d;
            }
        }
        let promised = crate::fit::run::likelihood_of(&self.problem, &r);
        // Their meat, each condition's maneuvers apart (the meat is a sum over
        // maneuvers), and the sandwich.
        let meats: Vec<DMatrix<f64>> = self
            .condition_kt
            .iter()
            .map(|&kt| {
                let at =
                    |blk: &crate::lsq::jacobian::JacBlock| self.problem.maneuvers[blk.maneuver].condition_kt() == kt;
                symmetric(stats::colored_meat_where(&self.problem, &self.jac, &self.w, std::slice::from_ref(&r), at))
            })
            .collect();
        let whole = meats.iter().fold(self.prior_meat.clone(), |acc, b| acc + b);
        let bs: Vec<&DMatrix<f64>> = meats.iter().collect();
        let b = DMatrix::from_fn(n, n, |a, c| entry(&whole, &bs, cols[a], cols[c]));
        let covariance = symmetric(&cov_cr * b * &cov_cr);
        let ratios: Vec<f64> =
            (self.null.len()..n).map(|a| covariance[(a, a)] / cov_cr[(a, a)]).filter(|x| x.is_finite()).collect();
        let correction = if ratios.is_empty() { 1.0 } else { ratios.iter().sum::<f64>() / ratios.len() as f64 };
        let test = LikelihoodRatio::new(0.5 * statistic, 0.0, correction, added.len(), self.likelihood.n_rows);
        ScoreTest {
            test,
            step,
            covariance,
            covariance_cr: cov_cr,
            variance_fall: self.likelihood.variance_fall(&promised),
            at_bound,
        }
    }
}

/// An entry of a matrix over the extended columns `a`, `c`, from the whole
/// problem's matrix and each condition's part of it.
fn entry(whole: &DMatrix<f64>, parts: &[&DMatrix<f64>], a: Column, c: Column) -> f64 {
    match (a, c) {
        (Column::Param(p), Column::Param(q)) => whole[(p, q)],
        (Column::Param(p), Column::AtCondition { param: q, condition: k })
        | (Column::AtCondition { param: q, condition: k }, Column::Param(p)) => parts[k][(p, q)],
        (Column::AtCondition { param: p, condition: k1 }, Column::AtCondition { param: q, condition: k2 }) => {
            if k1 == k2 { parts[k1][(p, q)] } else { 0.0 }
        }
    }
}

fn symmetric(m: DMatrix<f64>) -> DMatrix<f64> {
    0.5 * (&m + m.transpose())
}
