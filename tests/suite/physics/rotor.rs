//! The BEMT rotor seen through the plant: climb, descent and edgewise flight.

use gauntlet_engine::loads::ModelOptions;
use gauntlet_engine::plant::Environment;
use gauntlet_engine::rigid_body::RigidBodyState;
use gauntlet_engine::vehicle::VehicleParams;
use nalgebra::{UnitQuaternion, Vector3};

use crate::common::{plant_with, state_at};

const OMEGA: f64 = 200.0;
const R: f64 = 0.5969;

fn body_moving(velocity_b: Vector3<f64>) -> RigidBodyState {
    RigidBodyState {
        position_ned: Vector3::new(0.0, 0.0, -100.0),
        velocity_b,
        attitude: UnitQuaternion::identity(),
        body_rates_b: Vector3::zeros(),
    }
}

/// Rotor 1's thrust and λ_i at fixed ω with the airframe moving at `velocity_b`.
fn rotor1(velocity_b: Vector3<f64>) -> (f64, f64) {
    let options = ModelOptions {
        rod_drag: false,
        body_drag: false,
        ..ModelOptions::default()
    };
    let plant = plant_with(VehicleParams::default(), options);
    let env = Environment::default();
    let state = state_at(&plant, body_moving(velocity_b), &[OMEGA; 18], &env);
    let (_, loads) = plant.rotor_loads(&state, &env, &[0.5; 18]);
    (loads[0].thrust_n, loads[0].lambda_i)
}

#[test]
fn climbing_lowers_thrust_and_descending_raises_it() {
    let (hover, _) = rotor1(Vector3::zeros());
    let (climb, _) = rotor1(Vector3::new(0.0, 0.0, -3.0)); // NED: −w is up
    let (descent, _) = rotor1(Vector3::new(0.0, 0.0, 3.0));
    assert!(
        climb < hover && hover < descent,
        "{climb} < {hover} < {descent}"
    );
    // Size by hand: λ_c = 3/(200·0.5969) = 0.0251 in a climb. The total inflow λ
    // rises, C_f = 0.0386 − 0.182 λ falls; a ~6 % effect, not a rounding error.
    assert!(hover / climb > 1.02 && descent / hover > 1.02);
}

#[test]
fn edgewise_thrust_follows_eq17_and_momentum_theory() {
    let (hover, li_hover) = rotor1(Vector3::zeros());
    let (edge, li_edge) = rotor1(Vector3::new(15.0, 0.0, 0.0));
    let disc = 0.5 * 1.225 * std::f64::consts::PI * R.powi(4) * OMEGA * OMEGA;
    let mu = 15.0 / (OMEGA * R);
    // Eq. 17a: ΔC_f = 0.0705 μ² − 0.182 (λ_i,edge − λ_i,hover) with λ_c = 0.
    let d_cf = 0.0705 * mu * mu - 0.182 * (li_edge - li_hover);
    assert!(((edge - hover) / disc - d_cf).abs() < 1e-12);
    // The momentum side of eq. 19: C_f = 4 λ_i √(λ_i² + μ²) (C_f = 2 C_T).
    assert!((edge / disc - 4.0 * li_edge * (li_edge * li_edge + mu * mu).sqrt()).abs() < 1e-9);
    // Edgewise flow relieves the induced inflow (Glauert): thrust goes up.
    assert!(li_edge < li_hover && edge > hover);
}
