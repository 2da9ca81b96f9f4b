//! Open-loop flights: the plant alone, at fixed throttles. Used by the
//! step-convergence check and the plant benchmark.

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

use crate::disturbance::DisturbanceTorque;
use crate::plant::{Environment, Plant, PlantState, StepOutcome};
use crate::trim::{hover_trim, trimmed_state, TrimError};
use crate::wind::WindConfig;

/// Result of an open-loop flight.
#[derive(Debug, Clone)]
pub struct OpenLoopFlight {
    /// Final state.
    pub state: PlantState,
    /// How it ended (`Flying` if it lasted the whole time).
    pub outcome: StepOutcome,
    /// Steps taken.
    pub steps: u64,
    /// Simulated time flown \[s\].
    pub sim_time_s: f64,
}

/// The paper's §4 environment without faults: steady wind, shear, gusts,
/// Dryden turbulence and the eq. 70 torques.
pub fn paper_weather() -> Environment {
    Environment {
        wind: WindConfig::paper(),
        disturbance: DisturbanceTorque::paper(),
        ..Environment::default()
    }
}

/// Flies `seconds` from the hover trim at `altitude_m`, holding the trim
/// throttles, in `env`, with turbulence drawn from a ChaCha8 stream seeded by
/// `seed`. Stops early if the outcome is not `Flying`.
pub fn fly_trimmed(
    plant: &Plant,
    env: &Environment,
    altitude_m: f64,
    seconds: f64,
    seed: u64,
) -> Result<OpenLoopFlight, TrimError> {
    let trim = hover_trim(plant, altitude_m)?;
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut state = plant.initial_state(
        trimmed_state(altitude_m, 0.0),
        &trim.omega_rad_s,
        env,
        &mut rng,
    );
    let steps = (seconds / plant.config.dt_s).round() as u64;
    let mut outcome = StepOutcome::Flying;
    let mut taken = 0;
    while taken < steps && outcome.is_flying() {
        outcome = plant.step(&mut state, env, &trim.throttle, &mut rng);
        taken += 1;
    }
    Ok(OpenLoopFlight {
        sim_time_s: state.t(plant),
        state,
        outcome,
        steps: taken,
    })
}
