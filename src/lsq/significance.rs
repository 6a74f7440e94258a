//! Significance of a model change: the chi-squared distribution, and the
//! likelihood-ratio test of nested output-error fits with the noise covariance
//! estimated (maximum likelihood).
//!
//! With the measurement noise of each channel estimated, the fit's negative
//! log-likelihood at its optimum is, up to a constant, the concentrated form
//! `½ Σ_c N_c ln σ̂_c²` over the channels `c` (N_c samples, σ̂_c² their mean
//! squared residual; Jategaonkar, *Flight Vehicle System Identification*, eq.
//! 4.25). Two nested fits differ by `LR = 2 (L₀ − L₁)`, χ²-distributed with as
//! many degrees of freedom as parameters added, when the residuals are white.
//! Flight-test residuals are not (Morelli & Klein 1995): the information of
//! correlated samples is overstated by the ratio of the colored-residual variance
//! of the added direction to its Cramér-Rao variance, and the statistic is divided
//! by that ratio (the Rao-Scott first-order correction) before it is judged.

/// ln Γ(x) for x > 0 (Lanczos, g = 7, n = 9; relative error below 1e-15).
pub fn ln_gamma(x: f64) -> f64 {
    const G: f64 = 7.0;
    const C: [f64; 9] = [
        0.999_999_999_999_809_9,
        676.520_368_121_885_1,
        -1_259.139_216_722_402_8,
        771.323_428_777_653_1,
        -176.615_029_162_140_6,
        12.507_343_278_686_905,
        -0.138_571_095_265_720_12,
        9.984_369_578_019_572e-6,
        1.505_632_735_149_311_6e-7,
    ];
    if x < 0.5 {
        // Reflection.
        let pi = std::f64::consts::PI;
        return (pi / (pi * x).sin()).ln() - ln_gamma(1.0 - x);
    }
    let x = x - 1.0;
    let mut a = C[0];
    let t = x + G + 0.5;
    for (i, c) in C.iter().enumerate().skip(1) {
        a += c / (x + i as f64);
    }
    0.5 * (2.0 * std::f64::consts::PI).ln() + (x + 0.5) * t.ln() - t + a.ln()
}

/// The regularised upper incomplete gamma function Q(a, x) = Γ(a, x) / Γ(a).
pub fn gamma_q(a: f64, x: f64) -> f64 {
    if a.is_nan() || a <= 0.0 || x.is_nan() {
        return f64::NAN;
    }
    if x <= 0.0 {
        return 1.0;
    }
    if x.is_infinite() {
        return 0.0;
    }
    let ln_prefactor = -x + a * x.ln() - ln_gamma(a);
    if x < a + 1.0 {
        // Series for P(a, x).
        let (mut sum, mut term, mut ap) = (1.0 / a, 1.0 / a, a);
        for _ in 0..10_000 {
            ap += 1.0;
            term *= x / ap;
            sum += term;
            if term.abs() < sum.abs() * 1e-16 {
                break;
            }
        }
        (1.0 - sum * ln_prefactor.exp()).max(0.0)
    } else {
        // Continued fraction for Q(a, x) (modified Lentz).
        let tiny = 1e-300;
        let mut b = x + 1.0 - a;
        let mut c = 1.0 / tiny;
        let mut d = 1.0 / b;
        let mut h = d;
        for i in 1..10_000 {
            let an = -(i as f64) * (i as f64 - a);
            b += 2.0;
            d = an * d + b;
            if d.abs() < tiny {
                d = tiny;
            }
            c = b + an / c;
            if c.abs() < tiny {
                c = tiny;
            }
            d = 1.0 / d;
            let delta = d * c;
            h *= delta;
            if (delta - 1.0).abs() < 1e-16 {
                break;
            }
        }
        (ln_prefactor.exp() * h).clamp(0.0, 1.0)
    }
}

/// P(χ²_dof > x): the p-value of a chi-squared statistic.
pub fn chi2_sf(x: f64, dof: usize) -> f64 {
    if dof == 0 {
        return f64::NAN;
    }
    gamma_q(0.5 * dof as f64, 0.5 * x.max(0.0))
}

/// A likelihood-ratio test of a fit with `added` more parameters against the fit
/// it extends.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LikelihoodRatio {
    /// 2 (L₀ − L₁), as the white-noise likelihood has it.
    pub statistic: f64,
    /// The colored-residual variance of the added direction over its Cramér-Rao
    /// variance (1 for white residuals; floored at 1).
    pub correction: f64,
    /// statistic / correction.
    pub corrected: f64,
    pub dof: usize,
    /// P(χ²_dof > corrected).
    pub p_value: f64,
    /// BIC of the extended fit minus that of the fit it extends, from the
    /// corrected statistic: `dof · ln N − corrected` (negative favours the
    /// extension).
    pub delta_bic: f64,
}

