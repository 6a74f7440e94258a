//! Studies made of many fits, each calling the fit as an outside client
//! would: the score test of a fit's extensions, the searches for a coefficient
//! that changes with speed and for the structure the data need, the trade-off
//! front between hover and forward flight, and the proof of match of a set
//! against a record it was not fitted to.

pub mod candidates;
pub mod json;
pub mod pareto;
pub mod schedule_search;
pub mod score;
pub mod structure_search;
pub mod validate;
