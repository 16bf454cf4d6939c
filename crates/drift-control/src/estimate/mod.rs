//! Estimators: the asynchronous Kalman filter, the curvature fits and the friction estimator,
//! and the state estimator that runs them together.

pub mod curvature;
pub mod friction;
pub mod kalman;
pub mod state;
