//! Sampling plans (being written).
