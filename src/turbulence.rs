//! Atmospheric turbulence: the Dryden form of MIL-F-8785C §3.7.2 (and
//! MIL-HDBK-1797 App. A), at low altitude (h < 1000 ft) and above.
//!
//! Scale lengths and intensities (h in ft, W20 the wind at 20 ft):
//!
//! | | h < 1000 ft | h ≥ 2000 ft (linear between) |
//! |---|---|---|
//! | L_w | h | 1750 ft |
//! | L_u = L_v | h / (0.177 + 0.000823 h)^1.2 | 1750 ft |
//! | σ_w | 0.1 W20 | σ_w(2000 ft) of the level |
//! | σ_u/σ_w = σ_v/σ_w | 1 / (0.177 + 0.000823 h)^0.4 | 1 |
//!
//! with W20 = 15, 30, 45 kt for light, moderate and severe (MIL-F-8785C Fig. 10);
//! at 2000 ft and above the intensities of Fig. 7 at a probability of exceedance
//! of 1e-2, 1e-3, 1e-5 are about 5, 10 and 21 ft/s (the figure read, not
//! interpolated by altitude beyond that).  The spectra (frozen field, true
//! airspeed V):
//!
//! ```text
//! H_u(s) = σ_u √(2 L_u / (π V)) / (1 + (L_u/V) s)
//! H_v(s) = σ_v √(L_v / (π V)) (1 + √3 (L_v/V) s) / (1 + (L_v/V) s)²      (and w alike)
//! ```
//!
//! A hovering helicopter has no airspeed to convect a frozen field past it; the
//! turbulence it feels is its own recirculation and the wind's eddies carried
//! through the rotor by its downwash.  Here the field is convected at the rotor's
//! induced velocity in hover ([`HOVER_CONVECTION_FT_S`], momentum theory for the
//! UH-1H), or the airspeed where that is larger: a modelling choice of ours,
//! not of the standards, which do not cover hover.
//!
//! The generator ([`Gust`]) steps the three filters exactly (u) or with the
//! exact decay of each first-order stage (v, w), driven by the seeded normal
//! stream of [`crate::rng::Rng`]: the same seed gives the same gusts.

use crate::rng::Rng;

/// The rotor's induced velocity in hover, ft/s: √(W / (2ρA)) at the report's
/// test weight of 6,158 lb, a 24 ft radius (A = 1810 ft²) and the density at
/// 500 ft (0.00234 slug/ft³).
pub const HOVER_CONVECTION_FT_S: f64 = 27.0;

/// A turbulence level: a category of the standards, or σ_w itself.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Level {
    None,
    Light,
    Moderate,
    Severe,
    /// σ_w at the aircraft, ft/s (σ_u and σ_v follow by the low-altitude ratio).
    SigmaW(f64),
}

impl Level {
    /// `none`, `light`, `moderate`, `severe`, or a number: σ_w in ft/s.
    pub fn parse(s: &str) -> Option<Level> {
        match s.trim().to_ascii_lowercase().as_str() {
            "none" | "calm" => Some(Level::None),
            "light" => Some(Level::Light),
            "moderate" => Some(Level::Moderate),
            "severe" => Some(Level::Severe),
            other => other.parse::<f64>().ok().filter(|v| v.is_finite() && *v >= 0.0).map(Level::SigmaW),
        }
    }

    /// The level's name, as [`Level::parse`] reads it.
    pub fn name(&self) -> String {
        match self {
            Level::None => "none".into(),
            Level::Light => "light".into(),
            Level::Moderate => "moderate".into(),
            Level::Severe => "severe".into(),
            Level::SigmaW(s) => format!("{s}"),
        }
    }

    /// W20, ft/s, of a category (MIL-F-8785C Fig. 10).
    fn w20_ft_s(&self) -> Option<f64> {
        let kt = crate::record::channels::FT_S_PER_KT;
        match self {
            Level::Light => Some(15.0 * kt),
            Level::Moderate => Some(30.0 * kt),
            Level::Severe => Some(45.0 * kt),
            _ => None,
        }
    }

    /// σ_w at 2000 ft and above, ft/s, of a category (MIL-F-8785C Fig. 7).
    fn sigma_high_ft_s(&self) -> Option<f64> {
        match self {
            Level::Light => Some(5.0),
            Level::Moderate => Some(10.0),
            Level::Severe => Some(21.0),
            _ => None,
        }
    }
}

/// The Dryden field at one flight condition.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Dryden {
    /// σ_u, σ_v, σ_w, ft/s.
    pub sigma_ft_s: [f64; 3],
    /// L_u, L_v, L_w, ft.
    pub scale_ft: [f64; 3],
    /// The speed the field is convected at, ft/s.
    pub convection_ft_s: f64,
}

