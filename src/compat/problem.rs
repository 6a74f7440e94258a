//! The compatibility check's least-squares problem: the record's segments flown
//! through the kinematics ([`super::kinematics`]) with the rates and specific
//! forces as measured, corrected by the sensor errors at the parameters, and
//! compared with the measured attitudes, airspeed, climb rate and height.
//!
//! Each channel's error model: measured(t) = scale · true(t − delay) + bias, so
//! true(t) = (measured(t + delay) − bias) / scale.  A topic's channels share
//! one delay; the rates' topic is the time reference (its delay 0); the
//! attitudes are the reference of scale (their scale 1) and their biases are the
//! segments' initial attitudes.  Every input and output is read off the record
//! by linear interpolation at its shifted time, held within its data run.

use nalgebra::{DMatrix, DVector};
use rayon::prelude::*;

use super::kinematics::{self, H, Kin, KinInputs, PHI, PSI, THETA, U, V, W};
use crate::lsq::error::SolveError;
use crate::lsq::jacobian::{BlockJacobian, Difference, JacBlock};
use crate::lsq::solver::LeastSquaresProblem;
use crate::record::FlightRecord;
use crate::record::channels::{Channel, FT_S_PER_KT};

/// The rates whose errors the check estimates.
pub const RATES: [Channel; 3] = [Channel::P, Channel::Q, Channel::R];
/// The specific forces.
pub const FORCES: [Channel; 3] = [Channel::Ax, Channel::Ay, Channel::Az];
/// The outputs the kinematics are compared with, in row-channel order.
pub const OUTPUTS: [Channel; 6] =
    [Channel::Phi, Channel::Theta, Channel::Psi, Channel::Airspeed, Channel::ClimbRate, Channel::Altitude];
/// Below this airspeed the air data's speed is not compared (hover), kt.
pub const MIN_AIRSPEED_KT: f64 = 20.0;
/// Longest segment flown from one initial state, s (the integrated noise of
/// the rates grows as a random walk).
pub const MAX_SEGMENT_S: f64 = 20.0;
/// Half-width of the centred difference that gives the rates' rates of change
/// (for the lever arm), samples.
const DIFF_HALF: usize = 5;
/// The kinematics' integration step, s (about: a whole number of the record's
/// samples).
pub const INTEGRATION_DT_S: f64 = 0.02;
/// Largest delay a parameter may take, s: a delay beyond ±1 s is not a lag of
/// an instrument (the check refuses it).
pub const MAX_DELAY_S: f64 = 1.05;

/// What a parameter of the check is.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum CompatParam {
    /// A channel's additive error (model units).
    Bias(Channel),
    /// A channel's scale factor.
    Scale(Channel),
    /// The delay of a topic's channels relative to the rates, s (`topic` an
    /// index into [`CompatProblem::topics`]).
    Delay { topic: usize },
    /// The accelerometer's position relative to the c.g., body axes, ft.
    Lever { axis: usize },
    /// A segment's initial state.
    Initial { segment: usize, state: usize },
}

impl CompatParam {
    /// Whether it is one of the sensor errors (not a segment's initial state).
    pub fn is_sensor(&self) -> bool {
        !matches!(self, CompatParam::Initial { .. })
    }
}

/// One parameter with its start, bounds, scale and difference step.
#[derive(Debug, Clone, PartialEq)]
pub struct Param {
    pub kind: CompatParam,
    pub initial: f64,
    pub lower: f64,
    pub upper: f64,
    pub scale: f64,
    pub step: f64,
}

/// A stretch of a data run flown from one initial state.
#[derive(Debug, Clone, PartialEq)]
pub struct Segment {
    /// The record's samples.
    pub start: usize,
    pub end: usize,
    /// The data run it lies in (samples): interpolation holds within it.
    pub run: std::ops::Range<usize>,
    /// Forward flight: the airspeed is compared.
    pub forward: bool,
}

/// One output's model at the parameters: which state, with which bias and
/// scale (the parameters looked up once per series, not per sample).
#[derive(Debug, Clone, Copy)]
struct OutputModel {
    channel: Channel,
    bias: f64,
    scale: f64,
}

impl OutputModel {
    fn at(p: &CompatProblem<'_>, theta: &DVector<f64>, channel: Channel) -> Self {
        Self {
            channel,
            bias: p.value(theta, CompatParam::Bias(channel), 0.0),
            scale: p.value(theta, CompatParam::Scale(channel), 1.0),
        }
    }

