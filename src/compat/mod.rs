//! Data compatibility checking (`uh1h-fit compat`): the instruments' errors
//! estimated from the record alone, before and without the aerodynamic model
//! (Tischler & Remple ch. 6; Jategaonkar ch. 10; SIDPAC's `compat`).
//!
//! The kinematic equations tie the measured rates, attitudes, specific forces
//! and air data together ([`kinematics`]): flown from each segment's initial
//! state with the rates and specific forces as measured, they must reproduce
//! the measured attitudes, airspeed, climb rate and height.  What they do not
//! reproduce is laid on each channel's error model, measured = scale · true(t −
//! delay) + bias ([`problem`]), estimated by output error with the fit's own
//! bounded Levenberg-Marquardt solver, each output weighted by its noise as the
//! record shows it:
//!
//! - the rates' biases and scale factors (the attitudes are the reference of
//!   scale, and their own biases are the segments' initial attitudes);
//! - the specific forces' biases and scale factors, the airspeed's scale
//!   factor (its position error), the climb rate's bias, and the accelerometer's
//!   position relative to the c.g. (from the record's metadata, where the
//!   instrumentation sheet gives it: `accel_station_in`, `accel_butt_line_in`,
//!   `accel_waterline_in`);
//! - each topic's delay relative to the rates' (a filter, pneumatic lag, a
//!   data system's buffering), to a few milliseconds.
//!
//! Before the fit, a parameter the record cannot pin (its Cramér-Rao bound at
//! the start beyond a size that matters for its kind, [`identifiable_below`])
//! is held at its nominal value and reported as not identifiable; after it, the
//! bounds are the larger of the Cramér-Rao bound and the colored-residual
//! (Newey-West) one, its Bartlett window over each whole segment: the residuals
//! of integrated kinematics are a random walk of the rates' noise, correlated
//! from one end of a segment to the other (with a window of 2 s, as the fit's,
//! the rates' scale factors of the sample's flight test scattered 1.4 times
//! their bounds over noise seeds; over the segment, 1.1 times).
//! A correction is significant where it lies more than [`SIGNIFICANT_Z`] of its
//! standard errors from nominal and beyond what would matter
//! ([`negligible_below`]).
//!
//! Before all of it, each rate's sign is checked against the attitudes it
//! drives, and each specific force's against gravity and the airspeed: a
//! channel whose sign disagrees is an error that names it and the sign that
//! fits ([`SignError`]).

pub mod json;
pub mod kinematics;
pub mod problem;

use nalgebra::{DMatrix, DVector};

use self::kinematics::Kin;
use self::problem::{CompatFailure, CompatParam, CompatProblem, FORCES, RATES, Segment};
use crate::lsq::colored::bartlett_smoothed;
use crate::lsq::jacobian::{Difference, spd_inverse};
use crate::lsq::noise::NoiseModel;
use crate::lsq::solve::solve_with;
use crate::lsq::solver::{BoundedLm, LeastSquaresProblem, Outcome};
use crate::record::FlightRecord;
use crate::record::channels::{Channel, M_PER_FT};
use crate::record::noise::record_noise_sigma;

/// A correction is significant beyond this many standard errors from nominal.
pub const SIGNIFICANT_Z: f64 = 4.0;
/// Iterations of the check's solver.
pub const MAX_ITERATIONS: u64 = 30;
/// The solver's damping at the start (see `check`).
pub const INITIAL_DAMPING: f64 = 1e-5;
/// Gravity, ft/s² (the model's).
pub const G_FT_S2: f64 = 32.174;
/// A delay beyond this is not an instrument's lag: the check refuses it, s.
pub const PLAUSIBLE_DELAY_S: f64 = 1.0;
/// The airspeed's residual, over its noise, above which the air is taken to
/// move: calm records gave 0.9-1.0, light turbulence 1.5, moderate 2.4-3.4
/// (the other outputs about 1 in all of them).
pub const AIR_MOVES_ABOVE: f64 = 1.3;

/// The standard error below which a parameter of `kind` counts as identified:
/// a scale to 1 %, a delay to 50 ms, a rate's bias to 0.1 deg/s, a specific
/// force's to 0.1 m/s², the climb rate's to 0.2 m/s, the accelerometer's
/// position to 10 cm.
pub fn identifiable_below(kind: CompatParam) -> f64 {
    match kind {
        CompatParam::Scale(_) => 0.01,
        CompatParam::Delay { .. } => 0.05,
        CompatParam::Bias(c) if RATES.contains(&c) => 0.1f64.to_radians(),
        CompatParam::Bias(Channel::Phi | Channel::Theta) => 0.2f64.to_radians(),
        CompatParam::Bias(Channel::ClimbRate) => 0.2 / M_PER_FT,
        CompatParam::Bias(_) => 0.1 / M_PER_FT,
        CompatParam::Lever { .. } => 0.1 / M_PER_FT,
        CompatParam::Initial { .. } => f64::INFINITY,
    }
}

/// The size below which a correction would not matter: a scale within 0.3 %
/// of 1, a delay within 3 ms (a third of a 100 Hz sample), a bias within half
/// the identification limit.
pub fn negligible_below(kind: CompatParam) -> f64 {
    match kind {
        CompatParam::Scale(_) => 0.003,
        CompatParam::Delay { .. } => 0.003,
        k => 0.5 * identifiable_below(k),
    }
}

/// How a channel's error parameter came out.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, schemars::JsonSchema)]
#[serde(rename_all = "snake_case")]
pub enum Status {
    /// Estimated, with its bound.
    Estimated,
    /// The record cannot pin it: held at its nominal value.
    NotIdentifiable,
    /// The reference the others are measured against (the rates' delay, the
    /// attitudes' scale).
    Reference,
    /// Not part of the error model (an attitude's bias is each segment's
    /// initial attitude; a delay of a channel the record does not have).
    NotModelled,
    /// Not estimated: the check stopped at a channel whose sign disagrees.
    NotEstimated,
}

impl Status {
    pub fn name(self) -> &'static str {
        match self {
            Status::Estimated => "estimated",
            Status::NotIdentifiable => "not_identifiable",
            Status::Reference => "reference",
            Status::NotModelled => "not_modelled",
            Status::NotEstimated => "not_estimated",
        }
    }
}

/// One error parameter's estimate (model units; a delay in s).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Estimate {
    pub value: f64,
    pub std_error: f64,
    pub status: Status,
    /// Significant (see the module): a correction worth applying.
    pub significant: bool,
}

