//! The plant: vehicle + environment, integrated with fixed-step RK4.
//!
//! The run loop calls [`Plant::step`] with throttle commands and gets back a
//! [`StepOutcome`]; [`Plant::measure`] gives the noisy sensor readings. The
//! plant ([`Plant`], [`Environment`]) is immutable and shared; each run owns a
//! [`PlantState`] and the RNGs it passes in.

use nalgebra::{Quaternion, UnitQuaternion, Vector3};
use rand::Rng;
use serde::{Deserialize, Serialize};

use crate::config_error::{positive, ConfigError};
use crate::disturbance::DisturbanceTorque;
use crate::faults::FaultSchedule;
use crate::loads::{airframe_loads, LoadInputs, ModelOptions, RotorLoad};
use crate::rigid_body::{self, MassProperties, RigidBodyRates, RigidBodyState};
use crate::sensors::{self, Measurement};
use crate::vehicle::Vehicle;
use crate::wind::dryden::TurbulenceState;
use crate::wind::{WindConfig, WindDirections};

/// Integration settings and the sanity envelope.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct PlantConfig {
    /// RK4 step \[s\]. 10 ms by default, one step per control period: halving
    /// it barely moves the metrics (docs/validation.md, "Convergence of the
    /// integration step").
    pub dt_s: f64,
    /// Turbulence update interval \[s\], a whole multiple of `dt_s`; the Dryden
    /// sample is held in between, so halving `dt_s` leaves the gust field the same.
    pub turbulence_dt_s: f64,
    /// Parts of the force model.
    pub options: ModelOptions,
    /// Beyond these the flight is over.
    pub envelope: Envelope,
}

/// Limits of a sane flight; leaving them ends the run as [`StepOutcome::LeftEnvelope`].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Envelope {
    /// Ground speed \[m/s\].
    pub max_speed_m_s: f64,
    /// |ω| of the airframe \[rad/s\].
    pub max_body_rate_rad_s: f64,
    /// Tilt of the body z axis from the vertical \[deg\].
    pub max_tilt_deg: f64,
    /// Horizontal distance from the origin \[m\].
    pub max_distance_m: f64,
    /// Altitude \[m\].
    pub max_altitude_m: f64,
}

impl Default for PlantConfig {
    fn default() -> Self {
        Self {
            dt_s: 0.01,
            turbulence_dt_s: 0.01,
            options: ModelOptions::default(),
            envelope: Envelope::default(),
        }
    }
}

impl Default for Envelope {
    fn default() -> Self {
        Self {
            max_speed_m_s: 100.0,
            max_body_rate_rad_s: 6.0,
            max_tilt_deg: 90.0,
            max_distance_m: 100_000.0,
            max_altitude_m: 10_000.0,
        }
    }
}

impl PlantConfig {
    /// Checks the step sizes and the envelope.
    pub fn validate(&self) -> Result<(), ConfigError> {
        positive("dt_s", self.dt_s)?;
        positive("turbulence_dt_s", self.turbulence_dt_s)?;
        let ratio = self.turbulence_dt_s / self.dt_s;
        if ratio < 1.0 - 1e-9 || (ratio - ratio.round()).abs() > 1e-6 {
            return Err(ConfigError::new(
                "turbulence_dt_s",
                format!(
                    "must be a whole multiple of dt_s ({}), got {}",
                    self.dt_s, self.turbulence_dt_s
                ),
            ));
        }
        let e = &self.envelope;
        positive("envelope.max_speed_m_s", e.max_speed_m_s)?;
        positive("envelope.max_body_rate_rad_s", e.max_body_rate_rad_s)?;
        positive("envelope.max_tilt_deg", e.max_tilt_deg)?;
        positive("envelope.max_distance_m", e.max_distance_m)?;
        positive("envelope.max_altitude_m", e.max_altitude_m)?;
        Ok(())
    }

    fn turbulence_every(&self) -> u64 {
        (self.turbulence_dt_s / self.dt_s).round().max(1.0) as u64
    }
}

/// Everything outside the vehicle that acts on it: wind, torques, faults.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Environment {
    /// Wind (Appendix A).
    pub wind: WindConfig,
    /// External torques (eq. 70).
    pub disturbance: DisturbanceTorque,
    /// Actuator faults (eq. 72).
    pub faults: FaultSchedule,
}

