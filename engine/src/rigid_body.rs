//! Rigid-body 6-DOF equations of motion (eqs. 1–4) with the rotors' inertial
//! reaction and gyroscopic moments (eqs. 14–15).
//!
//! Attitude is a unit quaternion q_LB (body → NED) rather than the Euler angles
//! of eq. 1d: the same kinematics without the singularity at θ = ±90°; Euler
//! angles are derived from it where the controller needs them.

use nalgebra::{Matrix3, Quaternion, UnitQuaternion, Vector3};

/// Kinematic state of the airframe.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RigidBodyState {
    /// s_BE in NED \[m\].
    pub position_ned: Vector3<f64>,
    /// v_B^E in body axes \[m/s\] (u, v, w).
    pub velocity_b: Vector3<f64>,
    /// Attitude q_LB: rotates body vectors into NED.
    pub attitude: UnitQuaternion<f64>,
    /// ω^BE in body axes \[rad/s\] (p, q, r).
    pub body_rates_b: Vector3<f64>,
}

/// Time derivative of [`RigidBodyState`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RigidBodyRates {
    /// ṡ in NED \[m/s\] (eq. 1b).
    pub position_dot: Vector3<f64>,
    /// v̇ in body axes \[m/s²\] (eq. 1a).
    pub velocity_dot: Vector3<f64>,
    /// q̇ = ½ q ⊗ (0, ω).
    pub attitude_dot: Quaternion<f64>,
    /// ω̇ in body axes \[rad/s²\] (eq. 1c).
    pub body_rates_dot: Vector3<f64>,
}

/// Mass properties the equations need.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MassProperties {
    /// m \[kg\].
    pub mass_kg: f64,
    /// J \[kg m²\].
    pub inertia: Matrix3<f64>,
    /// J⁻¹.
    pub inertia_inv: Matrix3<f64>,
    /// g \[m/s²\], along NED +z.
    pub gravity_m_s2: f64,
}

/// Forces and moments acting on the airframe, body axes.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct BodyLoads {
    /// f_a + f_p (aerodynamic + propulsive) \[N\]; gravity is added here.
    pub force_b: Vector3<f64>,
    /// m_B = m_R + m_d (eq. 10) \[N m\].
    pub moment_b: Vector3<f64>,
    /// Σ I_R ε_j ω_j along body z \[N m s\]: the rotors' angular momentum (eq. 15).
    pub rotor_momentum_z: f64,
    /// Σ I_R ε_j ω̇_j \[N m\]: m_IR of eq. 14 (with dω/dt, docs/design-choices.md §3.4).
    pub rotor_momentum_z_dot: f64,
}

/// The right-hand side of eq. 1.
#[inline(always)] // into the plant's stage kernel (crate::isa)
pub fn derivative(mp: &MassProperties, s: &RigidBodyState, loads: &BodyLoads) -> RigidBodyRates {
    let w = s.body_rates_b;
    let r_lb = s.attitude.to_rotation_matrix();
    // [T]^BL g^L: gravity in body axes (eq. 1a, eq. 2).
    let g_b = r_lb.inverse_transform_vector(&Vector3::new(0.0, 0.0, mp.gravity_m_s2));
    // Eq. 1a: v̇ = F/m − Ω v + T g.
    let velocity_dot = loads.force_b / mp.mass_kg - w.cross(&s.velocity_b) + g_b;
    // Eq. 1b: ṡ = T̃ v.
    let position_dot = r_lb * s.velocity_b;
    // Eq. 14 (m_IR) and eq. 15 (m_GR = Ω h_R).
    let h_r = Vector3::new(0.0, 0.0, loads.rotor_momentum_z);
    let m_ir = Vector3::new(0.0, 0.0, loads.rotor_momentum_z_dot);
    let m_gr = w.cross(&h_r);
    // Eq. 1c: ω̇ = J⁻¹ (m_B − m_IR − m_GR − Ω J ω).
    let body_rates_dot =
        mp.inertia_inv * (loads.moment_b - m_ir - m_gr - w.cross(&(mp.inertia * w)));
    let attitude_dot = s.attitude.quaternion() * Quaternion::new(0.0, w.x, w.y, w.z) * 0.5;
    RigidBodyRates {
        position_dot,
        velocity_dot,
        attitude_dot,
        body_rates_dot,
    }
}

/// ZYX Euler angles (φ, θ, ψ) of a body → NED attitude \[rad\].
pub fn euler_angles(q_lb: &UnitQuaternion<f64>) -> Vector3<f64> {
    let (roll, pitch, yaw) = q_lb.euler_angles();
    Vector3::new(roll, pitch, yaw)
}

/// Body → NED attitude from ZYX Euler angles \[rad\].
pub fn attitude_from_euler(phi: f64, theta: f64, psi: f64) -> UnitQuaternion<f64> {
    UnitQuaternion::from_euler_angles(phi, theta, psi)
}

/// T_Φ of eq. 3: Euler-angle rates from body rates.
pub fn euler_rate_matrix(phi: f64, theta: f64) -> Matrix3<f64> {
    let (sp, cp) = phi.sin_cos();
    let (tt, ct) = (theta.tan(), theta.cos());
    Matrix3::new(1.0, sp * tt, cp * tt, 0.0, cp, -sp, 0.0, sp / ct, cp / ct)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn quaternion_matches_eq2() {
        // [T]^BL of eq. 2 is the transpose of q_LB's rotation matrix.
        let (phi, theta, psi) = (0.3, -0.2, 1.1);
        let q = attitude_from_euler(phi, theta, psi);
        let (sf, cf) = f64::sin_cos(phi);
        let (st, ct) = f64::sin_cos(theta);
        let (ss, cs) = f64::sin_cos(psi);
        let t_bl = Matrix3::new(
            ct * cs,
            ct * ss,
            -st,
            sf * st * cs - cf * ss,
            sf * st * ss + cf * cs,
            sf * ct,
            cf * st * cs + sf * ss,
            cf * st * ss - sf * cs,
            cf * ct,
        );
        let r = q.to_rotation_matrix().into_inner();
        assert!((r.transpose() - t_bl).norm() < 1e-12);
        let e = euler_angles(&q);
        assert!((e - Vector3::new(phi, theta, psi)).norm() < 1e-12);
    }

    #[test]
    fn euler_rate_matrix_matches_quaternion_kinematics() {
        // Φ̇ = T_Φ ω (eq. 3) against a finite difference of the quaternion kinematics.
        let q = attitude_from_euler(0.2, 0.3, -0.5);
        let w = Vector3::new(0.1, -0.2, 0.3);
        let dt = 1e-6;
        let q2 = q * UnitQuaternion::from_scaled_axis(w * dt);
        let fd = (euler_angles(&q2) - euler_angles(&q)) / dt;
        let e = euler_angles(&q);
        let analytic = euler_rate_matrix(e.x, e.y) * w;
        assert!((fd - analytic).norm() < 1e-5, "{fd} vs {analytic}");
    }
}
