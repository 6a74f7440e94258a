//! The generic flight machinery of [`crate::dynamics`] checked on the UH-1H:
//! its linearisation, the variational sensitivities of a simulation and of a
//! filtered flight against central differences of whole flights.

use super::system::{Uh1hSystem, outputs};
use crate::coeffs::{Coefficients, Structure};
use crate::dynamics::filter_variational::{FilteredColumn, FilteredFlight, filtered_sensitivities, fly_filtered};
use crate::dynamics::gust_filter::{FilterDesign, steady_gain};
use crate::dynamics::linearize::{linear_system, reduced_eigenvalues, state_jacobian};
use crate::dynamics::sim::{SampledInputs, SimOptions, simulate_outputs};
use crate::dynamics::trim::{TrimRequest, TrimResult, trim};
use crate::dynamics::variational::{Column, InputChange, simulate_sensitivities};
use crate::model::Uh1h;
use crate::record::channels::Channel;
use crate::state::{Controls, N_STATES, StateId};
use crate::system::{Dynamics, Rows, TrimPoint};
use nalgebra::Complex;

fn trimmed(base: &Coefficients, req: &TrimRequest) -> (Uh1hSystem, TrimResult) {
    let model = Uh1h::from_coeffs(base).unwrap();
    let t = trim(&model, req).unwrap();
    (Uh1hSystem::new(model, t.environment), t)
}

/// The model of `base` with `name` set to `v`, in `env`.
fn with(base: &Coefficients, name: &str, v: f64, env: crate::model::Environment) -> Uh1hSystem {
    let mut c = base.clone();
    c.set_scalar(name, v).unwrap();
    Uh1hSystem::new(Uh1h::from_coeffs(&c).unwrap(), env)
}

/// A lateral-cyclic doublet about the trim, 3 s at 0.01 s, with the control
/// sensors' noise (0.005 in on every control): what a flown record's inputs
/// hold, and what makes a lag constant's forcing move from sample to sample.
fn doublet(t: &TrimResult) -> SampledInputs {
    let mut rng = crate::rng::Rng::new(7);
    let samples: Vec<Controls> = (0..=300)
        .map(|k| {
            let trim = t.controls.to_array();
            let mut c = Controls::from_array(std::array::from_fn(|i| trim[i] + 0.005 * rng.normal()));
            let ts = k as f64 * 0.01;
            if (0.5..1.0).contains(&ts) {
                c.lat_cyclic_in += 0.5;
            } else if (1.0..1.5).contains(&ts) {
                c.lat_cyclic_in -= 0.5;
            }
            c
        })
        .collect();
    SampledInputs::of_controls(0.0, 0.01, &samples)
}

