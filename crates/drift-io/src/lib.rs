//! What the car and the simulator share: the scenario and configuration tables, the trace
//! row, and the MCAP log with its Foxglove schemas.
//!
//! The simulator (`drift-sim`) and the car's program (`drift-hw`) both read [`scenario`]
//! tables (the car's `car.toml` embeds a scenario's `[vehicle]`, `[task]` and `[controller]`),
//! both write one [`trace::TraceRow`] per control step, and both log through
//! [`record::McapRecorder`], so that a run on the car and one in simulation open the same way
//! in Foxglove. Nothing here draws, sweeps or computes metrics: that is the simulator's front
//! end, which the car does not build.
//!
//! Units and frames are those of [`drift_model`]: SI, world frame x/y/z-up.

mod error;
pub mod record;
pub mod scenario;
pub mod trace;

pub use error::{Error, Result};
