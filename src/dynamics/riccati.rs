//! The steady-state Kalman filter of a discrete linear system: the filter's
//! algebraic Riccati equation, solved by the structure-preserving doubling
//! algorithm, and its gain.
//!
//! For x(k+1) = Φ x(k) + w(k), z(k) = C x(k) + v(k), with cov w = Q and cov v =
//! R, the a-priori covariance of the steady-state filter solves
//!
//! ```text
//! P = Φ P Φᵀ − Φ P Cᵀ (C P Cᵀ + R)⁻¹ C P Φᵀ + Q,
//! ```
//!
//! and its gain (the correction x̂⁺ = x̂ + K (z − C x̂)) is K = P Cᵀ (C P Cᵀ + R)⁻¹.
//! The equation is the control Riccati equation of (Φᵀ, Cᵀ), solved by the
//! doubling iteration of Chu, Fan & Lin (*Linear Algebra Appl.* 396, 2005, "A
//! structure-preserving doubling algorithm for discrete-time algebraic Riccati
//! equations"): with A₀ = Φᵀ, G₀ = Cᵀ R⁻¹ C, H₀ = Q,
//!
//! ```text
//! W = I + G H,  A ← A W⁻¹ A,  G ← G + A W⁻¹ G Aᵀ,  H ← H + Aᵀ H W⁻¹ A,
//! ```
//!
//! H converges quadratically to P whenever (Φ, C) is detectable and (Φ, Q^½)
//! stabilisable; an unstable Φ (a hovering helicopter) is no obstacle, unlike
//! iterating the Riccati recursion, which converges only linearly.  Like the
//! stable invariant subspace of the Hamiltonian it needs no eigenvalue
//! reordering, which nalgebra does not offer.

use nalgebra::DMatrix;
use thiserror::Error;

/// Why a Riccati equation has no solution here.
#[derive(Debug, Error, PartialEq)]
#[non_exhaustive]
pub enum RiccatiError {
    #[error("the Riccati equation's matrices do not fit: {0}")]
    Shape(String),
    #[error("the measurement covariance is not positive definite")]
    Measurement,
    #[error("the doubling iteration met a singular I + G H")]
    Singular,
    #[error(
        "the doubling iteration did not converge in {0} steps (a mode the measurements cannot see is driven by the process noise, or unstable)"
    )]
    NotConverged(usize),
}

/// e^(A dt) by scaling and squaring of a 12th-order Taylor series.
pub fn expm(a: &DMatrix<f64>, dt: f64) -> DMatrix<f64> {
    let n = a.nrows();
    let m = a * dt;
    let norm = m.iter().map(|v| v.abs()).fold(0.0, f64::max) * n as f64;
    let squarings = if norm > 0.5 { (norm / 0.5).log2().ceil() as i32 } else { 0 };
    let m = m / 2f64.powi(squarings);
    let mut term = DMatrix::<f64>::identity(n, n);
    let mut sum = term.clone();
    for k in 1..=12 {
        term = &term * &m / k as f64;
        sum += &term;
    }
    for _ in 0..squarings {
        sum = &sum * &sum;
    }
    sum
}

/// The a-priori covariance P of the steady-state filter of (Φ, C, Q, R).
pub fn filter_riccati(
    phi: &DMatrix<f64>,
    c: &DMatrix<f64>,
    q: &DMatrix<f64>,
    r: &DMatrix<f64>,
) -> Result<DMatrix<f64>, RiccatiError> {
    let n = phi.nrows();
    if phi.ncols() != n || c.ncols() != n || q.shape() != (n, n) || r.shape() != (c.nrows(), c.nrows()) {
        return Err(RiccatiError::Shape(format!(
            "Φ {:?}, C {:?}, Q {:?}, R {:?}",
            phi.shape(),
            c.shape(),
            q.shape(),
            r.shape()
        )));
    }
    let r_inv = r.clone().cholesky().ok_or(RiccatiError::Measurement)?.inverse();
    let mut a = phi.transpose();
    let mut g = c.transpose() * r_inv * c;
    let mut h = q.clone();
    let eye = DMatrix::<f64>::identity(n, n);
    const MAX_STEPS: usize = 60;
    let mut best = (f64::INFINITY, h.clone());
    for _ in 0..MAX_STEPS {
        let w = &eye + &g * &h;
        let lu = w.lu();
        let (Some(wa), Some(wg)) = (lu.solve(&a), lu.solve(&g)) else {
            return Err(RiccatiError::Singular);
        };
        let a_next = &a * &wa;
        let g_next = &g + &a * &wg * a.transpose();
        let h_next = &h + a.transpose() * &h * &wa;
        let change = (&h_next - &h).norm();
        let size = h_next.norm();
        a = a_next;
        g = 0.5 * (&g_next + g_next.transpose());
        h = 0.5 * (&h_next + h_next.transpose());
        if !h.iter().all(|v| v.is_finite()) {
            break;
        }
        if size == 0.0 || change <= 1e-10 * size {
            return Ok(h);
        }
        // A mode of modulus one that the noise does not drive (so that A does
        // not vanish) lets rounding creep back in after convergence: keep the
        // iterate that changed least.
        if change < best.0 * size {
            best = (change / size, h.clone());
        }
    }
    if best.0 < 1e-8 {
        return Ok(best.1);
    }
    Err(RiccatiError::NotConverged(MAX_STEPS))
}

