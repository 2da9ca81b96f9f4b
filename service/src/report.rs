//! Pages for a browser: `GET /v1/campaigns/{id}/report[?baseline={id}]`,
//! the self-contained HTML report of `gauntlet report` (gauntlet-reports'
//! `report`, without re-flights so it answers quickly), and `GET /`, a
//! server-rendered list of the campaigns with their status, progress and
//! report links, refreshing itself while one is queued or running. Both
//! behind the same bearer token as the rest of the API. A `[rare_event]`
//! campaign's report is its estimator's (replayed from the parts, as
//! `/stats` replays it), and a comparison with it is by failure probability.

use std::fmt::Write as _;
use std::sync::Arc;

use axum::extract::State;
use axum::http::header;
use axum::response::{IntoResponse, Response};
use gauntlet_campaign::spec_file::open_campaign;
use gauntlet_reports::compare::Gate;
use gauntlet_reports::report::{self, format::esc, Against, ReportError, ReportRequest};
use serde::Deserialize;
use serde_json::Value;

use crate::errors::{ApiError, ApiPath, ApiQuery};
use crate::routes::AppState;

/// How often `/` reloads itself while a campaign is queued or running, s.
const REFRESH_S: u32 = 5;

/// Worst runs listed in a served report (their parameters; not re-flown).
const WORST: usize = 3;

const HTML: &str = "text/html; charset=utf-8";

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct ReportParams {
    /// The baseline campaign's id.
    baseline: Option<String>,
}

pub(crate) async fn report(
    State(app): State<Arc<AppState>>,
    ApiPath(id): ApiPath<String>,
    ApiQuery(q): ApiQuery<ReportParams>,
) -> Result<Response, ApiError> {
    let e = app.fresh_entry(&id).await?;
    let stop = app.stop_record(&e)?;
    let baseline = match q.baseline.as_deref() {
        Some(b) => Some(app.fresh_entry(b).await?.dir),
        None => None,
    };
    let (dir, status) = (e.dir.clone(), e.status);
    let html = tokio::task::spawn_blocking(move || -> Result<String, ApiError> {
        let (cdir, meta, campaign) = open_campaign(&dir).map_err(ApiError::internal)?;
        let parts = cdir.parts()?;
        let rare = match meta.spec.rare_event {
            Some(_) => Some(
                gauntlet_campaign::rare_run::report_from_dir(&campaign, &cdir)
                    .map_err(ApiError::internal)?,
            ),
            None => None,
        };
        let baseline = baseline
            .map(|b| crate::compare::Opened::open(&b))
            .transpose()?;
        let gate = Gate::default_gate();
        let against = match &baseline {
            Some(b) => Against::Baseline {
                label: &b.meta.id,
                spec: &b.meta.spec,
                parts: &b.parts,
                rare: b.rare.as_ref(),
            },
            None => Against::Nothing,
        };
        let request = ReportRequest {
            id: &meta.id,
            status: status.as_str(),
            finished: status.is_final(),
            runs_total: meta.counts.total,
            spec: &meta.spec,
            parts: &parts,
            stop: stop.as_ref(),
            geometry: &campaign.base.vehicle.geometry,
            against,
            gate: &gate,
            worst: WORST,
            worst_by: "rrmse_pos_pct",
            progress: &|_: &str| {},
            rare: rare.as_ref(),
            replay_dir: None,
        };
        let prepared = report::prepare(&request).map_err(report_error)?;
        report::render(&prepared, &[]).map_err(report_error)
    })
    .await
    .map_err(ApiError::internal)??;
    Ok(([(header::CONTENT_TYPE, HTML)], html).into_response())
}

/// A report that could not be made as its HTTP error, as `/compare` maps
/// the comparison's.
fn report_error(e: ReportError) -> ApiError {
    match e {
        ReportError::Compare(c) => crate::compare::compare_error(c),
        ReportError::Request(m) => ApiError::bad_request("bad_query", m),
        other => ApiError::internal(other),
    }
}

