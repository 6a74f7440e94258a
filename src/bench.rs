//! Measured speed of the hot paths, for `uh1h-fit bench`.  Each figure is the
//! median of several timed batches on one thread.

use std::hint::black_box;
use std::time::Instant;

use serde::Serialize;

use crate::coeffs::Coefficients;
use crate::model::ModelError;
use crate::model::Uh1h;
use crate::sim::{SimOptions, Step, StepInputs, simulate, simulate_outputs};
use crate::state::Axis;
use crate::trim::{TrimError, TrimRequest, trim};

/// Errors of setting a benchmark up.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum BenchError {
    #[error(transparent)]
    Model(#[from] ModelError),
    #[error(transparent)]
    Trim(#[from] TrimError),
}

/// One measured figure.
#[derive(Debug, Clone, Serialize)]
pub struct Figure {
    pub name: String,
    /// Median time of one operation, s.
    pub median_s: f64,
    /// Fastest batch's time per operation, s.
    pub min_s: f64,
    pub operations_per_batch: usize,
    pub batches: usize,
    /// A target, if the figure has one, s.
    pub target_s: Option<f64>,
}

impl Figure {
    pub fn meets_target(&self) -> Option<bool> {
        self.target_s.map(|t| self.median_s <= t)
    }
}

/// Time `op` in `batches` batches of `per_batch` calls.
pub fn measure<F: FnMut()>(name: &str, batches: usize, per_batch: usize, target_s: Option<f64>, mut op: F) -> Figure {
    op(); // warm up
    let mut per_op: Vec<f64> = (0..batches)
        .map(|_| {
            let start = Instant::now();
            for _ in 0..per_batch {
                op();
            }
            start.elapsed().as_secs_f64() / per_batch as f64
        })
        .collect();
    per_op.sort_by(f64::total_cmp);
    Figure {
        name: name.to_string(),
        median_s: per_op[per_op.len() / 2],
        min_s: per_op[0],
        operations_per_batch: per_batch,
        batches,
        target_s,
    }
}

/// The model benchmarks: one evaluation, one 12 s maneuver at 0.01 s.
pub fn model_figures(c: &Coefficients, quick: bool) -> Result<Vec<Figure>, BenchError> {
    let model = Uh1h::from_coeffs(c)?;
    let scale = if quick { 10 } else { 1 };
    let mut figures = Vec::new();
    for (label, req) in [("60 kt", TrimRequest::level(101.27)), ("hover", TrimRequest::hover())] {
        let t = trim(&model, &req)?;
        let lambda = t.evaluation.main_rotor.lambda;
        let env = t.environment;
        let mut x = t.state;
        x.p_rad_s = 0.05;
        x.q_rad_s = -0.03;
        figures.push(measure(&format!("model evaluation ({label})"), 9, 100_000 / scale, None, || {
            let e = model.evaluate(black_box(&x), black_box(&t.controls), &env, black_box(lambda));
            black_box(e.ok());
        }));
        let inputs = StepInputs::hold(t.controls).with_step(Step { axis: Axis::Lateral, amount_in: 1.0, t_s: 1.0 });
        let opts = SimOptions { env, ..SimOptions::default() };
        let mut out = Vec::new();
        figures.push(measure(
            &format!("12 s maneuver, dt 0.01 s, outputs only ({label})"),
            9,
            200 / scale,
            Some(1e-3),
            || {
                let r = simulate_outputs(&model, black_box(&t.state), lambda, &inputs, 0.0, 1200, &opts, &mut out);
                black_box(r.ok());
            },
        ));
        figures.push(measure(
            &format!("12 s maneuver, dt 0.01 s, full trajectory ({label})"),
            9,
            100 / scale,
            None,
            || {
                let r = simulate(&model, black_box(&t.state), lambda, &inputs, 0.0, 1200, &opts);
                black_box(r.ok());
            },
        ));
    }
    let req = TrimRequest::level(101.27);
    figures.push(measure("trim at 60 kt", 9, 20 / scale.min(2), None, || {
        black_box(trim(&model, black_box(&req)).ok());
    }));
    Ok(figures)
}
