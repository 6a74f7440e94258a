//! A record's sweeps analysed: every response of flight and model in display
//! units (dB of deg/s, deg or m/s² per inch; phases in degrees, unwrapped) with
//! its fidelity metrics, as `uh1h-fit freq` prints and reports them.

use rayon::prelude::*;

use super::Response;
use super::metrics::{Bandwidth, Cost, Envelope, bandwidth, coherent_band, cost_j, envelope_check};
use super::sweep::{FreqError, SweepResponse, analyse, grid, on_axis, prepare};
use crate::coeffs::Coefficients;
use crate::model::Uh1h;
use crate::record::FlightRecord;
use crate::record::channels::Channel;
use crate::record::maneuver::{Condition, Maneuver, Shape};

/// One response pair, flight and model, with its metrics.
#[derive(Debug, Clone)]
pub struct Pair {
    pub maneuver: String,
    pub condition: Condition,
    /// The trim the model is taken at, and the airspeed its set is resolved at, kt.
    pub request: crate::dynamics::trim::TrimRequest,
    pub condition_kt: f64,
    pub input: Channel,
    pub output: Channel,
    pub conditioned_on: Vec<Channel>,
    /// The other controls that moved, each with its mean partial coherence
    /// with the output over the coherent band and whether it is conditioned
    /// on (see [`super::sweep::selected_inputs`]).
    pub secondaries: Vec<super::sweep::Secondary>,
    pub on_axis: bool,
    pub f_hz: Vec<f64>,
    /// The flight's response (display units per inch).
    pub mag_db: Vec<f64>,
    pub phase_deg: Vec<f64>,
    /// The partial coherence, which the metrics and the fit take.
    pub coherence: Vec<f64>,
    pub random_error: Vec<f64>,
    /// The flight estimate's diagnostics (CIFER's): the partial coherence of
    /// the input with the output, the multiple coherence of the output with
    /// every input conditioned on, the largest coherence of the input with
    /// another control that moved (conditioned on or not: see
    /// [`super::sweep::flight_responses`]), and where that is above
    /// [`crate::freq::INPUT_CORRELATION_LIMIT`] (not to be trusted; said in
    /// the analysis' warnings).
    pub partial_coherence: Vec<f64>,
    pub multiple_coherence: Vec<f64>,
    pub input_correlation: Vec<f64>,
    pub flagged: Vec<bool>,
    /// The flight's plain single-input estimate (the swept control alone), on
    /// the conditioned one's phase branch, and its ordinary coherence.
    pub single_input_mag_db: Vec<f64>,
    pub single_input_phase_deg: Vec<f64>,
    pub single_input_coherence: Vec<f64>,
    /// Where the model flown through the sweep, identified as the flight is,
    /// departs from its own linearisation (see [`beyond_linear`]): there the
    /// identified response is not the linear one (the model's nonlinearity at
    /// the sweep's amplitude, or where also flagged the correlated inputs), and
    /// a linearised model is not what the flight's estimate is to be held to.
    pub nonlinear: Vec<bool>,
    /// (a) the linearised model.
    pub model_mag_db: Vec<f64>,
    pub model_phase_deg: Vec<f64>,
    /// (b) the nonlinear model flown through the sweep.
    pub flown_mag_db: Vec<f64>,
    pub flown_phase_deg: Vec<f64>,
    pub flown_coherence: Vec<f64>,
    /// Cost J of the linearised and of the flown model against the flight.
    pub cost_j: Option<Cost>,
    pub cost_j_flown: Option<Cost>,
    pub envelope: Option<Envelope>,
    /// ADS-33 bandwidth of an attitude response, flight and linearised model.
    pub bandwidth: Option<(Option<Bandwidth>, Option<Bandwidth>)>,
}

/// Put `phase` on the 360° branch nearest `reference` at index `at`.
fn align(phase: &mut [f64], reference: &[f64], at: usize) {
    let (Some(p), Some(r)) = (phase.get(at), reference.get(at)) else { return };
    if !(p.is_finite() && r.is_finite()) {
        return;
    }
    let shift = 360.0 * ((r - p) / 360.0).round();
    for v in phase.iter_mut() {
        *v += shift;
    }
}