impl Environment {
    /// Checks every part against a vehicle with `rotor_count` rotors.
    pub fn validate(&self, rotor_count: usize) -> Result<(), ConfigError> {
        self.wind.validate().map_err(|e| e.within("wind"))?;
        self.disturbance
            .validate()
            .map_err(|e| e.within("disturbance"))?;
        self.faults
            .validate(rotor_count)
            .map_err(|e| e.within("faults"))?;
        Ok(())
    }
}

/// How a step ended. Anything but `Flying` ends the flight; none of them panics.
#[derive(Debug, Clone, PartialEq)]
pub enum StepOutcome {
    /// All is well.
    Flying,
    /// The state became NaN or infinite.
    Diverged {
        /// Which part of the state.
        what: &'static str,
    },
    /// The skids reached the ground (altitude 0).
    GroundImpact {
        /// Vertical speed at impact, positive down \[m/s\].
        vertical_speed_m_s: f64,
    },
    /// A limit of the [`Envelope`] was passed.
    LeftEnvelope {
        /// Which limit.
        what: &'static str,
        /// The value that passed it.
        value: f64,
    },
}

impl StepOutcome {
    /// True while the flight goes on.
    pub fn is_flying(&self) -> bool {
        matches!(self, Self::Flying)
    }
}

/// Per-run state: the airframe, the rotors and the turbulence filters.
#[derive(Debug, Clone)]
pub struct PlantState {
    /// Steps taken; t = step_index · dt exactly.
    pub step_index: u64,
    /// Airframe state.
    pub body: RigidBodyState,
    /// Rotor speeds ω_j \[rad/s\].
    pub rotor_speed_rad_s: Vec<f64>,
    /// The run's Dryden filters (not part of the vehicle).
    pub turbulence: TurbulenceState,
    /// Throttles applied during the last step (after stuck faults).
    pub applied_throttle: Vec<f64>,
    /// Each rotor's last λ_i: the Newton warm start of eq. 19.
    lambda_i: Vec<f64>,
    scratch: Scratch,
}

/// Per-step buffers, kept to avoid allocation in the loop.
#[derive(Debug, Clone)]
struct Scratch {
    alpha: Vec<f64>,
    loads: Vec<RotorLoad>,
    stage_speed: Vec<f64>,
    k_speed: [Vec<f64>; 4],
}

impl PlantState {
    /// Time \[s\].
    pub fn t(&self, plant: &Plant) -> f64 {
        self.step_index as f64 * plant.config.dt_s
    }

    /// Velocity in NED \[m/s\].
    pub fn velocity_ned(&self) -> Vector3<f64> {
        self.body.attitude * self.body.velocity_b
    }

    /// Altitude of the CoG above the ground \[m\].
    pub fn altitude_m(&self) -> f64 {
        -self.body.position_ned.z
    }
}

/// The immutable simulated world of one vehicle.
#[derive(Debug, Clone)]
pub struct Plant {
    /// The vehicle.
    pub vehicle: Vehicle,
    /// Integration settings.
    pub config: PlantConfig,
    mass: MassProperties,
}

/// Inputs held constant over one RK4 step.
struct StepInputs<'a> {
    t0: f64,
    env: &'a Environment,
    /// `env.wind.directions()`, once per step rather than once per stage.
    wind_dirs: WindDirections,
    throttle: &'a [f64],
}

impl Plant {
    /// A plant for `vehicle` with `config` (validated).
    pub fn new(vehicle: Vehicle, config: PlantConfig) -> Result<Self, ConfigError> {
        config.validate()?;
        let p = &vehicle.params;
        let mass = MassProperties {
            mass_kg: p.mass_kg,
            inertia: vehicle.inertia,
            inertia_inv: vehicle.inertia_inv,
            gravity_m_s2: p.gravity_m_s2,
        };
        Ok(Self {
            vehicle,
            config,
            mass,
        })
    }

    /// A state at `body`, rotors at `rotor_speed`, turbulence drawn from its
    /// stationary distribution with `rng`.
    pub fn initial_state<R: Rng + ?Sized>(
        &self,
        body: RigidBodyState,
        rotor_speed: &[f64],
        env: &Environment,
        rng: &mut R,
    ) -> PlantState {
        let n = self.vehicle.rotor_count();
        assert_eq!(rotor_speed.len(), n, "one rotor speed per rotor");
        PlantState {
            step_index: 0,
            body,
            rotor_speed_rad_s: rotor_speed.to_vec(),
            turbulence: TurbulenceState::stationary(&env.wind.turbulence, rng),
            applied_throttle: vec![0.0; n],
            lambda_i: vec![self.vehicle.lambda_i_hover; n],
            scratch: Scratch {
                alpha: vec![1.0; n],
                loads: vec![RotorLoad::default(); n],
                stage_speed: vec![0.0; n],
                k_speed: std::array::from_fn(|_| vec![0.0; n]),
            },
        }
    }

