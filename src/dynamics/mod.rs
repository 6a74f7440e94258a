//! Flying a model: integration, simulation of input time histories, the
//! variational sensitivities of a flight and of a filtered one, linearisation
//! and the steady-state gust filter, written once over the model interface
//! ([`crate::system::Dynamics`]); beside them the UH-1H's trim and a record's
//! maneuvers prepared for flying.

/// The filter-error method's filtered prediction and its variational sensitivities.
pub mod filter_variational;
/// The steady-state Kalman filter of a model in Dryden turbulence.
pub mod gust_filter;
/// Fixed-step integrators.
pub mod integrate;
/// Linearisation about a trim; the UH-1H's stability derivatives and modes.
pub mod linearize;
/// One maneuver of a record prepared for flying: window, inputs, outputs, trim.
pub mod maneuver;
/// The steady-state Kalman filter: the Riccati equation and the gain.
pub mod riccati;
/// Simulation of input time histories through a model.
pub mod sim;
/// The UH-1H's trim at a flight condition.
pub mod trim;
/// Forward sensitivities of a simulation by the variational equations.
pub mod variational;
