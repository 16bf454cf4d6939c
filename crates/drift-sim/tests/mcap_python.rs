//! `log.mcap` read back by an independent reader, the Python `mcap` package, with CRC
//! validation: every message parses as JSON and the counts per topic equal what we wrote.
//!
//! The interpreter is `$DRIFT_PYTHON` (scripts/check.sh points it at the project's venv, which
//! has `requirements-dev.txt` installed), else `python3`. Without the package the test fails,
//! saying how to install it: it is never skipped.

#![allow(
    clippy::unwrap_used,
    reason = "test code: a failed unwrap is a failed test"
)]

use std::collections::BTreeMap;
use std::path::Path;
use std::process::Command;

use drift_io::scenario;
use drift_sim::{metrics, output, runner};

#[test]
fn python_mcap_reads_every_message_we_wrote() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../..");
    let s = scenario::load(&root.join("scenarios/moving_center.toml"))
        .unwrap()
        .with_duration(12.0)
        .unwrap();
    let run = runner::run(&s).unwrap();
    let m = metrics::compute(&run.rows, s.metrics(), &run.events);
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("run");
    let written = output::write_all(&s, &run, &m, &out).unwrap();
    assert_eq!(written["/car/pose"], 1200);

    let python = std::env::var("DRIFT_PYTHON").unwrap_or_else(|_| "python3".into());
    let script = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/read_mcap.py");
    let result = Command::new(&python)
        .arg(&script)
        .arg(out.join("log.mcap"))
        .output()
        .unwrap_or_else(|e| panic!("cannot run {python}: {e}"));
    let stderr = String::from_utf8_lossy(&result.stderr);
    assert!(
        !stderr.contains("No module named 'mcap'"),
        "{python} lacks the `mcap` package: pip install -r requirements-dev.txt (or run scripts/check.sh)"
    );
    assert!(result.status.success(), "read_mcap.py failed: {stderr}");
    let report: serde_json::Value = serde_json::from_slice(&result.stdout).unwrap();
    let read: BTreeMap<String, u64> = serde_json::from_value(report["counts"].clone()).unwrap();
    assert_eq!(read, written, "messages per topic: read back vs written");
    assert_eq!(report["monotonic"], true);
    assert_eq!(report["schemas"]["/car/pose"], "foxglove.PoseInFrame");
    assert_eq!(report["schemas"]["/scene"], "foxglove.SceneUpdate");
    assert_eq!(report["schemas"]["/tf"], "foxglove.FrameTransform");
}
