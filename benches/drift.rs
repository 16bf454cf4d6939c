//! Criterion benches of the hot paths. Inputs are built in memory; nothing touches the disk.
//!
//! ```text
//! cargo bench --bench drift              # everything
//! cargo bench --bench drift -- model/    # one group
//! ```

use std::f64::consts::PI;
use std::hint::black_box;

use criterion::{Criterion, criterion_group, criterion_main};
use drift::model::{
    Actuation, EquilibriumSearch, Rk4, TireModel, TireParams, Vehicle, VehicleParams, VehicleState,
};

/// The R 10 m snow drift of spec.md §3: the state every closed-loop run spends most time near.
fn drift_point() -> (Vehicle, TireModel, VehicleState, Actuation) {
    let car = Vehicle::new(VehicleParams::fullsize()).expect("the preset is valid");
    let state = VehicleState {
        x: 10.0,
        y: 0.0,
        yaw: PI / 2.0 + 3.0 * PI / 8.0,
        vx: 0.0,
        vy: 3.4523,
        yaw_rate: 0.34523,
    };
    let input = Actuation {
        steering: 0.12732,
        wheel_speed: 32.27735,
    };
    (car, TireParams::SNOW.into(), state, input)
}

fn model(c: &mut Criterion) {
    let (car, snow, state, input) = drift_point();
    let rk4 = Rk4::new(0.01, 1).expect("valid step");
    let mut group = c.benchmark_group("model");
    group.bench_function("derivative", |b| {
        b.iter(|| car.derivative(black_box(&state), black_box(&input), black_box(&snow)));
    });
    group.bench_function("rk4_step", |b| {
        b.iter(|| car.step(black_box(&state), black_box(&input), black_box(&snow), &rk4));
    });
    let beta = -3.0 * PI / 8.0;
    group.bench_function("equilibrium_solve_all_branches", |b| {
        b.iter(|| car.drift_equilibria(black_box(10.0), black_box(beta), black_box(&snow)));
    });
    let near = car.drift_equilibria(10.0, beta, &snow).expect("solvable")[0];
    group.bench_function("equilibrium_solve_near", |b| {
        b.iter(|| EquilibriumSearch::solve_near(&car, black_box(10.5), beta, &snow, &near));
    });
    group.finish();
}

/// The asynchronous Kalman filter at the drift point: a pose and a yaw rate observed, then the
/// estimate read, as in one control step (the filter is warmed up on 2 s of the circle first).
fn kalman(c: &mut Criterion) {
    use drift::control::estimate::kalman::{KalmanFilter, KalmanParams};
    let (_, _, state, _) = drift_point();
    // The pose moves on at the drift point's world-frame velocity and yaw rate.
    let (sin, cos) = state.yaw.sin_cos();
    let (vx, vy) = (
        cos * state.vx - sin * state.vy,
        sin * state.vx + cos * state.vy,
    );
    let pose = |t: f64| {
        (
            state.x + vx * t,
            state.y + vy * t,
            state.yaw + state.yaw_rate * t,
        )
    };
    let mut kf = KalmanFilter::new(KalmanParams::default()).expect("the defaults are valid");
    let mut k = 0u32;
    let mut next = |kf: &mut KalmanFilter| {
        let t = f64::from(k) * 0.01;
        k += 1;
        let (x, y, yaw) = pose(t);
        kf.observe_pose(black_box(t), black_box(x), black_box(y), black_box(yaw));
        kf.observe_yaw_rate(black_box(t + 0.002), black_box(state.yaw_rate));
        kf.estimate_at(black_box(t + 0.005))
    };
    for _ in 0..200 {
        next(&mut kf);
    }
    let mut group = c.benchmark_group("kalman");
    group.bench_function("pose_yaw_rate_estimate", |b| b.iter(|| next(&mut kf)));
    group.finish();
}

criterion_group!(benches, model, kalman);
criterion_main!(benches);
