//! The simulation state (18 integrated states, TM-73254 model, spec §13.1) and the
//! pilot's controls.
//!
//! Units are the model's: ft, s, slug, lb, rad.  Body axes are the report's: origin
//! at the c.g., x forward, y right, z down along the main-rotor shaft.

use std::ops::{Add, Mul};

/// Number of integrated states.
pub const N_STATES: usize = 18;

/// The 18 integrated states of the model, in the order of spec §13.1.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct State {
    /// Body-axis velocity relative to the air, forward.
    pub u_ft_s: f64,
    /// Body-axis velocity relative to the air, right.
    pub v_ft_s: f64,
    /// Body-axis velocity relative to the air, down.
    pub w_ft_s: f64,
    /// Roll rate.
    pub p_rad_s: f64,
    /// Pitch rate.
    pub q_rad_s: f64,
    /// Yaw rate.
    pub r_rad_s: f64,
    /// Euler roll.
    pub phi_rad: f64,
    /// Euler pitch.
    pub theta_rad: f64,
    /// Euler yaw (heading); not wrapped.
    pub psi_rad: f64,
    /// North position.
    pub x_north_ft: f64,
    /// East position.
    pub y_east_ft: f64,
    /// Altitude of the c.g. above the reference (ground) plane.
    pub h_ft: f64,
    /// Lagged lateral control-axis tilt A1S (positive right), eq. 33.
    pub a1s_rad: f64,
    /// Lagged longitudinal control-axis tilt B1S (positive forward), eq. 32.
    pub b1s_rad: f64,
    /// Stabilizer-bar lateral cyclic A1CB, eq. 27.
    pub a1cb_rad: f64,
    /// Stabilizer-bar longitudinal cyclic B1CB, eq. 28.
    pub b1cb_rad: f64,
    /// Lagged main-rotor collective theta0, eq. 25.
    pub theta0_rad: f64,
    /// Lagged tail-rotor collective thetaTR, eq. 26.
    pub theta_tr_rad: f64,
}

/// Names of the states, in vector order, with their units.
pub const STATE_NAMES: [&str; N_STATES] = [
    "u_ft_s",
    "v_ft_s",
    "w_ft_s",
    "p_rad_s",
    "q_rad_s",
    "r_rad_s",
    "phi_rad",
    "theta_rad",
    "psi_rad",
    "x_north_ft",
    "y_east_ft",
    "h_ft",
    "a1s_rad",
    "b1s_rad",
    "a1cb_rad",
    "b1cb_rad",
    "theta0_rad",
    "theta_tr_rad",
];

impl State {
    /// The states as an array, in [`STATE_NAMES`] order.
    pub fn to_array(&self) -> [f64; N_STATES] {
        [
            self.u_ft_s,
            self.v_ft_s,
            self.w_ft_s,
            self.p_rad_s,
            self.q_rad_s,
            self.r_rad_s,
            self.phi_rad,
            self.theta_rad,
            self.psi_rad,
            self.x_north_ft,
            self.y_east_ft,
            self.h_ft,
            self.a1s_rad,
            self.b1s_rad,
            self.a1cb_rad,
            self.b1cb_rad,
            self.theta0_rad,
            self.theta_tr_rad,
        ]
    }

    /// The inverse of [`State::to_array`].
    pub fn from_array(a: &[f64; N_STATES]) -> Self {
        Self {
            u_ft_s: a[0],
            v_ft_s: a[1],
            w_ft_s: a[2],
            p_rad_s: a[3],
            q_rad_s: a[4],
            r_rad_s: a[5],
            phi_rad: a[6],
            theta_rad: a[7],
            psi_rad: a[8],
            x_north_ft: a[9],
            y_east_ft: a[10],
            h_ft: a[11],
            a1s_rad: a[12],
            b1s_rad: a[13],
            a1cb_rad: a[14],
            b1cb_rad: a[15],
            theta0_rad: a[16],
            theta_tr_rad: a[17],
        }
    }

    /// True when every state is finite.
    pub fn is_finite(&self) -> bool {
        self.to_array().iter().all(|x| x.is_finite())
    }

    /// `self + k * d`, the update step of an explicit integrator.
    #[inline]
    pub fn add_scaled(&self, d: &StateDot, k: f64) -> Self {
        let a = self.to_array();
        let b = d.0;
        let mut out = [0.0; N_STATES];
        for i in 0..N_STATES {
            out[i] = a[i] + k * b[i];
        }
        Self::from_array(&out)
    }

    /// True airspeed, ft/s.
    pub fn airspeed_ft_s(&self) -> f64 {
        (self.u_ft_s * self.u_ft_s + self.v_ft_s * self.v_ft_s + self.w_ft_s * self.w_ft_s).sqrt()
    }
}

