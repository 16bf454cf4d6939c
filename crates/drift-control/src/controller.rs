//! The controller facade: the loops behind one step method, on the estimate of a
//! [`StateEstimator`](crate::estimate::state::StateEstimator).
//!
//! Per control step (period T, 100 Hz on the car):
//!
//! 1. the [`Estimate`] comes in: the state X̂ (the Kalman filter's, or the true state in
//!    simulation), the curvature estimate κ̂ (once its window is full) and the friction
//!    estimate μ̂;
//! 2. the grip-drop detector watches μ̂ and sets β_ref
//!    ([`GripDrop`](crate::control::grip_drop::GripDrop));
//! 3. the [`Reference`] states what to steer by at the task's time (for a circle: the centre
//!    C, its velocity, the radius R0 and the direction) and the outer loop turns it into κ_ref;
//! 4. the L1 component turns (κ_ref, κ̂) into the curvature command κ_c (or κ_c = κ_ref);
//! 5. the feedforward (δ_ff, ω_ff) is looked up in the equilibrium table at (μ̂, κ);
//! 6. the sideslip loop: δ = clamp(δ_ff + PID(wrap(β̂ − β_ref)));
//! 7. every `every`-th step, the curvature loop: ω = clamp(ω_ff + PID(κ̂ − κ_c)) (or the
//!    authors' radius form, ω = clamp(ω_ff − PID(R̂ − R_c))); ω is held in between, and is
//!    `initial_wheel_speed` until κ̂ exists.
//!
//! The command goes back to the estimator ([`StateEstimator::apply`]) as the input of the next
//! friction transition.
//!
//! [`StateEstimator::apply`]: crate::estimate::state::StateEstimator::apply
//!
//! Clockwise tasks run the same loops on mirrored quantities (β, δ and κ change sign, by the
//! direction of each step's guidance), so every gain and limit is written for the
//! counter-clockwise drift.

use std::f64::consts::PI;

use drift_model::{
    Actuation, ActuatorModel, Actuators, EquilibriumTable, Feedforward, Rk4, TableGrip, Vehicle,
    VehicleState, wrap_angle,
};
use serde::{Deserialize, Serialize};

use crate::control::curvature_lead::CurvatureLead;
use crate::control::entry::{Entry, EntryInputs, EntryParams};
use crate::control::grip_drop::{GripDrop, GripDropRecovery};
use crate::control::l1::{L1Adaptive, L1Params};
use crate::control::low_pass::AngleLowPass;
use crate::control::operating_point::OperatingPoint;
use crate::control::outer::{OuterLoop, OuterOutput, OuterParams};
use crate::control::pid::{Pid, PidOutput, PidParams};
use crate::control::radius_trim::{RadiusTrim, RadiusTrimParams};
use crate::control::sideslip_rate::SideslipRate;
use crate::error::{Error, Result, finite, non_negative, positive};
use crate::estimate::curvature::{CurvatureMethod, CurvatureParams, FitWindow};
use crate::estimate::friction::FrictionParams;
use crate::estimate::kalman::KalmanParams;
use crate::estimate::state::{Estimate, EstimatorParams, GripSource, StateEstimator};
use crate::reference::{Guidance, Reference};

/// At which curvature the feedforward table is read.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum FeedforwardCurvature {
    /// At the task's κ0 = 1/R0, constant over the run (the authors' hard-coded ω_ff).
    Nominal,
    /// At the outer loop's κ_ref.
    Reference,
}

/// The feedforward from the table of drift equilibria.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct FeedforwardConfig {
    /// Whether δ_ff is added to the sideslip loop (the authors' simulations had none).
    pub steering: bool,
    /// Where the table is read.
    pub curvature: FeedforwardCurvature,
    /// Grip values of the table [-]: μ for the constant-μ model. Default 0.03 to 0.40.
    pub grips: Vec<f64>,
    /// The table spans κ0/span to κ0·span [-]. Default 4.
    pub curvature_span: f64,
    /// Curvature points of the table \[count\], ≥ 2. Default 25.
    pub curvature_points: usize,
    /// With `curvature = "reference"`, the table is read this far ahead along the rate of the
    /// reference circle's own curvature, in radians of yaw travel, ≥ 0
    /// (`control/curvature_lead.rs`; 0 about a fixed centre whatever its value). Default 2.
    pub lead: f64,
    /// Time constant of the low-pass on that rate, in radians of yaw travel, ≥ 0. Default 0.3.
    pub lead_filter: f64,
}

impl Default for FeedforwardConfig {
    fn default() -> Self {
        Self {
            steering: true,
            curvature: FeedforwardCurvature::Reference,
            grips: (3..=40).map(|k| f64::from(k) * 0.01).collect(),
            curvature_span: 4.0,
            curvature_points: 25,
            lead: 2.0,
            lead_filter: 0.3,
        }
    }
}

/// The L1 adaptive component, on or off.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
pub enum L1Setting {
    /// κ_c = κ_ref.
    Disabled,
    /// κ_c from the L1 component.
    Enabled(L1Params),
}

/// In which units a loop's PID gains are written.
///
/// In TOML: `units = "plant"` or `units = "si"`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum GainUnits {
    /// The plant's own units at the current [`OperatingPoint`]: time in 1/Ω (radians of the
    /// drift's yaw), the error relative to the drift's scale, the output in the actuator's
    /// authority there, so that the gains are dimensionless and one set holds for every car,
    /// radius and grip. Each loop's docs say how its error and output are scaled.
    Plant,
    /// SI units, as written (the authors' gains).
    Si,
}

/// The sideslip loop: steering holds β near β_ref.
///
/// With [`GainUnits::Plant`] the PID runs on e = wrap(β − β_ref) \[rad\] in time Ω·t and its
/// output u is steering in units of Ω²/(∂ṙ/∂δ): δ = δ_ff + u·Ω²/(∂ṙ/∂δ). A proportional gain
/// k_p and derivative gain k_d then place the loop β̈ ≈ −(∂ṙ/∂δ)·δ at a natural frequency
/// √k_p·Ω with damping k_d/(2√k_p), whatever the car.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct SideslipLoop {
    /// β_ref of the counter-clockwise drift \[rad\] (mirrored for clockwise). Default −3π/8.
    pub beta_ref: f64,
    /// The units of `pid`. Default [`GainUnits::Plant`].
    pub units: GainUnits,
    /// The PID on e = wrap(β − β_ref) (see `units`).
    pub pid: PidParams,
    /// Time constant of each of two cascaded first-order low-passes on β̂ before the PID, in
    /// the loop's time (see `units`: radians of travel, or seconds), ≥ 0; 0 disables them.
    /// They keep the estimate's noise out of the steering rate. The damping's sideslip
    /// (`yaw_rate_crossover`) passes through the same filter.
    pub measurement_filter: f64,
    /// Time constant T_c of the complementary filter whose sideslip the PID's derivative acts
    /// on, in the loop's time (see `units`), ≥ 0: β̂ below 1/T_c, the integral of V̂κ̂ − r̂
    /// (the course's rate on the fitted circle less the estimated yaw rate) above it
    /// (`control/sideslip_rate.rs` says why). 0 differentiates β̂ itself. It needs
    /// `pid.derivative_on_measurement`.
    pub yaw_rate_crossover: f64,
    /// Time constant of the first-order reference model through which the loop's sideslip
    /// command approaches β_ref from the sideslip of the first step, in the loop's time (see
    /// `units`), ≥ 0; 0 tracks β_ref at once. It keeps the start of a drift (β from 0 to
    /// β_ref) and the grip-drop recovery's β_ref steps within what the steering can catch.
    pub reference_time: f64,
    /// Largest standard deviation of the estimate's sideslip for the loop to act on it
    /// \[rad\] ([`Estimate::sideslip_std`]); before it is reached the steering is the
    /// feedforward alone. Default 0.05, the band within which the metrics call β settled;
    /// `inf` acts from the first step (the authors' presets).
    pub trusted_std: f64,
    /// Smallest steering command \[rad\] (counter-clockwise frame). Default −π/8, the paper's;
    /// a scenario's or car's default controller takes the car's range instead
    /// (`drift_io::scenario::within_steering_range`).
    pub steering_min: f64,
    /// Largest steering command \[rad\]. Default π/8, as `steering_min`.
    pub steering_max: f64,
    /// The first entry's turn-in limit ([`EntryParams`]).
    pub entry: EntryParams,
}

