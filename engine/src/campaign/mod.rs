//! Monte Carlo campaigns (issue #4): the pure parts — how run i's parameters
//! are sampled from (campaign seed, i) alone.

pub mod dispersion;
pub mod distribution;
pub mod margin;
pub mod rare_event;
pub mod rare_report;
pub mod sampling;
pub mod schema;
pub mod spec;
pub mod stopping;
pub mod verdict;
