//! What a piece of solver work may spend: a wall-clock deadline and a cancellation
//! signal, shared by the EP (polled between evaluations, see [`crate::ep::interrupt`])
//! and the exact solver (polled by Clarabel once per interior-point iteration).
//!
//! Clarabel takes only `'static` callbacks, so the cancellation check is an owned,
//! shareable closure ([`CancelSignal`]) rather than a borrowed observer: the service
//! wraps its cancellation token in one.

use std::sync::Arc;
use std::time::Instant;

/// Why work stopped before it finished.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Interrupted {
    /// The wall-time limit passed.
    Deadline,
    /// The caller asked to stop.
    Cancelled,
}

impl std::fmt::Display for Interrupted {
    fn fmt(&self, formatter: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        formatter.write_str(match self {
            Interrupted::Deadline => "the time limit passed",
            Interrupted::Cancelled => "it was cancelled",
        })
    }
}

/// A cheap, thread-safe "has the caller given up?" check (an atomic load behind it).
#[derive(Clone)]
pub struct CancelSignal(Arc<dyn Fn() -> bool + Send + Sync>);

impl CancelSignal {
    pub fn new(check: impl Fn() -> bool + Send + Sync + 'static) -> CancelSignal {
        CancelSignal(Arc::new(check))
    }

    pub fn is_cancelled(&self) -> bool {
        (self.0)()
    }
}

impl std::fmt::Debug for CancelSignal {
    fn fmt(&self, formatter: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        formatter.write_str("CancelSignal")
    }
}

/// A deadline and a cancellation signal, either optional.
#[derive(Debug, Clone, Default)]
pub struct Budget {
    pub deadline: Option<Instant>,
    pub cancel: Option<CancelSignal>,
}

impl Budget {
    /// No limit: the work runs to its end.
    pub const UNLIMITED: Budget = Budget {
        deadline: None,
        cancel: None,
    };

    pub fn new(deadline: Option<Instant>, cancel: Option<CancelSignal>) -> Budget {
        Budget { deadline, cancel }
    }

    /// Whether to stop now, and why (cancellation first).
    pub fn poll(&self) -> Result<(), Interrupted> {
        if self.cancel.as_ref().is_some_and(CancelSignal::is_cancelled) {
            return Err(Interrupted::Cancelled);
        }
        if self
            .deadline
            .is_some_and(|deadline| Instant::now() >= deadline)
        {
            return Err(Interrupted::Deadline);
        }
        Ok(())
    }

    pub fn is_unlimited(&self) -> bool {
        self.deadline.is_none() && self.cancel.is_none()
    }
}
