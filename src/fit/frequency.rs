//! The frequency-domain fit: the model's coefficients adjusted so that its
//! responses match the flight's, the sum of the cost J of the on-axis responses
//! minimised by the same bounded Levenberg-Marquardt solver as the time-domain
//! fit (`fit --domain frequency`).
//!
//! Each on-axis response with a coherent band gives 40 residuals: at the cost's
//! 20 frequencies (log-spaced over the band), `√W_γ · Δ|H|_dB` and
//! `√(W_γ W_p) · Δ∠H_deg` (the phase difference wrapped to ±180°), so that the
//! sum of squares is the sum of the responses' J (with n_ω = 20 the factor
//! 20/n_ω is one).  A frequency whose nearest analysed one is flagged (the
//! secondary inputs move with the swept one there) or beyond the model's
//! linear range at the sweep's amplitude (flown and linearised apart by more
//! than 1.5 dB or 10°: there the identified response depends on the inputs'
//! spectra, which the flown model's own tracking feedback changes) is left
//! out, its residuals zero; J is then 20 times the mean over the frequencies
//! fitted, and s² below counts only those.  Measured on the sweep record and
//! seeds 5-7 of its plan: RMS (estimate − truth)/s.e. 1.71/1.72/2.12/1.30 with
//! them, 1.14/1.22/1.40/1.15 without, `geometry.l_H` +2.4/+3.3/+4.6/+3.7 →
//! +1.9/+2.8/+3.0/+3.1 and `tail_rotor.T4`'s −3.6 on seed 6 → −1.2.  The
//! flight's values at those frequencies are interpolated once.  The model's ([`FrequencyModel`]):
//! - `flown` (the default): the model flown through each recorded sweep and
//!   identified by the same pipeline as the flight ([`super::sweep::fly`]), so
//!   that what the identification does to a response (its windows' leakage, a
//!   pilot's correlated corrections, the sweep's amplitude) is done to both and
//!   cancels; eight sweep simulations per evaluation, about 7 s for the default
//!   spec's fit of the sweep record;
//! - `linearised`: trim, linearise, C (jωI − A)⁻¹ B + D at the 20 frequencies;
//!   no simulation (a fit in well under a second), but every difference between
//!   the flight's identified response and a linear model's response is laid on
//!   the coefficients: on the sweep record it pulls the stabilizer bar's gain
//!   20 standard errors from the truth.
//!
//! The spread of the estimates comes from the frequency-domain information
//! (Tischler & Remple ch. 11, the Cramér-Rao bounds of CIFER's cost): the
//! covariance is s² (SᵀS)⁻¹, S the sensitivities of the weighted residuals and
//! s² = Σr² / (n − p) the residual variance per point fitted
//! (`std_error_cramer_rao`).  The cost's 20 points come from a smoothed,
//! composite estimate and are not independent, which that bound takes them to
//! be: the standard errors reported are the larger of it and the sandwich
//! (SᵀS)⁻¹ B (SᵀS)⁻¹, B the scores of each frequency (Σ r ∂r/∂θ over its
//! magnitude and phase rows) with the Bartlett-weighted products of
//! neighbours up to [`SCORE_LAG_POINTS`] apart, as the fit in both domains
//! takes its frequency rows'.  Measured on the sweep record and seeds 5-7 of
//! its plan: RMS (estimate − truth)/s.e. 1.14/1.22/1.40/1.15 → 1.01/0.82/1.06/
//! 0.87, every coefficient within 2.2 (`geometry.l_H`, +3.1 on seed 7 with the
//! information's bound), the bounds 1.0-1.8 times the information's.

use nalgebra::{DMatrix, DVector};

