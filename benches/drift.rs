//! Criterion benches of the hot paths. Inputs are built in memory; nothing touches the disk.
//!
//! ```text
//! cargo bench --bench drift              # everything
//! cargo bench --bench drift -- model/    # one group
//! cargo bench --bench drift -- batch/    # the model on 1000 states at once
//! cargo bench --bench drift -- identify/ # a 3-minute log identified (minutes: 10 samples)
//! ```

use std::f64::consts::PI;
use std::hint::black_box;

use std::path::Path;
use std::time::{Duration, Instant};

use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use drift::control::reference::Reference;
use drift::control::{
    ControllerConfig, DriftController, Observation, PoseObservation, StateEstimator,
    YawRateObservation,
};
use drift::io::scenario;
use drift::model::{
    Actuation, ActuatorModel, ActuatorParams, EquilibriumSearch, Rk4, TireModel, TireParams,
    Vehicle, VehicleParams, VehicleState,
};
use drift::sim::runner;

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

/// 1000 states about the drift point (positions, heading, velocities and inputs spread), as
/// rows for the batch calls.
fn drift_rows() -> (Vec<[f64; 6]>, Vec<[f64; 2]>) {
    let (_, _, state, input) = drift_point();
    let spread = |i: u32, k: f64| (f64::from(i) * k).sin();
    (0..1000)
        .map(|i| {
            let s = state.to_array();
            (
                [
                    s[0] + spread(i, 0.1),
                    s[1] + spread(i, 0.2),
                    s[2] + spread(i, 0.3),
                    s[3] + 0.5 * spread(i, 0.4),
                    s[4] + 0.5 * spread(i, 0.5),
                    s[5] + 0.1 * spread(i, 0.6),
                ],
                [
                    input.steering + 0.05 * spread(i, 0.7),
                    input.wheel_speed + 5.0 * spread(i, 0.8),
                ],
            )
        })
        .unzip()
}

fn batch(c: &mut Criterion) {
    let (car, snow, _, _) = drift_point();
    let rk4 = Rk4::new(0.01, 1).expect("valid step");
    let (states, inputs) = drift_rows();
    let mut out = vec![[0.0; 6]; states.len()];
    let mut group = c.benchmark_group("batch");
    group.throughput(Throughput::Elements(states.len() as u64));
    group.bench_function("step_1000", |b| {
        b.iter(|| {
            car.step_batch(
                black_box(&states),
                black_box(&inputs),
                &snow,
                &rk4,
                &mut out,
            )
        });
    });
    group.bench_function("step_1000_one_by_one", |b| {
        b.iter(|| {
            for ((s, u), o) in states.iter().zip(&inputs).zip(out.iter_mut()) {
                let input = Actuation {
                    steering: u[0],
                    wheel_speed: u[1],
                };
                *o = car
                    .step(
                        &VehicleState::from_array(*black_box(s)),
                        &input,
                        &snow,
                        &rk4,
                    )
                    .to_array();
            }
        });
    });
    group.bench_function("derivative_1000", |b| {
        b.iter(|| car.derivative_batch(black_box(&states), black_box(&inputs), &snow, &mut out));
    });
    group.finish();
}

/// The true states of the 150 s fixed-circle run (from the simulator, once).
fn fixed_circle_states() -> Vec<VehicleState> {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("scenarios/fixed_circle_ideal.toml");
    let s = scenario::load(&path).expect("the scenario is valid");
    let run = runner::run(&s).expect("it runs");
    run.rows
        .iter()
        .map(drift::io::trace::TraceRow::state)
        .collect()
}

/// One control step as on the car: a mocap pose and an IMU yaw rate into the Kalman filter,
/// then every estimator (curvature fit, friction window fit) and both loops.
fn observe_and_step(
    (estimator, controller): &mut (StateEstimator, DriftController),
    t: f64,
    s: &VehicleState,
) -> Actuation {
    let pose = PoseObservation {
        t,
        x: s.x,
        y: s.y,
        yaw: s.yaw,
    };
    estimator.observe(&Observation::Pose(pose));
    estimator.observe(&Observation::YawRate(YawRateObservation {
        t,
        yaw_rate: s.yaw_rate,
    }));
    controller.step_through(estimator, t, None).command
}

fn controller(c: &mut Criterion) {
    let states = fixed_circle_states();
    let car = Vehicle::new(VehicleParams::fullsize()).expect("the preset is valid");
    let built = |config: ControllerConfig| {
        let controller = DriftController::new(config, car, Reference::default()).expect("valid");
        (
            StateEstimator::new(controller.estimator(), car).expect("valid"),
            controller,
        )
    };
    let fresh = || built(ControllerConfig::default());
    // With the car's actuators modelled, the controller predicts over the steering's delay:
    // 22 more RK4 steps of the model per step on the full-size car.
    let predicting = || {
        built(ControllerConfig {
            actuators: ActuatorModel::Realistic(ActuatorParams::fullsize()),
            ..ControllerConfig::default()
        })
    };
    let mut group = c.benchmark_group("controller");
    // The median over the whole run, start-up included: each sample replays consecutive steps.
    for (name, make) in [
        ("step", &fresh as &dyn Fn() -> _),
        ("step_with_actuator_prediction", &predicting),
    ] {
        group.bench_function(name, |b| {
            let mut ctrl = make();
            let mut k = 0usize;
            b.iter(|| {
                if k == states.len() {
                    ctrl = make();
                    k = 0;
                }
                #[expect(clippy::cast_precision_loss, reason = "k < 15000")]
                let t = k as f64 * 0.01;
                let u = observe_and_step(&mut ctrl, t, &states[k]);
                k += 1;
                u
            });
        });
    }
    // The slowest step of a full 150 s run, reported as the time per iteration. Preemption by
    // the OS lands on random steps (30–90 µs spikes on this shared 2-core machine, on a
    // different step in every replay), so the run is replayed five times and each step counts
    // with its fastest replay: the slowest step's own compute time.
    group.sample_size(10);
    group.bench_function("slowest_step_of_150s", |b| {
        b.iter_custom(|iters| {
            let mut total = Duration::ZERO;
            for _ in 0..iters {
                let mut fastest = vec![Duration::MAX; states.len()];
                for _ in 0..5 {
                    let mut ctrl = fresh();
                    for (k, s) in states.iter().enumerate() {
                        #[expect(clippy::cast_precision_loss, reason = "k < 15000")]
                        let t = k as f64 * 0.01;
                        #[expect(
                            clippy::disallowed_methods,
                            reason = "timing one step is the benchmark"
                        )]
                        let start = Instant::now();
                        black_box(observe_and_step(&mut ctrl, t, s));
                        fastest[k] = fastest[k].min(start.elapsed());
                    }
                }
                total += fastest.iter().copied().max().unwrap_or_default();
            }
            total
        });
    });
    group.finish();
}

