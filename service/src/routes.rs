//! The router and its handlers. Anything that reads many rows or flies a
//! flight runs off tokio's workers (`spawn_blocking`, and the simulation
//! pool for flights), so status queries stay prompt.

use std::collections::HashMap;
use std::path::{Path, PathBuf};
use std::sync::{Arc, Mutex};

use axum::body::Body;
use axum::extract::{DefaultBodyLimit, State};
use axum::http::{header, HeaderMap, HeaderValue, StatusCode};
use axum::response::{IntoResponse, Response};
use axum::routing::{get, post};
use axum::{Extension, Json, Router};
use gauntlet_campaign::flight::{fly_stored_run, Record};
use gauntlet_campaign::spec_file::{
    open_campaign, parse_spec as parse_spec_text, resolve_with, Resolved, ScenarioAccess,
    SpecError, SpecFormat, SpecText,
};
use gauntlet_campaign::timeseries_file::write_timeseries;
use gauntlet_engine::campaign::spec::CampaignSpec;
use gauntlet_engine::campaign::stopping::{Decision, StopRecord};
use serde::Deserialize;
use serde_json::{json, Value};

use crate::config::Backend;
use crate::errors::{ApiBody, ApiError, ApiPath, ApiQuery, BodyLimit};
use crate::metrics::Metrics;
use crate::object::ObjectData;
use crate::progress::ProgressView;
use crate::queue::{CancelOutcome, Scheduler};
use crate::registry::{Entry, Registry, Status};
use crate::stats::{campaign_stats, is_bad_column, StatsCache, StatsQuery};
use gauntlet_campaign::row::RunRow;
use gauntlet_campaign::rows::{concat_parts, row_json};
use gauntlet_campaign::shard::check_shardable;
use gauntlet_campaign::store::{CampaignDir, CampaignMeta};

/// Every route as (method, path template), as the router serves them; the
/// OpenAPI document must list exactly these (a test checks).
pub const ROUTES: &[(&str, &str)] = &[
    ("GET", "/"),
    ("GET", "/healthz"),
    ("GET", "/metrics"),
    ("GET", "/v1/openapi.json"),
    ("POST", "/v1/campaigns"),
    ("GET", "/v1/campaigns"),
    ("GET", "/v1/campaigns/{id}"),
    ("POST", "/v1/campaigns/{id}/cancel"),
    ("GET", "/v1/campaigns/{id}/stats"),
    ("GET", "/v1/campaigns/{id}/compare"),
    ("GET", "/v1/campaigns/{id}/report"),
    ("GET", "/v1/campaigns/{id}/runs"),
    ("GET", "/v1/campaigns/{id}/runs/{k}"),
    ("GET", "/v1/campaigns/{id}/runs/{k}/timeseries"),
    ("GET", "/v1/campaigns/{id}/results.parquet"),
];

/// Most rows one `/runs` page returns.
pub const MAX_LIMIT: usize = 1000;
const DEFAULT_LIMIT: usize = 100;

/// Everything the handlers share.
pub struct AppState {
    pub registry: Arc<Registry>,
    pub scheduler: Arc<Scheduler>,
    pub metrics: Arc<Metrics>,
    pub pool: Arc<rayon::ThreadPool>,
    pub stats: StatsCache,
    /// `<data>/campaigns`: one directory per campaign.
    pub campaigns_root: PathBuf,
    /// `<data>/tmp`: downloads being assembled.
    pub tmp_root: PathBuf,
    /// Where named scenarios resolve.
    pub scenarios: PathBuf,
    pub max_runs: u64,
    pub max_body_bytes: usize,
    /// The bearer token every endpoint but /healthz requires, if any.
    pub token: Option<String>,
    /// `campaign.json` of finished campaigns (never modified again) and the
    /// resolved specs of all (fixed at submission), so status queries read no file.
    finished_meta: Mutex<HashMap<String, Arc<CampaignMeta>>>,
    specs: Mutex<HashMap<String, Arc<Value>>>,
    /// With `--data s3://...`: the bucket; each campaign's `dir` is then
    /// its mirror, refreshed before it is read ([`Self::fresh_entry`]).
    object: Option<Arc<ObjectData>>,
}

