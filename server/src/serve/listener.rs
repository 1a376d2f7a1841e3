//! The listening socket and its connections, so that slow or many clients cannot exhaust the
//! service: a cap on open connections (beyond it a connection is answered `503` with
//! `Retry-After` and closed, before any request is read), and a header-read timeout (a
//! connection whose request head has not arrived in time is closed; hyper applies it to every
//! request of a keep-alive connection, so an idle connection is closed too).
//!
//! `axum::serve` sets neither (it gives hyper no timer, and accepts until the process runs out
//! of file descriptors), so this is the accept loop axum's would be with both: hyper-util's
//! connection builder with a tokio timer, a semaphore of connection permits, and each
//! connection's peer address put into its requests (`ConnectInfo`, which the per-client rate
//! limit keys on). Hand-written because it is the seam where those three meet; everything
//! below it (HTTP/1 and HTTP/2, upgrades, graceful shutdown) is hyper-util's.

use std::net::SocketAddr;
use std::sync::Arc;
use std::time::Duration;

use axum::Router;
use axum::extract::ConnectInfo;
use hyper_util::rt::{TokioExecutor, TokioIo, TokioTimer};
use hyper_util::server::conn::auto::Builder;
use hyper_util::server::graceful::GracefulShutdown;
use hyper_util::service::TowerToHyperService;
use tokio::io::AsyncWriteExt;
use tokio::sync::Semaphore;
use tower::ServiceExt;

/// How many connections may be open and how long a client may take to send a request head.
#[derive(Debug, Clone)]
pub(crate) struct ConnectionLimits {
    /// Most connections open at once (`--max-connections`).
    pub(crate) max_connections: usize,
    /// Time allowed for a request's head (and between requests of a keep-alive connection)
    /// (`--header-timeout`).
    pub(crate) header_read_timeout: Duration,
}

/// Binds `addr`, before anything else of the service is created, so a busy port or a
/// forbidden address leaves no data folder or database behind.
pub(crate) fn bind(addr: SocketAddr) -> std::io::Result<std::net::TcpListener> {
    let l = std::net::TcpListener::bind(addr)?;
    l.set_nonblocking(true)?;
    Ok(l)
}

/// The answer of a connection over the cap: written raw, since no request is read.
fn over_capacity_response(max: usize) -> Vec<u8> {
    let body = serde_json::json!({
        "error": format!("the server has {max} connections open, its limit (--max-connections); try again shortly")
    })
    .to_string();
    format!(
        "HTTP/1.1 503 Service Unavailable\r\nRetry-After: 5\r\nContent-Type: application/json\r\n\
         Connection: close\r\nContent-Length: {}\r\n\r\n{body}",
        body.len()
    )
    .into_bytes()
}

/// Serves `router` on `listener` until `shutdown` completes, then lets the open connections
/// finish their requests (SSE streams end on the app's own stop signal).
pub(crate) async fn serve(
    listener: std::net::TcpListener,
    router: Router,
    limits: ConnectionLimits,
    shutdown: impl std::future::Future<Output = ()>,
) -> std::io::Result<()> {
    let listener = tokio::net::TcpListener::from_std(listener)?;
    let permits = Arc::new(Semaphore::new(limits.max_connections));
    let graceful = GracefulShutdown::new();
    let mut builder = Builder::new(TokioExecutor::new());
    builder.http1().timer(TokioTimer::new()).header_read_timeout(limits.header_read_timeout);
    builder.http2().timer(TokioTimer::new()).keep_alive_interval(Some(Duration::from_secs(30)));
    let builder = Arc::new(builder);
    let mut shutdown = std::pin::pin!(shutdown);
    loop {
        let (stream, peer) = tokio::select! {
            accepted = listener.accept() => match accepted {
                Ok(a) => a,
                Err(e) => {
                    // Per-connection errors (reset before accept) are not the listener's;
                    // anything else (EMFILE) waits a moment instead of spinning.
                    tracing::warn!("accept error: {e}");
                    tokio::time::sleep(Duration::from_millis(100)).await;
                    continue;
                }
            },
            _ = &mut shutdown => break,
        };
        let _ = stream.set_nodelay(true);
        let Ok(permit) = permits.clone().try_acquire_owned() else {
            let answer = over_capacity_response(limits.max_connections);
            tokio::spawn(async move {
                let mut stream = stream;
                let _ = tokio::time::timeout(Duration::from_secs(2), stream.write_all(&answer)).await;
                let _ = stream.shutdown().await;
            });
            continue;
        };
        let service = router.clone().map_request(move |mut req: axum::extract::Request<hyper::body::Incoming>| {
            req.extensions_mut().insert(ConnectInfo(peer));
            req.map(axum::body::Body::new)
        });
        let conn = builder.serve_connection_with_upgrades(TokioIo::new(stream), TowerToHyperService::new(service));
        let conn = graceful.watch(conn.into_owned());
        tokio::spawn(async move {
            if let Err(e) = conn.await {
                tracing::debug!("connection from {peer}: {e}");
            }
            drop(permit);
        });
    }
    drop(listener);
    // Connections finish the request they are on; a stuck one does not hold the exit up.
    let _ = tokio::time::timeout(Duration::from_secs(10), graceful.shutdown()).await;
    Ok(())
}

#[cfg(test)]
mod tests {
    #[test]
    fn the_over_capacity_answer_is_a_whole_http_response() {
        let r = String::from_utf8(super::over_capacity_response(8)).unwrap();
        let (head, body) = r.split_once("\r\n\r\n").unwrap();
        assert!(head.starts_with("HTTP/1.1 503 "));
        assert!(head.contains("\r\nRetry-After: 5"));
        assert!(head.contains(&format!("Content-Length: {}", body.len())));
        let v: serde_json::Value = serde_json::from_str(body).unwrap();
        assert!(v["error"].as_str().unwrap().contains("--max-connections"));
    }
}
