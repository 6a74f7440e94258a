//! Putting every channel on one uniform time base.
//!
//! Method (written into each record's provenance):
//! - the record is split into data runs where the required channels (controls and
//!   body rates) all stop for longer than `run_gap_s` (the recorder was off);
//! - each run gets its own uniform grid at the chosen rate, on whole multiples of
//!   the period of the record's clock, from the first instant all required channels
//!   have data to the last;
//! - a channel sampled at most twice as fast as the grid is linearly interpolated
//!   between its two neighbouring samples; a faster channel is block-averaged over
//!   one grid period centred on each grid time (an anti-alias filter);
//! - nothing is bridged across a gap longer than `bridge_periods` of the channel's
//!   own median sample period: such grid points are missing (NaN) and the gap is
//!   listed in the provenance;
//! - heading is unwrapped before any of this.

/// One channel as read: strictly increasing times (s) and values (model units,
/// NaN where a sample was missing).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Series<'a> {
    pub t_s: &'a [f64],
    pub v: &'a [f64],
}

/// Median sample period of strictly increasing times, s (infinite for fewer than two).
pub fn median_period_s(t_s: &[f64]) -> f64 {
    if t_s.len() < 2 {
        return f64::INFINITY;
    }
    let mut d: Vec<f64> = t_s.windows(2).map(|w| w[1] - w[0]).collect();
    let mid = d.len() / 2;
    d.select_nth_unstable_by(mid, f64::total_cmp);
    d[mid]
}

/// Unwrap an angle series in place (radians; jumps over π are wrapped back).
pub fn unwrap_angle(v: &mut [f64]) {
    let mut offset = 0.0;
    let mut prev: Option<f64> = None;
    for x in v.iter_mut() {
        if !x.is_finite() {
            continue;
        }
        let raw = *x;
        if let Some(p) = prev {
            let d = raw + offset - p;
            if d > std::f64::consts::PI {
                offset -= std::f64::consts::TAU * ((d + std::f64::consts::PI) / std::f64::consts::TAU).floor();
            } else if d < -std::f64::consts::PI {
                offset += std::f64::consts::TAU * ((-d + std::f64::consts::PI) / std::f64::consts::TAU).floor();
            }
        }
        *x = raw + offset;
        prev = Some(*x);
    }
}

/// Split the union of `times` (each strictly increasing) into runs separated by
/// gaps longer than `run_gap_s`; returns (start, end) of each run.
pub fn runs(times: &[&[f64]], run_gap_s: f64) -> Vec<(f64, f64)> {
    let mut all: Vec<f64> = times.iter().flat_map(|t| t.iter().copied()).collect();
    all.sort_by(f64::total_cmp);
    let mut out = Vec::new();
    let Some(&first) = all.first() else {
        return out;
    };
    let mut start = first;
    let mut last = first;
    for &t in &all[1..] {
        if t - last > run_gap_s {
            out.push((start, last));
            start = t;
        }
        last = t;
    }
    out.push((start, last));
    out
}

/// A channel prepared for resampling: its finite samples, median period and
/// running sums, computed once for all the record's runs.
#[derive(Debug, Clone)]
pub struct Resampler<'a> {
    t: std::borrow::Cow<'a, [f64]>,
    v: std::borrow::Cow<'a, [f64]>,
    prefix: Vec<f64>,
    pub period_s: f64,
}

impl<'a> Resampler<'a> {
    pub fn new(s: Series<'a>) -> Self {
        use std::borrow::Cow;
        let (t, v): (Cow<[f64]>, Cow<[f64]>) = if s.v.iter().all(|x| x.is_finite()) {
            (Cow::Borrowed(s.t_s), Cow::Borrowed(s.v))
        } else {
            let (t, v): (Vec<f64>, Vec<f64>) =
                s.t_s.iter().zip(s.v).filter(|(_, v)| v.is_finite()).map(|(t, v)| (*t, *v)).unzip();
            (Cow::Owned(t), Cow::Owned(v))
        };
        let period_s = median_period_s(&t);
        Self { t, v, prefix: Vec::new(), period_s }
    }