    /// Total air velocity at the CoG, NED (eq. A.1).
    pub fn air_velocity_ned(&self, state: &PlantState, env: &Environment, t: f64) -> Vector3<f64> {
        env.wind
            .air_velocity_ned(&state.turbulence, state.altitude_m(), t)
    }

    /// Advances one RK4 step of `config.dt_s` with `throttle` (one per rotor,
    /// held over the step). Turbulence advances first when due, drawing from
    /// `rng`; faults are sampled at the start of the step.
    pub fn step<R: Rng + ?Sized>(
        &self,
        state: &mut PlantState,
        env: &Environment,
        throttle: &[f64],
        rng: &mut R,
    ) -> StepOutcome {
        let h = self.config.dt_s;
        let t0 = state.t(self);
        let wind_dirs = env.wind.directions();
        if state.step_index % self.config.turbulence_every() == 0
            && env.wind.turbulence.w20_m_s > 0.0
        {
            let mean = env
                .wind
                .mean_wind_ned_toward(&wind_dirs, state.altitude_m(), t0);
            let airspeed = (state.velocity_ned() - mean).norm();
            state.turbulence.step(
                &env.wind.turbulence,
                state.altitude_m(),
                airspeed,
                self.config.turbulence_dt_s,
                rng,
            );
        }
        state.applied_throttle.copy_from_slice(throttle);
        env.faults.apply_stuck(t0, &mut state.applied_throttle);
        let mut scratch = std::mem::replace(&mut state.scratch, Scratch::empty());
        env.faults.alphas_into(t0, &mut scratch.alpha);

        let mut lambda = std::mem::take(&mut state.lambda_i);
        let inputs = StepInputs {
            t0,
            env,
            wind_dirs,
            throttle: &state.applied_throttle,
        };
        let s0 = state.body;
        let w0 = &state.rotor_speed_rad_s;
        // k1..k4 of classic RK4.
        let [k1w, k2w, k3w, k4w] = &mut scratch.k_speed;
        let k1 = self.stage(
            state,
            &inputs,
            0.0,
            &s0,
            w0,
            &scratch.alpha,
            &mut lambda,
            &mut scratch.loads,
            k1w,
        );
        let s1 = advance(&s0, &k1, 0.5 * h);
        axpy(&mut scratch.stage_speed, w0, 0.5 * h, k1w);
        let k2 = self.stage(
            state,
            &inputs,
            0.5 * h,
            &s1,
            &scratch.stage_speed,
            &scratch.alpha,
            &mut lambda,
            &mut scratch.loads,
            k2w,
        );
        let s2 = advance(&s0, &k2, 0.5 * h);
        axpy(&mut scratch.stage_speed, w0, 0.5 * h, k2w);
        let k3 = self.stage(
            state,
            &inputs,
            0.5 * h,
            &s2,
            &scratch.stage_speed,
            &scratch.alpha,
            &mut lambda,
            &mut scratch.loads,
            k3w,
        );
        let s3 = advance(&s0, &k3, h);
        axpy(&mut scratch.stage_speed, w0, h, k3w);
        let k4 = self.stage(
            state,
            &inputs,
            h,
            &s3,
            &scratch.stage_speed,
            &scratch.alpha,
            &mut lambda,
            &mut scratch.loads,
            k4w,
        );

        let sum = RigidBodyRates {
            position_dot: k1.position_dot
                + 2.0 * (k2.position_dot + k3.position_dot)
                + k4.position_dot,
            velocity_dot: k1.velocity_dot
                + 2.0 * (k2.velocity_dot + k3.velocity_dot)
                + k4.velocity_dot,
            attitude_dot: k1.attitude_dot
                + (k2.attitude_dot + k3.attitude_dot) * 2.0
                + k4.attitude_dot,
            body_rates_dot: k1.body_rates_dot
                + 2.0 * (k2.body_rates_dot + k3.body_rates_dot)
                + k4.body_rates_dot,
        };
        state.body = advance(&s0, &sum, h / 6.0);
        for j in 0..state.rotor_speed_rad_s.len() {
            let dw = k1w[j] + 2.0 * (k2w[j] + k3w[j]) + k4w[j];
            // Current ≥ 0 and drag ≥ 0 keep ω ≥ 0 in the continuous model; clamp RK4's overshoot.
            state.rotor_speed_rad_s[j] = (state.rotor_speed_rad_s[j] + h / 6.0 * dw).max(0.0);
        }
        state.lambda_i = lambda;
        state.scratch = scratch;
        state.step_index += 1;
        self.check(state)
    }

