//! Finding the maneuvers in a flight record: trim segments, the designed input
//! that follows each (which control, shape, amplitude, start, hold time) and the
//! flight condition.
//!
//! Detection, per data run, test point after test point:
//! 1. the reference of each control is its median over the test point's first
//!    second (test points start from trim);
//! 2. an input starts where one control first leaves its reference by more than
//!    its threshold (0.15 in, collective 0.1 in) and stays out for 0.1 s; its
//!    onset is traced back to where the deviation was within the trim's scatter;
//! 3. the shape comes from the sequence of plateaus of the deviation: one plateau is
//!    a step (its length is the hold time, until the pilot moves it back), two of
//!    opposite sign and like length a doublet, four alternating in lengths 3:2:1:1
//!    a 3-2-1-1 (plateaus level about their median or about a line that moves
//!    little, as a held pulse sags); a frequency sweep is told by its half-cycles (of the
//!    deviation, else of the deviation less its 10 s moving average: the trim
//!    may drift in a minute of sweeping), read over as much as [`SWEEP_MAX_S`] of the run (see
//!    [`sweep_in`]): a sweep's window
//!    runs to the end of its last cycle, other windows end at most 20 s after
//!    the onset.  The deviation is measured from the trim reference, from
//!    where the control sat in the half second before the onset, from the test
//!    point's first second, or about the middle of its first two pulses, the
//!    one that shows most of a design (a pilot flies a doublet about the trim or
//!    about where the hand has wandered since);
//! 4. the pilot's hand is not an input: an excursion that takes longer than
//!    [`DESIGNED_RISE_S`] to pass the threshold (the trim drifting, in a heavy
//!    hover holding heading) or that shows no design (no level plateau: the hand
//!    holding a hover in turbulence) is passed over, the references taken again
//!    where it passed, and the search goes on; and a designed input twice the
//!    size (in thresholds) on another control within [`RIVAL_S`] of a level
//!    correction is the test point's;
//! 5. the condition is the mean airspeed over the trim segment: below 20 kt a hover,
//!    else the speed rounded to 10 kt ("60kt"); a condition that only
//!    turbulence's scatter made (fewer points than a neighbour 10 kt away,
//!    each within [`CONDITION_SCATTER_KT`] of its mean) is the neighbour's.
//!
//! `/maneuver` markers in the record, where present, replace the search over the
//! whole run: the input is found inside each marked window on the marker's axis
//! (a marker marks the test point, not the input), the condition is the
//! marker's, and the shape and amplitude are measured as above.

use serde::Serialize;

use crate::record::FlightRecord;
use crate::record::channels::Channel;
pub use crate::record::condition::{Condition, HOVER_BELOW_KT, nominal_airspeed_ft_s};
use crate::state::Axis;

/// Shape of a detected input.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Shape {
    Step,
    Doublet,
    #[serde(rename = "3211")]
    Multistep3211,
    /// A frequency sweep: oscillation whose frequency rises from well below
    /// 0.5 Hz to 1 Hz or more.
    Sweep,
    /// A pulse train that is none of the above.
    Other,
}

impl Shape {
    pub fn name(self) -> &'static str {
        match self {
            Shape::Step => "step",
            Shape::Doublet => "doublet",
            Shape::Multistep3211 => "3211",
            Shape::Sweep => "sweep",
            Shape::Other => "other",
        }
    }
}

/// The output a maneuver on `axis` is judged on first: the response to its input.
pub fn defining_output(axis: Axis) -> Channel {
    match axis {
        Axis::Longitudinal => Channel::Q,
        Axis::Lateral => Channel::P,
        Axis::Pedal => Channel::R,
        Axis::Collective => Channel::Az,
    }
}

/// A maneuver found in a record.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Maneuver {
    pub name: String,
    pub axis: Axis,
    pub shape: Shape,
    /// Hover, or forward flight at the airspeed rounded to 10 kt (`60kt`).
    pub condition: Condition,
    /// Mean airspeed over the trim segment, ft/s (NaN without an airspeed channel).
    pub airspeed_ft_s: f64,
    /// Input onset, s (record clock).
    pub start_s: f64,
    /// End of the maneuver's window, s.
    pub end_s: f64,
    /// Signed amplitude of the input, in (first plateau's mean deviation for a step).
    pub amplitude_in: f64,
    /// Length of the first plateau (a step's hold time), s; a sweep's length.
    pub hold_s: f64,
    /// The steady segment before the input: (start, end), s.
    pub trim_start_s: f64,
    pub trim_end_s: f64,
    /// Index of the data run in the record.
    pub run: usize,
    /// True when the window came from a `/maneuver` marker.
    pub marked: bool,
}

fn threshold_in(axis: Axis) -> f64 {
    if axis == Axis::Collective { 0.1 } else { 0.15 }
}

/// The smallest input a marker's window is searched for: six standard
/// deviations of the control's trim (its sensor's noise and the pilot's
/// hand), never under this, in.
const MARKED_FLOOR_IN: f64 = 0.02;

/// The scale on the detector's thresholds for an input a marker names: six of
/// the trim samples' standard deviations (at least [`MARKED_FLOOR_IN`]) over
/// the axis' threshold.
fn marked_scale(trim: &[f64], axis: Axis) -> f64 {
    let w: Vec<f64> = trim.iter().copied().filter(|v| v.is_finite()).collect();
    if w.len() < 2 {
        return 1.0;
    }
    let mean = w.iter().sum::<f64>() / w.len() as f64;
    let sigma = (w.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / w.len() as f64).sqrt();
    ((6.0 * sigma).max(MARKED_FLOOR_IN) / threshold_in(axis)).min(1.0)
}

fn median(v: &mut [f64]) -> f64 {
    let v: &mut [f64] = v;
    if v.is_empty() {
        return f64::NAN;
    }
    let mid = v.len() / 2;
    v.select_nth_unstable_by(mid, f64::total_cmp);
    v[mid]
}

/// Plateaus of a deviation signal: (sign, start index, length) of each stretch
/// where |d| > half the first plateau's level.
fn plateaus(d: &[f64], level: f64) -> Vec<(f64, usize, usize)> {
    let mut out: Vec<(f64, usize, usize)> = Vec::new();
    let half = 0.5 * level.abs();
    let mut i = 0;
    while i < d.len() {
        if d[i].abs() > half {
            let s = d[i].signum();
            let start = i;
            while i < d.len() && d[i].abs() > half && d[i].signum() == s {
                i += 1;
            }
            out.push((s, start, i - start));
        } else {
            i += 1;
        }
    }
    out
}

