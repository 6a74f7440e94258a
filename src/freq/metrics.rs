//! Fidelity metrics of a pair of frequency responses, flight and model.
//!
//! - **Cost J** (Tischler & Remple, *Aircraft and Rotorcraft System
//!   Identification*, 2nd ed., ch. 11; CIFER):
//!   `J = (20/n_ω) Σ W_γ [W_g (|T_c| − |T|)² + W_p (∠T_c − ∠T)²]`, magnitudes in
//!   dB, phases in degrees, `W_g = 1.0`, `W_p = 0.01745`,
//!   `W_γ = [1.58 (1 − e^(−γ²))]²` (γ² the flight's coherence: not γ⁴, a slip
//!   found in public code), over `n_ω = 20` frequencies spaced evenly in log
//!   across the coherent band.  The same weights are in C. Regan's `LoesCost.m`
//!   (NASA, UASLab/OpenFlightAnalysis).  The usual guideline: J ≤ 100 an
//!   acceptable match, J ≤ 50 nearly indistinguishable.
//! - **Coherent band**: the longest run of grid frequencies whose coherence is at
//!   least [`COHERENT`] (0.6, the customary floor).
//! - **Mismatch envelopes**: the Maximum Unnoticeable Added Dynamics bounds
//!   (Wood & Hodgkinson; as coded in Regan's `LoesBound.m`: gain bounds
//!   `20 log₁₀ |TF(jω)|`, phase bounds `∠TF(jω)`, ω in rad/s) on the mismatch
//!   model/flight.  They were drawn for fixed-wing pilots and serve rotorcraft
//!   engineers as a yardstick of how much mismatch a pilot would notice.
//! - **ADS-33 bandwidth and phase delay** of an attitude response to its
//!   cockpit control (ADS-33E-PRF §3.3; the definitions as in Regan's
//!   `BandwidthEst.m` / `TimeDelayEst.m`): `ω_180` where the phase is −180°;
//!   phase bandwidth where it is −135°; gain bandwidth where the gain is 6 dB
//!   above its value at `ω_180`; for a rate response type the bandwidth is the
//!   lesser of the two; `τ_p = −(φ(2ω_180) + 180°) / (57.3 · 2ω_180)`.

use nalgebra::Complex;
use serde::Serialize;

/// The coherence floor of the band a cost is taken over.
pub const COHERENT: f64 = 0.6;
/// A phase difference wrapped to (−180°, 180°].
pub fn wrap_deg(d: f64) -> f64 {
    (d + 180.0).rem_euclid(360.0) - 180.0
}

/// Frequencies of the cost.
pub const N_COST: usize = 20;
/// Magnitude and phase weights of the cost (per dB², per deg²).
pub const W_GAIN: f64 = 1.0;
pub const W_PHASE: f64 = 0.01745;

/// The coherence weight W_γ = [1.58 (1 − e^(−γ²))]² (`coherence` is γ²).
pub fn coherence_weight(coherence: f64) -> f64 {
    (1.58 * (1.0 - (-coherence).exp())).powi(2)
}

/// The band of `f_hz` over which `coherence` stays at least [`COHERENT`]: the
/// longest such run of grid points (at least three), as (first, last) index.
pub fn coherent_band(coherence: &[f64]) -> Option<(usize, usize)> {
    let mut best: Option<(usize, usize)> = None;
    let mut start: Option<usize> = None;
    for i in 0..=coherence.len() {
        let ok = i < coherence.len() && coherence[i] >= COHERENT;
        match (ok, start) {
            (true, None) => start = Some(i),
            (false, Some(s)) => {
                if best.is_none_or(|(a, b)| i - 1 - s > b - a) {
                    best = Some((s, i - 1));
                }
                start = None;
            }
            _ => {}
        }
    }
    best.filter(|(a, b)| b - a >= 2)
}

