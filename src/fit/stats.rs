//! The statistics a flight-test engineer reads before trusting an estimate.
//!
//! - **Cramér-Rao bounds**: the inverse of the information matrix
//!   M = (WJ)ᵀ(WJ) (W: the noise weights, J: output sensitivities).
//! - **Colored-residual correction** (after Morelli & Klein, NASA CR-194893, 1994):
//!   Cov = M⁻¹ B M⁻¹, with B the lag-windowed autocovariance of the per-sample
//!   score g(k) = Σ_c S_c(k)ᵀ R_c⁻¹ v_c(k) (the Newey-West form of their
//!   Σ_i Σ_j S(i)ᵀ R⁻¹ R_vv(i−j) R⁻¹ S(j)), per maneuver, over `colored_lag_s` with
//!   Bartlett weights (which keeps it positive semi-definite).  The score sums the
//!   channels of one instant, so residuals correlated across channels (a lateral
//!   mismatch seen in p, φ and a_y at once) count, as they do in Morelli's R_vv.
//!   With white residuals it equals the Cramér-Rao bound.
//! - **Correlations** from the corrected covariance; pairs above the spec's limit.
//! - **Insensitivity** (Tischler's I%): 1/sqrt(M_ii), the standard error the
//!   parameter would have if every other were known, in percent of its value.
//! - **Insensitive directions**: the SVD of the weighted sensitivity matrix with
//!   columns scaled to the parameters' magnitudes; singular values below 1e-3 of
//!   the largest, with the parameters that make up each such direction.

use nalgebra::{DMatrix, DVector};
use rayon::prelude::*;
use serde::Serialize;

use super::estimator::{ExtraScores, InputNoiseScores};
use super::problem::OutputErrorProblem;
use crate::lsq::colored::bartlett_smoothed;
use crate::lsq::jacobian::{BlockJacobian, JacBlock, spd_inverse};
use crate::lsq::noise::NoiseModel;
use crate::system::Model;

/// Covariances and what derives from them.
#[derive(Debug, Clone)]
pub struct Statistics {
    pub information: DMatrix<f64>,
    pub covariance_cr: DMatrix<f64>,
    pub covariance: DMatrix<f64>,
    pub std_error_cr: Vec<f64>,
    pub std_error: Vec<f64>,
    pub correlation: DMatrix<f64>,
    pub insensitivity: Vec<f64>,
    pub directions: Vec<Direction>,
    /// Relative singular values of the coefficients' scaled information, largest first.
    pub singular_values: Vec<f64>,
    /// Each parameter's share of its variance (the square of its standard
    /// error) that the measured inputs' noise accounts for (the control
    /// sensors' and the bar history's gyros'); empty where the estimator takes
    /// the inputs as exact.
    pub input_noise_share: Vec<f64>,
    /// The part of that share from the roll and pitch gyros' noise in the
    /// stabilizer bar's history alone (the rest is the controls', up to the
    /// draws' sampling of the two sources' cross terms: a few per cent of a
    /// variance at 64 draws).
    pub input_noise_share_gyros: Vec<f64>,
}

/// A direction in parameter space the record barely sees.
#[derive(Debug, Clone, Serialize, schemars::JsonSchema)]
pub struct Direction {
    /// Singular value relative to the largest (of the coefficients' scaled information).
    #[schemars(with = "crate::json::Num")]
    pub relative_singular_value: f64,
    /// Standard error of the unit combination, percent of the coefficients'
    /// values (null where the record does not see the direction at all).
    #[schemars(with = "crate::json::Num")]
    pub std_error_percent: f64,
    /// (parameter label, component of the unit direction), largest first.
    pub components: Vec<(String, f64)>,
}

