//! `campaign_stats` over small Parquet parts written here with polars, with
//! every expected number derived by hand (in the comments) or from a closed
//! form written out in the test.

use std::fs::File;
use std::path::{Path, PathBuf};

use gauntlet_reports::{
    campaign_stats, CampaignStats, CampaignStatsError, GroupStats, StatsQuery, DEFAULT_METRICS,
};
use polars::prelude::*;
use serde_json::{json, Value};

/// z = Φ⁻¹(0.975), to 16 digits.
const Z: f64 = 1.959_963_984_540_054;

/// One run, as far as these tests care. Every other column of a campaign
/// part is there too, with fixed values.
#[derive(Clone)]
struct Run {
    success: bool,
    outcome: &'static str,
    variant: &'static str,
    fault_count: u32,
    failed_rotors: Vec<u32>,
    mass_scale: f64,
    rrmse_pos_pct: Option<f64>,
    h_violation_s: [Option<f64>; 4],
    qp_solves: Option<u64>,
}

impl Default for Run {
    fn default() -> Self {
        Self {
            success: true,
            outcome: "completed",
            variant: "cancdo",
            fault_count: 0,
            failed_rotors: vec![],
            mass_scale: 1.0,
            rrmse_pos_pct: Some(1.0),
            h_violation_s: [Some(0.0); 4],
            qp_solves: Some(0),
        }
    }
}

