//! The kinematics that tie a record's measurements together, without any
//! aerodynamic model (flight-path reconstruction; Jategaonkar ch. 10, Klein &
//! Morelli's SIDPAC `dcmp_eqs`, Tischler & Remple ch. 6):
//!
//! - the Euler angles from the body rates (3-2-1, body axes x forward, y right,
//!   z down):
//!   φ̇ = p + tan θ (q sin φ + r cos φ), θ̇ = q cos φ − r sin φ,
//!   ψ̇ = (q sin φ + r cos φ) / cos θ;
//! - the body velocities from the specific force at the c.g. and the rates,
//!   in calm air: u̇ = r v − q w − g sin θ + f_x, v̇ = p w − r u + g cos θ sin φ +
//!   f_y, ẇ = q u − p v + g cos θ cos φ + f_z;
//! - the height: ḣ = u sin θ − v cos θ sin φ − w cos θ cos φ.
//!
//! The rates and specific forces are the inputs (as measured, corrected for
//! their errors), the attitudes, airspeed, climb rate and height the outputs.
//! An accelerometer away from the c.g. by `r` (body axes) reads
//! f_s = f_cg + ω̇ × r + ω × (ω × r).

/// The reconstructed states: φ, θ, ψ (rad), u, v, w (ft/s), h (ft).
pub type Kin = [f64; 7];

/// Indices into [`Kin`].
pub const PHI: usize = 0;
pub const THETA: usize = 1;
pub const PSI: usize = 2;
pub const U: usize = 3;
pub const V: usize = 4;
pub const W: usize = 5;
pub const H: usize = 6;

/// One instant's inputs: body rates (rad/s) and specific force at the c.g.
/// (ft/s²).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct KinInputs {
    pub rates: [f64; 3],
    pub force: [f64; 3],
}

/// The state's derivative at `x` with inputs `u`, gravity `g_ft_s2`.
pub fn derivative(x: &Kin, u: &KinInputs, g_ft_s2: f64) -> Kin {
    let [p, q, r] = u.rates;
    let (sf, cf) = x[PHI].sin_cos();
    let (st, ct) = x[THETA].sin_cos();
    let (uu, vv, ww) = (x[U], x[V], x[W]);
    let qr = q * sf + r * cf;
    [
        p + st / ct * qr,
        q * cf - r * sf,
        qr / ct,
        r * vv - q * ww - g_ft_s2 * st + u.force[0],
        p * ww - r * uu + g_ft_s2 * ct * sf + u.force[1],
        q * uu - p * vv + g_ft_s2 * ct * cf + u.force[2],
        uu * st - vv * ct * sf - ww * ct * cf,
    ]
}

/// The climb rate of a state (ft/s, up positive).
pub fn climb_rate(x: &Kin) -> f64 {
    let (sf, cf) = x[PHI].sin_cos();
    let (st, ct) = x[THETA].sin_cos();
    x[U] * st - x[V] * ct * sf - x[W] * ct * cf
}

/// The airspeed of a state, ft/s (calm air).
pub fn airspeed(x: &Kin) -> f64 {
    (x[U] * x[U] + x[V] * x[V] + x[W] * x[W]).sqrt()
}

/// The specific force at the c.g. from an accelerometer's reading `f_s` at `r`
/// (ft, body axes) with the rates `w` and their rates of change `w_dot`.
pub fn force_at_cg(f_s: [f64; 3], w: [f64; 3], w_dot: [f64; 3], r: [f64; 3]) -> [f64; 3] {
    let cross =
        |a: [f64; 3], b: [f64; 3]| [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]];
    let tangential = cross(w_dot, r);
    let centripetal = cross(w, cross(w, r));
    std::array::from_fn(|i| f_s[i] - tangential[i] - centripetal[i])
}

/// Fly the kinematics from `x0` through `inputs` (one per sample, `dt_s` apart)
/// by Heun's method (the inputs are samples: the trapezoid of two ends is as
/// much as they hold): the state at every sample.
pub fn integrate(x0: Kin, inputs: &[KinInputs], dt_s: f64, g_ft_s2: f64) -> Vec<Kin> {
    let mut out = Vec::with_capacity(inputs.len());
    let mut x = x0;
    for (k, u) in inputs.iter().enumerate() {
        out.push(x);
        let Some(next) = inputs.get(k + 1) else { break };
        let d0 = derivative(&x, u, g_ft_s2);
        let xp: Kin = std::array::from_fn(|i| x[i] + dt_s * d0[i]);
        let d1 = derivative(&xp, next, g_ft_s2);
        x = std::array::from_fn(|i| x[i] + 0.5 * dt_s * (d0[i] + d1[i]));
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    const G: f64 = 32.174;

    #[test]
    fn a_steady_turn_holds_its_bank_and_turns_at_its_rate() {
        // A level turn at bank φ: ψ̇ = g tan φ / V, with p = 0, q = ψ̇ sin φ cos θ,
        // r = ψ̇ cos φ cos θ, and specific force −g/cos φ along z (θ = 0, u = V).
        let (phi, v) = (0.3f64, 100.0);
        let psi_dot = G * phi.tan() / v;
        let u = KinInputs { rates: [0.0, psi_dot * phi.sin(), psi_dot * phi.cos()], force: [0.0, 0.0, -G / phi.cos()] };
        let x0 = [phi, 0.0, 0.0, v, 0.0, 0.0, 100.0];
        let xs = integrate(x0, &vec![u; 1001], 0.01, G);
        let end = xs[1000];
        assert!((end[PHI] - phi).abs() < 1e-9 && end[THETA].abs() < 1e-9, "{end:?}");
        assert!((end[PSI] - 10.0 * psi_dot).abs() < 1e-9);
        assert!((airspeed(&end) - v).abs() < 1e-6 && (end[H] - 100.0).abs() < 1e-6, "{end:?}");
        assert!(climb_rate(&end).abs() < 1e-9);
    }

    #[test]
    fn free_fall_gains_g_per_second() {
        let u = KinInputs::default();
        let xs = integrate([0.0; 7], &vec![u; 101], 0.01, G);
        assert!((xs[100][W] - G).abs() < 1e-9);
        assert!((xs[100][H] + 0.5 * G).abs() < 1e-9, "{}", xs[100][H]);
    }

    #[test]
    fn the_lever_arm_adds_tangential_and_centripetal_terms() {
        // A yaw rate of 1 rad/s with the sensor 2 ft ahead reads −2 ft/s² along x
        // (towards the axis); a yaw acceleration of 1 rad/s² reads +2 ft/s² along y.
        let f_cg = force_at_cg([-2.0, 2.0, 0.0], [0.0, 0.0, 1.0], [0.0, 0.0, 1.0], [2.0, 0.0, 0.0]);
        assert!(f_cg.iter().all(|v| v.abs() < 1e-12), "{f_cg:?}");
    }
}
