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
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Series {
    pub t_s: Vec<f64>,
    pub v: Vec<f64>,
}

impl Series {
    /// Median sample period, s (infinite for fewer than two samples).
    pub fn median_period_s(&self) -> f64 {
        if self.t_s.len() < 2 {
            return f64::INFINITY;
        }
        let mut d: Vec<f64> = self.t_s.windows(2).map(|w| w[1] - w[0]).collect();
        let mid = d.len() / 2;
        d.select_nth_unstable_by(mid, f64::total_cmp);
        d[mid]
    }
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

/// Resample `s` at `grid` (uniform, step `dt_s`).  Returns the values and the
/// gaps (start, end) longer than `bridge_periods` sample periods inside the grid's span.
pub fn resample(s: &Series, grid: &[f64], dt_s: f64, bridge_periods: f64) -> (Vec<f64>, Vec<(f64, f64)>) {
    let period = s.median_period_s();
    let max_gap = if period.is_finite() { bridge_periods * period } else { 0.0 };
    let mut out = vec![f64::NAN; grid.len()];
    let mut gaps = Vec::new();
    if s.t_s.is_empty() || grid.is_empty() {
        if let (Some(a), Some(b)) = (grid.first(), grid.last()) {
            gaps.push((*a, *b));
        }
        return (out, gaps);
    }
    // Finite samples only.
    let (t, v): (Vec<f64>, Vec<f64>) =
        s.t_s.iter().zip(&s.v).filter(|(_, v)| v.is_finite()).map(|(t, v)| (*t, *v)).unzip();
    if t.is_empty() {
        gaps.push((grid[0], grid[grid.len() - 1]));
        return (out, gaps);
    }
    // Gaps between finite samples and at the edges of the grid.
    let (g0, g1) = (grid[0], grid[grid.len() - 1]);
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

    let average = period.is_finite() && period < 0.5 * dt_s;
    if average {
        // Block average over [g - dt/2, g + dt/2) with prefix sums.
        let mut prefix = Vec::with_capacity(v.len() + 1);
        prefix.push(0.0);
        let mut acc = 0.0;
        for x in &v {
            acc += x;
            prefix.push(acc);
        }
        let mut lo = 0;
        let mut hi = 0;
        for (k, &g) in grid.iter().enumerate() {
            let (a, b) = (g - 0.5 * dt_s, g + 0.5 * dt_s);
            while lo < t.len() && t[lo] < a {
                lo += 1;
            }
            if hi < lo {
                hi = lo;
            }
            while hi < t.len() && t[hi] < b {
                hi += 1;
            }
            // Require the window to be reasonably filled (no gap inside it).
            let n = hi - lo;
            let expected = dt_s / period;
            if n as f64 >= 0.5 * expected && n > 0 {
                out[k] = (prefix[hi] - prefix[lo]) / n as f64;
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
                // Grid point a hair before the first sample (timestamp jitter).
                out[k] = v[0];
            } else if i + 1 == t.len() && g > t[i] && g - t[i] <= 0.5 * period.min(dt_s) {
                out[k] = v[i];
            }
        }
    }
    (out, gaps)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn series(t: &[f64], v: &[f64]) -> Series {
        Series { t_s: t.to_vec(), v: v.to_vec() }
    }

    #[test]
    fn linear_interpolation_and_gaps() {
        let s = series(&[0.0, 0.1, 0.2, 0.3, 1.0, 1.1], &[0.0, 1.0, 2.0, 3.0, 10.0, 11.0]);
        let grid: Vec<f64> = (0..12).map(|k| k as f64 * 0.1).collect();
        let (v, gaps) = resample(&s, &grid, 0.1, 3.0);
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
        let (out, _) = resample(&series(&t, &v), &grid, 0.01, 3.0);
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
