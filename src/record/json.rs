//! A record as `inspect --json` prints it, and its maneuvers as the Python
//! package's `Record.maneuvers` gives them.

use schemars::JsonSchema;
use serde::Serialize;

use super::channels::FT_S_PER_KT;
use super::condition::Condition;
use super::maneuver::Maneuver;
use super::{FlightRecord, Metadata};
use crate::json::{Named, Num};

/// A maneuver found in a record (times s on the record's clock, amplitude in,
/// airspeed kt).
#[derive(Debug, Serialize, JsonSchema)]
pub struct ManeuverJson {
    pub name: String,
    pub axis: &'static str,
    pub shape: &'static str,
    pub condition: Condition,
    pub start_s: Num,
    pub end_s: Num,
    pub amplitude_in: Num,
    /// How long the input is held (a step's), s.
    pub hold_s: Num,
    pub airspeed_kt: Num,
    /// The trim segment before it.
    pub trim_start_s: Num,
    pub trim_end_s: Num,
    /// The data run it lies in.
    pub run: usize,
    /// Whether a `/maneuver` marker named it.
    pub marked: bool,
}

impl Maneuver {
    /// The maneuver's view.
    pub fn json(&self) -> ManeuverJson {
        ManeuverJson {
            name: self.name.clone(),
            axis: self.axis.name(),
            shape: self.shape.name(),
            condition: self.condition,
            start_s: Num(self.start_s),
            end_s: Num(self.end_s),
            amplitude_in: Num(self.amplitude_in),
            hold_s: Num(self.hold_s),
            airspeed_kt: Num(self.airspeed_ft_s / FT_S_PER_KT),
            trim_start_s: Num(self.trim_start_s),
            trim_end_s: Num(self.trim_end_s),
            run: self.run,
            marked: self.marked,
        }
    }
}

/// How one channel was read, in its record unit.
#[derive(Debug, Serialize, JsonSchema)]
pub struct ChannelReadJson {
    /// The topic or column it came from.
    pub source: String,
    pub samples: usize,
    pub rate_hz: Num,
    /// Its gaps, (start, end) s.
    pub gaps: Vec<(f64, f64)>,
    pub dropouts: usize,
    pub unit: &'static str,
    /// Its noise, 1 σ, as the record shows it, and that estimate's standard error.
    pub noise_sigma: Num,
    pub noise_sigma_std_error: Num,
}

/// A data run (the recorder on), s.
#[derive(Debug, Serialize, JsonSchema)]
pub struct RunJson {
    pub start_s: f64,
    pub end_s: f64,
}

/// The record's metadata (what it does not say is null).
#[derive(Debug, Serialize, JsonSchema)]
pub struct MetadataJson {
    pub aircraft_type: Option<String>,
    pub gross_weight_lb: Option<Num>,
    pub cg_station_in: Option<Num>,
    pub cg_waterline_in: Option<Num>,
    pub density_altitude_ft: Option<Num>,
    pub test_date: Option<String>,
    pub tail_number: Option<String>,
    /// The accelerometers' station, butt line and waterline, in.
    pub accelerometer_in: Option<[Num; 3]>,
    /// Any other key, verbatim.
    pub extra: Named<String>,
}

impl From<&Metadata> for MetadataJson {
    fn from(m: &Metadata) -> Self {
        MetadataJson {
            aircraft_type: m.aircraft_type.clone(),
            gross_weight_lb: m.gross_weight_lb.map(Num),
            cg_station_in: m.cg_station_in.map(Num),
            cg_waterline_in: m.cg_waterline_in.map(Num),
            density_altitude_ft: m.density_altitude_ft.map(Num),
            test_date: m.test_date.clone(),
            tail_number: m.tail_number.clone(),
            accelerometer_in: m.accelerometer_in.map(|a| a.map(Num)),
            extra: m.extra.clone(),
        }
    }
}

/// What a record holds (`inspect --json`).
#[derive(Debug, Serialize, JsonSchema)]
pub struct InspectJson {
    pub file: String,
    /// `mcap`, `csv` or `ros2`.
    pub format: String,
    pub sha256: Option<String>,
    pub time_base_hz: Num,
    pub resample_method: String,
    pub duration_s: Num,
    /// Times count from this stamp of the recorder's clock (ns; 0 unless the
    /// record is stamped from the epoch), which starts at `start_utc`.
    pub clock_origin_ns: i64,
    pub start_utc: Option<String>,
    pub runs: Vec<RunJson>,
    /// Each channel, by its name.
    pub channels: Named<ChannelReadJson>,
    pub metadata: MetadataJson,
    pub warnings: Vec<String>,
    pub maneuvers: Vec<ManeuverJson>,
}

impl FlightRecord {
    /// What `inspect --json` prints of the record read from `file`, with the
    /// maneuvers found in it and the warnings of its reading and detection.
    pub fn inspect_json(&self, file: &str, maneuvers: &[Maneuver], warnings: Vec<String>) -> InspectJson {
        let channels = self
            .provenance
            .channels
            .iter()
            .map(|(ch, p)| {
                let k = ch.record_per_model();
                let view = ChannelReadJson {
                    source: p.source.clone(),
                    samples: p.samples,
                    rate_hz: Num(p.rate_hz),
                    gaps: p.gaps.clone(),
                    dropouts: p.dropouts,
                    unit: ch.unit(),
                    noise_sigma: Num(p.noise_sigma * k),
                    noise_sigma_std_error: Num(p.noise_sigma_std_error * k),
                };
                (ch.name().to_string(), view)
            })
            .collect();
        InspectJson {
            file: file.to_string(),
            format: self.provenance.format.clone(),
            sha256: self.provenance.file_sha256.clone(),
            time_base_hz: Num(1.0 / self.dt_s),
            resample_method: self.provenance.resample_method.clone(),
            duration_s: Num(self.duration_s()),
            clock_origin_ns: self.clock_origin_ns,
            start_utc: self.start_utc(),
            runs: self
                .runs
                .iter()
                .map(|run| RunJson { start_s: self.t_s[run.start], end_s: self.t_s[run.end - 1] })
                .collect(),
            channels,
            metadata: (&self.metadata).into(),
            warnings,
            maneuvers: maneuvers.iter().map(Maneuver::json).collect(),
        }
    }
}
