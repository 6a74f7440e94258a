//! A bounded Levenberg-Marquardt solver for argmin, with step halving and the
//! maximum-likelihood relaxation of the measurement-noise weights.
//!
//! Each iteration:
//! 1. (maximum likelihood, as an outer loop) once an iteration lowers the cost by
//!    less than `tol_relax`, the noise variance of every output channel is
//!    re-estimated from the residuals, R_c = mean(r_c²), and the rows of channel c
//!    are weighted by 1/sqrt(R_c) (the relaxation of SIDPAC and FVSysID);
//! 2. the sensitivities J = dy/dθ are computed (forward differences, in parallel;
//!    the statistics after the fit use central ones);
//! 3. parameters at a bound whose gradient pushes outward are held (active set);
//! 4. the damped normal equations (JᵀWJ + λ·diag(JᵀWJ)) δ = JᵀWr are solved;
//! 5. the step is halved (up to 6 times) until the cost falls; if it never does,
//!    λ grows tenfold and the step is solved again (up to 4 times);
//! 6. convergence is declared when the relative cost change is below `tol_cost`,
//!    every model parameter (coefficient, delay) moved less than `tol_step` of its
//!    standard error (from the
//!    pseudo-inverse of H, so that drift along a direction the record cannot see
//!    does not hold the fit up), and the noise variances changed less than 5 %
//!    (all three at once).
//!
//! The cost of different iterations is weighted differently (the weights are
//! re-estimated), so the result is the last iterate, not argmin's "best".

use argmin::core::{Error, IterState, KV, Problem, Solver, State, TerminationReason, TerminationStatus};
use nalgebra::{DMatrix, DVector};

use super::problem::{BlockJacobian, Difference, OutputErrorProblem, ParamKind};

/// The argmin state of the fit: parameters, residuals and the last Jacobian.
pub type LmState = IterState<DVector<f64>, (), BlockJacobian, (), DVector<f64>, f64>;

/// Convergence tests and limits.
#[derive(Debug, Clone, Copy)]
pub struct Tolerances {
    /// The weights are re-estimated when an iteration lowers the cost by less than this.
    pub tol_relax: f64,
    pub tol_cost: f64,
    pub tol_step: f64,
    pub tol_weights: f64,
    pub max_halvings: usize,
    pub max_lambda_increases: usize,
}

impl Default for Tolerances {
    fn default() -> Self {
        Self {
            tol_relax: 1e-3,
            tol_cost: 1e-4,
            tol_step: 0.1,
            tol_weights: 0.05,
            max_halvings: 6,
            max_lambda_increases: 4,
        }
    }
}

/// The solver.
#[derive(Debug, Clone)]
pub struct BoundedLm {
    pub lambda: f64,
    pub tol: Tolerances,
    /// Maximum-likelihood weights (re-estimated) or fixed ones.
    pub ml_weights: bool,
    /// Weight of each output channel (1/sigma, model units).
    pub channel_weights: Vec<f64>,
    /// Output channel of each row (None: prior rows, weight 1).
    row_outputs: Vec<Option<usize>>,
    lower: DVector<f64>,
    upper: DVector<f64>,
    scale: DVector<f64>,
    /// True for coefficients and delays (the step test's parameters).
    model_param: Vec<bool>,
    previous_cost: Option<f64>,
}

impl BoundedLm {
    pub fn new(problem: &OutputErrorProblem, ml_weights: bool, fixed_weights: Vec<f64>) -> Self {
        let p = &problem.params;
        Self {
            lambda: 1e-3,
            tol: Tolerances::default(),
            ml_weights,
            channel_weights: fixed_weights,
            row_outputs: problem.row_outputs(),
            lower: DVector::from_iterator(p.len(), p.iter().map(|p| p.lower)),
            upper: DVector::from_iterator(p.len(), p.iter().map(|p| p.upper)),
            scale: DVector::from_iterator(p.len(), p.iter().map(|p| p.scale)),
            model_param: p
                .iter()
                .map(|p| matches!(p.kind, ParamKind::Coefficient { .. } | ParamKind::Delay { .. }))
                .collect(),
            previous_cost: None,
        }
    }

    /// Weight of every row.
    pub fn row_weights(&self) -> DVector<f64> {
        DVector::from_iterator(
            self.row_outputs.len(),
            self.row_outputs.iter().map(|o| o.map(|c| self.channel_weights[c]).unwrap_or(1.0)),
        )
    }

