//! The OpenAPI document against the router: the same routes, the statuses
//! the handlers return (see `support::COVERAGE`), and the fallbacks.

use std::collections::BTreeSet;

use axum::body::Body;
use axum::http::{header, Request, StatusCode};
use gauntlet_service::ROUTES;

use crate::support::{call, coverage, documented, get, openapi, Api, Seen, COVERAGE, TOKEN};

#[test]
fn openapi_lists_exactly_the_routes_of_the_router() {
    let doc = openapi();
    let mut documented = BTreeSet::new();
    for (path, item) in doc["paths"].as_object().unwrap() {
        for method in item.as_object().unwrap().keys() {
            documented.insert((method.to_uppercase(), path.clone()));
        }
    }
    let routed: BTreeSet<_> = ROUTES
        .iter()
        .map(|(m, p)| (m.to_string(), p.to_string()))
        .collect();
    assert_eq!(documented, routed);
}

/// Every route of `ROUTES` is served by the router (not its 404/405 fallbacks).
#[tokio::test]
async fn every_listed_route_is_routed() {
    let api = Api::start("routed", None, 1);
    for (method, path) in ROUTES {
        let uri = path.replace("{id}", "no-such-id").replace("{k}", "0");
        let req = Request::builder()
            .method(*method)
            .uri(&uri)
            .header(header::CONTENT_TYPE, "application/json")
            .body(Body::from("{}"))
            .unwrap();
        let r = call(&api.router, req).await;
        let fallback = r.status == StatusCode::METHOD_NOT_ALLOWED
            || (r.status == StatusCode::NOT_FOUND && r.error().1.contains("no such endpoint"));
        assert!(!fallback, "{method} {uri} is not routed: {}", r.status);
    }
}

/// The document's status codes per operation are exactly those the tests
/// see: each test checks on the fly that what it sees is documented and, on
/// drop, that it saw its `COVERAGE` rows; here the rows together must be
/// the document's codes, so each documented code is produced by a test.
#[test]
fn the_document_lists_exactly_the_statuses_the_tests_see() {
    assert_eq!(documented(), coverage(None));
    let mut keys = BTreeSet::new();
    for (test, method, route, _) in COVERAGE {
        assert!(
            keys.insert((test, method, route)),
            "{test}: {method} {route} listed twice in COVERAGE"
        );
    }
}

#[tokio::test]
async fn the_served_document_is_the_openapi_document() {
    let api = Api::start("openapi", Some(TOKEN), 1);
    let mut seen = Seen::new("the_served_document_is_the_openapi_document");
    let doc = seen
        .check(
            &api.router,
            ("GET", "/v1/openapi.json"),
            get("/v1/openapi.json", Some(TOKEN)),
            StatusCode::OK,
        )
        .await
        .json();
    assert_eq!(doc, openapi());
}

/// Unknown endpoints and methods come out in the error shape too.
#[tokio::test]
async fn unknown_endpoints_are_404_and_unknown_methods_405_in_the_error_shape() {
    let api = Api::start("fallbacks", Some(TOKEN), 1);
    let r = &api.router;
    let nf = call(r, get("/v2/nothing", Some(TOKEN))).await;
    assert_eq!(nf.status, StatusCode::NOT_FOUND);
    nf.error();
    let na = call(
        r,
        Request::delete("/v1/campaigns")
            .header(header::AUTHORIZATION, format!("Bearer {TOKEN}"))
            .body(Body::empty())
            .unwrap(),
    )
    .await;
    assert_eq!(na.status, StatusCode::METHOD_NOT_ALLOWED);
    na.error();
}
