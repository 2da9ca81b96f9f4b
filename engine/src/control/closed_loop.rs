//! The closed loop (paper Fig. 3): plant, sensors, FDD, outer and inner loops,
//! allocation and the safety filter at their own rates, driven by a
//! [`Scenario`] and returning a [`FlightReport`].
//!
//! Order within one inner period (RotorPy-style fixed composition): measure →
//! reference → outer loop (every k-th period) → command filter → FDD → inner
//! loop → allocation → safety filter → throttles → plant steps. Randomness:
//! one ChaCha8 seed per flight, with separate streams for the controller's
//! ELM draws, turbulence and sensor noise, so a flight replays from its seed.

use nalgebra::{DMatrix, Matrix4, Vector2, Vector3, Vector4};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

use crate::config_error::ConfigError;
use crate::control::allocation::{AllocationMode, Allocator};
use crate::control::cancdo::{
    wrap_angle, InnerLoop, InnerMeasurement, InnerReference, NominalModel,
};
use crate::control::fdd::{AttitudeRows, Fdd, FddInputs};
use crate::control::navigation::VerticalFilter;
use crate::control::outer::{CommandFilter, OuterLoop};
use crate::control::report::{FlightOutcome, FlightReport};
use crate::control::safety::{self, FilterOutcome, SafetyFilter, SafetyInputs};
use crate::control::scenario::Scenario;
use crate::control::timeseries::Timeseries;
use crate::control::trajectory::Trajectory;
use crate::faults::FaultEvent;
use crate::motor;
use crate::plant::{Plant, StepOutcome};
use crate::rigid_body::{euler_angles, euler_rate_matrix, RigidBodyState};
use crate::trim::{allocation_matrix, hover_trim};
use crate::vehicle::Vehicle;

/// RNG streams of one flight (ChaCha8 stream ids).
const STREAM_CONTROLLER: u64 = 1;
const STREAM_TURBULENCE: u64 = 2;
const STREAM_SENSORS: u64 = 3;

/// Everything about a scenario that does not change from flight to flight:
/// built once, shared by every run of a campaign.
#[derive(Debug, Clone)]
pub struct FlightSetup {
    /// The scenario.
    pub scenario: Scenario,
    plant: Plant,
    nominal: NominalModel,
    nominal_vehicle: Vehicle,
    trajectory: Trajectory,
    g: DMatrix<f64>,
    u_max: f64,
    plant_steps_per_inner: u64,
    inner_per_outer: u64,
    /// Hover-trim rotor speeds at the trajectory's start: the initial state.
    omega0: Vec<f64>,
    /// The FDD as every flight starts it.
    fdd0: Fdd,
    /// Rows τ_x, τ_y, τ_z of G per rotor, for the safety filter's torque equalities.
    torque_rows: Vec<[f64; 3]>,
}

impl FlightSetup {
    /// Validates `scenario` and builds the shared parts.
    pub fn new(scenario: &Scenario) -> Result<Self, ConfigError> {
        scenario.validate()?;
        let nominal_vehicle =
            Vehicle::new(scenario.vehicle.clone()).map_err(|e| e.within("vehicle"))?;
        let flown = Vehicle::new(scenario.flown_vehicle()).map_err(|e| e.within("uncertainty"))?;
        let plant = Plant::new(flown, scenario.plant.clone()).map_err(|e| e.within("plant"))?;
        let p = &scenario.vehicle;
        let nominal = NominalModel {
            mass_kg: p.mass_kg,
            inertia: [
                p.inertia.ixx_kg_m2,
                p.inertia.iyy_kg_m2,
                p.inertia.izz_kg_m2,
                p.inertia.ixz_kg_m2,
            ],
            gravity_m_s2: p.gravity_m_s2,
        };
        // G of eq. 42 from the nominal vehicle (the controller does not know the CoG offset).
        let nominal_plant = Plant::new(nominal_vehicle.clone(), scenario.plant.clone())
            .map_err(|e| e.within("plant"))?;
        let g = allocation_matrix(&nominal_plant);
        let f_max = b_max(&nominal_vehicle);
        let c = &scenario.controller;
        let inner_dt = 1.0 / c.inner_rate_hz;
        let trajectory = scenario.trajectory.build();
        let n = plant.vehicle.rotor_count();
        let omega0 = match hover_trim(&plant, -trajectory.start().position.z) {
            Ok(t) => t.omega_rad_s,
            Err(e) => {
                return Err(ConfigError::new(
                    "uncertainty",
                    format!("the flown vehicle cannot hover: {e}"),
                ))
            }
        };
        let fdd0 = Fdd::new(
            &c.fdd,
            &nominal_vehicle.params.motor,
            n,
            nominal_vehicle.d_hover,
            &omega0,
        )
        .map_err(|e| e.within("controller.fdd"))?;
        if scenario.safety.enabled {
            SafetyFilter::new(&scenario.safety, n)
                .map_err(|e| ConfigError::new("safety", e.to_string()))?;
        }
        Ok(Self {
            scenario: scenario.clone(),
            plant,
            nominal,
            trajectory,
            omega0,
            fdd0,
            torque_rows: (0..g.ncols())
                .map(|j| [g[(1, j)], g[(2, j)], g[(3, j)]])
                .collect(),
            g,
            u_max: c.max_rotor_thrust_fraction * f_max,
            plant_steps_per_inner: (inner_dt / scenario.plant.dt_s).round() as u64,
            inner_per_outer: (c.inner_rate_hz / c.outer_rate_hz).round() as u64,
            nominal_vehicle,
        })
    }

