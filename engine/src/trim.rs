//! Hover trim: the rotor speeds and throttles that hold the vehicle still.

use nalgebra::{DMatrix, DVector, Vector3, Vector4};

use crate::loads::{airframe_loads, LoadInputs, RotorLoad};
use crate::plant::Plant;
use crate::rigid_body::{attitude_from_euler, RigidBodyState};

/// The hover trim of one vehicle at one altitude, in still air.
#[derive(Debug, Clone, PartialEq)]
pub struct HoverTrim {
    /// CoG altitude of the trim \[m\].
    pub altitude_m: f64,
    /// Rotor speeds ω_j \[rad/s\].
    pub omega_rad_s: Vec<f64>,
    /// Thrusts f_j \[N\].
    pub thrust_n: Vec<f64>,
    /// Drag torques τ_j \[N m\].
    pub torque_nm: Vec<f64>,
    /// Motor currents I_j \[A\].
    pub current_a: Vec<f64>,
    /// Throttles σ_j.
    pub throttle: Vec<f64>,
    /// Induced velocities v_i,j \[m/s\].
    pub induced_velocity_m_s: Vec<f64>,
    /// Σ f_j \[N\].
    pub total_thrust_n: f64,
    /// Σ of the rods' download \[N\].
    pub total_rod_download_n: f64,
    /// Electrical power drawn, Σ σ_j V_b I_j \[W\].
    pub power_w: f64,
    /// Residual force and moment at the trim (should be ~0): \[F_z + W, M_x, M_y, M_z\].
    pub residual: [f64; 4],
}

/// Why a trim could not be found.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum TrimError {
    /// A rotor would need more current than I_max.
    #[error("rotor {rotor} needs {current_a:.1} A to hover, above I_max = {max_a} A")]
    CurrentLimit {
        /// Rotor number (1-based).
        rotor: usize,
        /// Current it needs \[A\].
        current_a: f64,
        /// The limit \[A\].
        max_a: f64,
    },
    /// The altitude is not a finite number.
    #[error("altitude must be a finite number of metres, got {0}")]
    InvalidAltitude(f64),
    /// The iteration did not settle.
    #[error("hover trim did not converge (residual {0:.3e})")]
    NoConvergence(f64),
}

