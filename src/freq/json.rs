//! The frequency responses of a record's sweeps as `freq --json` prints them.

use schemars::JsonSchema;
use serde::Serialize;

use super::analysis::Analysis;
use super::metrics::{Bandwidth, Envelope};
use crate::json::{Num, nums};
use crate::record::channels::Channel;
use crate::record::condition::Condition;

/// A secondary control's part in a response.
#[derive(Debug, Serialize, JsonSchema)]
pub struct SecondaryJson {
    pub control: &'static str,
    pub mean_partial_coherence: Num,
    /// Whether the response was conditioned on it.
    pub conditioned: bool,
    /// Its coherence with the primary control, per frequency.
    pub input_coherence: Vec<Num>,
}

/// The bandwidths and phase delay of a response (ADS-33).
#[derive(Debug, Serialize, JsonSchema)]
pub struct BandwidthJson {
    pub w_180_rad_s: Option<Num>,
    pub w_bw_phase_rad_s: Option<Num>,
    pub w_bw_gain_rad_s: Option<Num>,
    pub w_bw_rad_s: Option<Num>,
    pub tau_p_s: Option<Num>,
}

impl From<&Bandwidth> for BandwidthJson {
    fn from(b: &Bandwidth) -> Self {
        BandwidthJson {
            w_180_rad_s: b.w_180_rad_s.map(Num),
            w_bw_phase_rad_s: b.w_bw_phase_rad_s.map(Num),
            w_bw_gain_rad_s: b.w_bw_gain_rad_s.map(Num),
            w_bw_rad_s: b.w_bw_rad_s.map(Num),
            tau_p_s: b.tau_p_s.map(Num),
        }
    }
}

/// The flight's and the model's bandwidths (null where a response has none).
#[derive(Debug, Serialize, JsonSchema)]
pub struct BandwidthsJson {
    pub flight: Option<BandwidthJson>,
    pub model: Option<BandwidthJson>,
}

/// How much of the coherent band the mismatch stays inside the MUAD envelope.
#[derive(Debug, Serialize, JsonSchema)]
pub struct EnvelopeJson {
    pub inside_fraction: Num,
    pub worst_gain_db: Num,
    pub worst_phase_deg: Num,
}

impl From<&Envelope> for EnvelopeJson {
    fn from(e: &Envelope) -> Self {
        EnvelopeJson {
            inside_fraction: Num(e.inside_fraction),
            worst_gain_db: Num(e.worst_gain_db),
            worst_phase_deg: Num(e.worst_phase_deg),
        }
    }
}

/// One input-output response of one sweep, per frequency of `freq_hz`.
#[derive(Debug, Serialize, JsonSchema)]
pub struct ResponseJson {
    pub maneuver: String,
    pub condition: Condition,
    pub input: &'static str,
    pub output: &'static str,
    pub on_axis: bool,
    /// The controls the response is conditioned on.
    pub conditioned_on: Vec<&'static str>,
    pub secondary_inputs: Vec<SecondaryJson>,
    pub freq_hz: Vec<Num>,
    pub mag_db: Vec<Num>,
    pub phase_deg: Vec<Num>,
    /// The coherence the response is judged by (the partial coherence).
    pub coherence: Vec<Num>,
    pub random_error: Vec<Num>,
    pub partial_coherence: Vec<Num>,
    pub multiple_coherence: Vec<Num>,
    pub input_correlation: Vec<Num>,
    /// Frequencies whose estimate is not to be trusted.
    pub flagged: Vec<bool>,
    pub single_input_mag_db: Vec<Num>,
    pub single_input_phase_deg: Vec<Num>,
    pub single_input_coherence: Vec<Num>,
    /// Frequencies beyond the model's linear range at the sweep's amplitude.
    pub nonlinear: Vec<bool>,
    /// The linearised model's response, and the model's flown through the sweep.
    pub model_mag_db: Vec<Num>,
    pub model_phase_deg: Vec<Num>,
    pub flown_mag_db: Vec<Num>,
    pub flown_phase_deg: Vec<Num>,
    pub flown_coherence: Vec<Num>,
    /// The mismatch cost J against the linearised and the flown model.
    pub cost_j: Option<Num>,
    pub cost_j_flown: Option<Num>,
    /// The band J is taken over, Hz.
    pub band_hz: Option<[Num; 2]>,
    pub envelope: Option<EnvelopeJson>,
    pub bandwidth: Option<BandwidthsJson>,
}

/// A record's frequency responses (`freq --json`).
#[derive(Debug, Serialize, JsonSchema)]
pub struct AnalysisJson {
    pub record: String,
    /// The coefficient set the model's responses are of.
    pub coefficients: String,
    pub magnitude_unit: &'static str,
    pub responses: Vec<ResponseJson>,
    pub warnings: Vec<String>,
}

impl Analysis {
    /// The analysis's view.
    pub fn json(&self) -> AnalysisJson {
        let responses = self
            .pairs
            .iter()
            .map(|p| ResponseJson {
                maneuver: p.maneuver.clone(),
                condition: p.condition,
                input: p.input.name(),
                output: p.output.name(),
                on_axis: p.on_axis,
                conditioned_on: p.conditioned_on.iter().map(|c| c.name()).collect(),
                secondary_inputs: p
                    .secondaries
                    .iter()
                    .map(|s| SecondaryJson {
                        control: Channel::of_axis(crate::state::Axis::ALL[s.input]).name(),
                        mean_partial_coherence: Num(s.mean_partial_coherence),
                        conditioned: s.conditioned,
                        input_coherence: nums(&s.input_coherence),
                    })
                    .collect(),
                freq_hz: nums(&p.f_hz),
                mag_db: nums(&p.mag_db),
                phase_deg: nums(&p.phase_deg),
                coherence: nums(&p.partial_coherence),
                random_error: nums(&p.random_error),
                partial_coherence: nums(&p.partial_coherence),
                multiple_coherence: nums(&p.multiple_coherence),
                input_correlation: nums(&p.input_correlation),
                flagged: p.flagged.clone(),
                single_input_mag_db: nums(&p.single_input_mag_db),
                single_input_phase_deg: nums(&p.single_input_phase_deg),
                single_input_coherence: nums(&p.single_input_coherence),
                nonlinear: p.nonlinear.clone(),
                model_mag_db: nums(&p.model_mag_db),
                model_phase_deg: nums(&p.model_phase_deg),
                flown_mag_db: nums(&p.flown_mag_db),
                flown_phase_deg: nums(&p.flown_phase_deg),
                flown_coherence: nums(&p.flown_coherence),
                cost_j: p.cost_j.map(|c| Num(c.j)),
                cost_j_flown: p.cost_j_flown.map(|c| Num(c.j)),
                band_hz: p.cost_j.map(|c| [Num(c.f_lo_hz), Num(c.f_hi_hz)]),
                envelope: p.envelope.as_ref().map(EnvelopeJson::from),
                bandwidth: p.bandwidth.as_ref().map(|(f, m)| BandwidthsJson {
                    flight: f.as_ref().map(BandwidthJson::from),
                    model: m.as_ref().map(BandwidthJson::from),
                }),
            })
            .collect();
        AnalysisJson {
            record: self.record.clone(),
            coefficients: self.coefficients.clone(),
            magnitude_unit: "dB of the output's display unit (deg/s, deg, m/s^2) per inch",
            responses,
            warnings: self.warnings.clone(),
        }
    }
}
