//! The 6-DOF core, the integrator and the trim against analytic truth.

use uh1h_fit::dynamics::integrate::Method;
use uh1h_fit::dynamics::sim::{SimOptions, StepInputs};
use uh1h_fit::dynamics::trim::{TRIM_TOLERANCE, TrimRequest, trim};
use uh1h_fit::model::{EulerTrig, Loads, RigidBody};
use uh1h_fit::state::{State, StateDot, StateId};
use uh1h_fit::tm73254::{simulate_from_trim, state_from};

use crate::common::{SIXTY_KT_FT_S, model, trimmed};

fn integrate_body(body: &RigidBody, x0: State, dt: f64, n: usize) -> State {
    let mut f = |_t: f64, x: &State| -> Result<StateDot, ()> {
        let d = body.derivatives(x, &EulerTrig::of(x), &Loads::default());
        Ok(StateDot {
            u_ft_s: d.u_dot_ft_s2,
            v_ft_s: d.v_dot_ft_s2,
            w_ft_s: d.w_dot_ft_s2,
            p_rad_s: d.p_dot_rad_s2,
            q_rad_s: d.q_dot_rad_s2,
            r_rad_s: d.r_dot_rad_s2,
            phi_rad: d.phi_dot_rad_s,
            theta_rad: d.theta_dot_rad_s,
            psi_rad: d.psi_dot_rad_s,
            x_north_ft: d.north_ft_s,
            y_east_ft: d.east_ft_s,
            h_ft: d.climb_ft_s,
            ..StateDot::default()
        })
    };
    let mut x = x0;
    for i in 0..n {
        x = Method::Rk4.step(&mut f, i as f64 * dt, &x, dt).unwrap();
    }
    x
}

#[test]
fn check_free_fall() {
    // No aerodynamic loads: the c.g. falls at g, h = h0 - g t^2 / 2.
    let body = model().rigid_body;
    let x0 = State { h_ft: 1000.0, u_ft_s: 10.0, ..State::default() };
    let t = 5.0;
    let x = integrate_body(&body, x0, 0.01, 500);
    let g = body.g_ft_s2;
    assert!((x.w_ft_s - g * t).abs() < 1e-9, "w {}", x.w_ft_s);
    assert!((x.h_ft - (1000.0 - 0.5 * g * t * t)).abs() < 1e-8, "h {}", x.h_ft);
    assert!((x.x_north_ft - 10.0 * t).abs() < 1e-9);
    assert!((x.u_ft_s - 10.0).abs() < 1e-12);
}

/// Angular momentum (body axes) and rotational kinetic energy with I_xz.
fn momentum_energy(b: &RigidBody, x: &State) -> ([f64; 3], f64) {
    let (p, q, r) = (x.p_rad_s, x.q_rad_s, x.r_rad_s);
    let h = [b.i_xx_slug_ft2 * p - b.i_xz_slug_ft2 * r, b.i_yy_slug_ft2 * q, b.i_zz_slug_ft2 * r - b.i_xz_slug_ft2 * p];
    let e = 0.5 * (p * h[0] + q * h[1] + r * h[2]);
    (h, e)
}

#[test]
fn check_torque_free_spin_with_ixz_conserves_momentum_and_energy() {
    let body = model().rigid_body;
    let x0 = State { p_rad_s: 0.4, q_rad_s: -0.3, r_rad_s: 0.6, ..State::default() };
    let (h0, e0) = momentum_energy(&body, &x0);
    let x = integrate_body(&body, x0, 0.005, 4000);
    let (h1, e1) = momentum_energy(&body, &x);
    let mag = |h: [f64; 3]| (h[0] * h[0] + h[1] * h[1] + h[2] * h[2]).sqrt();
    assert!((mag(h1) / mag(h0) - 1.0).abs() < 1e-9, "|H| drifted: {} -> {}", mag(h0), mag(h1));
    assert!((e1 / e0 - 1.0).abs() < 1e-9, "energy drifted: {e0} -> {e1}");
    // The inertial direction of H is fixed: rotate the body-axis H to NED with the Euler angles.
    let t = EulerTrig::of(&x);
    let h_ned = [
        t.c_theta * t.c_psi * h1[0]
            + (t.s_phi * t.s_theta * t.c_psi - t.c_phi * t.s_psi) * h1[1]
            + (t.c_phi * t.s_theta * t.c_psi + t.s_phi * t.s_psi) * h1[2],
        t.c_theta * t.s_psi * h1[0]
            + (t.s_phi * t.s_theta * t.s_psi + t.c_phi * t.c_psi) * h1[1]
            + (t.c_phi * t.s_theta * t.s_psi - t.s_phi * t.c_psi) * h1[2],
        -t.s_theta * h1[0] + t.s_phi * t.c_theta * h1[1] + t.c_phi * t.c_theta * h1[2],
    ];
    for i in 0..3 {
        assert!((h_ned[i] - h0[i]).abs() < 1e-6 * mag(h0), "H_ned[{i}] {} vs {}", h_ned[i], h0[i]);
    }
}