use super::error::FitError;
use super::estimates::{Estimate, ParamStatus, at_bound};
use super::spec::{FitSpec, FrequencyModel};
use crate::coeffs::Coefficients;
use crate::coeffs::provenance::{EstimateRecord, Provenance};
use crate::freq::Response;
use crate::freq::analysis::{Analysis, Pair};
use crate::freq::metrics::{COHERENT, N_COST, W_PHASE, coherence_weight, coherent_band, interp, wrap_deg};
use crate::freq::model::SweepModel;
use crate::freq::sweep::{SweepData, grid, moving_inputs, prepare};
use crate::lsq::jacobian::{BlockJacobian, Difference, JacBlock, spd_inverse};
use crate::lsq::noise::NoiseModel;
use crate::lsq::solve::solve_with;
use crate::lsq::solver::{BoundedLm, LeastSquaresProblem, Outcome};
use crate::record::FlightRecord;
use crate::record::maneuver::Maneuver;
use crate::system::ParameterSet;
use rayon::prelude::*;

/// A model's response at a target's frequencies: magnitude (dB), phase (deg).
type Curve = (Vec<f64>, Vec<f64>);

/// Neighbouring frequencies of a response whose scores the sandwich's B
/// correlates (Bartlett weights): over 20 points log-spaced across a band of about
/// a decade, three neighbours span about 0.1 Hz at 0.3 Hz and 0.8 Hz at 2 Hz,
/// the resolution of the composite's longest and shortest Hann windows there.
pub const SCORE_LAG_POINTS: usize = 3;

/// One response the fit matches: where, and the flight's values there.
#[derive(Debug, Clone)]
pub struct Target {
    pub label: String,
    pub pair: usize,
    /// The sweep (index into the problem's sweeps) and its output.
    pub sweep: usize,
    pub output: usize,
    /// The coherent band, as first and last index of the frequency grid.
    pub band: (usize, usize),
    pub f_hz: Vec<f64>,
    pub mag_db: Vec<f64>,
    pub phase_deg: Vec<f64>,
    /// √W_γ at each frequency; 0 where the flight's estimate is left out.
    pub weight: Vec<f64>,
    /// The frequencies it fits (those of `f_hz` whose weight is not 0).
    pub used: usize,
}

/// The fit's problem.
#[derive(Debug, Clone)]
pub struct FrequencyProblem<M: SweepModel> {
    /// The analysis's response pairs (each target names its own).
    pub pairs: Vec<Pair>,
    /// The model, flown where the sweeps were.
    pub model: M,
    pub base: M::Set,
    pub names: Vec<String>,
    /// Per free coefficient, the coefficients tied to it and their ratio.
    pub ties: Vec<Vec<(String, f64)>>,
    pub lower: DVector<f64>,
    pub upper: DVector<f64>,
    pub initial: DVector<f64>,
    pub targets: Vec<Target>,
    /// The on-axis responses whose every cost frequency is flagged or beyond
    /// the linear range: not fitted (their labels).
    pub left_out: Vec<String>,
    pub path: FrequencyModel,
    /// The sweeps on the analysis base, and per output the controls its
    /// response is conditioned on (the analysis' choice).
    pub sweeps: Vec<(SweepData, Vec<Vec<usize>>)>,
    /// The residuals last computed, with their parameters.
    last: LastResiduals,
}

/// The residuals a problem last computed and their parameters: the solver asks
/// for the sensitivities at the iterate whose residuals it has just computed
/// (accepting its step), and each evaluation flies every sweep.
#[derive(Debug, Default)]
struct LastResiduals(std::sync::Mutex<Option<(DVector<f64>, DVector<f64>)>>);

impl Clone for LastResiduals {
    fn clone(&self) -> Self {
        Self::default()
    }
}

impl LastResiduals {
    fn get(&self, theta: &DVector<f64>) -> Option<DVector<f64>> {
        let last = self.0.lock().ok()?;
        last.as_ref().filter(|(t, _)| t == theta).map(|(_, r)| r.clone())
    }

    fn put(&self, theta: &DVector<f64>, r: &DVector<f64>) {
        if let Ok(mut last) = self.0.lock() {
            *last = Some((theta.clone(), r.clone()));
        }
    }
}

fn bad(detail: String) -> FitError {
    FitError::Refused { what: "the frequency-response fit".into(), detail }
}