/// The colored-residual correction's B of the maneuvers' rows (the sandwich's
/// meat without the prior and added rows): the score of each sample,
/// g(k) = Σ_c w_c² J_c(k) r_c(k) (all channels of the instant together, so that
/// correlations between channels count as well as those in time), and
/// B = Σ_τ bartlett(τ) Σ_k g(k) g(k+τ)ᵀ over the lag window, per maneuver, with
/// the sensitivities `jac`, the row weights `w` and the residuals `r`.
pub fn colored_meat<M: Model>(
    problem: &OutputErrorProblem<M>,
    jac: &BlockJacobian,
    w: &DVector<f64>,
    r: &DVector<f64>,
) -> DMatrix<f64> {
    colored_meat_mean(problem, jac, w, std::slice::from_ref(r))
}

/// The mean of [`colored_meat`] over the residual vectors `rs` (one matrix
/// product per maneuver over every vector's scores: what the input-noise
/// estimator's draws take, [`super::input_noise`]).
pub fn colored_meat_mean<M: Model>(
    problem: &OutputErrorProblem<M>,
    jac: &BlockJacobian,
    w: &DVector<f64>,
    rs: &[DVector<f64>],
) -> DMatrix<f64> {
    colored_meat_where(problem, jac, w, rs, |_| true)
}

/// [`colored_meat_mean`] of the maneuvers `keep` selects (by their block): the
/// part of the meat that one condition's maneuvers give (the score test of a
/// schedule, [`crate::study::score`]).
pub fn colored_meat_where<M: Model>(
    problem: &OutputErrorProblem<M>,
    jac: &BlockJacobian,
    w: &DVector<f64>,
    rs: &[DVector<f64>],
    keep: impl Fn(&JacBlock) -> bool + Sync,
) -> DMatrix<f64> {
    let n = jac.n_params;
    let mut meat = DMatrix::zeros(n, n);
    if rs.is_empty() {
        return meat;
    }
    let lag_max = (problem.spec.options.colored_lag_s / problem.maneuvers.first().map(|d| d.dt_s).unwrap_or(0.01))
        .round() as usize;
    let parts: Vec<(Vec<usize>, DMatrix<f64>)> = jac
        .blocks
        .par_iter()
        .filter(|blk| keep(blk))
        .map(|blk| {
            let mi = blk.maneuver;
            let n_samples = problem.maneuvers[mi].n;
            let nc = blk.cols.len();
            let lags = lag_max.min(n_samples.saturating_sub(1));
            // Every vector's scores and their Bartlett smoothing, side by side:
            // columns (vector, sample), rows the block's parameters.
            let mut gs = DMatrix::zeros(nc, n_samples * rs.len());
            let mut hs = DMatrix::zeros(nc, n_samples * rs.len());
            for (v, r) in rs.iter().enumerate() {
                let mut g = vec![0.0; n_samples * nc];
                for b in problem.blocks.iter().filter(|b| b.maneuver == mi) {
                    for (i, &k) in b.samples.iter().enumerate() {
                        let row = b.first_row + i;
                        let wr = w[row] * w[row] * r[row];
                        if wr == 0.0 {
                            continue;
                        }
                        let local = row - blk.first_row;
                        for c in 0..nc {
                            g[k * nc + c] += blk.j[(local, c)] * wr;
                        }
                    }
                }
                let h = bartlett_smoothed(&g, n_samples, nc, lags);
                let at = v * n_samples;
                gs.columns_mut(at, n_samples).copy_from_slice(&g);
                hs.columns_mut(at, n_samples).copy_from_slice(&h);
            }
            (blk.cols.clone(), &gs * hs.transpose())
        })
        .collect();
    for (cols, part) in parts {
        for (a, &ca) in cols.iter().enumerate() {
            for (b, &cb) in cols.iter().enumerate() {
                meat[(ca, cb)] += part[(a, b)];
            }
        }
    }
    meat / rs.len() as f64
}

