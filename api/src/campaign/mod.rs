//! Campaigns on disk: running, resuming, replaying and summarising them.

pub mod parquet_io;
pub mod row;
pub mod runner;
pub mod store;
