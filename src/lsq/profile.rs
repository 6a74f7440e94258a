//! Where a fit's time goes: wall and CPU time and simulations by phase, and the
//! parallel efficiency (CPU time over threads × wall time) of each.
//!
//! The phases are the caller's; a fit's are the screening before the fit (what
//! the record can see), the iterations, split into sensitivities, steps (the
//! trial simulations of the line search), normal equations and noise update,
//! the statistics after the fit, and the outputs (predictions and trajectories
//! at the start and the estimate).  The benchmark prints them; the figures are
//! also in the fit's JSON summary.

use std::time::Instant;

/// CPU time of the whole process (every thread), s.
pub fn process_cpu_s() -> f64 {
    let mut ts = libc::timespec { tv_sec: 0, tv_nsec: 0 };
    // SAFETY: clock_gettime writes one timespec through a valid pointer.
    let rc = unsafe { libc::clock_gettime(libc::CLOCK_PROCESS_CPUTIME_ID, &mut ts) };
    if rc != 0 {
        return f64::NAN;
    }
    ts.tv_sec as f64 + 1e-9 * ts.tv_nsec as f64
}

/// One phase's totals.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct Phase {
    pub name: &'static str,
    pub wall_s: f64,
    pub cpu_s: f64,
    pub simulations: u64,
    /// How many times the phase ran.
    pub count: u64,
}

impl Phase {
    /// A phase measured once as `span`.
    pub fn of(name: &'static str, span: Span) -> Self {
        let (wall_s, cpu_s, simulations) = span;
        Self { name, wall_s, cpu_s, simulations, count: 1 }
    }

    /// CPU time over (threads × wall time): 1 when every thread is busy throughout.
    pub fn efficiency(&self, threads: usize) -> f64 {
        self.cpu_s / (threads.max(1) as f64 * self.wall_s)
    }
}

/// The phases of one fit, in the order they first ran.
#[derive(Debug, Clone, Default, PartialEq, serde::Serialize)]
pub struct Profile {
    pub threads: usize,
    pub phases: Vec<Phase>,
}

impl Profile {
    pub fn new() -> Self {
        Self { threads: rayon::current_num_threads(), phases: Vec::new() }
    }

    /// Add a measured span to its phase.
    pub fn add(&mut self, name: &'static str, span: Span) {
        let (wall_s, cpu_s, simulations) = span;
        match self.phases.iter_mut().find(|p| p.name == name) {
            Some(p) => {
                p.wall_s += wall_s;
                p.cpu_s += cpu_s;
                p.simulations += simulations;
                p.count += 1;
            }
            None => self.phases.push(Phase { name, wall_s, cpu_s, simulations, count: 1 }),
        }
    }

    /// Merge another profile's phases into this one.
    pub fn extend(&mut self, other: &Profile) {
        for p in &other.phases {
            self.add(p.name, (p.wall_s, p.cpu_s, p.simulations));
            if let Some(q) = self.phases.iter_mut().find(|q| q.name == p.name) {
                q.count += p.count - 1;
            }
        }
    }

    pub fn wall_s(&self) -> f64 {
        self.phases.iter().map(|p| p.wall_s).sum()
    }

    pub fn cpu_s(&self) -> f64 {
        self.phases.iter().map(|p| p.cpu_s).sum()
    }

    pub fn simulations(&self) -> u64 {
        self.phases.iter().map(|p| p.simulations).sum()
    }

    /// CPU time over (threads × wall time) of the whole fit.
    pub fn efficiency(&self) -> f64 {
        self.cpu_s() / (self.threads.max(1) as f64 * self.wall_s())
    }
}

/// A span's wall time, CPU time (s) and simulations.
pub type Span = (f64, f64, u64);

/// A running measurement: started now, read by [`Stopwatch::stop`].
#[derive(Debug, Clone, Copy)]
pub struct Stopwatch {
    wall: Instant,
    cpu_s: f64,
    sims: u64,
}

impl Stopwatch {
    /// Start, with the simulation counter's current value.
    pub fn start(simulations: u64) -> Self {
        Self { wall: Instant::now(), cpu_s: process_cpu_s(), sims: simulations }
    }

    /// The span since the start, given the counter's value now.
    pub fn stop(&self, simulations: u64) -> Span {
        (self.wall.elapsed().as_secs_f64(), process_cpu_s() - self.cpu_s, simulations.saturating_sub(self.sims))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn phases_add_up_and_busy_threads_count_as_efficient() {
        let mut p = Profile { threads: 2, phases: Vec::new() };
        p.add("a", (1.0, 2.0, 10));
        p.add("b", (1.0, 1.0, 5));
        p.add("a", (2.0, 4.0, 20));
        assert_eq!(p.phases.len(), 2);
        assert_eq!(p.phases[0].count, 2);
        assert_eq!(p.simulations(), 35);
        assert!((p.phases[0].efficiency(2) - 1.0).abs() < 1e-12);
        assert!((p.efficiency() - 7.0 / 8.0).abs() < 1e-12);
    }

    #[test]
    fn the_process_cpu_clock_advances_with_work() {
        let t0 = process_cpu_s();
        let mut x = 0.0f64;
        for i in 0..2_000_000 {
            x += (i as f64).sqrt();
        }
        assert!(x > 0.0);
        assert!(process_cpu_s() > t0);
    }
}
