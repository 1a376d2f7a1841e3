//! `kinetrace serve`: the REST job service. axum and tokio answer HTTP; rendering runs on
//! a pool of dedicated worker threads ([`worker`]) through the same `jobs::run_job` as the
//! CLI. All state lives in the data folder: the SQLite database ([`store`]) and the
//! content-addressed files ([`blobs`]), so `kill -9` and a restart lose nothing accepted.
//!
//! Routes (all but `/healthz`, `/` and `/v1/session` need the token when one is set: a bearer
//! header, or the page's session cookie, see [`auth`]):
//! `POST /v1/jobs`, `GET /v1/jobs`, `GET /v1/jobs/{id}` (cached, ETag), `GET
//! /v1/jobs/{id}/events` (SSE), `POST /v1/jobs/{id}/cancel|retry|priority`, `GET
//! /v1/jobs/{id}/frames?offset=&limit=` (paged), `GET /v1/jobs/{id}/frames/{n}[?format=png|checks]`,
//! `GET /v1/jobs/{id}/report`, `GET /v1/jobs/{id}/spec` (defaults filled in), `DELETE /v1/jobs/{id}`, `GET /v1/events`, `GET /v1/config`, `GET /openapi.json`,
//! `GET /metrics`, `GET /healthz`, `GET|POST|DELETE /v1/session` (the page's login), `GET /` and `/app.js` (the web page).
//! Every error, axum's own included, is an `ApiError` JSON body ([`responses`]).
//!
//! Safe to expose: every request's `Host` (and a changing request's `Origin`) is checked
//! ([`origin`]), connections are capped and a request head must arrive in time ([`listener`]),
//! each client is rate limited, finished jobs are collected by age and by disk use, and a full
//! disk pauses the service instead of breaking it ([`lifecycle`]).

pub(crate) mod api;
pub(crate) mod api_error;
pub(crate) mod auth;
pub(crate) mod blobs;
pub(crate) mod config;
pub(crate) mod events;
pub(crate) mod executor;
pub(crate) mod farm_runs;
pub(crate) mod input_policy;
pub(crate) mod job_end;
pub(crate) mod job_files;
pub(crate) mod job_spec;
pub(crate) mod lifecycle;
pub(crate) mod listener;
pub(crate) mod metrics;
pub(crate) mod motion;
pub(crate) mod openapi;
pub(crate) mod origin;
pub(crate) mod outputs;
pub(crate) mod references;
pub(crate) mod responses;
pub(crate) mod server_config;
pub(crate) mod session;
pub(crate) mod slurm;
pub(crate) mod store;
pub(crate) mod upload;
pub(crate) mod views;
pub(crate) mod web;
pub(crate) mod worker;

use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};

use anyhow::{Context, Result};
use axum::Router;
use axum::extract::DefaultBodyLimit;
use axum::response::IntoResponse;
use axum::routing::{get, post};

pub(crate) use config::{Config, Lifecycle, Limits};

/// What every handler shares.
pub(crate) struct App {
    pub(crate) config: Config,
    pub(crate) store: Arc<store::Store>,
    pub(crate) blobs: Arc<blobs::Blobs>,
    pub(crate) metrics: Arc<metrics::Metrics>,
    /// The local worker pool, or the Slurm executor.
    pub(crate) pool: executor::Executor,
    /// Free space on the data folder's file system, against `--min-free-mb`.
    pub(crate) disk: Arc<lifecycle::DiskGuard>,
    /// Job views, cached until the job changes.
    pub(crate) views: views::ViewCache,
    stopping: AtomicBool,
    stop_tx: tokio::sync::watch::Sender<bool>,
    pub(crate) stop_rx: tokio::sync::watch::Receiver<bool>,
}

impl App {
    pub(crate) fn stopping(&self) -> bool {
        self.stopping.load(Ordering::SeqCst)
    }
}

