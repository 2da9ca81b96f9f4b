//! `gauntlet campaign ...`: run, resume, replay and summarise Monte Carlo campaigns.

use std::io::IsTerminal;
use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;

use anyhow::{bail, Context};
use clap::{Args, Subcommand};
use gauntlet_campaign::flight::{fly_plan as fly_plan_recording, stored_plan, Record};
use gauntlet_campaign::runner::{fly_plan, run_missing, Progress};
use gauntlet_campaign::spec_file::{open_campaign, Resolved, SpecText};
use gauntlet_campaign::store::{now_unix_s, CampaignDir, CampaignMeta, CampaignStatus};
use gauntlet_campaign::timeseries_file::write_timeseries;
use gauntlet_engine::campaign::spec::Campaign;
use gauntlet_engine::campaign::stopping::StopRecord;
use gauntlet_remote::{readable_dir, Location, RemoteCampaign};
use gauntlet_reports::report::format;
use gauntlet_reports::{campaign_stats, GroupStats, StatsQuery, DEFAULT_METRICS};
use serde_json::{json, Value};

#[derive(Debug, Subcommand)]
pub enum CampaignCommand {
    /// Run a campaign spec (TOML or JSON) into a new directory.
    Run(RunArgs),
    /// Run exactly the runs a campaign directory is missing (after a crash, kill -9 or Ctrl-C).
    Resume(ResumeArgs),
    /// Re-fly one run of a campaign; its report equals the stored row bit for bit.
    Replay(ReplayArgs),
    /// Success rate, barrier-violation rates and metric quantiles, optionally grouped.
    Summary(SummaryArgs),
    /// Which dispersions matter: first-order (and, for a Saltelli design, total-order) sensitivity indices of the failure indicator or a metric, with bootstrap intervals.
    Sensitivity(super::sensitivity::SensitivityArgs),
    /// The Parquet columns of a campaign's runs, as a Markdown table.
    Schema,
    /// Fly one shard k of K of a campaign into a directory the other shards share (Slurm job arrays, Kubernetes Indexed Jobs).
    Shard(super::shard::ShardArgs),
    /// Runs recorded and missing, per shard; duplicates; which shards to resubmit.
    Status(super::shard::StatusArgs),
}

#[derive(Debug, Args)]
pub struct RunArgs {
    /// The campaign spec (`.json` is read as JSON, anything else as TOML).
    spec: PathBuf,
    /// The campaign directory to create (default: runs/<name>-<UTC time>),
    /// or `s3://bucket/prefix` (flown as one shard straight into the bucket).
    #[arg(long)]
    out: Option<PathBuf>,
    /// Simulation threads (default: all cores).
    #[arg(long)]
    threads: Option<usize>,
    /// Where named scenarios (`scenario = "paper/s3"`) are looked up.
    #[arg(long, default_value = "campaigns")]
    campaigns: PathBuf,
    /// Print the final campaign.json as JSON.
    #[arg(long)]
    json: bool,
}

#[derive(Debug, Args)]
pub struct ResumeArgs {
    /// The campaign directory, or `s3://bucket/prefix`.
    dir: PathBuf,
    /// Simulation threads (default: all cores).
    #[arg(long)]
    threads: Option<usize>,
    /// Print the final campaign.json as JSON.
    #[arg(long)]
    json: bool,
}

#[derive(Debug, Args)]
pub struct ReplayArgs {
    /// The campaign directory, or `s3://bucket/prefix`.
    dir: PathBuf,
    /// The run index.
    #[arg(long)]
    run: u64,
    /// Write the run's time series here (Parquet).
    #[arg(long)]
    timeseries: Option<PathBuf>,
    /// One JSON object: the re-flown report and whether it equals the stored row.
    #[arg(long)]
    json: bool,
}

#[derive(Debug, Args)]
pub struct SummaryArgs {
    /// The campaign directory, or `s3://bucket/prefix`.
    dir: PathBuf,
    /// Group by this column (e.g. fault_count, variant, outcome, or a sampled parameter).
    #[arg(long)]
    by: Option<String>,
    /// Add Clopper–Pearson intervals next to Wilson's.
    #[arg(long)]
    clopper_pearson: bool,
    /// One JSON object.
    #[arg(long)]
    json: bool,
}