/// Classify plateaus with alternating signs.  `flat[k]` tells whether plateau `k`
/// is a designed one: level over most of its length, as a pilot's held input is
/// (a recovery by feedback is a smooth curve, not a plateau).
fn classify(p: &[(f64, usize, usize)], flat: &[bool], dt: f64) -> Shape {
    let len = |k: usize| p[k].2 as f64 * dt;
    let alternating = |n: usize| (1..n).all(|k| p[k].0 != p[k - 1].0);
    let designed = |n: usize| flat.len() >= n && flat[..n].iter().all(|f| *f);
    let near = |a: f64, b: f64| a / b > 0.65 && a / b < 1.5;
    // Gaps between plateaus (through zero) are short in designed inputs.
    let contiguous = |n: usize| (1..n).all(|k| (p[k].1 - (p[k - 1].1 + p[k - 1].2)) as f64 * dt < 0.6);
    if p.len() >= 4 && alternating(4) && contiguous(4) && designed(4) {
        let u = len(3);
        if near(len(0), 3.0 * u) && near(len(1), 2.0 * u) && near(len(2), u) {
            return Shape::Multistep3211;
        }
    }
    if p.len() >= 2 && alternating(2) && contiguous(2) && designed(2) && near(len(0), len(1)) {
        return Shape::Doublet;
    }
    if !p.is_empty() && len(0) >= 0.8 {
        return Shape::Step;
    }
    Shape::Other
}

/// Whether a plateau of `d` is level: 80 % of it within 10 % of its median,
/// about its median or about its least-squares line where that line moves by
/// no more than a quarter of the median over the plateau (a pulse held while
/// the hand gives a little to the stick's load, or the pilot's own feedback
/// rides on it).  A recovery by feedback is a curve that no line follows, or
/// a line that moves further.
fn is_flat(d: &[f64]) -> bool {
    let mut v: Vec<f64> = d.iter().map(|x| x.abs()).collect();
    let m = median(&mut v);
    if m.is_nan() || m <= 0.0 {
        return false;
    }
    let within_of = |about: &dyn Fn(usize) -> f64| {
        d.iter().enumerate().filter(|(k, x)| (x.abs() - about(*k)).abs() <= 0.1 * m).count() as f64
            >= 0.8 * d.len() as f64
    };
    if within_of(&|_| m) {
        return true;
    }
    let n = d.len() as f64;
    if d.len() < 3 {
        return false;
    }
    let k_mean = (n - 1.0) / 2.0;
    let y_mean = d.iter().map(|x| x.abs()).sum::<f64>() / n;
    let (sxy, sxx) = d.iter().enumerate().fold((0.0, 0.0), |(sxy, sxx), (k, x)| {
        let dk = k as f64 - k_mean;
        (sxy + dk * (x.abs() - y_mean), sxx + dk * dk)
    });
    let slope = sxy / sxx;
    slope.is_finite() && (slope * (n - 1.0)).abs() <= 0.25 * m && within_of(&|k| y_mean + slope * (k as f64 - k_mean))
}

fn mean_finite(v: &[f64]) -> f64 {
    let (s, n) = v.iter().filter(|x| x.is_finite()).fold((0.0, 0usize), |(s, n), x| (s + x, n + 1));
    if n == 0 { f64::NAN } else { s / n as f64 }
}

/// The longest sweep the detector reads, s.
pub const SWEEP_MAX_S: f64 = 300.0;

/// A sweep found in a deviation signal.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SweepFound {
    /// Median peak deviation of its half-cycles, in (signed by the first).
    pub amplitude_in: f64,
    /// Samples from the onset to the end of its last half-cycle.
    pub len: usize,
}

/// Whether the deviation `d` of a control from its trim (sampled every `dt`,
/// from the input's onset) is a frequency sweep, and where it ends.
///
/// The half-cycles are the stretches between sign changes of `d` beyond a
/// hysteresis of `hysteresis_in` (half the detection threshold).  A sweep has at
/// least 12 of them; it starts slowly (the first two each longer than 1.5 s:
/// below 0.33 Hz) and ends fast (the median of the last five shorter than 0.5 s:
/// above 1 Hz), and its half-cycles shorten as it goes (of the pairs whose
/// lengths differ by more than two samples, 80 % have the later one shorter).  A doublet or 3-2-1-1 has too few
/// half-cycles; a pilot's wander or a recovery never reaches 1 Hz.
pub fn sweep_in(d: &[f64], dt: f64, hysteresis_in: f64) -> Option<SweepFound> {
    // (index of each sign change, peak |d| of the half-cycle that ended there)
    let mut sign = 0.0f64;
    let mut switches: Vec<usize> = Vec::new();
    let mut peaks: Vec<f64> = Vec::new();
    let mut peak = 0.0f64;
    let mut first_sign = 0.0;
    let mut last_active = 0;
    for (i, &v) in d.iter().enumerate() {
        if !v.is_finite() {
            continue;
        }
        if v.abs() > hysteresis_in {
            last_active = i;
        }
        let s = if v > hysteresis_in {
            1.0
        } else if v < -hysteresis_in {
            -1.0
        } else {
            0.0
        };
        if s != 0.0 && s != sign {
            if sign != 0.0 {
                peaks.push(peak);
            } else {
                first_sign = s;
            }
            switches.push(i);
            sign = s;
            peak = 0.0;
        }
        peak = peak.max(v.abs());
    }
    peaks.push(peak);
    if switches.len() < 13 {
        return None;
    }
    let half: Vec<f64> = switches.windows(2).map(|w| (w[1] - w[0]) as f64 * dt).collect();
    let n = half.len();
    let mut last5: Vec<f64> = half[n - 5..].to_vec();
    let slow_start = half[0] > 1.5 && half[1] > 1.5;
    let fast_end = median(&mut last5) < 0.5;
    if !(slow_start && fast_end) {
        return None;
    }
    // The half-cycles shorten as it goes: of the pairs that differ by more than
    // two samples, at least 80 % have the later one shorter.
    let (mut shorter, mut differ) = (0usize, 0usize);
    for i in 0..n {
        for j in i + 1..n {
            if (half[i] - half[j]).abs() > 2.0 * dt {
                differ += 1;
                shorter += usize::from(half[j] < half[i]);
            }
        }
    }
    let rising = differ > 0 && shorter as f64 >= 0.8 * differ as f64;
    if !rising {
        return None;
    }
    // The last half-cycle runs from the last switch about as long as the one
    // before it (what follows is the pilot's recovery), or to where the control
    // last leaves the hysteresis band, whichever comes first.
    let last_switch = switches[switches.len() - 1];
    let last_half = ((1.5 * half[n - 1] / dt).round() as usize).max(1);
    let len = (last_switch + last_half).min(last_active + 1).max(last_switch + 1).min(d.len());
    Some(SweepFound { amplitude_in: first_sign * median(&mut peaks), len })
}

