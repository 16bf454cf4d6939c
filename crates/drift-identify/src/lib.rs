//! Identify a car from its own logs: the tire's magic-formula coefficients B, C, D (one tire
//! for both axles, as the model has) and the yaw inertia I_z, with the mass and geometry given,
//! by multi-step prediction error.
//!
//! The log's rows (the `/trace` of a `drift run` or `drift-onboard` MCAP log, read with
//! [`drift_io::record::read_trace`]) are cut into windows of [`IdentifyParams::window`]
//! seconds where the car is driven (its wheels commanded: a car's log stands under the
//! neutral command until the arm, its estimated velocity the filter's noise) and drives. From
//! the logged (estimated) state at each window's start the model's own step
//! ([`drift_model::Vehicle::step`], RK4 over each logged interval) predicts the window under
//! the logged input: the applied actuation where the log has it (the simulator's), else the
//! commands through the actuator model ([`Prior::actuators`]). Each window's initial state
//! is free (an offset z_w from the logged one, weakly held to it): the logged state is an
//! estimate, and its velocity errors would otherwise bias the fit. The residuals are the
//! predicted minus the logged poses, x and y \[m\] weighted by 1/s_p and the yaw \[rad\] by
//! 1/s_ψ. Levenberg–Marquardt minimises
//!
//! ```text
//! J(θ, z) = Σ |r(θ, z_w)|² + Σ_i ((θ_i − θ_prior,i) / σ_prior)² + Σ_w |z_w|²_Z,
//! θ = ln [B, C, D, I_z]
//! ```
//!
//! with the prior at the preset's values, C held ≤ 2 (the model's bound) and the offsets
//! eliminated window by window (Schur complement). s_p and s_ψ are the channels' RMS residuals
//! at the start of each of three passes: each channel counts by its own noise (an estimated
//! pose lags more in position than in yaw, whose filter has the gyro).
//!
//! The fit is a continuation: its first three passes predict the windows' halves, from the
//! prior, and the last three the whole windows from there. From a prior far from the car a
//! 1 s open-loop prediction is so nonlinear in θ that where LM ends depended on where the
//! windows fell: started one row later, the B 8 / C 1.6 / D 0.55 tire's seed 2 went to B
//! −64 %, C at its bound, I_z −66 %, and three rows later the floor tire's seed 4 with a tenth
//! of the frames lost to I_z −47 %. In both a window or two then predicted the car spinning
//! otherwise than it did (yaw RMS up to 1.3 rad), the yaw channel's RMS grew a hundredfold,
//! its weight fell as much, and the fit stayed there. Half-window predictions are close
//! enough to linear that the first stage finds the car's basin from the prior (both cases
//! within 0.1 % of the fit as cut).
//!
//! [`identify`] fits the windows at [`IdentifyParams::placements`] placements (by default
//! two: as cut, and shifted by half a window) and reports the first, fitted from the prior
//! and again from each other placement's estimate, whichever of its minima has the lower
//! [`Identification::objective`] (40 s of excitation on the B 8 / C 1.6 tire, seed 14: from
//! the prior alone B −16 % and C +15 %, reported B −5.5 % and C +4.4 %); each estimate's
//! [`Estimate::placement_spread`] is how far the placements' estimates lie apart, and
//! [`Estimate::placement_dependent`] says when that is wider than its interval (which sees
//! only the windows it was fitted on). With H the
//! Gauss–Newton Hessian of θ with the offsets marginalised, a parameter whose posterior
//! standard deviation √(H⁻¹)ᵢᵢ stays above [`IdentifyParams::excitation_ratio`] of the
//! prior's is reported as not excited; the intervals take the sandwich H⁻¹ (Σ_w s_w s_wᵀ + Λ)
//! H⁻¹ over the windows' scores s_w (Λ the prior's information), which counts the windows as
//! independent rather than every residual, and widens with the residuals the data actually
//! leave ([`Estimate::log_sd`]).
//!
//! Rows lost on the way (gaps up to [`IdentifyParams::max_gap`]) are spanned: the prediction
//! steps across them under the input interpolated between the rows at their ends, and [`Identification::missing_rows`] counts
//! them.
//!
//! Rows whose estimate the filter predicted across a lost motion-capture frame (from the
//! log's `pose_time` and `poses` columns) are left out of the residuals: they measure the
//! filter, not the car. [`Identification::frames`] counts the frames lost.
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
mod placement;
mod windows;

pub use error::{Error, Result};
pub use fit::{
    Estimate, Identification, IdentifyParams, Log, NAMES, Placement, Prior, WindowResidual,
};
pub use placement::identify;
pub use windows::FrameCoverage;
