//! The closed loop (paper Fig. 3) of one scenario: [`FlightSetup`] builds what
//! does not change from flight to flight and flies the paper's controller
//! ([`FlightSetup::fly`]) or any other [`Controller`] ([`FlightSetup::fly_with`]),
//! returning a [`FlightReport`].
//!
//! The parts: the controller's step (`controller`: measurement and reference
//! in, rotor throttles out), the loop that ties it to the plant at the
//! scenario's rates (`flight_loop`), and the scorer of the FlightReport
//! metrics (`scorer`). Order within one control period: measure → reference →
//! controller (vertical navigation → outer loop every k-th period → command
//! filter → FDD → inner loop → allocation → safety filter → throttles) →
//! score → plant steps. Randomness: one ChaCha8 seed per flight, with
//! separate streams for the controller's ELM draws, turbulence and sensor
//! noise, so a flight replays from its seed.

use crate::config_error::ConfigError;
use crate::control::cancdo::NominalModel;
use crate::control::controller::{Controller, PaperControllerDesign};
use crate::control::flight_loop::{stream, FlightLoop, STREAM_CONTROLLER};
use crate::control::report::FlightReport;
use crate::control::scenario::Scenario;
use crate::control::timeseries::Timeseries;
use crate::control::trajectory::Trajectory;
use crate::plant::Plant;
use crate::trim::{allocation_matrix, hover_trim};
use crate::vehicle::Vehicle;

/// Everything about a scenario that does not change from flight to flight:
/// built once, shared by every run of a campaign.
#[derive(Debug, Clone)]
pub struct FlightSetup {
    /// The scenario.
    pub scenario: Scenario,
    plant: Plant,
    trajectory: Trajectory,
    plant_steps_per_inner: u64,
    /// Hover-trim rotor speeds at the trajectory's start: the initial state.
    omega0: Vec<f64>,
    /// The paper's controller as every flight starts it.
    controller: PaperControllerDesign,
}

impl FlightSetup {
    /// Validates `scenario` and builds the shared parts.
    pub fn new(scenario: &Scenario) -> Result<Self, ConfigError> {
        scenario.validate()?;
        let nominal_vehicle =
            Vehicle::new(scenario.vehicle.clone()).map_err(|e| e.within("vehicle"))?;
        let flown = Vehicle::new(scenario.flown_vehicle()).map_err(|e| e.within("uncertainty"))?;
        let plant = Plant::new(flown, scenario.plant.clone()).map_err(|e| e.within("plant"))?;
        // G of eq. 42 from the nominal vehicle (the controller does not know the CoG offset).
        let nominal_plant = Plant::new(nominal_vehicle.clone(), scenario.plant.clone())
            .map_err(|e| e.within("plant"))?;
        let g = allocation_matrix(&nominal_plant);
        let c = &scenario.controller;
        let inner_dt = 1.0 / c.inner_rate_hz;
        let trajectory = scenario.trajectory.build();
        let omega0 = match hover_trim(&plant, -trajectory.start().position.z) {
            Ok(t) => t.omega_rad_s,
            Err(e) => {
                return Err(ConfigError::new(
                    "uncertainty",
                    format!("the flown vehicle cannot hover: {e}"),
                ))
            }
        };
        let controller = PaperControllerDesign::new(
            c,
            &scenario.safety,
            &nominal_vehicle,
            g,
            trajectory.start().position.xy(),
            &omega0,
            &trajectory,
        )?;
        Ok(Self {
            scenario: scenario.clone(),
            plant,
            trajectory,
            omega0,
            controller,
            plant_steps_per_inner: (inner_dt / scenario.plant.dt_s).round() as u64,
        })
    }

    /// The plant flown.
    pub fn plant(&self) -> &Plant {
        &self.plant
    }

    /// The paper's controller as every flight starts it.
    pub fn paper_controller(&self) -> &PaperControllerDesign {
        &self.controller
    }

    /// The controller's nominal model, against which the true uncertainty U
    /// is scored (eq. 74).
    pub fn nominal_model(&self) -> NominalModel {
        self.controller.nominal()
    }

    /// Flies the scenario with the paper's controller and `seed`; records a
    /// time series if asked.
    pub fn fly(&self, seed: u64, timeseries: Option<&mut Timeseries>) -> FlightReport {
        self.fly_seeds(StreamSeeds::of(seed), timeseries)
    }

    /// [`Self::fly`] with each of the flight's random streams from its own
    /// seed: `fly(s)` is `fly_seeds(StreamSeeds::of(s))`. Lets a study tell
    /// which stream a flight's outcome depends on.
    pub fn fly_seeds(
        &self,
        seeds: StreamSeeds,
        timeseries: Option<&mut Timeseries>,
    ) -> FlightReport {
        let mut controller = self
            .controller
            .controller(&mut stream(seeds.controller, STREAM_CONTROLLER));
        self.loop_of()
            .fly(&mut controller, seeds.turbulence, seeds.sensors, timeseries)
    }

    /// Flies the scenario with `controller` (fresh for this flight), stepped
    /// once per control period (`controller.inner_rate_hz`), with the
    /// turbulence and sensor noise of `seed`; records a time series if asked.
    pub fn fly_with<C: Controller + ?Sized>(
        &self,
        controller: &mut C,
        seed: u64,
        timeseries: Option<&mut Timeseries>,
    ) -> FlightReport {
        self.loop_of().fly(controller, seed, seed, timeseries)
    }

    fn loop_of(&self) -> FlightLoop<'_> {
        FlightLoop {
            scenario: &self.scenario,
            plant: &self.plant,
            trajectory: &self.trajectory,
            omega0: &self.omega0,
            scoring_model: self.controller.nominal(),
            plant_steps_per_period: self.plant_steps_per_inner,
        }
    }
}

/// The seeds of a flight's three random streams: the controller's ELM draws,
/// the turbulence, and the sensor noise. A flight with seed `s` uses `s` for
/// all three (each its own ChaCha8 stream id).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct StreamSeeds {
    /// The controller's draws (the ELM centres and widths, §4).
    pub controller: u64,
    /// The Dryden turbulence.
    pub turbulence: u64,
    /// The sensor noise.
    pub sensors: u64,
}

impl StreamSeeds {
    /// The streams of the flight with seed `seed`.
    pub fn of(seed: u64) -> Self {
        Self {
            controller: seed,
            turbulence: seed,
            sensors: seed,
        }
    }
}
