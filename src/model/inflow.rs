//! The implicit inflow of the main rotor: TM-73254 eqs. 1 and 10 solved together
//! (spec §2).
//!
//! ```text
//! T = R1·[A + λ/2],   A = θ0·(1/3 + μ²/2) + R2·μ·p_C          (1)
//! λ = −R7·w_C − R8·K_G·T / sqrt(μ² + λ²)                       (10)
//! ```
//!
//! The root of g(λ) = λ + R7·w_C + R8·K_G·T(λ)/sqrt(μ² + λ²) is found by a
//! safeguarded Newton iteration from a hint (the previous root, so that the root
//! stays continuous in time), falling back to a bracket search around the hint and
//! bisection-guarded Newton.  Plain fixed-point iteration of (10) diverges near
//! hover (its derivative is about −40 there); this never iterates (10) directly.
//!
//! The result does not depend on the hint except in the vortex-ring and windmill
//! states, where momentum theory has several roots and the one nearest the hint is
//! kept.

use thiserror::Error;

/// Squared floor added under the square root of (10) so that g stays finite at
/// μ = λ = 0 (only reached with zero collective in exact hover).  Its effect on
/// any root is below 1e-12.
const S_FLOOR_SQ: f64 = 1e-16;
/// Newton stops when its step is below this; with quadratic convergence the
/// returned iterate is then exact to about 1e-17.
const STEP_TOL: f64 = 1e-9;
/// Largest Newton step before a bracket is looked for.
const MAX_STEP: f64 = 0.05;
const MAX_NEWTON: usize = 40;
/// A bracket this narrow is a root.
const BRACKET_TOL: f64 = 1e-15;
const MAX_BRACKETED: usize = 200;

#[derive(Debug, Clone, Copy, Error, PartialEq)]
#[non_exhaustive]
pub enum InflowError {
    #[error(
        "main-rotor inflow (eq. 10) has no root near lambda = {hint} (mu {mu}, w_C {w_c_ft_s} ft/s, theta0 {theta0_rad} rad)"
    )]
    NoRoot { hint: f64, mu: f64, w_c_ft_s: f64, theta0_rad: f64 },
    #[error("main-rotor inflow (eq. 10) got non-finite inputs (mu {mu}, w_C {w_c_ft_s} ft/s, A {a})")]
    NonFinite { mu: f64, w_c_ft_s: f64, a: f64 },
}

/// One instance of eqs. 1 + 10.
#[derive(Debug, Clone, Copy)]
pub struct InflowProblem {
    /// R1, lb.
    pub r1_lb: f64,
    /// R7 = 1/(ΩR), s/ft.
    pub r7_s_ft: f64,
    /// R8, 1/lb.
    pub r8_per_lb: f64,
    /// Ground-effect factor K_G (eq. 10a), 1 out of ground effect.
    pub k_g: f64,
    /// Advance ratio μ.
    pub mu: f64,
    /// Hub wind normal to the control plane, + down through the disc, ft/s.
    pub w_c_ft_s: f64,
    /// A = θ0·(1/3 + μ²/2) + R2·μ·p_C, the λ-free part of T/R1.
    pub a: f64,
    /// θ0, rad (only for messages).
    pub theta0_rad: f64,
}

impl InflowProblem {
    /// g(λ) and dg/dλ.
    #[inline]
    fn residual(&self, lambda: f64) -> (f64, f64) {
        let c = self.r8_per_lb * self.k_g * self.r1_lb;
        let inv_s = 1.0 / (self.mu * self.mu + lambda * lambda + S_FLOOR_SQ).sqrt();
        let t = self.a + 0.5 * lambda; // T / R1
        let g = lambda + self.r7_s_ft * self.w_c_ft_s + c * t * inv_s;
        let dg = 1.0 + c * inv_s * (0.5 - t * lambda * inv_s * inv_s);
        (g, dg)
    }

    /// A starting value when there is no previous root: the exact hover root (spec
    /// §2, μ = 0), which is also a fair guess in forward flight.
    pub fn initial_guess(&self) -> f64 {
        let c = self.r8_per_lb * self.k_g * self.r1_lb;
        let b = self.r7_s_ft * self.w_c_ft_s - 0.5 * c;
        let disc = b * b + 4.0 * c * self.a;
        if disc >= 0.0 { 0.5 * (-b - disc.sqrt()) } else { -0.5 * b }
    }