impl Default for SideslipLoop {
    /// β_ref −3π/8, a P and a filtered D on the measurement in the plant's units (no
    /// integral: the feedforward carries the steady steering), and a steering range of ±π/8
    /// where the car's is not known. The values and how they were chosen are in
    /// `docs/tuning.md`.
    fn default() -> Self {
        Self {
            beta_ref: -3.0 * PI / 8.0,
            units: GainUnits::Plant,
            pid: PidParams {
                derivative_on_measurement: true,
                ..PidParams::continuous(25.0, 0.0, 6.0)
            },
            measurement_filter: 0.03,
            yaw_rate_crossover: 0.3,
            reference_time: 0.5,
            trusted_std: 0.05,
            steering_min: -PI / 8.0,
            steering_max: PI / 8.0,
            entry: EntryParams::default(),
        }
    }
}

/// What the wheel-speed loop feeds back.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum CurvatureForm {
    /// The paper: ω = ω_ff + PID(κ̂ − κ_c) [1/m → rad/s].
    Curvature,
    /// The authors' code: ω = ω_ff − PID(R̂ − R_c) with R = 1/|κ| [m → rad/s].
    Radius,
}

/// The wheel-speed command's limits.
///
/// In TOML: `limits = { kind = "relative", min = 0.46, max = 1.39, initial = 0.62 }` or
/// `limits = { kind = "absolute", min = 15.0, max = 45.0, initial = 20.0 }`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
pub enum WheelSpeedLimits {
    /// Fractions of the drift's own wheel speed ω_ff at the estimated grip and the reference's
    /// curvature [-], so that the limits follow the drift to any car, radius and grip.
    Relative {
        /// Smallest command over ω_ff [-], in (0, 1).
        min: f64,
        /// Largest command over ω_ff [-], > 1.
        max: f64,
        /// Command before the first curvature estimate, over ω_ff at the initial grip [-], > 0.
        initial: f64,
    },
    /// Fixed limits [rad/s] (the authors': 15 and 45, 20 at the start).
    Absolute {
        /// Smallest command [rad/s].
        min: f64,
        /// Largest command [rad/s], ≥ `min`.
        max: f64,
        /// Command before the first curvature estimate [rad/s].
        initial: f64,
        /// Scale both limits by ω_ff(μ̂, κ0)/ω_ff(μ_0, κ0), the drift wheel speed at the
        /// estimated grip over that at the initial grip. Default false.
        #[serde(default)]
        scale_with_grip: bool,
    },
}

impl WheelSpeedLimits {
    /// Checks the ordering and ranges.
    ///
    /// # Errors
    /// [`Error::InvalidParameter`] naming the field.
    fn validate(&self) -> Result<()> {
        let invalid = |name: &str, value, reason| {
            Err(Error::InvalidParameter {
                name: name.into(),
                value,
                reason,
            })
        };
        match *self {
            Self::Relative { min, max, initial } => {
                if !(min > 0.0 && min < 1.0) {
                    return invalid(
                        "min",
                        min,
                        "a fraction of the drift's wheel speed in (0, 1)",
                    );
                }
                if !(max > 1.0 && max.is_finite()) {
                    return invalid("max", max, "a multiple of the drift's wheel speed, > 1");
                }
                positive("initial", initial)?;
            }
            Self::Absolute {
                min, max, initial, ..
            } => {
                finite("min", min)?;
                positive("max", max)?;
                if min > max {
                    return invalid("min", min, "must not exceed max");
                }
                finite("initial", initial)?;
            }
        }
        Ok(())
    }
}

/// The wheel speed of an over-rotated car (β past β_ref, the drift deeper than asked): it
/// blends from the curvature loop's command to ω_ff·(1 + gain·(V_ff − V̂)/V_ff), a
/// proportional loop on the speed excess over the drift's speed V_ff, fully at `band` past
/// β_ref. A car that arrives at its drift too fast (a small circle entered from a run-up) then
/// sheds the speed that makes it spin, instead of following the curvature, which an
/// over-rotating car no longer obeys.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct SpeedGuard {
    /// Over-rotation at which the speed loop takes over completely \[rad\], ≥ 0; 0 is off.
    pub band: f64,
    /// Gain of the speed loop [-]: the fraction of ω_ff per unit of relative speed excess.
    pub gain: f64,
    /// While over-rotated with the steering at its countersteer limit, the wheels' surface
    /// turns at least this many times the car's speed [-] (ω ≥ ratio · V̂ / r_rear), ≥ 0; 0 is
    /// off. Wheels slowed toward the car's speed in a deep drift slide at slips past their
    /// tire's peak, where full countersteer turns the car further in instead of out.
    pub countersteer_slip: f64,
}

impl Default for SpeedGuard {
    /// Off.
    fn default() -> Self {
        Self {
            band: 0.0,
            gain: 0.0,
            countersteer_slip: 0.0,
        }
    }
}

/// The curvature loop: wheel speed tracks the curvature command.
///
/// With [`GainUnits::Plant`] (curvature form only) the PID runs on the relative error
/// (κ̂ − κ_c)/κ in time Ω·t, and its output u is wheel speed in units of κ·|∂ω/∂κ|, the wheel
/// speed that a relative change of curvature of 1 takes in steady state:
/// ω = ω_ff + u·κ·|∂ω/∂κ|. A proportional gain k_p is then the loop gain at low frequency.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct CurvatureLoop {
    /// The fed-back quantity.
    pub form: CurvatureForm,
    /// The units of `pid`. Default [`GainUnits::Plant`].
    pub units: GainUnits,
    /// The PID on the curvature (or radius) error (see `units`).
    pub pid: PidParams,
    /// The loop runs every `every`-th control step and holds ω in between \[count\], ≥ 1.
    pub every: u32,
    /// What the wheel speed does while the car is over-rotated.
    pub speed_guard: SpeedGuard,
    /// The wheel-speed command's limits.
    pub limits: WheelSpeedLimits,
    /// How fast the wheels must be able to follow the loop for its full gain, in the drift's
    /// own units [-], ≥ 0; 0 is off. With realistic actuators whose wheels accelerate at
    /// most α [rad/s²] the PID's output is scaled by min(1, α / (`wheel_slew_ratio` ω_ff Ω)),
    /// ω_ff [rad/s] and Ω [rad/s] the drift's wheel speed and yaw rate at the estimated grip:
    /// a loop that asks for swings of ω_ff within one radian of the drift's yaw travel faster
    /// than the wheels can slew through them turns into a limit cycle between the
    /// wheel-speed limits. Ideal actuators keep the full gain.
    pub wheel_slew_ratio: f64,
}

impl Default for CurvatureLoop {
    /// The curvature form at 10 Hz in the plant's units, its derivative filtered, and ω within
    /// [0.46, 1.39]·ω_ff, 0.62·ω_ff before the first curvature estimate. The values and how
    /// they were chosen are in `docs/tuning.md`.
    fn default() -> Self {
        Self {
            form: CurvatureForm::Curvature,
            units: GainUnits::Plant,
            pid: PidParams {
                derivative_filter: 0.15,
                ..PidParams::continuous(5.0, 0.023, 0.6)
            },
            every: 1,
            speed_guard: SpeedGuard {
                band: 0.3,
                gain: 3.0,
                countersteer_slip: 1.3,
            },
            limits: WheelSpeedLimits::Relative {
                min: 0.46,
                max: 1.39,
                initial: 1.0,
            },
            wheel_slew_ratio: 2.0,
        }
    }
}

