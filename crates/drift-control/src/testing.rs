//! Data the unit tests share: the reference drift of the crate docs.

use std::f64::consts::PI;

use drift_model::{Actuation, Rk4, TireModel, Vehicle, VehicleParams, VehicleState};

/// The full-size car's steady drift on `tire` (R 10 m, β −3π/8), started on its equilibrium at
/// (10, 0) m heading north-west and run open loop with the equilibrium's actuation for `steps`
/// RK4 steps of 0.01 s: the `steps + 1` states (the start first) and the actuation.
pub(crate) fn steady_drift(tire: TireModel, steps: usize) -> (Vec<VehicleState>, Actuation) {
    let car = Vehicle::new(VehicleParams::fullsize()).expect("the preset is valid");
    drift_of(&car, tire, 10.0, -3.0 * PI / 8.0, steps)
}

/// `car`'s counter-clockwise drift on `tire` of radius `radius` \[m\] at sideslip `beta`
/// \[rad\] about the origin, started on its (first) equilibrium at (R, 0) and run open loop
/// with the equilibrium's actuation for `steps` RK4 steps of 0.01 s: the `steps + 1` states
/// (the start first) and the actuation.
pub(crate) fn drift_of(
    car: &Vehicle,
    tire: TireModel,
    radius: f64,
    beta: f64,
    steps: usize,
) -> (Vec<VehicleState>, Actuation) {
    let eq = car
        .drift_equilibria(radius, beta, &tire)
        .expect("the drift exists")[0];
    let rk4 = Rk4::new(0.01, 1).expect("a valid step");
    let u = eq.actuation();
    let mut state = VehicleState {
        x: radius,
        vy: eq.speed,
        yaw: PI / 2.0 - beta,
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

/// The constant μ whose drift equilibrium of `radius` \[m\] at `beta` \[rad\] has the speed of
/// `tire`'s on `car`, by bisection: the feedforward table's equivalent of the tire there [-].
pub(crate) fn matching_mu(car: &Vehicle, tire: TireModel, radius: f64, beta: f64) -> f64 {
    let speed = |t: &TireModel| {
        let eq = car
            .drift_equilibria(radius, beta, t)
            .expect("the drift exists");
        eq.iter()
            .find(|e| e.steering > 0.0)
            .expect("a drift that steers into the circle")
            .speed
    };
    let target = speed(&tire);
    let (mut lo, mut hi) = (0.02, 0.8);
    for _ in 0..50 {
        let mid = 0.5 * (lo + hi);
        if speed(&TireModel::Constant { mu: mid }) < target {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    0.5 * (lo + hi)
}
