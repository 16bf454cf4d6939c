//! The asynchronous state Kalman filter (paper §III-A): mocap pose and IMU yaw rate fused into
//! position, velocity and acceleration of x, y and the unwrapped yaw ψ.
//!
//! # Model
//!
//! The state is X = [x, y, ψ, ẋ, ẏ, ψ̇, ẍ, ÿ, ψ̈] (world frame; its first six entries are
//! [`VehicleState::to_array`]'s layout), in units
//! [m, m, rad, m/s, m/s, rad/s, m/s², m/s², rad/s²]. Each of the three axes x, y, ψ is an
//! independent constant-acceleration model,
//!
//! ```text
//! X(t + Δt) = F(Δt) X(t) + w,   F(Δt) = ⎡ I  Δt·I  Δt²/2·I ⎤
//!                                       ⎢ 0    I     Δt·I  ⎥
//!                                       ⎣ 0    0       I   ⎦
//! ```
//!
//! with the process noise w ~ N(0, Q(Δt)) of [`ProcessNoise`]. A pose observation measures
//! z = [x, y, ψ] + v (v ~ N(0, diag(σ²_p, σ²_p, σ²_ψ))), a yaw-rate observation z = ψ̇ + v
//! (v ~ N(0, σ²_ψ̇)).
//!
//! # Asynchrony
//!
//! Each observation carries its own timestamp. The filter predicts its newest posterior to that
//! time and updates there. An observation older than the newest one (a delayed mocap frame, an
//! IMU message overtaken by a pose) rolls the filter back: it keeps a fixed-capacity history of
//! (time, observation, posterior), restarts from the newest posterior not after the late
//! observation, applies it, and re-applies every stored later observation in time order.
//! Observations older than the whole history are dropped and counted. The result is the same,
//! to rounding, as if the observations had arrived in time order.
//!
//! # Pure steps
//!
//! The prediction and the update are pure functions of a [`KalmanModel`] on a
//! [`StateAndCovariance`], passed in and returned (adskalman's style); the history of
//! [`KalmanFilter`] stores their values, and code that keeps its own states (an offline pass
//! over a log) calls them directly.

use std::collections::VecDeque;

use drift_model::VehicleState;
use nalgebra::{SMatrix, SVector};
use serde::{Deserialize, Serialize};

use crate::error::{Error, Result, positive};

mod model;
pub use model::{KalmanModel, Measurement, NumericalError, StateAndCovariance};

/// Number of states: position, velocity and acceleration of x, y and ψ.
pub const STATE_DIM: usize = 9;

/// A state vector [x, y, ψ, ẋ, ẏ, ψ̇, ẍ, ÿ, ψ̈]
/// ([m, m, rad, m/s, m/s, rad/s, m/s², m/s², rad/s²]).
pub type StateVector = SVector<f64, STATE_DIM>;

/// A state covariance, in the layout of [`StateVector`] \[products of the entries' units\].
pub type StateCovariance = SMatrix<f64, STATE_DIM, STATE_DIM>;

/// Index of the yaw ψ in [`StateVector`].
pub(crate) const YAW: usize = 2;
/// Index of ẋ in [`StateVector`].
pub(crate) const VELOCITY_X: usize = 3;
/// Index of ẏ in [`StateVector`].
pub(crate) const VELOCITY_Y: usize = 4;
/// Index of the yaw rate ψ̇ in [`StateVector`].
const YAW_RATE: usize = 5;
/// Index of ẍ in [`StateVector`].
pub(crate) const ACCELERATION_X: usize = 6;
/// Index of ÿ in [`StateVector`].
pub(crate) const ACCELERATION_Y: usize = 7;

/// The process-noise model Q(Δt) of one axis, applied to x, y (with the `position` value) and
/// ψ (with the `yaw` value) independently.
///
/// In TOML: `{ kind = "continuous", position = 0.05, yaw = 0.05 }` or
/// `{ kind = "discrete", position = 0.05, yaw = 0.05 }`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
pub enum ProcessNoise {
    /// Continuous white jerk with spectral density q, discretised exactly:
    ///
    /// ```text
    /// Q(Δt) = q ⎡ Δt⁵/20  Δt⁴/8  Δt³/6 ⎤
    ///           ⎢ Δt⁴/8   Δt³/3  Δt²/2 ⎥
    ///           ⎣ Δt³/6   Δt²/2  Δt    ⎦
    /// ```
    ///
    /// Two predictions over Δt/2 give exactly the covariance of one over Δt, so the filter's
    /// uncertainty does not depend on how often observations arrive: the right model for
    /// asynchronous, irregular sensors.
    Continuous {
        /// Spectral density q of the jerk of x and of y \[m²/s⁵\].
        position: f64,
        /// Spectral density q of the yaw jerk \[rad²/s⁵\].
        yaw: f64,
    },
    /// The authors' model, filterpy's `Q_discrete_white_noise(dim=3, dt, var)`: one
    /// independent acceleration increment of variance σ² per prediction, Q(Δt) = σ² g gᵀ with
    /// g = [Δt²/2, Δt, 1]ᵀ.
    ///
    /// The noise is per prediction, not per second: the more observations arrive, the more
    /// process noise accumulates. A prediction over Δt = 0 (two observations with one
    /// timestamp) adds none, here, rather than σ² on the acceleration.
    Discrete {
        /// Variance σ² of the acceleration increment of x and of y per prediction \[m²/s⁴\].
        position: f64,
        /// Variance σ² of the yaw-acceleration increment per prediction \[rad²/s⁴\].
        yaw: f64,
    },
}

impl Default for ProcessNoise {
    /// [`Continuous`](Self::Continuous) with q = 0.05 m²/s⁵ and 0.05 rad²/s⁵ (see
    /// [`KalmanParams`] for why).
    fn default() -> Self {
        Self::Continuous {
            position: 0.05,
            yaw: 0.05,
        }
    }
}

impl ProcessNoise {
    /// Checks that both values are finite and positive.
    ///
    /// # Errors
    /// [`Error::InvalidParameter`] naming `position` or `yaw`.
    pub fn validate(&self) -> Result<()> {
        let (Self::Continuous { position, yaw } | Self::Discrete { position, yaw }) = *self;
        positive("position", position)?;
        positive("yaw", yaw)?;
        Ok(())
    }

    /// The 3 × 3 per-axis covariance over `dt` \[s\] (≥ 0) for the value `q` of one axis.
    fn axis(&self, q: f64, dt: f64) -> SMatrix<f64, 3, 3> {
        match self {
            Self::Continuous { .. } => {
                let (dt2, dt3) = (dt * dt, dt * dt * dt);
                let (dt4, dt5) = (dt3 * dt, dt3 * dt2);
                SMatrix::<f64, 3, 3>::new(
                    dt5 / 20.0,
                    dt4 / 8.0,
                    dt3 / 6.0,
                    dt4 / 8.0,
                    dt3 / 3.0,
                    dt2 / 2.0,
                    dt3 / 6.0,
                    dt2 / 2.0,
                    dt,
                ) * q
            }
            Self::Discrete { .. } => {
                let g = SVector::<f64, 3>::new(0.5 * dt * dt, dt, 1.0);
                g * g.transpose() * q
            }
        }
    }

    /// The per-axis covariances over `dt` \[s\] (≥ 0): (x and y, ψ).
    fn axes(&self, dt: f64) -> (SMatrix<f64, 3, 3>, SMatrix<f64, 3, 3>) {
        let (Self::Continuous { position, yaw } | Self::Discrete { position, yaw }) = *self;
        let unit = self.axis(1.0, dt);
        (unit * position, unit * yaw)
    }

