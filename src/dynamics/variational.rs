//! Forward sensitivities of a simulation by the variational equations.
//!
//! A fit needs dy/dθ, the change of every output sample with every parameter θ
//! that moves a maneuver: its initial state, its flown inputs (offsets, time
//! delays) and the model's coefficients.  Finite differences fly one perturbed
//! simulation per parameter.  Here one pass flies the nominal simulation and, beside
//! it, the sensitivities S = dx/dθ (one column per parameter) of the linearised
//! flight,
//!
//! ```text
//! dS/dt = A(t) S + B(t) du/dθ(t) + ∂f/∂θ,     S(t0) = dx0/dθ,
//! dy/dθ = C(t) S + D(t) du/dθ(t) + ∂g/∂θ,
//! ```
//!
//! with A = ∂f/∂x, B = ∂f/∂u, C = ∂g/∂x, D = ∂g/∂u of the model's derivative f and
//! output g ([`Dynamics`]) along the nominal trajectory.  The nominal flight is
//! flown first and kept.  A, B, C, D come from forward differences of the model
//! (a hundredth of its central steps, [`FORWARD_STEP_FRACTION`], from the
//! nominal evaluation) at every [`Dynamics::refresh_steps`]-th sample, sooner
//! where an input has moved by its span ([`Dynamics::input_span`], an input's
//! edge); over each interval S is advanced with the mean of the two ends' A and
//! B, by the same RK4 the simulation uses applied to the linear system with its
//! matrices held: S ← M S + P₀ du₀ + Pₘ duₘ + P₁ du₁ + Q ∂f/∂θ, with M = I + hA +
//! (hA)²/2 + (hA)³/6 + (hA)⁴/24 and the input terms of the stages at t, t + h/2
//! and t + h; C and D are interpolated linearly.  The coefficients' forcing
//! (∂f/∂θ, ∂g/∂θ) comes from the models at θ + ε (and θ − ε for a central
//! difference), which the caller builds.  Where it follows the flown inputs
//! from sample to sample it is evaluated at every sample: a lag constant's is
//! the lag's error, which the sensor noise on the controls moves (held, the
//! UH-1H's were 2-5 % off).  The others' depends on the state alone and is
//! interpolated between the interval's ends, as C is.  Which is which is
//! measured at the first sample, by moving every input by its span: a column
//! whose forcing moves by more than 1e-3 of its size is evaluated at every
//! sample.
//!
//! A refresh costs one model evaluation per propagated state and input, and
//! one per coefficient column (two, centred); a sample one per
//! input-following coefficient column and a matrix of the propagated states
//! times the columns.  Only the states that move the derivative or the
//! outputs ([`Dynamics::propagated`]) are evaluated and propagated.

use super::sim::{InputSource, SampledInputs, SimError, SimOptions, run};
use crate::system::{Dynamics, FORWARD_STEP_FRACTION, Rows};

/// How a parameter moves the flown inputs.
#[derive(Debug, Clone)]
pub enum InputChange<'a> {
    /// Not at all (an initial condition).
    None,
    /// By the same amount at every time, per unit of the parameter (an input
    /// offset; a coefficient that moves the trim inputs the inputs are flown
    /// about), one value per input.
    Constant(Vec<f64>),
    /// As these inputs, flown at the parameter's value plus the column's `eps`,
    /// differ from the nominal ones (a time delay).
    Perturbed(&'a SampledInputs),
}

/// One parameter's column of the sensitivities.
#[derive(Debug, Clone)]
pub struct Column<'a, D: ?Sized> {
    /// dx0/dθ, per unit of the parameter, one value per state.
    pub dx0: Vec<f64>,
    /// How the parameter moves the flown inputs.
    pub inputs: InputChange<'a>,
    /// When the parameter is one of the model's coefficients, the model at the
    /// parameter's value plus `eps` (negative: a backward difference, at an
    /// upper bound).
    pub model: Option<&'a D>,
    /// The model its forcing is differenced to, when not the nominal one (a
    /// central difference): then `eps` is the span from `lower` to `model`.
    pub lower: Option<&'a D>,
    /// The parameter's step behind `inputs` and `model` (signed, non-zero).
    pub eps: f64,
}

/// A simulation's outputs and their sensitivities.
#[derive(Debug, Clone)]
pub struct Sensitivities {
    /// The nominal output rows, one per sample.
    pub outputs: Rows,
    /// dy/dθ of the chosen outputs as time series: `[column][output][sample]`,
    /// flat.
    dy: Vec<f64>,
    pub n_columns: usize,
    /// The chosen outputs (indices into an output row).
    pub chosen: Vec<usize>,
}

impl Sensitivities {
    /// d(chosen output `o`)/d(column `c`), one value per sample.
    #[inline]
    pub fn series(&self, c: usize, o: usize) -> &[f64] {
        let n = self.outputs.len();
        let start = (c * self.chosen.len() + o) * n;
        &self.dy[start..start + n]
    }

    /// d(chosen output `o`)/d(column `c`) at sample `k`.
    #[inline]
    pub fn at(&self, k: usize, c: usize, o: usize) -> f64 {
        self.series(c, o)[k]
    }
}

/// A model's derivative and outputs at one point (full length), and the
/// forward differences of them, into Jacobian columns of the propagated states
/// and the chosen outputs.
pub(crate) struct Differencer<'a, D: ?Sized> {
    pub(crate) model: &'a D,
    pub(crate) feed: &'a [usize],
    pub(crate) chosen: &'a [usize],
    xdot: Vec<f64>,
    y: Vec<f64>,
    xs: Vec<f64>,
    us: Vec<f64>,
    ws: Vec<f64>,
}

