//! Regression against the check values of spec §14 (an independent prototype of
//! the same spec, at 6158 lb, sea level, out of ground effect, τ_C = τ_θ = 0.2 s,
//! bar on).  Each value must round to the digits the spec prints.

use uh1h_fit::dynamics::linearize::{QuasiStatic, reduced_eigenvalues, state_jacobian};
use uh1h_fit::dynamics::sim::{SimOptions, Step, StepInputs};
use uh1h_fit::dynamics::trim::TrimResult;
use uh1h_fit::state::Axis;
use uh1h_fit::tm73254::{Uh1hSystem, simulate_from_trim, state_from};

use crate::common::{SIXTY_KT_FT_S, assert_digits, baseline, model, trimmed};

struct Row {
    controls: [f64; 4],
    theta_phi_deg: [f64; 2],
    thrust_torque: [f64; 2],
    power_hp: f64,
    lambda_mu: [f64; 2],
    b1s_a1s_deg: [f64; 2],
    a1_b1_deg: [f64; 2],
    theta0_tr_deg: [f64; 2],
    h_y_ttr_lb: [f64; 3],
    xf_zf_zh_lb: [f64; 3],
}

/// Spec §14, first table.
const HOVER: Row = Row {
    controls: [3.87, -0.05, -0.03, -0.11],
    theta_phi_deg: [4.54, 0.04],
    thrust_torque: [6144.0, 8539.0],
    power_hp: 527.0,
    lambda_mu: [-0.0322, 0.0],
    b1s_a1s_deg: [4.54, -2.83],
    a1_b1_deg: [0.0, 0.0],
    theta0_tr_deg: [5.52, 7.25],
    h_y_ttr_lb: [0.0, 0.0, 299.0],
    xf_zf_zh_lb: [0.0, 0.0, 6.0],
};
const LEVEL_60KT: Row = Row {
    controls: [2.86, 1.82, 0.32, 0.70],
    theta_phi_deg: [3.88, 0.03],
    thrust_torque: [6063.0, 5995.0],
    power_hp: 370.0,
    lambda_mu: [-0.0170, 0.124],
    b1s_a1s_deg: [8.01, -2.28],
    a1_b1_deg: [1.12, 0.45],
    theta0_tr_deg: [4.08, 3.98],
    h_y_ttr_lb: [209.0, 27.0, 210.0],
    xf_zf_zh_lb: [-222.0, -76.0, 26.0],
};

fn check_row(name: &str, t: &TrimResult, row: &Row, power_hp: f64) {
    let e = &t.evaluation;
    let mr = &e.main_rotor;
    let x = &t.state;
    for (k, axis) in Axis::ALL.iter().enumerate() {
        assert_digits(&format!("{name} {}", axis.channel()), t.controls.get(*axis), row.controls[k], 2);
    }
    assert_digits(&format!("{name} theta"), x.theta_rad.to_degrees(), row.theta_phi_deg[0], 2);
    assert_digits(&format!("{name} phi"), x.phi_rad.to_degrees(), row.theta_phi_deg[1], 2);
    assert_digits(&format!("{name} T"), mr.thrust_lb, row.thrust_torque[0], 0);
    assert_digits(&format!("{name} Q"), mr.torque_ft_lb, row.thrust_torque[1], 0);
    assert_digits(&format!("{name} power"), power_hp, row.power_hp, 0);
    assert_digits(&format!("{name} lambda"), mr.lambda, row.lambda_mu[0], 4);
    assert_digits(&format!("{name} mu"), mr.mu, row.lambda_mu[1], 3);
    assert_digits(&format!("{name} B1S"), x.b1s_rad.to_degrees(), row.b1s_a1s_deg[0], 2);
    assert_digits(&format!("{name} A1S"), x.a1s_rad.to_degrees(), row.b1s_a1s_deg[1], 2);
    assert_digits(&format!("{name} a1"), mr.a1_rad.to_degrees(), row.a1_b1_deg[0], 2);
    assert_digits(&format!("{name} b1"), mr.b1_rad.to_degrees(), row.a1_b1_deg[1], 2);
    assert_digits(&format!("{name} theta0"), x.theta0_rad.to_degrees(), row.theta0_tr_deg[0], 2);
    assert_digits(&format!("{name} thetaTR"), x.theta_tr_rad.to_degrees(), row.theta0_tr_deg[1], 2);
    assert_digits(&format!("{name} H"), mr.h_force_lb, row.h_y_ttr_lb[0], 0);
    assert_digits(&format!("{name} Y"), mr.y_force_lb, row.h_y_ttr_lb[1], 0);
    assert_digits(&format!("{name} T_TR"), e.tail_rotor.thrust_lb, row.h_y_ttr_lb[2], 0);
    assert_digits(&format!("{name} X_F"), e.fuselage.x_lb, row.xf_zf_zh_lb[0], 0);
    assert_digits(&format!("{name} Z_F"), e.fuselage.z_lb, row.xf_zf_zh_lb[1], 0);
    assert_digits(&format!("{name} Z_H"), e.stabilizer.z_lb, row.xf_zf_zh_lb[2], 0);
}