/// Everything the controller needs, validated once by [`DriftController::new`].
///
/// In TOML every key is optional; unknown keys are errors.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ControllerConfig {
    /// Control period T \[s\]. Default 0.01.
    pub period: f64,
    /// The state estimator's Kalman filter.
    pub kalman: KalmanParams,
    /// The curvature estimator.
    pub curvature_estimator: CurvatureParams,
    /// The grip of the feedforward: estimated (the friction estimator runs) or fixed.
    pub grip: GripSource,
    /// The feedforward table and how it is read.
    pub feedforward: FeedforwardConfig,
    /// The sideslip (steering) loop.
    pub sideslip: SideslipLoop,
    /// The curvature (wheel-speed) loop.
    pub curvature: CurvatureLoop,
    /// The L1 adaptive component.
    pub l1: L1Setting,
    /// The outer loop's law (the task itself is the controller's [`Reference`]).
    pub outer: OuterParams,
    /// Hold the L1 component on the reference (bumpless, κ_c = κ_ref) while the wheel-speed
    /// command sits on a limit: conditional-integration anti-windup for L1's adaptation. Without
    /// it the start-up, which saturates ω for a second or two, winds L1 up so far that the car
    /// settles on a 16–22 m circle with ω stuck at its limit. Default true.
    pub l1_hold_while_saturated: bool,
    /// The friction estimate is refitted every this many control steps \[count\], ≥ 1 (its
    /// window takes a sample every step). Default 10: μ̂ then lags a grip change by at most
    /// 0.1 s more than its 0.5 s window.
    pub friction_every: u32,
    /// The curvature loop's response to a detected loss of grip.
    pub grip_drop: GripDropRecovery,
    /// The slow integral on the radius error that trims κ_ref (`control/radius_trim.rs`).
    pub radius_trim: RadiusTrimParams,
    /// The car's actuators as the controller models them (a scenario's `[actuators]` table
    /// unless overridden). With realistic ones the loops act on the state predicted over the
    /// steering's dead time and lag (see [`DriftController`]). Default ideal: no prediction.
    pub actuators: ActuatorModel,
}

impl Default for ControllerConfig {
    /// Our controller for any car: the paper's hierarchy with the κ law (γ 1.2), a Taubin
    /// circle fit on a window sized by its noise for the task's drift, δ_ff and ω_ff from the
    /// friction estimate at κ_ref, the loops of [`SideslipLoop::default`] and
    /// [`CurvatureLoop::default`] with gains in the plant's units, the grip-drop recovery, L1
    /// off, ideal actuators unless the scenario (or car) says otherwise. How each value was
    /// chosen, with the numbers, is in `docs/tuning.md`.
    fn default() -> Self {
        Self {
            period: 0.01,
            kalman: KalmanParams::default(),
            curvature_estimator: CurvatureParams {
                method: CurvatureMethod::Taubin,
                window: FitWindow::Noise {
                    relative_noise: 0.0025,
                },
                ..CurvatureParams::default()
            },
            grip: GripSource::Estimated(FrictionParams::default()),
            feedforward: FeedforwardConfig::default(),
            sideslip: SideslipLoop::default(),
            curvature: CurvatureLoop::default(),
            l1: L1Setting::Disabled,
            outer: OuterParams::default(),
            l1_hold_while_saturated: true,
            friction_every: 10,
            grip_drop: GripDropRecovery::default(),
            radius_trim: RadiusTrimParams::default(),
            actuators: ActuatorModel::Ideal,
        }
    }
}

impl ControllerConfig {
    /// The parameters of the state estimator this controller consumes, for a drift at
    /// `point` of radius `radius` \[m\]: its Kalman filter, curvature estimator (a window set by
    /// its noise resolved for that drift, [`FitWindow::resolve`]), grip and friction refit rate,
    /// and the circle refitted every step with L1 (which uses κ̂ every step), else at the
    /// curvature loop's rate (the fit runs only when its result is used).
    fn estimator_at(&self, point: &OperatingPoint, radius: f64) -> EstimatorParams {
        let window = self.curvature_estimator.window.resolve(
            radius,
            point.time_scale,
            self.period,
            self.kalman.pose_position_variance.sqrt(),
        );
        EstimatorParams {
            period: self.period,
            kalman: self.kalman,
            curvature: CurvatureParams {
                window: FitWindow::Samples(window),
                ..self.curvature_estimator
            },
            grip: self.grip,
            fit_every: match self.l1 {
                L1Setting::Enabled(_) => 1,
                L1Setting::Disabled => self.curvature.every,
            },
            friction_every: self.friction_every,
        }
    }
}

/// The actuator commands of one step.
pub type Command = Actuation;

/// Every internal signal of one step worth plotting. Units as in the field docs; NaN where a
/// signal does not exist yet (κ̂ before the window is full).
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct Telemetry {
    /// Time of the step \[s\].
    pub t: f64,
    /// Whether the state estimate existed (false before the first pose).
    pub state_valid: bool,
    /// Estimated x \[m\].
    pub x: f64,
    /// Estimated y \[m\].
    pub y: f64,
    /// Estimated yaw \[rad\], unwrapped.
    pub yaw: f64,
    /// Estimated ẋ [m/s].
    pub vx: f64,
    /// Estimated ẏ [m/s].
    pub vy: f64,
    /// Estimated yaw rate [rad/s].
    pub yaw_rate: f64,
    /// Estimated speed [m/s].
    pub speed: f64,
    /// The sideslip the sideslip loop acts on \[rad\]: the estimate's, predicted over the
    /// actuators' delay (with realistic ones) and low-passed (`measurement_filter`).
    pub beta: f64,
    /// Sideslip reference β_ref \[rad\] (signed for the task's direction).
    pub beta_ref: f64,
    /// Curvature estimate κ̂ [1/m]; NaN before the window is full.
    pub kappa_est: f64,
    /// Centre of the fitted circle, x \[m\]; NaN without an estimate.
    pub fit_center_x: f64,
    /// Centre of the fitted circle, y \[m\]; NaN without an estimate.
    pub fit_center_y: f64,
    /// Outer loop's target curvature κ_ref [1/m].
    pub kappa_ref: f64,
    /// Curvature command after the L1 component κ_c [1/m].
    pub kappa_cmd: f64,
    /// Outer loop's bearing φ \[rad\].
    pub phi: f64,
    /// Distance from the task centre \[m\].
    pub distance: f64,
    /// Friction estimate μ̂ [-] (the fixed μ without an estimator).
    pub mu_est: f64,
    /// Whether the last friction window was excited enough to fit.
    pub mu_excited: bool,
    /// Steering feedforward δ_ff \[rad\].
    pub steering_ff: f64,
    /// Wheel-speed feedforward ω_ff [rad/s].
    pub wheel_speed_ff: f64,
    /// Sideslip PID terms \[rad\].
    pub steering_pid: PidOutput,
    /// Curvature PID terms [rad/s] (held between updates).
    pub wheel_speed_pid: PidOutput,
    /// Steering command δ \[rad\].
    pub steering: f64,
    /// Wheel-speed command ω [rad/s].
    pub wheel_speed: f64,
}

impl Telemetry {
    /// Every field as serialised, with what it holds and its unit: the descriptions of the
    /// MCAP log's `drift.Telemetry` schema (a test checks them against the serde names).
    pub const FIELDS: [(&'static str, &'static str); 26] = [
        ("t", "time of the step [s]"),
        (
            "state_valid",
            "whether the state estimate existed (false before the first pose) [-]",
        ),
        ("x", "estimated position x [m], world"),
        ("y", "estimated position y [m], world"),
        ("yaw", "estimated heading ψ [rad], unwrapped"),
        ("vx", "estimated velocity ẋ [m/s], world"),
        ("vy", "estimated velocity ẏ [m/s], world"),
        ("yaw_rate", "estimated yaw rate [rad/s]"),
        ("speed", "estimated speed [m/s]"),
        (
            "beta",
            "sideslip the sideslip loop acts on [rad]: predicted over the actuators' delay and \
             low-passed",
        ),
        (
            "beta_ref",
            "sideslip reference β_ref [rad], signed for the task's direction",
        ),
        (
            "kappa_est",
            "curvature estimate κ̂ [1/m]; null before the window is full",
        ),
        (
            "fit_center_x",
            "fitted circle's centre x [m]; null without an estimate",
        ),
        (
            "fit_center_y",
            "fitted circle's centre y [m]; null without an estimate",
        ),
        ("kappa_ref", "outer loop's target curvature κ_ref [1/m]"),
        (
            "kappa_cmd",
            "curvature command after the L1 component κ_c [1/m]",
        ),
        ("phi", "outer loop's bearing φ [rad]"),
        ("distance", "distance from the task centre [m]"),
        (
            "mu_est",
            "friction estimate μ̂ [-] (the fixed μ without an estimator)",
        ),
        (
            "mu_excited",
            "whether the last friction window was excited enough to fit [-]",
        ),
        ("steering_ff", "steering feedforward δ_ff [rad]"),
        ("wheel_speed_ff", "wheel-speed feedforward ω_ff [rad/s]"),
        (
            "steering_pid",
            "sideslip PID terms p, i, d and their sum output [rad]",
        ),
        (
            "wheel_speed_pid",
            "curvature PID terms p, i, d and their sum output [rad/s], held between updates",
        ),
        ("steering", "steering command δ [rad]"),
        ("wheel_speed", "wheel-speed command ω [rad/s]"),
    ];
}

