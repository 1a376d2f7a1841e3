//! The OpenAPI 3.1 document at `/openapi.json`, generated from the handlers' annotations and
//! the response types, so it cannot drift from the code.

use utoipa::openapi::security::{HttpAuthScheme, HttpBuilder, SecurityScheme};
use utoipa::{Modify, OpenApi};

use super::{api, events};

#[derive(OpenApi)]
#[openapi(
    info(title = "kinetrace", description = "Render and validate skeletal animation clips: the job service."),
    paths(
        api::submit, api::list, api::show, api::frames, api::cancel, api::retry, api::priority, api::frame, api::report,
        events::job_events, events::all_events, api::healthz, api::metrics, super::lifecycle::delete,
        super::server_config::show
    ),
    components(schemas(
        super::views::JobView, super::views::FrameSpan, super::farm_runs::FarmRun, api::JobList, api::FramePage, api::ApiError, api::ApiProblem, api::PriorityBody,
        super::store::FrameCounts, super::store::FrameRow, super::lifecycle::Deleted, api::Health,
        api::JobStateName, api::FrameStateName, api::PathSegment, super::server_config::ServerConfig
    )),
    modifiers(&BearerToken),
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
            "/healthz",
            "/metrics",
            "/v1/config",
        ] {
            assert!(doc["paths"].get(p).is_some(), "missing {p}");
        }
        assert!(doc["components"]["schemas"].get("JobView").is_some());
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
    }
}