    /// The output at a reconstructed state.
    #[inline]
    fn value(&self, x: &Kin) -> f64 {
        let v = match self.channel {
            Channel::Phi => x[PHI],
            Channel::Theta => x[THETA],
            Channel::Psi => x[PSI],
            Channel::Airspeed => kinematics::airspeed(x),
            Channel::ClimbRate => kinematics::climb_rate(x),
            _ => x[H],
        };
        self.scale * v + self.bias
    }
}

/// What a parameter's change moves (see `CompatProblem::reach`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Reach {
    Inputs,
    States,
    Outputs,
}

/// One segment's rows of one output.
#[derive(Debug, Clone)]
struct Rows {
    segment: usize,
    output: usize,
    /// Samples (offsets into the segment).
    samples: Vec<usize>,
    first_row: usize,
}

/// A topic whose channels share a delay.
#[derive(Debug, Clone, PartialEq)]
pub struct Topic {
    pub name: String,
    pub channels: Vec<Channel>,
    /// The rates' topic: the time reference.
    pub reference: bool,
}

/// The check's problem.
pub struct CompatProblem<'a> {
    pub record: &'a FlightRecord,
    pub segments: Vec<Segment>,
    pub params: Vec<Param>,
    pub topics: Vec<Topic>,
    /// The outputs the record has (indices into [`OUTPUTS`] order: the row
    /// channels).
    pub outputs: Vec<Channel>,
    rows: Vec<Rows>,
    pub n_rows: usize,
    pub g_ft_s2: f64,
    /// Each output through the inputs' kernel, over the record (`outputs`
    /// order): it does not move with the parameters.
    smoothed: Vec<Vec<f64>>,
    /// Each input the same, unshifted (what a topic without delay reads).
    smoothed_inputs: Vec<(Channel, Vec<f64>)>,
    /// The record's samples per integration step (the kinematics are flown at
    /// about [`INTEGRATION_DT_S`]; their inputs, through the kernel, hold
    /// nothing above 10 Hz).
    pub step: usize,
}

/// The topic a channel was read from: the MCAP topic its source names, else
/// the convention's topic for it (a CSV's columns).
pub fn topic_of(record: &FlightRecord, ch: Channel) -> String {
    record
        .provenance
        .channels
        .get(&ch)
        .and_then(|p| p.source.split(" field ").next().filter(|t| t.starts_with('/')).map(str::to_string))
        .unwrap_or_else(|| ch.topic().to_string())
}

/// Width (1 sigma, samples) of the Gaussian kernel the inputs are read through.
const KERNEL_SIGMA: f64 = 1.5;
/// Its half-width, samples.
const KERNEL_HALF: isize = 5;

/// `count` consecutive samples of `v` (the record's series), the first at the
/// fractional sample `x` of `run`, each through a Gaussian kernel of
/// [`KERNEL_SIGMA`] samples, within the samples `run`.  A noisy input read at a
/// shifted time by linear interpolation averages its two neighbours in a
/// proportion that depends on the shift, and so has less noise halfway between
/// samples: a delay would be fitted to smooth the noise.  Through a kernel
/// wider than a sample the noise is the same at every shift (to 1e-3), and the
/// kernel, symmetric, delays nothing.  Every input and every measured output is
/// read through it, so that the kinematics hold between the filtered signals
/// (a filter on the inputs alone attenuates their content by 0.4 % at 1 Hz,
/// which a scale factor would take up).
/// (The shift is the same for every sample: the kernel's weights are
/// computed once.)
fn smooth_range(v: &[f64], x: f64, count: usize, run: &std::ops::Range<usize>) -> Vec<f64> {
    let base = x.floor();
    let frac = x - base;
    let base = base as isize;
    let weights: Vec<f64> = (-KERNEL_HALF..=KERNEL_HALF + 1)
        .map(|i| {
            let d = (i as f64 - frac) / KERNEL_SIGMA;
            (-0.5 * d * d).exp()
        })
        .collect();
    let total: f64 = weights.iter().sum();
    let len = (run.end - run.start) as isize;
    let series = &v[run.start..run.end];
    (0..count as isize)
        .map(|k| {
            let first = base + k - KERNEL_HALF;
            let last = base + k + KERNEL_HALF + 1;
            if first >= 0 && last < len {
                // (inside the run: every weight counts)
                let window = &series[first as usize..=last as usize];
                let s: f64 = window.iter().zip(&weights).map(|(v, w)| v * w).sum();
                if s.is_finite() {
                    return s / total;
                }
            }
            let (mut sum, mut wsum) = (0.0, 0.0);
            for (j, w) in weights.iter().enumerate() {
                let i = first + j as isize;
                if i < 0 || i >= len {
                    continue;
                }
                let value = series[i as usize];
                if value.is_finite() {
                    sum += w * value;
                    wsum += w;
                }
            }
            if wsum > 0.0 { sum / wsum } else { f64::NAN }
        })
        .collect()
}