    /// The plant flown.
    pub fn plant(&self) -> &Plant {
        &self.plant
    }

    /// Flies the scenario with `seed`; records a time series if asked.
    pub fn fly(&self, seed: u64, mut timeseries: Option<&mut Timeseries>) -> FlightReport {
        let sc = &self.scenario;
        let n = self.plant.vehicle.rotor_count();
        let mut controller_rng = stream(seed, STREAM_CONTROLLER);
        let mut turbulence_rng = stream(seed, STREAM_TURBULENCE);
        let mut sensor_rng = stream(seed, STREAM_SENSORS);
        let env = &sc.environment;

        // Start in trimmed hover at the trajectory's first point.
        let start = self.trajectory.start();
        let body0 = RigidBodyState {
            position_ned: start.position,
            velocity_b: Vector3::zeros(),
            attitude: crate::rigid_body::attitude_from_euler(0.0, 0.0, start.yaw),
            body_rates_b: Vector3::zeros(),
        };
        let mut state = self
            .plant
            .initial_state(body0, &self.omega0, env, &mut turbulence_rng);

        let c = &sc.controller;
        let inner_dt = 1.0 / c.inner_rate_hz;
        let outer_dt = inner_dt * self.inner_per_outer as f64;
        let mut inner = InnerLoop::new(&c.inner, self.nominal, &mut controller_rng);
        let mut outer =
            OuterLoop::new(&c.outer, c.outer_law, start.position.xy(), Vector2::zeros());
        let mut phi_filter = CommandFilter::new(0.0, c.outer.filter_zeta, c.outer.filter_omega_n);
        let mut theta_filter = CommandFilter::new(0.0, c.outer.filter_zeta, c.outer.filter_omega_n);
        let motor_params = &self.nominal_vehicle.params.motor;
        let mut fdd = self.fdd0.clone();
        let mut vertical_nav = VerticalFilter::new(&c.navigation);
        let mut allocator = Allocator::new(self.g.clone(), c.min_rotor_thrust_n, self.u_max);
        // Checked in `new`; built per flight because the solver keeps per-flight state.
        let mut filter = if sc.safety.enabled {
            SafetyFilter::new(&sc.safety, n).ok()
        } else {
            None
        };
        let ones = vec![1.0; n];
        let u_min = vec![c.min_rotor_thrust_n; n];
        let u_max = vec![self.u_max; n];
        let mut u_nom = vec![self.nominal.mass_kg * self.nominal.gravity_m_s2 / n as f64; n];
        let mut u = u_nom.clone();
        let mut throttle = vec![0.0; n];
        let mut alpha_true = vec![1.0; n];
        let mut phi_att = DMatrix::zeros(4, n);
        let mut metrics = Metrics::new(sc);
        let mut prev: Option<Previous> = None;

        let ticks = (sc.duration_s / inner_dt).round() as u64;
        let mut outcome = StepOutcome::Flying;
        let mut meas = crate::sensors::Measurement::zeroed(n);
        for k in 0..ticks {
            let t = k as f64 * inner_dt;
            self.plant
                .measure_into(&state, sc.sensors.noise_scale, &mut sensor_rng, &mut meas);
            let r = self.trajectory.sample(t);
            // Outer loop (eqs. 66–69).
            if k % self.inner_per_outer == 0 {
                outer.update(
                    meas.position_ned_m,
                    meas.velocity_ned_m_s,
                    r.position,
                    r.velocity,
                    r.acceleration,
                    meas.euler_rad.z,
                    self.nominal.mass_kg,
                    self.nominal.gravity_m_s2,
                    if k == 0 { 0.0 } else { outer_dt },
                );
            }
            let cmd = outer.attitude_command;
            let x_ref = InnerReference {
                x: Vector4::new(phi_filter.x, theta_filter.x, r.yaw, r.position.z),
                x_dot: Vector4::new(
                    phi_filter.x_dot,
                    theta_filter.x_dot,
                    r.yaw_rate,
                    r.velocity.z,
                ),
                x_ddot: Vector4::new(
                    phi_filter.x_ddot(cmd.x),
                    theta_filter.x_ddot(cmd.y),
                    r.yaw_acceleration,
                    r.acceleration.z,
                ),
            };
            // The filtered attitude reference advances to the next period with the command held.
            phi_filter.step(cmd.x, inner_dt);
            theta_filter.step(cmd.y, inner_dt);
            let r_meas = crate::rigid_body::attitude_from_euler(
                meas.euler_rad.x,
                meas.euler_rad.y,
                meas.euler_rad.z,
            );
            // z̈ over the interval just flown as the inner loop models it (eq. 24's
            // fourth row with Û_z, eq. 74c), for the vertical navigation filter.
            let z_accel = prev.as_ref().map_or(0.0, |p| {
                let model = self.nominal.f(&p.x_dot_meas) + p.b_meas * p.v_applied + p.u_hat;
                model[3]
            });
            let (z_m, z_rate_m_s) = vertical_nav.update(
                z_accel,
                inner_dt,
                meas.position_ned_m.z,
                meas.velocity_ned_m_s.z,
            );
            let inner_meas = InnerMeasurement {
                euler_rad: meas.euler_rad,
                body_rates_rad_s: meas.body_rates_rad_s,
                velocity_b_m_s: r_meas.inverse_transform_vector(&meas.velocity_ned_m_s),
                z_m,
                z_rate_m_s,
            };
            let x_dot_meas = inner_meas.x_dot();
            // FDD (Algorithm 1) on the interval just flown with the previous commands u.
            // Eq. 52: the attitude rows are B G diag(u_c) and ẍ − F(ẋ), with ẍ the
            // measured ẋ differenced over the interval (ẋ and u of its start).
            let y_att = prev.as_ref().map(|p| {
                // Column j: (B G)_ij = Σ_k B_ik G_kj summed in k's order (as
                // nalgebra's product does it), times u_j.
                let b = &p.b_meas;
                for ((phi, g), &uj) in phi_att
                    .as_mut_slice()
                    .chunks_exact_mut(4)
                    .zip(self.g.as_slice().chunks_exact(4))
                    .zip(u.iter())
                {
                    for (i, f) in phi.iter_mut().enumerate() {
                        let mut bg = b[(i, 0)] * g[0];
                        bg += b[(i, 1)] * g[1];
                        bg += b[(i, 2)] * g[2];
                        bg += b[(i, 3)] * g[3];
                        *f = bg * uj;
                    }
                }
                (x_dot_meas - p.x_dot_meas) / inner_dt - self.nominal.f(&p.x_dot_meas)
            });
            fdd.update(&FddInputs {
                dt_s: inner_dt,
                rotor_speed_rad_s: &meas.rotor_speed_rad_s,
                current_a: &meas.current_a,
                attitude_rows: y_att.map(|target| AttitudeRows {
                    regressor: &phi_att,
                    target,
                }),
            });
            let alpha_alloc: &[f64] = match c.allocation {
                AllocationMode::Dynamic => fdd.alpha_hat(),
                AllocationMode::Static => &ones,
            };
            // Inner loop (eq. 36), allocation (eq. 46), safety filter (eq. 65).
            let v_c = inner.command(&inner_meas, &x_ref);
            // Rotors only push: a negative thrust demand is allocated as zero (the
            // shortfall shows up in v − v_c, which the MTE of eq. 33 accounts for).
            let mut v_alloc = v_c;
            v_alloc[0] = v_alloc[0].max(0.0);
            allocator.allocate(&v_alloc, alpha_alloc, &mut u_nom);
            u.copy_from_slice(&u_nom);
            let u_hat = inner.uncertainty_estimate();
            let d_h = outer.disturbance_estimate();
            if let Some(f) = filter.as_mut() {
                let step = f.filter(
                    &SafetyInputs {
                        position_ned: meas.position_ned_m,
                        velocity_ned: meas.velocity_ned_m_s,
                        ref_position_ned: r.position,
                        ref_velocity_ned: r.velocity,
                        ref_acceleration_ned: r.acceleration,
                        euler_rad: meas.euler_rad,
                        mass_kg: self.nominal.mass_kg,
                        gravity_m_s2: self.nominal.gravity_m_s2,
                        uncertainty_ned: Vector3::new(d_h.x, d_h.y, u_hat[3]),
                        alpha_hat: fdd.alpha_hat(),
                        u_nom: &u_nom,
                        u_min: &u_min,
                        u_max: &u_max,
                        torque_rows: &self.torque_rows,
                    },
                    &mut u,
                );
                metrics.count_filter(step.outcome);
            }
            let v_applied = allocator.virtual_control(alpha_alloc, &u);
            inner.advance(&v_applied, inner_dt);
            for j in 0..n {
                throttle[j] = motor::throttle_for_thrust(
                    motor_params,
                    u[j],
                    self.nominal_vehicle.b_hover,
                    self.nominal_vehicle.d_hover,
                );
            }

            // Scoring against the truth.
            env.faults.alphas_into(t, &mut alpha_true);
            let truth = Truth::of(&state);
            // U over the interval just flown, scored against the Û made at its start.
            let (u_true, uh_true, u_hat_prev, d_h_prev) = match prev.as_ref() {
                Some(p) => {
                    let (u, uh) = metrics.uncertainty(p, &truth, inner_dt, &self.nominal);
                    (u, uh, p.u_hat, p.d_h)
                }
                None => (
                    Vector4::zeros(),
                    Vector2::zeros(),
                    Vector4::zeros(),
                    Vector2::zeros(),
                ),
            };
            let b = safety::barriers(
                &sc.safety,
                &truth.position,
                &truth.velocity,
                &r.position,
                &r.velocity,
            );
            let h = [
                b.corridor_m2,
                b.ceiling_m,
                b.climb_rate_m_s,
                b.descent_rate_m_s,
            ];
            metrics.sample(
                t,
                &truth,
                &r,
                &x_ref,
                &h,
                &u,
                fdd.alpha_hat(),
                &alpha_true,
                inner_dt,
            );
            if let Some(ts) = timeseries.as_deref_mut() {
                ts.push(
                    t,
                    &truth,
                    &r,
                    &x_ref,
                    &v_c,
                    &v_applied,
                    &u,
                    &alpha_true,
                    fdd.alpha_hat(),
                    [&u_hat_prev, &u_true],
                    [&d_h_prev, &uh_true],
                    &h,
                );
            }
            prev = Some(Previous {
                b_meas: inner.input_matrix(),
                x_dot_meas,
                truth,
                v_applied,
                u_hat,
                u_xy: outer.u_xy,
                d_h,
            });

            for _ in 0..self.plant_steps_per_inner {
                outcome = self
                    .plant
                    .step(&mut state, env, &throttle, &mut turbulence_rng);
                if !outcome.is_flying() {
                    break;
                }
            }
            if !outcome.is_flying() {
                break;
            }
        }
        metrics.finish(state.t(&self.plant), &outcome)
    }
}