/// Finds the hover trim of `plant`'s vehicle at `altitude_m`, level, in still air,
/// with the plant's force-model options (rod drag, ground effect...).
///
/// Unknowns are the rotor thrusts; each iteration corrects them by the
/// minimum-norm solution (eq. 46 with L = I) of the allocation G Δu = r for the
/// residual r = [m g − (upward force), −M_x, −M_y, −M_z], with G of eq. 42 built
/// for this geometry. For the default, symmetric layout it converges to equal
/// speeds; a CoG offset or odd geometry gives unequal ones.
pub fn hover_trim(plant: &Plant, altitude_m: f64) -> Result<HoverTrim, TrimError> {
    if !altitude_m.is_finite() {
        return Err(TrimError::InvalidAltitude(altitude_m));
    }
    let v = &plant.vehicle;
    let n = v.rotor_count();
    let g = allocation_matrix(plant);
    let g_pinv = (&g * g.transpose())
        .try_inverse()
        .map(|inv| g.transpose() * inv)
        .expect("G has full row rank for ≥ 4 rotors in a plane layout");
    let body = RigidBodyState {
        position_ned: Vector3::new(0.0, 0.0, -altitude_m),
        velocity_b: Vector3::zeros(),
        attitude: attitude_from_euler(0.0, 0.0, 0.0),
        body_rates_b: Vector3::zeros(),
    };
    let alpha = vec![1.0; n];
    let zero_throttle = vec![0.0; n];
    let mut lambda = vec![v.lambda_i_hover; n];
    let mut loads = vec![RotorLoad::default(); n];
    let mut thrust_cmd = vec![v.weight_n() / n as f64; n];
    let mut omega = vec![0.0; n];
    let inputs = LoadInputs {
        air_velocity_ned: Vector3::zeros(),
        throttle: &zero_throttle,
        alpha: &alpha,
        disturbance_b: Vector3::zeros(),
        options: plant.config.options,
    };
    let mut residual = Vector4::zeros();
    for _ in 0..100 {
        for j in 0..n {
            omega[j] = (thrust_cmd[j].max(0.0) / v.b_hover).sqrt();
        }
        let body_loads = airframe_loads(v, &body, &omega, &inputs, &mut lambda, &mut loads);
        residual = Vector4::new(
            v.weight_n() + body_loads.force_b.z, // upward force = −F_z
            body_loads.moment_b.x,
            body_loads.moment_b.y,
            body_loads.moment_b.z,
        );
        if residual.norm() < 1e-9 * v.weight_n() {
            break;
        }
        // v = G u, with F_T upward: raise thrust by the missing lift, cancel the moments.
        let r = DVector::from_vec(vec![residual[0], -residual[1], -residual[2], -residual[3]]);
        let du = &g_pinv * r;
        for j in 0..n {
            thrust_cmd[j] += du[j];
        }
    }
    if residual.norm() >= 1e-6 * v.weight_n() {
        return Err(TrimError::NoConvergence(residual.norm()));
    }
    let motor = &v.params.motor;
    let mut current = Vec::with_capacity(n);
    let mut throttle = Vec::with_capacity(n);
    for j in 0..n {
        // Steady eq. 23: K_t I = B_m ω + τ; eq. 21–23: σ V_b = R_a I + K_e ω.
        let i = (motor.damping_nm_s * omega[j] + loads[j].torque_nm) / motor.kt_nm_per_a;
        if i > motor.max_current_a {
            return Err(TrimError::CurrentLimit {
                rotor: j + 1,
                current_a: i,
                max_a: motor.max_current_a,
            });
        }
        current.push(i);
        throttle.push(
            (motor.resistance_ohm * i + motor.ke_v_s_per_rad * omega[j]) / motor.battery_voltage_v,
        );
    }
    let power_w = throttle
        .iter()
        .zip(&current)
        .map(|(s, i)| s * motor.battery_voltage_v * i)
        .sum();
    Ok(HoverTrim {
        altitude_m,
        thrust_n: loads.iter().map(|l| l.thrust_n).collect(),
        torque_nm: loads.iter().map(|l| l.torque_nm).collect(),
        induced_velocity_m_s: loads.iter().map(|l| l.induced_velocity_m_s).collect(),
        total_thrust_n: loads.iter().map(|l| l.thrust_n).sum(),
        total_rod_download_n: loads.iter().map(|l| l.rod_force_n).sum(),
        omega_rad_s: omega,
        current_a: current,
        throttle,
        power_w,
        residual: [residual[0], residual[1], residual[2], residual[3]],
    })
}

/// G of eq. 42 for the vehicle's geometry: rows F_T, τ_x, τ_y, τ_z per unit
/// thrust, with the hover drag-to-thrust ratio d_s/b_s in the yaw row. Arms are
/// taken from the CoG (so a CoG offset is in G).
pub fn allocation_matrix(plant: &Plant) -> DMatrix<f64> {
    let v = &plant.vehicle;
    let ratio = v.d_hover / v.b_hover;
    DMatrix::from_fn(4, v.rotor_count(), |row, j| {
        let r = &v.rotors[j];
        match row {
            0 => 1.0,
            1 => -r.position_b.y, // −ℓ sin β
            2 => r.position_b.x,  // ℓ cos β
            _ => -r.spin * ratio, // −ε d_s/b_s
        }
    })
}

/// A level airframe at rest at `altitude_m` heading `yaw_rad`: the body state of
/// a hover trim, to start a flight from with the trim's rotor speeds.
pub fn trimmed_state(altitude_m: f64, yaw_rad: f64) -> RigidBodyState {
    RigidBodyState {
        position_ned: Vector3::new(0.0, 0.0, -altitude_m),
        velocity_b: Vector3::zeros(),
        attitude: attitude_from_euler(0.0, 0.0, yaw_rad),
        body_rates_b: Vector3::zeros(),
    }
}
