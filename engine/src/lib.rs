//! Gauntlet's flight physics (paper §2 and Appendix A).
#![deny(missing_docs)]

pub mod config_error;
pub mod wind;

pub use config_error::ConfigError;
