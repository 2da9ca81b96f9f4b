//! The queue: at most K campaigns fly at once, the rest wait in submission
//! order. A dispatcher thread starts campaigns as slots free up; each
//! campaign is driven by its own std thread on the one simulation pool
//! shared by all (never on tokio's workers).

use std::collections::HashMap;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Condvar, Mutex, MutexGuard};
use std::thread::JoinHandle;
use std::time::Duration;

use gauntlet_engine::campaign::spec::RunPlan;
use gauntlet_engine::control::report::FlightReport;

use crate::metrics::Metrics;
use crate::progress::LiveProgress;
use crate::registry::{Entry, Registry, Status};
use gauntlet_campaign::runner::{run_missing_on, FlushPolicy};

/// How a run is flown (the real flight, or a stand-in in tests).
pub type SharedFly = Arc<dyn Fn(&RunPlan) -> Result<FlightReport, String> + Send + Sync>;

struct Running {
    cancel: Arc<AtomicBool>,
    progress: Arc<LiveProgress>,
    thread: Option<JoinHandle<()>>,
}

/// What a cancel request found.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum CancelOutcome {
    /// It was queued and is now cancelled.
    Cancelled,
    /// It is running and stops once its runs in flight finish.
    Stopping,
    /// It had already finished with this status.
    AlreadyFinal(Status),
    NotFound,
}

pub struct Scheduler {
    registry: Arc<Registry>,
    pool: Arc<rayon::ThreadPool>,
    max_running: usize,
    fly: SharedFly,
    metrics: Arc<Metrics>,
    flush: FlushPolicy,
    running: Mutex<HashMap<String, Running>>,
    wake: Condvar,
    shutting_down: AtomicBool,
}

impl Scheduler {
    pub fn new(
        registry: Arc<Registry>,
        pool: Arc<rayon::ThreadPool>,
        max_running: usize,
        fly: SharedFly,
        metrics: Arc<Metrics>,
        flush: FlushPolicy,
    ) -> Arc<Self> {
        Arc::new(Self {
            registry,
            pool,
            max_running: max_running.max(1),
            fly,
            metrics,
            flush,
            running: Mutex::new(HashMap::new()),
            wake: Condvar::new(),
            shutting_down: AtomicBool::new(false),
        })
    }