    crate::isa::kernel! {
        /// One evaluation of the full right-hand side at t0 + `dt`, a kernel of
        /// [`crate::isa`] (the widest vectors the CPU has, the same bits).
        fn stage / stage_wide => stage_portable(
            &self,
            state: &PlantState,
            inputs: &StepInputs<'_>,
            dt: f64,
            body: &RigidBodyState,
            rotor_speed: &[f64],
            alpha: &[f64],
            lambda: &mut [f64],
            loads: &mut [RotorLoad],
            speed_dot: &mut [f64],
        ) -> RigidBodyRates
    }

    /// [`Self::stage`] as written, for whichever build inlines it.
    #[allow(clippy::too_many_arguments)]
    #[inline(always)]
    fn stage_portable(
        &self,
        state: &PlantState,
        inputs: &StepInputs<'_>,
        dt: f64,
        body: &RigidBodyState,
        rotor_speed: &[f64],
        alpha: &[f64],
        lambda: &mut [f64],
        loads: &mut [RotorLoad],
        speed_dot: &mut [f64],
    ) -> RigidBodyRates {
        let t = inputs.t0 + dt;
        let altitude = -body.position_ned.z;
        let air = inputs.env.wind.air_velocity_ned_toward(
            &inputs.wind_dirs,
            &state.turbulence,
            altitude,
            t,
        );
        let load_inputs = LoadInputs {
            air_velocity_ned: air,
            throttle: inputs.throttle,
            alpha,
            disturbance_b: inputs.env.disturbance.torque_b(t),
            options: self.config.options,
        };
        let body_loads = airframe_loads(
            &self.vehicle,
            body,
            rotor_speed,
            &load_inputs,
            lambda,
            loads,
        );
        for (d, l) in speed_dot.iter_mut().zip(loads.iter()) {
            *d = l.omega_dot;
        }
        rigid_body::derivative(&self.mass, body, &body_loads)
    }

    /// The rotors' loads at the current state with `throttle` (for trim, logs and
    /// the true uncertainty a controller is scored against). Faults at `state`'s time.
    pub fn rotor_loads(
        &self,
        state: &PlantState,
        env: &Environment,
        throttle: &[f64],
    ) -> (crate::rigid_body::BodyLoads, Vec<RotorLoad>) {
        let n = self.vehicle.rotor_count();
        let t = state.t(self);
        let mut alpha = vec![1.0; n];
        env.faults.alphas_into(t, &mut alpha);
        let mut applied = throttle.to_vec();
        env.faults.apply_stuck(t, &mut applied);
        let mut lambda = state.lambda_i.clone();
        let mut loads = vec![RotorLoad::default(); n];
        let inputs = LoadInputs {
            air_velocity_ned: self.air_velocity_ned(state, env, t),
            throttle: &applied,
            alpha: &alpha,
            disturbance_b: env.disturbance.torque_b(t),
            options: self.config.options,
        };
        let body = airframe_loads(
            &self.vehicle,
            &state.body,
            &state.rotor_speed_rad_s,
            &inputs,
            &mut lambda,
            &mut loads,
        );
        (body, loads)
    }

    /// Noisy measurements of `state` (sensor noise × `noise_scale`), drawn from `rng`.
    pub fn measure<R: Rng + ?Sized>(
        &self,
        state: &PlantState,
        noise_scale: f64,
        rng: &mut R,
    ) -> Measurement {
        let mut m = Measurement::zeroed(self.vehicle.rotor_count());
        self.measure_into(state, noise_scale, rng, &mut m);
        m
    }

    /// [`Self::measure`] into `out`, reusing its buffers (the same draws, the
    /// same values).
    pub fn measure_into<R: Rng + ?Sized>(
        &self,
        state: &PlantState,
        noise_scale: f64,
        rng: &mut R,
        out: &mut Measurement,
    ) {
        let motor = &self.vehicle.params.motor;
        out.t = state.t(self);
        out.euler_rad = rigid_body::euler_angles(&state.body.attitude);
        out.body_rates_rad_s = state.body.body_rates_b;
        out.position_ned_m = state.body.position_ned;
        out.velocity_ned_m_s = state.velocity_ned();
        out.rotor_speed_rad_s.clear();
        out.rotor_speed_rad_s
            .extend_from_slice(&state.rotor_speed_rad_s);
        out.current_a.clear();
        out.current_a.extend(
            state
                .applied_throttle
                .iter()
                .zip(&state.rotor_speed_rad_s)
                .map(|(&s, &w)| crate::motor::current(motor, s, w)),
        );
        sensors::add_noise(out, &self.vehicle.params.sensors, noise_scale, rng);
    }

