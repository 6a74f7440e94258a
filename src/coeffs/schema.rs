//! The coefficient schema: every key a coefficient file must carry, with its
//! unit and kind.  Loading checks a file against it key for key.

use std::collections::HashMap;
use std::sync::OnceLock;

/// What kind of TOML item a schema entry is.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Kind {
    /// `{ value = <number>, unit = "..." }`: a coefficient a fit can free.
    Scalar,
    /// `{ value = [<numbers>], unit = "..." }` of the given length, or any length if `None`.
    Array(Option<usize>),
    /// A plain string (metadata).
    Text,
    /// A plain array of strings (metadata).
    TextArray,
}

/// One entry of the coefficient schema.
#[derive(Debug, Clone, Copy)]
pub struct Entry {
    /// Dotted TOML path, the coefficient's stable name.
    pub name: &'static str,
    /// Unit string the file must carry (empty for text).
    pub unit: &'static str,
    pub kind: Kind,
}

macro_rules! schema {
    ($( $kind:ident $name:literal $($unit:literal)? $(; $len:literal)? ),* $(,)?) => {
        &[ $( schema!(@entry $kind $name $($unit)? $(; $len)?) ),* ]
    };
    (@entry s $name:literal $unit:literal) => { Entry { name: $name, unit: $unit, kind: Kind::Scalar } };
    (@entry a $name:literal $unit:literal ; $len:literal) => { Entry { name: $name, unit: $unit, kind: Kind::Array(Some($len)) } };
    (@entry v $name:literal $unit:literal) => { Entry { name: $name, unit: $unit, kind: Kind::Array(None) } };
    (@entry t $name:literal) => { Entry { name: $name, unit: "", kind: Kind::Text } };
    (@entry l $name:literal) => { Entry { name: $name, unit: "", kind: Kind::TextArray } };
}

