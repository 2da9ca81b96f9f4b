//! `gauntlet slurm submit` and `gauntlet slurm resubmit`: a campaign as a
//! Slurm job array, one `gauntlet campaign shard` per array task
//! (issue #17). Gauntlet schedules nothing itself: Slurm runs the tasks, the
//! shards' fixed part names make reruns safe, and `campaign status` says
//! which shards to run again.

use std::path::{Path, PathBuf};
use std::process::Command;

use anyhow::{bail, Context};
use clap::{Args, Subcommand};
use gauntlet_campaign::shard::{self, Shard};
use gauntlet_campaign::spec_file::{Resolved, SpecText};
use gauntlet_campaign::store::CampaignDir;

#[derive(Debug, Subcommand)]
pub enum SlurmCommand {
    /// Split a campaign into a job array (one shard per task) and submit it with sbatch.
    Submit(SubmitArgs),
    /// Submit again only the shards `campaign status` reports missing.
    Resubmit(ResubmitArgs),
}

/// What every submission shares.
#[derive(Debug, Args)]
pub struct ArrayArgs {
    /// At most this many tasks run at once (`--array=...%M`).
    #[arg(long, default_value_t = 64)]
    max_parallel: u64,
    /// CPUs per task; the shard flies on that many threads.
    #[arg(long, default_value_t = 1)]
    cpus_per_task: u64,
    /// The partition (`sbatch --partition`).
    #[arg(long)]
    partition: Option<String>,
    /// The time limit per task (`sbatch --time`, e.g. 00:30:00).
    #[arg(long)]
    time: Option<String>,
    /// Print the sbatch script instead of writing and submitting it.
    #[arg(long)]
    dry_run: bool,
}

#[derive(Debug, Args)]
pub struct SubmitArgs {
    /// The campaign spec (`.json` is read as JSON, anything else as TOML).
    spec: PathBuf,
    /// The campaign directory, on a filesystem every node sees.
    #[arg(long)]
    out: PathBuf,
    /// Runs per task (the shard count is runs / this, rounded up, at most the cluster's MaxArraySize).
    #[arg(long, default_value_t = 128)]
    runs_per_task: u64,
    /// Where named scenarios (`scenario = "paper/s3"`) are looked up.
    #[arg(long, default_value = "campaigns")]
    campaigns: PathBuf,
    #[command(flatten)]
    array: ArrayArgs,
}

#[derive(Debug, Args)]
pub struct ResubmitArgs {
    /// The campaign directory `slurm submit` created.
    dir: PathBuf,
    #[command(flatten)]
    array: ArrayArgs,
}

pub fn run(cmd: SlurmCommand) -> anyhow::Result<()> {
    match cmd {
        SlurmCommand::Submit(a) => submit(a),
        SlurmCommand::Resubmit(a) => resubmit(a),
    }
}

/// The cluster's MaxArraySize (`scontrol show config`), or Slurm's default
/// 1001 when scontrol is not there or does not say.
fn max_array_size() -> u64 {
    Command::new("scontrol")
        .args(["show", "config"])
        .output()
        .ok()
        .filter(|o| o.status.success())
        .and_then(|o| parse_max_array_size(&String::from_utf8_lossy(&o.stdout)))
        .unwrap_or(1001)
}

/// `MaxArraySize = N` in `scontrol show config`'s output.
fn parse_max_array_size(config: &str) -> Option<u64> {
    config.lines().find_map(|l| {
        let (key, value) = l.split_once('=')?;
        (key.trim() == "MaxArraySize")
            .then(|| value.trim().parse().ok())
            .flatten()
    })
}

/// The shard count for `runs` at `per_task` runs per task: ⌈runs/per_task⌉,
/// at most `max_array` (array indices run 0..MaxArraySize − 1).
fn shard_count(runs: u64, per_task: u64, max_array: u64) -> u64 {
    runs.div_ceil(per_task).clamp(1, max_array.max(1))
}

/// Slurm's array index list for `indices` (sorted): ranges joined by
/// commas, "0-3,7,9-10".
fn array_list(indices: &[u64]) -> String {
    let mut parts = Vec::new();
    let mut i = 0;
    while i < indices.len() {
        let start = indices[i];
        let mut end = start;
        while i + 1 < indices.len() && indices[i + 1] == end + 1 {
            i += 1;
            end = indices[i];
        }
        parts.push(if start == end {
            start.to_string()
        } else {
            format!("{start}-{end}")
        });
        i += 1;
    }
    parts.join(",")
}

/// `s` as one word for the shell.
fn quote(s: &str) -> String {
    format!("'{}'", s.replace('\'', r"'\''"))
}

fn absolute(p: &Path) -> anyhow::Result<PathBuf> {
    std::path::absolute(p).with_context(|| format!("resolving {}", p.display()))
}

/// The sbatch script: one `gauntlet campaign shard` per array task, its
/// index from `SLURM_ARRAY_TASK_ID`, K given explicitly (a resubmission's
/// array has fewer tasks than the campaign has shards).
fn script(
    name: &str,
    dir: &Path,
    count: u64,
    indices: &[u64],
    a: &ArrayArgs,
) -> anyhow::Result<String> {
    let exe = std::env::current_exe().context("locating the gauntlet binary")?;
    let dir = absolute(dir)?;
    let d = dir.to_string_lossy();
    let mut s = String::from("#!/bin/bash\n");
    s += &format!("#SBATCH --job-name=gauntlet-{name}\n");
    s += &format!(
        "#SBATCH --array={}%{}\n",
        array_list(indices),
        a.max_parallel.max(1)
    );
    s += &format!("#SBATCH --cpus-per-task={}\n", a.cpus_per_task.max(1));
    if let Some(p) = &a.partition {
        s += &format!("#SBATCH --partition={p}\n");
    }
    if let Some(t) = &a.time {
        s += &format!("#SBATCH --time={t}\n");
    }
    s += &format!("#SBATCH --output={d}/slurm/%A_%a.out\n");
    s += "# Written by `gauntlet slurm`: shard $SLURM_ARRAY_TASK_ID of the campaign.\n";
    s += "set -euo pipefail\n";
    s += &format!(
        "exec {} campaign shard {} --out {} --of {count} --threads \"${{SLURM_CPUS_PER_TASK:-1}}\"\n",
        quote(&exe.to_string_lossy()),
        quote(&format!("{d}/spec.json")),
        quote(&d),
    );
    Ok(s)
}

