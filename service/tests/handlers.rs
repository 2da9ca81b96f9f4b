//! In-process handler tests (tower `oneshot` on the real router): every
//! endpoint, every error, auth, the queue, restart, and the OpenAPI document
//! against what the handlers do.

use std::collections::{BTreeMap, BTreeSet};
use std::path::PathBuf;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::Arc;
use std::time::{Duration, Instant};

use axum::body::Body;
use axum::http::{header, Request, StatusCode};
use axum::Router;
use gauntlet_engine::campaign::spec::RunPlan;
use http_body_util::BodyExt;
use serde_json::{json, Value};
use tower::ServiceExt;

use gauntlet_campaign::runner::{fly_plan, FlushPolicy};
use gauntlet_service::{AppState, ServeConfig, SharedFly, ROUTES};

const TOKEN: &str = "s3cret-token";

fn temp_data(name: &str) -> PathBuf {
    static N: AtomicUsize = AtomicUsize::new(0);
    let p = std::env::temp_dir().join(format!(
        "gauntlet-serve-{name}-{}-{}",
        std::process::id(),
        N.fetch_add(1, Ordering::SeqCst)
    ));
    let _ = std::fs::remove_dir_all(&p);
    p
}

fn args(data: &std::path::Path, token: Option<&str>, max_running: usize) -> ServeConfig {
    ServeConfig {
        addr: "127.0.0.1:0".parse().unwrap(),
        data: data.to_path_buf(),
        campaigns: PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../campaigns"),
        max_running,
        threads: Some(2),
        token: token.map(String::from),
        max_body_bytes: 16 * 1024,
        max_runs: 1000,
        allow_public_bind: false,
        sim_nice: 0,
    }
}

/// The real flight, slowed down for scenarios named `slow` so that a
/// campaign is still running when the test acts on it.
fn fly() -> SharedFly {
    Arc::new(|plan: &RunPlan| {
        if plan.scenario.name == "slow" {
            std::thread::sleep(Duration::from_millis(40));
        }
        fly_plan(plan)
    })
}

fn server(data: &std::path::Path, token: Option<&str>, max_running: usize) -> (Arc<AppState>, Router) {
    let flush = FlushPolicy {
        rows: 128,
        interval: Duration::from_millis(200),
    };
    let state = gauntlet_service::start(&args(data, token, max_running), fly(), flush).unwrap();
    (state.clone(), gauntlet_service::app(state))
}

/// A spec of `runs` one-second hover flights (inline scenario named `name`).
fn spec(name: &str, runs: u64) -> String {
    format!(
        r#"name = "t-{name}"
seed = 7
runs = {runs}
sampling = "latin_hypercube"

[scenario]
name = "{name}"
duration_s = 1.0
trajectory = {{ kind = "hover", north_m = 0.0, east_m = 0.0, altitude_m = 30.0, yaw_deg = 0.0 }}

[dispersions]
mass_scale = {{ dist = "uniform", low = 0.8, high = 1.2 }}
wind_speed_m_s = {{ dist = "uniform", low = 0.0, high = 4.0 }}

[faults]
count = {{ dist = "int_range", low = 0, high = 1 }}
onset_s = {{ dist = "uniform", low = 0.2, high = 0.8 }}
"#
    )
}

struct Resp {
    status: StatusCode,
    headers: axum::http::HeaderMap,
    body: Vec<u8>,
}

impl Resp {
    fn json(&self) -> Value {
        serde_json::from_slice(&self.body)
            .unwrap_or_else(|e| panic!("not JSON ({e}): {}", String::from_utf8_lossy(&self.body)))
    }
    /// The error body's code and message, checking the one error shape.
    fn error(&self) -> (String, String) {
        let v = self.json();
        let e = &v["error"];
        assert_eq!(v.as_object().unwrap().len(), 1, "{v}");
        (
            e["code"].as_str().expect("code").to_string(),
            e["message"].as_str().expect("message").to_string(),
        )
    }
}

async fn call(router: &Router, req: Request<Body>) -> Resp {
    let r = router.clone().oneshot(req).await.unwrap();
    let status = r.status();
    let headers = r.headers().clone();
    let body = r.into_body().collect().await.unwrap().to_bytes().to_vec();
    Resp {
        status,
        headers,
        body,
    }
}