/// Every key a coefficient file must carry, with its unit.  The layout and units are
/// those of `../shared/model/tm73254-baseline.toml` (English units as in the report).
pub static SCHEMA: &[Entry] = schema![
    t "meta.model", t "meta.units", t "meta.body_axes", t "meta.spec",
    s "atmosphere.rho" "slug/ft^3",
    s "atmosphere.g" "ft/s^2",
    s "mass.weight" "lb",
    s "mass.weight_vstoland_sim" "lb",
    s "mass.mass" "slug",
    s "mass.ixx" "slug*ft^2",
    s "mass.iyy" "slug*ft^2",
    s "mass.izz" "slug*ft^2",
    s "mass.ixz" "slug*ft^2",
    s "geometry.mast_tilt" "deg",
    s "geometry.hub_station" "in",
    s "geometry.hub_waterline" "in",
    s "geometry.tr_station" "in",
    s "geometry.tr_waterline" "in",
    s "geometry.hs_station" "in",
    s "geometry.vf_station" "in",
    s "geometry.vf_waterline" "in",
    s "geometry.cg_station_fwd_limit" "in",
    s "geometry.cg_station_aft_limit" "in",
    s "geometry.cg_waterline" "in",
    s "geometry.x_cg" "ft",
    s "geometry.l_H" "ft",
    s "geometry.l_TR" "ft",
    s "geometry.h_TR" "ft",
    s "geometry.l_HS" "ft",
    s "geometry.l_VF" "ft",
    s "main_rotor.blades" "-",
    s "main_rotor.radius" "ft",
    s "main_rotor.chord" "ft",
    s "main_rotor.solidity" "-",
    s "main_rotor.disc_area" "ft^2",
    s "main_rotor.lift_slope" "1/rad",
    s "main_rotor.omega" "rad/s",
    s "main_rotor.tip_speed_table2" "ft/s",
    s "main_rotor.precone" "deg",
    s "main_rotor.a0" "rad",
    s "main_rotor.lock_number" "-",
    s "main_rotor.teeter_stop" "deg",
    s "main_rotor.h_force_k_lm2" "-",
    s "main_rotor.torque_rate_terms" "-",
    s "main_rotor.constants.R1" "lb",
    s "main_rotor.constants.R2" "s",
    s "main_rotor.constants.R3" "-",
    s "main_rotor.constants.R4" "s",
    s "main_rotor.constants.R5" "-",
    s "main_rotor.constants.R6" "s",
    s "main_rotor.constants.R7" "s/ft",
    s "main_rotor.constants.R8" "1/lb",
    s "main_rotor.constants.R9" "ft*lb",
    s "main_rotor.drag.delta0" "-",
    s "main_rotor.drag.delta2" "1/lb^2",
    s "inflow.G1" "-",
    s "inflow.diameter" "ft",
    s "inflow.hover_speed_guard" "ft/s",
    s "tail_rotor.radius" "ft",
    s "tail_rotor.chord" "ft",
    s "tail_rotor.solidity" "-",
    s "tail_rotor.tip_speed" "ft/s",
    s "tail_rotor.T1" "s/ft",
    s "tail_rotor.T2" "lb^0.5",
    s "tail_rotor.T3" "lb/rad",
    s "tail_rotor.T4" "lb/(ft/s)",
    s "tail_rotor.T5" "lb/(ft/s)^2",
    s "tail_rotor.theta2_floor" "rad",
    s "fuselage.D1" "lb/(ft/s)^2",
    s "fuselage.D2" "lb/(ft/s)^2",
    s "fuselage.D3" "lb/(ft/s)^2",
    s "fuselage.L1" "lb/(ft/s)^2",
    s "fuselage.Y1" "lb/(ft/s)^2",
    s "fuselage.M1" "ft*lb/(ft/s)^2",
    s "fuselage.N1" "ft*lb/(ft/s)^2",
    s "fuselage.fe1" "ft^2",
    s "fuselage.CL_alpha_with_stab" "1/deg",
    s "fuselage.Cm_alpha_with_stab" "1/deg",
    s "fuselage.CL_alpha_no_stab" "1/deg",
    s "fuselage.Cm_alpha_no_stab" "1/deg",
    s "fuselage.S_ref" "ft^2",
    s "fuselage.l_ref" "ft",
    s "fin.area" "ft^2",
    s "fin.span" "ft",
    s "fin.F1" "lb/(ft/s)^2",
    s "fin.k1" "lb/(ft/s)^2",
    s "fin.k2" "lb/(ft/s)^2",
    a "fin.alpha_bands" "deg"; 4,
    s "stabilizer.area" "ft^2",
    s "stabilizer.span" "ft",
    s "stabilizer.H1" "lb/(ft/s)^2",
    s "stabilizer.H2" "lb/(ft/s)^2",
    s "stabilizer.H4" "lb/(ft/s)^2",
    a "stabilizer.alpha_bands" "deg"; 4,
    v "stabilizer.incidence_schedule.long_stick" "in",
    v "stabilizer.incidence_schedule.incidence" "rad",
    s "controls.C1" "rad/in",
    s "controls.C4" "rad/in",
    s "controls.C5" "rad/in",
    s "controls.C6" "rad/in",
    s "controls.C7" "rad",
    s "controls.A1CL" "rad",
    s "controls.B1CL" "rad",
    s "controls.phi_p" "deg",
    s "controls.phi_p_aircraft" "deg",
    s "controls.collective_travel" "in",
    s "controls.long_stick_travel" "in",
    s "controls.lat_stick_travel" "in",
    s "controls.pedal_travel" "in",
    a "controls.long_cyclic_range" "deg"; 2,
    a "controls.lat_cyclic_range" "deg"; 2,
    a "controls.tr_pitch_range" "deg"; 2,
    s "lags.tau_control_axis" "s",
    s "lags.tau_collective" "s",
    s "lags.tau_tail_collective" "s",
    s "stabilizer_bar.K_mix" "-",
    s "stabilizer_bar.tau_B" "s",
    s "stabilizer_bar.K_B" "s",
    s "stabilizer_bar.output_limit" "rad",
    t "flight_test.aircraft",
    t "flight_test.date",
    l "flight_test.conditions",
    a "flight_test.step_amplitude" "in"; 2,
    s "flight_test.airspeed_level" "ft/s",
    s "flight_test.cg_station" "in",
    a "check_values.hover_controls" "in (dc, de, da, dp)"; 4,
    a "check_values.hover_theta_phi" "deg"; 2,
    a "check_values.hover_thrust_torque" "lb, ft*lb"; 2,
    a "check_values.level60_controls" "in (dc, de, da, dp)"; 4,
    a "check_values.level60_theta_phi" "deg"; 2,
    a "check_values.level60_thrust_torque" "lb, ft*lb"; 2,
];

pub(crate) fn schema_index() -> &'static HashMap<&'static str, usize> {
    static INDEX: OnceLock<HashMap<&'static str, usize>> = OnceLock::new();
    INDEX.get_or_init(|| SCHEMA.iter().enumerate().map(|(i, e)| (e.name, i)).collect())
}

/// The structure extensions' parameters ([`super::structure`]): scalars of a
/// set that carries their extension, absent from one that does not.
pub static STRUCTURE_SCHEMA: &[Entry] = schema![
    s "structure.flapping.tau_flap_s" "s",
    s "structure.inflow.tau_inflow_s" "s",
    s "structure.delay.collective_s" "s",
    s "structure.delay.longitudinal_s" "s",
    s "structure.delay.lateral_s" "s",
    s "structure.delay.pedal_s" "s",
];

/// The schema entry of a dotted name (a structure parameter's too), if there is one.
pub fn entry(name: &str) -> Option<&'static Entry> {
    schema_index().get(name).map(|&i| &SCHEMA[i]).or_else(|| STRUCTURE_SCHEMA.iter().find(|e| e.name == name))
}

/// The unit of a scalar or array coefficient, as the files carry it.
pub fn unit_of(name: &str) -> Option<&'static str> {
    entry(name).map(|e| e.unit)
}

/// Names of every scalar coefficient, in file order.
pub fn scalar_names() -> impl Iterator<Item = &'static str> {
    SCHEMA.iter().filter(|e| e.kind == Kind::Scalar).map(|e| e.name)
}

/// Names of every array coefficient, in file order.
pub fn array_names() -> impl Iterator<Item = &'static str> {
    SCHEMA.iter().filter(|e| matches!(e.kind, Kind::Array(_))).map(|e| e.name)
}