/// The state of `xs` (one per sample of a segment) at fractional sample `x`,
/// by linear interpolation (held at the ends): the reconstruction is smooth.
pub fn state_at(xs: &[Kin], x: f64) -> Kin {
    let last = xs.len().saturating_sub(1);
    let x = x.clamp(0.0, last as f64);
    let i = (x.floor() as usize).min(last.saturating_sub(1));
    let f = x - i as f64;
    if last == 0 {
        return xs[0];
    }
    std::array::from_fn(|j| xs[i][j] + f * (xs[i + 1][j] - xs[i][j]))
}

impl<'a> CompatProblem<'a> {
    /// The problem of `record`: its data runs cut into segments of at most
    /// [`MAX_SEGMENT_S`], the parameters of every channel it has (at their
    /// nominal values: scale 1, bias and delay 0), each segment's initial state
    /// from the measurements at its start, and the lever arm `lever_ft` to start
    /// from.  Without `compare_airspeed` the airspeed is no output (it still
    /// tells the forward segments and their initial speed, and its topic's
    /// delay is still its topic's).  `None` when the record has no rates or no
    /// attitudes.
    // Long: Every segment's channels and index tables in one pass over the record; each table refers to the others' positions.
    #[allow(clippy::too_many_lines)]
    pub fn new(record: &'a FlightRecord, lever_ft: [f64; 3], g_ft_s2: f64, compare_airspeed: bool) -> Option<Self> {
        if RATES.iter().any(|c| !record.channels.contains_key(c))
            || [Channel::Phi, Channel::Theta].iter().any(|c| !record.channels.contains_key(c))
        {
            return None;
        }
        let dt = record.dt_s;
        let max_len = (MAX_SEGMENT_S / dt).round().max(10.0) as usize;
        let airspeed = record.channel(Channel::Airspeed);
        let mut segments = Vec::new();
        for run in &record.runs {
            let n = run.end - run.start;
            let pieces = n.div_ceil(max_len).max(1);
            let len = n.div_ceil(pieces);
            for k in 0..pieces {
                let start = run.start + k * len;
                let end = (start + len).min(run.end);
                if end <= start + 2 * DIFF_HALF + 2 {
                    continue;
                }
                let forward = airspeed.is_some_and(|a| {
                    let (s, c) =
                        a[start..end].iter().filter(|v| v.is_finite()).fold((0.0, 0), |(s, c), v| (s + v, c + 1));
                    c > 0 && s / c as f64 > MIN_AIRSPEED_KT * FT_S_PER_KT
                });
                segments.push(Segment { start, end, run: run.clone(), forward });
            }
        }
        if segments.is_empty() {
            return None;
        }
        let outputs: Vec<Channel> = OUTPUTS
            .iter()
            .copied()
            .filter(|&c| record.channels.contains_key(&c) && (compare_airspeed || c != Channel::Airspeed))
            // (without air data the forward speed is unknown, and the climb
            // rate's and height's reconstruction needs it: in forward flight a
            // pitch change tilts the speed into the climb)
            .filter(|&c| airspeed.is_some() || !matches!(c, Channel::ClimbRate | Channel::Altitude))
            .collect();
        // Topics: the rates' first (the reference), then the others' in order.
        let mut topics: Vec<Topic> = Vec::new();
        let channels: Vec<Channel> =
            RATES.iter().chain(&FORCES).chain(&OUTPUTS).copied().filter(|c| record.channels.contains_key(c)).collect();
        for &ch in &channels {
            let name = topic_of(record, ch);
            match topics.iter_mut().find(|t| t.name == name) {
                Some(t) => {
                    if !t.channels.contains(&ch) {
                        t.channels.push(ch);
                    }
                }
                None => topics.push(Topic { name, channels: vec![ch], reference: RATES.contains(&ch) }),
            }
        }
        let mut params = Vec::new();
        let sensor = |kind, initial, lower, upper, scale, step| Param { kind, initial, lower, upper, scale, step };
        for &c in &RATES {
            params.push(sensor(CompatParam::Bias(c), 0.0, -0.2, 0.2, 0.01, 1e-5));
            params.push(sensor(CompatParam::Scale(c), 1.0, 0.5, 2.0, 0.05, 1e-4));
        }
        for &c in FORCES.iter().filter(|c| record.channels.contains_key(c)) {
            params.push(sensor(CompatParam::Bias(c), 0.0, -10.0, 10.0, 0.5, 1e-4));
            params.push(sensor(CompatParam::Scale(c), 1.0, 0.5, 2.0, 0.05, 1e-4));
        }
        // An attitude's bias is, in each segment, its initial attitude's; but
        // the Euler kinematics couple the bank and pitch into the other rates'
        // integrals (θ̇ = q cos φ − r sin φ), so a biased bank reads as a
        // cross-coupling the rates' scales would take up: they are estimated
        // (the heading's offset couples into nothing).
        for c in [Channel::Phi, Channel::Theta] {
            params.push(sensor(CompatParam::Bias(c), 0.0, -0.2, 0.2, 0.01, 1e-5));
        }
        if outputs.contains(&Channel::Airspeed) {
            params.push(sensor(CompatParam::Scale(Channel::Airspeed), 1.0, 0.5, 2.0, 0.05, 1e-4));
        }
        if outputs.contains(&Channel::ClimbRate) {
            params.push(sensor(CompatParam::Bias(Channel::ClimbRate), 0.0, -20.0, 20.0, 1.0, 1e-3));
        }
        for (i, t) in topics.iter().enumerate() {
            if !t.reference {
                params.push(sensor(CompatParam::Delay { topic: i }, 0.0, -MAX_DELAY_S, MAX_DELAY_S, 0.05, 2e-3));
            }
        }
        if FORCES.iter().all(|c| record.channels.contains_key(c)) {
            for (axis, &start) in lever_ft.iter().enumerate() {
                params.push(sensor(CompatParam::Lever { axis }, start, -30.0, 30.0, 1.0, 1e-2));
            }
        }
        // Each segment's initial state from the measurements at its start.
        let first = |ch: Channel, k: usize| record.channel(ch).map_or(f64::NAN, |v| v[k]);
        for (si, s) in segments.iter().enumerate() {
            let k = s.start;
            let (phi, theta) = (first(Channel::Phi, k), first(Channel::Theta, k));
            let psi = first(Channel::Psi, k);
            let v0 = if s.forward { first(Channel::Airspeed, k) } else { 0.0 };
            let climb = first(Channel::ClimbRate, k);
            let climb = if climb.is_finite() { climb } else { 0.0 };
            let (phi, theta) = (if phi.is_finite() { phi } else { 0.0 }, if theta.is_finite() { theta } else { 0.0 });
            let u0 = if v0.is_finite() { v0 * theta.cos() } else { 0.0 };
            let w0 = (u0 * theta.sin() - climb) / (theta.cos() * phi.cos());
            let h0 = first(Channel::Altitude, k);
            let init: Kin = [
                phi,
                theta,
                if psi.is_finite() { psi } else { 0.0 },
                u0,
                0.0,
                w0,
                if h0.is_finite() { h0 } else { 0.0 },
            ];
            for (state, &v) in init.iter().enumerate() {
                let (lo, hi, scale, step) = match state {
                    PHI | THETA => (-1.5, 1.5, 0.05, 1e-5),
                    PSI => (v - 7.0, v + 7.0, 0.05, 1e-5),
                    // (in hover the airspeed is not compared and the ground speed
                    // not measured: the horizontal speeds, seen only through
                    // their weak share of the climb rate, drifted to their
                    // bounds; they are held at rest)
                    U | V if !s.forward => (v, v, 5.0, 1e-3),
                    U | V | W => (-400.0, 400.0, 5.0, 1e-3),
                    _ => (v - 5000.0, v + 5000.0, 10.0, 1e-2),
                };
                params.push(Param {
                    kind: CompatParam::Initial { segment: si, state },
                    initial: v,
                    lower: lo,
                    upper: hi,
                    scale,
                    step,
                });
            }
        }
        // Rows: each output's samples at its sensor's own rate, where measured.
        let mut rows = Vec::new();
        let mut n_rows = 0;
        for (si, s) in segments.iter().enumerate() {
            for (oi, &ch) in outputs.iter().enumerate() {
                if ch == Channel::Airspeed && !s.forward {
                    continue;
                }
                let Some(z) = record.channel(ch) else { continue };
                let rate = record.provenance.channels.get(&ch).map_or(0.0, |p| p.rate_hz);
                let stride = if rate > 0.0 { ((1.0 / dt) / rate).round().max(1.0) as usize } else { 1 };
                let samples: Vec<usize> =
                    (0..s.end - s.start).step_by(stride).filter(|&k| z[s.start + k].is_finite()).collect();
                if samples.is_empty() {
                    continue;
                }
                let len = samples.len();
                rows.push(Rows { segment: si, output: oi, samples, first_row: n_rows });
                n_rows += len;
            }
        }
        let through_kernel = |c: Channel| {
            let z = record.channel(c).unwrap_or(&[]);
            let mut out = vec![f64::NAN; z.len()];
            for run in &record.runs {
                let s = smooth_range(z, 0.0, run.end - run.start, run);
                out[run.clone()].copy_from_slice(&s);
            }
            out
        };
        let smoothed = outputs.iter().map(|&c| through_kernel(c)).collect();
        let smoothed_inputs = RATES
            .iter()
            .chain(&FORCES)
            .filter(|c| record.channels.contains_key(c))
            .map(|&c| (c, through_kernel(c)))
            .collect();
        let step = ((INTEGRATION_DT_S / dt).round() as usize).max(1);
        Some(Self { record, segments, params, topics, outputs, rows, n_rows, g_ft_s2, smoothed, smoothed_inputs, step })
    }