impl<'a, D: Dynamics + ?Sized> Differencer<'a, D> {
    pub(crate) fn new(model: &'a D, feed: &'a [usize], chosen: &'a [usize]) -> Self {
        let sig = model.signals();
        Self {
            model,
            feed,
            chosen,
            xdot: vec![0.0; sig.states.len()],
            y: vec![0.0; sig.outputs.len()],
            xs: Vec::with_capacity(sig.states.len()),
            us: Vec::with_capacity(sig.inputs.len()),
            ws: Vec::with_capacity(sig.disturbances.len()),
        }
    }

    /// Evaluate `m` at (x, u, w) from `hint` into the differencer's buffers.
    #[inline]
    fn eval(&mut self, m: &D, x: &[f64], u: &[f64], w: &[f64], hint: f64) -> Result<(), crate::system::Fault> {
        m.evaluate(x, u, w, hint, &mut self.xdot, &mut self.y).map(|_| ())
    }

    /// Column `j` of the N-row state block `f` (column-major, N = feed) and of
    /// the chosen-output block `g` (no × columns): the last evaluation less
    /// the `base` (derivative, outputs), over `h`.
    #[inline]
    fn fill(&self, f: &mut [f64], g: &mut [f64], j: usize, base: (&[f64], &[f64]), h: f64) {
        let (n, no) = (self.feed.len(), self.chosen.len());
        for (ir, &i) in self.feed.iter().enumerate() {
            f[j * n + ir] = (self.xdot[i] - base.0[i]) / h;
        }
        for (oi, &o) in self.chosen.iter().enumerate() {
            g[j * no + oi] = (self.y[o] - base.1[o]) / h;
        }
    }

    /// ∂(f, g)/∂x of the propagated states into `a` (N × N) and `c` (no × N),
    /// by forward differences from `base` at (x, u, w).
    // Arguments: a hot inner routine over borrowed slices and buffers; a struct would be built per call.
    #[allow(clippy::too_many_arguments)]
    pub(crate) fn states(
        &mut self,
        x: &[f64],
        u: &[f64],
        w: &[f64],
        hint: f64,
        base: (&[f64], &[f64]),
        a: &mut [f64],
        c: &mut [f64],
    ) -> Result<(), crate::system::Fault> {
        let mut xs = std::mem::take(&mut self.xs);
        for (jr, &j) in self.feed.iter().enumerate() {
            let h = FORWARD_STEP_FRACTION * self.model.state_step(j);
            xs.clear();
            xs.extend_from_slice(x);
            xs[j] += h;
            let r = self.eval(self.model, &xs, u, w, hint);
            if let Err(e) = r {
                self.xs = xs;
                return Err(e);
            }
            self.fill(a, c, jr, base, h);
        }
        self.xs = xs;
        Ok(())
    }

    /// ∂(f, g)/∂u into `b` (N × inputs) and `d` (no × inputs).
    // Arguments: a hot inner routine over borrowed slices and buffers; a struct would be built per call.
    #[allow(clippy::too_many_arguments)]
    pub(crate) fn inputs(
        &mut self,
        x: &[f64],
        u: &[f64],
        w: &[f64],
        hint: f64,
        base: (&[f64], &[f64]),
        b: &mut [f64],
        d: &mut [f64],
    ) -> Result<(), crate::system::Fault> {
        let mut us = std::mem::take(&mut self.us);
        for k in 0..u.len() {
            let h = self.model.forward_input_step(k);
            us.clear();
            us.extend_from_slice(u);
            us[k] += h;
            let r = self.eval(self.model, x, &us, w, hint);
            if let Err(e) = r {
                self.us = us;
                return Err(e);
            }
            self.fill(b, d, k, base, h);
        }
        self.us = us;
        Ok(())
    }

    /// ∂(f, g)/∂w into `bg` (N × disturbances) and `dg` (no × disturbances).
    // Arguments: a hot inner routine over borrowed slices and buffers; a struct would be built per call.
    #[allow(clippy::too_many_arguments)]
    pub(crate) fn disturbances(
        &mut self,
        x: &[f64],
        u: &[f64],
        w: &[f64],
        hint: f64,
        base: (&[f64], &[f64]),
        bg: &mut [f64],
        dg: &mut [f64],
    ) -> Result<(), crate::system::Fault> {
        let mut ws = std::mem::take(&mut self.ws);
        for k in 0..w.len() {
            let h = FORWARD_STEP_FRACTION * self.model.disturbance_step(k);
            ws.clear();
            ws.extend_from_slice(w);
            ws[k] += h;
            let r = self.eval(self.model, x, u, &ws, hint);
            if let Err(e) = r {
                self.ws = ws;
                return Err(e);
            }
            self.fill(bg, dg, k, base, h);
        }
        self.ws = ws;
        Ok(())
    }