pub fn run(cmd: CampaignCommand) -> anyhow::Result<()> {
    match cmd {
        CampaignCommand::Run(a) => run_new(a),
        CampaignCommand::Resume(a) => resume(a),
        CampaignCommand::Replay(a) => replay(a),
        CampaignCommand::Summary(a) => summary(a),
        CampaignCommand::Sensitivity(a) => super::sensitivity::run(a),
        CampaignCommand::Shard(a) => super::shard::shard(a),
        CampaignCommand::Status(a) => super::shard::status(a),
        CampaignCommand::Schema => {
            print!("{}", gauntlet_engine::campaign::schema::markdown_table());
            Ok(())
        }
    }
}

pub(super) fn threads(requested: Option<usize>) -> anyhow::Result<usize> {
    match requested {
        Some(0) => bail!("--threads must be at least 1"),
        Some(n) => Ok(n),
        None => Ok(gauntlet_campaign::pool::all_cores()),
    }
}

/// A progress bar on a terminal, plain lines otherwise.
pub(super) struct Reporter {
    bar: Option<indicatif::ProgressBar>,
    total: u64,
    started: std::time::Instant,
}

impl Reporter {
    /// Ends the progress bar (plain lines need no end).
    pub(super) fn finish(&self) {
        if let Some(bar) = &self.bar {
            bar.finish();
        }
    }

    pub(super) fn new(total: u64, done: u64) -> Self {
        let bar = std::io::stderr().is_terminal().then(|| {
            let bar = indicatif::ProgressBar::new(total);
            bar.set_style(
                indicatif::ProgressStyle::with_template(
                    "{bar:40} {pos}/{len} runs  {per_sec}  ETA {eta}  {msg}",
                )
                .expect("a valid template"),
            );
            bar.set_position(done);
            bar
        });
        Self {
            bar,
            total,
            started: std::time::Instant::now(),
        }
    }
}

impl Progress for Reporter {
    fn tick(&self, done: u64, failed: u64) {
        match &self.bar {
            Some(bar) => {
                bar.set_position(done);
                bar.set_message(format!("{failed} failed"));
            }
            None => {
                if done % 10 == 0 || done == self.total {
                    let rate = done as f64 / self.started.elapsed().as_secs_f64().max(1e-9);
                    eprintln!(
                        "{done}/{} runs, {failed} failed, {rate:.2} runs/s",
                        self.total
                    );
                }
            }
        }
    }
}

pub(super) fn cancel_flag() -> Arc<AtomicBool> {
    let flag = Arc::new(AtomicBool::new(false));
    let f = flag.clone();
    // Ctrl-C: stop starting runs, write what has finished, leave the rest to `resume`.
    let _ = ctrlc::set_handler(move || f.store(true, Ordering::SeqCst));
    flag
}

/// Prints the campaign's final line (or its `campaign.json`); `place` is
/// where it is (a directory, or its `s3://` address).
fn finish(place: &str, meta: &CampaignMeta, json: bool) -> anyhow::Result<()> {
    if json {
        println!("{}", serde_json::to_string_pretty(meta)?);
    } else if meta.spec.rare_event.is_some() {
        // Its runs are steered towards failure: a count of failures among
        // them would read as a rate. The estimate follows (summary).
        println!(
            "campaign {} {}: {} runs flown (budget {}) — {}",
            meta.id, meta.status, meta.counts.done, meta.counts.total, place
        );
    } else {
        println!(
            "campaign {} {}: {}/{} runs, {} failed{} — {}",
            meta.id,
            meta.status,
            meta.counts.done,
            meta.counts.total,
            meta.counts.failed,
            meta.stop
                .as_ref()
                .map(|r| format!("; [stop] {}", decision_text(r, meta.status)))
                .unwrap_or_default(),
            place
        );
    }
    Ok(())
}

fn place_of(dir: &CampaignDir) -> String {
    dir.root().display().to_string()
}

/// A campaign's id: its directory's name.
pub(super) fn campaign_id(out: &std::path::Path) -> String {
    out.file_name()
        .and_then(|s| s.to_str())
        .unwrap_or("campaign")
        .to_string()
}

