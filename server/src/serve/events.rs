//! Server-Sent Events. Every event is a row of the store with an increasing id, so a client
//! that lost its connection sends `Last-Event-ID` (browsers do this by themselves) and gets
//! exactly the events it missed; nothing lives only in memory.
//!
//! Event names: `state` (`{"state": ...}`), `frame_started` (`{"frame"}`), `frame_done` and `frame_skipped`
//! (`{"frame", "passed", "done", "total", "ms"}`), `check_failed` (`{"frame", "check",
//! "message"}`), `cancel_requested`, `priority`. Every data object also carries `job_id`
//! and `at` (Unix seconds). A job's stream ends once the job is completed, failed or
//! canceled and every event was sent.

use std::collections::VecDeque;
use std::convert::Infallible;
use std::sync::Arc;
use std::time::Duration;

use axum::extract::{Path, Query, State};
use axum::http::{HeaderMap, StatusCode};
use axum::response::sse::{Event, KeepAlive, Sse};
use axum::response::{IntoResponse, Response};
use futures_util::Stream;
use serde::Deserialize;
use utoipa::IntoParams;

use super::App;
use super::api_error::ApiError;
use super::store::EventRow;

#[derive(Debug, Deserialize, IntoParams)]
#[into_params(parameter_in = Query)]
pub(crate) struct EventParams {
    /// Start after this event id (as the `Last-Event-ID` header does).
    pub(crate) after: Option<i64>,
}

fn resume_point(headers: &HeaderMap, p: &EventParams) -> i64 {
    headers
        .get("last-event-id")
        .and_then(|v| v.to_str().ok())
        .and_then(|v| v.trim().parse().ok())
        .or(p.after)
        .unwrap_or(0)
}

fn terminal(state: &str) -> bool {
    matches!(state, "completed" | "failed" | "canceled")
}

struct Cursor {
    app: Arc<App>,
    job: Option<String>,
    after: i64,
    buffer: VecDeque<EventRow>,
    news: tokio::sync::watch::Receiver<i64>,
    stop: tokio::sync::watch::Receiver<bool>,
}

fn to_event(e: EventRow) -> Event {
    let mut data = e.data;
    if let Some(obj) = data.as_object_mut() {
        obj.insert("job_id".into(), e.job_id.into());
        obj.insert("at".into(), e.at.into());
    }
    Event::default().id(e.id.to_string()).event(e.kind).data(data.to_string())
}

fn stream(cursor: Cursor) -> impl Stream<Item = Result<Event, Infallible>> {
    futures_util::stream::unfold(cursor, |mut c| async move {
        loop {
            if let Some(e) = c.buffer.pop_front() {
                c.after = e.id;
                return Some((Ok(to_event(e)), c));
            }
            if *c.stop.borrow() {
                return None;
            }
            // Read the news mark before querying, so an event added meanwhile wakes us.
            c.news.borrow_and_update();
            let store = c.app.store.clone();
            let (job, after) = (c.job.clone(), c.after);
            let fetched = tokio::task::spawn_blocking(move || {
                let events = store.events_after(job.as_deref(), after, 500)?;
                let finished = match (&job, events.is_empty()) {
                    (Some(id), true) => store.job(id)?.is_none_or(|j| terminal(&j.state)),
                    _ => false,
                };
                Ok::<_, super::store::StoreError>((events, finished))
            })
            .await;
            match fetched {
                Ok(Ok((events, finished))) => {
                    if finished {
                        return None;
                    }
                    if !events.is_empty() {
                        c.buffer.extend(events);
                        continue;
                    }
                }
                _ => return None,
            }
            tokio::select! {
                _ = c.news.changed() => {}
                _ = c.stop.changed() => {}
                _ = tokio::time::sleep(Duration::from_secs(5)) => {}
            }
        }
    })
}

fn sse(app: Arc<App>, job: Option<String>, after: i64) -> Response {
    let cursor = Cursor {
        news: app.store.last_event.subscribe(),
        stop: app.stop_rx.clone(),
        app,
        job,
        after,
        buffer: VecDeque::new(),
    };
    Sse::new(stream(cursor)).keep_alive(KeepAlive::new().interval(Duration::from_secs(15))).into_response()
}

/// Follow one job's events (SSE); resumable with `Last-Event-ID`. Ends when the job has
/// finished and every event was sent.
#[utoipa::path(get, path = "/v1/jobs/{id}/events", tag = "events", params(("id" = String, Path), EventParams,
        ("Last-Event-ID" = Option<i64>, Header, description = "resume after this event id")),
    responses((status = 200, description = "the event stream", body = String, content_type = "text/event-stream"), (status = 404, body = ApiError)),
    security(("bearer" = [])))]
pub(crate) async fn job_events(
    State(app): State<Arc<App>>,
    Path(id): Path<String>,
    Query(p): Query<EventParams>,
    headers: HeaderMap,
) -> Result<Response, ApiError> {
    let key = id.clone();
    if app.db(move |s| s.job(&key)).await?.is_none() {
        return Err(ApiError::new(StatusCode::NOT_FOUND, format!("no job with id '{id}'")));
    }
    Ok(sse(app, Some(id), resume_point(&headers, &p)))
}

/// Follow every job's events (SSE), as the web page does; resumable with `Last-Event-ID`.
#[utoipa::path(get, path = "/v1/events", tag = "events", params(EventParams,
        ("Last-Event-ID" = Option<i64>, Header, description = "resume after this event id")),
    responses((status = 200, description = "the event stream", body = String, content_type = "text/event-stream")),
    security(("bearer" = [])))]
pub(crate) async fn all_events(
    State(app): State<Arc<App>>,
    Query(p): Query<EventParams>,
    headers: HeaderMap,
) -> Response {
    // A page that just opened wants what happens from now on, not the whole history.
    let after = match resume_point(&headers, &p) {
        0 => *app.store.last_event.borrow(),
        n => n,
    };
    sse(app, None, after)
}