fn get(uri: &str, token: Option<&str>) -> Request<Body> {
    let mut b = Request::get(uri);
    if let Some(t) = token {
        b = b.header(header::AUTHORIZATION, format!("Bearer {t}"));
    }
    b.body(Body::empty()).unwrap()
}

fn post(
    uri: &str,
    token: Option<&str>,
    ctype: Option<&str>,
    body: impl Into<Body>,
) -> Request<Body> {
    let mut b = Request::post(uri);
    if let Some(t) = token {
        b = b.header(header::AUTHORIZATION, format!("Bearer {t}"));
    }
    if let Some(c) = ctype {
        b = b.header(header::CONTENT_TYPE, c);
    }
    b.body(body.into()).unwrap()
}

async fn wait_status(router: &Router, id: &str, token: Option<&str>, want: &str) -> Value {
    let start = Instant::now();
    loop {
        let v = call(router, get(&format!("/v1/campaigns/{id}"), token))
            .await
            .json();
        if v["status"] == want {
            return v;
        }
        assert!(
            start.elapsed() < Duration::from_secs(120),
            "campaign {id} never became {want}: {v}"
        );
        tokio::time::sleep(Duration::from_millis(50)).await;
    }
}

/// Records each response's status under its (method, route template) and
/// checks it is the expected one.
#[derive(Default)]
struct Seen(BTreeMap<(String, String), BTreeSet<u16>>);

impl Seen {
    async fn check(
        &mut self,
        router: &Router,
        route: (&str, &str),
        req: Request<Body>,
        want: StatusCode,
    ) -> Resp {
        assert_eq!(req.method().as_str(), route.0);
        let what = format!("{} {}", req.method(), req.uri());
        let r = call(router, req).await;
        assert_eq!(
            r.status,
            want,
            "{what}: {}",
            String::from_utf8_lossy(&r.body)
        );
        if !r.status.is_success() {
            r.error(); // every error has the one shape
        }
        self.0
            .entry((route.0.to_string(), route.1.to_string()))
            .or_default()
            .insert(r.status.as_u16());
        r
    }
}

fn openapi() -> Value {
    serde_json::from_str(gauntlet_service::openapi::DOCUMENT).unwrap()
}

#[test]
fn openapi_lists_exactly_the_routes_of_the_router() {
    let doc = openapi();
    let mut documented = BTreeSet::new();
    for (path, item) in doc["paths"].as_object().unwrap() {
        for method in item.as_object().unwrap().keys() {
            documented.insert((method.to_uppercase(), path.clone()));
        }
    }
    let routed: BTreeSet<_> = ROUTES
        .iter()
        .map(|(m, p)| (m.to_string(), p.to_string()))
        .collect();
    assert_eq!(documented, routed);
}

/// Every route of `ROUTES` is served by the router (not its 404/405 fallbacks).
#[tokio::test]
async fn every_listed_route_is_routed() {
    let data = temp_data("routed");
    let (_app, router) = server(&data, None, 1);
    for (method, path) in ROUTES {
        let uri = path.replace("{id}", "no-such-id").replace("{k}", "0");
        let req = Request::builder()
            .method(*method)
            .uri(&uri)
            .header(header::CONTENT_TYPE, "application/json")
            .body(Body::from("{}"))
            .unwrap();
        let r = call(&router, req).await;
        let fallback = r.status == StatusCode::METHOD_NOT_ALLOWED
            || (r.status == StatusCode::NOT_FOUND && r.error().1.contains("no such endpoint"));
        assert!(!fallback, "{method} {uri} is not routed: {}", r.status);
    }
    std::fs::remove_dir_all(&data).ok();
}

