//! The HTTP service in process (a server on 127.0.0.1:0 per test): endpoints, jobs and
//! their event streams, batches, costs and limits, the viewer page, the contract
//! against api/openapi.yaml, the API's wording, and the property tests over HTTP. One
//! test binary; its tests run side by side, each on its own server, and none of them
//! depends on how fast another runs (whatever must not share the machine is in
//! `tests/serial`).
//!
//! New tests of the service go here, as a module; a test that needs its process or
//! the machine to itself (timing between requests, connection limits, signals, the
//! release binary's limits) goes to `tests/serial`.
// These tests need the service, built with the `server` feature only.
#![cfg(feature = "server")]

#[path = "../server_support/mod.rs"]
mod server_support;
#[path = "../wording_support/mod.rs"]
mod wording_support;

mod app;
mod batch;
mod cost;
mod history;
mod http_props;
mod intake;
mod json_text;
mod page;
mod service;
mod spec;
mod stage;
mod wording;
