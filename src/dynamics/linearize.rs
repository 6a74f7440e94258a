//! Linearisation about a trim: a model's state, input and disturbance
//! Jacobians by central differences, and for the UH-1H its quasi-static
//! stability derivatives and the eigenvalues of the 14-state system (heading
//! and position removed), as in spec §14.

use nalgebra::{Complex, DMatrix};
use serde::Serialize;

use crate::model::RigidBody;
use crate::state::StateId;
use crate::system::{Dynamics, Fault};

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
pub fn state_step(s: StateId) -> f64 {
    match s {
        StateId::U | StateId::V | StateId::W => 1e-2,
        StateId::P | StateId::Q | StateId::R => 1e-3,
        StateId::Phi | StateId::Theta | StateId::Psi => 1e-4,
        StateId::XNorth | StateId::YEast | StateId::H => 1e-2,
        StateId::A1s | StateId::B1s | StateId::A1cb | StateId::B1cb | StateId::Theta0 | StateId::ThetaTr => 1e-5,
        StateId::A1f | StateId::B1f | StateId::LambdaI => 1e-5,
    }
}

/// The linear system of a model about (x, u): ẋ = A x + B u, y = C x + D u,
/// in the model's units and signal order ([`Dynamics::signals`]).
#[derive(Debug, Clone, PartialEq)]
pub struct LinearSystem {
    /// states × states.
    pub a: DMatrix<f64>,
    /// states × inputs.
    pub b: DMatrix<f64>,
    /// outputs × states.
    pub c: DMatrix<f64>,
    /// outputs × inputs.
    pub d: DMatrix<f64>,
    /// Each input's time delay, s (the model's own): the responses carry
    /// e^(−jωτ).
    pub input_delay_s: Vec<f64>,
}

/// Central differences of ẋ and of the outputs: `n` perturbations, the `j`-th
/// of size `h(j)` applied by `at(j, ±h, x, u, w)` to copies of the point.
fn differences<D: Dynamics + ?Sized>(
    model: &D,
    point: (&[f64], &[f64], &[f64]),
    hint: f64,
    n: usize,
    h: impl Fn(usize) -> f64,
    at: impl Fn(usize, f64, &mut [f64], &mut [f64], &mut [f64]),
) -> Result<(DMatrix<f64>, DMatrix<f64>), Fault> {
    let sig = model.signals();
    let (ns, ny) = (sig.states.len(), sig.outputs.len());
    let mut dx = DMatrix::zeros(ns, n);
    let mut dy = DMatrix::zeros(ny, n);
    let (mut fp, mut fm, mut yp, mut ym) = (vec![0.0; ns], vec![0.0; ns], vec![0.0; ny], vec![0.0; ny]);
    for j in 0..n {
        let hj = h(j);
        let (mut xp, mut up, mut wp) = (point.0.to_vec(), point.1.to_vec(), point.2.to_vec());
        let (mut xm, mut um, mut wm) = (xp.clone(), up.clone(), wp.clone());
        at(j, hj, &mut xp, &mut up, &mut wp);
        at(j, -hj, &mut xm, &mut um, &mut wm);
        model.evaluate(&xp, &up, &wp, hint, &mut fp, &mut yp)?;
        model.evaluate(&xm, &um, &wm, hint, &mut fm, &mut ym)?;
        for i in 0..ns {
            dx[(i, j)] = (fp[i] - fm[i]) / (2.0 * hj);
        }
        for i in 0..ny {
            dy[(i, j)] = (yp[i] - ym[i]) / (2.0 * hj);
        }
    }
    Ok((dx, dy))
}

/// The still air of a model: a zero for each of its disturbances.
fn still<D: Dynamics + ?Sized>(model: &D) -> Vec<f64> {
    vec![0.0; model.signals().disturbances.len()]
}

/// ∂ẋ/∂x and ∂y/∂x at (x, u).
fn state_differences<D: Dynamics + ?Sized>(
    model: &D,
    x: &[f64],
    u: &[f64],
    hint: f64,
) -> Result<(DMatrix<f64>, DMatrix<f64>), Fault> {
    let w = still(model);
    differences(model, (x, u, &w), hint, x.len(), |j| model.state_step(j), |j, h, x, _, _| x[j] += h)
}

/// ∂ẋ/∂u and ∂y/∂u at (x, u), per unit of each input.
fn input_differences<D: Dynamics + ?Sized>(
    model: &D,
    x: &[f64],
    u: &[f64],
    hint: f64,
) -> Result<(DMatrix<f64>, DMatrix<f64>), Fault> {
    let w = still(model);
    differences(model, (x, u, &w), hint, u.len(), |k| model.input_step(k), |k, h, _, u, _| u[k] += h)
}

/// ∂ẋ/∂w and ∂y/∂w at (x, u) in still air, per unit of each disturbance:
/// states × disturbances and outputs × disturbances.
pub fn disturbance_jacobians<D: Dynamics + ?Sized>(
    model: &D,
    x: &[f64],
    u: &[f64],
    hint: f64,
) -> Result<(DMatrix<f64>, DMatrix<f64>), Fault> {
    let w = still(model);
    differences(model, (x, u, &w), hint, w.len(), |k| model.disturbance_step(k), |k, h, _, _, w| w[k] += h)
}

/// ∂ẋ/∂x at (x, u), states × states.
pub fn state_jacobian<D: Dynamics + ?Sized>(model: &D, x: &[f64], u: &[f64], hint: f64) -> Result<DMatrix<f64>, Fault> {
    Ok(state_differences(model, x, u, hint)?.0)
}

/// ∂ẋ/∂u at (x, u), states × inputs.
pub fn input_jacobian<D: Dynamics + ?Sized>(model: &D, x: &[f64], u: &[f64], hint: f64) -> Result<DMatrix<f64>, Fault> {
    Ok(input_differences(model, x, u, hint)?.0)
}

/// The linear system about (x, u) (see [`LinearSystem`]).
pub fn linear_system<D: Dynamics + ?Sized>(model: &D, x: &[f64], u: &[f64], hint: f64) -> Result<LinearSystem, Fault> {
    let (a, c) = state_differences(model, x, u, hint)?;
    let (b, d) = input_differences(model, x, u, hint)?;
    let input_delay_s = model.input_delay_s().map(<[f64]>::to_vec).unwrap_or_else(|| vec![0.0; u.len()]);
    Ok(LinearSystem { a, b, c, d, input_delay_s })
}

impl LinearSystem {
    /// The frequency response of output `out` (index into the outputs) to
    /// input `input` at each of `f_hz`:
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
