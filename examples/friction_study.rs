//! What the friction estimator's loss sees: the constant-μ fit of a drift, component by
//! component, on model data and on the states of a closed-loop run (issue 12 item 4).
//!
//! ```text
//! # the preset drifts: axle slips, the constant μ with the drift's speed, and the μ that the
//! # translational, yaw and all three velocity increments fit to the drift's accelerations
//! cargo run --release --example friction_study
//! # a scenario run closed loop (on a fixed μ, to hold the drift whatever the estimate), then
//! # 50-sample fits of the translation, the yaw rate and all three on the true state and on
//! # the Kalman filter's, from t = 30 s: mean, spread and range of μ̂
//! cargo run --release --example friction_study -- scenarios/rc10_fixed_circle.toml --fixed 0.14
//! ```

use std::f64::consts::PI;

use drift::control::GripSource;
use drift::model::{
    Actuation, ConstantMuResponse, TireModel, TireParams, Vehicle, VehicleParams, VehicleState,
};

/// Velocity-increment components a fit uses: ẋ, ẏ, ψ̇.
type Components = [bool; 3];
const TRANSLATION: Components = [true, true, false];
const YAW: Components = [false, false, true];
const ALL: Components = [true, true, true];

/// The μ minimising Σ ‖Δv − dt a(μ)‖² over the chosen components (Gauss–Newton from 0.12).
fn fit(samples: &[(ConstantMuResponse, [f64; 3], f64)], use_: Components) -> f64 {
    let mut mu = 0.12;
    for _ in 0..20 {
        let (mut num, mut den) = (0.0, 0.0);
        for (response, increment, dt) in samples {
            let (a, j) = (response.acceleration(mu), response.sensitivity(mu));
            for c in (0..3).filter(|&c| use_[c]) {
                num += (increment[c] - dt * a[c]) * dt * j[c];
                den += (dt * j[c]).powi(2);
            }
        }
        mu = (mu + num / den).clamp(0.01, 1.5);
    }
    mu
}

