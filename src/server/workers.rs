//! Admission control for solver work: at most `workers` pieces of work on the blocking
//! pool at once, at most `queue` more waiting, and an immediate refusal past that.
//!
//! Work is admitted with [`Workers::try_admit`] (never waits), then waits its turn with
//! [`Ticket::start`], and runs on the blocking pool holding the [`Running`] permit, so
//! async tasks never run solver code and the number of busy cores stays bounded.

use std::sync::Arc;
use std::time::Duration;

use tokio::sync::{OwnedSemaphorePermit, Semaphore};

/// The worker pool's two bounds.
#[derive(Debug, Clone)]
pub struct Workers {
    /// `workers + queue` permits: one per admitted piece of work.
    admitted: Arc<Semaphore>,
    /// `workers` permits: one per piece of work on the blocking pool.
    running: Arc<Semaphore>,
    workers: usize,
    queue: usize,
    /// The `--debug-stall-ms` test hook; zero in production.
    stall: Duration,
}

/// Admitted work waiting for a worker.
#[derive(Debug)]
pub struct Ticket {
    admitted: OwnedSemaphorePermit,
    running: Arc<Semaphore>,
    stall: Duration,
}

/// Work holding a worker; dropping it frees the worker and the admission.
#[derive(Debug)]
pub struct Running {
    _admitted: OwnedSemaphorePermit,
    _running: OwnedSemaphorePermit,
    stall: Duration,
}

impl Workers {
    pub fn new(workers: usize, queue: usize) -> Workers {
        let workers = workers.max(1);
        Workers {
            admitted: Arc::new(Semaphore::new(workers + queue)),
            running: Arc::new(Semaphore::new(workers)),
            workers,
            queue,
            stall: Duration::ZERO,
        }
    }

    /// With the `--debug-stall-ms` test hook: see [`Running::debug_stall`].
    pub fn with_stall(mut self, stall: Duration) -> Workers {
        self.stall = stall;
        self
    }

    /// Admits work if a worker or a queue place is free; `None` means answer 503 now.
    pub fn try_admit(&self) -> Option<Ticket> {
        let admitted = self.admitted.clone().try_acquire_owned().ok()?;
        Some(Ticket {
            admitted,
            running: self.running.clone(),
            stall: self.stall,
        })
    }

    /// Admits work, waiting for a place: only for work already accepted from a client
    /// whose admission was lost, never for new requests.
    pub async fn admit(&self) -> Ticket {
        let admitted = self
            .admitted
            .clone()
            .acquire_owned()
            .await
            .expect("the admission semaphore is never closed");
        Ticket {
            admitted,
            running: self.running.clone(),
            stall: self.stall,
        }
    }

    pub fn capacity(&self) -> usize {
        self.workers
    }

    pub fn queue_capacity(&self) -> usize {
        self.queue
    }

    /// Workers running solver code now.
    pub fn busy(&self) -> usize {
        self.workers - self.running.available_permits()
    }

    /// Admitted work waiting for a worker.
    pub fn queued(&self) -> usize {
        let admitted = self.workers + self.queue - self.admitted.available_permits();
        admitted.saturating_sub(self.busy())
    }
}

impl Ticket {
    /// Waits for a free worker.
    pub async fn start(self) -> Running {
        let running = self
            .running
            .acquire_owned()
            .await
            .expect("the worker semaphore is never closed");
        Running {
            _admitted: self.admitted,
            _running: running,
            stall: self.stall,
        }
    }
}

impl Running {
    /// The test hook: on the blocking thread, before the solver starts, sleep for the
    /// configured stall (nothing when it is zero), ignoring every cancellation, as solver
    /// code stuck in a long step would.
    pub fn debug_stall(&self) {
        if !self.stall.is_zero() {
            std::thread::sleep(self.stall);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[tokio::test]
    async fn refuses_work_past_workers_and_queue() {
        let workers = Workers::new(1, 1);
        let first = workers.try_admit().expect("a worker is free").start().await;
        let second = workers.try_admit().expect("the queue has room");
        assert_eq!((workers.busy(), workers.queued()), (1, 1));
        assert!(workers.try_admit().is_none(), "both full: refused at once");
        drop(first);
        let _second = second.start().await;
        assert_eq!((workers.busy(), workers.queued()), (1, 0));
        assert!(workers.try_admit().is_some());
    }
}