pub(crate) fn router(app: Arc<App>) -> Router {
    let token = Arc::new(app.config.token.clone());
    let limit = app.config.limits.max_body_bytes;
    let allowed = Arc::new(origin::AllowedHosts::new(app.config.addr, &app.config.allowed_hosts));
    let api = Router::new()
        .route("/v1/jobs", post(api::submit).layer(DefaultBodyLimit::max(limit)).get(api::list))
        .route("/v1/jobs/{id}", get(api::show).delete(lifecycle::delete))
        .route("/v1/jobs/{id}/events", get(events::job_events))
        .route("/v1/jobs/{id}/cancel", post(api::cancel))
        .route("/v1/jobs/{id}/retry", post(api::retry))
        .route("/v1/jobs/{id}/priority", post(api::priority))
        .route("/v1/jobs/{id}/frames", get(api::frames))
        .route("/v1/jobs/{id}/frames/{frame}", get(api::frame))
        .route("/v1/jobs/{id}/report", get(api::report))
        .route("/v1/jobs/{id}/spec", get(job_spec::spec))
        .route("/v1/jobs/{id}/motion.html", get(motion::motion_html))
        .route("/v1/events", get(events::all_events))
        .route("/v1/config", get(server_config::show))
        .route("/openapi.json", get(web::openapi))
        .route("/metrics", get(api::metrics))
        .route("/v1/session", get(session::state).post(session::login).delete(session::logout))
        .route("/", get(web::index))
        .route("/app.js", get(web::script))
        .layer(axum::middleware::from_fn_with_state(token, auth::require_token));
    let api = with_rate_limit(api, app.config.limits.rate_per_client);
    // Health checks are neither rate limited nor authenticated (a load balancer asks often).
    // Outermost, every error answer (axum's own, the host check's) becomes the API's body.
    Router::new()
        .route("/healthz", get(api::healthz))
        .merge(api)
        .fallback(responses::no_route)
        .layer(axum::middleware::from_fn_with_state(allowed, origin::check_host_and_origin))
        .layer(axum::middleware::from_fn(responses::finish))
        .with_state(app)
}

/// The per-client rate limit: `per_second` requests a second from one peer address, in
/// bursts of up to twice that; beyond it `429` with `Retry-After` and the API's error body.
/// The limiter's state per client is dropped when idle (`retain_recent`, from the collector).
fn with_rate_limit(api: Router<Arc<App>>, per_second: u32) -> Router<Arc<App>> {
    if per_second == 0 {
        return api;
    }
    let Some(config) = tower_governor::governor::GovernorConfigBuilder::default()
        .per_nanosecond((1_000_000_000 / u64::from(per_second)).max(1))
        .burst_size(per_second.saturating_mul(2))
        .finish()
    else {
        return api;
    };
    let limiter = config.limiter().clone();
    lifecycle::RATE_LIMITERS.lock().unwrap_or_else(|e| e.into_inner()).push(Box::new(move || limiter.retain_recent()));
    api.layer(tower_governor::GovernorLayer::new(config).error_handler(|e| {
        use axum::http::{HeaderValue, StatusCode, header};
        match e {
            tower_governor::GovernorError::TooManyRequests { wait_time, .. } => {
                let mut r = api::ApiError::new(
                    StatusCode::TOO_MANY_REQUESTS,
                    format!("too many requests from this client (--rate-limit); retry in {}s", wait_time.max(1)),
                )
                .into_response();
                if let Ok(v) = HeaderValue::from_str(&wait_time.max(1).to_string()) {
                    r.headers_mut().insert(header::RETRY_AFTER, v);
                }
                r
            }
            other => api::ApiError::internal(other).into_response(),
        }
    }))
}