impl Estimate {
    fn fixed(value: f64, status: Status) -> Self {
        Self { value, std_error: f64::NAN, status, significant: false }
    }

    /// As a table cell: `value ± std_error` (times `k`, to `digits` places)
    /// followed by `mark` where significant, else the status in words.
    pub fn cell(&self, k: f64, digits: usize, mark: &str) -> String {
        match self.status {
            Status::Estimated => format!(
                "{:.digits$} ± {:.digits$}{}",
                self.value * k,
                self.std_error * k,
                if self.significant { mark } else { "" }
            ),
            s => s.name().replace('_', " "),
        }
    }
}

/// One channel's error model as the check found it.
#[derive(Debug, Clone, PartialEq)]
pub struct ChannelEstimate {
    pub channel: Channel,
    pub topic: String,
    pub bias: Estimate,
    pub scale: Estimate,
    pub delay: Estimate,
}

impl ChannelEstimate {
    /// Whether any of its parameters was estimated.
    pub fn identifiable(&self) -> bool {
        [self.bias, self.scale, self.delay].iter().any(|e| e.status == Status::Estimated)
    }
}

/// A channel whose sign disagrees with the kinematics.
#[derive(Debug, Clone, PartialEq)]
pub struct SignError {
    pub channel: Channel,
    /// What it was checked against (`theta_rad`, `gravity`).
    pub against: String,
    /// The regression slope of what the kinematics want on the channel (−1:
    /// its sign flipped), and the correlation.
    pub slope: f64,
    pub correlation: f64,
}

impl std::fmt::Display for SignError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let ch = self.channel.name();
        // (a flip reads a slope near −1; one far from it is more than a sign:
        // a scale, a unit or another channel mapped in its place)
        if !self.slope.is_finite() || (self.slope + 1.0).abs() <= 0.5 {
            write!(
                f,
                "{ch}: sign disagrees with {}: the kinematics fit {ch} × −1 (slope {:.2}, correlation {:.2}); flip it \
                 in a channel map (`scale = -1`)",
                self.against, self.slope, self.correlation
            )
        } else {
            write!(
                f,
                "{ch}: sign disagrees with {}: the kinematics fit {ch} × {:.2} (correlation {:.2}), more than a \
                 flipped sign: check the channel's sign, unit and mapping",
                self.against, self.slope, self.correlation
            )
        }
    }
}

/// Where the accelerometer's position came from.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum LeverSource {
    /// The record's metadata (the instrumentation sheet), at the nominal c.g.
    Metadata,
    /// Not given: assumed at the c.g.
    AssumedAtCg,
}

/// The accelerometer's position relative to the c.g., body axes (ft), with
/// its estimate where the record pins it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LeverArm {
    pub source: LeverSource,
    pub start_ft: [f64; 3],
    pub estimate: [Estimate; 3],
}

/// A correction's effect over one segment, for the report's plots: the output
/// it shows in (the channel itself, or the one its input drives: an attitude
/// for a rate, the airspeed or climb rate for a specific force), measured and
/// as the kinematics reconstruct it with and without the correction.
#[derive(Debug, Clone, PartialEq)]
pub struct Trace {
    /// The corrected channel and the correction.
    pub correction: Correction,
    /// The output shown.
    pub shown: Channel,
    pub t_s: Vec<f64>,
    /// The record's samples (model units, as every series here).
    pub measured: Vec<f64>,
    /// The reconstruction with every estimated error (model units), as its
    /// instrument would read it.
    pub corrected: Vec<f64>,
    /// The same with this correction left out (the record as it came).
    pub uncorrected: Vec<f64>,
}

/// What the check found.
#[derive(Debug, Clone, PartialEq)]
pub struct Compat {
    pub record: String,
    pub channels: Vec<ChannelEstimate>,
    pub lever: Option<LeverArm>,
    pub sign_errors: Vec<SignError>,
    pub warnings: Vec<String>,
    pub segments: usize,
    pub iterations: u64,
    pub outcome: Option<Outcome>,
    /// Each significant scale factor's and delay's effect over its best segment.
    pub traces: Vec<Trace>,
    /// Each compared output's residual RMS at the estimate over its noise as
    /// the record shows it (about 1 where the kinematics explain it).
    pub fit_to_noise: Vec<(Channel, f64)>,
    /// Whether the airspeed was compared with the inertial speed (not where
    /// the air moves, nor where the record has none).
    pub airspeed_compared: bool,
}

/// One correction applied to a record.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Correction {
    Bias { channel: Channel, value: f64 },
    Scale { channel: Channel, value: f64 },
    Delay { channel: Channel, delay_s: f64 },
}

impl Correction {
    pub fn channel(&self) -> Channel {
        match *self {
            Correction::Bias { channel, .. }
            | Correction::Scale { channel, .. }
            | Correction::Delay { channel, .. } => channel,
        }
    }

    /// `q_rad_s delay 0.080 s`, `airspeed_m_s scale 1.030`.
    pub fn describe(&self) -> String {
        match *self {
            Correction::Bias { channel, value } => {
                format!("{} bias {:.4} {}", channel.name(), value * channel.record_per_model(), channel.unit())
            }
            Correction::Scale { channel, value } => format!("{} scale {value:.4}", channel.name()),
            Correction::Delay { channel, delay_s } => format!("{} delay {delay_s:.3} s", channel.name()),
        }
    }
}

/// Why the check cannot run.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum CompatError {
    #[error(
        "{record}: the delay of {topic} ({channels}) comes out at {delay_s:+.2} s: beyond ±1 s it is no instrument's lag (a clock offset between topics?)"
    )]
    ImplausibleDelay { record: String, topic: String, channels: String, delay_s: f64 },
    #[error(
        "{record}: {} disagree{} in sign with the kinematics: {}",
        if errors.len() == 1 { "a channel" } else { "channels" },
        if errors.len() == 1 { "s" } else { "" },
        errors.iter().map(|e| e.to_string()).collect::<Vec<_>>().join("; ")
    )]
    Signs { record: String, errors: Vec<SignError> },
    #[error("{record}: the data compatibility check")]
    Solver {
        record: String,
        #[source]
        source: Box<CompatFailure>,
    },
}

