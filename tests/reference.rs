//! The `reference` preset (the authors' notebook controller) against what spec.md §7 reports
//! for it, reproduced independently, on the same tasks with the ideal state: our regression
//! anchor. Every number must be within 10 % (relative).
//!
//! One number is not compared: the β settling time of the moving-centre task (we measure
//! 17.7 s, the reference 26.2 s). The authors started their L1 block at an arbitrary state; ours
//! starts bumpless, as the spec asks, which shortens that transient.

use std::path::Path;

use drift::io::scenario;
use drift::sim::metrics::{self, ErrorStats, Metrics};
use drift::sim::runner;

fn run(name: &str) -> Metrics {
    let path = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("scenarios")
        .join(format!("{name}.toml"));
    let s = scenario::load(&path).unwrap();
    let run = runner::run(&s).unwrap();
    metrics::compute(&run.rows, s.metrics(), &run.events)
}

#[track_caller]
fn close(what: &str, got: f64, reference: f64) {
    let rel = (got - reference).abs() / reference.abs();
    assert!(
        rel <= 0.10,
        "{what}: {got} vs the reference's {reference} ({:.1} % off)",
        rel * 100.0
    );
}

/// For a reference value printed to one significant digit ("0.1 %"), which stands for anything
/// within half its last digit: within that half step or 10 %, whichever is wider.
#[track_caller]
fn close_printed(what: &str, got: f64, reference: f64, printed_step: f64) {
    let tolerance = (0.10 * reference).max(0.5 * printed_step);
    assert!(
        (got - reference).abs() <= tolerance,
        "{what}: {got} vs the reference's {reference}"
    );
}

/// The radius-error statistics from `t` on.
fn from(m: &Metrics, t: f64) -> ErrorStats {
    m.radius_error_from
        .iter()
        .find(|w| (w.from - t).abs() < 1e-9)
        .unwrap()
        .stats
}

#[test]
fn fixed_circle() {
    let m = run("reference_fixed_circle");
    close("β settling [s]", m.beta_settling_time.unwrap(), 14.4);
    close("max radius error", m.radius_error.max.unwrap(), 0.125);
    close(
        "radius error after 15 s",
        from(&m, 15.0).max.unwrap(),
        0.042,
    );
    close(
        "steady RMS",
        m.radius_error_second_half.unwrap().stats.rms.unwrap(),
        0.0005,
    );
}

#[test]
fn fixed_circle_from_rest() {
    let m = run("reference_fixed_circle_from_rest");
    close("β settling [s]", m.beta_settling_time.unwrap(), 22.6);
    close("max radius error", m.radius_error.max.unwrap(), 0.508);
    close(
        "radius error after 15 s",
        from(&m, 15.0).max.unwrap(),
        0.233,
    );
    // The reference prints "0.1 %".
    close_printed(
        "steady RMS",
        m.radius_error_second_half.unwrap().stats.rms.unwrap(),
        0.001,
        0.001,
    );
}

#[test]
fn moving_center_jumping() {
    let m = run("reference_moving_center_jumping");
    close("max radius error", m.radius_error.max.unwrap(), 0.421);
    close(
        "radius error from 100 s",
        from(&m, 100.0).max.unwrap(),
        0.286,
    );
    close("RMS from 100 s", from(&m, 100.0).rms.unwrap(), 0.157);
}

#[test]
fn varying_interaction() {
    let m = run("reference_varying_interaction");
    let drop = &m.events[0];
    close(
        "max radius error after the drop",
        drop.radius_error.max.unwrap(),
        0.332,
    );
    close(
        "re-settling after the drop [s]",
        drop.beta_settling_time.unwrap(),
        8.3,
    );
    close(
        "steady RMS on ice (from 300 s)",
        from(&m, 300.0).rms.unwrap(),
        0.0015,
    );
}
