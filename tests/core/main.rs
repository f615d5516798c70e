//! The library's own tests, no service: the exact solver and its certificates, the
//! grasp-quality measures, the structured solver, invariance, validation of inputs and
//! the adversarial and fuzz corpora. One test binary (one link of the library) for all;
//! CPU-bound tests that need nothing of their process but its threads.
//!
//! New tests of the core library (no HTTP, no binary) go here, as a module.

mod kkt_support;
#[path = "../wording_support/mod.rs"]
mod wording_support;

mod adversarial;
mod certificates;
mod contact_laws;
mod epsilon;
mod exact;
mod fuzz_corpus;
mod invariance;
mod margins;
mod numerics;
mod quality;
mod robustness;
mod soft;
mod stages;
mod structured;
mod validation;
