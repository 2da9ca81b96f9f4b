//! The controller as the closed loop sees it ([`Controller`]: one step per
//! control period, measurement and reference in, rotor throttles out), and the
//! paper's flight control system as one implementation ([`PaperController`]).
//!
//! The paper's step (Fig. 3), in order: vertical navigation → outer loop
//! (every k-th period, eqs. 66–69) → command filter → FDD on the interval just
//! flown (Algorithm 1, eq. 52) → inner loop (eq. 36) → allocation (eq. 46) →
//! safety filter (eq. 65) → throttles.
//!
//! With `[safety] filter = "outer"` (or "both") the acceleration-level filter
//! of [`crate::control::outer_safety`] runs every control period between the
//! outer loop and the command filter: it filters a = (u_x, u_y, a_z), the
//! outer loop's eq. 68 command and the acceleration the altitude row of
//! eq. 36 will ask for; the filtered u_xy goes through eq. 69 to the attitude
//! command (and is what the ESO, eq. 67b, is told was applied), the change
//! of a_z is added to eq. 36's F_T after the inner loop (so eq. 33's MTE sees
//! it as a change of the applied control, like the paper filter's). With
//! `[safety] vertical_command = "held"` (ours) the a_z eq. 36's F_T actually
//! gives is instead held to the rows the filter met (moved into the interval
//! they leave at the applied u_xy, [`hold_vertical_command`]). The paper's
//! filter, when selected, stays after the allocation.
//!
//! With `[safety] altitude_rate_governor` (ours, off by default) the
//! altitude eq. 36 tracks is the reference moved toward the vehicle just
//! enough that eq. 30's surface asks for no more than that fraction of the
//! climb and descent limits ([`governed_altitude_reference`]): a vehicle an
//! updraft has carried away is brought back at the rates the barriers
//! allow, instead of being asked for more and held by a filter.
//!
//! With `[safety] vertical_eso_bandwidth_rad_s` (ours, off by default) the
//! outer filter's vertical rows take their disturbance from an ESO of their
//! own on z (eq. 67 on one axis, fed the z̈ eq. 25b gives for the thrust
//! applied) instead of the inner loop's Û_z = Δ̂ + D̂: D̂ is bounded by D_M
//! (eq. 35) and Δ̂ adapts slowly, so in a strong updraft Û_z falls metres
//! per second squared short of the truth, and the filter's rows with it
//! (docs/validation.md, "A vertical ESO for the filter"). a_z,nom keeps the
//! inner loop's Û_z: it is what eq. 36 will command.
//!
//! With `[safety] horizontal_eso_bandwidth_rad_s` (ours, off by default)
//! the corridor row likewise takes Û_x, Û_y from an ESO of its own (eq. 67
//! on x and y every control period, fed the horizontal command applied)
//! instead of the outer loop's 1 rad/s one, which holds a gust's estimate
//! for seconds after the gust has gone (docs/validation.md, "The corridor
//! after a gust"). Eq. 68 keeps the outer loop's.
//!
//! With `[safety] updraft_escape_m_s2` (ours, off by default) every part
//! of the step is handed the path shifted ahead of schedule while the
//! working rotors windmill and the vehicle climbs
//! ([`crate::control::updraft_escape`]): the along-track acceleration
//! tilts the discs into the flow, which sheds the lift no thrust command
//! can.

use nalgebra::{DMatrix, Matrix4, Vector1, Vector2, Vector3, Vector4};
use rand::Rng;

use crate::config_error::ConfigError;
use crate::control::allocation::{AllocationMode, Allocator};
use crate::control::cancdo::{InnerLoop, InnerMeasurement, InnerReference, NominalModel};
use crate::control::fdd::{AttitudeRows, Fdd, FddInputs};
use crate::control::governor::governed_altitude_reference;
use crate::control::navigation::VerticalFilter;
use crate::control::outer::{CommandFilter, Eso, OuterLoop};
use crate::control::outer_safety::{
    attitude_command_for, hold_vertical_command, outer_constraints, AccelerationBounds,
    OuterFilterStep, OuterSafetyFilter, OuterSafetyInputs,
};
use crate::control::safety::{
    FilterStep, SafetyConfig, SafetyFilter, SafetyInputs, VerticalCommand,
};
use crate::control::scenario::ControllerConfig;
use crate::control::trajectory::{RefSample, Trajectory};
use crate::control::updraft_escape::{self, UpdraftEscape};
use crate::motor;
use crate::sensors::Measurement;
use crate::vehicle::Vehicle;

