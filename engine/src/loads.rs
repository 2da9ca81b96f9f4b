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
    /// In-plane force α_j H_j, body x and y \[N\] (eqs. 16b, 72c, docs/design-choices.md §3.12).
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
    // Rotors go in chunks, each in passes over structure-of-arrays lanes, all
    // branch-free (selects), so the compiler vectorises them: airspeeds and
    // inflow inputs, the inflow solves (`solve_inflow_lanes`), the rotor
    // loads, the motor equations; then the force, moment and rotor momentum
    // sums in rotor order. A rotor below its minimum speed makes no load but
    // its rods' drag; its lane solves a dummy hover inflow (λ_c = μ = 0 from
    // the static λ_i, one Newton step) whose result is discarded.
    const CHUNK: usize = 24;
    let n = vehicle.rotors.len();
    let hubs = &vehicle.hubs;
    let (min_speed, dff, dtf, lambda_hover) = (
        p.rotor.min_speed_rad_s,
        vehicle.disc_force_factor,
        vehicle.disc_torque_factor,
        vehicle.lambda_i_hover,
    );
    // Local copies: the lane loops' stores cannot then alias the parameters
    // they read, which is what lets the compiler vectorise them.
    let (rotor_p, motor_p) = (p.rotor.clone(), p.motor.clone());
    for start in (0..n).step_by(CHUNK) {
        let end = (start + CHUNK).min(n);
        let m = end - start;
        let (px, py, pz) = (
            &hubs.x[start..end],
            &hubs.y[start..end],
            &hubs.z[start..end],
        );
        let omega = &rotor_speed[start..end];
        let alpha = &inputs.alpha[start..end];
        let guess = &mut lambda_guess[start..end];
        let mut vrx = [0.0; CHUNK];
        let mut vry = [0.0; CHUNK];
        let mut vrz = [0.0; CHUNK];
        let mut v_h = [0.0; CHUNK];
        let mut turning = [false; CHUNK];
        let mut lc = [0.0; CHUNK];
        let mut mu = [0.0; CHUNK];
        let mut li = [0.0; CHUNK];
        // Every lane array sliced to the chunk's m rotors, so the loops carry
        // no bounds checks and vectorise.
        let (vrx, vry, vrz, v_h) = (&mut vrx[..m], &mut vry[..m], &mut vrz[..m], &mut v_h[..m]);
        let (turning, lc, mu, li) = (&mut turning[..m], &mut lc[..m], &mut mu[..m], &mut li[..m]);
        for k in 0..m {
            // Eq. 7: airspeed of rotor k, body axes (v_air + ω × s_R).
            let (x, y, z) = (px[k], py[k], pz[k]);
            vrx[k] = v_air_b.x + (w.y * z - w.z * y);
            vry[k] = v_air_b.y + (w.z * x - w.x * z);
            vrz[k] = v_air_b.z + (w.x * y - w.y * x);
            let on = (omega[k] >= min_speed) & (omega[k] > 0.0); // `&`: no branch
            let tip = omega[k] * radius;
            v_h[k] = (vrx[k] * vrx[k] + vry[k] * vry[k]).sqrt();
            turning[k] = on;
            lc[k] = if on { -vrz[k] / tip } else { 0.0 }; // eq. 18a, docs/design-choices.md §3.2
            mu[k] = if on { v_h[k] / tip } else { 0.0 }; // eq. 18d
            li[k] = if on { guess[k] } else { lambda_hover };
        }
        rotor::solve_inflow_lanes(&rotor_p, lc, mu, li);
        // The turning rotors' warm starts for the next solve (via a local
        // array, so the select vectorises).
        let mut next_guess = [0.0; CHUNK];
        for ((n, &g), (&l, &on)) in next_guess
            .iter_mut()
            .zip(guess.iter())
            .zip(li.iter().zip(turning.iter()))
        {
            *n = if on { l } else { g };
        }
        guess.copy_from_slice(&next_guess[..m]);
        let mut thrust = [0.0; CHUNK];
        let mut torque = [0.0; CHUNK];
        let mut h_x = [0.0; CHUNK];
        let mut h_y = [0.0; CHUNK];
        let mut rod = [0.0; CHUNK];
        let mut induced = [0.0; CHUNK];
        let (thrust, torque, h_x, h_y) = (
            &mut thrust[..m],
            &mut torque[..m],
            &mut h_x[..m],
            &mut h_y[..m],
        );
        let (rod, induced) = (&mut rod[..m], &mut induced[..m]);
        for k in 0..m {
            let on = turning[k];
            let (om, a) = (omega[k], alpha[k]);
            let c = rotor::coefficients(
                &rotor_p,
                &Inflow {
                    lambda_c: lc[k],
                    lambda_i: li[k],
                    mu: mu[k],
                },
            );
            let w2 = om * om;
            let k_g = if opt.ground_effect {
                // Hub altitude = CoG altitude − (R_LB s_R)_z.
                let hub = r_row3.x * px[k] + r_row3.y * py[k] + r_row3.z * pz[k];
                rotor::ground_effect_factor(radius, altitude - hub)
            } else {
                1.0
            };
            // Eqs. 16a, 20, 72a.
            thrust[k] = if on { a * k_g * dff * c.cf * w2 } else { 0.0 };
            // Eqs. 16c, 72b.
            torque[k] = if on { a * dtf * c.ctau * w2 } else { 0.0 };
            // Eq. 16b, opposing the in-plane airspeed (docs/design-choices.md §3.12), eq. 72c.
            let h = a * dff * c.ch * w2;
            let h_on = on & opt.h_forces & (v_h[k] > 1e-9);
            h_x[k] = if h_on { -h * vrx[k] / v_h[k] } else { 0.0 };
            h_y[k] = if h_on { -h * vry[k] / v_h[k] } else { 0.0 };
            li[k] = if on { li[k] } else { 0.0 };
            induced[k] = if on { li[k] * (om * radius) } else { 0.0 };
            // Eq. 9: 3·½ρ C_D,rod S_rod x|x|, x = −w_R + v_i
            // (docs/design-choices.md §3.2). A rotor at effectiveness α makes α
            // of its thrust, so by momentum theory its slipstream is √α of v_i
            // (our reading; eq. 72 is silent).
            let slipstream = if a == 1.0 { 1.0 } else { a.sqrt() };
            let x = -vrz[k] + slipstream * induced[k];
            rod[k] = if opt.rod_drag {
                rod_factor * x * x.abs()
            } else {
                0.0
            };
        }
        // Eqs. 21–23: the motor sees the drag torque the propeller actually makes.
        for (k, load) in rotors[start..end].iter_mut().enumerate() {
            let current_a = motor::current(&motor_p, inputs.throttle[start + k], omega[k]);
            *load = RotorLoad {
                thrust_n: thrust[k],
                torque_nm: torque[k],
                h_force_b: [h_x[k], h_y[k]],
                rod_force_n: rod[k],
                lambda_i: li[k],
                induced_velocity_m_s: induced[k],
                current_a,
                omega_dot: motor::omega_dot(&motor_p, current_a, omega[k], torque[k]),
            };
        }
        // The sums over rotors, in rotor order.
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
        if opt.rotor_gyroscopics {
            for ((load, geo), &omega) in rotors[start..end]
                .iter()
                .zip(&vehicle.rotors[start..end])
                .zip(omega)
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::vehicle::VehicleParams;
    use nalgebra::UnitQuaternion;

    /// A rotor below its minimum speed makes no rotor load, only its rods'
    /// drag, keeps its inflow warm start, and leaves the other rotors' loads
    /// exactly as they are with it turning: the lanes are independent.
    #[test]
    fn a_stopped_rotor_makes_only_rod_drag_and_leaves_the_others_alone() {
        let vehicle = Vehicle::new(VehicleParams::default()).unwrap();
        let n = vehicle.rotor_count();
        let state = RigidBodyState {
            position_ned: Vector3::new(0.0, 0.0, -50.0),
            velocity_b: Vector3::new(4.0, -1.0, 0.5),
            attitude: UnitQuaternion::from_euler_angles(0.05, -0.03, 0.4),
            body_rates_b: Vector3::new(0.02, -0.01, 0.03),
        };
        let throttle = vec![0.6; n];
        let alpha = vec![1.0; n];
        let inputs = LoadInputs {
            air_velocity_ned: Vector3::new(2.0, 1.0, 0.0),
            throttle: &throttle,
            alpha: &alpha,
            disturbance_b: Vector3::zeros(),
            options: ModelOptions::default(),
        };
        let turning = vec![200.0; n];
        let mut stopped = turning.clone();
        let j = 4;
        stopped[j] = 0.5 * vehicle.params.rotor.min_speed_rad_s;
        let solve = |speeds: &[f64]| {
            let mut guess = vec![0.07; n];
            let mut rotors = vec![RotorLoad::default(); n];
            airframe_loads(&vehicle, &state, speeds, &inputs, &mut guess, &mut rotors);
            (guess, rotors)
        };
        let (guess_all, all) = solve(&turning);
        let (guess, some) = solve(&stopped);
        for k in (0..n).filter(|&k| k != j) {
            let (a, b) = (all[k], some[k]);
            assert_eq!(
                (
                    a.thrust_n,
                    a.torque_nm,
                    a.h_force_b,
                    a.rod_force_n,
                    a.lambda_i
                ),
                (
                    b.thrust_n,
                    b.torque_nm,
                    b.h_force_b,
                    b.rod_force_n,
                    b.lambda_i
                ),
                "rotor {k}"
            );
            assert_eq!(guess[k], guess_all[k]);
        }
        let s = some[j];
        assert_eq!(
            (
                s.thrust_n,
                s.torque_nm,
                s.h_force_b,
                s.lambda_i,
                s.induced_velocity_m_s
            ),
            (0.0, 0.0, [0.0, 0.0], 0.0, 0.0)
        );
        assert_eq!(guess[j], 0.07, "a stopped rotor keeps its warm start");
        // Eq. 9 by hand: x = −w_R with no slipstream; w_R from eq. 7.
        let p = &vehicle.params;
        let r_lb = state.attitude.to_rotation_matrix();
        let v_air_b = state.velocity_b - r_lb.inverse_transform_vector(&inputs.air_velocity_ned);
        let w_r = (v_air_b + state.body_rates_b.cross(&vehicle.rotors[j].position_b)).z;
        let rod = 3.0 * 0.5 * p.air_density_kg_m3 * 1.2 * 0.027 * (-w_r) * w_r.abs();
        assert!(
            (s.rod_force_n - rod).abs() <= 1e-12 * rod.abs(),
            "{} vs {rod}",
            s.rod_force_n
        );
    }
}