/// A fresh directory under the system temp dir.
fn tmp(name: &str) -> PathBuf {
    let p = std::env::temp_dir().join(format!("gauntlet-stats-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&p);
    std::fs::create_dir_all(&p).unwrap();
    p
}

/// Writes `runs` as one part with the campaign schema's column types
/// (UInt64, UInt32, Float64, Boolean, Utf8, List<UInt32>, nullable Float64).
fn write_part(path: &Path, runs: &[Run], first_index: u64) {
    let n = runs.len();
    let f = |name: &str, v: Vec<Option<f64>>| Column::new(name.into(), v);
    let h = |i: usize| runs.iter().map(|r| r.h_violation_s[i]).collect::<Vec<_>>();
    let rotors: Vec<Series> = runs
        .iter()
        .map(|r| Series::new("".into(), r.failed_rotors.clone()))
        .collect();
    let mut rotors_col = Series::new("failed_rotors".into(), rotors);
    if n == 0 {
        rotors_col = Series::new_empty(
            "failed_rotors".into(),
            &DataType::List(Box::new(DataType::UInt32)),
        );
    }
    let columns = vec![
        Column::new("campaign_id".into(), vec!["test"; n]),
        Column::new(
            "run_index".into(),
            (first_index..first_index + n as u64).collect::<Vec<u64>>(),
        ),
        Column::new("seed".into(), vec![7u64; n]),
        Column::new(
            "mass_scale".into(),
            runs.iter().map(|r| r.mass_scale).collect::<Vec<f64>>(),
        ),
        Column::new(
            "fault_count".into(),
            runs.iter().map(|r| r.fault_count).collect::<Vec<u32>>(),
        ),
        rotors_col
            .cast(&DataType::List(Box::new(DataType::UInt32)))
            .unwrap()
            .into(),
        Column::new(
            "variant".into(),
            runs.iter().map(|r| r.variant).collect::<Vec<&str>>(),
        ),
        Column::new(
            "outcome".into(),
            runs.iter().map(|r| r.outcome).collect::<Vec<&str>>(),
        ),
        Column::new(
            "success".into(),
            runs.iter().map(|r| r.success).collect::<Vec<bool>>(),
        ),
        f(
            "rrmse_pos_pct",
            runs.iter().map(|r| r.rrmse_pos_pct).collect(),
        ),
        f("rrmse_att_pct", vec![Some(2.0); n]),
        f("mae_z_m", vec![Some(0.5); n]),
        f("max_cross_track_m", vec![Some(1.5); n]),
        f("control_effort_n", vec![Some(100.0); n]),
        f("nmauee_inner_pct", vec![Some(40.0); n]),
        // No faults detected anywhere: null in every row.
        f("fdd_detect_s", vec![None; n]),
        f("h1_violation_s", h(0)),
        f("h2_violation_s", h(1)),
        f("h3_violation_s", h(2)),
        f("h4_violation_s", h(3)),
        Column::new(
            "qp_solves".into(),
            runs.iter()
                .map(|r| r.qp_solves)
                .collect::<Vec<Option<u64>>>(),
        ),
        Column::new("wall_time_ms".into(), vec![12.5f64; n]),
    ];
    let mut df = DataFrame::new(n, columns).unwrap();
    ParquetWriter::new(File::create(path).unwrap())
        .finish(&mut df)
        .unwrap();
}

/// Writes each slice of `parts` as `part-0000k.parquet` and returns the paths.
fn write_parts(dir: &Path, parts: &[Vec<Run>]) -> Vec<PathBuf> {
    let mut first = 0;
    parts
        .iter()
        .enumerate()
        .map(|(k, runs)| {
            let p = dir.join(format!("part-{k:05}.parquet"));
            write_part(&p, runs, first);
            first += runs.len() as u64;
            p
        })
        .collect()
}

/// Seven runs in three parts, chosen so every statistic has a small hand
/// derivation. Row by row (part a: 0–2, b: 3–4, c: 5–6):
///
/// | row | success | outcome   | variant | failed_rotors | mass | rrmse_pos_pct | h1   | h2 | h3 | h4   | qp_solves |
/// |-----|---------|-----------|---------|---------------|------|---------------|------|----|----|------|-----------|
/// | a0  | true    | completed | cancdo  | []            | 0.9  | 1.0           | 0    | 0  | 1  | null | 3         |
/// | a1  | true    | completed | pd      | [3]           | 1.1  | NaN           | 0.5  | 0  | 1  | 0    | 1         |
/// | a2  | false   | crashed   | cancdo  | [3, 7]        | 0.9  | 3.0           | null | 0  | 1  | 0    | null      |
/// | b0  | true    | completed | sca     | []            | 1.0  | null          | 0    | 0  | 1  | 0    | 2         |
/// | b1  | false   | diverged  | pd      | [12]          | 1.1  | 7.0           | 0    | 0  | 1  | 0    | 4         |
/// | c0  | true    | completed | cancdo  | [3]           | 0.9  | 2.0           | NaN  | 0  | 1  | 0    | 0         |
/// | c1  | true    | completed | cancdo  | [2]           | 1.0  | 10.0          | 2.0  | 0  | 1  | 1e-9 | 5         |
fn seven_runs() -> Vec<Vec<Run>> {
    let r = |success, outcome, variant, rotors: &[u32], mass_scale, rrmse, h1, h4, qp| Run {
        success,
        outcome,
        variant,
        fault_count: rotors.len() as u32,
        failed_rotors: rotors.to_vec(),
        mass_scale,
        rrmse_pos_pct: rrmse,
        h_violation_s: [h1, Some(0.0), Some(1.0), h4],
        qp_solves: qp,
    };
    let nan = Some(f64::NAN);
    vec![
        vec![
            r(
                true,
                "completed",
                "cancdo",
                &[],
                0.9,
                Some(1.0),
                Some(0.0),
                None,
                Some(3),
            ),
            r(
                true,
                "completed",
                "pd",
                &[3],
                1.1,
                nan,
                Some(0.5),
                Some(0.0),
                Some(1),
            ),
            r(
                false,
                "crashed",
                "cancdo",
                &[3, 7],
                0.9,
                Some(3.0),
                None,
                Some(0.0),
                None,
            ),
        ],
        vec![
            r(
                true,
                "completed",
                "sca",
                &[],
                1.0,
                None,
                Some(0.0),
                Some(0.0),
                Some(2),
            ),
            r(
                false,
                "diverged",
                "pd",
                &[12],
                1.1,
                Some(7.0),
                Some(0.0),
                Some(0.0),
                Some(4),
            ),
        ],
        vec![
            r(
                true,
                "completed",
                "cancdo",
                &[3],
                0.9,
                Some(2.0),
                nan,
                Some(0.0),
                Some(0),
            ),
            r(
                true,
                "completed",
                "cancdo",
                &[2],
                1.0,
                Some(10.0),
                Some(2.0),
                Some(1e-9),
                Some(5),
            ),
        ],
    ]
}

/// Wilson's interval by its textbook closed form,
/// `(p̂ + z²/2n ± z √(p̂(1−p̂)/n + z²/4n²)) / (1 + z²/n)`.
fn wilson_closed_form(k: u64, n: u64) -> [f64; 2] {
    let (k, n) = (k as f64, n as f64);
    let p = k / n;
    let centre = p + Z * Z / (2.0 * n);
    let half = Z * (p * (1.0 - p) / n + Z * Z / (4.0 * n * n)).sqrt();
    let d = 1.0 + Z * Z / n;
    [(centre - half) / d, (centre + half) / d]
}

fn close(a: f64, b: f64, tol: f64) -> bool {
    (a - b).abs() <= tol * b.abs().max(1.0)
}

fn assert_interval(got: Option<[f64; 2]>, want: [f64; 2], tol: f64, what: &str) {
    let got = got.unwrap_or_else(|| panic!("{what}: no interval"));
    assert!(
        close(got[0], want[0], tol) && close(got[1], want[1], tol),
        "{what}: got {got:?}, want {want:?}"
    );
}

fn query(by: Option<&str>, metrics: Option<&[&str]>, cp: bool) -> StatsQuery {
    StatsQuery {
        by: by.map(str::to_string),
        metrics: metrics.map(|m| m.iter().map(|s| s.to_string()).collect()),
        clopper_pearson: cp,
    }
}

fn group<'a>(stats: &'a CampaignStats, key: Value) -> &'a GroupStats {
    stats
        .groups
        .iter()
        .find(|g| g.key == key)
        .unwrap_or_else(|| panic!("no group {key}"))
}