/// A flight controller the closed loop can fly. One value per flight: it
/// starts in the state of the flight's first period, and [`Controller::step`]
/// is called once per control period (`controller.inner_rate_hz` of the
/// scenario), the first time at t = 0.
pub trait Controller {
    /// One control period: the sensors' `measurement` and the trajectory's
    /// `reference`, both at the period's start, in; the rotor throttles held
    /// over the period (and what the scorer reads) out.
    fn step(&mut self, measurement: &Measurement, reference: &RefSample) -> ControlOutput<'_>;
}

/// What a controller hands the loop after one step.
#[derive(Debug, Clone, Copy)]
pub struct ControlOutput<'a> {
    /// Throttle per rotor, held over the period, rotor 1 first \[–\].
    pub throttle: &'a [f64],
    /// The rotor thrusts the throttles were made for (scored as control effort) \[N\].
    pub thrust_n: &'a [f64],
    /// The attitude reference φ_d, θ_d, ψ_d being tracked (RRMSE(Φ) is scored against it) \[rad\].
    pub attitude_reference_rad: Vector3<f64>,
    /// The virtual control asked for, [F_T, τ_x, τ_y, τ_z] \[N, N m\].
    pub virtual_command: Vector4<f64>,
    /// The virtual control the thrusts deliver as the controller models it.
    pub virtual_applied: Vector4<f64>,
    /// α̂ per rotor, the FDD's estimate (all 1 for a controller without one) \[–\].
    pub alpha_hat: &'a [f64],
    /// The uncertainty estimates scored by NMAUEE (eq. 74), if the controller makes them.
    pub estimates: Option<Estimates>,
    /// What the safety filter did this period, if there is one (its
    /// outcome, the conditions it acted on, met or could not meet, and Δu).
    pub safety_filter: Option<FilterStep>,
    /// What the acceleration-level filter did this period, if it runs
    /// (`[safety] filter = "outer"` or "both").
    pub outer_filter: Option<OuterFilterStep>,
}

/// A controller's uncertainty estimates for one period, scored against the
/// truth over the period (eq. 74): U = ẍ − F(ẋ) − B v_applied of the nominal
/// model, and U_h = p̈_xy − `horizontal_command`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Estimates {
    /// Û of the inner loop, rows φ, θ, ψ, z (eq. 74c).
    pub inner: Vector4<f64>,
    /// Û_h of the outer loop, north and east \[m/s²\].
    pub outer: Vector2<f64>,
    /// u_xy, the horizontal acceleration the outer loop commands \[m/s²\].
    pub horizontal_command: Vector2<f64>,
}

/// The paper's controller as every flight of a scenario starts it: built
/// once, shared by the flights ([`PaperControllerDesign::controller`]).
#[derive(Debug, Clone)]
pub struct PaperControllerDesign {
    config: ControllerConfig,
    safety: SafetyConfig,
    nominal: NominalModel,
    nominal_vehicle: Vehicle,
    /// G of eq. 42 from the nominal vehicle.
    g: DMatrix<f64>,
    /// Rows τ_x, τ_y, τ_z of G per rotor, for the safety filter's torque equalities.
    torque_rows: Vec<[f64; 3]>,
    u_max: f64,
    inner_dt: f64,
    inner_per_outer: u64,
    /// Where the outer loop starts: the trajectory's first point, north and east \[m\].
    start_xy: Vector2<f64>,
    /// The FDD as every flight starts it.
    fdd0: Fdd,
    /// The path, for the updraft escape's time shift (`[safety]
    /// updraft_escape_m_s2` set; [`crate::control::updraft_escape`]).
    escape_path: Option<Trajectory>,
}

