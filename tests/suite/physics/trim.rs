//! Hover trim against docs/design-choices.md §2 and eq. 9 by hand.

use gauntlet_engine::loads::ModelOptions;
use gauntlet_engine::trim::hover_trim;
use gauntlet_engine::vehicle::VehicleParams;

use crate::common::plant_with;

/// λ_i in static hover from eq. 19 with λ_c = μ = 0: 4λ² + 0.182λ − 0.0386 = 0.
fn static_lambda() -> f64 {
    (-0.182 + (0.182f64 * 0.182 + 16.0 * 0.0386).sqrt()) / 8.0
}

#[test]
fn hover_without_rod_drag_matches_design_md() {
    let options = ModelOptions {
        rod_drag: false,
        ..ModelOptions::default()
    };
    let plant = plant_with(VehicleParams::default(), options);
    let t = hover_trim(&plant, 100.0).unwrap();
    // docs/design-choices.md §2: ω ≈ 202.9 rad/s, f ≈ 245.2 N per rotor, λ_i 0.0781; within 0.5 %.
    for j in 0..18 {
        assert!(
            (t.omega_rad_s[j] / 202.9 - 1.0).abs() < 0.005,
            "ω_{} = {}",
            j + 1,
            t.omega_rad_s[j]
        );
        assert!(
            (t.thrust_n[j] / 245.2 - 1.0).abs() < 0.005,
            "f_{} = {}",
            j + 1,
            t.thrust_n[j]
        );
        let lambda_i = t.induced_velocity_m_s[j] / (t.omega_rad_s[j] * 0.5969);
        assert!((lambda_i / 0.0781 - 1.0).abs() < 0.005, "λ_i = {lambda_i}");
        // C_f = f/(½ρπR⁴ω²) ≈ 0.0244 and C_τ = τ/(½ρπR⁵ω²) ≈ 0.00229.
        let disc =
            0.5 * 1.225 * std::f64::consts::PI * 0.5969f64.powi(4) * t.omega_rad_s[j].powi(2);
        assert!((t.thrust_n[j] / disc / 0.0244 - 1.0).abs() < 0.005);
        assert!((t.torque_nm[j] / (disc * 0.5969) / 0.00229 - 1.0).abs() < 0.005);
    }
    // Σf = m g exactly (to the trim's tolerance) with no download.
    assert!((t.total_thrust_n - 450.0 * 9.80665).abs() < 1e-5);
}

#[test]
fn hover_with_rod_drag_carries_the_rods_download() {
    let plant = plant_with(VehicleParams::default(), ModelOptions::default());
    let t = hover_trim(&plant, 100.0).unwrap();
    // By hand from eq. 9: each rotor's rods carry D = 3·½ρ C_D,rod S_rod v_i², and
    // in static hover v_i = λ_i ω R with λ_i fixed, f = b ω², so D = κ f with
    // κ = 3·½ρ C S λ_i² R² / b, b = ½ρπR⁴ C_f. Balance: Σf (1 − κ) = m g.
    let lambda = static_lambda();
    let b = 0.5 * 1.225 * std::f64::consts::PI * 0.5969f64.powi(4) * (0.0386 - 0.182 * lambda);
    let kappa = 3.0 * 0.5 * 1.225 * 1.2 * 0.027 * lambda * lambda * 0.5969 * 0.5969 / b;
    let expected = 450.0 * 9.80665 / (1.0 - kappa);
    assert!(
        (t.total_thrust_n / expected - 1.0).abs() < 1e-9,
        "{} vs {}",
        t.total_thrust_n,
        expected
    );
    assert!((t.total_rod_download_n - kappa * expected).abs() < 1e-6);
    // docs/design-choices.md §2: about 5.3 N per rotor, raising hover thrust by about 2.2 %.
    assert!((kappa - 0.022).abs() < 0.001, "κ = {kappa}");
}

#[test]
fn hover_power_is_current_times_voltage() {
    let plant = plant_with(VehicleParams::default(), ModelOptions::default());
    let t = hover_trim(&plant, 100.0).unwrap();
    // Steady motor (eq. 23): I = (B ω + τ)/K_t and σ V_b = R_a I + K_e ω, so the
    // electrical power per rotor is I (R_a I + K_e ω).
    let by_hand: f64 = (0..18)
        .map(|j| {
            let i = (1e-3 * t.omega_rad_s[j] + t.torque_nm[j]) / 0.2221;
            i * (0.05 * i + 0.2221 * t.omega_rad_s[j])
        })
        .sum();
    assert!((t.power_w / by_hand - 1.0).abs() < 1e-12);
}
