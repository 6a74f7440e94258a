//! Forward sensitivities of a simulation by the variational equations.
//!
//! A fit needs dy/dθ, the change of every output sample with every parameter θ
//! that moves a maneuver: its initial state, its flown controls (offsets, time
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
//! output g ([`outputs`]) along the nominal trajectory.  The nominal flight is
//! flown first and kept.  A, B, C, D come from forward differences of the model
//! (the steps of [`linearize`], from the nominal evaluation) at every
//! `refresh_steps`-th sample, sooner where
//! a control has moved by 0.05 in (an input's edge); over each interval S is
//! advanced with the mean of the two ends' A and B, by the same RK4 the
//! simulation uses applied to the linear system with its matrices held:
//! S ← M S + P₀ du₀ + Pₘ duₘ + P₁ du₁ + Q ∂f/∂θ, with M = I + hA + (hA)²/2 +
//! (hA)³/6 + (hA)⁴/24 and the input terms of the stages at t, t + h/2 and t + h;
//! C and D are interpolated linearly.  The coefficients' forcing (∂f/∂θ, ∂g/∂θ)
//! comes from the models at θ + ε (and θ − ε for a central difference), which
//! the caller builds.  Where it follows the flown controls from sample to sample
//! it is evaluated at every sample: a lag constant's is the lag's error, which
//! the sensor noise on the controls moves, and held it was 2-5 % off (so is
//! the stabilizer's, whose incidence the longitudinal cyclic sets).  The
//! others' depends on the state alone and is interpolated between the
//! interval's ends, as C is.  Which is which is measured at the first sample,
//! by moving every control by 0.05 in: a column whose forcing moves by more
//! than 1e-3 of its size is evaluated at every sample.
//!
//! A refresh costs 16 + 4 model evaluations and one per coefficient column
//! (two, centred); a sample one per control-following coefficient column and
//! a 16 × 16 matrix times the columns.  Positions (x_N,
//! y_E) feed back into nothing (their columns of A and C are zero, which a test
//! checks), so they are neither evaluated nor propagated: the propagation runs
//! on the other 16 states.

use nalgebra::{DMatrix, SMatrix, SVector};

use super::linearize::state_step;
use super::sim::{InputSource, SampledInputs, SimError, SimOptions, outputs, run};
use crate::model::Uh1h;
use crate::record::channels::{N_OUTPUTS, Outputs};
use crate::state::{Controls, N_STATES, State, StateId};

/// Step of the controls in the forward differences of B and D, in.
pub(crate) const CONTROL_STEP_IN: f64 = 1e-6;

/// The forward differences' steps of the states, as a fraction of the central
/// ones of [`linearize`]: a forward difference's error is half its step times
/// the curvature, and at a kink (u|u| at hover, u = 0) the step itself, so its
/// steps are a hundredth (the hover velocity columns were 6.6 % off with the
/// central steps); the model's rounding over them stays below 1e-9.
pub(crate) const FORWARD_STEP_FRACTION: f64 = 1e-2;

/// Largest change of a control over an interval of held Jacobians, in: an
/// input's edge ends the interval.
const CONTROL_SPAN_IN: f64 = 0.05;

/// Integration steps between refreshes of the model's Jacobians in a fit's
/// variational sensitivities (0.04 s at 100 Hz).  The unit test
/// `columns_match_central_differences_of_the_simulation` holds every column
/// within 1 % of central differences of whole simulations; at 8 steps the
/// centred R6 column was 0.65 % off.  With the rotor's structure extensions
/// (lags of 0.1 s in the coupled body-rotor modes) a refresh every 4 steps
/// put the vertical specific force's column 1.5 % off; every 2 it is within 1 %.
pub fn refresh_steps(model: &Uh1h) -> usize {
    if model.has_rotor_states() { 2 } else { 4 }
}

/// How a parameter moves the flown controls.
#[derive(Debug, Clone, Copy)]
pub enum InputChange<'a> {
    /// Not at all (an initial condition).
    None,
    /// By the same amount at every time, per unit of the parameter (a control
    /// offset; a coefficient that moves the trim controls the inputs are flown
    /// about).
    Constant([f64; 4]),
    /// As these inputs, flown at the parameter's value plus the column's `eps`,
    /// differ from the nominal ones (a time delay).
    Perturbed(&'a SampledInputs),
}

