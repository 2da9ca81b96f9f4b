//! The paper's flight control system (§3): reference trajectory, CANCDO inner
//! loop, ESO-PD outer loop, control allocation, two-stage FDD and the adaptive
//! CBF safety filter, composed into a closed loop. Pure, like the physics.

pub mod allocation;
pub mod allocation_lsq;
pub mod cancdo;
pub mod closed_loop;
pub mod controller;
pub mod fdd;
mod flight_loop;
pub mod governor;
pub mod navigation;
pub mod outer;
pub mod outer_safety;
pub mod report;
pub mod safety;
pub mod scenario;
mod scorer;
pub mod timeseries;
pub mod trajectory;
pub mod updraft_escape;