    /// Re-estimate the channel weights from residuals; returns the largest relative
    /// change of a noise variance.
    pub fn update_weights(&mut self, r: &DVector<f64>) -> f64 {
        let n = self.channel_weights.len();
        let mut sum = vec![0.0; n];
        let mut count = vec![0usize; n];
        for (o, v) in self.row_outputs.iter().zip(r.iter()) {
            if let Some(c) = o {
                sum[*c] += v * v;
                count[*c] += 1;
            }
        }
        let mut change: f64 = 0.0;
        for c in 0..n {
            if count[c] == 0 {
                continue;
            }
            let var = (sum[c] / count[c] as f64).max(1e-16);
            let old = 1.0 / (self.channel_weights[c] * self.channel_weights[c]);
            change = change.max((var / old - 1.0).abs());
            self.channel_weights[c] = 1.0 / var.sqrt();
        }
        change
    }

    /// Weighted cost ½ Σ (w r)².
    pub fn cost(&self, r: &DVector<f64>) -> f64 {
        0.5 * r
            .iter()
            .zip(&self.row_outputs)
            .map(|(v, o)| {
                let w = o.map(|c| self.channel_weights[c]).unwrap_or(1.0);
                (w * v).powi(2)
            })
            .sum::<f64>()
    }

    fn clamp(&self, theta: &DVector<f64>) -> DVector<f64> {
        theta.zip_zip_map(&self.lower, &self.upper, |x, l, u| x.clamp(l, u))
    }
}

/// True for an iteration in which no step was taken.
fn accepted_none(_halvings: usize, rel_cost: f64, max_step: f64) -> bool {
    rel_cost == 0.0 && max_step == 0.0
}

/// Standard errors from the Gauss-Newton matrix (pseudo-inverse where singular).
fn marginal_std_errors(h: &DMatrix<f64>) -> Vec<f64> {
    let n = h.nrows();
    let s: Vec<f64> = (0..n).map(|i| 1.0 / h[(i, i)].abs().sqrt().max(1e-150)).collect();
    let scaled = DMatrix::from_fn(n, n, |i, j| h[(i, j)] * s[i] * s[j]);
    let inv = match scaled.clone().cholesky() {
        Some(c) => c.inverse(),
        None => scaled.svd(true, true).pseudo_inverse(1e-10).unwrap_or_else(|_| DMatrix::identity(n, n)),
    };
    (0..n).map(|i| if inv[(i, i)] >= 0.0 { inv[(i, i)].sqrt() * s[i] } else { f64::NAN }).collect()
}

/// Solve the damped normal equations for the free parameters; returns the step.
fn damped_step(h: &DMatrix<f64>, g: &DVector<f64>, free: &[usize], lambda: f64, n: usize) -> Option<DVector<f64>> {
    let k = free.len();
    let mut a = DMatrix::zeros(k, k);
    let mut b = DVector::zeros(k);
    for (ii, &i) in free.iter().enumerate() {
        b[ii] = -g[i];
        for (jj, &j) in free.iter().enumerate() {
            a[(ii, jj)] = h[(i, j)];
        }
        let d = h[(i, i)].max(1e-300);
        a[(ii, ii)] += lambda * d;
    }
    // Jacobi scaling keeps the solve well conditioned across parameter units.
    let s: Vec<f64> = (0..k).map(|i| 1.0 / a[(i, i)].abs().sqrt().max(1e-150)).collect();
    for i in 0..k {
        b[i] *= s[i];
        for j in 0..k {
            a[(i, j)] *= s[i] * s[j];
        }
    }
    let x = match a.clone().cholesky() {
        Some(ch) => ch.solve(&b),
        None => {
            let svd = a.svd(true, true);
            svd.solve(&b, 1e-12).ok()?
        }
    };
    let mut step = DVector::zeros(n);
    for (ii, &i) in free.iter().enumerate() {
        step[i] = x[ii] * s[ii];
    }
    step.iter().all(|v| v.is_finite()).then_some(step)
}

impl Solver<OutputErrorProblem, LmState> for BoundedLm {
    fn name(&self) -> &str {
        "bounded Levenberg-Marquardt (ML noise relaxation)"
    }

    fn init(
        &mut self,
        problem: &mut Problem<OutputErrorProblem>,
        state: LmState,
    ) -> Result<(LmState, Option<KV>), Error> {
        let theta = state.get_param().cloned().ok_or_else(|| Error::msg("the fit needs a starting point"))?;
        let theta = self.clamp(&theta);
        let r = problem.problem("simulation_sweeps", |p| p.residuals(&theta).map_err(Error::from))?;
        if self.ml_weights {
            self.update_weights(&r);
        }
        let cost = self.cost(&r);
        Ok((state.param(theta).residuals(r).cost(cost), Some(argmin::kv!("lambda" => self.lambda;))))
    }

