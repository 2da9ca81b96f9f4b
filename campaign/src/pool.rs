//! The simulation thread pool: the command line and the service fly on the same kind.

/// A rayon pool of `threads` threads (at least one) named `gauntlet-sim-<i>`,
/// at niceness `nice` (0 = unchanged), so that a service's request threads
/// win the CPU when both compete.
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

/// Every core this process may use (1 if that cannot be known).
pub fn all_cores() -> usize {
    std::thread::available_parallelism().map_or(1, |n| n.get())
}
