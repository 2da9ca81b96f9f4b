//! A completed campaign's rows: `/runs` pages, one run, its re-flown time
//! series, and `results.parquet`.

use std::collections::BTreeSet;

use axum::http::{header, StatusCode};
use serde_json::Value;

use crate::support::{call, completed_campaign, get, Api, Seen, TOKEN};

const T: Option<&str> = Some(TOKEN);

/// The rows of a completed 6-run campaign, as `/runs` returns them.
async fn rows_of(api: &Api, id: &str) -> Vec<Value> {
    let rows = call(&api.router, get(&format!("/v1/campaigns/{id}/runs"), T))
        .await
        .json();
    rows["rows"].as_array().unwrap().clone()
}

#[tokio::test]
async fn runs_lists_rows_in_order_and_filters_and_pages() {
    let api = Api::start("runs", T, 1);
    let r = &api.router;
    let id = completed_campaign(r, T, 6).await;
    let base = format!("/v1/campaigns/{id}");
    let rs = ("GET", "/v1/campaigns/{id}/runs");
    let mut seen = Seen::new("runs_lists_rows_in_order_and_filters_and_pages");
    let rows = seen
        .check(r, rs, get(&format!("{base}/runs"), T), StatusCode::OK)
        .await
        .json();
    let rows = rows["rows"].as_array().unwrap().clone();
    assert_eq!(rows.len(), 6);
    let idx: Vec<u64> = rows
        .iter()
        .map(|r| r["run_index"].as_u64().unwrap())
        .collect();
    assert_eq!(idx, [0, 1, 2, 3, 4, 5]);
    let failures: Vec<&Value> = rows.iter().filter(|r| r["success"] == false).collect();
    let page = seen
        .check(
            r,
            rs,
            get(&format!("{base}/runs?success=false&offset=0&limit=1000"), T),
            StatusCode::OK,
        )
        .await
        .json();
    assert_eq!(page["matching"].as_u64().unwrap() as usize, failures.len());
    let page = seen
        .check(
            r,
            rs,
            get(&format!("{base}/runs?offset=2&limit=3"), T),
            StatusCode::OK,
        )
        .await
        .json();
    assert_eq!(page["rows"].as_array().unwrap(), &rows[2..5]);
}

#[tokio::test]
async fn a_bad_runs_query_is_400() {
    let api = Api::start("runs-bad", T, 1);
    let r = &api.router;
    let id = completed_campaign(r, T, 6).await;
    let base = format!("/v1/campaigns/{id}");
    let rs = ("GET", "/v1/campaigns/{id}/runs");
    let mut seen = Seen::new("a_bad_runs_query_is_400");
    for q in ["limit=0", "success=maybe"] {
        seen.check(
            r,
            rs,
            get(&format!("{base}/runs?{q}"), T),
            StatusCode::BAD_REQUEST,
        )
        .await;
    }
}

#[tokio::test]
async fn results_parquet_holds_the_rows_with_their_json_keys_as_columns() {
    let api = Api::start("results", T, 1);
    let r = &api.router;
    let id = completed_campaign(r, T, 6).await;
    let rows = rows_of(&api, &id).await;
    let mut seen = Seen::new("results_parquet_holds_the_rows_with_their_json_keys_as_columns");
    let pq = seen
        .check(
            r,
            ("GET", "/v1/campaigns/{id}/results.parquet"),
            get(&format!("/v1/campaigns/{id}/results.parquet"), T),
            StatusCode::OK,
        )
        .await;
    assert_eq!(
        pq.headers[header::CONTENT_TYPE],
        "application/vnd.apache.parquet"
    );
    let (columns, n) = pq.parquet();
    assert_eq!(n, 6);
    // JSON keys are the Parquet column names of results.parquet.
    let keys: Vec<String> = rows[0].as_object().unwrap().keys().cloned().collect();
    assert_eq!(
        keys.iter().collect::<BTreeSet<_>>(),
        columns.iter().collect::<BTreeSet<_>>()
    );
}

#[tokio::test]
async fn one_run_is_its_row_404_past_the_end_400_if_negative() {
    let api = Api::start("one-run", T, 1);
    let r = &api.router;
    let id = completed_campaign(r, T, 6).await;
    let rows = rows_of(&api, &id).await;
    let base = format!("/v1/campaigns/{id}");
    let one_run = ("GET", "/v1/campaigns/{id}/runs/{k}");
    let mut seen = Seen::new("one_run_is_its_row_404_past_the_end_400_if_negative");
    let row3 = seen
        .check(
            r,
            one_run,
            get(&format!("{base}/runs/3"), T),
            StatusCode::OK,
        )
        .await
        .json();
    assert_eq!(row3, rows[3]);
    seen.check(
        r,
        one_run,
        get(&format!("{base}/runs/6"), T),
        StatusCode::NOT_FOUND,
    )
    .await;
    seen.check(
        r,
        one_run,
        get(&format!("{base}/runs/-1"), T),
        StatusCode::BAD_REQUEST,
    )
    .await;
}

/// The time series of a re-flown run: 1 s at the 10 ms log interval or finer.
#[tokio::test]
async fn a_runs_timeseries_is_parquet_404_past_the_end_400_if_not_a_number() {
    let api = Api::start("timeseries", T, 1);
    let r = &api.router;
    let id = completed_campaign(r, T, 6).await;
    let base = format!("/v1/campaigns/{id}");
    let ts = ("GET", "/v1/campaigns/{id}/runs/{k}/timeseries");
    let mut seen = Seen::new("a_runs_timeseries_is_parquet_404_past_the_end_400_if_not_a_number");
    let tsr = seen
        .check(
            r,
            ts,
            get(&format!("{base}/runs/2/timeseries"), T),
            StatusCode::OK,
        )
        .await;
    assert_eq!(
        tsr.headers[header::CONTENT_TYPE],
        "application/vnd.apache.parquet"
    );
    let (columns, n) = tsr.parquet();
    let cols = columns.len();
    assert!(cols > 10 && n >= 50, "{cols} columns, {n} rows");
    seen.check(
        r,
        ts,
        get(&format!("{base}/runs/99/timeseries"), T),
        StatusCode::NOT_FOUND,
    )
    .await;
    seen.check(
        r,
        ts,
        get(&format!("{base}/runs/x/timeseries"), T),
        StatusCode::BAD_REQUEST,
    )
    .await;
}
