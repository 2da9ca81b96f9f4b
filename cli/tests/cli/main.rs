//! The `gauntlet` binary end to end: what a user types and what they get.
//! One test binary, one module per topic, shared helpers in `support`.

mod support;

mod bench;
mod browser;
mod campaign;
mod compare;
mod compare_rare;
mod examples;
mod fly;
mod k8s;
mod plant;
mod rare;
mod report;
mod s3;
mod search;
mod sensitivity;
mod serve;
mod serve_rare;
mod serve_s3;
mod serve_slurm;
mod shard;
mod slurm;
mod summary;
