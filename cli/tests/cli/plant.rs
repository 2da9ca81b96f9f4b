//! `gauntlet plant trim`: the hover trim, with and without a vehicle file.

use crate::support::{gauntlet, gauntlet_ok, stdout_json, temp_dir};

#[test]
fn plant_trim_json_has_the_documented_keys_and_balances_weight() {
    let out = gauntlet_ok(&["plant", "trim", "--json", "--no-rod-drag"]);
    let v = stdout_json(&out);
    for key in [
        "omega_rad_s",
        "thrust_n",
        "torque_nm",
        "current_a",
        "throttle",
    ] {
        assert_eq!(v[key].as_array().map(Vec::len), Some(18), "{key}");
    }
    // Without rods, Σf = m g = 450 · 9.80665 N, and each rotor ω ≈ 202.9 rad/s (docs/design-choices.md §2).
    assert!((v["total_thrust_n"].as_f64().unwrap() - 4412.9925).abs() < 1e-3);
    let w = v["omega_rad_s"][0].as_f64().unwrap();
    assert!((w / 202.9 - 1.0).abs() < 0.005, "{w}");
    // Power = Σ σ V_b I.
    let p: f64 = (0..18)
        .map(|j| v["throttle"][j].as_f64().unwrap() * 88.8 * v["current_a"][j].as_f64().unwrap())
        .sum();
    assert!((v["power_w"].as_f64().unwrap() / p - 1.0).abs() < 1e-9);
}

#[test]
fn plant_trim_reads_a_vehicle_file() {
    let dir = temp_dir("heavy");
    let path = dir.path().join("heavy.toml");
    std::fs::write(&path, "mass_kg = 540.0\n").unwrap();
    let out = gauntlet_ok(&[
        "plant",
        "trim",
        "--json",
        "--no-rod-drag",
        "--vehicle",
        path.to_str().unwrap(),
    ]);
    let v = stdout_json(&out);
    // 20 % heavier: ω scales by √1.2 at hover (f = b ω², b fixed in static hover).
    let w = v["omega_rad_s"][0].as_f64().unwrap();
    assert!((w / (202.864 * 1.2f64.sqrt()) - 1.0).abs() < 1e-3, "{w}");
}

#[test]
fn bad_vehicle_file_fails_with_the_field_named() {
    let dir = temp_dir("bad-vehicle");
    let path = dir.path().join("bad.toml");
    std::fs::write(&path, "mass_kg = -1.0\n").unwrap();
    let out = gauntlet(&["plant", "trim", "--vehicle", path.to_str().unwrap()]);
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("mass_kg") && err.contains("> 0"), "{err}");
    assert!(!err.contains("panicked"), "{err}");
}

#[test]
fn missing_vehicle_file_is_an_error_not_a_panic() {
    let out = gauntlet(&["plant", "trim", "--vehicle", "/nonexistent/vehicle.toml"]);
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("/nonexistent/vehicle.toml") && !err.contains("panicked"),
        "{err}"
    );
}