    fn next_iter(
        &mut self,
        problem: &mut Problem<OutputErrorProblem>,
        mut state: LmState,
    ) -> Result<(LmState, Option<KV>), Error> {
        let theta = state.take_param().ok_or_else(|| Error::msg("no parameters in the fit state"))?;
        let mut r = state.take_residuals().ok_or_else(|| Error::msg("no residuals in the fit state"))?;
        let cost = self.cost(&r);
        let jac =
            problem.problem("jacobians", |p| p.jacobian_with(&theta, Difference::Forward).map_err(Error::from))?;
        // The residuals' Jacobian is -J: gradient g = -JᵀW²r, Gauss-Newton H = JᵀW²J.
        let w = self.row_weights();
        let (h, b) = jac.normal_equations(&w, &r);
        let g = -b;
        let n = theta.len();
        // Active set: hold parameters at a bound that the gradient pushes outward.
        let eps = |i: usize| 1e-12 * self.scale[i].max(1e-300);
        let free: Vec<usize> = (0..n)
            .filter(|&i| {
                !((theta[i] <= self.lower[i] + eps(i) && g[i] > 0.0)
                    || (theta[i] >= self.upper[i] - eps(i) && g[i] < 0.0))
            })
            .collect();
        let held = n - free.len();
        let mut accepted = None;
        let mut halvings = 0;
        'lambda: for _ in 0..=self.tol.max_lambda_increases {
            let Some(step) = damped_step(&h, &g, &free, self.lambda, n) else {
                self.lambda *= 10.0;
                continue;
            };
            let mut alpha = 1.0;
            for k in 0..=self.tol.max_halvings {
                let trial = self.clamp(&(&theta + alpha * &step));
                // A trial the model cannot trim or fly is a failed step, not a failed fit.
                if let Ok(rt) = problem.problem("simulation_sweeps", |p| p.residuals(&trial).map_err(Error::from)) {
                    let ct = self.cost(&rt);
                    if ct.is_finite() && ct < cost {
                        accepted = Some((trial, rt, ct));
                        halvings = k;
                        break 'lambda;
                    }
                }
                alpha *= 0.5;
            }
            self.lambda *= 10.0;
        }
        let (theta_new, rel_cost, max_step) = match accepted {
            Some((trial, rt, ct)) => {
                let rel = (cost - ct) / cost.max(1e-300);
                let sigma = marginal_std_errors(&h);
                // The step test looks at the model's parameters (coefficients, delays):
                // nuisance parameters may drift along a valley of no consequence.
                let step = (0..n)
                    .filter(|&i| self.model_param[i])
                    .map(|i| (trial[i] - theta[i]).abs() / sigma[i].max(1e-300))
                    .fold(0.0, f64::max);
                self.lambda = (self.lambda / 3.0).max(1e-7);
                r = rt;
                (trial, rel, step)
            }
            // No step lowers the cost: the minimum for these weights is reached.
            None => (theta, 0.0, 0.0),
        };
        // Relaxation: the noise weights are re-estimated once the fit has settled for
        // the current ones (an outer loop), never in the middle of a descent.
        let settled = rel_cost < self.tol.tol_relax && max_step < 1.0;
        let mut weight_change = f64::NAN;
        if self.ml_weights && settled {
            weight_change = self.update_weights(&r);
        }
        let weights_final = !self.ml_weights || weight_change < self.tol.tol_weights;
        // Converged: the step and the cost change are negligible (or the cost no longer
        // moves at all) with weights that no longer change.
        let converged = settled
            && weights_final
            && ((rel_cost < self.tol.tol_cost && max_step < self.tol.tol_step) || rel_cost < 1e-9);
        let cost_now = self.cost(&r);
        self.previous_cost = Some(cost_now);
        let mut kv = argmin::kv!(
            "lambda" => self.lambda;
            "halvings" => halvings as u64;
            "held_at_bounds" => held as u64;
            "relative_cost_change" => rel_cost;
            "max_relative_step" => max_step;
            "weights_updated" => weight_change.is_finite();
        );
        if weight_change.is_finite() {
            kv.insert("weight_change", weight_change.into());
        }
        let state = state.param(theta_new).residuals(r).cost(cost_now).jacobian(jac);
        let state = if converged {
            state.terminate_with(TerminationReason::SolverConverged)
        } else if accepted_none(halvings, rel_cost, max_step) && weights_final {
            state.terminate_with(TerminationReason::SolverExit(
                "no step lowers the cost further (converged to working precision)".into(),
            ))
        } else {
            state
        };
        Ok((state, Some(kv)))
    }

    fn terminate(&mut self, _state: &LmState) -> TerminationStatus {
        if self.lambda > 1e12 {
            TerminationStatus::Terminated(TerminationReason::SolverExit(
                "damping grew without bound: the fit diverged".into(),
            ))
        } else {
            TerminationStatus::NotTerminated
        }
    }
}