    /// The coefficients' forcing at (x, u, w) into `f` (∂f/∂θ, N × columns)
    /// and `g` (∂g/∂θ, no × columns) from the models at θ + ε, of the columns
    /// `which` selects (the others' are left as they are): from the lower
    /// model where a column has one, else from `base`.
    // Arguments: a hot inner routine over borrowed slices and buffers; a struct would be built per call.
    #[allow(clippy::too_many_arguments)]
    pub(crate) fn forcing(
        &mut self,
        x: &[f64],
        u: &[f64],
        w: &[f64],
        hint: f64,
        base: (&[f64], &[f64]),
        models: &[(&D, Option<&D>, f64)],
        which: &[bool],
        f: &mut [f64],
        g: &mut [f64],
    ) -> Result<(), crate::system::Fault> {
        let (n, no) = (self.feed.len(), self.chosen.len());
        let (mut lower_f, mut lower_y) = (Vec::new(), Vec::new());
        for (j, (mj, lower, eps)) in models.iter().enumerate().filter(|(j, _)| which[*j]) {
            let (f0, g0): (&[f64], &[f64]) = match lower {
                Some(ml) => {
                    self.eval(ml, x, u, w, hint)?;
                    lower_f.clone_from(&self.xdot);
                    lower_y.clone_from(&self.y);
                    (&lower_f, &lower_y)
                }
                None => base,
            };
            self.eval(mj, x, u, w, hint)?;
            for (ir, &i) in self.feed.iter().enumerate() {
                f[j * n + ir] = (self.xdot[i] - f0[i]) / eps;
            }
            for (oi, &o) in self.chosen.iter().enumerate() {
                g[j * no + oi] = (self.y[o] - g0[o]) / eps;
            }
        }
        Ok(())
    }
}

/// The model's Jacobians at one sample of the nominal flight, column-major.
struct Jacobians {
    /// ∂f/∂x (N × N) and ∂f/∂u (N × inputs) of the propagated states.
    a: Vec<f64>,
    b: Vec<f64>,
    /// ∂g/∂x and ∂g/∂u of the chosen outputs.
    c: Vec<f64>,
    d: Vec<f64>,
}

/// The discrete propagators of RK4 over one step of `h` on the linear system
/// dS/dt = A S + B du/dθ + F with its matrices held,
/// S₁ = M S₀ + P₀ du₀ + Pₘ duₘ + P₁ du₁ + Q F, with the input changes at t,
/// t + h/2 and t + h; all column-major, N × N or N × inputs.
pub(crate) struct Propagator {
    pub(crate) m: Vec<f64>,
    pub(crate) p0: Vec<f64>,
    pub(crate) pm: Vec<f64>,
    pub(crate) p1: Vec<f64>,
    pub(crate) q: Vec<f64>,
    /// The powers of hA and the stages' sums, kept from one step to the next.
    work: [Vec<f64>; 6],
    n: usize,
}

impl Propagator {
    /// A propagator of N = `n` states and `nu` inputs (zero until
    /// [`Propagator::update`]).
    pub(crate) fn new(n: usize, nu: usize) -> Self {
        let z = |len: usize| vec![0.0; len];
        Self {
            m: z(n * n),
            p0: z(n * nu),
            pm: z(n * nu),
            p1: z(n * nu),
            q: z(n * n),
            work: std::array::from_fn(|_| z(n * n)),
            n,
        }
    }

    /// The propagators of A (N × N) and B (N × inputs), column-major, over `h`.
    pub(crate) fn update(&mut self, a: &[f64], b: &[f64], h: f64) {
        let n = self.n;
        // RK4's stages with A held: S₁ = M S₀ + h/6 (N₀ G₀ + Nₘ Gₘ + G₁), where G is
        // the forcing at t, t + h/2 and t + h.
        let [ha, ha2, ha3, ha4, n0, nm] = &mut self.work;
        for (x, &v) in ha.iter_mut().zip(a) {
            *x = v * h;
        }
        mul_small(ha2, ha, n, ha, n, None);
        mul_small(ha3, ha2, n, ha, n, None);
        mul_small(ha4, ha2, n, ha2, n, None);
        let (sixth, twenty_fourth) = (1.0 / 6.0, 1.0 / 24.0);
        let s6 = h / 6.0;
        for j in 0..n {
            for i in 0..n {
                let e = j * n + i;
                let id = if i == j { 1.0 } else { 0.0 };
                self.m[e] = id + ha[e] + ha2[e] * 0.5 + ha3[e] * sixth + ha4[e] * twenty_fourth;
                n0[e] = id + ha[e] + ha2[e] * 0.5 + ha3[e] * 0.25;
                nm[e] = id * 4.0 + ha[e] * 2.0 + ha2[e] * 0.5;
                self.q[e] = (n0[e] + nm[e] + id) * s6;
            }
        }
        mul_small(&mut self.p0, n0, n, b, n, None);
        mul_small(&mut self.pm, nm, n, b, n, None);
        for v in self.p0.iter_mut().chain(self.pm.iter_mut()) {
            *v *= s6;
        }
        for (x, &v) in self.p1.iter_mut().zip(b) {
            *x = v * s6;
        }
    }
}

/// `out += p · du`, p (rows × du.len()) column-major: each row's sum taken
/// column by column, as a matrix-vector product sums it.
#[inline]
pub(crate) fn add_product(out: &mut [f64], p: &[f64], du: &[f64]) {
    let rows = out.len();
    if let Ok(d) = <&[f64; 4]>::try_from(du)
        && p.len() >= 4 * rows
    {
        // (four inputs, the pilot's controls: each column sliced once, so that
        // the rows' sums run without bounds checks)
        let (c0, rest) = p.split_at(rows);
        let (c1, rest) = rest.split_at(rows);
        let (c2, c3) = rest.split_at(rows);
        for ((((o, &a), &b), &c), &e) in out.iter_mut().zip(c0).zip(c1).zip(c2).zip(c3) {
            *o += a * d[0] + b * d[1] + c * d[2] + e * d[3];
        }
        return;
    }
    for (i, o) in out.iter_mut().enumerate() {
        let mut a = 0.0;
        for (k, &dk) in du.iter().enumerate() {
            let x = p[k * rows + i] * dk;
            a = if k == 0 { x } else { a + x };
        }
        *o += a;
    }
}