impl<M: SweepModel> FrequencyProblem<M> {
    /// The problem of matching the on-axis responses of `analysis` by the free
    /// coefficients of `spec` of `model`, from `base`.
    // Long: The problem's parts in dependency order (targets, free parameters, weights, the sweeps' trims), each needing the ones before.
    #[allow(clippy::too_many_lines)]
    pub fn new(
        analysis: &Analysis,
        record: &FlightRecord,
        maneuvers: &[Maneuver],
        model: &M,
        base: &M::Set,
        spec: &FitSpec,
    ) -> Result<Self, FitError> {
        if !spec.schedules.is_empty() {
            return Err(bad("a spec with schedules is not fitted in the frequency domain yet".into()));
        }
        if spec.free.is_empty() {
            return Err(bad("the spec frees no coefficient".into()));
        }
        let mut names = Vec::new();
        let mut ties = Vec::new();
        let (mut lo, mut hi, mut x0) = (Vec::new(), Vec::new(), Vec::new());
        for f in &spec.free {
            if f.prior.is_some() {
                return Err(bad(format!(
                    "`{}` has a prior: priors are not applied in the frequency domain yet (fit it without)",
                    f.name
                )));
            }
            let v = base.value(&f.name)?;
            names.push(f.name.clone());
            lo.push(f.min);
            hi.push(f.max);
            x0.push(v.clamp(f.min, f.max));
            let mut t = Vec::new();
            for tie in spec.ties.iter().filter(|t| t.follows == f.name) {
                let (leader, follower) = (v, base.value(&tie.name)?);
                if leader == 0.0 {
                    return Err(bad(format!(
                        "`{}` is tied to `{}`, which is 0 in the starting set: no ratio to keep",
                        tie.name, f.name
                    )));
                }
                t.push((tie.name.clone(), follower / leader));
            }
            ties.push(t);
        }
        let mut targets = Vec::new();
        let mut dropped = Vec::new();
        let mut sweeps: Vec<(SweepData, Vec<Vec<usize>>)> = Vec::new();
        for (k, p) in analysis.pairs.iter().enumerate() {
            if !p.on_axis {
                continue;
            }
            let Some((a, b)) = coherent_band(&p.coherence) else { continue };
            let sweep = match sweeps.iter().position(|(d, _)| d.maneuver.name == p.maneuver) {
                Some(i) => i,
                None => {
                    let m = maneuvers
                        .iter()
                        .find(|m| m.name == p.maneuver)
                        .ok_or_else(|| bad(format!("sweep `{}` is not among the record's maneuvers", p.maneuver)))?;
                    let data = prepare(record, m)?;
                    let swept = data.maneuver.axis.index();
                    // (each output conditioned on the controls the analysis
                    // chose for it, the swept one first)
                    let inputs = data
                        .outputs
                        .iter()
                        .map(|(c, _)| {
                            match analysis.pairs.iter().find(|q| q.maneuver == p.maneuver && q.output == *c) {
                                Some(q) => {
                                    let mut on: Vec<usize> = std::iter::once(swept)
                                        .chain(
                                            q.conditioned_on.iter().filter_map(|c| c.control_axis()).map(|a| a.index()),
                                        )
                                        .collect();
                                    on.sort_unstable();
                                    on
                                }
                                None => moving_inputs(&data.controls, swept),
                            }
                        })
                        .collect();
                    sweeps.push((data, inputs));
                    sweeps.len() - 1
                }
            };
            let output = sweeps[sweep]
                .0
                .outputs
                .iter()
                .position(|(c, _)| *c == p.output)
                .ok_or_else(|| bad(format!("sweep `{}` has no {}", p.maneuver, p.output)))?;
            let f = crate::freq::log_grid(p.f_hz[a], p.f_hz[b], N_COST);
            let at = |v: &[f64], x: f64| interp(&p.f_hz[a..=b], &v[a..=b], x);
            // Left out: a cost frequency whose nearest analysed one is flagged
            // (the secondary inputs move with the swept one there: the
            // conditioned estimate cannot tell them apart) or beyond the
            // model's linear range at the sweep's amplitude (there the
            // identified response depends on the inputs' spectra, which the
            // flown model's feedback changes).
            let left_out = |x: f64| {
                let near =
                    (a..=b).min_by(|&i, &j| (p.f_hz[i] - x).abs().total_cmp(&(p.f_hz[j] - x).abs())).unwrap_or(a);
                p.flagged.get(near).copied().unwrap_or(false) || p.nonlinear.get(near).copied().unwrap_or(false)
            };
            let weight: Vec<f64> = f
                .iter()
                .map(|&x| if left_out(x) { 0.0 } else { coherence_weight(at(&p.coherence, x).max(COHERENT)).sqrt() })
                .collect();
            let used = weight.iter().filter(|w| **w > 0.0).count();
            if used == 0 {
                // (the whole band flagged or beyond the linear range: said in
                // the fit's JSON and report, and by the analysis' warnings)
                dropped.push(format!("{} {}/{}", p.maneuver, p.output.name(), p.input.name()));
                continue;
            }
            targets.push(Target {
                label: format!("{} {}/{}", p.maneuver, p.output.name(), p.input.name()),
                pair: k,
                sweep,
                output,
                band: (a, b),
                mag_db: f.iter().map(|&x| at(&p.mag_db, x)).collect(),
                phase_deg: f.iter().map(|&x| at(&p.phase_deg, x)).collect(),
                weight,
                used,
                f_hz: f,
            });
        }
        if targets.is_empty() {
            return Err(bad("no on-axis response has a coherent band to fit".into()));
        }
        // Each sweep keeps only the outputs a target fits: the couplings'
        // would be flown and transformed at every evaluation for nothing (a
        // response's conditioning takes the controls and its own output alone,
        // so the others' are the same numbers without them).
        for (s, (data, inputs)) in sweeps.iter_mut().enumerate() {
            let used: Vec<usize> =
                (0..data.outputs.len()).filter(|&o| targets.iter().any(|t| t.sweep == s && t.output == o)).collect();
            for t in targets.iter_mut().filter(|t| t.sweep == s) {
                t.output = used.iter().position(|&o| o == t.output).unwrap_or(t.output);
            }
            let kept = std::mem::take(&mut data.outputs);
            data.outputs = kept.into_iter().enumerate().filter(|(o, _)| used.contains(o)).map(|(_, v)| v).collect();
            let kept = std::mem::take(inputs);
            *inputs = kept.into_iter().enumerate().filter(|(o, _)| used.contains(o)).map(|(_, v)| v).collect();
        }
        Ok(Self {
            pairs: analysis.pairs.clone(),
            model: model.clone(),
            base: base.clone(),
            names,
            ties,
            lower: DVector::from_vec(lo),
            upper: DVector::from_vec(hi),
            initial: DVector::from_vec(x0),
            targets,
            left_out: dropped,
            path: spec.options.frequency_model,
            sweeps,
            last: LastResiduals::default(),
        })
    }

