//! Acceptance tests of the flight control system (issue #3) on the paper's
//! scenarios in `campaigns/paper/`. Each flight takes a fraction of a second.

use std::path::{Path, PathBuf};

use gauntlet_engine::control::allocation::Saturation;
use gauntlet_engine::control::cancdo::NetworkControlInput;
use gauntlet_engine::control::closed_loop::FlightSetup;
use gauntlet_engine::control::report::{FlightOutcome, FlightReport};
use gauntlet_engine::control::scenario::Scenario;
use gauntlet_engine::control::timeseries::Timeseries;

fn paper_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../campaigns/paper")
}

fn scenario(file: &str) -> Scenario {
    Scenario::load_layered(&paper_dir().join(file), &|p| std::fs::read_to_string(p)).unwrap()
}

fn fly(file: &str, seed: u64) -> FlightReport {
    FlightSetup::new(&scenario(file)).unwrap().fly(seed, None)
}

#[test]
fn every_paper_scenario_loads_and_validates() {
    for entry in std::fs::read_dir(paper_dir()).unwrap() {
        let path = entry.unwrap().path();
        if path.extension().is_some_and(|e| e == "toml") {
            let s = Scenario::load_layered(&path, &|p| std::fs::read_to_string(p)).unwrap();
            assert!(FlightSetup::new(&s).is_ok(), "{}", path.display());
        }
    }
}

#[test]
fn s3_completes_within_the_issue_bounds() {
    let r = fly("s3.toml", 0);
    assert_eq!(r.outcome, FlightOutcome::Completed, "{}", r.outcome_detail);
    assert_eq!(r.sim_time_s, 220.0);
    assert!(r.rrmse_pos_pct < 1.0, "RRMSE(p) = {}", r.rrmse_pos_pct);
    assert!(r.rrmse_att_pct < 5.0, "RRMSE(Φ) = {}", r.rrmse_att_pct);
    assert!(r.mae_z_m < 0.5, "MAE(z) = {}", r.mae_z_m);
    assert!(
        r.nmauee_inner_pct < 25.0,
        "NMAUEE(U) = {}",
        r.nmauee_inner_pct
    );
}

/// Largest mean |ΔF_T| between consecutive control periods over any 1 s window.
fn worst_thrust_chatter_n(ts: &Timeseries) -> f64 {
    let ft = ts.column("ft_cmd_n").unwrap();
    ft.windows(2)
        .map(|w| (w[1] - w[0]).abs())
        .collect::<Vec<_>>()
        .chunks(100)
        .map(|c| c.iter().sum::<f64>() / c.len() as f64)
        .fold(0.0, f64::max)
}

#[test]
fn the_network_fed_its_own_v_limit_cycles_and_the_default_inputs_do_not() {
    // S1 has no noise: any period-to-period alternation of F_T is the loop's own.
    // Eq. 27's raw v closes v → Ŵᵀμ(ξ(v)) → v through one period; at 40–50 s
    // F_T alternates between ≈ 700 N and ≈ 3800 N (cancdo.rs, NetworkControlInput).
    let chatter = |input: NetworkControlInput| {
        let mut sc = scenario("s1.toml");
        sc.controller.inner.network_control_input = input;
        let mut ts = Timeseries::new(18);
        let r = FlightSetup::new(&sc).unwrap().fly(0, Some(&mut ts));
        assert_eq!(r.outcome, FlightOutcome::Completed, "{input:?}");
        worst_thrust_chatter_n(&ts)
    };
    let raw = chatter(NetworkControlInput::Raw);
    let lagged = chatter(NetworkControlInput::MotorLag);
    let none = chatter(NetworkControlInput::None);
    // Hover thrust is ≈ 3300 N: 1000 N per period is a limit cycle, 100 N is not.
    assert!(raw > 1000.0, "raw v: {raw} N");
    assert!(lagged < 100.0, "motor-lagged v: {lagged} N");
    assert!(none < 100.0, "no v: {none} N");
}