/// How far the model flown through a sweep may depart from its linearisation,
/// in magnitude (dB) and phase (deg), before a frequency is said to lie beyond
/// the model's linear range at the sweep's amplitude: the tolerance a
/// linearised comparison of identified responses is held to (1.5 dB and
/// 10° RMS).  Measured on the truth's own 60 kt pedal sweeps: the fin's
/// flat-plate cross-flow drag F1·v|v| (eq. 50) linearises to nothing about
/// zero sideslip, yet damps the Dutch roll in proportion to its amplitude: its
/// peak reads 4.6, 7.0 and 9.5 dB below the linearisation at 0.2, 0.4 and 0.8
/// in of pedal, the flight and the flown model alike.
pub const LINEAR_RANGE_DB: f64 = 1.5;
pub const LINEAR_RANGE_DEG: f64 = 10.0;

/// Where the flown response (coherent, [`super::metrics::COHERENT`]) departs
/// from the linearised one by more than [`LINEAR_RANGE_DB`] or
/// [`LINEAR_RANGE_DEG`].
pub fn beyond_linear(
    flown_db: &[f64],
    flown_deg: &[f64],
    flown_coherence: &[f64],
    linear_db: &[f64],
    linear_deg: &[f64],
) -> Vec<bool> {
    let at = |v: &[f64], i: usize| v.get(i).copied().unwrap_or(f64::NAN);
    (0..linear_db.len())
        .map(|i| {
            let coherent = flown_coherence.get(i).is_some_and(|&c| c >= super::metrics::COHERENT);
            let dm = at(flown_db, i) - at(linear_db, i);
            let dp = super::metrics::wrap_deg(at(flown_deg, i) - at(linear_deg, i));
            // (NaN compares false: a frequency either response lacks is not flagged)
            coherent && (dm.abs() > LINEAR_RANGE_DB || dp.abs() > LINEAR_RANGE_DEG)
        })
        .collect()
}

fn db_of(r: &Response, gain: f64) -> Vec<f64> {
    r.mag_db().into_iter().map(|m| m + 20.0 * gain.abs().log10()).collect()
}

/// The pair of one response, in display units.
pub fn pair(r: &SweepResponse) -> Pair {
    let gain = r.output.display_of_model(1.0);
    let mag_db = db_of(&r.flight, gain);
    let phase_deg = r.flight.phase_deg();
    let coherence = r.flight.coherence.clone();
    let linear = Response::exact(&r.flight.f_hz, r.linear.clone());
    let model_mag_db = db_of(&linear, gain);
    let mut model_phase_deg = linear.phase_deg();
    let mut flown_phase_deg = r.flown.phase_deg();
    let mut single_input_phase_deg = r.single_input.phase_deg();
    // The branch: the flight's at its first coherent point (else its first value).
    let at = coherent_band(&coherence).map(|(a, _)| a).or_else(|| phase_deg.iter().position(|p| p.is_finite()));
    if let Some(at) = at {
        align(&mut model_phase_deg, &phase_deg, at);
        align(&mut flown_phase_deg, &phase_deg, at);
        align(&mut single_input_phase_deg, &phase_deg, at);
    }
    let flown_mag_db = db_of(&r.flown, gain);
    let nonlinear = beyond_linear(&flown_mag_db, &flown_phase_deg, &r.flown.coherence, &model_mag_db, &model_phase_deg);
    let f = &r.flight.f_hz;
    let cost = |db: &[f64], deg: &[f64]| cost_j(f, &mag_db, &phase_deg, &coherence, db, deg);
    let on = on_axis(r.input.control_axis().unwrap_or(crate::state::Axis::Collective), r.output);
    let attitude = on && matches!(r.output, Channel::Phi | Channel::Theta | Channel::Psi);
    Pair {
        maneuver: r.maneuver.clone(),
        condition: r.condition,
        request: r.request,
        condition_kt: r.condition_kt,
        input: r.input,
        output: r.output,
        conditioned_on: r.conditioned_on.clone(),
        secondaries: r.secondaries.clone(),
        on_axis: on,
        f_hz: f.clone(),
        cost_j: cost(&model_mag_db, &model_phase_deg),
        cost_j_flown: cost(&flown_mag_db, &flown_phase_deg),
        envelope: envelope_check(f, &mag_db, &phase_deg, &coherence, &model_mag_db, &model_phase_deg),
        bandwidth: attitude.then(|| {
            (
                bandwidth(f, &mag_db, &phase_deg, Some(&coherence)),
                bandwidth(f, &model_mag_db, &model_phase_deg, Some(&coherence)),
            )
        }),
        random_error: r.flight.random_error.clone(),
        partial_coherence: r.flight.coherence.clone(),
        multiple_coherence: r.flight.multiple_coherence.clone(),
        input_correlation: r.flight.input_correlation.clone(),
        flagged: r.flight.flagged(),
        single_input_mag_db: db_of(&r.single_input, gain),
        single_input_phase_deg,
        single_input_coherence: r.single_input.coherence.clone(),
        nonlinear,
        flown_coherence: r.flown.coherence.clone(),
        mag_db,
        phase_deg,
        coherence,
        model_mag_db,
        model_phase_deg,
        flown_mag_db,
        flown_phase_deg,
    }
}

