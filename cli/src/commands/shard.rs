//! `gauntlet campaign shard` and `gauntlet campaign status`: one campaign
//! flown as K shards by a batch scheduler (gauntlet_campaign::shard).

use std::path::PathBuf;

use anyhow::Context;
use clap::Args;
use gauntlet_campaign::runner::fly_plan;
use gauntlet_campaign::shard::{self, create_or_join, fly_shard, spec_sha256, Shard, ShardLayout};
use gauntlet_campaign::spec_file::{Resolved, SpecText};
use gauntlet_campaign::store::{CampaignDir, CampaignMeta, CampaignStatus};
use gauntlet_engine::campaign::spec::Campaign;

use super::campaign::{cancel_flag, threads, Reporter};

#[derive(Debug, Args)]
pub struct ShardArgs {
    /// The campaign spec (`.json` is read as JSON, anything else as TOML).
    spec: PathBuf,
    /// The campaign directory every shard writes into (created by the first).
    #[arg(long)]
    out: PathBuf,
    /// This shard's index k, from 0 (default: SLURM_ARRAY_TASK_ID or JOB_COMPLETION_INDEX).
    #[arg(long)]
    index: Option<u64>,
    /// The number of shards K (default: SLURM_ARRAY_TASK_COUNT).
    #[arg(long)]
    of: Option<u64>,
    /// Simulation threads (default: all cores, or SLURM_CPUS_PER_TASK under Slurm).
    #[arg(long)]
    threads: Option<usize>,
    /// Where named scenarios (`scenario = "paper/s3"`) are looked up.
    #[arg(long, default_value = "campaigns")]
    campaigns: PathBuf,
    /// Print what the shard did as JSON.
    #[arg(long)]
    json: bool,
}

#[derive(Debug, Args)]
pub struct StatusArgs {
    /// The campaign directory.
    dir: PathBuf,
    /// One JSON object.
    #[arg(long)]
    json: bool,
}

/// Threads for a shard: `--threads`, else what Slurm gave the task, else all cores.
fn shard_threads(requested: Option<usize>) -> anyhow::Result<usize> {
    if requested.is_none() {
        if let Some(n) = std::env::var("SLURM_CPUS_PER_TASK")
            .ok()
            .and_then(|v| v.trim().parse::<usize>().ok())
            .filter(|&n| n > 0)
        {
            return Ok(n);
        }
    }
    threads(requested)
}

pub fn shard(a: ShardArgs) -> anyhow::Result<()> {
    let n = shard_threads(a.threads)?;
    let Resolved {
        campaign,
        scenario_source: source,
    } = SpecText::read(&a.spec)
        .and_then(|t| t.campaign(&a.campaigns))
        .with_context(|| format!("in campaign spec {}", a.spec.display()))?;
    let (shard, _) = Shard::resolve(a.index, a.of, campaign.spec.runs, &|k| {
        std::env::var(k).ok()
    })?;
    let (dir, meta) = join(&a.out, &campaign, source, shard.count)?;
    let outcome = fly(&dir, &meta, &campaign, shard, n)?;
    if a.json {
        println!(
            "{}",
            serde_json::to_string_pretty(&serde_json::json!({
                "campaign": meta.id,
                "shard": shard.index,
                "of": shard.count,
                "runs": { "start": shard.runs(campaign.spec.runs).start, "end": shard.runs(campaign.spec.runs).end },
                "outcome": outcome,
            }))?
        );
    } else {
        let r = shard.runs(campaign.spec.runs);
        println!(
            "campaign {} shard {}/{} (runs {}..{}): {} flown, {} failed, {} already recorded{} — {}",
            meta.id,
            shard.index,
            shard.count,
            r.start,
            r.end,
            outcome.flown,
            outcome.failed,
            outcome.already,
            if outcome.campaign_complete { "; campaign complete" } else { "" },
            dir.root().display()
        );
    }
    Ok(())
}

/// Creates the sharded campaign directory `out` for `campaign` split into
/// `count` shards, or joins the one there (same spec hash and count).
pub(super) fn join(
    out: &std::path::Path,
    campaign: &Campaign,
    source: String,
    count: u64,
) -> anyhow::Result<(CampaignDir, CampaignMeta)> {
    let layout = ShardLayout {
        count,
        spec_sha256: spec_sha256(&campaign.spec)?,
    };
    let fresh = CampaignMeta::fresh(
        super::campaign::campaign_id(out),
        campaign,
        source,
        CampaignStatus::Running,
    );
    create_or_join(out, fresh, &layout)
}

/// Flies one shard's missing blocks with progress and Ctrl-C handling.
pub fn fly(
    dir: &CampaignDir,
    meta: &CampaignMeta,
    campaign: &Campaign,
    shard: Shard,
    threads: usize,
) -> anyhow::Result<shard::ShardOutcome> {
    let range = shard.runs(campaign.spec.runs);
    let reporter = Reporter::new(range.end - range.start, 0);
    let pool = gauntlet_campaign::pool::sim_pool(threads, 0)?;
    let outcome = fly_shard(
        &pool,
        dir,
        meta,
        campaign,
        shard,
        &cancel_flag(),
        &reporter,
        &fly_plan,
    )?;
    reporter.finish();
    Ok(outcome)
}

/// `campaign resume` of a sharded campaign: every shard's missing blocks,
/// under the same part names the shards use (so racing a late shard is
/// harmless).
pub fn resume_sharded(
    dir: &CampaignDir,
    meta: &CampaignMeta,
    campaign: &Campaign,
    threads: usize,
) -> anyhow::Result<()> {
    let count = meta.shards.as_ref().map_or(1, |l| l.count);
    for index in 0..count {
        fly(dir, meta, campaign, Shard { index, count }, threads)?;
    }
    Ok(())
}

pub fn status(a: StatusArgs) -> anyhow::Result<()> {
    let (dir, meta) = CampaignDir::open(&a.dir)?;
    let st = shard::status(&dir, &meta)?;
    if a.json {
        println!("{}", serde_json::to_string_pretty(&st)?);
        return Ok(());
    }
    println!(
        "campaign {} ({}): {} of {} runs recorded, {} missing, {} duplicated, {} failed, {} parts",
        st.id, st.status, st.recorded, st.runs, st.missing, st.duplicates, st.failed, st.parts
    );
    if meta.shards.is_some() {
        println!("  shard  runs            done  missing");
        for s in &st.shards {
            println!(
                "  {:>5}  {:>6}..{:<6}  {:>5}  {:>7}",
                s.index, s.first_run, s.end_run, s.done, s.missing
            );
        }
    }
    if st.resubmit.is_empty() {
        println!("  nothing to resubmit");
    } else if meta.shards.is_none() {
        println!(
            "  not sharded: fly the missing runs with `gauntlet campaign resume {}`",
            a.dir.display()
        );
    } else {
        println!(
            "  resubmit shards: {}",
            st.resubmit
                .iter()
                .map(u64::to_string)
                .collect::<Vec<_>>()
                .join(",")
        );
    }
    Ok(())
}