    /// Values at `grid` (uniform, step `dt_s`) and the gaps (start, end) longer than
    /// `bridge_periods` sample periods inside the grid's span.
    pub fn at(&mut self, grid: &[f64], dt_s: f64, bridge_periods: f64) -> (Vec<f64>, Vec<(f64, f64)>) {
        let period = self.period_s;
        let max_gap = if period.is_finite() { bridge_periods * period } else { 0.0 };
        let mut out = vec![f64::NAN; grid.len()];
        let mut gaps = Vec::new();
        let (Some(&g0), Some(&g1)) = (grid.first(), grid.last()) else {
            return (out, gaps);
        };
        // The samples that can reach this grid.
        let margin = max_gap.max(dt_s);
        let lo = self.t.partition_point(|&x| x < g0 - margin);
        let hi = self.t.partition_point(|&x| x <= g1 + margin);
        let (t, v) = (&self.t[lo..hi], &self.v[lo..hi]);
        if t.is_empty() {
            gaps.push((g0, g1));
            return (out, gaps);
        }
        if t[0] - g0 > max_gap.max(0.5 * dt_s) {
            gaps.push((g0, t[0].min(g1)));
        }
        for w in t.windows(2) {
            let (a, b) = (w[0].max(g0), w[1].min(g1));
            if w[1] - w[0] > max_gap && b - a > max_gap {
                gaps.push((a, b));
            }
        }
        if g1 - t[t.len() - 1] > max_gap.max(0.5 * dt_s) {
            gaps.push((t[t.len() - 1].max(g0), g1));
        }

        if period.is_finite() && period < 0.5 * dt_s {
            // Block average over [g - dt/2, g + dt/2) with running sums.
            if self.prefix.is_empty() {
                self.prefix.reserve(self.v.len() + 1);
                self.prefix.push(0.0);
                let mut acc = 0.0;
                for x in self.v.iter() {
                    acc += x;
                    self.prefix.push(acc);
                }
            }
            let prefix = &self.prefix[lo..=hi];
            let (mut a_i, mut b_i) = (0, 0);
            for (k, &g) in grid.iter().enumerate() {
                let (a, b) = (g - 0.5 * dt_s, g + 0.5 * dt_s);
                while a_i < t.len() && t[a_i] < a {
                    a_i += 1;
                }
                b_i = b_i.max(a_i);
                while b_i < t.len() && t[b_i] < b {
                    b_i += 1;
                }
                // Require the window to be reasonably filled (no gap inside it).
                let n = b_i - a_i;
                if n > 0 && n as f64 >= 0.5 * dt_s / period {
                    out[k] = (prefix[b_i] - prefix[a_i]) / n as f64;
                }
            }
        } else {
            // Time stamps within a nanosecond of a grid point are on it.
            const EPS_S: f64 = 1e-9;
            let mut i = 0;
            for (k, &g) in grid.iter().enumerate() {
                while i + 1 < t.len() && t[i + 1] <= g + EPS_S {
                    i += 1;
                }
                if (t[i] - g).abs() <= EPS_S {
                    out[k] = v[i];
                } else if t[i] < g && i + 1 < t.len() {
                    let (ta, tb) = (t[i], t[i + 1]);
                    if tb - ta <= max_gap {
                        out[k] = v[i] + (g - ta) / (tb - ta) * (v[i + 1] - v[i]);
                    }
                } else if i == 0 && g < t[0] && t[0] - g <= 0.5 * period.min(dt_s) {
                    // Grid point a hair before the first sample (time-stamp jitter).
                    out[k] = v[0];
                } else if i + 1 == t.len() && g > t[i] && g - t[i] <= 0.5 * period.min(dt_s) {
                    out[k] = v[i];
                }
            }
        }
        (out, gaps)
    }
}

/// Resample one series at `grid` (see [`Resampler::at`]).
pub fn resample(s: Series<'_>, grid: &[f64], dt_s: f64, bridge_periods: f64) -> (Vec<f64>, Vec<(f64, f64)>) {
    Resampler::new(s).at(grid, dt_s, bridge_periods)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn series<'a>(t: &'a [f64], v: &'a [f64]) -> Series<'a> {
        Series { t_s: t, v }
    }

    #[test]
    fn linear_interpolation_and_gaps() {
        let s = series(&[0.0, 0.1, 0.2, 0.3, 1.0, 1.1], &[0.0, 1.0, 2.0, 3.0, 10.0, 11.0]);
        let grid: Vec<f64> = (0..12).map(|k| k as f64 * 0.1).collect();
        let (v, gaps) = resample(s, &grid, 0.1, 3.0);
        assert!((v[1] - 1.0).abs() < 1e-12 && (v[3] - 3.0).abs() < 1e-12);
        assert!(v[5].is_nan() && v[7].is_nan(), "no bridging over the 0.7 s gap");
        assert!((v[10] - 10.0).abs() < 1e-9);
        assert_eq!(gaps.len(), 1, "{gaps:?}"); // the inner gap; the series covers the grid end
        assert!((gaps[0].0 - 0.3).abs() < 1e-12 && (gaps[0].1 - 1.0).abs() < 1e-12);
    }

    #[test]
    fn fast_channels_are_block_averaged() {
        // 1 kHz alternating +-1 around 5: averaging at 100 Hz removes it.
        let t: Vec<f64> = (0..1000).map(|k| k as f64 * 0.001 + 0.0003).collect();
        let v: Vec<f64> = (0..1000).map(|k| 5.0 + if k % 2 == 0 { 1.0 } else { -1.0 }).collect();
        let grid: Vec<f64> = (1..99).map(|k| k as f64 * 0.01).collect();
        let (out, _) = resample(series(&t, &v), &grid, 0.01, 3.0);
        assert!(out.iter().all(|x| (x - 5.0).abs() < 1e-9), "{:?}", &out[..3]);
    }

    #[test]
    fn heading_unwraps() {
        let mut v = vec![3.0, 3.1, -3.1, -3.0, 3.1];
        unwrap_angle(&mut v);
        assert!((v[2] - (std::f64::consts::TAU - 3.1)).abs() < 1e-12);
        assert!((v[4] - 3.1).abs() < 1e-12);
        assert!(v.windows(2).all(|w| (w[1] - w[0]).abs() < 0.5 * std::f64::consts::TAU));
    }

    #[test]
    fn runs_split_at_recorder_gaps() {
        let a = [0.0, 0.1, 0.2, 5.0, 5.1];
        let b = [0.05, 0.15, 5.05];
        let r = runs(&[&a, &b], 1.0);
        assert_eq!(r, vec![(0.0, 0.2), (5.0, 5.1)]);
    }
}