    /// The full 9 × 9 process covariance Q(Δt) over `dt` \[s\] (≥ 0).
    #[must_use]
    pub fn covariance(&self, dt: f64) -> StateCovariance {
        let (Self::Continuous { position, yaw } | Self::Discrete { position, yaw }) = *self;
        let mut q = StateCovariance::zeros();
        for (axis, value) in [(0, position), (1, position), (YAW, yaw)] {
            let block = self.axis(value, dt);
            for a in 0..3 {
                for b in 0..3 {
                    q[(axis + 3 * a, axis + 3 * b)] = block[(a, b)];
                }
            }
        }
        q
    }
}

/// Configuration of the [`KalmanFilter`].
///
/// The measurement variances and P0 are the authors' (their code passes `sqrt(value)` as
/// standard deviations). The process noise keeps their number, 0.05, but as the spectral
/// density of [`ProcessNoise::Continuous`] rather than their per-prediction variance
/// ([`ProcessNoise::Discrete`], which reproduces their filter exactly): the discrete model's
/// smoothing changes with the observation rate. The measurements behind that choice, on both
/// cars, are in `docs/tuning.md`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct KalmanParams {
    /// Variance σ²_p of a pose observation's x and y \[m²\]. Default 1e-6 (1 mm standard
    /// deviation).
    pub pose_position_variance: f64,
    /// Variance σ²_ψ of a pose observation's yaw \[rad²\]. Default 1e-6.
    pub pose_yaw_variance: f64,
    /// Variance σ²_ψ̇ of a yaw-rate observation \[(rad/s)²\]. Default 0.0016 (0.04 rad/s).
    pub yaw_rate_variance: f64,
    /// Process noise. Default [`ProcessNoise::Continuous`], q = 0.05 m²/s⁵ and 0.05 rad²/s⁵.
    pub process_noise: ProcessNoise,
    /// Initial variance of every state, the diagonal of P0 \[the square of each state's unit\].
    /// Default 500 (the authors').
    pub initial_variance: f64,
    /// Number of (time, observation, posterior) entries kept for out-of-order observations
    /// \[count\], ≥ 1. Default 32: at 120 Hz pose and 200 Hz yaw rate, 0.1 s of observations.
    pub history: usize,
}

impl Default for KalmanParams {
    fn default() -> Self {
        Self {
            pose_position_variance: 1e-6,
            pose_yaw_variance: 1e-6,
            yaw_rate_variance: 0.0016,
            process_noise: ProcessNoise::default(),
            initial_variance: 500.0,
            history: 32,
        }
    }
}

impl KalmanParams {
    /// Checks that every variance is finite and positive and that the history holds at least
    /// one entry.
    ///
    /// # Errors
    /// [`Error::InvalidParameter`] naming the first offending field.
    pub fn validate(&self) -> Result<()> {
        positive("pose_position_variance", self.pose_position_variance)?;
        positive("pose_yaw_variance", self.pose_yaw_variance)?;
        positive("yaw_rate_variance", self.yaw_rate_variance)?;
        self.process_noise.validate()?;
        positive("initial_variance", self.initial_variance)?;
        if self.history == 0 {
            return Err(Error::InvalidParameter {
                name: "history".into(),
                value: 0.0,
                reason: "must be >= 1",
            });
        }
        Ok(())
    }
}

/// The filter's estimate at one time: mean and covariance of [`StateVector`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StateEstimate {
    /// Time the estimate refers to \[s\].
    pub time: f64,
    /// Mean [x, y, ψ, ẋ, ẏ, ψ̇, ẍ, ÿ, ψ̈] ([m, m, rad, m/s, m/s, rad/s, m/s², m/s², rad/s²]);
    /// ψ is unwrapped (continuous across ±π).
    pub mean: StateVector,
    /// Covariance of `mean` \[products of the entries' units\]: symmetric positive definite.
    pub covariance: StateCovariance,
}

impl StateEstimate {
    /// Position (x, y) \[m\].
    #[must_use]
    pub fn position(&self) -> [f64; 2] {
        [self.mean[0], self.mean[1]]
    }

    /// Unwrapped yaw ψ \[rad\].
    #[must_use]
    pub fn yaw(&self) -> f64 {
        self.mean[YAW]
    }

    /// World-frame velocity (ẋ, ẏ) \[m/s\].
    #[must_use]
    pub fn velocity(&self) -> [f64; 2] {
        [self.mean[3], self.mean[4]]
    }

    /// Yaw rate ψ̇ \[rad/s\].
    #[must_use]
    pub fn yaw_rate(&self) -> f64 {
        self.mean[YAW_RATE]
    }

    /// World-frame acceleration (ẍ, ÿ) \[m/s²\].
    #[must_use]
    pub fn acceleration(&self) -> [f64; 2] {
        [self.mean[6], self.mean[7]]
    }

    /// Yaw acceleration ψ̈ \[rad/s²\].
    #[must_use]
    pub fn yaw_acceleration(&self) -> f64 {
        self.mean[8]
    }

    /// The covariance \[products of the entries' units\].
    #[must_use]
    pub fn covariance(&self) -> &StateCovariance {
        &self.covariance
    }

    /// Standard deviation of state `index` (in [`StateVector`]'s layout) \[its unit\]; NaN for
    /// an index out of range.
    #[must_use]
    pub fn std_dev(&self, index: usize) -> f64 {
        if index < STATE_DIM {
            self.covariance[(index, index)].sqrt()
        } else {
            f64::NAN
        }
    }

    /// The first six states as the model's X = [x, y, ψ, ẋ, ẏ, ψ̇].
    #[must_use]
    pub fn vehicle_state(&self) -> VehicleState {
        VehicleState::from_array(std::array::from_fn(|i| self.mean[i]))
    }
}

/// What the filter did with one observation.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Outcome {
    /// The first pose: the filter was initialised from it.
    Initialised,
    /// Applied at the newest time (no rollback).
    Applied,
    /// Older than the newest observation: applied after a rollback, followed by `replayed`
    /// stored later observations.
    AppliedLate {
        /// Number of later observations re-applied \[count\].
        replayed: usize,
    },
    /// A pose earlier than the one the filter was initialised from, while the history still
    /// held everything since: the filter was re-initialised from it and `replayed`
    /// observations re-applied.
    Reinitialised {
        /// Number of later observations re-applied \[count\].
        replayed: usize,
    },
    /// Rejected: a non-finite time or value.
    RejectedNonFinite,
    /// Dropped: older than everything in the history.
    DroppedTooOld,
    /// Dropped: a yaw rate before the first pose.
    DroppedUninitialised,
    /// Rejected: the update failed numerically (innovation covariance not positive definite or
    /// a non-finite result). The filter kept its previous state.
    RejectedNumerical,
}

/// Counts of what happened to the observations, for telemetry. All counts are \[count\].
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct KalmanTelemetry {
    /// Pose observations applied (including the initialising one and late ones) \[count\].
    pub poses: u64,
    /// Yaw-rate observations applied (including late ones) \[count\].
    pub yaw_rates: u64,
    /// Observations among the applied ones that arrived out of order \[count\].
    pub late: u64,
    /// Observations rejected for a non-finite time or value \[count\].
    pub non_finite: u64,
    /// Observations dropped as older than the whole history \[count\].
    pub too_old: u64,
    /// Yaw rates dropped because no pose had initialised the filter yet \[count\].
    pub uninitialised: u64,
    /// Observations rejected because the update failed numerically \[count\].
    pub numerical: u64,
}

/// A motion-capture pose of the car's body.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct PoseObservation {
    /// Capture time \[s\].
    pub t: f64,
    /// Position x \[m\], world frame.
    pub x: f64,
    /// Position y \[m\], world frame.
    pub y: f64,
    /// Yaw ψ \[rad\], counter-clockwise from +x, on any branch (the filter unwraps it).
    pub yaw: f64,
}

/// A gyro's yaw rate.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct YawRateObservation {
    /// Capture time \[s\].
    pub t: f64,
    /// Yaw rate ψ̇ \[rad/s\], counter-clockwise positive.
    pub yaw_rate: f64,
}

