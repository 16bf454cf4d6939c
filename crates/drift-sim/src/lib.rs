//! The deterministic drift simulator: scenario files, the closed-loop runner, metrics, MCAP
//! logs that open in Foxglove, plots, and the `drift-sim` command line.
//!
//! Units and frames are those of [`drift_model`]: SI, world frame x/y/z-up.

pub mod cli;
pub mod csv_trace;
mod error;
pub mod metrics;
pub mod output;
pub mod plot;
pub mod record;
pub mod runner;
pub mod scenario;
pub mod sweep;
pub mod trace;

pub use error::{Error, Result};
