//! The vocabulary of a least-squares fit, below the solver and every problem:
//! sensitivities dy/dθ held block-sparse by maneuver ([`BlockJacobian`]), the
//! weighted normal equations they give, their secant update, the finite
//! difference schemes, and the inverse and solve of a symmetric positive
//! semi-definite matrix that the solver and the statistics share.

use nalgebra::{DMatrix, DVector};
use rayon::prelude::*;

/// Sensitivities dy/dθ held by maneuver: a maneuver's block has a column only for
/// the parameters that move it (its own biases and initial conditions, and every
/// shared one), so per-maneuver parameters cost no dense storage.
#[derive(Debug, Clone)]
pub struct BlockJacobian {
    pub n_params: usize,
    pub blocks: Vec<JacBlock>,
    /// Rows beyond the maneuvers' (priors, penalties): (row, parameter,
    /// d(row)/d(parameter)), the entries of one row consecutive.
    pub priors: Vec<(usize, usize, f64)>,
}

/// The sensitivities of one maneuver's rows.
#[derive(Debug, Clone)]
pub struct JacBlock {
    pub maneuver: usize,
    pub first_row: usize,
    /// Parameter index of each column.
    pub cols: Vec<usize>,
    /// rows × cols.
    pub j: DMatrix<f64>,
}

impl BlockJacobian {
    /// The weighted normal equations: H = JᵀW²J and b = JᵀW²r, with row weights `w`.
    pub fn normal_equations(&self, w: &DVector<f64>, r: &DVector<f64>) -> (DMatrix<f64>, DVector<f64>) {
        self.normal_equations_of(w, r, |_| true, true)
    }

    /// [`Self::normal_equations`] of the maneuver blocks `keep` selects, with the
    /// extra rows (priors, penalties) or without.
    pub fn normal_equations_of(
        &self,
        w: &DVector<f64>,
        r: &DVector<f64>,
        keep: impl Fn(&JacBlock) -> bool,
        extra_rows: bool,
    ) -> (DMatrix<f64>, DVector<f64>) {
        let n = self.n_params;
        let kept: Vec<&JacBlock> = self.blocks.iter().filter(|b| keep(b)).collect();
        let parts: Vec<(DMatrix<f64>, DVector<f64>)> = kept
            .par_iter()
            .map(|b| {
                // Jᵀ (one copy), its columns (J's rows, contiguous) scaled by
                // w², then JᵀW²J by one blocked product and JᵀW²r.
                let nr = b.j.nrows();
                let wb = w.rows(b.first_row, nr);
                let mut jt = b.j.transpose();
                for (mut col, &wi) in jt.column_iter_mut().zip(wb.iter()) {
                    col *= wi * wi;
                }
                let h = &jt * &b.j;
                let g = jt * r.rows(b.first_row, nr);
                (h, g)
            })
            .collect();
        let mut h = DMatrix::zeros(n, n);
        let mut g = DVector::zeros(n);
        for (b, (hb, gb)) in kept.iter().zip(parts) {
            for (a, &ca) in b.cols.iter().enumerate() {
                g[ca] += gb[a];
                for (c, &cc) in b.cols.iter().enumerate() {
                    h[(ca, cc)] += hb[(a, c)];
                }
            }
        }
        // Extra rows: a prior's touches one parameter; a penalty row (see
        // `pareto`) may touch many, and adds their cross terms.
        let extra: &[(usize, usize, f64)] = if extra_rows { &self.priors } else { &[] };
        for (k, &(row, p, d)) in extra.iter().enumerate() {
            let wi = w[row];
            g[p] += wi * wi * d * r[row];
            for &(_, q, d2) in extra[k..].iter().take_while(|x| x.0 == row) {
                h[(p, q)] += wi * wi * d * d2;
                if q != p {
                    h[(q, p)] += wi * wi * d * d2;
                }
            }
        }
        (h, g)
    }
}

impl BlockJacobian {
    /// JᵀW²v with row weights `w`: the right-hand side of the normal equations
    /// for the rows `v` (the maneuvers' and the extra rows').
    pub fn transpose_weighted(&self, w: &DVector<f64>, v: &DVector<f64>) -> DVector<f64> {
        let mut g = DVector::zeros(self.n_params);
        for b in &self.blocks {
            let nr = b.j.nrows();
            let wv = v.rows(b.first_row, nr).zip_map(&w.rows(b.first_row, nr), |x, wi| wi * wi * x);
            let gb = b.j.tr_mul(&wv);
            for (a, &c) in b.cols.iter().enumerate() {
                g[c] += gb[a];
            }
        }
        for &(row, p, d) in &self.priors {
            g[p] += w[row] * w[row] * d * v[row];
        }
        g
    }

