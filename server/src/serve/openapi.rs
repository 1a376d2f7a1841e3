//! The OpenAPI 3.1 document at `/openapi.json`, generated from the handlers' annotations and
//! the response types, so it cannot drift from the code. Every operation also documents the
//! answers any route can give ([`ErrorResponses`]): 401 where the token is needed, and as
//! `default` the `ApiError` body every other 4xx and 5xx has (axum's own rejections included,
//! see `responses`).

use utoipa::openapi::security::{HttpAuthScheme, HttpBuilder, SecurityScheme};
use utoipa::{Modify, OpenApi};

use utoipa::openapi::{ContentBuilder, Ref, RefOr, ResponseBuilder};

use super::{api, events, motion, session};

#[derive(OpenApi)]
#[openapi(
    info(title = "kinetrace", description = "Render and validate skeletal animation clips: the job service."),
    paths(
        api::submit, api::list, api::show, api::frames, api::cancel, api::retry, api::priority, api::frame, api::report,
        events::job_events, events::all_events, api::healthz, api::metrics, super::lifecycle::delete,
        super::server_config::show, session::login, session::state, session::logout, super::job_spec::spec, motion::motion_html
    ),
    components(schemas(
        super::views::JobView, super::views::FrameSpan, super::farm_runs::FarmRun, api::JobList, api::FramePage, api::ApiError, super::api_error::ApiProblem, api::PriorityBody,
        super::store::FrameCounts, super::store::FrameRow, super::lifecycle::Deleted, api::Health,
        api::JobStateName, api::FrameStateName, super::api_error::PathSegment, super::server_config::ServerConfig,
        session::LoginBody, session::SessionState
    )),
    modifiers(&BearerToken, &ErrorResponses),
    tags((name = "jobs"), (name = "events"), (name = "service"))
)]
pub(crate) struct ApiDoc;

struct BearerToken;

impl Modify for BearerToken {
    fn modify(&self, openapi: &mut utoipa::openapi::OpenApi) {
        let components = openapi.components.get_or_insert_with(Default::default);
        components.add_security_scheme(
            "bearer",
            SecurityScheme::Http(HttpBuilder::new().scheme(HttpAuthScheme::Bearer).build()),
        );
    }
}

struct ErrorResponses;

impl Modify for ErrorResponses {
    fn modify(&self, openapi: &mut utoipa::openapi::OpenApi) {
        let error = |description: &str| {
            RefOr::T(
                ResponseBuilder::new()
                    .description(description)
                    .content(
                        "application/json",
                        ContentBuilder::new().schema(Some(Ref::from_schema_name("ApiError"))).build(),
                    )
                    .build(),
            )
        };
        for item in openapi.paths.paths.values_mut() {
            let operations = [&mut item.get, &mut item.post, &mut item.put, &mut item.delete, &mut item.patch];
            for op in operations.into_iter().flatten() {
                let responses = &mut op.responses.responses;
                if op.security.as_ref().is_some_and(|s| !s.is_empty()) {
                    responses.entry("401".into()).or_insert_with(|| {
                        error("no access token, or a wrong one: send `Authorization: Bearer <token>` or the page's session cookie")
                    });
                }
                responses.entry("default".into()).or_insert_with(|| {
                    error(
                        "any other error: a request that does not parse (400: form, JSON, path or query; 413; \
                         415: wrong content type), a wrong method (405), an unknown route (404), a full \
                         queue or a stopping server (429, 503), an internal error (500); always this body",
                    )
                });
            }
        }
    }
}

pub(crate) fn document() -> String {
    ApiDoc::openapi().to_pretty_json().expect("the OpenAPI document serialises")
}

#[cfg(test)]
mod tests {
    #[test]
    fn the_document_is_openapi_3_1_and_names_every_route() {
        let doc: serde_json::Value = serde_json::from_str(&super::document()).unwrap();
        assert!(doc["openapi"].as_str().unwrap().starts_with("3.1"), "{}", doc["openapi"]);
        for p in [
            "/v1/jobs",
            "/v1/jobs/{id}",
            "/v1/jobs/{id}/events",
            "/v1/jobs/{id}/cancel",
            "/v1/jobs/{id}/retry",
            "/v1/jobs/{id}/frames",
            "/v1/jobs/{id}/frames/{frame}",
            "/v1/jobs/{id}/report",
            "/v1/jobs/{id}/motion.html",
            "/healthz",
            "/metrics",
            "/v1/config",
        ] {
            assert!(doc["paths"].get(p).is_some(), "missing {p}");
        }
        assert!(doc["components"]["schemas"].get("JobView").is_some());
        assert!(doc["paths"]["/v1/session"]["post"].is_object());
    }

