//! The filter-error problem's sensitivities by the variational equations of
//! its filter ([`crate::dynamics::filter_variational`]): one pass per maneuver
//! flies its filtered prediction and, beside it, the sensitivities to every
//! parameter that moves it, where differences fly one filtered prediction per
//! parameter and maneuver.  Each column's setup (initial state, flown inputs,
//! the coefficient's models) is output error's
//! ([`OutputErrorProblem::column_setups`]); what the filter adds is a bias's
//! entry into the innovations and the gain's change with a coefficient or a
//! turbulence intensity, ∂K/∂θ, a difference of the gains solved at the
//! column's two parameters (the same gains the differences solve, kept).

use nalgebra::DVector;
use rayon::prelude::*;

use super::problem::FilterErrorProblem;
use crate::dynamics::filter_variational::{FilteredColumn, FilteredFlight, filtered_sensitivities};
use crate::dynamics::gust_filter::Gain;
use crate::dynamics::variational::{Column, InputChange};
use crate::fit::error::FitError;
use crate::fit::params::ParamKind;
use crate::fit::problem::DynamicsOf;
use crate::lsq::jacobian::{BlockJacobian, Difference, JacBlock};
use crate::system::{Dynamics, Model};

impl<M: Model> FilterErrorProblem<M> {
    /// dy/dθ of the filtered predictions at `theta` by the filter's
    /// variational equations, forward or (the coefficients' forcing and gains
    /// from either side) central.
    pub fn jacobian_filtered(&self, theta: &DVector<f64>, difference: Difference) -> Result<BlockJacobian, FitError> {
        let oe = &self.oe;
        let nm = oe.maneuvers.len();
        let cols: Vec<Vec<usize>> = (0..nm).map(|m| oe.maneuver_params(m)).collect();
        let nominal_models = oe.models_at(theta)?;
        let centred = difference == Difference::Central;
        let coefficient_models = oe.coefficient_models(theta, centred)?;
        let blocks: Vec<JacBlock> = (0..nm)
            .into_par_iter()
            .map(|m| {
                oe.count_simulation();
                let md = &oe.maneuvers[m];
                let sim_err = |source| FitError::Simulation { maneuver: md.maneuver.name.clone(), source };
                let nominal = nominal_models.of(m);
                let trim = oe.trim_maneuver(nominal, m)?;
                let (x0, inputs) = oe.flight(nominal, &trim, theta, m);
                let gain = self.filter_gain(nominal, &trim, theta, m)?;
                let is_bias = |j: usize| matches!(oe.params[j].kind, ParamKind::Bias { .. });
                let simulated: Vec<usize> = cols[m].iter().copied().filter(|&j| !is_bias(j)).collect();
                let setups = oe.column_setups(
                    theta,
                    m,
                    centred,
                    nominal,
                    &trim,
                    (&x0, &inputs),
                    &coefficient_models,
                    &simulated,
                )?;
                // The gain at other parameters, with their model.
                let gain_at = |model: &DynamicsOf<M>, x: &DVector<f64>| -> Result<Gain, FitError> {
                    if std::ptr::eq(model, nominal) {
                        return self.filter_gain(nominal, &trim, x, m);
                    }
                    let t = oe.trim_maneuver(model, m)?;
                    self.filter_gain(model, &t, x, m)
                };
                let mut params = Vec::with_capacity(cols[m].len());
                let mut columns = Vec::with_capacity(cols[m].len());
                for su in &setups {
                    let j = su.param;
                    let kind = &oe.params[j].kind;
                    let dk = if kind.is_coefficient() || matches!(kind, ParamKind::Turbulence { .. }) {
                        // (a coefficient's gain from its models on either side;
                        // a turbulence intensity's from the nominal one)
                        let models = coefficient_models.iter().find(|(k, _, _)| *k == j);
                        let upper = models.and_then(|(_, mu, _)| mu.as_ref()).map_or(nominal, |mu| mu.of(m));
                        let lower = models.and_then(|(_, _, ml)| ml.as_ref()).map_or(nominal, |ml| ml.of(m));
                        let (kh, kl) = (gain_at(upper, &su.hi)?, gain_at(lower, &su.lo)?);
                        Some((kh.k - kl.k) / (su.hi[j] - su.lo[j]))
                    } else {
                        None
                    };
                    params.push(j);
                    columns.push(FilteredColumn { column: su.column(), bias: None, gain: dk });
                }
                for &j in cols[m].iter().filter(|&&j| is_bias(j)) {
                    let ParamKind::Bias { channel, .. } = oe.params[j].kind else { continue };
                    let Some(o) = oe.outputs.iter().position(|c| *c == channel) else { continue };
                    params.push(j);
                    columns.push(FilteredColumn {
                        column: Column {
                            dx0: vec![0.0; nominal.signals().states.len()],
                            inputs: InputChange::None,
                            model: None,
                            lower: None,
                            eps: 1.0,
                        },
                        bias: Some(o),
                        gain: None,
                    });
                }
                let (chosen, is_measured) = self.fitted_samples(m);
                let bias = oe.output_biases(theta, m);
                let flight = FilteredFlight {
                    model: nominal,
                    gain: &gain,
                    x0: &x0,
                    hint0: trim.hint,
                    inputs: &inputs,
                    t0_s: md.t0_s,
                    dt_s: md.dt_s,
                    n: md.n,
                    chosen: &chosen,
                    measured: &md.measured,
                    is_measured: &is_measured,
                    bias: &bias,
                };
                let sens = filtered_sensitivities(&flight, &columns).map_err(sim_err)?;
                let mut blk = oe.empty_block(m, &cols[m]);
                for (sc, &j) in params.iter().enumerate() {
                    let Some(c) = blk.cols.iter().position(|&x| x == j) else { continue };
                    for b in oe.blocks.iter().filter(|b| b.maneuver == m) {
                        let series = sens.series(sc, b.output);
                        let offset = b.first_row - blk.first_row;
                        let mut col = blk.j.column_mut(c);
                        for (i, &k) in b.samples.iter().enumerate() {
                            col[offset + i] = series[k];
                        }
                    }
                }
                Ok(blk)
            })
            .collect::<Result<_, FitError>>()?;
        Ok(BlockJacobian { n_params: oe.params.len(), blocks, priors: oe.prior_rows() })
    }
}
