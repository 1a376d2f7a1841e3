//! The OpenAPI 3.1 document at `/openapi.json`, generated from the handlers' annotations and
//! the response types, so it cannot drift from the code.

use utoipa::openapi::security::{HttpAuthScheme, HttpBuilder, SecurityScheme};
use utoipa::{Modify, OpenApi};

use super::{api, events, motion};

#[derive(OpenApi)]
#[openapi(
    info(title = "kinetrace", description = "Render and validate skeletal animation clips: the job service."),
    paths(
        api::submit, api::list, api::show, api::frames, api::cancel, api::retry, api::priority, api::frame, api::report,
        events::job_events, events::all_events, api::healthz, api::metrics, motion::motion_html
    ),
    components(schemas(
        super::views::JobView, super::views::FrameSpan, super::farm_runs::FarmRun, api::JobList, api::FramePage, api::ApiError, api::ApiProblem, api::PriorityBody,
        super::store::FrameCounts, super::store::FrameRow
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
            "/v1/jobs/{id}/motion.html",
            "/healthz",
            "/metrics",
        ] {
            assert!(doc["paths"].get(p).is_some(), "missing {p}");
        }
        assert!(doc["components"]["schemas"].get("JobView").is_some());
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
