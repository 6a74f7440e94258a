//! What an instrument's scale factor would do to the estimates.
//!
//! The data compatibility check estimates the rate gyros' scale factors from
//! the kinematics, but a record's maneuvers often cannot pin the
//! accelerometers' (the check reports them not identifiable), and the
//! attitudes are its reference.  A scale error there goes into the
//! coefficients unseen: measured with light turbulence, a 3 % error in
//! `ax_m_s2`'s scale moved the filter-error estimates of `stabilizer.H1` and
//! `geometry.x_cg` by 3.7 and 2.3 of their standard errors.
//!
//! At the estimate, a channel c read 1 % larger than it is changes the
//! residuals by Δr: output error's by 0.01·z_c on c's rows (its predictions do
//! not read the measurements); the filter-error method's on every channel's
//! rows, its filter flown again on the scaled measurements (one filtered
//! prediction per maneuver and output).  One Gauss-Newton step with every
//! parameter free (each maneuver's biases and initial states absorb what they
//! can) moves the estimate by
//!
//! `δθ = M⁻¹ JᵀW² Δr`,
//!
//! with the sensitivities `J`, the weights `W` and the information `M`'s
//! inverse that the statistics already hold.  Each coefficient's move is
//! reported in its standard errors.  It is first order, with the noise
//! weights (and the filter's gains and intensities) held; measured against
//! refits of the same flight with a 3 % error in `ax_m_s2`'s scale and without
//! (seed 9090, the sample's offsets mirrored as the truth): output error's
//! moves came out within 0.05 standard errors of the refits' (+0.91 against
//! +0.94 on `stabilizer.H1`, +0.50 against +0.46 on `geometry.x_cg`); in light
//! turbulence the filter-error method's within 0.5 (+3.41 against +3.67 and
//! +2.24 against +2.32), its relaxation of the noise and intensities left
//! out.  A fit in both domains leaves its frequency rows unchanged.

use nalgebra::DVector;
use rayon::prelude::*;

use super::jacobian::BlockJacobian;
use super::problem::OutputErrorProblem;
use super::stats::Statistics;
use crate::record::channels::Channel;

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
/// (`changes`, from [`super::estimator::Estimator::scale_residual_change`])
/// and the statistics `stats`.
pub fn scale_effects(
    problem: &OutputErrorProblem,
    jac: &BlockJacobian,
    w: &DVector<f64>,
    changes: &[DVector<f64>],
    stats: &Statistics,
) -> Vec<ScaleEffect> {
    let coefficients: Vec<usize> =
        (0..problem.params.len()).filter(|&k| problem.params[k].kind.is_coefficient()).collect();
    problem
        .outputs
        .par_iter()
        .zip(changes)
        .map(|(&channel, dr)| {
            // One Gauss-Newton step from the estimate on the changed residuals.
            let step = &stats.covariance_cr * jac.transpose_weighted(w, dr);
            let moves = coefficients
                .iter()
                .map(|&k| {
                    let se = stats.std_error[k];
                    let m = if se > 0.0 && se.is_finite() { step[k] / se } else { f64::NAN };
                    (problem.params[k].label.clone(), m)
                })
                .collect();
            ScaleEffect { channel, moves }
        })
        .collect()
}
