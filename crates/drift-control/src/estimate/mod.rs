//! Estimators: the asynchronous Kalman filter, the curvature fits and the friction estimator.

pub mod curvature;
pub mod friction;
pub mod kalman;