    /// Finiteness, ground and envelope checks after a step.
    fn check(&self, state: &PlantState) -> StepOutcome {
        let b = &state.body;
        let q = b.attitude.quaternion();
        if !b.position_ned.iter().all(|x| x.is_finite()) {
            return StepOutcome::Diverged { what: "position" };
        }
        if !b.velocity_b.iter().all(|x| x.is_finite()) {
            return StepOutcome::Diverged { what: "velocity" };
        }
        if !(q.coords.iter().all(|x| x.is_finite()) && b.body_rates_b.iter().all(|x| x.is_finite()))
        {
            return StepOutcome::Diverged { what: "attitude" };
        }
        if !state.rotor_speed_rad_s.iter().all(|x| x.is_finite()) {
            return StepOutcome::Diverged {
                what: "rotor speed",
            };
        }
        let g = &self.vehicle.params.geometry;
        let skid_altitude =
            state.altitude_m() - (g.rotor_plane_above_skids_m - g.rotor_plane_above_cog_m);
        let v_ned = state.velocity_ned();
        if skid_altitude < 0.0 {
            return StepOutcome::GroundImpact {
                vertical_speed_m_s: v_ned.z,
            };
        }
        let e = &self.config.envelope;
        let speed = v_ned.norm();
        if speed > e.max_speed_m_s {
            return StepOutcome::LeftEnvelope {
                what: "speed",
                value: speed,
            };
        }
        let rate = b.body_rates_b.norm();
        if rate > e.max_body_rate_rad_s {
            return StepOutcome::LeftEnvelope {
                what: "body rate",
                value: rate,
            };
        }
        // Tilt: angle between body z and NED z; cos = (R_LB e_z)·e_z = R_33.
        let tilt = (b.attitude.to_rotation_matrix()[(2, 2)])
            .clamp(-1.0, 1.0)
            .acos()
            .to_degrees();
        if tilt > e.max_tilt_deg {
            return StepOutcome::LeftEnvelope {
                what: "tilt",
                value: tilt,
            };
        }
        let distance = b.position_ned.xy().norm();
        if distance > e.max_distance_m {
            return StepOutcome::LeftEnvelope {
                what: "distance",
                value: distance,
            };
        }
        if state.altitude_m() > e.max_altitude_m {
            return StepOutcome::LeftEnvelope {
                what: "altitude",
                value: state.altitude_m(),
            };
        }
        StepOutcome::Flying
    }
}

impl Scratch {
    fn empty() -> Self {
        Self {
            alpha: Vec::new(),
            loads: Vec::new(),
            stage_speed: Vec::new(),
            k_speed: Default::default(),
        }
    }
}

/// s0 + h·k, quaternion renormalised.
#[inline]
fn advance(s0: &RigidBodyState, k: &RigidBodyRates, h: f64) -> RigidBodyState {
    let q: Quaternion<f64> = s0.attitude.quaternion() + k.attitude_dot * h;
    RigidBodyState {
        position_ned: s0.position_ned + k.position_dot * h,
        velocity_b: s0.velocity_b + k.velocity_dot * h,
        attitude: UnitQuaternion::new_normalize(q),
        body_rates_b: s0.body_rates_b + k.body_rates_dot * h,
    }
}

