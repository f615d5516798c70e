//! Graceful shutdown: the signals that start it and the three phases everyone watches.
//!
//! On SIGINT or SIGTERM the server stops accepting and [`Shutdown::draining`] fires:
//! `/readyz` turns 503, new work is refused, every job is cancelled (its watchers get
//! `done`). Once the jobs have stopped, or half the grace period has passed,
//! [`Shutdown::streams_closing`] fires and every stream still open ends with a
//! `shutdown` event, so in-flight connections can finish. When the whole grace period
//! has passed, [`Shutdown::expired`] fires: every request still waiting for solver work
//! (queued, or on a blocking thread that has not returned: such a thread cannot be
//! aborted) is answered 503 `shutting-down` at once, and the process exits without
//! waiting for that thread.

use tokio_util::sync::CancellationToken;

#[derive(Debug, Clone, Default)]
pub struct Shutdown {
    draining: CancellationToken,
    streams: CancellationToken,
    expired: CancellationToken,
}

impl Shutdown {
    pub fn begin(&self) {
        self.draining.cancel();
    }

    pub fn is_draining(&self) -> bool {
        self.draining.is_cancelled()
    }

    pub fn draining(&self) -> &CancellationToken {
        &self.draining
    }

    pub fn close_streams(&self) {
        self.streams.cancel();
    }

    pub fn streams_closing(&self) -> &CancellationToken {
        &self.streams
    }

    /// The grace period is over: in-flight work is abandoned (answered 503).
    pub fn expire(&self) {
        self.streams.cancel();
        self.expired.cancel();
    }

    pub fn expired(&self) -> &CancellationToken {
        &self.expired
    }
}

/// Resolves on the first SIGINT (Ctrl-C) or SIGTERM.
pub async fn signal() {
    let interrupt = async {
        if let Err(error) = tokio::signal::ctrl_c().await {
            tracing::error!(%error, "cannot listen for SIGINT");
            std::future::pending::<()>().await;
        }
    };
    #[cfg(unix)]
    let terminate = async {
        use tokio::signal::unix::{SignalKind, signal};
        match signal(SignalKind::terminate()) {
            Ok(mut terminate) => {
                terminate.recv().await;
            }
            Err(error) => {
                tracing::error!(%error, "cannot listen for SIGTERM");
                std::future::pending::<()>().await;
            }
        }
    };
    #[cfg(not(unix))]
    let terminate = std::future::pending::<()>();
    tokio::select! {
        () = interrupt => tracing::info!("SIGINT received"),
        () = terminate => tracing::info!("SIGTERM received"),
    }
}
