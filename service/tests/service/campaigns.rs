//! Listing and showing campaigns, and unknown campaign ids.

use axum::http::StatusCode;

use crate::support::{
    call, completed_campaign, get, post, spec, submit, wait_status, Api, Seen, TOKEN,
};

const T: Option<&str> = Some(TOKEN);

#[tokio::test]
async fn list_shows_every_campaign_oldest_first() {
    let api = Api::start("list", T, 1);
    let r = &api.router;
    let mut seen = Seen::new("list_shows_every_campaign_oldest_first");
    let mut ids = Vec::new();
    for runs in [6, 3, 1] {
        ids.push(submit(r, T, spec("hover", runs)).await);
    }
    let list = seen
        .check(
            r,
            ("GET", "/v1/campaigns"),
            get("/v1/campaigns", T),
            StatusCode::OK,
        )
        .await
        .json();
    assert_eq!(list["campaigns"].as_array().unwrap().len(), 3);
    assert_eq!(list["campaigns"][0]["id"], ids[0].as_str());
    let listed: Vec<&str> = list["campaigns"]
        .as_array()
        .unwrap()
        .iter()
        .map(|c| c["id"].as_str().unwrap())
        .collect();
    assert_eq!(listed, ids);
}

#[tokio::test]
async fn show_reports_progress_until_completed() {
    let api = Api::start("show", T, 1);
    let r = &api.router;
    let mut seen = Seen::new("show_reports_progress_until_completed");
    let id = submit(r, T, spec("hover", 6)).await;
    seen.check(
        r,
        ("GET", "/v1/campaigns/{id}"),
        get(&format!("/v1/campaigns/{id}"), T),
        StatusCode::OK,
    )
    .await;
    let done = wait_status(r, &id, T, "completed").await;
    assert_eq!(
        (done["done"].as_u64(), done["total"].as_u64()),
        (Some(6), Some(6))
    );
    assert!(done["finished_at"].as_f64().unwrap() >= done["started_at"].as_f64().unwrap());
}

#[tokio::test]
async fn unknown_campaign_is_404_on_every_campaign_route() {
    let api = Api::start("unknown", T, 1);
    let r = &api.router;
    // A campaign exists, so "unknown" is not "none at all".
    completed_campaign(r, T, 1).await;
    let mut seen = Seen::new("unknown_campaign_is_404_on_every_campaign_route");
    for (route, uri) in [
        ("/v1/campaigns/{id}", "/v1/campaigns/nope"),
        ("/v1/campaigns/{id}/stats", "/v1/campaigns/nope/stats"),
        ("/v1/campaigns/{id}/runs", "/v1/campaigns/nope/runs"),
        ("/v1/campaigns/{id}/runs/{k}", "/v1/campaigns/nope/runs/0"),
        (
            "/v1/campaigns/{id}/results.parquet",
            "/v1/campaigns/nope/results.parquet",
        ),
    ] {
        seen.check(r, ("GET", route), get(uri, T), StatusCode::NOT_FOUND)
            .await;
    }
    seen.check(
        r,
        ("POST", "/v1/campaigns/{id}/cancel"),
        post("/v1/campaigns/nope/cancel", T, None, ""),
        StatusCode::NOT_FOUND,
    )
    .await;
    // Not recorded: the timeseries' 404 is covered past the end of a real campaign.
    let ts = call(r, get("/v1/campaigns/nope/runs/0/timeseries", T)).await;
    assert_eq!(ts.status, StatusCode::NOT_FOUND);
    ts.error();
}