#[test]
fn regress_trim_hover_matches_spec_section_14() {
    let m = model();
    let t = trimmed(&m, 0.0);
    check_row("hover", &t, &HOVER, m.power_hp(&t.evaluation));
}

#[test]
fn regress_trim_60kt_matches_spec_section_14() {
    let m = model();
    let t = trimmed(&m, SIXTY_KT_FT_S);
    check_row("60 kt", &t, &LEVEL_60KT, m.power_hp(&t.evaluation));
}

#[test]
fn regress_trim_matches_check_values_in_the_baseline_file() {
    let c = baseline();
    let m = model();
    for (prefix, airspeed) in [("hover", 0.0), ("level60", SIXTY_KT_FT_S)] {
        let t = trimmed(&m, airspeed);
        let controls = c.array(&format!("check_values.{prefix}_controls")).unwrap();
        for (k, axis) in Axis::ALL.iter().enumerate() {
            assert_digits(&format!("{prefix} {}", axis.channel()), t.controls.get(*axis), controls[k], 2);
        }
        let att = c.array(&format!("check_values.{prefix}_theta_phi")).unwrap();
        assert_digits("theta", t.state.theta_rad.to_degrees(), att[0], 2);
        assert_digits("phi", t.state.phi_rad.to_degrees(), att[1], 2);
        let tq = c.array(&format!("check_values.{prefix}_thrust_torque")).unwrap();
        assert_digits("T", t.evaluation.main_rotor.thrust_lb, tq[0], 0);
        assert_digits("Q", t.evaluation.main_rotor.torque_ft_lb, tq[1], 0);
    }
}

/// Peak of output `k` (deg/s) within 2 s of a step at t = 0, and Δw at 2 s.
fn step_response(airspeed: f64, axis: Axis, amount_in: f64, k: usize) -> (f64, f64) {
    let m = model();
    let t = trimmed(&m, airspeed);
    let inputs = StepInputs::hold(t.controls).with_step(Step { axis, amount_in, t_s: 0.0 });
    let opts = SimOptions::default();
    let traj = simulate_from_trim(&m, &t, &inputs, 0.0, 200, &opts).unwrap();
    let peak = traj.outputs.iter().map(|y| y[k]).fold(0.0f64, |a, b| if b.abs() > a.abs() { b } else { a });
    (peak.to_degrees(), state_from(traj.states.row(200)).w_ft_s - t.state.w_ft_s)
}

#[test]
fn regress_step_responses_match_spec_section_14() {
    const P: usize = 0;
    const Q: usize = 1;
    const R: usize = 2;
    // (condition, axis, amount, channel, expected peak deg/s) from the spec's step table.
    let cases = [
        (SIXTY_KT_FT_S, Axis::Longitudinal, 1.0, Q, -4.4),
        (SIXTY_KT_FT_S, Axis::Lateral, 1.0, P, 7.5),
        (SIXTY_KT_FT_S, Axis::Pedal, 1.0, R, 10.0),
        (SIXTY_KT_FT_S, Axis::Collective, 0.5, R, 1.7),
        (0.0, Axis::Longitudinal, 1.0, Q, -6.3),
        (0.0, Axis::Lateral, 1.0, P, 9.2),
        (0.0, Axis::Pedal, 1.0, R, 23.4),
        (0.0, Axis::Collective, 0.5, R, 5.4),
    ];
    for (airspeed, axis, amount, k, expected) in cases {
        let (peak, _) = step_response(airspeed, axis, amount, k);
        assert_digits(&format!("{} step at {airspeed:.0} ft/s", axis.name()), peak, expected, 1);
    }
    let (_, dw_60) = step_response(SIXTY_KT_FT_S, Axis::Collective, 0.5, R);
    assert_digits("60 kt collective dw(2 s)", dw_60, -5.3, 1);
    let (_, dw_hover) = step_response(0.0, Axis::Collective, 0.5, R);
    assert_digits("hover collective dw(2 s)", dw_hover, -6.9, 1);
}