/// What one step returns.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Output {
    /// The commands to send.
    pub command: Command,
    /// What the controller's model of the actuators applies over the coming control period
    /// under `command` (its mean \[rad\], [rad/s]): the command itself with ideal actuators.
    /// The input of the estimator's next friction transition.
    pub applied: Command,
    /// The step's signals.
    pub telemetry: Telemetry,
}

impl Output {
    /// The output at time `t` \[s\] while no estimate exists (before the first pose): wheels
    /// stopped, steering centred, and the telemetry's time alone.
    #[must_use]
    pub fn stopped(t: f64) -> Self {
        Self {
            command: Command::default(),
            applied: Command::default(),
            telemetry: Telemetry {
                t,
                ..Telemetry::default()
            },
        }
    }
}

/// The controller's loops on a given [`Estimate`]. `step` is infallible and does not allocate.
#[derive(Debug, Clone)]
pub struct DriftController {
    config: ControllerConfig,
    vehicle: Vehicle,
    table: EquilibriumTable,
    sideslip_pid: Pid,
    /// The low-pass on β̂ before the sideslip PID.
    sideslip_filter: AngleLowPass,
    /// The complementary filter of β̂ and the yaw rate for the sideslip PID's derivative.
    damping_blend: SideslipRate,
    /// The low-pass on `damping_blend`'s output.
    damping_filter: AngleLowPass,
    /// The estimated course of the last step \[rad\] (counter-clockwise frame).
    course: Option<f64>,
    /// The drift direction of the last step (+1 counter-clockwise, −1 clockwise); `None`
    /// before the first.
    direction: Option<f64>,
    /// The reference's sideslip scale of the last step [-]; `None` before the first.
    sideslip_scale: Option<f64>,
    /// The sideslip loop's command, shaped from β_ref by its reference model \[rad\]
    /// (counter-clockwise frame); `None` before the first step.
    beta_command: Option<f64>,
    curvature_pid: Pid,
    l1: Option<L1Adaptive>,
    outer: OuterLoop,
    /// The task.
    reference: Reference,
    /// The reference's nominal curvature κ0 [1/m], the feedforward table's centre.
    kappa0: f64,
    /// The controller's time at which the task's clock starts \[s\].
    task_start: f64,
    steps: u64,
    wheel_speed: f64,
    wheel_speed_pid: PidOutput,
    /// The drift at the estimated grip and the reference's curvature, and its scales (the
    /// last usable one).
    point: OperatingPoint,
    /// ω_ff at the initial grip and κ0 [rad/s], the reference of `scale_with_grip`.
    nominal_wheel_speed: f64,
    /// The drift's yaw travelled since the start, ∫Ω dt \[rad\]: the grip-drop schedule's clock.
    travel: f64,
    l1_started: bool,
    /// Whether the last curvature-loop update hit a wheel-speed limit.
    wheel_speed_saturated: bool,
    /// The grip-drop detector and recovery schedule.
    grip_drop: GripDrop,
    /// The integral on the radius error.
    radius_trim: RadiusTrim,
    /// The rate of the reference's curvature, for the feedforward's lead.
    curvature_lead: CurvatureLead,
    /// The parameters of the estimator whose estimates the loops expect.
    estimator: EstimatorParams,
    /// The model of the car's actuators, fed every command: what they apply now.
    actuators: Actuators,
    /// Scratch copy of `actuators` for the prediction.
    predicted_actuators: Actuators,
    /// The prediction's integrator, one control period per step.
    integrator: Rk4,
    /// Control periods predicted over [count]: the steering's dead time and lag.
    horizon: usize,
    /// The last command \[rad\], [rad/s], held over the prediction.
    last_command: Command,
    /// Whether the first entry into the drift is over (its turn-in limit).
    entry: Entry,
    /// What the modelled actuators apply since the last step.
    applied: Command,
}

