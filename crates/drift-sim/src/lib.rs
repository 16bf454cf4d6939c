//! The deterministic drift simulator's front end: the closed-loop runner with its sensors,
//! metrics, plots, CSV traces, sweeps and benchmark suites. Scenario files, the trace row and
//! the MCAP log are [`drift_io`]'s, shared with the car.
//!
//! Units and frames are those of [`drift_model`]: SI, world frame x/y/z-up.

pub mod bench;
pub mod csv_trace;
pub mod env;
mod error;
pub mod metrics;
pub mod output;
pub mod plot;
pub mod runner;
pub mod sweep;

pub use error::{Error, Result};
