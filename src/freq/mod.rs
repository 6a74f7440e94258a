//! Frequency responses from time histories, the way rotorcraft engineers
//! identify them (Tischler & Remple, *Aircraft and Rotorcraft System
//! Identification*, 2nd ed., ch. 7-8; the composite-window method of CIFER).
//!
//! - this file: single-input responses of one window and their composite;
//! - [`spectral`]: cross-spectral matrices of many channels and conditioned
//!   (multi-input) responses, on which the single-input ones are built;
//! - [`sweep`]: a record's sweeps, flight and model (linearised and flown);
//! - [`metrics`]: cost J, MUAD envelopes, ADS-33 bandwidth and phase delay;
//! - [`analysis`]: all of it for a record, in display units, as `freq` reports it.
//!
//! For one input `x` and one output `y` sampled every `dt_s`:
//! - each window length `T` cuts the record into overlapped segments, removes
//!   each segment's mean and linear trend, tapers it with a Hann window and takes its Fourier
//!   transform at the frequencies asked for (a direct transform on any grid, so
//!   that a log grid needs no interpolation);
//! - the segments' auto- and cross-spectra are averaged (Welch): `G_xx`, `G_yy`,
//!   `G_xy`, as one-sided densities;
//! - the response is `H = G_xy / G_xx`, its coherence `γ² = |G_xy|² / (G_xx G_yy)`,
//!   and the normalised random error of its magnitude
//!   `ε_r = √(1 − γ²) / (|γ| √(2 n_d))` (Bendat & Piersol; `n_d` the number of
//!   averages, taken as the number of segments K).  Overlapped Hann segments
//!   are correlated: K of them at 80 % overlap count as K / (1 + 2 Σ_j (1 − j/K)
//!   ρ_j) independent ones (Welch 1967; ρ_j, the squared correlation of windows
//!   j steps apart, 0.59, 0.11, 0.004), about K / 2.4, so the random error
//!   reported is about 1.55 times too small.  It also weighs the composite's
//!   windows; a known limitation, left as measured (the suite's J limits were
//!   set with it);
//! - a window resolves a frequency from two of its cycles per window up
//!   (`f ≥ 2 / T`); the composite response combines, at each frequency, the
//!   spectra of every window that resolves it, each weighted by `1 / ε_r²`,
//!   and takes `H`, `γ²` and `ε_r` from the combined spectra: long windows
//!   carry the low frequencies, short ones (more averages) the high.

use nalgebra::{Complex, DMatrix};

pub mod analysis;
pub mod json;
pub mod metrics;
pub mod model;
pub mod spectral;
pub mod sweep;
pub use spectral::{Conditioned, WindowSpectra, conditioned, conditioned_at, conditioned_full, window_spectra};

/// Overlap of consecutive segments (CIFER's default for sweeps is about 80 %).
pub const OVERLAP: f64 = 0.8;

/// Averaged spectra of one input and one output over one window length.
#[derive(Debug, Clone, PartialEq)]
pub struct Spectra {
    pub f_hz: Vec<f64>,
    /// One-sided auto-spectral densities of the input and the output.
    pub gxx: Vec<f64>,
    pub gyy: Vec<f64>,
    /// One-sided cross-spectral density, input to output.
    pub gxy: Vec<Complex<f64>>,
    /// Segments averaged.
    pub segments: usize,
    /// Whether the window resolves each frequency (two cycles per window).
    pub resolved: Vec<bool>,
}

/// A frequency response with its coherence and random error.
#[derive(Debug, Clone, PartialEq)]
pub struct Response {
    pub f_hz: Vec<f64>,
    /// H(f) = G_xy / G_xx (NaN where no window resolves f).
    pub h: Vec<Complex<f64>>,
    pub coherence: Vec<f64>,
    /// Normalised random error of |H| (1 = as large as |H|).
    pub random_error: Vec<f64>,
    /// The multiple coherence of the output with every input conditioned on
    /// (the ordinary coherence for a single input).
    pub multiple_coherence: Vec<f64>,
    /// The largest coherence of the input with another input conditioned on
    /// (0 for a single input); a sweep's flight responses take it over every
    /// control that moved ([`sweep::flight_responses`]).
    pub input_correlation: Vec<f64>,
}

