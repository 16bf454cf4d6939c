//! Estimators and controllers of the hierarchical drift controller (Yang, Lu, Yang, Mo): the
//! same code runs in the simulator, on the car and from Python. The task is the controller's
//! [`reference::Reference`], which the outer loop asks at every step what to steer by.
//!
//! Units and frames are those of [`drift_model`]: SI, world frame x/y/z-up with yaw
//! counter-clockwise from +x, steering positive left, counter-clockwise drift with β < 0.
//!
//! One control step: timestamped observations into the [`StateEstimator`], its [`Estimate`]
//! (state, covariance, κ̂, μ̂) into the [`DriftController`], the command back to the estimator
//! (the friction estimator's input). In simulation the true state can take the filter's place
//! ([`StateEstimator::estimate_with_state`]).
//!
//! ```
//! use drift_control::reference::Reference;
//! use drift_control::{
//!     ControllerConfig, DriftController, Observation, PoseObservation, StateEstimator,
//! };
//! use drift_model::{Vehicle, VehicleParams};
//!
//! let config = ControllerConfig::default();
//! let car = Vehicle::new(VehicleParams::fullsize())?;
//! // The task: R 10 m counter-clockwise about the origin.
//! let mut controller = DriftController::new(config, car, Reference::default())?;
//! // The estimator the loops expect (its circle-fit window sized for the task's drift).
//! let mut estimator = StateEstimator::new(controller.estimator(), car)?;
//! let pose = PoseObservation { t: 0.0, x: -1.0, y: -11.0, yaw: 0.0 }; // [s], [m], [m], [rad]
//! estimator.observe(&Observation::Pose(pose));
//! let t = 0.01; // [s]
//! // The filter's estimate at t into the loops, the command back to the estimator.
//! let output = controller.step_through(&mut estimator, t, None);
//! assert!(output.telemetry.state_valid);
//! // No curvature estimate yet: the wheels turn at the drift's own wheel speed ω_ff, about
//! // 32 rad/s at the initial grip (the limits' `initial` fraction of it is 1).
//! assert!((output.command.wheel_speed - 32.2).abs() < 0.5);
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```

pub mod control;
mod controller;
mod error;
pub mod estimate;
pub mod excite;
mod presets;
pub mod reference;
#[cfg(test)]
mod testing;

pub use control::grip_drop::GripDropRecovery;
pub use controller::{
    Command, ControllerConfig, CurvatureForm, CurvatureLoop, DriftController, FeedforwardConfig,
    FeedforwardCurvature, GainUnits, L1Setting, Output, SideslipLoop, SpeedGuard, Telemetry,
    WheelSpeedLimits,
};
pub use error::{Error, Result};
pub use estimate::kalman::{Observation, PoseObservation, YawRateObservation};
pub use estimate::state::{Estimate, GripSource, StateEstimator};