/// The accelerometer's position the record's metadata gives, body axes (ft)
/// from the c.g. of the report's baseline at the record's loading (its c.g.
/// station, else the baseline's).
pub fn metadata_lever_ft(record: &FlightRecord) -> Option<[f64; 3]> {
    let [sta, bl, wl] = record.metadata.accelerometer_in?;
    let base = crate::coeffs::Coefficients::baseline().ok()?;
    let at = crate::coeffs::loading::with_loading(&base, None, record.metadata.cg_station_in).ok()?;
    let model = crate::model::Uh1h::from_coeffs(&at).ok()?;
    Some(model.body_position_ft(sta, bl, wl))
}

/// The note that a record's accelerometers are taken at the c.g. (its metadata
/// gives no position), where it has specific forces.
pub fn accelerometer_note(record: &FlightRecord) -> Option<String> {
    (record.metadata.accelerometer_in.is_none() && FORCES.iter().any(|c| record.channels.contains_key(c))).then(|| {
        "the record's metadata gives no accelerometer position (accel_station_in, accel_butt_line_in, \
         accel_waterline_in): the accelerometers are taken to be at the c.g."
            .to_string()
    })
}

/// Centred derivative of `v` over ±`half` samples of `dt_s` (NaN at the ends
/// and where `v` is not finite).
fn derivative(v: &[f64], dt_s: f64, half: usize) -> Vec<f64> {
    (0..v.len())
        .map(|k| {
            if k < half || k + half >= v.len() {
                return f64::NAN;
            }
            (v[k + half] - v[k - half]) / (2.0 * half as f64 * dt_s)
        })
        .collect()
}

/// Regression slope of `y` on `x` and their correlation over the finite pairs,
/// each de-meaned per segment.
fn slope_and_correlation(pairs: &[(Vec<f64>, Vec<f64>)]) -> (f64, f64, usize) {
    let (mut sxy, mut sxx, mut syy, mut n) = (0.0, 0.0, 0.0, 0usize);
    for (x, y) in pairs {
        let ok: Vec<(f64, f64)> =
            x.iter().zip(y).filter(|(a, b)| a.is_finite() && b.is_finite()).map(|(a, b)| (*a, *b)).collect();
        if ok.len() < 10 {
            continue;
        }
        let mx = ok.iter().map(|p| p.0).sum::<f64>() / ok.len() as f64;
        let my = ok.iter().map(|p| p.1).sum::<f64>() / ok.len() as f64;
        for (a, b) in ok {
            sxy += (a - mx) * (b - my);
            sxx += (a - mx) * (a - mx);
            syy += (b - my) * (b - my);
            n += 1;
        }
    }
    (sxy / sxx, sxy / (sxx * syy).sqrt(), n)
}

/// The sign checks: each rate against the attitude it drives, the specific
/// forces against gravity and (in forward flight) the airspeed.
pub fn sign_errors(record: &FlightRecord, segments: &[Segment]) -> Vec<SignError> {
    let dt = record.dt_s;
    let half = 5;
    let get = |c: Channel| record.channel(c);
    let mut out = Vec::new();
    let (Some(phi), Some(theta)) = (get(Channel::Phi), get(Channel::Theta)) else { return out };
    let psi = get(Channel::Psi);
    let (Some(p), Some(q), Some(r)) = (get(Channel::P), get(Channel::Q), get(Channel::R)) else { return out };
    let mut pairs: [Vec<(Vec<f64>, Vec<f64>)>; 3] = Default::default();
    for s in segments {
        let sl = |v: &[f64]| v[s.start..s.end].to_vec();
        let (ph, th) = (sl(phi), sl(theta));
        let ps: Vec<f64> = psi.map(sl).unwrap_or_else(|| vec![f64::NAN; s.end - s.start]);
        let mut ps_u = ps.clone();
        for k in 1..ps_u.len() {
            let d = ps_u[k] - ps_u[k - 1];
            ps_u[k] = ps_u[k - 1] + (d + std::f64::consts::PI).rem_euclid(std::f64::consts::TAU) - std::f64::consts::PI;
        }
        let (dph, dth, dps) = (derivative(&ph, dt, half), derivative(&th, dt, half), derivative(&ps_u, dt, half));
        let (pp, qq, rr) = (sl(p), sl(q), sl(r));
        let n = ph.len();
        // The rate each attitude's derivative implies, from the other two as measured.
        let kin_p: Vec<f64> =
            (0..n).map(|k| dph[k] - th[k].tan() * (qq[k] * ph[k].sin() + rr[k] * ph[k].cos())).collect();
        let kin_q: Vec<f64> = (0..n).map(|k| (dth[k] + rr[k] * ph[k].sin()) / ph[k].cos()).collect();
        let kin_r: Vec<f64> = (0..n).map(|k| (dps[k] * th[k].cos() - qq[k] * ph[k].sin()) / ph[k].cos()).collect();
        pairs[0].push((pp, kin_p));
        pairs[1].push((qq, kin_q));
        pairs[2].push((rr, kin_r));
    }
    for (i, (ch, against)) in
        [(Channel::P, Channel::Phi), (Channel::Q, Channel::Theta), (Channel::R, Channel::Psi)].into_iter().enumerate()
    {
        if ch == Channel::R && psi.is_none() {
            continue;
        }
        let (slope, corr, n) = slope_and_correlation(&pairs[i]);
        if n > 100 && slope < 0.0 && corr < -0.5 {
            out.push(SignError { channel: ch, against: against.name().to_string(), slope, correlation: corr });
        }
    }
    // The vertical specific force holds the aircraft up: about −g in steady flight.
    if let Some(az) = get(Channel::Az) {
        let (s, c) = az.iter().filter(|v| v.is_finite()).fold((0.0, 0usize), |(s, c), v| (s + v, c + 1));
        if c > 0 && s / c as f64 > 0.5 * G_FT_S2 {
            out.push(SignError {
                channel: Channel::Az,
                against: "gravity (steady flight reads about −9.8 m/s²)".into(),
                slope: -1.0,
                correlation: f64::NAN,
            });
        }
    }
    // In steady flight the specific force balances gravity: f_x ≈ g sin θ over
    // each segment's first second (its trim), hover and forward flight trimmed
    // at their own pitch.  (The bank's spread is too small for the same test of
    // f_y: in turbulence it read a false flip.)
    let first_second = (1.0 / dt).round() as usize;
    if let Some(f) = get(Channel::Ax) {
        let ch = Channel::Ax;
        let mut pairs = Vec::new();
        let (mut xs, mut ys) = (Vec::new(), Vec::new());
        for s in segments {
            let end = (s.start + first_second).min(s.end);
            let mean = |v: &[f64]| {
                let ok: Vec<f64> = v[s.start..end].iter().copied().filter(|x| x.is_finite()).collect();
                if ok.is_empty() { f64::NAN } else { ok.iter().sum::<f64>() / ok.len() as f64 }
            };
            xs.push(mean(f));
            ys.push(G_FT_S2 * mean(theta).sin());
        }
        pairs.push((xs, ys));
        let (slope, corr, n) = slope_and_correlation_of_means(&pairs);
        if n >= 4 && (-1.6..=-0.6).contains(&slope) && corr < -0.8 {
            out.push(SignError {
                channel: ch,
                against: "the pitch attitude in steady flight (g sin θ)".into(),
                slope,
                correlation: corr,
            });
        }
    }
    // In forward flight: the airspeed's rate against f_x − g sin θ, and the yaw
    // rate times the airspeed against f_y + g cos θ sin φ (sideslip held).
    if let (Some(ax), Some(v)) = (get(Channel::Ax), get(Channel::Airspeed)) {
        let wide = (0.25 / dt).round().max(1.0) as usize;
        let mut ax_pairs = Vec::new();
        let mut ay_pairs = Vec::new();
        let ay = get(Channel::Ay);
        for s in segments.iter().filter(|s| s.forward) {
            let sl = |x: &[f64]| x[s.start..s.end].to_vec();
            let dv = derivative(&sl(v), dt, wide);
            let th = sl(theta);
            let ph = sl(phi);
            let want_x: Vec<f64> = dv.iter().zip(&th).map(|(d, t)| d + G_FT_S2 * t.sin()).collect();
            ax_pairs.push((smooth(&sl(ax), wide), want_x));
            if let Some(ay) = ay {
                let rr = sl(r);
                let vv = sl(v);
                let want_y: Vec<f64> =
                    (0..th.len()).map(|k| rr[k] * vv[k] - G_FT_S2 * th[k].cos() * ph[k].sin()).collect();
                ay_pairs.push((smooth(&sl(ay), wide), smooth(&want_y, wide)));
            }
        }
        for (ch, pairs, against) in [
            (Channel::Ax, ax_pairs, "the airspeed's rate of change"),
            (Channel::Ay, ay_pairs, "the turn rate (r·V) and the bank"),
        ] {
            let (slope, corr, n) = slope_and_correlation(&pairs);
            if n > 100 && slope < 0.0 && corr < -0.5 {
                out.push(SignError { channel: ch, against: against.into(), slope, correlation: corr });
            }
        }
    }
    out
}

