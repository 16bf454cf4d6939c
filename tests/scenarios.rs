//! Every scenario in `scenarios/` against its golden summary in `tests/golden/<name>.json`.
//!
//! A summary holds the final state and the run's metrics; numbers are compared with a relative
//! tolerance of 1e-6 (plus 1e-9 absolute), because `sin`, `atan2` and friends come from the
//! platform's math library and may differ in the last bits elsewhere. Bit-exactness on one
//! machine is the determinism test's job. Re-mint after an intended change of behaviour with
//! `DRIFT_UPDATE_GOLDEN=1 cargo test --test integration scenarios` and review the diff.
//!
//! What the goldens have caught is listed in TESTING.md.

use serde_json::{Value, json};

use crate::util::{outcome, scenario_names};

fn summary(name: &str) -> Value {
    let o = outcome(name);
    let last = o.run.rows.last().unwrap();
    json!({
        "scenario": name,
        "final_state": { "t": last.t, "x": last.x, "y": last.y, "psi": last.yaw, "vx": last.vx, "vy": last.vy, "yaw_rate": last.yaw_rate },
        "final_command": { "delta": last.steering, "omega": last.wheel_speed },
        "metrics": o.metrics,
    })
}

/// Differences between `got` and `want`, as "path: got vs want" lines.
fn diff(path: &str, got: &Value, want: &Value, out: &mut Vec<String>) {
    match (got, want) {
        (Value::Number(a), Value::Number(b)) => {
            let (a, b) = (a.as_f64().unwrap(), b.as_f64().unwrap());
            if (a - b).abs() > 1e-9 + 1e-6 * b.abs() {
                out.push(format!("{path}: {a} vs golden {b}"));
            }
        }
        (Value::Object(a), Value::Object(b)) => {
            for key in a
                .keys()
                .chain(b.keys())
                .collect::<std::collections::BTreeSet<_>>()
            {
                match (a.get(key), b.get(key)) {
                    (Some(x), Some(y)) => diff(&format!("{path}.{key}"), x, y, out),
                    _ => out.push(format!("{path}.{key}: present on one side only")),
                }
            }
        }
        (Value::Array(a), Value::Array(b)) if a.len() == b.len() => {
            for (i, (x, y)) in a.iter().zip(b).enumerate() {
                diff(&format!("{path}[{i}]"), x, y, out);
            }
        }
        _ if got != want => out.push(format!("{path}: {got} vs golden {want}")),
        _ => {}
    }
}

#[test]
fn every_scenario_matches_its_golden_summary() {
    let golden_dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/golden");
    let update = std::env::var_os("DRIFT_UPDATE_GOLDEN").is_some_and(|v| v == "1");
    let mut failures = Vec::new();
    for name in scenario_names() {
        let got = summary(&name);
        let path = golden_dir.join(format!("{name}.json"));
        if update {
            std::fs::write(&path, serde_json::to_string_pretty(&got).unwrap() + "\n").unwrap();
            continue;
        }
        let Ok(text) = std::fs::read_to_string(&path) else {
            failures.push(format!(
                "{name}: no golden at {} (mint it with DRIFT_UPDATE_GOLDEN=1)",
                path.display()
            ));
            continue;
        };
        let want: Value = serde_json::from_str(&text).unwrap();
        let mut out = Vec::new();
        diff(&name, &got, &want, &mut out);
        failures.extend(out);
    }
    assert!(
        failures.is_empty(),
        "golden summaries differ:\n{}",
        failures.join("\n")
    );
}