    /// The starting parameter vector.
    pub fn initial(&self) -> DVector<f64> {
        DVector::from_iterator(self.params.len(), self.params.iter().map(|p| p.initial))
    }

    /// The value of parameter `kind` at `theta`, or `default` where the problem
    /// has none.
    fn value(&self, theta: &DVector<f64>, kind: CompatParam, default: f64) -> f64 {
        self.params.iter().position(|p| p.kind == kind).map_or(default, |i| theta[i])
    }

    /// The delay of `ch`'s topic at `theta`, s (0 for the reference).
    pub fn delay_of(&self, theta: &DVector<f64>, ch: Channel) -> f64 {
        self.topics
            .iter()
            .position(|t| t.channels.contains(&ch))
            .map_or(0.0, |topic| self.value(theta, CompatParam::Delay { topic }, 0.0))
    }

    /// Input `ch` as true at the samples of segment `seg`: the measurement at
    /// the shifted time (through the kernel of [`smooth_range`]), less the bias,
    /// over the scale.
    pub fn corrected(&self, theta: &DVector<f64>, ch: Channel, seg: &Segment) -> Vec<f64> {
        let Some(v) = self.record.channel(ch) else { return vec![f64::NAN; seg.end - seg.start] };
        let tau = self.delay_of(theta, ch);
        let b = self.value(theta, CompatParam::Bias(ch), 0.0);
        let s = self.value(theta, CompatParam::Scale(ch), 1.0);
        if tau == 0.0
            && let Some(z) = self.smoothed_inputs.iter().find(|(c, _)| *c == ch).map(|(_, z)| z)
        {
            return z[seg.start..seg.end].iter().map(|m| (m - b) / s).collect();
        }
        let x = (seg.start - seg.run.start) as f64 + tau / self.record.dt_s;
        smooth_range(v, x, seg.end - seg.start, &seg.run).into_iter().map(|m| (m - b) / s).collect()
    }