/// The `delay` extension multiplies a control's responses by e^(−jωτ) and
/// leaves the others; the rotor extensions switched off leave the eigenvalues
/// the report's, switched on add their modes.
#[test]
fn the_extensions_reach_the_linear_system() {
    let base = Coefficients::baseline().unwrap();
    let at = |c: &Coefficients| {
        let (sys, t) = trimmed(c, &TrimRequest::level(101.0));
        linear_system(&sys, &t.state.to_array(), &t.controls.to_array(), t.evaluation.main_rotor.lambda).unwrap()
    };
    let plain = at(&base);
    let delays = [0.0, 0.0, 0.1, 0.0];
    let delayed =
        at(&base.clone().with_structure(Structure { delay_s: Some(delays), ..Structure::default() }).unwrap());
    let f = [0.3, 1.0, 2.5];
    let p = 3;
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

/// The states the variational passes leave out (the positions) move nothing.
#[test]
fn positions_feed_back_into_nothing() {
    let (sys, t) = trimmed(&Coefficients::baseline().unwrap(), &TrimRequest::hover());
    let (x, u, hint) = (t.state.to_array(), t.controls.to_array(), t.evaluation.main_rotor.lambda);
    let a = state_jacobian(&sys, &x, &u, hint).unwrap();
    let e0 = sys.model.evaluate(&t.state, &t.controls, &t.environment, hint).unwrap();
    for s in StateId::ALL.into_iter().filter(|s| !sys.propagated().contains(&s.index())) {
        if matches!(s, StateId::A1f | StateId::B1f | StateId::LambdaI) {
            continue;
        }
        assert!(a.column(s.index()).iter().all(|v| *v == 0.0), "{}", s.name());
        // ... nor into the outputs, a mile away.
        let mut x = t.state;
        x[s] += 5280.0;
        let e = sys.model.evaluate(&x, &t.controls, &t.environment, hint).unwrap();
        assert_eq!(outputs(&x, &e), outputs(&t.state, &e0), "{}", s.name());
    }
}

/// Every column kind against central differences of whole simulations, in
/// hover and at 60 kt.
#[test]
fn columns_match_central_differences_of_the_simulation() {
    for req in [TrimRequest::hover(), TrimRequest::level(60.0 * 1.687_81)] {
        columns_match_at(&req, &Coefficients::baseline().unwrap(), "lags.tau_control_axis");
    }
}

/// The same with the rotor's structure extensions on: their states are
/// propagated (the 19-state pass), and a time constant's column is right.
#[test]
fn columns_match_with_the_rotor_extensions() {
    let s = Structure { tau_flap_s: Some(0.1), tau_inflow_s: Some(0.08), delay_s: None };
    let base = Coefficients::baseline().unwrap().with_structure(s).unwrap();
    assert!(Uh1h::from_coeffs(&base).unwrap().has_rotor_states());
    for req in [TrimRequest::hover(), TrimRequest::level(60.0 * 1.687_81)] {
        columns_match_at(&req, &base, crate::coeffs::structure::TAU_FLAP);
    }
}

/// A column that moves nothing but the initial state, or the inputs by `du`.
fn plain<'a>(dx0: Vec<f64>, inputs: InputChange<'a>, eps: f64) -> Column<'a, Uh1hSystem> {
    Column { dx0, inputs, model: None, lower: None, eps }
}