fn simulation(c: &mut Criterion) {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("scenarios/fixed_circle.toml");
    let s = scenario::load(&path)
        .expect("the scenario is valid")
        .with_duration(1.0)
        .expect("1 s is a valid duration");
    let mut group = c.benchmark_group("simulation");
    // One simulated second of the realistic fixed-circle task: physics, sensors, controller
    // (its construction, with the feedforward table, included).
    group.bench_function("closed_loop_1s", |b| b.iter(|| runner::run(black_box(&s))));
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
        kf.observe(black_box(&Observation::Pose(PoseObservation {
            t,
            x,
            y,
            yaw,
        })));
        kf.observe(black_box(&Observation::YawRate(YawRateObservation {
            t: t + 0.002,
            yaw_rate: state.yaw_rate,
        })));
        kf.estimate_at(black_box(t + 0.005))
    };
    for _ in 0..200 {
        next(&mut kf);
    }
    let mut group = c.benchmark_group("kalman");
    group.bench_function("pose_yaw_rate_estimate", |b| b.iter(|| next(&mut kf)));
    group.finish();
}

/// One step of the learning environment's car (`drift::sim::env`, the hot path of the Python
/// vector env), direct and residual, on the ideal fixed circle, over 1024 cars with next-step
/// autoresets (episodes of 3000 steps): one car at a time, and all of them through `step_many`
/// (one thread; the vector env splits the cars across cores).
fn learning_env(c: &mut Criterion) {
    use drift::sim::env::{ActionMode, Env, EnvParams, OBSERVATION_SIZE, Transition};
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("scenarios/fixed_circle_ideal.toml");
    let s = scenario::load(&path).expect("the scenario is valid");
    let mut group = c.benchmark_group("env");
    group.throughput(Throughput::Elements(1024));
    for (name, mode) in [
        ("direct", ActionMode::Direct),
        ("residual", ActionMode::Residual),
    ] {
        let params = EnvParams {
            mode,
            max_steps: Some(3000),
            ..EnvParams::default()
        };
        let env = Env::new(&s, &params).expect("the parameters are valid");
        let mut obs = vec![[0.0; OBSERVATION_SIZE]; 1024];
        let mut cars: Vec<_> = (0..1024u64).map(|i| env.car(i)).collect();
        for (car, o) in cars.iter_mut().zip(&mut obs) {
            env.reset(car, None, o);
        }
        let action = [0.3, 0.2];
        group.bench_function(format!("step_1024_{name}"), |b| {
            b.iter(|| {
                let mut reward = 0.0;
                for (car, o) in cars.iter_mut().zip(&mut obs) {
                    reward += env.step_or_reset(car, black_box(action), o).reward;
                }
                reward
            });
        });
        // The vector env's path: `step_many` over the same cars (RK4 steps in lanes).
        let actions = vec![action; 1024];
        let mut out = vec![Transition::default(); 1024];
        group.bench_function(format!("step_many_1024_{name}"), |b| {
            b.iter(|| {
                env.step_many(&mut cars, black_box(&actions), true, &mut obs, &mut out);
                out[0].reward
            });
        });
    }
    group.finish();
}

/// `drift identify` on a 3-minute log: the rc10 excitation manoeuvre (realistic sensors and
/// actuators, seed 1), simulated once outside the timing; the fit from the rc10 preset, as the
/// command line runs it (the budget is 30 s on this machine).
fn identify(c: &mut Criterion) {
    use drift::identify::{IdentifyParams, Log, Prior};
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("scenarios/rc10_excite.toml");
    let s = scenario::load(&path).expect("the scenario is valid");
    let rows = runner::run(&s).expect("the scenario runs").rows;
    let logs = [Log {
        name: "rc10_excite",
        rows: &rows,
    }];
    let prior = Prior {
        vehicle: VehicleParams::rc10(),
        tire: TireParams::RC_FLOOR,
        actuators: ActuatorModel::Realistic(ActuatorParams::rc10()),
    };
    let params = IdentifyParams::default();
    let mut group = c.benchmark_group("identify");
    group.sample_size(10);
    group.bench_function("rc10_excite_180s", |b| {
        b.iter(|| drift::identify::identify(black_box(&logs), &prior, &params));
    });
    group.finish();
}

criterion_group!(
    benches,
    model,
    batch,
    controller,
    simulation,
    kalman,
    learning_env,
    identify
);
criterion_main!(benches);