/// `out = p · du`, as [`add_product`] sums it.
#[inline]
pub(crate) fn product(out: &mut [f64], p: &[f64], du: &[f64]) {
    out.fill(0.0);
    add_product(out, p, du);
}

/// How perturbed inputs `p` at `t` differ from the nominal inputs `u` there,
/// per unit of the step `eps`, into `out` (`scratch` holds the perturbed ones).
#[inline]
fn input_change(p: &SampledInputs, eps: f64, t: f64, u: &[f64], scratch: &mut [f64], out: &mut [f64]) {
    p.inputs_at(t, scratch);
    for ((o, a), b) in out.iter_mut().zip(scratch.iter()).zip(u) {
        *o = (a - b) / eps;
    }
}

/// Fly `inputs` from `x0` (as [`super::sim::simulate_outputs`] does) and, beside
/// the flight, the sensitivities of the `chosen` outputs to each of `columns`.
///
/// The model's Jacobians are evaluated every `refresh_steps` samples of the
/// nominal flight (sooner where an input moves by more than its span: an
/// input's edge), and at its last; over each interval between two such samples
/// the sensitivities are propagated with the mean of the two (second order in
/// the interval), the coefficients' forcing ∂f/∂θ and the outputs' Jacobians
/// are interpolated linearly.
// Arguments: a hot inner routine over borrowed slices and buffers; a struct would be built per call.
#[allow(clippy::too_many_arguments)]
pub fn simulate_sensitivities<D: Dynamics + ?Sized>(
    model: &D,
    x0: &[f64],
    hint0: f64,
    inputs: &SampledInputs,
    t0_s: f64,
    n_steps: usize,
    opts: &SimOptions,
    columns: &[Column<D>],
    chosen: &[usize],
    refresh_steps: usize,
) -> Result<Sensitivities, SimError> {
    if model.input_delay_s().is_some_and(|d| d.iter().any(|v| *v != 0.0)) {
        // (a fit flies a model's delays as its input delays, whose columns
        // move the sampled inputs)
        return Err(SimError::Setup(
            "the variational pass flies input delays in the sampled inputs, not the model".into(),
        ));
    }
    let sig = model.signals();
    let (ns, nu, ny) = (sig.states.len(), sig.inputs.len(), sig.outputs.len());
    if let Some(&bad) = chosen.iter().find(|&&o| o >= ny) {
        return Err(SimError::Setup(format!("output index {bad} beyond the {ny} outputs")));
    }
    if let Some(c) = columns.iter().find(|c| !(c.eps != 0.0 && c.eps.is_finite())) {
        return Err(SimError::Setup(format!("sensitivity column with step {}", c.eps)));
    }
    if let Some(c) = columns.iter().find(|c| c.dx0.len() != ns) {
        return Err(SimError::Setup(format!("a column's initial state of {} values for {ns} states", c.dx0.len())));
    }
    if inputs.width() != nu {
        return Err(SimError::Setup(format!("inputs of {} values for a model of {nu} inputs", inputs.width())));
    }
    let pass = Pass { model, feed: model.propagated(), inputs, opts, columns, chosen, refresh: refresh_steps.max(1) };
    pass.run(x0, hint0, t0_s, n_steps)
}

/// One variational pass: what [`simulate_sensitivities`] is given.
struct Pass<'a, D: ?Sized> {
    model: &'a D,
    feed: &'a [usize],
    inputs: &'a SampledInputs,
    opts: &'a SimOptions,
    columns: &'a [Column<'a, D>],
    chosen: &'a [usize],
    refresh: usize,
}

/// The nominal flight, as the pass keeps it: at each sample the time, the
/// state, the inputs, the hint, the derivative and the outputs.
struct Nominal {
    t_s: Vec<f64>,
    x: Rows,
    u: Rows,
    hint: Vec<f64>,
    xdot: Rows,
}

/// One sample of [`Nominal`].
struct At<'a> {
    t_s: f64,
    x: &'a [f64],
    u: &'a [f64],
    hint: f64,
    xdot: &'a [f64],
    y: &'a [f64],
}