/// The input correlation above which a conditioned estimate is not trusted:
/// the inputs move together, and the split of the output between them rests
/// on what little of them differs (CIFER warns above about 0.5; Tischler &
/// Remple §9.3).
pub const INPUT_CORRELATION_LIMIT: f64 = 0.5;

impl Response {
    pub(crate) fn empty(f_hz: &[f64]) -> Response {
        Response {
            f_hz: f_hz.to_vec(),
            h: vec![],
            coherence: vec![],
            random_error: vec![],
            multiple_coherence: vec![],
            input_correlation: vec![],
        }
    }

    /// A response known exactly (a model's): coherence 1, no random error.
    pub fn exact(f_hz: &[f64], h: Vec<Complex<f64>>) -> Response {
        let n = h.len();
        Response {
            f_hz: f_hz.to_vec(),
            h,
            coherence: vec![1.0; n],
            random_error: vec![0.0; n],
            multiple_coherence: vec![1.0; n],
            input_correlation: vec![0.0; n],
        }
    }

    pub(crate) fn push_full(&mut self, c: Conditioned) {
        self.h.push(c.h);
        self.coherence.push(c.partial_coherence);
        self.random_error.push(c.random_error);
        self.multiple_coherence.push(c.multiple_coherence);
        self.input_correlation.push(c.input_correlation);
    }

    /// Where the estimate is not to be trusted: its input moves with another
    /// input ([`INPUT_CORRELATION_LIMIT`]).
    pub fn flagged(&self) -> Vec<bool> {
        self.input_correlation.iter().map(|&c| c > INPUT_CORRELATION_LIMIT).collect()
    }

    /// |H| in dB.
    pub fn mag_db(&self) -> Vec<f64> {
        self.h.iter().map(|h| 20.0 * h.norm().log10()).collect()
    }

    /// The phase in degrees, unwrapped along frequency from the first finite value.
    pub fn phase_deg(&self) -> Vec<f64> {
        let mut out = Vec::with_capacity(self.h.len());
        let mut last: Option<f64> = None;
        for h in &self.h {
            let p = h.arg().to_degrees();
            if !p.is_finite() {
                out.push(f64::NAN);
                continue;
            }
            let q = match last {
                Some(l) => p + 360.0 * ((l - p) / 360.0).round(),
                None => p,
            };
            last = Some(q);
            out.push(q);
        }
        out
    }
}

/// `n` frequencies spaced evenly in log from `f0_hz` to `f1_hz`.
pub fn log_grid(f0_hz: f64, f1_hz: f64, n: usize) -> Vec<f64> {
    let (a, b) = (f0_hz.ln(), f1_hz.ln());
    (0..n).map(|k| (a + (b - a) * k as f64 / (n.max(2) - 1) as f64).exp()).collect()
}

/// The averaged spectra of `x` to `y` over segments `window_s` long, at `f_hz`.
pub fn spectra(x: &[f64], y: &[f64], dt_s: f64, window_s: f64, f_hz: &[f64]) -> Spectra {
    let w = window_spectra(&[x, y], dt_s, window_s, f_hz);
    Spectra {
        f_hz: f_hz.to_vec(),
        gxx: w.g.iter().map(|g| g[(0, 0)].re).collect(),
        gyy: w.g.iter().map(|g| g[(1, 1)].re).collect(),
        gxy: w.g.iter().map(|g| g[(0, 1)]).collect(),
        segments: w.segments,
        resolved: w.resolved,
    }
}

