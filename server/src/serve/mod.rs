//! `kinetrace serve`: the REST job service. axum and tokio answer HTTP; rendering runs on
//! a pool of dedicated worker threads ([`worker`]) through the same `jobs::run_job` as the
//! CLI. All state lives in the data folder: the SQLite database ([`store`]) and the
//! content-addressed files ([`blobs`]), so `kill -9` and a restart lose nothing accepted.
//!
//! Routes (all but `/healthz` need the bearer token when one is set):
//! `POST /v1/jobs`, `GET /v1/jobs`, `GET /v1/jobs/{id}` (cached, ETag), `GET
//! /v1/jobs/{id}/events` (SSE), `POST /v1/jobs/{id}/cancel|retry|priority`, `GET
//! /v1/jobs/{id}/frames?offset=&limit=` (paged), `GET /v1/jobs/{id}/frames/{n}[?format=png]`,
//! `GET /v1/jobs/{id}/report`, `GET /v1/events`, `GET /openapi.json`, `GET /metrics`,
//! `GET /healthz`, `GET /` (the web page).

pub(crate) mod api;
pub(crate) mod auth;
pub(crate) mod blobs;
pub(crate) mod config;
pub(crate) mod events;
pub(crate) mod executor;
pub(crate) mod farm_runs;
pub(crate) mod metrics;
pub(crate) mod motion;
pub(crate) mod openapi;
pub(crate) mod references;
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
use axum::routing::{get, post};

pub(crate) use config::{Config, Limits};

/// What every handler shares.
pub(crate) struct App {
    pub(crate) config: Config,
    pub(crate) store: Arc<store::Store>,
    pub(crate) blobs: Arc<blobs::Blobs>,
    pub(crate) metrics: Arc<metrics::Metrics>,
    /// The local worker pool, or the Slurm executor.
    pub(crate) pool: executor::Executor,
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
    Router::new()
        .route("/v1/jobs", post(api::submit).layer(DefaultBodyLimit::max(limit)).get(api::list))
        .route("/v1/jobs/{id}", get(api::show))
        .route("/v1/jobs/{id}/events", get(events::job_events))
        .route("/v1/jobs/{id}/cancel", post(api::cancel))
        .route("/v1/jobs/{id}/retry", post(api::retry))
        .route("/v1/jobs/{id}/priority", post(api::priority))
        .route("/v1/jobs/{id}/frames", get(api::frames))
        .route("/v1/jobs/{id}/frames/{frame}", get(api::frame))
        .route("/v1/jobs/{id}/report", get(api::report))
        .route("/v1/jobs/{id}/motion.html", get(motion::motion_html))
        .route("/v1/events", get(events::all_events))
        .route("/openapi.json", get(web::openapi))
        .route("/metrics", get(api::metrics))
        .route("/healthz", get(api::healthz))
        .route("/", get(web::index))
        .layer(axum::middleware::from_fn_with_state(token, auth::require_token))
        .with_state(app)
}

/// Runs the service until SIGTERM or SIGINT: then it takes no more work, gives the frames in
/// flight back (they run again at the next start), and exits.
pub(crate) fn serve(config: Config) -> Result<()> {
    config.check()?;
    std::fs::create_dir_all(&config.data)
        .with_context(|| format!("{}: cannot create the data folder", config.data.display()))?;
    let store = Arc::new(
        store::Store::open(&config.data)
            .with_context(|| format!("{}: cannot open the database", config.data.display()))?,
    );
    let recovered = store.recover(config.executor.is_farm())?;
    if recovered > 0 {
        tracing::info!("{recovered} job(s) that were running when the server stopped are queued again");
    }
    let blobs = Arc::new(
        blobs::Blobs::open(&config.data)
            .with_context(|| format!("{}: cannot open the file store", config.data.display()))?,
    );
    let metrics = Arc::new(metrics::Metrics::new());
    let runtime = tokio::runtime::Builder::new_multi_thread()
        .enable_all()
        .thread_name("kinetrace-http")
        .build()
        .context("cannot start the async runtime")?;
    runtime.block_on(async move {
        let listener = tokio::net::TcpListener::bind(config.addr)
            .await
            .with_context(|| format!("cannot listen on {}", config.addr))?;
        let addr = listener.local_addr()?;
        let pool = executor::Executor::start(
            &config.executor,
            store.clone(),
            blobs.clone(),
            metrics.clone(),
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
        let shutdown_app = app.clone();
        let shutdown = async move {
            wait_for_signal().await;
            tracing::info!("stopping: no new work; frames in flight are given back");
            shutdown_app.stopping.store(true, Ordering::SeqCst);
            let a = shutdown_app.clone();
            let _ = tokio::task::spawn_blocking(move || a.pool.shutdown()).await;
            let _ = shutdown_app.stop_tx.send(true);
        };
        axum::serve(listener, router(app.clone())).with_graceful_shutdown(shutdown).await?;
        tracing::info!("stopped");
        Ok(())
    })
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
