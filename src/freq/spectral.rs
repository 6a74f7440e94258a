//! Cross-spectral matrices of several channels and the conditioned
//! (multi-input) responses taken from them (Bendat & Piersol, *Random Data*,
//! ch. 7; Tischler & Remple ch. 9: CIFER's MISO step).
//!
//! For channels `z_1 … z_m` (the inputs, then an output) the averaged spectral
//! matrix at a frequency is `G_ij = E[Z_i* Z_j]` (one-sided density).  For the
//! inputs `x` and an output `y` the conditioned responses solve
//! `G_xx H = G_xy`: each input's response with the others' contributions to `y`
//! taken out, as when a pilot's off-axis corrections move the output too.  With
//! the spectra conditioned on the other inputs `r`,
//! `G_ab·r = G_ab − G_ar G_rr⁻¹ G_rb`,
//! - `H_i = G_iy·r / G_ii·r` (the `i`-th element of `G_xx⁻¹ G_xy`);
//! - the partial coherence of input `i` with `y`, the others removed, is
//!   `γ²_iy·r = |G_iy·r|² / (G_ii·r G_yy·r)`;
//! - the random error of `|H_i|` is `√(1 − γ²) / (|γ| √(2 (n_d − q + 1)))`, `q`
//!   inputs (Bendat & Piersol eq. 9.90: each conditioning input costs one
//!   average).
//!
//! With one input these are the single-input `H = G_xy / G_xx`, its ordinary
//! coherence and random error.

use nalgebra::{Complex, DMatrix};

use super::{OVERLAP, Response};

/// Averaged spectral matrices of `m` channels over one window length.
#[derive(Debug, Clone, PartialEq)]
pub struct WindowSpectra {
    pub f_hz: Vec<f64>,
    pub window_s: f64,
    /// Segments averaged.
    pub segments: usize,
    /// Per frequency, the `m × m` Hermitian matrix `G_ij` (one-sided density).
    pub g: Vec<DMatrix<Complex<f64>>>,
    /// Whether the window resolves each frequency (two cycles per window).
    pub resolved: Vec<bool>,
}

/// The averaged spectral matrices of `series` (equal lengths are not needed:
/// the shortest sets the span) over segments `window_s` long, at `f_hz`.
///
/// Each segment has its mean and linear trend removed, is tapered by a Hann window and
/// transformed at each frequency the window resolves directly (one table of
/// `e^(−jωk dt)` per frequency, shared by every channel and segment: the
/// segment's own phase offset cancels in `Z_i* Z_j`); consecutive segments
/// overlap by [`OVERLAP`].  Where the window does not resolve a frequency its
/// matrix is zero (and `resolved` false).
pub fn window_spectra(series: &[&[f64]], dt_s: f64, window_s: f64, f_hz: &[f64]) -> WindowSpectra {
    let m = series.len();
    let n = series.iter().map(|s| s.len()).min().unwrap_or(0);
    let len = ((window_s / dt_s).round() as usize).clamp(2, n.max(2));
    let step = (((1.0 - OVERLAP) * len as f64).round() as usize).max(1);
    let taper: Vec<f64> =
        (0..len).map(|k| 0.5 * (1.0 - (2.0 * std::f64::consts::PI * k as f64 / (len - 1) as f64).cos())).collect();
    let energy: f64 = taper.iter().map(|w| w * w).sum();
    // One-sided density scale: 2 dt / Σw².
    let scale = 2.0 * dt_s / energy;
    let nf = f_hz.len();
    // The frequencies the window resolves (two cycles per window); the others
    // are neither transformed nor used (their G stays zero).
    let t = len as f64 * dt_s;
    let n_segments = if n >= len { (n - len) / step + 1 } else { 0 };
    let resolved: Vec<bool> = f_hz.iter().map(|&f| n_segments > 0 && f * t >= 2.0).collect();
    // e^{-jωk dt}, per resolved frequency, its real and imaginary parts apart
    // (the transform's inner loop is two dot products over the segment).
    let table: Vec<(usize, Vec<f64>, Vec<f64>)> = f_hz
        .iter()
        .enumerate()
        .filter(|&(i, _)| resolved[i])
        .map(|(i, &f)| {
            let w = -2.0 * std::f64::consts::PI * f * dt_s;
            (i, (0..len).map(|k| (w * k as f64).cos()).collect(), (0..len).map(|k| (w * k as f64).sin()).collect())
        })
        .collect();
    let mut g = vec![DMatrix::<Complex<f64>>::zeros(m, m); nf];
    let mut tapered = vec![vec![0.0; len]; m];
    let mut z = vec![Complex::new(0.0, 0.0); m];
    let centre = (len as f64 - 1.0) / 2.0;
    let spread: f64 = (0..len).map(|k| (k as f64 - centre).powi(2)).sum();
    let mut segments = 0;
    let mut start = 0;
    while n >= len && start + len <= n {
        for (c, s) in series.iter().enumerate() {
            // Less its least-squares line: a drifting trim (an attitude in an
            // unstable hover) would leak into the low frequencies.
            let seg = &s[start..start + len];
            let mean = seg.iter().sum::<f64>() / len as f64;
            let slope = seg.iter().enumerate().map(|(k, v)| (k as f64 - centre) * (v - mean)).sum::<f64>() / spread;
            for k in 0..len {
                tapered[c][k] = (seg[k] - mean - slope * (k as f64 - centre)) * taper[k];
            }
        }
        for (i, cos, sin) in &table {
            let i = *i;
            for (c, zc) in z.iter_mut().enumerate() {
                let (re, im) = dot2(cos, sin, &tapered[c]);
                *zc = Complex::new(re, im);
            }
            let gi = &mut g[i];
            for a in 0..m {
                for b in a..m {
                    gi[(a, b)] += z[a].conj() * z[b];
                }
            }
        }
        segments += 1;
        start += step;
    }
    let norm = scale / segments.max(1) as f64;
    for gi in &mut g {
        for a in 0..m {
            for b in a..m {
                gi[(a, b)] *= norm;
                if b != a {
                    gi[(b, a)] = gi[(a, b)].conj();
                }
            }
        }
    }
    debug_assert_eq!(segments, n_segments);
    WindowSpectra { f_hz: f_hz.to_vec(), window_s, segments, g, resolved }
}

