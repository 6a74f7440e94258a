//! Do the flight conditions agree?  One coefficient set fitted to hover and
//! forward flight at once is a compromise when the model's physics differs from
//! the aircraft's in a way that depends on speed: each condition would pull the
//! coefficients elsewhere if it were fitted alone (TM-73254's authors found every
//! hover fix spoiled 60 kt).
//!
//! At the joint estimate, each condition's own optimum is one Gauss-Newton step
//! away, taken with that condition's rows only (its maneuvers' sensitivities and
//! residuals, which the statistics have already computed: no simulation is
//! flown); where the fit has rows the maneuvers do not own (a fit in both
//! domains' frequency rows, a prior's), the steps start from the time
//! histories' own optimum, one step of all the maneuvers' rows away.  The model
//! parameters' steps `Δ_c` are compared with their precision-weighted mean `Δ̄`
//! in a test of homogeneity (a Wald test): `χ² = Σ_c (Δ_c − Δ̄)ᵀ V_c⁻¹ (Δ_c − Δ̄)`
//! on `Σ_c rank_c − rank(Σ_c V_c⁻¹)` degrees of freedom, each condition's
//! covariance `V_c` its Cramér-Rao bound from its own rows with the nuisance
//! parameters profiled out, widened per coefficient by the colored-residual
//! ratio of that condition's residuals at its own estimate (the sandwich of
//! [`super::stats`], never below the white-noise bound of those residuals) and
//! by the measured inputs' share of the joint fit's variance.
//! The joint fit's own ratio would not do: at a compromise its residuals carry
//! the disagreement itself as colored noise (on `flightdata/speed-mismatch.mcap`
//! it widened `tail_rotor.T4`'s variance 490 times, and the test called the
//! conditions alike).  The maneuvers and channels whose cost the steps would
//! lower most are those that carry the disagreement.

use nalgebra::{DMatrix, DVector};
use rayon::prelude::*;

use super::problem::OutputErrorProblem;
use super::stats::Statistics;
use crate::lsq::jacobian::{BlockJacobian, JacBlock};
use crate::lsq::significance::chi2_sf;
use crate::record::maneuver::Condition;
use crate::system::Model;

/// The p-value below which the conditions' own estimates differ beyond chance.
pub const DISAGREE_P: f64 = 1e-3;

/// The fraction of a condition's cost its own estimate must save for the
/// difference to matter.  Flight records of tens of thousands of samples make
/// every model imperfection significant (noisy control sensors alone move each
/// condition's own estimate several standard errors); what matters to a model
/// is whether one set costs a condition a visible part of its fit.
pub const MATERIAL_SAVING: f64 = 0.01;

/// Each condition's own estimate of one model parameter.
#[derive(Debug, Clone, PartialEq)]
pub struct SplitParameter {
    pub label: String,
    /// The joint estimate.
    pub joint: f64,
    /// Per condition (in [`ConditionSplit::conditions`] order): its own estimate
    /// and standard error (NaN where it cannot see the parameter).
    pub own: Vec<(f64, f64)>,
    /// The largest |difference| / combined standard error between two conditions.
    pub z: f64,
}

/// A maneuver's channel whose cost its condition's own estimate would lower.
#[derive(Debug, Clone, PartialEq)]
pub struct Carrier {
    pub maneuver: String,
    pub channel: crate::record::channels::Channel,
    /// Its share of the cost all conditions' own estimates would save.
    pub share: f64,
}

/// How the conditions of a fit disagree.
#[derive(Debug, Clone, PartialEq)]
pub struct ConditionSplit {
    pub conditions: Vec<Condition>,
    pub parameters: Vec<SplitParameter>,
    pub chi2: f64,
    pub dof: usize,
    pub p_value: f64,
    /// The cost each condition's own estimate would save, fraction of that
    /// condition's cost at the joint estimate.
    pub saving: Vec<f64>,
    /// The maneuvers and channels that carry the disagreement, largest first
    /// (those above 5 % of the saving, at most eight).
    pub carriers: Vec<Carrier>,
}

impl ConditionSplit {
    /// Whether the conditions disagree: beyond chance, and by more than
    /// [`MATERIAL_SAVING`] of some condition's cost.
    pub fn disagree(&self) -> bool {
        self.p_value < DISAGREE_P && self.saving.iter().any(|&s| s > MATERIAL_SAVING)
    }
}