impl PaperControllerDesign {
    /// The controller of `config` and `safety` for the nominal vehicle, with
    /// G (eq. 42) from the nominal plant (the controller does not know the
    /// CoG offset), starting at `start_xy` with rotor speeds `omega0`.
    pub fn new(
        config: &ControllerConfig,
        safety: &SafetyConfig,
        nominal_vehicle: &Vehicle,
        g: DMatrix<f64>,
        start_xy: Vector2<f64>,
        omega0: &[f64],
        trajectory: &Trajectory,
    ) -> Result<Self, ConfigError> {
        let n = nominal_vehicle.rotor_count();
        let fdd0 = Fdd::new(
            &config.fdd,
            &nominal_vehicle.params.motor,
            n,
            nominal_vehicle.d_hover,
            omega0,
        )
        .map_err(|e| e.within("controller.fdd"))?;
        let selection = safety.selected_filter();
        if selection.paper() {
            SafetyFilter::new(safety, n).map_err(|e| ConfigError::new("safety", e.to_string()))?;
        }
        if selection.outer() {
            OuterSafetyFilter::new(safety)
                .map_err(|e| ConfigError::new("safety", e.to_string()))?;
        }
        for (field, bandwidth) in [
            (
                "safety.vertical_eso_bandwidth_rad_s",
                safety.vertical_eso_bandwidth_rad_s,
            ),
            (
                "safety.horizontal_eso_bandwidth_rad_s",
                safety.horizontal_eso_bandwidth_rad_s,
            ),
        ] {
            let Some(w) = bandwidth else { continue };
            // Eq. 67's Euler step at the control period (module doc).
            let w_dt = w / config.inner_rate_hz;
            if w_dt > 0.5 {
                return Err(ConfigError::new(
                    field,
                    format!(
                        "{w} rad/s at controller.inner_rate_hz = {} gives ω dt = {w_dt:.3}; \
                         must be at most 0.5",
                        config.inner_rate_hz
                    ),
                ));
            }
        }
        let p = &nominal_vehicle.params;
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
        Ok(Self {
            config: config.clone(),
            safety: safety.clone(),
            nominal,
            torque_rows: (0..g.ncols())
                .map(|j| [g[(1, j)], g[(2, j)], g[(3, j)]])
                .collect(),
            g,
            u_max: config.max_rotor_thrust_fraction * b_max(nominal_vehicle),
            inner_dt: 1.0 / config.inner_rate_hz,
            inner_per_outer: (config.inner_rate_hz / config.outer_rate_hz).round() as u64,
            start_xy,
            fdd0,
            escape_path: safety.updraft_escape_m_s2.map(|_| trajectory.clone()),
            nominal_vehicle: nominal_vehicle.clone(),
        })
    }

    /// The controller's nominal model (eqs. 25a–b).
    pub fn nominal(&self) -> NominalModel {
        self.nominal
    }

    /// A controller at the start of a flight; the inner loop's ELM centres and
    /// widths are drawn from `rng` (§4).
    pub fn controller<R: Rng>(&self, rng: &mut R) -> PaperController<'_> {
        let c = &self.config;
        let n = self.g.ncols();
        let u_nom = vec![self.nominal.mass_kg * self.nominal.gravity_m_s2 / n as f64; n];
        PaperController {
            design: self,
            inner: InnerLoop::new(&c.inner, self.nominal, rng),
            outer: OuterLoop::new(&c.outer, c.outer_law, self.start_xy, Vector2::zeros()),
            phi_filter: CommandFilter::new(0.0, c.outer.filter_zeta, c.outer.filter_omega_n),
            theta_filter: CommandFilter::new(0.0, c.outer.filter_zeta, c.outer.filter_omega_n),
            fdd: self.fdd0.clone(),
            vertical_nav: VerticalFilter::new(&c.navigation),
            allocator: Allocator::new(self.g.clone(), c.min_rotor_thrust_n, self.u_max)
                .with_saturation(c.allocation_saturation),
            // Checked in `new`; built per flight because the solver keeps per-flight state.
            filter: if self.safety.selected_filter().paper() {
                SafetyFilter::new(&self.safety, n).ok()
            } else {
                None
            },
            outer_filter: if self.safety.selected_filter().outer() {
                OuterSafetyFilter::new(&self.safety)
                    .ok()
                    .map(|f| f.with_control_period(self.inner_dt))
            } else {
                None
            },
            vertical_eso: None,
            horizontal_eso: None,
            last_u_xy_applied: Vector2::zeros(),
            applied_u_xy_sum: Vector2::zeros(),
            applied_periods: 0,
            applied_modified: false,
            ones: vec![1.0; n],
            u_min: vec![c.min_rotor_thrust_n; n],
            u_max: vec![self.u_max; n],
            u: u_nom.clone(),
            u_nom,
            throttle: vec![0.0; n],
            phi_att: DMatrix::zeros(4, n),
            prev: None,
            period: 0,
            escape: self
                .safety
                .updraft_escape_m_s2
                .map(|a| UpdraftEscape::new(a, self.safety.updraft_escape_max_s)),
        }
    }
}

