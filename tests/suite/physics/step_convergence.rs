//! The integration step: halving it barely moves a turbulent open-loop flight,
//! and the same seed replays bit for bit.

use gauntlet_engine::open_loop::{fly_trimmed, paper_weather};
use gauntlet_engine::plant::{Plant, PlantConfig};
use gauntlet_engine::vehicle::{Vehicle, VehicleParams};

fn plant(dt: f64) -> Plant {
    Plant::new(
        Vehicle::new(VehicleParams::default()).unwrap(),
        PlantConfig {
            dt_s: dt,
            ..PlantConfig::default()
        },
    )
    .unwrap()
}

#[test]
fn halving_the_step_moves_a_60_s_turbulent_flight_by_under_1_cm() {
    let env = paper_weather();
    let dt = PlantConfig::default().dt_s;
    let coarse = fly_trimmed(&plant(dt), &env, 100.0, 60.0, 3).unwrap();
    let fine = fly_trimmed(&plant(dt / 2.0), &env, 100.0, 60.0, 3).unwrap();
    assert!(coarse.outcome.is_flying() && fine.outcome.is_flying());
    let travelled =
        (coarse.state.body.position_ned - nalgebra::Vector3::new(0.0, 0.0, -100.0)).norm();
    assert!(
        travelled > 100.0,
        "the wind carried the vehicle {travelled} m"
    );
    let diff = (coarse.state.body.position_ned - fine.state.body.position_ned).norm();
    assert!(diff < 0.01, "dt vs dt/2 differ by {diff} m");
}

#[test]
fn same_seed_same_flight_bit_for_bit() {
    let env = paper_weather();
    let a = fly_trimmed(&plant(0.005), &env, 100.0, 20.0, 11).unwrap();
    let b = fly_trimmed(&plant(0.005), &env, 100.0, 20.0, 11).unwrap();
    let c = fly_trimmed(&plant(0.005), &env, 100.0, 20.0, 12).unwrap();
    assert_eq!(a.state.body, b.state.body);
    assert_eq!(a.state.rotor_speed_rad_s, b.state.rotor_speed_rad_s);
    assert_ne!(
        a.state.body.position_ned, c.state.body.position_ned,
        "the seed drives the turbulence"
    );
}