/// [`slope_and_correlation`] of one set of points, not de-meaned per segment
/// (the points are the segments' own means).
fn slope_and_correlation_of_means(pairs: &[(Vec<f64>, Vec<f64>)]) -> (f64, f64, usize) {
    let ok: Vec<(f64, f64)> = pairs
        .iter()
        .flat_map(|(x, y)| x.iter().zip(y).filter(|(a, b)| a.is_finite() && b.is_finite()).map(|(a, b)| (*a, *b)))
        .collect();
    if ok.len() < 2 {
        return (f64::NAN, f64::NAN, ok.len());
    }
    let n = ok.len() as f64;
    let (mx, my) = (ok.iter().map(|p| p.0).sum::<f64>() / n, ok.iter().map(|p| p.1).sum::<f64>() / n);
    let (mut sxy, mut sxx, mut syy) = (0.0, 0.0, 0.0);
    for (a, b) in &ok {
        sxy += (a - mx) * (b - my);
        sxx += (a - mx) * (a - mx);
        syy += (b - my) * (b - my);
    }
    (sxy / sxx, sxy / (sxx * syy).sqrt(), ok.len())
}

/// A centred moving average over ±`half` samples (NaN at the ends).
fn smooth(v: &[f64], half: usize) -> Vec<f64> {
    (0..v.len())
        .map(|k| {
            if k < half || k + half >= v.len() {
                return f64::NAN;
            }
            v[k - half..=k + half].iter().sum::<f64>() / (2 * half + 1) as f64
        })
        .collect()
}

/// The check of `record`.  Sign errors end it early (the kinematics cannot be
/// fitted through a flipped channel): the result then holds them and no
/// estimate.
///
/// The airspeed is the air's speed, the kinematics the aircraft's: where the
/// air moves (turbulence, a changing wind) the two part, and a check that
/// compares them takes the gusts for delays and scale factors (moderate
/// turbulence gave the accelerations and air data delays of 0.36-0.38 s).  So
/// when the airspeed's residual exceeds its noise by [`AIR_MOVES_ABOVE`], the
/// check runs again without it, and says so.
pub fn check(record: &FlightRecord) -> Result<Compat, CompatError> {
    let first = check_with(record, true)?;
    let ratio = first.fit_to_noise.iter().find(|(c, _)| *c == Channel::Airspeed).map(|&(_, k)| k);
    let compat = match ratio {
        Some(k) if k > AIR_MOVES_ABOVE => {
            let mut again = check_with(record, false)?;
            again.warnings.push(format!(
                "the airspeed departs from the inertial speed of the kinematics by {k:.1} times its noise (moving \
                 air, turbulence or wind, or an error the check does not model): it is left out of the check, and \
                 its scale factor not estimated"
            ));
            again
        }
        _ => first,
    };
    let mut compat = compat;
    if !record.channels.contains_key(&Channel::Airspeed)
        && [Channel::ClimbRate, Channel::Altitude].iter().any(|c| record.channels.contains_key(c))
    {
        compat.warnings.push(
            "the record has no airspeed: the climb rate and height are not compared (their reconstruction needs the \
             forward speed), so the specific forces' errors are not identifiable"
                .into(),
        );
    }
    // Delays: refused beyond ±1 s.
    for c in &compat.channels {
        if c.delay.status == Status::Estimated && c.delay.value.abs() > PLAUSIBLE_DELAY_S {
            let channels: Vec<&str> =
                compat.channels.iter().filter(|x| x.topic == c.topic).map(|x| x.channel.name()).collect();
            return Err(CompatError::ImplausibleDelay {
                record: record.source.clone(),
                topic: c.topic.clone(),
                channels: channels.join(", "),
                delay_s: c.delay.value,
            });
        }
    }
    Ok(compat)
}