#[test]
fn all_rows_of_three_parts_match_the_hand_derivation() {
    let dir = tmp("seven");
    let parts = write_parts(&dir, &seven_runs());
    let s = campaign_stats(&parts, &query(None, None, true)).unwrap();
    assert_eq!(s.runs, 7);
    assert_eq!((s.all.runs, s.by.as_deref(), s.groups.len()), (7, None, 0));
    assert_eq!(s.all.key, Value::Null);

    // Success: rows a0, a1, b0, c0, c1 → 5 of 7.
    assert_eq!(s.all.success.count, 5);
    assert_eq!(s.all.success.rate, Some(5.0 / 7.0));
    assert_interval(
        s.all.success.wilson_95,
        wilson_closed_form(5, 7),
        1e-12,
        "success",
    );
    // Clopper–Pearson for 5/7: the beta quantiles B(0.025; 5, 3) and
    // B(0.975; 6, 2). B(x; 6, 2) has the closed-form CDF 7x⁶ − 6x⁷, and
    // B(x; 5, 3) the CDF 21x⁵ − 35x⁶ + 15x⁷; bisecting each on its target:
    let bisect = |cdf: &dyn Fn(f64) -> f64, target: f64| {
        let (mut lo, mut hi) = (0.0f64, 1.0f64);
        for _ in 0..200 {
            let mid = 0.5 * (lo + hi);
            if cdf(mid) < target {
                lo = mid
            } else {
                hi = mid
            }
        }
        0.5 * (lo + hi)
    };
    let cp_lo = bisect(
        &|x| 21.0 * x.powi(5) - 35.0 * x.powi(6) + 15.0 * x.powi(7),
        0.025,
    );
    let cp_hi = bisect(&|x| 7.0 * x.powi(6) - 6.0 * x.powi(7), 0.975);
    assert_interval(
        s.all.success.clopper_pearson_95,
        [cp_lo, cp_hi],
        1e-9,
        "success CP",
    );

    // Barriers. h1 > 0 in a1 (0.5) and c1 (2.0); a2's null and c0's NaN are
    // not violations → 2/7.
    let b = &s.all.barrier_violation;
    assert_eq!(b.keys().collect::<Vec<_>>(), ["h1", "h2", "h3", "h4"]);
    assert_eq!((b["h1"].count, b["h1"].rate), (2, Some(2.0 / 7.0)));
    assert_interval(b["h1"].wilson_95, wilson_closed_form(2, 7), 1e-12, "h1");
    // h2 is never violated: Wilson [0, z²/(n + z²)], CP [0, 1 − 0.025^(1/7)].
    assert_eq!(b["h2"].count, 0);
    assert_eq!(b["h2"].wilson_95.unwrap()[0], 0.0);
    assert!(close(
        b["h2"].wilson_95.unwrap()[1],
        Z * Z / (7.0 + Z * Z),
        1e-12
    ));
    let h2_cp = b["h2"].clopper_pearson_95.unwrap();
    assert_eq!(h2_cp[0], 0.0);
    assert!(close(h2_cp[1], 1.0 - 0.025f64.powf(1.0 / 7.0), 1e-9));
    // h3 is violated by every run: Wilson [n/(n + z²), 1], CP [0.025^(1/7), 1].
    assert_eq!((b["h3"].count, b["h3"].rate), (7, Some(1.0)));
    assert!(close(
        b["h3"].wilson_95.unwrap()[0],
        7.0 / (7.0 + Z * Z),
        1e-12
    ));
    assert_eq!(b["h3"].wilson_95.unwrap()[1], 1.0);
    let h3_cp = b["h3"].clopper_pearson_95.unwrap();
    assert!(close(h3_cp[0], 0.025f64.powf(1.0 / 7.0), 1e-9));
    assert_eq!(h3_cp[1], 1.0);
    // h4: only c1's 1e-9 is > 0 (a0's null is not).
    assert_eq!(b["h4"].count, 1);

    // Outcomes: completed a0 a1 b0 c0 c1, crashed a2, diverged b1.
    assert_eq!(
        serde_json::to_value(&s.all.outcomes).unwrap(),
        json!({"completed": 5, "crashed": 1, "diverged": 1})
    );

    // rrmse_pos_pct: a1 is NaN and b0 null, leaving 1, 3, 7, 2, 10 →
    // sorted x = [1, 2, 3, 7, 10], m = 5, h = 4q:
    // p50: h = 2 → x₂ = 3; p90: h = 3.6 → 7 + 0.6·3 = 8.8;
    // p99: h = 3.96 → 7 + 0.96·3 = 9.88; mean 23/5 = 4.6.
    let m = &s.all.metrics["rrmse_pos_pct"];
    assert_eq!((m.count, m.nan_count), (5, 2));
    assert_eq!((m.min, m.max), (Some(1.0), Some(10.0)));
    assert_eq!(m.p50, Some(3.0));
    assert!(close(m.p90.unwrap(), 8.8, 1e-14), "{:?}", m.p90);
    assert!(close(m.p99.unwrap(), 9.88, 1e-14), "{:?}", m.p99);
    assert!(close(m.mean.unwrap(), 4.6, 1e-14), "{:?}", m.mean);
    // A column null in every row: nothing to summarise.
    let d = &s.all.metrics["fdd_detect_s"];
    assert_eq!((d.count, d.nan_count), (0, 7));
    assert_eq!(
        (d.min, d.p50, d.p99, d.max, d.mean),
        (None, None, None, None, None)
    );
    // The default set, and a constant column.
    assert_eq!(
        s.all
            .metrics
            .keys()
            .map(String::as_str)
            .collect::<std::collections::BTreeSet<_>>(),
        DEFAULT_METRICS.into_iter().collect()
    );
    let w = &s.all.metrics["wall_time_ms"];
    assert_eq!(
        (w.count, w.p50, w.p99, w.mean),
        (7, Some(12.5), Some(12.5), Some(12.5))
    );
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn an_integer_metric_is_summarised_as_float_with_nulls_left_out() {
    let dir = tmp("int-metric");
    let parts = write_parts(&dir, &seven_runs());
    let s = campaign_stats(&parts, &query(None, Some(&["qp_solves"]), false)).unwrap();
    // qp_solves (UInt64): 3, 1, null, 2, 4, 0, 5 → x = [0, 1, 2, 3, 4, 5],
    // h = 5q: p50 2.5, p90 4.5, p99 4.95; mean 15/6 = 2.5.
    let m = &s.all.metrics["qp_solves"];
    assert_eq!(s.all.metrics.len(), 1);
    assert_eq!(
        (m.count, m.nan_count, m.min, m.max),
        (6, 1, Some(0.0), Some(5.0))
    );
    assert_eq!((m.p50, m.p90, m.mean), (Some(2.5), Some(4.5), Some(2.5)));
    assert!(close(m.p99.unwrap(), 4.95, 1e-14));
    // Without --clopper-pearson the field is absent from the JSON.
    assert!(s.all.success.clopper_pearson_95.is_none());
    let v = serde_json::to_value(&s).unwrap();
    assert!(v["all"]["success"].get("clopper_pearson_95").is_none());
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn grouped_by_a_string_column_in_byte_order() {
    let dir = tmp("variant");
    let parts = write_parts(&dir, &seven_runs());
    let s = campaign_stats(&parts, &query(Some("variant"), None, false)).unwrap();
    assert_eq!(s.by.as_deref(), Some("variant"));
    let keys: Vec<&Value> = s.groups.iter().map(|g| &g.key).collect();
    assert_eq!(keys, [&json!("cancdo"), &json!("pd"), &json!("sca")]);
    // cancdo: a0, a2, c0, c1 → 3 of 4 succeed; rrmse [1, 2, 3, 10]:
    // h = 3q, p50 = 2 + 0.5·1 = 2.5, p90 (h = 2.7) = 3 + 0.7·7 = 7.9.
    let c = group(&s, json!("cancdo"));
    assert_eq!(
        (c.runs, c.success.count, c.success.rate),
        (4, 3, Some(0.75))
    );
    assert_interval(
        c.success.wilson_95,
        wilson_closed_form(3, 4),
        1e-12,
        "cancdo",
    );
    let m = &c.metrics["rrmse_pos_pct"];
    assert_eq!((m.count, m.nan_count, m.p50), (4, 0, Some(2.5)));
    assert!(close(m.p90.unwrap(), 7.9, 1e-14), "{:?}", m.p90);
    assert_eq!(
        serde_json::to_value(&c.outcomes).unwrap(),
        json!({"completed": 3, "crashed": 1})
    );
    // pd: a1 (NaN) and b1 (7): one value, every quantile 7.
    let p = &group(&s, json!("pd")).metrics["rrmse_pos_pct"];
    assert_eq!(
        (p.count, p.nan_count, p.min, p.p50, p.p99, p.max),
        (1, 1, Some(7.0), Some(7.0), Some(7.0), Some(7.0))
    );
    // sca: b0 alone, whose rrmse is null: no value at all.
    let sca = group(&s, json!("sca"));
    let q = &sca.metrics["rrmse_pos_pct"];
    assert_eq!(
        (sca.runs, q.count, q.nan_count, q.p50, q.mean),
        (1, 0, 1, None, None)
    );
    // The groups partition the runs.
    assert_eq!(s.groups.iter().map(|g| g.runs).sum::<u64>(), 7);
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn grouped_by_the_list_column_failed_rotors_in_element_order() {
    let dir = tmp("rotors");
    let parts = write_parts(&dir, &seven_runs());
    let s = campaign_stats(&parts, &query(Some("failed_rotors"), None, false)).unwrap();
    // [] (a0, b0), [2] (c1), [3] (a1, c0), [3, 7] (a2), [12] (b1): numbers
    // compare as numbers inside lists, so [12] is last.
    let keys: Vec<(Value, u64)> = s.groups.iter().map(|g| (g.key.clone(), g.runs)).collect();
    assert_eq!(
        keys,
        [
            (json!([]), 2),
            (json!([2]), 1),
            (json!([3]), 2),
            (json!([3, 7]), 1),
            (json!([12]), 1)
        ]
    );
    assert_eq!(group(&s, json!([3, 7])).success.count, 0);
    assert_eq!(group(&s, json!([3])).barrier_violation["h1"].count, 1);
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn grouped_by_bool_and_by_a_float_parameter() {
    let dir = tmp("bool-float");
    let parts = write_parts(&dir, &seven_runs());
    let s = campaign_stats(&parts, &query(Some("success"), None, false)).unwrap();
    let keys: Vec<(Value, u64)> = s.groups.iter().map(|g| (g.key.clone(), g.runs)).collect();
    assert_eq!(keys, [(json!(false), 2), (json!(true), 5)]);
    assert_eq!(group(&s, json!(false)).success.rate, Some(0.0));
    let s = campaign_stats(&parts, &query(Some("mass_scale"), None, false)).unwrap();
    let keys: Vec<(Value, u64)> = s.groups.iter().map(|g| (g.key.clone(), g.runs)).collect();
    assert_eq!(keys, [(json!(0.9), 3), (json!(1.0), 2), (json!(1.1), 2)]);
    std::fs::remove_dir_all(&dir).ok();
}

/// 1000 runs in 8 parts of 125; runs 5, 17 and 29 fail. `fault_count` is
/// `index % 12`, so there are 12 groups and 0…3 have 84 runs, 4…11 have 83
/// (1000 = 12·83 + 4); the three failures are all in group 5.
#[test]
fn three_failures_in_1000_runs_over_eight_parts_grouped_by_twelve_fault_counts() {
    let dir = tmp("thousand");
    let runs: Vec<Run> = (0..1000u32)
        .map(|i| Run {
            success: ![5, 17, 29].contains(&i),
            fault_count: i % 12,
            ..Run::default()
        })
        .collect();
    let parts = write_parts(
        &dir,
        &runs.chunks(125).map(<[Run]>::to_vec).collect::<Vec<_>>(),
    );
    assert_eq!(parts.len(), 8);
    let s = campaign_stats(&parts, &query(Some("fault_count"), None, true)).unwrap();
    assert_eq!(s.runs, 1000);
    // The figures for 3 failures in 1000: Wilson [1.0e-3, 8.8e-3],
    // Clopper–Pearson [6.2e-4, 8.7e-3] (failure rate = 1 − success rate).
    let fail = |i: [f64; 2]| [1.0 - i[1], 1.0 - i[0]];
    let w = fail(s.all.success.wilson_95.unwrap());
    let cp = fail(s.all.success.clopper_pearson_95.unwrap());
    assert!(
        (w[0] - 1.0e-3).abs() < 5e-5 && (w[1] - 8.8e-3).abs() < 5e-5,
        "{w:?}"
    );
    assert!(
        (cp[0] - 6.2e-4).abs() < 5e-6 && (cp[1] - 8.7e-3).abs() < 5e-5,
        "{cp:?}"
    );
    assert_interval(
        s.all.success.wilson_95,
        wilson_closed_form(997, 1000),
        1e-12,
        "997/1000",
    );

    let keys: Vec<Value> = s.groups.iter().map(|g| g.key.clone()).collect();
    assert_eq!(
        keys,
        (0..12).map(|k| json!(k)).collect::<Vec<_>>(),
        "numeric order: 10 after 9"
    );
    for g in &s.groups {
        let k = g.key.as_u64().unwrap();
        assert_eq!(g.runs, if k < 4 { 84 } else { 83 }, "group {k}");
        let failures = if k == 5 { 3 } else { 0 };
        assert_eq!(g.success.count, g.runs - failures, "group {k}");
        assert_interval(
            g.success.wilson_95,
            wilson_closed_form(g.runs - failures, g.runs),
            1e-12,
            "group",
        );
    }
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn no_parts_and_empty_parts_give_zero_runs_not_an_error() {
    for by in [None, Some("fault_count")] {
        let s = campaign_stats(&[], &query(by, None, true)).unwrap();
        assert_eq!((s.runs, s.all.runs, s.groups.len()), (0, 0, 0));
        assert_eq!(s.by.as_deref(), by);
        assert_eq!((s.all.success.rate, s.all.success.wilson_95), (None, None));
        assert_eq!(s.all.barrier_violation["h3"].rate, None);
        assert_eq!(s.all.metrics["rrmse_pos_pct"].p50, None);
        assert_eq!(s.all.metrics.len(), DEFAULT_METRICS.len());
        let v = serde_json::to_value(&s).unwrap();
        assert_eq!(
            v["all"]["success"],
            json!({"count": 0, "rate": null, "wilson_95": null})
        );
    }
    // Part files that hold no rows yet.
    let dir = tmp("empty");
    let parts = write_parts(&dir, &[vec![], vec![]]);
    let s = campaign_stats(&parts, &query(Some("variant"), None, false)).unwrap();
    assert_eq!((s.runs, s.groups.len()), (0, 0));
    // Names are still checked against the schema the files have.
    assert!(matches!(
        campaign_stats(&parts, &query(Some("colour"), None, false)),
        Err(CampaignStatsError::UnknownGroupColumn { .. })
    ));
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn unknown_and_unusable_columns_are_named_with_what_is_allowed() {
    let dir = tmp("errors");
    let parts = write_parts(&dir, &seven_runs());
    let err = campaign_stats(&parts, &query(Some("colour"), None, false)).unwrap_err();
    let msg = err.to_string();
    assert!(msg.contains("`colour`") && msg.contains("allowed"), "{msg}");
    for c in [
        "fault_count",
        "variant",
        "outcome",
        "success",
        "failed_rotors",
        "mass_scale",
    ] {
        assert!(msg.contains(c), "{c} missing from: {msg}");
    }
    let err = campaign_stats(
        &parts,
        &query(None, Some(&["rrmse_pos_pct", "colour"]), false),
    )
    .unwrap_err();
    let CampaignStatsError::UnknownMetric { metric, allowed } = &err else {
        panic!("{err}")
    };
    assert_eq!(metric, "colour");
    assert!(
        allowed.contains(&"qp_solves".to_string()) && !allowed.contains(&"variant".to_string())
    );
    let err = campaign_stats(&parts, &query(None, Some(&["variant"]), false)).unwrap_err();
    let msg = err.to_string();
    assert!(
        matches!(err, CampaignStatsError::NonNumericMetric { .. })
            && msg.contains("`variant`")
            && msg.contains("not a number"),
        "{msg}"
    );
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn a_corrupt_truncated_or_missing_part_is_named() {
    let dir = tmp("corrupt");
    let mut parts = write_parts(&dir, &seven_runs());
    let good = std::fs::read(&parts[0]).unwrap();
    // Garbage in the middle part.
    std::fs::write(&parts[1], b"this is not parquet").unwrap();
    let err = campaign_stats(&parts, &StatsQuery::default()).unwrap_err();
    match &err {
        CampaignStatsError::UnreadablePart { path, .. } => assert_eq!(path, &parts[1], "{err}"),
        other => panic!("{other}"),
    }
    assert!(err.to_string().contains("part-00001.parquet"), "{err}");
    // The first part cut in half (its footer gone): the schema cannot be read.
    std::fs::write(&parts[1], &good).unwrap();
    std::fs::write(&parts[0], &good[..good.len() / 2]).unwrap();
    let err = campaign_stats(&parts, &StatsQuery::default()).unwrap_err();
    assert!(
        matches!(&err, CampaignStatsError::UnreadablePart { path, .. } if path == &parts[0]),
        "{err}"
    );
    // A part that has gone.
    std::fs::write(&parts[0], &good).unwrap();
    parts.push(dir.join("part-00009.parquet"));
    let err = campaign_stats(&parts, &StatsQuery::default()).unwrap_err();
    assert!(
        matches!(&err, CampaignStatsError::UnreadablePart { path, .. } if path == &parts[3]),
        "{err}"
    );
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn a_parquet_file_that_is_not_a_campaign_part_says_which_column_is_missing() {
    let dir = tmp("foreign");
    let path = dir.join("other.parquet");
    let mut df = polars::df!("x" => [1.0f64, 2.0]).unwrap();
    ParquetWriter::new(File::create(&path).unwrap())
        .finish(&mut df)
        .unwrap();
    let err = campaign_stats(&[path], &StatsQuery::default()).unwrap_err();
    let msg = err.to_string();
    assert!(
        matches!(err, CampaignStatsError::BadRequiredColumn { .. }) && msg.contains("`success`"),
        "{msg}"
    );
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn the_json_shape_round_trips() {
    let dir = tmp("json");
    let parts = write_parts(&dir, &seven_runs());
    let s = campaign_stats(&parts, &query(Some("fault_count"), None, true)).unwrap();
    let v = serde_json::to_value(&s).unwrap();
    // Sorted, whatever order serde_json keeps.
    let keys = |v: &Value| {
        let mut k = v.as_object().unwrap().keys().cloned().collect::<Vec<_>>();
        k.sort();
        k
    };
    assert_eq!(keys(&v), ["all", "by", "groups", "runs"]);
    assert_eq!(
        keys(&v["all"]),
        [
            "barrier_violation",
            "key",
            "metrics",
            "outcomes",
            "runs",
            "success"
        ]
    );
    assert_eq!(
        keys(&v["all"]["success"]),
        ["clopper_pearson_95", "count", "rate", "wilson_95"]
    );
    assert_eq!(
        keys(&v["all"]["metrics"]["rrmse_pos_pct"]),
        [
            "count",
            "max",
            "mean",
            "min",
            "nan_count",
            "p50",
            "p90",
            "p99"
        ]
    );
    // fault_count 0 (a0, b0), 1 (a1, b1, c0, c1), 2 (a2).
    assert_eq!(
        v["groups"]
            .as_array()
            .unwrap()
            .iter()
            .map(|g| g["key"].clone())
            .collect::<Vec<_>>(),
        [json!(0), json!(1), json!(2)]
    );
    let back: CampaignStats = serde_json::from_value(v).unwrap();
    assert_eq!(back, s);
    std::fs::remove_dir_all(&dir).ok();
}
