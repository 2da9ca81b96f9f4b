//! A `[rare_event]` campaign on the HTTP service (issue #18): submitted and
//! flown like any campaign, `/stats` presents its estimator's p_fail by
//! stratum (recomputed here from the Parquet by scripts/rare_estimate.py),
//! `/compare` and `/report` present it by that estimate, and what assumes
//! i.i.d. runs answers 400: `/stats?by=`, `/compare?variants=`.

use std::time::Duration;

use super::support::server::Server;
use super::support::{python_with_polars, repo, temp_dir};

#[test]
fn a_rare_event_campaign_is_served_by_its_estimate_and_refused_by_iid_statistics() {
    let data = temp_dir("serve-rare");
    let server = Server::start(data.path());
    let spec = "name = \"rare-served\"\nseed = 9\nruns = 400\nscenario = \"rare/hover-gust\"\n\
        [dispersions]\n\
        mass_scale = { dist = \"uniform\", low = 0.8, high = 1.2 }\n\
        gust_horizontal_amplitude_m_s = { dist = \"uniform\", low = 10.0, high = 30.0 }\n\
        gust_horizontal_from_deg = { dist = \"uniform\", low = 0.0, high = 360.0 }\n\
        gust_horizontal_onset_s = { dist = \"uniform\", low = 6.0, high = 12.0 }\n\
        gust_horizontal_duration_s = { dist = \"fixed\", value = 4.0 }\n\
        [margin]\nmetric = \"max_cross_track_m\"\nbelow = 4.0\n\
        [rare_event]\nmethod = \"subset_simulation\"\nn_per_level = 100\np0 = 0.1\n";
    let id = server.submit(spec);
    server.wait(&id, "completed", Duration::from_secs(600));
    let stats = server.json(&format!("/v1/campaigns/{id}/stats"));
    let r = &stats["rare_event"];
    assert_eq!(r["method"], "subset_simulation", "{stats}");
    assert_eq!(r["finished"], true);
    assert!(
        stats.get("all").is_none(),
        "no success rate of the runs: {stats}"
    );
    let runs = r["runs"].as_u64().unwrap();
    assert!((100..=400).contains(&runs), "{runs}");
    // The campaign directory the service wrote, recomputed from outside.
    let dir = data.path().join("campaigns").join(&id);
    let out = std::process::Command::new(python_with_polars())
        .arg(repo().join("scripts/rare_estimate.py"))
        .arg(&dir)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let outside: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let (a, b) = (
        r["strata"][0]["p"].as_f64().unwrap(),
        outside["strata"][0]["p"].as_f64().unwrap(),
    );
    assert!((a - b).abs() <= 1e-12 * a.abs(), "/stats {a} vs script {b}");
    // Compared with itself by its estimate: ratio 1, no i.i.d. test.
    let c = server.json(&format!("/v1/campaigns/{id}/compare?baseline={id}"));
    let f = &c["failure_probability"];
    assert_eq!(f["baseline"]["p"], r["p_fail"], "{c}");
    assert_eq!(f["candidate"]["p"], r["p_fail"]);
    assert_eq!(c["tests"], serde_json::json!([]));
    assert_ne!(c["verdict"], "regression");
    if r["uninformative_probability"] == 0.0 {
        assert_eq!(f["ratio_test"]["ratio"], 1.0, "{c}");
    }
    // The report presents the estimate.
    let (status, body) = server.get(&format!("/v1/campaigns/{id}/report"));
    assert_eq!(status, 200, "{}", String::from_utf8_lossy(&body));
    let html = String::from_utf8(body).unwrap();
    assert!(html.contains("rare-event campaign"), "{html}");
    if let Some(p) = r["p_fail"]
        .as_f64()
        .filter(|_| r["uninformative_probability"] == 0.0)
    {
        assert!(
            html.contains(&format!("{p:.3e}")),
            "p̂ {p:.3e} not in the report"
        );
    }
    for path in [
        format!("/v1/campaigns/{id}/stats?by=fault_count"),
        format!("/v1/campaigns/{id}/compare?variants=a,b"),
    ] {
        let (status, body) = server.get(&path);
        assert_eq!(status, 400, "{path}: {}", String::from_utf8_lossy(&body));
        assert!(
            String::from_utf8_lossy(&body).contains("rare_event"),
            "{path}: {}",
            String::from_utf8_lossy(&body)
        );
    }
}
