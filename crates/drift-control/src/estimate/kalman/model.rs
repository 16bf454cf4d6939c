//! The filter's two steps as pure functions, in the style of adskalman: a
//! [`StateAndCovariance`] is passed in and the next one returned, nothing is kept between
//! calls. [`KalmanFilter`](super::KalmanFilter) (the history and the out-of-order rollback) is
//! built on them and stores their values; anything else that filters poses and yaw rates (an
//! offline pass over a log) can call them on states of its own.
//!
//! The model and the numerics are the module docs' of [`kalman`](super) and
//! [`KalmanFilter`](super::KalmanFilter)'s.

use drift_model::wrap_angle;
use nalgebra::{SMatrix, SVector};

use super::{KalmanParams, StateCovariance, StateEstimate, StateVector, YAW};
use crate::error::Result;

/// 3-vector of one axis: position, velocity, acceleration.
type AxisVector = SVector<f64, 3>;
/// 3 × 3 matrix of one axis (covariance, transition), in [`AxisVector`]'s layout.
type AxisMatrix = SMatrix<f64, 3, 3>;

/// The filter's belief at one time: the mean of [`StateVector`] and its covariance.
///
/// Stored axis by axis: the 9-state covariance of the filter is block-diagonal (x, y, ψ), and
/// the x and y blocks are equal (see [`KalmanFilter`](super::KalmanFilter)'s numerics). The
/// fields are private so that every value keeps that structure: it is built by
/// [`new`](Self::new) and changed only by [`KalmanModel`]'s steps.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StateAndCovariance {
    /// The mean, row = axis (x, y, ψ), column = position, velocity, acceleration. Its
    /// column-major storage is [`StateVector`]'s layout.
    mean: AxisMatrix,
    /// Covariance of the x axis, which is also that of the y axis: both start from P0, get the
    /// same process noise and are measured together with the same variance, so the same
    /// arithmetic gives the same matrix.
    position: AxisMatrix,
    /// Covariance of the yaw axis.
    yaw: AxisMatrix,
}

impl StateAndCovariance {
    /// Mean `mean` (in [`StateVector`]'s layout, its units), covariance `variance`·I
    /// \[products of the entries' units\]: the filter's prior P0.
    #[must_use]
    pub fn new(mean: &StateVector, variance: f64) -> Self {
        Self {
            mean: AxisMatrix::from_column_slice(mean.as_slice()),
            position: AxisMatrix::identity() * variance,
            yaw: AxisMatrix::identity() * variance,
        }
    }

    /// The mean [x, y, ψ, ẋ, ẏ, ψ̇, ẍ, ÿ, ψ̈] ([m, m, rad, m/s, m/s, rad/s, m/s², m/s², rad/s²]).
    #[must_use]
    pub fn mean(&self) -> StateVector {
        StateVector::from_column_slice(self.mean.as_slice())
    }

    /// The full block-diagonal covariance in [`StateVector`]'s layout \[products of the
    /// entries' units\].
    #[must_use]
    pub fn covariance(&self) -> StateCovariance {
        let mut c = StateCovariance::zeros();
        for a in 0..3 {
            for b in 0..3 {
                let (i, j) = (3 * a, 3 * b);
                c[(i, j)] = self.position[(a, b)];
                c[(i + 1, j + 1)] = self.position[(a, b)];
                c[(i + YAW, j + YAW)] = self.yaw[(a, b)];
            }
        }
        c
    }

    /// This belief as the estimate at `time` \[s\].
    #[must_use]
    pub fn estimate(&self, time: f64) -> StateEstimate {
        StateEstimate {
            time,
            mean: self.mean(),
            covariance: self.covariance(),
        }
    }

    /// Whether every mean and covariance entry is finite.
    fn is_finite(&self) -> bool {
        self.mean
            .iter()
            .chain(self.position.iter())
            .chain(self.yaw.iter())
            .all(|v| v.is_finite())
    }
}

