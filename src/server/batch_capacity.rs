//! The server's capacity for batch candidates in flight, over all batches
//! ([`BatchCapacity`]), part of the shared state.

use std::sync::Arc;

use tokio::sync::{OwnedSemaphorePermit, Semaphore};

/// The server's capacity for candidates in flight, over all batches.
#[derive(Debug, Clone)]
pub struct BatchCapacity {
    candidates: Arc<Semaphore>,
    total: usize,
}

impl BatchCapacity {
    pub fn new(total: usize) -> BatchCapacity {
        BatchCapacity {
            candidates: Arc::new(Semaphore::new(total.min(Semaphore::MAX_PERMITS))),
            total,
        }
    }

    /// Places for `size` candidates, or `None` when the batches in flight hold them.
    pub(super) fn try_hold(&self, size: usize) -> Option<OwnedSemaphorePermit> {
        let size = u32::try_from(size).ok()?;
        self.candidates.clone().try_acquire_many_owned(size).ok()
    }

    /// Candidates in flight now.
    pub fn in_flight(&self) -> usize {
        self.total
            .saturating_sub(self.candidates.available_permits())
    }
}
