//! `gauntlet campaign ...`: run, resume, replay and summarise Monte Carlo campaigns.

use std::io::IsTerminal;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;

use anyhow::{bail, Context};
use clap::{Args, Subcommand};
use gauntlet_engine::campaign::spec::{Campaign, CampaignSpec, ScenarioSource};
use gauntlet_engine::control::closed_loop::FlightSetup;
use gauntlet_engine::control::timeseries::Timeseries;
use gauntlet_reports::{campaign_stats, GroupStats, StatsQuery, DEFAULT_METRICS};
use serde_json::{json, Value};

use crate::campaign::parquet_io::read_part;
use crate::campaign::row::RunRow;
use crate::campaign::runner::{fly_plan, run_missing, Progress};
use crate::campaign::store::{now_unix_s, CampaignDir, CampaignMeta};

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
    /// The Parquet columns of a campaign's runs, as a Markdown table.
    Schema,
}

#[derive(Debug, Args)]
pub struct RunArgs {
    /// The campaign spec (`.json` is read as JSON, anything else as TOML).
    spec: PathBuf,
    /// The campaign directory to create (default: runs/<name>-<UTC time>).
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
    /// The campaign directory.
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
    /// The campaign directory.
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
    /// The campaign directory.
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
        CampaignCommand::Schema => {
            println!("| column | Arrow type | meaning |\n|---|---|---|");
            for (name, ty, doc) in crate::campaign::parquet_io::schema_doc() {
                println!("| `{name}` | {ty} | {doc} |");
            }
            Ok(())
        }
    }
}

/// Reads a spec from TOML (errors carry toml's line) or JSON.
pub fn read_spec(path: &Path) -> anyhow::Result<CampaignSpec> {
    let text = std::fs::read_to_string(path)
        .with_context(|| format!("reading campaign spec {}", path.display()))?;
    if path.extension().is_some_and(|e| e == "json") {
        serde_json::from_str(&text).with_context(|| format!("in campaign spec {}", path.display()))
    } else {
        toml::from_str(&text).with_context(|| format!("in campaign spec {}", path.display()))
    }
}

/// Resolves the spec's scenario (a name under `campaigns`, or inline) and validates the campaign.
pub fn resolve(mut spec: CampaignSpec, campaigns: &Path) -> anyhow::Result<(Campaign, String)> {
    let (scenario, source) = match &spec.scenario {
        ScenarioSource::Named(name) => {
            let path = campaigns.join(format!("{name}.toml"));
            if !path.exists() {
                bail!("scenario: no scenario named `{name}` (looked for {}); use --campaigns DIR or an inline [scenario] table", path.display());
            }
            (crate::scenario_file::load_scenario(&path)?, name.clone())
        }
        ScenarioSource::Inline(s) => ((**s).clone(), "inline".to_string()),
    };
    spec.scenario = ScenarioSource::Inline(Box::new(scenario.clone()));
    Ok((Campaign::new(spec, scenario)?, source))
}

fn threads(requested: Option<usize>) -> anyhow::Result<usize> {
    match requested {
        Some(0) => bail!("--threads must be at least 1"),
        Some(n) => Ok(n),
        None => Ok(std::thread::available_parallelism().map_or(1, |n| n.get())),
    }
}

/// A progress bar on a terminal, plain lines otherwise.
struct Reporter {
    bar: Option<indicatif::ProgressBar>,
    total: u64,
    started: std::time::Instant,
}

