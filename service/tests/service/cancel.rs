//! Cancelling: a queued campaign (200), a running one (202), a finished one
//! (409). The unknown one (404) is in `campaigns`.

use axum::http::StatusCode;

use crate::support::{
    call, completed_campaign, get, post, running_campaign_with_parts, spec, submit, wait_status,
    Api, Seen, TOKEN,
};

const T: Option<&str> = Some(TOKEN);
const CN: (&str, &str) = ("POST", "/v1/campaigns/{id}/cancel");

#[tokio::test]
async fn cancel_of_a_queued_campaign_is_200_leaving_empty_stats_and_results() {
    let api = Api::start("cancel-queued", T, 1);
    let r = &api.router;
    // One campaign at a time: the second waits behind the slow first.
    let slow = submit(r, T, spec("slow", 400)).await;
    let queued = submit(r, T, spec("hover", 5)).await;
    wait_status(r, &slow, T, "running").await;
    assert_eq!(
        call(r, get(&format!("/v1/campaigns/{queued}"), T))
            .await
            .json()["status"],
        "queued"
    );
    let mut seen = Seen::new("cancel_of_a_queued_campaign_is_200_leaving_empty_stats_and_results");
    let q = seen
        .check(
            r,
            CN,
            post(&format!("/v1/campaigns/{queued}/cancel"), T, None, ""),
            StatusCode::OK,
        )
        .await
        .json();
    assert_eq!(q["status"], "cancelled");
    // A campaign with no runs recorded: statistics of nothing, an empty file.
    let none = call(
        r,
        get(&format!("/v1/campaigns/{queued}/stats?by=fault_count"), T),
    )
    .await
    .json();
    assert_eq!(
        (none["runs"].as_u64(), none["done"].as_u64()),
        (Some(0), Some(0)),
        "{none}"
    );
    assert!(none["all"]["success"]["rate"].is_null(), "{none}");
    let empty = call(
        r,
        get(&format!("/v1/campaigns/{queued}/results.parquet"), T),
    )
    .await;
    assert_eq!(empty.status, StatusCode::OK);
    assert_eq!(empty.parquet().1, 0);
}

#[tokio::test]
async fn cancel_of_a_running_campaign_is_202_and_keeps_its_finished_runs() {
    let api = Api::start("cancel-running", T, 1);
    let r = &api.router;
    // Live statistics while it runs: over the parts so far, never more than
    // done (checked on every poll).
    let slow = running_campaign_with_parts(r, T, 400).await;
    let mut seen = Seen::new("cancel_of_a_running_campaign_is_202_and_keeps_its_finished_runs");
    let sl = seen
        .check(
            r,
            CN,
            post(&format!("/v1/campaigns/{slow}/cancel"), T, None, ""),
            StatusCode::ACCEPTED,
        )
        .await
        .json();
    assert_eq!(sl["cancel_requested"], true);
    let v = wait_status(r, &slow, T, "cancelled").await;
    let kept = v["done"].as_u64().unwrap();
    assert!(kept > 0 && kept < 400, "{v}");
    let rows = call(r, get(&format!("/v1/campaigns/{slow}/runs?limit=1000"), T))
        .await
        .json();
    assert_eq!(
        rows["matching"].as_u64(),
        Some(kept),
        "finished runs stay queryable"
    );
    let e = seen
        .check(
            r,
            CN,
            post(&format!("/v1/campaigns/{slow}/cancel"), T, None, ""),
            StatusCode::CONFLICT,
        )
        .await
        .error();
    assert!(e.1.contains("already cancelled"), "{}", e.1);
}

#[tokio::test]
async fn cancel_of_a_completed_campaign_is_409() {
    let api = Api::start("cancel-completed", T, 1);
    let r = &api.router;
    let id = completed_campaign(r, T, 6).await;
    let mut seen = Seen::new("cancel_of_a_completed_campaign_is_409");
    seen.check(
        r,
        CN,
        post(&format!("/v1/campaigns/{id}/cancel"), T, None, ""),
        StatusCode::CONFLICT,
    )
    .await;
}