    /// The kinematics' inputs over segment `si` at `theta`.
    pub fn inputs(&self, theta: &DVector<f64>, si: usize) -> Vec<KinInputs> {
        let seg = &self.segments[si];
        let n = seg.end - seg.start;
        let rates: Vec<Vec<f64>> = RATES.iter().map(|&c| self.corrected(theta, c, seg)).collect();
        let forces: Vec<Vec<f64>> = FORCES
            .iter()
            .map(|&c| if self.record.channels.contains_key(&c) { self.corrected(theta, c, seg) } else { vec![0.0; n] })
            .collect();
        let lever: [f64; 3] = std::array::from_fn(|a| self.value(theta, CompatParam::Lever { axis: a }, 0.0));
        let with_lever = lever.iter().any(|v| *v != 0.0);
        let dt = self.record.dt_s;
        (0..n)
            .step_by(self.step)
            .map(|k| {
                let w: [f64; 3] = std::array::from_fn(|a| rates[a][k]);
                let f_s: [f64; 3] = std::array::from_fn(|a| forces[a][k]);
                let force = if with_lever {
                    let (lo, hi) = (k.saturating_sub(DIFF_HALF), (k + DIFF_HALF).min(n - 1));
                    let span = (hi - lo) as f64 * dt;
                    let w_dot: [f64; 3] = std::array::from_fn(|a| (rates[a][hi] - rates[a][lo]) / span);
                    kinematics::force_at_cg(f_s, w, w_dot, lever)
                } else {
                    f_s
                };
                KinInputs { rates: w, force }
            })
            .collect()
    }