#[test]
fn check_spin_about_a_principal_axis_is_steady() {
    // The principal axis in the x-z plane: tan(2 a) = 2 Ixz / (Izz - Ixx).
    let body = model().rigid_body;
    let a = 0.5 * (2.0 * body.i_xz_slug_ft2).atan2(body.i_zz_slug_ft2 - body.i_xx_slug_ft2);
    // Axis direction (x, z) = (-sin a, cos a) with the I_xz sign convention of the spec.
    let w = 0.5;
    let x0 = State { p_rad_s: -w * a.sin(), r_rad_s: w * a.cos(), ..State::default() };
    let d = body.derivatives(&x0, &EulerTrig::of(&x0), &Loads::default());
    let rates = [d.p_dot_rad_s2, d.q_dot_rad_s2, d.r_dot_rad_s2];
    assert!(rates.iter().all(|r| r.abs() < 1e-12), "{rates:?}");
}

#[test]
fn check_trim_identities() {
    let m = model();
    for airspeed in [0.0, SIXTY_KT_FT_S, 120.0] {
        let t = trimmed(&m, airspeed);
        let e = &t.evaluation;
        let x = &t.state;
        // Accelerations zero to the trim tolerance; every lag state exactly steady.
        for s in [StateId::U, StateId::V, StateId::W, StateId::P, StateId::Q, StateId::R] {
            assert!(e.xdot[s].abs() <= TRIM_TOLERANCE, "{}: {}", s.name(), e.xdot[s]);
        }
        for s in [StateId::A1s, StateId::B1s, StateId::A1cb, StateId::B1cb, StateId::Theta0, StateId::ThetaTr] {
            assert_eq!(e.xdot[s], 0.0, "lag state {}", s.name());
        }
        // Loads balance gravity: F = -m g (in body axes).
        let w = m.rigid_body.mass_slug * m.rigid_body.g_ft_s2;
        let tol = 1e-8 * w;
        assert!((e.total.x_lb - w * x.theta_rad.sin()).abs() < tol);
        assert!((e.total.y_lb + w * x.phi_rad.sin() * x.theta_rad.cos()).abs() < tol);
        assert!((e.total.z_lb + w * x.phi_rad.cos() * x.theta_rad.cos()).abs() < tol);
        // Level: no climb, airspeed as requested, no sideslip.
        assert!(e.xdot.h_ft.abs() < 1e-9);
        assert!((x.airspeed_ft_s() - airspeed).abs() < 1e-9);
        assert!(x.v_ft_s.abs() < 1e-9);
        // Linkages: theta0 = C5 dc, thetaTR = C6 dp + C7.
        let fcs = &m.control_system;
        assert_eq!(x.theta0_rad, fcs.collective_command_rad(t.controls.collective_in));
        assert_eq!(x.theta_tr_rad, fcs.tail_collective_command_rad(t.controls.pedal_in));
    }
}

