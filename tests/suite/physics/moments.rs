//! The moment model (eqs. 10–13) against the layout's symmetry.

use gauntlet_engine::loads::ModelOptions;
use gauntlet_engine::plant::Environment;
use gauntlet_engine::trim::trimmed_state;
use gauntlet_engine::vehicle::VehicleParams;

use crate::common::{plant_with, state_at};

#[test]
fn equal_speeds_make_no_roll_pitch_or_yaw_moment() {
    let plant = plant_with(VehicleParams::default(), ModelOptions::default());
    let env = Environment::default();
    let state = state_at(&plant, trimmed_state(50.0, 0.3), &[210.0; 18], &env);
    let (body, loads) = plant.rotor_loads(&state, &env, &[0.5; 18]);
    let thrust: f64 = loads.iter().map(|l| l.thrust_n).sum();
    // Both rings are evenly spaced and 9 rotors spin each way: every moment cancels.
    let scale = thrust * 3.675;
    assert!(body.moment_b.x.abs() < 1e-12 * scale, "{}", body.moment_b.x);
    assert!(body.moment_b.y.abs() < 1e-12 * scale, "{}", body.moment_b.y);
    assert!(body.moment_b.z.abs() < 1e-12 * scale, "{}", body.moment_b.z);
}

#[test]
fn spin_pattern_yaws_only() {
    let plant = plant_with(VehicleParams::default(), ModelOptions::default());
    let env = Environment::default();
    // ε_j = +1 rotors (even j) faster, ε_j = −1 (odd j) slower. The even rotors sit
    // every 60° on the outer ring and every 120° on the inner one, so their
    // thrust moments cancel; the yaw moment −Σ ε_j τ_j is negative.
    let omega: Vec<f64> = (1..=18)
        .map(|j| if j % 2 == 0 { 215.0 } else { 195.0 })
        .collect();
    let state = state_at(&plant, trimmed_state(50.0, 0.0), &omega, &env);
    let (body, loads) = plant.rotor_loads(&state, &env, &[0.5; 18]);
    let yaw_by_hand: f64 = loads
        .iter()
        .enumerate()
        .map(|(k, l)| {
            if (k + 1) % 2 == 0 {
                -l.torque_nm
            } else {
                l.torque_nm
            }
        })
        .sum();
    assert!(yaw_by_hand < -10.0, "{yaw_by_hand}");
    assert!((body.moment_b.z - yaw_by_hand).abs() < 1e-9);
    assert!(body.moment_b.x.abs() < 1e-9 * yaw_by_hand.abs());
    assert!(body.moment_b.y.abs() < 1e-9 * yaw_by_hand.abs());
}

#[test]
fn one_rotor_faster_rolls_and_pitches_by_its_arm() {
    // Eq. 13 by hand: an extra thrust Δf on rotor 4 (β = 105°, ℓ = 3.675 m) gives
    // τ_x = −Δf ℓ sin β and τ_y = Δf ℓ cos β.
    let options = ModelOptions {
        rod_drag: false,
        ..ModelOptions::default()
    };
    let plant = plant_with(VehicleParams::default(), options);
    let env = Environment::default();
    let mut omega = vec![205.0; 18];
    let base = state_at(&plant, trimmed_state(50.0, 0.0), &omega, &env);
    let (b0, l0) = plant.rotor_loads(&base, &env, &[0.5; 18]);
    omega[3] = 230.0;
    let bumped = state_at(&plant, trimmed_state(50.0, 0.0), &omega, &env);
    let (b1, l1) = plant.rotor_loads(&bumped, &env, &[0.5; 18]);
    let df = l1[3].thrust_n - l0[3].thrust_n;
    let beta = 105f64.to_radians();
    assert!(((b1.moment_b.x - b0.moment_b.x) - (-df * 3.675 * beta.sin())).abs() < 1e-9);
    assert!(((b1.moment_b.y - b0.moment_b.y) - (df * 3.675 * beta.cos())).abs() < 1e-9);
}