#[tokio::test]
async fn every_endpoint_and_error_with_the_statuses_openapi_documents() {
    let data = temp_data("all");
    let (_app, router) = server(&data, Some(TOKEN), 1);
    let t = Some(TOKEN);
    let mut seen = Seen::default();
    let r = &router;

    // Auth: every route but /healthz needs the token.
    for (method, path) in ROUTES {
        let uri = path.replace("{id}", "x").replace("{k}", "0");
        let req = Request::builder()
            .method(*method)
            .uri(&uri)
            .body(Body::empty())
            .unwrap();
        if *path == "/healthz" {
            seen.check(r, (method, path), req, StatusCode::OK).await;
        } else {
            let resp = seen
                .check(r, (method, path), req, StatusCode::UNAUTHORIZED)
                .await;
            assert_eq!(resp.error().0, "unauthorized");
        }
    }
    let wrong = call(r, get("/v1/campaigns", Some("s3cret-tokeN"))).await;
    assert_eq!(wrong.status, StatusCode::UNAUTHORIZED);
    assert!(wrong.error().1.contains("wrong"));

    let c = ("POST", "/v1/campaigns");
    // Submit: TOML (and curl's default form type read as TOML) and JSON.
    let ok = seen
        .check(
            r,
            c,
            post(
                "/v1/campaigns",
                t,
                Some("application/toml"),
                spec("hover", 6),
            ),
            StatusCode::ACCEPTED,
        )
        .await;
    let sub = ok.json();
    let id = sub["id"].as_str().unwrap().to_string();
    assert_eq!(
        (sub["status"].as_str(), sub["runs"].as_u64()),
        (Some("queued"), Some(6))
    );
    assert_eq!(ok.headers[header::LOCATION], format!("/v1/campaigns/{id}"));
    let as_json: Value = {
        let s: gauntlet_engine::campaign::spec::CampaignSpec =
            toml::from_str(&spec("hover", 3)).unwrap();
        serde_json::to_value(s).unwrap()
    };
    seen.check(
        r,
        c,
        post(
            "/v1/campaigns",
            t,
            Some("application/json"),
            as_json.to_string(),
        ),
        StatusCode::ACCEPTED,
    )
    .await;
    // A named scenario resolves against --campaigns, as on the CLI.
    let smoke = std::fs::read_to_string(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../campaigns/smoke.toml"
    ))
    .unwrap()
    .replace("runs = 24", "runs = 1");
    let named = seen
        .check(
            r,
            c,
            post(
                "/v1/campaigns",
                t,
                Some("application/x-www-form-urlencoded"),
                smoke,
            ),
            StatusCode::ACCEPTED,
        )
        .await
        .json();
    let shown = call(
        r,
        get(
            &format!("/v1/campaigns/{}", named["id"].as_str().unwrap()),
            t,
        ),
    )
    .await
    .json();
    assert_eq!(shown["scenario_source"], "paper/s3");
    assert_eq!(shown["spec"]["scenario"]["name"], "s3");

    // Submit errors.
    let e = seen
        .check(
            r,
            c,
            post(
                "/v1/campaigns",
                t,
                Some("application/json"),
                "{\"name\": \"x\",\n \"seed\": ",
            ),
            StatusCode::BAD_REQUEST,
        )
        .await
        .error();
    assert_eq!(e.0, "invalid_json");
    assert!(e.1.contains("line 2"), "{}", e.1);
    let e = seen
        .check(
            r,
            c,
            post(
                "/v1/campaigns",
                t,
                Some("application/toml"),
                "name = \"x\"\nseed = = 3\n",
            ),
            StatusCode::BAD_REQUEST,
        )
        .await
        .error();
    assert_eq!(e.0, "invalid_toml");
    assert!(e.1.contains("line 2"), "{}", e.1);
    let e = seen
        .check(
            r,
            c,
            post("/v1/campaigns", t, Some("text/plain"), spec("hover", 2)),
            StatusCode::UNSUPPORTED_MEDIA_TYPE,
        )
        .await
        .error();
    assert!(
        e.1.contains("text/plain") && e.1.contains("application/toml"),
        "{}",
        e.1
    );
    let big = format!("{}\n# {}\n", spec("hover", 2), "x".repeat(20_000));
    let e = seen
        .check(
            r,
            c,
            post("/v1/campaigns", t, Some("application/toml"), big),
            StatusCode::PAYLOAD_TOO_LARGE,
        )
        .await
        .error();
    assert!(e.1.contains("16384 bytes"), "{}", e.1);
    let e = seen
        .check(
            r,
            c,
            post(
                "/v1/campaigns",
                t,
                Some("application/toml"),
                spec("hover", 2) + "bogus = 1\n",
            ),
            StatusCode::UNPROCESSABLE_ENTITY,
        )
        .await
        .error();
    assert!(e.1.contains("unknown field `bogus`"), "{}", e.1);
    let e = seen
        .check(
            r,
            c,
            post(
                "/v1/campaigns",
                t,
                Some("application/toml"),
                spec("hover", 1001),
            ),
            StatusCode::UNPROCESSABLE_ENTITY,
        )
        .await
        .error();
    assert_eq!(e.0, "too_many_runs");
    assert!(e.1.contains("1000"), "{}", e.1);
    let bad_dist = spec("hover", 2).replace("low = 0.8, high = 1.2", "low = 1.2, high = 0.8");
    let e = seen
        .check(
            r,
            c,
            post("/v1/campaigns", t, Some("application/toml"), bad_dist),
            StatusCode::UNPROCESSABLE_ENTITY,
        )
        .await
        .error();
    assert!(
        e.1.contains("dispersions.mass_scale") && e.1.contains("(line 12, column 1)"),
        "{}",
        e.1
    );
    let e = seen
        .check(
            r,
            c,
            post(
                "/v1/campaigns",
                t,
                Some("application/json"),
                r#"{"name":"x","seed":1,"runs":2,"scenario":"no/such"}"#,
            ),
            StatusCode::UNPROCESSABLE_ENTITY,
        )
        .await
        .error();
    assert!(
        e.1.starts_with("scenario: no scenario named `no/such`"),
        "{}",
        e.1
    );

    // List and show.
    let list = seen
        .check(
            r,
            ("GET", "/v1/campaigns"),
            get("/v1/campaigns", t),
            StatusCode::OK,
        )
        .await
        .json();
    assert_eq!(list["campaigns"].as_array().unwrap().len(), 3);
    assert_eq!(list["campaigns"][0]["id"], id.as_str());
    let one = ("GET", "/v1/campaigns/{id}");
    seen.check(r, one, get("/v1/campaigns/nope", t), StatusCode::NOT_FOUND)
        .await;
    seen.check(
        r,
        one,
        get(&format!("/v1/campaigns/{id}"), t),
        StatusCode::OK,
    )
    .await;
    let done = wait_status(r, &id, t, "completed").await;
    assert_eq!(
        (done["done"].as_u64(), done["total"].as_u64()),
        (Some(6), Some(6))
    );
    assert!(done["finished_at"].as_f64().unwrap() >= done["started_at"].as_f64().unwrap());

    // Rows: JSON keys are the Parquet column names of results.parquet.
    let base = format!("/v1/campaigns/{id}");
    let rs = ("GET", "/v1/campaigns/{id}/runs");
    let rows = seen
        .check(r, rs, get(&format!("{base}/runs"), t), StatusCode::OK)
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
            get(&format!("{base}/runs?success=false&offset=0&limit=1000"), t),
            StatusCode::OK,
        )
        .await
        .json();
    assert_eq!(page["matching"].as_u64().unwrap() as usize, failures.len());
    let page = call(r, get(&format!("{base}/runs?offset=2&limit=3"), t))
        .await
        .json();
    assert_eq!(page["rows"].as_array().unwrap(), &rows[2..5]);
    seen.check(
        r,
        rs,
        get(&format!("{base}/runs?limit=0"), t),
        StatusCode::BAD_REQUEST,
    )
    .await;
    seen.check(
        r,
        rs,
        get(&format!("{base}/runs?success=maybe"), t),
        StatusCode::BAD_REQUEST,
    )
    .await;
    seen.check(
        r,
        rs,
        get("/v1/campaigns/nope/runs", t),
        StatusCode::NOT_FOUND,
    )
    .await;

    let res = ("GET", "/v1/campaigns/{id}/results.parquet");
    let pq = seen
        .check(
            r,
            res,
            get(&format!("{base}/results.parquet"), t),
            StatusCode::OK,
        )
        .await;
    assert_eq!(
        pq.headers[header::CONTENT_TYPE],
        "application/vnd.apache.parquet"
    );
    let reader = parquet::arrow::arrow_reader::ParquetRecordBatchReaderBuilder::try_new(
        axum::body::Bytes::from(pq.body.clone()),
    )
    .unwrap();
    let columns: Vec<String> = reader
        .schema()
        .fields()
        .iter()
        .map(|f| f.name().clone())
        .collect();
    let n: usize = reader.build().unwrap().map(|b| b.unwrap().num_rows()).sum();
    assert_eq!(n, 6);
    let keys: Vec<String> = rows[0].as_object().unwrap().keys().cloned().collect();
    assert_eq!(
        keys.iter().collect::<BTreeSet<_>>(),
        columns.iter().collect::<BTreeSet<_>>()
    );
    seen.check(
        r,
        res,
        get("/v1/campaigns/nope/results.parquet", t),
        StatusCode::NOT_FOUND,
    )
    .await;

    let one_run = ("GET", "/v1/campaigns/{id}/runs/{k}");
    let row3 = seen
        .check(
            r,
            one_run,
            get(&format!("{base}/runs/3"), t),
            StatusCode::OK,
        )
        .await
        .json();
    assert_eq!(row3, rows[3]);
    seen.check(
        r,
        one_run,
        get(&format!("{base}/runs/6"), t),
        StatusCode::NOT_FOUND,
    )
    .await;
    seen.check(
        r,
        one_run,
        get(&format!("{base}/runs/-1"), t),
        StatusCode::BAD_REQUEST,
    )
    .await;
    seen.check(
        r,
        one_run,
        get("/v1/campaigns/nope/runs/0", t),
        StatusCode::NOT_FOUND,
    )
    .await;

    // The time series of a re-flown run: 1 s at the 10 ms log interval or finer.
    let ts = ("GET", "/v1/campaigns/{id}/runs/{k}/timeseries");
    let tsr = seen
        .check(
            r,
            ts,
            get(&format!("{base}/runs/2/timeseries"), t),
            StatusCode::OK,
        )
        .await;
    assert_eq!(
        tsr.headers[header::CONTENT_TYPE],
        "application/vnd.apache.parquet"
    );
    let reader = parquet::arrow::arrow_reader::ParquetRecordBatchReaderBuilder::try_new(
        axum::body::Bytes::from(tsr.body.clone()),
    )
    .unwrap();
    let cols = reader.schema().fields().len();
    let n: usize = reader.build().unwrap().map(|b| b.unwrap().num_rows()).sum();
    assert!(cols > 10 && n >= 50, "{cols} columns, {n} rows");
    seen.check(
        r,
        ts,
        get(&format!("{base}/runs/99/timeseries"), t),
        StatusCode::NOT_FOUND,
    )
    .await;
    seen.check(
        r,
        ts,
        get(&format!("{base}/runs/x/timeseries"), t),
        StatusCode::BAD_REQUEST,
    )
    .await;

    // Stats, against the rows.
    let st = ("GET", "/v1/campaigns/{id}/stats");
    let s = seen
        .check(
            r,
            st,
            get(
                &format!(
                    "{base}/stats?by=fault_count&metrics=mae_z_m,wall_time_ms&clopper_pearson=true"
                ),
                t,
            ),
            StatusCode::OK,
        )
        .await
        .json();
    assert_eq!(
        (s["runs"].as_u64(), s["done"].as_u64(), s["total"].as_u64()),
        (Some(6), Some(6), Some(6))
    );
    let k = rows.iter().filter(|r| r["success"] == true).count() as f64;
    let (nn, z) = (6.0, 1.959963984540054);
    let p = k / nn;
    let centre = (p + z * z / (2.0 * nn)) / (1.0 + z * z / nn);
    let half = z / (1.0 + z * z / nn) * (p * (1.0 - p) / nn + z * z / (4.0 * nn * nn)).sqrt();
    let w = &s["all"]["success"]["wilson_95"];
    assert!(
        (w[0].as_f64().unwrap() - (centre - half).max(0.0)).abs() < 1e-12,
        "{w}"
    );
    assert!(
        (w[1].as_f64().unwrap() - (centre + half).min(1.0)).abs() < 1e-12,
        "{w}"
    );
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
    let e = seen
        .check(
            r,
            st,
            get(&format!("{base}/stats?by=nope"), t),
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
            get(&format!("{base}/stats?metrics=variant"), t),
            StatusCode::BAD_REQUEST,
        )
        .await
        .error();
    assert!(e.1.contains("not a number"), "{}", e.1);
    seen.check(
        r,
        st,
        get(&format!("{base}/stats?clopper_pearson=perhaps"), t),
        StatusCode::BAD_REQUEST,
    )
    .await;
    seen.check(
        r,
        st,
        get(&format!("{base}/stats?bye=x"), t),
        StatusCode::BAD_REQUEST,
    )
    .await;
    seen.check(
        r,
        st,
        get("/v1/campaigns/nope/stats", t),
        StatusCode::NOT_FOUND,
    )
    .await;
    // The cached answer is the same answer.
    let again = call(
        r,
        get(
            &format!(
                "{base}/stats?by=fault_count&metrics=mae_z_m,wall_time_ms&clopper_pearson=true"
            ),
            t,
        ),
    )
    .await
    .json();
    assert_eq!(again, s);

    // Cancel: running (202), queued (200), finished (409), unknown (404).
    let slow = call(
        r,
        post(
            "/v1/campaigns",
            t,
            Some("application/toml"),
            spec("slow", 400),
        ),
    )
    .await
    .json();
    let queued = call(
        r,
        post(
            "/v1/campaigns",
            t,
            Some("application/toml"),
            spec("hover", 5),
        ),
    )
    .await
    .json();
    let (slow, queued) = (slow["id"].as_str().unwrap(), queued["id"].as_str().unwrap());
    wait_status(r, slow, t, "running").await;
    assert_eq!(
        call(r, get(&format!("/v1/campaigns/{queued}"), t))
            .await
            .json()["status"],
        "queued"
    );
    let cn = ("POST", "/v1/campaigns/{id}/cancel");
    let q = seen
        .check(
            r,
            cn,
            post(&format!("/v1/campaigns/{queued}/cancel"), t, None, ""),
            StatusCode::OK,
        )
        .await
        .json();
    assert_eq!(q["status"], "cancelled");
    // A campaign with no runs recorded: statistics of nothing, an empty file.
    let none = call(
        r,
        get(&format!("/v1/campaigns/{queued}/stats?by=fault_count"), t),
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
        get(&format!("/v1/campaigns/{queued}/results.parquet"), t),
    )
    .await;
    assert_eq!(empty.status, StatusCode::OK);
    let n: usize = parquet::arrow::arrow_reader::ParquetRecordBatchReaderBuilder::try_new(
        axum::body::Bytes::from(empty.body),
    )
    .unwrap()
    .build()
    .unwrap()
    .map(|b| b.unwrap().num_rows())
    .sum();
    assert_eq!(n, 0);
    // Live statistics while it runs: over the parts so far, never more than done.
    let start = Instant::now();
    loop {
        let s = call(r, get(&format!("/v1/campaigns/{slow}/stats"), t))
            .await
            .json();
        assert!(
            s["runs"].as_u64().unwrap() <= s["done"].as_u64().unwrap(),
            "{s}"
        );
        if s["runs"].as_u64().unwrap() > 0 && s["status"] == "running" {
            break;
        }
        assert!(
            start.elapsed() < Duration::from_secs(30),
            "no live stats: {s}"
        );
        tokio::time::sleep(Duration::from_millis(50)).await;
    }
    let sl = seen
        .check(
            r,
            cn,
            post(&format!("/v1/campaigns/{slow}/cancel"), t, None, ""),
            StatusCode::ACCEPTED,
        )
        .await
        .json();
    assert_eq!(sl["cancel_requested"], true);
    let v = wait_status(r, slow, t, "cancelled").await;
    let kept = v["done"].as_u64().unwrap();
    assert!(kept > 0 && kept < 400, "{v}");
    let rows = call(r, get(&format!("/v1/campaigns/{slow}/runs?limit=1000"), t))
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
            cn,
            post(&format!("/v1/campaigns/{slow}/cancel"), t, None, ""),
            StatusCode::CONFLICT,
        )
        .await
        .error();
    assert!(e.1.contains("already cancelled"), "{}", e.1);
    seen.check(
        r,
        cn,
        post(&format!("/v1/campaigns/{id}/cancel"), t, None, ""),
        StatusCode::CONFLICT,
    )
    .await;
    seen.check(
        r,
        cn,
        post("/v1/campaigns/nope/cancel", t, None, ""),
        StatusCode::NOT_FOUND,
    )
    .await;

    // Metrics and the rest.
    let m = seen
        .check(r, ("GET", "/metrics"), get("/metrics", t), StatusCode::OK)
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
    assert!(completed >= 6 + 3 + 1 + kept, "{completed}");
    let doc = seen
        .check(
            r,
            ("GET", "/v1/openapi.json"),
            get("/v1/openapi.json", t),
            StatusCode::OK,
        )
        .await
        .json();
    assert_eq!(doc, openapi());
    // Unknown endpoints and methods come out in the error shape too.
    let nf = call(r, get("/v2/nothing", t)).await;
    assert_eq!(nf.status, StatusCode::NOT_FOUND);
    nf.error();
    let na = call(
        r,
        Request::delete("/v1/campaigns")
            .header(header::AUTHORIZATION, format!("Bearer {TOKEN}"))
            .body(Body::empty())
            .unwrap(),
    )
    .await;
    assert_eq!(na.status, StatusCode::METHOD_NOT_ALLOWED);
    na.error();

    // The document's status codes per operation are exactly those seen.
    let doc = openapi();
    let mut documented = BTreeMap::new();
    for (path, item) in doc["paths"].as_object().unwrap() {
        for (method, op) in item.as_object().unwrap() {
            let codes: BTreeSet<u16> = op["responses"]
                .as_object()
                .unwrap()
                .keys()
                .filter(|k| *k != "default")
                .map(|k| k.parse().unwrap())
                .collect();
            documented.insert((method.to_uppercase(), path.clone()), codes);
        }
    }
    assert_eq!(documented, seen.0);
    std::fs::remove_dir_all(&data).ok();
}