fn run_new(a: RunArgs) -> anyhow::Result<()> {
    let n = threads(a.threads)?;
    let Resolved {
        campaign,
        scenario_source: source,
    } = SpecText::read(&a.spec)
        .and_then(|t| t.campaign(&a.campaigns))
        .with_context(|| format!("in campaign spec {}", a.spec.display()))?;
    let out = a.out.clone().unwrap_or_else(|| {
        PathBuf::from("runs").join(format!("{}-{}", campaign.spec.name, now_unix_s()))
    });
    if let Location::Object(url) = Location::parse(&out)? {
        return run_into_bucket(&url, &campaign, source, n, a.json);
    }
    let meta = CampaignMeta::fresh(
        campaign_id(&out),
        &campaign,
        source,
        CampaignStatus::Running,
    );
    let dir = CampaignDir::create(&out, &meta)?;
    let meta = fly_missing(&dir, meta, &campaign, n)?;
    finish(&place_of(&dir), &meta, a.json)?;
    if !a.json && meta.counts.done > 0 {
        summary(SummaryArgs {
            dir: dir.root().to_path_buf(),
            by: None,
            clopper_pearson: false,
            json: false,
        })?;
    }
    Ok(())
}

/// `campaign run --out s3://...`: the campaign flown as its one shard, each
/// part PUT into the bucket when whole (so `resume` and more shards work
/// on it as on any sharded campaign).
fn run_into_bucket(
    url: &gauntlet_remote::ObjectUrl,
    campaign: &Campaign,
    source: String,
    threads: usize,
    json: bool,
) -> anyhow::Result<()> {
    if campaign.spec.rare_event.is_some() {
        bail!(
            "{url}: a [rare_event] campaign cannot be written to object storage (its parts \
             there are shards' blocks, and its rounds are drawn one after another); fly it \
             into a local directory"
        );
    }
    if campaign.spec.stop.is_some() {
        bail!(
            "{url}: a campaign with a [stop] rule cannot be written to object storage (its \
             parts are shards' blocks, and the rule decides on runs as they are recorded); \
             fly it into a local directory"
        );
    }
    let remote = RemoteCampaign::connect(url)?;
    if remote.read_meta()?.is_some() {
        bail!(
            "{url} already holds a campaign; resume it with `gauntlet campaign resume {url}`, \
             or choose another --out"
        );
    }
    let shard = gauntlet_campaign::shard::Shard { index: 0, count: 1 };
    let fresh = CampaignMeta::fresh(url.campaign_id(), campaign, source, CampaignStatus::Running);
    let meta = remote.create_or_join(fresh, &super::shard::layout(campaign, 1)?)?;
    super::shard::fly(&remote, &meta, campaign, shard, threads)?;
    let (dir, meta) = remote.mirror()?;
    finish(&url.to_string(), &meta, json)?;
    if !json && meta.counts.done > 0 {
        summary(SummaryArgs {
            dir: dir.root().to_path_buf(),
            by: None,
            clopper_pearson: false,
            json: false,
        })?;
    }
    Ok(())
}

fn resume(a: ResumeArgs) -> anyhow::Result<()> {
    let n = threads(a.threads)?;
    if let Location::Object(url) = Location::parse(&a.dir)? {
        // In a bucket: always sharded; the mirror gives the spec, the
        // blocks go straight to the bucket.
        let remote = RemoteCampaign::connect(&url)?;
        let (mirror, _) = remote.mirror()?;
        let (_, meta, campaign) = open_campaign(mirror.root())?;
        if meta.status != CampaignStatus::Completed {
            super::shard::resume_sharded(&remote, &meta, &campaign, n)?;
        }
        return finish(&url.to_string(), &remote.open()?, a.json);
    }
    let (dir, meta, campaign) = open_campaign(&a.dir)?;
    if meta.search.is_some() {
        bail!(
            "{}: a `gauntlet search` directory, not a campaign to resume; run the search again \
             into a new --out",
            a.dir.display()
        );
    }
    if meta.status == CampaignStatus::Completed {
        // A finished campaign directory is never modified.
        return finish(&place_of(&dir), &meta, a.json);
    }
    if meta.shards.is_some() {
        // Flown as shards: fill every shard's missing blocks under the
        // shards' own part names, then report what the directory holds.
        super::shard::resume_sharded(&dir, &meta, &campaign, n)?;
        let (dir, meta, _) = open_campaign(&a.dir)?;
        return finish(&place_of(&dir), &meta, a.json);
    }
    let meta = fly_missing(&dir, meta, &campaign, n)?;
    finish(&place_of(&dir), &meta, a.json)
}