    #[test]
    fn every_operation_documents_its_error_body_and_the_overlay_format() {
        let doc: serde_json::Value = serde_json::from_str(&super::document()).unwrap();
        let mut operations = 0;
        for (path, item) in doc["paths"].as_object().unwrap() {
            for (method, op) in item.as_object().unwrap() {
                operations += 1;
                let default = &op["responses"]["default"]["content"]["application/json"]["schema"]["$ref"];
                assert_eq!(default, "#/components/schemas/ApiError", "{method} {path}");
                if op.get("security").is_some() {
                    assert!(op["responses"]["401"].is_object(), "{method} {path} lacks its 401");
                }
            }
        }
        assert!(operations >= 16, "{operations}");
        let frame = &doc["paths"]["/v1/jobs/{id}/frames/{frame}"]["get"];
        let format = frame["parameters"].as_array().unwrap().iter().find(|p| p["name"] == "format").unwrap();
        assert!(format["description"].as_str().unwrap().contains("checks"), "{format}");
        let row = &doc["components"]["schemas"]["FrameRow"]["properties"];
        assert!(row["checks_png_sha256"].is_object() && row["masks"].is_object(), "{row}");
    }

    #[test]
    fn the_document_gives_the_values_the_server_checks() {
        let doc: serde_json::Value = serde_json::from_str(&super::document()).unwrap();
        let schemas = &doc["components"]["schemas"];
        // A problem's path is keys (strings) and indices (integers), as the server sends it.
        let segment = serde_json::to_string(&schemas["PathSegment"]).unwrap();
        assert!(segment.contains("\"string\"") && segment.contains("\"integer\""), "{segment}");
        assert_eq!(schemas["ApiProblem"]["properties"]["path"]["items"]["$ref"], "#/components/schemas/PathSegment");
        let states: Vec<&str> =
            schemas["JobStateName"]["enum"].as_array().unwrap().iter().map(|v| v.as_str().unwrap()).collect();
        assert_eq!(states, super::api::JOB_STATE_NAMES);
        let frame_states: Vec<&str> =
            schemas["FrameStateName"]["enum"].as_array().unwrap().iter().map(|v| v.as_str().unwrap()).collect();
        assert_eq!(frame_states, super::api::FRAME_STATES);
        let priority = &schemas["PriorityBody"]["properties"]["priority"];
        assert_eq!((priority["minimum"].as_i64(), priority["maximum"].as_i64()), (Some(0), Some(100)), "{priority}");
        assert!(doc["paths"]["/v1/jobs/{id}"].get("delete").is_some());
    }

    #[test]
    fn a_refused_submission_documents_each_problem_s_parts() {
        let doc: serde_json::Value = serde_json::from_str(&super::document()).unwrap();
        let schemas = &doc["components"]["schemas"];
        let error = &schemas["ApiError"]["properties"];
        assert!(error["errors"].is_object() && error["problems"].is_object(), "{error}");
        let problem = &schemas["ApiProblem"]["properties"];
        for field in ["kind", "file", "line", "field", "path", "message"] {
            assert!(problem[field].is_object(), "ApiProblem lacks {field}: {problem}");
        }
        // The path's items are what is sent: strings (keys) or integers (indices).
        assert_eq!(problem["path"]["items"]["$ref"], "#/components/schemas/PathSegment", "{problem}");
        let kinds: Vec<&str> = schemas["PathSegment"]["oneOf"]
            .as_array()
            .unwrap_or_else(|| panic!("{}", schemas["PathSegment"]))
            .iter()
            .map(|s| s["type"].as_str().unwrap())
            .collect();
        assert_eq!(kinds, ["string", "integer"]);
    }
}