    /// The parameter set at `theta` (ties follow their leaders).
    pub fn coefficients_at(&self, theta: &DVector<f64>) -> Result<M::Set, FitError> {
        let mut c = self.base.clone();
        for ((name, ties), v) in self.names.iter().zip(&self.ties).zip(theta.iter()) {
            c.set_value(name, *v)?;
            for (t, ratio) in ties {
                c.set_value(t, v * ratio)?;
            }
        }
        Ok(c)
    }

    /// The model's response of each target at `theta` (display units per inch).
    fn model_responses(&self, theta: &DVector<f64>) -> Result<Vec<Curve>, FitError> {
        match self.path {
            FrequencyModel::Linearised => self.linearised_responses(theta),
            FrequencyModel::Flown => self.flown_responses(theta),
        }
    }

    /// The model flown through each sweep, identified as the flight: each
    /// target's response interpolated (in log frequency) at its frequencies.
    fn flown_responses(&self, theta: &DVector<f64>) -> Result<Vec<Curve>, FitError> {
        let c = self.coefficients_at(theta)?;
        let grid = grid();
        let per_sweep: Vec<Vec<Response>> = self
            .sweeps
            .par_iter()
            .map(|(d, inputs)| -> Result<Vec<Response>, FitError> {
                Ok(self.model.flown_responses(&c, d, inputs, &grid)?)
            })
            .collect::<Result<_, _>>()?;
        Ok(self
            .targets
            .iter()
            .map(|t| {
                let r = &per_sweep[t.sweep][t.output];
                let output = self.sweeps[t.sweep].0.outputs[t.output].0;
                let gain = 20.0 * output.display_of_model(1.0).abs().log10();
                let db: Vec<f64> = r.mag_db().iter().map(|m| m + gain).collect();
                let deg = r.phase_deg();
                let (a, b) = t.band;
                let at = |v: &[f64], f: f64| interp(&grid[a..=b], &v[a..=b], f);
                (t.f_hz.iter().map(|&f| at(&db, f)).collect(), t.f_hz.iter().map(|&f| at(&deg, f)).collect())
            })
            .collect())
    }

