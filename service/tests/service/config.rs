//! `ServeConfig::validate`: what may listen where.

use crate::support::{args, temp_data, TOKEN};

#[test]
fn without_a_token_only_loopback_unless_allowed() {
    let data = temp_data("bind");
    let data = data.path();
    let mut a = args(data, None, 1);
    a.addr = "0.0.0.0:8080".parse().unwrap();
    let e = a.validate().unwrap_err().to_string();
    assert!(
        e.contains("--token") && e.contains("--allow-public-bind"),
        "{e}"
    );
    a.allow_public_bind = true;
    a.validate().unwrap();
    let mut b = args(data, Some(TOKEN), 1);
    b.addr = "0.0.0.0:8080".parse().unwrap();
    b.validate().unwrap();
    let mut c = args(data, None, 1);
    c.addr = "[::1]:8080".parse().unwrap();
    c.validate().unwrap();
}
