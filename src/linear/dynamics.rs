//! A linear model at one parameter set and flight condition: its matrices
//! evaluated, ẋ = A x + B u + b_x, y = C x + D u.
//!
//! The model's signals are in the units their names carry (`az_m_s2` in
//! m/s²); the record holds the convention's channels in the house's English
//! units (ft/s²), so the inputs and outputs are converted here, once, at the
//! model's edge.

use nalgebra::{DMatrix, DVector};

use super::file::{Entry, Form, ModelFile};
use crate::record::channels::Channel;
use crate::system::{Dynamics, Fault, Signal, Signals};

/// A linear model's matrices, evaluated.
#[derive(Debug, Clone)]
pub struct LinearDynamics {
    signals: Signals,
    pub a: DMatrix<f64>,
    pub b: DMatrix<f64>,
    pub bias_x: DVector<f64>,
    pub c: DMatrix<f64>,
    pub d: DMatrix<f64>,
    propagated: Vec<usize>,
    delays_s: Option<Vec<f64>>,
    /// [A B] and [C D] row major, B and D per model input (the record's
    /// units converted in): the hot loop's copies.
    ab: Vec<f64>,
    cd: Vec<f64>,
    /// The magnitude of A's fastest eigenvalue, rad/s (the integrator's step
    /// check; computed once, not at every flight).
    fastest_rad_s: f64,
}

impl LinearDynamics {
    /// The matrices of `file` at the slot values `slots` (its parameters,
    /// its constants, the condition's constants), with the inputs' delays
    /// `delays_s` where the dynamics carry them.
    pub fn new(file: &ModelFile, slots: &[f64], delays_s: Option<Vec<f64>>) -> Result<LinearDynamics, Fault> {
        let (n, m, p) = (file.states.len(), file.inputs.len(), file.outputs.len());
        let mut a = DMatrix::zeros(n, n);
        let mut b = DMatrix::zeros(n, m);
        let mut bias_x: DVector<f64> = DVector::zeros(n);
        let mut c = DMatrix::zeros(p, n);
        let mut d = DMatrix::zeros(p, m);
        match (&file.form, &file.transfer_function) {
            (Form::TransferFunction, Some(tf)) => {
                // Controllable canonical form of N(s)/D(s), D monic.
                let den: Vec<f64> = tf.denominator.iter().map(|e| e.eval(slots)).collect();
                let lead = den[0];
                if !(lead.is_finite() && lead != 0.0) {
                    return Err(Fault::message(format!(
                        "model {}: the denominator's leading coefficient is {lead}",
                        file.origin
                    )));
                }
                let den: Vec<f64> = den.iter().map(|v| v / lead).collect();
                let mut num: Vec<f64> = vec![0.0; n + 1 - tf.numerator.len()];
                num.extend(tf.numerator.iter().map(|e| e.eval(slots) / lead));
                for i in 0..n.saturating_sub(1) {
                    a[(i, i + 1)] = 1.0;
                }
                for j in 0..n {
                    a[(n - 1, j)] = -den[n - j];
                }
                b[(n - 1, 0)] = 1.0;
                d[(0, 0)] = num[0];
                for j in 0..n {
                    c[(0, j)] = num[n - j] - num[0] * den[n - j];
                }
            }
            _ => {
                let ss = &file.state_space;
                let fill = |mat: &mut DMatrix<f64>, entries: &[Entry]| {
                    for e in entries {
                        mat[(e.row, e.col)] += e.expr.eval(slots);
                    }
                };
                fill(&mut a, &ss.a);
                fill(&mut b, &ss.b);
                fill(&mut c, &ss.c);
                fill(&mut d, &ss.d);
                for e in &ss.bias_x {
                    bias_x[e.row] += e.expr.eval(slots);
                }
            }
        }
        for (what, mat) in [("A", &a), ("B", &b), ("C", &c), ("D", &d)] {
            if let Some(k) = mat.iter().position(|v| !v.is_finite()) {
                let (i, j) = (k % mat.nrows(), k / mat.nrows());
                return Err(Fault::message(format!(
                    "model {}: entry ({}, {}) of {what} is {} at this flight condition (a division by a zero \
                     airspeed?)",
                    file.origin,
                    i + 1,
                    j + 1,
                    mat[(i, j)]
                )));
            }
        }
        if bias_x.iter().any(|v| !v.is_finite()) {
            return Err(Fault::message(format!("model {}: a state equation's bias is not finite", file.origin)));
        }
        // (an attitude angle is the convention's: the bandwidth criteria read
        // the attitude responses, not an incidence's)
        let signal = |name: &str| Signal {
            name: std::borrow::Cow::Owned(name.to_string()),
            angle: matches!(Channel::from_name(name), Some(Channel::Phi | Channel::Theta | Channel::Psi)),
        };
        let signals = Signals {
            states: file.states.iter().map(|s| signal(s)).collect(),
            inputs: file.inputs.iter().map(|c| signal(c.name())).collect(),
            outputs: file.outputs.iter().map(|c| signal(c.name())).collect(),
            disturbances: Vec::new(),
        };
        let input_scale: Vec<f64> = file.inputs.iter().map(|c| c.record_per_model()).collect();
        let output_scale: Vec<f64> = file.outputs.iter().map(|c| c.record_per_model()).collect();
        let row = |x: &DMatrix<f64>, u: &DMatrix<f64>, i: usize, out: f64| -> Vec<f64> {
            let mut r: Vec<f64> = (0..n).map(|j| x[(i, j)] / out).collect();
            r.extend((0..m).map(|k| u[(i, k)] * input_scale[k] / out));
            r
        };
        let ab: Vec<f64> = (0..n).flat_map(|i| row(&a, &b, i, 1.0)).collect();
        let cd: Vec<f64> = (0..p).flat_map(|o| row(&c, &d, o, output_scale[o])).collect();
        let fastest_rad_s = a.clone().complex_eigenvalues().iter().map(|l| l.norm()).fold(0.0, f64::max);
        Ok(LinearDynamics {
            signals,
            a,
            b,
            bias_x,
            c,
            d,
            propagated: (0..n).collect(),
            delays_s,
            ab,
            cd,
            fastest_rad_s,
        })
    }
}

