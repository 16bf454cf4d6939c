//! Estimators and controllers of the hierarchical drift controller (Yang, Lu, Yang, Mo): the
//! same code runs in the simulator, on the car and from Python. The task is the controller's
//! [`reference::Reference`], which the outer loop asks at every step what to steer by.
//!
//! Units and frames are those of [`drift_model`]: SI, world frame x/y/z-up with yaw
//! counter-clockwise from +x, steering positive left, counter-clockwise drift with β < 0.

pub mod control;
mod controller;
mod error;
pub mod estimate;
mod presets;
pub mod reference;

pub use controller::{
    Command, ControllerConfig, CurvatureForm, CurvatureLoop, DriftController, FeedforwardConfig,
    FeedforwardCurvature, GripDropRecovery, GripSource, L1Setting, Output, SideslipLoop, Telemetry,
};
pub use error::{Error, Result};
