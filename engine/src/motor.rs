//! BLDC motor with instantaneous current (eqs. 21–23) and the thrust → throttle
//! inverse the controller uses (docs/design-choices.md §3.13).

use crate::vehicle::MotorParams;

/// Armature current, eqs. 21 and 23: I = Sat((σ V_b − K_e ω)/R_a, 0, I_max) \[A\].
/// `throttle` σ is clipped to \[0, 1\] first.
#[inline]
pub fn current(p: &MotorParams, throttle: f64, omega: f64) -> f64 {
    let v_m = clamp(throttle, 0.0, 1.0) * p.battery_voltage_v; // eq. 21
    clamp(
        (v_m - p.ke_v_s_per_rad * omega) / p.resistance_ohm,
        0.0,
        p.max_current_a,
    )
}

/// `f64::clamp` (NaN stays NaN) as two selects, without its `lo ≤ hi` check,
/// a branch inside the rotors' lane loop (`loads.rs`).
#[inline(always)]
fn clamp(x: f64, lo: f64, hi: f64) -> f64 {
    let x = if x < lo { lo } else { x };
    if x > hi {
        hi
    } else {
        x
    }
}

/// Rotor acceleration, eq. 23 (with K_t, docs/design-choices.md §3.4):
/// I_R dω/dt = K_t I − B_m ω − τ_load \[rad/s²\], where τ_load is the
/// aerodynamic drag torque the propeller actually makes.
#[inline]
pub fn omega_dot(p: &MotorParams, current_a: f64, omega: f64, load_torque_nm: f64) -> f64 {
    (p.kt_nm_per_a * current_a - p.damping_nm_s * omega - load_torque_nm) / p.rotor_inertia_kg_m2
}

/// Throttle that holds thrust `thrust_n` in steady state, docs/design-choices.md §3.13:
/// ω_c = √(f_c/b), σ = [K_e ω_c + R_a (d ω_c² + B_m ω_c)/K_t]/V_b, clipped to \[0, 1\].
/// `b` and `d` are the thrust and drag coefficients of eq. 16 (N s², N m s²).
pub fn throttle_for_thrust(p: &MotorParams, thrust_n: f64, b: f64, d: f64) -> f64 {
    let omega = (thrust_n.max(0.0) / b).sqrt();
    let current = (d * omega * omega + p.damping_nm_s * omega) / p.kt_nm_per_a;
    ((p.ke_v_s_per_rad * omega + p.resistance_ohm * current) / p.battery_voltage_v).clamp(0.0, 1.0)
}

/// Time constant of the rotor speed about ω₀ with drag τ = d ω² and unsaturated
/// current: linearising eq. 23, 1/T = (K_t K_e/R_a + B_m + 2 d ω₀)/I_R \[s\].
pub fn linearised_time_constant(p: &MotorParams, omega0: f64, d: f64) -> f64 {
    p.rotor_inertia_kg_m2
        / (p.kt_nm_per_a * p.ke_v_s_per_rad / p.resistance_ohm + p.damping_nm_s + 2.0 * d * omega0)
}

/// Largest steady rotor speed the current limit allows against drag d ω²:
/// K_t I_max = B_m ω + d ω² \[rad/s\].
pub fn max_steady_speed(p: &MotorParams, d: f64) -> f64 {
    let (a, b, c) = (d, p.damping_nm_s, -p.kt_nm_per_a * p.max_current_a);
    (-b + (b * b - 4.0 * a * c).sqrt()) / (2.0 * a)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn current_saturates_at_both_ends() {
        let p = MotorParams::default();
        assert_eq!(current(&p, 1.0, 0.0), p.max_current_a);
        assert_eq!(current(&p, 0.0, 100.0), 0.0);
        // Unsaturated: (0.6·88.8 − 0.2221·200)/0.05 = (53.28 − 44.42)/0.05 = 177.2 → saturated;
        // at ω = 230: (53.28 − 51.083)/0.05 = 43.94 A.
        assert!((current(&p, 0.6, 230.0) - 43.94).abs() < 1e-9);
    }

    #[test]
    fn throttle_inverse_holds_speed_steady() {
        // Steady state at the throttle the inverse gives: dω/dt = 0 at ω_c.
        let p = MotorParams::default();
        let (b, d) = (5.957e-3, 3.336e-4);
        let f = 245.2;
        let sigma = throttle_for_thrust(&p, f, b, d);
        let omega = (f / b).sqrt();
        let i = current(&p, sigma, omega);
        assert!(omega_dot(&p, i, omega, d * omega * omega).abs() < 1e-9);
    }

    #[test]
    fn hover_time_constant_is_about_40_ms() {
        // docs/design-choices.md §2: ≈ 0.04 s at hover (ω ≈ 202.9 rad/s, d = 3.336e-4).
        let t = linearised_time_constant(&MotorParams::default(), 202.9, 3.336e-4);
        assert!((t - 0.04).abs() < 0.002, "{t}");
    }

    #[test]
    fn max_speed_gives_design_thrust_margin() {
        // docs/design-choices.md §2: f_max ≈ 595 N per rotor (T/W ≈ 2.4) from I_max = 150 A.
        let p = MotorParams::default();
        let w = max_steady_speed(&p, 3.336e-4);
        let f_max = 5.957e-3 * w * w;
        assert!((f_max - 595.0).abs() / 595.0 < 0.02, "{f_max}");
    }
}