impl AppState {
    #[allow(clippy::too_many_arguments)]
    pub fn new(
        registry: Arc<Registry>,
        scheduler: Arc<Scheduler>,
        metrics: Arc<Metrics>,
        pool: Arc<rayon::ThreadPool>,
        data: &Path,
        scenarios: PathBuf,
        max_runs: u64,
        max_body_bytes: usize,
        token: Option<String>,
    ) -> anyhow::Result<Self> {
        let campaigns_root = data.join("campaigns");
        let tmp_root = data.join("tmp");
        std::fs::create_dir_all(&campaigns_root)?;
        // Downloads a crash left half-assembled.
        let _ = std::fs::remove_dir_all(&tmp_root);
        std::fs::create_dir_all(&tmp_root)?;
        Ok(Self {
            registry,
            scheduler,
            metrics,
            pool,
            stats: StatsCache::default(),
            campaigns_root,
            tmp_root,
            scenarios,
            max_runs,
            max_body_bytes,
            token,
            finished_meta: Mutex::new(HashMap::new()),
            specs: Mutex::new(HashMap::new()),
            object: None,
        })
    }

    /// Campaigns live in `object`'s bucket (`data` given to [`Self::new`]
    /// is then `--state`, holding their mirrors).
    pub fn with_object(mut self, object: Option<Arc<ObjectData>>) -> Self {
        self.object = object;
        self
    }

    /// The entry `id`, its mirror brought up to date from the bucket first
    /// when campaigns live in one (what every endpoint reading runs uses).
    pub(crate) async fn fresh_entry(&self, id: &str) -> Result<Entry, ApiError> {
        let e = self.entry(id)?;
        self.refresh(&e).await?;
        Ok(e)
    }

    /// Brings `e`'s mirror up to date (a listing plus the new parts), off
    /// tokio's workers; nothing with local data or a settled mirror.
    async fn refresh(&self, e: &Entry) -> Result<(), ApiError> {
        let Some(object) = self.object.clone() else {
            return Ok(());
        };
        if object.is_settled(&e.id) {
            return Ok(());
        }
        let e = e.clone();
        tokio::task::spawn_blocking(move || object.refresh(&e))
            .await
            .map_err(ApiError::internal)??;
        Ok(())
    }

    /// For a status: the mirror is read only when neither this process's
    /// live progress nor the submission's copy answers (a queued campaign's
    /// `campaign.json` is the one written at submission). A bucket that
    /// does not answer leaves the mirror as last refreshed.
    pub(crate) async fn refresh_for_status(&self, e: &Entry) {
        if e.status == Status::Queued || self.scheduler.progress(&e.id).is_some() {
            return;
        }
        if let Err(err) = self.refresh(e).await {
            eprintln!(
                "gauntlet serve: campaign {}: refreshing its mirror: {}",
                e.id, err.message
            );
        }
    }

    pub(crate) fn entry(&self, id: &str) -> Result<Entry, ApiError> {
        self.registry
            .get(id)?
            .ok_or_else(|| ApiError::not_found(format!("no campaign with id `{id}`")))
    }

    /// The campaign's `campaign.json` (cached once the campaign is final).
    pub(crate) fn meta(&self, e: &Entry) -> Result<Arc<CampaignMeta>, ApiError> {
        if let Some(m) = lock(&self.finished_meta).get(&e.id) {
            return Ok(m.clone());
        }
        let (_, meta) = CampaignDir::open(&e.dir)?;
        let meta = Arc::new(meta);
        if e.status.is_final() {
            lock(&self.finished_meta).insert(e.id.clone(), meta.clone());
        }
        Ok(meta)
    }

