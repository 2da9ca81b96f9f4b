//! `/metrics`: campaigns by status, run durations, runs completed.

use axum::http::StatusCode;

use crate::support::{
    call, completed_campaign, get, post, running_campaign_with_parts, spec, submit, wait_status,
    Api, Seen, TOKEN,
};

const T: Option<&str> = Some(TOKEN);

#[tokio::test]
async fn metrics_count_campaigns_by_status_and_completed_runs() {
    let api = Api::start("metrics", T, 1);
    let r = &api.router;
    // One completed, one cancelled while queued, one cancelled while running.
    completed_campaign(r, T, 6).await;
    let slow = running_campaign_with_parts(r, T, 400).await;
    let queued = submit(r, T, spec("hover", 5)).await;
    for id in [&queued, &slow] {
        let c = call(r, post(&format!("/v1/campaigns/{id}/cancel"), T, None, "")).await;
        assert!(
            c.status.is_success(),
            "{}",
            String::from_utf8_lossy(&c.body)
        );
    }
    let kept = wait_status(r, &slow, T, "cancelled").await["done"]
        .as_u64()
        .unwrap();
    let mut seen = Seen::new("metrics_count_campaigns_by_status_and_completed_runs");
    let m = seen
        .check(r, ("GET", "/metrics"), get("/metrics", T), StatusCode::OK)
        .await;
    let text = String::from_utf8(m.body).unwrap();
    assert!(
        text.contains("gauntlet_campaigns{status=\"cancelled\"} 2"),
        "{text}"
    );
    assert!(
        text.contains("gauntlet_run_duration_seconds_bucket"),
        "{text}"
    );
    let completed: u64 = text
        .lines()
        .find_map(|l| l.strip_prefix("gauntlet_runs_completed_total "))
        .unwrap()
        .parse()
        .unwrap();
    assert!(completed >= 6 + kept, "{completed}");
}