/// One sensor observation, timestamped at its capture.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Observation {
    /// A motion-capture pose.
    Pose(PoseObservation),
    /// An IMU yaw rate.
    YawRate(YawRateObservation),
}

/// One history entry: an observation and the posterior after applying it.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Entry {
    /// Observation time \[s\].
    time: f64,
    /// The observation.
    observation: Measurement,
    /// Posterior after the observation.
    posterior: StateAndCovariance,
}

/// The asynchronous Kalman filter on the constant-acceleration model of the module docs.
///
/// ```
/// use drift_control::estimate::kalman::{
///     KalmanFilter, KalmanParams, Observation, Outcome, PoseObservation, YawRateObservation,
/// };
/// let mut kf = KalmanFilter::new(KalmanParams::default())?;
/// let pose = |t, x| Observation::Pose(PoseObservation { t, x, y: 1.0, yaw: 0.0 });
/// for k in 0..120 {
///     let t = f64::from(k) / 120.0;
///     kf.observe(&pose(t, 2.0 * t)); // 2 m/s along +x
/// }
/// // A late yaw rate, 10 frames old: the filter rolls back, applies it, replays the 10 poses.
/// let late = Observation::YawRate(YawRateObservation { t: 0.91, yaw_rate: 0.0 });
/// assert_eq!(kf.observe(&late), Outcome::AppliedLate { replayed: 10 });
/// // Older than the 32 stored observations: dropped and counted.
/// assert_eq!(kf.observe(&pose(0.5, 1.0)), Outcome::DroppedTooOld);
/// let now = kf.estimate_at(1.0);
/// assert!((now.velocity()[0] - 2.0).abs() < 1e-3 && (now.position()[0] - 2.0).abs() < 1e-3);
/// # Ok::<(), drift_control::Error>(())
/// ```
///
/// # Numerics
///
/// The three axes are independent in the model (block-diagonal F and Q, each measurement
/// reads one axis) and P0 is diagonal, so the 9-state covariance stays block-diagonal: the
/// filter runs as three 3-state filters (x, y, ψ), exactly the 9-state filter up to rounding.
/// The x and y blocks are moreover equal (same P0, noise and measurement variance), so one
/// 3 × 3 matrix serves both. A pose is three scalar updates (the position of each axis;
/// sequential scalar updates are exact for independent measurement noise), a yaw rate one
/// scalar update of the yaw velocity. Each uses the Joseph form
/// P⁺ = (I − K h) P (I − K h)ᵀ + K r Kᵀ with K = P hᵀ / s (s = h P hᵀ + r > 0), and every
/// covariance is symmetrised, P ← (P + Pᵀ)/2, after each prediction and update, so P stays
/// symmetric positive definite. [`estimate_at`](Self::estimate_at) assembles the 9 × 9
/// covariance from the blocks. Non-finite observations and failed updates leave the filter
/// untouched. Nothing allocates after [`new`](Self::new): the history is allocated once at its
/// full capacity.
#[derive(Debug, Clone)]
pub struct KalmanFilter {
    model: KalmanModel,
    /// Time-ordered (time, observation, posterior); its back is the current posterior.
    history: VecDeque<Entry>,
    /// Whether the history's front is still the entry the filter was initialised from (no
    /// entry has been evicted since).
    front_is_origin: bool,
    telemetry: KalmanTelemetry,
    /// Capture time of the newest pose applied \[s\]; `None` before the first.
    newest_pose: Option<f64>,
}

impl KalmanFilter {
    /// A filter waiting for its first pose.
    ///
    /// # Errors
    /// [`Error::InvalidParameter`] if `params` does not [validate](KalmanParams::validate).
    pub fn new(params: KalmanParams) -> Result<Self> {
        Ok(Self {
            model: KalmanModel::new(params)?,
            history: VecDeque::with_capacity(params.history),
            front_is_origin: false,
            telemetry: KalmanTelemetry::default(),
            newest_pose: None,
        })
    }

    /// The configuration.
    #[must_use]
    pub fn params(&self) -> &KalmanParams {
        self.model.params()
    }

    /// Whether a pose has initialised the filter.
    #[must_use]
    pub fn is_initialised(&self) -> bool {
        !self.history.is_empty()
    }

    /// Time of the newest observation applied \[s\]; `None` before initialisation.
    #[must_use]
    pub fn time(&self) -> Option<f64> {
        self.history.back().map(|e| e.time)
    }

    /// Capture time of the newest motion-capture pose the filter has applied \[s\]; `None`
    /// before the first. An estimate at t predicts across t minus it: longer than the mocap's
    /// latency plus one frame interval when frames were lost.
    #[must_use]
    pub fn newest_pose_time(&self) -> Option<f64> {
        self.newest_pose
    }

    /// Counts of applied, late, rejected and dropped observations.
    #[must_use]
    pub fn telemetry(&self) -> KalmanTelemetry {
        self.telemetry
    }

    /// Forgets every observation (the counters too): the filter waits for a pose again.
    pub fn reset(&mut self) {
        self.history.clear();
        self.front_is_origin = false;
        self.telemetry = KalmanTelemetry::default();
        self.newest_pose = None;
    }

    /// Applies an observation at its capture time, rolling back for a late one (see the
    /// module docs).
    ///
    /// A pose's yaw is unwrapped against the predicted yaw: the innovation is
    /// wrap(yaw − ψ̂) ∈ (−π, π]. The first pose initialises the filter: mean
    /// [x, y, yaw, 0, …, 0], covariance P0 = `initial_variance`·I, then updated with this pose.
    /// Yaw rates before the first pose are dropped (and counted).
    pub fn observe(&mut self, observation: &Observation) -> Outcome {
        match *observation {
            Observation::Pose(p) => self.observe_pose(p.t, p.x, p.y, p.yaw),
            Observation::YawRate(r) => self.observe_yaw_rate(r.t, r.yaw_rate),
        }
    }

    /// Applies a mocap pose observed at time `t` \[s\]: position `x`, `y` \[m\] and yaw \[rad\] on
    /// any branch.
    fn observe_pose(&mut self, t: f64, x: f64, y: f64, yaw: f64) -> Outcome {
        if !(t.is_finite() && x.is_finite() && y.is_finite() && yaw.is_finite()) {
            self.telemetry.non_finite += 1;
            return Outcome::RejectedNonFinite;
        }
        let outcome = self.insert(t, Measurement::Pose { x, y, yaw });
        if matches!(
            outcome,
            Outcome::Initialised
                | Outcome::Applied
                | Outcome::AppliedLate { .. }
                | Outcome::Reinitialised { .. }
        ) {
            self.newest_pose = Some(self.newest_pose.map_or(t, |newest| newest.max(t)));
        }
        outcome
    }

    /// Applies an IMU yaw rate `yaw_rate` \[rad/s\] observed at time `t` \[s\].
    fn observe_yaw_rate(&mut self, t: f64, yaw_rate: f64) -> Outcome {
        if !(t.is_finite() && yaw_rate.is_finite()) {
            self.telemetry.non_finite += 1;
            return Outcome::RejectedNonFinite;
        }
        self.insert(t, Measurement::YawRate(yaw_rate))
    }

