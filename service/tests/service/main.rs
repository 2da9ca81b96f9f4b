//! In-process tests of the service (tower `oneshot` on the real router):
//! every endpoint, every error, auth, the queue, restart, and the OpenAPI
//! document against what the handlers do. One test binary; each test starts
//! its own service on its own temporary directory, so they run in parallel.

mod support;

mod auth;
mod campaigns;
mod cancel;
mod compare;
mod compare_rare;
mod config;
mod confined;
mod metrics;
mod openapi;
mod report;
mod results;
mod scheduler;
mod stats;
mod stop;
mod submit;