impl<D: Dynamics + ?Sized> Pass<'_, D> {
    /// The pass: the nominal flight, then the sensitivities interval by
    /// interval.  (One function: the interval's propagation shares a dozen
    /// buffers allocated once.)
    #[allow(clippy::too_many_lines)]
    fn run(&self, x0: &[f64], hint0: f64, t0_s: f64, n_steps: usize) -> Result<Sensitivities, SimError> {
        let (model, feed, chosen, columns) = (self.model, self.feed, self.chosen, self.columns);
        let n_f = feed.len();
        let nu = model.signals().inputs.len();
        let nc = columns.len();
        let no = chosen.len();
        // The nominal flight, kept.
        let sig = model.signals();
        let mut out = Rows::with_capacity(sig.outputs.len(), n_steps + 1);
        let mut nominal = Nominal {
            t_s: Vec::with_capacity(n_steps + 1),
            x: Rows::with_capacity(sig.states.len(), n_steps + 1),
            u: Rows::with_capacity(nu, n_steps + 1),
            hint: Vec::with_capacity(n_steps + 1),
            xdot: Rows::with_capacity(sig.states.len(), n_steps + 1),
        };
        run(model, x0, hint0, self.inputs, t0_s, n_steps, self.opts, |s| {
            out.push(s.y);
            nominal.t_s.push(s.t_s);
            nominal.x.push(s.x);
            nominal.u.push(s.u);
            nominal.hint.push(s.hint);
            nominal.xdot.push(s.xdot);
        })?;
        let at = |i: usize| At {
            t_s: nominal.t_s[i],
            x: nominal.x.row(i),
            u: nominal.u.row(i),
            hint: nominal.hint[i],
            xdot: nominal.xdot.row(i),
            y: out.row(i),
        };
        let mut diff = Differencer::new(model, feed, chosen);
        let model_err = |t_s: f64| move |source| SimError::Model { t_s, source };
        let jacobians_at = |diff: &mut Differencer<D>, i: usize| -> Result<Jacobians, SimError> {
            let p = at(i);
            let base = (p.xdot, p.y);
            let mut j = Jacobians {
                a: vec![0.0; n_f * n_f],
                b: vec![0.0; n_f * nu],
                c: vec![0.0; no * n_f],
                d: vec![0.0; no * nu],
            };
            diff.states(p.x, p.u, &[], p.hint, base, &mut j.a, &mut j.c).map_err(model_err(p.t_s))?;
            diff.inputs(p.x, p.u, &[], p.hint, base, &mut j.b, &mut j.d).map_err(model_err(p.t_s))?;
            Ok(j)
        };
        // The columns of model coefficients, and their forcing at this sample and the next.
        let model_cols: Vec<usize> = (0..nc).filter(|&j| columns[j].model.is_some()).collect();
        let models: Vec<(&D, Option<&D>, f64)> =
            columns.iter().filter_map(|c| c.model.map(|m| (m, c.lower, c.eps))).collect();
        let nmod = models.len();
        let all = vec![true; nmod];
        let forcing_at = |diff: &mut Differencer<D>,
                          i: usize,
                          which: &[bool],
                          f: &mut [f64],
                          g: &mut [f64]|
         -> Result<(), SimError> {
            let p = at(i);
            diff.forcing(p.x, p.u, &[], p.hint, (p.xdot, p.y), &models, which, f, g).map_err(model_err(p.t_s))
        };
        // Column-major buffers, allocated once: the coefficients' forcing at the
        // interval's ends, at this sample and the next (states, outputs), its mean's
        // effect on a step.
        let (mut fe0, mut ge0) = (vec![0.0; n_f * nmod], vec![0.0; no * nmod]);
        let (mut fe1, mut ge1) = (fe0.clone(), ge0.clone());
        forcing_at(&mut diff, 0, &all, &mut fe0, &mut ge0)?;
        let (mut f_here, mut g_here) = (fe0.clone(), ge0.clone());
        let (mut f_next, mut g_next) = (fe0.clone(), ge0.clone());
        let mut f_mid = fe0.clone();
        let mut qf = fe0.clone();
        // The coefficients whose forcing follows the flown inputs from sample to
        // sample: a lag constant's, which is the lag's error, moved by the sensor
        // noise on the controls.  Those are evaluated at every sample; the
        // others' forcing depends on the state alone, which moves smoothly, and
        // is interpolated between the interval's ends, as the Jacobians are.
        // Told apart at the first sample by flying it with every input moved by
        // its span: at trim a lag's forcing is zero, and moves.
        let rough: Vec<bool> = if nmod == 0 {
            Vec::new()
        } else {
            let p = at(0);
            let shifted: Vec<f64> = p.u.iter().enumerate().map(|(k, v)| v + model.input_span(k)).collect();
            let (mut fs, mut gs) = (fe0.clone(), ge0.clone());
            // (the derivative and outputs at the shifted inputs, as the nominal
            // the differences are taken from)
            let (mut xdot_s, mut y_s) = (vec![0.0; sig.states.len()], vec![0.0; sig.outputs.len()]);
            model.evaluate(p.x, &shifted, &[], p.hint, &mut xdot_s, &mut y_s).map_err(model_err(p.t_s))?;
            diff.forcing(p.x, &shifted, &[], p.hint, (&xdot_s, &y_s), &models, &all, &mut fs, &mut gs)
                .map_err(model_err(p.t_s))?;
            (0..nmod)
                .map(|j| {
                    let cols = [
                        (&fe0[j * n_f..(j + 1) * n_f], &fs[j * n_f..(j + 1) * n_f]),
                        (&ge0[j * no..(j + 1) * no], &gs[j * no..(j + 1) * no]),
                    ];
                    let scale =
                        cols.iter().flat_map(|(a, b)| a.iter().chain(b.iter())).fold(0.0f64, |m, v| m.max(v.abs()));
                    let moved = cols
                        .iter()
                        .flat_map(|(a, b)| a.iter().zip(b.iter()))
                        .fold(0.0f64, |m, (a, b)| m.max((a - b).abs()));
                    moved > 1e-3 * scale
                })
                .collect()
        };
        let any_rough = rough.iter().any(|r| *r);
        let h = self.opts.dt_s;
        // The constant input changes (inputs × columns), and the columns whose change varies.
        let mut du_const = vec![0.0; nu * nc];
        for (j, col) in columns.iter().enumerate() {
            if let InputChange::Constant(du) = &col.inputs {
                du_const[j * nu..(j + 1) * nu].copy_from_slice(du);
            }
        }
        let varying: Vec<(usize, &SampledInputs, f64)> = columns
            .iter()
            .enumerate()
            .filter_map(|(j, c)| match c.inputs {
                InputChange::Perturbed(p) => Some((j, p, c.eps)),
                _ => None,
            })
            .collect();
        // (the varying columns' buffers: inputs, their changes, their forcing)
        let (mut perturbed_u, mut um) = (vec![0.0; nu], vec![0.0; nu]);
        let (mut du0, mut dum, mut du1) = (vec![0.0; nu], vec![0.0; nu], vec![0.0; nu]);
        let (mut g0, mut gm, mut g1) = (vec![0.0; n_f], vec![0.0; n_f], vec![0.0; n_f]);
        // S (N × columns) and the next sample's.
        let mut s = vec![0.0; n_f * nc];
        for (j, c) in columns.iter().enumerate() {
            for (sv, &i) in s[j * n_f..(j + 1) * n_f].iter_mut().zip(feed) {
                *sv = c.dx0[i];
            }
        }
        let mut s_next = vec![0.0; n_f * nc];
        // C and D at a sample.
        let mut c_here = vec![0.0; no * n_f];
        let mut d_here = vec![0.0; no * nu];
        // dy/dθ as time series, `[column][output][sample]`.  A sample's outputs'
        // sensitivities (chosen × columns) go to a tile of TILE samples, which is
        // written out series by series when full: written straight, each sample's
        // values would land a series' length apart, each in its own page (the TLB's
        // misses were a fifth of the pass's own time).
        const TILE: usize = 16;
        let n = out.len();
        let nq = no * nc;
        let mut series = vec![0.0; n * nq];
        let mut tile = vec![0.0; TILE * nq];
        let mut j0 = jacobians_at(&mut diff, 0)?;
        let mut i0 = 0usize;
        let mut a_mean = vec![0.0; n_f * n_f];
        let mut b_mean = vec![0.0; n_f * nu];
        let mut psum = vec![0.0; n_f * nu];
        let mut prop = Propagator::new(n_f, nu);
        let mut forcing_inputs = vec![0.0; n_f * nc];
        let (mut out_inputs0, mut out_inputs1) = (vec![0.0; no * nc], vec![0.0; no * nc]);
        loop {
            // The interval ends `refresh` steps on, or sooner, at the sample before
            // the inputs have moved by their span from its start (an input's edge:
            // the Jacobians change most where the inputs do).
            let mut i1 = (i0 + self.refresh).min(n_steps);
            let u_start = nominal.u.row(i0);
            if let Some(k) = (i0 + 1..=i1).find(|&k| {
                nominal
                    .u
                    .row(k)
                    .iter()
                    .zip(u_start)
                    .enumerate()
                    .any(|(kk, (a, b))| (a - b).abs() > model.input_span(kk))
            }) {
                i1 = (k - 1).max(i0 + 1);
            }
            let j1 = if i1 == i0 { None } else { Some(jacobians_at(&mut diff, i1)?) };
            let j1r = j1.as_ref().unwrap_or(&j0);
            // The coefficients' forcing at the interval's end.
            if nmod > 0 {
                if i1 == i0 {
                    fe1.copy_from_slice(&fe0);
                    ge1.copy_from_slice(&ge0);
                } else {
                    forcing_at(&mut diff, i1, &all, &mut fe1, &mut ge1)?;
                }
            }
            for ((m, &a0), &a1) in a_mean.iter_mut().zip(&j0.a).zip(&j1r.a) {
                *m = (a0 + a1) * 0.5;
            }
            for ((m, &b0), &b1) in b_mean.iter_mut().zip(&j0.b).zip(&j1r.b) {
                *m = (b0 + b1) * 0.5;
            }
            prop.update(&a_mean, &b_mean, h);
            // The constant forcing of a step (input changes), and that of the
            // coefficients at the interval's ends, interpolated step by step.
            for (e, v) in psum.iter_mut().enumerate() {
                *v = prop.p0[e] + prop.pm[e] + prop.p1[e];
            }
            mul_small(&mut forcing_inputs, &psum, n_f, &du_const, nu, None);
            mul_small(&mut out_inputs0, &j0.d, no, &du_const, nu, None);
            mul_small(&mut out_inputs1, &j1r.d, no, &du_const, nu, None);
            let span = (i1 - i0).max(1) as f64;
            // The samples of this interval (the last one too, when the flight ends).
            let last = if i1 == n_steps { i1 } else { i1 - 1 };
            for i in i0..=last {
                let t = nominal.t_s[i];
                let w = (i - i0) as f64 / span;
                // The outputs' sensitivities at this sample, into the tile.
                let slot = i % TILE;
                let gout = &mut tile[slot * nq..(slot + 1) * nq];
                for ((c, &c0), &c1) in c_here.iter_mut().zip(&j0.c).zip(&j1r.c) {
                    *c = c0 * (1.0 - w) + c1 * w;
                }
                mul_small(gout, &c_here, no, &s, n_f, None);
                for ((g, &a), &b) in gout.iter_mut().zip(&out_inputs0).zip(&out_inputs1) {
                    *g += a * (1.0 - w) + b * w;
                }
                for (m, &j) in model_cols.iter().enumerate() {
                    for (g, &gm) in gout[j * no..(j + 1) * no].iter_mut().zip(&g_here[m * no..(m + 1) * no]) {
                        *g += gm;
                    }
                }
                if !varying.is_empty() {
                    for ((d, &d0), &d1) in d_here.iter_mut().zip(&j0.d).zip(&j1r.d) {
                        *d = d0 * (1.0 - w) + d1 * w;
                    }
                    for &(j, p, eps) in &varying {
                        input_change(p, eps, t, nominal.u.row(i), &mut perturbed_u, &mut du0);
                        add_product(&mut gout[j * no..(j + 1) * no], &d_here, &du0);
                    }
                }
                if slot == TILE - 1 || i == n_steps {
                    let first = i - slot;
                    for (q, sq) in series.chunks_exact_mut(n).enumerate() {
                        for (v, row) in sq[first..=i].iter_mut().zip(tile.chunks_exact(nq)) {
                            *v = row[q];
                        }
                    }
                }
                if i == n_steps {
                    break;
                }
                // On to the next sample.
                mul_small(&mut s_next, &prop.m, n_f, &s, n_f, Some(&forcing_inputs));
                if nmod > 0 {
                    // ∂f/∂θ at the next sample: the interval's end, or evaluated (the
                    // lags') and interpolated (the others'); at the step's middle, the
                    // mean of its ends.
                    if i + 1 == i1 {
                        f_next.copy_from_slice(&fe1);
                        g_next.copy_from_slice(&ge1);
                    } else {
                        if any_rough {
                            forcing_at(&mut diff, i + 1, &rough, &mut f_next, &mut g_next)?;
                        }
                        let w1 = (i + 1 - i0) as f64 / span;
                        for (m, _) in rough.iter().enumerate().filter(|(_, r)| !**r) {
                            let (a, b) = (m * n_f, (m + 1) * n_f);
                            for ((v, &x0), &x1) in f_next[a..b].iter_mut().zip(&fe0[a..b]).zip(&fe1[a..b]) {
                                *v = x0 * (1.0 - w1) + x1 * w1;
                            }
                            let (a, b) = (m * no, (m + 1) * no);
                            for ((v, &x0), &x1) in g_next[a..b].iter_mut().zip(&ge0[a..b]).zip(&ge1[a..b]) {
                                *v = x0 * (1.0 - w1) + x1 * w1;
                            }
                        }
                    }
                    for ((m, &a), &b) in f_mid.iter_mut().zip(&f_here).zip(&f_next) {
                        *m = 0.5 * (a + b);
                    }
                    mul_small(&mut qf, &prop.q, n_f, &f_mid, n_f, None);
                    for (m, &j) in model_cols.iter().enumerate() {
                        for (sv, &q) in s_next[j * n_f..(j + 1) * n_f].iter_mut().zip(&qf[m * n_f..(m + 1) * n_f]) {
                            *sv += q;
                        }
                    }
                    std::mem::swap(&mut f_here, &mut f_next);
                    std::mem::swap(&mut g_here, &mut g_next);
                }
                if !varying.is_empty() {
                    self.inputs.inputs_at(t + 0.5 * h, &mut um);
                    let (u0, u1) = (nominal.u.row(i), nominal.u.row(i + 1));
                    for &(j, p, eps) in &varying {
                        input_change(p, eps, t, u0, &mut perturbed_u, &mut du0);
                        input_change(p, eps, t + 0.5 * h, &um, &mut perturbed_u, &mut dum);
                        input_change(p, eps, t + h, u1, &mut perturbed_u, &mut du1);
                        product(&mut g0, &prop.p0, &du0);
                        product(&mut gm, &prop.pm, &dum);
                        product(&mut g1, &prop.p1, &du1);
                        for (((sv, a), b), c) in s_next[j * n_f..(j + 1) * n_f].iter_mut().zip(&g0).zip(&gm).zip(&g1) {
                            *sv += a + b + c;
                        }
                    }
                }
                std::mem::swap(&mut s, &mut s_next);
            }
            match j1 {
                Some(j1) if i1 < n_steps => {
                    j0 = j1;
                    i0 = i1;
                    std::mem::swap(&mut fe0, &mut fe1);
                    std::mem::swap(&mut ge0, &mut ge1);
                }
                _ => break,
            }
        }
        Ok(Sensitivities { outputs: out, dy: series, n_columns: nc, chosen: chosen.to_vec() })
    }
}