impl Reporter {
    fn new(total: u64, done: u64) -> Self {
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

fn cancel_flag() -> Arc<AtomicBool> {
    let flag = Arc::new(AtomicBool::new(false));
    let f = flag.clone();
    // Ctrl-C: stop starting runs, write what has finished, leave the rest to `resume`.
    let _ = ctrlc::set_handler(move || f.store(true, Ordering::SeqCst));
    flag
}

fn finish(dir: &CampaignDir, meta: &CampaignMeta, json: bool) -> anyhow::Result<()> {
    if json {
        println!("{}", serde_json::to_string_pretty(meta)?);
    } else {
        println!(
            "campaign {} {}: {}/{} runs, {} failed — {}",
            meta.id,
            meta.status,
            meta.counts.done,
            meta.counts.total,
            meta.counts.failed,
            dir.root().display()
        );
    }
    Ok(())
}

/// The line of a TOML spec where `field`'s last key is set, for error messages.
pub fn line_of(text: &str, field: &str) -> Option<usize> {
    let key = field.rsplit('.').next()?.split('[').next()?.trim();
    if key.is_empty() {
        return None;
    }
    text.lines()
        .position(|l| {
            let l = l.trim_start();
            l.strip_prefix(key)
                .is_some_and(|rest| rest.trim_start().starts_with('='))
                || l == format!("[{field}]")
        })
        .map(|i| i + 1)
}

fn run_new(a: RunArgs) -> anyhow::Result<()> {
    let n = threads(a.threads)?;
    let spec = read_spec(&a.spec)?;
    let (campaign, source) = resolve(spec, &a.campaigns).map_err(|e| {
        // Point at the line for TOML specs when the error names a field.
        let located = e
            .downcast_ref::<gauntlet_engine::ConfigError>()
            .and_then(|c| {
                let text = std::fs::read_to_string(&a.spec).ok()?;
                let line = line_of(&text, &c.field)?;
                Some(anyhow::anyhow!("{c} (line {line} of {})", a.spec.display()))
            });
        located.unwrap_or(e)
    })?;
    let out = a.out.clone().unwrap_or_else(|| {
        PathBuf::from("runs").join(format!("{}-{}", campaign.spec.name, now_unix_s()))
    });
    let id = out
        .file_name()
        .and_then(|s| s.to_str())
        .unwrap_or("campaign")
        .to_string();
    let meta = CampaignMeta::fresh(id, &campaign, source, "running");
    let dir = CampaignDir::create(&out, &meta)?;
    let meta = fly_missing(&dir, meta, &campaign, n)?;
    finish(&dir, &meta, a.json)?;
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

/// Opens a campaign directory with its campaign (the scenario resolved in `campaign.json`).
pub fn open(dir: &Path) -> anyhow::Result<(CampaignDir, CampaignMeta, Campaign)> {
    let (d, meta) = CampaignDir::open(dir)?;
    let ScenarioSource::Inline(base) = &meta.spec.scenario else {
        bail!(
            "{}: campaign.json must hold the resolved scenario",
            dir.display()
        );
    };
    let campaign = Campaign::new(meta.spec.clone(), (**base).clone())?;
    Ok((d, meta, campaign))
}

fn resume(a: ResumeArgs) -> anyhow::Result<()> {
    let n = threads(a.threads)?;
    let (dir, meta, campaign) = open(&a.dir)?;
    if meta.status == "completed" {
        // A finished campaign directory is never modified.
        return finish(&dir, &meta, a.json);
    }
    let meta = fly_missing(&dir, meta, &campaign, n)?;
    finish(&dir, &meta, a.json)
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

/// Every recorded row of a campaign, by run index.
pub fn read_rows(dir: &CampaignDir) -> anyhow::Result<Vec<RunRow>> {
    let mut rows = Vec::new();
    for part in dir.parts()? {
        rows.extend(read_part(&part)?);
    }
    rows.sort_by_key(|r| r.run_index);
    Ok(rows)
}

fn replay(a: ReplayArgs) -> anyhow::Result<()> {
    let (dir, _meta, campaign) = open(&a.dir)?;
    if a.run >= campaign.spec.runs {
        bail!(
            "--run {} is out of range: the campaign has runs 0..{}",
            a.run,
            campaign.spec.runs
        );
    }
    let plan = campaign.run(a.run);
    let setup = FlightSetup::new(&plan.scenario)?;
    let mut ts = a
        .timeseries
        .as_ref()
        .map(|_| Timeseries::new(setup.plant().vehicle.rotor_count()));
    let report = setup.fly(plan.seed, ts.as_mut());
    if let (Some(ts), Some(path)) = (ts.as_ref(), a.timeseries.as_ref()) {
        crate::timeseries_file::write_timeseries(ts, path)?;
    }
    let stored = read_rows(&dir)?.into_iter().find(|r| r.run_index == a.run);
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
            plan.seed,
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
    let (dir, meta) = CampaignDir::open(&a.dir)?;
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
        let extra = json!({
            "campaign": meta.id, "status": meta.status,
            "runs_total": meta.counts.total, "runs_recorded": stats.runs,
        });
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

/// A proportion with enough decimals that one off 0 or 1 never prints as
/// exactly 0 or 1: two significant digits of its distance to the nearer end,
/// and at least four decimals (100 000 successes of 100 000 have a Wilson
/// lower bound of 0.999962, which four decimals would show as 1.0000).
fn proportion_text(x: f64) -> String {
    let d = x.min(1.0 - x);
    let decimals = if d > 0.0 && d.is_finite() {
        ((-d.log10()).ceil() as usize + 1).clamp(4, 12)
    } else {
        4
    };
    format!("{x:.decimals$}")
}

/// One group as text; `–` for what a group without runs does not have.
fn print_group(title: &str, g: &GroupStats) {
    let num = |x: Option<f64>| x.map_or("–".to_string(), |x| format!("{x:.4}"));
    let rate = |x: Option<f64>| x.map_or("–".to_string(), proportion_text);
    let interval = |i: Option<[f64; 2]>| {
        i.map_or("–".to_string(), |[lo, hi]| {
            format!("[{}, {}]", proportion_text(lo), proportion_text(hi))
        })
    };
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
    use super::proportion_text;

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
