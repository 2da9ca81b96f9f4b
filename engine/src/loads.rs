//! Forces and moments on the airframe (eqs. 5–16, 20, 72): airspeed at the CoG
//! and at each rotor, BEMT rotor loads with ground effect and faults, body and
//! rod drag, and the moment sum for any rotor geometry.

use nalgebra::Vector3;
use serde::{Deserialize, Serialize};

use crate::motor;
use crate::rigid_body::{BodyLoads, RigidBodyState};
use crate::rotor::{self, Inflow};
use crate::vehicle::Vehicle;

/// Which parts of the force model are on. All on by default; tests turn parts
/// off to compare with hand derivations.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ModelOptions {
    /// Airframe drag (eq. 9, first term).
    pub body_drag: bool,
    /// Download of the rods under each rotor (eq. 9, second term).
    pub rod_drag: bool,
    /// Hayden ground effect (eq. 20).
    pub ground_effect: bool,
    /// Horizontal rotor forces H (eq. 16b) and their moments (eq. 13).
    pub h_forces: bool,
    /// Rotor inertial reaction and gyroscopic moments (eqs. 14–15).
    pub rotor_gyroscopics: bool,
}

impl Default for ModelOptions {
    fn default() -> Self {
        Self {
            body_drag: true,
            rod_drag: true,
            ground_effect: true,
            h_forces: true,
            rotor_gyroscopics: true,
        }
    }
}

/// What one rotor does at one instant (after faults, eq. 72).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct RotorLoad {
    /// Thrust α_j K_G f_j along −z_B \[N\] (eqs. 16a, 20, 72a).
    pub thrust_n: f64,
    /// Aerodynamic drag torque α_j τ_j on the shaft \[N m\] (eqs. 16c, 72b).
    pub torque_nm: f64,
    /// In-plane force α_j H_j, body x and y \[N\] (eqs. 16b, 72c, DESIGN.md §3.12).
    pub h_force_b: [f64; 2],
    /// Rod download along +z_B \[N\] (eq. 9).
    pub rod_force_n: f64,
    /// Induced inflow ratio λ_i (eq. 19).
    pub lambda_i: f64,
    /// Induced velocity v_i = λ_i ω R_p \[m/s\].
    pub induced_velocity_m_s: f64,
    /// Armature current (eq. 23) \[A\].
    pub current_a: f64,
    /// dω/dt (eq. 23) \[rad/s²\].
    pub omega_dot: f64,
}

/// Inputs to the force model that are not the vehicle's state.
#[derive(Debug, Clone, Copy)]
pub struct LoadInputs<'a> {
    /// Total air velocity v_@ in NED at the CoG \[m/s\] (eq. A.1).
    pub air_velocity_ned: Vector3<f64>,
    /// Applied throttles σ_j (after stuck faults).
    pub throttle: &'a [f64],
    /// Effectiveness α_j (eq. 72).
    pub alpha: &'a [f64],
    /// External torque m_d in body axes (eq. 70) \[N m\].
    pub disturbance_b: Vector3<f64>,
    /// Which parts of the model are on.
    pub options: ModelOptions,
}

