//! Tests that need the machine to themselves, run one at a time ([`alone`]): fair
//! workers (short work beside long jobs), connection limits and timeouts on raw
//! sockets, the shutdown of the real binary under SIGTERM, and the release binary's
//! limits (`release_limits`, ignored in the plain run; CI runs it with `cargo test
//! --release --test serial -- --ignored`). Beside CPU-heavy tests their waits would
//! depend on how busy the cores are; alone, each has the cores it was written for.
//!
//! New tests that depend on the timing between requests, on connections or file
//! descriptors, on signals or on the process itself go here, as a module, and take
//! [`alone`] first.
// These tests need the service, built with the `server` feature only.
#![cfg(feature = "server")]

#[path = "../server_support/mod.rs"]
mod server_support;

mod batch_flow;
mod connections;
mod durable;
mod fairness;
mod release_limits;
mod shutdown;

/// What [`alone`] holds.
static ALONE: tokio::sync::Mutex<()> = tokio::sync::Mutex::const_new(());

/// Held for the whole of a test of this binary: the harness runs tests on several
/// threads, and these must not overlap. Taken with `let _alone = crate::alone().await;`
/// (an async lock, held across the test's awaits on whichever runtime runs it).
pub async fn alone() -> tokio::sync::MutexGuard<'static, ()> {
    ALONE.lock().await
}

/// [`alone`] for a test without a runtime.
pub fn alone_blocking() -> tokio::sync::MutexGuard<'static, ()> {
    ALONE.blocking_lock()
}
