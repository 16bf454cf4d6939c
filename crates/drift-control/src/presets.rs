//! Named controller configurations.

use std::f64::consts::PI;

use crate::control::l1::L1Params;
use crate::control::outer::{OuterLaw, OuterParams};
use crate::control::pid::PidParams;
use crate::controller::{
    ControllerConfig, CurvatureForm, CurvatureLoop, FeedforwardConfig, FeedforwardCurvature,
    GripSource, L1Setting, SideslipLoop,
};
use crate::estimate::curvature::{CurvatureMethod, CurvatureParams};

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
                window: 10,
                ..CurvatureParams::default()
            },
            grip: GripSource::Fixed { mu: 0.12224 },
            feedforward: FeedforwardConfig {
                steering: false,
                curvature: FeedforwardCurvature::Nominal,
                ..FeedforwardConfig::default()
            },
            sideslip: SideslipLoop {
                beta_ref: -3.0 * PI / 8.0,
                pid: PidParams::per_sample(4.0, 0.001, 60.0),
                steering_min: -PI / 8.0,
                steering_max: PI / 8.0,
            },
            curvature: CurvatureLoop {
                form: CurvatureForm::Radius,
                pid: PidParams::per_sample(30.0, 0.001, 5.0),
                every: 10,
                wheel_speed_min: 15.0,
                wheel_speed_max: 45.0,
                initial_wheel_speed: 20.0,
                scale_limits_with_grip: false,
            },
            l1: L1Setting::Disabled,
            outer: OuterParams {
                law: OuterLaw::AuthorsRadius { gain: 0.5 },
                use_center_velocity: false,
                ..OuterParams::default()
            },
            ..Self::default()
        }
    }

    /// The paper's own architecture for the full-size car: the κ law, the fused geometric +
    /// kinematic curvature estimator, feedforward from the friction estimate at κ_ref, L1 on.
    #[must_use]
    pub fn paper() -> Self {
        Self {
            curvature_estimator: CurvatureParams {
                method: CurvatureMethod::Fused,
                ..CurvatureParams::default()
            },
            l1: L1Setting::Enabled(L1Params::default()),
            outer: OuterParams {
                law: OuterLaw::PaperCurvature { gain: 1.2 },
                ..OuterParams::default()
            },
            ..Self::default()
        }
    }
}
