//! `gauntlet serve`: the flags, turned into the service's settings.

use std::net::SocketAddr;
use std::path::PathBuf;

use clap::Args;
use gauntlet_service::ServeConfig;

/// The HTTP service's flags (defaults as [`ServeConfig::default`]).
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

impl From<ServeArgs> for ServeConfig {
    fn from(a: ServeArgs) -> Self {
        Self {
            addr: a.addr,
            data: a.data,
            campaigns: a.campaigns,
            max_running: a.max_running,
            threads: a.threads,
            token: a.token,
            max_body_bytes: a.max_body_bytes,
            max_runs: a.max_runs,
            allow_public_bind: a.allow_public_bind,
            sim_nice: a.sim_nice,
        }
    }
}

/// Serves until Ctrl-C or SIGTERM.
pub fn run(a: ServeArgs) -> anyhow::Result<()> {
    gauntlet_service::serve(a.into())
}

#[cfg(test)]
mod tests {
    use super::*;
    use clap::Parser;

    #[derive(Parser)]
    struct Cli {
        #[command(flatten)]
        serve: ServeArgs,
    }

    /// The flags' defaults are the library's defaults.
    #[test]
    fn flag_defaults_are_the_service_defaults() {
        let mut parsed: ServeConfig = Cli::parse_from(["gauntlet"]).serve.into();
        // GAUNTLET_TOKEN may be set where the tests run; the rest may not differ.
        parsed.token = None;
        assert_eq!(parsed, ServeConfig::default());
    }
}