/// `d` less its centred 10 s moving average: a sweep's cycles without the slow
/// drift of the trim a pilot lets through in a minute of sweeping.  Not
/// exactly: the average nulls multiples of 0.1 Hz only, so a cycle between
/// them comes out up to a fifth larger, and one below 0.1 Hz smaller; the
/// detector reads only the deviation's sign changes, which that leaves.
fn without_drift(d: &[f64], dt: f64) -> Vec<f64> {
    let half = ((5.0 / dt).round() as usize).max(1);
    let mut prefix = Vec::with_capacity(d.len() + 1);
    prefix.push(0.0);
    for v in d {
        prefix.push(prefix[prefix.len() - 1] + if v.is_finite() { *v } else { 0.0 });
    }
    (0..d.len())
        .map(|i| {
            let (a, b) = (i.saturating_sub(half), (i + half + 1).min(d.len()));
            d[i] - (prefix[b] - prefix[a]) / (b - a) as f64
        })
        .collect()
}

/// Measure the input on `axis` in `[i0, i1)` (deviation from `reference`), its
/// sweep's half-cycles told with `scale` times the axis' threshold: its shape,
/// amplitude (in), hold (s), and whether it looks designed (a step's plateau
/// level, as a pilot holds one; a doublet's, a 3-2-1-1's, a sweep).
fn measure(r: &FlightRecord, axis: Axis, i0: usize, i1: usize, reference: f64, scale: f64) -> (Shape, f64, f64, bool) {
    let x = r.channel(Channel::of_axis(axis)).unwrap_or(&[]);
    let d: Vec<f64> = x[i0..i1].iter().map(|v| v - reference).collect();
    let hysteresis = 0.5 * scale * threshold_in(axis);
    if let Some(sw) =
        sweep_in(&d, r.dt_s, hysteresis).or_else(|| sweep_in(&without_drift(&d, r.dt_s), r.dt_s, hysteresis))
    {
        return (Shape::Sweep, sw.amplitude_in, sw.len as f64 * r.dt_s, true);
    }
    // The level of the input is that of its first excursion (its first 0.5 s), not
    // the largest deviation, which may be the pilot's recovery.
    let first = ((0.5 / r.dt_s) as usize).clamp(1, d.len());
    let level = d[..first].iter().fold(0.0f64, |a, b| if b.abs() > a.abs() { *b } else { a });
    let p = plateaus(&d, level);
    if p.is_empty() {
        return (Shape::Other, level, 0.0, false);
    }
    // Plateaus of a designed input share the first one's level.
    let flat: Vec<bool> = p
        .iter()
        .map(|&(_, s, n)| {
            let seg = &d[s..s + n];
            let mut a: Vec<f64> = seg.iter().map(|x| x.abs()).collect();
            is_flat(seg) && (median(&mut a) / level.abs() - 1.0).abs() < 0.2
        })
        .collect();
    let shape = classify(&p, &flat, r.dt_s);
    let (_, s, n) = p[0];
    // Mean level of the first plateau, its ramps excluded.
    let core: Vec<f64> = d[s..s + n].to_vec();
    let amplitude = mean_finite(&core);
    // (a doublet's and a 3-2-1-1's plateaus are flat by their classification)
    let designed = match shape {
        Shape::Step => flat[0],
        Shape::Doublet | Shape::Multistep3211 | Shape::Sweep => true,
        Shape::Other => false,
    };
    (shape, amplitude, n as f64 * r.dt_s, designed)
}

/// Longest a designed input (a step, a pulse of a doublet or 3-2-1-1) takes
/// from its onset to pass the detector's threshold, s: a pilot's input is
/// abrupt by design; a trim that drifts there under the pilot's hand takes
/// seconds.
pub const DESIGNED_RISE_S: f64 = 0.5;

/// How long after the first control leaves its trim a larger designed input
/// on another control may start and be the test point's, s (the pilot's hand
/// holding a hover in turbulence moves the pedal before the input comes).
pub const RIVAL_S: f64 = 5.0;

/// Where the excursion of `axis` from `reference` that starts at `onset` passes
/// the detector's threshold, when it takes longer than [`DESIGNED_RISE_S`]
/// to get there (a drift of the trim, not a designed input); `None` for an
/// input that passes it sooner.
fn drift_of_trim(r: &FlightRecord, axis: Axis, onset: usize, end: usize, reference: f64) -> Option<usize> {
    let x = r.channel(Channel::of_axis(axis))?;
    let rise = ((DESIGNED_RISE_S / r.dt_s).round() as usize).max(1);
    let beyond = |i: &usize| (x[*i] - reference).abs() > threshold_in(axis);
    if (onset..(onset + rise).min(end)).any(|i| beyond(&i)) {
        return None;
    }
    Some((onset..end).find(beyond).unwrap_or(end.saturating_sub(1)).max(onset + 1))
}

/// The level midway between the first two plateaus of the input on `axis` in
/// `[i0, i1)` (deviation from `reference`), where they are of opposite sign
/// and it lies within a quarter of their size of `reference`.
fn pulse_centre(r: &FlightRecord, axis: Axis, i0: usize, i1: usize, reference: f64) -> Option<f64> {
    let x = r.channel(Channel::of_axis(axis))?;
    let d: Vec<f64> = x[i0..i1].iter().map(|v| v - reference).collect();
    let first = ((0.5 / r.dt_s) as usize).clamp(1, d.len());
    let level = d[..first].iter().fold(0.0f64, |a, b| if b.abs() > a.abs() { *b } else { a });
    let p = plateaus(&d, level);
    let [(s0, a0, n0), (s1, a1, n1), ..] = p[..] else { return None };
    if s0 == s1 {
        return None;
    }
    let level_of = |s: usize, n: usize| {
        let mut v: Vec<f64> = d[s..s + n].iter().copied().filter(|v| v.is_finite()).collect();
        median(&mut v)
    };
    let (l0, l1) = (level_of(a0, n0), level_of(a1, n1));
    // (an offset of a quarter of the pulses' size at most: a step's recovery,
    // the pilot's opposite input after it, is no second pulse)
    let offset = 0.5 * (l0 + l1);
    (offset.abs() <= 0.25 * 0.5 * (l0 - l1).abs()).then_some(reference + offset).filter(|c| c.is_finite())
}

fn index_of(r: &FlightRecord, t: f64) -> usize {
    r.t_s.partition_point(|&x| x < t)
}

/// An input found in a record.
struct Input {
    onset: usize,
    axis: Axis,
    /// The control's reference (its trim) before the input.
    reference: f64,
}