#[test]
fn s3_fdd_finds_every_fault_within_5_s_without_false_alarms() {
    let r = fly("s3.toml", 0);
    // Eq. 71 has seven onsets on nine rotors; each within 0.2 of its α in ≤ 5 s.
    assert_eq!(r.fdd_undetected, 0);
    let detect = r.fdd_detect_s.expect("S3 has faults");
    assert!(detect <= 5.0, "worst detection {detect} s");
    // No healthy rotor below 0.8 outside the 2 s after a fault.
    assert_eq!(r.fdd_false_alarm_s, 0.0);
    assert!(r.fdd_mae < 0.05, "{}", r.fdd_mae);
}

#[test]
fn eso_pd_beats_pd_on_horizontal_tracking_as_table3_reports() {
    let eso = fly("s3.toml", 0);
    let pd = fly("s3-pd.toml", 0);
    assert_eq!(pd.outcome, FlightOutcome::Completed);
    assert!(
        eso.mae_x_m < pd.mae_x_m,
        "x: ESO-PD {} vs PD {}",
        eso.mae_x_m,
        pd.mae_x_m
    );
    assert!(
        eso.mae_y_m < pd.mae_y_m,
        "y: ESO-PD {} vs PD {}",
        eso.mae_y_m,
        pd.mae_y_m
    );
}

#[test]
fn dca_beats_sca_on_attitude_and_effort_as_table4_reports() {
    // Static allocation ignores the faults, so the rotors' lost thrust is left
    // to the network and the DO; with the state-only network input (cancdo.rs,
    // NetworkControlInput) SCA loses the vehicle on some seeds (seed 0: tilt
    // past 90° at ≈ 130 s, docs/validation.md). DCA must complete on every
    // seed, beat SCA on RRMSE(Φ) and CE wherever SCA completes, and SCA must
    // complete on most seeds so the comparison is not vacuous.
    let mut sca_completed = 0;
    for seed in 0..4 {
        let dca = fly("s3.toml", seed);
        let sca = fly("s3-sca.toml", seed);
        assert_eq!(dca.outcome, FlightOutcome::Completed, "seed {seed}");
        if sca.outcome != FlightOutcome::Completed {
            continue;
        }
        sca_completed += 1;
        assert!(
            dca.rrmse_att_pct < sca.rrmse_att_pct,
            "seed {seed}: {} vs {}",
            dca.rrmse_att_pct,
            sca.rrmse_att_pct
        );
        assert!(
            dca.control_effort_n < sca.control_effort_n,
            "seed {seed}: {} vs {}",
            dca.control_effort_n,
            sca.control_effort_n
        );
    }
    assert!(
        sca_completed >= 3,
        "SCA completed {sca_completed} of 4 seeds"
    );
}

#[test]
fn halving_the_plant_step_moves_the_s3_metrics_by_under_1_percent() {
    // docs/design-choices.md §8: the step is a choice justified by metrics
    // moving < 1 % when it halves. The default is one RK4 step per 10 ms
    // control period; the turbulence is held for 10 ms either way, so both fly
    // the same gust field.
    let mut coarse = scenario("s3.toml");
    assert_eq!(coarse.plant.dt_s, 0.01);
    let mut fine = coarse.clone();
    fine.plant.dt_s = coarse.plant.dt_s / 2.0;
    coarse.name = "coarse".into();
    let a = FlightSetup::new(&coarse).unwrap().fly(0, None);
    let b = FlightSetup::new(&fine).unwrap().fly(0, None);
    assert_eq!(a.outcome, FlightOutcome::Completed);
    assert_eq!(b.outcome, FlightOutcome::Completed);
    for (name, x, y) in [
        ("mae_x_m", a.mae_x_m, b.mae_x_m),
        ("mae_y_m", a.mae_y_m, b.mae_y_m),
        ("mae_z_m", a.mae_z_m, b.mae_z_m),
        ("rrmse_att_pct", a.rrmse_att_pct, b.rrmse_att_pct),
        ("rrmse_pos_pct", a.rrmse_pos_pct, b.rrmse_pos_pct),
        ("nmauee_inner_pct", a.nmauee_inner_pct, b.nmauee_inner_pct),
        ("control_effort_n", a.control_effort_n, b.control_effort_n),
        (
            "max_cross_track_m",
            a.max_cross_track_m,
            b.max_cross_track_m,
        ),
    ] {
        assert!(
            (x / y - 1.0).abs() < 0.01,
            "{name}: {x} at 10 ms vs {y} at 5 ms"
        );
    }
}