/// The constant μ whose drift equilibrium of `radius` at `beta` has `speed` (bisection).
fn matching_mu(car: &Vehicle, radius: f64, beta: f64, speed: f64) -> f64 {
    let (mut lo, mut hi) = (0.02, 0.8);
    for _ in 0..50 {
        let mid = 0.5 * (lo + hi);
        let eq = car.drift_equilibria(radius, beta, &TireModel::Constant { mu: mid });
        let v = eq
            .ok()
            .and_then(|e| e.into_iter().find(|e| e.steering > 0.0))
            .map_or(f64::NAN, |e| e.speed);
        if v < speed {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    0.5 * (lo + hi)
}

fn equilibria() -> Result<(), Box<dyn std::error::Error>> {
    let beta_full = -3.0 * PI / 8.0;
    let cases = [
        (
            "fullsize snow R 10",
            VehicleParams::fullsize(),
            TireParams::SNOW,
            10.0,
            beta_full,
        ),
        (
            "fullsize ice R 10",
            VehicleParams::fullsize(),
            TireParams::ICE,
            10.0,
            beta_full,
        ),
        (
            "rc10 floor R 0.8",
            VehicleParams::rc10(),
            TireParams::RC_FLOOR,
            0.8,
            -1.2,
        ),
        (
            "rc10 floor R 1",
            VehicleParams::rc10(),
            TireParams::RC_FLOOR,
            1.0,
            -1.2,
        ),
        (
            "rc10 floor R 1.5",
            VehicleParams::rc10(),
            TireParams::RC_FLOOR,
            1.5,
            -1.2,
        ),
        (
            "rc10 floor R 2",
            VehicleParams::rc10(),
            TireParams::RC_FLOOR,
            2.0,
            -1.2,
        ),
        (
            "rc5 asphalt R 2.5",
            VehicleParams::rc5(),
            TireParams::ASPHALT,
            2.5,
            -1.1,
        ),
    ];
    println!("drift                slip f  slip r  |μ| f   |μ| r   μ(V)    fit: xy  yaw     all");
    for (name, params, tire, radius, beta) in cases {
        let car = Vehicle::new(params)?;
        let model = TireModel::from(tire);
        let eq = car
            .drift_equilibria(radius, beta, &model)?
            .into_iter()
            .find(|e| e.steering > 0.0)
            .ok_or("no drift")?;
        let state = VehicleState {
            x: radius,
            vy: eq.speed,
            yaw: PI / 2.0 - beta,
            yaw_rate: eq.yaw_rate(),
            ..VehicleState::default()
        };
        let input = eq.actuation();
        let (d, k) = car.derivative_with_kinetics(&state, &input, &model);
        // One "sample" whose increment is the drift's own acceleration over 1 s.
        let sample = [(
            car.constant_mu_response(&state, &input),
            [d.ax, d.ay, d.yaw_accel],
            1.0,
        )];
        println!(
            "{name:20} {:.3}   {:.3}   {:.4}  {:.4}  {:.4}  {:.4}  {:.4}  {:.4}",
            k.front.slip,
            k.rear.slip,
            k.front.mu_x.hypot(k.front.mu_y),
            k.rear.mu_x.hypot(k.rear.mu_y),
            matching_mu(&car, radius, beta, eq.speed),
            fit(&sample, TRANSLATION),
            fit(&sample, YAW),
            fit(&sample, ALL),
        );
    }
    Ok(())
}

fn closed_loop(
    path: &str,
    from: f64,
    fixed: Option<f64>,
) -> Result<(), Box<dyn std::error::Error>> {
    let mut scenario = drift::io::scenario::load(std::path::Path::new(path))?;
    if let Some(mu) = fixed {
        let mut controller = scenario.controller().clone();
        controller.grip = GripSource::Fixed { mu };
        scenario = scenario.with_controller(controller)?;
    }
    let car = *scenario.vehicle();
    let dt = scenario.controller().period;
    let run = drift::sim::runner::run(&scenario)?;
    let state = |x, y, yaw, vx, vy, yaw_rate| VehicleState {
        x,
        y,
        yaw,
        vx,
        vy,
        yaw_rate,
    };
    let truth: Vec<_> = (run.rows.iter())
        .map(|r| state(r.x, r.y, r.yaw, r.vx, r.vy, r.yaw_rate))
        .collect();
    let filtered: Vec<_> = (run.telemetry.iter())
        .map(|r| state(r.x, r.y, r.yaw, r.vx, r.vy, r.yaw_rate))
        .collect();
    let inputs: Vec<_> = (run.rows.iter())
        .map(|r| Actuation {
            steering: r.steering,
            wheel_speed: r.wheel_speed,
        })
        .collect();
    let first = run
        .rows
        .iter()
        .position(|r| r.t >= from)
        .ok_or("the run ends before --from")?;
    let stats = |v: &[f64]| {
        #[expect(clippy::cast_precision_loss, reason = "a few thousand values")]
        let n = v.len() as f64;
        let mean = v.iter().sum::<f64>() / n;
        let sd = (v.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / n).sqrt();
        let (lo, hi) = v
            .iter()
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(l, h), x| {
                (l.min(*x), h.max(*x))
            });
        format!("mean {mean:.4}  sd {sd:.4}  range {lo:.4}–{hi:.4}")
    };
    let speed_error: Vec<f64> = (first..truth.len())
        .map(|k| filtered[k].speed() / truth[k].speed() - 1.0)
        .collect();
    println!(
        "{path} from {from} s: filter's speed over the true speed − 1: {}",
        stats(&speed_error)
    );
    for (source, states) in [("true state", &truth), ("filter", &filtered)] {
        let samples: Vec<_> = (0..states.len() - 1)
            .map(|k| {
                let (a, b) = (states[k].to_array(), states[k + 1].to_array());
                let mid = VehicleState::from_array(std::array::from_fn(|i| 0.5 * (a[i] + b[i])));
                (
                    car.constant_mu_response(&mid, &inputs[k]),
                    [b[3] - a[3], b[4] - a[4], b[5] - a[5]],
                    dt,
                )
            })
            .collect();
        for (label, use_) in [
            ("translation", TRANSLATION),
            ("yaw rate", YAW),
            ("all three", ALL),
        ] {
            let fits: Vec<f64> = (first.max(50)..samples.len())
                .step_by(10)
                .map(|k| fit(&samples[k - 50..k], use_))
                .collect();
            println!("  {source:10} {label:11}  μ̂ {}", stats(&fits));
        }
    }
    Ok(())
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let Some(path) = args.first() else {
        return equilibria();
    };
    let value = |flag: &str| -> Option<f64> {
        let i = args.iter().position(|a| a == flag)?;
        args.get(i + 1)?.parse().ok()
    };
    closed_loop(path, value("--from").unwrap_or(30.0), value("--fixed"))
}
