//! The 6-DOF dynamics around the model: integration, simulation of input time
//! histories, trim and linearisation, and a record's maneuvers prepared for
//! flying.

/// The filter-error method's filtered prediction and its variational sensitivities.
pub mod filter_variational;
/// The steady-state Kalman filter of the model in Dryden turbulence.
pub mod gust_filter;
/// Fixed-step integrators.
pub mod integrate;
/// Linearisation, stability derivatives and modes about a trim.
pub mod linearize;
/// One maneuver of a record prepared for flying: window, inputs, outputs, trim.
pub mod maneuver;
/// The steady-state Kalman filter: the Riccati equation and the gain.
pub mod riccati;
/// Simulation of input time histories through the model.
pub mod sim;
/// Trim at a flight condition.
pub mod trim;
/// Forward sensitivities of a simulation by the variational equations.
pub mod variational;
