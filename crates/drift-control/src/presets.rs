//! Named controller configurations.

use std::f64::consts::PI;

use crate::control::entry::EntryParams;
use crate::control::grip_drop::GripDropRecovery;
use crate::control::l1::L1Params;
use crate::control::outer::{OuterLaw, OuterParams};
use crate::control::pid::PidParams;
use crate::control::radius_trim::RadiusTrimParams;
use crate::controller::{
    ControllerConfig, CurvatureForm, CurvatureLoop, FeedforwardConfig, FeedforwardCurvature,
    GainUnits, L1Setting, SideslipLoop, SpeedGuard, WheelSpeedLimits,
};
use crate::estimate::curvature::{CurvatureMethod, CurvatureParams, FitWindow};
use crate::estimate::state::GripSource;

impl ControllerConfig {
    /// The authors' notebook configuration for the full-size car (spec.md §5–7): per-sample
    /// PIDs (sideslip Kp 4, Ki 0.001, Kd 60 at 100 Hz; radius Kp 30, Ki 0.001, Kd 5 every 10th
    /// step on R − R_ref), a geometric circle fit on 10 points, the radius law with g = 1/2,
    /// β_ref −3π/8, no steering feedforward, ω_ff read at the task's κ0 from the equilibrium
    /// table, ω ∈ [15, 45] rad/s and 20 rad/s before the first radius update, L1 off.
    ///
    /// The grip is fixed at μ 0.12224, the constant μ whose R 10 m equilibrium has the
    /// authors' hard-coded ω_ff = 32.2775 rad/s (their snow drift). For the friction-drop task,
    /// where their code switched ω_ff to the ice value, use the friction estimate instead
    /// (`grip = { kind = "estimated" }`): it detects the drop within 0.5 s, as an oracle would.
    /// With the ideal state this preset reproduces spec.md §7's reference numbers.
    #[must_use]
    pub fn reference() -> Self {
        Self {
            period: 0.01,
            curvature_estimator: CurvatureParams {
                method: CurvatureMethod::Geometric,
                window: FitWindow::Samples(10),
                ..CurvatureParams::default()
            },
            grip: GripSource::Fixed { mu: 0.12224 },
            feedforward: FeedforwardConfig {
                steering: false,
                curvature: FeedforwardCurvature::Nominal,
                lead: 0.0,
                ..FeedforwardConfig::default()
            },
            sideslip: SideslipLoop {
                beta_ref: -3.0 * PI / 8.0,
                units: GainUnits::Si,
                pid: PidParams::per_sample(4.0, 0.001, 60.0),
                measurement_filter: 0.0,
                yaw_rate_crossover: 0.0,
                reference_time: 0.0,
                trusted_std: f64::INFINITY,
                steering_min: -PI / 8.0,
                steering_max: PI / 8.0,
                entry: EntryParams::disabled(),
            },
            curvature: CurvatureLoop {
                form: CurvatureForm::Radius,
                units: GainUnits::Si,
                pid: PidParams::per_sample(30.0, 0.001, 5.0),
                every: 10,
                speed_guard: SpeedGuard::default(),
                wheel_slew_ratio: 0.0,
                limits: WheelSpeedLimits::Absolute {
                    min: 15.0,
                    max: 45.0,
                    initial: 20.0,
                    scale_with_grip: false,
                },
            },
            l1: L1Setting::Disabled,
            // The authors' L1 (where a task turns it on) had no anti-windup.
            l1_hold_while_saturated: false,
            outer: OuterParams {
                law: OuterLaw::AuthorsRadius { gain: 0.5 },
                use_center_velocity: false,
                ..OuterParams::default()
            },
            grip_drop: GripDropRecovery::disabled(),
            radius_trim: RadiusTrimParams::disabled(),
            ..Self::default()
        }
    }

    /// The paper's own architecture for the full-size car: the κ law (γ 1.2), the fused
    /// geometric + kinematic curvature estimator (the paper's equal weights), feedforward from
    /// the friction estimate at κ_ref, and the L1 component on.
    ///
    /// What it takes to make it work (found by a seeded random search of 110 configurations,
    /// scored on the four fixed-circle tasks):
    /// - **A window of 50 samples.** On short windows the fused optimum is the mean of V/|ψ̇|,
    ///   the yaw-rate curvature (spec.md §4), and then IMU noise passes straight through: 10
    ///   samples gave about 1 % steady radius error, 20–50 about 0.35 %.
    /// - **A slower curvature loop**: Kp 308.7 rad·m/s, no integral (L1 integrates), Kd 80 rad·m
    ///   filtered over 0.05 s, at 50 Hz, so that ω does not fight the sideslip loop through ψ̇.
    /// - **A low L1 adaptation gain** (c 1.65, m 0.386, Γ 0.271 1/s): the integrator inside L1,
    ///   gain cΓ/(c + Γ), stays below the outer loop's V/R ≈ 0.35 rad/s.
    /// - **L1 held on the reference while ω is saturated**
    ///   ([`ControllerConfig::l1_hold_while_saturated`]): no gain choice fixed the start-up
    ///   windup.
    ///
    /// Measured (realistic sensors / ideal state): fixed circle 0.49 % / 0.02 % max radius error
    /// after 75 s, β settled at 13.2 s / 12.8 s; from rest 0.49 % / 0.04 %; moving centre 4.4 %
    /// RMS from 100 s. Our default controller is better on every task.
    #[must_use]
    pub fn paper() -> Self {
        Self {
            curvature_estimator: CurvatureParams {
                method: CurvatureMethod::Fused,
                window: FitWindow::Samples(50),
                kinematic_weight: 1.0,
            },
            // The sideslip loop of our controller before its gains were written in the plant's
            // units: spec.md §9's per-sample gains at 100 Hz as continuous ones.
            sideslip: SideslipLoop {
                units: GainUnits::Si,
                pid: PidParams {
                    derivative_on_measurement: true,
                    derivative_filter: 0.02,
                    ..PidParams::continuous(3.12, 0.0, 1.265)
                },
                measurement_filter: 0.0,
                yaw_rate_crossover: 0.0,
                reference_time: 0.0,
                trusted_std: f64::INFINITY,
                entry: EntryParams::disabled(),
                ..SideslipLoop::default()
            },
            curvature: CurvatureLoop {
                form: CurvatureForm::Curvature,
                units: GainUnits::Si,
                every: 2,
                speed_guard: SpeedGuard::default(),
                wheel_slew_ratio: 0.0,
                pid: PidParams {
                    derivative_filter: 0.05,
                    ..PidParams::continuous(308.7, 0.0, 80.0)
                },
                limits: WheelSpeedLimits::Absolute {
                    min: 15.0,
                    max: 45.0,
                    initial: 20.0,
                    scale_with_grip: true,
                },
            },
            l1: L1Setting::Enabled(L1Params {
                c: 1.65,
                m: 0.386,
                gamma: 0.271,
            }),
            l1_hold_while_saturated: true,
            outer: OuterParams {
                law: OuterLaw::PaperCurvature { gain: 1.2 },
                ..OuterParams::default()
            },
            grip_drop: GripDropRecovery::disabled(),
            radius_trim: RadiusTrimParams::disabled(),
            feedforward: FeedforwardConfig {
                lead: 0.0,
                ..FeedforwardConfig::default()
            },
            ..Self::default()
        }
    }
}
