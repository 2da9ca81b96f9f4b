//! `gauntlet serve` end to end: the real binary on a free loopback port, a
//! real HTTP client, the README's smoke campaign checked against an
//! independent recomputation from the downloaded Parquet, then kill -9 in
//! the middle of a campaign and a restart that completes it exactly.

use std::collections::BTreeSet;
use std::time::Duration;

use crate::support::server::Server;
use crate::support::textbook::{close, type7, wilson};
use crate::support::{batches, f64s, repo, temp_dir, trues, u64s, wait_for};

#[test]
fn smoke_campaign_stats_match_the_parquet_and_a_kill_9_restart_completes_exactly() {
    // Outlives both servers (the second resumes from what the first left).
    let data = temp_dir("serve-e2e");
    let server = Server::start(data.path());

    // The README's smoke campaign, as `curl --data-binary @campaigns/smoke.toml` sends it.
    let smoke = std::fs::read_to_string(repo().join("campaigns/smoke.toml")).unwrap();
    let id = server.submit(&smoke);
    let done = server.wait(&id, "completed", Duration::from_secs(600));
    assert_eq!(
        (done["done"].as_u64(), done["total"].as_u64()),
        (Some(24), Some(24))
    );
    let stats = server.json(&format!(
        "/v1/campaigns/{id}/stats?metrics=mae_z_m,rrmse_pos_pct,wall_time_ms"
    ));
    let (status, pq) = server.get(&format!("/v1/campaigns/{id}/results.parquet"));
    assert_eq!(status, 200);
    let b = batches(pq);
    let n: usize = b.iter().map(|b| b.num_rows()).sum();
    assert_eq!(n, 24);
    assert_eq!(stats["runs"].as_u64(), Some(24));
    let success = trues(&b, "success");
    let s = &stats["all"]["success"];
    assert_eq!(s["count"].as_u64(), Some(success as u64));
    let [lo, hi] = wilson(success, n);
    assert!(
        close(s["wilson_95"][0].as_f64().unwrap(), lo),
        "{s} vs {lo}"
    );
    assert!(
        close(s["wilson_95"][1].as_f64().unwrap(), hi),
        "{s} vs {hi}"
    );
    for h in ["h1", "h2", "h3", "h4"] {
        let k = f64s(&b, &format!("{h}_violation_s"))
            .into_iter()
            .filter(|v| v.is_some_and(|v| v > 0.0))
            .count();
        let got = &stats["all"]["barrier_violation"][h];
        assert_eq!(got["count"].as_u64(), Some(k as u64), "{h}");
        let [lo, hi] = wilson(k, n);
        assert!(
            close(got["wilson_95"][0].as_f64().unwrap(), lo),
            "{h}: {got}"
        );
        assert!(
            close(got["wilson_95"][1].as_f64().unwrap(), hi),
            "{h}: {got}"
        );
    }
    for m in ["mae_z_m", "rrmse_pos_pct", "wall_time_ms"] {
        let mut v: Vec<f64> = f64s(&b, m)
            .into_iter()
            .flatten()
            .filter(|x| !x.is_nan())
            .collect();
        v.sort_by(f64::total_cmp);
        let got = &stats["all"]["metrics"][m];
        assert_eq!(got["count"].as_u64(), Some(v.len() as u64), "{m}");
        for (k, q) in [("p50", 0.5), ("p90", 0.9), ("p99", 0.99)] {
            assert!(
                close(got[k].as_f64().unwrap(), type7(&v, q)),
                "{m} {k}: {got}"
            );
        }
        assert_eq!(got["max"].as_f64(), v.last().copied(), "{m}");
        assert_eq!(got["min"].as_f64(), v.first().copied(), "{m}");
    }

    // A longer campaign, killed with SIGKILL once some runs are in parts.
    let long = r#"name = "long"
seed = 11
runs = 600
sampling = "sobol"

[scenario]
name = "hover"
duration_s = 12.0
trajectory = { kind = "hover", north_m = 0.0, east_m = 0.0, altitude_m = 30.0, yaw_deg = 0.0 }
[scenario.environment.wind.turbulence]
w20_m_s = 6.0
from_deg = 10.0

[dispersions]
mass_scale = { dist = "uniform", low = 0.8, high = 1.2 }
wind_speed_m_s = { dist = "uniform", low = 0.0, high = 6.0 }
"#;
    let long_id = server.submit(long);
    wait_for(
        Duration::from_secs(300),
        &format!("runs of {long_id} in its parts"),
        || {
            let s = server.json(&format!("/v1/campaigns/{long_id}/stats"));
            assert!(s["runs"].as_u64() <= s["done"].as_u64(), "{s}");
            if s["runs"].as_u64() > Some(0) {
                assert_eq!(
                    s["status"], "running",
                    "killed too late to test a resume: {s}"
                );
                Ok(())
            } else {
                Err(s)
            }
        },
    );
    server.kill9();

    let server = Server::start(data.path());
    let list = server.json("/v1/campaigns");
    let ids: Vec<&str> = list["campaigns"]
        .as_array()
        .unwrap()
        .iter()
        .map(|c| c["id"].as_str().unwrap())
        .collect();
    assert_eq!(ids, [id.as_str(), long_id.as_str()]);
    server.wait(&long_id, "completed", Duration::from_secs(600));
    let (_, pq) = server.get(&format!("/v1/campaigns/{long_id}/results.parquet"));
    let idx = u64s(&batches(pq), "run_index");
    assert_eq!(idx.len(), 600, "no run duplicated");
    assert_eq!(
        idx.iter().copied().collect::<BTreeSet<_>>(),
        (0..600).collect(),
        "no run lost"
    );
    // The smoke campaign's results are unchanged by the restart.
    let again = server.json(&format!(
        "/v1/campaigns/{id}/stats?metrics=mae_z_m,rrmse_pos_pct,wall_time_ms"
    ));
    assert_eq!(again["all"], stats["all"]);
}
