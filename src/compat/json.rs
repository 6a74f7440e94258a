//! The data compatibility check as `compat --json` prints it, and as a fit's
//! output carries it (`compat`).

use schemars::JsonSchema;
use serde::Serialize;

use super::{Compat, CompatApplied, Estimate, LeverSource, Status};
use crate::json::{Named, Num};
use crate::record::channels::M_PER_FT;

/// A channel's errors, in its record units.
#[derive(Debug, Serialize, JsonSchema)]
pub struct ChannelErrorJson {
    /// The topic the channel was read from.
    pub topic: String,
    pub bias: Num,
    pub bias_std_error: Num,
    pub bias_status: Status,
    pub scale: Num,
    pub scale_std_error: Num,
    pub scale_status: Status,
    pub delay_s: Num,
    pub delay_std_error: Num,
    pub delay_status: Status,
    /// Whether the record shows any of its errors.
    pub identifiable: bool,
    /// Which of its errors are significant (what the check would correct).
    pub corrections: CorrectionsJson,
}

/// Which of a channel's errors are significant.
#[derive(Debug, Serialize, JsonSchema)]
pub struct CorrectionsJson {
    pub bias: bool,
    pub scale: bool,
    pub delay: bool,
}

/// The three axes of a position, m.
#[derive(Debug, Serialize, JsonSchema)]
pub struct Xyz {
    pub x: Num,
    pub y: Num,
    pub z: Num,
}

/// The accelerometer's position from the c.g., body axes, m.
#[derive(Debug, Serialize, JsonSchema)]
pub struct LeverJson {
    pub x: Num,
    pub y: Num,
    pub z: Num,
    pub std_error: Xyz,
    /// Each axis's status, x, y, z.
    pub status: [Status; 3],
    /// `metadata` (the record's) or `assumed at the c.g.`.
    pub source: &'static str,
}

/// The check of a record's kinematic consistency (`compat --json`).
#[derive(Debug, Serialize, JsonSchema)]
pub struct CompatJson {
    pub record: String,
    /// The segments (maneuvers and trims) the kinematics were integrated over.
    pub segments: usize,
    pub iterations: u64,
    pub converged: bool,
    /// Each channel's errors, by its name.
    pub channels: Named<ChannelErrorJson>,
    pub accelerometer_position_m: Option<LeverJson>,
    /// Channels whose sign disagrees with the kinematics.
    pub sign_errors: Vec<String>,
    /// The significant errors, as corrections (`q_rad_s scale 1.0400`).
    pub corrections: Vec<String>,
    /// Each integrated output's residual RMS over its noise.
    pub fit_to_noise: Named<Num>,
    /// Whether the airspeed was compared with the integrated velocities.
    pub airspeed_compared: bool,
    pub warnings: Vec<String>,
}

/// The check a fit ran, and what it corrected.
#[derive(Debug, Serialize, JsonSchema)]
pub struct CompatAppliedJson {
    /// The corrections applied to the record before the fit.
    pub applied: Vec<String>,
    pub check: CompatJson,
}

impl Compat {
    /// The check's view (`compat --json`).
    pub fn json(&self) -> CompatJson {
        let channels = self
            .channels
            .iter()
            .map(|c| {
                let k = c.channel.record_per_model();
                let view = ChannelErrorJson {
                    topic: c.topic.clone(),
                    bias: Num(c.bias.value * k),
                    bias_std_error: Num(c.bias.std_error * k),
                    bias_status: c.bias.status,
                    scale: Num(c.scale.value),
                    scale_std_error: Num(c.scale.std_error),
                    scale_status: c.scale.status,
                    delay_s: Num(c.delay.value),
                    delay_std_error: Num(c.delay.std_error),
                    delay_status: c.delay.status,
                    identifiable: c.identifiable(),
                    corrections: CorrectionsJson {
                        bias: c.bias.significant,
                        scale: c.scale.significant,
                        delay: c.delay.significant,
                    },
                };
                (c.channel.name().to_string(), view)
            })
            .collect();
        let lever = self.lever.map(|l| {
            let m = |e: Estimate| Num(e.value * M_PER_FT);
            let se = |e: Estimate| Num(e.std_error * M_PER_FT);
            LeverJson {
                x: m(l.estimate[0]),
                y: m(l.estimate[1]),
                z: m(l.estimate[2]),
                std_error: Xyz { x: se(l.estimate[0]), y: se(l.estimate[1]), z: se(l.estimate[2]) },
                status: [l.estimate[0].status, l.estimate[1].status, l.estimate[2].status],
                source: match l.source {
                    LeverSource::Metadata => "metadata",
                    LeverSource::AssumedAtCg => "assumed at the c.g.",
                },
            }
        });
        CompatJson {
            record: self.record.clone(),
            segments: self.segments,
            iterations: self.iterations,
            converged: self.outcome.is_some_and(|o| o.converged()),
            channels,
            accelerometer_position_m: lever,
            sign_errors: self.sign_errors.iter().map(|e| e.to_string()).collect(),
            corrections: self.corrections(true).iter().map(|c| c.describe()).collect(),
            fit_to_noise: self.fit_to_noise.iter().map(|(c, k)| (c.name().to_string(), Num(*k))).collect(),
            airspeed_compared: self.airspeed_compared,
            warnings: self.warnings.clone(),
        }
    }
}

impl CompatApplied {
    /// The view a fit's output carries.
    pub fn json(&self) -> CompatAppliedJson {
        CompatAppliedJson { applied: self.applied.iter().map(|c| c.describe()).collect(), check: self.check.json() }
    }
}
