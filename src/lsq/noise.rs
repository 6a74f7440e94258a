//! The measurement-noise model of a least-squares problem: one noise variance
//! per output channel, held as the rows' weights, the maximum-likelihood update
//! of the variances from the residuals (the relaxation of SIDPAC and FVSysID),
//! and the weighted cost.
//!
//! One owner for all three: the solver weighs its steps and judges its cost with
//! it, the statistics weigh the information matrix with it, and a caller may
//! start it from noise measured elsewhere ([`NoiseModel::from_record_noise`]).

use nalgebra::DVector;

/// Per-channel measurement noise, as row weights.
#[derive(Debug, Clone, PartialEq)]
pub struct NoiseModel {
    /// Weight of each output channel, 1/sigma (model units).
    pub channel_weights: Vec<f64>,
    /// Re-estimated from the residuals between iterations (maximum likelihood), or
    /// held fixed.
    pub ml: bool,
    /// Output channel of each row (`None`: a prior row, weight 1).
    row_channel: Vec<Option<usize>>,
    /// A factor on each channel's maximum-likelihood weight (1 but where a
    /// channel is given a share of the cost other than its rows' count: the
    /// frequency-response rows of a fit in both domains).
    emphasis: Vec<f64>,
}

impl NoiseModel {
    /// A noise model over rows whose channels are `row_channel`, starting from
    /// `channel_weights` (1/sigma per channel).
    pub fn new(row_channel: Vec<Option<usize>>, channel_weights: Vec<f64>, ml: bool) -> Self {
        let emphasis = vec![1.0; channel_weights.len()];
        Self { channel_weights, ml, row_channel, emphasis }
    }

    /// This model with channel `c`'s maximum-likelihood weight multiplied by `e`:
    /// its weight becomes e/sqrt(R_c), and its rows count e² times in the cost.
    pub fn with_emphasis(mut self, c: usize, e: f64) -> Self {
        if let Some(x) = self.emphasis.get_mut(c) {
            *x = e;
        }
        self
    }

    /// The factor on each channel's maximum-likelihood weight.
    pub fn emphasis(&self) -> &[f64] {
        &self.emphasis
    }

    /// The noise of each channel as the record shows it (`sigma`, 1 sigma per
    /// channel, model units): the weights of the sensitivity analysis before a fit,
    /// when the residuals still hold the model's error.  Where a channel's noise
    /// cannot be read off the record, every weight comes from the residuals `r`.
    pub fn from_record_noise(row_channel: Vec<Option<usize>>, sigma: &[f64], r: &DVector<f64>) -> Self {
        let mut m = Self::new(row_channel, sigma.iter().map(|s| 1.0 / s.max(1e-12)).collect(), false);
        if sigma.iter().any(|s| !(s.is_finite() && *s > 0.0)) {
            m.estimate(r);
        }
        m
    }

    /// Number of rows.
    pub fn n_rows(&self) -> usize {
        self.row_channel.len()
    }

    /// Output channel of each row.
    pub fn row_channels(&self) -> &[Option<usize>] {
        &self.row_channel
    }

    /// Weight of one row.
    #[inline]
    pub fn row_weight(&self, row: usize) -> f64 {
        self.row_channel[row].map(|c| self.channel_weights[c]).unwrap_or(1.0)
    }

    /// Weight of every row.
    pub fn row_weights(&self) -> DVector<f64> {
        DVector::from_iterator(self.row_channel.len(), (0..self.row_channel.len()).map(|i| self.row_weight(i)))
    }

    /// The maximum-likelihood estimate of each channel's variance from residuals,
    /// R_c = mean(r_c²), taken as the new weights 1/sqrt(R_c); returns the largest
    /// relative change of a variance.
    pub fn estimate(&mut self, r: &DVector<f64>) -> f64 {
        let n = self.channel_weights.len();
        let mut sum = vec![0.0; n];
        let mut count = vec![0usize; n];
        for (o, v) in self.row_channel.iter().zip(r.iter()) {
            if let Some(c) = o {
                sum[*c] += v * v;
                count[*c] += 1;
            }
        }
        let mut change: f64 = 0.0;
        for c in 0..n {
            if count[c] == 0 {
                continue;
            }
            let var = (sum[c] / count[c] as f64).max(1e-16);
            let e = self.emphasis[c];
            let old = (e / self.channel_weights[c]).powi(2);
            change = change.max((var / old - 1.0).abs());
            self.channel_weights[c] = e / var.sqrt();
        }
        change
    }

    /// Weighted cost ½ Σ (w r)².
    pub fn cost(&self, r: &DVector<f64>) -> f64 {
        0.5 * r.iter().enumerate().map(|(i, v)| (self.row_weight(i) * v).powi(2)).sum::<f64>()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_ml_update_takes_each_channels_mean_square() {
        // Two channels and a prior row: variances 4 and 0.25; the prior keeps weight 1.
        let rows = vec![Some(0), Some(0), Some(1), Some(1), None];
        let r = DVector::from_vec(vec![2.0, -2.0, 0.5, -0.5, 3.0]);
        let mut m = NoiseModel::new(rows, vec![1.0, 1.0], true);
        let change = m.estimate(&r);
        assert!((m.channel_weights[0] - 0.5).abs() < 1e-15 && (m.channel_weights[1] - 2.0).abs() < 1e-15);
        assert!((change - 3.0).abs() < 1e-12, "{change}");
        assert_eq!(m.row_weights().as_slice(), &[0.5, 0.5, 2.0, 2.0, 1.0]);
        // At the ML weights every channel contributes half its sample count.
        assert!((m.cost(&r) - (0.5 * 4.0 + 0.5 * 9.0)).abs() < 1e-12);
        assert!(m.estimate(&r) < 1e-15);
    }

    #[test]
    fn an_emphasised_channel_keeps_its_factor_through_the_update() {
        let rows = vec![Some(0), Some(0), Some(1), Some(1)];
        let r = DVector::from_vec(vec![2.0, -2.0, 0.5, -0.5]);
        let mut m = NoiseModel::new(rows, vec![1.0, 1.0], true).with_emphasis(1, 3.0);
        m.estimate(&r);
        assert!((m.channel_weights[0] - 0.5).abs() < 1e-15 && (m.channel_weights[1] - 6.0).abs() < 1e-15);
        // The emphasised rows' weighted mean square is e² = 9, the other's 1.
        assert!((m.cost(&r) - 0.5 * (2.0 + 2.0 * 9.0)).abs() < 1e-12);
        assert!(m.estimate(&r) < 1e-15);
    }
}
