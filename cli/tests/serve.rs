//! `gauntlet serve` end to end: the real binary on a free loopback port, a
//! real HTTP client, the README's smoke campaign checked against an
//! independent recomputation from the downloaded Parquet, then kill -9 in
//! the middle of a campaign and a restart that completes it exactly.

use std::collections::BTreeSet;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

use arrow_array::cast::AsArray;
use arrow_array::types::{Float64Type, UInt64Type};
use arrow_array::{Array, RecordBatch};
use parquet::arrow::arrow_reader::ParquetRecordBatchReaderBuilder;
use serde_json::Value;

fn repo() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("..")
}

struct Server {
    child: Child,
    base: String,
}

impl Server {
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
        let s = Self {
            child,
            base: format!("http://127.0.0.1:{port}"),
        };
        let start = Instant::now();
        while s.get("/healthz").0 != 200 {
            assert!(
                start.elapsed() < Duration::from_secs(30),
                "server never came up"
            );
            std::thread::sleep(Duration::from_millis(50));
        }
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

    fn wait(&self, id: &str, status: &str, limit: Duration) -> Value {
        let start = Instant::now();
        loop {
            let v = self.json(&format!("/v1/campaigns/{id}"));
            if v["status"] == status {
                return v;
            }
            assert!(start.elapsed() < limit, "{id} never {status}: {v}");
            std::thread::sleep(Duration::from_millis(100));
        }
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

fn batches(parquet: Vec<u8>) -> Vec<RecordBatch> {
    ParquetRecordBatchReaderBuilder::try_new(bytes::Bytes::from(parquet))
        .unwrap()
        .build()
        .unwrap()
        .map(|b| b.unwrap())
        .collect()
}

fn f64s(batches: &[RecordBatch], col: &str) -> Vec<Option<f64>> {
    batches
        .iter()
        .flat_map(|b| {
            let a = b.column_by_name(col).unwrap().as_primitive::<Float64Type>();
            (0..a.len())
                .map(|i| a.is_valid(i).then(|| a.value(i)))
                .collect::<Vec<_>>()
        })
        .collect()
}

fn u64s(batches: &[RecordBatch], col: &str) -> Vec<u64> {
    batches
        .iter()
        .flat_map(|b| {
            b.column_by_name(col)
                .unwrap()
                .as_primitive::<UInt64Type>()
                .values()
                .to_vec()
        })
        .collect()
}

/// Wilson score interval at 95 %, by its formula.
fn wilson(k: usize, n: usize) -> (f64, f64) {
    let (k, n) = (k as f64, n as f64);
    let z = 1.959_963_984_540_054_f64;
    let p = k / n;
    let centre = (p + z * z / (2.0 * n)) / (1.0 + z * z / n);
    let half = z / (1.0 + z * z / n) * (p * (1.0 - p) / n + z * z / (4.0 * n * n)).sqrt();
    ((centre - half).max(0.0), (centre + half).min(1.0))
}

/// numpy's default quantile: sort, h = (n − 1) q, interpolate.
fn quantile(sorted: &[f64], q: f64) -> f64 {
    let h = (sorted.len() - 1) as f64 * q;
    let (lo, hi) = (h.floor() as usize, h.ceil() as usize);
    sorted[lo] + (h - lo as f64) * (sorted[hi] - sorted[lo])
}

fn close(a: f64, b: f64) -> bool {
    (a - b).abs() <= 1e-12 * a.abs().max(b.abs()).max(1.0)
}

#[test]
fn smoke_campaign_stats_match_the_parquet_and_a_kill_9_restart_completes_exactly() {
    let data = std::env::temp_dir().join(format!("gauntlet-serve-e2e-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&data);
    let server = Server::start(&data);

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
    let success: usize = b
        .iter()
        .map(|b| {
            b.column_by_name("success")
                .unwrap()
                .as_boolean()
                .true_count()
        })
        .sum();
    let s = &stats["all"]["success"];
    assert_eq!(s["count"].as_u64(), Some(success as u64));
    let (lo, hi) = wilson(success, n);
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
        let (lo, hi) = wilson(k, n);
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
                close(got[k].as_f64().unwrap(), quantile(&v, q)),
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
    let start = Instant::now();
    loop {
        let s = server.json(&format!("/v1/campaigns/{long_id}/stats"));
        assert!(s["runs"].as_u64() <= s["done"].as_u64(), "{s}");
        if s["runs"].as_u64() > Some(0) {
            assert_eq!(
                s["status"], "running",
                "killed too late to test a resume: {s}"
            );
            break;
        }
        assert!(
            start.elapsed() < Duration::from_secs(300),
            "no part written: {s}"
        );
        std::thread::sleep(Duration::from_millis(50));
    }
    server.kill9();

    let server = Server::start(&data);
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
    drop(server);
    std::fs::remove_dir_all(&data).ok();
}
