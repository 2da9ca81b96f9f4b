//! Free fall and torque-free tumbles: the rigid body against closed-form invariants.

use gauntlet_engine::plant::Environment;
use gauntlet_engine::rigid_body::RigidBodyState;
use gauntlet_engine::vehicle::VehicleParams;
use nalgebra::{Matrix3, UnitQuaternion, Vector3};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

use crate::common::{no_aero, plant_with, state_at};

#[test]
fn rotors_off_free_fall_at_g() {
    let plant = plant_with(VehicleParams::default(), no_aero());
    let env = Environment::default();
    let body = RigidBodyState {
        position_ned: Vector3::new(0.0, 0.0, -1000.0),
        velocity_b: Vector3::zeros(),
        attitude: UnitQuaternion::from_euler_angles(0.1, -0.2, 0.7),
        body_rates_b: Vector3::zeros(),
    };
    let mut state = state_at(&plant, body, &[0.0; 18], &env);
    let mut rng = ChaCha8Rng::seed_from_u64(0);
    let t: f64 = 2.0;
    let steps = (t / plant.config.dt_s).round() as usize;
    for _ in 0..steps {
        assert!(plant
            .step(&mut state, &env, &[0.0; 18], &mut rng)
            .is_flying());
    }
    // After 2 s: z = −1000 + ½ g t², v_z = g t (exact for RK4 on a constant acceleration).
    let g = 9.80665;
    assert!((state.body.position_ned.z - (-1000.0 + 0.5 * g * t * t)).abs() < 1e-9);
    assert!((state.velocity_ned() - Vector3::new(0.0, 0.0, g * t)).norm() < 1e-9);
}

/// Integrates 10 s of a tumble with rotor speeds `omega` (spinning freely in
/// near-vacuum, no friction) and checks that the inertial angular momentum
/// R_LB (J ω + h_R) and the airframe's rotational energy ½ ωᵀ J ω hold to 1e-6.
fn tumble_conserves_invariants(omega: [f64; 18]) {
    let mut params = VehicleParams::default();
    params.air_density_kg_m3 = 1e-12; // no aerodynamic load on the spinning rotors
    params.motor.damping_nm_s = 0.0;
    let plant = plant_with(params, no_aero());
    let env = Environment::default();
    let body = RigidBodyState {
        position_ned: Vector3::new(0.0, 0.0, -5000.0),
        velocity_b: Vector3::zeros(),
        attitude: UnitQuaternion::identity(),
        body_rates_b: Vector3::new(0.6, -0.4, 0.9),
    };
    let mut state = state_at(&plant, body, &omega, &env);
    let j = Matrix3::new(780.0, 0.0, 14.0, 0.0, 790.0, 0.0, 14.0, 0.0, 1200.0);
    // h_R = Σ I_R ε_j ω_j along body z, ε_j = (−1)^j.
    let h_r: f64 = omega
        .iter()
        .enumerate()
        .map(|(k, w)| 0.045 * if (k + 1) % 2 == 0 { 1.0 } else { -1.0 } * w)
        .sum();
    let momentum = |s: &gauntlet_engine::plant::PlantState| {
        let w = s.body.body_rates_b;
        s.body.attitude * (j * w + Vector3::new(0.0, 0.0, h_r))
    };
    let energy = |s: &gauntlet_engine::plant::PlantState| {
        0.5 * s.body.body_rates_b.dot(&(j * s.body.body_rates_b))
    };
    let (l0, e0) = (momentum(&state), energy(&state));
    let mut rng = ChaCha8Rng::seed_from_u64(0);
    for _ in 0..(10.0 / plant.config.dt_s).round() as usize {
        assert!(plant
            .step(&mut state, &env, &[0.0; 18], &mut rng)
            .is_flying());
    }
    let (l1, e1) = (momentum(&state), energy(&state));
    assert!((l1 - l0).norm() / l0.norm() < 1e-6, "momentum {l0} → {l1}");
    assert!((e1 - e0).abs() / e0 < 1e-6, "energy {e0} → {e1}");
    // The tumble did something: the body rates moved.
    assert!((state.body.body_rates_b - Vector3::new(0.6, -0.4, 0.9)).norm() > 0.01);
}

#[test]
fn torque_free_tumble_with_ixz_conserves_momentum_and_energy() {
    tumble_conserves_invariants([0.0; 18]);
}

#[test]
fn gyroscopic_moments_conserve_total_momentum() {
    // Unequal rotor speeds leave a net rotor angular momentum (eq. 15):
    // h_R = 0.045 Σ (−1)^j (100 + 10 j) = 0.045·10·9 = 4.05 N m s.
    let omega: [f64; 18] = std::array::from_fn(|k| 100.0 + 10.0 * (k + 1) as f64);
    tumble_conserves_invariants(omega);
}