    /// Schubert's sparse Broyden update after a step `s` that changed the
    /// predictions by `dy` (data rows): each block's columns that are not
    /// `exact` get the rank-one correction that makes the block reproduce the
    /// change, J_b += (dy_b − J_b s_b) s̃_bᵀ / ‖s̃_b‖², in parameters scaled by
    /// `scale` (so that units do not weigh in).  Exact columns (a bias moves its
    /// channel one for one) and the prior rows are left as they are.
    pub fn secant_update(&mut self, s: &DVector<f64>, dy: &DVector<f64>, scale: &DVector<f64>, exact: &[bool]) {
        self.blocks.par_iter_mut().for_each(|b| {
            let sc: Vec<f64> = b.cols.iter().map(|&c| s[c]).collect();
            // s̃/scale: the update's direction in the unscaled parameters.
            let dir: Vec<f64> = b
                .cols
                .iter()
                .zip(&sc)
                .map(|(&c, &sv)| if exact[c] { 0.0 } else { sv / (scale[c] * scale[c]) })
                .collect();
            let denom: f64 =
                b.cols.iter().zip(&sc).filter(|(c, _)| !exact[**c]).map(|(&c, &sv)| (sv / scale[c]).powi(2)).sum();
            if !(denom > 0.0 && denom.is_finite()) {
                return;
            }
            let sv = DVector::from_vec(sc);
            let predicted = &b.j * &sv;
            let nr = b.j.nrows();
            let miss = DVector::from_fn(nr, |i, _| (dy[b.first_row + i] - predicted[i]) / denom);
            if !miss.iter().all(|m| m.is_finite()) {
                return;
            }
            for (c, &d) in dir.iter().enumerate() {
                if d != 0.0 {
                    b.j.column_mut(c).axpy(d, &miss, 1.0);
                }
            }
        });
    }
}

/// Finite-difference scheme of the sensitivities.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Difference {
    Forward,
    Central,
}

/// The inverse of a symmetric positive semi-definite matrix: Cholesky of the
/// Jacobi-scaled matrix (unit diagonal, so that parameters of different units
/// do not spoil the conditioning), else its pseudo-inverse, which drops the
/// directions with singular values below 1e-12 of the largest.  A matrix with a
/// non-positive diagonal element gets that row and column as NaN.
pub fn spd_inverse(m: &DMatrix<f64>) -> DMatrix<f64> {
    let n = m.nrows();
    // (parameters with no information, held ones, are left out before the
    // factorisation: their zero rows would send every inverse to the SVD)
    if let Some(keep) = informed(m) {
        let inv = spd_inverse(&m.select_rows(&keep).select_columns(&keep));
        let mut out = DMatrix::from_element(n, n, f64::NAN);
        for (a, &i) in keep.iter().enumerate() {
            for (b, &j) in keep.iter().enumerate() {
                out[(i, j)] = inv[(a, b)];
            }
        }
        return out;
    }
    let s: Vec<f64> = (0..n).map(|i| 1.0 / m[(i, i)].abs().sqrt().max(1e-150)).collect();
    let scaled = DMatrix::from_fn(n, n, |i, j| m[(i, j)] * s[i] * s[j]);
    let inv = match scaled.clone().cholesky() {
        Some(c) => c.inverse(),
        None => {
            let svd = scaled.svd(true, true);
            let eps = 1e-12 * svd.singular_values.max();
            svd.pseudo_inverse(eps).unwrap_or_else(|_| DMatrix::from_element(n, n, f64::NAN))
        }
    };
    // A parameter the matrix holds no information on has no variance to give.
    let void: Vec<bool> = (0..n).map(|i| m[(i, i)].is_nan() || m[(i, i)] <= 0.0).collect();
    DMatrix::from_fn(n, n, |i, j| if void[i] || void[j] { f64::NAN } else { inv[(i, j)] * s[i] * s[j] })
}

/// The diagonal of [`spd_inverse`] where `which` asks (NaN elsewhere): from the
/// Cholesky factor L, (M⁻¹)_ii = ‖L⁻¹ e_i‖², one triangular solve per entry
/// asked for, in place of the whole inverse (the fit's step test needs the
/// coefficients' variances alone: 13 of 229 parameters by default).  A matrix
/// that is not positive definite takes the pseudo-inverse's diagonal, as
/// [`spd_inverse`] does.
pub fn spd_inverse_diagonal(m: &DMatrix<f64>, which: &[bool]) -> Vec<f64> {
    let n = m.nrows();
    if let Some(keep) = informed(m) {
        let sub = m.select_rows(&keep).select_columns(&keep);
        let d = spd_inverse_diagonal(&sub, &keep.iter().map(|&i| which[i]).collect::<Vec<_>>());
        let mut out = vec![f64::NAN; n];
        for (a, &i) in keep.iter().enumerate() {
            out[i] = d[a];
        }
        return out;
    }
    let s: Vec<f64> = (0..n).map(|i| 1.0 / m[(i, i)].abs().sqrt().max(1e-150)).collect();
    let scaled = DMatrix::from_fn(n, n, |i, j| m[(i, j)] * s[i] * s[j]);
    let Some(chol) = scaled.cholesky() else {
        let inv = spd_inverse(m);
        return (0..n).map(|i| if which[i] { inv[(i, i)] } else { f64::NAN }).collect();
    };
    let l = chol.l_dirty();
    let mut y = vec![0.0; n];
    (0..n)
        .map(|i| {
            if !which[i] || m[(i, i)].is_nan() || m[(i, i)] <= 0.0 {
                return f64::NAN;
            }
            // L y = e_i by forward substitution: y is zero above i.
            y[i] = 1.0 / l[(i, i)];
            for k in i + 1..n {
                let acc: f64 = (i..k).map(|j| l[(k, j)] * y[j]).sum();
                y[k] = -acc / l[(k, k)];
            }
            y[i..].iter().map(|v| v * v).sum::<f64>() * s[i] * s[i]
        })
        .collect()
}