impl DriftController {
    /// Validates `config` (the estimator's part too, see [`DriftController::estimator`]) and
    /// `reference` (the task), and builds every loop, the feedforward table included (a few
    /// milliseconds of equilibrium solves, around the reference's nominal curvature). The
    /// task's clock starts at t = 0 (see [`start_task`](Self::start_task)).
    ///
    /// # Errors
    /// [`Error::InvalidParameter`] naming the offending field; [`Error::Model`] if the table
    /// cannot be built (no drift equilibrium at some grid point).
    pub fn new(config: ControllerConfig, vehicle: Vehicle, reference: Reference) -> Result<Self> {
        positive("period", config.period)?;
        finite("sideslip.beta_ref", config.sideslip.beta_ref)?;
        if !(config.sideslip.beta_ref < 0.0 && config.sideslip.beta_ref > -PI / 2.0) {
            return Err(Error::InvalidParameter {
                name: "sideslip.beta_ref".into(),
                value: config.sideslip.beta_ref,
                reason: "must lie in (-pi/2, 0): the counter-clockwise drift's sideslip",
            });
        }
        let c = &config.curvature;
        if c.every == 0 {
            return Err(Error::InvalidParameter {
                name: "curvature.every".into(),
                value: 0.0,
                reason: "must be >= 1",
            });
        }
        c.limits
            .validate()
            .map_err(|e| e.within("curvature.limits"))?;
        non_negative("curvature.speed_guard.band", c.speed_guard.band)?;
        non_negative("curvature.wheel_slew_ratio", c.wheel_slew_ratio)?;
        non_negative(
            "curvature.speed_guard.countersteer_slip",
            c.speed_guard.countersteer_slip,
        )?;
        finite("curvature.speed_guard.gain", c.speed_guard.gain)?;
        if c.units == GainUnits::Plant && c.form == CurvatureForm::Radius {
            return Err(Error::InvalidParameter {
                name: "curvature.units".into(),
                value: f64::NAN,
                reason: "the plant's units need the curvature form (form = \"curvature\"); \
                         write the radius form's gains in SI units (units = \"si\")",
            });
        }
        let s = &config.sideslip;
        non_negative("sideslip.measurement_filter", s.measurement_filter)?;
        non_negative("sideslip.yaw_rate_crossover", s.yaw_rate_crossover)?;
        if s.yaw_rate_crossover > 0.0 && !s.pid.derivative_on_measurement {
            return Err(Error::InvalidParameter {
                name: "sideslip.yaw_rate_crossover".into(),
                value: s.yaw_rate_crossover,
                reason: "needs sideslip.pid.derivative_on_measurement = true (the blend feeds \
                         the derivative's measurement)",
            });
        }
        non_negative("sideslip.reference_time", s.reference_time)?;
        if s.trusted_std.is_nan() || s.trusted_std <= 0.0 {
            return Err(Error::InvalidParameter {
                name: "sideslip.trusted_std".into(),
                value: s.trusted_std,
                reason: "must be > 0 (inf: act from the first step)",
            });
        }
        s.entry.validate().map_err(|e| e.within("sideslip.entry"))?;
        finite("sideslip.steering_min", s.steering_min)?;
        finite("sideslip.steering_max", s.steering_max)?;
        if s.steering_min > s.steering_max {
            return Err(Error::InvalidParameter {
                name: "sideslip.steering_min".into(),
                value: s.steering_min,
                reason: "must not exceed steering_max",
            });
        }

        let initial_mu = config.grip.initial_mu();
        let grip_drop = GripDrop::new(config.grip_drop, config.sideslip.beta_ref, initial_mu)
            .map_err(|e| e.within("grip_drop"))?;
        config
            .radius_trim
            .validate()
            .map_err(|e| e.within("radius_trim"))?;
        reference.validate()?;
        if matches!(reference, Reference::Path(_)) && config.outer.law.path_gain().is_none() {
            return Err(Error::InvalidParameter {
                name: "outer.law".into(),
                value: f64::NAN,
                reason: "the authors' radius law has no path form: use kind = \"paper_curvature\" \
                         on a path",
            });
        }
        let kappa0 = reference.nominal_curvature();
        let outer = OuterLoop::new(config.outer).map_err(|e| e.within("outer"))?;
        let table = build_table(&config, &vehicle, kappa0)?;
        let l1 = match config.l1 {
            L1Setting::Disabled => None,
            L1Setting::Enabled(params) => {
                Some(L1Adaptive::new(params, config.period).map_err(|e| e.within("l1"))?)
            }
        };
        let point = OperatingPoint::at(&table, &vehicle, initial_mu, kappa0).ok_or(
            Error::InvalidParameter {
                name: "grip".into(),
                value: initial_mu,
                reason: "the drift at the initial grip and the task's curvature has no usable \
                         time scale, wheel-speed sensitivity or steering authority",
            },
        )?;
        let resting = Actuation::default();
        let actuators = Actuators::new(&config.actuators, config.period, resting)?;
        let horizon = match config.actuators {
            ActuatorModel::Ideal => 0,
            ActuatorModel::Realistic(p) => {
                let steps = (p.steering.dead_time + p.steering.time_constant) / config.period;
                #[expect(
                    clippy::cast_possible_truncation,
                    clippy::cast_sign_loss,
                    reason = "a small non-negative count (dead times are at most 10 s)"
                )]
                let steps = steps.round() as usize;
                steps
            }
        };
        let estimator = config.estimator_at(&point, 1.0 / kappa0);
        estimator.validate().map_err(config_key)?;
        let nominal_wheel_speed = point.feedforward.wheel_speed;
        let wheel_speed = match config.curvature.limits {
            WheelSpeedLimits::Relative { initial, .. } => initial * nominal_wheel_speed,
            WheelSpeedLimits::Absolute { initial, .. } => initial,
        };
        Ok(Self {
            predicted_actuators: actuators.clone(),
            actuators,
            integrator: Rk4::new(config.period, 1)?,
            horizon,
            last_command: resting,
            entry: Entry::default(),
            applied: resting,
            estimator,
            grip_drop,
            radius_trim: RadiusTrim::default(),
            curvature_lead: CurvatureLead::default(),
            nominal_wheel_speed,
            point,
            travel: 0.0,
            vehicle,
            table,
            sideslip_pid: Pid::new(config.sideslip.pid).map_err(|e| e.within("sideslip.pid"))?,
            sideslip_filter: AngleLowPass::default(),
            damping_blend: SideslipRate::default(),
            damping_filter: AngleLowPass::default(),
            course: None,
            direction: None,
            sideslip_scale: None,
            beta_command: None,
            curvature_pid: Pid::new(config.curvature.pid).map_err(|e| e.within("curvature.pid"))?,
            l1,
            outer,
            reference,
            kappa0,
            task_start: 0.0,
            steps: 0,
            wheel_speed,
            wheel_speed_pid: PidOutput::default(),
            l1_started: false,
            wheel_speed_saturated: false,
            config,
        })
    }

    /// The configuration.
    #[must_use]
    pub fn config(&self) -> &ControllerConfig {
        &self.config
    }

    /// The parameters of the [`StateEstimator`] whose estimates this controller's loops
    /// expect: the configuration's, with the curvature window resolved for the task's drift.
    /// Build the estimator from these.
    #[must_use]
    pub fn estimator(&self) -> EstimatorParams {
        self.estimator
    }

    /// The task.
    #[must_use]
    pub fn reference(&self) -> &Reference {
        &self.reference
    }

    /// Starts the task's clock at the controller's time `t0` \[s\]: a step at t then asks the
    /// reference at t − t0, so a moving centre starts where the task says it is at 0. On the
    /// car, at arm.
    pub fn start_task(&mut self, t0: f64) {
        self.task_start = t0;
    }

    /// The feedforward table.
    #[must_use]
    pub fn table(&self) -> &EquilibriumTable {
        &self.table
    }

    /// One control step at `t` \[s\] through `estimator`: its estimate at `t` (from the
    /// Kalman filter, or from `truth`, a state given from elsewhere such as the simulator's
    /// true state) into [`step`](Self::step), and what the modelled actuators apply of its
    /// command handed back to the estimator as the input of its next friction transition.
    /// Before the filter's first pose the output is [`Output::stopped`]. This is the step of
    /// the simulator, the car and the Python `Controller`.
    pub fn step_through(
        &mut self,
        estimator: &mut StateEstimator,
        t: f64,
        truth: Option<&VehicleState>,
    ) -> Output {
        let estimate = match truth {
            Some(state) => Some(estimator.estimate_with_state(t, state)),
            None => estimator.estimate(t),
        };
        let output = estimate.map_or_else(|| Output::stopped(t), |e| self.step(&e));
        estimator.apply(&output.applied);
        output
    }

    /// One control step on `estimate` (at its time), toward what the reference asks at that
    /// time on the task's clock.
    pub fn step(&mut self, estimate: &Estimate) -> Output {
        let t = estimate.t;
        let mu = estimate.friction.mu;
        let predicted = self.predict(&estimate.state, mu);
        let state = &predicted;
        let guidance = self.reference.at(t - self.task_start, state);
        let sign = guidance.direction().sign();
        let dt = self.config.period;
        if self.direction.is_some_and(|last| last != sign) {
            self.mirror();
        }
        self.direction = Some(sign);
        // Below 1, a path's passage from one drift direction to the other (or a straight):
        // β_ref and the steering's feedforward are scaled by it, and the curvature loop, the
        // L1 component and the trim hold.
        let scale = guidance.sideslip_scale();
        let passage = scale < 1.0;

        let fit = estimate.curvature;
        let every = u64::from(self.config.curvature.every);
        if let Some(point) =
            OperatingPoint::at(&self.table, &self.vehicle, mu, guidance.curvature())
        {
            self.point = point;
        }
        let point = self.point;
        let time_scale = point.time_scale;
        // The step's yaw travel Ω dt [rad], and the estimated sideslip in the counter-clockwise
        // frame [rad].
        let travel_step = time_scale * dt;
        let estimated_beta = sign * state.sideslip();
        self.travel += travel_step;
        let grip = self
            .grip_drop
            .update(self.travel, travel_step, estimated_beta, mu);
        let beta_ref = grip.beta_ref * scale;

        // Outer loop.
        let outer: OuterOutput =
            self.outer
                .update([state.x, state.y], [state.vx, state.vy], &guidance);
        // A detected loss of grip starts the trim afresh: its bias was the old surface's.
        if grip.recovery.is_some() {
            self.radius_trim.reset();
        }
        // The trim integrates a circle's radius error; a path's law has its own lateral term.
        let trim = match guidance {
            Guidance::Circle(circle) => {
                let settled = grip.recovery.is_none()
                    && (estimated_beta - beta_ref).abs() < self.config.radius_trim.band;
                self.radius_trim.update(
                    &self.config.radius_trim,
                    (outer.distance - circle.radius) / circle.radius,
                    travel_step,
                    settled,
                )
            }
            Guidance::Path(_) => 1.0,
        };
        let kappa_ref = sign * outer.kappa_ref * trim; // counter-clockwise frame from here on
        let kappa_est = fit.map(|f| sign * f.kappa);

        // L1.
        let kappa_cmd = match (self.l1.as_mut(), kappa_est) {
            (Some(_), Some(_)) if passage => {
                self.l1_started = false;
                kappa_ref
            }
            (Some(l1), Some(k)) => {
                let hold = self.config.l1_hold_while_saturated && self.wheel_speed_saturated;
                if !self.l1_started || hold {
                    l1.reset_bumpless(kappa_ref, k);
                    self.l1_started = true;
                }
                l1.update(kappa_ref, k)
            }
            _ => kappa_ref,
        };

        // Feedforward.
        let ff_curvature = match self.config.feedforward.curvature {
            FeedforwardCurvature::Nominal => self.kappa0,
            FeedforwardCurvature::Reference => {
                let f = &self.config.feedforward;
                kappa_ref
                    + self.curvature_lead.update(
                        sign * outer.kappa_nominal,
                        travel_step,
                        f.lead,
                        f.lead_filter,
                    )
            }
        };
        let ff: Feedforward = self.table.lookup(mu, ff_curvature);
        let steering_ff = if self.config.feedforward.steering {
            ff.steering * scale
        } else {
            0.0
        };

        // Sideslip loop.
        let cfg = &self.config;
        let (steering_time, steering_unit) = match cfg.sideslip.units {
            GainUnits::Si => (dt, 1.0),
            GainUnits::Plant => (
                travel_step,
                time_scale * time_scale / point.steering_authority,
            ),
        };
        // The loop acts once the estimate knows the sideslip to within `trusted_std`. Before
        // that (the filter's start-up, a car near rest) the steering is the feedforward alone,
        // and the loop's filters, reference model and PID wait.
        let trusted = estimate
            .sideslip_std()
            .is_none_or(|std| std <= cfg.sideslip.trusted_std);
        let (beta, steering_pid) = if trusted {
            let filter = cfg.sideslip.measurement_filter;
            let beta = self
                .sideslip_filter
                .update(estimated_beta, filter, steering_time);
            // The course turns at V̂κ̂ on the fitted circle; before the first fit and while a loss
            // of grip slides the car off the circle the fit describes, at the estimate's own
            // course increments.
            let course = sign * state.vy.atan2(state.vx);
            let course_rate = kappa_est
                .filter(|_| grip.recovery.is_none() && !passage)
                .map_or_else(
                    || {
                        self.course
                            .map_or(sign * state.yaw_rate, |last| wrap_angle(course - last) / dt)
                    },
                    |k| state.speed() * k,
                );
            self.course = Some(course);
            let crossover = cfg.sideslip.yaw_rate_crossover;
            let damped_beta = if crossover > 0.0 {
                let blended = self.damping_blend.update(
                    estimated_beta,
                    sign * state.yaw_rate,
                    course_rate,
                    dt,
                    crossover,
                    steering_time,
                );
                self.damping_filter.update(blended, filter, steering_time)
            } else {
                beta
            };
            let tau = cfg.sideslip.reference_time;
            // A path's sideslip profile is smooth already: its change this step passes the
            // reference model without lag (the model smooths β_ref's steps, not the profile).
            let profile_step = self
                .sideslip_scale
                .map_or(0.0, |last| grip.beta_ref * (scale - last));
            self.sideslip_scale = Some(scale);
            let beta_command = match self.beta_command {
                Some(previous) if tau > 0.0 => {
                    let moved = previous + profile_step;
                    moved + steering_time / (tau + steering_time) * (beta_ref - moved)
                }
                Some(_) => beta_ref,
                // A car that starts from (near) rest has no sideslip to start from: it drives straight.
                None if tau > 0.0 && state.speed() > cfg.outer.min_speed => beta,
                None if tau > 0.0 => 0.0,
                None => beta_ref,
            };
            self.beta_command = Some(beta_command);
            let beta_error = wrap_angle(beta - beta_command);
            // e = β − β_ref is measurement − setpoint: the PID's measurement (which only its
            // derivative reads) is −β.
            let steering_pid = self
                .sideslip_pid
                .update(beta_error, -damped_beta, steering_time)
                .scaled(steering_unit);
            (beta, steering_pid)
        } else {
            self.course = None;
            self.beta_command = None;
            (estimated_beta, PidOutput::default())
        };
        let mut steering = (steering_ff + steering_pid.output)
            .clamp(cfg.sideslip.steering_min, cfg.sideslip.steering_max);
        let wheelbase = self.vehicle.params().wheelbase();
        let entry = EntryInputs {
            trusted,
            beta: estimated_beta,
            beta_ref,
            kappa_ref,
            speed: state.speed(),
            wheel_speed: self.applied.wheel_speed,
            drift_slip: point.feedforward.wheel_speed / point.feedforward.speed,
            wheelbase,
            lateral_acceleration: point.feedforward.speed * point.time_scale,
            lock_curvature: cfg.sideslip.steering_max.tan() / wheelbase,
        };
        if let Some(limit) = self.entry.limit(&cfg.sideslip.entry, &entry) {
            steering = steering.min(limit);
        }

        // Curvature loop.
        if let Some(k) = kappa_est.filter(|_| self.steps.is_multiple_of(every)) {
            let c = &cfg.curvature;
            #[expect(clippy::cast_precision_loss, reason = "every is a small count")]
            let loop_dt = dt * every as f64;
            // The PID's error, measurement, time step and output unit.
            let (error, measurement, loop_time, unit) = match (c.form, c.units) {
                // e = κ̂ − κ_c is measurement − setpoint: the measurement is −κ̂.
                (CurvatureForm::Curvature, GainUnits::Si) => (k - kappa_cmd, -k, loop_dt, 1.0),
                (CurvatureForm::Curvature, GainUnits::Plant) => {
                    let scale = point.curvature;
                    (
                        (k - kappa_cmd) / scale,
                        -k / scale,
                        time_scale * loop_dt,
                        scale * point.wheel_speed_sensitivity,
                    )
                }
                // e = R_c − R̂ is setpoint − measurement: the measurement is R̂ (validation
                // keeps the radius form in SI units).
                (CurvatureForm::Radius, _) => {
                    let radius = |kappa: f64| 1.0 / kappa.abs().max(MIN_CURVATURE);
                    (radius(kappa_cmd) - radius(k), radius(k), loop_dt, 1.0)
                }
            };
            if let Some(offset) = self.grip_drop.take_reseed() {
                self.curvature_pid.reset_to(
                    offset * point.feedforward.wheel_speed / unit,
                    error,
                    measurement,
                );
            }
            // Through a passage the fitted circle lags the turn it left: the PID holds.
            if !passage {
                self.wheel_speed_pid = self
                    .curvature_pid
                    .update(error, measurement, loop_time)
                    .scaled(unit);
            }
            // Through a passage the wheels blend from the drift's speed toward rolling with the
            // car (V̂/r, no drive slip: the rear regains grip) as the sideslip scale falls, at
            // no less than the drift's own speed.
            let rolling = state.speed().max(point.feedforward.speed)
                / self.vehicle.params().wheel_radius_rear;
            let blend = |drift: f64| scale * drift + (1.0 - scale) * rolling;
            let drift_wheel_speed = blend(point.feedforward.wheel_speed);
            let (low, high, gain) = match (grip.recovery, c.limits) {
                (Some(r), _) => (
                    r.wheel_speed_min * drift_wheel_speed,
                    r.wheel_speed_max * drift_wheel_speed,
                    r.gain_scale,
                ),
                (None, WheelSpeedLimits::Relative { min, max, .. }) => {
                    (min * drift_wheel_speed, max * drift_wheel_speed, 1.0)
                }
                (
                    None,
                    WheelSpeedLimits::Absolute {
                        min,
                        max,
                        scale_with_grip,
                        ..
                    },
                ) => {
                    let scale = if scale_with_grip {
                        self.table.lookup(mu, self.kappa0).wheel_speed / self.nominal_wheel_speed
                    } else {
                        1.0
                    };
                    (scale * min, scale * max, 1.0)
                }
            };
            // The speed guard: over-rotated by `over` past β_ref, the command blends from the
            // curvature loop's to a proportional loop on the speed excess over the drift's.
            let guard = &c.speed_guard;
            let over = (beta_ref - estimated_beta).max(0.0);
            let w = if guard.band > 0.0 {
                (over / guard.band).min(1.0)
            } else {
                0.0
            };
            let speed_error = (point.feedforward.speed - state.speed()) / point.feedforward.speed;
            let guarded = guard.gain * ff.wheel_speed * speed_error;
            let slew = self.wheel_slew(&point);
            let unclamped = blend(ff.wheel_speed)
                + (1.0 - w) * gain * slew * scale * self.wheel_speed_pid.output
                + w * guarded;
            // Over-rotated with the countersteer at its limit, the wheels keep the steering's
            // authority (docs/tuning.md, session 15).
            let floor = if over > 0.0 && steering <= cfg.sideslip.steering_min {
                guard.countersteer_slip * state.speed() / self.vehicle.params().wheel_radius_rear
            } else {
                0.0
            };
            self.wheel_speed = unclamped.clamp(low.max(floor), high.max(floor));
            self.wheel_speed_saturated = self.wheel_speed != unclamped;
        }

        self.steps += 1;

        let command = Command {
            steering: sign * steering,
            wheel_speed: self.wheel_speed,
        };
        let applied = self.actuators.step(&command);
        self.applied = applied;
        self.last_command = command;
        let state = &estimate.state;
        let nan_or = |v: Option<f64>| v.unwrap_or(f64::NAN);
        Output {
            command,
            applied,
            telemetry: Telemetry {
                t,
                state_valid: true,
                x: state.x,
                y: state.y,
                yaw: state.yaw,
                vx: state.vx,
                vy: state.vy,
                yaw_rate: state.yaw_rate,
                speed: state.speed(),
                beta: sign * beta,
                beta_ref: sign * beta_ref,
                kappa_est: nan_or(kappa_est.map(|k| sign * k)),
                fit_center_x: nan_or(fit.map(|f| f.center[0])),
                fit_center_y: nan_or(fit.map(|f| f.center[1])),
                kappa_ref: sign * kappa_ref,
                kappa_cmd: sign * kappa_cmd,
                phi: outer.phi,
                distance: outer.distance,
                mu_est: mu,
                mu_excited: estimate.friction.excited,
                steering_ff: sign * steering_ff,
                wheel_speed_ff: ff.wheel_speed,
                steering_pid,
                wheel_speed_pid: self.wheel_speed_pid,
                steering: command.steering,
                wheel_speed: command.wheel_speed,
            },
        }
    }
}

