//! The simulation state (the 18 integrated states of the TM-73254 model, spec §13.1,
//! and the 3 of the structure extensions) and the pilot's controls.
//!
//! Units are the model's: ft, s, slug, lb, rad.  Body axes are the report's: origin
//! at the c.g., x forward, y right, z down along the main-rotor shaft.
//!
//! Every state is defined once, in the [`states!`] list below: its index
//! ([`StateId`]), its field in [`State`] and in [`StateDot`], and its name
//! ([`STATE_NAMES`]) all come from that one line.  Code that builds a state or a
//! derivative does so with a struct literal naming every field, so that a new
//! state is a compile error wherever its value must be given (the model's
//! derivative, the trim's steady value) rather than a silent zero.

use std::ops::{Add, Index, IndexMut, Mul};

/// Defines the states: the index enum, the state and derivative structs, the names
/// and the array conversions, all from one list of `Id => field` lines.
macro_rules! states {
    ($( $(#[doc = $doc:literal])* $id:ident => $field:ident ),+ $(,)?) => {
        /// The index of one integrated state, in vector order.
        #[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
        pub enum StateId {
            $( $(#[doc = $doc])* $id ),+
        }

        /// Number of integrated states.
        pub const N_STATES: usize = [$( StateId::$id ),+].len();

        /// Names of the states, in vector order, with their units.
        pub const STATE_NAMES: [&str; N_STATES] = [$( stringify!($field) ),+];

        /// The integrated states of the model, in the order of spec §13.1.
        #[derive(Debug, Clone, Copy, PartialEq, Default)]
        pub struct State {
            $( $(#[doc = $doc])* pub $field: f64 ),+
        }

        /// The time derivative of a [`State`]: each field holds the rate of change
        /// of the state field of the same name, per second (the derivative of
        /// `u_ft_s` is in ft/s², of `phi_rad` in rad/s).
        #[derive(Debug, Clone, Copy, PartialEq, Default)]
        pub struct StateDot {
            $( pub $field: f64 ),+
        }

        impl StateId {
            /// Every state, in vector order.
            pub const ALL: [StateId; N_STATES] = [$( StateId::$id ),+];

            /// The state's name, which carries its unit (`p_rad_s`).
            pub const fn name(self) -> &'static str {
                match self {
                    $( StateId::$id => stringify!($field) ),+
                }
            }

            /// Position in the state vector.
            pub const fn index(self) -> usize {
                self as usize
            }

            /// The state of a name, if there is one.
            pub fn from_name(name: &str) -> Option<StateId> {
                Self::ALL.iter().copied().find(|s| s.name() == name)
            }
        }

        impl State {
            /// The states as an array, in [`StateId`] order.
            #[inline]
            pub fn to_array(&self) -> [f64; N_STATES] {
                [$( self.$field ),+]
            }

            /// The inverse of [`State::to_array`].
            #[inline]
            pub fn from_array(a: &[f64; N_STATES]) -> Self {
                Self { $( $field: a[StateId::$id as usize] ),+ }
            }
        }

        impl StateDot {
            /// The derivatives as an array, in [`StateId`] order.
            #[inline]
            pub fn to_array(&self) -> [f64; N_STATES] {
                [$( self.$field ),+]
            }

            /// The inverse of [`StateDot::to_array`].
            #[inline]
            pub fn from_array(a: &[f64; N_STATES]) -> Self {
                Self { $( $field: a[StateId::$id as usize] ),+ }
            }
        }

        impl Index<StateId> for State {
            type Output = f64;
            #[inline]
            fn index(&self, id: StateId) -> &f64 {
                match id {
                    $( StateId::$id => &self.$field ),+
                }
            }
        }

        impl IndexMut<StateId> for State {
            #[inline]
            fn index_mut(&mut self, id: StateId) -> &mut f64 {
                match id {
                    $( StateId::$id => &mut self.$field ),+
                }
            }
        }

        impl Index<StateId> for StateDot {
            type Output = f64;
            #[inline]
            fn index(&self, id: StateId) -> &f64 {
                match id {
                    $( StateId::$id => &self.$field ),+
                }
            }
        }
    };
}

states! {
    /// Body-axis velocity relative to the air, forward.
    U => u_ft_s,
    /// Body-axis velocity relative to the air, right.
    V => v_ft_s,
    /// Body-axis velocity relative to the air, down.
    W => w_ft_s,
    /// Roll rate.
    P => p_rad_s,
    /// Pitch rate.
    Q => q_rad_s,
    /// Yaw rate.
    R => r_rad_s,
    /// Euler roll.
    Phi => phi_rad,
    /// Euler pitch.
    Theta => theta_rad,
    /// Euler yaw (heading); not wrapped.
    Psi => psi_rad,
    /// North position.
    XNorth => x_north_ft,
    /// East position.
    YEast => y_east_ft,
    /// Altitude of the c.g. above the reference (ground) plane.
    H => h_ft,
    /// Lagged lateral control-axis tilt A1S (positive right), eq. 33.
    A1s => a1s_rad,
    /// Lagged longitudinal control-axis tilt B1S (positive forward), eq. 32.
    B1s => b1s_rad,
    /// Stabilizer-bar lateral cyclic A1CB, eq. 27.
    A1cb => a1cb_rad,
    /// Stabilizer-bar longitudinal cyclic B1CB, eq. 28.
    B1cb => b1cb_rad,
    /// Lagged main-rotor collective theta0, eq. 25.
    Theta0 => theta0_rad,
    /// Lagged tail-rotor collective thetaTR, eq. 26.
    ThetaTr => theta_tr_rad,
    /// The flapping of eqs. 6-7 as a tilt of the tip-path plane in control
    /// axes, x component: a1·u_C/V_C + b1·v_C/V_C (the wind-axis a1, b1 taken
    /// to control axes as eqs. 14-15 take the H and Y forces), reached through
    /// the lag of the `flapping` structure extension
    /// ([`crate::coeffs::Structure`]); held and unused without it.
    A1f => a1f_rad,
    /// Its y component, a1·v_C/V_C − b1·u_C/V_C (see [`StateId::A1f`]).
    B1f => b1f_rad,
    /// Induced part of the inflow ratio (eq. 10's −R8·K_G·T/√(μ²+λ²)) reached
    /// through the lag of the `inflow` structure extension; held and unused
    /// without it.
    LambdaI => lambda_i,
}

/// The control-system lag and stabilizer-bar states (eqs. 25-28, 32-33): the part
/// of [`State`] that carries the memory of the pilot's inputs and of the body
/// rates.  The same struct holds their derivatives, per second.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct LagState {
    pub a1s_rad: f64,
    pub b1s_rad: f64,
    pub a1cb_rad: f64,
    pub b1cb_rad: f64,
    pub theta0_rad: f64,
    pub theta_tr_rad: f64,
}

impl LagState {
    fn to_array(self) -> [f64; 6] {
        [self.a1s_rad, self.b1s_rad, self.a1cb_rad, self.b1cb_rad, self.theta0_rad, self.theta_tr_rad]
    }

    fn from_array(a: [f64; 6]) -> Self {
        Self { a1s_rad: a[0], b1s_rad: a[1], a1cb_rad: a[2], b1cb_rad: a[3], theta0_rad: a[4], theta_tr_rad: a[5] }
    }
}

impl Add for LagState {
    type Output = LagState;
    #[inline]
    fn add(self, o: LagState) -> LagState {
        let (a, b) = (self.to_array(), o.to_array());
        LagState::from_array(std::array::from_fn(|i| a[i] + b[i]))
    }
}

impl Mul<f64> for LagState {
    type Output = LagState;
    #[inline]
    fn mul(self, k: f64) -> LagState {
        LagState::from_array(self.to_array().map(|v| v * k))
    }
}

impl State {
    /// True when every state is finite.
    pub fn is_finite(&self) -> bool {
        self.to_array().iter().all(|x| x.is_finite())
    }

    /// True airspeed, ft/s.
    pub fn airspeed_ft_s(&self) -> f64 {
        (self.u_ft_s * self.u_ft_s + self.v_ft_s * self.v_ft_s + self.w_ft_s * self.w_ft_s).sqrt()
    }

    /// The lag and bar states.
    #[inline]
    pub fn lags(&self) -> LagState {
        LagState {
            a1s_rad: self.a1s_rad,
            b1s_rad: self.b1s_rad,
            a1cb_rad: self.a1cb_rad,
            b1cb_rad: self.b1cb_rad,
            theta0_rad: self.theta0_rad,
            theta_tr_rad: self.theta_tr_rad,
        }
    }

    /// The state with its lag and bar states replaced.
    #[inline]
    pub fn with_lags(self, l: LagState) -> State {
        State {
            a1s_rad: l.a1s_rad,
            b1s_rad: l.b1s_rad,
            a1cb_rad: l.a1cb_rad,
            b1cb_rad: l.b1cb_rad,
            theta0_rad: l.theta0_rad,
            theta_tr_rad: l.theta_tr_rad,
            ..self
        }
    }
}

impl Add for StateDot {
    type Output = StateDot;
    #[inline]
    fn add(self, rhs: StateDot) -> StateDot {
        let (a, b) = (self.to_array(), rhs.to_array());
        StateDot::from_array(&std::array::from_fn(|i| a[i] + b[i]))
    }
}

impl Mul<f64> for StateDot {
    type Output = StateDot;
    #[inline]
    fn mul(self, k: f64) -> StateDot {
        StateDot::from_array(&self.to_array().map(|v| v * k))
    }
}

/// A state an explicit integrator can advance: `x + k·ẋ`.
pub trait Integrable: Copy {
    /// The time derivative.
    type Dot: Copy + Add<Output = Self::Dot> + Mul<f64, Output = Self::Dot>;
    /// `self + k * d`, the update step of an explicit integrator.
    fn add_scaled(&self, d: &Self::Dot, k: f64) -> Self;
}

impl Integrable for State {
    type Dot = StateDot;
    #[inline]
    fn add_scaled(&self, d: &StateDot, k: f64) -> State {
        let (a, b) = (self.to_array(), d.to_array());
        State::from_array(&std::array::from_fn(|i| a[i] + k * b[i]))
    }
}

impl Integrable for LagState {
    type Dot = LagState;
    #[inline]
    fn add_scaled(&self, d: &LagState, k: f64) -> LagState {
        *self + *d * k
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

    /// Position in [`Controls::to_array`] and in per-axis arrays.
    pub const fn index(self) -> usize {
        self as usize
    }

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
        let x = State::from_array(&a);
        assert_eq!(x.to_array(), a);
        assert_eq!(StateDot::from_array(&a).to_array(), a);
        for id in StateId::ALL {
            assert_eq!(x[id], a[id.index()]);
            assert_eq!(StateId::from_name(id.name()), Some(id));
            assert_eq!(STATE_NAMES[id.index()], id.name());
        }
        assert_eq!(x.with_lags(LagState::default()).lags(), LagState::default());
        assert_eq!(State::default().with_lags(x.lags()).lags(), x.lags());
        assert_eq!(x.theta_tr_rad, x[StateId::ThetaTr]);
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