/// The first input on one of `axes` in the samples `scan` of a record: a sustained
/// excursion (0.1 s) beyond the axis' threshold from its reference, the median of
/// the trim samples `trim`; of several axes, the one that moves most in the next
/// 0.5 s.  Its onset is traced back to where the deviation is within the trim's
/// own scatter (three of its standard deviations, at least 0.3 thresholds), not
/// before `earliest`.  The thresholds are `scale` times the axes' own.
fn find_input(
    r: &FlightRecord,
    trim: std::ops::Range<usize>,
    scan: std::ops::Range<usize>,
    earliest: usize,
    axes: &[Axis],
    scale: f64,
) -> Option<Input> {
    let threshold_in = |a: Axis| scale * threshold_in(a);
    let dt = r.dt_s;
    let sustain = ((0.1 / dt).round() as usize).max(1);
    let control = |a: Axis| r.channel(Channel::of_axis(a)).unwrap_or(&[]);
    let refs: Vec<f64> = axes
        .iter()
        .map(|a| {
            let mut w: Vec<f64> = control(*a)[trim.clone()].iter().copied().filter(|v| v.is_finite()).collect();
            median(&mut w)
        })
        .collect();
    let last = scan.end.saturating_sub(sustain);
    let hit = (scan.start..last).find(|&i| {
        axes.iter()
            .enumerate()
            .any(|(k, a)| (i..i + sustain).all(|j| (control(*a)[j] - refs[k]).abs() > threshold_in(*a)))
    })?;
    // The axis that moves most in the next 0.5 s is the excited one.
    let look = (hit + (0.5 / dt) as usize).min(scan.end);
    let (k, axis) = axes
        .iter()
        .enumerate()
        .map(|(k, a)| {
            let dev = control(*a)[hit..look].iter().map(|v| (v - refs[k]).abs()).fold(0.0, f64::max) / threshold_in(*a);
            (k, *a, dev)
        })
        .max_by(|a, b| a.2.total_cmp(&b.2))
        .map(|(k, a, _)| (k, a))?;
    let x = control(axis);
    let window = &x[trim];
    let mean = window.iter().sum::<f64>() / window.len() as f64;
    let sigma = (window.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / window.len() as f64).sqrt();
    let floor = (3.0 * sigma).max(0.3 * threshold_in(axis));
    let mut onset = hit;
    while onset > earliest && (x[onset - 1] - refs[k]).abs() > floor {
        onset -= 1;
    }
    Some(Input { onset, axis, reference: refs[k] })
}

/// An input found and measured: where it starts and ends, its shape and size,
/// and whether it looks designed (a sweep, or plateaus a pilot holds).
#[derive(Debug, Clone, Copy)]
struct Candidate {
    onset: usize,
    axis: Axis,
    reference: f64,
    shape: Shape,
    amplitude: f64,
    hold: f64,
    end: usize,
    designed: bool,
}

impl Candidate {
    /// Measure `input` (in a data run ending at `run_end`, its test point from
    /// `cursor`): from its trim reference, from where the control sat in the
    /// half second (`half` samples) before the onset, and from the test point's
    /// first second, the one that shows most of a designed input ([`Self::rank`];
    /// of equals, the first): a pilot may fly a doublet about the trim or about
    /// where the hand has wandered since.  With `local_first` (after a drift,
    /// where the trim was taken again where the search took up) the half second
    /// before the onset comes first.
    fn measured(
        r: &FlightRecord,
        run_end: usize,
        cursor: usize,
        half: usize,
        local_first: bool,
        input: Input,
    ) -> Candidate {
        let Input { onset, axis, reference } = input;
        let x = r.channel(Channel::of_axis(axis)).unwrap_or(&[]);
        let median_of = |range: std::ops::Range<usize>| {
            let mut v: Vec<f64> = x[range].iter().copied().filter(|v| v.is_finite()).collect();
            if v.is_empty() { None } else { Some(median(&mut v)) }
        };
        let local = median_of(onset.saturating_sub(half).max(cursor)..onset.max(cursor + 1));
        let test_point = median_of(cursor..(cursor + 2 * half).min(onset.max(cursor + 1)));
        let mut refs = if local_first { vec![local, Some(reference)] } else { vec![Some(reference), local] };
        refs.push(test_point);
        let mut best: Option<Candidate> = None;
        let mut tried: Vec<f64> = Vec::new();
        for rf in refs.into_iter().flatten() {
            if tried.contains(&rf) {
                continue;
            }
            tried.push(rf);
            let c = Self::measured_from(r, run_end, onset, axis, rf);
            if best.is_none_or(|b| c.rank() > b.rank()) {
                best = Some(c);
            }
            if best.is_some_and(|b| b.rank() >= 2) {
                break;
            }
        }
        let mut best = best.unwrap_or_else(|| Self::measured_from(r, run_end, onset, axis, reference));
        // Pulses of alternating sign about a level none of those is (the pilot
        // flew them about where the hand sat a moment before): measured about
        // the middle of the first two.
        if best.rank() < 2
            && let Some(centre) = pulse_centre(r, axis, onset, best.end, best.reference)
        {
            let c = Self::measured_from(r, run_end, onset, axis, centre);
            if c.rank() >= 2 {
                best = c;
            }
        }
        best
    }

    /// How much of a designed input the measurement shows: a sweep, a
    /// 3-2-1-1 or a doublet (plateaus of alternating sign that share a level)
    /// 2, a step whose plateau is level 1, anything else 0.
    fn rank(&self) -> u8 {
        match (self.shape, self.designed) {
            (Shape::Sweep | Shape::Multistep3211 | Shape::Doublet, _) => 2,
            (Shape::Step, true) => 1,
            _ => 0,
        }
    }

    fn measured_from(r: &FlightRecord, run_end: usize, onset: usize, axis: Axis, reference: f64) -> Candidate {
        // The window ends at the run's end (one input per test point), at most
        // 20 s after the onset; a sweep's, where its last half-cycle ends (and
        // two seconds on, where the run has them).
        let dt = r.dt_s;
        let long_end = run_end.min(onset + (SWEEP_MAX_S / dt) as usize);
        let (shape, amplitude, hold, end, designed) = match measure(r, axis, onset, long_end, reference, 1.0) {
            (Shape::Sweep, amplitude, hold, _) => {
                let end = long_end.min(onset + ((hold + 2.0) / dt).round() as usize);
                (Shape::Sweep, amplitude, hold, end, true)
            }
            _ => {
                let end = run_end.min(onset + (20.0 / dt) as usize);
                let (shape, amplitude, hold, designed) = measure(r, axis, onset, end, reference, 1.0);
                (shape, amplitude, hold, end, designed)
            }
        };
        Candidate { onset, axis, reference, shape, amplitude, hold, end, designed }
    }

    /// Where the excursion passes the detector's threshold.
    fn passed(&self, r: &FlightRecord) -> usize {
        let x = r.channel(Channel::of_axis(self.axis)).unwrap_or(&[]);
        (self.onset..self.end)
            .find(|&i| (x[i] - self.reference).abs() > threshold_in(self.axis))
            .unwrap_or(self.onset)
            .max(self.onset + 1)
    }

    /// Where a drift of the trim passes the threshold, if this is one (a sweep
    /// never is: it starts slowly by design).
    fn drift(&self, r: &FlightRecord) -> Option<usize> {
        if self.shape == Shape::Sweep {
            None
        } else {
            drift_of_trim(r, self.axis, self.onset, self.end, self.reference)
        }
    }
}

/// The maneuvers of a record and what detection had to say about them.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Detection {
    pub maneuvers: Vec<Maneuver>,
    /// Markers that could not be used, each named.
    pub warnings: Vec<String>,
}

