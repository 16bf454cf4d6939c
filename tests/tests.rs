//! The workspace's integration tests: one binary, one module per topic.

#![allow(
    clippy::unwrap_used,
    reason = "test code: a failed unwrap is a failed test"
)]

// Every allocation inside `assert_no_alloc(|| …)` aborts the test binary (in builds with debug
// assertions, which the test profile keeps).
#[global_allocator]
static ALLOCATOR: assert_no_alloc::AllocDisabler = assert_no_alloc::AllocDisabler;

mod benchmarks;
mod cli;
mod control_alloc;
mod determinism;
mod examples;
mod identify;
mod model_integration;
mod model_properties;
mod reference;
mod scenarios;
mod suites;
mod util;
