//! Same scenario and seed, identical bits (CODE_STYLE.md §8).

use std::path::Path;

use drift::io::scenario;
use drift::sim::runner;

use crate::util::scenarios_dir;

fn bits(name: &str, seed: Option<u64>) -> Vec<u64> {
    let mut s = scenario::load(&scenarios_dir().join(Path::new(name))).unwrap();
    if let Some(seed) = seed {
        s.seed = seed;
    }
    s.duration = 60.0;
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
fn another_seed_gives_other_noise() {
    assert_ne!(
        bits("fixed_circle.toml", Some(1)),
        bits("fixed_circle.toml", Some(2))
    );
}
