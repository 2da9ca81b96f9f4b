//! Actuator faults (eq. 72).

use gauntlet_engine::faults::{FaultEvent, FaultSchedule};
use gauntlet_engine::loads::ModelOptions;
use gauntlet_engine::plant::Environment;
use gauntlet_engine::rigid_body::RigidBodyState;
use gauntlet_engine::vehicle::VehicleParams;
use gauntlet_engine::wind::WindConfig;
use nalgebra::{UnitQuaternion, Vector3};

use crate::common::{plant_with, state_at};

#[test]
fn alpha_zero_removes_exactly_that_rotors_thrust_torque_and_h() {
    let plant = plant_with(VehicleParams::default(), ModelOptions::default());
    // Edgewise flight in a steady wind so every rotor has H ≠ 0.
    let wind = WindConfig {
        steady: gauntlet_engine::wind::SteadyWind {
            speed_m_s: 5.0,
            from_deg: 30.0,
        },
        ..WindConfig::default()
    };
    let healthy = Environment {
        wind: wind.clone(),
        ..Environment::default()
    };
    let faulty = Environment {
        wind,
        faults: FaultSchedule {
            events: vec![FaultEvent::Step {
                rotor: 5,
                start_s: 0.0,
                alpha: 0.0,
            }],
        },
        ..Environment::default()
    };
    let body = RigidBodyState {
        position_ned: Vector3::new(0.0, 0.0, -80.0),
        velocity_b: Vector3::new(12.0, 1.0, 0.5),
        attitude: UnitQuaternion::from_euler_angles(0.02, -0.05, 0.4),
        body_rates_b: Vector3::new(0.01, 0.02, -0.01),
    };
    let omega: Vec<f64> = (0..18).map(|k| 200.0 + k as f64).collect();
    let s = state_at(&plant, body, &omega, &healthy);
    let (b_ok, l_ok) = plant.rotor_loads(&s, &healthy, &[0.55; 18]);
    let (b_f, l_f) = plant.rotor_loads(&s, &faulty, &[0.55; 18]);
    assert!(l_ok[4].thrust_n > 100.0 && l_ok[4].h_force_b[0].abs() > 0.1);
    assert_eq!(l_f[4].thrust_n, 0.0);
    assert_eq!(l_f[4].torque_nm, 0.0);
    assert_eq!(l_f[4].h_force_b, [0.0, 0.0]);
    for j in (0..18).filter(|&j| j != 4) {
        assert_eq!(l_f[j], l_ok[j], "rotor {} changed", j + 1);
    }
    // The airframe force changes by exactly rotor 5's share (thrust, H, and its
    // slipstream's download on the rods).
    let share = Vector3::new(
        l_ok[4].h_force_b[0],
        l_ok[4].h_force_b[1],
        l_ok[4].rod_force_n - l_ok[4].thrust_n,
    ) - Vector3::new(0.0, 0.0, l_f[4].rod_force_n);
    assert!(((b_ok.force_b - b_f.force_b) - share).norm() < 1e-9);
}