/// `out` (rows × n) = `a` (rows × k) `s` (k × n) (+ `init`, rows × n), all column-major
/// slices: the small products of the propagation, written out so that they
/// allocate nothing.  They are most of a pass's arithmetic.  On x86-64 they are
/// compiled (and chosen at run time) for AVX-512 with fused multiply-adds, four
/// columns at a time, or for AVX2 with FMA, two at a time: a column of the
/// propagation's 16 states is two or four vector registers, and the blocks keep
/// eight sums in flight, as many as the FMA units' latency asks for.
#[inline]
pub(crate) fn mul_small(out: &mut [f64], a: &[f64], rows: usize, s: &[f64], k: usize, init: Option<&[f64]>) {
    debug_assert_eq!(a.len(), rows * k);
    if rows == 0 || k == 0 {
        // (no output rows, or an empty product)
        match init {
            Some(c) => out.copy_from_slice(c),
            None => out.fill(0.0),
        }
        return;
    }
    #[cfg(target_arch = "x86_64")]
    {
        if std::is_x86_feature_detected!("avx512f") && std::is_x86_feature_detected!("fma") {
            // SAFETY: the CPU has AVX-512F and FMA (detected above), all the
            // function asks for.
            unsafe { mul_small_avx512(out, a, rows, s, k, init) };
            return;
        }
        if std::is_x86_feature_detected!("avx2") && std::is_x86_feature_detected!("fma") {
            // SAFETY: the CPU has AVX2 and FMA (detected above).
            unsafe { mul_small_avx2(out, a, rows, s, k, init) };
            return;
        }
    }
    mul_small_body::<1, false>(out, a, rows, s, k, init);
}