/// The check of `record`, comparing the airspeed or not.
// Long: The check's passes in order (segments, solve, bounds, each channel's verdict), sharing the segments and the problem.
#[allow(clippy::too_many_lines)]
fn check_with(record: &FlightRecord, compare_airspeed: bool) -> Result<Compat, CompatError> {
    let lever_start = metadata_lever_ft(record);
    let mut warnings = Vec::new();
    let lever_source = if lever_start.is_some() { LeverSource::Metadata } else { LeverSource::AssumedAtCg };
    warnings.extend(accelerometer_note(record));
    let empty = |warnings: Vec<String>, sign_errors: Vec<SignError>, segments: usize| Compat {
        record: record.source.clone(),
        channels: unestimated_channels(
            record,
            if sign_errors.is_empty() { Status::NotIdentifiable } else { Status::NotEstimated },
        ),
        lever: None,
        sign_errors,
        warnings,
        segments,
        iterations: 0,
        outcome: None,
        traces: Vec::new(),
        fit_to_noise: Vec::new(),
        airspeed_compared: false,
    };
    let Some(mut problem) = CompatProblem::new(record, lever_start.unwrap_or([0.0; 3]), G_FT_S2, compare_airspeed)
    else {
        warnings.push(
            "the record has no body rates and attitudes to tie together (or no data run long enough): no channel's \
             errors are identifiable"
                .into(),
        );
        return Ok(empty(warnings, Vec::new(), 0));
    };
    let signs = sign_errors(record, &problem.segments);
    if !signs.is_empty() {
        return Ok(empty(warnings, signs, problem.segments.len()));
    }
    let err = |source: CompatFailure| CompatError::Solver { record: record.source.clone(), source: Box::new(source) };
    let theta0 = problem.initial();
    // The weights of the screening: each output's noise as the record shows it.
    let sigma: Vec<f64> = problem
        .outputs
        .iter()
        .map(|&c| {
            let rate = record.provenance.channels.get(&c).map_or(0.0, |p| p.rate_hz);
            let stride = if rate > 0.0 { ((1.0 / record.dt_s) / rate).round().max(1.0) as usize } else { 1 };
            let pieces = problem.segments.iter().filter_map(|s| record.channel(c).map(|v| &v[s.start..s.end]));
            let s = record_noise_sigma(pieces, stride);
            if s.is_finite() && s > 0.0 { s } else { 1e-3 }
        })
        .collect();
    let rows = problem.row_channels();
    let weights: Vec<f64> = sigma.iter().map(|s| 1.0 / s).collect();
    let j0 = problem.sensitivities(&theta0, Difference::Forward).map_err(err)?;
    let w0 = NoiseModel::new(rows.clone(), weights.clone(), false).row_weights();
    let (m0, _) = j0.normal_equations(&w0, &DVector::zeros(problem.n_rows));
    let cov0 = spd_inverse(&m0);
    let mut held = vec![false; problem.params.len()];
    for (j, p) in problem.params.iter_mut().enumerate() {
        if !p.kind.is_sensor() {
            continue;
        }
        let se = cov0[(j, j)].max(0.0).sqrt();
        if !(se.is_finite() && se < identifiable_below(p.kind)) {
            held[j] = true;
            p.lower = p.initial;
            p.upper = p.initial;
        }
    }
    // (fixed: the maximum-likelihood re-weighting of the fit took twice the
    // iterations for the same estimates, to a tenth of their bounds; the
    // bounds below are re-weighted by the residuals at the estimate)
    let noise = NoiseModel::new(rows.clone(), weights, false);
    // (the screening's sensitivities are the first iteration's)
    let mut solver = BoundedLm::new(&problem, noise).with_jacobian(j0, theta0.clone());
    // (nearly linear: Gauss-Newton steps from the start.  The fit's damping of
    // 1e-3 held the step along the valley of a specific force's bias and scale
    // (their correlation above 0.99 where it reads about g), and the sample's
    // check took 8 iterations for 5)
    solver.lambda = INITIAL_DAMPING;
    let (theta, outcome, iterations) = solve_with(&problem, solver, &theta0, MAX_ITERATIONS).map_err(err)?;
    // The bounds at the estimate, with the weights of its residuals.
    let r = problem.residuals(&theta).map_err(err)?;
    let mut final_noise = NoiseModel::new(rows, vec![1.0; problem.outputs.len()], true);
    final_noise.estimate(&r);
    let fit_to_noise: Vec<(Channel, f64)> = {
        let rc = problem.row_channels();
        problem
            .outputs
            .iter()
            .enumerate()
            .filter_map(|(o, &ch)| {
                let (sum, n) = (0..r.len())
                    .filter(|&i| rc[i] == Some(o))
                    .fold((0.0, 0usize), |(s, n), i| (s + r[i] * r[i], n + 1));
                (n > 0).then(|| (ch, (sum / n as f64).sqrt() / sigma[o]))
            })
            .collect()
    };
    // (forward differences: central ones gave the same bounds to 0.3 % on the
    // sample's flight test, in twice the time)
    let j = problem.sensitivities(&theta, Difference::Forward).map_err(err)?;
    let w = final_noise.row_weights();
    let (m, _) = j.normal_equations(&w, &r);
    let cov_cr = spd_inverse(&m);
    let meat = colored_meat(&problem, &j, &w, &r);
    // (the held parameters' rows and columns are NaN: no variance to give, and
    // none to take from the others)
    let bread = cov_cr.map(|v| if v.is_finite() { v } else { 0.0 });
    let cov = &bread * meat * &bread;
    let se: Vec<f64> = (0..theta.len())
        .map(|i| {
            let (a, b) = (cov_cr[(i, i)], cov[(i, i)]);
            if held[i] || !(a.is_finite() && a > 0.0) { f64::NAN } else { a.sqrt().max(b.max(0.0).sqrt()) }
        })
        .collect();
    let estimate_of = |kind: CompatParam, nominal: f64| -> Option<Estimate> {
        let i = problem.params.iter().position(|p| p.kind == kind)?;
        // (the screening judged the bound at the start; one that came out
        // wider than what matters at the estimate, the colored residuals
        // counted, around an estimate it cannot tell from nominal, is not
        // identifiable either; a large error pinned loosely still is one)
        let z = (theta[i] - nominal).abs() / se[i];
        if held[i] || !se[i].is_finite() || (se[i] >= identifiable_below(kind) && z <= SIGNIFICANT_Z) {
            return Some(Estimate::fixed(nominal, Status::NotIdentifiable));
        }
        let significant = z > SIGNIFICANT_Z && (theta[i] - nominal).abs() > negligible_below(kind);
        Some(Estimate { value: theta[i], std_error: se[i], status: Status::Estimated, significant })
    };
    let mut channels = Vec::new();
    for t in &problem.topics {
        for &ch in &t.channels {
            let ti = problem.topics.iter().position(|x| x == t).unwrap_or(0);
            let delay = if t.reference {
                Estimate::fixed(0.0, Status::Reference)
            } else {
                estimate_of(CompatParam::Delay { topic: ti }, 0.0).unwrap_or(Estimate::fixed(0.0, Status::NotModelled))
            };
            let attitude = matches!(ch, Channel::Phi | Channel::Theta | Channel::Psi);
            let bias = estimate_of(CompatParam::Bias(ch), 0.0).unwrap_or(Estimate::fixed(0.0, Status::NotModelled));
            let scale = if attitude {
                Estimate::fixed(1.0, Status::Reference)
            } else if ch == Channel::Airspeed && !compare_airspeed {
                Estimate::fixed(1.0, Status::NotEstimated)
            } else {
                estimate_of(CompatParam::Scale(ch), 1.0).unwrap_or(Estimate::fixed(1.0, Status::NotModelled))
            };
            channels.push(ChannelEstimate { channel: ch, topic: t.name.clone(), bias, scale, delay });
        }
    }
    let lever = problem.params.iter().any(|p| matches!(p.kind, CompatParam::Lever { .. })).then(|| {
        let start = lever_start.unwrap_or([0.0; 3]);
        LeverArm {
            source: lever_source,
            start_ft: start,
            estimate: std::array::from_fn(|a| {
                estimate_of(CompatParam::Lever { axis: a }, start[a])
                    .unwrap_or(Estimate::fixed(start[a], Status::NotModelled))
            }),
        }
    });
    for c in &channels {
        for (what, e, bound) in [("scale", c.scale, (0.5, 2.0))] {
            if e.status == Status::Estimated && ((e.value - bound.0).abs() < 1e-6 || (e.value - bound.1).abs() < 1e-6) {
                warnings.push(format!("{}: the {what} factor is at its bound {:.2}", c.channel.name(), e.value));
            }
        }
    }
    if outcome != Outcome::Converged {
        warnings
            .push(format!("the check's fit did not converge ({}): its estimates are its last iterate", outcome.text()));
    }
    let traces = traces_of(&problem, &theta, &channels);
    Ok(Compat {
        record: record.source.clone(),
        channels,
        lever,
        sign_errors: Vec::new(),
        warnings,
        segments: problem.segments.len(),
        iterations,
        outcome: Some(outcome),
        traces,
        airspeed_compared: problem.outputs.contains(&Channel::Airspeed),
        fit_to_noise,
    })
}

