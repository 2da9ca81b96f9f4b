//! The loop that ties a [`Controller`] to the plant: sensors, the reference,
//! one controller step per control period with its throttles held over the
//! plant's steps, the scorer, the time series and the end of the flight.
//!
//! Order within one control period (RotorPy-style fixed composition):
//! measure → reference → controller step → score → record → plant steps.
//! Randomness: one ChaCha8 seed per flight, with separate streams for the
//! controller (its own, drawn by whoever builds it), turbulence and sensor
//! noise, so a flight replays from its seed.

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

use crate::control::cancdo::NominalModel;
use crate::control::controller::Controller;
use crate::control::report::FlightReport;
use crate::control::scenario::Scenario;
use crate::control::scorer::Scorer;
use crate::control::timeseries::Timeseries;
use crate::control::trajectory::Trajectory;
use crate::plant::{Plant, StepOutcome};
use crate::rigid_body::RigidBodyState;

/// RNG streams of one flight (ChaCha8 stream ids).
pub(crate) const STREAM_CONTROLLER: u64 = 1;
const STREAM_TURBULENCE: u64 = 2;
const STREAM_SENSORS: u64 = 3;

/// The RNG of stream `id` of the flight with `seed`.
pub(crate) fn stream(seed: u64, id: u64) -> ChaCha8Rng {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    rng.set_stream(id);
    rng
}

/// What one flight of a scenario flies, whatever the controller.
#[derive(Debug, Clone, Copy)]
pub(crate) struct FlightLoop<'a> {
    pub(crate) scenario: &'a Scenario,
    pub(crate) plant: &'a Plant,
    pub(crate) trajectory: &'a Trajectory,
    /// Rotor speeds of the initial state (hover trim at the trajectory's start).
    pub(crate) omega0: &'a [f64],
    /// The nominal model the true uncertainty is scored against (eq. 74).
    pub(crate) scoring_model: NominalModel,
    /// Plant steps per control period.
    pub(crate) plant_steps_per_period: u64,
}

impl FlightLoop<'_> {
    /// Flies `controller` from trimmed hover at the trajectory's first point
    /// for the scenario's duration (or until the plant leaves flight) with
    /// the turbulence of `turbulence_seed` and the sensor noise of
    /// `sensor_seed`; records a time series if asked.
    pub(crate) fn fly<C: Controller + ?Sized>(
        &self,
        controller: &mut C,
        turbulence_seed: u64,
        sensor_seed: u64,
        mut timeseries: Option<&mut Timeseries>,
    ) -> FlightReport {
        let sc = self.scenario;
        let plant = self.plant;
        let n = plant.vehicle.rotor_count();
        let mut turbulence_rng = stream(turbulence_seed, STREAM_TURBULENCE);
        let mut sensor_rng = stream(sensor_seed, STREAM_SENSORS);
        let env = &sc.environment;

        let start = self.trajectory.start();
        let body0 = RigidBodyState {
            position_ned: start.position,
            velocity_b: nalgebra::Vector3::zeros(),
            attitude: crate::rigid_body::attitude_from_euler(0.0, 0.0, start.yaw),
            body_rates_b: nalgebra::Vector3::zeros(),
        };
        let mut state = plant.initial_state(body0, self.omega0, env, &mut turbulence_rng);

        let dt = 1.0 / sc.controller.inner_rate_hz;
        let mut scorer = Scorer::new(sc, self.scoring_model, n);
        let ticks = (sc.duration_s / dt).round() as u64;
        let mut outcome = StepOutcome::Flying;
        let mut meas = crate::sensors::Measurement::zeroed(n);
        for k in 0..ticks {
            let t = k as f64 * dt;
            plant.measure_into(&state, sc.sensors.noise_scale, &mut sensor_rng, &mut meas);
            let r = self.trajectory.sample(t);
            let out = controller.step(&meas, &r);
            let scored = scorer.score(t, dt, &state, &r, &out);
            if let Some(ts) = timeseries.as_deref_mut() {
                // What the rotors give for this period's throttle at its
                // start: the thrust a command turned into (read only; the
                // flight is the same with or without a time series).
                let (_, rotors) = plant.rotor_loads(&state, env, out.throttle);
                let wind = plant.air_velocity_ned(&state, env, state.t(plant));
                ts.push(
                    t,
                    &r,
                    &out,
                    &scored,
                    &wind,
                    &state.rotor_speed_rad_s,
                    &rotors,
                );
            }
            for _ in 0..self.plant_steps_per_period {
                outcome = plant.step(&mut state, env, out.throttle, &mut turbulence_rng);
                if !outcome.is_flying() {
                    break;
                }
            }
            if !outcome.is_flying() {
                break;
            }
        }
        scorer.finish(state.t(plant), &outcome)
    }
}
