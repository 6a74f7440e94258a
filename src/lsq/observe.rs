//! argmin observers of the fit: the iteration history (kept for the report and the
//! Rerun recording), a progress bar, and a log.

use std::sync::{Arc, Mutex};

use argmin::core::observers::Observe;
use argmin::core::{Error, KV, State};
use serde::Serialize;

use super::solver::LmState;

/// A free parameter of a fit, as its observers see it.
#[derive(Debug, Clone, PartialEq)]
pub struct ParamInfo {
    pub label: String,
    pub unit: String,
    /// A model coefficient (the rest are nuisance parameters).
    pub coefficient: bool,
    pub start: f64,
}

/// An observer of a fit: an argmin observer that is told the parameters (in the
/// order of the iterates' vectors) before the first iteration.
pub trait FitObserver: Observe<LmState> + Send {
    fn parameters(&mut self, _params: &[ParamInfo]) {}
}

impl FitObserver for History {}
impl FitObserver for Progress {}
impl FitObserver for Log {}

/// One iteration as the observers saw it.
#[derive(Debug, Clone, Serialize)]
pub struct Iteration {
    /// 0 is the starting point.
    pub iteration: u64,
    pub cost: f64,
    pub lambda: f64,
    pub halvings: u64,
    /// Parameter values (all parameters, in the problem's order).
    pub params: Vec<f64>,
}

fn float(kv: &KV, key: &str) -> f64 {
    kv.get(key).and_then(|v| v.get_float()).unwrap_or(f64::NAN)
}

fn uint(kv: &KV, key: &str) -> u64 {
    kv.get(key).and_then(|v| v.get_uint()).unwrap_or(0)
}

fn flag(kv: &KV, key: &str) -> Option<bool> {
    kv.get(key).and_then(|v| v.get_bool())
}

/// Collects every iteration; cloned handles share the list.
#[derive(Debug, Clone, Default)]
pub struct History(Arc<Mutex<Vec<Iteration>>>);

impl History {
    pub fn take(&self) -> Vec<Iteration> {
        self.0.lock().map(|mut v| std::mem::take(&mut *v)).unwrap_or_default()
    }

    fn push(&self, state: &LmState, kv: &KV, iteration: u64) {
        let params = state.get_param().map(|p| p.iter().copied().collect()).unwrap_or_default();
        if let Ok(mut v) = self.0.lock() {
            v.push(Iteration {
                iteration,
                cost: state.get_cost(),
                lambda: float(kv, "lambda"),
                halvings: uint(kv, "halvings"),
                params,
            });
        }
    }
}

impl Observe<LmState> for History {
    fn observe_init(&mut self, _name: &str, state: &LmState, kv: &KV) -> Result<(), Error> {
        self.push(state, kv, 0);
        Ok(())
    }
    fn observe_iter(&mut self, state: &LmState, kv: &KV) -> Result<(), Error> {
        self.push(state, kv, state.get_iter() + 1);
        Ok(())
    }
}

/// A progress bar on stderr (hidden when stderr is not a terminal).
pub struct Progress {
    bar: indicatif::ProgressBar,
}

impl Progress {
    pub fn new(max_iterations: u64, enabled: bool) -> Self {
        use std::io::IsTerminal;
        let bar = if enabled && std::io::stderr().is_terminal() {
            indicatif::ProgressBar::new(max_iterations)
        } else {
            indicatif::ProgressBar::hidden()
        };
        if let Ok(style) = indicatif::ProgressStyle::with_template("fit {bar:30} iteration {pos}/{len} {msg}") {
            bar.set_style(style);
        }
        Self { bar }
    }
}

impl Observe<LmState> for Progress {
    fn observe_init(&mut self, _name: &str, state: &LmState, _kv: &KV) -> Result<(), Error> {
        self.bar.set_message(format!("cost {:.6e}", state.get_cost()));
        Ok(())
    }
    fn observe_iter(&mut self, state: &LmState, kv: &KV) -> Result<(), Error> {
        self.bar.set_position(state.get_iter() + 1);
        self.bar.set_message(format!("cost {:.6e}  lambda {:.1e}", state.get_cost(), float(kv, "lambda")));
        Ok(())
    }
    fn observe_final(&mut self, _state: &LmState) -> Result<(), Error> {
        self.bar.finish_and_clear();
        Ok(())
    }
}

/// Writes one line per iteration to stderr (`--verbose`).
pub struct Log;

impl Observe<LmState> for Log {
    fn observe_init(&mut self, name: &str, state: &LmState, _kv: &KV) -> Result<(), Error> {
        eprintln!("fit: {name}, starting cost {:.6e}", state.get_cost());
        Ok(())
    }
    fn observe_iter(&mut self, state: &LmState, kv: &KV) -> Result<(), Error> {
        eprintln!(
            "fit: iteration {:>2}  cost {:.6e}  lambda {:.1e}  halvings {}  held at bounds {}  rel. cost change {:.2e}  \
             step {:.2} s.e.  sensitivities {}{}",
            state.get_iter() + 1,
            state.get_cost(),
            float(kv, "lambda"),
            uint(kv, "halvings"),
            uint(kv, "held_at_bounds"),
            float(kv, "relative_cost_change"),
            float(kv, "max_relative_step"),
            if flag(kv, "fresh_sensitivities") == Some(false) { "updated" } else { "fresh" },
            if flag(kv, "weights_updated") == Some(true) { "  weights re-estimated" } else { "" },
        );
        Ok(())
    }
    fn observe_final(&mut self, state: &LmState) -> Result<(), Error> {
        eprintln!("fit: {}", state.get_termination_reason().map(|r| r.text().to_string()).unwrap_or_default());
        Ok(())
    }
}

/// Lets argmin hold a boxed observer.
impl Observe<LmState> for Box<dyn FitObserver> {
    fn observe_init(&mut self, name: &str, state: &LmState, kv: &KV) -> Result<(), Error> {
        (**self).observe_init(name, state, kv)
    }
    fn observe_iter(&mut self, state: &LmState, kv: &KV) -> Result<(), Error> {
        (**self).observe_iter(state, kv)
    }
    fn observe_final(&mut self, state: &LmState) -> Result<(), Error> {
        (**self).observe_final(state)
    }
}