/// The response of one window length.
pub fn response(s: &Spectra) -> Response {
    let mut out = Response::empty(&s.f_hz);
    for i in 0..s.f_hz.len() {
        out.push_full(if s.resolved[i] {
            let g = DMatrix::from_row_slice(
                2,
                2,
                &[Complex::new(s.gxx[i], 0.0), s.gxy[i], s.gxy[i].conj(), Complex::new(s.gyy[i], 0.0)],
            );
            conditioned_full(&g, 0, s.segments as f64)
        } else {
            Conditioned::NONE
        });
    }
    out
}

/// The composite response of `x` to `y` over the window lengths `windows_s`, at
/// `f_hz`: each window's spectra weighted by 1/ε_r² where it resolves the
/// frequency.
pub fn composite(x: &[f64], y: &[f64], dt_s: f64, windows_s: &[f64], f_hz: &[f64]) -> Response {
    let all: Vec<WindowSpectra> = windows_s.iter().map(|&w| window_spectra(&[x, y], dt_s, w, f_hz)).collect();
    conditioned(&all, &[0], 0, 1)
}

#[cfg(test)]
mod tests {

    use super::*;

    /// A piloted-style sweep: two cycles at `f0`, then a frequency rising
    /// exponentially from `f0` to `f1`, `t_s` in all.
    fn sweep(t_s: f64, dt: f64, f0: f64, f1: f64) -> Vec<f64> {
        let n = (t_s / dt) as usize;
        let hold = 2.0 / f0;
        let k = (f1 / f0).ln() / (t_s - hold);
        (0..n)
            .map(|i| {
                let t = i as f64 * dt;
                let phase = if t < hold {
                    2.0 * std::f64::consts::PI * f0 * t
                } else {
                    2.0 * std::f64::consts::PI * (f0 * hold + f0 * ((k * (t - hold)).exp() - 1.0) / k)
                };
                phase.sin()
            })
            .collect()
    }

    /// Gaussian noise from the crate's own generator.
    fn noise(n: usize, sigma: f64, seed: u64) -> Vec<f64> {
        let mut rng = crate::rng::Rng::new(seed);
        (0..n).map(|_| sigma * rng.normal()).collect()
    }

    /// Fly a linear system x' = a x + b u, y = c x + d u (one state or two) by RK4
    /// with the input held linear between samples.
    fn fly(
        u: &[f64],
        dt: f64,
        f: impl Fn(&[f64; 2], f64) -> [f64; 2],
        out: impl Fn(&[f64; 2], f64) -> f64,
    ) -> Vec<f64> {
        let mut x = [0.0; 2];
        let mut y = Vec::with_capacity(u.len());
        for k in 0..u.len() {
            y.push(out(&x, u[k]));
            let (u0, u1) = (u[k], u.get(k + 1).copied().unwrap_or(u[k]));
            let um = 0.5 * (u0 + u1);
            let add = |a: &[f64; 2], b: &[f64; 2], h: f64| [a[0] + h * b[0], a[1] + h * b[1]];
            let k1 = f(&x, u0);
            let k2 = f(&add(&x, &k1, 0.5 * dt), um);
            let k3 = f(&add(&x, &k2, 0.5 * dt), um);
            let k4 = f(&add(&x, &k3, dt), u1);
            for j in 0..2 {
                x[j] += dt / 6.0 * (k1[j] + 2.0 * k2[j] + 2.0 * k3[j] + k4[j]);
            }
        }
        y
    }

