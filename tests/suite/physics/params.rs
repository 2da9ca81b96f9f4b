//! Vehicle parameter files and their errors.

use gauntlet_engine::vehicle::{Vehicle, VehicleParams};

fn err(toml: &str) -> gauntlet_engine::ConfigError {
    VehicleParams::from_toml_str(toml).unwrap_err()
}

#[test]
fn shipped_vehicle_file_is_the_default() {
    let text = std::fs::read_to_string(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../campaigns/vehicles/volocopter-2x.toml"
    ))
    .unwrap();
    assert_eq!(
        VehicleParams::from_toml_str(&text).unwrap(),
        VehicleParams::default()
    );
}

#[test]
fn partial_file_keeps_other_defaults() {
    let p =
        VehicleParams::from_toml_str("mass_kg = 500.0\n[inertia]\nixx_kg_m2 = 800.0\n").unwrap();
    assert_eq!(p.mass_kg, 500.0);
    assert_eq!(p.inertia.ixx_kg_m2, 800.0);
    assert_eq!(p.inertia.iyy_kg_m2, 790.0);
}

#[test]
fn negative_mass_names_the_field() {
    let e = err("mass_kg = -3.0");
    assert_eq!(e.field, "mass_kg");
    assert!(e.message.contains("> 0"), "{e}");
}

#[test]
fn non_positive_definite_inertia_names_the_field() {
    let e = err("[inertia]\nixx_kg_m2 = 10.0\nizz_kg_m2 = 10.0\nixz_kg_m2 = 11.0\n");
    assert_eq!(e.field, "inertia.ixz_kg_m2");
    assert!(e.message.contains("positive definite"), "{e}");
    assert_eq!(
        err("[inertia]\niyy_kg_m2 = 0.0\n").field,
        "inertia.iyy_kg_m2"
    );
}

#[test]
fn fewer_than_four_rotors_is_refused() {
    let e = err("[geometry]\nrings = [{ count = 3, arm_m = 2.0, first_azimuth_deg = 0.0, spacing_deg = 120.0 }]\n");
    assert_eq!(e.field, "geometry.rings");
    assert!(e.message.contains("at least 4"), "{e}");
}

#[test]
fn nan_names_the_field() {
    let e = err("[motor]\nresistance_ohm = nan\n");
    assert_eq!(e.field, "motor.resistance_ohm");
    assert!(e.message.contains("finite"), "{e}");
}

#[test]
fn unknown_field_and_syntax_errors_say_where() {
    let e = err("mass_kg = 450.0\nmass_lb = 990.0\n");
    assert!(
        e.message.contains("mass_lb") && e.message.contains("line 2"),
        "{e}"
    );
    let e = err("mass_kg = = 1");
    assert!(e.message.contains("line 1"), "{e}");
}

#[test]
fn quad_geometry_works_too() {
    // Not hard-wired to 18: a 4-rotor X layout builds and trims.
    let p = VehicleParams::from_toml_str(
        "mass_kg = 2.0\n[inertia]\nixx_kg_m2 = 0.02\niyy_kg_m2 = 0.02\nizz_kg_m2 = 0.04\nixz_kg_m2 = 0.0\n\
         [geometry]\nrotor_plane_above_cog_m = 0.02\nrings = [{ count = 4, arm_m = 0.25, first_azimuth_deg = 45.0, spacing_deg = 90.0 }]\n\
         [rotor]\nradius_m = 0.12\n[motor]\nrotor_inertia_kg_m2 = 1e-5\nkt_nm_per_a = 0.01\nke_v_s_per_rad = 0.01\nresistance_ohm = 0.1\nbattery_voltage_v = 16.0\nmax_current_a = 30.0\n",
    )
    .unwrap();
    let v = Vehicle::new(p).unwrap();
    assert_eq!(v.rotor_count(), 4);
}
