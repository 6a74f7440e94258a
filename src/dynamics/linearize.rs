//! Linearisation about a trim: the state and control Jacobians by central
//! differences, quasi-static stability derivatives and the eigenvalues of the
//! 14-state system (heading and position removed), as in spec §14.

use nalgebra::{Complex, DMatrix};
use serde::Serialize;

use crate::dynamics::sim::outputs;
use crate::model::{Environment, ModelError, RigidBody, Uh1h};
use crate::record::channels::N_OUTPUTS;
use crate::state::{Controls, N_STATES, State, StateId};

/// Whether a state is kept in the reduced system: heading and position do not
/// feed back into the forces (out of ground effect), so ψ, x_N, y_E and h go.
pub const fn in_reduced(s: StateId) -> bool {
    match s {
        StateId::U | StateId::V | StateId::W | StateId::P | StateId::Q | StateId::R => true,
        StateId::Phi | StateId::Theta => true,
        StateId::Psi | StateId::XNorth | StateId::YEast | StateId::H => false,
        StateId::A1s | StateId::B1s | StateId::A1cb | StateId::B1cb | StateId::Theta0 | StateId::ThetaTr => true,
        // (the structure extensions' rotor states; without them their rows and
        // columns of A are zero, and [`reduced_eigenvalues`] leaves them out)
        StateId::A1f | StateId::B1f | StateId::LambdaI => true,
    }
}

/// The states of the reduced system (ψ, x_N, y_E, h removed), in vector order.
pub fn reduced() -> Vec<StateId> {
    StateId::ALL.into_iter().filter(|s| in_reduced(*s)).collect()
}

/// Perturbation of each state for the central differences (ft/s, rad/s, rad, ft).
///
/// At exact hover the hub wind is zero and the model's hover guard (ambiguity
/// A14, `inflow.hover_speed_guard` = 1e-3 ft/s) fixes the wind direction inside
/// that radius, which is exact at V_C = 0 but not differentiable there.  The
/// velocity and rate perturbations are therefore chosen to move the hub wind well
/// outside the guard (0.01 ft/s, and 1e-3 rad/s × ℓ_H ≈ 0.007 ft/s); the loads are
/// smooth on that scale, so central differences stay second-order accurate.
pub(crate) fn state_step(s: StateId) -> f64 {
    match s {
        StateId::U | StateId::V | StateId::W => 1e-2,
        StateId::P | StateId::Q | StateId::R => 1e-3,
        StateId::Phi | StateId::Theta | StateId::Psi => 1e-4,
        StateId::XNorth | StateId::YEast | StateId::H => 1e-2,
        StateId::A1s | StateId::B1s | StateId::A1cb | StateId::B1cb | StateId::Theta0 | StateId::ThetaTr => 1e-5,
        StateId::A1f | StateId::B1f | StateId::LambdaI => 1e-5,
    }
}

/// The linear system about (x, u): ẋ = A x + B u, y = C x + D u, with y the
/// record's output channels ([`crate::record::channels::Channel::OUTPUTS`],
/// model units) and u the controls (collective, longitudinal, lateral, pedal;
/// per inch).
#[derive(Debug, Clone, PartialEq)]
pub struct LinearSystem {
    /// 18 × 18.
    pub a: DMatrix<f64>,
    /// 18 × 4.
    pub b: DMatrix<f64>,
    /// N_OUTPUTS × 18.
    pub c: DMatrix<f64>,
    /// N_OUTPUTS × 4.
    pub d: DMatrix<f64>,
    /// The `delay` structure extension's delay of each control, s: the
    /// responses carry e^(−jωτ).
    pub input_delay_s: [f64; 4],
}

/// Central differences of ẋ and of the outputs: `n` perturbations, the `j`-th
/// of size `h(j)` applied by `at(j, ±h)` to give the perturbed (x, u, env).
fn differences(
    model: &Uh1h,
    lambda: f64,
    n: usize,
    h: impl Fn(usize) -> f64,
    at: impl Fn(usize, f64) -> (State, Controls, Environment),
) -> Result<(DMatrix<f64>, DMatrix<f64>), ModelError> {
    let mut dx = DMatrix::zeros(N_STATES, n);
    let mut dy = DMatrix::zeros(N_OUTPUTS, n);
    for j in 0..n {
        let hj = h(j);
        let (xp, up, envp) = at(j, hj);
        let (xm, um, envm) = at(j, -hj);
        let ep = model.evaluate(&xp, &up, &envp, lambda)?;
        let em = model.evaluate(&xm, &um, &envm, lambda)?;
        let (fp, fm) = (ep.xdot.to_array(), em.xdot.to_array());
        let (yp, ym) = (outputs(&xp, &ep), outputs(&xm, &em));
        for i in 0..N_STATES {
            dx[(i, j)] = (fp[i] - fm[i]) / (2.0 * hj);
        }
        for i in 0..N_OUTPUTS {
            dy[(i, j)] = (yp[i] - ym[i]) / (2.0 * hj);
        }
    }
    Ok((dx, dy))
}

