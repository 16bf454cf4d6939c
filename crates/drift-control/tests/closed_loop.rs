//! The fixed-circle task in a plain loop over drift-model's integrator (no simulator crate):
//! both presets must start and then sustain a drift on the full-size car.

#![allow(
    clippy::unwrap_used,
    reason = "test code: a failed unwrap is a failed test"
)]

use std::f64::consts::PI;

use drift_control::reference::{Circle, Direction, Reference};
use drift_control::{ControllerConfig, DriftController, Output, StateEstimator};
use drift_model::{Rk4, TireParams, Vehicle, VehicleParams, VehicleState, wrap_angle};

/// The controller on the true state, through the estimator's door.
struct Ideal {
    estimator: StateEstimator,
    controller: DriftController,
}

impl Ideal {
    fn new(config: ControllerConfig, car: Vehicle, reference: Reference) -> Self {
        let controller = DriftController::new(config, car, reference).unwrap();
        Self {
            estimator: StateEstimator::new(controller.estimator(), car).unwrap(),
            controller,
        }
    }

    /// One control step at `t` on the true `state`, towards the reference.
    fn step(&mut self, t: f64, state: &VehicleState) -> Output {
        self.controller
            .step_through(&mut self.estimator, t, Some(state))
    }
}

/// What a run did, after `settle` seconds.
#[derive(Debug)]
struct Summary {
    max_radius_error: f64,
    max_beta_error: f64,
    min_speed: f64,
}

/// The authors' fixed-circle task: centre (0, 0), R 10 m, start (−1, −11) heading +x at 1 m/s,
/// snow, ideal state at 100 Hz, RK4 at 0.01 s.
fn fixed_circle(config: ControllerConfig, seconds: f64, settle: f64) -> Summary {
    let car = Vehicle::new(VehicleParams::fullsize()).unwrap();
    let snow = TireParams::SNOW.into();
    let rk4 = Rk4::new(0.01, 1).unwrap();
    let beta_ref = config.sideslip.beta_ref;
    let mut controller = Ideal::new(config, car, Reference::default());
    let mut state = VehicleState {
        x: -1.0,
        y: -11.0,
        vx: 1.0,
        ..VehicleState::default()
    };
    let mut summary = Summary {
        max_radius_error: 0.0,
        max_beta_error: 0.0,
        min_speed: f64::INFINITY,
    };
    let steps = (seconds / rk4.dt).round() as usize;
    for k in 0..steps {
        let t = k as f64 * rk4.dt;
        let out = controller.step(t, &state);
        state = car.step(&state, &out.command, &snow, &rk4);
        assert!(state.is_finite(), "diverged at {t} s: {state:?}");
        if t >= settle {
            let radius_error = (state.x.hypot(state.y) - 10.0).abs() / 10.0;
            let beta_error = wrap_angle(state.sideslip() - beta_ref).abs();
            summary.max_radius_error = summary.max_radius_error.max(radius_error);
            summary.max_beta_error = summary.max_beta_error.max(beta_error);
            summary.min_speed = summary.min_speed.min(state.speed());
        }
    }
    summary
}

fn assert_sustained(name: &str, s: &Summary) {
    // A sustained drift: sideslip held near −3π/8 and the car on the 10 m circle.
    assert!(s.max_beta_error < 0.1, "{name}: {s:?}");
    assert!(s.max_radius_error < 0.05, "{name}: {s:?}");
    assert!(s.min_speed > 2.0, "{name}: {s:?}");
}

#[test]
fn reference_preset_sustains_the_fixed_circle_drift() {
    let s = fixed_circle(ControllerConfig::reference(), 150.0, 75.0);
    assert_sustained("reference", &s);
}

#[test]
fn paper_preset_sustains_the_fixed_circle_drift() {
    let s = fixed_circle(ControllerConfig::paper(), 150.0, 75.0);
    assert_sustained("paper", &s);
}

#[test]
fn default_controller_sustains_the_fixed_circle_drift() {
    let s = fixed_circle(ControllerConfig::default(), 150.0, 75.0);
    assert_sustained("default", &s);
}

#[test]
fn clockwise_is_the_mirror_image() {
    let config = ControllerConfig::default();
    let clockwise = Reference::Circle(Circle {
        direction: Direction::Clockwise,
        ..Circle::default()
    });
    let car = Vehicle::new(VehicleParams::fullsize()).unwrap();
    let snow = TireParams::SNOW.into();
    let rk4 = Rk4::new(0.01, 1).unwrap();
    let mut cw = Ideal::new(config.clone(), car, clockwise.clone());
    let mut ccw = Ideal::new(config.clone(), car, Reference::default());
    // The mirrored start: (−1, 11) heading +x.
    let mut a = VehicleState {
        x: -1.0,
        y: -11.0,
        vx: 1.0,
        ..VehicleState::default()
    };
    let mut b = VehicleState {
        x: -1.0,
        y: 11.0,
        vx: 1.0,
        ..VehicleState::default()
    };
    // The two runs differ only by rounding, which the saturated start-up amplifies (about
    // 1000-fold every 3 s): compare them over the first 2 s, to 1e-6 (a sign error shows as a
    // difference of order 1).
    for k in 0..200 {
        let t = k as f64 * 0.01;
        let ua = ccw.step(t, &a).command;
        let ub = cw.step(t, &b).command;
        assert!(
            (ua.steering + ub.steering).abs() < 1e-6,
            "t {t}: {ua:?} vs {ub:?}"
        );
        assert!(
            (ua.wheel_speed - ub.wheel_speed).abs() < 1e-6,
            "t {t}: {ua:?} vs {ub:?}"
        );
        a = car.step(&a, &ua, &snow, &rk4);
        b = car.step(&b, &ub, &snow, &rk4);
    }
    assert!(
        (a.y + b.y).abs() < 1e-6 && (a.x - b.x).abs() < 1e-6,
        "{a:?} vs {b:?}"
    );

    // And the clockwise run sustains the mirrored drift.
    let mut state = VehicleState {
        x: -1.0,
        y: 11.0,
        vx: 1.0,
        ..VehicleState::default()
    };
    let mut controller = Ideal::new(config, car, clockwise);
    let mut worst: f64 = 0.0;
    for k in 0..15_000 {
        let t = k as f64 * 0.01;
        let u = controller.step(t, &state).command;
        state = car.step(&state, &u, &snow, &rk4);
        if t >= 75.0 {
            assert!(
                state.yaw_rate < 0.0 && (state.sideslip() - 3.0 * PI / 8.0).abs() < 0.1,
                "{state:?}"
            );
            worst = worst.max((state.x.hypot(state.y) - 10.0).abs() / 10.0);
        }
    }
    assert!(worst < 0.05, "radius error {worst}");
}
