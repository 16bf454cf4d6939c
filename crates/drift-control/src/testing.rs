//! Data the unit tests share: the reference drift of the crate docs.

use std::f64::consts::PI;

use drift_model::{Actuation, Rk4, TireModel, Vehicle, VehicleParams, VehicleState};

/// The full-size car's steady drift on `tire` (R 10 m, β −3π/8), started on its equilibrium at
/// (10, 0) m heading north-west and run open loop with the equilibrium's actuation for `steps`
/// RK4 steps of 0.01 s: the `steps + 1` states (the start first) and the actuation.
pub(crate) fn steady_drift(tire: TireModel, steps: usize) -> (Vec<VehicleState>, Actuation) {
    let car = Vehicle::new(VehicleParams::fullsize()).expect("the preset is valid");
    let eq = car
        .drift_equilibria(10.0, -3.0 * PI / 8.0, &tire)
        .expect("the reference drift exists")[0];
    let rk4 = Rk4::new(0.01, 1).expect("a valid step");
    let u = eq.actuation();
    let mut state = VehicleState {
        x: 10.0,
        vy: eq.speed,
        yaw: PI / 2.0 + 3.0 * PI / 8.0,
        yaw_rate: eq.yaw_rate(),
        ..VehicleState::default()
    };
    let mut states = Vec::with_capacity(steps + 1);
    states.push(state);
    for _ in 0..steps {
        state = car.step(&state, &u, &tire, &rk4);
        states.push(state);
    }
    (states, u)
}