    /// The estimate at time `t` \[s\], without changing the filter: the newest posterior not
    /// after `t`, predicted to `t`.
    ///
    /// For `t` at or after the newest observation (the controller's usual case) that is the
    /// current posterior predicted forward; for an earlier `t` the history's posterior at or
    /// before `t`. Before the oldest stored posterior, the mean is extrapolated backwards with
    /// F(t − t_oldest) and the covariance grown by Q(t_oldest − t). Before initialisation it is
    /// the prior: mean 0, covariance P0. A non-finite `t` gives the newest posterior as it is.
    #[must_use]
    pub fn estimate_at(&self, t: f64) -> StateEstimate {
        let Some(newest) = self.history.back() else {
            let prior = StateVector::zeros();
            return StateAndCovariance::new(&prior, self.params().initial_variance).estimate(t);
        };
        if !t.is_finite() {
            return newest.posterior.estimate(newest.time);
        }
        match self.base_index(t) {
            Some(i) => {
                let base = &self.history[i];
                self.model
                    .predict(&base.posterior, t - base.time)
                    .estimate(t)
            }
            None => {
                let oldest = &self.history[0];
                let dt = t - oldest.time;
                self.model.propagate(&oldest.posterior, dt, -dt).estimate(t)
            }
        }
    }

    /// Index of the newest entry with time ≤ `t`.
    fn base_index(&self, t: f64) -> Option<usize> {
        // The history is time-ordered: entries with time <= t form a prefix.
        self.history.partition_point(|e| e.time <= t).checked_sub(1)
    }

    /// Applies `observation` at `t` \[s\] (both finite).
    fn insert(&mut self, t: f64, observation: Measurement) -> Outcome {
        let Some(newest) = self.history.back() else {
            return match observation {
                Measurement::Pose { .. } => self.initialise(t, observation),
                Measurement::YawRate(_) => {
                    self.telemetry.uninitialised += 1;
                    Outcome::DroppedUninitialised
                }
            };
        };
        if t >= newest.time {
            let Some(entry) = self.apply(newest.time, &newest.posterior, t, observation) else {
                self.telemetry.numerical += 1;
                return Outcome::RejectedNumerical;
            };
            if self.history.len() == self.params().history {
                self.history.pop_front();
                self.front_is_origin = false;
            }
            self.history.push_back(entry);
            self.count(observation, false);
            return Outcome::Applied;
        }
        match self.base_index(t) {
            Some(base) => self.insert_late(base, t, observation),
            None => {
                let room = self.history.len() < self.params().history;
                if self.front_is_origin && room && matches!(observation, Measurement::Pose { .. }) {
                    self.reinitialise(t, observation)
                } else {
                    self.telemetry.too_old += 1;
                    Outcome::DroppedTooOld
                }
            }
        }
    }

    /// Starts the filter from the pose `observation` at `t` (history empty).
    fn initialise(&mut self, t: f64, observation: Measurement) -> Outcome {
        let Some(entry) = self.origin(t, observation) else {
            self.telemetry.numerical += 1;
            return Outcome::RejectedNumerical;
        };
        self.history.push_back(entry);
        self.front_is_origin = true;
        self.count(observation, false);
        Outcome::Initialised
    }

    /// The posterior after initialising from the pose `observation` at `t`.
    fn origin(&self, t: f64, observation: Measurement) -> Option<Entry> {
        let Measurement::Pose { x, y, yaw } = observation else {
            return None;
        };
        let posterior = self.model.initialise(x, y, yaw).ok()?;
        Some(Entry {
            time: t,
            observation,
            posterior,
        })
    }

    /// A pose older than the origin, while the history holds everything since the origin:
    /// start from it and replay the whole history.
    fn reinitialise(&mut self, t: f64, observation: Measurement) -> Outcome {
        let Some(entry) = self.origin(t, observation) else {
            self.telemetry.numerical += 1;
            return Outcome::RejectedNumerical;
        };
        self.history.push_front(entry);
        let replayed = self.replay_from(1);
        self.count(observation, true);
        Outcome::Reinitialised { replayed }
    }

    /// Inserts a late `observation` at `t` after the entry `base` (time ≤ t) and replays the
    /// later entries.
    fn insert_late(&mut self, base: usize, t: f64, observation: Measurement) -> Outcome {
        let b = &self.history[base];
        let Some(entry) = self.apply(b.time, &b.posterior, t, observation) else {
            self.telemetry.numerical += 1;
            return Outcome::RejectedNumerical;
        };
        let mut at = base + 1;
        if self.history.len() == self.params().history {
            // Make room by evicting the oldest entry; its information lives on in the
            // posteriors after it (and in `entry`, computed from `base`).
            self.history.pop_front();
            self.front_is_origin = false;
            at -= 1;
        }
        self.history.insert(at, entry);
        let replayed = self.replay_from(at + 1);
        self.count(observation, true);
        Outcome::AppliedLate { replayed }
    }

    /// Re-applies the entries from `start` on, each from the posterior before it, and returns
    /// how many were re-applied. An entry whose update now fails keeps the previous posterior
    /// (it cannot fail differently than the first time in practice: P only depends on times).
    fn replay_from(&mut self, start: usize) -> usize {
        for i in start..self.history.len() {
            let prev = &self.history[i - 1];
            let (from, before) = (prev.time, prev.posterior);
            let (time, observation) = (self.history[i].time, self.history[i].observation);
            let posterior = match self.apply(from, &before, time, observation) {
                Some(e) => e.posterior,
                None => {
                    self.telemetry.numerical += 1;
                    self.model.predict(&before, time - from)
                }
            };
            self.history[i].posterior = posterior;
        }
        self.history.len().saturating_sub(start)
    }

    fn count(&mut self, observation: Measurement, late: bool) {
        match observation {
            Measurement::Pose { .. } => self.telemetry.poses += 1,
            Measurement::YawRate(_) => self.telemetry.yaw_rates += 1,
        }
        if late {
            self.telemetry.late += 1;
        }
    }