/// The paper's controller during one flight (see the module doc for the order
/// of its parts).
#[derive(Debug)]
pub struct PaperController<'a> {
    design: &'a PaperControllerDesign,
    inner: InnerLoop,
    outer: OuterLoop,
    phi_filter: CommandFilter,
    theta_filter: CommandFilter,
    fdd: Fdd,
    vertical_nav: VerticalFilter,
    allocator: Allocator,
    filter: Option<SafetyFilter>,
    /// The acceleration-level filter, when selected.
    outer_filter: Option<OuterSafetyFilter>,
    /// The outer filter's vertical ESO (`[safety]
    /// vertical_eso_bandwidth_rad_s`), started at the first measurement.
    vertical_eso: Option<Eso<1>>,
    /// The outer filter's horizontal ESO (`[safety]
    /// horizontal_eso_bandwidth_rad_s`), started at the first measurement,
    /// and the horizontal command applied in the period just flown, which
    /// it is fed.
    horizontal_eso: Option<Eso<2>>,
    last_u_xy_applied: Vector2<f64>,
    /// Σ of the u_xy applied (after the outer filter) since the last outer
    /// update, their count, and whether any differed from the nominal: the
    /// ESO (eq. 67b) is stepped with their mean when one did.
    applied_u_xy_sum: Vector2<f64>,
    applied_periods: u32,
    applied_modified: bool,
    /// L̂ = I for static allocation.
    ones: Vec<f64>,
    u_min: Vec<f64>,
    u_max: Vec<f64>,
    /// The allocation's thrusts, and the commanded ones after the safety filter \[N\].
    u_nom: Vec<f64>,
    u: Vec<f64>,
    throttle: Vec<f64>,
    /// B G diag(u), the FDD's attitude regressor (eq. 52).
    phi_att: DMatrix<f64>,
    prev: Option<Previous>,
    /// Control periods stepped so far.
    period: u64,
    /// The updraft escape, when `[safety] updraft_escape_m_s2` is set.
    escape: Option<UpdraftEscape>,
}

/// What the previous control period left for this one.
#[derive(Debug, Clone, Copy)]
struct Previous {
    /// B(x) (eq. 25b) at the measured attitude, as the inner loop formed it for its command.
    b_meas: Matrix4<f64>,
    x_dot_meas: Vector4<f64>,
    v_applied: Vector4<f64>,
    u_hat: Vector4<f64>,
}