/// The first designed input ([`Candidate::designed`]) on one of `axes` of the
/// test point that starts at `cursor` (its references over its first second),
/// found before `scan_end`, measured in a window to `run_end`; where none is,
/// the first input found.  An excursion that is a drift of the trim (the
/// pilot's hand let it pass the threshold, in a heavy hover holding heading),
/// or that shows no design (the hand holding a hover in turbulence), starts no
/// test point: the references are taken again over the half second before it
/// passed the threshold, and the search goes on from there (to the end of the
/// first excursion's window).
fn next_input(r: &FlightRecord, cursor: usize, scan_end: usize, run_end: usize, axes: &[Axis]) -> Option<Candidate> {
    let settle = (1.0 / r.dt_s).round() as usize;
    let half = (settle / 2).max(1);
    let mut trim = cursor..cursor + settle;
    let mut scan_from = cursor + settle;
    let mut earliest = cursor + half;
    let mut scan_end = scan_end;
    let mut fallback: Option<Candidate> = None;
    while scan_from < scan_end {
        let Some(input) = find_input(r, trim.clone(), scan_from..scan_end, earliest, axes, 1.0) else {
            break;
        };
        let c = Candidate::measured(r, run_end, cursor, half, trim.start != cursor, input);
        let passed = match c.drift(r) {
            Some(passed) => passed,
            None if c.designed => return Some(c),
            None => {
                if fallback.is_none() {
                    scan_end = scan_end.min(c.end);
                    fallback = Some(c);
                }
                c.passed(r)
            }
        };
        trim = passed.saturating_sub(half).max(cursor)..passed.max(cursor + 1);
        earliest = passed.saturating_sub(half / 2).max(cursor);
        scan_from = (passed + 1).max(scan_from + 1);
    }
    fallback
}

/// Detect the maneuvers of a record (markers override detection).
pub fn detect(r: &FlightRecord) -> Vec<Maneuver> {
    detect_all(r).maneuvers
}

/// Detect the maneuvers of a record, with the warnings of marker windows that
/// hold no input.
pub fn detect_all(r: &FlightRecord) -> Detection {
    if !r.markers.is_empty() {
        return from_markers(r);
    }
    let mut out = Vec::new();
    let dt = r.dt_s;
    let settle = (1.0 / dt).round() as usize; // one second
    for (run_index, run) in r.runs.iter().enumerate() {
        let mut cursor = run.start;
        while run.end > cursor + 2 * settle {
            let next = |axes: &[Axis], end: usize| next_input(r, cursor, end, run.end, axes);
            let Some(first) = next(&Axis::ALL, run.end) else {
                break;
            };
            // The first control out of its trim may be the pilot's hand holding
            // the hover in turbulence: no plateau (a correction by feedback is a
            // smooth curve), or a plateau far smaller than the input that follows.
            // A designed input on another control in its window is the test
            // point's when the first is none, or when it is at least twice the
            // first's size (in thresholds), shows as much of a design, and starts
            // within [`RIVAL_S`] of it; the earliest such.
            let size = |c: &Candidate| c.amplitude.abs() / threshold_in(c.axis);
            let rival_end = first.onset + (RIVAL_S / dt).round() as usize;
            let chosen = Axis::ALL
                .iter()
                .filter(|&&a| a != first.axis)
                .filter_map(|&a| next(&[a], if first.designed { first.end.min(rival_end) } else { first.end }))
                .filter(|c| c.designed)
                .filter(|c| {
                    !first.designed
                        || (c.onset < rival_end && c.rank() >= first.rank() && size(c) >= 2.0 * size(&first))
                })
                .min_by_key(|c| c.onset)
                .unwrap_or(first);
            let Candidate { onset, axis, shape, amplitude, hold, end, .. } = chosen;
            let airspeed = r.channel(Channel::Airspeed).map(|a| mean_finite(&a[cursor..onset])).unwrap_or(f64::NAN);
            let condition = Condition::of_airspeed(airspeed);
            let n = out.len() + 1;
            out.push(Maneuver {
                name: format!("m{n:02}-{condition}-{}-{}", axis.name(), shape.name()),
                axis,
                shape,
                condition,
                airspeed_ft_s: airspeed,
                start_s: r.t_s[onset],
                end_s: r.t_s[end - 1],
                amplitude_in: amplitude,
                hold_s: hold,
                trim_start_s: r.t_s[cursor],
                trim_end_s: r.t_s[onset],
                run: run_index,
                marked: false,
            });
            // The pilot's recovery from a sweep is no test point of its own.
            cursor = if shape == Shape::Sweep { run.end.min(end + (4.0 / dt) as usize) } else { end };
        }
    }
    gather_scattered_conditions(&mut out);
    Detection { maneuvers: out, warnings: Vec::new() }
}

/// How far from a condition's mean airspeed a test point flown at another
/// rounded speed may be and still be one of its points, kt.
pub const CONDITION_SCATTER_KT: f64 = 7.5;

/// Test points of one nominal airspeed that turbulence spread over rounded
/// speeds gathered into one condition: the trim segment's mean airspeed of a
/// 60 kt point in moderate turbulence may read 55 or 65 kt and round to
/// `50kt` or `70kt`.  A condition with fewer test points than a neighbour
/// 10 kt away, each of them within [`CONDITION_SCATTER_KT`] of that
/// neighbour's mean airspeed (as rounded), is the neighbour's (the larger
/// one; the nearer of equals); the maneuvers' names follow.
fn gather_scattered_conditions(maneuvers: &mut [Maneuver]) {
    let kt = |m: &Maneuver| m.airspeed_ft_s / crate::record::channels::FT_S_PER_KT;
    // The conditions as rounded, each with its points' airspeeds.
    let mut groups: Vec<(u32, Vec<f64>)> = Vec::new();
    for m in maneuvers.iter() {
        if let Condition::Forward { kt: c } = m.condition {
            match groups.iter_mut().find(|(g, _)| *g == c) {
                Some((_, v)) => v.push(kt(m)),
                None => groups.push((c, vec![kt(m)])),
            }
        }
    }
    let mean = |v: &[f64]| v.iter().sum::<f64>() / v.len() as f64;
    // Each condition's home: a larger neighbour that holds all its points.
    let home: Vec<(u32, u32)> = groups
        .iter()
        .filter_map(|(small, speeds)| {
            groups
                .iter()
                .filter(|(big, v)| big.abs_diff(*small) == 10 && v.len() > speeds.len())
                .filter(|(_, v)| speeds.iter().all(|s| (s - mean(v)).abs() <= CONDITION_SCATTER_KT))
                .min_by(|a, b| {
                    let off = |v: &[f64]| (mean(v) - mean(speeds)).abs();
                    b.1.len().cmp(&a.1.len()).then(off(&a.1).total_cmp(&off(&b.1)))
                })
                .map(|(big, _)| (*small, *big))
        })
        .collect();
    if home.is_empty() {
        return;
    }
    // (a home may have a home of its own, larger still)
    let settle = |mut c: u32| {
        while let Some((_, to)) = home.iter().find(|(from, _)| *from == c) {
            c = *to;
        }
        c
    };
    for (k, m) in maneuvers.iter_mut().enumerate() {
        if let Condition::Forward { kt: c } = m.condition {
            m.condition = Condition::Forward { kt: settle(c) };
        }
        m.name = format!("m{:02}-{}-{}-{}", k + 1, m.condition, m.axis.name(), m.shape.name());
    }
}

