//! Same scenario and seed, identical bits (CODE_STYLE.md §8).

use std::path::Path;

use drift::io::scenario;
use drift::sim::runner;

use crate::util::{scenarios_dir, with_actuators};

fn bits(name: &str, seed: Option<u64>) -> Vec<u64> {
    let mut s = scenario::load(&scenarios_dir().join(Path::new(name))).unwrap();
    if let Some(seed) = seed {
        s.seed = seed;
    }
    run_bits(s)
}

fn run_bits(s: scenario::Scenario) -> Vec<u64> {
    let s = s.with_duration(60.0).unwrap();
    let run = runner::run(&s).unwrap();
    run.rows
        .iter()
        .flat_map(|r| {
            [
                r.x,
                r.y,
                r.yaw,
                r.vx,
                r.vy,
                r.yaw_rate,
                r.steering,
                r.wheel_speed,
                r.kappa_est,
                r.mu_est,
                r.applied_steering,
                r.applied_wheel_speed,
            ]
        })
        .map(f64::to_bits)
        .collect()
}

#[test]
fn the_same_scenario_gives_the_same_bits() {
    // Realistic sensors: the noise is seeded, the Kalman filter and every estimator run.
    assert_eq!(
        bits("fixed_circle.toml", None),
        bits("fixed_circle.toml", None)
    );
    assert_eq!(
        bits("moving_center.toml", None),
        bits("moving_center.toml", None)
    );
}

#[test]
fn realistic_actuators_give_the_same_bits() {
    for name in ["fixed_circle", "rc10_fixed_circle"] {
        let a = run_bits(with_actuators(name, "realistic"));
        assert_eq!(a, run_bits(with_actuators(name, "realistic")), "{name}");
        // And they are not the ideal run.
        assert_ne!(a, run_bits(with_actuators(name, "ideal")), "{name}");
    }
}

#[test]
fn another_seed_gives_other_noise() {
    assert_ne!(
        bits("fixed_circle.toml", Some(1)),
        bits("fixed_circle.toml", Some(2))
    );
}