/// `(Σ cos_k x_k, Σ sin_k x_k)`: the segment's transform at one frequency,
/// summed in four interleaved partial sums (the single running sum was bound
/// by the adder's latency; the order differs in the last bits only).
fn dot2(cos: &[f64], sin: &[f64], x: &[f64]) -> (f64, f64) {
    let n4 = x.len() / 4 * 4;
    let (mut re, mut im) = ([0.0f64; 4], [0.0f64; 4]);
    for ((c, s), v) in cos[..n4].chunks_exact(4).zip(sin[..n4].chunks_exact(4)).zip(x[..n4].chunks_exact(4)) {
        for l in 0..4 {
            re[l] += c[l] * v[l];
            im[l] += s[l] * v[l];
        }
    }
    let (mut r, mut i) = ((re[0] + re[1]) + (re[2] + re[3]), (im[0] + im[1]) + (im[2] + im[3]));
    for k in n4..x.len() {
        r += cos[k] * x[k];
        i += sin[k] * x[k];
    }
    (r, i)
}

/// What the conditioned estimate of one input's response gives at one
/// frequency (Bendat & Piersol ch. 7; CIFER's MISO diagnostics).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Conditioned {
    /// The response of the output to the input, the other inputs' parts removed.
    pub h: Complex<f64>,
    /// The partial coherence `γ²_iy·r` of the input with the output.
    pub partial_coherence: f64,
    /// The normalised random error of `|h|`.
    pub random_error: f64,
    /// The multiple coherence `γ²_y:x` of the output with all the inputs.
    pub multiple_coherence: f64,
    /// The largest ordinary coherence of the input with one of the others
    /// (0 with none): where it is high the inputs cannot be told apart.
    pub input_correlation: f64,
}

impl Conditioned {
    /// No estimate.
    pub const NONE: Conditioned = Conditioned {
        h: Complex::new(f64::NAN, f64::NAN),
        partial_coherence: f64::NAN,
        random_error: f64::NAN,
        multiple_coherence: f64::NAN,
        input_correlation: f64::NAN,
    };

    fn tuple(&self) -> (Complex<f64>, f64, f64) {
        (self.h, self.partial_coherence, self.random_error)
    }
}

/// The conditioned response, partial coherence and random error of input `on`
/// from the spectral matrix `g` of (inputs…, output) — the output last — with
/// `n_d` averages.
pub fn conditioned_at(g: &DMatrix<Complex<f64>>, on: usize, n_d: f64) -> (Complex<f64>, f64, f64) {
    conditioned_full(g, on, n_d).tuple()
}