/// Writes the script under DIR/slurm/ and submits it; returns the job id.
fn sbatch(dir: &Path, script: &str) -> anyhow::Result<String> {
    let slurm = dir.join("slurm");
    std::fs::create_dir_all(&slurm).with_context(|| format!("creating {}", slurm.display()))?;
    let path = slurm.join(format!(
        "array-{}.sh",
        gauntlet_campaign::store::now_unix_s()
    ));
    std::fs::write(&path, script).with_context(|| format!("writing {}", path.display()))?;
    let out = Command::new("sbatch")
        .arg("--parsable")
        .arg(&path)
        .output()
        .context("running sbatch (is Slurm installed and SLURM_CONF set?)")?;
    if !out.status.success() {
        bail!(
            "sbatch refused {}: {}",
            path.display(),
            String::from_utf8_lossy(&out.stderr).trim()
        );
    }
    let id = String::from_utf8_lossy(&out.stdout)
        .trim()
        .split(';')
        .next()
        .unwrap_or_default()
        .to_string();
    Ok(id)
}

fn submit(a: SubmitArgs) -> anyhow::Result<()> {
    if a.runs_per_task == 0 {
        bail!("--runs-per-task must be at least 1");
    }
    let Resolved {
        campaign,
        scenario_source: source,
    } = SpecText::read(&a.spec)
        .and_then(|t| t.campaign(&a.campaigns))
        .with_context(|| format!("in campaign spec {}", a.spec.display()))?;
    shard::check_shardable(&campaign.spec)?;
    let count = shard_count(campaign.spec.runs, a.runs_per_task, max_array_size());
    let indices: Vec<u64> = (0..count).collect();
    let name = campaign.spec.name.clone();
    let text = script(&name, &a.out, count, &indices, &a.array)?;
    if a.array.dry_run {
        print!("{text}");
        return Ok(());
    }
    // The directory and campaign.json first (so every task joins, none
    // races to create), and the resolved spec the tasks fly.
    let (dir, _) = super::shard::join(&a.out, &campaign, source, count)?;
    let spec_json = dir.root().join("spec.json");
    gauntlet_campaign::atomic::write_bytes(
        &spec_json,
        serde_json::to_string_pretty(&campaign.spec)?.as_bytes(),
    )?;
    let job = sbatch(dir.root(), &text)?;
    println!(
        "submitted job {job}: {count} shards of {} runs ({} per task), at most {} at once — {}",
        campaign.spec.runs,
        Shard { index: 0, count }.runs(campaign.spec.runs).end,
        a.array.max_parallel,
        dir.root().display()
    );
    Ok(())
}

fn resubmit(a: ResubmitArgs) -> anyhow::Result<()> {
    let (dir, meta) = CampaignDir::open(&a.dir)?;
    let Some(layout) = &meta.shards else {
        bail!(
            "{} was not flown as shards; fly its missing runs with `gauntlet campaign resume`",
            a.dir.display()
        );
    };
    let st = shard::status(&dir, &meta)?;
    if st.resubmit.is_empty() {
        println!(
            "nothing to resubmit: {} of {} runs recorded",
            st.recorded, st.runs
        );
        return Ok(());
    }
    let text = script(
        &meta.spec.name,
        dir.root(),
        layout.count,
        &st.resubmit,
        &a.array,
    )?;
    if a.array.dry_run {
        print!("{text}");
        return Ok(());
    }
    let job = sbatch(dir.root(), &text)?;
    println!(
        "submitted job {job}: shards {} of {} ({} runs missing) — {}",
        array_list(&st.resubmit),
        layout.count,
        st.missing,
        dir.root().display()
    );
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn array_lists_join_ranges() {
        assert_eq!(array_list(&[0, 1, 2, 3]), "0-3");
        assert_eq!(array_list(&[2]), "2");
        assert_eq!(array_list(&[0, 1, 2, 3, 7, 9, 10]), "0-3,7,9-10");
    }

    #[test]
    fn shard_counts_respect_max_array_size() {
        // 300 000 runs at 128 per task: 2344 tasks, more than 1001.
        assert_eq!(shard_count(300_000, 128, 1001), 1001);
        assert_eq!(shard_count(24, 6, 1001), 4);
        assert_eq!(shard_count(25, 6, 1001), 5);
        assert_eq!(shard_count(1, 128, 1001), 1);
    }

    #[test]
    fn max_array_size_is_read_from_scontrol() {
        let config = "MailProg                = /bin/mail\nMaxArraySize            = 40001\nMaxJobCount = 10000\n";
        assert_eq!(parse_max_array_size(config), Some(40001));
        assert_eq!(parse_max_array_size("nothing"), None);
    }

    #[test]
    fn quoting_survives_quotes() {
        assert_eq!(quote("/a b/it's"), r"'/a b/it'\''s'");
    }
}
