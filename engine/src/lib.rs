//! Gauntlet's flight physics (paper §2 and Appendix A): the 18-rotor air taxi,
//! its BEMT rotors and BLDC motors, wind, faults and sensors, integrated by a
//! fixed-step [`plant::Plant`].
//!
//! Everything here is pure: no I/O, threads, global state or logging; every
//! random draw comes from an RNG the caller passes in.
//!
//! ```
//! use gauntlet_engine::{plant::{Environment, Plant, PlantConfig}, trim, vehicle::{Vehicle, VehicleParams}};
//! use rand::SeedableRng;
//!
//! let plant = Plant::new(Vehicle::new(VehicleParams::default()).unwrap(), PlantConfig::default()).unwrap();
//! let hover = trim::hover_trim(&plant, 100.0).unwrap();
//! let env = Environment::default();
//! let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(1);
//! let mut state = plant.initial_state(trim::trimmed_state(100.0, 0.0), &hover.omega_rad_s, &env, &mut rng);
//! let throttle = hover.throttle.clone();
//! for _ in 0..200 {
//!     assert!(plant.step(&mut state, &env, &throttle, &mut rng).is_flying());
//! }
//! // One second of trimmed hover in still air: the vehicle stays put.
//! assert!((state.altitude_m() - 100.0).abs() < 1e-3);
//! ```
#![deny(missing_docs)]

pub mod bench_cases;
pub mod campaign;
pub mod config_error;
pub mod control;
pub mod disturbance;
pub mod faults;
pub mod isa;
pub(crate) mod linalg;
pub mod loads;
pub mod motor;
pub mod open_loop;
pub mod plant;
pub mod rigid_body;
pub mod rotor;
pub mod sensors;
pub mod trim;
pub mod vehicle;
pub mod wind;

pub use config_error::ConfigError;