#[tokio::test]
async fn a_restart_resumes_the_running_campaign_and_keeps_the_queue_in_order() {
    let data = temp_data("restart");
    let ids: Vec<String> = {
        let (app, router) = server(&data, None, 1);
        let mut ids = Vec::new();
        for (name, runs) in [("slow", 60), ("hover", 4), ("hover", 3)] {
            let r = call(
                &router,
                post(
                    "/v1/campaigns",
                    None,
                    Some("application/toml"),
                    spec(name, runs),
                ),
            )
            .await;
            ids.push(r.json()["id"].as_str().unwrap().to_string());
        }
        // Stop once some of the first campaign's runs are in parts.
        let start = Instant::now();
        loop {
            let s = call(
                &router,
                get(&format!("/v1/campaigns/{}/stats", ids[0]), None),
            )
            .await
            .json();
            if s["runs"].as_u64().unwrap() > 0 {
                break;
            }
            assert!(start.elapsed() < Duration::from_secs(30));
            tokio::time::sleep(Duration::from_millis(20)).await;
        }
        tokio::task::spawn_blocking(move || app.scheduler.shutdown())
            .await
            .unwrap();
        ids
    };
    let (_app, router) = server(&data, None, 1);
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
    std::fs::remove_dir_all(&data).ok();
}