    /// The inputs at `x` from those at `theta`, `inputs0`, where `x` differs
    /// only in parameter `j`, an input channel's bias or scale: corrected =
    /// (smoothed − bias) / scale is affine in the smoothed measurement, so the
    /// one channel is rescaled in place of reading every channel again.
    /// `None` where that does not hold (a rate with a lever arm: the force's
    /// correction takes the rates too).
    fn affine_inputs(
        &self,
        theta: &DVector<f64>,
        x: &DVector<f64>,
        j: usize,
        inputs0: &[KinInputs],
    ) -> Option<Vec<KinInputs>> {
        let (c, is_bias) = match self.params[j].kind {
            CompatParam::Bias(c) => (c, true),
            CompatParam::Scale(c) => (c, false),
            _ => return None,
        };
        let (slot, rate) = match (RATES.iter().position(|r| *r == c), FORCES.iter().position(|f| *f == c)) {
            (Some(i), _) => (i, true),
            (_, Some(i)) => (i, false),
            _ => return None,
        };
        let lever = (0..3).any(|a| self.value(theta, CompatParam::Lever { axis: a }, 0.0) != 0.0);
        if rate && lever {
            return None;
        }
        let (b0, s0) = (self.value(theta, CompatParam::Bias(c), 0.0), self.value(theta, CompatParam::Scale(c), 1.0));
        let (b1, s1) = if is_bias { (x[j], s0) } else { (b0, x[j]) };
        let map = |v: f64| (v * s0 + b0 - b1) / s1;
        Some(
            inputs0
                .iter()
                .map(|u| {
                    let mut u = *u;
                    if rate {
                        u.rates[slot] = map(u.rates[slot]);
                    } else {
                        u.force[slot] = map(u.force[slot]);
                    }
                    u
                })
                .collect(),
        )
    }

    /// The reconstructed states of segment `si` at `theta`.
    pub fn states(&self, theta: &DVector<f64>, si: usize) -> Vec<Kin> {
        self.states_with(theta, si, &self.inputs(theta, si))
    }

    /// [`Self::states`] with the segment's inputs given.
    pub fn states_with(&self, theta: &DVector<f64>, si: usize, inputs: &[KinInputs]) -> Vec<Kin> {
        let x0: Kin = std::array::from_fn(|state| self.value(theta, CompatParam::Initial { segment: si, state }, 0.0));
        kinematics::integrate(x0, inputs, self.record.dt_s * self.step as f64, self.g_ft_s2)
    }

    /// What a change of parameter `j` moves: the inputs (and so the states),
    /// the states alone (an initial state), or the outputs alone (an output's
    /// bias, scale or topic delay).
    fn reach(&self, j: usize) -> Reach {
        match self.params[j].kind {
            CompatParam::Initial { .. } => Reach::States,
            CompatParam::Bias(c) | CompatParam::Scale(c) if OUTPUTS.contains(&c) => Reach::Outputs,
            CompatParam::Delay { topic } if self.topics[topic].channels.iter().all(|c| OUTPUTS.contains(c)) => {
                Reach::Outputs
            }
            _ => Reach::Inputs,
        }
    }

    /// Whether parameter `j` moves output `ch`: an output's own error moves it
    /// alone, a translational state or error (a specific force's, the lever
    /// arm, an initial speed or height) only the air data, the rates' errors
    /// and the initial attitudes everything.
    fn moves(&self, j: usize, ch: Channel) -> bool {
        let translational = matches!(ch, Channel::Airspeed | Channel::ClimbRate | Channel::Altitude);
        match self.params[j].kind {
            CompatParam::Bias(c) | CompatParam::Scale(c) if OUTPUTS.contains(&c) => c == ch,
            CompatParam::Bias(c) | CompatParam::Scale(c) if FORCES.contains(&c) => translational,
            CompatParam::Bias(_) | CompatParam::Scale(_) => true,
            CompatParam::Delay { topic } => {
                let channels = &self.topics[topic].channels;
                if channels.iter().all(|c| OUTPUTS.contains(c)) {
                    channels.contains(&ch)
                } else if channels.iter().all(|c| FORCES.contains(c) || OUTPUTS.contains(c)) {
                    translational || channels.contains(&ch)
                } else {
                    true
                }
            }
            CompatParam::Lever { .. } => translational,
            CompatParam::Initial { state, .. } => state <= PSI || translational,
        }
    }