    /// The linearised model's response of each target at `theta`.
    fn linearised_responses(&self, theta: &DVector<f64>) -> Result<Vec<Curve>, FitError> {
        let c = self.coefficients_at(theta)?;
        self.targets
            .iter()
            .map(|t| {
                let p: &Pair = &self.pairs[t.pair];
                let h = self.model.linearised_response(&c, p, &t.f_hz)?;
                let gain = 20.0 * p.output.display_of_model(1.0).abs().log10();
                Ok((
                    h.iter().map(|h| 20.0 * h.norm().log10() + gain).collect(),
                    h.iter().map(|h| h.arg().to_degrees()).collect(),
                ))
            })
            .collect()
    }

    /// Each target's J at `theta`.
    pub fn costs(&self, theta: &DVector<f64>) -> Result<Vec<f64>, FitError> {
        Ok(self.costs_of(&self.residuals(theta)?))
    }

    /// Each target's J from the problem's residuals `r` (CIFER's mean over the
    /// frequencies it fits, times 20).
    pub fn costs_of(&self, r: &DVector<f64>) -> Vec<f64> {
        (0..self.targets.len())
            .map(|k| {
                let t = &self.targets[k];
                r.rows(2 * N_COST * k, 2 * N_COST).norm_squared() * N_COST as f64 / t.used.max(1) as f64
            })
            .collect()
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
    ) -> DMatrix<f64> {
        let n_points = N_COST;
        let n_targets = self.targets.len();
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
        let mut b = DMatrix::<f64>::zeros(n_params, n_params);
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

    /// The white form of [`Self::score_covariance`]: each fitted row's
    /// information w²·∂y/∂θ ∂y/∂θᵀ times the mean of the rows' weighted squared
    /// residuals (w·r)² over the degrees of freedom they leave (less one per
    /// parameter they depend on: the coefficients, not the time rows'
    /// nuisance), as the frequency-domain fit's own information bound
    /// s²(SᵀS)⁻¹ takes them.  The
    /// fit in both domains reports no bound below the one it gives (the
    /// frequency-domain fit takes the larger of the two forms; so does it).
    pub fn white_score_covariance(
        &self,
        entries: &[(usize, usize, f64)],
        w: &DVector<f64>,
        r: &DVector<f64>,
        first_row: usize,
        n_params: usize,
    ) -> DMatrix<f64> {
        let rows = self.n_rows();
        let mut j = vec![DVector::<f64>::zeros(n_params); rows];
        let mut depends = vec![false; n_params];
        for &(row, p, d) in entries {
            if let Some(v) = row.checked_sub(first_row).and_then(|l| j.get_mut(l)) {
                v[p] += w[row] * d;
                depends[p] |= d != 0.0;
            }
        }
        let end = (first_row + rows).min(r.len()).min(w.len());
        let ss: f64 = (first_row..end).map(|i| (w[i] * r[i]).powi(2)).sum();
        let dof = self.n_used().saturating_sub(depends.iter().filter(|&&d| d).count()).max(1) as f64;
        let mut b = DMatrix::<f64>::zeros(n_params, n_params);
        for v in &j {
            b += v * v.transpose();
        }
        b * (ss / dof)
    }

    /// The residuals that count: 2 per frequency fitted.
    pub fn n_used(&self) -> usize {
        self.targets.iter().map(|t| 2 * t.used).sum()
    }

    /// The number of residuals: 2 × 20 per target.
    pub fn n_rows(&self) -> usize {
        2 * N_COST * self.targets.len()
    }
}

impl<M: SweepModel> LeastSquaresProblem for FrequencyProblem<M> {
    type Error = FitError;

