//! `POST /v1/campaigns`: the accepted bodies, and every way a submission fails.

use axum::http::{header, StatusCode};
use serde_json::Value;

use crate::support::{call, get, post, spec, Api, Seen, TOKEN};

const C: (&str, &str) = ("POST", "/v1/campaigns");
const T: Option<&str> = Some(TOKEN);

#[tokio::test]
async fn submit_toml_is_202_queued_with_its_location() {
    let api = Api::start("submit-toml", T, 1);
    let mut seen = Seen::new("submit_toml_is_202_queued_with_its_location");
    let ok = seen
        .check(
            &api.router,
            C,
            post(
                "/v1/campaigns",
                T,
                Some("application/toml"),
                spec("hover", 6),
            ),
            StatusCode::ACCEPTED,
        )
        .await;
    let sub = ok.json();
    let id = sub["id"].as_str().unwrap().to_string();
    assert_eq!(
        (sub["status"].as_str(), sub["runs"].as_u64()),
        (Some("queued"), Some(6))
    );
    assert_eq!(ok.headers[header::LOCATION], format!("/v1/campaigns/{id}"));
}

#[tokio::test]
async fn submit_json_is_202() {
    let api = Api::start("submit-json", T, 1);
    let mut seen = Seen::new("submit_json_is_202");
    let as_json: Value = {
        let s: gauntlet_engine::campaign::spec::CampaignSpec =
            toml::from_str(&spec("hover", 3)).unwrap();
        serde_json::to_value(s).unwrap()
    };
    seen.check(
        &api.router,
        C,
        post(
            "/v1/campaigns",
            T,
            Some("application/json"),
            as_json.to_string(),
        ),
        StatusCode::ACCEPTED,
    )
    .await;
}

/// curl's default form type is read as TOML, and a named scenario resolves
/// against --campaigns, as on the CLI.
#[tokio::test]
async fn a_form_encoded_body_is_toml_and_a_named_scenario_resolves() {
    let api = Api::start("submit-named", T, 1);
    let r = &api.router;
    let mut seen = Seen::new("a_form_encoded_body_is_toml_and_a_named_scenario_resolves");
    let smoke = std::fs::read_to_string(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../campaigns/smoke.toml"
    ))
    .unwrap()
    .replace("runs = 24", "runs = 1");
    let named = seen
        .check(
            r,
            C,
            post(
                "/v1/campaigns",
                T,
                Some("application/x-www-form-urlencoded"),
                smoke,
            ),
            StatusCode::ACCEPTED,
        )
        .await
        .json();
    let shown = call(
        r,
        get(
            &format!("/v1/campaigns/{}", named["id"].as_str().unwrap()),
            T,
        ),
    )
    .await
    .json();
    assert_eq!(shown["scenario_source"], "paper/s3");
    assert_eq!(shown["spec"]["scenario"]["name"], "s3");
}

/// Submits `body` as `ctype` to a fresh service, expecting `want`; returns
/// the error's code and message.
async fn rejected(
    test: &'static str,
    ctype: &str,
    body: String,
    want: StatusCode,
) -> (String, String) {
    let api = Api::start("submit-error", T, 1);
    let mut seen = Seen::new(test);
    seen.check(
        &api.router,
        C,
        post("/v1/campaigns", T, Some(ctype), body),
        want,
    )
    .await
    .error()
}

#[tokio::test]
async fn malformed_json_is_400_invalid_json_with_the_line() {
    let e = rejected(
        "malformed_json_is_400_invalid_json_with_the_line",
        "application/json",
        "{\"name\": \"x\",\n \"seed\": ".into(),
        StatusCode::BAD_REQUEST,
    )
    .await;
    assert_eq!(e.0, "invalid_json");
    assert!(e.1.contains("line 2"), "{}", e.1);
}

#[tokio::test]
async fn malformed_toml_is_400_invalid_toml_with_the_line() {
    let e = rejected(
        "malformed_toml_is_400_invalid_toml_with_the_line",
        "application/toml",
        "name = \"x\"\nseed = = 3\n".into(),
        StatusCode::BAD_REQUEST,
    )
    .await;
    assert_eq!(e.0, "invalid_toml");
    assert!(e.1.contains("line 2"), "{}", e.1);
}

#[tokio::test]
async fn an_unsupported_content_type_is_415_naming_the_accepted_ones() {
    let e = rejected(
        "an_unsupported_content_type_is_415_naming_the_accepted_ones",
        "text/plain",
        spec("hover", 2),
        StatusCode::UNSUPPORTED_MEDIA_TYPE,
    )
    .await;
    assert!(
        e.1.contains("text/plain") && e.1.contains("application/toml"),
        "{}",
        e.1
    );
}

#[tokio::test]
async fn a_body_over_the_limit_is_413_with_the_limit() {
    let big = format!("{}\n# {}\n", spec("hover", 2), "x".repeat(20_000));
    let e = rejected(
        "a_body_over_the_limit_is_413_with_the_limit",
        "application/toml",
        big,
        StatusCode::PAYLOAD_TOO_LARGE,
    )
    .await;
    assert!(e.1.contains("16384 bytes"), "{}", e.1);
}

#[tokio::test]
async fn an_unknown_field_is_422() {
    let e = rejected(
        "an_unknown_field_is_422",
        "application/toml",
        spec("hover", 2) + "bogus = 1\n",
        StatusCode::UNPROCESSABLE_ENTITY,
    )
    .await;
    assert!(e.1.contains("unknown field `bogus`"), "{}", e.1);
}

#[tokio::test]
async fn more_runs_than_allowed_is_422_too_many_runs() {
    let e = rejected(
        "more_runs_than_allowed_is_422_too_many_runs",
        "application/toml",
        spec("hover", 1001),
        StatusCode::UNPROCESSABLE_ENTITY,
    )
    .await;
    assert_eq!(e.0, "too_many_runs");
    assert!(e.1.contains("1000"), "{}", e.1);
}

#[tokio::test]
async fn inverted_range_is_422_with_line_and_column() {
    let bad_dist = spec("hover", 2).replace("low = 0.8, high = 1.2", "low = 1.2, high = 0.8");
    let e = rejected(
        "inverted_range_is_422_with_line_and_column",
        "application/toml",
        bad_dist,
        StatusCode::UNPROCESSABLE_ENTITY,
    )
    .await;
    assert!(
        e.1.contains("dispersions.mass_scale") && e.1.contains("(line 12, column 1)"),
        "{}",
        e.1
    );
}

#[tokio::test]
async fn an_unknown_named_scenario_is_422() {
    let e = rejected(
        "an_unknown_named_scenario_is_422",
        "application/json",
        r#"{"name":"x","seed":1,"runs":2,"scenario":"no/such"}"#.into(),
        StatusCode::UNPROCESSABLE_ENTITY,
    )
    .await;
    assert!(
        e.1.starts_with("scenario: no scenario named `no/such`"),
        "{}",
        e.1
    );
}