    /// Predicts the posterior `belief` at time `from` \[s\] to `t` \[s\] and updates it with
    /// `observation`: the resulting history entry, or `None` if the update failed.
    fn apply(
        &self,
        from: f64,
        belief: &StateAndCovariance,
        t: f64,
        observation: Measurement,
    ) -> Option<Entry> {
        let prior = self.model.predict(belief, t - from);
        let posterior = self.model.update(&prior, &observation).ok()?;
        Some(Entry {
            time: t,
            observation,
            posterior,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;
    use rand::seq::SliceRandom;
    use rand::{Rng, SeedableRng};
    use rand_distr::{Distribution, StandardNormal};
    use rand_pcg::Pcg64;
    use std::f64::consts::PI;

    use super::model::symmetrise;
    use drift_model::wrap_angle;

    /// The transition F(Δt) of the module docs on the full state.
    fn transition(dt: f64) -> StateCovariance {
        let mut f = StateCovariance::identity();
        for i in 0..6 {
            f[(i, i + 3)] = dt;
        }
        for i in 0..3 {
            f[(i, i + 6)] = 0.5 * dt * dt;
        }
        f
    }

    /// The straightforward 9-state filter the per-axis one implements (the filter before its
    /// split into axes), observations in time order only: 9 × 9 prediction, a joint 3-row
    /// pose update, Joseph form with a Cholesky of S.
    struct Reference {
        params: KalmanParams,
        /// Time, mean and covariance of the newest posterior; `None` before the first pose.
        posterior: Option<(f64, StateVector, StateCovariance)>,
    }

    impl Reference {
        fn new(params: KalmanParams) -> Self {
            Self {
                params,
                posterior: None,
            }
        }

        fn predict(
            &self,
            mean: &StateVector,
            covariance: &StateCovariance,
            dt: f64,
        ) -> (StateVector, StateCovariance) {
            if dt == 0.0 {
                return (*mean, *covariance);
            }
            let f = transition(dt);
            let covariance = symmetrise(
                f * covariance * f.transpose() + self.params.process_noise.covariance(dt),
            );
            (f * mean, covariance)
        }

        /// Applies `observation` at `t` (≥ every earlier one); whether it was applied.
        fn observe(&mut self, t: f64, observation: Measurement) -> bool {
            let (from, mean, covariance) = match (self.posterior, observation) {
                (Some(p), _) => p,
                (None, Measurement::Pose { x, y, yaw }) => {
                    let mut mean = StateVector::zeros();
                    mean[0] = x;
                    mean[1] = y;
                    mean[YAW] = yaw;
                    (
                        t,
                        mean,
                        StateCovariance::identity() * self.params.initial_variance,
                    )
                }
                (None, Measurement::YawRate(_)) => return false,
            };
            assert!(t >= from);
            let (mean, covariance) = self.predict(&mean, &covariance, t - from);
            let p = &self.params;
            let updated = match observation {
                Measurement::Pose { x, y, yaw } => {
                    let mut h = SMatrix::<f64, 3, STATE_DIM>::zeros();
                    h[(0, 0)] = 1.0;
                    h[(1, 1)] = 1.0;
                    h[(2, YAW)] = 1.0;
                    let innovation = SVector::<f64, 3>::new(
                        x - mean[0],
                        y - mean[1],
                        wrap_angle(yaw - mean[YAW]),
                    );
                    let r = SMatrix::<f64, 3, 3>::from_diagonal(&SVector::<f64, 3>::new(
                        p.pose_position_variance,
                        p.pose_position_variance,
                        p.pose_yaw_variance,
                    ));
                    reference_update(&mean, &covariance, &h, &innovation, &r)
                }
                Measurement::YawRate(rate) => {
                    let mut h = SMatrix::<f64, 1, STATE_DIM>::zeros();
                    h[(0, YAW_RATE)] = 1.0;
                    let innovation = SVector::<f64, 1>::new(rate - mean[YAW_RATE]);
                    let r = SMatrix::<f64, 1, 1>::new(p.yaw_rate_variance);
                    reference_update(&mean, &covariance, &h, &innovation, &r)
                }
            };
            let (mean, covariance) = updated.expect("the reference update succeeds");
            self.posterior = Some((t, mean, covariance));
            true
        }

        /// The newest posterior predicted to `t` (≥ its time).
        fn estimate_at(&self, t: f64) -> StateEstimate {
            let (from, mean, covariance) = self.posterior.expect("initialised");
            let (mean, covariance) = self.predict(&mean, &covariance, t - from);
            StateEstimate {
                time: t,
                mean,
                covariance,
            }
        }
    }

    /// The general Kalman update in Joseph form with y = `innovation`:
    /// S = H P Hᵀ + R, K = P Hᵀ S⁻¹, X⁺ = X̂ + K y, P⁺ = (I − K H) P (I − K H)ᵀ + K R Kᵀ.
    fn reference_update<const M: usize>(
        mean: &StateVector,
        covariance: &StateCovariance,
        h: &SMatrix<f64, M, STATE_DIM>,
        innovation: &SVector<f64, M>,
        r: &SMatrix<f64, M, M>,
    ) -> Option<(StateVector, StateCovariance)> {
        let s = symmetrise(h * covariance * h.transpose() + r);
        let cholesky = s.cholesky()?;
        let k = cholesky.solve(&(h * covariance)).transpose();
        let mean = mean + k * innovation;
        let i_kh = StateCovariance::identity() - k * h;
        let covariance = symmetrise(i_kh * covariance * i_kh.transpose() + k * r * k.transpose());
        Some((mean, covariance))
    }

    #[derive(Debug, Clone, Copy, PartialEq)]
    enum Sensor {
        Pose,
        YawRate,
    }

    /// Pose at 120 Hz from t = 0 and yaw rate at 200 Hz from t = 0.7 ms, merged in time order.
    fn schedule(duration: f64) -> Vec<(f64, Sensor)> {
        let mut events: Vec<(f64, Sensor)> = (0..)
            .map(|k| (f64::from(k) / 120.0, Sensor::Pose))
            .take_while(|e| e.0 <= duration)
            .chain(
                (0..)
                    .map(|j| (0.0007 + f64::from(j) / 200.0, Sensor::YawRate))
                    .take_while(|e| e.0 <= duration),
            )
            .collect();
        events.sort_by(|a, b| a.0.total_cmp(&b.0));
        events
    }

    fn normal(rng: &mut Pcg64) -> f64 {
        StandardNormal.sample(rng)
    }

    /// An exact draw of the process noise w ~ N(0, Q(Δt)), axis by axis.
    fn process_draw(noise: &ProcessNoise, dt: f64, rng: &mut Pcg64) -> StateVector {
        let (ProcessNoise::Continuous { position, yaw } | ProcessNoise::Discrete { position, yaw }) =
            *noise;
        let mut w = StateVector::zeros();
        for (axis, q) in [(0, position), (1, position), (YAW, yaw)] {
            let sample = match noise {
                // Q(Δt) = q S Q̃ S with S = diag(Δt^2.5, Δt^1.5, Δt^0.5) and a constant,
                // well-conditioned Q̃ (a direct Cholesky of Q fails for Δt below ~1 ms).
                ProcessNoise::Continuous { .. } => {
                    let unit = SMatrix::<f64, 3, 3>::new(
                        1.0 / 20.0,
                        1.0 / 8.0,
                        1.0 / 6.0,
                        1.0 / 8.0,
                        1.0 / 3.0,
                        1.0 / 2.0,
                        1.0 / 6.0,
                        1.0 / 2.0,
                        1.0,
                    );
                    let scale = SVector::<f64, 3>::new(dt.powf(2.5), dt.powf(1.5), dt.sqrt());
                    let l = unit.cholesky().unwrap().l();
                    let n = SVector::<f64, 3>::from_fn(|_, _| normal(rng));
                    (l * n).component_mul(&scale) * q.sqrt()
                }
                // Rank one: a single acceleration increment along g.
                ProcessNoise::Discrete { .. } => {
                    SVector::<f64, 3>::new(0.5 * dt * dt, dt, 1.0) * (q.sqrt() * normal(rng))
                }
            };
            for a in 0..3 {
                w[axis + 3 * a] = sample[a];
            }
        }
        w
    }

    /// One observation with its time.
    #[derive(Debug, Clone, Copy, PartialEq)]
    struct Timed {
        t: f64,
        obs: Measurement,
    }

    /// A truth drawn from the filter's own model (exact sampling on the event times) and its
    /// noisy observations at the configured noise levels. Returns the observations and the
    /// truth at the last event.
    fn simulate(
        params: &KalmanParams,
        duration: f64,
        rng: &mut Pcg64,
    ) -> (Vec<Timed>, StateVector) {
        let mut x = StateVector::zeros();
        for axis in 0..3 {
            x[axis] = 5.0 * normal(rng); // position / yaw
            x[axis + 3] = 2.0 * normal(rng); // velocity
            x[axis + 6] = normal(rng); // acceleration
        }
        let mut observations = Vec::new();
        let mut last = 0.0;
        for (t, sensor) in schedule(duration) {
            x = transition(t - last) * x + process_draw(&params.process_noise, t - last, rng);
            last = t;
            let obs = match sensor {
                Sensor::Pose => Measurement::Pose {
                    x: x[0] + params.pose_position_variance.sqrt() * normal(rng),
                    y: x[1] + params.pose_position_variance.sqrt() * normal(rng),
                    yaw: wrap_angle(x[YAW] + params.pose_yaw_variance.sqrt() * normal(rng)),
                },
                Sensor::YawRate => Measurement::YawRate(
                    x[YAW_RATE] + params.yaw_rate_variance.sqrt() * normal(rng),
                ),
            };
            observations.push(Timed { t, obs });
        }
        (observations, x)
    }

    fn feed(kf: &mut KalmanFilter, o: &Timed) -> Outcome {
        match o.obs {
            Measurement::Pose { x, y, yaw } => kf.observe_pose(o.t, x, y, yaw),
            Measurement::YawRate(w) => kf.observe_yaw_rate(o.t, w),
        }
    }

    /// The χ²(k) quantile for the standard-normal quantile `z`, by Wilson–Hilferty:
    /// χ²_p(k) ≈ k (1 − 2/(9k) + z_p √(2/(9k)))³ (relative error below 1e-3 for k ≥ 100).
    fn chi2_quantile(k: f64, z: f64) -> f64 {
        let c = 2.0 / (9.0 * k);
        k * (1.0 - c + z * c.sqrt()).powi(3)
    }

    /// Runs `runs` independent simulations of `duration` and returns the NEES
    /// ε = eᵀ P⁻¹ e (e = truth − estimate, 9 states) averaged over the runs at the end.
    fn average_nees(params: &KalmanParams, runs: u64, duration: f64) -> f64 {
        let mut total = 0.0;
        for seed in 0..runs {
            let mut rng = Pcg64::seed_from_u64(1000 + seed);
            let (observations, truth) = simulate(params, duration, &mut rng);
            let mut kf = KalmanFilter::new(*params).unwrap();
            for o in &observations {
                feed(&mut kf, o);
            }
            let est = kf.estimate_at(observations.last().unwrap().t);
            let mut e = truth - est.mean;
            e[YAW] = wrap_angle(e[YAW]); // the truth's yaw branch is arbitrary
            let nees = e.dot(&est.covariance.cholesky().unwrap().solve(&e));
            total += nees;
        }
        total / runs as f64
    }

    /// NEES consistency (Bar-Shalom, Li, Kirubarajan §5.4): with the truth drawn from the
    /// filter's model and measurement noise, M·ε̄ ~ χ²(9M) over M independent runs. The truth
    /// starts at a random, moderate state: P0 = 500·I is so vague next to 2 s of 1 mm poses that
    /// its information is negligible (the test would fail if the filter were overconfident).
    fn assert_nees_consistent(params: KalmanParams) {
        let runs = 200;
        let nees = average_nees(&params, runs, 2.0);
        let k = 9.0 * runs as f64;
        let (lo, hi) = (
            chi2_quantile(k, -1.959_964) / runs as f64,
            chi2_quantile(k, 1.959_964) / runs as f64,
        );
        eprintln!(
            "{:?}: average NEES {nees:.3}, 95 % bounds [{lo:.3}, {hi:.3}]",
            params.process_noise
        );
        assert!(
            (lo..=hi).contains(&nees),
            "NEES {nees} outside [{lo}, {hi}]"
        );
    }

    #[test]
    fn nees_is_consistent_with_the_continuous_model() {
        assert_nees_consistent(KalmanParams::default());
    }

    #[test]
    fn nees_is_consistent_with_the_authors_discrete_model() {
        assert_nees_consistent(KalmanParams {
            process_noise: ProcessNoise::Discrete {
                position: 0.05,
                yaw: 0.05,
            },
            ..KalmanParams::default()
        });
    }

    #[test]
    fn chi2_quantiles_match_tables() {
        // χ²_{0.975}(100) = 129.561, χ²_{0.025}(100) = 74.222 (tables).
        assert!((chi2_quantile(100.0, 1.959_964) - 129.561).abs() < 0.05);
        assert!((chi2_quantile(100.0, -1.959_964) - 74.222).abs() < 0.05);
    }

    #[test]
    fn yaw_is_unwrapped_across_the_cut() {
        for (yaw_rate, yaw0) in [(2.5, PI - 0.01), (-2.5, -PI + 0.01), (6.0, 0.0)] {
            let params = KalmanParams::default();
            let mut kf = KalmanFilter::new(params).unwrap();
            let mut rng = Pcg64::seed_from_u64(7);
            let sigma = params.pose_yaw_variance.sqrt();
            let mut previous: Option<f64> = None;
            let mut max_error: f64 = 0.0;
            for (t, sensor) in schedule(30.0) {
                let truth = yaw0 + yaw_rate * t;
                match sensor {
                    Sensor::Pose => {
                        kf.observe_pose(t, 0.0, 0.0, wrap_angle(truth + sigma * normal(&mut rng)))
                    }
                    Sensor::YawRate => kf.observe_yaw_rate(t, yaw_rate + 0.04 * normal(&mut rng)),
                };
                let yaw = kf.estimate_at(t).yaw();
                if t > 0.5 {
                    max_error = max_error.max((yaw - truth).abs());
                }
                if let Some(p) = previous {
                    // Between events (≤ 1/120 s) the yaw moves by ≤ |ψ̇|/120: no 2π jumps.
                    assert!(
                        (yaw - p).abs() < yaw_rate.abs() / 120.0 + 0.01,
                        "jump at {t}"
                    );
                }
                previous = Some(yaw);
            }
            let end = kf.estimate_at(30.0);
            eprintln!(
                "ψ̇ {yaw_rate}: final ψ̂ {:.4} (truth {:.4}), max |error| {max_error:.2e}",
                end.yaw(),
                yaw0 + yaw_rate * 30.0
            );
            assert!(max_error < 5e-3, "max yaw error {max_error}");
            assert!((end.yaw() - (yaw0 + yaw_rate * 30.0)).abs() < 5e-3);
            assert!((end.yaw_rate() - yaw_rate).abs() < 0.01);
        }
    }

    /// Largest element-wise difference relative to the element's size (absolute below 1e-12).
    fn max_relative_difference(a: &StateEstimate, b: &StateEstimate) -> f64 {
        a.mean
            .iter()
            .zip(b.mean.iter())
            .chain(a.covariance.iter().zip(b.covariance.iter()))
            .map(|(u, v)| (u - v).abs() / u.abs().max(v.abs()).max(1e-12))
            .fold(0.0, f64::max)
    }

    #[test]
    fn shuffled_observations_give_the_in_order_estimate() {
        let params = KalmanParams::default();
        let mut rng = Pcg64::seed_from_u64(42);
        let (mut observations, _) = simulate(&params, 3.0, &mut rng);
        // Delivery 2 below delays the mocap by 25 ms and the IMU by 2 ms: the yaw rates of the
        // first 23 ms arrive before any pose and would be dropped whatever the order, so they
        // are left out of every delivery.
        observations.retain(|o| o.t >= 0.023 || matches!(o.obs, Measurement::Pose { .. }));

        // 1. Blocks of 8 shuffled (every observation at most 7 places late; the history holds
        //    32). The first pose stays first: before any pose a yaw rate cannot be used.
        let mut shuffled = observations.clone();
        for block in shuffled[1..].chunks_mut(8) {
            block.shuffle(&mut rng);
        }
        // 2. The realistic case: mocap delayed by 25 ms, the IMU by 2 ms, delivered by arrival.
        let mut delayed = observations.clone();
        let arrival = |o: &Timed| match o.obs {
            Measurement::Pose { .. } => o.t + 0.025,
            Measurement::YawRate(_) => o.t + 0.002,
        };
        delayed.sort_by(|a, b| arrival(a).total_cmp(&arrival(b)));
        assert!(matches!(delayed[0].obs, Measurement::Pose { .. }));

        let end = observations.last().unwrap().t;
        let mut in_order = KalmanFilter::new(params).unwrap();
        for o in &observations {
            feed(&mut in_order, o);
        }
        let reference = in_order.estimate_at(end);
        for (name, order) in [("block-shuffled", &shuffled), ("delayed", &delayed)] {
            let mut kf = KalmanFilter::new(params).unwrap();
            let capacity = kf.history.capacity();
            for o in order {
                feed(&mut kf, o);
            }
            let diff = max_relative_difference(&kf.estimate_at(end), &reference);
            let tel = kf.telemetry();
            eprintln!(
                "{name}: {} late, max relative difference {diff:.1e}",
                tel.late
            );
            assert!(tel.late > 100, "{tel:?}");
            assert_eq!(
                tel.too_old + tel.uninitialised + tel.numerical,
                0,
                "{tel:?}"
            );
            assert_eq!(tel.poses + tel.yaw_rates, observations.len() as u64);
            assert!(diff < 1e-9, "{name}: {diff}");
            assert_eq!(kf.history.capacity(), capacity, "the history reallocated");
        }
        // A past estimate inside the history window comes from the stored posterior, as the
        // in-order filter had it then.
        let mut partial = KalmanFilter::new(params).unwrap();
        let t_mid = observations[observations.len() - 10].t;
        for o in observations.iter().take_while(|o| o.t <= t_mid) {
            feed(&mut partial, o);
        }
        let past = in_order.estimate_at(t_mid + 0.001);
        assert!(max_relative_difference(&past, &partial.estimate_at(t_mid + 0.001)) < 1e-12);
    }

    #[test]
    fn an_earlier_first_pose_reinitialises() {
        let params = KalmanParams::default();
        let mut rng = Pcg64::seed_from_u64(3);
        let (mut observations, _) = simulate(&params, 0.1, &mut rng);
        // Without the yaw rates before the second pose, which a filter initialised by the
        // second pose could not use.
        let second_pose = 1.0 / 120.0;
        observations.retain(|o| o.t >= second_pose || matches!(o.obs, Measurement::Pose { .. }));
        let mut in_order = KalmanFilter::new(params).unwrap();
        for o in &observations {
            feed(&mut in_order, o);
        }
        // The first pose arrives after everything else of the first 0.1 s.
        let mut kf = KalmanFilter::new(params).unwrap();
        assert_eq!(feed(&mut kf, &observations[1]), Outcome::Initialised);
        for o in &observations[2..] {
            feed(&mut kf, o);
        }
        let outcome = feed(&mut kf, &observations[0]);
        assert_eq!(
            outcome,
            Outcome::Reinitialised {
                replayed: observations.len() - 1
            }
        );
        let end = observations.last().unwrap().t;
        let diff = max_relative_difference(&kf.estimate_at(end), &in_order.estimate_at(end));
        assert!(diff < 1e-9, "{diff}");
        // Once the origin has been evicted, an older pose is too old.
        let mut small = KalmanFilter::new(KalmanParams {
            history: 2,
            ..params
        })
        .unwrap();
        for k in 1..4 {
            small.observe_pose(f64::from(k), 0.0, 0.0, 0.0);
        }
        assert_eq!(
            small.observe_pose(0.0, 0.0, 0.0, 0.0),
            Outcome::DroppedTooOld
        );
    }

    #[test]
    fn observations_older_than_the_history_are_dropped() {
        let params = KalmanParams {
            history: 4,
            ..KalmanParams::default()
        };
        let mut kf = KalmanFilter::new(params).unwrap();
        for k in 0..10 {
            let t = f64::from(k) * 0.01;
            kf.observe_pose(t, t, 0.0, 0.0);
        }
        let before = kf.estimate_at(0.09);
        assert_eq!(kf.observe_yaw_rate(0.055, 0.0), Outcome::DroppedTooOld);
        assert_eq!(kf.observe_pose(0.0, 0.0, 0.0, 0.0), Outcome::DroppedTooOld);
        assert_eq!(kf.estimate_at(0.09), before);
        assert!(matches!(
            kf.observe_yaw_rate(0.065, 0.0),
            Outcome::AppliedLate { replayed: 3 }
        ));
        let tel = kf.telemetry();
        assert_eq!(
            (tel.too_old, tel.late, tel.poses, tel.yaw_rates),
            (2, 1, 10, 1)
        );
        assert_eq!(kf.history.len(), 4);
    }

    #[test]
    fn yaw_rates_before_the_first_pose_are_dropped() {
        let mut kf = KalmanFilter::new(KalmanParams::default()).unwrap();
        assert!(!kf.is_initialised());
        assert_eq!(kf.observe_yaw_rate(0.0, 1.0), Outcome::DroppedUninitialised);
        let prior = kf.estimate_at(1.0);
        assert_eq!(prior.mean, StateVector::zeros());
        assert_eq!(prior.covariance, StateCovariance::identity() * 500.0);
        assert_eq!(kf.observe_pose(0.1, 1.0, 2.0, 3.0), Outcome::Initialised);
        assert!(kf.is_initialised());
        let e = kf.estimate_at(0.1);
        assert!((e.position()[0] - 1.0).abs() < 1e-6 && (e.yaw() - 3.0).abs() < 1e-6);
        assert!(e.std_dev(0) < 1.001e-3 && e.std_dev(3) > 20.0);
        assert_eq!(kf.telemetry().uninitialised, 1);
        kf.reset();
        assert!(!kf.is_initialised() && kf.telemetry() == KalmanTelemetry::default());
    }

    #[test]
    fn non_finite_observations_are_rejected_without_effect() {
        let mut kf = KalmanFilter::new(KalmanParams::default()).unwrap();
        assert_eq!(
            kf.observe_pose(f64::NAN, 0.0, 0.0, 0.0),
            Outcome::RejectedNonFinite
        );
        assert!(!kf.is_initialised());
        for k in 0..20 {
            let t = f64::from(k) * 0.01;
            kf.observe_pose(t, t, 0.5 * t, 0.1);
            kf.observe_yaw_rate(t + 0.005, 0.2);
        }
        let before = kf.estimate_at(0.3);
        let bad = [f64::NAN, f64::INFINITY, f64::NEG_INFINITY];
        let mut rejected = 1;
        for v in bad {
            for outcome in [
                kf.observe_pose(v, 0.2, 0.1, 0.1),
                kf.observe_pose(0.2, v, 0.1, 0.1),
                kf.observe_pose(0.2, 0.2, v, 0.1),
                kf.observe_pose(0.1, 0.2, 0.1, v), // late and bad
                kf.observe_yaw_rate(v, 0.2),
                kf.observe_yaw_rate(0.2, v),
            ] {
                assert_eq!(outcome, Outcome::RejectedNonFinite);
                rejected += 1;
            }
        }
        assert_eq!(kf.estimate_at(0.3), before);
        assert_eq!(kf.telemetry().non_finite, rejected);
        // A non-finite query time gives the newest posterior, not NaN.
        let newest = kf.estimate_at(f64::NAN);
        assert!(newest.mean.iter().all(|v| v.is_finite()) && newest.time == kf.time().unwrap());
    }

    #[test]
    fn continuous_noise_does_not_depend_on_the_step_size() {
        let model = KalmanModel::new(KalmanParams::default()).unwrap();
        let prior = StateAndCovariance::new(&StateVector::zeros(), 1.0);
        let one = model.predict(&prior, 0.1).covariance();
        let half = model.predict(&prior, 0.05);
        let two = model.predict(&half, 0.05).covariance();
        assert!((one - two).abs().max() < 1e-15);
        // The discrete model adds its variance per prediction, except over Δt = 0.
        let discrete = KalmanModel::new(KalmanParams {
            process_noise: ProcessNoise::Discrete {
                position: 0.05,
                yaw: 0.05,
            },
            ..KalmanParams::default()
        })
        .unwrap();
        assert_eq!(discrete.predict(&prior, 0.0), prior);
        let d1 = discrete.predict(&prior, 0.1).covariance();
        let dh = discrete.predict(&prior, 0.05);
        let d2 = discrete.predict(&dh, 0.05).covariance();
        assert!((d2[(6, 6)] - d1[(6, 6)] - 0.05).abs() < 1e-12);
    }

    #[test]
    fn params_validate_and_parse() {
        KalmanParams::default().validate().unwrap();
        for bad in [
            KalmanParams {
                history: 0,
                ..KalmanParams::default()
            },
            KalmanParams {
                yaw_rate_variance: 0.0,
                ..KalmanParams::default()
            },
            KalmanParams {
                process_noise: ProcessNoise::Continuous {
                    position: f64::NAN,
                    yaw: 1.0,
                },
                ..KalmanParams::default()
            },
        ] {
            assert!(KalmanFilter::new(bad).is_err());
        }
        let text =
            "history = 16\nprocess_noise = { kind = \"discrete\", position = 0.05, yaw = 0.05 }\n";
        let parsed: KalmanParams = toml::from_str(text).unwrap();
        assert_eq!(parsed.history, 16);
        assert_eq!(parsed.pose_position_variance, 1e-6);
        assert!(matches!(
            parsed.process_noise,
            ProcessNoise::Discrete { .. }
        ));
        assert!(toml::from_str::<KalmanParams>("histroy = 16\n").is_err());
        let round: KalmanParams =
            toml::from_str(&toml::to_string(&KalmanParams::default()).unwrap()).unwrap();
        assert_eq!(round, KalmanParams::default());
    }

    /// Largest element-wise relative difference between two estimates, with the states'
    /// standard deviations as the floor of the scale: |Δxᵢ| / max(|xᵢ|, σᵢ) and
    /// |ΔPᵢⱼ| / max(|Pᵢⱼ|, σᵢ σⱼ) (σ from `b`). Unlike [`max_relative_difference`] it does not
    /// blow up for a mean that happens to be near zero (say an acceleration of 0.004 ± 4.6 m/s²
    /// early on, where the rounding of the first, badly conditioned updates, P0 = 500 against
    /// r = 1e-6, leaves an absolute 1e-11).
    fn scaled_difference(a: &StateEstimate, b: &StateEstimate) -> f64 {
        let sigma = StateVector::from_fn(|i, _| b.covariance[(i, i)].sqrt());
        let relative = |u: f64, v: f64, floor: f64| (u - v).abs() / u.abs().max(v.abs()).max(floor);
        let mut worst: f64 = 0.0;
        for i in 0..STATE_DIM {
            worst = worst.max(relative(a.mean[i], b.mean[i], sigma[i]));
            for j in 0..STATE_DIM {
                let (u, v) = (a.covariance[(i, j)], b.covariance[(i, j)]);
                worst = worst.max(relative(u, v, sigma[i] * sigma[j]));
            }
        }
        worst
    }

    #[test]
    fn per_axis_filter_matches_the_general_nine_state_filter() {
        for process_noise in [
            ProcessNoise::default(),
            ProcessNoise::Discrete {
                position: 0.05,
                yaw: 0.05,
            },
        ] {
            let params = KalmanParams {
                process_noise,
                ..KalmanParams::default()
            };
            // 1. The realistic sensor streams on a truth from the model.
            let (realistic, _) = simulate(&params, 3.0, &mut Pcg64::seed_from_u64(11));
            // 2. Irregular steps (0 to 2 s), large values, yaw anywhere, random sensors.
            let mut rng = Pcg64::seed_from_u64(12);
            let mut t = 0.0;
            let irregular: Vec<Timed> = (0..2000)
                .map(|_| {
                    t += match rng.random_range(0..4) {
                        0 => 0.0,
                        1 => rng.random_range(1e-6..1e-3),
                        2 => rng.random_range(1e-3..0.02),
                        _ => rng.random_range(0.02..2.0),
                    };
                    let obs = if rng.random_bool(0.5) {
                        Measurement::Pose {
                            x: rng.random_range(-50.0..50.0),
                            y: rng.random_range(-50.0..50.0),
                            yaw: rng.random_range(-10.0..10.0),
                        }
                    } else {
                        Measurement::YawRate(rng.random_range(-50.0..50.0))
                    };
                    Timed { t, obs }
                })
                .collect();
            for (name, observations) in [("realistic", &realistic), ("irregular", &irregular)] {
                let mut kf = KalmanFilter::new(params).unwrap();
                let mut reference = Reference::new(params);
                let (mut worst, mut worst_elementwise): (f64, f64) = (0.0, 0.0);
                for o in observations {
                    let outcome = feed(&mut kf, o);
                    let applied = reference.observe(o.t, o.obs);
                    assert_eq!(
                        applied,
                        matches!(outcome, Outcome::Initialised | Outcome::Applied),
                        "{name}: {outcome:?}"
                    );
                    if applied {
                        for at in [o.t, o.t + 0.004, o.t + 0.5] {
                            let (a, b) = (kf.estimate_at(at), reference.estimate_at(at));
                            worst = worst.max(scaled_difference(&a, &b));
                            worst_elementwise =
                                worst_elementwise.max(max_relative_difference(&a, &b));
                        }
                    }
                }
                eprintln!(
                    "{process_noise:?} {name}: max relative difference {worst:.1e} (σ floor), \
                     {worst_elementwise:.1e} (1e-12 floor)"
                );
                assert!(worst < 1e-9, "{name}: {worst}");
            }
        }
    }

    /// One step of a random observation sequence: which sensor, the time advance \[s\], how late
    /// it is delivered \[s\], and a value.
    fn step_strategy() -> impl Strategy<Value = (bool, f64, f64, f64)> {
        (
            any::<bool>(),
            prop_oneof![Just(0.0), 1e-6..1e-3f64, 1e-3..0.02f64, 0.02..2.0f64,],
            prop_oneof![3 => Just(0.0), 1 => 0.0..0.1f64, 1 => 0.0..5.0f64],
            -50.0..50.0f64,
        )
    }

    fn assert_spd(p: &StateCovariance) -> std::result::Result<(), TestCaseError> {
        prop_assert!(p == &p.transpose(), "not symmetric");
        prop_assert!(p.iter().all(|v| v.is_finite()), "not finite");
        prop_assert!(p.cholesky().is_some(), "not positive definite: {p}");
        Ok(())
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(48))]
        #[test]
        fn covariance_stays_symmetric_positive_definite(
            steps in prop::collection::vec(step_strategy(), 300..800),
            discrete in any::<bool>(),
        ) {
            let process_noise = if discrete {
                ProcessNoise::Discrete { position: 0.05, yaw: 0.05 }
            } else {
                ProcessNoise::default()
            };
            let mut kf = KalmanFilter::new(KalmanParams { process_noise, ..KalmanParams::default() }).unwrap();
            let mut t = 0.0;
            for (pose, dt, late, value) in steps {
                t += dt;
                let at = t - late;
                if pose {
                    kf.observe_pose(at, value, -value, value);
                } else {
                    kf.observe_yaw_rate(at, value);
                }
                if kf.is_initialised() {
                    assert_spd(&kf.estimate_at(t).covariance)?;
                    assert_spd(&kf.estimate_at(at - 0.01).covariance)?;
                    prop_assert!(kf.estimate_at(t).mean.iter().all(|v| v.is_finite()));
                }
            }
            for entry in &kf.history {
                assert_spd(&entry.posterior.covariance())?;
            }
        }
    }

    #[test]
    fn long_run_keeps_the_covariance_well_conditioned() {
        // 10 minutes at the sensor rates: P settles instead of drifting.
        let params = KalmanParams::default();
        let mut kf = KalmanFilter::new(params).unwrap();
        let mut rng = Pcg64::seed_from_u64(5);
        let mut p_at_60 = None;
        for (t, sensor) in schedule(600.0) {
            match sensor {
                Sensor::Pose => kf.observe_pose(t, rng.random(), rng.random(), rng.random()),
                Sensor::YawRate => kf.observe_yaw_rate(t, rng.random()),
            };
            if p_at_60.is_none() && t >= 60.0 {
                p_at_60 = Some(kf.estimate_at(60.0).covariance);
            }
        }
        let p = kf.estimate_at(600.0).covariance;
        assert!(p == p.transpose() && p.cholesky().is_some());
        let p60 = p_at_60.unwrap();
        let worst = p
            .iter()
            .zip(p60.iter())
            .map(|(a, b)| (a - b).abs() / b.abs().max(1e-15))
            .fold(0.0, f64::max);
        assert!(worst < 0.05, "steady-state covariance moved by {worst}");
    }
}