/// The meat of the rows after the maneuvers' and before `first_extra_row`: a
/// prior's, white by construction, taken at its information w·∂y/∂θ.
pub fn prior_meat(
    jac: &BlockJacobian,
    w: &DVector<f64>,
    r: &DVector<f64>,
    channels: &[Option<usize>],
    first_extra_row: usize,
) -> DMatrix<f64> {
    let mut meat = DMatrix::zeros(jac.n_params, jac.n_params);
    let mut k = 0;
    while k < jac.priors.len() && jac.priors[k].0 < first_extra_row {
        let row = jac.priors[k].0;
        let end = k + jac.priors[k..].iter().take_while(|e| e.0 == row).count();
        let scale = if channels.get(row).copied().flatten().is_some() { w[row] * w[row] * r[row] } else { w[row] };
        for &(_, p, d) in &jac.priors[k..end] {
            for &(_, q, d2) in &jac.priors[k..end] {
                meat[(p, q)] += scale * d * scale * d2;
            }
        }
        k = end;
    }
    meat
}

/// Statistics at the estimate of a fit on `problem`'s maneuvers from the
/// sensitivities `jac` (dy/dθ), the residuals `r` (z − y) and the noise model's
/// row weights; `extra` the rows an estimator adds after the data and prior
/// rows, with their scores' part of the sandwich; `inputs` the scores of the
/// measured controls' noise, where an estimator accounts for it (its whole
/// part of the meat is added to the residuals' own; see
/// [`super::input_noise`] for why nothing is taken out of those).
pub fn analyze<M: Model>(
    problem: &OutputErrorProblem<M>,
    theta: &DVector<f64>,
    jac: &BlockJacobian,
    r: &DVector<f64>,
    noise: &NoiseModel,
    extra: Option<ExtraScores>,
    inputs: Option<&InputNoiseScores>,
) -> Statistics {
    let n = theta.len();
    let w = &noise.row_weights();
    // The covariance, and beside it the insensitive directions: two inverses of
    // the size of the problem, side by side (the information and its inverse
    // come with the inputs' scores where an estimator computed them).
    let (m, cov_cr, (directions, sv)) = match inputs {
        Some(i) => (i.information.clone(), i.covariance_cr.clone(), directions_of(problem, theta, &i.information)),
        None => {
            let (m, _) = jac.normal_equations(w, r);
            let (cov_cr, d) = rayon::join(|| spd_inverse(&m), || directions_of(problem, theta, &m));
            (m, cov_cr, d)
        }
    };

    let mut meat = colored_meat(problem, jac, w, r);
    // Rows after the maneuvers': a prior's, white by construction, taken at its
    // information w·∂y/∂θ; those an estimator adds (a fit in both domains'
    // frequency rows, weighted other than by the likelihood: see
    // `super::joint`) at their scores.
    let channels = noise.row_channels();
    let first_extra_row = extra.as_ref().map_or(usize::MAX, |e| e.first_row);
    // (the added rows' white form in place of their scores, where given: a
    // second bound, of which the larger is reported)
    let mut white_meat: Option<DMatrix<f64>> = None;
    if let Some(e) = extra {
        if let Some(wm) = e.white_meat {
            white_meat = Some(&meat + wm);
        }
        meat += e.meat;
    }
    // The control sensors' noise: the fit absorbs most of its slow part into
    // the maneuvers' own parameters (initial state, control offsets, biases),
    // so the residuals show little of what it does to the estimates; its whole
    // part, propagated through the model, is added to theirs (what they show
    // of it is not taken out: measured, that left the bounds short).
    let rest = {
        let mut rest = prior_meat(jac, w, r, channels, first_extra_row);
        if let Some(i) = inputs {
            rest += &i.whole;
        }
        rest
    };
    meat += &rest;
    let meat: DMatrix<f64> = 0.5 * (&meat + meat.transpose());
    let cov: DMatrix<f64> = &cov_cr * meat * &cov_cr;
    // The variances with the added rows' meat in its white form.
    let cov_white: Option<DMatrix<f64>> = white_meat.map(|wm| {
        let wm = wm + &rest;
        &cov_cr * (0.5 * (&wm + wm.transpose())) * &cov_cr
    });
    let se_cr: Vec<f64> = (0..n).map(|i| std_of(cov_cr[(i, i)])).collect();
    // The inputs' part of each variance, where the estimator accounts for it.
    let input_part: Option<DMatrix<f64>> = inputs.map(|i| &cov_cr * &i.whole * &cov_cr);
    // The colored-residual bound is never reported below the white-noise one
    // (with the inputs' part added to it, an independent source): a Bartlett
    // estimate that comes out smaller is a sampling artefact of short records,
    // and an engineer reads the larger of the two as the error.
    let se: Vec<f64> = (0..n)
        .map(|i| {
            let floor = cov_cr[(i, i)] + input_part.as_ref().map_or(0.0, |p| p[(i, i)].max(0.0));
            let (c, r) = (std_of(cov[(i, i)]), std_of(floor));
            if r.is_nan() {
                f64::NAN
            } else if c.is_nan() && input_part.is_some() {
                // (the residuals' meat less the noise's own part is a
                // difference of estimates, and may come out below zero in a
                // direction: the floor holds there)
                r
            } else if c.is_nan() {
                f64::NAN
            } else {
                let white = cov_white.as_ref().map_or(f64::NAN, |cw| std_of(cw[(i, i)]));
                if white.is_finite() { c.max(r).max(white) } else { c.max(r) }
            }
        })
        .collect();
    let correlation = DMatrix::from_fn(n, n, |i, j| {
        let (a, b) = (cov[(i, i)], cov[(j, j)]);
        let d = if a > 0.0 && b > 0.0 { (a * b).sqrt() } else { f64::NAN };
        if i == j {
            if d.is_finite() && d > 0.0 { 1.0 } else { f64::NAN }
        } else if d.is_finite() && d > 0.0 {
            // (bounded: a meat that is a difference of estimates need not be
            // exactly positive semi-definite)
            (cov[(i, j)] / d).clamp(-1.0, 1.0)
        } else {
            // No variance to scale by: the correlation is unknown, not zero.
            f64::NAN
        }
    });
    let insensitivity = insensitivity_of(&m);
    // Each parameter's variance from the inputs' noise, as a share of its
    // reported variance.
    let share_of = |part: &DMatrix<f64>| -> Vec<f64> {
        (0..n)
            .map(|k| {
                let total = se[k] * se[k];
                if total > 0.0 && total.is_finite() { (part[(k, k)] / total).clamp(0.0, 1.0) } else { f64::NAN }
            })
            .collect()
    };
    let input_noise_share = input_part.as_ref().map(share_of).unwrap_or_default();
    let input_noise_share_gyros = inputs.map(|i| share_of(&(&cov_cr * &i.gyros * &cov_cr))).unwrap_or_default();
    Statistics {
        information: m,
        covariance_cr: cov_cr,
        covariance: cov,
        std_error_cr: se_cr,
        std_error: se,
        correlation,
        insensitivity,
        directions,
        singular_values: sv,
        input_noise_share,
        input_noise_share_gyros,
    }
}