fn columns_match_at(req: &TrimRequest, base: &Coefficients, tau: &str) {
    let (sys, t) = trimmed(base, req);
    let env = t.environment;
    let inputs = doublet(&t);
    let opts = SimOptions { dt_s: 0.01, ..SimOptions::default() };
    let (x0, lambda) = (t.state.to_array(), t.evaluation.main_rotor.lambda);
    let n = 300;
    let fly = |m: &Uh1hSystem, x0: &[f64], i: &SampledInputs| {
        let mut out = Rows::default();
        simulate_outputs(m, x0, lambda, i, 0.0, n, &opts, &mut out).unwrap();
        out
    };
    let zero = vec![0.0; N_STATES];
    // Initial condition: q.
    let mut dq = zero.clone();
    dq[StateId::Q.index()] = 1.0;
    // Delay of the lateral cyclic (a small step: the simulations' difference is
    // a secant of a response that is not linear in an input change of 0.1 in
    // at each edge, the variational column the tangent).
    let mut delayed = inputs.clone();
    delayed.delay_s[2] = 2e-4;
    // Coefficient: the fuselage yaw moment, forward and centred.
    let n1 = base.scalar("fuselage.N1").unwrap();
    let eps_n1 = 1e-3 * n1;
    let (m_n1, m_n1_lo) = (with(base, "fuselage.N1", n1 + eps_n1, env), with(base, "fuselage.N1", n1 - eps_n1, env));
    // A coefficient whose forcing follows the flown controls (a lag
    // constant's is the lag's error): evaluated at every sample, not
    // interpolated.
    let tau0 = base.scalar(tau).unwrap();
    let eps_tau = 1e-3 * tau0;
    let (m_tau, m_tau_lo) = (with(base, tau, tau0 + eps_tau, env), with(base, tau, tau0 - eps_tau, env));
    let columns = [
        plain(dq, InputChange::None, 1e-3),
        plain(zero.clone(), InputChange::Constant(vec![0.0, 0.0, 0.0, 1.0]), 1e-3),
        plain(zero.clone(), InputChange::Perturbed(&delayed), 2e-4),
        Column { model: Some(&m_n1), ..plain(zero.clone(), InputChange::None, eps_n1) },
        Column { model: Some(&m_n1), lower: Some(&m_n1_lo), ..plain(zero.clone(), InputChange::None, 2.0 * eps_n1) },
        Column { model: Some(&m_tau), ..plain(zero.clone(), InputChange::None, eps_tau) },
    ];
    let chosen: Vec<usize> = (0..9).collect();
    for refresh in [1, sys.refresh_steps()] {
        let sens =
            simulate_sensitivities(&sys, &x0, lambda, &inputs, 0.0, n, &opts, &columns, &chosen, refresh).unwrap();
        let nominal = fly(&sys, &x0, &inputs);
        assert_eq!(sens.outputs, nominal, "the nominal flight is the simulation's own");
        // Central differences of whole simulations, per column.
        let central = |hp: Rows, hm: Rows, h: f64| -> Vec<Vec<f64>> {
            hp.iter().zip(hm.iter()).map(|(a, b)| a.iter().zip(b).map(|(x, y)| (x - y) / (2.0 * h)).collect()).collect()
        };
        let cds: Vec<Vec<Vec<f64>>> = (0..columns.len())
            .map(|j| match j {
                0 => {
                    let h = 1e-4;
                    let (mut xp, mut xm) = (x0, x0);
                    xp[StateId::Q.index()] += h;
                    xm[StateId::Q.index()] -= h;
                    central(fly(&sys, &xp, &inputs), fly(&sys, &xm, &inputs), h)
                }
                1 => {
                    let (mut a, mut b) = (inputs.clone(), inputs.clone());
                    a.offset[3] = 1e-3;
                    b.offset[3] = -1e-3;
                    central(fly(&sys, &x0, &a), fly(&sys, &x0, &b), 1e-3)
                }
                2 => central(fly(&sys, &x0, &delayed), fly(&sys, &x0, &inputs), 1e-4),
                5 => central(fly(&m_tau, &x0, &inputs), fly(&m_tau_lo, &x0, &inputs), eps_tau),
                _ => central(fly(&m_n1, &x0, &inputs), fly(&m_n1_lo, &x0, &inputs), eps_n1),
            })
            .collect();
        for (j, cd) in cds.iter().enumerate() {
            for (oi, &o) in chosen.iter().enumerate() {
                let peak = cd.iter().map(|r| r[o].abs()).fold(0.0, f64::max);
                let worst = (0..=n).map(|k| (sens.at(k, j, oi) - cd[k][o]).abs()).fold(0.0, f64::max);
                assert!(
                    worst <= 0.01 * peak + 1e-9,
                    "{}: refresh {refresh}, column {j}, output {o}: worst error {worst:.3e} of peak {peak:.3e}",
                    req.describe()
                );
            }
        }
    }
}

/// Every column kind of the filtered flight (an initial state, a control
/// offset, a delay, a coefficient forward and centred, a bias, a gain's change
/// with a turbulence intensity) against central differences of the filtered
/// prediction, in hover and at 60 kt, with innovations from a flight the model
/// does not fly (another yaw damping, gusts) and every fifth sample unmeasured.
#[test]
fn filtered_columns_match_central_differences_of_the_filtered_prediction() {
    for req in [TrimRequest::hover(), TrimRequest::level(60.0 * 1.687_81)] {
        filtered_columns_match_at(&req, &Coefficients::baseline().unwrap());
    }
}

/// The same with the rotor's structure extensions on: the filter corrects
/// their states too, and the pass propagates them (the 19-state pass).
#[test]
fn filtered_columns_match_with_the_rotor_extensions() {
    let s = Structure { tau_flap_s: Some(0.1), tau_inflow_s: Some(0.08), delay_s: None };
    let base = Coefficients::baseline().unwrap().with_structure(s).unwrap();
    for req in [TrimRequest::hover(), TrimRequest::level(60.0 * 1.687_81)] {
        filtered_columns_match_at(&req, &base);
    }
}

