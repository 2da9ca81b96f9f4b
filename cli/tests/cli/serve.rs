//! `gauntlet serve` end to end: the real binary on a free loopback port, a
//! real HTTP client, the README's smoke campaign checked against an
//! independent recomputation from the downloaded Parquet, then kill -9 in
//! the middle of a campaign and a restart that completes it exactly.

use std::collections::BTreeSet;
use std::path::Path;
use std::process::{Child, Command, Stdio};
use std::time::Duration;

use serde_json::Value;

use crate::support::textbook::{close, type7, wilson};
use crate::support::{batches, f64s, repo, temp_dir, trues, u64s, wait_for, wait_until};

struct Server {
    child: Child,
    base: String,
}

impl Server {
    /// Starts `gauntlet serve` on `data` and returns once `/healthz` answers 200.
    fn start(data: &Path) -> Self {
        let port = std::net::TcpListener::bind("127.0.0.1:0")
            .unwrap()
            .local_addr()
            .unwrap()
            .port();
        let child = Command::new(env!("CARGO_BIN_EXE_gauntlet"))
            .args([
                "serve",
                "--addr",
                &format!("127.0.0.1:{port}"),
                "--threads",
                "2",
            ])
            .arg("--data")
            .arg(data)
            .arg("--campaigns")
            .arg(repo().join("campaigns"))
            .stdout(Stdio::null())
            .stderr(Stdio::inherit())
            .spawn()
            .expect("gauntlet serve starts");
        let mut s = Self {
            child,
            base: format!("http://127.0.0.1:{port}"),
        };
        wait_until(Duration::from_secs(30), "the server's /healthz", || {
            if let Some(status) = s.child.try_wait().unwrap() {
                panic!("gauntlet serve exited ({status}) before answering /healthz");
            }
            s.get("/healthz").0 == 200
        });
        s
    }

    fn agent() -> ureq::Agent {
        ureq::Agent::config_builder()
            .http_status_as_error(false)
            .build()
            .into()
    }

    fn get(&self, path: &str) -> (u16, Vec<u8>) {
        match Self::agent().get(&format!("{}{path}", self.base)).call() {
            Ok(mut r) => (
                r.status().as_u16(),
                r.body_mut()
                    .with_config()
                    .limit(1 << 30)
                    .read_to_vec()
                    .unwrap(),
            ),
            Err(_) => (0, Vec::new()), // not listening (yet)
        }
    }

    fn json(&self, path: &str) -> Value {
        let (status, body) = self.get(path);
        assert_eq!(
            status,
            200,
            "GET {path}: {}",
            String::from_utf8_lossy(&body)
        );
        serde_json::from_slice(&body).unwrap()
    }

    fn submit(&self, toml: &str) -> String {
        let mut r = Self::agent()
            .post(&format!("{}/v1/campaigns", self.base))
            .header("content-type", "application/toml")
            .send(toml)
            .unwrap();
        let body = r.body_mut().read_to_string().unwrap();
        assert_eq!(r.status().as_u16(), 202, "{body}");
        let v: Value = serde_json::from_str(&body).unwrap();
        v["id"].as_str().unwrap().to_string()
    }

    /// The campaign's status object once its status is `status`.
    fn wait(&self, id: &str, status: &str, limit: Duration) -> Value {
        wait_for(limit, &format!("{id} to become {status}"), || {
            let v = self.json(&format!("/v1/campaigns/{id}"));
            if v["status"] == status {
                Ok(v)
            } else {
                Err(v)
            }
        })
    }

    fn kill9(mut self) {
        // SIGKILL: no chance to write what is in flight.
        self.child.kill().unwrap();
        self.child.wait().unwrap();
    }
}

impl Drop for Server {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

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