/// Time derivative of [`State`], in the same order and per-second units.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct StateDot(pub [f64; N_STATES]);

impl Add for StateDot {
    type Output = StateDot;
    fn add(self, rhs: StateDot) -> StateDot {
        let mut out = self.0;
        for (o, r) in out.iter_mut().zip(rhs.0) {
            *o += r;
        }
        StateDot(out)
    }
}

impl Mul<f64> for StateDot {
    type Output = StateDot;
    fn mul(self, k: f64) -> StateDot {
        let mut out = self.0;
        for o in out.iter_mut() {
            *o *= k;
        }
        StateDot(out)
    }
}

/// The pilot's four controls at the hand and foot (spec §1.5, flight-record channels).
#[derive(Debug, Clone, Copy, PartialEq, Default, serde::Serialize)]
pub struct Controls {
    /// Collective stick, 0 = full down, + up (full throw 11 in).
    pub collective_in: f64,
    /// Longitudinal cyclic from centre, + forward (full throw 12.9 in).
    pub long_cyclic_in: f64,
    /// Lateral cyclic from centre, + right (full throw 12.6 in).
    pub lat_cyclic_in: f64,
    /// Pedal from centre, + right pedal (full throw 6.9 in).
    pub pedal_in: f64,
}

/// The four control axes, as the flight record and the maneuver list name them.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Axis {
    Collective,
    Longitudinal,
    Lateral,
    Pedal,
}

impl Axis {
    pub const ALL: [Axis; 4] = [Axis::Collective, Axis::Longitudinal, Axis::Lateral, Axis::Pedal];

    /// The axis name as the flight record writes it.
    pub fn name(self) -> &'static str {
        match self {
            Axis::Collective => "collective",
            Axis::Longitudinal => "longitudinal",
            Axis::Lateral => "lateral",
            Axis::Pedal => "pedal",
        }
    }

    /// The flight-record channel of this control.
    pub fn channel(self) -> &'static str {
        match self {
            Axis::Collective => "collective_in",
            Axis::Longitudinal => "long_cyclic_in",
            Axis::Lateral => "lat_cyclic_in",
            Axis::Pedal => "pedal_in",
        }
    }

    /// Parse an axis from its record name or its channel name (also `long`, `lat`).
    pub fn parse(s: &str) -> Option<Axis> {
        match s.trim().to_ascii_lowercase().as_str() {
            "collective" | "collective_in" | "coll" => Some(Axis::Collective),
            "longitudinal" | "long_cyclic_in" | "long" | "long_cyclic" => Some(Axis::Longitudinal),
            "lateral" | "lat_cyclic_in" | "lat" | "lat_cyclic" => Some(Axis::Lateral),
            "pedal" | "pedal_in" | "pedals" => Some(Axis::Pedal),
            _ => None,
        }
    }
}

impl Controls {
    /// The control on one axis.
    pub fn get(&self, axis: Axis) -> f64 {
        match axis {
            Axis::Collective => self.collective_in,
            Axis::Longitudinal => self.long_cyclic_in,
            Axis::Lateral => self.lat_cyclic_in,
            Axis::Pedal => self.pedal_in,
        }
    }

    /// Set the control on one axis.
    pub fn set(&mut self, axis: Axis, value_in: f64) {
        match axis {
            Axis::Collective => self.collective_in = value_in,
            Axis::Longitudinal => self.long_cyclic_in = value_in,
            Axis::Lateral => self.lat_cyclic_in = value_in,
            Axis::Pedal => self.pedal_in = value_in,
        }
    }

    /// The controls as an array (collective, longitudinal, lateral, pedal).
    pub fn to_array(&self) -> [f64; 4] {
        [self.collective_in, self.long_cyclic_in, self.lat_cyclic_in, self.pedal_in]
    }

    /// The inverse of [`Controls::to_array`].
    pub fn from_array(a: [f64; 4]) -> Self {
        Self { collective_in: a[0], long_cyclic_in: a[1], lat_cyclic_in: a[2], pedal_in: a[3] }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn state_array_round_trip() {
        let a: [f64; N_STATES] = std::array::from_fn(|i| i as f64 * 1.5 - 3.0);
        assert_eq!(State::from_array(&a).to_array(), a);
    }

    #[test]
    fn axis_names_parse_back() {
        for axis in Axis::ALL {
            assert_eq!(Axis::parse(axis.name()), Some(axis));
            assert_eq!(Axis::parse(axis.channel()), Some(axis));
        }
        assert_eq!(Axis::parse("yaw"), None);
    }
}