/// One observation's values, without its time: what [`KalmanModel::update`] measures.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Measurement {
    /// A mocap pose.
    Pose {
        /// Position x \[m\], world frame.
        x: f64,
        /// Position y \[m\], world frame.
        y: f64,
        /// Yaw \[rad\], on any branch: the update unwraps it against the prior's ψ.
        yaw: f64,
    },
    /// An IMU yaw rate \[rad/s\].
    YawRate(f64),
}

/// An update that failed numerically: the innovation variance was not positive, or the
/// posterior not finite. The prior is still valid.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
#[error("the Kalman update failed numerically")]
pub struct NumericalError;

/// The constant-acceleration model with its noise ([`KalmanParams`]): the filter's prediction
/// and update as pure functions.
///
/// ```
/// use drift_control::estimate::kalman::{KalmanModel, KalmanParams, Measurement};
/// let model = KalmanModel::new(KalmanParams::default())?;
/// let mut belief = model.initialise(0.0, 1.0, 0.0).expect("a finite pose");
/// for k in 1..120 {
///     let x = 2.0 * f64::from(k) / 120.0; // 2 m/s along +x, a pose at 120 Hz
///     let prior = model.predict(&belief, 1.0 / 120.0);
///     belief = model.update(&prior, &Measurement::Pose { x, y: 1.0, yaw: 0.0 })?;
/// }
/// assert!((belief.mean()[3] - 2.0).abs() < 1e-2);
/// # Ok::<(), Box<dyn std::error::Error>>(())
/// ```
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct KalmanModel {
    params: KalmanParams,
}

impl KalmanModel {
    /// The model of `params`.
    ///
    /// # Errors
    /// [`Error::InvalidParameter`](crate::Error::InvalidParameter) if `params` does not
    /// [validate](KalmanParams::validate).
    pub fn new(params: KalmanParams) -> Result<Self> {
        params.validate()?;
        Ok(Self { params })
    }

    /// The configuration.
    #[must_use]
    pub fn params(&self) -> &KalmanParams {
        &self.params
    }

    /// The belief after a first pose `x`, `y` \[m\], `yaw` \[rad\]: the prior of mean
    /// [x, y, yaw, 0, …, 0] and covariance P0 = `initial_variance`·I, updated with the pose.
    ///
    /// # Errors
    /// [`NumericalError`] for a non-finite pose.
    pub fn initialise(
        &self,
        x: f64,
        y: f64,
        yaw: f64,
    ) -> std::result::Result<StateAndCovariance, NumericalError> {
        let mut mean = StateVector::zeros();
        mean[0] = x;
        mean[1] = y;
        mean[YAW] = yaw;
        let prior = StateAndCovariance::new(&mean, self.params.initial_variance);
        self.update(&prior, &Measurement::Pose { x, y, yaw })
    }

    /// The prediction of `prior` over `dt` \[s\] ≥ 0: X ← F X, P ← F P Fᵀ + Q(Δt), then
    /// symmetrised, axis by axis. Δt = 0 returns `prior` unchanged.
    #[must_use]
    pub fn predict(&self, prior: &StateAndCovariance, dt: f64) -> StateAndCovariance {
        if dt == 0.0 {
            return *prior;
        }
        self.propagate(prior, dt, dt)
    }