/// Every channel of the check with no estimate, as `status` says why.
fn unestimated_channels(record: &FlightRecord, status: Status) -> Vec<ChannelEstimate> {
    RATES
        .iter()
        .chain(&FORCES)
        .chain(&problem::OUTPUTS)
        .filter(|c| record.channels.contains_key(c))
        .map(|&ch| {
            let n = |v| Estimate::fixed(v, status);
            ChannelEstimate {
                channel: ch,
                topic: problem::topic_of(record, ch),
                bias: n(0.0),
                scale: n(1.0),
                delay: n(0.0),
            }
        })
        .collect()
}

/// The colored-residual correction's B: per segment, the score of each sample
/// (all rows of the instant), its Bartlett-weighted products over the whole
/// segment.
fn colored_meat(
    problem: &CompatProblem<'_>,
    j: &crate::lsq::jacobian::BlockJacobian,
    w: &DVector<f64>,
    r: &DVector<f64>,
) -> DMatrix<f64> {
    let n = problem.params.len();
    let samples = problem.row_samples();
    let mut meat = DMatrix::zeros(n, n);
    for blk in &j.blocks {
        let seg = &problem.segments[blk.maneuver];
        let len = seg.end - seg.start;
        let nc = blk.cols.len();
        let mut g = vec![0.0; len * nc];
        for local in 0..blk.j.nrows() {
            let row = blk.first_row + local;
            let (_, k) = samples[row];
            let wr = w[row] * w[row] * r[row];
            for c in 0..nc {
                g[k * nc + c] += blk.j[(local, c)] * wr;
            }
        }
        let h = bartlett_smoothed(&g, len, nc, len.saturating_sub(1));
        // Σ_k g(k) h(k)ᵀ, as one product
        let block = DMatrix::from_row_slice(len, nc, &g).transpose() * DMatrix::from_row_slice(len, nc, &h);
        for a in 0..nc {
            for b in 0..nc {
                meat[(blk.cols[a], blk.cols[b])] += block[(a, b)];
            }
        }
    }
    0.5 * (&meat + meat.transpose())
}

/// The output a correction of `ch` shows in: itself when it is one, else the
/// attitude its rate drives, or the air data its specific force drives.
fn shown_in(problem: &CompatProblem<'_>, ch: Channel, forward: bool) -> Option<Channel> {
    let has = |c: Channel| problem.outputs.contains(&c);
    let pick = match ch {
        c if problem::OUTPUTS.contains(&c) => c,
        Channel::P => Channel::Phi,
        Channel::Q => Channel::Theta,
        Channel::R => Channel::Psi,
        _ if forward && has(Channel::Airspeed) => Channel::Airspeed,
        _ => Channel::ClimbRate,
    };
    has(pick).then_some(pick)
}