/// The low-altitude factor 0.177 + 0.000823 h, h clamped to [10, 1000] ft.
fn low_factor(h_ft: f64) -> f64 {
    0.177 + 0.000823 * h_ft.clamp(10.0, 1000.0)
}

impl Dryden {
    /// The field of `level` at altitude `h_ft` (above ground) and airspeed
    /// `airspeed_ft_s`.
    pub fn at(level: Level, h_ft: f64, airspeed_ft_s: f64) -> Dryden {
        let h = h_ft.max(10.0);
        let scale_low = |h: f64| {
            let h = h.clamp(10.0, 1000.0);
            [h / low_factor(h).powf(1.2), h / low_factor(h).powf(1.2), h]
        };
        // Scale lengths: low-altitude forms to 1000 ft, 1750 ft from 2000 ft,
        // linear between.
        let blend = ((h - 1000.0) / 1000.0).clamp(0.0, 1.0);
        let low = scale_low(h);
        let scale_ft = std::array::from_fn(|i| low[i] + blend * (1750.0 - low[i]));
        let ratio = 1.0 / low_factor(h).powf(0.4);
        let sigma_low_w = match level {
            Level::None => 0.0,
            Level::SigmaW(s) => s,
            l => 0.1 * l.w20_ft_s().unwrap_or(0.0),
        };
        let sigma_low = [sigma_low_w * ratio, sigma_low_w * ratio, sigma_low_w];
        let sigma_high = match level {
            Level::None => 0.0,
            Level::SigmaW(s) => s,
            l => l.sigma_high_ft_s().unwrap_or(0.0),
        };
        let sigma_ft_s = std::array::from_fn(|i| sigma_low[i] + blend * (sigma_high - sigma_low[i]));
        Dryden { sigma_ft_s, scale_ft, convection_ft_s: airspeed_ft_s.max(HOVER_CONVECTION_FT_S) }
    }

    /// Each axis' time constant L/V, s.
    pub fn time_constants_s(&self) -> [f64; 3] {
        std::array::from_fn(|i| self.scale_ft[i] / self.convection_ft_s)
    }
}

/// A gust axis of the field (body axes: u forward, v right, w down).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum GustAxis {
    U,
    V,
    W,
}

impl GustAxis {
    pub const ALL: [GustAxis; 3] = [GustAxis::U, GustAxis::V, GustAxis::W];

    /// Its index in the field's (u, v, w) arrays.
    pub fn index(self) -> usize {
        self as usize
    }

    /// `u`, `v` or `w`.
    pub fn name(self) -> &'static str {
        ["u", "v", "w"][self.index()]
    }
}

/// The category whose intensity on `axis` at `h_ft` lies nearest
/// `sigma_ft_s` (in log ratio), or `none` below a tenth of light's.
pub fn category(sigma_ft_s: f64, axis: GustAxis, h_ft: f64, airspeed_ft_s: f64) -> &'static str {
    let of = |l: Level| Dryden::at(l, h_ft, airspeed_ft_s).sigma_ft_s[axis.index()];
    let light = of(Level::Light);
    if sigma_ft_s.is_nan() || sigma_ft_s <= 0.1 * light {
        return "none";
    }
    [("light", light), ("moderate", of(Level::Moderate)), ("severe", of(Level::Severe))]
        .into_iter()
        .min_by(|a, b| (sigma_ft_s / a.1).ln().abs().total_cmp(&(sigma_ft_s / b.1).ln().abs()))
        .map_or("none", |c| c.0)
}

/// A Dryden gust generator: body-axis gust velocities at each step of `dt_s`
/// (the field's axes taken as the body's: the attitude stays near trim in the
/// maneuvers it is flown in).
#[derive(Debug, Clone)]
pub struct Gust {
    field: Dryden,
    dt_s: f64,
    /// u's state; v's and w's two first-order stages.
    u: f64,
    v: [f64; 2],
    w: [f64; 2],
    rng: Rng,
}

impl Gust {
    /// A generator of `field` at steps of `dt_s`: u and the first stages of v
    /// and w start in their stationary distributions, the second stages at the
    /// first's value (so that v and w start with half their variance and reach
    /// it within a time constant).
    pub fn new(field: Dryden, dt_s: f64, mut rng: Rng) -> Gust {
        let [su, sv, sw] = field.sigma_ft_s;
        // Stationary: u ~ N(0, σ_u²); a stage-1 variance of σ²/2 (see `step`).
        let u = su * rng.normal();
        let v1 = sv * std::f64::consts::FRAC_1_SQRT_2 * rng.normal();
        let w1 = sw * std::f64::consts::FRAC_1_SQRT_2 * rng.normal();
        Gust { field, dt_s, u, v: [v1, v1], w: [w1, w1], rng }
    }

    /// The gust now, body axes, ft/s.
    pub fn velocity_ft_s(&self) -> [f64; 3] {
        let s3 = 3f64.sqrt();
        let out = |x: &[f64; 2]| s3 * x[0] + (1.0 - s3) * x[1];
        [self.u, out(&self.v), out(&self.w)]
    }