/// Flies the runs `dir` is missing with progress reporting and Ctrl-C handling.
fn fly_missing(
    dir: &CampaignDir,
    meta: CampaignMeta,
    campaign: &Campaign,
    threads: usize,
) -> anyhow::Result<CampaignMeta> {
    let reporter = Reporter::new(campaign.spec.runs, meta.counts.done);
    let meta = run_missing(
        dir,
        meta,
        campaign,
        threads,
        &cancel_flag(),
        &reporter,
        &fly_plan,
    )?;
    if let Some(bar) = &reporter.bar {
        bar.finish();
    }
    Ok(meta)
}

fn replay(a: ReplayArgs) -> anyhow::Result<()> {
    let (dir, _meta, campaign) = open_campaign(&readable_dir(&a.dir)?)?;
    if a.run >= campaign.spec.runs {
        bail!(
            "--run {} is out of range: the campaign has runs 0..{}",
            a.run,
            campaign.spec.runs
        );
    }
    let record = if a.timeseries.is_some() {
        Record::Timeseries
    } else {
        Record::ReportOnly
    };
    let plan = stored_plan(&campaign, &dir, a.run)?;
    let flight = fly_plan_recording(&plan, record)?;
    let seed = plan.seed;
    if let (Some(ts), Some(path)) = (flight.timeseries.as_ref(), a.timeseries.as_ref()) {
        write_timeseries(ts, path)?;
    }
    let report = flight.report;
    let stored = dir.row(a.run)?;
    let identical = stored
        .as_ref()
        .and_then(|r| r.report.as_ref())
        .map(|s| same_bits(s, &report));
    if a.json {
        println!(
            "{}",
            serde_json::to_string_pretty(
                &json!({ "run_index": a.run, "report": report, "identical_to_stored": identical })
            )?
        );
    } else {
        println!(
            "run {} (seed {}): {} — {}",
            a.run,
            seed,
            report.outcome.as_str(),
            match identical {
                Some(true) => "identical to the stored row",
                Some(false) => "DIFFERS from the stored row",
                None => "not recorded yet",
            }
        );
    }
    if identical == Some(false) {
        bail!("replay of run {} differs from its stored row", a.run);
    }
    Ok(())
}

/// Field-by-field equality with f64 compared by bits (NaN equals NaN).
pub fn same_bits(
    a: &gauntlet_engine::control::report::FlightReport,
    b: &gauntlet_engine::control::report::FlightReport,
) -> bool {
    fn bits(v: &Value) -> Value {
        match v {
            Value::Object(m) => {
                Value::Object(m.iter().map(|(k, v)| (k.clone(), bits(v))).collect())
            }
            Value::Number(n) => json!(n.as_f64().map(f64::to_bits)),
            other => other.clone(),
        }
    }
    let (a, b) = (
        serde_json::to_value(a).expect("serialises"),
        serde_json::to_value(b).expect("serialises"),
    );
    bits(&a) == bits(&b)
}

/// `campaign summary`: [`campaign_stats`] over the directory's complete
/// parts, with the campaign's id, status and run counts around it.
fn summary(a: SummaryArgs) -> anyhow::Result<()> {
    let (dir, meta) = CampaignDir::open(&readable_dir(&a.dir)?)?;
    if meta.search.is_some() {
        // Written by `gauntlet search`: its report, not an estimate.
        return super::search::summary(&meta, a.json);
    }
    if meta.spec.rare_event.is_some() {
        return rare_summary(&a, &dir, &meta);
    }
    let query = StatsQuery {
        by: a.by.clone(),
        metrics: None,
        clopper_pearson: a.clopper_pearson,
    };
    let stats = campaign_stats(&dir.parts()?, &query)
        .with_context(|| format!("summarising {}", a.dir.display()))?;
    if a.json {
        // The statistics' own fields (runs, all, by, groups) plus the
        // campaign's identity; `runs_recorded` (= `runs`) is kept for the
        // users of the earlier output.
        let mut out = serde_json::to_value(&stats)?;
        let mut extra = json!({
            "campaign": meta.id, "status": meta.status,
            "runs_total": meta.counts.total, "runs_recorded": stats.runs,
        });
        if let Some(stop) = &meta.stop {
            // campaign.json's record as it stands: decision, N, failures, bounds.
            extra["stop"] = serde_json::to_value(stop)?;
        }
        if let (Some(out), Value::Object(extra)) = (out.as_object_mut(), extra) {
            out.extend(extra);
        }
        println!("{}", serde_json::to_string_pretty(&out)?);
        return Ok(());
    }
    println!(
        "campaign {} ({}): {} of {} runs recorded",
        meta.id, meta.status, stats.runs, meta.counts.total
    );
    if let Some(stop) = &meta.stop {
        print_stop(stop, meta.status);
    }
    print_group("all", &stats.all);
    for g in &stats.groups {
        let key = match &g.key {
            Value::String(s) => s.clone(),
            other => other.to_string(),
        };
        print_group(&format!("{} = {key}", a.by.as_deref().unwrap_or("")), g);
    }
    Ok(())
}