impl Controller for PaperController<'_> {
    fn step(&mut self, meas: &Measurement, r: &RefSample) -> ControlOutput<'_> {
        let d = self.design;
        let c = &d.config;
        let inner_dt = d.inner_dt;
        let k = self.period;
        self.period += 1;
        // The updraft escape flies the path ahead of schedule while the
        // rotors windmill (module doc of updraft_escape); every part below
        // sees the shifted reference.
        let shifted;
        let r = match (self.escape.as_mut(), d.escape_path.as_ref()) {
            (Some(escape), Some(path)) => {
                let windmilling = updraft_escape::windmilling(
                    &meas.current_a,
                    self.fdd.alpha_hat(),
                    -meas.velocity_ned_m_s.z,
                );
                shifted = escape.reference(meas.t, inner_dt, windmilling, r, &|t| path.sample(t));
                &shifted
            }
            _ => r,
        };
        // Outer loop (eqs. 66–69).
        if k % d.inner_per_outer == 0 {
            let outer_dt = inner_dt * d.inner_per_outer as f64;
            // Eq. 67b's u is the acceleration the vehicle was asked for: after
            // the outer filter, the mean of what it applied over the interval
            // (otherwise the ESO would read the filter's change as a
            // disturbance and eq. 68 would cancel it).
            if self.applied_modified && self.applied_periods > 0 {
                self.outer.u_xy = self.applied_u_xy_sum / f64::from(self.applied_periods);
            }
            self.applied_u_xy_sum = Vector2::zeros();
            self.applied_periods = 0;
            self.applied_modified = false;
            self.outer.update(
                meas.position_ned_m,
                meas.velocity_ned_m_s,
                r.position,
                r.velocity,
                r.acceleration,
                meas.euler_rad.z,
                d.nominal.mass_kg,
                d.nominal.gravity_m_s2,
                if k == 0 { 0.0 } else { outer_dt },
            );
        }
        let r_meas = crate::rigid_body::attitude_from_euler(
            meas.euler_rad.x,
            meas.euler_rad.y,
            meas.euler_rad.z,
        );
        // z̈ over the interval just flown as eq. 25b gives it for the thrust
        // applied, F + B v (without Û_z), and as the inner loop models it
        // with Û_z (eq. 24's fourth row, eq. 74c) for the vertical navigation
        // filter.
        let applied_z_accel = self
            .prev
            .as_ref()
            .map(|p| (d.nominal.f(&p.x_dot_meas) + p.b_meas * p.v_applied)[3]);
        let z_accel = self
            .prev
            .as_ref()
            .zip(applied_z_accel)
            .map_or(0.0, |(p, a)| a + p.u_hat[3]);
        // `[safety] vertical_eso_bandwidth_rad_s`: the outer filter's own
        // estimate of the vertical disturbance, eq. 67 on z fed the applied
        // z̈ (without Û_z, which is what it estimates).
        if let (Some(w), true) = (
            d.safety.vertical_eso_bandwidth_rad_s,
            self.outer_filter.is_some(),
        ) {
            let z = Vector1::new(meas.position_ned_m.z);
            let z_rate = Vector1::new(meas.velocity_ned_m_s.z);
            match (&mut self.vertical_eso, applied_z_accel) {
                (None, _) => self.vertical_eso = Some(Eso::new(z, z_rate, w)),
                (Some(eso), Some(a)) => eso.step(z, z_rate, Vector1::new(a), inner_dt),
                (Some(_), None) => {}
            }
        }
        // `[safety] horizontal_eso_bandwidth_rad_s`: the same for the
        // corridor row's Û_x, Û_y, eq. 67 on x and y every control period,
        // fed the horizontal command applied over the period just flown.
        if let (Some(w), true) = (
            d.safety.horizontal_eso_bandwidth_rad_s,
            self.outer_filter.is_some(),
        ) {
            let p_xy = meas.position_ned_m.xy();
            let v_xy = meas.velocity_ned_m_s.xy();
            match &mut self.horizontal_eso {
                None => self.horizontal_eso = Some(Eso::new(p_xy, v_xy, w)),
                Some(eso) => eso.step(p_xy, v_xy, self.last_u_xy_applied, inner_dt),
            }
        }
        let (z_m, z_rate_m_s) = self.vertical_nav.update(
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
        // The altitude eq. 36 tracks: the reference, or with `[safety]
        // altitude_rate_governor` the nearest altitude from which eq. 30's
        // surface asks for no more than the rate limits allow (governor.rs).
        let reference_z = [r.position.z, r.velocity.z, r.acceleration.z];
        let [z_ref, z_ref_dot, z_ref_ddot] = match d.safety.altitude_rate_governor {
            None => reference_z,
            Some(fraction) => governed_altitude_reference(
                z_m,
                reference_z,
                c.inner.lambda,
                fraction * d.safety.max_climb_rate_m_s,
                fraction * d.safety.max_descent_rate_m_s,
            ),
        };
        // The acceleration-level safety filter (outer_safety.rs), when selected:
        // a = (u_x, u_y, a_z) before eq. 69 and eq. 36's F_T are formed.
        let mut cmd = self.outer.attitude_command;
        let mut u_xy_applied = self.outer.u_xy;
        let mut delta_a_z = 0.0;
        let mut outer_filter = match self.outer_filter.as_mut() {
            None => None,
            Some(f) => {
                let g_n = d.nominal.gravity_m_s2;
                // Eq. 36's altitude row asks for z̈ = z̈_d − λ ė_z − k_z s_z
                // (s = ė + λe, eq. 30) of the model z̈ = a_z + Û_z, so
                // a_z,nom is that less Û_z (the inner loop's latest estimate;
                // the barrier rows see only a_z + Û_z, the bounds see a_z).
                let gains = &c.inner;
                let e_z = z_m - z_ref;
                let e_z_dot = z_rate_m_s - z_ref_dot;
                let u_hat_z = self.inner.uncertainty_estimate()[3];
                let a_z_nom = z_ref_ddot
                    - gains.lambda * e_z_dot
                    - gains.k[3] * (e_z_dot + gains.lambda * e_z)
                    - u_hat_z;
                // The corridor row's horizontal disturbance: the outer
                // loop's ESO, or the filter's own with `[safety]
                // horizontal_eso_bandwidth_rad_s`.
                let d_h = self
                    .horizontal_eso
                    .map_or(self.outer.disturbance_estimate(), |e| e.h3);
                // The rows' vertical disturbance: the inner loop's Û_z, or
                // the vertical ESO's when `[safety] vertical_eso_bandwidth_rad_s`.
                let u_z_rows = self.vertical_eso.map_or(u_hat_z, |e| e.h3[0]);
                let max_tilt = c.outer.max_tilt_deg.to_radians();
                let bounds = AccelerationBounds::from_rotors(
                    self.fdd.alpha_hat(),
                    &self.u_min,
                    &self.u_max,
                    d.nominal.mass_kg,
                    g_n,
                    r.acceleration.z,
                    max_tilt,
                    meas.euler_rad.x.cos() * meas.euler_rad.y.cos(),
                );
                let inputs = OuterSafetyInputs {
                    position_ned: meas.position_ned_m,
                    velocity_ned: meas.velocity_ned_m_s,
                    ref_position_ned: r.position,
                    ref_velocity_ned: r.velocity,
                    ref_acceleration_ned: r.acceleration,
                    ref_jerk_ned: r.jerk,
                    gravity_m_s2: g_n,
                    uncertainty_ned: Vector3::new(d_h.x, d_h.y, u_z_rows),
                    accel_nominal_ned: Vector3::new(self.outer.u_xy.x, self.outer.u_xy.y, a_z_nom),
                    bounds,
                };
                let step = f.filter(&inputs);
                if step.outcome.modified() {
                    u_xy_applied = step.accel_ned.xy();
                    cmd = attitude_command_for(
                        u_xy_applied,
                        meas.euler_rad.z,
                        d.nominal.mass_kg,
                        g_n,
                        r.acceleration.z,
                        max_tilt,
                    );
                    delta_a_z = step.delta_accel_ned.z;
                    self.applied_modified = true;
                }
                self.last_u_xy_applied = u_xy_applied;
                self.applied_u_xy_sum += u_xy_applied;
                self.applied_periods += 1;
                Some((step, inputs))
            }
        };
        let (phi_filter, theta_filter) = (&mut self.phi_filter, &mut self.theta_filter);
        let x_ref = InnerReference {
            x: Vector4::new(phi_filter.x, theta_filter.x, r.yaw, z_ref),
            x_dot: Vector4::new(phi_filter.x_dot, theta_filter.x_dot, r.yaw_rate, z_ref_dot),
            x_ddot: Vector4::new(
                phi_filter.x_ddot(cmd.x),
                theta_filter.x_ddot(cmd.y),
                r.yaw_acceleration,
                z_ref_ddot,
            ),
        };
        // The filtered attitude reference advances to the next period with the command held.
        phi_filter.step(cmd.x, inner_dt);
        theta_filter.step(cmd.y, inner_dt);
        let x_dot_meas = inner_meas.x_dot();
        // FDD (Algorithm 1) on the interval just flown with the previous commands u.
        // Eq. 52: the attitude rows are B G diag(u_c) and ẍ − F(ẋ), with ẍ the
        // measured ẋ differenced over the interval (ẋ and u of its start).
        let (phi_att, u) = (&mut self.phi_att, &self.u);
        let y_att = self.prev.as_ref().map(|p| {
            // Column j: (B G)_ij = Σ_k B_ik G_kj summed in k's order (as
            // nalgebra's product does it), times u_j.
            let b = &p.b_meas;
            for ((phi, g), &uj) in phi_att
                .as_mut_slice()
                .chunks_exact_mut(4)
                .zip(d.g.as_slice().chunks_exact(4))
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
            (x_dot_meas - p.x_dot_meas) / inner_dt - d.nominal.f(&p.x_dot_meas)
        });
        self.fdd.update(&FddInputs {
            dt_s: inner_dt,
            rotor_speed_rad_s: &meas.rotor_speed_rad_s,
            current_a: &meas.current_a,
            attitude_rows: y_att.map(|target| AttitudeRows {
                regressor: &self.phi_att,
                target,
            }),
        });
        let alpha_alloc: &[f64] = match c.allocation {
            AllocationMode::Dynamic => self.fdd.alpha_hat(),
            AllocationMode::Static => &self.ones,
        };
        // Inner loop (eq. 36), allocation (eq. 46), safety filter (eq. 65).
        let v_c = self.inner.command(&inner_meas, &x_ref);
        // Rotors only push: a negative thrust demand is allocated as zero (the
        // shortfall shows up in v − v_c, which the MTE of eq. 33 accounts for).
        let mut v_alloc = v_c;
        let b44 = self.inner.input_matrix()[(3, 0)];
        if let (Some((step, inputs)), true) = (outer_filter.as_mut(), b44 != 0.0) {
            // The outer filter's a_z as a change of F_T, ΔF_T = Δa_z / B₄₄ at
            // the attitude the inner loop used (z̈ = g + B₄₄ F_T + Û_z, eq. 25b).
            let change = match d.safety.vertical_command {
                // Its Δa_z against a_z,nom, when it acted.
                VerticalCommand::Increment => delta_a_z,
                // Eq. 36's own a_z held to the rows the filter met
                // (outer_safety::hold_vertical_command).
                VerticalCommand::Held => {
                    let g_n = d.nominal.gravity_m_s2;
                    let a_z_c = g_n + b44 * v_c[0];
                    let con = outer_constraints(&d.safety, inputs);
                    hold_vertical_command(step, &con, &inputs.bounds, g_n, a_z_c) - a_z_c
                }
            };
            if change != 0.0 {
                // It may raise the collective only up to κ Σ α̂ⱼ u_max,j:
                // beyond that the allocation saturates and the attitude
                // torques are lost with it (outer_safety.rs,
                // AccelerationBounds::from_rotors).
                let raised = v_alloc[0] + change / b44;
                let cap = crate::control::outer_safety::THRUST_HEADROOM
                    * crate::control::outer_safety::effective_thrust(
                        self.fdd.alpha_hat(),
                        &self.u_max,
                    );
                v_alloc[0] = if raised > v_alloc[0] {
                    raised.min(v_alloc[0].max(cap))
                } else {
                    raised
                };
            }
        }
        v_alloc[0] = v_alloc[0].max(0.0);
        self.allocator
            .allocate(&v_alloc, alpha_alloc, &mut self.u_nom);
        self.u.copy_from_slice(&self.u_nom);
        let u_hat = self.inner.uncertainty_estimate();
        let d_h = self.outer.disturbance_estimate();
        let safety_filter = self.filter.as_mut().map(|f| {
            f.filter(
                &SafetyInputs {
                    position_ned: meas.position_ned_m,
                    velocity_ned: meas.velocity_ned_m_s,
                    ref_position_ned: r.position,
                    ref_velocity_ned: r.velocity,
                    ref_acceleration_ned: r.acceleration,
                    euler_rad: meas.euler_rad,
                    mass_kg: d.nominal.mass_kg,
                    gravity_m_s2: d.nominal.gravity_m_s2,
                    uncertainty_ned: Vector3::new(d_h.x, d_h.y, u_hat[3]),
                    alpha_hat: self.fdd.alpha_hat(),
                    u_nom: &self.u_nom,
                    u_min: &self.u_min,
                    u_max: &self.u_max,
                    torque_rows: &d.torque_rows,
                },
                &mut self.u,
            )
        });
        let v_applied = self.allocator.virtual_control(alpha_alloc, &self.u);
        self.inner.advance(&v_applied, inner_dt);
        let motor_params = &d.nominal_vehicle.params.motor;
        for (throttle, &u) in self.throttle.iter_mut().zip(&self.u) {
            *throttle = motor::throttle_for_thrust(
                motor_params,
                u,
                d.nominal_vehicle.b_hover,
                d.nominal_vehicle.d_hover,
            );
        }
        self.prev = Some(Previous {
            b_meas: self.inner.input_matrix(),
            x_dot_meas,
            v_applied,
            u_hat,
        });
        ControlOutput {
            throttle: &self.throttle,
            thrust_n: &self.u,
            attitude_reference_rad: Vector3::new(x_ref.x[0], x_ref.x[1], x_ref.x[2]),
            virtual_command: v_c,
            virtual_applied: v_applied,
            alpha_hat: self.fdd.alpha_hat(),
            estimates: Some(Estimates {
                inner: u_hat,
                outer: d_h,
                horizontal_command: u_xy_applied,
            }),
            safety_filter,
            outer_filter: outer_filter.map(|(step, _)| step),
        }
    }
}