/// [`mul_small`] compiled for AVX-512 (eight lanes), four columns a block.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f,fma")]
unsafe fn mul_small_avx512(out: &mut [f64], a: &[f64], rows: usize, s: &[f64], k: usize, init: Option<&[f64]>) {
    mul_small_body::<4, true>(out, a, rows, s, k, init);
}

/// [`mul_small`] compiled for AVX2 (four lanes), two columns a block.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
unsafe fn mul_small_avx2(out: &mut [f64], a: &[f64], rows: usize, s: &[f64], k: usize, init: Option<&[f64]>) {
    mul_small_body::<2, true>(out, a, rows, s, k, init);
}

/// The loops of [`mul_small`], inlined into each of its compilations: a block of
/// `B` columns of the propagation's or the default outputs' height is summed in
/// registers, with fused multiply-adds where `FMA`.
#[inline(always)]
fn mul_small_body<const B: usize, const FMA: bool>(
    out: &mut [f64],
    a: &[f64],
    rows: usize,
    s: &[f64],
    k: usize,
    init: Option<&[f64]>,
) {
    // (the heights the UH-1H's passes take most: its 16 propagated states,
    // 19 with the rotor's extensions, and its 9 default outputs)
    match rows {
        16 => mul_fixed::<16, B, FMA>(out, a, s, k, init),
        19 => mul_fixed::<19, B, FMA>(out, a, s, k, init),
        9 => mul_fixed::<9, B, FMA>(out, a, s, k, init),
        _ => mul_any(out, a, rows, s, k, init),
    }
}

