//! `/stats` of a completed campaign, against the rows it summarises.

use axum::http::StatusCode;
use serde_json::Value;

use crate::support::textbook::{close, type7, wilson};
use crate::support::{call, completed_campaign, get, Api, Seen, TOKEN};

const T: Option<&str> = Some(TOKEN);

#[tokio::test]
async fn stats_match_a_recomputation_from_the_rows() {
    let api = Api::start("stats", T, 1);
    let r = &api.router;
    let id = completed_campaign(r, T, 6).await;
    let base = format!("/v1/campaigns/{id}");
    let rows = call(r, get(&format!("{base}/runs"), T)).await.json();
    let rows: Vec<Value> = rows["rows"].as_array().unwrap().clone();
    let mut seen = Seen::new("stats_match_a_recomputation_from_the_rows");
    let query =
        format!("{base}/stats?by=fault_count&metrics=mae_z_m,wall_time_ms&clopper_pearson=true");
    let s = seen
        .check(
            r,
            ("GET", "/v1/campaigns/{id}/stats"),
            get(&query, T),
            StatusCode::OK,
        )
        .await
        .json();
    assert_eq!(
        (s["runs"].as_u64(), s["done"].as_u64(), s["total"].as_u64()),
        (Some(6), Some(6), Some(6))
    );
    let k = rows.iter().filter(|r| r["success"] == true).count();
    let [lo, hi] = wilson(k, 6);
    let w = &s["all"]["success"]["wilson_95"];
    assert!(close(w[0].as_f64().unwrap(), lo), "{w}");
    assert!(close(w[1].as_f64().unwrap(), hi), "{w}");
    assert!(s["all"]["success"]["clopper_pearson_95"].is_array());
    let mut maes: Vec<f64> = rows
        .iter()
        .map(|r| r["mae_z_m"].as_f64().unwrap())
        .collect();
    maes.sort_by(f64::total_cmp);
    assert_eq!(
        s["all"]["metrics"]["mae_z_m"]["max"].as_f64(),
        Some(maes[5])
    );
    assert_eq!(
        s["all"]["metrics"]["mae_z_m"]["p50"].as_f64(),
        Some((maes[2] + maes[3]) / 2.0)
    );
    assert!(close(
        s["all"]["metrics"]["mae_z_m"]["p90"].as_f64().unwrap(),
        type7(&maes, 0.9)
    ));
    let groups = s["groups"].as_array().unwrap();
    let keys: Vec<u64> = groups.iter().map(|g| g["key"].as_u64().unwrap()).collect();
    let mut want: Vec<u64> = rows
        .iter()
        .map(|r| r["fault_count"].as_u64().unwrap())
        .collect();
    want.sort();
    want.dedup();
    assert_eq!(keys, want);
    let in_groups: u64 = groups.iter().map(|g| g["runs"].as_u64().unwrap()).sum();
    assert_eq!(in_groups, 6);
    // The cached answer is the same answer.
    let again = call(r, get(&query, T)).await.json();
    assert_eq!(again, s);
}

#[tokio::test]
async fn a_bad_stats_query_is_400() {
    let api = Api::start("stats-bad", T, 1);
    let r = &api.router;
    let id = completed_campaign(r, T, 6).await;
    let base = format!("/v1/campaigns/{id}");
    let st = ("GET", "/v1/campaigns/{id}/stats");
    let mut seen = Seen::new("a_bad_stats_query_is_400");
    let e = seen
        .check(
            r,
            st,
            get(&format!("{base}/stats?by=nope"), T),
            StatusCode::BAD_REQUEST,
        )
        .await
        .error();
    assert_eq!(e.0, "unknown_column");
    assert!(
        e.1.contains("`nope`") && e.1.contains("fault_count") && e.1.contains("mass_scale"),
        "{}",
        e.1
    );
    let e = seen
        .check(
            r,
            st,
            get(&format!("{base}/stats?metrics=variant"), T),
            StatusCode::BAD_REQUEST,
        )
        .await
        .error();
    assert!(e.1.contains("not a number"), "{}", e.1);
    for q in ["clopper_pearson=perhaps", "bye=x"] {
        seen.check(
            r,
            st,
            get(&format!("{base}/stats?{q}"), T),
            StatusCode::BAD_REQUEST,
        )
        .await;
    }
}