/// out = x + a·y.
#[inline]
fn axpy(out: &mut [f64], x: &[f64], a: f64, y: &[f64]) {
    for ((o, &xi), &yi) in out.iter_mut().zip(x).zip(y) {
        *o = xi + a * yi;
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{open_loop::paper_weather, trim, vehicle::VehicleParams};
    use rand::SeedableRng;

    #[test]
    fn measure_into_a_used_buffer_equals_measure() {
        // The closed loop keeps one Measurement for a flight: filling a buffer
        // that holds another instant's values must give what `measure` gives,
        // from the same RNG state, and leave the RNG in the same state.
        let plant = Plant::new(
            Vehicle::new(VehicleParams::default()).unwrap(),
            PlantConfig::default(),
        )
        .unwrap();
        let hover = trim::hover_trim(&plant, 50.0).unwrap();
        let env = paper_weather();
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(2);
        let mut state = plant.initial_state(
            trim::trimmed_state(50.0, 0.3),
            &hover.omega_rad_s,
            &env,
            &mut rng,
        );
        let mut buffer = plant.measure(&state, 1.0, &mut rng.clone());
        for _ in 0..50 {
            assert!(plant
                .step(&mut state, &env, &hover.throttle, &mut rng)
                .is_flying());
        }
        let (mut a, mut b) = (rng.clone(), rng.clone());
        let fresh = plant.measure(&state, 1.0, &mut a);
        plant.measure_into(&state, 1.0, &mut b, &mut buffer);
        assert_eq!(buffer, fresh);
        assert_eq!(a.gen::<u64>(), b.gen::<u64>());
        assert_ne!(fresh.current_a, vec![0.0; plant.vehicle.rotor_count()]);
    }

    #[test]
    fn stage_kernel_builds_agree_bit_for_bit() {
        // `crate::isa`: the AVX2 build of the stage kernel against the portable
        // one, at every RK4 stage offset, over up to 4 s of the paper's
        // turbulent weather 1.5 m above the ground (the hubs in ground
        // effect), with unequal throttles, two faulted rotors (α = 0.4, 0)
        // and two opposite rotors stopped (the non-turning branch).
        if !crate::isa::wide_vectors() {
            eprintln!("this CPU has no AVX2: only the portable build exists here");
            return;
        }
        let plant = Plant::new(
            Vehicle::new(VehicleParams::default()).unwrap(),
            PlantConfig::default(),
        )
        .unwrap();
        let hover = trim::hover_trim(&plant, 1.5).unwrap();
        let env = paper_weather();
        let n = plant.vehicle.rotor_count();
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(5);
        let mut omega0 = hover.omega_rad_s.clone();
        omega0[5] = 0.0;
        omega0[11] = 0.0;
        let mut state = plant.initial_state(trim::trimmed_state(1.5, 0.0), &omega0, &env, &mut rng);
        let mut throttle: Vec<f64> = hover
            .throttle
            .iter()
            .enumerate()
            .map(|(j, &s)| s * (1.1 + 0.002 * (j as f64 - 8.5)))
            .collect();
        throttle[5] = 0.0;
        throttle[11] = 0.0;
        let mut alpha = vec![1.0; n];
        alpha[2] = 0.4;
        alpha[9] = 0.0;
        let p = &plant.vehicle.params;
        let hub_altitude = 1.5 + p.geometry.rotor_plane_above_cog_m;
        assert!(
            hub_altitude < 4.5 * p.rotor.radius_m,
            "K_G = 1 at {hub_altitude} m"
        );
        let mut compared = 0;
        for _ in 0..400 {
            let inputs = StepInputs {
                t0: state.t(&plant),
                env: &env,
                wind_dirs: env.wind.directions(),
                throttle: &throttle,
            };
            for dt in [0.0, 0.005, 0.01] {
                let run = |wide: bool| {
                    let mut lambda = state.lambda_i.clone();
                    let mut loads = vec![RotorLoad::default(); n];
                    let mut speed_dot = vec![0.0; n];
                    let args = (
                        &state,
                        &inputs,
                        dt,
                        &state.body,
                        &state.rotor_speed_rad_s[..],
                    );
                    let rates = if wide {
                        // SAFETY: `wide_vectors()` checked above.
                        unsafe {
                            plant.stage_wide(
                                args.0,
                                args.1,
                                args.2,
                                args.3,
                                args.4,
                                &alpha,
                                &mut lambda,
                                &mut loads,
                                &mut speed_dot,
                            )
                        }
                    } else {
                        plant.stage_portable(
                            args.0,
                            args.1,
                            args.2,
                            args.3,
                            args.4,
                            &alpha,
                            &mut lambda,
                            &mut loads,
                            &mut speed_dot,
                        )
                    };
                    format!("{rates:?} {lambda:?} {loads:?} {speed_dot:?}")
                };
                assert_eq!(run(true), run(false), "t {} dt {dt}", inputs.t0);
            }
            compared += 1;
            if !plant
                .step(&mut state, &env, &throttle, &mut rng)
                .is_flying()
            {
                break;
            }
        }
        assert!(compared >= 200, "the flight ended after {compared} steps");
        assert!(state.rotor_speed_rad_s[5] < plant.vehicle.params.rotor.min_speed_rad_s);
    }
}