#[test]
fn same_scenario_and_seed_give_bit_identical_reports() {
    let setup = FlightSetup::new(&scenario("s3.toml")).unwrap();
    let a = serde_json::to_string(&setup.fly(7, None)).unwrap();
    let b = serde_json::to_string(&setup.fly(7, None)).unwrap();
    let c = serde_json::to_string(&setup.fly(8, None)).unwrap();
    assert_eq!(a, b);
    assert_ne!(
        a, c,
        "the seed drives the network's centres, turbulence and noise"
    );
}

#[test]
fn timeseries_follows_the_flight() {
    let setup = FlightSetup::new(&scenario("s3.toml")).unwrap();
    let mut ts = Timeseries::new(18);
    let r = setup.fly(0, Some(&mut ts));
    // 100 Hz over 220 s, and recording does not change the flight.
    assert_eq!(ts.len(), 22_000);
    assert_eq!(
        serde_json::to_string(&r).unwrap(),
        serde_json::to_string(&setup.fly(0, None)).unwrap()
    );
    // α of rotor 1 drops to 0 at 40 s (eq. 71), and the estimate follows within 5 s.
    let t = ts.column("t_s").unwrap();
    let alpha = ts.column("alpha_01").unwrap();
    let alpha_hat = ts.column("alpha_hat_01").unwrap();
    let k = t.iter().position(|&x| x >= 45.0).unwrap();
    assert_eq!(alpha[k], 0.0);
    assert!(alpha_hat[k] < 0.2, "{}", alpha_hat[k]);
    // Position error from the columns matches the report's MAE(x).
    let (x, x_ref) = (ts.column("x_m").unwrap(), ts.column("x_ref_m").unwrap());
    let mae_x = x.iter().zip(x_ref).map(|(a, b)| (a - b).abs()).sum::<f64>() / x.len() as f64;
    assert!((mae_x - r.mae_x_m).abs() < 1e-9 * r.mae_x_m.max(1.0));
}

#[test]
fn timeseries_rotor_columns_carry_the_trimmed_weight() {
    // S1 starts in trimmed hover in calm air on a vehicle of 0.9 × 450 kg: the
    // rotors' true thrust carries its weight, 0.9 · 450 · 9.80665 = 3971.7 N,
    // plus the rods' download under the slipstream, ≈ 2.2 % of the hover
    // thrust (docs/design-choices.md §2: ≈ 5.3 N per rotor of 245 N).
    let mut ts = Timeseries::new(18);
    FlightSetup::new(&scenario("s1.toml"))
        .unwrap()
        .fly(0, Some(&mut ts));
    let first = |name: &str| ts.column(name).unwrap()[0];
    let thrust: f64 = (1..=18).map(|j| first(&format!("thrust_n_{j:02}"))).sum();
    let weight = 0.9 * 450.0 * 9.80665;
    assert!(
        (thrust / weight - 1.022).abs() < 0.005,
        "Σ thrust {thrust} N for a weight of {weight} N"
    );
    // Symmetric layout, no CoG offset: equal trimmed speeds.
    let omega = first("rotor_speed_rad_s_01");
    for j in 2..=18 {
        assert!((first(&format!("rotor_speed_rad_s_{j:02}")) - omega).abs() < 1e-9 * omega);
    }
    // Calm air throughout; currents within the motor's [0, I_max] = [0, 150] A.
    for axis in ["wind_n_m_s", "wind_e_m_s", "wind_d_m_s"] {
        assert!(ts.column(axis).unwrap().iter().all(|&w| w == 0.0), "{axis}");
    }
    for j in 1..=18 {
        let current = ts.column(&format!("current_a_{j:02}")).unwrap();
        assert!(
            current.iter().all(|&i| (0.0..=150.0).contains(&i)),
            "rotor {j}"
        );
    }
}