/// The current-limited steady thrust of one rotor in static hover \[N\].
fn b_max(v: &Vehicle) -> f64 {
    let w = motor::max_steady_speed(&v.params.motor, v.d_hover);
    v.b_hover * w * w
}

fn stream(seed: u64, id: u64) -> ChaCha8Rng {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    rng.set_stream(id);
    rng
}

/// The true state the metrics use.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Truth {
    pub(crate) position: Vector3<f64>,
    pub(crate) velocity: Vector3<f64>,
    pub(crate) euler: Vector3<f64>,
    /// ẋ = [Euler rates, ż].
    pub(crate) x_dot: Vector4<f64>,
}

impl Truth {
    fn of(state: &crate::plant::PlantState) -> Self {
        let euler = euler_angles(&state.body.attitude);
        let rates = euler_rate_matrix(euler.x, euler.y) * state.body.body_rates_b;
        let velocity = state.velocity_ned();
        Self {
            position: state.body.position_ned,
            velocity,
            euler,
            x_dot: Vector4::new(rates.x, rates.y, rates.z, velocity.z),
        }
    }
}

/// What the previous inner period left for this one.
#[derive(Debug, Clone, Copy)]
struct Previous {
    /// B(x) (eq. 25b) at the measured attitude, as the inner loop formed it for its command.
    b_meas: Matrix4<f64>,
    x_dot_meas: Vector4<f64>,
    truth: Truth,
    v_applied: Vector4<f64>,
    u_hat: Vector4<f64>,
    u_xy: Vector2<f64>,
    d_h: Vector2<f64>,
}

