//! What an instrument's scale factor would do to the estimates.
//!
//! The data compatibility check estimates the rate gyros' scale factors from
//! the kinematics, but a record's maneuvers often cannot pin the
//! accelerometers' (the check reports them not identifiable), and the
//! attitudes are its reference.  A scale error there goes into the
//! coefficients unseen: on a flight in light turbulence (the sample's offsets
//! mirrored as the truth, a 4 % error in `q_rad_s`'s scale and 60 ms of delay
//! on the attitudes, which the check found and corrected; seed 9090), a 3 %
//! error in `ax_m_s2`'s scale moved the filter-error estimates of
//! `stabilizer.H1` and `geometry.x_cg` by 3.7 and 2.3 of their standard
//! errors.
//!
//! At the estimate, a channel c read 1 % larger than it is changes the
//! residuals by Δr: output error's by 0.01·z_c on c's rows (its predictions do
//! not read the measurements, but for the bar's and the lags' starting history,
//! flown from the measured roll and pitch rates, whose scaling is left out);
//! the filter-error method's on every channel's rows, its filter flown again on
//! the scaled measurements (one filtered prediction per maneuver and output).
//! The first-order (Gauss-Newton) change of the estimate, every parameter free
//! (each maneuver's biases and initial states absorb what they can), is
//!
//! `δθ = M⁻¹ JᵀW² Δr`,
//!
//! with the sensitivities `J`, the weights `W` and the information `M`'s
//! inverse that the statistics already hold (the residuals' curvature,
//! Σ w²r ∂²y, left out as in the bounds).  Each coefficient's move is reported
//! in its standard errors; a coefficient held at a bound may not move as far.
//! The noise weights, and the filter's gains and intensities, are held.
//! Measured against refits of the same flight read with a 3 % error in
//! `ax_m_s2`'s scale and without (the suite's `compat` and `filter` tests, the
//! sample truth, seed 9090): output error's moves within 0.04 standard errors
//! of the refits' (+0.80 said against +0.78 moved on `stabilizer.H1`, +0.60
//! against +0.56 on `geometry.x_cg`); in light turbulence the filter-error
//! method's within 0.14 (+2.62 against +2.49, +1.72 against +1.83).  A fit in
//! both domains adds its frequency rows' change: a channel read 1 % high
//! raises the flight's magnitude of each response it is the output of by
//! 0.086 dB.
//!
//! Where an output's change cannot be computed (a filter that cannot fly the
//! scaled measurements), that output's moves are NaN (null in the JSON); a
//! parameter without information (its row of M⁻¹ undefined) has a NaN move of
//! its own and takes no part in the others'.  The fit stands either way.

use nalgebra::DVector;
use rayon::prelude::*;

use super::problem::OutputErrorProblem;
use super::stats::Statistics;
use crate::lsq::jacobian::BlockJacobian;
use crate::record::channels::Channel;
use crate::system::Model;

pub use super::estimator::PER_SCALE;

/// What a 1 % error in one output channel's scale factor does to the
/// coefficients.
#[derive(Debug, Clone, PartialEq)]
pub struct ScaleEffect {
    pub channel: Channel,
    /// Each coefficient's move (label, move in its standard errors), in the
    /// fit's order.
    pub moves: Vec<(String, f64)>,
}

impl ScaleEffect {
    /// The coefficients it moves by at least `least` standard errors, largest
    /// first.
    pub fn largest(&self, least: f64) -> Vec<&(String, f64)> {
        let mut m: Vec<&(String, f64)> = self.moves.iter().filter(|(_, v)| v.abs() >= least).collect();
        m.sort_by(|a, b| b.1.abs().total_cmp(&a.1.abs()));
        m
    }
}

/// Each output channel's [`ScaleEffect`] at the estimate of a fit on
/// `problem`, from the statistics' sensitivities `jac`, row weights `w`, each
/// output's residual change for a [`PER_SCALE`] error in its scale
/// (`changes`, from [`super::estimator::Estimator::scale_residual_change`];
/// `None` where it could not be computed) and the statistics `stats`.
pub fn scale_effects<M: Model>(
    problem: &OutputErrorProblem<M>,
    jac: &BlockJacobian,
    w: &DVector<f64>,
    changes: &[Option<DVector<f64>>],
    stats: &Statistics,
) -> Vec<ScaleEffect> {
    let coefficients: Vec<usize> =
        (0..problem.params.len()).filter(|&k| problem.params[k].kind.is_coefficient()).collect();
    // A parameter without information has NaN in its row and column of M⁻¹
    // (see `spd_inverse`): it takes no part in the others' moves.
    let cov = stats.covariance_cr.map(|x| if x.is_finite() { x } else { 0.0 });
    let undefined = |k: usize| !stats.covariance_cr[(k, k)].is_finite();
    problem
        .outputs
        .par_iter()
        .zip(changes)
        .map(|(&channel, dr)| {
            // The first-order change of the estimate on the changed residuals.
            let step = dr.as_ref().map(|dr| &cov * jac.transpose_weighted(w, dr));
            let moves = coefficients
                .iter()
                .map(|&k| {
                    let se = stats.std_error[k];
                    let m = match &step {
                        Some(s) if se > 0.0 && se.is_finite() && !undefined(k) => s[k] / se,
                        _ => f64::NAN,
                    };
                    (problem.params[k].label.clone(), m)
                })
                .collect();
            ScaleEffect { channel, moves }
        })
        .collect()
}
