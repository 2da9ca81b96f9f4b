//! Shared nothing: the acceptance suite lives in `suite/physics`.