/// Running sums for the FlightReport.
#[derive(Debug, Clone)]
struct Metrics {
    time: f64,
    abs_err: Vector3<f64>,
    sq_err_pos: f64,
    sq_ref_pos: f64,
    sq_err_att: f64,
    sq_ref_att: f64,
    u_err: f64,
    u_norm: f64,
    uh_err: f64,
    uh_norm: f64,
    effort: f64,
    fdd_abs: f64,
    fdd_samples: f64,
    h_min: [f64; 4],
    h_viol: [f64; 4],
    max_cross: f64,
    qp_solves: u64,
    qp_infeasible: u64,
    faults: Vec<(usize, f64, Option<f64>)>,
    onsets: Vec<f64>,
    false_alarm: f64,
    corridor: crate::control::safety::SafetyConfig,
}

impl Metrics {
    fn new(sc: &Scenario) -> Self {
        let mut faults: Vec<(usize, f64, Option<f64>)> = sc
            .environment
            .faults
            .events
            .iter()
            .filter(|e| !matches!(e, FaultEvent::Stuck { .. }) && e.start_s() < sc.duration_s)
            .map(|e| (e.rotor(), e.start_s(), None))
            .collect();
        faults.sort_by(|a, b| a.1.total_cmp(&b.1));
        let onsets = faults.iter().map(|f| f.1).collect();
        Self {
            time: 0.0,
            abs_err: Vector3::zeros(),
            sq_err_pos: 0.0,
            sq_ref_pos: 0.0,
            sq_err_att: 0.0,
            sq_ref_att: 0.0,
            u_err: 0.0,
            u_norm: 0.0,
            uh_err: 0.0,
            uh_norm: 0.0,
            effort: 0.0,
            fdd_abs: 0.0,
            fdd_samples: 0.0,
            h_min: [f64::INFINITY; 4],
            h_viol: [0.0; 4],
            max_cross: 0.0,
            qp_solves: 0,
            qp_infeasible: 0,
            faults,
            onsets,
            false_alarm: 0.0,
            corridor: sc.safety.clone(),
        }
    }