/// The grid frequencies that `mark` marks in the coherent band of one of
/// `pairs`' on-axis responses (a sweep's), in order.
fn marked_in_bands(pairs: &[&Pair], mut mark: impl FnMut(&Pair, usize) -> bool) -> Vec<usize> {
    let n = pairs.first().map_or(0, |p| p.f_hz.len());
    let mut at = vec![false; n];
    for p in pairs.iter().filter(|p| p.on_axis) {
        if let Some((a, b)) = coherent_band(&p.coherence) {
            for (i, m) in at.iter_mut().enumerate().take(b + 1).skip(a) {
                *m |= mark(p, i);
            }
        }
    }
    (0..n).filter(|&i| at[i]).collect()
}

/// What a sweep's flags say, where any fall in the coherent band of one of
/// its on-axis responses (`pairs`, the sweep's): the band, how correlated the
/// swept control is there with the others it is conditioned on, and that the
/// estimates there are not to be trusted.
fn flag_warning(pairs: &[&Pair]) -> Option<String> {
    let first = pairs.first()?;
    let mut worst = 0.0_f64;
    let mut others: Vec<&str> = Vec::new();
    let at = marked_in_bands(pairs, |p, i| {
        let on = p.flagged.get(i).copied().unwrap_or(false);
        if on {
            worst = worst.max(p.input_correlation[i]);
            // (the controls the sweep moves with there; all that moved if
            // none passes the limit on its own pair's composite)
            let name = |s: &super::sweep::Secondary| Channel::of_axis(crate::state::Axis::ALL[s.input]).name();
            let over = |s: &&super::sweep::Secondary| {
                s.input_coherence.get(i).is_some_and(|&c| c > crate::freq::INPUT_CORRELATION_LIMIT)
            };
            let mut with: Vec<&str> = p.secondaries.iter().filter(over).map(name).collect();
            if with.is_empty() {
                with = p.secondaries.iter().map(name).collect();
            }
            others.extend(with.into_iter().filter(|n| !others.contains(n)).collect::<Vec<_>>());
        }
        on
    });
    let (&lo, &hi) = (at.first()?, at.last()?);
    Some(format!(
        "sweep `{}`: at {:.2}-{:.2} Hz ({} coherent frequencies) {} moves with other controls that moved ({}; \
         input coherence up to {:.2}, above {}): there the estimates cannot tell the inputs apart (conditioned on \
         one, the split rests on what little of them differs; left out, its share of the output is taken for the \
         sweep's) and are not to be trusted (the frequency-domain fit leaves them out; cost J and the bandwidth \
         still take them; `flagged` in --json)",
        first.maneuver,
        first.f_hz[lo],
        first.f_hz[hi],
        at.len(),
        first.input.name(),
        others.join(", "),
        worst,
        crate::freq::INPUT_CORRELATION_LIMIT
    ))
}

/// What a sweep's on-axis responses say of the model's linear range, where
/// their flown responses depart from the linearised ones inside the flight's
/// coherent band: the band, by how much, and what that means for a linearised
/// comparison.
fn nonlinear_warning(pairs: &[&Pair]) -> Option<String> {
    let first = pairs.first()?;
    let (mut worst_db, mut worst_deg) = (0.0_f64, 0.0_f64);
    let idx = marked_in_bands(pairs, |p, i| {
        let on = p.nonlinear.get(i).copied().unwrap_or(false);
        if on {
            worst_db = worst_db.max((p.flown_mag_db[i] - p.model_mag_db[i]).abs());
            worst_deg = worst_deg.max(super::metrics::wrap_deg(p.flown_phase_deg[i] - p.model_phase_deg[i]).abs());
        }
        on
    });
    let (&lo, &hi) = (idx.first()?, idx.last()?);
    Some(format!(
        "sweep `{}`: at {:.2}-{:.2} Hz ({} coherent frequencies) the model flown through the sweep and identified as \
         the flight is departs from its own linearisation by up to {:.1} dB and {:.0} deg (more than {} dB or {} \
         deg): there the identified response is not the linear one (the model's nonlinearity at this sweep's \
         amplitude, or where also flagged the correlated inputs), so a linearised model's cost J and bandwidth \
         there compare unlike things; the flown model's less so, and the frequency-domain fit leaves them out \
         (`nonlinear` in --json)",
        first.maneuver,
        first.f_hz[lo],
        first.f_hz[hi],
        idx.len(),
        worst_db,
        worst_deg,
        LINEAR_RANGE_DB,
        LINEAR_RANGE_DEG
    ))
}

