//! The service's settings (the `gauntlet serve` flags of the same names) and
//! what they imply.

use std::net::SocketAddr;
use std::path::PathBuf;

use anyhow::bail;

/// How the service runs. [`Default`] gives the documented defaults.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ServeConfig {
    /// Address to listen on.
    pub addr: SocketAddr,
    /// The registry (`registry.sqlite`) and the campaign directories (`campaigns/<id>/`).
    pub data: PathBuf,
    /// Where named scenarios in submitted specs are looked up (as `campaign run --campaigns`).
    pub campaigns: PathBuf,
    /// Campaigns flying at once; the rest wait in submission order.
    pub max_running: usize,
    /// Simulation threads, shared by all running campaigns (default: all cores).
    pub threads: Option<usize>,
    /// Require `Authorization: Bearer <token>` on every endpoint but /healthz.
    pub token: Option<String>,
    /// Largest request body accepted.
    pub max_body_bytes: usize,
    /// Most runs one campaign may ask for.
    pub max_runs: u64,
    /// Allow listening on a non-loopback address without a token.
    pub allow_public_bind: bool,
    /// Niceness of the simulation threads (0–19): higher leaves more CPU to
    /// the threads answering requests while campaigns saturate the cores.
    pub sim_nice: i32,
}

impl Default for ServeConfig {
    fn default() -> Self {
        Self {
            addr: SocketAddr::from(([127, 0, 0, 1], 8080)),
            data: PathBuf::from("gauntlet-data"),
            campaigns: PathBuf::from("campaigns"),
            max_running: 1,
            threads: None,
            token: None,
            max_body_bytes: 1 << 20,
            max_runs: 1_000_000,
            allow_public_bind: false,
            sim_nice: 10,
        }
    }
}

impl ServeConfig {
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
        if !(0..=19).contains(&self.sim_nice) {
            bail!("--sim-nice must be in 0..=19, got {}", self.sim_nice);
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

    /// The simulation threads: as set, or every core.
    pub fn threads(&self) -> usize {
        self.threads
            .unwrap_or_else(gauntlet_campaign::pool::all_cores)
    }
}