/// The current-limited steady thrust of one rotor in static hover \[N\].
fn b_max(v: &Vehicle) -> f64 {
    let w = motor::max_steady_speed(&v.params.motor, v.d_hover);
    v.b_hover * w * w
}

#[cfg(test)]
mod tests {
    use crate::control::closed_loop::FlightSetup;
    use crate::control::outer_safety::FilterSelection;
    use crate::control::scenario::Scenario;

    /// A scenario of campaigns/paper with the given safety filter.
    fn paper(name: &str, filter: FilterSelection) -> Scenario {
        let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../campaigns/paper");
        let mut s =
            Scenario::load_layered(&dir.join(name), &|p| std::fs::read_to_string(p)).unwrap();
        s.safety.select_filter(filter);
        s
    }

    fn fly(name: &str, filter: FilterSelection, seed: u64) -> crate::control::report::FlightReport {
        FlightSetup::new(&paper(name, filter))
            .unwrap()
            .fly(seed, None)
    }

    /// In S2 (uncertainty, disturbances, noise; no safety gusts) a nominal
    /// command never violates a condition, so the outer filter must leave the
    /// flight exactly as it is without a filter: the wiring (ESO input, F_T,
    /// eq. 69, the order of the step) changes nothing by itself.
    #[test]
    fn an_outer_filter_that_never_acts_changes_nothing() {
        let off = fly("s2.toml", FilterSelection::Off, 0);
        let outer = fly("s2.toml", FilterSelection::Outer, 0);
        assert_eq!(outer.filter_active_s, 0.0);
        assert_eq!(outer, off);
    }

