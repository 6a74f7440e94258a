//! The filter-error method's iterations: the relaxation of the innovations'
//! covariance R between short runs of Gauss-Newton (bounded
//! Levenberg-Marquardt) iterations, with Jategaonkar's compensation of the
//! turbulence intensities (see the module [`super`]).

use nalgebra::DVector;

use super::problem::FilterErrorProblem;
use crate::fit::error::FitError;
use crate::fit::params::ParamKind;
use crate::lsq::jacobian::BlockJacobian;
use crate::lsq::noise::NoiseModel;
use crate::lsq::profile::Profile;
use crate::lsq::solve::solve_with_profile;
use crate::lsq::solver::{BoundedLm, LeastSquaresProblem, Outcome};
use crate::system::Model;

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
    pub profile: Profile,
}

/// Each channel's mean square over the data rows of `r`.
fn mean_squares<M: Model>(problem: &FilterErrorProblem<M>, r: &DVector<f64>) -> Vec<f64> {
    let n = problem.oe.outputs.len();
    let (mut s, mut c) = (vec![0.0; n], vec![0usize; n]);
    for b in &problem.oe.blocks {
        for i in 0..b.samples.len() {
            s[b.output] += r[b.first_row + i].powi(2);
            c[b.output] += 1;
        }
    }
    (0..n).map(|o| if c[o] > 0 { (s[o] / c[o] as f64).max(1e-16) } else { 1.0 }).collect()
}

/// The filter-error fit of `problem` from `theta0`: the relaxation of R and the
/// Gauss-Newton iterations (see the module), at most `max_iterations` of them.
pub fn relax<M: Model>(
    problem: &FilterErrorProblem<M>,
    theta0: &DVector<f64>,
    max_iterations: u64,
) -> Result<Relaxed, FitError> {
    let n_out = problem.oe.outputs.len();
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
            let old = problem.measurement_noise();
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
    let mut profile = Profile::new();
    let mut updates = 0;
    // (one estimate of R from the filtered innovations before any step)
    let rf = problem.residuals(&theta)?;
    r = mean_squares(problem, &rf);
    measurement(&theta, &r)?;
    let rf = problem.residuals(&theta)?;
    r = mean_squares(problem, &rf);
    let mut last = ln_det(&r);
    history.push(last);
    let mut carried: Option<BlockJacobian> = None;
    // The compensation speeds the early descent; once det R rises again it only
    // rocks R and the intensities back and forth (a two-cycle that decays
    // slowly), and is dropped.
    let mut compensating = true;
    while iterations < max_iterations {
        let noise = NoiseModel::new(problem.oe.row_channels(), weights(&r), false);
        let mut solver = BoundedLm::new(problem, noise);
        // (the last solve's sensitivities start this one: R moved, the
        // sensitivities little)
        if let Some(j) = carried.take() {
            solver = solver.with_jacobian(j, theta.clone());
        }
        let steps = INNER_ITERATIONS.min(max_iterations - iterations);
        let solved = solve_with_profile(problem, solver, &theta, steps, &mut profile)?;
        let (t, inner, it, j) = (solved.theta, solved.outcome, solved.iterations, solved.carried);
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
        noise: NoiseModel::new(problem.oe.row_channels(), weights(&r), false),
        ln_det_r: history,
        profile,
    })
}

/// diag(C P Cᵀ) of the maneuvers' gains at `theta`, averaged by their rows.
fn mean_cpc<M: Model>(problem: &FilterErrorProblem<M>, theta: &DVector<f64>) -> Result<Vec<f64>, FitError> {
    let oe = &problem.oe;
    let n_out = oe.outputs.len();
    let models = oe.models_at(theta)?;
    let (mut sum, mut rows) = (vec![0.0; n_out], vec![0usize; n_out]);
    for mi in 0..oe.maneuvers.len() {
        let t = oe.trim_maneuver(models.of(mi), mi)?;
        let g = problem.filter_gain(models.of(mi), &t, theta, mi)?;
        for b in oe.blocks.iter().filter(|b| b.maneuver == mi) {
            sum[b.output] += g.cpc[b.output] * b.samples.len() as f64;
            rows[b.output] += b.samples.len();
        }
    }
    Ok((0..n_out).map(|o| if rows[o] > 0 { sum[o] / rows[o] as f64 } else { 0.0 }).collect())
}

/// Jategaonkar's F-compensation (eq. 5.41) of the turbulence intensities in
/// `theta` after R went from `r_old` to `r_new`; `None` if there are none.
fn compensate<M: Model>(
    problem: &FilterErrorProblem<M>,
    theta: &DVector<f64>,
    r_old: &[f64],
    r_new: &[f64],
) -> Result<Option<DVector<f64>>, FitError> {
    let oe = &problem.oe;
    let mut out = theta.clone();
    let mut any = false;
    let models = oe.models_at(theta)?;
    for (j, p) in oe.params.iter().enumerate() {
        let ParamKind::Turbulence { maneuvers, disturbance, .. } = &p.kind else { continue };
        let Some(&mi) = maneuvers.first() else { continue };
        let t = oe.trim_maneuver(models.of(mi), mi)?;
        let gain = problem.filter_gain(models.of(mi), &t, theta, mi)?;
        // (the outputs' column of the disturbance's first shaping state: a
        // multiple of the gust's own, which the ratio below does not see)
        let Some(&(first, _)) = gain.shaping.states.get(*disturbance) else { continue };
        let col = gain.states.len() + first;
        let (mut num, mut den) = (0.0, 0.0);
        for o in 0..oe.outputs.len() {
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
