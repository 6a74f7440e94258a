//! Residuals correlated in time: the Bartlett-windowed sums of per-sample
//! scores that the colored-residual correction of a covariance (Morelli &
//! Klein's) is built from.

/// The scores `g` smoothed by the Bartlett window of the colored-residual
/// correction: h(k) = Σ_{|τ|≤L} (1 − |τ|/(L+1)) g(k+τ) of `n` rows of `nc`
/// values (row major; g zero outside the rows).  The Bartlett
/// window is a box of m = L + 1 samples correlated with itself, over m: h is g
/// summed over a box ahead and then over a box behind, by running sums, in O(n)
/// where the direct sum takes O(n L) (200 lags of a 2 s window at 100 Hz).
pub fn bartlett_smoothed(g: &[f64], n: usize, nc: usize, lags: usize) -> Vec<f64> {
    if n == 0 || nc == 0 {
        // (a window without samples: nothing to smooth)
        return vec![0.0; n * nc];
    }
    let m = lags + 1;
    // s(k) = Σ_{j<m} g(k + j) for k = −(m−1) … n−1, stored at k + m − 1.
    let len = n + m - 1;
    let mut s = vec![0.0; len * nc];
    let mut acc = vec![0.0; nc];
    // The window [k, k + m) slides from k = −(m−1): add g(k + m − 1), drop g(k − 1).
    for idx in 0..len {
        let k = idx as isize - (m as isize - 1);
        let enter = k + m as isize - 1;
        if (0..n as isize).contains(&enter) {
            let e = enter as usize;
            acc.iter_mut().zip(&g[e * nc..(e + 1) * nc]).for_each(|(a, v)| *a += v);
        }
        let leave = k - 1;
        if (0..n as isize).contains(&leave) {
            let l = leave as usize;
            acc.iter_mut().zip(&g[l * nc..(l + 1) * nc]).for_each(|(a, v)| *a -= v);
        }
        s[idx * nc..(idx + 1) * nc].copy_from_slice(&acc);
    }
    // h(k) = (1/m) Σ_{i<m} s(k − i) = (1/m) Σ of s's entries k … k + m − 1.
    let mut h = vec![0.0; n * nc];
    acc.fill(0.0);
    for v in s[..m * nc].chunks_exact(nc) {
        acc.iter_mut().zip(v).for_each(|(a, x)| *a += x);
    }
    let inv_m = 1.0 / m as f64;
    for k in 0..n {
        h[k * nc..(k + 1) * nc].iter_mut().zip(&acc).for_each(|(o, a)| *o = a * inv_m);
        if k + 1 < n {
            let (enter, leave) = ((k + m) * nc, k * nc);
            for j in 0..nc {
                acc[j] += s[enter + j] - s[leave + j];
            }
        }
    }
    h
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_running_bartlett_sum_is_the_direct_one() {
        let mut rng = crate::rng::Rng::new(11);
        assert!(bartlett_smoothed(&[], 0, 3, 0).is_empty(), "no samples, no panic");
        for (n, nc, lags) in [(50, 3, 7), (40, 2, 39), (5, 1, 0), (30, 4, 1)] {
            let g: Vec<f64> = (0..n * nc).map(|_| rng.normal()).collect();
            let h = bartlett_smoothed(&g, n, nc, lags);
            for k in 0..n {
                for j in 0..nc {
                    let mut direct = 0.0;
                    for t in -(lags as isize)..=lags as isize {
                        let kk = k as isize + t;
                        if (0..n as isize).contains(&kk) {
                            let c = 1.0 - t.unsigned_abs() as f64 / (lags as f64 + 1.0);
                            direct += c * g[kk as usize * nc + j];
                        }
                    }
                    assert!(
                        (h[k * nc + j] - direct).abs() < 1e-12,
                        "n {n} lags {lags} k {k}: {} {direct}",
                        h[k * nc + j]
                    );
                }
            }
        }
    }
}
