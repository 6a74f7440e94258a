//! Fixed-step explicit integration.  The classic fourth-order Runge-Kutta method
//! is the default; forward Euler exists for convergence checks.
//!
//! The integrator knows nothing about helicopters: it advances any [`Integrable`]
//! state (the full [`State`], or the lag states alone) with a derivative function
//! `f(t, x) -> ẋ`.  [`Method::advance`] takes the first stage
//! from the caller, who evaluates the full model there anyway for the outputs.

use crate::state::Integrable;
/// The scratch of a step on slices: the intermediate state and the stages.
#[derive(Debug, Clone)]
pub struct Stages {
    xs: Vec<f64>,
    k2: Vec<f64>,
    k3: Vec<f64>,
    k4: Vec<f64>,
}

impl Stages {
    /// Scratch for states of `n` values.
    pub fn new(n: usize) -> Self {
        Self { xs: vec![0.0; n], k2: vec![0.0; n], k3: vec![0.0; n], k4: vec![0.0; n] }
    }
}

/// `out = x + k d`, value by value.
#[inline]
fn add_scaled(out: &mut [f64], x: &[f64], d: &[f64], k: f64) {
    for ((o, &a), &b) in out.iter_mut().zip(x).zip(d) {
        *o = a + k * b;
    }
}

impl Method {
    /// [`Method::advance`] on a state held as a slice, in place: `k1 = f(t_s,
    /// x)` given, `f(t, x, out)` writing the derivative into `out`.
    #[inline]
    pub fn advance_slices<E, F>(
        &self,
        k1: &[f64],
        f: &mut F,
        t_s: f64,
        x: &mut [f64],
        dt_s: f64,
        s: &mut Stages,
    ) -> Result<(), E>
    where
        F: FnMut(f64, &[f64], &mut [f64]) -> Result<(), E>,
    {
        match self {
            Method::Euler => {
                for (v, &d) in x.iter_mut().zip(k1) {
                    *v += dt_s * d;
                }
            }
            Method::Rk4 => {
                let half = 0.5 * dt_s;
                add_scaled(&mut s.xs, x, k1, half);
                f(t_s + half, &s.xs, &mut s.k2)?;
                add_scaled(&mut s.xs, x, &s.k2, half);
                f(t_s + half, &s.xs, &mut s.k3)?;
                add_scaled(&mut s.xs, x, &s.k3, dt_s);
                f(t_s + dt_s, &s.xs, &mut s.k4)?;
                let k = dt_s / 6.0;
                for i in 0..x.len() {
                    let sum = k1[i] + (s.k2[i] + s.k3[i]) * 2.0 + s.k4[i];
                    x[i] += k * sum;
                }
            }
        }
        Ok(())
    }
}

#[cfg(test)]
use crate::state::{State, StateDot};

/// The integration method.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize, clap::ValueEnum)]
#[serde(rename_all = "lowercase")]
pub enum Method {
    /// Classic 4th-order Runge-Kutta.
    #[default]
    Rk4,
    /// Forward Euler (first order; for checks only).
    Euler,
}

impl Method {
    /// One step from `(t_s, x)` of size `dt_s`, given the derivative there,
    /// `k1 = f(t_s, x)`, which the caller has already evaluated (the simulation
    /// takes its outputs from that evaluation).
    #[inline]
    pub fn advance<X, E, F>(&self, k1: &X::Dot, f: &mut F, t_s: f64, x: &X, dt_s: f64) -> Result<X, E>
    where
        X: Integrable,
        F: FnMut(f64, &X) -> Result<X::Dot, E>,
    {
        match self {
            Method::Euler => Ok(x.add_scaled(k1, dt_s)),
            Method::Rk4 => {
                let half = 0.5 * dt_s;
                let k2 = f(t_s + half, &x.add_scaled(k1, half))?;
                let k3 = f(t_s + half, &x.add_scaled(&k2, half))?;
                let k4 = f(t_s + dt_s, &x.add_scaled(&k3, dt_s))?;
                let sum = *k1 + (k2 + k3) * 2.0 + k4;
                Ok(x.add_scaled(&sum, dt_s / 6.0))
            }
        }
    }

    /// One step from `(t_s, x)` of size `dt_s`.
    #[inline]
    pub fn step<X, E, F>(&self, f: &mut F, t_s: f64, x: &X, dt_s: f64) -> Result<X, E>
    where
        X: Integrable,
        F: FnMut(f64, &X) -> Result<X::Dot, E>,
    {
        let k1 = f(t_s, x)?;
        self.advance(&k1, f, t_s, x, dt_s)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// dx/dt = -x on every state: exact solution x0 * exp(-t).
    fn decay(_t: f64, x: &State) -> Result<StateDot, ()> {
        Ok(StateDot::from_array(&x.to_array().map(|v| -v)))
    }

    fn error_after_one_second(method: Method, dt: f64) -> f64 {
        let mut x = State { u_ft_s: 1.0, ..State::default() };
        let n = (1.0 / dt).round() as usize;
        let mut f = decay;
        for i in 0..n {
            x = method.step(&mut f, i as f64 * dt, &x, dt).unwrap();
        }
        (x.u_ft_s - (-1.0f64).exp()).abs()
    }

    #[test]
    fn rk4_is_fourth_order_and_euler_first() {
        let r = error_after_one_second(Method::Rk4, 0.02) / error_after_one_second(Method::Rk4, 0.01);
        assert!((r - 16.0).abs() < 0.5, "RK4 ratio {r}");
        let e = error_after_one_second(Method::Euler, 0.02) / error_after_one_second(Method::Euler, 0.01);
        assert!((e - 2.0).abs() < 0.1, "Euler ratio {e}");
    }
}