    fn bounds(&self) -> (DVector<f64>, DVector<f64>) {
        (self.lower.clone(), self.upper.clone())
    }

    fn scales(&self) -> DVector<f64> {
        DVector::from_iterator(
            self.names.len(),
            (0..self.names.len()).map(|k| self.initial[k].abs().max(0.01 * (self.upper[k] - self.lower[k])).max(1e-9)),
        )
    }

    fn step_tested(&self) -> Vec<bool> {
        vec![true; self.names.len()]
    }

    /// Flight minus model, weighted: magnitude rows then phase rows per target.
    fn residuals(&self, theta: &DVector<f64>) -> Result<DVector<f64>, FitError> {
        if let Some(r) = self.last.get(theta) {
            return Ok(r);
        }
        let model = self.model_responses(theta)?;
        let mut r = Vec::with_capacity(2 * N_COST * self.targets.len());
        for (t, (db, deg)) in self.targets.iter().zip(&model) {
            for ((w, flight), model) in t.weight.iter().zip(&t.mag_db).zip(db) {
                r.push(w * (flight - model));
            }
            for ((w, flight), model) in t.weight.iter().zip(&t.phase_deg).zip(deg) {
                let d = wrap_deg(flight - model);
                r.push(w * W_PHASE.sqrt() * d);
            }
        }
        let r = DVector::from_vec(r);
        if r.iter().any(|v| !v.is_finite()) {
            return Err(bad("the model's response is not finite at these coefficients".into()));
        }
        self.last.put(theta, &r);
        Ok(r)
    }

    fn sensitivities(&self, theta: &DVector<f64>, difference: Difference) -> Result<BlockJacobian, FitError> {
        self.sensitivities_from(theta, &self.residuals(theta)?, difference)
    }
}

impl<M: SweepModel> FrequencyProblem<M> {
    /// The sensitivities at `theta`, whose residuals `r0` are known.
    pub fn sensitivities_from(
        &self,
        theta: &DVector<f64>,
        r0: &DVector<f64>,
        difference: Difference,
    ) -> Result<BlockJacobian, FitError> {
        let n = self.names.len();
        let mut j = DMatrix::zeros(r0.len(), n);
        let scales = self.scales();
        for k in 0..n {
            // Stay inside the bounds: one-sided (backward at the upper one) where
            // a step would leave them.
            let h = (1e-4 * scales[k]).min(0.25 * (self.upper[k] - self.lower[k]));
            let (up, down) = (theta[k] + h <= self.upper[k], theta[k] - h >= self.lower[k]);
            let at = |v: f64| {
                let mut t = theta.clone();
                t[k] = v;
                self.residuals(&t)
            };
            let col = match (difference, up, down) {
                (Difference::Central, true, true) => (at(theta[k] + h)? - at(theta[k] - h)?) / (2.0 * h),
                (_, true, _) => (at(theta[k] + h)? - r0) / h,
                _ => (r0 - at(theta[k] - h)?) / h,
            };
            // dy/dθ = −∂r/∂θ
            j.set_column(k, &(-col));
        }
        Ok(BlockJacobian {
            n_params: n,
            blocks: vec![JacBlock { maneuver: 0, first_row: 0, cols: (0..n).collect(), j }],
            priors: Vec::new(),
        })
    }
}

/// A frequency-domain fit's result, its fitted set an `S`.
#[derive(Debug, Clone)]
pub struct FrequencyFit<S = Coefficients> {
    /// The coefficients' estimates (each with its unit as its set's file
    /// writes it).  Their standard errors (see the module): the larger of the
    /// sandwich's and the frequency-domain information's, which is their
    /// `std_error_cramer_rao`; their correlations and status from the
    /// information's covariance; the inputs' noise shares and the
    /// insensitivity, which this fit does not compute, NaN.
    pub estimates: Vec<Estimate>,
    /// The estimates' correlation (the information's covariance).
    pub correlation: DMatrix<f64>,
    /// Each target: label, J at the start, J at the estimate.
    pub costs: Vec<(String, f64, f64)>,
    /// Each target's cost frequencies fitted, of [`N_COST`] (the others
    /// flagged or beyond the linear range).
    pub fitted: Vec<usize>,
    /// The on-axis responses left out whole (see [`FrequencyProblem::left_out`]).
    pub left_out: Vec<String>,
    pub outcome: Outcome,
    pub iterations: u64,
    pub coefficients: S,
    /// The model's responses it matched.
    pub model: FrequencyModel,
    /// The record of the sweeps, the spec's origin and the starting set's.
    pub record: String,
    pub spec_origin: String,
    pub start_origin: String,
    /// When the fit was made (RFC 3339, UTC).
    pub date: String,
    /// The data compatibility check run before the fit (`None`: not run).
    pub compat: Option<crate::compat::CompatApplied>,
}

impl<S> FrequencyFit<S> {
    pub fn converged(&self) -> bool {
        self.outcome.converged()
    }