impl DriftController {
    /// Mirrors the signed state of the sideslip loop (filters, damping, reference model, PID)
    /// for a drift that changes direction, so that its commands continue without a jump. The
    /// curvature loop works on |κ| and keeps its state.
    fn mirror(&mut self) {
        self.sideslip_filter.mirror();
        self.damping_blend.mirror();
        self.damping_filter.mirror();
        self.sideslip_pid.mirror();
        self.course = self.course.map(|c| -c);
        self.beta_command = self.beta_command.map(|b| -b);
    }

    /// The factor on the curvature PID's output that the wheels can follow [-], in (0, 1]:
    /// min(1, α / (`wheel_slew_ratio` ω_ff Ω)) with realistic actuators (α their wheels'
    /// acceleration limit [rad/s²]; ω_ff [rad/s] and Ω [rad/s] at `point`), 1 with ideal ones
    /// or the ratio 0.
    fn wheel_slew(&self, point: &OperatingPoint) -> f64 {
        let ratio = self.config.curvature.wheel_slew_ratio;
        match self.config.actuators {
            ActuatorModel::Realistic(p) if ratio > 0.0 => {
                let needed = ratio * point.feedforward.wheel_speed * point.time_scale;
                // A drift with no wheel speed or yaw rate asks nothing: NaN or ∞ give 1.
                (p.wheel_speed.acceleration_limit / needed).min(1.0)
            }
            ActuatorModel::Realistic(_) | ActuatorModel::Ideal => 1.0,
        }
    }