/// `acc + x y`, fused (one rounding) where `FMA`: only where the target has the
/// instruction, as `mul_add` is a library call without it.
#[inline(always)]
fn madd<const FMA: bool>(x: f64, y: f64, acc: f64) -> f64 {
    if FMA { x.mul_add(y, acc) } else { acc + x * y }
}

/// [`mul_small_body`] for `R` rows: blocks of `B` columns, then the rest one by
/// one.
#[inline(always)]
fn mul_fixed<const R: usize, const B: usize, const FMA: bool>(
    out: &mut [f64],
    a: &[f64],
    s: &[f64],
    k: usize,
    init: Option<&[f64]>,
) {
    let mut blocks = out.chunks_exact_mut(R * B);
    let mut sources = s.chunks_exact(k * B);
    let mut c0 = 0;
    for (oc, sc) in (&mut blocks).zip(&mut sources) {
        mul_block::<R, B, FMA>(oc, a, sc, k, init.map(|c| &c[c0..c0 + R * B]));
        c0 += R * B;
    }
    if B > 1 {
        let (oc, sc) = (blocks.into_remainder(), sources.remainder());
        for (oc, sc) in oc.chunks_exact_mut(R).zip(sc.chunks_exact(k)) {
            mul_block::<R, 1, FMA>(oc, a, sc, k, init.map(|c| &c[c0..c0 + R]));
            c0 += R;
        }
    }
}

/// `B` columns of [`mul_fixed`]: each column of `a` is loaded once for the
/// block, and the block's `B` × `R` sums stay in registers.
#[inline(always)]
fn mul_block<const R: usize, const B: usize, const FMA: bool>(
    oc: &mut [f64],
    a: &[f64],
    sc: &[f64],
    k: usize,
    init: Option<&[f64]>,
) {
    let mut acc = [[0.0f64; R]; B];
    if let Some(c) = init {
        for (accb, cb) in acc.iter_mut().zip(c.chunks_exact(R)) {
            accb.copy_from_slice(cb);
        }
    }
    for (kk, ac) in a.chunks_exact(R).enumerate().take(k) {
        let Ok(ac) = <&[f64; R]>::try_from(ac) else { continue };
        for (bi, accb) in acc.iter_mut().enumerate() {
            let skj = sc[bi * k + kk];
            for i in 0..R {
                accb[i] = madd::<FMA>(ac[i], skj, accb[i]);
            }
        }
    }
    for (oc, accb) in oc.chunks_exact_mut(R).zip(acc) {
        oc.copy_from_slice(&accb);
    }
}

/// [`mul_small_body`] for any number of rows.
#[inline(always)]
fn mul_any(out: &mut [f64], a: &[f64], rows: usize, s: &[f64], k: usize, init: Option<&[f64]>) {
    if let Some(c) = init {
        out.copy_from_slice(c);
    } else {
        out.fill(0.0);
    }
    for (oc, sc) in out.chunks_exact_mut(rows).zip(s.chunks_exact(k)) {
        for (ac, &skj) in a.chunks_exact(rows).zip(sc) {
            if skj != 0.0 {
                for (o, &av) in oc.iter_mut().zip(ac) {
                    *o += av * skj;
                }
            }
        }
    }
}