    fn count_filter(&mut self, outcome: FilterOutcome) {
        match outcome {
            FilterOutcome::Disabled | FilterOutcome::Inactive | FilterOutcome::Clipped => {}
            FilterOutcome::Solved => self.qp_solves += 1,
            FilterOutcome::Infeasible | FilterOutcome::SolverFailed => {
                self.qp_solves += 1;
                self.qp_infeasible += 1;
            }
            FilterOutcome::NonFiniteInput => self.qp_infeasible += 1,
        }
    }

    /// Eq. 74 over the interval just flown: the true U from the true ẍ (finite
    /// difference of the true ẋ), F and B of the nominal model and the applied v,
    /// against the estimate Û made at its start; likewise the horizontal U_h = p̈ − u_xy.
    fn uncertainty(
        &mut self,
        p: &Previous,
        now: &Truth,
        dt: f64,
        model: &NominalModel,
    ) -> (Vector4<f64>, Vector2<f64>) {
        let x_ddot = (now.x_dot - p.truth.x_dot) / dt;
        let b = model.b(p.truth.euler.x, p.truth.euler.y);
        let u_true = x_ddot - model.f(&p.truth.x_dot) - b * p.v_applied;
        self.u_err += (p.u_hat - u_true).norm() * dt;
        self.u_norm += u_true.norm() * dt;
        let a_h = (now.velocity - p.truth.velocity).xy() / dt;
        let uh_true = a_h - p.u_xy;
        self.uh_err += (p.d_h - uh_true).norm() * dt;
        self.uh_norm += uh_true.norm() * dt;
        (u_true, uh_true)
    }