/// [`conditioned_at`] with the multiple coherence and the input correlation.
pub fn conditioned_full(g: &DMatrix<Complex<f64>>, on: usize, n_d: f64) -> Conditioned {
    let y = g.nrows() - 1;
    let q = y as f64;
    if (0..=y).any(|i| g[(i, i)].re.is_nan() || g[(i, i)].re <= 0.0) {
        return Conditioned::NONE;
    }
    // Scaled to unit diagonal first: the inputs (in) and outputs (rad/s, ft/s²)
    // differ by orders of magnitude.
    let d: Vec<f64> = (0..=y).map(|i| g[(i, i)].re.sqrt()).collect();
    let unit = DMatrix::from_fn(y + 1, y + 1, |i, j| g[(i, j)] / (d[i] * d[j]));
    // Spectra conditioned on the other inputs r: G_ab·r = G_ab − G_ar G_rr⁻¹ G_rb.
    let rest: Vec<usize> = (0..y).filter(|&i| i != on).collect();
    let cond: Box<dyn Fn(usize, usize) -> Complex<f64>> = if rest.is_empty() {
        Box::new(|a, b| unit[(a, b)])
    } else {
        let r = rest.len();
        let g_rr = DMatrix::from_fn(r, r, |i, j| unit[(rest[i], rest[j])]);
        let Some(inv) = g_rr.try_inverse() else { return Conditioned::NONE };
        let unit = &unit;
        let rest = &rest;
        Box::new(move |a, b| {
            let g_ar = DMatrix::from_fn(1, r, |_, j| unit[(a, rest[j])]);
            let g_rb = DMatrix::from_fn(r, 1, |i, _| unit[(rest[i], b)]);
            unit[(a, b)] - (g_ar * &inv * g_rb)[(0, 0)]
        })
    };
    let (g_ii, g_yy, g_iy) = (cond(on, on).re, cond(y, y).re, cond(on, y));
    if !(g_ii > 0.0 && g_yy > 0.0) {
        return Conditioned::NONE;
    }
    let h = g_iy / g_ii * (d[y] / d[on]);
    let c = (g_iy.norm_sqr() / (g_ii * g_yy)).clamp(0.0, 1.0);
    let dof = (n_d - q + 1.0).max(1.0);
    let e = (1.0 - c).sqrt() / (c.sqrt() * (2.0 * dof).sqrt());
    // The output's spectrum left after every input: G_yy·x = G_yy·r − |G_iy·r|² / G_ii·r
    // (the unit-scaled G_yy is 1), so γ²_y:x = 1 − G_yy·x.
    let multiple = (1.0 - (g_yy - g_iy.norm_sqr() / g_ii)).clamp(0.0, 1.0);
    let input_correlation = rest.iter().map(|&j| unit[(on, j)].norm_sqr().clamp(0.0, 1.0)).fold(0.0, f64::max);
    Conditioned { h, partial_coherence: c, random_error: e, multiple_coherence: multiple, input_correlation }
}