// Long: One test over every column kind, each compared in turn against central differences.
#[allow(clippy::too_many_lines)]
fn filtered_columns_match_at(req: &TrimRequest, base: &Coefficients) {
    let (sys, t) = trimmed(base, req);
    let env = t.environment;
    let inputs = doublet(&t);
    let (x0, lambda) = (t.state.to_array(), t.evaluation.main_rotor.lambda);
    let n = 301;
    let channels = [
        Channel::P,
        Channel::Q,
        Channel::R,
        Channel::Phi,
        Channel::Theta,
        Channel::Psi,
        Channel::Ax,
        Channel::Ay,
        Channel::Az,
        Channel::Airspeed,
    ];
    let chosen: Vec<usize> = channels.iter().map(|c| c.output_index().unwrap()).collect();
    let r_m = [1e-5, 1e-5, 1e-5, 1e-6, 1e-6, 1e-6, 0.05, 0.05, 0.05, 0.5];
    // The "measurements": another fuselage yaw moment flown through a gust.
    let n1 = base.scalar("fuselage.N1").unwrap();
    let mut gusty = env;
    gusty.gust_body_ft_s = [1.5, -2.0, 1.0];
    let truth = with(base, "fuselage.N1", 1.3 * n1, gusty);
    let opts = SimOptions { dt_s: 0.01, ..SimOptions::default() };
    let mut rows = Rows::default();
    simulate_outputs(&truth, &x0, lambda, &inputs, 0.0, n - 1, &opts, &mut rows).unwrap();
    let measured: Vec<Vec<f64>> = chosen.iter().map(|&o| rows.column(o)).collect();
    let is_measured: Vec<Vec<bool>> = chosen.iter().map(|_| (0..n).map(|k| k % 5 != 3).collect()).collect();
    let tc = [1.2, 1.5, 0.4];
    let sigma = [3.0, 2.5, 2.0];
    let point = TrimPoint { state: x0.to_vec(), inputs: t.controls.to_array().to_vec(), hint: lambda };
    let gain_of = |s: [f64; 3]| {
        steady_gain(&sys, &point, &FilterDesign { chosen: &chosen, tc, sigma: &s, r_m: &r_m, dt_s: 0.01 }).unwrap()
    };
    let gain = gain_of(sigma);
    let bias = vec![0.0; chosen.len()];
    let flight = FilteredFlight {
        model: &sys,
        gain: &gain,
        x0: &x0,
        hint0: lambda,
        inputs: &inputs,
        t0_s: 0.0,
        dt_s: 0.01,
        n,
        chosen: &chosen,
        measured: &measured,
        is_measured: &is_measured,
        bias: &bias,
    };
    // The columns' perturbations.
    let zero = vec![0.0; N_STATES];
    let mut dq = zero.clone();
    dq[StateId::Q.index()] = 1.0;
    let mut delayed = inputs.clone();
    delayed.delay_s[2] = 2e-4;
    let eps_n1 = 1e-3 * n1;
    let (m_n1, m_n1_lo) = (with(base, "fuselage.N1", n1 + eps_n1, env), with(base, "fuselage.N1", n1 - eps_n1, env));
    let eps_s = 1e-3 * sigma[0];
    let (g_hi, g_lo) =
        (gain_of([sigma[0] + eps_s, sigma[1], sigma[2]]), gain_of([sigma[0] - eps_s, sigma[1], sigma[2]]));
    let dk = (&g_hi.k - &g_lo.k) / (2.0 * eps_s);
    let col = |column: Column<'static, Uh1hSystem>| FilteredColumn { column, bias: None, gain: None };
    let columns = [
        col(plain(dq, InputChange::None, 1e-3)),
        col(plain(zero.clone(), InputChange::Constant(vec![0.0, 0.0, 0.0, 1.0]), 1e-3)),
        FilteredColumn { column: plain(zero.clone(), InputChange::Perturbed(&delayed), 2e-4), bias: None, gain: None },
        FilteredColumn {
            column: Column { model: Some(&m_n1), ..plain(zero.clone(), InputChange::None, eps_n1) },
            bias: None,
            gain: None,
        },
        FilteredColumn {
            column: Column {
                model: Some(&m_n1),
                lower: Some(&m_n1_lo),
                ..plain(zero.clone(), InputChange::None, 2.0 * eps_n1)
            },
            bias: None,
            gain: None,
        },
        FilteredColumn { column: plain(zero.clone(), InputChange::None, 1e-3), bias: Some(2), gain: None },
        FilteredColumn { column: plain(zero.clone(), InputChange::None, 1e-3), bias: None, gain: Some(dk) },
    ];
    let sens = filtered_sensitivities(&flight, &columns).unwrap();
    assert_eq!(sens.y, fly_filtered(&flight).unwrap(), "the pass flies the filtered prediction itself");
    // Central differences of whole filtered predictions, per column.
    let fly_with = |f: FilteredFlight<Uh1hSystem>| fly_filtered(&f).unwrap();
    let mut bad = Vec::new();
    for j in 0..columns.len() {
        let (hp, hm, h) = match j {
            0 => {
                // (small steps: in hover the filter answers an initial q or a
                // bias strongly, 100 ft/s of airspeed a unit of ay bias, and
                // steps of 1e-4 and 1e-3 were past their linear range, 2-6 %
                // off the tangent)
                let h = 1e-5;
                let (mut xp, mut xm) = (x0, x0);
                xp[StateId::Q.index()] += h;
                xm[StateId::Q.index()] -= h;
                (
                    fly_with(FilteredFlight { x0: &xp, ..flight }),
                    fly_with(FilteredFlight { x0: &xm, ..flight }),
                    2.0 * h,
                )
            }
            1 => {
                let (mut a, mut b) = (inputs.clone(), inputs.clone());
                a.offset[3] = 1e-3;
                b.offset[3] = -1e-3;
                (
                    fly_with(FilteredFlight { inputs: &a, ..flight }),
                    fly_with(FilteredFlight { inputs: &b, ..flight }),
                    2e-3,
                )
            }
            2 => (fly_with(FilteredFlight { inputs: &delayed, ..flight }), fly_filtered(&flight).unwrap(), 2e-4),
            3 | 4 => (
                fly_with(FilteredFlight { model: &m_n1, ..flight }),
                fly_with(FilteredFlight { model: &m_n1_lo, ..flight }),
                2.0 * eps_n1,
            ),
            5 => {
                let (mut bp, mut bm) = (bias.clone(), bias.clone());
                bp[2] = 1e-4;
                bm[2] = -1e-4;
                (
                    fly_with(FilteredFlight { bias: &bp, ..flight }),
                    fly_with(FilteredFlight { bias: &bm, ..flight }),
                    2e-4,
                )
            }
            _ => (
                fly_with(FilteredFlight { gain: &g_hi, ..flight }),
                fly_with(FilteredFlight { gain: &g_lo, ..flight }),
                2.0 * eps_s,
            ),
        };
        for o in 0..chosen.len() {
            let cd: Vec<f64> = hp[o].iter().zip(&hm[o]).map(|(a, b)| (a - b) / h).collect();
            let peak = cd.iter().map(|v| v.abs()).fold(0.0, f64::max);
            let worst = cd.iter().zip(sens.series(j, o)).map(|(a, b)| (a - b).abs()).fold(0.0, f64::max);
            if worst > 0.01 * peak + 1e-9 {
                bad.push(format!(
                    "{}: column {j}, output {:?}: worst error {worst:.3e} of peak {peak:.3e}",
                    req.describe(),
                    channels[o]
                ));
            }
        }
    }
    assert!(bad.is_empty(), "{}", bad.join("\n"));
}
