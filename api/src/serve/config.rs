//! `gauntlet serve`'s flags and what they imply.

use std::net::SocketAddr;
use std::path::PathBuf;

use anyhow::bail;
use clap::Args;

#[derive(Debug, Clone, Args)]
pub struct ServeArgs {
    /// Address to listen on.
    #[arg(long, default_value = "127.0.0.1:8080")]
    pub addr: SocketAddr,
    /// The registry (`registry.sqlite`) and the campaign directories (`campaigns/<id>/`).
    #[arg(long, default_value = "gauntlet-data")]
    pub data: PathBuf,
    /// Where named scenarios in submitted specs are looked up (as `campaign run --campaigns`).
    #[arg(long, default_value = "campaigns")]
    pub campaigns: PathBuf,
    /// Campaigns flying at once; the rest wait in submission order.
    #[arg(long, default_value_t = 1)]
    pub max_running: usize,
    /// Simulation threads, shared by all running campaigns (default: all cores).
    #[arg(long)]
    pub threads: Option<usize>,
    /// Require `Authorization: Bearer <token>` on every endpoint but /healthz.
    #[arg(long, env = "GAUNTLET_TOKEN", hide_env_values = true)]
    pub token: Option<String>,
    /// Largest request body accepted.
    #[arg(long, default_value_t = 1 << 20)]
    pub max_body_bytes: usize,
    /// Most runs one campaign may ask for.
    #[arg(long, default_value_t = 1_000_000)]
    pub max_runs: u64,
    /// Allow listening on a non-loopback address without a token.
    #[arg(long)]
    pub allow_public_bind: bool,
    /// Niceness of the simulation threads (0–19): higher leaves more CPU to
    /// the threads answering requests while campaigns saturate the cores.
    #[arg(long, default_value_t = 10, value_parser = clap::value_parser!(i32).range(0..=19))]
    pub sim_nice: i32,
}

impl ServeArgs {
    /// Checks the combination of flags.
    pub fn validate(&self) -> anyhow::Result<()> {
        if self.threads == Some(0) {
            bail!("--threads must be at least 1");
        }
        if self.max_running == 0 {
            bail!("--max-running must be at least 1");
        }
        if self.max_runs == 0 {
            bail!("--max-runs must be at least 1");
        }
        if self.token.as_deref() == Some("") {
            bail!("--token (or GAUNTLET_TOKEN) must not be empty");
        }
        if self.token.is_none() && !self.addr.ip().is_loopback() && !self.allow_public_bind {
            bail!(
                "refusing to listen on {} without a token: anyone who can reach it could submit campaigns; \
                 set --token (or GAUNTLET_TOKEN), listen on a loopback address, or pass --allow-public-bind",
                self.addr
            );
        }
        Ok(())
    }

    pub fn threads(&self) -> usize {
        self.threads
            .unwrap_or_else(|| std::thread::available_parallelism().map_or(1, |n| n.get()))
    }
}
