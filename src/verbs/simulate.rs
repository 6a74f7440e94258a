//! The `sim` verb: the model trimmed at a condition and flown through control
//! steps from there, the time history as a flight record (and written as one).

use std::path::PathBuf;

use crate::coeffs::Coefficients;
use crate::coeffs::loading::{cg_station_in, with_loading};
use crate::dynamics::integrate::Method;
use crate::dynamics::sim::{SimOptions, Step, StepInputs, Trajectory, simulate};
use crate::dynamics::trim::{TrimRequest, trim};
use crate::io::write_atomic;
use crate::model::Uh1h;
use crate::record::channels::FT_S_PER_KT;
use crate::record::export::{streams_of_record, to_mcap};
use crate::record::{FlightRecord, ManeuverMarker};
use crate::review::recording::Sinks;
use crate::state::Axis;
use crate::tm73254::Uh1hSystem;

use super::VerbError;

/// The coefficient set and the aircraft's loading.
#[derive(Debug, Clone, Default)]
pub struct ModelChoice {
    /// The set (TOML; default the report's baseline).
    pub coeffs: Option<PathBuf>,
    pub weight_lb: Option<f64>,
    pub cg_station_in: Option<f64>,
    /// Rescales the density-proportional constants.
    pub density_altitude_ft: f64,
}

impl ModelChoice {
    /// The coefficient set with the loading applied.
    pub fn coefficients(&self) -> Result<Coefficients, VerbError> {
        let base = match &self.coeffs {
            Some(path) => Coefficients::load(path)?,
            None => Coefficients::baseline()?,
        };
        Ok(with_loading(&base, self.weight_lb, self.cg_station_in)?)
    }

    /// The model of set `c` at the condition of `request` (a scheduled set
    /// takes its values at the request's airspeed).
    pub fn model(&self, c: &Coefficients, request: &TrimRequest) -> Result<Uh1h, VerbError> {
        if !self.density_altitude_ft.is_finite() || self.density_altitude_ft.abs() > 20_000.0 {
            return Err(VerbError::Request(format!(
                "density altitude {} ft is outside -20000..20000 ft",
                self.density_altitude_ft
            )));
        }
        Ok(Uh1h::at_condition(c, request.airspeed_ft_s / FT_S_PER_KT, self.density_altitude_ft)?)
    }
}

/// A flight condition to trim at.
#[derive(Debug, Clone)]
pub struct ConditionChoice {
    /// `hover`, or level flight at an airspeed such as `60kt` (or `60`).
    pub condition: String,
    pub climb_fpm: f64,
    /// Sideslip (+ wind from the right); forward flight only.
    pub sideslip_deg: f64,
    /// Hub height above the ground (in ground effect); `None` out of it.
    pub hub_height_ft: Option<f64>,
}

impl Default for ConditionChoice {
    fn default() -> Self {
        Self { condition: "hover".into(), climb_fpm: 0.0, sideslip_deg: 0.0, hub_height_ft: None }
    }
}

/// Parse `hover`, `60kt`, `60 kt`, `60` into an airspeed in ft/s.
pub fn parse_condition(s: &str) -> Result<f64, VerbError> {
    crate::record::maneuver::nominal_airspeed_ft_s(s).ok_or_else(|| {
        VerbError::Request(format!("condition `{s}` is not `hover` or an airspeed like `60kt` (0 to 150 kt)"))
    })
}

impl ConditionChoice {
    /// The trim request.
    pub fn request(&self) -> Result<TrimRequest, VerbError> {
        Ok(TrimRequest {
            airspeed_ft_s: parse_condition(&self.condition)?,
            climb_rate_ft_s: self.climb_fpm / 60.0,
            sideslip_rad: self.sideslip_deg.to_radians(),
            hub_height_ft: self.hub_height_ft,
            ..TrimRequest::hover()
        })
    }
}

/// Parse `long:1in@1s` into a step.
pub fn parse_step(s: &str) -> Result<Step, VerbError> {
    let bad = || VerbError::Request(format!("step `{s}` is not `<control>:<amount>in@<time>s` (e.g. `long:1in@1s`)"));
    let (control, rest) = s.split_once(':').ok_or_else(bad)?;
    let (amount, time) = rest.split_once('@').ok_or_else(bad)?;
    let axis = Axis::parse(control).ok_or_else(|| {
        VerbError::Request(format!("step `{s}`: unknown control `{control}` (collective, long, lat, pedal)"))
    })?;
    let amount = amount.trim().strip_suffix("in").unwrap_or(amount.trim());
    let time = time.trim().strip_suffix('s').unwrap_or(time.trim());
    let amount_in: f64 = amount.trim().parse().map_err(|_| bad())?;
    let t_s: f64 = time.trim().parse().map_err(|_| bad())?;
    if !amount_in.is_finite() || !t_s.is_finite() || t_s < 0.0 {
        return Err(VerbError::Request(format!(
            "step `{s}`: amount and time must be finite and the time non-negative"
        )));
    }
    Ok(Step { axis, amount_in, t_s })
}

/// A simulation as `uh1h-fit sim` asks for it.
#[derive(Debug, Clone)]
pub struct SimRequest {
    pub condition: ConditionChoice,
    pub model: ModelChoice,
    /// At most one step per control.
    pub steps: Vec<Step>,
    pub duration_s: f64,
    /// The integration step and the sample interval of the output.
    pub dt_s: f64,
    pub method: Method,
    /// The record's file (.csv or .mcap), if it is to be written.
    pub out: Option<PathBuf>,
    /// The Rerun recording's destinations.
    pub sinks: Sinks,
}