    /// The state `horizon` control periods after `state`: the vehicle model at grip `mu` (the
    /// table's tire model) under what the modelled actuators apply while the last command holds.
    /// With ideal actuators, `state` itself. The loops act on it, so that the steering's dead
    /// time and lag do not eat their phase margin.
    fn predict(&mut self, state: &VehicleState, mu: f64) -> VehicleState {
        if self.horizon == 0 {
            return *state;
        }
        let tire = self.table.grip_model().tire(mu);
        self.predicted_actuators.copy_from(&self.actuators);
        let mut x = *state;
        for _ in 0..self.horizon {
            let applied = self.predicted_actuators.step(&self.last_command);
            x = self.vehicle.step(&x, &applied, &tire, &self.integrator);
        }
        if x.to_array().iter().all(|v| v.is_finite()) {
            x
        } else {
            *state
        }
    }
}

/// Curvature below which the radius form treats the path as straight [1/m].
const MIN_CURVATURE: f64 = 1e-3;

/// An error of the [`EstimatorParams`] that [`ControllerConfig::estimator_at`] builds, named by
/// the configuration's key it comes from (`curvature.window` is `curvature_estimator.window`,
/// `fit_every` the curvature loop's `every`).
fn config_key(e: Error) -> Error {
    match e {
        Error::InvalidParameter {
            name,
            value,
            reason,
        } => {
            let name = if let Some(rest) = name.strip_prefix("curvature.") {
                format!("curvature_estimator.{rest}")
            } else if name == "fit_every" {
                "curvature.every".to_owned()
            } else {
                name
            };
            Error::InvalidParameter {
                name,
                value,
                reason,
            }
        }
        other @ Error::Model(_) => other,
    }
}