    fn progress(&self, e: &Entry) -> Result<ProgressView, ApiError> {
        if let Some(p) = self.scheduler.progress(&e.id) {
            return Ok(p.view());
        }
        let c = self.meta(e)?.counts;
        Ok(ProgressView {
            done: c.done,
            total: c.total,
            failed: c.failed,
            runs_per_s: None,
            eta_s: (c.done == c.total).then_some(0.0),
        })
    }

    fn spec(&self, e: &Entry) -> Result<Arc<Value>, ApiError> {
        if let Some(s) = lock(&self.specs).get(&e.id) {
            return Ok(s.clone());
        }
        let meta = self.meta(e)?;
        let spec = Arc::new(json!({ "spec": meta.spec, "scenario_source": meta.scenario_source }));
        lock(&self.specs).insert(e.id.clone(), spec.clone());
        Ok(spec)
    }

    /// A `[stop]` campaign's record: the live one while this process flies
    /// it, `campaign.json`'s otherwise. None without `[stop]` (known from
    /// the cached spec, so a running campaign's status still reads no file).
    pub(crate) fn stop_record(&self, e: &Entry) -> Result<Option<StopRecord>, ApiError> {
        if matches!(self.spec(e)?["spec"].get("stop"), None | Some(Value::Null)) {
            return Ok(None);
        }
        if let Some(r) = self.scheduler.progress(&e.id).and_then(|p| p.stop_record()) {
            return Ok(Some(r));
        }
        Ok(self.meta(e)?.stop.clone())
    }

    /// A campaign as the API shows it. A directory that cannot be read
    /// (removed by hand, disk trouble) does not hide the campaign from the
    /// list: its counts are then the registry's and `error` says why.
    pub(crate) fn view(&self, e: &Entry, with_spec: bool) -> Result<Value, ApiError> {
        let (p, unreadable) = match self.progress(e) {
            Ok(p) => (p, None),
            Err(err) => (
                ProgressView {
                    done: 0,
                    total: e.runs,
                    failed: 0,
                    runs_per_s: None,
                    eta_s: None,
                },
                Some(err.message),
            ),
        };
        let stop = if unreadable.is_none() {
            self.stop_record(e).ok().flatten()
        } else {
            None
        };
        // Decided: runs past N are not flown, so nothing is left to wait for.
        let decided_n = stop
            .as_ref()
            .filter(|r| r.decision != Decision::Undecided)
            .map(|r| r.n);
        let mut v = json!({
            "id": e.id,
            "name": e.name,
            "status": e.status,
            "done": p.done,
            "total": p.total,
            "failed": p.failed,
            "runs_per_s": p.runs_per_s,
            "eta_s": if decided_n.is_some() { Some(0.0) } else { p.eta_s },
            "decided": stop.as_ref().map(|r| r.decision),
            "decided_n": decided_n,
            "submitted_at": e.submitted_at,
            "started_at": e.started_at,
            "finished_at": e.finished_at,
            "error": e.error.clone().or(unreadable.clone()),
            "cancel_requested": e.cancel_requested,
            "slurm_jobs": e.slurm_jobs,
            "links": links(&e.id),
        });
        if with_spec && unreadable.is_none() {
            let s = self.spec(e)?;
            v["spec"] = s["spec"].clone();
            v["scenario_source"] = s["scenario_source"].clone();
        }
        Ok(v)
    }
}

fn lock<T>(m: &Mutex<T>) -> std::sync::MutexGuard<'_, T> {
    m.lock().unwrap_or_else(|p| p.into_inner())
}

fn links(id: &str) -> Value {
    let base = format!("/v1/campaigns/{id}");
    json!({
        "self": base,
        "cancel": format!("{base}/cancel"),
        "stats": format!("{base}/stats"),
        "runs": format!("{base}/runs"),
        "results": format!("{base}/results.parquet"),
    })
}