/// Maneuvers from markers.  A marker marks a test point: its `start_s` is the
/// input's onset or any earlier time in the test point (data systems mark the
/// test point when the pilot presses the event button, often at the start of the
/// data run, and the input follows seconds later), its `end_s` ends the window.
/// The input is found inside the window on the marker's axis, from the trim the
/// control holds before it: the second before the marker when the control is
/// quiet there (it spreads over less than the detection threshold: a marker at
/// the onset or before it), else the window's first half second when that is
/// quiet (a marker at the data run's first sample).  A marker less than 0.1 s
/// before the onset found is the onset (the detector places a smooth input's
/// onset a few samples late, where it leaves the trim's noise).  The trim segment runs from the marker's
/// start to the onset (at least the second before the onset).
fn from_markers(r: &FlightRecord) -> Detection {
    let mut out = Detection::default();
    let mut unmeasured = Vec::new();
    let dt = r.dt_s;
    let settle = (1.0 / dt).round() as usize;
    let half = ((0.5 / dt).round() as usize).max(1);
    let short = ((0.1 / dt).round() as usize).max(1);
    for m in &r.markers {
        let named = format!("{}: maneuver marker `{}` ({:.2}-{:.2} s)", r.source, m.name, m.start_s, m.end_s);
        let i0 = index_of(r, m.start_s);
        let i1 = index_of(r, m.end_s).min(r.len());
        let Some(run_index) = r.runs.iter().position(|run| run.contains(&i0)) else {
            out.warnings.push(format!("{named} is outside every data run; skipped"));
            continue;
        };
        let run = &r.runs[run_index];
        let i1 = i1.min(run.end);
        if i1 <= i0 + 2 * half {
            out.warnings.push(format!("{named} is too short to hold an input; skipped"));
            continue;
        }
        let Some(x) = r.channel(Channel::of_axis(m.axis)) else {
            out.warnings.push(format!(
                "{named}: the record has no {} channel to find its input on; skipped",
                Channel::of_axis(m.axis)
            ));
            continue;
        };
        // The trim before the input: a window where the control stays within the
        // detection threshold.
        let quiet = |range: std::ops::Range<usize>| {
            let w: Vec<f64> = x[range].iter().copied().filter(|v| v.is_finite()).collect();
            let (lo, hi) = w.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), v| (a.min(*v), b.max(*v)));
            w.len() >= settle / 2 && hi - lo <= threshold_in(m.axis)
        };
        // (The last two samples before the marker may already be on the input's
        // edge, resampled.)
        let pre = i0.saturating_sub(settle).max(run.start)..i0.saturating_sub(2).max(run.start);
        let head = i0..i0 + half;
        // The input's thresholds: the detector's, else (a marked input smaller
        // than they are) the trim's own scatter's, so that a small sweep the
        // recorder marked is found where it is (flown small to keep the
        // response linear; see `crate::freq::analysis::beyond_linear`).
        let marked = |trim: std::ops::Range<usize>, scan: std::ops::Range<usize>, earliest: usize| {
            find_input(r, trim.clone(), scan.clone(), earliest, &[m.axis], 1.0).map(|i| (i, 1.0)).or_else(|| {
                let scale = marked_scale(&x[trim.clone()], m.axis);
                (scale < 1.0).then(|| find_input(r, trim, scan, earliest, &[m.axis], scale).map(|i| (i, scale)))?
            })
        };
        let input = if quiet(pre.clone()) {
            marked(pre.clone(), i0..i1, pre.start + pre.len() / 2)
        } else if quiet(head.clone()) {
            marked(head, i0 + half..i1, i0 + half / 2)
        } else {
            out.warnings.push(format!(
                "{named}: the {} control is not steady in the second before the marker nor in its first half \
                 second, so there is no trim to find the input from; skipped",
                m.axis.name()
            ));
            continue;
        };
        let Some((Input { mut onset, axis, reference }, scale)) = input else {
            out.warnings.push(format!("{named} holds no input on the {} control; skipped", m.axis.name()));
            continue;
        };
        // A marker just before the onset is the onset, as the recorder says.
        if onset > i0 && onset - i0 < short {
            onset = i0;
        }
        let trim_from = if onset >= i0 + half { i0 } else { onset.saturating_sub(settle).max(run.start) };
        let (shape, amplitude, hold, _) = measure(r, axis, onset, i1, reference, scale);
        if scale < 1.0 && shape != Shape::Sweep {
            // (below the detector's threshold only a sweep is taken, whose
            // half-cycles shorten as no hand's wander or trim correction does:
            // a step or doublet of a few hundredths of an inch is not told from
            // the pilot's own corrections)
            out.warnings.push(format!(
                "{named} holds no input on the {} control above the detector's {} in (below it only a sweep is \
                 taken; what moves there is of the size of the pilot's own corrections); skipped",
                m.axis.name(),
                threshold_in(m.axis)
            ));
            continue;
        }
        let measured = r
            .channel(Channel::Airspeed)
            .map(|a| mean_finite(&a[trim_from..onset.max(trim_from + 1)]))
            .unwrap_or(f64::NAN);
        // Without air data a forward-flight test point trims at its nominal
        // airspeed: the marker's, else its condition's.
        let nominal = m.airspeed_kt.or(m.condition.nominal_kt()).map(|kt| kt * crate::record::channels::FT_S_PER_KT);
        let airspeed = match nominal {
            Some(v) if !measured.is_finite() && !m.condition.is_hover() => {
                unmeasured.push(m.name.clone());
                v
            }
            _ => measured,
        };
        out.maneuvers.push(Maneuver {
            name: m.name.clone(),
            axis,
            shape,
            // A condition the marker names in other words is read off the airspeed.
            condition: if m.condition == Condition::Unknown { Condition::of_airspeed(airspeed) } else { m.condition },
            airspeed_ft_s: airspeed,
            start_s: r.t_s[onset],
            end_s: r.t_s[i1 - 1],
            amplitude_in: amplitude,
            hold_s: hold,
            trim_start_s: r.t_s[trim_from],
            trim_end_s: r.t_s[onset],
            run: run_index,
            marked: true,
        });
    }
    if !unmeasured.is_empty() {
        out.warnings.push(format!(
            "{}: no airspeed is measured at {} forward-flight test point(s) ({}): each trims at its nominal airspeed \
             (the marker's airspeed_kt, else its condition's), and the fit has no airspeed output there",
            r.source,
            unmeasured.len(),
            unmeasured.join(", ")
        ));
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn shapes_are_classified() {
        let dt = 0.01;
        let p = |v: &[(f64, f64)]| {
            let mut out = Vec::new();
            let mut i = 0;
            for &(s, len) in v {
                let n = (len / dt) as usize;
                out.push((s, i, n));
                i += n;
            }
            out
        };
        let flat = [true; 4];
        assert_eq!(classify(&p(&[(1.0, 3.0)]), &flat, dt), Shape::Step);
        assert_eq!(classify(&p(&[(1.0, 1.0), (-1.0, 1.0)]), &flat, dt), Shape::Doublet);
        assert_eq!(classify(&p(&[(1.0, 1.5), (-1.0, 1.0), (1.0, 0.5), (-1.0, 0.5)]), &flat, dt), Shape::Multistep3211);
        assert_eq!(classify(&p(&[(1.0, 0.2)]), &flat, dt), Shape::Other);
        // A step followed by a smooth recovery of like length is still a step.
        assert_eq!(classify(&p(&[(1.0, 2.0), (-1.0, 2.0)]), &[true, false], dt), Shape::Step);
    }

    /// A test point of 16 s at 100 Hz whose controls are `f(axis, t)`.
    fn test_point(f: impl Fn(Axis, f64) -> f64) -> FlightRecord {
        let n = 1600;
        let t_s: Vec<f64> = (0..n).map(|k| k as f64 * 0.01).collect();
        FlightRecord {
            source: "test".into(),
            channels: Axis::ALL
                .iter()
                .map(|&a| (Channel::of_axis(a), t_s.iter().map(|&t| f(a, t)).collect()))
                .chain(std::iter::once((Channel::Airspeed, vec![0.0; n])))
                .collect(),
            t_s,
            dt_s: 0.01,
            runs: std::iter::once(0..n).collect(),
            ..Default::default()
        }
    }

    /// A doublet of ±0.6 in, 1 s pulses, from `at` s, its edges 0.1 s ramps.
    fn doublet(t: f64, at: f64) -> f64 {
        let ramp = |t: f64| (t / 0.1).clamp(0.0, 1.0);
        0.6 * (ramp(t - at) - 2.0 * ramp(t - at - 1.0) + ramp(t - at - 2.0))
    }

    #[test]
    fn a_trim_that_drifts_under_the_hand_is_no_input_and_the_input_after_it_is_found() {
        // Heavy hover: the collective sinks 0.12 in over 3 s from t = 1.2 s (past
        // its 0.1 in threshold at about 3.7 s), then the longitudinal doublet at 6 s.
        let drift = |t: f64| -0.04 * (t - 1.2).clamp(0.0, 3.0);
        let r = test_point(|a, t| match a {
            Axis::Collective => 3.8 + drift(t),
            Axis::Longitudinal => -0.3 + doublet(t, 6.0),
            _ => 0.0,
        });
        let found = detect(&r);
        assert_eq!(found.len(), 1, "{found:#?}");
        let m = &found[0];
        assert_eq!((m.axis, m.shape), (Axis::Longitudinal, Shape::Doublet), "{m:#?}");
        assert!((m.start_s - 6.0).abs() < 0.05, "{m:#?}");
        assert!((m.amplitude_in - 0.6).abs() < 0.03, "{m:#?}");
        // The trim segment is still the test point's, from its start.
        assert_eq!(m.trim_start_s, 0.0);
        // A drift that runs on into the input, the pedal (threshold 0.15 in)
        // wandering 0.25 in over 4 s from 1 s, the lateral doublet at 4.5 s.
        let r = test_point(|a, t| match a {
            Axis::Pedal => 0.06 * (t - 1.0).clamp(0.0, 4.0),
            Axis::Lateral => doublet(t, 4.5),
            _ => 0.0,
        });
        let found = detect(&r);
        assert_eq!(found.len(), 1, "{found:#?}");
        assert_eq!((found[0].axis, found[0].shape), (Axis::Lateral, Shape::Doublet), "{found:#?}");
        assert!((found[0].start_s - 4.5).abs() < 0.05, "{found:#?}");
        // An abrupt input on the drifting axis is still an input: the step rises
        // past its threshold within the first half second.
        let r = test_point(|a, t| match a {
            Axis::Collective => 3.8 + drift(t) + 0.5 * ((t - 8.0) / 0.2).clamp(0.0, 1.0),
            _ => 0.0,
        });
        let found = detect(&r);
        assert_eq!(found.len(), 1, "{found:#?}");
        assert_eq!((found[0].axis, found[0].shape), (Axis::Collective, Shape::Step), "{found:#?}");
        assert!((found[0].start_s - 8.0).abs() < 0.05, "{found:#?}");
        assert!((found[0].amplitude_in - 0.5).abs() < 0.03, "{found:#?}");
    }

    #[test]
    fn the_hand_holding_a_hover_is_no_input_and_the_designed_one_after_it_is() {
        // Turbulent hover: the pedal swings 0.3 in within half a second at 0.8 s
        // and wanders on (no plateau), the designed collective step of 0.5 in
        // at 4 s.
        let r = test_point(|a, t| match a {
            Axis::Pedal => 0.3 * ((t - 0.8) / 0.4).clamp(0.0, 1.0) + 0.1 * (1.7 * t).sin() * f64::from(t > 1.2),
            Axis::Collective => 3.8 + 0.5 * ((t - 4.0) / 0.1).clamp(0.0, 1.0),
            _ => 0.0,
        });
        let found = detect(&r);
        assert_eq!(found.len(), 1, "{found:#?}");
        assert_eq!((found[0].axis, found[0].shape), (Axis::Collective, Shape::Step), "{found:#?}");
        assert!((found[0].start_s - 4.0).abs() < 0.05, "{found:#?}");
        // A held correction, level but a third of the size (in thresholds) of
        // the longitudinal step 2 s after it, is not the test point's input.
        let r = test_point(|a, t| match a {
            Axis::Pedal => 0.22 * ((t - 1.5) / 0.3).clamp(0.0, 1.0),
            Axis::Longitudinal => 0.9 * ((t - 3.5) / 0.1).clamp(0.0, 1.0),
            _ => 0.0,
        });
        let found = detect(&r);
        assert_eq!(found.len(), 1, "{found:#?}");
        assert_eq!((found[0].axis, found[0].shape), (Axis::Longitudinal, Shape::Step), "{found:#?}");
        // The same correction before a step of its own size is the input: the
        // earliest of comparable inputs is the test point's.
        let r = test_point(|a, t| match a {
            Axis::Pedal => 0.22 * ((t - 1.5) / 0.3).clamp(0.0, 1.0),
            Axis::Longitudinal => 0.3 * ((t - 3.5) / 0.1).clamp(0.0, 1.0),
            _ => 0.0,
        });
        assert_eq!(detect(&r)[0].axis, Axis::Pedal);
        // The control of the input itself swings first: the collective out by
        // 0.13 in within 0.3 s at 1 s, wandering on, then its step at 5 s.
        let r = test_point(|a, t| match a {
            Axis::Collective => {
                3.8 + 0.13 * ((t - 1.0) / 0.3).clamp(0.0, 1.0) * (1.0 + 0.4 * (2.1 * (t - 1.0)).sin())
                    + 0.5 * ((t - 5.0) / 0.1).clamp(0.0, 1.0)
            }
            _ => 0.0,
        });
        let found = detect(&r);
        assert_eq!(found.len(), 1, "{found:#?}");
        assert_eq!((found[0].axis, found[0].shape), (Axis::Collective, Shape::Step), "{found:#?}");
        assert!((found[0].start_s - 5.0).abs() < 0.05, "{found:#?}");
    }

    #[test]
    fn pulses_about_where_the_hand_sat_and_pulses_that_sag_are_still_designed() {
        // A 3-2-1-1 of ±0.5 in (unit 0.5 s) flown about −0.07 in, the trim at 0.
        let multistep = |t: f64| {
            let u = 0.5;
            let level = match t - 4.0 {
                x if x < 0.0 => return 0.0,
                x if x < 3.0 * u => 0.5,
                x if x < 5.0 * u => -0.5,
                x if x < 6.0 * u => 0.5,
                x if x < 7.0 * u => -0.5,
                _ => return 0.0,
            };
            level - 0.07
        };
        let r = test_point(|a, t| if a == Axis::Pedal { multistep(t) } else { 0.0 });
        let found = detect(&r);
        assert_eq!((found[0].axis, found[0].shape), (Axis::Pedal, Shape::Multistep3211), "{found:#?}");
        // A doublet of 0.47 in whose first pulse sags by 0.1 in as it is held,
        // a hand's tremor of ±0.04 in on it.
        let sagging = |t: f64| {
            let x = t - 4.0;
            if (0.0..1.0).contains(&x) {
                0.52 - 0.1 * x + 0.04 * (std::f64::consts::TAU * 7.3 * x).sin()
            } else if (1.0..2.0).contains(&x) {
                -0.47
            } else {
                0.0
            }
        };
        let r = test_point(|a, t| if a == Axis::Pedal { sagging(t) } else { 0.0 });
        let found = detect(&r);
        assert_eq!((found[0].axis, found[0].shape), (Axis::Pedal, Shape::Doublet), "{found:#?}");
        // A step the pilot recovers past the trim (an opposite input of twice its
        // size, held) is no doublet.
        let recovered = |t: f64| match t - 4.0 {
            x if (0.0..2.0).contains(&x) => 0.5,
            x if (2.0..4.0).contains(&x) => -1.0,
            _ => 0.0,
        };
        let r = test_point(|a, t| if a == Axis::Pedal { recovered(t) } else { 0.0 });
        assert_eq!(detect(&r)[0].shape, Shape::Step);
    }

    #[test]
    fn test_points_turbulence_spread_over_rounded_speeds_are_one_condition() {
        let point = |kt: f64| {
            let airspeed_ft_s = kt * crate::record::channels::FT_S_PER_KT;
            let condition = Condition::of_airspeed(airspeed_ft_s);
            Maneuver {
                name: format!("m00-{condition}-longitudinal-step"),
                axis: Axis::Longitudinal,
                shape: Shape::Step,
                condition,
                airspeed_ft_s,
                start_s: 0.0,
                end_s: 1.0,
                amplitude_in: 1.0,
                hold_s: 1.0,
                trim_start_s: 0.0,
                trim_end_s: 0.0,
                run: 0,
                marked: false,
            }
        };
        let names = |v: &[Maneuver]| v.iter().map(|m| m.condition.to_string()).collect::<Vec<_>>();
        // 60 kt points read 53-66 kt in moderate turbulence, beside 40 kt points
        // and a lone point flown at 75 kt.
        let mut card: Vec<Maneuver> =
            [58.0, 66.0, 61.0, 53.5, 62.0, 59.0, 41.0, 38.0, 44.5, 75.0, 0.0].iter().map(|&kt| point(kt)).collect();
        gather_scattered_conditions(&mut card);
        assert_eq!(
            names(&card),
            ["60kt", "60kt", "60kt", "60kt", "60kt", "60kt", "40kt", "40kt", "40kt", "80kt", "hover"]
        );
        assert_eq!(card[1].name, "m02-60kt-longitudinal-step");
        // A condition as large as its neighbour keeps its own name, and so does
        // a point farther than 7.5 kt from the neighbour's mean.
        let mut even: Vec<Maneuver> = [48.0, 52.0, 56.0, 58.0].iter().map(|&kt| point(kt)).collect();
        gather_scattered_conditions(&mut even);
        assert_eq!(names(&even), ["50kt", "50kt", "60kt", "60kt"]);
        let mut far: Vec<Maneuver> = [60.0, 61.0, 59.0, 68.5].iter().map(|&kt| point(kt)).collect();
        gather_scattered_conditions(&mut far);
        assert_eq!(names(&far), ["60kt", "60kt", "60kt", "70kt"]);
    }

    #[test]
    fn sweeps_are_told_from_multisteps_and_wander() {
        let dt = 0.02;
        // A chirp from 0.1 Hz to 2 Hz over 60 s, then the hand at rest.
        let chirp: Vec<f64> = (0..4000)
            .map(|k| {
                let t = k as f64 * dt;
                if t < 60.0 { 0.5 * (std::f64::consts::TAU * (0.1 * t + 0.95 / 60.0 * t * t)).sin() } else { 0.0 }
            })
            .collect();
        let s = sweep_in(&chirp, dt, 0.075).expect("a sweep");
        assert!((s.amplitude_in - 0.5).abs() < 0.02, "{s:?}");
        assert!((s.len as f64 * dt - 60.0).abs() < 0.5, "{s:?}");
        // A 3-2-1-1 and a slow wander are not sweeps; nor is a fast constant sine.
        let multistep: Vec<f64> = (0..1000)
            .map(|k| match k as f64 * dt {
                t if t < 1.5 => 0.5,
                t if t < 2.5 => -0.5,
                t if t < 3.0 => 0.5,
                t if t < 3.5 => -0.5,
                _ => 0.0,
            })
            .collect();
        assert_eq!(sweep_in(&multistep, dt, 0.075), None);
        let slow: Vec<f64> = (0..4000).map(|k| 0.3 * (0.3 * k as f64 * dt).sin()).collect();
        assert_eq!(sweep_in(&slow, dt, 0.075), None);
        let fast: Vec<f64> = (0..4000).map(|k| 0.3 * (std::f64::consts::TAU * 1.5 * k as f64 * dt).sin()).collect();
        assert_eq!(sweep_in(&fast, dt, 0.075), None);
    }
}