fn build_table(
    config: &ControllerConfig,
    vehicle: &Vehicle,
    kappa0: f64,
) -> Result<EquilibriumTable> {
    let ff = &config.feedforward;
    if !(ff.curvature_span.is_finite() && ff.curvature_span > 1.0) {
        return Err(Error::InvalidParameter {
            name: "feedforward.curvature_span".into(),
            value: ff.curvature_span,
            reason: "must be finite and > 1",
        });
    }
    non_negative("feedforward.lead", ff.lead)?;
    non_negative("feedforward.lead_filter", ff.lead_filter)?;
    if ff.curvature_points < 2 {
        #[expect(clippy::cast_precision_loss, reason = "only reported in the error")]
        return Err(Error::InvalidParameter {
            name: "feedforward.curvature_points".into(),
            value: ff.curvature_points as f64,
            reason: "must be >= 2",
        });
    }
    // Log-spaced curvatures from κ0/span to κ0·span.
    let n = ff.curvature_points;
    #[expect(clippy::cast_precision_loss, reason = "small counts")]
    let curvatures = (0..n)
        .map(|i| {
            kappa0
                * ff.curvature_span
                    .powf(2.0 * i as f64 / (n - 1) as f64 - 1.0)
        })
        .collect();
    Ok(EquilibriumTable::generate(
        vehicle,
        config.sideslip.beta_ref,
        TableGrip::ConstantMu,
        ff.grips.clone(),
        curvatures,
    )?)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn built(config: ControllerConfig) -> DriftController {
        let vehicle = Vehicle::new(drift_model::VehicleParams::fullsize()).expect("valid");
        DriftController::new(config, vehicle, Reference::default()).expect("valid")
    }

    #[test]
    fn the_estimator_fits_the_circle_when_the_loops_use_it() {
        let mut config = ControllerConfig::default();
        config.curvature.every = 4;
        assert_eq!(built(config).estimator().fit_every, 4);
        assert_eq!(
            built(ControllerConfig::paper()).estimator().fit_every,
            1,
            "L1 uses κ̂ every step"
        );
        let bad = ControllerConfig {
            friction_every: 0,
            ..ControllerConfig::default()
        };
        let vehicle = Vehicle::new(drift_model::VehicleParams::fullsize()).expect("valid");
        assert!(DriftController::new(bad, vehicle, Reference::default()).is_err());
    }

    /// The curvature loop asks only for what the wheels can follow: the small cars' wheel
    /// ramp (the VESC's default) is slow for their drifts, the full-size car's drive is not,
    /// and ideal actuators (or the ratio 0) keep the full gain.
    #[test]
    fn the_curvature_loop_asks_only_what_the_wheels_can_follow() {
        use crate::reference::Circle;
        use drift_model::{ActuatorParams, VehicleParams};
        let slew = |params: VehicleParams, radius: f64, actuators: ActuatorModel, ratio: f64| {
            let mut config = ControllerConfig {
                actuators,
                ..ControllerConfig::default()
            };
            config.curvature.wheel_slew_ratio = ratio;
            let vehicle = Vehicle::new(params).expect("valid");
            let circle = Circle {
                radius,
                ..Circle::default()
            };
            let c = DriftController::new(config, vehicle, circle.into()).expect("valid");
            (c.wheel_slew(&c.point), c.point)
        };
        let rc10 = ActuatorModel::Realistic(ActuatorParams::rc10());
        let (factor, point) = slew(VehicleParams::rc10(), 1.0, rc10, 2.0);
        let ramp = ActuatorParams::rc10().wheel_speed.acceleration_limit;
        let expected = ramp / (2.0 * point.feedforward.wheel_speed * point.time_scale);
        assert!(factor < 0.8, "{factor}");
        assert!((factor - expected).abs() < 1e-12, "{factor} {expected}");
        assert_eq!(slew(VehicleParams::rc10(), 1.0, rc10, 0.0).0, 1.0);
        assert_eq!(
            slew(VehicleParams::rc10(), 1.0, ActuatorModel::Ideal, 2.0).0,
            1.0
        );
        let fullsize = ActuatorModel::Realistic(ActuatorParams::fullsize());
        for radius in [5.0, 10.0, 20.0] {
            assert_eq!(
                slew(VehicleParams::fullsize(), radius, fullsize, 2.0).0,
                1.0,
                "R {radius}"
            );
        }
        let bad = ControllerConfig {
            curvature: CurvatureLoop {
                wheel_slew_ratio: -1.0,
                ..CurvatureLoop::default()
            },
            ..ControllerConfig::default()
        };
        let vehicle = Vehicle::new(VehicleParams::fullsize()).expect("valid");
        assert!(DriftController::new(bad, vehicle, Reference::default()).is_err());
    }

    /// The estimator's friction transition takes what the actuators apply, not what was
    /// commanded: the wheels' ramp holds them far below a start's command.
    #[test]
    fn the_friction_transition_takes_what_the_actuators_apply() {
        use drift_model::ActuatorParams;
        let model = ActuatorModel::Realistic(ActuatorParams::rc10());
        let config = ControllerConfig {
            actuators: model,
            ..ControllerConfig::default()
        };
        let vehicle = Vehicle::new(drift_model::VehicleParams::rc10()).expect("valid");
        let period = config.period;
        let mut controller =
            DriftController::new(config, vehicle, Reference::default()).expect("valid");
        let mut estimator = StateEstimator::new(controller.estimator(), vehicle).expect("valid");
        let rest = Command::default();
        let mut actuators = Actuators::new(&model, period, rest).expect("valid");
        let state = VehicleState {
            y: -11.0,
            vx: 0.3,
            ..VehicleState::default()
        };
        let mut ramped = false;
        for step in 0..20 {
            let t = f64::from(step) * period;
            let out = controller.step_through(&mut estimator, t, Some(&state));
            let applied = actuators.step(&out.command);
            assert_eq!(out.applied, applied, "step {step}");
            assert_eq!(estimator.input(), Some(applied), "step {step}");
            ramped |= out.command.wheel_speed - applied.wheel_speed > 10.0;
        }
        assert!(ramped, "the command outran the ramp at some step");
    }

    /// Until the estimate knows the sideslip to `trusted_std`, the steering is the
    /// feedforward: a start-up's noisy velocity does not swing it from lock to lock.
    #[test]
    fn the_sideslip_loop_waits_for_a_known_sideslip() {
        use crate::estimate::friction::FrictionEstimate;
        use crate::estimate::kalman::{StateCovariance, VELOCITY_X, VELOCITY_Y};
        // The start of the paper's task, 0.3 rad of sideslip off straight ahead.
        let state = VehicleState {
            x: -1.0,
            y: -11.0,
            vx: 1.0,
            vy: 0.3,
            ..VehicleState::default()
        };
        let second_command = |velocity_std: f64| {
            let mut covariance = StateCovariance::identity() * 1e-8;
            covariance[(VELOCITY_X, VELOCITY_X)] = velocity_std * velocity_std;
            covariance[(VELOCITY_Y, VELOCITY_Y)] = velocity_std * velocity_std;
            let estimate = Estimate {
                t: 0.0,
                state,
                covariance: Some(covariance),
                curvature: None,
                friction: FrictionEstimate {
                    mu: 0.12,
                    ..FrictionEstimate::default()
                },
            };
            // The first trusted step starts the reference model at the car's own sideslip;
            // the second moves it toward β_ref.
            let mut controller = built(ControllerConfig::default());
            controller.step(&estimate);
            let out = controller.step(&Estimate {
                t: 0.01,
                ..estimate
            });
            (
                out.command.steering,
                out.telemetry.steering_ff,
                estimate.sideslip_std(),
            )
        };
        // σ_β ≈ 0.96 rad: the feedforward alone.
        let (steering, feedforward, std) = second_command(1.0);
        assert!(std.unwrap() > 0.9, "{std:?}");
        assert_eq!(steering, feedforward);
        // σ_β ≈ 0.001 rad: the loop acts on the sideslip.
        let (steering, feedforward, std) = second_command(0.001);
        assert!(std.unwrap() < 0.002, "{std:?}");
        assert!(
            (steering - feedforward).abs() > 0.01,
            "{steering} {feedforward}"
        );
    }

    #[test]
    fn telemetry_fields_match_the_serde_names() {
        let value = toml::Value::try_from(Telemetry::default()).expect("serialises");
        let mut keys: Vec<&str> = value
            .as_table()
            .map(|t| t.keys().map(String::as_str).collect())
            .unwrap_or_default();
        keys.sort_unstable();
        let mut names: Vec<&str> = Telemetry::FIELDS.iter().map(|(name, _)| *name).collect();
        names.sort_unstable();
        assert_eq!(keys, names);
        for (name, description) in Telemetry::FIELDS {
            assert!(
                description.contains('[') && description.contains(']'),
                "{name}: a unit in brackets"
            );
        }
    }

    /// Tables that share key names (the two loops' PIDs, the estimator's and the loops'
    /// `curvature`) are told apart: the error names the key's path in the configuration.
    #[test]
    fn errors_name_the_full_key_path() {
        let error = |edit: &dyn Fn(&mut ControllerConfig)| {
            let mut config = ControllerConfig::default();
            edit(&mut config);
            let vehicle = Vehicle::new(drift_model::VehicleParams::fullsize()).expect("valid");
            match DriftController::new(config, vehicle, Reference::default()) {
                Err(Error::InvalidParameter { name, value, .. }) => (name, value),
                other => panic!("expected an invalid parameter, got {:?}", other.err()),
            }
        };
        type Edit<'a> = &'a dyn Fn(&mut ControllerConfig);
        let cases: [(Edit<'_>, &str, f64); 7] = [
            (
                &|c| c.curvature.pid.derivative_filter = -1.0,
                "curvature.pid.derivative_filter",
                -1.0,
            ),
            (
                &|c| c.sideslip.pid.derivative_filter = -2.0,
                "sideslip.pid.derivative_filter",
                -2.0,
            ),
            (
                &|c| c.sideslip.pid.kp = f64::NAN,
                "sideslip.pid.kp",
                f64::NAN,
            ),
            (
                &|c| c.curvature_estimator.kinematic_weight = 3.0,
                "curvature_estimator.kinematic_weight",
                3.0,
            ),
            (&|c| c.kalman.history = 0, "kalman.history", 0.0),
            (
                &|c| c.grip_drop.drop_ratio = -0.5,
                "grip_drop.drop_ratio",
                -0.5,
            ),
            (
                &|c| c.feedforward.curvature_span = 0.5,
                "feedforward.curvature_span",
                0.5,
            ),
        ];
        for (edit, key, value) in cases {
            let (name, got) = error(edit);
            assert_eq!(name, key);
            assert!(
                got == value || (got.is_nan() && value.is_nan()),
                "{key}: {got}"
            );
        }
    }

    #[test]
    fn the_controller_sizes_the_window_from_its_filters_pose_noise() {
        let window = |noise: f64, radius: f64| {
            let mut config = ControllerConfig::default();
            config.kalman.pose_position_variance = noise * noise;
            let vehicle = Vehicle::new(drift_model::VehicleParams::fullsize()).expect("valid");
            let circle = crate::reference::Circle {
                radius,
                ..crate::reference::Circle::default()
            };
            let controller = DriftController::new(config, vehicle, circle.into()).expect("valid");
            match controller.estimator().curvature.window {
                FitWindow::Samples(n) => n,
                FitWindow::Noise { .. } => panic!("resolved"),
            }
        };
        let base = window(0.001, 10.0);
        assert!((40..90).contains(&base), "{base}");
        assert!(window(0.004, 10.0) > base);
        // The given count is kept.
        let mut fixed = ControllerConfig::default();
        fixed.curvature_estimator.window = FitWindow::Samples(17);
        assert_eq!(
            built(fixed).estimator().curvature.window,
            FitWindow::Samples(17)
        );
    }

    #[test]
    fn presets_of_the_authors_have_no_recovery() {
        assert!(ControllerConfig::default().grip_drop.enabled);
        assert!(!ControllerConfig::reference().grip_drop.enabled);
        assert!(!ControllerConfig::paper().grip_drop.enabled);
    }

    #[test]
    fn grip_drop_recovery_parses_from_toml() {
        let config: ControllerConfig = toml::from_str(
            "grip_drop = { enabled = true, wheel_speed_min = 11.5, gain_scale = 0.75 }",
        )
        .expect("parses");
        assert!(config.grip_drop.enabled);
        assert!((config.grip_drop.gain_scale - 0.75).abs() < 1e-12);
        assert!(toml::from_str::<ControllerConfig>("grip_drop = { typo = 1 }").is_err());
    }
}
