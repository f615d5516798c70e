//! The evolutionary solver (EP): its runs against the exact optimum, its interruption,
//! and the pinned runs that must stay bit for bit. One test binary; CPU-bound.
//!
//! New tests of the EP go here, as a module.

mod ep_support;

mod ep;
mod ep_interrupt;
mod ep_pinned;
mod ep_soft;