    fn check(name: &str, u: &[f64], y: &[f64], dt: f64, exact: impl Fn(f64) -> Complex<f64>, f_noisy: f64) {
        let grid = log_grid(0.1, 6.0, 64);
        let r = composite(u, y, dt, &[40.0, 20.0, 10.0, 5.0], &grid);
        let (mag, ph) = (r.mag_db(), r.phase_deg());
        let mut checked = 0;
        for i in 0..grid.len() {
            if r.coherence[i].is_nan() || r.coherence[i] <= 0.8 || grid[i] > 2.5 {
                continue;
            }
            let e = exact(grid[i]);
            let (em, ep) = (20.0 * e.norm().log10(), e.arg().to_degrees());
            let dp = metrics::wrap_deg(ph[i] - ep);
            assert!((mag[i] - em).abs() < 1.0, "{name} at {:.3} Hz: {:.2} dB vs {em:.2}", grid[i], mag[i]);
            assert!(dp.abs() < 5.0, "{name} at {:.3} Hz: phase off by {dp:.1} deg", grid[i]);
            checked += 1;
        }
        assert!(checked >= 30, "{name}: only {checked} coherent frequencies below 2.5 Hz");
        // Above the sweep, the output's noise dominates: the coherence says so.
        let high: Vec<f64> = (0..grid.len()).filter(|&i| grid[i] > f_noisy).map(|i| r.coherence[i]).collect();
        assert!(!high.is_empty() && high.iter().all(|c| *c < 0.6), "{name}: coherence above the sweep {high:?}");
    }

    #[test]
    fn a_second_order_system_and_a_lead_lag_are_identified_where_coherent() {
        let dt = 0.01;
        // Swept past the band checked (to 3 Hz, checked to 2.5 Hz), as a flight
        // test sweeps past the band of interest.
        let u = sweep(90.0, dt, 0.1, 3.0);
        let n = u.len();
        // Second order: ω_n = 2π·0.8 rad/s, ζ = 0.35, unit gain.
        let wn = 2.0 * std::f64::consts::PI * 0.8;
        let z = 0.35;
        let y = fly(&u, dt, |x, u| [x[1], wn * wn * (u - x[0]) - 2.0 * z * wn * x[1]], |x, _| x[0]);
        let yn: Vec<f64> = y.iter().zip(noise(n, 0.02, 7)).map(|(a, b)| a + b).collect();
        let exact = |f: f64| {
            let s = Complex::new(0.0, 2.0 * std::f64::consts::PI * f);
            Complex::new(wn * wn, 0.0) / (s * s + s * (2.0 * z * wn) + wn * wn)
        };
        check("second order", &u, &yn, dt, exact, 4.0);
        // Lead-lag (τ1 s + 1) / (τ2 s + 1), τ1 = 0.5 s, τ2 = 0.1 s.
        let (t1, t2) = (0.5, 0.1);
        let y = fly(&u, dt, |x, u| [(u - x[0]) / t2, 0.0], |x, u| t1 / t2 * u + (1.0 - t1 / t2) * x[0]);
        let yn: Vec<f64> = y.iter().zip(noise(n, 0.05, 8)).map(|(a, b)| a + b).collect();
        let exact = |f: f64| {
            let s = Complex::new(0.0, 2.0 * std::f64::consts::PI * f);
            (s * t1 + 1.0) / (s * t2 + 1.0)
        };
        check("lead-lag", &u, &yn, dt, exact, 4.0);
    }

    #[test]
    fn a_window_resolves_two_cycles_and_composite_takes_every_window() {
        let grid = [0.02, 0.2, 1.0];
        let x = sweep(60.0, 0.01, 0.1, 2.0);
        let s = spectra(&x, &x, 0.01, 20.0, &grid);
        assert_eq!(s.resolved, vec![false, true, true]);
        // The identity: |H| = 1, coherence 1 where resolved.
        let r = response(&s);
        assert!(r.h[0].re.is_nan());
        for i in 1..3 {
            assert!((r.h[i].norm() - 1.0).abs() < 1e-9 && (r.coherence[i] - 1.0).abs() < 1e-9);
        }
        let c = composite(&x, &x, 0.01, &[30.0, 10.0], &grid);
        assert!(c.h[0].re.is_nan() && (c.h[2].norm() - 1.0).abs() < 1e-9);
    }
}