    /// Inflow ratio λ (Gessow convention, negative for flow down through the disc).
    #[inline]
    pub fn solve(&self, hint: f64) -> Result<f64, InflowError> {
        if !(self.mu.is_finite() && self.w_c_ft_s.is_finite() && self.a.is_finite() && self.k_g.is_finite()) {
            return Err(InflowError::NonFinite { mu: self.mu, w_c_ft_s: self.w_c_ft_s, a: self.a });
        }
        let start = if hint.is_finite() { hint } else { self.initial_guess() };
        // Newton from the hint, keeping a bracket [lo, hi] (g(lo) < 0 < g(hi)) once
        // the iterates have been on both sides of the root; a Newton step that would
        // leave a known bracket, or a non-positive slope, falls back to bisection.
        let mut x = start;
        let mut lo = f64::NEG_INFINITY;
        let mut hi = f64::INFINITY;
        for _ in 0..MAX_NEWTON {
            let (g, dg) = self.residual(x);
            if g == 0.0 {
                return Ok(x);
            }
            if g < 0.0 {
                lo = lo.max(x);
            } else {
                hi = hi.min(x);
            }
            let newton = x - (g / dg).clamp(-MAX_STEP, MAX_STEP);
            let bracketed = lo.is_finite() && hi.is_finite();
            let is_newton = dg > 0.0 && (!bracketed || (newton > lo && newton < hi));
            let xn = if is_newton {
                newton
            } else if bracketed {
                0.5 * (lo + hi)
            } else {
                break;
            };
            if (is_newton && (xn - x).abs() < STEP_TOL) || hi - lo < BRACKET_TOL {
                return Ok(xn);
            }
            x = xn;
        }
        if lo.is_finite() && hi.is_finite() {
            let (glo, _) = self.residual(lo);
            let (ghi, _) = self.residual(hi);
            return self.bracketed(lo, glo, hi, ghi);
        }
        // Bracket search outward from the hint, nearest sign change first.
        let (g0, _) = self.residual(start);
        let mut d = 1e-3;
        while d < 4.0 {
            for xn in [start - d, start + d] {
                let (gn, _) = self.residual(xn);
                if gn.signum() != g0.signum() {
                    return self.bracketed(start, g0, xn, gn);
                }
            }
            d *= 2.0;
        }
        Err(InflowError::NoRoot { hint, mu: self.mu, w_c_ft_s: self.w_c_ft_s, theta0_rad: self.theta0_rad })
    }

    /// Newton guarded by bisection inside the bracket {a, b} (g(a), g(b) of opposite
    /// sign), starting from `b` (the latest iterate when coming from the Newton phase).
    fn bracketed(&self, a: f64, ga: f64, b: f64, gb: f64) -> Result<f64, InflowError> {
        let (mut lo, mut hi) = if ga < 0.0 { (a, b) } else { (b, a) }; // g(lo) < 0 < g(hi)
        let mut x = b;
        let (mut g, mut dg) = (gb, self.residual(b).1);
        for _ in 0..MAX_BRACKETED {
            let newton = x - g / dg;
            let inside = dg.is_finite() && dg != 0.0 && (newton - lo) * (newton - hi) < 0.0;
            let xn = if inside { newton } else { 0.5 * (lo + hi) };
            if (inside && (xn - x).abs() < STEP_TOL) || (hi - lo).abs() < BRACKET_TOL {
                return Ok(xn);
            }
            x = xn;
            (g, dg) = self.residual(x);
            if g == 0.0 {
                return Ok(x);
            }
            if g < 0.0 {
                lo = x;
            } else {
                hi = x;
            }
        }
        Ok(x)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn hover(theta0: f64, w_c: f64) -> InflowProblem {
        InflowProblem {
            r1_lb: 384423.0,
            r7_s_ft: 1.2192e-3,
            r8_per_lb: 1.6903e-7,
            k_g: 1.0,
            mu: 0.0,
            w_c_ft_s: w_c,
            a: theta0 / 3.0,
            theta0_rad: theta0,
        }
    }

    #[test]
    fn hover_root_is_the_closed_form_quadratic() {
        // Spec §2: c = 0.0650, theta0 = 0.0963 -> lambda = -0.0322.
        let p = hover(0.0963, 0.0);
        let c = p.r8_per_lb * p.r1_lb;
        let exact = 0.5 * (0.5 * c - ((0.5 * c).powi(2) + 4.0 * c * 0.0963 / 3.0).sqrt());
        for hint in [f64::NAN, 0.0, -0.5, 0.3, -0.0322] {
            let l = p.solve(hint).unwrap();
            assert!((l - exact).abs() < 1e-12, "hint {hint}: {l} vs {exact}");
        }
        assert!((exact + 0.0322).abs() < 5e-5);
    }

    #[test]
    fn forward_flight_root_satisfies_eq_10() {
        for &mu in &[0.01, 0.05, 0.124, 0.3] {
            for &w_c in &[-20.0, 0.0, 15.0] {
                let p = InflowProblem { mu, w_c_ft_s: w_c, a: 0.07 * (1.0 / 3.0 + mu * mu / 2.0), ..hover(0.07, 0.0) };
                let l = p.solve(f64::NAN).unwrap();
                let t = p.r1_lb * (p.a + l / 2.0);
                let rhs = -p.r7_s_ft * w_c - p.r8_per_lb * t / (mu * mu + l * l).sqrt();
                assert!((l - rhs).abs() < 1e-12, "mu {mu} w_c {w_c}: {l} vs {rhs}");
            }
        }
    }

    #[test]
    fn zero_collective_hover_is_finite() {
        let l = hover(0.0, 0.0).solve(f64::NAN).unwrap();
        assert!(l.is_finite() && l.abs() < 1e-6);
    }

    #[test]
    fn non_finite_input_is_an_error() {
        let p = InflowProblem { mu: f64::NAN, ..hover(0.1, 0.0) };
        assert!(p.solve(0.0).is_err());
    }
}