/// Linear interpolation of `v` (sampled at `f_hz`) at `f`, in log frequency.
pub(crate) fn interp(f_hz: &[f64], v: &[f64], f: f64) -> f64 {
    if f_hz.len() < 2 || v.len() < f_hz.len() {
        return f64::NAN;
    }
    let k = f_hz.partition_point(|&x| x < f).clamp(1, f_hz.len() - 1);
    let (f0, f1) = (f_hz[k - 1].ln(), f_hz[k].ln());
    let s = if f1 > f0 { ((f.ln() - f0) / (f1 - f0)).clamp(0.0, 1.0) } else { 0.0 };
    v[k - 1] + s * (v[k] - v[k - 1])
}

/// A cost J and where it was taken.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Cost {
    pub j: f64,
    pub f_lo_hz: f64,
    pub f_hi_hz: f64,
}

/// The cost J of the model's response (magnitude dB, phase deg, on `f_hz`)
/// against the flight's (with its coherence), over the flight's coherent band.
pub fn cost_j(
    f_hz: &[f64],
    flight_db: &[f64],
    flight_deg: &[f64],
    coherence: &[f64],
    model_db: &[f64],
    model_deg: &[f64],
) -> Option<Cost> {
    let (a, b) = coherent_band(coherence)?;
    let (lo, hi) = (f_hz[a], f_hz[b]);
    let mut sum = 0.0;
    for f in super::log_grid(lo, hi, N_COST) {
        let at = |v: &[f64]| interp(&f_hz[a..=b], &v[a..=b], f);
        let dg = at(model_db) - at(flight_db);
        let dp = wrap_deg(at(model_deg) - at(flight_deg));
        let w = coherence_weight(at(coherence));
        sum += w * (W_GAIN * dg * dg + W_PHASE * dp * dp);
    }
    let j = 20.0 / N_COST as f64 * sum;
    j.is_finite().then_some(Cost { j, f_lo_hz: lo, f_hi_hz: hi })
}

/// A polynomial in s at s = jω.
fn poly(c: &[f64], w: f64) -> Complex<f64> {
    let s = Complex::new(0.0, w);
    c.iter().fold(Complex::new(0.0, 0.0), |acc, &k| acc * s + k)
}

/// The MUAD envelope at ω (rad/s): (gain low, gain high) dB, (phase low, phase
/// high) deg, from the transfer functions of Regan's `LoesBound.m`.
pub fn muad_envelope(w_rad_s: f64) -> ((f64, f64), (f64, f64)) {
    let tf = |n: &[f64], d: &[f64]| poly(n, w_rad_s) / poly(d, w_rad_s);
    let gain_lo = 20.0 * tf(&[0.095, 9.92, 2.15], &[1.0, 11.6, 4.95]).norm().log10();
    let gain_hi = 20.0 * tf(&[3.16, 31.61, 22.79], &[1.0, 27.14, 1.84]).norm().log10();
    let phase_lo = tf(&[475.32, 184100.0, 29460.0], &[1.0, 11.66, 0.039]).arg().to_degrees();
    let phase_hi = tf(&[68.89, 1100.12, -275.22], &[1.0, 39.94, 9.99]).arg().to_degrees();
    ((gain_lo, gain_hi), (phase_lo, phase_hi))
}

/// How much of the coherent band the mismatch (model − flight) stays inside the
/// MUAD envelope: the fraction of its grid points within both the gain and the
/// phase bounds, and the worst excursion beyond them (dB, deg; 0 inside).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Envelope {
    pub inside_fraction: f64,
    pub worst_gain_db: f64,
    pub worst_phase_deg: f64,
}

pub fn envelope_check(
    f_hz: &[f64],
    flight_db: &[f64],
    flight_deg: &[f64],
    coherence: &[f64],
    model_db: &[f64],
    model_deg: &[f64],
) -> Option<Envelope> {
    let (a, b) = coherent_band(coherence)?;
    let (mut inside, mut wg, mut wp) = (0usize, 0.0f64, 0.0f64);
    for i in a..=b {
        let ((glo, ghi), (plo, phi)) = muad_envelope(2.0 * std::f64::consts::PI * f_hz[i]);
        let dg = model_db[i] - flight_db[i];
        let dp = wrap_deg(model_deg[i] - flight_deg[i]);
        let eg = (dg - ghi).max(glo - dg).max(0.0);
        let ep = (dp - phi).max(plo - dp).max(0.0);
        inside += usize::from(eg == 0.0 && ep == 0.0);
        wg = wg.max(eg);
        wp = wp.max(ep);
    }
    Some(Envelope { inside_fraction: inside as f64 / (b - a + 1) as f64, worst_gain_db: wg, worst_phase_deg: wp })
}