    /// The sums of J over the responses at the start and at the estimate.
    pub fn totals(&self) -> (f64, f64) {
        self.costs.iter().fold((0.0, 0.0), |(a, b), c| (a + c.1, b + c.2))
    }
}

impl FrequencyFit {
    /// Where the fitted set came from.
    pub fn provenance(&self, name: &str) -> Provenance {
        let (j0, j1) = self.totals();
        Provenance {
            name: name.to_string(),
            tool: Provenance::this_tool(),
            model_version: crate::model::MODEL_VERSION.to_string(),
            date: Some(self.date.clone()),
            record: self.record.clone(),
            spec: self.spec_origin.clone(),
            domain: Some("frequency".into()),
            frequency_model: Some(self.model.name().into()),
            cost_j_before: Some(j0),
            cost_j_after: Some(j1),
            start: self.start_origin.clone(),
            iterations: self.iterations,
            converged: self.converged(),
            loading: {
                // (the start: the fitted set with its estimates taken back)
                let mut start = self.coefficients.clone();
                for e in &self.estimates {
                    let _ = start.set_scalar(&e.label, e.baseline);
                }
                crate::coeffs::LoadingRecord::of(&start).ok()
            },
            compat_checked: self.compat.is_some(),
            compat_corrections: self
                .compat
                .as_ref()
                .map_or_else(Vec::new, |c| c.applied.iter().map(|x| x.to_record()).collect()),
            estimates: self
                .estimates
                .iter()
                .map(|e| {
                    let finite = |v: f64| v.is_finite().then_some(v);
                    (
                        e.label.clone(),
                        EstimateRecord {
                            baseline: e.baseline,
                            estimate: e.estimate,
                            std_error: finite(e.std_error),
                            std_error_cramer_rao: finite(e.std_error_cramer_rao),
                            status: None,
                        },
                    )
                })
                .collect(),
            ..Default::default()
        }
    }