/// Symmetric pseudo-inverse (eigenvalues below `rel` of the largest dropped) and its
/// rank, on a unit-diagonal scaling.
fn pinv(a: &DMatrix<f64>, rel: f64) -> (DMatrix<f64>, usize) {
    let n = a.nrows();
    let d: Vec<f64> = (0..n).map(|i| if a[(i, i)] > 0.0 { 1.0 / a[(i, i)].sqrt() } else { 0.0 }).collect();
    let scaled = DMatrix::from_fn(n, n, |i, j| a[(i, j)] * d[i] * d[j]);
    let eig = nalgebra::SymmetricEigen::new(scaled);
    let top = eig.eigenvalues.iter().cloned().fold(0.0f64, f64::max);
    let mut inv = DMatrix::zeros(n, n);
    let mut rank = 0;
    for (k, &l) in eig.eigenvalues.iter().enumerate() {
        if l > rel * top && l > 0.0 {
            rank += 1;
            let v = eig.eigenvectors.column(k);
            inv += (v * v.transpose()) / l;
        }
    }
    (DMatrix::from_fn(n, n, |i, j| inv[(i, j)] * d[i] * d[j]), rank)
}

/// The split of a fit at `theta` whose sensitivities are `jac`, residuals `r` and
/// row weights `w`, with statistics `stats`; `None` with fewer than two
/// conditions.
// Long: The split's steps share the partitioned sensitivities and weights: each condition's normal equations, costs and the tests between them.
#[allow(clippy::too_many_lines)]
pub fn split<M: Model>(
    problem: &OutputErrorProblem<M>,
    theta: &DVector<f64>,
    jac: &BlockJacobian,
    r: &DVector<f64>,
    w: &DVector<f64>,
    stats: &Statistics,
) -> Option<ConditionSplit> {
    let mut conditions: Vec<Condition> = Vec::new();
    for md in &problem.maneuvers {
        if !conditions.contains(&md.maneuver.condition) {
            conditions.push(md.maneuver.condition);
        }
    }
    if conditions.len() < 2 {
        return None;
    }
    conditions
        .sort_by(|a, b| a.nominal_kt().unwrap_or(f64::INFINITY).total_cmp(&b.nominal_kt().unwrap_or(f64::INFINITY)));
    let n = theta.len();
    // (a filter-error fit's turbulence intensities are each condition's own:
    // nothing to disagree on)
    let model: Vec<usize> = (0..n)
        .filter(|&j| {
            let k = &problem.params[j].kind;
            k.is_model() && !matches!(k, super::params::ParamKind::Turbulence { .. })
        })
        .collect();
    let nk = model.len();
    if nk == 0 {
        // Nothing of the model's is fitted: nothing for the conditions to disagree on.
        return None;
    }
    // The measured inputs' share of each model parameter's variance (the joint
    // fit's; none where the estimator takes the inputs as exact): each
    // condition's own variance is widened by it alike.
    let input_widening: Vec<f64> = model
        .iter()
        .map(|&j| {
            let share = stats.input_noise_share.get(j).copied().unwrap_or(0.0);
            if share.is_finite() && (0.0..1.0).contains(&share) { 1.0 / (1.0 - share).sqrt() } else { 1.0 }
        })
        .collect();
    // A fit with rows the maneuvers do not own (a fit in both domains'
    // frequency rows, a prior's) has its estimate pulled from the time
    // histories' own optimum, every condition's alike: the conditions are
    // compared from that optimum, one Gauss-Newton step of the maneuvers' rows
    // away (on the sample record fitted with its sweeps, each condition's own
    // R6 was 19 of its Cramér-Rao bounds from the joint estimate, both the same
    // way, and the test read a disagreement of the two domains as one of the
    // conditions).  With the time rows alone it is the estimate itself.
    let shifted;
    let (theta_t, r) = if r.len() > problem.n_data_rows || !jac.priors.is_empty() {
        let (h, g) = jac.normal_equations_of(w, r, |_| true, false);
        let step = &pinv(&h, 1e-12).0 * &g;
        let mut r_t = r.clone();
        for blk in &jac.blocks {
            let s = DVector::from_iterator(blk.cols.len(), blk.cols.iter().map(|&j| step[j]));
            let dy = &blk.j * s;
            for (local, d) in dy.iter().enumerate() {
                r_t[blk.first_row + local] -= d;
            }
        }
        shifted = (theta + step, r_t);
        (&shifted.0, &shifted.1)
    } else {
        (theta, r)
    };
    // Each condition alone (a pseudo-inverse of the whole information matrix
    // each, the longest serial part of the fit's statistics): side by side.
    let alone = |c: &Condition| {
        let of_c = |b: &JacBlock| problem.maneuvers[b.maneuver].maneuver.condition == *c;
        // (no extra rows: a prior pulls every condition alike)
        let (h, g) = jac.normal_equations_of(w, r, of_c, false);
        let (hinv, _) = pinv(&h, 1e-12);
        let step = &hinv * &g;
        // The cost the step would save, per maneuver and channel, and the
        // condition's residuals at its own estimate (to first order).
        let mut cost = 0.0;
        let mut saved = 0.0;
        let mut per_carrier: Vec<(usize, usize, f64)> = Vec::new();
        let mut own_r = DVector::zeros(r.len());
        for blk in jac.blocks.iter().filter(|b| of_c(b)) {
            let dy: DVector<f64> = {
                let s = DVector::from_iterator(blk.cols.len(), blk.cols.iter().map(|&j| step[j]));
                &blk.j * s
            };
            for b in problem.blocks.iter().filter(|b| b.maneuver == blk.maneuver) {
                let mut fall = 0.0;
                for i in 0..b.samples.len() {
                    let row = b.first_row + i;
                    let local = row - blk.first_row;
                    own_r[row] = r[row] - dy[local];
                    let wr = w[row] * r[row];
                    let wn = w[row] * own_r[row];
                    cost += 0.5 * wr * wr;
                    fall += 0.5 * (wr * wr - wn * wn);
                }
                saved += fall;
                per_carrier.push((b.maneuver, b.output, fall));
            }
        }
        let saving = if cost > 0.0 { saved / cost } else { 0.0 };
        // The model parameters' covariance with the nuisance profiled out, each
        // widened by its colored-residual ratio, the condition's own: the
        // sandwich of the condition's residuals at its own estimate (a Wald
        // test's variance is that of the unrestricted estimates; see the module
        // doc), never below the Cramér-Rao bound; then by the inputs' share.
        let meat = super::stats::colored_meat_where(problem, jac, w, std::slice::from_ref(&own_r), of_c);
        // (the bound's own scale: the weighted residuals' mean square, 1 where
        // the weights are the likelihood's, the share's where a fit in both
        // domains weights the time rows otherwise)
        let (mut sum, mut rows) = (0.0, 0usize);
        for blk in jac.blocks.iter().filter(|b| of_c(b)) {
            for b in problem.blocks.iter().filter(|b| b.maneuver == blk.maneuver) {
                for i in 0..b.samples.len() {
                    let row = b.first_row + i;
                    sum += (w[row] * own_r[row]).powi(2);
                    rows += 1;
                }
            }
        }
        let white = if rows > 0 && sum > 0.0 { sum / rows as f64 } else { 1.0 };
        let widening: Vec<f64> = model
            .iter()
            .enumerate()
            .map(|(a, &j)| {
                let row = hinv.row(j);
                let colored = (row * &meat * row.transpose())[(0, 0)];
                let k2 = colored / hinv[(j, j)];
                (if k2.is_finite() { k2.max(white).sqrt() } else { white.sqrt() }) * input_widening[a]
            })
            .collect();
        let v = DMatrix::from_fn(nk, nk, |a, b| hinv[(model[a], model[b])] * widening[a] * widening[b]);
        let (vinv, rank) = pinv(&v, 1e-10);
        let s = DVector::from_iterator(nk, model.iter().map(|&j| step[j]));
        (rank, vinv, saving, s, v, per_carrier)
    };
    let parts: Vec<_> = conditions.par_iter().map(alone).collect();
    // The test compares the conditions' own estimates with their precision-
    // weighted mean, not with the joint estimate: rows the conditions do not
    // own (a prior's, a fit in both domains' frequency rows) pull the joint
    // estimate away from every condition's alike (on the sample record fitted
    // with its sweeps, every condition's own R6 was 19 of its standard errors
    // from the joint one, in the same direction).  With the time rows alone
    // the mean is the joint estimate to first order.
    let mut precision_sum = DMatrix::zeros(nk, nk);
    let mut weighted = DVector::zeros(nk);
    for (_, vinv, _, s, _, _) in &parts {
        precision_sum += vinv;
        weighted += vinv * s;
    }
    let (mean_cov, rank_mean) = pinv(&precision_sum, 1e-10);
    let mean = &mean_cov * weighted;
    let mut steps = Vec::new();
    let mut covariances = Vec::new();
    let mut ranks = 0;
    let mut chi2 = 0.0;
    let mut savings = Vec::new();
    let mut per_carrier: Vec<(usize, usize, f64)> = Vec::new();
    for (rank, vinv, saving, step, v, carriers) in parts {
        ranks += rank;
        let d = &step - &mean;
        chi2 += (d.transpose() * &vinv * &d)[(0, 0)];
        savings.push(saving);
        steps.push(step);
        covariances.push(v);
        per_carrier.extend(carriers);
    }
    let dof = ranks.saturating_sub(rank_mean);
    let parameters = model
        .iter()
        .enumerate()
        .map(|(a, &j)| {
            let own: Vec<(f64, f64)> = steps
                .iter()
                .zip(&covariances)
                .map(|(s, v)| {
                    let var = v[(a, a)];
                    if var > 0.0 { (theta_t[j] + s[a], var.sqrt()) } else { (f64::NAN, f64::NAN) }
                })
                .collect();
            let mut z: f64 = 0.0;
            for x in 0..own.len() {
                for y in x + 1..own.len() {
                    let d = (own[x].0 - own[y].0) / (own[x].1.powi(2) + own[y].1.powi(2)).sqrt();
                    if d.is_finite() {
                        z = z.max(d.abs());
                    }
                }
            }
            SplitParameter { label: problem.params[j].label.clone(), joint: theta[j], own, z }
        })
        .collect();
    let total: f64 = per_carrier.iter().map(|c| c.2.max(0.0)).sum();
    per_carrier.sort_by(|a, b| b.2.total_cmp(&a.2));
    let carriers = per_carrier
        .iter()
        .filter(|c| total > 0.0 && c.2 / total > 0.05)
        .take(8)
        .map(|&(m, o, f)| Carrier {
            maneuver: problem.maneuvers[m].maneuver.name.clone(),
            channel: problem.outputs[o],
            share: f / total,
        })
        .collect();
    Some(ConditionSplit { conditions, parameters, chi2, dof, p_value: chi2_sf(chi2, dof), saving: savings, carriers })
}