/// Σ aᵢ bᵢ.
#[inline]
fn dot(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(x, y)| x * y).sum()
}

impl Dynamics for LinearDynamics {
    fn signals(&self) -> &Signals {
        &self.signals
    }

    fn evaluate(
        &self,
        x: &[f64],
        u: &[f64],
        w: &[f64],
        hint: f64,
        xdot: &mut [f64],
        y: &mut [f64],
    ) -> Result<f64, Fault> {
        self.derivative(x, u, w, hint, xdot)?;
        let width = x.len() + u.len();
        for (yo, row) in y.iter_mut().zip(self.cd.chunks_exact(width)) {
            let (rx, ru) = row.split_at(x.len());
            *yo = dot(rx, x) + dot(ru, u);
        }
        Ok(hint)
    }

    fn derivative(&self, x: &[f64], u: &[f64], _w: &[f64], hint: f64, xdot: &mut [f64]) -> Result<f64, Fault> {
        let width = x.len() + u.len();
        for ((xd, row), b) in xdot.iter_mut().zip(self.ab.chunks_exact(width)).zip(self.bias_x.iter()) {
            let (rx, ru) = row.split_at(x.len());
            *xd = b + dot(rx, x) + dot(ru, u);
        }
        Ok(hint)
    }

    fn state_step(&self, i: usize) -> f64 {
        // (the model is linear: the step changes nothing but the rounding)
        let name = &self.signals.states[i].name;
        if name.ends_with("_m_s") || name.ends_with("_ft_s") { 1e-3 } else { 1e-5 }
    }

    fn input_step(&self, k: usize) -> f64 {
        let name = &self.signals.inputs[k].name;
        if name.ends_with("_in") { 1e-3 } else { 1e-5 }
    }

    fn disturbance_step(&self, _k: usize) -> f64 {
        1e-2
    }

    fn propagated(&self) -> &[usize] {
        &self.propagated
    }

    fn filtered(&self) -> &[usize] {
        &self.propagated
    }

    fn input_delay_s(&self) -> Option<&[f64]> {
        self.delays_s.as_deref()
    }

    fn check_step(&self, dt_s: f64) -> Result<(), String> {
        // The fastest mode the integrator must follow: |λ| dt beyond ~2.5
        // leaves the fourth-order Runge-Kutta's region of stability.
        let fastest = self.fastest_rad_s;
        if fastest * dt_s > 2.5 {
            return Err(format!(
                "the model's fastest mode ({fastest:.1} rad/s) is too fast for a time step of {dt_s} s"
            ));
        }
        Ok(())
    }
}

impl LinearDynamics {
    /// The record channel of output `o`.
    pub fn output_channel(&self, o: usize) -> Option<Channel> {
        Channel::of_name(&self.signals.outputs[o].name)
    }
}