/// Computes every rotor's loads into `rotors` and returns the airframe's total
/// force (without gravity), moment and rotor angular momentum.
///
/// `lambda_guess` holds each rotor's previous λ_i (Newton warm start, eq. 19)
/// and receives the new ones.
#[inline(always)] // into the plant's stage kernel (crate::isa)
pub fn airframe_loads(
    vehicle: &Vehicle,
    state: &RigidBodyState,
    rotor_speed: &[f64],
    inputs: &LoadInputs<'_>,
    lambda_guess: &mut [f64],
    rotors: &mut [RotorLoad],
) -> BodyLoads {
    let p = &vehicle.params;
    let opt = inputs.options;
    let r_lb = state.attitude.to_rotation_matrix();
    let w = state.body_rates_b;
    // Eq. 5: airspeed of the CoG in body axes.
    let v_air_b = state.velocity_b - r_lb.inverse_transform_vector(&inputs.air_velocity_ned);
    let rho = p.air_density_kg_m3;
    let radius = p.rotor.radius_m;
    let rod_factor = p.rotor.rods_per_rotor as f64
        * 0.5
        * rho
        * p.rotor.rod_drag_coefficient
        * p.rotor.rod_area_m2;
    let altitude = -state.position_ned.z;
    // Rotor-hub altitude = CoG altitude − (R_LB s_R)_z; only the third row of R_LB is needed.
    let r_row3 = r_lb.matrix().row(2).transpose();

    let mut force = Vector3::zeros();
    let mut moment = Vector3::zeros();
    let mut momentum_z = 0.0;
    let mut momentum_z_dot = 0.0;
    // Rotors go in chunks, each in passes: airspeeds and inflow inputs, the
    // inflow solves of all the chunk's turning rotors together
    // (`solve_inflow_lanes`, vectorised), the rotor loads, their force and
    // moment sums, the motor equations, the rotor momentum sums. Passes
    // without a dependency from one rotor to the next let the CPU (or the
    // compiler) work on several rotors at once; the sums keep rotor order.
    const CHUNK: usize = 24;
    let n = vehicle.rotors.len();
    for start in (0..n).step_by(CHUNK) {
        let end = (start + CHUNK).min(n);
        let mut v_r = [Vector3::zeros(); CHUNK];
        let mut v_h = [0.0; CHUNK];
        // The turning rotors, compacted: rotor index, λ_c, μ, λ_i.
        let mut turning = [0usize; CHUNK];
        let mut lc = [0.0; CHUNK];
        let mut mu = [0.0; CHUNK];
        let mut li = [0.0; CHUNK];
        let mut count = 0;
        for j in start..end {
            let k = j - start;
            // Eq. 7: airspeed of rotor j, body axes.
            v_r[k] = v_air_b + w.cross(&vehicle.rotors[j].position_b);
            let omega = rotor_speed[j];
            if omega >= p.rotor.min_speed_rad_s && omega > 0.0 {
                let tip = omega * radius;
                v_h[k] = (v_r[k].x * v_r[k].x + v_r[k].y * v_r[k].y).sqrt();
                turning[count] = j;
                lc[count] = -v_r[k].z / tip; // eq. 18a in NED (DESIGN.md §3.2)
                mu[count] = v_h[k] / tip; // eq. 18d
                li[count] = lambda_guess[j];
                count += 1;
            }
        }
        rotor::solve_inflow_lanes(&p.rotor, &lc[..count], &mu[..count], &mut li[..count]);
        let mut next_turning = 0;
        for j in start..end {
            let k = j - start;
            let geo = &vehicle.rotors[j];
            let omega = rotor_speed[j];
            let alpha = inputs.alpha[j];
            let v_r = v_r[k];
            let mut load = RotorLoad::default();
            if next_turning < count && turning[next_turning] == j {
                let (lambda_c, mu_j, lambda_i) =
                    (lc[next_turning], mu[next_turning], li[next_turning]);
                next_turning += 1;
                let tip = omega * radius;
                let v_h = v_h[k];
                lambda_guess[j] = lambda_i;
                let c = rotor::coefficients(
                    &p.rotor,
                    &Inflow {
                        lambda_c,
                        lambda_i,
                        mu: mu_j,
                    },
                );
                let w2 = omega * omega;
                let k_g = if opt.ground_effect {
                    let hub_altitude = altitude - r_row3.dot(&geo.position_b);
                    rotor::ground_effect_factor(radius, hub_altitude)
                } else {
                    1.0
                };
                load.thrust_n = alpha * k_g * vehicle.disc_force_factor * c.cf * w2; // eqs. 16a, 20, 72a
                load.torque_nm = alpha * vehicle.disc_torque_factor * c.ctau * w2; // eqs. 16c, 72b
                if opt.h_forces && v_h > 1e-9 {
                    // Eq. 16b, opposing the in-plane airspeed (DESIGN.md §3.12), eq. 72c.
                    let h = alpha * vehicle.disc_force_factor * c.ch * w2;
                    load.h_force_b = [-h * v_r.x / v_h, -h * v_r.y / v_h];
                }
                load.lambda_i = lambda_i;
                load.induced_velocity_m_s = lambda_i * tip;
            }
            if opt.rod_drag {
                // Eq. 9: 3·½ρ C_D,rod S_rod x|x|, x = −w_R + v_i (DESIGN.md §3.2). A
                // rotor at effectiveness α makes α of its thrust, so by momentum
                // theory its slipstream is √α of v_i (our reading; eq. 72 is silent).
                let slipstream = if alpha == 1.0 { 1.0 } else { alpha.sqrt() };
                let x = -v_r.z + slipstream * load.induced_velocity_m_s;
                load.rod_force_n = rod_factor * x * x.abs();
            }
            rotors[j] = load;
        }
        // The sums over rotors, a pass of their own so the rotors above carry
        // no dependency from one to the next.
        for (load, geo) in rotors[start..end].iter().zip(&vehicle.rotors[start..end]) {
            // Eq. 12 (thrust up, −z_B) plus the rods' download under the same hub.
            let f_rotor = Vector3::new(
                load.h_force_b[0],
                load.h_force_b[1],
                load.rod_force_n - load.thrust_n,
            );
            force += f_rotor;
            // Eqs. 10, 13: s_Rj × f_Rj (gives −f ℓ sinβ, f ℓ cosβ, and the h_r H terms) and −ε τ.
            moment += geo.position_b.cross(&f_rotor);
            moment.z -= geo.spin * load.torque_nm;
        }
        // Eqs. 21–23, a pass of their own (no branches, so it vectorises): the
        // motor sees the drag torque the propeller actually makes.
        for ((load, &throttle), &omega) in rotors[start..end]
            .iter_mut()
            .zip(&inputs.throttle[start..end])
            .zip(&rotor_speed[start..end])
        {
            load.current_a = motor::current(&p.motor, throttle, omega);
            load.omega_dot = motor::omega_dot(&p.motor, load.current_a, omega, load.torque_nm);
        }
        if opt.rotor_gyroscopics {
            for ((load, geo), &omega) in rotors[start..end]
                .iter()
                .zip(&vehicle.rotors[start..end])
                .zip(&rotor_speed[start..end])
            {
                momentum_z += p.motor.rotor_inertia_kg_m2 * geo.spin * omega;
                momentum_z_dot += p.motor.rotor_inertia_kg_m2 * geo.spin * load.omega_dot;
            }
        }
    }
    if opt.body_drag {
        // Eq. 9, first term.
        let d = &p.body_drag;
        force -= 0.5
            * rho
            * Vector3::new(
                d.cd_s_x_m2 * v_air_b.x * v_air_b.x.abs(),
                d.cd_s_y_m2 * v_air_b.y * v_air_b.y.abs(),
                d.cd_s_z_m2 * v_air_b.z * v_air_b.z.abs(),
            );
    }
    moment += inputs.disturbance_b; // eq. 10: m_B = m_R + m_d
    BodyLoads {
        force_b: force,
        moment_b: moment,
        rotor_momentum_z: momentum_z,
        rotor_momentum_z_dot: momentum_z_dot,
    }
}
