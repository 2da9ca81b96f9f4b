//! Acceptance tests of the flight physics (issue #2): each asserts values
//! derived independently of the engine (by hand from the paper's equations and
//! the vehicle data of docs/design-choices.md §2), with the tolerance stated.

mod common;
mod faults;
mod moments;
mod motor;
mod params;
mod rigid_body;
mod rotor;
mod step_convergence;
mod trim;
mod wind;