/// Every sweep of a record analysed against one coefficient set.
#[derive(Debug, Clone)]
pub struct Analysis {
    pub record: String,
    pub coefficients: String,
    pub pairs: Vec<Pair>,
    /// What could not be analysed, each named.
    pub warnings: Vec<String>,
}

/// Analyse the sweeps among `maneuvers` of `record` against the set `base`
/// (taken at each sweep's condition).  A sweep that cannot be analysed is a
/// warning; none at all is an error.
pub fn analyse_record(
    record: &FlightRecord,
    maneuvers: &[Maneuver],
    base: &Coefficients,
) -> Result<Analysis, FreqError> {
    let f_hz = grid();
    let sweeps: Vec<&Maneuver> = maneuvers.iter().filter(|m| m.shape == Shape::Sweep).collect();
    type Found = (Vec<SweepResponse>, Option<String>);
    let results: Vec<Result<Found, FreqError>> = sweeps
        .par_iter()
        .map(|m| {
            let data = prepare(record, m)?;
            let model = Uh1h::at_condition(base, data.condition_kt(), 0.0).map_err(|source| FreqError::Model {
                name: m.name.clone(),
                source: crate::system::Fault(Box::new(source)),
            })?;
            let out = analyse(&model, &data, &f_hz)?;
            let missing = (!data.missing.is_empty()).then(|| {
                let names: Vec<&str> = data.missing.iter().map(|c| c.name()).collect();
                format!(
                    "sweep `{}`: {} missing or with gaps in its window: those responses are not analysed",
                    m.name,
                    names.join(", ")
                )
            });
            Ok((out, missing))
        })
        .collect();
    let mut pairs = Vec::new();
    let mut warnings = Vec::new();
    for r in results {
        match r {
            Ok((responses, missing)) => {
                pairs.extend(responses.iter().map(pair));
                warnings.extend(missing);
            }
            Err(e) => warnings.push(crate::io::error_chain(&e)),
        }
    }
    let mut names: Vec<&str> = pairs.iter().map(|p| p.maneuver.as_str()).collect();
    names.dedup();
    for n in &names {
        let of: Vec<&Pair> = pairs.iter().filter(|p| p.maneuver == *n).collect();
        warnings.extend(flag_warning(&of));
        warnings.extend(nonlinear_warning(&of));
    }
    if pairs.is_empty() {
        let shapes: Vec<String> = maneuvers.iter().map(|m| format!("{} ({})", m.name, m.shape.name())).collect();
        if sweeps.is_empty() {
            return Err(FreqError::NoSweeps {
                record: record.source.clone(),
                maneuvers: if shapes.is_empty() { "none".to_string() } else { shapes.join(", ") },
            });
        }
        return Err(FreqError::NoneAnalysed { record: record.source.clone(), why: warnings.join("; ") });
    }
    Ok(Analysis { record: record.source.clone(), coefficients: base.origin().to_string(), pairs, warnings })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn beyond_linear_flags_coherent_departures_only() {
        let linear_db = [10.0, 10.0, 10.0, 10.0, 10.0, 10.0];
        let linear_deg = [-90.0, -90.0, -90.0, 175.0, -90.0, -90.0];
        // 1: 2 dB low; 2: 12° late; 3: the same phase a branch away (-185°);
        // 4: 2 dB low but incoherent; 5: no flown value.
        let flown_db = [10.5, 8.0, 10.0, 10.0, 8.0, f64::NAN];
        let flown_deg = [-95.0, -90.0, -102.0, -185.0, -90.0, f64::NAN];
        let coherence = [0.9, 0.9, 0.9, 0.9, 0.3, 0.9];
        let flags = beyond_linear(&flown_db, &flown_deg, &coherence, &linear_db, &linear_deg);
        assert_eq!(flags, vec![false, true, true, false, false, false]);
        // A flown response shorter than the grid flags nothing past its end.
        assert_eq!(beyond_linear(&flown_db[..2], &flown_deg[..2], &coherence, &linear_db, &linear_deg).len(), 6);
    }
}