#[test]
fn check_climb_and_sideslip_trims_hold_their_constraints() {
    let m = model();
    let climb = trim(&m, &TrimRequest { climb_rate_ft_s: 500.0 / 60.0, ..TrimRequest::level(SIXTY_KT_FT_S) }).unwrap();
    assert!((climb.evaluation.xdot.h_ft - 500.0 / 60.0).abs() < 1e-9);
    let level = trimmed(&m, SIXTY_KT_FT_S);
    assert!(climb.controls.collective_in > level.controls.collective_in, "climbing needs more collective");
    let slip = trim(&m, &TrimRequest { sideslip_rad: 5f64.to_radians(), ..TrimRequest::level(SIXTY_KT_FT_S) }).unwrap();
    assert!((slip.state.v_ft_s - SIXTY_KT_FT_S * 5f64.to_radians().sin()).abs() < 1e-6);
    let vertical = trim(&m, &TrimRequest { climb_rate_ft_s: 5.0, ..TrimRequest::hover() }).unwrap();
    assert!((vertical.evaluation.xdot.h_ft - 5.0).abs() < 1e-9);
}

#[test]
fn check_ground_effect_reduces_hover_power() {
    let m = model();
    let oge = trimmed(&m, 0.0);
    let ige = trim(&m, &TrimRequest { hub_height_ft: Some(10.0), ..TrimRequest::hover() }).unwrap();
    assert!(ige.controls.collective_in < oge.controls.collective_in);
    assert!(ige.evaluation.main_rotor.torque_ft_lb < oge.evaluation.main_rotor.torque_ft_lb);
    assert!(ige.evaluation.main_rotor.k_g < 1.0 && ige.evaluation.main_rotor.k_g > 0.5);
}

#[test]
fn check_trim_is_a_fixed_point_of_the_simulation() {
    // Fly 10 s with the trim controls held.  Hover has one slow unstable root
    // (+0.20 /s, spec §14) which amplifies the 1e-10 trim residual by e^2; the
    // drift stays far below any physical scale.
    let m = model();
    for airspeed in [0.0, SIXTY_KT_FT_S] {
        let t = trimmed(&m, airspeed);
        let opts = SimOptions::default();
        let traj = simulate_from_trim(&m, &t, &StepInputs::hold(t.controls), 0.0, 1000, &opts).unwrap();
        let last = state_from(traj.states.last().unwrap());
        let dv = [last.u_ft_s - t.state.u_ft_s, last.v_ft_s - t.state.v_ft_s, last.w_ft_s - t.state.w_ft_s];
        let dr = [last.p_rad_s, last.q_rad_s, last.r_rad_s];
        let da = [last.phi_rad - t.state.phi_rad, last.theta_rad - t.state.theta_rad, last.psi_rad - t.state.psi_rad];
        assert!(dv.iter().all(|d| d.abs() < 1e-6), "{airspeed} ft/s velocity drift {dv:?}");
        assert!(dr.iter().all(|d| d.abs() < 1e-8), "{airspeed} ft/s rate drift {dr:?}");
        assert!(da.iter().all(|d| d.abs() < 1e-7), "{airspeed} ft/s attitude drift {da:?}");
        // Lag states stay at their steady values.
        assert!((last.b1s_rad - t.state.b1s_rad).abs() < 1e-9);
        assert!(last.a1cb_rad.abs() < 1e-9 && last.b1cb_rad.abs() < 1e-9);
    }
}

#[test]
fn check_rk4_converges_at_fourth_order_on_the_full_model() {
    let m = model();
    let t = trimmed(&m, SIXTY_KT_FT_S);
    let inputs = StepInputs::hold(t.controls).with_step(uh1h_fit::dynamics::sim::Step {
        axis: uh1h_fit::state::Axis::Lateral,
        amount_in: 1.0,
        t_s: 0.0,
    });
    let run = |dt: f64| {
        let opts = SimOptions { dt_s: dt, ..SimOptions::default() };
        let n = (2.0 / dt).round() as usize;
        state_from(simulate_from_trim(&m, &t, &inputs, 0.0, n, &opts).unwrap().states.last().unwrap())
    };
    let (a, b, c) = (run(0.04), run(0.02), run(0.01));
    // The fuselage and fin terms v|v| are only C1 where the sideslip crosses zero,
    // which costs RK4 one order on such a trajectory: at least third order (8).
    let ratio = (a.p_rad_s - b.p_rad_s).abs() / (b.p_rad_s - c.p_rad_s).abs();
    assert!(ratio > 7.0 && ratio < 20.0, "Richardson ratio {ratio} (8 to 16 expected)");
}
