//! BLDC motor (eqs. 21–23): step response and current limit.

use gauntlet_engine::loads::ModelOptions;
use gauntlet_engine::motor;
use gauntlet_engine::plant::Environment;
use gauntlet_engine::trim::{hover_trim, trimmed_state};
use gauntlet_engine::vehicle::{MotorParams, VehicleParams};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

use crate::common::{plant_with, state_at};

#[test]
fn small_throttle_step_has_the_linearised_time_constant() {
    // One motor against the static-hover drag τ = d ω² (d = 3.336e-4), from its
    // steady state at 202.9 rad/s, throttle stepped by +1 %. Linearising eq. 23 by
    // hand: 1/T = (K_t K_e/R_a + B_m + 2 d ω₀)/I_R
    //          = (0.2221²/0.05 + 0.001 + 2·3.336e-4·202.9)/0.045 → T = 0.04008 s.
    let expected_t = 0.045 / (0.2221 * 0.2221 / 0.05 + 0.001 + 2.0 * 3.336e-4 * 202.9);
    let p = MotorParams::default();
    let d = 3.336e-4;
    let w0 = 202.9;
    let sigma0 = motor::throttle_for_thrust(&p, 5.957e-3 * w0 * w0, 5.957e-3, d);
    let sigma1 = sigma0 + 0.01;
    let f = |w: f64| motor::omega_dot(&p, motor::current(&p, sigma1, w), w, d * w * w);
    // The final speed: solve f(w) = 0 by bisection.
    let (mut lo, mut hi) = (w0, w0 + 50.0);
    for _ in 0..200 {
        let mid = 0.5 * (lo + hi);
        if f(mid) > 0.0 {
            lo = mid
        } else {
            hi = mid
        }
    }
    let w_final = lo;
    // RK4 at 0.1 ms until 63.2 % of the step is reached.
    let (mut w, mut t, h) = (w0, 0.0, 1e-4);
    let target = w0 + (1.0 - (-1f64).exp()) * (w_final - w0);
    while w < target {
        let k1 = f(w);
        let k2 = f(w + 0.5 * h * k1);
        let k3 = f(w + 0.5 * h * k2);
        let k4 = f(w + h * k3);
        w += h / 6.0 * (k1 + 2.0 * k2 + 2.0 * k3 + k4);
        t += h;
    }
    assert!(
        (t / expected_t - 1.0).abs() < 0.10,
        "rise to 63 % in {t} s, linearised T = {expected_t} s"
    );
}

#[test]
fn full_throttle_saturates_the_current_at_i_max() {
    let plant = plant_with(VehicleParams::default(), ModelOptions::default());
    let env = Environment::default();
    let trim = hover_trim(&plant, 100.0).unwrap();
    let mut state = state_at(&plant, trimmed_state(100.0, 0.0), &trim.omega_rad_s, &env);
    let mut rng = ChaCha8Rng::seed_from_u64(0);
    // At σ = 1 the unsaturated current would be (88.8 − 0.2221·205)/0.05 ≈ 865 A.
    plant.step(&mut state, &env, &[1.0; 18], &mut rng);
    let (_, loads) = plant.rotor_loads(&state, &env, &[1.0; 18]);
    assert!(loads.iter().all(|l| l.current_a == 150.0));
    // Rotors accelerate at (K_t I_max − B ω − τ)/I_R ≈ (33.3 − 14.2)/0.045 ≈ 420 rad/s².
    let dw = loads[0].omega_dot;
    assert!(dw > 350.0 && dw < 500.0, "{dw}");
    // And zero throttle gives zero current (no regenerative braking, eq. 23).
    let (_, idle) = plant.rotor_loads(&state, &env, &[0.0; 18]);
    assert!(idle.iter().all(|l| l.current_a == 0.0));
}