#[test]
fn regress_quasi_static_derivatives_match_spec_section_14() {
    let m = model();
    let hover = trimmed(&m, 0.0);
    let a = state_jacobian(
        &Uh1hSystem::new(m.clone(), hover.environment),
        &hover.state.to_array(),
        &hover.controls.to_array(),
        hover.evaluation.main_rotor.lambda,
    )
    .unwrap();
    let d = QuasiStatic::from_jacobian(&a, &m.rigid_body);
    assert_digits("hover Z_w", d.z_w_per_s, -0.41, 2);
    assert_digits("hover M_q", d.m_q_per_s, -0.26, 2);
    assert_digits("hover L_p", d.l_p_per_s, -1.35, 2);
    assert_digits("hover N_r", d.n_r_per_s, -1.08, 2);
    assert_digits("hover M_u", d.m_u_rad_per_ft_s, 0.0010, 4);
    assert_digits("hover L_v", d.l_v_rad_per_ft_s, -0.041, 3);
    assert_digits("hover N_v", d.n_v_rad_per_ft_s, 0.039, 3);
    let level = trimmed(&m, SIXTY_KT_FT_S);
    let a = state_jacobian(
        &Uh1hSystem::new(m.clone(), level.environment),
        &level.state.to_array(),
        &level.controls.to_array(),
        level.evaluation.main_rotor.lambda,
    )
    .unwrap();
    let d = QuasiStatic::from_jacobian(&a, &m.rigid_body);
    // The spec's 60 kt Z_w (-1.08) is the heave derivative at constant airspeed
    // (w perturbed along the flight path, u adjusted): Z_w - (w/u) Z_u = -1.077.
    // The body-axis partial at constant u is -1.073.
    let z_w_const_v = d.z_w_per_s - level.state.w_ft_s / level.state.u_ft_s * a[(2, 0)];
    assert_digits("60 kt Z_w at constant airspeed", z_w_const_v, -1.08, 2);
    assert!((d.z_w_per_s + 1.073).abs() < 1e-3, "60 kt body-axis Z_w {}", d.z_w_per_s);
    assert_digits("60 kt M_q", d.m_q_per_s, -0.48, 2);
    assert_digits("60 kt L_p", d.l_p_per_s, -1.94, 2);
    assert_digits("60 kt N_r", d.n_r_per_s, -1.25, 2);
}

#[test]
fn regress_modes_match_spec_section_14() {
    let m = model();
    let hover = trimmed(&m, 0.0);
    let a = state_jacobian(
        &Uh1hSystem::new(m.clone(), hover.environment),
        &hover.state.to_array(),
        &hover.controls.to_array(),
        hover.evaluation.main_rotor.lambda,
    )
    .unwrap();
    let ev = reduced_eigenvalues(&a);
    // One slow real unstable root near +0.20 /s, then a lightly damped pair -0.02 +- 0.13j.
    assert!(ev[0].im.abs() < 1e-9, "{ev:?}");
    assert_digits("hover unstable root", ev[0].re, 0.20, 2);
    let pair = ev.iter().find(|z| z.im > 0.05).expect("an oscillatory pair");
    assert_digits("hover pair real", pair.re, -0.02, 2);
    assert_digits("hover pair imag", pair.im, 0.13, 2);
    // The four lag roots near -1/tau = -5 /s, the bar root near -0.35 /s.
    assert_eq!(ev.iter().filter(|z| (z.re + 5.0).abs() < 0.6 && z.im.abs() < 1e-6).count(), 4, "{ev:?}");
    assert!(ev.iter().any(|z| (z.re + 0.35).abs() < 0.01 && z.im.abs() < 1e-6), "{ev:?}");

    let level = trimmed(&m, SIXTY_KT_FT_S);
    let a = state_jacobian(
        &Uh1hSystem::new(m.clone(), level.environment),
        &level.state.to_array(),
        &level.controls.to_array(),
        level.evaluation.main_rotor.lambda,
    )
    .unwrap();
    let ev = reduced_eigenvalues(&a);
    assert_digits("60 kt slow root", ev[0].re, 0.008, 3);
    let pair = ev.iter().find(|z| z.im > 0.1 && z.im < 0.3).expect("an oscillatory pair");
    assert_digits("60 kt pair real", pair.re, -0.045, 3);
    assert_digits("60 kt pair imag", pair.im, 0.21, 2);
}
