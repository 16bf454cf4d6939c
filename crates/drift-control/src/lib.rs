//! Estimators and controllers of the hierarchical drift controller (Yang, Lu, Yang, Mo): the
//! same code runs in the simulator, on the car and from Python.
//!
//! Units and frames are those of [`drift_model`]: SI, world frame x/y/z-up with yaw
//! counter-clockwise from +x, steering positive left, counter-clockwise drift with β < 0.

pub mod control;
mod controller;
mod error;
pub mod estimate;
mod presets;

pub use control::grip_drop::GripDropRecovery;
pub use controller::{
    Command, ControllerConfig, CurvatureForm, CurvatureLoop, DriftController, FeedforwardConfig,
    FeedforwardCurvature, L1Setting, Output, SideslipLoop, Target, Telemetry,
};
pub use error::{Error, Result};
pub use estimate::kalman::{Observation, PoseObservation, YawRateObservation};
pub use estimate::state::{Estimate, GripSource, StateEstimator};
