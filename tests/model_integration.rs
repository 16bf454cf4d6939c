//! The model through its integrator: accuracy over a long drift, determinism, no allocation
//! (the actuators' step included).

use std::f64::consts::PI;

use drift::model::{Equilibrium, Rk4, TireModel, TireParams, Vehicle, VehicleParams, VehicleState};

fn reference_drift() -> (Vehicle, TireModel, Equilibrium, VehicleState) {
    let car = Vehicle::new(VehicleParams::fullsize()).expect("the preset is valid");
    let snow = TireModel::from(TireParams::SNOW);
    let eq = car
        .drift_equilibria(10.0, -3.0 * PI / 8.0, &snow)
        .expect("solvable")[0];
    let start = VehicleState {
        x: 10.0,
        vy: eq.speed,
        yaw: PI / 2.0 + 3.0 * PI / 8.0,
        yaw_rate: eq.yaw_rate(),
        ..VehicleState::default()
    };
    (car, snow, eq, start)
}

fn simulate(
    car: &Vehicle,
    tire: &TireModel,
    eq: &Equilibrium,
    start: VehicleState,
    rk4: &Rk4,
    seconds: f64,
) -> VehicleState {
    let steps = (seconds / rk4.dt).round() as usize;
    (0..steps).fold(start, |s, _| car.step(&s, &eq.actuation(), tire, rk4))
}

/// spec.md §7: the model is not stiff at the drift; RK4 at 0.01 s matches a 16× finer RK4 over
/// the whole 150 s of the fixed-circle task.
#[test]
fn rk4_at_10ms_matches_a_much_finer_rk4_over_150_s_of_drift() {
    let (car, snow, eq, start) = reference_drift();
    let coarse = simulate(&car, &snow, &eq, start, &Rk4::new(0.01, 1).unwrap(), 150.0);
    let fine = simulate(&car, &snow, &eq, start, &Rk4::new(0.01, 16).unwrap(), 150.0);
    let position_error = (coarse.x - fine.x).hypot(coarse.y - fine.y);
    assert!(
        position_error < 1e-6,
        "position differs by {position_error} m"
    );
    assert!((coarse.yaw - fine.yaw).abs() < 1e-7);
    // And it is still the drift: on the 10 m circle at the same sideslip.
    assert!((fine.x.hypot(fine.y) - 10.0).abs() < 1e-3, "{fine:?}");
    assert!((fine.sideslip() + 3.0 * PI / 8.0).abs() < 1e-4);
}

#[test]
fn same_inputs_give_identical_bits() {
    let (car, snow, eq, start) = reference_drift();
    let rk4 = Rk4::new(0.01, 2).unwrap();
    let a = simulate(&car, &snow, &eq, start, &rk4, 20.0);
    let b = simulate(&car, &snow, &eq, start, &rk4, 20.0);
    assert_eq!(
        a.to_array().map(f64::to_bits),
        b.to_array().map(f64::to_bits)
    );
}

#[test]
fn a_step_does_not_allocate() {
    let (car, snow, eq, start) = reference_drift();
    let rk4 = Rk4::new(0.01, 4).unwrap();
    let input = eq.actuation();
    let next = assert_no_alloc::assert_no_alloc(|| {
        let d = car.derivative(&start, &input, &snow);
        (car.step(&start, &input, &snow, &rk4), d)
    });
    assert!(next.0.is_finite() && next.1.to_array().iter().all(|v| v.is_finite()));
}

#[test]
fn an_actuator_step_does_not_allocate() {
    use drift::model::{Actuation, ActuatorModel, ActuatorParams, Actuators};
    // A dead time of 2.5 steps: both pieces of the step, and the ring buffer wrapping.
    let mut params = ActuatorParams::fullsize();
    params.steering.dead_time = 0.025;
    let mut actuators = Actuators::new(
        &ActuatorModel::Realistic(params),
        0.01,
        Actuation::default(),
    )
    .unwrap();
    let command = Actuation {
        steering: 0.3,
        wheel_speed: 20.0,
    };
    let applied = assert_no_alloc::assert_no_alloc(|| {
        let mut applied = Actuation::default();
        for _ in 0..100 {
            applied = actuators.step(&command);
        }
        applied
    });
    assert!(
        applied.steering > 0.29 && applied.wheel_speed > 0.0,
        "{applied:?}"
    );
}

/// From standstill with the wheels locked or spinning up, the state stays finite.
#[test]
fn standstill_starts_stay_finite() {
    let car = Vehicle::new(VehicleParams::fullsize()).unwrap();
    let rk4 = Rk4::new(0.01, 1).unwrap();
    for wheel_speed in [0.0, 1.0, 20.0, -5.0] {
        let input = drift::model::Actuation {
            steering: 0.3,
            wheel_speed,
        };
        let mut state = VehicleState::default();
        for _ in 0..1000 {
            state = car.step(&state, &input, &TireParams::SNOW.into(), &rk4);
        }
        assert!(state.is_finite(), "ω {wheel_speed}: {state:?}");
    }
}