/// What the record can see before a fit, from the sensitivities at its start:
/// each parameter's insensitivity and the insensitive directions among the
/// coefficients ([`analyze`]'s, without its covariances).
#[derive(Debug, Clone)]
pub struct Screening {
    pub insensitivity: Vec<f64>,
    pub directions: Vec<Direction>,
}

/// [`Screening`] of the sensitivities `jac` with the residuals `r` and the
/// noise model's row weights.
pub fn screen<M: Model>(
    problem: &OutputErrorProblem<M>,
    theta: &DVector<f64>,
    jac: &BlockJacobian,
    r: &DVector<f64>,
    noise: &NoiseModel,
) -> Screening {
    let (m, _) = jac.normal_equations(&noise.row_weights(), r);
    let (directions, _) = directions_of(problem, theta, &m);
    Screening { insensitivity: insensitivity_of(&m), directions }
}

/// Each parameter's insensitivity: the standard error it would have alone,
/// 1/sqrt(M_ii) (infinite without information).
fn insensitivity_of(m: &DMatrix<f64>) -> Vec<f64> {
    (0..m.nrows()).map(|i| if m[(i, i)] > 0.0 { 1.0 / m[(i, i)].sqrt() } else { f64::INFINITY }).collect()
}

/// The insensitive directions among the coefficients of the information `m`,
/// and the relative singular values of their scaled information, largest first.
///
/// The information the record holds on the coefficients once the nuisance
/// parameters have taken theirs (the Schur complement M_cc - M_cn M_nn⁺ M_nc),
/// in relative units (each coefficient over its magnitude).  A direction whose
/// relative standard error exceeds the spec's insensitivity limit is one the
/// record cannot pin: a combination of coefficients, where a single
/// coefficient's I% would not show it.
fn directions_of<M: Model>(
    problem: &OutputErrorProblem<M>,
    theta: &DVector<f64>,
    m: &DMatrix<f64>,
) -> (Vec<Direction>, Vec<f64>) {
    let n = theta.len();
    let coef: Vec<usize> = (0..n).filter(|&i| problem.params[i].kind.is_coefficient()).collect();
    // (a nuisance parameter without information, as a filter-error fit's can
    // be at its start, has none to take: with it the nuisance block would be
    // singular and every direction NaN)
    let nuis: Vec<usize> = (0..n).filter(|i| !coef.contains(i) && m[(*i, *i)] > 0.0).collect();
    let sub = |rows: &[usize], cols: &[usize]| DMatrix::from_fn(rows.len(), cols.len(), |a, b| m[(rows[a], cols[b])]);
    let m_cc = sub(&coef, &coef);
    let schur = if nuis.is_empty() {
        m_cc
    } else {
        let m_cn = sub(&coef, &nuis);
        &m_cc - &m_cn * spd_inverse(&sub(&nuis, &nuis)) * m_cn.transpose()
    };
    let scales: Vec<f64> = coef.iter().map(|&i| theta[i].abs().max(problem.params[i].scale)).collect();
    let nc = coef.len();
    if nc == 0 {
        // (no coefficient is free: a validation's flight of a set)
        return (Vec::new(), Vec::new());
    }
    let scaled = DMatrix::from_fn(nc, nc, |a, b| schur[(a, b)] * scales[a] * scales[b]);
    let eig = scaled.symmetric_eigen();
    let mut order: Vec<usize> = (0..nc).collect();
    order.sort_by(|&a, &b| eig.eigenvalues[b].total_cmp(&eig.eigenvalues[a]));
    let sv: Vec<f64> = order.iter().map(|&i| eig.eigenvalues[i].max(0.0).sqrt()).collect();
    let top = sv.first().copied().unwrap_or(0.0);
    let limit = problem.spec.options.insensitivity_limit_percent;
    let mut directions = Vec::new();
    for (k, &i) in order.iter().enumerate() {
        let rel = if top > 0.0 { sv[k] / top } else { 0.0 };
        let std_error_percent = if sv[k] > 0.0 { 100.0 / sv[k] } else { f64::INFINITY };
        if std_error_percent > limit {
            let v = eig.eigenvectors.column(i);
            let mut comps: Vec<(String, f64)> =
                (0..nc).filter(|&j| v[j].abs() > 0.2).map(|j| (problem.params[coef[j]].label.clone(), v[j])).collect();
            comps.sort_by(|a, b| b.1.abs().total_cmp(&a.1.abs()));
            directions.push(Direction { relative_singular_value: rel, std_error_percent, components: comps });
        }
    }
    (directions, sv.iter().map(|s| if top > 0.0 { s / top } else { 0.0 }).collect())
}

