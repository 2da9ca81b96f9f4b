//! Bearer tokens: every route but `/healthz` needs one, compared exactly.

use axum::body::Body;
use axum::http::{Request, StatusCode};
use gauntlet_service::ROUTES;

use crate::support::{call, get, Api, Seen, TOKEN};

#[tokio::test]
async fn every_route_but_healthz_is_401_without_the_token() {
    let api = Api::start("auth", Some(TOKEN), 1);
    let r = &api.router;
    let mut seen = Seen::new("every_route_but_healthz_is_401_without_the_token");
    for (method, path) in ROUTES {
        let uri = path.replace("{id}", "x").replace("{k}", "0");
        let req = Request::builder()
            .method(*method)
            .uri(&uri)
            .body(Body::empty())
            .unwrap();
        if *path == "/healthz" {
            seen.check(r, (method, path), req, StatusCode::OK).await;
        } else {
            let resp = seen
                .check(r, (method, path), req, StatusCode::UNAUTHORIZED)
                .await;
            assert_eq!(resp.error().0, "unauthorized");
        }
    }
}

#[tokio::test]
async fn a_wrong_token_is_401_saying_so() {
    let api = Api::start("wrong-token", Some(TOKEN), 1);
    let wrong = call(&api.router, get("/v1/campaigns", Some("s3cret-tokeN"))).await;
    assert_eq!(wrong.status, StatusCode::UNAUTHORIZED);
    assert!(wrong.error().1.contains("wrong"));
}