/// Barrier tolerance of the safety acceptance: h ≥ −0.05 (m², m or m/s).
const BARRIER_TOLERANCE: f64 = 0.05;

#[test]
fn safety_experiment_filter_holds_the_descent_limit_the_nominal_controller_breaks() {
    let on = fly("safety.toml", 0);
    let off = fly("safety-no-filter.toml", 0);
    assert_eq!(
        on.outcome,
        FlightOutcome::Completed,
        "{}",
        on.outcome_detail
    );
    assert_eq!(
        off.outcome,
        FlightOutcome::Completed,
        "{}",
        off.outcome_detail
    );
    // Without the filter the 2.5 m/s final descent breaks the 2.2 m/s limit.
    assert!(
        off.h4_min < -0.2 && off.h4_violation_s > 1.0,
        "h4 {} for {} s",
        off.h4_min,
        off.h4_violation_s
    );
    // With it, every barrier holds within the tolerance, and the QP did work.
    assert_barriers_held(&on, "with the filter");
    assert!(on.qp_solves > 100, "{}", on.qp_solves);
}

/// Every barrier's minimum within [`BARRIER_TOLERANCE`] of 0.
fn assert_barriers_held(report: &FlightReport, flight: &str) {
    for (barrier, h) in [
        ("h1", report.h1_min),
        ("h2", report.h2_min),
        ("h3", report.h3_min),
        ("h4", report.h4_min),
    ] {
        assert!(h >= -BARRIER_TOLERANCE, "{flight}: {barrier}_min = {h}");
    }
}

/// §4.5 on seed 3 (docs/validation.md, "Rates first, and a governor" and
/// "What the allocation gives up"): the 9 m/s updraft lifts the vehicle
/// above the ceiling. With the redistributing allocator of before
/// 2026-12-18 the outer filter alone loses the vehicle: the allocation
/// answers the attitude torque with its opposite. The least-squares
/// allocation (the default) brings it home with every barrier held, and so
/// does the altitude-rate governor, which has the loop ask for no more than
/// 90 % of the limit.
#[test]
fn section_4_5_seed_3_comes_home_with_the_governor_or_the_least_squares_allocation() {
    for name in ["safety-governed.toml", "safety-outer.toml"] {
        let flown = if name == "safety-outer.toml" {
            let mut outer = scenario("safety-governed.toml");
            outer.safety.altitude_rate_governor = None;
            FlightSetup::new(&outer).unwrap().fly(3, None)
        } else {
            fly(name, 3)
        };
        assert_eq!(
            flown.outcome,
            FlightOutcome::Completed,
            "{name}: {}",
            flown.outcome_detail
        );
        assert_barriers_held(&flown, name);
    }
    let mut redistributing = scenario("safety-governed.toml");
    redistributing.safety.altitude_rate_governor = None;
    redistributing.controller.allocation_saturation = Saturation::Redistribute;
    let lost = FlightSetup::new(&redistributing).unwrap().fly(3, None);
    assert_ne!(lost.outcome, FlightOutcome::Completed);
}