/// The router over `app` (see [`crate::app`]).
pub fn router(app: Arc<AppState>) -> Router {
    let token = app.token.clone();
    let limit = app.max_body_bytes;
    Router::new()
        .route("/", get(crate::report::index))
        .route("/healthz", get(healthz))
        .route("/metrics", get(metrics))
        .route("/v1/openapi.json", get(openapi))
        .route("/v1/campaigns", post(submit).get(list))
        .route("/v1/campaigns/{id}", get(show))
        .route("/v1/campaigns/{id}/cancel", post(cancel))
        .route("/v1/campaigns/{id}/stats", get(stats))
        .route("/v1/campaigns/{id}/compare", get(crate::compare::compare))
        .route("/v1/campaigns/{id}/report", get(crate::report::report))
        .route("/v1/campaigns/{id}/runs", get(runs))
        .route("/v1/campaigns/{id}/runs/{k}", get(run))
        .route("/v1/campaigns/{id}/runs/{k}/timeseries", get(timeseries))
        .route("/v1/campaigns/{id}/results.parquet", get(results))
        .fallback(no_route)
        .method_not_allowed_fallback(wrong_method)
        .layer(DefaultBodyLimit::max(limit))
        .layer(Extension(BodyLimit(limit)))
        .layer(axum::middleware::from_fn_with_state(
            Arc::new(token),
            super::auth::require_token,
        ))
        .with_state(app)
}

async fn no_route() -> ApiError {
    ApiError::not_found("no such endpoint; the API is described at /v1/openapi.json")
}

async fn wrong_method() -> ApiError {
    ApiError::new(
        StatusCode::METHOD_NOT_ALLOWED,
        "method_not_allowed",
        "this endpoint does not take that method; see /v1/openapi.json",
    )
}

async fn healthz() -> Json<Value> {
    Json(json!({ "status": "ok" }))
}

async fn metrics(State(app): State<Arc<AppState>>) -> Result<Response, ApiError> {
    let text = app.metrics.render(&app.registry)?;
    Ok((
        [(
            header::CONTENT_TYPE,
            "application/openmetrics-text; version=1.0.0; charset=utf-8",
        )],
        text,
    )
        .into_response())
}

async fn openapi() -> Response {
    (
        [(header::CONTENT_TYPE, "application/json")],
        super::openapi::DOCUMENT,
    )
        .into_response()
}

/// How a body is read, from its `Content-Type`.
fn format_of(headers: &HeaderMap) -> Result<SpecFormat, ApiError> {
    let ct = headers
        .get(header::CONTENT_TYPE)
        .map(|v| v.to_str().unwrap_or("?"))
        .unwrap_or("");
    let essence = ct
        .split(';')
        .next()
        .unwrap_or("")
        .trim()
        .to_ascii_lowercase();
    match essence.as_str() {
        "application/json" => Ok(SpecFormat::Json),
        // curl's `--data-binary @spec.toml` sends its default form type (or
        // none): read as TOML, so the README's one-liner just works.
        "application/toml" | "text/toml" | "application/x-toml" | ""
        | "application/x-www-form-urlencoded" => Ok(SpecFormat::Toml),
        other => Err(ApiError::new(
            StatusCode::UNSUPPORTED_MEDIA_TYPE,
            "unsupported_media_type",
            format!("Content-Type `{other}` is not accepted: send the spec as application/json or application/toml"),
        )),
    }
}

/// Parses the spec: 400 when the text is not JSON/TOML at all, 422 when it
/// is but does not make a spec (unknown field, wrong type, missing field).
fn parse_spec(format: SpecFormat, body: &[u8]) -> Result<(CampaignSpec, SpecText), ApiError> {
    let text = std::str::from_utf8(body).map_err(|e| {
        ApiError::bad_request("invalid_toml", format!("the body is not UTF-8 text: {e}"))
    })?;
    let spec = parse_spec_text(text, format).map_err(spec_error)?;
    Ok((
        spec,
        SpecText {
            text: text.to_string(),
            format,
        },
    ))
}