impl LikelihoodRatio {
    /// The test from the two fits' negative log-likelihoods, the correction, the
    /// parameters added and the number of data rows.
    pub fn new(nll_base: f64, nll_extended: f64, correction: f64, dof: usize, n_rows: usize) -> LikelihoodRatio {
        let statistic = (2.0 * (nll_base - nll_extended)).max(0.0);
        let correction = if correction.is_finite() { correction.max(1.0) } else { 1.0 };
        let corrected = statistic / correction;
        LikelihoodRatio {
            statistic,
            correction,
            corrected,
            dof,
            p_value: chi2_sf(corrected, dof),
            delta_bic: dof as f64 * (n_rows.max(1) as f64).ln() - corrected,
        }
    }
}

/// The variance of `a·θ` under covariance `c`, for a sparse `a` (index, weight).
pub fn quad_form(c: &nalgebra::DMatrix<f64>, a: &[(usize, f64)]) -> f64 {
    a.iter().map(|&(i, x)| a.iter().map(|&(j, y)| x * y * c[(i, j)]).sum::<f64>()).sum()
}

/// Holm's step-down adjustment of `p` (single-test p-values, any order) for
/// the number of tests: the adjusted values, in the same order.
pub fn holm_adjusted(p: &[f64]) -> Vec<f64> {
    let mut order: Vec<usize> = (0..p.len()).collect();
    order.sort_by(|&a, &b| p[a].total_cmp(&p[b]));
    let m = p.len();
    let mut out = vec![f64::NAN; m];
    let mut running: f64 = 0.0;
    for (rank, &i) in order.iter().enumerate() {
        running = running.max(((m - rank) as f64 * p[i]).min(1.0));
        out[i] = running;
    }
    out
}

/// The concentrated negative log-likelihood of residuals `r` whose rows belong
/// to the channels `row_channel` (`None`: a prior row, which adds ½ r²):
/// `½ Σ_c N_c ln(mean of r² over c)`.
pub fn concentrated_nll(row_channel: &[Option<usize>], r: &[f64]) -> f64 {
    let n = row_channel.iter().flatten().max().map_or(0, |m| m + 1);
    let mut sum = vec![0.0; n];
    let mut count = vec![0usize; n];
    let mut prior = 0.0;
    for (o, v) in row_channel.iter().zip(r) {
        match o {
            Some(c) => {
                sum[*c] += v * v;
                count[*c] += 1;
            }
            None => prior += 0.5 * v * v,
        }
    }
    prior
        + sum
            .iter()
            .zip(&count)
            .filter(|(_, n)| **n > 0)
            .map(|(s, &n)| 0.5 * n as f64 * (s / n as f64).max(1e-300).ln())
            .sum::<f64>()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn chi_squared_quantiles_match_the_tables() {
        // (x, dof, upper tail): standard table values.
        for (x, dof, p) in [
            (3.841_458_820_694_124, 1, 0.05),
            (6.634_896_601_021_214, 1, 0.01),
            (10.827_566_170_662_733, 1, 0.001),
            (5.991_464_547_107_979, 2, 0.05),
            (13.815_510_557_964_274, 2, 0.001),
            (18.307_038_053_275_146, 10, 0.05),
            (0.454_936_423_119_572_7, 1, 0.5),
            (124.342_113_404_070_7, 100, 0.05),
        ] {
            let got = chi2_sf(x, dof);
            assert!((got - p).abs() < 1e-9 * p.max(1e-3) + 1e-12, "chi2({dof}) > {x}: {got} vs {p}");
        }
        assert_eq!(chi2_sf(0.0, 3), 1.0);
        assert!(chi2_sf(2000.0, 1) < 1e-300);
        // ln Γ at integers and a half.
        assert!((ln_gamma(5.0) - 24f64.ln()).abs() < 1e-13);
        assert!((ln_gamma(0.5) - std::f64::consts::PI.sqrt().ln()).abs() < 1e-13);
    }

    #[test]
    fn the_concentrated_likelihood_is_half_n_log_variance_per_channel() {
        let rows = [Some(0), Some(0), Some(1), Some(1), None];
        let r = [1.0, -1.0, 2.0, 2.0, 3.0];
        let want = 0.5 * 2.0 * 1f64.ln() + 0.5 * 2.0 * 4f64.ln() + 4.5;
        assert!((concentrated_nll(&rows, &r) - want).abs() < 1e-12);
        let lr = LikelihoodRatio::new(100.0, 90.0, 2.0, 1, 1000);
        assert_eq!((lr.statistic, lr.corrected), (20.0, 10.0));
        assert!((lr.delta_bic - (1000f64.ln() - 10.0)).abs() < 1e-12);
        assert!((lr.p_value - chi2_sf(10.0, 1)).abs() < 1e-15);
        // Holm: 3 × the smallest, 2 × the next, never below a smaller one's.
        let h = holm_adjusted(&[0.04, 0.001, 0.03]);
        for (got, want) in h.iter().zip([0.06, 0.003, 0.06]) {
            assert!((got - want).abs() < 1e-15, "{h:?}");
        }
        // A correction below one (residuals whiter than white) is not taken.
        assert_eq!(LikelihoodRatio::new(100.0, 90.0, 0.5, 1, 10).corrected, 20.0);
    }
}