/// For each significant scale factor or delay: its effect over the segment
/// where what it shows in moves most.
fn traces_of(problem: &CompatProblem<'_>, theta: &DVector<f64>, channels: &[ChannelEstimate]) -> Vec<Trace> {
    let record = problem.record;
    let mut out = Vec::new();
    let mut delays_shown = Vec::new();
    for c in channels {
        let mut corrections = Vec::new();
        if c.scale.significant {
            corrections.push((
                Correction::Scale { channel: c.channel, value: c.scale.value },
                CompatParam::Scale(c.channel),
                1.0,
            ));
        }
        if c.delay.significant && !delays_shown.contains(&c.topic) {
            // (one figure per topic: its channels share the delay)
            delays_shown.push(c.topic.clone());
            if let Some(topic) = problem.topics.iter().position(|t| t.name == c.topic) {
                corrections.push((
                    Correction::Delay { channel: c.channel, delay_s: c.delay.value },
                    CompatParam::Delay { topic },
                    0.0,
                ));
            }
        }
        for (correction, kind, nominal) in corrections {
            let Some(j) = problem.params.iter().position(|p| p.kind == kind) else { continue };
            let mut without = theta.clone();
            without[j] = nominal;
            let excursion = |si: usize, shown: Channel| {
                let s = &problem.segments[si];
                let v: Vec<f64> = record
                    .channel(shown)
                    .map(|z| z[s.start..s.end].iter().copied().filter(|x| x.is_finite()).collect())
                    .unwrap_or_default();
                v.iter().fold(f64::NEG_INFINITY, |a, b| a.max(*b)) - v.iter().fold(f64::INFINITY, |a, b| a.min(*b))
            };
            let best = (0..problem.segments.len())
                .filter_map(|si| {
                    let shown = shown_in(problem, c.channel, problem.segments[si].forward)?;
                    (shown != Channel::Airspeed || problem.segments[si].forward).then_some((si, shown))
                })
                .max_by(|a, b| excursion(a.0, a.1).total_cmp(&excursion(b.0, b.1)));
            let Some((si, shown)) = best else { continue };
            let Some(z) = record.channel(shown) else { continue };
            let seg = &problem.segments[si];
            let reconstruct = |at: &DVector<f64>| -> Vec<f64> {
                let xs: Vec<Kin> = problem.states(at, si);
                // (as the instrument would read it: delayed by its topic's delay)
                let shift = problem.delay_of(at, shown) / record.dt_s;
                let per_step = 1.0 / problem.step as f64;
                (0..seg.end - seg.start)
                    .map(|k| {
                        let y = problem.output(at, shown, &problem::state_at(&xs, (k as f64 - shift) * per_step));
                        let m = z[seg.start + k];
                        // (a heading on the measurement's branch)
                        if shown == Channel::Psi && m.is_finite() {
                            y + std::f64::consts::TAU * ((m - y) / std::f64::consts::TAU).round()
                        } else {
                            y
                        }
                    })
                    .collect()
            };
            out.push(Trace {
                correction,
                shown,
                t_s: record.t_s[seg.start..seg.end].to_vec(),
                measured: z[seg.start..seg.end].to_vec(),
                corrected: reconstruct(theta),
                uncorrected: reconstruct(&without),
            });
        }
    }
    out
}

impl Compat {
    /// Whether it found no channel whose sign disagrees.
    pub fn signs_agree(&self) -> bool {
        self.sign_errors.is_empty()
    }

    /// The significant corrections (see the module); biases only where asked
    /// for (a fit keeps them among its nuisance parameters).
    pub fn corrections(&self, with_biases: bool) -> Vec<Correction> {
        let mut out = Vec::new();
        for c in &self.channels {
            if with_biases && c.bias.significant {
                out.push(Correction::Bias { channel: c.channel, value: c.bias.value });
            }
            if c.scale.significant {
                out.push(Correction::Scale { channel: c.channel, value: c.scale.value });
            }
            if c.delay.significant {
                out.push(Correction::Delay { channel: c.channel, delay_s: c.delay.value });
            }
        }
        out
    }
}

/// `record` with `corrections` applied: each channel's bias removed, its scale
/// divided out, and its delay taken back (the measurement at t + delay, where
/// its data run has it; NaN beyond).
pub fn apply(record: &FlightRecord, corrections: &[Correction]) -> FlightRecord {
    let mut out = record.clone();
    for c in corrections {
        let ch = c.channel();
        let Some(v) = out.channels.get(&ch).cloned() else { continue };
        let corrected: Vec<f64> = match *c {
            Correction::Bias { value, .. } => v.iter().map(|x| x - value).collect(),
            Correction::Scale { value, .. } => v.iter().map(|x| x / value).collect(),
            Correction::Delay { delay_s, .. } => {
                let mut w = vec![f64::NAN; v.len()];
                for run in &record.runs {
                    for k in run.clone() {
                        let x = k as f64 + delay_s / record.dt_s;
                        if x < run.start as f64 || x > (run.end - 1) as f64 {
                            continue;
                        }
                        let i = (x.floor() as usize).min(run.end.saturating_sub(2).max(run.start));
                        let f = x - i as f64;
                        w[k] = if i + 1 < run.end { v[i] + f * (v[i + 1] - v[i]) } else { v[i] };
                    }
                }
                w
            }
        };
        out.channels.insert(ch, corrected);
    }
    out
}

/// The corrections as text (and as the metadata value `compat_corrections`),
/// separated by `; `, the channels of one topic's delay named together
/// (`phi_rad, theta_rad, psi_rad delay 0.080 s`).
pub fn describe_all(corrections: &[Correction]) -> String {
    let mut parts: Vec<(Option<f64>, String)> = Vec::new();
    for c in corrections {
        match (*c, parts.last_mut()) {
            (Correction::Delay { channel, delay_s }, Some((Some(d), text))) if *d == delay_s => {
                let (names, rest) = text.split_once(" delay ").unwrap_or((text.as_str(), ""));
                *text = format!("{names}, {} delay {rest}", channel.name());
            }
            (Correction::Delay { delay_s, .. }, _) => parts.push((Some(delay_s), c.describe())),
            _ => parts.push((None, c.describe())),
        }
    }
    parts.into_iter().map(|(_, t)| t).collect::<Vec<_>>().join("; ")
}

/// The check a fit ran and what it applied.
#[derive(Debug, Clone, PartialEq)]
pub struct CompatApplied {
    pub check: Compat,
    pub applied: Vec<Correction>,
}

impl CompatApplied {
    /// One line for a fit's summary: what was corrected, what was found and
    /// left.
    pub fn line(&self) -> String {
        let found = self.check.corrections(true);
        let left: Vec<String> = found.iter().filter(|c| !self.applied.contains(c)).map(|c| c.describe()).collect();
        let mut s = format!("data compatibility ({} segments): ", self.check.segments);
        if self.applied.is_empty() {
            s.push_str("no scale factor or delay corrected");
        } else {
            s.push_str(&format!("corrected {}", describe_all(&self.applied)));
        }
        if !left.is_empty() {
            s.push_str(&format!("; found and left {} (the fit estimates its own biases)", left.join(", ")));
        }
        s
    }
}