/// One parameter's column of the sensitivities.
#[derive(Debug, Clone, Copy)]
pub struct Column<'a> {
    /// dx0/dθ, per unit of the parameter.
    pub dx0: [f64; N_STATES],
    /// How the parameter moves the flown controls.
    pub inputs: InputChange<'a>,
    /// When the parameter is one of the model's coefficients, the model at the
    /// parameter's value plus `eps` (negative: a backward difference, at an
    /// upper bound).
    pub model: Option<&'a Uh1h>,
    /// The model its forcing is differenced to, when not the nominal one (a
    /// central difference): then `eps` is the span from `lower` to `model`.
    pub lower: Option<&'a Uh1h>,
    /// The parameter's step behind `inputs` and `model` (signed, non-zero).
    pub eps: f64,
}

/// A simulation's outputs and their sensitivities.
#[derive(Debug, Clone)]
pub struct Sensitivities {
    /// The nominal output rows, one per sample.
    pub outputs: Vec<Outputs>,
    /// dy/dθ of the chosen outputs as time series: `[column][output][sample]`,
    /// flat.
    dy: Vec<f64>,
    pub n_columns: usize,
    /// The chosen outputs (indices into an [`Outputs`] row).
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

/// The propagation's dimension: the states that feed back into the model's
/// derivative or outputs, all but the two positions and, for the report's
/// structure, the extensions' rotor states (held, unused).
pub(crate) const NF: usize = N_STATES - 5;
/// With the `flapping` or `inflow` extension: all but the positions.
pub(crate) const NF_EXT: usize = N_STATES - 2;

/// The indices of the states that [`feeds_back`] says feed back (the rotor
/// states with `extended`), in vector order.
const fn feed<const N: usize>(extended: bool) -> [usize; N] {
    let mut f = [0; N];
    let (mut i, mut k) = (0, 0);
    while i < N_STATES {
        let s = StateId::ALL[i];
        if feeds_back(s) && (extended || !is_rotor_extension(s)) {
            f[k] = i;
            k += 1;
        }
        i += 1;
    }
    assert!(k == N, "the positions do not feed back, nor the rotor states without their extensions");
    f
}

/// The report structure's propagated states.
pub(crate) const FEED: [usize; NF] = feed::<NF>(false);
/// With the rotor extensions.
pub(crate) const FEED_EXT: [usize; NF_EXT] = feed::<NF_EXT>(true);

/// A state of the `flapping` or `inflow` structure extension.
const fn is_rotor_extension(s: StateId) -> bool {
    matches!(s, StateId::A1f | StateId::B1f | StateId::LambdaI)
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
    match rows {
        NF => mul_fixed::<NF, B, FMA>(out, a, s, k, init),
        NF_EXT => mul_fixed::<NF_EXT, B, FMA>(out, a, s, k, init),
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

/// The model's Jacobians at one sample of the nominal flight.
struct Jacobians<const N: usize> {
    /// ∂f/∂x (N × N) and ∂f/∂u (N × 4).
    a: SMatrix<f64, N, N>,
    b: SMatrix<f64, N, 4>,
    /// ∂g/∂x and ∂g/∂u of the chosen outputs.
    c: DMatrix<f64>,
    d: DMatrix<f64>,
}

fn controls_vec(c: &Controls) -> SVector<f64, 4> {
    SVector::from(c.to_array())
}

/// Whether a state can move the model's derivative or outputs (the positions
/// cannot: the model is the same everywhere over the ground).
const fn feeds_back(s: StateId) -> bool {
    !matches!(s, StateId::XNorth | StateId::YEast)
}

impl<const N: usize> Jacobians<N> {
    /// By forward differences from the nominal sample (x, u; `hint` its inflow,
    /// `nominal` the model's derivative and outputs there), over a hundredth of
    /// the central steps ([`FORWARD_STEP_FRACTION`]).  The inflow is solved to
    /// its Newton step's 1e-9 (its error the square of that), so the
    /// differences carry none of its error.
    #[allow(clippy::too_many_arguments)]
    fn at(
        feed: &[usize; N],
        model: &Uh1h,
        x: &State,
        u: &Controls,
        hint: f64,
        nominal: (&[f64; N_STATES], &Outputs),
        opts: &SimOptions,
        chosen: &[usize],
    ) -> Result<Self, crate::model::ModelError> {
        let env = &opts.env;
        let no = chosen.len();
        let eval =
            |m: &Uh1h, x: &State, u: &Controls| -> Result<([f64; N_STATES], Outputs), crate::model::ModelError> {
                let e = m.evaluate(x, u, env, hint)?;
                Ok((e.xdot.to_array(), outputs(x, &e)))
            };
        let fill = |m: &mut [f64],
                    g: &mut DMatrix<f64>,
                    j: usize,
                    p: (&[f64; N_STATES], &Outputs),
                    q: (&[f64; N_STATES], &Outputs),
                    h: f64| {
            for (ir, &i) in feed.iter().enumerate() {
                m[j * N + ir] = (p.0[i] - q.0[i]) / h;
            }
            for (oi, &o) in chosen.iter().enumerate() {
                g[(oi, j)] = (p.1[o] - q.1[o]) / h;
            }
        };
        let mut a = SMatrix::<f64, N, N>::zeros();
        let mut c = DMatrix::zeros(no, N);
        let base = x.to_array();
        for (jr, &j) in feed.iter().enumerate() {
            let h = FORWARD_STEP_FRACTION * state_step(StateId::ALL[j]);
            let mut plus = base;
            plus[j] += h;
            let (fp, gp) = eval(model, &State::from_array(&plus), u)?;
            fill(a.as_mut_slice(), &mut c, jr, (&fp, &gp), nominal, h);
        }
        let mut b = SMatrix::<f64, N, 4>::zeros();
        let mut d = DMatrix::zeros(no, 4);
        for k in 0..4 {
            let mut plus = u.to_array();
            plus[k] += CONTROL_STEP_IN;
            let (fp, gp) = eval(model, x, &Controls::from_array(plus))?;
            fill(b.as_mut_slice(), &mut d, k, (&fp, &gp), nominal, CONTROL_STEP_IN);
        }
        Ok(Self { a, b, c, d })
    }
}

/// The coefficients' forcing at one sample of the nominal flight, into `f`
/// (∂f/∂θ, N × coefficient columns) and `g` (∂g/∂θ, chosen × coefficient
/// columns) from the models at θ + ε, of the columns `which` selects (the
/// others' are left as they are).
#[allow(clippy::too_many_arguments)]
fn coefficient_forcing<const N: usize>(
    feed: &[usize; N],
    x: &State,
    u: &Controls,
    hint: f64,
    nominal: (&[f64; N_STATES], &Outputs),
    opts: &SimOptions,
    models: &[(&Uh1h, Option<&Uh1h>, f64)],
    which: &[bool],
    chosen: &[usize],
    f: &mut [f64],
    g: &mut [f64],
) -> Result<(), crate::model::ModelError> {
    let no = chosen.len();
    for (j, (mj, lower, eps)) in models.iter().enumerate().filter(|(j, _)| which[*j]) {
        let e = mj.evaluate(x, u, &opts.env, hint)?;
        let (fj, gj) = (e.xdot.to_array(), outputs(x, &e));
        // From the lower model, or from the nominal evaluation.
        let lower_eval;
        let (f0, g0) = match lower {
            Some(ml) => {
                let el = ml.evaluate(x, u, &opts.env, hint)?;
                lower_eval = (el.xdot.to_array(), outputs(x, &el));
                (&lower_eval.0, &lower_eval.1)
            }
            None => nominal,
        };
        for (ir, &i) in feed.iter().enumerate() {
            f[j * N + ir] = (fj[i] - f0[i]) / eps;
        }
        for (oi, &o) in chosen.iter().enumerate() {
            g[j * no + oi] = (gj[o] - g0[o]) / eps;
        }
    }
    Ok(())
}

/// The discrete propagators of RK4 over one step of `h` on the linear system
/// dS/dt = A S + B du/dθ + F with its matrices held: S₁ = M S₀ + P₀ du₀ + Pₘ duₘ
/// + P₁ du₁ + Q F, with the input changes at t, t + h/2 and t + h.
pub(crate) struct Propagator<const N: usize> {
    pub(crate) m: SMatrix<f64, N, N>,
    pub(crate) p0: SMatrix<f64, N, 4>,
    pub(crate) pm: SMatrix<f64, N, 4>,
    pub(crate) p1: SMatrix<f64, N, 4>,
    pub(crate) q: SMatrix<f64, N, N>,
}

impl<const N: usize> Propagator<N> {
    pub(crate) fn new(a: &SMatrix<f64, N, N>, b: &SMatrix<f64, N, 4>, h: f64) -> Self {
        // RK4's stages with A held: S₁ = M S₀ + h/6 (N₀ G₀ + Nₘ Gₘ + G₁), where G is
        // the forcing at t, t + h/2 and t + h.
        let ha = a * h;
        let mul = |x: &SMatrix<f64, N, N>, y: &SMatrix<f64, N, N>| {
            let mut out = SMatrix::<f64, N, N>::zeros();
            mul_small(out.as_mut_slice(), x.as_slice(), N, y.as_slice(), N, None);
            out
        };
        let ha2 = mul(&ha, &ha);
        let ha3 = mul(&ha2, &ha);
        let ha4 = mul(&ha2, &ha2);
        let id = SMatrix::<f64, N, N>::identity();
        let m = id + ha + ha2 * 0.5 + ha3 * (1.0 / 6.0) + ha4 * (1.0 / 24.0);
        let n0 = id + ha + ha2 * 0.5 + ha3 * 0.25;
        let nm = id * 4.0 + ha * 2.0 + ha2 * 0.5;
        let s6 = h / 6.0;
        let mul_b = |x: &SMatrix<f64, N, N>| {
            let mut out = SMatrix::<f64, N, 4>::zeros();
            mul_small(out.as_mut_slice(), x.as_slice(), N, b.as_slice(), N, None);
            out * s6
        };
        Self { p0: mul_b(&n0), pm: mul_b(&nm), p1: b * s6, q: (n0 + nm + id) * s6, m }
    }
}

/// Fly `inputs` from `x0` (as [`super::sim::simulate_outputs`] does) and, beside
/// the flight, the sensitivities of the `chosen` outputs to each of `columns`.
///
/// The model's Jacobians are evaluated every `refresh_steps` samples of the
/// nominal flight (sooner where a control moves by more than 0.05 in: an input's
/// edge), and at its last; over each interval between two such samples the
/// sensitivities are propagated with the mean of the two (second order in the
/// interval), the coefficients' forcing ∂f/∂θ and the outputs' Jacobians are
/// interpolated linearly.
#[allow(clippy::too_many_arguments)]
pub fn simulate_sensitivities(
    model: &Uh1h,
    x0: &State,
    lambda0: f64,
    inputs: &SampledInputs,
    t0_s: f64,
    n_steps: usize,
    opts: &SimOptions,
    columns: &[Column],
    chosen: &[usize],
    refresh_steps: usize,
) -> Result<Sensitivities, SimError> {
    if model.input_delay_s != [0.0; 4] {
        // (a fit flies the `delay` extension as its input delays, whose columns
        // move the sampled inputs)
        return Err(SimError::Setup(
            "the variational pass flies input delays in the sampled inputs, not the model".into(),
        ));
    }
    // (the rotor states are propagated only where the model integrates them:
    // the report's structure keeps its 16 × 16 propagation)
    if model.has_rotor_states() {
        propagate::<NF_EXT>(&FEED_EXT, model, x0, lambda0, inputs, t0_s, n_steps, opts, columns, chosen, refresh_steps)
    } else {
        propagate::<NF>(&FEED, model, x0, lambda0, inputs, t0_s, n_steps, opts, columns, chosen, refresh_steps)
    }
}

/// [`simulate_sensitivities`] on the `N` states of `feed`.
#[allow(clippy::too_many_arguments)]
fn propagate<const N: usize>(
    feed: &[usize; N],
    model: &Uh1h,
    x0: &State,
    lambda0: f64,
    inputs: &SampledInputs,
    t0_s: f64,
    n_steps: usize,
    opts: &SimOptions,
    columns: &[Column],
    chosen: &[usize],
    refresh_steps: usize,
) -> Result<Sensitivities, SimError> {
    let nc = columns.len();
    let no = chosen.len();
    if let Some(&bad) = chosen.iter().find(|&&o| o >= N_OUTPUTS) {
        return Err(SimError::Setup(format!("output index {bad} beyond the {N_OUTPUTS} outputs")));
    }
    if let Some(c) = columns.iter().find(|c| !(c.eps != 0.0 && c.eps.is_finite())) {
        return Err(SimError::Setup(format!("sensitivity column with step {}", c.eps)));
    }
    // The nominal flight, kept.
    let mut out = Vec::with_capacity(n_steps + 1);
    let mut nominal: Vec<(f64, State, Controls, f64, [f64; N_STATES])> = Vec::with_capacity(n_steps + 1);
    run(model, x0, lambda0, inputs, t0_s, n_steps, opts, |t, x, u, e| {
        out.push(outputs(x, e));
        nominal.push((t, *x, *u, e.main_rotor.lambda, e.xdot.to_array()));
    })?;
    let jacobians_at = |i: usize| -> Result<Jacobians<N>, SimError> {
        let (t, x, u, hint, xdot) = &nominal[i];
        Jacobians::at(feed, model, x, u, *hint, (xdot, &out[i]), opts, chosen)
            .map_err(|source| SimError::Model { t_s: *t, source })
    };
    // The columns of model coefficients, and their forcing at this sample and the next.
    let model_cols: Vec<usize> = (0..nc).filter(|&j| columns[j].model.is_some()).collect();
    let models: Vec<(&Uh1h, Option<&Uh1h>, f64)> =
        columns.iter().filter_map(|c| c.model.map(|m| (m, c.lower, c.eps))).collect();
    let nmod = models.len();
    let all = vec![true; nmod];
    let forcing_at = |i: usize, which: &[bool], f: &mut [f64], g: &mut [f64]| -> Result<(), SimError> {
        let (t, x, u, hint, xdot) = &nominal[i];
        coefficient_forcing(feed, x, u, *hint, (xdot, &out[i]), opts, &models, which, chosen, f, g)
            .map_err(|source| SimError::Model { t_s: *t, source })
    };
    // (the propagation runs on the states that feed back: the positions' rows of
    // S move nothing the outputs see)
    // Column-major buffers, allocated once: the coefficients' forcing at the
    // interval's ends, at this sample and the next (states, outputs), its mean's
    // effect on a step.
    let (mut fe0, mut ge0) = (vec![0.0; N * nmod], vec![0.0; no * nmod]);
    let (mut fe1, mut ge1) = (fe0.clone(), ge0.clone());
    forcing_at(0, &all, &mut fe0, &mut ge0)?;
    let (mut f_here, mut g_here) = (fe0.clone(), ge0.clone());
    let (mut f_next, mut g_next) = (fe0.clone(), ge0.clone());
    let mut f_mid = fe0.clone();
    let mut qf = fe0.clone();
    // The coefficients whose forcing follows the flown controls from sample to
    // sample: a lag constant's, which is the lag's error, moved by the sensor
    // noise on the controls (held, it was 2-5 % off).  Those are evaluated at
    // every sample; the others' forcing depends on the state alone, which moves
    // smoothly, and is interpolated between the interval's ends, as the
    // Jacobians are.  Told apart at the first sample by flying it with every
    // control moved by CONTROL_SPAN_IN: at trim a lag's forcing is zero, and
    // moves.
    let rough: Vec<bool> = if nmod == 0 {
        Vec::new()
    } else {
        let (t, x, u, hint, _) = &nominal[0];
        let mut shifted = u.to_array();
        shifted.iter_mut().for_each(|v| *v += CONTROL_SPAN_IN);
        let (mut fs, mut gs) = (fe0.clone(), ge0.clone());
        // (the derivative and outputs at the shifted controls, as the nominal
        // the differences are taken from)
        let e = model
            .evaluate(x, &Controls::from_array(shifted), &opts.env, *hint)
            .map_err(|source| SimError::Model { t_s: *t, source })?;
        let base = (e.xdot.to_array(), outputs(x, &e));
        coefficient_forcing(
            feed,
            x,
            &Controls::from_array(shifted),
            *hint,
            (&base.0, &base.1),
            opts,
            &models,
            &all,
            chosen,
            &mut fs,
            &mut gs,
        )
        .map_err(|source| SimError::Model { t_s: *t, source })?;
        (0..nmod)
            .map(|j| {
                let cols = [
                    (&fe0[j * N..(j + 1) * N], &fs[j * N..(j + 1) * N]),
                    (&ge0[j * no..(j + 1) * no], &gs[j * no..(j + 1) * no]),
                ];
                let scale = cols.iter().flat_map(|(a, b)| a.iter().chain(b.iter())).fold(0.0f64, |m, v| m.max(v.abs()));
                let moved = cols
                    .iter()
                    .flat_map(|(a, b)| a.iter().zip(b.iter()))
                    .fold(0.0f64, |m, (a, b)| m.max((a - b).abs()));
                moved > 1e-3 * scale
            })
            .collect()
    };
    let any_rough = rough.iter().any(|r| *r);
    let refresh = refresh_steps.max(1);
    let h = opts.dt_s;
    // The constant input changes (4 × columns), and the columns whose change varies.
    let mut du_const = DMatrix::zeros(4, nc);
    for (j, col) in columns.iter().enumerate() {
        if let InputChange::Constant(du) = col.inputs {
            du_const.set_column(j, &SVector::from(du));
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
    let du_varying =
        |p: &SampledInputs, eps: f64, t: f64, u: &Controls| (controls_vec(&p.controls_at(t)) - controls_vec(u)) / eps;
    // S (N × columns) and the next sample's.
    let mut s = vec![0.0; N * nc];
    for (j, c) in columns.iter().enumerate() {
        for (sv, &i) in s[j * N..(j + 1) * N].iter_mut().zip(feed) {
            *sv = c.dx0[i];
        }
    }
    let mut s_next = vec![0.0; N * nc];
    // C at a sample.
    let mut c_here = vec![0.0; no * N];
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
    let mut j0 = jacobians_at(0)?;
    let mut i0 = 0usize;
    loop {
        // The interval ends `refresh` steps on, or sooner, at the sample before the
        // controls have moved by CONTROL_SPAN_IN from its start (an input's edge:
        // the Jacobians change most where the inputs do).
        let mut i1 = (i0 + refresh).min(n_steps);
        let u_start = nominal[i0].2.to_array();
        if let Some(k) = (i0 + 1..=i1).find(|&k| {
            let u = nominal[k].2.to_array();
            u.iter().zip(&u_start).any(|(a, b)| (a - b).abs() > CONTROL_SPAN_IN)
        }) {
            i1 = (k - 1).max(i0 + 1);
        }
        let j1 = if i1 == i0 { None } else { Some(jacobians_at(i1)?) };
        let j1r = j1.as_ref().unwrap_or(&j0);
        // The coefficients' forcing at the interval's end.
        if nmod > 0 {
            if i1 == i0 {
                fe1.copy_from_slice(&fe0);
                ge1.copy_from_slice(&ge0);
            } else {
                forcing_at(i1, &all, &mut fe1, &mut ge1)?;
            }
        }
        let prop = Propagator::new(&((j0.a + j1r.a) * 0.5), &((j0.b + j1r.b) * 0.5), h);
        // The constant forcing of a step (input changes), and that of the
        // coefficients at the interval's ends, interpolated step by step.
        let psum = prop.p0 + prop.pm + prop.p1;
        let mut forcing_inputs = vec![0.0; N * nc];
        mul_small(&mut forcing_inputs, psum.as_slice(), N, du_const.as_slice(), 4, None);
        let (mut out_inputs0, mut out_inputs1) = (vec![0.0; no * nc], vec![0.0; no * nc]);
        mul_small(&mut out_inputs0, j0.d.as_slice(), no, du_const.as_slice(), 4, None);
        mul_small(&mut out_inputs1, j1r.d.as_slice(), no, du_const.as_slice(), 4, None);
        let span = (i1 - i0).max(1) as f64;
        // The samples of this interval (the last one too, when the flight ends).
        let last = if i1 == n_steps { i1 } else { i1 - 1 };
        for i in i0..=last {
            let (t, _, u, _, _) = nominal[i];
            let w = (i - i0) as f64 / span;
            // The outputs' sensitivities at this sample, into the tile.
            let slot = i % TILE;
            let gout = &mut tile[slot * nq..(slot + 1) * nq];
            for ((c, &c0), &c1) in c_here.iter_mut().zip(j0.c.as_slice()).zip(j1r.c.as_slice()) {
                *c = c0 * (1.0 - w) + c1 * w;
            }
            mul_small(gout, &c_here, no, &s, N, None);
            for ((g, &a), &b) in gout.iter_mut().zip(&out_inputs0).zip(&out_inputs1) {
                *g += a * (1.0 - w) + b * w;
            }
            for (m, &j) in model_cols.iter().enumerate() {
                for (g, &gm) in gout[j * no..(j + 1) * no].iter_mut().zip(&g_here[m * no..(m + 1) * no]) {
                    *g += gm;
                }
            }
            if !varying.is_empty() {
                let d = &j0.d * (1.0 - w) + &j1r.d * w;
                for &(j, p, eps) in &varying {
                    let g = &d * du_varying(p, eps, t, &u);
                    for (o, v) in gout[j * no..(j + 1) * no].iter_mut().zip(g.iter()) {
                        *o += v;
                    }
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
            mul_small(&mut s_next, prop.m.as_slice(), N, &s, N, Some(&forcing_inputs));
            if nmod > 0 {
                // ∂f/∂θ at the next sample: the interval's end, or evaluated (the
                // lags') and interpolated (the others'); at the step's middle, the
                // mean of its ends.
                if i + 1 == i1 {
                    f_next.copy_from_slice(&fe1);
                    g_next.copy_from_slice(&ge1);
                } else {
                    if any_rough {
                        forcing_at(i + 1, &rough, &mut f_next, &mut g_next)?;
                    }
                    let w1 = (i + 1 - i0) as f64 / span;
                    for (m, _) in rough.iter().enumerate().filter(|(_, r)| !**r) {
                        let (a, b) = (m * N, (m + 1) * N);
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
                mul_small(&mut qf, prop.q.as_slice(), N, &f_mid, N, None);
                for (m, &j) in model_cols.iter().enumerate() {
                    for (sv, &q) in s_next[j * N..(j + 1) * N].iter_mut().zip(&qf[m * N..(m + 1) * N]) {
                        *sv += q;
                    }
                }
                std::mem::swap(&mut f_here, &mut f_next);
                std::mem::swap(&mut g_here, &mut g_next);
            }
            if !varying.is_empty() {
                let (um, u1) = (inputs.controls_at(t + 0.5 * h), nominal[i + 1].2);
                for &(j, p, eps) in &varying {
                    let g = prop.p0 * du_varying(p, eps, t, &u)
                        + prop.pm * du_varying(p, eps, t + 0.5 * h, &um)
                        + prop.p1 * du_varying(p, eps, t + h, &u1);
                    for (sv, v) in s_next[j * N..(j + 1) * N].iter_mut().zip(g.iter()) {
                        *sv += v;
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

#[cfg(test)]
pub(crate) mod tests {
    use super::*;
    use crate::coeffs::Coefficients;
    use crate::dynamics::sim::simulate_outputs;
    use crate::dynamics::trim::{TrimRequest, trim};

    fn trimmed(req: &TrimRequest) -> (Uh1h, crate::dynamics::trim::TrimResult) {
        let c = Coefficients::baseline().unwrap();
        let model = Uh1h::from_coeffs(&c).unwrap();
        let t = trim(&model, req).unwrap();
        (model, t)
    }

    /// A lateral-cyclic doublet about the trim, 3 s at 0.01 s, with the control
    /// sensors' noise (0.005 in on every control): what a flown record's inputs
    /// hold, and what makes a lag constant's forcing move from sample to sample.
    pub(crate) fn doublet(t: &crate::dynamics::trim::TrimResult) -> SampledInputs {
        let mut rng = crate::rng::Rng::new(7);
        let samples = (0..=300)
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
        SampledInputs::new(0.0, 0.01, samples)
    }

    #[test]
    fn positions_feed_back_into_nothing() {
        let (model, t) = trimmed(&TrimRequest::hover());
        let a = crate::dynamics::linearize::state_jacobian(
            &model,
            &t.state,
            &t.controls,
            &t.environment,
            t.evaluation.main_rotor.lambda,
        )
        .unwrap();
        let e0 = model.evaluate(&t.state, &t.controls, &t.environment, t.evaluation.main_rotor.lambda).unwrap();
        for s in StateId::ALL.into_iter().filter(|s| !feeds_back(*s)) {
            assert!(a.column(s.index()).iter().all(|v| *v == 0.0), "{}", s.name());
            // ... nor into the outputs, a mile away.
            let mut x = t.state;
            x[s] += 5280.0;
            let e = model.evaluate(&x, &t.controls, &t.environment, t.evaluation.main_rotor.lambda).unwrap();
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
        let s = crate::coeffs::Structure { tau_flap_s: Some(0.1), tau_inflow_s: Some(0.08), delay_s: None };
        let base = Coefficients::baseline().unwrap().with_structure(s).unwrap();
        assert!(Uh1h::from_coeffs(&base).unwrap().has_rotor_states());
        for req in [TrimRequest::hover(), TrimRequest::level(60.0 * 1.687_81)] {
            columns_match_at(&req, &base, crate::coeffs::structure::TAU_FLAP);
        }
    }

    fn columns_match_at(req: &TrimRequest, base: &Coefficients, tau: &str) {
        let model = Uh1h::from_coeffs(base).unwrap();
        let t = crate::dynamics::trim::trim(&model, req).unwrap();
        let inputs = doublet(&t);
        let opts = SimOptions { dt_s: 0.01, env: t.environment, ..SimOptions::default() };
        let lambda = t.evaluation.main_rotor.lambda;
        let n = 300;
        let fly = |m: &Uh1h, x0: &State, i: &SampledInputs| {
            let mut out = Vec::new();
            simulate_outputs(m, x0, lambda, i, 0.0, n, &opts, &mut out).unwrap();
            out
        };
        // Initial condition: q.
        let mut dq = [0.0; N_STATES];
        dq[StateId::Q.index()] = 1.0;
        // Control offset: pedal, 1 in per unit.
        let mut pedal = inputs.clone();
        pedal.offset.pedal_in = 1e-3;
        // Delay of the lateral cyclic (a small step: the simulations' difference is
        // a secant of a response that is not linear in an input change of 0.1 in
        // at each edge, the variational column the tangent).
        let mut delayed = inputs.clone();
        delayed.delay_s[2] = 2e-4;
        // Coefficient: the fuselage yaw moment.
        let mut c = base.clone();
        let n1 = c.scalar("fuselage.N1").unwrap();
        let eps_n1 = 1e-3 * n1;
        c.set_scalar("fuselage.N1", n1 + eps_n1).unwrap();
        let m_n1 = Uh1h::from_coeffs(&c).unwrap();
        let mut c_lo = base.clone();
        c_lo.set_scalar("fuselage.N1", n1 - eps_n1).unwrap();
        let m_n1_lo = Uh1h::from_coeffs(&c_lo).unwrap();
        // A coefficient whose forcing follows the flown controls (a lag
        // constant's is the lag's error): evaluated at every sample, not
        // interpolated.
        let tau0 = base.clone().scalar(tau).unwrap();
        let eps_tau = 1e-3 * tau0;
        let with = |name: &str, v: f64| {
            let mut c = base.clone();
            c.set_scalar(name, v).unwrap();
            Uh1h::from_coeffs(&c).unwrap()
        };
        let (m_tau, m_tau_lo) = (with(tau, tau0 + eps_tau), with(tau, tau0 - eps_tau));
        let columns = [
            Column { dx0: dq, inputs: InputChange::None, model: None, lower: None, eps: 1e-3 },
            Column {
                dx0: [0.0; N_STATES],
                inputs: InputChange::Constant([0.0, 0.0, 0.0, 1.0]),
                model: None,
                lower: None,
                eps: 1e-3,
            },
            Column {
                dx0: [0.0; N_STATES],
                inputs: InputChange::Perturbed(&delayed),
                model: None,
                lower: None,
                eps: 2e-4,
            },
            Column { dx0: [0.0; N_STATES], inputs: InputChange::None, model: Some(&m_n1), lower: None, eps: eps_n1 },
            // The same coefficient with its forcing by central differences.
            Column {
                dx0: [0.0; N_STATES],
                inputs: InputChange::None,
                model: Some(&m_n1),
                lower: Some(&m_n1_lo),
                eps: 2.0 * eps_n1,
            },
            Column { dx0: [0.0; N_STATES], inputs: InputChange::None, model: Some(&m_tau), lower: None, eps: eps_tau },
        ];
        let chosen: Vec<usize> = (0..9).collect();
        for refresh in [1, refresh_steps(&model)] {
            let sens =
                simulate_sensitivities(&model, &t.state, lambda, &inputs, 0.0, n, &opts, &columns, &chosen, refresh)
                    .unwrap();
            let nominal = fly(&model, &t.state, &inputs);
            assert_eq!(sens.outputs, nominal, "the nominal flight is the simulation's own");
            // Central differences of whole simulations, per column.
            let central: Vec<Vec<Outputs>> = (0..columns.len())
                .map(|j| {
                    let (hp, hm): (Vec<Outputs>, Vec<Outputs>) = match j {
                        0 => {
                            let h = 1e-4;
                            let (mut xp, mut xm) = (t.state, t.state);
                            xp.q_rad_s += h;
                            xm.q_rad_s -= h;
                            let (a, b) = (fly(&model, &xp, &inputs), fly(&model, &xm, &inputs));
                            (
                                a.iter().map(|r| r.map(|v| v / (2.0 * h))).collect(),
                                b.iter().map(|r| r.map(|v| v / (2.0 * h))).collect(),
                            )
                        }
                        _ => {
                            let (ip, im, mp, mm, h) = match j {
                                1 => {
                                    let (mut a, mut b) = (inputs.clone(), inputs.clone());
                                    a.offset.pedal_in = 1e-3;
                                    b.offset.pedal_in = -1e-3;
                                    (a, b, model.clone(), model.clone(), 1e-3)
                                }
                                2 => {
                                    let (mut a, mut b) = (inputs.clone(), inputs.clone());
                                    a.delay_s[2] = 2e-4;
                                    b.delay_s[2] = 0.0;
                                    (a, b, model.clone(), model.clone(), 1e-4)
                                }
                                5 => (inputs.clone(), inputs.clone(), m_tau.clone(), m_tau_lo.clone(), eps_tau),
                                _ => {
                                    let mut cm = base.clone();
                                    cm.set_scalar("fuselage.N1", n1 - eps_n1).unwrap();
                                    (
                                        inputs.clone(),
                                        inputs.clone(),
                                        m_n1.clone(),
                                        Uh1h::from_coeffs(&cm).unwrap(),
                                        eps_n1,
                                    )
                                }
                            };
                            let (a, b) = (fly(&mp, &t.state, &ip), fly(&mm, &t.state, &im));
                            (
                                a.iter().map(|r| r.map(|v| v / (2.0 * h))).collect(),
                                b.iter().map(|r| r.map(|v| v / (2.0 * h))).collect(),
                            )
                        }
                    };
                    hp.iter().zip(&hm).map(|(a, b)| std::array::from_fn(|o| a[o] - b[o])).collect()
                })
                .collect();
            for (j, cd) in central.iter().enumerate() {
                for (oi, &o) in chosen.iter().enumerate() {
                    let peak = cd.iter().map(|r| r[o].abs()).fold(0.0, f64::max);
                    let worst = (0..=n).map(|k| (sens.at(k, j, oi) - cd[k][o]).abs()).fold(0.0, f64::max);
                    let tol = 0.01;
                    assert!(
                        worst <= tol * peak + 1e-9,
                        "{}: refresh {refresh}, column {j}, output {o}: worst error {worst:.3e} of peak {peak:.3e}",
                        req.describe()
                    );
                }
            }
        }
    }
}