/// The standard deviation of a variance from an inverted information matrix: NaN
/// (unknown) when the variance is negative or not finite, never a silent 0.
fn std_of(var: f64) -> f64 {
    if var.is_finite() && var >= 0.0 { var.sqrt() } else { f64::NAN }
}

/// Theil inequality coefficient U = rms(z−y) / (rms(z) + rms(y)), 0 (perfect) to 1.
pub fn theil(z: &[f64], y: &[f64]) -> f64 {
    let (mut e, mut zz, mut yy, mut n) = (0.0, 0.0, 0.0, 0usize);
    for (a, b) in z.iter().zip(y) {
        if a.is_finite() && b.is_finite() {
            e += (a - b) * (a - b);
            zz += a * a;
            yy += b * b;
            n += 1;
        }
    }
    if n == 0 {
        return f64::NAN;
    }
    let d = (zz / n as f64).sqrt() + (yy / n as f64).sqrt();
    if d > 0.0 { (e / n as f64).sqrt() / d } else { 0.0 }
}

/// RMS of z − y over finite pairs.
pub fn rms_error(z: &[f64], y: &[f64]) -> f64 {
    let (s, n) = z
        .iter()
        .zip(y)
        .filter(|(a, b)| a.is_finite() && b.is_finite())
        .fold((0.0, 0usize), |(s, n), (a, b)| (s + (a - b).powi(2), n + 1));
    if n == 0 { f64::NAN } else { (s / n as f64).sqrt() }
}