/// The steady-state gain K = P Cᵀ (C P Cᵀ + R)⁻¹.
pub fn kalman_gain(p: &DMatrix<f64>, c: &DMatrix<f64>, r: &DMatrix<f64>) -> Result<DMatrix<f64>, RiccatiError> {
    let s = c * p * c.transpose() + r;
    let chol = s.cholesky().ok_or(RiccatiError::Measurement)?;
    // K = P Cᵀ S⁻¹  ⇔  S Kᵀ = C P
    Ok(chol.solve(&(c * p)).transpose())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn m(rows: usize, cols: usize, v: &[f64]) -> DMatrix<f64> {
        DMatrix::from_row_slice(rows, cols, v)
    }

    #[test]
    fn a_scalar_equation_has_its_closed_form() {
        // P = φ²P − φ²P²c²/(c²P + r) + q: with s = c²P, the quadratic
        // c²P² + (r(1 − φ²) − q c²) P − q r = 0, P its positive root.
        for (phi, c, q, r) in [(0.9f64, 1.0f64, 0.5f64, 2.0f64), (1.3, 2.0, 0.1, 0.3), (1.0, 0.5, 1e-3, 1.0)] {
            let (qa, qb, qc) = (c * c, r * (1.0 - phi * phi) - q * c * c, -q * r);
            let want = (-qb + (qb * qb - 4.0 * qa * qc).sqrt()) / (2.0 * qa);
            let p = filter_riccati(&m(1, 1, &[phi]), &m(1, 1, &[c]), &m(1, 1, &[q]), &m(1, 1, &[r])).unwrap();
            assert!((p[(0, 0)] / want - 1.0).abs() < 1e-12, "{phi} {c} {q} {r}: {} vs {want}", p[(0, 0)]);
            let k = kalman_gain(&p, &m(1, 1, &[c]), &m(1, 1, &[r])).unwrap();
            assert!((k[(0, 0)] - want * c / (c * c * want + r)).abs() < 1e-12);
        }
    }

    #[test]
    fn an_unstable_system_matches_the_riccati_recursion_run_to_its_end() {
        // An unstable oscillator (a hover mode) seen in its first state only, with
        // process noise on the second: the independent answer is the
        // time-varying filter's covariance recursion, run to convergence.
        let phi = m(3, 3, &[1.02, 0.05, 0.0, -0.3, 0.99, 0.01, 0.0, 0.0, 0.8]);
        let c = m(2, 3, &[1.0, 0.0, 0.0, 0.0, 0.0, 1.0]);
        let q = DMatrix::from_diagonal(&nalgebra::DVector::from_vec(vec![0.0, 0.04, 0.01]));
        let r = DMatrix::from_diagonal(&nalgebra::DVector::from_vec(vec![0.01, 0.05]));
        let p = filter_riccati(&phi, &c, &q, &r).unwrap();
        let mut pk = DMatrix::<f64>::identity(3, 3);
        for _ in 0..20_000 {
            let s = &c * &pk * c.transpose() + &r;
            let k = &pk * c.transpose() * s.try_inverse().unwrap();
            let post = &pk - &k * &c * &pk;
            pk = &phi * post * phi.transpose() + &q;
        }
        assert!((&p - &pk).norm() < 1e-10 * pk.norm(), "{p} vs {pk}");
        // The equation holds, and the filter it gives is stable.
        let s = &c * &p * c.transpose() + &r;
        let resid = &phi * &p * phi.transpose()
            - &phi * &p * c.transpose() * s.clone().try_inverse().unwrap() * &c * &p * phi.transpose()
            + &q
            - &p;
        assert!(resid.norm() < 1e-12 * p.norm(), "{resid}");
        let k = kalman_gain(&p, &c, &r).unwrap();
        let closed = &phi * (DMatrix::<f64>::identity(3, 3) - &k * &c);
        let radius = closed.complex_eigenvalues().iter().map(|e| e.norm()).fold(0.0, f64::max);
        assert!(radius < 1.0, "{radius}");
    }

    #[test]
    fn the_exponential_is_exact_for_a_rotation_and_bad_input_is_refused() {
        let a = m(2, 2, &[0.0, -2.0, 2.0, 0.0]);
        let e = expm(&a, 0.7);
        let (c, s) = (1.4f64.cos(), 1.4f64.sin());
        assert!((&e - m(2, 2, &[c, -s, s, c])).norm() < 1e-13, "{e}");
        let one = m(1, 1, &[1.0]);
        assert_eq!(filter_riccati(&one, &one, &one, &m(1, 1, &[-1.0])).unwrap_err(), RiccatiError::Measurement);
        assert!(matches!(filter_riccati(&one, &m(1, 2, &[1.0, 0.0]), &one, &one), Err(RiccatiError::Shape(_))));
    }
}