pub(crate) async fn index(State(app): State<Arc<AppState>>) -> Result<Response, ApiError> {
    let entries = app.registry.list()?;
    for e in &entries {
        app.refresh_for_status(e).await;
    }
    let views = entries
        .iter()
        .map(|e| app.view(e, false))
        .collect::<Result<Vec<_>, _>>()?;
    let live = entries.iter().any(|e| !e.status.is_final());
    Ok(([(header::CONTENT_TYPE, HTML)], index_page(&views, live)).into_response())
}

/// The campaigns' list as one small HTML page (no script).
fn index_page(views: &[Value], live: bool) -> String {
    let mut s = String::with_capacity(2048 + 512 * views.len());
    // An inline (empty) icon: without one, browsers ask for /favicon.ico.
    s.push_str("<!DOCTYPE html>\n<html lang=\"en\">\n<head>\n<meta charset=\"utf-8\">\n<link rel=\"icon\" href=\"data:,\">\n");
    if live {
        let _ = writeln!(s, "<meta http-equiv=\"refresh\" content=\"{REFRESH_S}\">");
    }
    s.push_str(
        "<title>Gauntlet campaigns</title>\n<style>\
body{font-family:system-ui,sans-serif;margin:2em;color:#222}\
table{border-collapse:collapse}th,td{padding:.3em .8em;border-bottom:1px solid #ddd;text-align:left}\
td.n{text-align:right;font-variant-numeric:tabular-nums}progress{width:10em}\
.failed{color:#b00}.muted{color:#777}\
</style>\n</head>\n<body>\n<h1>Gauntlet campaigns</h1>\n",
    );
    if views.is_empty() {
        s.push_str("<p>No campaign yet: submit one with <code>POST /v1/campaigns</code>.</p>\n");
    } else {
        s.push_str(
            "<table>\n<tr><th>campaign</th><th>id</th><th>status</th><th>progress</th><th>runs</th><th>failed</th><th></th></tr>\n",
        );
        for v in views {
            let text = |k: &str| v[k].as_str().unwrap_or("").to_string();
            let num = |k: &str| v[k].as_u64().unwrap_or(0);
            let (id, name, status) = (esc(&text("id")), esc(&text("name")), esc(&text("status")));
            let (done, total, failed) = (num("done"), num("total"), num("failed"));
            let mut state = status.clone();
            if let Some(d) = v["decided"].as_str() {
                let _ = write!(state, " (decided: {})", esc(d));
            }
            if let Some(err) = v["error"].as_str() {
                let _ = write!(state, " <span class=\"failed\">{}</span>", esc(err));
            }
            let eta = v["eta_s"]
                .as_f64()
                .filter(|_| v["status"] == "running")
                .map(|t| format!(" <span class=\"muted\">ETA {t:.0} s</span>"))
                .unwrap_or_default();
            let _ = writeln!(
                s,
                "<tr data-id=\"{id}\"><td>{name}</td><td><code>{id}</code></td><td>{state}</td>\
<td><progress max=\"{}\" value=\"{done}\">{done} of {total}</progress>{eta}</td>\
<td class=\"n\">{done} / {total}</td><td class=\"n\">{failed}</td>\
<td><a href=\"/v1/campaigns/{id}/report\">report</a> · <a href=\"/v1/campaigns/{id}\">JSON</a> · \
<a href=\"/v1/campaigns/{id}/results.parquet\">Parquet</a></td></tr>",
                total.max(1)
            );
        }
        s.push_str("</table>\n");
    }
    if live {
        let _ = writeln!(
            s,
            "<p class=\"muted\">This page reloads every {REFRESH_S} s while a campaign is queued or running.</p>"
        );
    }
    s.push_str("<p class=\"muted\">The API: <a href=\"/v1/openapi.json\">/v1/openapi.json</a>.</p>\n</body>\n</html>\n");
    s
}