/// Runs the service until SIGTERM or SIGINT: then it takes no more work, gives the frames in
/// flight back (they run again at the next start), and exits.
///
/// The address is bound first, so a busy port or a forbidden address leaves nothing behind
/// (no data folder, no database).
pub(crate) fn serve(config: Config) -> Result<()> {
    config.check()?;
    let listener = listener::bind(config.addr).map_err(|e| BindError { addr: config.addr, source: e })?;
    input_policy::install(&config);
    std::fs::create_dir_all(&config.data)
        .with_context(|| format!("{}: cannot create the data folder", config.data.display()))?;
    let _ = api::DATA_FOLDER.set(config.data.canonicalize().unwrap_or_else(|_| config.data.clone()));
    let store = Arc::new(
        store::Store::open(&config.data)
            .with_context(|| format!("{}: cannot open the database", config.data.display()))?,
    );
    let recovered = store.recover(config.executor.is_farm())?;
    if !recovered.requeued.is_empty() {
        tracing::info!(
            "{} job(s) that were running when the server stopped are queued again",
            recovered.requeued.len()
        );
    }
    for id in &recovered.failed {
        tracing::warn!(
            "job {id} ended the server abnormally {} times in a row: failed, not run again",
            store::CRASH_LIMIT
        );
    }
    let blobs = Arc::new(
        blobs::Blobs::open(&config.data)
            .with_context(|| format!("{}: cannot open the file store", config.data.display()))?,
    );
    let metrics = Arc::new(metrics::Metrics::new());
    let disk = Arc::new(lifecycle::DiskGuard::new(&config.data, config.lifecycle.min_free_bytes));
    let runtime = tokio::runtime::Builder::new_multi_thread()
        .worker_threads(config.http_threads)
        .enable_all()
        .thread_name("kinetrace-http")
        .build()
        .context("cannot start the async runtime")?;
    runtime.block_on(async move {
        let addr = listener.local_addr()?;
        let pool = executor::Executor::start(
            &config.executor,
            store.clone(),
            blobs.clone(),
            metrics.clone(),
            disk.clone(),
            config.data.clone(),
            config.workers,
            config.threads_per_job,
            config.render_nice,
        );
        let (stop_tx, stop_rx) = tokio::sync::watch::channel(false);
        let app = Arc::new(App {
            config,
            store,
            blobs,
            metrics,
            pool,
            disk,
            views: views::ViewCache::default(),
            stopping: AtomicBool::new(false),
            stop_tx,
            stop_rx,
        });
        // Tests and scripts read this line to learn the port (with --addr 127.0.0.1:0).
        println!("kinetrace: listening on http://{addr}");
        if let executor::ExecutorConfig::Slurm(s) = &app.config.executor {
            tracing::info!("jobs render on Slurm, {} frame(s) per array task", s.chunk);
        }
        use std::io::Write;
        let _ = std::io::stdout().flush();
        tokio::spawn(lifecycle::collect_periodically(app.clone()));
        let shutdown_app = app.clone();
        let shutdown = async move {
            wait_for_signal().await;
            tracing::info!("stopping: no new work; frames in flight are given back");
            shutdown_app.stopping.store(true, Ordering::SeqCst);
            let a = shutdown_app.clone();
            let _ = tokio::task::spawn_blocking(move || a.pool.shutdown()).await;
            let _ = shutdown_app.stop_tx.send(true);
        };
        let limits = app.config.limits.connections.clone();
        listener::serve(listener, router(app.clone()), limits, shutdown).await?;
        tracing::info!("stopped");
        Ok(())
    })
}

/// `kinetrace serve gc`: the collector by hand (`--dry-run`: only the plan, as a table).
pub(crate) fn gc_command(
    data: &std::path::Path,
    retention: Option<std::time::Duration>,
    max_disk_bytes: Option<u64>,
    dry_run: bool,
) -> Result<()> {
    if !data.join("kinetrace.sqlite").is_file() {
        return Err(jobs::Problem::field("data", format!("{}: no kinetrace service data here", data.display())).into());
    }
    let store = store::Store::open(data).with_context(|| format!("{}: cannot open the database", data.display()))?;
    let blobs =
        blobs::Blobs::open_existing(data).with_context(|| format!("{}: cannot open the file store", data.display()))?;
    let lifecycle =
        Lifecycle { retention, max_disk_bytes, min_free_bytes: 0, gc_interval: std::time::Duration::from_secs(60) };
    let plan = lifecycle::plan(&store, data, &lifecycle)?;
    println!("data folder: {} MB", plan.usage_bytes / 1_000_000);
    for j in &plan.jobs {
        println!("{} {:<24} {:<9} {:>8} MB  {}", j.id, j.name, j.state, j.bytes / 1_000_000, j.reason);
    }
    if dry_run {
        println!("{} job(s) would be deleted (--dry-run: nothing was)", plan.jobs.len());
        return Ok(());
    }
    let freed = lifecycle::collect(&store, &blobs, data, &plan)?;
    println!("{} job(s) deleted, {} MB freed", plan.jobs.len(), freed / 1_000_000);
    Ok(())
}

/// The service's address cannot be listened on (busy, not this machine's, no permission):
/// a usage error, exit code 2.
#[derive(Debug, thiserror::Error)]
#[error("--addr {addr}: cannot listen there: {source}")]
pub(crate) struct BindError {
    pub(crate) addr: std::net::SocketAddr,
    #[source]
    pub(crate) source: std::io::Error,
}

async fn wait_for_signal() {
    use tokio::signal::unix::{SignalKind, signal};
    let mut term = signal(SignalKind::terminate()).expect("SIGTERM can be handled");
    let mut int = signal(SignalKind::interrupt()).expect("SIGINT can be handled");
    tokio::select! {
        _ = term.recv() => {}
        _ = int.recv() => {}
    }
}