impl ConditionSplit {
    /// The finding in words, one line each (the report and the terminal print
    /// them): the test, the coefficients the conditions pull apart, the maneuvers
    /// and channels that carry it, and what to do.
    pub fn lines(&self, record: &str) -> Vec<String> {
        self.lines_for(record, false)
    }

    /// [`Self::lines`] of a fit whose residuals are `colored` in most channels
    /// (turbulence, or dynamics the model lacks): each condition's own step
    /// then absorbs some of that color too, so the advice is to refit with the
    /// filter-error method before looking for a coefficient that changes with
    /// speed (on `flightdata/turbulent-flight.mcap`, one truth in light
    /// turbulence, output error reads χ² 46.9 and 6.8 % savings, "disagree";
    /// the filter-error method reads p = 0.014 and 0.0 %, "agree").
    pub fn lines_for(&self, record: &str, colored: bool) -> Vec<String> {
        let names: Vec<String> = self.conditions.iter().map(|c| c.to_string()).collect();
        let mut out = Vec::new();
        let test = format!("χ² = {:.1} on {} degrees of freedom, p = {:.2e}", self.chi2, self.dof, self.p_value);
        let saving: Vec<String> =
            names.iter().zip(&self.saving).map(|(n, s)| format!("{n} {:.1} %", 100.0 * s)).collect();
        if !self.disagree() {
            if self.saving.iter().all(|&s| s <= MATERIAL_SAVING) {
                let chance =
                    if self.p_value < DISAGREE_P { "differ beyond chance" } else { "are within chance of each other" };
                out.push(format!(
                    "The conditions ({}) agree: fitted alone, each would lower its cost by less than {:.0} % ({}); \
                     their own estimates {chance} ({test}).",
                    names.join(", "),
                    100.0 * MATERIAL_SAVING,
                    saving.join(", ")
                ));
            } else {
                out.push(format!(
                    "The conditions ({}) agree within chance: fitted alone, they would lower their costs by {}, \
                     but their own estimates are within chance of each other ({test}).",
                    names.join(", "),
                    saving.join(", ")
                ));
            }
            return out;
        }
        out.push(format!(
            "The conditions disagree: no single coefficient set matches {} alike ({test}); the estimate is their compromise.",
            names.join(" and ")
        ));
        let mut pulled: Vec<&SplitParameter> = self.parameters.iter().filter(|p| p.z > 3.0).collect();
        pulled.sort_by(|a, b| b.z.total_cmp(&a.z));
        for p in pulled.iter().take(5) {
            let own: Vec<String> = p
                .own
                .iter()
                .zip(&names)
                .map(|((v, se), n)| if v.is_finite() { format!("{n} {v:.5} ± {se:.2e}") } else { format!("{n} -") })
                .collect();
            out.push(format!("  {}: joint {:.5}; alone {} ({:.1} σ apart)", p.label, p.joint, own.join(", "), p.z));
        }
        out.push(format!("  Each condition fitted alone would lower its cost by: {}.", saving.join(", ")));
        if !self.carriers.is_empty() {
            let c: Vec<String> = self
                .carriers
                .iter()
                .map(|c| format!("{} {} ({:.0} %)", c.maneuver, c.channel.name(), 100.0 * c.share))
                .collect();
            out.push(format!("  Carried by: {}.", c.join(", ")));
        }
        if colored {
            out.push(format!(
                "  The residuals are colored in most channels (turbulence, or dynamics the model lacks), which each \
                 condition's own fit absorbs in part: refit with `uh1h-fit fit {record} --method filter-error` (or \
                 --find-structure) first; if the conditions still disagree, find the coefficient that must change \
                 with speed with --find-schedule"
            ));
        } else {
            out.push(format!(
                "  To find the coefficient that must change with speed: uh1h-fit fit {record} --find-schedule"
            ));
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn split(p_value: f64, saving: [f64; 2]) -> ConditionSplit {
        ConditionSplit {
            conditions: vec![Condition::Hover, Condition::Forward { kt: 60 }],
            parameters: vec![SplitParameter {
                label: "tail_rotor.T4".into(),
                joint: 16.2,
                own: vec![(15.8, 0.01), (17.5, 0.02)],
                z: 76.0,
            }],
            chi2: 40.0,
            dof: 13,
            p_value,
            saving: saving.to_vec(),
            carriers: Vec::new(),
        }
    }

    /// The finding's words follow both criteria: no sentence says "less than 1 %"
    /// of a saving above it, nor "within chance" of a p below the threshold.
    #[test]
    fn the_verdict_says_which_criterion_holds() {
        let agree = split(0.2, [0.004, 0.0]).lines("r.mcap").join("\n");
        assert!(agree.contains("agree: fitted alone, each would lower its cost by less than 1 %"), "{agree}");
        assert!(agree.contains("within chance"), "{agree}");
        let immaterial = split(1e-5, [0.004, 0.002]).lines("r.mcap").join("\n");
        assert!(immaterial.contains("less than 1 %") && immaterial.contains("differ beyond chance"), "{immaterial}");
        let chance = split(2e-3, [0.031, 0.097]).lines("r.mcap").join("\n");
        assert!(!split(2e-3, [0.031, 0.097]).disagree());
        assert!(!chance.contains("less than 1 %"), "{chance}");
        assert!(
            chance.contains("hover 3.1 %, 60kt 9.7 %") && chance.contains("within chance of each other"),
            "{chance}"
        );
        let disagree = split(1e-5, [0.031, 0.097]);
        assert!(disagree.disagree());
        let text = disagree.lines("r.mcap").join("\n");
        assert!(
            text.contains("disagree") && text.contains("tail_rotor.T4") && text.contains("--find-schedule"),
            "{text}"
        );
        assert!(!text.contains("filter-error"), "{text}");
        let colored = disagree.lines_for("r.mcap", true).join("\n");
        assert!(colored.contains("--method filter-error") && colored.contains("--find-schedule"), "{colored}");
        assert_eq!(agree, split(0.2, [0.004, 0.0]).lines_for("r.mcap", true).join("\n"), "agreeing: no advice");
    }
}