    /// The update of `prior` by `measurement`, taken at the prior's time: three scalar updates
    /// for a pose (its yaw unwrapped: the innovation is wrap(yaw − ψ̂) ∈ (−π, π]), one for a
    /// yaw rate, each in Joseph form and symmetrised.
    ///
    /// # Errors
    /// [`NumericalError`] if an innovation variance is not positive or the posterior is not
    /// finite.
    pub fn update(
        &self,
        prior: &StateAndCovariance,
        measurement: &Measurement,
    ) -> std::result::Result<StateAndCovariance, NumericalError> {
        let p = &self.params;
        let mut posterior = *prior;
        match *measurement {
            Measurement::Pose { x, y, yaw } => {
                // x and y share their covariance, hence the gain.
                let (k_position, position) =
                    scalar_update(&prior.position, 0, p.pose_position_variance)
                        .ok_or(NumericalError)?;
                let (k_yaw, yaw_covariance) =
                    scalar_update(&prior.yaw, 0, p.pose_yaw_variance).ok_or(NumericalError)?;
                // Unwrapping: the measured yaw is moved to the branch nearest the prediction.
                let innovation = [
                    x - prior.mean[(0, 0)],
                    y - prior.mean[(1, 0)],
                    wrap_angle(yaw - prior.mean[(YAW, 0)]),
                ];
                for k in 0..3 {
                    posterior.mean[(0, k)] += k_position[k] * innovation[0];
                    posterior.mean[(1, k)] += k_position[k] * innovation[1];
                    posterior.mean[(YAW, k)] += k_yaw[k] * innovation[2];
                }
                posterior.position = position;
                posterior.yaw = yaw_covariance;
            }
            Measurement::YawRate(rate) => {
                let (k_yaw, yaw_covariance) =
                    scalar_update(&prior.yaw, 1, p.yaw_rate_variance).ok_or(NumericalError)?;
                let innovation = rate - prior.mean[(YAW, 1)];
                for k in 0..3 {
                    posterior.mean[(YAW, k)] += k_yaw[k] * innovation;
                }
                posterior.yaw = yaw_covariance;
            }
        }
        if posterior.is_finite() {
            Ok(posterior)
        } else {
            Err(NumericalError)
        }
    }

    /// X ← F(`dt`) X, P ← F P Fᵀ + Q(`noise_dt`) (`noise_dt` ≥ 0 \[s\]), then symmetrised: a
    /// prediction, or with `dt` < 0 and `noise_dt` = −`dt` an extrapolation backwards.
    pub(super) fn propagate(
        &self,
        belief: &StateAndCovariance,
        dt: f64,
        noise_dt: f64,
    ) -> StateAndCovariance {
        let f = axis_transition(dt);
        let (q_position, q_yaw) = self.params.process_noise.axes(noise_dt);
        StateAndCovariance {
            // Row a of the mean is axis a: (F xₐ)ᵀ = xₐᵀ Fᵀ.
            mean: belief.mean * f.transpose(),
            position: symmetrise(f * belief.position * f.transpose() + q_position),
            yaw: symmetrise(f * belief.yaw * f.transpose() + q_yaw),
        }
    }
}

/// The scalar Kalman update of one axis whose state `index` (0 position, 1 velocity) is
/// measured with variance `r`, in Joseph form:
///
/// ```text
/// s = P[i, i] + r,   K = P[:, i] / s,
/// P⁺ = (I − K eᵢᵀ) P (I − K eᵢᵀ)ᵀ + r K Kᵀ,   then P⁺ ← (P⁺ + P⁺ᵀ)/2.
/// ```
///
/// Returns the gain K (X⁺ = X̂ + K y for the innovation y) and P⁺; `None` if s is not
/// positive.
fn scalar_update(
    covariance: &AxisMatrix,
    index: usize,
    r: f64,
) -> Option<(AxisVector, AxisMatrix)> {
    let s = covariance[(index, index)] + r;
    // Also false for a NaN s.
    if s.partial_cmp(&0.0) != Some(std::cmp::Ordering::Greater) {
        return None;
    }
    let k: AxisVector = covariance.column(index) / s;
    let mut i_kh = AxisMatrix::identity();
    for row in 0..3 {
        i_kh[(row, index)] -= k[row];
    }
    let covariance = symmetrise(i_kh * covariance * i_kh.transpose() + k * k.transpose() * r);
    Some((k, covariance))
}

/// The per-axis transition of the module docs, F(Δt) = [[1, Δt, Δt²/2], [0, 1, Δt], [0, 0, 1]].
fn axis_transition(dt: f64) -> AxisMatrix {
    AxisMatrix::new(1.0, dt, 0.5 * dt * dt, 0.0, 1.0, dt, 0.0, 0.0, 1.0)
}

/// (P + Pᵀ)/2: exactly symmetric.
pub(super) fn symmetrise<const N: usize>(p: SMatrix<f64, N, N>) -> SMatrix<f64, N, N> {
    (p + p.transpose()) * 0.5
}

#[cfg(test)]
mod tests {
    use super::super::{KalmanFilter, Observation, PoseObservation, YawRateObservation};
    use super::*;