    fn lock(&self) -> MutexGuard<'_, HashMap<String, Running>> {
        self.running.lock().unwrap_or_else(|p| p.into_inner())
    }

    /// Starts the dispatcher thread. Campaigns that were running when the
    /// server last stopped start first (the engine's parts make their
    /// resumption exact), then the queued ones in order.
    pub fn start(self: &Arc<Self>) -> anyhow::Result<()> {
        let me = self.clone();
        std::thread::Builder::new()
            .name("gauntlet-dispatch".into())
            .spawn(move || me.dispatch())?;
        Ok(())
    }

    /// Tells the dispatcher that a campaign was submitted or finished.
    pub fn notify(&self) {
        self.wake.notify_all();
    }

    fn dispatch(self: Arc<Self>) {
        let mut running = self.lock();
        loop {
            if self.shutting_down.load(Ordering::SeqCst) {
                return;
            }
            while running.len() < self.max_running {
                let skip: Vec<String> = running.keys().cloned().collect();
                match self.registry.next_to_start(&skip) {
                    Ok(Some(e)) => self.launch(e, &mut running),
                    Ok(None) => break,
                    Err(e) => {
                        eprintln!("gauntlet serve: reading the registry: {e:#}");
                        break;
                    }
                }
            }
            // The timeout only guards against a lost wake-up.
            running = self
                .wake
                .wait_timeout(running, Duration::from_secs(1))
                .unwrap_or_else(|p| p.into_inner())
                .0;
        }
    }

    /// Starts `e` (under the lock, so a concurrent cancel sees it either
    /// queued in the registry or in `running`).
    fn launch(self: &Arc<Self>, e: Entry, running: &mut HashMap<String, Running>) {
        let fail = |msg: String| {
            eprintln!("gauntlet serve: campaign {}: {msg}", e.id);
            if let Err(err) = self.registry.finish(&e.id, Status::Failed, Some(&msg)) {
                eprintln!("gauntlet serve: recording the failure of {}: {err:#}", e.id);
            }
        };
        if e.cancel_requested {
            // Cancelled while running, then the server stopped before it did.
            if let Err(err) = self.registry.finish(&e.id, Status::Cancelled, None) {
                eprintln!("gauntlet serve: {err:#}");
            }
            return;
        }
        let (dir, meta, campaign) = match gauntlet_campaign::spec_file::open_campaign(&e.dir) {
            Ok(x) => x,
            Err(err) => return fail(format!("opening {}: {err:#}", e.dir.display())),
        };
        if meta.status == Status::Completed {
            // It completed, then the server stopped before recording it:
            // record it, and leave its directory as it is.
            if let Err(err) = self.registry.finish(&e.id, Status::Completed, None) {
                eprintln!("gauntlet serve: {err:#}");
            }
            return;
        }
        if let Err(err) = self.registry.mark_running(&e.id) {
            return fail(format!("{err:#}"));
        }
        let cancel = Arc::new(AtomicBool::new(false));
        let progress = Arc::new(LiveProgress::new(
            meta.counts.total,
            meta.counts.done,
            meta.counts.failed,
            self.metrics.clone(),
        ));
        let me = self.clone();
        let (c, p, id) = (cancel.clone(), progress.clone(), e.id.clone());
        let thread = std::thread::Builder::new()
            .name(format!("gauntlet-campaign-{}", e.id))
            .spawn(move || {
                let result =
                    run_missing_on(&me.pool, &dir, meta, &campaign, &c, &*p, &*me.fly, me.flush);
                me.finished(&id, result);
            });
        match thread {
            Ok(t) => {
                running.insert(
                    e.id.clone(),
                    Running {
                        cancel,
                        progress,
                        thread: Some(t),
                    },
                );
            }
            Err(err) => fail(format!("starting its thread: {err}")),
        }
    }

    fn finished(&self, id: &str, result: anyhow::Result<gauntlet_campaign::store::CampaignMeta>) {
        let mut running = self.lock();
        running.remove(id);
        let record = match result {
            Ok(meta) if meta.status == Status::Completed => Some((Status::Completed, None)),
            // Stopped by a shutdown rather than a cancel: it stays `running`
            // in the registry and resumes at the next start.
            Ok(_) if self.shutting_down.load(Ordering::SeqCst) => None,
            Ok(_) => Some((Status::Cancelled, None)),
            Err(e) => Some((Status::Failed, Some(format!("{e:#}")))),
        };
        if let Some((status, error)) = record {
            if let Err(e) = self.registry.finish(id, status, error.as_deref()) {
                eprintln!(
                    "gauntlet serve: recording {id} as {}: {e:#}",
                    status.as_str()
                );
            }
        }
        drop(running);
        self.notify();
    }

    /// Live progress of a campaign this process is flying.
    pub fn progress(&self, id: &str) -> Option<Arc<LiveProgress>> {
        self.lock().get(id).map(|r| r.progress.clone())
    }

    pub fn cancel(&self, id: &str) -> anyhow::Result<CancelOutcome> {
        let running = self.lock();
        if let Some(r) = running.get(id) {
            self.registry.request_cancel(id)?;
            r.cancel.store(true, Ordering::SeqCst);
            return Ok(CancelOutcome::Stopping);
        }
        if self.registry.cancel_queued(id)? {
            return Ok(CancelOutcome::Cancelled);
        }
        Ok(match self.registry.get(id)? {
            None => CancelOutcome::NotFound,
            // Running in the registry but not here: it was running at the
            // last stop and is about to resume; record the wish and let
            // `launch` honour it.
            Some(e) if e.status == Status::Running => {
                self.registry.request_cancel(id)?;
                CancelOutcome::Stopping
            }
            Some(e) => CancelOutcome::AlreadyFinal(e.status),
        })
    }

    /// Stops every running campaign after its runs in flight (which are
    /// written), leaving them `running` in the registry to resume at the
    /// next start.
    pub fn shutdown(&self) {
        self.shutting_down.store(true, Ordering::SeqCst);
        let threads: Vec<JoinHandle<()>> = {
            let mut running = self.lock();
            running
                .values_mut()
                .filter_map(|r| {
                    r.cancel.store(true, Ordering::SeqCst);
                    r.thread.take()
                })
                .collect()
        };
        self.notify();
        for t in threads {
            let _ = t.join();
        }
    }
}
