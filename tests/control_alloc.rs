//! The estimator's and the controller's steps do not allocate, with every estimator running (the test binary's
//! allocator aborts on any allocation inside `assert_no_alloc`).

use drift::control::reference::Reference;
use drift::control::{
    ControllerConfig, DriftController, L1Setting, Observation, PoseObservation, StateEstimator,
    YawRateObservation,
};
use drift::model::{Rk4, TireParams, Vehicle, VehicleParams, VehicleState};

fn drive(config: ControllerConfig) {
    let car = Vehicle::new(VehicleParams::fullsize()).unwrap();
    let snow = TireParams::SNOW.into();
    let rk4 = Rk4::new(0.01, 1).unwrap();
    // R 10 m about the origin, its (zero) velocity known.
    let mut controller = DriftController::new(config, car, Reference::default()).unwrap();
    let mut estimator = StateEstimator::new(controller.estimator(), car).unwrap();
    let mut state = VehicleState {
        x: -1.0,
        y: -11.0,
        vx: 1.0,
        ..VehicleState::default()
    };
    for k in 0..3000 {
        let t = f64::from(k) * 0.01;
        let command = assert_no_alloc::assert_no_alloc(|| {
            estimator.observe(&Observation::Pose(PoseObservation {
                t,
                x: state.x,
                y: state.y,
                yaw: state.yaw,
            }));
            estimator.observe(&Observation::YawRate(YawRateObservation {
                t,
                yaw_rate: state.yaw_rate,
            }));
            controller.step_through(&mut estimator, t, None).command
        });
        state = car.step(&state, &command, &snow, &rk4);
    }
    assert!(state.is_finite());
}

#[test]
fn the_default_controller_step_does_not_allocate() {
    drive(ControllerConfig::default());
}

#[test]
fn the_paper_controller_step_does_not_allocate() {
    // Fused curvature fit every step, L1 on.
    let config = ControllerConfig::paper();
    assert!(matches!(config.l1, L1Setting::Enabled(_)));
    drive(config);
}
