//! `gauntlet bench ...`: the output's shape and that every figure is a
//! positive, finite number. Never timings against thresholds.

use std::collections::BTreeSet;

use serde_json::Value;

use crate::support::{gauntlet_ok, stdout_json};

fn expected_kernels() -> &'static str {
    if gauntlet_engine::isa::wide_vectors() {
        "avx2"
    } else {
        "portable"
    }
}

/// `v[path...]` is a positive, finite number.
fn positive(v: &Value, path: &[&str]) -> f64 {
    let x = path
        .iter()
        .fold(v, |v, k| &v[*k])
        .as_f64()
        .unwrap_or_else(|| panic!("{path:?} is not a number in {v}"));
    assert!(x.is_finite() && x > 0.0, "{path:?} = {x}");
    x
}

/// `gauntlet bench <what> --json --repeat 1`: its JSON, with the keys every
/// bench has.
fn bench_json(what: &str) -> Value {
    let v = stdout_json(&gauntlet_ok(&["bench", what, "--json", "--repeat", "1"]));
    assert_eq!(v["benchmark"], what, "{v}");
    assert_eq!(v["repeat"], 1, "{v}");
    assert_eq!(v["threads"], 1, "{v}");
    assert_eq!(v["kernels"], expected_kernels(), "{v}");
    v
}

#[test]
fn bench_plant_reports_a_real_time_factor() {
    let out = gauntlet_ok(&[
        "bench",
        "plant",
        "--seconds",
        "2",
        "--repeat",
        "1",
        "--json",
    ]);
    let v = stdout_json(&out);
    assert_eq!(v["rotors"], 18);
    assert!(v["real_time_factor_per_core"].as_f64().unwrap() > 0.0);
    assert_eq!(v["kernels"], expected_kernels());
}

#[test]
fn bench_fdd_reports_microseconds_per_update_with_and_without_attitude_rows() {
    let v = bench_json("fdd");
    assert_eq!(v["rotors"], 18);
    assert_eq!(v["updates"], 20_000);
    for case in ["without_attitude_rows", "with_attitude_rows"] {
        positive(&v, &["us_per_update", case]);
    }
}

#[test]
fn bench_safety_reports_solves_checks_and_construction() {
    let v = bench_json("safety");
    assert_eq!(v["rotors"], 18);
    assert_eq!(v["active"]["solves"], 20_000);
    positive(&v, &["active", "us_per_solve"]);
    // An interior-point solve takes at least one iteration.
    assert!(positive(&v, &["active", "mean_iterations"]) >= 1.0, "{v}");
    assert_eq!(v["inactive"]["checks"], 200_000);
    positive(&v, &["inactive", "us_per_check"]);
    assert_eq!(v["construction"]["constructions"], 200);
    positive(&v, &["construction", "us_per_construction"]);
}

#[test]
fn bench_sampling_reports_nanoseconds_per_point_of_each_method_and_per_run_seed() {
    let v = bench_json("sampling");
    assert_eq!(v["dims"], gauntlet_engine::bench_cases::SAMPLING_DIMS);
    assert_eq!(v["runs"], gauntlet_engine::bench_cases::SAMPLING_RUNS);
    assert_eq!(v["passes"], 4);
    let methods: BTreeSet<&str> = v["ns_per_point"]
        .as_object()
        .unwrap()
        .keys()
        .map(String::as_str)
        .collect();
    assert_eq!(
        methods,
        BTreeSet::from(["latin_hypercube", "monte_carlo", "sobol"]),
        "{v}"
    );
    for m in ["monte_carlo", "latin_hypercube", "sobol"] {
        positive(&v, &["ns_per_point", m]);
    }
    assert_eq!(v["run_seed"]["calls"], 1_000_000);
    positive(&v, &["run_seed", "ns_per_call"]);
}
