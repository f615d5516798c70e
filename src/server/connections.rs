//! The accept loop: what one TCP connection may cost the server.
//!
//! It owns four bounds a client could otherwise stretch without limit, and the end of
//! every connection on shutdown:
//! - **connections open at once**: past the limit the loop stops accepting, so new
//!   connections wait in the kernel's backlog (as in mini-redis) instead of being
//!   accepted and starved;
//! - **header read time**: a client must send a request's headers within it (a slow
//!   client is cut off), and since hyper starts the clock when it waits for the next
//!   request, an idle keep-alive connection closes after the same time;
//! - **write progress**: a client that stops reading is cut off once a write has made
//!   no progress for the write timeout (`write_timeout`);
//! - **graceful end**: once draining starts, no connection is accepted, each finishes
//!   its request in flight, and idle ones close.
//!
//! The body read time is bounded where bodies are read (`body`).
//!
//! This replaces `axum::serve`, which exposes none of these knobs.

use std::sync::Arc;
use std::time::Duration;

use axum::Router;
use axum::body::Body;
use axum::extract::Request;
use hyper::body::Incoming;
use hyper_util::rt::{TokioIo, TokioTimer};
use hyper_util::server::graceful::GracefulShutdown;
use hyper_util::service::TowerToHyperService;
use tokio::net::{TcpListener, TcpStream};
use tokio::sync::Semaphore;
use tokio_util::sync::CancellationToken;
use tower::ServiceExt;
use tracing::{debug, trace, warn};

use super::metrics::Metrics;
use super::write_timeout::WriteTimeout;

/// What each connection is held to.
#[derive(Debug, Clone, Copy)]
pub struct ConnectionLimits {
    pub max_connections: usize,
    pub header_read_timeout: Duration,
    /// How long a write may make no progress before the connection is cut.
    pub write_timeout: Duration,
}

/// Accepts and serves connections until `draining` fires; returns the open connections'
/// handle, whose `shutdown()` resolves once each has finished.
pub async fn accept_until(
    listener: TcpListener,
    router: Router,
    limits: ConnectionLimits,
    metrics: Arc<Metrics>,
    draining: CancellationToken,
) -> GracefulShutdown {
    let graceful = GracefulShutdown::new();
    let slots = Arc::new(Semaphore::new(limits.max_connections.max(1)));
    let mut http = hyper::server::conn::http1::Builder::new();
    http.timer(TokioTimer::new())
        .header_read_timeout(limits.header_read_timeout);
    loop {
        let slot = tokio::select! {
            () = draining.cancelled() => break,
            slot = slots.clone().acquire_owned() => match slot {
                Ok(slot) => slot,
                Err(_closed) => break,
            },
        };
        let stream = tokio::select! {
            () = draining.cancelled() => break,
            stream = accept(&listener) => stream,
        };
        let service = TowerToHyperService::new(
            router
                .clone()
                .map_request(|request: Request<Incoming>| request.map(Body::new)),
        );
        let stream = TokioIo::new(WriteTimeout::new(stream, limits.write_timeout));
        let watched = graceful.watch(http.serve_connection(stream, service));
        let open = metrics.connection_opened();
        tokio::spawn(async move {
            if let Err(error) = watched.await {
                // Resets, header timeouts and malformed requests end here; each is the
                // client's doing and says nothing about the server.
                debug!(%error, "connection ended with an error");
            }
            drop(open);
            drop(slot);
        });
    }
    trace!("no longer accepting connections");
    graceful
}

/// The next connection. Accept errors are the client's (a reset before accept) or
/// transient (out of file descriptors): neither may stop the server, so they are
/// logged and retried after a pause that lets descriptors free up.
async fn accept(listener: &TcpListener) -> TcpStream {
    loop {
        match listener.accept().await {
            Ok((stream, _peer)) => {
                // Small writes (responses, one SSE event each) go out at once rather
                // than waiting on Nagle's algorithm for the previous one's ack.
                if let Err(error) = stream.set_nodelay(true) {
                    debug!(%error, "cannot set TCP_NODELAY");
                }
                return stream;
            }
            Err(error) if is_connection_error(&error) => {
                trace!(%error, "a connection failed before it was accepted");
            }
            Err(error) => {
                warn!(%error, "accept failed; retrying shortly");
                tokio::time::sleep(Duration::from_millis(50)).await;
            }
        }
    }
}

fn is_connection_error(error: &std::io::Error) -> bool {
    use std::io::ErrorKind;
    matches!(
        error.kind(),
        ErrorKind::ConnectionRefused | ErrorKind::ConnectionAborted | ErrorKind::ConnectionReset
    )
}