/// ∂ẋ/∂x and ∂y/∂x at (x, u).
fn state_differences(
    model: &Uh1h,
    x: &State,
    u: &Controls,
    env: &Environment,
    lambda: f64,
) -> Result<(DMatrix<f64>, DMatrix<f64>), ModelError> {
    let base = x.to_array();
    differences(
        model,
        lambda,
        N_STATES,
        // (StateId::ALL is in vector order: column j is state j)
        |j| state_step(StateId::ALL[j]),
        |j, h| {
            let mut v = base;
            v[StateId::ALL[j].index()] += h;
            (State::from_array(&v), *u, *env)
        },
    )
}

/// ∂ẋ/∂u and ∂y/∂u at (x, u), per inch.
fn control_differences(
    model: &Uh1h,
    x: &State,
    u: &Controls,
    env: &Environment,
    lambda: f64,
) -> Result<(DMatrix<f64>, DMatrix<f64>), ModelError> {
    let base = u.to_array();
    differences(
        model,
        lambda,
        4,
        |_| 1e-4,
        |j, h| {
            let mut v = base;
            v[j] += h;
            (*x, Controls::from_array(v), *env)
        },
    )
}

/// ∂ẋ/∂g and ∂y/∂g at (x, u) of the body-axis gust g (u_g, v_g, w_g; per ft/s):
/// 18 × 3 and N_OUTPUTS × 3.
pub fn gust_jacobians(
    model: &Uh1h,
    x: &State,
    u: &Controls,
    env: &Environment,
    lambda: f64,
) -> Result<(DMatrix<f64>, DMatrix<f64>), ModelError> {
    differences(
        model,
        lambda,
        3,
        |_| state_step(StateId::U),
        |j, h| {
            let mut e = *env;
            e.gust_body_ft_s[j] += h;
            (*x, *u, e)
        },
    )
}

/// ∂ẋ/∂x at (x, u), 18 × 18.
pub fn state_jacobian(
    model: &Uh1h,
    x: &State,
    u: &Controls,
    env: &Environment,
    lambda: f64,
) -> Result<DMatrix<f64>, ModelError> {
    Ok(state_differences(model, x, u, env, lambda)?.0)
}

/// ∂ẋ/∂u at (x, u), 18 × 4 (collective, longitudinal, lateral, pedal; per inch).
pub fn control_jacobian(
    model: &Uh1h,
    x: &State,
    u: &Controls,
    env: &Environment,
    lambda: f64,
) -> Result<DMatrix<f64>, ModelError> {
    Ok(control_differences(model, x, u, env, lambda)?.0)
}

/// The linear system about (x, u) (see [`LinearSystem`]).
pub fn linear_system(
    model: &Uh1h,
    x: &State,
    u: &Controls,
    env: &Environment,
    lambda: f64,
) -> Result<LinearSystem, ModelError> {
    let (a, c) = state_differences(model, x, u, env, lambda)?;
    let (b, d) = control_differences(model, x, u, env, lambda)?;
    Ok(LinearSystem { a, b, c, d, input_delay_s: model.input_delay_s })
}

impl LinearSystem {
    /// The frequency response of output `out` (index into the outputs) to
    /// control `input` (0 collective … 3 pedal) at each of `f_hz`:
    /// C (jωI − A)⁻¹ B + D.  NaN where jωI − A is singular.
    pub fn response(&self, out: usize, input: usize, f_hz: &[f64]) -> Vec<Complex<f64>> {
        let n = self.a.nrows();
        let a = self.a.map(|v| Complex::new(-v, 0.0));
        let b = DMatrix::from_fn(n, 1, |i, _| Complex::new(self.b[(i, input)], 0.0));
        f_hz.iter()
            .map(|&f| {
                let w = 2.0 * std::f64::consts::PI * f;
                let mut m = a.clone();
                for i in 0..n {
                    m[(i, i)] += Complex::new(0.0, w);
                }
                match m.lu().solve(&b) {
                    Some(x) => {
                        let cx: Complex<f64> = (0..n).map(|i| x[(i, 0)] * self.c[(out, i)]).sum::<Complex<f64>>();
                        let delay = Complex::from_polar(1.0, -w * self.input_delay_s[input]);
                        (cx + self.d[(out, input)]) * delay
                    }
                    None => Complex::new(f64::NAN, f64::NAN),
                }
            })
            .collect()
    }
}