/// A record made ready for a fit: checked (an error where a sign disagrees)
/// and its significant scale factors and delays corrected.
pub fn prepare(record: FlightRecord) -> Result<(FlightRecord, CompatApplied), CompatError> {
    let check = check(&record)?;
    if !check.signs_agree() {
        return Err(CompatError::Signs { record: record.source.clone(), errors: check.sign_errors });
    }
    let applied = check.corrections(false);
    let record = if applied.is_empty() { record } else { apply(&record, &applied) };
    Ok((record, CompatApplied { check, applied }))
}

/// A correction as a fitted set's provenance records it (record units).
impl Correction {
    pub fn to_record(&self) -> crate::coeffs::CorrectionRecord {
        let (channel, kind, value) = match *self {
            Correction::Bias { channel, value } => (channel, "bias", value * channel.record_per_model()),
            Correction::Scale { channel, value } => (channel, "scale", value),
            Correction::Delay { channel, delay_s } => (channel, "delay_s", delay_s),
        };
        crate::coeffs::CorrectionRecord { channel: channel.name().to_string(), kind: kind.to_string(), value }
    }

    /// The correction a provenance records (`None`: an unknown channel or kind).
    pub fn from_record(r: &crate::coeffs::CorrectionRecord) -> Option<Self> {
        let channel = Channel::from_name(&r.channel)?;
        match r.kind.as_str() {
            "bias" => Some(Correction::Bias { channel, value: r.value / channel.record_per_model() }),
            "scale" => Some(Correction::Scale { channel, value: r.value }),
            "delay_s" => Some(Correction::Delay { channel, delay_s: r.value }),
            _ => None,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A record of one run with `channels` sampled at 100 Hz.
    fn record_of(channels: &[(Channel, Vec<f64>)]) -> FlightRecord {
        let n = channels[0].1.len();
        FlightRecord {
            source: "test".into(),
            t_s: (0..n).map(|k| k as f64 * 0.01).collect(),
            dt_s: 0.01,
            channels: channels.iter().cloned().collect(),
            runs: std::iter::once(0..n).collect(),
            ..Default::default()
        }
    }

    #[test]
    fn apply_removes_the_bias_divides_the_scale_and_takes_the_delay_back() {
        let n = 200;
        let truth: Vec<f64> = (0..n).map(|k| (k as f64 * 0.01).sin()).collect();
        // measured(t) = 1.1 · true(t − 0.05 s) + 0.2, on the sample grid
        let measured: Vec<f64> = (0..n).map(|k| 1.1 * ((k as f64 - 5.0) * 0.01).sin() + 0.2).collect();
        let r = record_of(&[(Channel::Q, measured)]);
        let out = apply(
            &r,
            &[
                Correction::Bias { channel: Channel::Q, value: 0.2 },
                Correction::Scale { channel: Channel::Q, value: 1.1 },
                Correction::Delay { channel: Channel::Q, delay_s: 0.05 },
            ],
        );
        let q = out.channel(Channel::Q).unwrap();
        for k in 0..n - 5 {
            assert!((q[k] - truth[k]).abs() < 1e-12, "{k}: {} {}", q[k], truth[k]);
        }
        // (beyond the run's end there is no measurement to take back)
        assert!(q[n - 5..].iter().all(|v| v.is_nan()));
        // A channel the record lacks is left alone.
        assert_eq!(apply(&r, &[Correction::Scale { channel: Channel::P, value: 2.0 }]), r);
    }

    #[test]
    fn sign_errors_name_the_channel_and_the_fix() {
        let e = SignError { channel: Channel::Q, against: "theta_rad".into(), slope: -0.99, correlation: -0.9 };
        let text = e.to_string();
        assert!(text.starts_with("q_rad_s: sign disagrees with theta_rad"), "{text}");
        assert!(text.contains("scale = -1"), "{text}");
        let all = CompatError::Signs { record: "r.mcap".into(), errors: vec![e.clone(), e] }.to_string();
        assert!(all.starts_with("r.mcap: channels disagree in sign"), "{all}");
    }

    /// A pitch rate integrated to the attitude it drives: the sign check
    /// passes as measured and names the channel flipped.
    #[test]
    fn the_rate_sign_check_follows_the_attitude() {
        let n = 3000;
        let q: Vec<f64> = (0..n).map(|k| 0.1 * (k as f64 * 0.01 * 1.3).sin()).collect();
        let mut theta = vec![0.05; n];
        for k in 1..n {
            theta[k] = theta[k - 1] + 0.01 * 0.5 * (q[k] + q[k - 1]);
        }
        let zeros = vec![0.0; n];
        let channels = |q: Vec<f64>| {
            vec![
                (Channel::P, zeros.clone()),
                (Channel::Q, q),
                (Channel::R, zeros.clone()),
                (Channel::Phi, zeros.clone()),
                (Channel::Theta, theta.clone()),
            ]
        };
        let segments = [Segment { start: 0, end: n, run: 0..n, forward: false }];
        assert!(sign_errors(&record_of(&channels(q.clone())), &segments).is_empty());
        let flipped: Vec<f64> = q.iter().map(|v| -v).collect();
        let e = sign_errors(&record_of(&channels(flipped)), &segments);
        assert_eq!(e.len(), 1, "{e:?}");
        assert_eq!(e[0].channel, Channel::Q);
        assert!((e[0].slope + 1.0).abs() < 0.05, "{e:?}");
    }

    #[test]
    fn one_topics_delay_is_described_once() {
        let d = |channel| Correction::Delay { channel, delay_s: 0.08 };
        let all = [
            Correction::Scale { channel: Channel::Q, value: 1.03 },
            d(Channel::Phi),
            d(Channel::Theta),
            d(Channel::Psi),
            Correction::Delay { channel: Channel::Airspeed, delay_s: 0.3 },
        ];
        assert_eq!(
            describe_all(&all),
            "q_rad_s scale 1.0300; phi_rad, theta_rad, psi_rad delay 0.080 s; airspeed_m_s delay 0.300 s"
        );
        assert_eq!(describe_all(&[]), "");
    }

    #[test]
    fn a_correction_describes_itself_in_record_units() {
        let c = Correction::Delay { channel: Channel::Theta, delay_s: 0.0804 };
        assert_eq!(c.describe(), "theta_rad delay 0.080 s");
        assert_eq!(Correction::Scale { channel: Channel::Q, value: 1.02912 }.describe(), "q_rad_s scale 1.0291");
        let b = Correction::Bias { channel: Channel::Ax, value: 1.0 / M_PER_FT };
        assert_eq!(b.describe(), "ax_m_s2 bias 1.0000 m/s^2");
    }
}