#[tokio::test]
async fn k_campaigns_run_at_once() {
    let data = temp_data("k");
    let (_app, router) = server(&data, None, 2);
    let mut ids = Vec::new();
    for _ in 0..3 {
        let r = call(
            &router,
            post(
                "/v1/campaigns",
                None,
                Some("application/toml"),
                spec("slow", 40),
            ),
        )
        .await;
        ids.push(r.json()["id"].as_str().unwrap().to_string());
    }
    wait_status(&router, &ids[0], None, "running").await;
    wait_status(&router, &ids[1], None, "running").await;
    let third = call(&router, get(&format!("/v1/campaigns/{}", ids[2]), None))
        .await
        .json();
    assert_eq!(third["status"], "queued", "{third}");
    for id in &ids {
        wait_status(&router, id, None, "completed").await;
    }
    std::fs::remove_dir_all(&data).ok();
}

#[test]
fn without_a_token_only_loopback_unless_allowed() {
    let data = temp_data("bind");
    let mut a = args(&data, None, 1);
    a.addr = "0.0.0.0:8080".parse().unwrap();
    let e = a.validate().unwrap_err().to_string();
    assert!(
        e.contains("--token") && e.contains("--allow-public-bind"),
        "{e}"
    );
    a.allow_public_bind = true;
    a.validate().unwrap();
    let mut b = args(&data, Some(TOKEN), 1);
    b.addr = "0.0.0.0:8080".parse().unwrap();
    b.validate().unwrap();
    let mut c = args(&data, None, 1);
    c.addr = "[::1]:8080".parse().unwrap();
    c.validate().unwrap();
    let _ = json!(null);
}