/// Eigenvalues of the 14-state system matrix, sorted by real part (largest first).
pub fn reduced_eigenvalues(a: &DMatrix<f64>) -> Vec<Complex<f64>> {
    // (a state whose row and column are both zero is not in the model: an
    // extension's, switched off)
    let absent = |i: usize| a.row(i).iter().all(|v| *v == 0.0) && a.column(i).iter().all(|v| *v == 0.0);
    let keep: Vec<StateId> = reduced().into_iter().filter(|s| !absent(s.index())).collect();
    let reduced = DMatrix::from_fn(keep.len(), keep.len(), |i, j| a[(keep[i].index(), keep[j].index())]);
    let mut ev: Vec<Complex<f64>> = reduced.complex_eigenvalues().iter().copied().collect();
    ev.sort_by(|x, y| y.re.total_cmp(&x.re).then(y.im.total_cmp(&x.im)));
    ev
}

/// Quasi-static derivatives of spec §14 (bar and control-axis states frozen, per
/// unit mass or inertia, English units, rad): force derivatives over m, moment
/// derivatives over the axis' own inertia (L_p = (∂L/∂p)/I_xx, N_v = (∂N/∂v)/I_zz),
/// the moments recovered from ∂ṗ, ∂ṙ through the I_xz coupling.
#[derive(Debug, Clone, Copy, Serialize)]
pub struct QuasiStatic {
    pub z_w_per_s: f64,
    pub m_q_per_s: f64,
    pub l_p_per_s: f64,
    pub n_r_per_s: f64,
    pub m_u_rad_per_ft_s: f64,
    pub l_v_rad_per_ft_s: f64,
    pub n_v_rad_per_ft_s: f64,
}

impl QuasiStatic {
    pub fn from_jacobian(a: &DMatrix<f64>, body: &RigidBody) -> Self {
        let (ixx, izz, ixz) = (body.i_xx_slug_ft2, body.i_zz_slug_ft2, body.i_xz_slug_ft2);
        // L = Ixx p' - Ixz r', N = Izz r' - Ixz p' (rates zero at trim).
        let at = |i: StateId, j: StateId| a[(i.index(), j.index())];
        let l_over_ixx = |j: StateId| (ixx * at(StateId::P, j) - ixz * at(StateId::R, j)) / ixx;
        let n_over_izz = |j: StateId| (izz * at(StateId::R, j) - ixz * at(StateId::P, j)) / izz;
        Self {
            z_w_per_s: at(StateId::W, StateId::W),
            m_q_per_s: at(StateId::Q, StateId::Q),
            l_p_per_s: l_over_ixx(StateId::P),
            n_r_per_s: n_over_izz(StateId::R),
            m_u_rad_per_ft_s: at(StateId::Q, StateId::U),
            l_v_rad_per_ft_s: l_over_ixx(StateId::V),
            n_v_rad_per_ft_s: n_over_izz(StateId::V),
        }
    }
}

/// Names of the rows/columns of the 14-state system.
pub fn reduced_names() -> Vec<&'static str> {
    reduced().into_iter().map(StateId::name).collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::coeffs::{Coefficients, Structure};
    use crate::dynamics::trim::{TrimRequest, trim};

    /// The `delay` extension multiplies a control's responses by e^(−jωτ) and
    /// leaves the others; the rotor extensions switched off leave the
    /// eigenvalues the report's, switched on add their modes.
    #[test]
    fn the_extensions_reach_the_linear_system() {
        let base = Coefficients::baseline().unwrap();
        let at = |c: &Coefficients| {
            let m = Uh1h::from_coeffs(c).unwrap();
            let t = trim(&m, &TrimRequest::level(101.0)).unwrap();
            linear_system(&m, &t.state, &t.controls, &t.environment, t.evaluation.main_rotor.lambda).unwrap()
        };
        let plain = at(&base);
        let delays = [0.0, 0.0, 0.1, 0.0];
        let delayed =
            at(&base.clone().with_structure(Structure { delay_s: Some(delays), ..Structure::default() }).unwrap());
        let f = [0.3, 1.0, 2.5];
        let p = N_OUTPUTS.min(3);
        for (input, delay) in delays.iter().enumerate() {
            let (a, b) = (plain.response(p, input, &f), delayed.response(p, input, &f));
            for (k, &fk) in f.iter().enumerate() {
                let want = a[k] * Complex::from_polar(1.0, -2.0 * std::f64::consts::PI * fk * delay);
                assert!((b[k] - want).norm() < 1e-9 * a[k].norm().max(1e-12), "input {input} at {fk} Hz");
            }
        }
        let n_plain = reduced_eigenvalues(&plain.a).len();
        let rotor = Structure { tau_flap_s: Some(0.1), tau_inflow_s: Some(0.1), ..Structure::default() };
        let extended = at(&base.clone().with_structure(rotor).unwrap());
        assert_eq!(reduced_eigenvalues(&extended.a).len(), n_plain + 3, "the rotor states add three modes");
        assert_eq!(n_plain, 14, "the report's reduced system");
    }
}