/// `campaign summary` of a `[rare_event]` campaign: its estimator's p̂_fail
/// with CoV and interval, by stratum and level, recomputed from the parts.
/// Never the failure fraction of its runs (the estimator steers them
/// towards failure on purpose), and no grouping (the runs are not i.i.d.).
fn rare_summary(a: &SummaryArgs, dir: &CampaignDir, meta: &CampaignMeta) -> anyhow::Result<()> {
    if let Some(by) = &a.by {
        bail!(
            "--by {by}: a [rare_event] campaign's runs are drawn adaptively by its estimator, so              rates over groups of them are not failure probabilities; its summary is the estimate              by fault stratum (drop --by)"
        );
    }
    if a.clopper_pearson {
        bail!(
            "--clopper-pearson: a binomial interval assumes i.i.d. runs; a [rare_event] campaign's              interval is its estimator's (drop --clopper-pearson)"
        );
    }
    let (_, _, campaign) = open_campaign(dir.root())?;
    let report = gauntlet_campaign::rare_run::report_from_dir(&campaign, dir)
        .with_context(|| format!("replaying the estimators of {}", a.dir.display()))?;
    if a.json {
        let out = json!({
            "campaign": meta.id, "status": meta.status,
            "runs_total": meta.counts.total, "runs_recorded": report.runs,
            "rare_event": report,
        });
        println!("{}", serde_json::to_string_pretty(&out)?);
        return Ok(());
    }
    print!("{}", format_rare_report(&meta.id, meta.status, &report));
    Ok(())
}

/// A rare-event estimate as text (summary and report share it).
pub fn format_rare_report(
    id: &str,
    status: CampaignStatus,
    r: &gauntlet_campaign::rare_run::RareReport,
) -> String {
    use std::fmt::Write;
    let sci = |x: f64| format!("{x:.3e}");
    let mut out = String::new();
    let method = match r.method {
        gauntlet_engine::campaign::rare_event::RareMethod::SubsetSimulation => "subset simulation",
        gauntlet_engine::campaign::rare_event::RareMethod::ImportanceSampling => {
            "importance sampling"
        }
    };
    let _ = writeln!(
        out,
        "campaign {id} ({status}): {method}, {} runs flown",
        r.runs
    );
    let untrusted = r.uninformative_probability.unwrap_or(0.0) > 0.0;
    match (r.p_fail, r.lower95, r.upper95) {
        (Some(p), Some(_), Some(hi)) if p == 0.0 && untrusted => {
            let _ = writeln!(
                out,
                "p_fail: no trusted estimate; bounded by [0, {}] (see the strata below)",
                sci(hi)
            );
        }
        (Some(p), Some(lo), Some(hi)) => {
            let _ = writeln!(
                out,
                "p_fail = {} (CoV {}), 95 % interval [{}, {}]",
                sci(p),
                r.cov.map_or("–".into(), |c| format!("{c:.3}")),
                sci(lo),
                sci(hi)
            );
        }
        _ => {
            let _ = writeln!(
                out,
                "p_fail: not estimated yet (the estimators have not finished)"
            );
        }
    }
    if r.omitted_probability > 0.0 {
        let _ = writeln!(
            out,
            "  strata not flown (below min_stratum_probability): total probability {}, added to the upper end",
            sci(r.omitted_probability)
        );
    }
    if let Some(u) = r.uninformative_probability.filter(|u| *u > 0.0) {
        let _ = writeln!(
            out,
            "  strata without a trusted estimate (no failure seen, out of budget, or too few effective samples): total probability {}, added to the upper end",
            sci(u)
        );
    }
    for s in &r.strata {
        let est = match (s.p, s.lower95, s.upper95) {
            (Some(p), Some(lo), Some(hi)) => format!(
                "p = {} (CoV {}), [{}, {}]{}",
                sci(p),
                s.cov.map_or("–".into(), |c| format!("{c:.3}")),
                sci(lo),
                sci(hi),
                match s.converged {
                    Some(false) => ", NOT converged",
                    _ => "",
                }
            ),
            _ => "running".to_string(),
        };
        let _ = writeln!(
            out,
            "
stratum {}: {} (probability {}, {} inputs), {} runs: {est}",
            s.stratum,
            s.faults,
            sci(s.probability),
            s.dim,
            s.runs
        );
        if let Some(ess) = s.effective_sample_size {
            let _ = writeln!(
                out,
                "  effective sample size {ess:.0}{}",
                if s.reliable == Some(false) {
                    " — too few (< 100): the stated CoV understates the error, so the stratum only bounds p_fail"
                } else {
                    ""
                }
            );
        }
        for l in &s.levels {
            let _ = writeln!(
                out,
                "  {} {}: threshold {}, fraction {:.4}{}{}, {} runs",
                if r.method == gauntlet_engine::campaign::rare_event::RareMethod::SubsetSimulation {
                    "level"
                } else {
                    "stage"
                },
                l.level,
                format!("{:.4}", l.threshold),
                l.fraction,
                l.acceptance
                    .map(|a| format!(", acceptance {a:.3}"))
                    .unwrap_or_default(),
                l.cov.map(|c| format!(", CoV {c:.3}")).unwrap_or_default(),
                l.runs
            );
        }
    }
    out
}