/// The indices of the parameters `m` holds information on (a positive
/// diagonal), where some have none; `None` where all have.
fn informed(m: &DMatrix<f64>) -> Option<Vec<usize>> {
    let keep: Vec<usize> = (0..m.nrows()).filter(|&i| m[(i, i)] > 0.0).collect();
    (keep.len() < m.nrows()).then_some(keep)
}

/// Solve `a x = b` for a symmetric positive (semi-)definite `a`, scaled as
/// [`spd_inverse`] scales it: Cholesky, else the least-squares solution through
/// the SVD.  `None` when no finite solution comes out.
pub fn spd_solve(a: &DMatrix<f64>, b: &DVector<f64>) -> Option<DVector<f64>> {
    let n = a.nrows();
    let s: Vec<f64> = (0..n).map(|i| 1.0 / a[(i, i)].abs().sqrt().max(1e-150)).collect();
    let scaled = DMatrix::from_fn(n, n, |i, j| a[(i, j)] * s[i] * s[j]);
    let bs = DVector::from_fn(n, |i, _| b[i] * s[i]);
    let x = match scaled.clone().cholesky() {
        Some(ch) => ch.solve(&bs),
        None => scaled.svd(true, true).solve(&bs, 1e-12).ok()?,
    };
    let x = DVector::from_fn(n, |i, _| x[i] * s[i]);
    x.iter().all(|v| v.is_finite()).then_some(x)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A symmetric positive definite matrix of badly mixed scales, and one with a
    /// parameter the information misses.
    fn spd(n: usize) -> DMatrix<f64> {
        let a =
            DMatrix::from_fn(n + 3, n, |i, j| ((i * 7 + j * 13) % 11) as f64 - 5.0 + if i == j { 9.0 } else { 0.0 });
        let s = DMatrix::from_diagonal(&DVector::from_fn(n, |i, _| 10f64.powi(i as i32 % 5 - 2)));
        &s * a.transpose() * a * &s
    }

    #[test]
    fn the_weighted_transpose_product_is_the_normal_equations_right_hand_side() {
        // Two maneuvers sharing parameter 0, each with one of its own, and a
        // prior row on parameter 2.
        let block = |maneuver: usize, first_row: usize, own: usize| JacBlock {
            maneuver,
            first_row,
            cols: vec![0, own],
            j: DMatrix::from_fn(4, 2, |i, j| (i as f64 + 1.0) * if j == 0 { 0.5 } else { -1.5 } + maneuver as f64),
        };
        let jac =
            BlockJacobian { n_params: 3, blocks: vec![block(0, 0, 1), block(1, 4, 2)], priors: vec![(8, 2, 2.0)] };
        let w = DVector::from_fn(9, |i, _| 0.5 + 0.1 * i as f64);
        let v = DVector::from_fn(9, |i, _| (i as f64 * 0.7).sin());
        let (_, b) = jac.normal_equations(&w, &v);
        let g = jac.transpose_weighted(&w, &v);
        for k in 0..3 {
            assert!((g[k] - b[k]).abs() <= 1e-12 * b[k].abs().max(1.0), "{k}: {} vs {}", g[k], b[k]);
        }
    }

    #[test]
    fn the_inverse_diagonal_is_that_of_the_inverse() {
        let m = spd(12);
        let which: Vec<bool> = (0..12).map(|i| i % 3 != 1).collect();
        let inv = spd_inverse(&m);
        let d = spd_inverse_diagonal(&m, &which);
        for i in 0..12 {
            if which[i] {
                assert!((d[i] / inv[(i, i)] - 1.0).abs() < 1e-10, "{i}: {} vs {}", d[i], inv[(i, i)]);
            } else {
                assert!(d[i].is_nan());
            }
        }
        // Not positive definite (a parameter without information): the
        // pseudo-inverse's, NaN for the blind one.
        let mut blind = m.clone();
        blind.row_mut(4).fill(0.0);
        blind.column_mut(4).fill(0.0);
        let all = vec![true; 12];
        let (d, inv) = (spd_inverse_diagonal(&blind, &all), spd_inverse(&blind));
        assert!(d[4].is_nan());
        for i in (0..12).filter(|&i| i != 4) {
            assert!((d[i] / inv[(i, i)] - 1.0).abs() < 1e-10, "{i}");
        }
    }
}