/// The composite conditioned response of the channel `output` to the input
/// `on` (both indices into the windows' channels) with the contributions of
/// `inputs` (which include `on`) removed: at each frequency, every window that
/// resolves it weighs in with its spectral matrix times 1/ε_r² of this response,
/// and the response, partial coherence and random error come from the weighted
/// matrix (`n_d` the most segments among them).
pub fn conditioned(windows: &[WindowSpectra], inputs: &[usize], on: usize, output: usize) -> Response {
    let f_hz: &[f64] = windows.first().map_or(&[], |w| &w.f_hz);
    let nf = f_hz.len();
    let mut out = Response::empty(f_hz);
    let Some(k_on) = inputs.iter().position(|&i| i == on) else {
        for _ in 0..nf {
            out.push_full(Conditioned::NONE);
        }
        return out;
    };
    let channels: Vec<usize> = inputs.iter().copied().chain([output]).collect();
    let k = channels.len();
    let sub = |g: &DMatrix<Complex<f64>>| DMatrix::from_fn(k, k, |i, j| g[(channels[i], channels[j])]);
    for i in 0..nf {
        let mut sum = DMatrix::<Complex<f64>>::zeros(k, k);
        let (mut wsum, mut n_d) = (0.0, 0.0f64);
        for w in windows {
            if !w.resolved[i] {
                continue;
            }
            let g = sub(&w.g[i]);
            let e = conditioned_full(&g, k_on, w.segments as f64).random_error;
            // (an exact response has no random error: floored, it still weighs)
            let weight = if e.is_finite() { 1.0 / e.max(1e-6).powi(2) } else { 0.0 };
            if weight == 0.0 {
                continue;
            }
            sum += g * Complex::new(weight, 0.0);
            wsum += weight;
            n_d = n_d.max(w.segments as f64);
        }
        out.push_full(if wsum > 0.0 {
            conditioned_full(&(sum / Complex::new(wsum, 0.0)), k_on, n_d)
        } else {
            Conditioned::NONE
        });
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Two correlated inputs driving one output through known gains: the
    /// single-input response of either is biased by the other, the conditioned
    /// one is not.
    #[test]
    fn conditioning_removes_a_correlated_second_input() {
        let dt = 0.02;
        let n: usize = 6000;
        let mut rng = crate::rng::Rng::new(3);
        // x1 broadband; x2 = 0.6 x1 (one step late) + its own noise.
        let x1: Vec<f64> = (0..n).map(|_| rng.normal()).collect();
        let x2: Vec<f64> = (0..n).map(|k| 0.6 * x1[k.saturating_sub(1)] + 0.5 * rng.normal()).collect();
        // y = 2 x1 − 3 x2 + noise.
        let y: Vec<f64> = (0..n).map(|k| 2.0 * x1[k] - 3.0 * x2[k] + 0.05 * rng.normal()).collect();
        let f = [0.3, 1.0, 3.0];
        let w = [window_spectra(&[&x1, &x2, &y], dt, 10.0, &f)];
        let h1 = conditioned(&w, &[0, 1], 0, 2);
        let h2 = conditioned(&w, &[0, 1], 1, 2);
        for i in 0..f.len() {
            assert!((h1.h[i] - Complex::new(2.0, 0.0)).norm() < 0.05, "{:?}", h1.h[i]);
            assert!((h2.h[i] - Complex::new(-3.0, 0.0)).norm() < 0.05, "{:?}", h2.h[i]);
            assert!(h1.coherence[i] > 0.99 && h2.coherence[i] > 0.99);
        }
        // Alone, x1 carries x2's share: far from 2.
        let single = conditioned(&w, &[0], 0, 2);
        assert!((single.h[0] - Complex::new(2.0, 0.0)).norm() > 0.5, "{:?}", single.h[0]);
        // With one input, the conditioned response is the single-input one.
        let s = super::super::spectra(&x1, &y, dt, 10.0, &f);
        let r = super::super::response(&s);
        for i in 0..f.len() {
            assert!((r.h[i] - single.h[i]).norm() < 1e-9 * r.h[i].norm());
            assert!((r.coherence[i] - single.coherence[i]).abs() < 1e-9);
        }
    }

    /// The diagnostics: the input coherence is the ordinary coherence of the
    /// two inputs (0.6² / (0.6² + 0.5²) = 0.59 here), the multiple coherence
    /// that of the output with both (nearly 1: little noise), and where the
    /// inputs move together beyond the limit the estimate is flagged.
    #[test]
    fn the_diagnostics_measure_the_inputs_correlation_and_the_whole_fit() {
        let dt = 0.02;
        let n: usize = 6000;
        let mut rng = crate::rng::Rng::new(5);
        let x1: Vec<f64> = (0..n).map(|_| rng.normal()).collect();
        let x2: Vec<f64> = (0..n).map(|k| 0.6 * x1[k.saturating_sub(1)] + 0.5 * rng.normal()).collect();
        let x3: Vec<f64> = (0..n).map(|k| 0.9 * x1[k] + 0.1 * rng.normal()).collect();
        let y: Vec<f64> = (0..n).map(|k| 2.0 * x1[k] - 3.0 * x2[k] + 0.05 * rng.normal()).collect();
        let f = [0.3, 1.0, 3.0];
        let w = [window_spectra(&[&x1, &x2, &x3, &y], dt, 10.0, &f)];
        let on2 = conditioned(&w, &[0, 1], 0, 3);
        let alone = conditioned(&w, &[0], 0, 3);
        let on3 = conditioned(&w, &[0, 2], 0, 3);
        for i in 0..f.len() {
            let expected = 0.36 / (0.36 + 0.25);
            assert!((on2.input_correlation[i] - expected).abs() < 0.08, "{}", on2.input_correlation[i]);
            assert!(on2.multiple_coherence[i] > 0.99, "{}", on2.multiple_coherence[i]);
            assert_eq!(alone.input_correlation[i], 0.0);
            // alone, the multiple coherence is the ordinary one
            assert!((alone.multiple_coherence[i] - alone.coherence[i]).abs() < 1e-9);
            // x3 is nearly x1: flagged; x2 (0.59) just above the limit too
            assert!(on3.input_correlation[i] > 0.95);
        }
        assert!(on3.flagged().iter().all(|&f| f));
        assert!(alone.flagged().iter().all(|&f| !f));
    }
}