    /// Advance one step.
    ///
    /// u: x' = (−x + n)/T with n white of two-sided density S0 = 2σ²T, so that
    /// var x = σ²; exact: x ← a x + σ √(1 − a²) ε, a = e^(−dt/T).
    /// v, w: (1 + √3 T s)/(1 + T s)² as two first-order stages x1 = n/(1 + Ts),
    /// x2 = x1/(1 + Ts), output √3 x1 + (1 − √3) x2; with S0 = σ²T the output's
    /// variance is σ² (∫|H|² dω = 2π/T) and the first stage's σ²/2.
    pub fn step(&mut self) {
        let [tu, tv, tw] = self.field.time_constants_s();
        let [su, sv, sw] = self.field.sigma_ft_s;
        let dt = self.dt_s;
        let a = (-dt / tu).exp();
        self.u = a * self.u + su * (1.0 - a * a).sqrt() * self.rng.normal();
        for (x, t, s) in [(&mut self.v, tv, sv), (&mut self.w, tw, sw)] {
            let a = (-dt / t).exp();
            let prev = x[0];
            x[0] = a * x[0] + s * std::f64::consts::FRAC_1_SQRT_2 * (1.0 - a * a).sqrt() * self.rng.normal();
            // The second stage follows the first (its mean over the step).
            x[1] = a * x[1] + (1.0 - a) * 0.5 * (prev + x[0]);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_low_altitude_forms_are_the_standards() {
        // MIL-F-8785C at 500 ft, light (W20 = 15 kt): σ_w = 2.53 ft/s, L_w = 500 ft,
        // L_u = 500/(0.177 + 0.4115)^1.2 = 945 ft, σ_u = σ_w / 0.5885^0.4 = 3.13 ft/s.
        let d = Dryden::at(Level::Light, 500.0, 101.3);
        assert!((d.sigma_ft_s[2] - 2.532).abs() < 0.01, "{d:?}");
        assert!((d.sigma_ft_s[0] - 3.13).abs() < 0.01, "{d:?}");
        assert!((d.scale_ft[2] - 500.0).abs() < 1e-9 && (d.scale_ft[0] - 945.0).abs() < 1.0, "{d:?}");
        // Above 2000 ft: 1750 ft and the high-altitude intensity.
        let h = Dryden::at(Level::Moderate, 3000.0, 200.0);
        assert_eq!(h.scale_ft, [1750.0; 3]);
        assert_eq!(h.sigma_ft_s, [10.0; 3]);
        // Hover: convected at the induced velocity.
        assert_eq!(Dryden::at(Level::Light, 500.0, 0.0).convection_ft_s, HOVER_CONVECTION_FT_S);
        assert_eq!(Level::parse("Moderate"), Some(Level::Moderate));
        assert_eq!(Level::parse("1.5"), Some(Level::SigmaW(1.5)));
        assert_eq!(Level::parse("windy"), None);
        assert_eq!(category(2.5, GustAxis::W, 500.0, 0.0), "light");
        assert_eq!(category(5.2, GustAxis::W, 500.0, 0.0), "moderate");
        assert_eq!(category(6.3, GustAxis::U, 500.0, 0.0), "moderate");
        assert_eq!(category(0.1, GustAxis::W, 500.0, 0.0), "none");
    }

    #[test]
    fn the_generator_has_the_fields_intensity_and_correlation_time() {
        let field = Dryden { sigma_ft_s: [3.0, 2.0, 1.0], scale_ft: [200.0, 200.0, 100.0], convection_ft_s: 100.0 };
        let mut g = Gust::new(field, 0.01, Rng::new(3));
        let n = 2_000_000;
        let (mut s2, mut lag) = ([0.0; 3], 0.0);
        let mut prev = g.velocity_ft_s();
        for _ in 0..n {
            g.step();
            let v = g.velocity_ft_s();
            for i in 0..3 {
                s2[i] += v[i] * v[i];
            }
            lag += v[0] * prev[0];
            prev = v;
        }
        for (i, (s, want)) in s2.iter().zip(field.sigma_ft_s).enumerate() {
            let sigma = (s / n as f64).sqrt();
            assert!((sigma / want - 1.0).abs() < 0.1, "axis {i}: {sigma}");
        }
        // u: lag-one correlation e^(−dt/T) with T = 2 s.
        let rho = lag / s2[0];
        assert!((rho - (-0.01f64 / 2.0).exp()).abs() < 1e-3, "{rho}");
        // Deterministic for a seed.
        let mut a = Gust::new(field, 0.01, Rng::new(9));
        let mut b = Gust::new(field, 0.01, Rng::new(9));
        a.step();
        b.step();
        assert_eq!(a.velocity_ft_s(), b.velocity_ft_s());
    }
}