/// A refused spec as its HTTP error: 400 for text that does not parse, 422
/// for a spec that is not valid.
fn spec_error(e: SpecError) -> ApiError {
    match &e {
        SpecError::Syntax { format, .. } => ApiError::bad_request(
            match format {
                SpecFormat::Json => "invalid_json",
                SpecFormat::Toml => "invalid_toml",
            },
            e.to_string(),
        ),
        SpecError::Invalid { .. } => ApiError::unprocessable("invalid_spec", e.to_string()),
        SpecError::Unreadable { .. } => ApiError::internal(e.to_string()),
    }
}

/// `name` as an id-safe prefix: lowercase letters, digits and dashes.
fn slug(name: &str) -> String {
    let s: String = name
        .chars()
        .map(|c| {
            if c.is_ascii_alphanumeric() {
                c.to_ascii_lowercase()
            } else {
                '-'
            }
        })
        .collect();
    let s = s.trim_matches('-');
    let s: String = s.chars().take(40).collect();
    if s.is_empty() {
        "campaign".into()
    } else {
        s
    }
}

async fn submit(
    State(app): State<Arc<AppState>>,
    headers: HeaderMap,
    ApiBody(body): ApiBody,
) -> Result<Response, ApiError> {
    let format = format_of(&headers)?;
    let (spec, text) = parse_spec(format, &body)?;
    if spec.runs > app.max_runs {
        return Err(ApiError::unprocessable(
            "too_many_runs",
            format!(
                "runs: {} is over this server's limit of {} runs per campaign (--max-runs)",
                spec.runs, app.max_runs
            ),
        ));
    }
    let a = app.clone();
    // Resolving reads scenario files and builds the sampling plan.
    let entry = tokio::task::spawn_blocking(move || create(&a, spec, &text))
        .await
        .map_err(ApiError::internal)??;
    app.scheduler.notify();
    let view = app.view(&entry, false)?;
    let mut r = (
        StatusCode::ACCEPTED,
        Json(json!({
            "id": entry.id, "status": entry.status, "runs": entry.runs, "links": view["links"],
        })),
    )
        .into_response();
    if let Ok(v) = HeaderValue::from_str(&format!("/v1/campaigns/{}", entry.id)) {
        r.headers_mut().insert(header::LOCATION, v);
    }
    Ok(r)
}

/// Validates the spec, creates its directory and queues it.
fn create(app: &AppState, spec: CampaignSpec, text: &SpecText) -> Result<Entry, ApiError> {
    let Resolved {
        campaign,
        scenario_source: source,
    } = resolve_with(spec, &app.scenarios, ScenarioAccess::Confined)
        .map_err(|e| text.locate(e))
        .map_err(spec_error)?;
    if app.object.is_some() {
        check_shardable(&campaign.spec).map_err(|e| {
            ApiError::unprocessable(
                "invalid_spec",
                format!(
                    "this server keeps campaigns in object storage (--data s3://...), one part per \
                     block of {} runs: {e:#}",
                    gauntlet_campaign::shard::BLOCK
                ),
            )
        })?;
    }
    // The Slurm backend shards every campaign it submits.
    let layout = match app.scheduler.backend() {
        Backend::Local => None,
        Backend::Slurm(cfg) => {
            check_shardable(&campaign.spec).map_err(|e| {
                ApiError::unprocessable(
                    "invalid_spec",
                    format!("this server flies campaigns as Slurm arrays (--backend slurm): {e:#}"),
                )
            })?;
            Some(crate::slurm::layout(cfg, &campaign)?)
        }
    };
    let name = campaign.spec.name.clone();
    for _ in 0..8 {
        let id = format!("{}-{:08x}", slug(&name), rand::random::<u32>());
        let dir = app.campaigns_root.join(&id);
        if dir.exists() {
            continue;
        }
        let meta = CampaignMeta::fresh(id.clone(), &campaign, source.clone(), Status::Queued);
        // The directory first: a registry row always has its directory
        // (in the bucket, and its mirror).
        match (&app.object, &layout) {
            (Some(object), _) => {
                if !object.create(&dir, meta)? {
                    continue;
                }
            }
            (None, None) => {
                CampaignDir::create(&dir, &meta)?;
            }
            (None, Some(l)) => crate::slurm::create_dir(&dir, meta, l)?,
        }
        if app.registry.insert(&id, &name, campaign.spec.runs, &dir)? {
            return app.entry(&id);
        }
    }
    Err(ApiError::internal("could not find a free campaign id"))
}

