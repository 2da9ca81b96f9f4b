//! The OpenAPI 3 document, checked in as `openapi.json` and served as is.
//! Tests hold it to the router: the same paths and methods as
//! [`ROUTES`](crate::routes::ROUTES), and per operation exactly the status
//! codes the handlers were seen to return.

pub const DOCUMENT: &str = include_str!("openapi.json");