    /// The residuals of segment `si`'s rows at `theta`: (first row, values).
    fn segment_residuals(&self, theta: &DVector<f64>, si: usize) -> Vec<(usize, Vec<f64>)> {
        self.residuals_from(theta, si, &self.states(theta, si))
    }

    /// The output `ch` of a reconstructed state `x` at `theta`, as its
    /// instrument would read it (before its delay).
    pub fn output(&self, theta: &DVector<f64>, ch: Channel, x: &Kin) -> f64 {
        OutputModel::at(self, theta, ch).value(x)
    }

    /// Segment `si`'s residuals at `theta` from its reconstructed states `xs`.
    pub fn residuals_from(&self, theta: &DVector<f64>, si: usize, xs: &[Kin]) -> Vec<(usize, Vec<f64>)> {
        self.residuals_of(theta, si, xs, |_| true)
    }

    /// The same, of the outputs (indices into `outputs`) that `which` takes.
    fn residuals_of(
        &self,
        theta: &DVector<f64>,
        si: usize,
        xs: &[Kin],
        which: impl Fn(usize) -> bool,
    ) -> Vec<(usize, Vec<f64>)> {
        let seg = &self.segments[si];
        let per_step = 1.0 / self.step as f64;
        let last = xs.len().saturating_sub(1);
        self.rows
            .iter()
            .filter(|r| r.segment == si && which(r.output))
            .map(|r| {
                let ch = self.outputs[r.output];
                let out = OutputModel::at(self, theta, ch);
                // (measured(t) = true(t − delay): each measurement against the
                // reconstruction a delay earlier)
                let shift = self.delay_of(theta, ch) / self.record.dt_s;
                let measured = &self.smoothed[r.output];
                let v = r
                    .samples
                    .iter()
                    .map(|&k| {
                        // (the measurement through the inputs' kernel: what the
                        // reconstruction, flown from filtered inputs, can match)
                        let x = ((k as f64 - shift) * per_step).clamp(0.0, last as f64);
                        let i = (x.floor() as usize).min(last.saturating_sub(1));
                        let f = x - i as f64;
                        let predicted = if last == 0 {
                            out.value(&xs[0])
                        } else {
                            let (a, b) = (out.value(&xs[i]), out.value(&xs[i + 1]));
                            a + f * (b - a)
                        };
                        let d = measured[seg.start + k] - predicted;
                        if ch == Channel::Psi {
                            (d + std::f64::consts::PI).rem_euclid(std::f64::consts::TAU) - std::f64::consts::PI
                        } else {
                            d
                        }
                    })
                    .collect();
                (r.first_row, v)
            })
            .collect()
    }

    /// Each row's output channel (index into `outputs`).
    pub fn row_channels(&self) -> Vec<Option<usize>> {
        let mut v = vec![None; self.n_rows];
        for r in &self.rows {
            for i in 0..r.samples.len() {
                v[r.first_row + i] = Some(r.output);
            }
        }
        v
    }

    /// Each row's (segment, sample offset), for the colored-residual bounds.
    pub fn row_samples(&self) -> Vec<(usize, usize)> {
        let mut v = vec![(0, 0); self.n_rows];
        for r in &self.rows {
            for (i, &k) in r.samples.iter().enumerate() {
                v[r.first_row + i] = (r.segment, k);
            }
        }
        v
    }

    /// The parameters that move segment `si`.
    pub fn segment_params(&self, si: usize) -> Vec<usize> {
        self.params
            .iter()
            .enumerate()
            .filter(|(_, p)| match p.kind {
                CompatParam::Initial { segment, .. } => segment == si,
                _ => true,
            })
            .map(|(j, _)| j)
            .collect()
    }

    /// The rows of segment `si`: (first, count).
    fn segment_rows(&self, si: usize) -> (usize, usize) {
        let mine: Vec<&Rows> = self.rows.iter().filter(|r| r.segment == si).collect();
        let first = mine.iter().map(|r| r.first_row).min().unwrap_or(0);
        let end = mine.iter().map(|r| r.first_row + r.samples.len()).max().unwrap_or(first);
        (first, end - first)
    }
}

/// Why the check's solve failed.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum CompatFailure {
    #[error(transparent)]
    Solve(#[from] SolveError),
    #[error("the kinematics left every physical value (a record with no steady segment?)")]
    Unphysical,
}