async fn list(State(app): State<Arc<AppState>>) -> Result<Json<Value>, ApiError> {
    let entries = app.registry.list()?;
    for e in &entries {
        app.refresh_for_status(e).await;
    }
    let views = entries
        .iter()
        .map(|e| app.view(e, false))
        .collect::<Result<Vec<_>, _>>()?;
    Ok(Json(json!({ "campaigns": views })))
}

async fn show(
    State(app): State<Arc<AppState>>,
    ApiPath(id): ApiPath<String>,
) -> Result<Json<Value>, ApiError> {
    let e = app.entry(&id)?;
    app.refresh_for_status(&e).await;
    Ok(Json(app.view(&e, true)?))
}

async fn cancel(
    State(app): State<Arc<AppState>>,
    ApiPath(id): ApiPath<String>,
) -> Result<Response, ApiError> {
    match app.scheduler.cancel(&id)? {
        CancelOutcome::NotFound => Err(ApiError::not_found(format!("no campaign with id `{id}`"))),
        CancelOutcome::AlreadyFinal(s) => Err(ApiError::conflict(format!(
            "campaign `{id}` is already {}: there is nothing to cancel (its runs stay queryable)",
            s.as_str()
        ))),
        CancelOutcome::Cancelled => Ok((
            StatusCode::OK,
            Json(json!({ "id": id, "status": Status::Cancelled })),
        )
            .into_response()),
        CancelOutcome::Stopping => {
            // A Slurm campaign's runs in flight are killed, not written.
            let on_slurm = app
                .registry
                .get(&id)?
                .is_some_and(|e| !e.slurm_jobs.is_empty());
            let message = if on_slurm {
                "scancel sent to its Slurm arrays; it becomes `cancelled` once no task is left in squeue (the recorded runs stay)"
            } else if app.object.is_some() {
                "stopping once the block of runs in flight (at most 128) is written to the bucket; it becomes `cancelled` then"
            } else {
                "stopping after the runs in flight; it becomes `cancelled` when they are written"
            };
            Ok((
                StatusCode::ACCEPTED,
                Json(json!({
                    "id": id, "status": Status::Running, "cancel_requested": true,
                    "message": message,
                })),
            )
                .into_response())
        }
    }
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct StatsParams {
    by: Option<String>,
    /// Comma-separated metric columns.
    metrics: Option<String>,
    clopper_pearson: Option<bool>,
}

async fn stats(
    State(app): State<Arc<AppState>>,
    ApiPath(id): ApiPath<String>,
    ApiQuery(q): ApiQuery<StatsParams>,
) -> Result<Json<Value>, ApiError> {
    let e = app.fresh_entry(&id).await?;
    if app.meta(&e)?.spec.rare_event.is_some() {
        return rare_stats(&app, &e, &q).await;
    }
    let metrics = match q.metrics.as_deref() {
        None => None,
        Some(m) => {
            let list: Vec<String> = m
                .split(',')
                .map(str::trim)
                .filter(|s| !s.is_empty())
                .map(String::from)
                .collect();
            if list.is_empty() {
                return Err(ApiError::bad_request(
                    "bad_query",
                    "metrics: give one or more column names separated by commas, or leave it out for the defaults",
                ));
            }
            Some(list)
        }
    };
    let query = StatsQuery {
        by: q.by.filter(|b| !b.is_empty()),
        metrics,
        clopper_pearson: q.clopper_pearson.unwrap_or(false),
    };
    // Parts first, then progress: a run is counted in the progress before
    // its row reaches a part, so `runs` ≤ `done` in the answer.
    let parts = CampaignDir::at(&e.dir).parts()?;
    let progress = app.progress(&e)?;
    let computed = match app.stats.get(&id, &query, &parts) {
        Some(s) => s,
        None => {
            let (p, qq) = (parts.clone(), query.clone());
            let s = tokio::task::spawn_blocking(move || campaign_stats(&p, &qq))
                .await
                .map_err(ApiError::internal)?
                .map_err(|err| {
                    if is_bad_column(&err) {
                        ApiError::bad_request("unknown_column", err.to_string())
                    } else {
                        ApiError::internal(err)
                    }
                })?;
            let s = Arc::new(s);
            app.stats.put(&id, &query, parts, s.clone());
            s
        }
    };
    let mut v = serde_json::to_value(&*computed).map_err(ApiError::internal)?;
    v["campaign"] = json!(id);
    v["status"] = json!(e.status);
    v["done"] = json!(progress.done);
    v["total"] = json!(progress.total);
    Ok(Json(v))
}

/// `/stats` of a `[rare_event]` campaign: its estimator's p_fail with CoV
/// and interval, by stratum and level, replayed from the parts — never the
/// failure fraction of its runs, which the estimator draws towards failure.
async fn rare_stats(app: &AppState, e: &Entry, q: &StatsParams) -> Result<Json<Value>, ApiError> {
    if q.by.as_deref().is_some_and(|b| !b.is_empty()) || q.clopper_pearson == Some(true) {
        return Err(ApiError::bad_request(
            "bad_query",
            "by, clopper_pearson: a [rare_event] campaign's runs are drawn adaptively by its \
             estimator, so grouped or binomial rates over them are not failure probabilities; \
             its statistics are the estimate by fault stratum (leave both out)",
        ));
    }
    let progress = app.progress(e)?;
    let dir = e.dir.clone();
    let report =
        tokio::task::spawn_blocking(move || gauntlet_campaign::rare_run::report_of_campaign(&dir))
            .await
            .map_err(ApiError::internal)?
            .map_err(ApiError::internal)?;
    Ok(Json(json!({
        "campaign": e.id, "status": e.status,
        "done": progress.done, "total": progress.total,
        "rare_event": report,
    })))
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RunsParams {
    success: Option<bool>,
    offset: Option<usize>,
    limit: Option<usize>,
}

async fn runs(
    State(app): State<Arc<AppState>>,
    ApiPath(id): ApiPath<String>,
    ApiQuery(q): ApiQuery<RunsParams>,
) -> Result<Json<Value>, ApiError> {
    let e = app.fresh_entry(&id).await?;
    let limit = q.limit.unwrap_or(DEFAULT_LIMIT);
    if !(1..=MAX_LIMIT).contains(&limit) {
        return Err(ApiError::bad_request(
            "bad_query",
            format!("limit: {limit} is out of range; allowed 1 to {MAX_LIMIT}"),
        ));
    }
    let offset = q.offset.unwrap_or(0);
    let (dir, success) = (e.dir.clone(), q.success);
    let (matching, rows) = tokio::task::spawn_blocking(move || {
        gauntlet_campaign::rows::page(&CampaignDir::at(&dir).parts()?, success, offset, limit)
    })
    .await
    .map_err(ApiError::internal)??;
    let page: Vec<Value> = rows.iter().map(row_json).collect();
    Ok(Json(json!({
        "campaign": id,
        "matching": matching,
        "offset": offset,
        "limit": limit,
        "rows": page,
    })))
}

/// Checks that `k` is a run of the campaign (404 otherwise).
fn check_run(app: &AppState, e: &Entry, k: u64) -> Result<(), ApiError> {
    let total = app.meta(e)?.counts.total;
    if k >= total {
        return Err(ApiError::not_found(format!(
            "campaign `{}` has runs 0 to {}; there is no run {k}",
            e.id,
            total - 1
        )));
    }
    Ok(())
}

async fn run(
    State(app): State<Arc<AppState>>,
    ApiPath((id, k)): ApiPath<(String, u64)>,
) -> Result<Json<Value>, ApiError> {
    let e = app.fresh_entry(&id).await?;
    check_run(&app, &e, k)?;
    let dir = e.dir.clone();
    // The run index column alone finds the part; only that part is decoded.
    let row = tokio::task::spawn_blocking(move || -> anyhow::Result<Option<RunRow>> {
        CampaignDir::at(&dir).row(k)
    })
    .await
    .map_err(ApiError::internal)??;
    match row {
        Some(r) => Ok(Json(row_json(&r))),
        None => Err(ApiError::not_found(format!(
            "run {k} of campaign `{id}` is not recorded yet"
        ))),
    }
}

/// A unique file name under the server's temporary directory.
fn tmp_file(app: &AppState, what: &str) -> PathBuf {
    app.tmp_root
        .join(format!("{what}-{:016x}.parquet", rand::random::<u64>()))
}

/// The bytes of a file written by `write`, streamed, the file removed
/// first (an open file stays readable once unlinked).
async fn stream_file(path: PathBuf, filename: String) -> Result<Response, ApiError> {
    let file = tokio::fs::File::open(&path)
        .await
        .map_err(|e| ApiError::internal(format!("opening {}: {e}", path.display())))?;
    let len = file.metadata().await.map(|m| m.len()).ok();
    let _ = tokio::fs::remove_file(&path).await;
    let body = Body::from_stream(tokio_util::io::ReaderStream::new(file));
    let mut r = Response::new(body);
    let h = r.headers_mut();
    h.insert(
        header::CONTENT_TYPE,
        HeaderValue::from_static("application/vnd.apache.parquet"),
    );
    if let Some(len) = len {
        h.insert(header::CONTENT_LENGTH, HeaderValue::from(len));
    }
    if let Ok(v) = HeaderValue::from_str(&format!("attachment; filename=\"{filename}\"")) {
        h.insert(header::CONTENT_DISPOSITION, v);
    }
    Ok(r)
}

async fn timeseries(
    State(app): State<Arc<AppState>>,
    ApiPath((id, k)): ApiPath<(String, u64)>,
) -> Result<Response, ApiError> {
    let e = app.fresh_entry(&id).await?;
    check_run(&app, &e, k)?;
    let out = tmp_file(&app, &format!("{id}-run-{k}"));
    let (pool, dir, o) = (app.pool.clone(), e.dir.clone(), out.clone());
    tokio::task::spawn_blocking(move || {
        // On the simulation pool, like the campaign's own runs.
        pool.install(|| -> anyhow::Result<()> {
            let (d, _, campaign) = open_campaign(&dir)?;
            let flight = fly_stored_run(&campaign, &d, k, Record::Timeseries)?;
            let ts = flight.timeseries.expect("recorded");
            write_timeseries(&ts, &o)
        })
    })
    .await
    .map_err(ApiError::internal)??;
    stream_file(out, format!("{id}-run-{k}-timeseries.parquet")).await
}

async fn results(
    State(app): State<Arc<AppState>>,
    ApiPath(id): ApiPath<String>,
) -> Result<Response, ApiError> {
    let e = app.fresh_entry(&id).await?;
    let out = tmp_file(&app, &id);
    let (dir, o) = (e.dir.clone(), out.clone());
    tokio::task::spawn_blocking(move || concat_parts(&CampaignDir::at(&dir).parts()?, &o))
        .await
        .map_err(ApiError::internal)??;
    stream_file(out, format!("{id}.parquet")).await
}
