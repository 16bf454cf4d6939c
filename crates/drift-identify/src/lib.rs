//! Identify a car from its own logs: the tire's magic-formula coefficients B, C, D (one tire
//! for both axles, as the model has) and the yaw inertia I_z, with the mass and geometry given,
//! by multi-step prediction error.
//!
//! The log's rows (the `/trace` of a `drift run` or `drift-onboard` MCAP log, read with
//! [`drift_io::record::read_trace`]) are cut into windows of [`IdentifyParams::window`]
//! seconds where the car drives. From the logged (estimated) state at each window's start the
//! model's own step ([`drift_model::Vehicle::step`], RK4 over each logged interval) predicts
//! the window under the logged input: the applied actuation where the log has it (the
//! simulator's), else the commands through the actuator model ([`Prior::actuators`]). The
//! residuals are the predicted minus the logged poses: x and y \[m\], and the yaw \[rad\]
//! times the wheelbase \[m\], so all are lengths. Levenberg–Marquardt minimises
//!
//! ```text
//! J(θ) = |r(θ)|² / s² + Σ_i ((θ_i − θ_prior,i) / σ_prior)²,   θ = ln [B, C, D, I_z]
//! ```
//!
//! with s the residuals' RMS (set at the start, then at a first pass's estimate) and the prior
//! at the preset's values; C is held ≤ 2 (the model's bound). The covariance is the inverse
//! of the Gauss–Newton Hessian; a parameter whose posterior standard deviation stays above
//! [`IdentifyParams::excitation_ratio`] of the prior's is reported as not excited.
//!
//! Same logs and settings give the same bits (the windows are predicted in parallel, but
//! collected and summed in order).
//!
//! ```no_run
//! use drift_identify::{IdentifyParams, Log, Prior, identify};
//! use drift_model::{ActuatorModel, ActuatorParams, TireParams, VehicleParams};
//!
//! let rows = drift_io::record::read_trace(std::path::Path::new("runs/rc10_excite/log.mcap"))?;
//! let prior = Prior {
//!     vehicle: VehicleParams::rc10(),
//!     tire: TireParams::RC_FLOOR,
//!     actuators: ActuatorModel::Realistic(ActuatorParams::rc10()),
//! };
//! let logs = [Log { name: "log.mcap", rows: &rows }];
//! let fit = identify(&logs, &prior, &IdentifyParams::default())?;
//! assert!(fit.estimates.iter().all(|e| e.excited));
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```

mod error;
mod fit;
mod windows;

pub use error::{Error, Result};
pub use fit::{
    Estimate, Identification, IdentifyParams, Log, NAMES, Prior, WindowResidual, identify,
};