impl LeastSquaresProblem for CompatProblem<'_> {
    type Error = CompatFailure;

    fn bounds(&self) -> (DVector<f64>, DVector<f64>) {
        let p = &self.params;
        (
            DVector::from_iterator(p.len(), p.iter().map(|p| p.lower)),
            DVector::from_iterator(p.len(), p.iter().map(|p| p.upper)),
        )
    }

    fn scales(&self) -> DVector<f64> {
        DVector::from_iterator(self.params.len(), self.params.iter().map(|p| p.scale))
    }

    fn step_tested(&self) -> Vec<bool> {
        self.params.iter().map(|p| p.kind.is_sensor()).collect()
    }

    fn residuals(&self, theta: &DVector<f64>) -> Result<DVector<f64>, CompatFailure> {
        let parts: Vec<Vec<(usize, Vec<f64>)>> =
            (0..self.segments.len()).into_par_iter().map(|si| self.segment_residuals(theta, si)).collect();
        let mut r = DVector::zeros(self.n_rows);
        for (first, v) in parts.into_iter().flatten() {
            r.rows_mut(first, v.len()).copy_from_slice(&v);
        }
        if r.iter().any(|v| !v.is_finite()) {
            return Err(CompatFailure::Unphysical);
        }
        Ok(r)
    }

    /// Finite differences per segment, in parallel: a sensor error moves every
    /// segment, an initial state its own.
    fn sensitivities(&self, theta: &DVector<f64>, difference: Difference) -> Result<BlockJacobian, CompatFailure> {
        let blocks: Vec<JacBlock> = (0..self.segments.len())
            .into_par_iter()
            .map(|si| {
                let cols = self.segment_params(si);
                let (first_row, n_rows) = self.segment_rows(si);
                // (the inputs and states at `theta`, shared by the columns that
                // do not move them)
                let inputs0 = self.inputs(theta, si);
                let states0 = self.states_with(theta, si, &inputs0);
                // (a column's residuals of the outputs it moves; the others' rows
                // stay those at `theta`, their differences zero)
                let r0 = {
                    let mut v = vec![0.0; n_rows];
                    for (first, part) in self.residuals_from(theta, si, &states0) {
                        v[first - first_row..first - first_row + part.len()].copy_from_slice(&part);
                    }
                    v
                };
                let flat_of = |x: &DVector<f64>, xs: &[Kin], j: usize| -> Vec<f64> {
                    let mut v = r0.clone();
                    for (first, part) in self.residuals_of(x, si, xs, |o| self.moves(j, self.outputs[o])) {
                        v[first - first_row..first - first_row + part.len()].copy_from_slice(&part);
                    }
                    v
                };
                let mut j = DMatrix::zeros(n_rows, cols.len());
                for (c, &p) in cols.iter().enumerate() {
                    let par = &self.params[p];
                    let reach = self.reach(p);
                    let flat = |x: &DVector<f64>| -> Vec<f64> {
                        match reach {
                            Reach::Outputs => flat_of(x, &states0, p),
                            Reach::States => flat_of(x, &self.states_with(x, si, &inputs0), p),
                            Reach::Inputs => match self.affine_inputs(theta, x, p, &inputs0) {
                                Some(inputs) => flat_of(x, &self.states_with(x, si, &inputs), p),
                                None => flat_of(x, &self.states(x, si), p),
                            },
                        }
                    };
                    let h = par.step;
                    let (mut hi, mut lo) = (theta.clone(), theta.clone());
                    hi[p] = (theta[p] + h).min(par.upper);
                    lo[p] = (theta[p] - h).max(par.lower);
                    if hi[p] == theta[p] && lo[p] == theta[p] {
                        // (held: no room between its bounds, the column stays zero)
                        continue;
                    }
                    let (rh, rl, span) = match difference {
                        Difference::Central if hi[p] > theta[p] && lo[p] < theta[p] => {
                            (flat(&hi), flat(&lo), hi[p] - lo[p])
                        }
                        _ if hi[p] > theta[p] => (flat(&hi), r0.clone(), hi[p] - theta[p]),
                        _ => (r0.clone(), flat(&lo), theta[p] - lo[p]),
                    };
                    if span <= 0.0 {
                        continue;
                    }
                    // dy/dθ = −∂r/∂θ
                    for i in 0..n_rows {
                        j[(i, c)] = -(rh[i] - rl[i]) / span;
                    }
                }
                JacBlock { maneuver: si, first_row, cols, j }
            })
            .collect();
        Ok(BlockJacobian { n_params: self.params.len(), blocks, priors: Vec::new() })
    }
}