impl Default for SimRequest {
    fn default() -> Self {
        Self {
            condition: ConditionChoice::default(),
            model: ModelChoice::default(),
            steps: Vec::new(),
            duration_s: 12.0,
            dt_s: 0.01,
            method: Method::Rk4,
            out: None,
            sinks: Sinks::default(),
        }
    }
}

/// The flown simulation.
#[derive(Debug)]
pub struct SimRun {
    /// The time history in the flight-record layout, a marker per step.
    pub record: FlightRecord,
    pub trajectory: Trajectory,
    /// The trim, in words.
    pub trim: String,
    pub written: Option<PathBuf>,
    pub recording: Option<PathBuf>,
}

/// Trim, fly and (where asked) write the simulation `req` asks for.
pub fn run(req: &SimRequest) -> Result<SimRun, VerbError> {
    if req.steps.len() > 4 {
        return Err(VerbError::Request("at most four steps (one per control) can be flown at once".into()));
    }
    if !(req.dt_s > 0.0 && req.dt_s <= 0.1) {
        return Err(VerbError::Request(format!("--dt {} s must be in (0, 0.1]", req.dt_s)));
    }
    if !(req.duration_s > 0.0 && req.duration_s <= 3600.0) {
        return Err(VerbError::Request(format!("--duration {} s must be in (0, 3600]", req.duration_s)));
    }
    let coeffs = req.model.coefficients()?;
    let request = req.condition.request()?;
    let model = req.model.model(&coeffs, &request)?;
    let trimmed = trim(&model, &request)?;
    let mut inputs = StepInputs::hold(trimmed.controls);
    for s in &req.steps {
        inputs = inputs.with_step(*s);
    }
    let n = (req.duration_s / req.dt_s).round() as usize;
    let opts = SimOptions { dt_s: req.dt_s, method: req.method };
    let sys = Uh1hSystem::new(model.clone(), trimmed.environment);
    let traj = simulate(&sys, &trimmed.state.to_array(), trimmed.evaluation.main_rotor.lambda, &inputs, 0.0, n, &opts)?;

    let mut record = traj.to_record(&sys, req.dt_s, "uh1h-fit sim");
    record.metadata.aircraft_type = Some("UH-1H".into());
    record.metadata.gross_weight_lb = Some(coeffs.scalar("mass.weight")?);
    record.metadata.cg_station_in = Some(cg_station_in(&coeffs)?);
    record.metadata.density_altitude_ft = Some(req.model.density_altitude_ft);
    let condition = if request.airspeed_ft_s == 0.0 {
        crate::record::maneuver::Condition::Hover
    } else {
        crate::record::maneuver::Condition::of_label(&req.condition.condition)
    };
    for (k, s) in req.steps.iter().enumerate() {
        record.markers.push(ManeuverMarker {
            name: format!("step{}-{}", k + 1, s.axis.name()),
            condition,
            axis: s.axis,
            start_s: s.t_s,
            end_s: req.duration_s,
            airspeed_kt: None,
        });
    }
    if let Some(out) = &req.out {
        let extra = vec![
            ("generator".to_string(), format!("uh1h-fit {} sim", env!("CARGO_PKG_VERSION"))),
            ("coefficients".to_string(), coeffs.origin().to_string()),
            ("trim".to_string(), request.describe()),
        ];
        let ext = out.extension().and_then(|e| e.to_str()).unwrap_or("").to_ascii_lowercase();
        match ext.as_str() {
            "csv" => write_atomic(out, record.to_csv(&extra).as_bytes())?,
            "mcap" => {
                let mut metadata = record.metadata.to_pairs();
                metadata.extend(extra);
                let bytes = to_mcap(&streams_of_record(&record), &metadata, &record.markers)?;
                write_atomic(out, &bytes)?;
            }
            other => {
                return Err(VerbError::Request(format!(
                    "cannot write {}: unknown extension `.{other}` (use .csv or .mcap)",
                    out.display()
                )));
            }
        }
    }
    let mut recording = None;
    if req.sinks != Sinks::default() {
        use crate::review::recording::{Recording, log_record, log_trajectory, record_layout};
        let maneuvers = crate::record::maneuver::detect(&record);
        let label = req.out.as_ref().map_or("simulation".to_string(), |p| p.display().to_string());
        let rec = Recording::start(&format!("sim {label}"), &req.sinks, record_layout(&record, &maneuvers, true))?;
        log_record(rec.stream(), &record, &maneuvers)?;
        log_trajectory(rec.stream(), &traj)?;
        recording = rec.finish()?;
    }
    Ok(SimRun { record, trajectory: traj, trim: request.describe(), written: req.out.clone(), recording })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn steps_parse() {
        let s = parse_step("long:1in@1s").unwrap();
        assert_eq!((s.axis, s.amount_in, s.t_s), (Axis::Longitudinal, 1.0, 1.0));
        let s = parse_step("pedal:-0.5in@2.5s").unwrap();
        assert_eq!((s.axis, s.amount_in, s.t_s), (Axis::Pedal, -0.5, 2.5));
        assert!(parse_step("long1in@1s").is_err());
        assert!(parse_step("yaw:1in@1s").is_err());
        assert!(parse_step("long:xin@1s").is_err());
        assert!(parse_step("long:1in@-1s").is_err());
        assert!(parse_step("long:nanin@1s").is_err());
    }

    #[test]
    fn conditions_parse() {
        assert_eq!(parse_condition("hover").unwrap(), 0.0);
        assert!((parse_condition("60kt").unwrap() - 101.2685).abs() < 1e-3);
        assert!((parse_condition(" 60 kt").unwrap() - 101.2685).abs() < 1e-3);
        assert!(parse_condition("fast").is_err());
        assert!(parse_condition("900kt").is_err());
        assert!(parse_condition("nankt").is_err());
    }
}
