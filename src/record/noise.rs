//! A measured signal's noise from the signal alone (no model): the estimator
//! the fit's screening, the data compatibility check and the ingest's raw
//! channels share; and the control sensors' noise a fit reports.

use serde::Serialize;

use crate::record::FlightRecord;
use crate::record::channels::Channel;

/// Noise of a measured signal, 1 sigma, from the signal alone: the robust spread
/// (median absolute value / 0.6745) of x[k] - (x[k-s] + x[k+s]) / 2, divided by
/// sqrt(1.5) (its variance for white noise).  A smooth signal contributes only its
/// curvature, s² dt² x'' / 2, and the median ignores the few samples at input
/// edges.  `stride` is the resampling ratio (time-base rate over the sensor's
/// own): the differences then span independent samples, and of the `stride`
/// phases the one that falls on the sensor's own samples (the largest spread;
/// the others are interpolated and read low) is taken.
pub fn record_noise_sigma<'a>(pieces: impl Iterator<Item = &'a [f64]>, stride: usize) -> f64 {
    let s = stride.max(1);
    let mut d: Vec<Vec<f64>> = vec![Vec::new(); s];
    for x in pieces {
        for k in s..x.len().saturating_sub(s) {
            let v = x[k] - 0.5 * (x[k - s] + x[k + s]);
            if v.is_finite() {
                d[k % s].push(v.abs());
            }
        }
    }
    d.into_iter()
        .filter(|p| !p.is_empty())
        .map(|mut p| {
            let mid = p.len() / 2;
            let (_, median, _) = p.select_nth_unstable_by(mid, f64::total_cmp);
            *median / 0.6745 / 1.5f64.sqrt()
        })
        .fold(f64::NAN, f64::max)
}

/// [`record_noise_sigma`] of `x` and its standard error: the scatter of the
/// estimates of `blocks` consecutive pieces over √blocks (NaN where fewer than
/// two pieces give one).
pub fn noise_sigma_with_error(x: &[f64], stride: usize, blocks: usize) -> (f64, f64) {
    let sigma = record_noise_sigma(std::iter::once(x), stride);
    let len = x.len() / blocks.max(1);
    let each: Vec<f64> = if len > 4 * stride.max(1) {
        x.chunks(len).map(|c| record_noise_sigma(std::iter::once(c), stride)).filter(|s| s.is_finite()).collect()
    } else {
        Vec::new()
    };
    let m = each.len();
    let se = if m >= 2 {
        let mean = each.iter().sum::<f64>() / m as f64;
        (each.iter().map(|s| (s - mean).powi(2)).sum::<f64>() / (m - 1) as f64 / m as f64).sqrt()
    } else {
        f64::NAN
    };
    (sigma, se)
}

/// One control sensor's noise as the record shows it.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct ControlNoise {
    pub channel: Channel,
    /// 1 σ, in.
    pub sigma_in: f64,
    /// Its standard error, in.
    pub std_error_in: f64,
}

/// The noise of the sensors of the channels `controls` (a model's inputs),
/// from their samples as read (the ingest's
/// [`crate::record::ChannelProvenance::noise_sigma`]): output error takes the
/// measured controls as exact; this says how far they are not.  A record read
/// without provenance (none from a reader) gives NaN.
pub fn control_noise(record: &FlightRecord, controls: &[Channel]) -> Vec<ControlNoise> {
    controls
        .iter()
        .filter(|c| record.channels.contains_key(c))
        .map(|&channel| {
            let p = record.provenance.channels.get(&channel);
            let k = channel.record_per_model();
            ControlNoise {
                channel,
                sigma_in: p.map_or(f64::NAN, |p| p.noise_sigma * k),
                std_error_in: p.map_or(f64::NAN, |p| p.noise_sigma_std_error * k),
            }
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn noise(n: usize, seed: u64) -> Vec<f64> {
        let mut rng = crate::rng::Rng::new(seed);
        (0..n).map(|_| rng.normal()).collect()
    }

    /// White noise on a smooth signal: its σ comes back, within its own bound.
    #[test]
    fn white_noise_on_a_smooth_signal_is_measured() {
        let mut rng = crate::rng::Rng::new(7);
        let x: Vec<f64> = (0..20_000).map(|k| (k as f64 * 0.002).sin() * 3.0 + 0.01 * rng.normal()).collect();
        let (s, se) = noise_sigma_with_error(&x, 1, 16);
        assert!((s - 0.01).abs() < 4.0 * se && se < 5e-4, "{s} ± {se}");
    }

    #[test]
    fn noise_is_read_off_a_smooth_signal() {
        // A 0.01-sigma white noise on a 0.2 Hz, unit-amplitude swing and a step.
        let dt = 0.01;
        let e = noise(4000, 3);
        let x: Vec<f64> = (0..4000)
            .map(|k| {
                let t = k as f64 * dt;
                (0.4 * std::f64::consts::PI * t).sin() + if t > 20.0 { 0.5 } else { 0.0 } + 0.01 * e[k]
            })
            .collect();
        let s = record_noise_sigma([x.as_slice()].into_iter(), 1);
        assert!((s / 0.01 - 1.0).abs() < 0.1, "{s}");
    }

    #[test]
    fn a_resampled_channel_is_read_at_its_own_rate() {
        // 50 Hz samples put on a 100 Hz base by linear interpolation.
        let e = noise(2001, 5);
        let x: Vec<f64> =
            (0..4000).map(|k| if k % 2 == 0 { e[k / 2] } else { 0.5 * (e[k / 2] + e[k / 2 + 1]) }).collect();
        let s = record_noise_sigma([x.as_slice()].into_iter(), 2);
        assert!((s - 1.0).abs() < 0.1, "{s}");
        assert!(record_noise_sigma(std::iter::empty(), 1).is_nan());
    }
}
