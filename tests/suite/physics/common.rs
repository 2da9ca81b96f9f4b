//! Builders shared by the physics tests.

use gauntlet_engine::loads::ModelOptions;
use gauntlet_engine::plant::{Envelope, Environment, Plant, PlantConfig, PlantState};
use gauntlet_engine::rigid_body::RigidBodyState;
use gauntlet_engine::vehicle::{Vehicle, VehicleParams};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

/// The default vehicle (docs/design-choices.md §2) with `options` and an envelope no test reaches.
pub fn plant_with(params: VehicleParams, options: ModelOptions) -> Plant {
    let config = PlantConfig {
        options,
        envelope: Envelope {
            max_speed_m_s: 1e6,
            max_body_rate_rad_s: 1e3,
            max_tilt_deg: 1e3,
            max_distance_m: 1e9,
            max_altitude_m: 1e9,
        },
        ..PlantConfig::default()
    };
    Plant::new(Vehicle::new(params).unwrap(), config).unwrap()
}

/// Every part of the force model off.
pub fn no_aero() -> ModelOptions {
    ModelOptions {
        body_drag: false,
        rod_drag: false,
        ground_effect: false,
        h_forces: false,
        rotor_gyroscopics: true,
    }
}

/// A state at `body` with rotor speeds `omega` in calm air.
pub fn state_at(
    plant: &Plant,
    body: RigidBodyState,
    omega: &[f64],
    env: &Environment,
) -> PlantState {
    plant.initial_state(body, omega, env, &mut ChaCha8Rng::seed_from_u64(0))
}