    /// The filter's own ESOs are Euler-stepped at the control rate: a
    /// bandwidth with ω dt > 0.5 there is refused, naming the field, for
    /// the horizontal one as for the vertical one.
    #[test]
    fn a_filter_eso_too_fast_for_the_control_rate_is_refused() {
        for horizontal in [true, false] {
            let mut s = paper("s2.toml", FilterSelection::Outer);
            s.controller.inner_rate_hz = 50.0;
            s.controller.outer_rate_hz = 25.0;
            // 30 rad/s: valid on its own (≤ 50), ω dt = 0.6 at 50 Hz.
            if horizontal {
                s.safety.horizontal_eso_bandwidth_rad_s = Some(30.0);
            } else {
                s.safety.vertical_eso_bandwidth_rad_s = Some(30.0);
            }
            let e = FlightSetup::new(&s).unwrap_err();
            let axis = if horizontal { "horizontal" } else { "vertical" };
            assert_eq!(e.field, format!("safety.{axis}_eso_bandwidth_rad_s"), "{e}");
            assert!(e.to_string().contains("0.600"), "{e}");
            // 20 rad/s is ω dt = 0.4: accepted.
            if horizontal {
                s.safety.horizontal_eso_bandwidth_rad_s = Some(20.0);
            } else {
                s.safety.vertical_eso_bandwidth_rad_s = Some(20.0);
            }
            assert!(FlightSetup::new(&s).is_ok());
        }
    }

    /// The §4.5 experiment (seed 0): the 2.2 m/s descent limit, broken
    /// without a filter, holds with the outer filter, which never has to
    /// relax it; the corridor holds too.
    #[test]
    fn the_outer_filter_holds_the_safety_experiments_descent_limit() {
        let off = fly("safety.toml", FilterSelection::Off, 0);
        assert!(off.h4_min < 0.0, "{}", off.h4_min);
        let outer = fly("safety.toml", FilterSelection::Outer, 0);
        assert_eq!(
            outer.outcome,
            crate::control::report::FlightOutcome::Completed
        );
        assert!(outer.h4_min >= 0.0, "{}", outer.h4_min);
        assert!(outer.h1_min >= 0.0 && outer.h2_min >= 0.0 && outer.h3_min >= 0.0);
        assert!(outer.h4_filter_steps > 0 && outer.h4_unmet_steps == 0);
        assert!(outer.filter_active_s > 0.0 && outer.qp_infeasible == 0);
    }
}