/// ADS-33 bandwidth and phase delay of an attitude response.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Bandwidth {
    /// Where the phase is −180°, rad/s (None: not reached in the band).
    pub w_180_rad_s: Option<f64>,
    pub w_bw_phase_rad_s: Option<f64>,
    pub w_bw_gain_rad_s: Option<f64>,
    /// The lesser of the two that are defined (a rate response type).
    pub w_bw_rad_s: Option<f64>,
    pub tau_p_s: Option<f64>,
}

/// The first frequency (rad/s) where `v` falls through `level`, interpolated
/// linearly in log frequency, over the points `range`.
fn crossing(w: &[f64], v: &[f64], level: f64, range: std::ops::RangeInclusive<usize>) -> Option<f64> {
    let (a, b) = (*range.start(), *range.end());
    (a..b).find_map(|i| {
        let (v0, v1) = (v[i], v[i + 1]);
        (v0 >= level && v1 < level).then(|| {
            let s = (v0 - level) / (v0 - v1);
            (w[i].ln() + s * (w[i + 1].ln() - w[i].ln())).exp()
        })
    })
}

/// The bandwidth of an attitude response (magnitude dB, phase deg unwrapped, on
/// `f_hz`), over the band where the coherence holds (the flight's; all points
/// for a model).  The phase is first put on the branch where it lies in
/// (−180°, 0°] at the band's first point, taking the control's sign out (a
/// response of −1 per inch is a response of 1 per inch of the other sign).
pub fn bandwidth(f_hz: &[f64], mag_db: &[f64], phase_deg: &[f64], coherence: Option<&[f64]>) -> Option<Bandwidth> {
    let (a, b) = match coherence {
        Some(c) => coherent_band(c)?,
        None => (0, f_hz.len().checked_sub(1)?),
    };
    if b < a + 1 {
        return None;
    }
    let w: Vec<f64> = f_hz.iter().map(|f| 2.0 * std::f64::consts::PI * f).collect();
    // Shift by a multiple of 180° so that the first point is in (−180, 0].
    let shift = 180.0 * ((-phase_deg[a]) / 180.0).floor();
    let ph: Vec<f64> = phase_deg.iter().map(|p| p + shift).collect();
    let w_180 = crossing(&w, &ph, -180.0, a..=b);
    let w_bw_phase = crossing(&w, &ph, -135.0, a..=b);
    let w_bw_gain = w_180.and_then(|w180| {
        let g180 = interp(&w[a..=b], &mag_db[a..=b], w180);
        crossing(&w, mag_db, g180 + 6.0, a..=b)
    });
    let w_bw = match (w_bw_phase, w_bw_gain) {
        (Some(p), Some(g)) => Some(p.min(g)),
        (p, g) => p.or(g),
    };
    let tau_p = w_180.and_then(|w180| {
        let w2 = 2.0 * w180;
        (w2 <= w[b]).then(|| -(interp(&w[a..=b], &ph[a..=b], w2) + 180.0) / (57.3 * w2))
    });
    Some(Bandwidth {
        w_180_rad_s: w_180,
        w_bw_phase_rad_s: w_bw_phase,
        w_bw_gain_rad_s: w_bw_gain,
        w_bw_rad_s: w_bw,
        tau_p_s: tau_p,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The cost of a constant 1 dB mismatch at a coherence of 0.6 is 20 W_γ(0.6)
    /// = 10.16: a W_γ of e^(−γ⁴) would give 4.56.
    #[test]
    fn cost_of_a_known_mismatch() {
        let f = super::super::log_grid(0.1, 3.0, 40);
        let flight_db = vec![0.0; 40];
        let model_db = vec![1.0; 40];
        let zero = vec![0.0; 40];
        let coherence = vec![0.6; 40];
        let c = cost_j(&f, &flight_db, &zero, &coherence, &model_db, &zero).unwrap();
        assert!((c.j - 20.0 * (1.58f64 * (1.0 - (-0.6f64).exp())).powi(2)).abs() < 1e-9, "{c:?}");
        assert!((c.j - 10.164).abs() < 1e-3, "{c:?}");
        // 10 degrees of phase weigh as 1.745 dB²; the band is all of the grid.
        let model_deg = vec![10.0; 40];
        let c = cost_j(&f, &flight_db, &zero, &[1.0; 40], &flight_db, &model_deg).unwrap();
        assert!((c.j - 20.0 * coherence_weight(1.0) * 1.745).abs() < 1e-6, "{c:?}");
        assert_eq!((c.f_lo_hz, c.f_hi_hz), (f[0], f[39]));
        // Phases a full turn apart are the same phase.
        let c = cost_j(&f, &flight_db, &zero, &[1.0; 40], &flight_db, &[360.0; 40]).unwrap();
        assert!(c.j < 1e-9);
    }

    #[test]
    fn the_band_is_the_longest_coherent_run() {
        let c = [0.2, 0.9, 0.9, 0.5, 0.7, 0.8, 0.9, 0.95, 0.3];
        assert_eq!(coherent_band(&c), Some((4, 7)));
        assert_eq!(coherent_band(&[0.9, 0.9, 0.1]), None);
    }

    /// An attitude response K/(s (τs + 1)) with a delay: its bandwidth and phase
    /// delay from the definitions, worked by hand.
    #[test]
    fn bandwidth_of_a_rate_system_with_delay() {
        let (k, tau, delay) = (1.0, 0.25, 0.08);
        let f = super::super::log_grid(0.05, 5.0, 400);
        let h: Vec<Complex<f64>> = f
            .iter()
            .map(|&f| {
                let s = Complex::new(0.0, 2.0 * std::f64::consts::PI * f);
                Complex::new(k, 0.0) / (s * (s * tau + 1.0)) * (-s * delay).exp()
            })
            .collect();
        let r = super::super::Response::exact(&f, h.clone());
        let bw = bandwidth(&f, &r.mag_db(), &r.phase_deg(), None).unwrap();
        // Phase −90 − atan(ωτ) − ωd (deg): −135 at atan(ωτ) + ωd = 45°.
        let phase = |w: f64| -90.0 - (w * tau).atan().to_degrees() - (w * delay).to_degrees();
        let solve = |target: f64| {
            let (mut lo, mut hi) = (0.01, 100.0);
            for _ in 0..100 {
                let mid = 0.5 * (lo + hi);
                if phase(mid) > target { lo = mid } else { hi = mid }
            }
            lo
        };
        let (w135, w180) = (solve(-135.0), solve(-180.0));
        assert!((bw.w_bw_phase_rad_s.unwrap() / w135 - 1.0).abs() < 0.01, "{bw:?} vs {w135}");
        assert!((bw.w_180_rad_s.unwrap() / w180 - 1.0).abs() < 0.01, "{bw:?} vs {w180}");
        let tau_p = -(phase(2.0 * w180) + 180.0) / (57.3 * 2.0 * w180);
        assert!((bw.tau_p_s.unwrap() - tau_p).abs() < 0.002, "{bw:?} vs {tau_p}");
        assert!(bw.w_bw_rad_s.unwrap() <= w135 * 1.01);
        // A control of the other sign has the same bandwidth.
        let neg: Vec<Complex<f64>> = h.iter().map(|h| -h).collect();
        let r2 = super::super::Response { h: neg, ..r };
        let bw2 = bandwidth(&f, &r2.mag_db(), &r2.phase_deg(), None).unwrap();
        assert!((bw2.w_bw_phase_rad_s.unwrap() / w135 - 1.0).abs() < 0.01, "{bw2:?}");
    }

    #[test]
    fn muad_envelope_brackets_no_mismatch() {
        for w in [0.5, 1.0, 3.0, 10.0, 20.0] {
            let ((glo, ghi), (plo, phi)) = muad_envelope(w);
            assert!(glo < 0.0 && ghi > 0.0, "{w}: gain {glo} {ghi}");
            assert!(plo < 0.0 && phi > 0.0, "{w}: phase {plo} {phi}");
        }
    }
}