    /// Poses at 120 Hz and yaw rates at 200 Hz of a car turning at 0.5 rad/s, merged in time
    /// order.
    fn observations() -> Vec<Observation> {
        let mut all: Vec<Observation> = (0..60)
            .map(|k| {
                let t = f64::from(k) / 120.0;
                Observation::Pose(PoseObservation {
                    t,
                    x: 3.0 * t,
                    y: 0.2 * t * t,
                    yaw: 0.5 * t + 3.1,
                })
            })
            .chain((0..100).map(|k| {
                let t = f64::from(k) / 200.0 + 0.001;
                Observation::YawRate(YawRateObservation { t, yaw_rate: 0.5 })
            }))
            .collect();
        all.sort_by(|a, b| time(a).total_cmp(&time(b)));
        all
    }

    fn time(o: &Observation) -> f64 {
        match o {
            Observation::Pose(p) => p.t,
            Observation::YawRate(r) => r.t,
        }
    }

    /// The filter is its model's steps folded over the observations: the same bits.
    #[test]
    fn the_filter_in_time_order_is_the_pure_steps_folded() {
        let params = KalmanParams::default();
        let mut filter = KalmanFilter::new(params).unwrap();
        let model = KalmanModel::new(params).unwrap();
        let mut belief: Option<(f64, StateAndCovariance)> = None;
        for o in observations() {
            filter.observe(&o);
            let (t, measurement) = match o {
                Observation::Pose(p) => (
                    p.t,
                    Measurement::Pose {
                        x: p.x,
                        y: p.y,
                        yaw: p.yaw,
                    },
                ),
                Observation::YawRate(r) => (r.t, Measurement::YawRate(r.yaw_rate)),
            };
            belief = match (belief, measurement) {
                (None, Measurement::Pose { x, y, yaw }) => {
                    Some((t, model.initialise(x, y, yaw).unwrap()))
                }
                (None, Measurement::YawRate(_)) => None,
                (Some((from, prior)), m) => {
                    let predicted = model.predict(&prior, t - from);
                    Some((t, model.update(&predicted, &m).unwrap()))
                }
            };
            let (from, posterior) = belief.unwrap();
            assert_eq!(filter.estimate_at(from), posterior.estimate(from));
            let later = from + 0.004;
            assert_eq!(
                filter.estimate_at(later),
                model.predict(&posterior, later - from).estimate(later)
            );
        }
    }

    #[test]
    fn the_steps_keep_nothing_between_calls() {
        let model = KalmanModel::new(KalmanParams::default()).unwrap();
        let prior = model.initialise(1.0, 2.0, 0.5).unwrap();
        let pose = Measurement::Pose {
            x: 1.1,
            y: 2.0,
            yaw: 0.6,
        };
        let first = model.update(&model.predict(&prior, 0.01), &pose).unwrap();
        // Other calls in between change nothing: the same inputs give the same bits.
        let _ = model.update(&first, &Measurement::YawRate(3.0));
        let _ = model.predict(&first, 1.0);
        assert_eq!(
            model.update(&model.predict(&prior, 0.01), &pose).unwrap(),
            first
        );
        // The pose's yaw is unwrapped against the prior's: 2π apart is the same measurement.
        let wrapped = Measurement::Pose {
            x: 1.1,
            y: 2.0,
            yaw: 0.6 - 2.0 * std::f64::consts::PI,
        };
        let other = model
            .update(&model.predict(&prior, 0.01), &wrapped)
            .unwrap();
        assert!((other.mean() - first.mean()).abs().max() < 1e-12);
    }

    #[test]
    fn a_failed_update_is_an_error() {
        let model = KalmanModel::new(KalmanParams::default()).unwrap();
        let prior = model.initialise(0.0, 0.0, 0.0).unwrap();
        assert_eq!(
            model.update(&prior, &Measurement::YawRate(f64::NAN)),
            Err(NumericalError)
        );
        assert_eq!(
            model.initialise(f64::INFINITY, 0.0, 0.0),
            Err(NumericalError)
        );
    }
}