/// "proven at N = 5 (0 failures)", or where an undecided rule stands (the
/// report prints the same sentence: one formatting code for both).
fn decision_text(r: &StopRecord, status: CampaignStatus) -> String {
    format::decision_text(r, status == CampaignStatus::Completed)
}

/// The `[stop]` rule, its decision and each variant's bound.
fn print_stop(r: &StopRecord, status: CampaignStatus) {
    println!(
        "claim {}
  {}",
        format::claim_text(r),
        decision_text(r, status)
    );
    for line in format::stream_texts(r) {
        println!("  {line}");
    }
}

/// One group as text; `–` for what a group without runs does not have.
fn print_group(title: &str, g: &GroupStats) {
    let (num, rate, interval) = (
        format::metric_text,
        format::rate_text,
        format::interval_text,
    );
    let s = &g.success;
    println!(
        "\n{title}: {} runs, success {} (95 % Wilson {}){}",
        g.runs,
        rate(s.rate),
        interval(s.wilson_95),
        s.clopper_pearson_95
            .map(|c| format!(", Clopper–Pearson {}", interval(Some(c))))
            .unwrap_or_default()
    );
    println!(
        "  outcomes: {}",
        serde_json::to_string(&g.outcomes).unwrap_or_default()
    );
    for (h, b) in &g.barrier_violation {
        println!(
            "  {h} violated in {} of runs (95 % Wilson {})",
            rate(b.rate),
            interval(b.wilson_95)
        );
    }
    println!(
        "  {:<18} {:>10} {:>10} {:>10} {:>10}",
        "metric", "p50", "p90", "p99", "max"
    );
    for m in DEFAULT_METRICS {
        let Some(v) = g.metrics.get(m) else { continue };
        println!(
            "  {m:<18} {:>10} {:>10} {:>10} {:>10}",
            num(v.p50),
            num(v.p90),
            num(v.p99),
            num(v.max)
        );
    }
}

#[cfg(test)]
mod tests {
    use gauntlet_reports::report::format::proportion_text;

    #[test]
    fn proportions_near_the_ends_keep_their_distance_from_them() {
        // 100 000 of 100 000: Wilson's lower bound n/(n + z²) = 100000/100003.8415
        // = 0.99996159 (z = 1.959964), which four decimals would round to 1.
        assert_eq!(proportion_text(100_000.0 / 100_003.841_459), "0.999962");
        assert_eq!(proportion_text(8.8e-4), "0.00088");
        assert_eq!(proportion_text(0.0434), "0.0434");
        assert_eq!(proportion_text(0.003), "0.0030");
        assert_eq!(proportion_text(0.0), "0.0000");
        assert_eq!(proportion_text(1.0), "1.0000");
    }
}
