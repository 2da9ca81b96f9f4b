//! The queue: restart resumes, FIFO order, K campaigns at once.

use std::collections::BTreeSet;
use std::time::Duration;

use crate::support::{call, get, server, spec, submit, temp_data, wait_for, wait_status, Api};

#[tokio::test]
async fn a_restart_resumes_the_running_campaign_and_keeps_the_queue_in_order() {
    let data = temp_data("restart");
    let ids: Vec<String> = {
        let (app, router) = server(data.path(), None, 1);
        let mut ids = Vec::new();
        for (name, runs) in [("slow", 60), ("hover", 4), ("hover", 3)] {
            ids.push(submit(&router, None, spec(name, runs)).await);
        }
        // Stop once some of the first campaign's runs are in parts.
        let (router, first) = (&router, ids[0].as_str());
        wait_for(
            Duration::from_secs(30),
            "runs of the first campaign in its parts",
            || async move {
                let s = call(router, get(&format!("/v1/campaigns/{first}/stats"), None))
                    .await
                    .json();
                if s["runs"].as_u64().unwrap() > 0 {
                    Ok(())
                } else {
                    Err(s)
                }
            },
        )
        .await;
        tokio::task::spawn_blocking(move || app.scheduler.shutdown())
            .await
            .unwrap();
        ids
    };
    let (_app, router) = server(data.path(), None, 1);
    let list = call(&router, get("/v1/campaigns", None)).await.json();
    let listed: Vec<&str> = list["campaigns"]
        .as_array()
        .unwrap()
        .iter()
        .map(|c| c["id"].as_str().unwrap())
        .collect();
    assert_eq!(listed, ids.iter().map(String::as_str).collect::<Vec<_>>());
    let mut started = Vec::new();
    for (id, runs) in ids.iter().zip([60u64, 4, 3]) {
        let v = wait_status(&router, id, None, "completed").await;
        assert_eq!(v["done"].as_u64(), Some(runs));
        let rows = call(
            &router,
            get(&format!("/v1/campaigns/{id}/runs?limit=1000"), None),
        )
        .await
        .json();
        let idx: BTreeSet<u64> = rows["rows"]
            .as_array()
            .unwrap()
            .iter()
            .map(|r| r["run_index"].as_u64().unwrap())
            .collect();
        assert_eq!(rows["matching"].as_u64(), Some(runs), "no run duplicated");
        assert_eq!(idx, (0..runs).collect(), "no run lost");
        started.push(v["started_at"].as_f64().unwrap());
    }
    assert!(
        started.windows(2).all(|w| w[0] <= w[1]),
        "FIFO: {started:?}"
    );
}

#[tokio::test]
async fn k_campaigns_run_at_once() {
    let api = Api::start("k", None, 2);
    let router = &api.router;
    let mut ids = Vec::new();
    for _ in 0..3 {
        ids.push(submit(router, None, spec("slow", 40)).await);
    }
    wait_status(router, &ids[0], None, "running").await;
    wait_status(router, &ids[1], None, "running").await;
    let third = call(router, get(&format!("/v1/campaigns/{}", ids[2]), None))
        .await
        .json();
    assert_eq!(third["status"], "queued", "{third}");
    for id in &ids {
        wait_status(router, id, None, "completed").await;
    }
}