    #[allow(clippy::too_many_arguments)]
    fn sample(
        &mut self,
        t: f64,
        truth: &Truth,
        r: &crate::control::trajectory::RefSample,
        x_ref: &InnerReference,
        h: &[f64; 4],
        u: &[f64],
        alpha_hat: &[f64],
        alpha_true: &[f64],
        dt: f64,
    ) {
        self.time += dt;
        let e = truth.position - r.position;
        self.abs_err += e.abs() * dt;
        self.sq_err_pos += e.norm_squared() * dt;
        self.sq_ref_pos += r.position.norm_squared() * dt;
        let att_ref = Vector3::new(x_ref.x[0], x_ref.x[1], x_ref.x[2]);
        let e_att = Vector3::new(
            truth.euler.x - att_ref.x,
            truth.euler.y - att_ref.y,
            wrap_angle(truth.euler.z - att_ref.z),
        );
        self.sq_err_att += e_att.norm_squared() * dt;
        self.sq_ref_att += att_ref.norm_squared() * dt;
        self.effort += u.iter().map(|x| x * x).sum::<f64>() * dt;
        for j in 0..u.len() {
            self.fdd_abs += (alpha_hat[j] - alpha_true[j]).abs();
            self.fdd_samples += 1.0;
        }
        for (rotor, onset, detected) in self.faults.iter_mut() {
            if detected.is_none()
                && t >= *onset
                && (alpha_hat[*rotor - 1] - alpha_true[*rotor - 1]).abs() < 0.2
            {
                *detected = Some(t - *onset);
            }
        }
        let near_fault = self.onsets.iter().any(|&o| t >= o && t < o + 2.0);
        if !near_fault && (0..u.len()).any(|j| alpha_true[j] == 1.0 && alpha_hat[j] < 0.8) {
            self.false_alarm += dt;
        }
        for i in 0..4 {
            self.h_min[i] = self.h_min[i].min(h[i]);
            if h[i] < 0.0 {
                self.h_viol[i] += dt;
            }
        }
        // ‖e⊥‖ = √(d_m² − h1).
        let d_m = self.corridor.corridor_half_width_m;
        self.max_cross = self.max_cross.max((d_m * d_m - h[0]).max(0.0).sqrt());
    }

    fn finish(self, sim_time: f64, outcome: &StepOutcome) -> FlightReport {
        let t = self.time.max(1e-12);
        let (outcome, outcome_detail) = match outcome {
            StepOutcome::Flying => (FlightOutcome::Completed, String::new()),
            StepOutcome::Diverged { what } => {
                (FlightOutcome::Diverged, format!("{what} not finite"))
            }
            StepOutcome::GroundImpact { vertical_speed_m_s } => (
                FlightOutcome::Crashed,
                format!("ground impact at {vertical_speed_m_s:.2} m/s"),
            ),
            StepOutcome::LeftEnvelope { what, value } => {
                (FlightOutcome::LeftEnvelope, format!("{what} {value:.3}"))
            }
        };
        let ratio_pct = |num: f64, den: f64| if den > 0.0 { 100.0 * num / den } else { 0.0 };
        let mut undetected = 0;
        let mut worst: Option<f64> = None;
        for (_, onset, detected) in &self.faults {
            let d = match detected {
                Some(d) => *d,
                None => {
                    undetected += 1;
                    (sim_time - onset).max(0.0)
                }
            };
            worst = Some(worst.map_or(d, |w: f64| w.max(d)));
        }
        FlightReport {
            mae_x_m: self.abs_err.x / t,
            mae_y_m: self.abs_err.y / t,
            mae_z_m: self.abs_err.z / t,
            rmse_pos_m: (self.sq_err_pos / t).sqrt(),
            rrmse_att_pct: ratio_pct(self.sq_err_att.sqrt(), self.sq_ref_att.sqrt()),
            rrmse_pos_pct: ratio_pct(self.sq_err_pos.sqrt(), self.sq_ref_pos.sqrt()),
            nmauee_inner_pct: ratio_pct(self.u_err, self.u_norm),
            nmauee_outer_pct: ratio_pct(self.uh_err, self.uh_norm),
            control_effort_n: (self.effort / t).sqrt(),
            fdd_mae: if self.fdd_samples > 0.0 {
                self.fdd_abs / self.fdd_samples
            } else {
                0.0
            },
            fdd_detect_s: worst,
            fdd_undetected: undetected,
            fdd_false_alarm_s: self.false_alarm,
            h1_min: self.h_min[0],
            h2_min: self.h_min[1],
            h3_min: self.h_min[2],
            h4_min: self.h_min[3],
            h1_violation_s: self.h_viol[0],
            h2_violation_s: self.h_viol[1],
            h3_violation_s: self.h_viol[2],
            h4_violation_s: self.h_viol[3],
            max_cross_track_m: self.max_cross,
            qp_solves: self.qp_solves,
            qp_infeasible: self.qp_infeasible,
            outcome,
            outcome_detail,
            sim_time_s: sim_time,
        }
    }
}
