//! `gauntlet serve`: the HTTP service over the campaign engine (issue #5).
//!
//! tokio serves HTTP; simulations run on one rayon pool (niced) shared by
//! all running campaigns, driven from std threads; the registry is SQLite
//! under `--data`, the results the engine's campaign directories.

pub mod auth;
pub mod config;
pub mod errors;
pub mod metrics;
pub mod openapi;
pub mod progress;
pub mod queue;
pub mod registry;
pub mod routes;
pub mod rows;
pub mod stats;
#[cfg(test)]
mod tests;

use std::sync::Arc;

use anyhow::Context;

pub use config::ServeArgs;
use queue::{Scheduler, SharedFly};
use registry::Registry;
use routes::App;

use crate::campaign::runner::{fly_plan, FlushPolicy};

/// The simulation pool: `threads` threads at niceness `nice`, so that the
/// threads answering requests win the CPU when both compete.
pub fn sim_pool(threads: usize, nice: i32) -> anyhow::Result<rayon::ThreadPool> {
    Ok(rayon::ThreadPoolBuilder::new()
        .num_threads(threads.max(1))
        .thread_name(|i| format!("gauntlet-sim-{i}"))
        .start_handler(move |_| {
            if nice > 0 {
                // Linux: PRIO_PROCESS with a thread id sets that thread's
                // niceness only. Failure just leaves the default priority.
                // SAFETY: plain system calls on the calling thread.
                unsafe {
                    let tid = libc::syscall(libc::SYS_gettid) as libc::id_t;
                    libc::setpriority(libc::PRIO_PROCESS, tid, nice);
                }
            }
        })
        .build()?)
}

/// Everything `serve` builds before listening: the state and the router.
pub fn build(
    args: &ServeArgs,
    fly: SharedFly,
    flush: FlushPolicy,
) -> anyhow::Result<(Arc<App>, axum::Router)> {
    std::fs::create_dir_all(&args.data)
        .with_context(|| format!("creating --data {}", args.data.display()))?;
    let registry = Arc::new(Registry::open(&args.data.join("registry.sqlite"))?);
    let metrics = Arc::new(metrics::Metrics::default());
    let pool = Arc::new(sim_pool(args.threads(), args.sim_nice)?);
    let scheduler = Scheduler::new(
        registry.clone(),
        pool.clone(),
        args.max_running,
        fly,
        metrics.clone(),
        flush,
    );
    let app = Arc::new(App::new(
        registry,
        scheduler.clone(),
        metrics,
        pool,
        &args.data,
        args.campaigns.clone(),
        args.max_runs,
        args.max_body_bytes,
    )?);
    scheduler.start()?;
    let router = routes::router(app.clone(), args.token.clone());
    Ok((app, router))
}

pub fn run(args: ServeArgs) -> anyhow::Result<()> {
    args.validate()?;
    let (app, router) = build(&args, Arc::new(fly_plan), FlushPolicy::default())?;
    // tokio's workers only serve HTTP; two are plenty and keep the
    // simulation pool's cores for flights.
    let rt = tokio::runtime::Builder::new_multi_thread()
        .worker_threads(2)
        .enable_all()
        .build()?;
    rt.block_on(async {
        let listener = tokio::net::TcpListener::bind(args.addr)
            .await
            .with_context(|| format!("listening on {}", args.addr))?;
        eprintln!(
            "gauntlet serve: listening on http://{} (data in {}, {} simulation threads, at most {} campaigns at once)",
            listener.local_addr()?,
            args.data.display(),
            args.threads(),
            args.max_running
        );
        axum::serve(listener, router)
            .with_graceful_shutdown(stop_signal())
            .await?;
        anyhow::Ok(())
    })?;
    eprintln!("gauntlet serve: stopping; running campaigns resume at the next start");
    app.scheduler.shutdown();
    Ok(())
}

/// Ctrl-C or SIGTERM.
async fn stop_signal() {
    let term = async {
        match tokio::signal::unix::signal(tokio::signal::unix::SignalKind::terminate()) {
            Ok(mut s) => {
                s.recv().await;
            }
            Err(_) => std::future::pending::<()>().await,
        }
    };
    tokio::select! {
        _ = tokio::signal::ctrl_c() => {}
        _ = term => {}
    }
}
