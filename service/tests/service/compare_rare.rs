//! `/compare` and `/report` of `[rare_event]` campaigns (issue #18 item 4):
//! 200 with the comparison by failure probability — the library's
//! `compare_estimates` on the estimator's report that `/stats` serves, and
//! so `gauntlet compare --json` — and the report of the estimate; what
//! cannot apply to such a campaign (its variants) answers 400
//! `rare_event_campaign`.

use axum::http::StatusCode;
use gauntlet_campaign::rare_run::report_of_campaign;
use gauntlet_campaign::store::CampaignDir;
use gauntlet_reports::compare::{compare_estimates, EstimatedSide, Gate, RareReport};
use serde_json::Value;

use crate::support::{call, get, submit, wait_status, Api, TOKEN};

const T: Option<&str> = Some(TOKEN);

/// 4 s hovers whose altitude MAE above 4 cm fails (p ≈ 6e-3), flown by
/// subset simulation, N = 100 per level: about 560 runs, 2 s.
fn rare_spec(name: &str, seed: u64, rare: bool) -> String {
    format!(
        r#"name = "{name}"
seed = {seed}
runs = 1000

[scenario]
name = "short-hover"
duration_s = 4.0
trajectory = {{ kind = "hover", north_m = 0.0, east_m = 0.0, altitude_m = 30.0, yaw_deg = 0.0 }}

[dispersions]
mass_scale = {{ dist = "uniform", low = 0.85, high = 1.2 }}
wind_speed_m_s = {{ dist = "uniform", low = 0.0, high = 8.0 }}
wind_from_deg = {{ dist = "uniform", low = 0.0, high = 360.0 }}

[faults]
count = {{ dist = "choice", values = [0, 1], weights = [0.5, 0.5] }}
severity = {{ dist = "uniform", low = 0.0, high = 0.3 }}
onset_s = {{ dist = "uniform", low = 0.5, high = 2.0 }}

[margin]
metric = "mae_z_m"
below = 0.04
{}"#,
        if rare {
            "\n[rare_event]\nmethod = \"subset_simulation\"\nn_per_level = 100\np0 = 0.1\n"
        } else {
            ""
        }
    )
}

/// The comparison the library computes on the two directories, each rare
/// side by its estimator's report replayed from the parts.
fn library(api: &Api, baseline: &str, candidate: &str) -> Value {
    let open = |id: &str| {
        let root = api.state.campaigns_root.join(id);
        let (d, meta) = CampaignDir::open(&root).unwrap();
        let rare: Option<RareReport> = meta
            .spec
            .rare_event
            .as_ref()
            .map(|_| report_of_campaign(&root).unwrap());
        (meta, d.parts().unwrap(), rare)
    };
    let ((bm, bp, br), (cm, cp, cr)) = (open(baseline), open(candidate));
    let c = compare_estimates(
        EstimatedSide::whole(&bm.id, &bm.spec, &bp, br.as_ref()),
        EstimatedSide::whole(&cm.id, &cm.spec, &cp, cr.as_ref()),
        &Gate::default_gate(),
    )
    .unwrap();
    serde_json::to_value(c).unwrap()
}

// Multi-threaded: the library's polars scan blocks.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn rare_event_campaigns_are_compared_and_reported_by_their_estimate() {
    let api = Api::start("compare-rare", T, 1);
    let r = &api.router;
    let a = submit(r, T, rare_spec("rare-a", 1, true)).await;
    wait_status(r, &a, T, "completed").await;
    let b = submit(r, T, rare_spec("rare-b", 2, true)).await;
    wait_status(r, &b, T, "completed").await;
    let plain = submit(
        r,
        T,
        rare_spec("plain", 3, false).replace("runs = 1000", "runs = 200"),
    )
    .await;
    wait_status(r, &plain, T, "completed").await;

    let stats = |id: String| async move {
        call(r, get(&format!("/v1/campaigns/{id}/stats"), T))
            .await
            .json()["rare_event"]
            .clone()
    };
    let (sa, sb) = (stats(a.clone()).await, stats(b.clone()).await);
    for (x, y) in [(&a, &b), (&plain, &b), (&a, &plain)] {
        let resp = call(
            r,
            get(&format!("/v1/campaigns/{y}/compare?baseline={x}"), T),
        )
        .await;
        assert_eq!(
            resp.status,
            StatusCode::OK,
            "{}",
            String::from_utf8_lossy(&resp.body)
        );
        let mut got = resp.json();
        assert_eq!(&got["campaign"], y.as_str());
        got.as_object_mut().unwrap().remove("campaign");
        assert_eq!(got, library(&api, x, y), "{x} against {y}");
        assert_eq!(got["tests"], serde_json::json!([]));
        assert!(got["failure_probability"]["not_run"]
            .as_array()
            .unwrap()
            .iter()
            .any(|t| t == "mcnemar_exact"));
    }
    // The estimates are /stats' estimates.
    let got = call(
        r,
        get(&format!("/v1/campaigns/{b}/compare?baseline={a}"), T),
    )
    .await
    .json();
    let f = &got["failure_probability"];
    assert_eq!(f["baseline"]["p"], sa["p_fail"], "{got}");
    assert_eq!(f["candidate"]["p"], sb["p_fail"]);
    assert_eq!(f["baseline"]["estimator"], "subset_simulation");
    // Variants of a rare-event campaign: none to compare.
    let resp = call(
        r,
        get(&format!("/v1/campaigns/{a}/compare?variants=x,y"), T),
    )
    .await;
    assert_eq!(resp.status, StatusCode::BAD_REQUEST);
    let (code, message) = resp.error();
    assert_eq!(code, "rare_event_campaign");
    assert!(message.contains("has no variants"), "{message}");

    // The report: 200, the estimator's p̂ as /stats has it, no success rate.
    let resp = call(r, get(&format!("/v1/campaigns/{a}/report"), T)).await;
    assert_eq!(
        resp.status,
        StatusCode::OK,
        "{}",
        String::from_utf8_lossy(&resp.body)
    );
    let page = String::from_utf8(resp.body).unwrap();
    let p = sa["p_fail"].as_f64().unwrap();
    assert!(
        page.contains(&format!("data-value=\"rare_event.p_fail\">{p:.3e}<")),
        "p̂ {p:.3e} not in the report"
    );
    assert!(!page.contains("data-value=\"success.rate\""));
    assert!(page.contains("gauntlet campaign replay DIR --run"));
    // With a baseline: the comparison's verdict in the page.
    let resp = call(r, get(&format!("/v1/campaigns/{b}/report?baseline={a}"), T)).await;
    assert_eq!(
        resp.status,
        StatusCode::OK,
        "{}",
        String::from_utf8_lossy(&resp.body)
    );
    let page = String::from_utf8(resp.body).unwrap();
    assert!(page.contains(&format!(
        "class=\"verdict verdict-{}\"",
        got["verdict"].as_str().unwrap()
    )));
}