/// §4.5 with the outer filter (docs/validation.md, "Rates first, and a
/// governor"): the altitude-rate governor at 0.9 has eq. 36 ask for at
/// most 0.9 × 2.2 = 1.98 m/s of descent, so the final descent settles at
/// h4 = 2.2 − 1.98 = 0.22 m/s less the tracking's overshoot, where the
/// filter alone holds the 2.5 m/s the reference asks for at its own
/// margin (εz/k4 = 0.35/3 ≈ 0.12 m/s). Seeds 0 and 2, which complete
/// either way (seeds 1 and 3 are the marginal ones, lost or not by
/// details such as `vertical_command`: validation.md).
#[test]
fn the_altitude_rate_governor_holds_the_descent_below_the_limit_by_its_fraction() {
    for seed in [0, 2] {
        let governed = fly("safety-governed.toml", seed);
        let mut outer = scenario("safety-governed.toml");
        outer.safety.altitude_rate_governor = None;
        let plain = FlightSetup::new(&outer).unwrap().fly(seed, None);
        for r in [&governed, &plain] {
            assert_eq!(r.outcome, FlightOutcome::Completed, "{}", r.outcome_detail);
        }
        assert!(
            governed.h4_min > 0.22 - 0.05 && governed.h4_min < 0.22 + 0.15,
            "seed {seed}: governed h4_min = {}",
            governed.h4_min
        );
        assert!(
            plain.h4_min < 0.22 - 0.02 && plain.h4_min > 0.35 / 3.0 - 0.05,
            "seed {seed}: outer h4_min = {}",
            plain.h4_min
        );
    }
}

/// A controller of the user's own, flown by the same loop as the paper's:
/// every motor off. The loop and the scorer treat it like any other: the
/// vehicle falls from its 30 m hover, no faster than free fall
/// (t ≥ √(2 h / g) for the ≥ 25 m from the CoG's 30 m to the skids' contact),
/// and what the scorer reads from this controller is its own: zero thrust
/// commands make zero control effort (eq. 75), and an α̂ of 1 on healthy
/// rotors a zero FDD error.
#[test]
fn a_user_controller_is_flown_and_scored_by_the_same_loop() {
    use gauntlet_engine::control::controller::{ControlOutput, Controller};
    use gauntlet_engine::control::trajectory::RefSample;
    use gauntlet_engine::sensors::Measurement;
    use nalgebra::{Vector3, Vector4};

    struct MotorsOff {
        zeros: Vec<f64>,
        ones: Vec<f64>,
    }
    impl Controller for MotorsOff {
        fn step(&mut self, _: &Measurement, _: &RefSample) -> ControlOutput<'_> {
            ControlOutput {
                throttle: &self.zeros,
                thrust_n: &self.zeros,
                attitude_reference_rad: Vector3::zeros(),
                virtual_command: Vector4::zeros(),
                virtual_applied: Vector4::zeros(),
                alpha_hat: &self.ones,
                estimates: None,
                safety_filter: None,
                outer_filter: None,
            }
        }
    }
    let s = Scenario::from_toml_str(
        "name = \"drop\"\nduration_s = 10.0\n\
         trajectory = { kind = \"hover\", north_m = 0.0, east_m = 0.0, altitude_m = 30.0, yaw_deg = 0.0 }\n",
    )
    .unwrap();
    let setup = FlightSetup::new(&s).unwrap();
    let n = setup.plant().vehicle.rotor_count();
    let mut off = MotorsOff {
        zeros: vec![0.0; n],
        ones: vec![1.0; n],
    };
    let r = setup.fly_with(&mut off, 1, None);
    assert_eq!(r.outcome, FlightOutcome::Crashed, "{}", r.outcome_detail);
    let free_fall = (2.0 * 25.0 / 9.80665_f64).sqrt();
    assert!(r.sim_time_s >= free_fall, "fell in {} s", r.sim_time_s);
    assert_eq!(r.control_effort_n, 0.0);
    assert_eq!(r.fdd_mae, 0.0);
    // The paper's controller on the same scenario holds the hover.
    assert_eq!(setup.fly(1, None).outcome, FlightOutcome::Completed);
}