    /// The fitted coefficient set as TOML, with its `[provenance]` table.
    pub fn fitted_toml(&self, name: &str) -> Result<String, crate::coeffs::CoeffError> {
        self.provenance(name).write(&self.coefficients)
    }
}

/// Fit the free coefficients of `spec` to the on-axis responses of `analysis`.
pub fn fit_frequency<M: SweepModel>(
    analysis: &Analysis,
    record: &FlightRecord,
    maneuvers: &[Maneuver],
    model: &M,
    base: &M::Set,
    spec: &FitSpec,
) -> Result<FrequencyFit<M::Set>, FitError> {
    let problem = FrequencyProblem::new(analysis, record, maneuvers, model, base, spec)?;
    let theta0 = problem.initial.clone();
    let before = problem.costs(&theta0)?;
    let rows = 2 * N_COST * problem.targets.len();
    // One channel whose weight the solver re-estimates (maximum likelihood), so
    // that its step test is in standard errors of the fit as it stands.
    let noise = NoiseModel::new(vec![Some(0); rows], vec![1.0], true);
    let solver = BoundedLm::new(&problem, noise);
    let (theta, outcome, iterations) = solve_with(&problem, solver, &theta0, spec.options.max_iterations)?;
    let after = problem.costs(&theta)?;
    let s = problem.sensitivities(&theta, Difference::Central)?;
    let jm = &s.blocks[0].j;
    let info = jm.transpose() * jm;
    // (the residual variance over the frequencies fitted: those left out are
    // zero rows)
    let n = problem.n_used() as f64;
    let p = problem.names.len() as f64;
    let r = problem.residuals(&theta)?;
    let s2 = r.norm_squared() / (n - p).max(1.0);
    let inv = spd_inverse(&info);
    let cov = &inv * s2;
    // The sandwich (the joint fit's frequency rows' B): the cost's points come
    // from smoothed composite spectra, and neighbours share their errors, which
    // s² (SᵀS)⁻¹ takes as independent; the bound is the larger of the two.
    let entries: Vec<(usize, usize, f64)> = (0..jm.nrows())
        .flat_map(|i| (0..jm.ncols()).map(move |k| (i, k)))
        .filter(|&(i, k)| jm[(i, k)] != 0.0)
        .map(|(i, k)| (i, k, jm[(i, k)]))
        .collect();
    let meat = problem.score_covariance(&entries, &DVector::from_element(r.len(), 1.0), &r, 0, jm.ncols());
    let sandwich = &inv * meat * &inv;
    let n_p = problem.names.len();
    let correlation = DMatrix::from_fn(n_p, n_p, |i, j| cov[(i, j)] / (cov[(i, i)] * cov[(j, j)]).sqrt());
    let limit = spec.options.correlation_limit;
    let estimates = (0..n_p)
        .map(|k| {
            let name = &problem.names[k];
            // (no information: unknown, not zero)
            let (std_error, std_error_cramer_rao) = if cov[(k, k)] >= 0.0 {
                (cov[(k, k)].max(sandwich[(k, k)]).sqrt(), cov[(k, k)].sqrt())
            } else {
                (f64::NAN, f64::NAN)
            };
            let correlated_with: Vec<(String, f64)> = (0..n_p)
                .filter(|&j| j != k && correlation[(k, j)].abs() > limit)
                .map(|j| (problem.names[j].clone(), correlation[(k, j)]))
                .collect();
            let at_bound = at_bound(theta[k], problem.lower[k], problem.upper[k], theta0[k].abs().max(1e-12));
            Estimate {
                label: name.clone(),
                kind: "coefficient",
                unit: base.unit(name).unwrap_or("").to_string(),
                baseline: theta0[k],
                estimate: theta[k],
                std_error,
                std_error_cramer_rao,
                input_noise_share: f64::NAN,
                input_noise_share_gyros: f64::NAN,
                insensitivity_percent: f64::NAN,
                at_bound,
                status: ParamStatus::of(
                    at_bound.is_some(),
                    true,
                    false,
                    !correlated_with.is_empty(),
                    std_error,
                    theta[k],
                ),
                correlated_with,
            }
        })
        .collect();
    Ok(FrequencyFit {
        estimates,
        correlation,
        costs: problem
            .targets
            .iter()
            .zip(before.iter().zip(&after))
            .map(|(t, (b, a))| (t.label.clone(), *b, *a))
            .collect(),
        fitted: problem.targets.iter().map(|t| t.used).collect(),
        left_out: problem.left_out.clone(),
        outcome,
        iterations,
        coefficients: problem.coefficients_at(&theta)?,
        model: problem.path,
        record: record.source.clone(),
        spec_origin: spec.origin.clone(),
        start_origin: base.origin().to_string(),
        date: crate::io::utc_now_rfc3339(),
        compat: None,
    })
}