/// Residual whiteness: the normalized autocorrelation at lags 1..=L, and the
/// fraction of those outside the 95 % band ±1.96/√N of white noise.
#[derive(Debug, Clone, Copy, Serialize)]
pub struct Whiteness {
    pub lag1: f64,
    pub fraction_outside: f64,
    pub lags: usize,
    pub white: bool,
}

pub fn whiteness(e: &[f64]) -> Whiteness {
    let v: Vec<f64> = e.iter().copied().filter(|x| x.is_finite()).collect();
    let n = v.len();
    if n < 20 {
        return Whiteness { lag1: f64::NAN, fraction_outside: f64::NAN, lags: 0, white: false };
    }
    let mean = v.iter().sum::<f64>() / n as f64;
    let d: Vec<f64> = v.iter().map(|x| x - mean).collect();
    let c0: f64 = d.iter().map(|x| x * x).sum::<f64>() / n as f64;
    let lags = (n / 4).min(50);
    let band = 1.96 / (n as f64).sqrt();
    let mut outside = 0;
    let mut lag1 = 0.0;
    for t in 1..=lags {
        let ct = (0..n - t).map(|k| d[k] * d[k + t]).sum::<f64>() / n as f64;
        let rho = if c0 > 0.0 { ct / c0 } else { 0.0 };
        if t == 1 {
            lag1 = rho;
        }
        if rho.abs() > band {
            outside += 1;
        }
    }
    let fraction = outside as f64 / lags as f64;
    Whiteness { lag1, fraction_outside: fraction, lags, white: fraction <= 0.1 }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn theil_limits() {
        let z = [1.0, 2.0, 3.0];
        assert_eq!(theil(&z, &z), 0.0);
        assert!((theil(&z, &[-1.0, -2.0, -3.0]) - 1.0).abs() < 1e-12);
        assert!((rms_error(&z, &[1.0, 2.0, 4.0]) - (1.0f64 / 3.0).sqrt()).abs() < 1e-12);
    }

    #[test]
    fn white_noise_is_white_and_a_sine_is_not() {
        let mut rng = crate::rng::Rng::new(3);
        let noise: Vec<f64> = (0..2000).map(|_| rng.normal()).collect();
        assert!(whiteness(&noise).white);
        let sine: Vec<f64> = (0..2000).map(|k| (k as f64 * 0.05).sin()).collect();
        let w = whiteness(&sine);
        assert!(!w.white && w.lag1 > 0.9);
    }
}
