//! The paper's benchmark tasks with the default controller, against the targets of the
//! simulator issue (each with realistic sensors and with the ideal state), and what the
//! reference approach achieved (spec.md §7) for comparison in the messages.

use crate::util::{from, outcome};

fn both(task: &str) -> [String; 2] {
    [task.to_owned(), format!("{task}_ideal")]
}

#[test]
fn fixed_circle() {
    // Reference: settled at 14.4 s, 3.6 % from 20 s.
    for name in &both("fixed_circle") {
        let m = &outcome(name).metrics;
        let settle = m.beta_settling_time.unwrap();
        assert!(settle <= 10.0, "{name}: β settled at {settle} s");
        let late = from(m, 20.0).max.unwrap();
        assert!(late <= 0.01, "{name}: radius error {late} from 20 s");
        let rms = m.radius_error_second_half.unwrap().stats.rms.unwrap();
        assert!(rms <= 0.002, "{name}: RMS {rms} over the second half");
    }
}

/// The mirrored task, with the same targets.
#[test]
fn fixed_circle_clockwise() {
    let m = &outcome("fixed_circle_clockwise").metrics;
    assert!(
        m.beta_settling_time.unwrap() <= 10.0,
        "{:?}",
        m.beta_settling_time
    );
    let late = from(m, 20.0).max.unwrap();
    assert!(late <= 0.01, "radius error {late} from 20 s");
    let rms = m.radius_error_second_half.unwrap().stats.rms.unwrap();
    assert!(rms <= 0.002, "RMS {rms} over the second half");
}

#[test]
fn fixed_circle_from_rest() {
    // Reference: 4.7 % from 30 s, 23 % from 15 s.
    for name in both("fixed_circle_from_rest") {
        let m = &outcome(&name).metrics;
        let late = from(m, 30.0).max.unwrap();
        assert!(late <= 0.01, "{name}: radius error {late} from 30 s");
    }
}

#[test]
fn moving_center() {
    // Reference: RMS 15.4 %, max 22 % from 100 s.
    for name in both("moving_center") {
        let m = &outcome(&name).metrics;
        let w = from(m, 100.0);
        assert!(
            w.rms.unwrap() <= 0.025,
            "{name}: RMS {:?} from 100 s",
            w.rms
        );
        assert!(w.max.unwrap() <= 0.05, "{name}: max {:?} from 100 s", w.max);
    }
}

/// The 1/10 car on a 1 m circle (no target in the issue beyond "about 1 m"): a sustained drift
/// within 1 % of the radius from 30 s on.
#[test]
fn rc10_fixed_circle() {
    let m = &outcome("rc10_fixed_circle").metrics;
    assert!(
        m.beta_settling_time.is_some_and(|t| t <= 20.0),
        "{:?}",
        m.beta_settling_time
    );
    let late = from(m, 30.0).max.unwrap();
    assert!(late <= 0.01, "radius error {late} from 30 s");
}

#[test]
fn varying_interaction() {
    // Reference: 33.2 % after the drop, 21 % from 15 s after it.
    for name in both("varying_interaction") {
        let m = &outcome(&name).metrics;
        let drop = &m.events[0];
        let peak = drop.radius_error.max.unwrap();
        assert!(peak <= 0.27, "{name}: radius error {peak} after the drop");
        let late = drop.radius_error_late.max.unwrap();
        assert!(
            late <= 0.02,
            "{name}: radius error {late} from 15 s after the drop"
        );
    }
}
