//! End-to-end tests of the `drift` binary: exit codes, error messages and written files.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn drift(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_drift"))
        .args(args)
        .output()
        .unwrap()
}

fn stdout(o: &Output) -> String {
    String::from_utf8_lossy(&o.stdout).into_owned()
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

fn scenarios_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("scenarios")
}

fn fixed_circle() -> String {
    scenarios_dir()
        .join("fixed_circle.toml")
        .to_string_lossy()
        .into_owned()
}

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

#[test]
fn check_accepts_every_shipped_scenario() {
    let mut files: Vec<PathBuf> = std::fs::read_dir(scenarios_dir())
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|e| e == "toml"))
        .collect();
    files.sort();
    assert!(files.len() >= 5, "{files:?}");
    for file in &files {
        let o = drift(&["check", s(file)]);
        assert!(
            o.status.success(),
            "{}: {}{}",
            file.display(),
            stdout(&o),
            stderr(&o)
        );
        assert!(stdout(&o).contains(": ok"));
    }
}

/// A copy of fixed_circle.toml with `from` replaced by `to`, in a temp dir.
fn broken_scenario(dir: &Path, from: &str, to: &str) -> PathBuf {
    let text = std::fs::read_to_string(fixed_circle()).unwrap();
    assert!(text.contains(from), "{from}");
    let path = dir.join("broken.toml");
    std::fs::write(&path, text.replacen(from, to, 1)).unwrap();
    path
}

/// The 1-based line of `needle` in the file.
fn line_of(path: &Path, needle: &str) -> usize {
    std::fs::read_to_string(path)
        .unwrap()
        .lines()
        .position(|l| l.contains(needle))
        .unwrap()
        + 1
}

#[test]
fn invalid_scenarios_exit_2_naming_file_line_and_key_and_write_nothing() {
    let dir = tempfile::tempdir().unwrap();
    let cases = [
        ("vx = 1.0", "vx = 1.0\nvxx = 2.0", "vxx = 2.0", "vxx"),
        (
            "duration = 150.0",
            "duration = -5.0",
            "duration = -5.0",
            "`duration` = -5",
        ),
        (
            "radius = 10.0           # [m]",
            "radius = 0.0",
            "radius = 0.0",
            "`task.radius` = 0",
        ),
        (
            "vx = 1.0",
            "vx = nan",
            "vx = nan",
            "`initial.vx` = NaN: must be finite",
        ),
        (
            "radius = 10.0           # [m]",
            "radius = \"ten\"",
            "radius = \"ten\"",
            "`task.radius`: invalid type: string \"ten\", expected f64",
        ),
        (
            "imu = { rate = 200.0,",
            "imu = { rate = -5.0,",
            "imu = { rate = -5.0,",
            "`sensors.imu.rate` = -5: must be finite and > 0",
        ),
    ];
    for (from, to, line_text, key) in cases {
        let path = broken_scenario(dir.path(), from, to);
        let line = line_of(&path, line_text);
        let expected = format!("{}:{line}:", path.display());
        for cmd in ["check", "run"] {
            let out = dir.path().join("out");
            let o = drift(&[cmd, s(&path), "--out", s(&out)][..if cmd == "run" { 4 } else { 2 }]);
            let err = stderr(&o);
            assert_eq!(o.status.code(), Some(2), "{cmd} {to}: {err}");
            assert!(
                err.contains(&expected),
                "{cmd} {to}: want {expected} in {err}"
            );
            assert!(err.contains(key), "{cmd} {to}: want {key} in {err}");
            assert!(!out.exists(), "{cmd} {to} wrote {}", out.display());
        }
    }
    let missing = dir.path().join("missing.toml");
    let out = dir.path().join("out");
    for args in [
        vec!["check", s(&missing)],
        vec!["run", s(&missing), "--out", s(&out)],
    ] {
        let o = drift(&args);
        assert_eq!(o.status.code(), Some(2), "{args:?}");
        assert!(stderr(&o).contains("missing.toml"), "{}", stderr(&o));
        assert!(!out.exists());
    }
}

#[test]
fn run_writes_the_trace_and_metrics() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("fixed");
    let o = drift(&["run", &fixed_circle(), "--duration", "5", "--out", s(&out)]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(stdout(&o).contains("radius error"), "{}", stdout(&o));
    let trace = std::fs::read_to_string(out.join("trace.csv")).unwrap();
    let header = trace.lines().next().unwrap();
    assert!(
        header.starts_with(
            "t,x,y,psi,vx,vy,yaw_rate,beta,delta,omega,kappa_est,kappa_ref,center_x,center_y,radius_ref"
        ),
        "{header}"
    );
    // 5 s at the controller's 100 Hz, plus the header.
    assert!(trace.lines().count() > 400, "{}", trace.lines().count());
    let metrics: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("metrics.json")).unwrap()).unwrap();
    assert!(metrics["rows"].as_u64().unwrap() > 400);
    // Units: the metrics' in a `units` map, the trace's columns' in trace.schema.json.
    assert_eq!(metrics["units"]["beta_settling_time"], "s");
    assert!(
        metrics["units"]["radius_error"]
            .as_str()
            .unwrap()
            .contains("0.01 = 1 %")
    );
    let schema: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("trace.schema.json")).unwrap())
            .unwrap();
    let columns = schema["columns"].as_array().unwrap();
    let names: Vec<&str> = columns
        .iter()
        .map(|c| c["name"].as_str().unwrap())
        .collect();
    assert_eq!(names.join(","), header);
    assert_eq!(columns[6]["name"], "yaw_rate");
    assert_eq!(columns[6]["unit"], "rad/s");
    // Whatever else the run writes (log.mcap, plots) is complete: nothing empty, no leftovers.
    for entry in std::fs::read_dir(&out).unwrap() {
        let path = entry.unwrap().path();
        let len = std::fs::metadata(&path).unwrap().len();
        assert!(len > 0, "{} is empty", path.display());
    }
    let mcap = out.join("log.mcap");
    if mcap.exists() {
        assert!(std::fs::metadata(&mcap).unwrap().len() > 0);
    }
    let leftovers: Vec<_> = std::fs::read_dir(dir.path())
        .unwrap()
        .map(|e| e.unwrap().file_name())
        .filter(|n| n != "fixed")
        .collect();
    assert!(leftovers.is_empty(), "{leftovers:?}");
}

#[test]
fn equilibria_prints_the_snow_drift() {
    let o = drift(&["equilibria", "--vehicle", "fullsize", "--tire", "snow"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let text = stdout(&o);
    assert!(text.contains("32.277"), "{text}");
    assert!(text.contains("yes") && text.contains("ω [rad/s]"), "{text}");

    let o = drift(&[
        "equilibria",
        "--radius",
        "10",
        "--beta",
        "-1.1781",
        "--json",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let v: serde_json::Value = serde_json::from_str(&stdout(&o)).unwrap();
    let eq = &v["equilibria"][0];
    assert!(
        (eq["wheel_speed"].as_f64().unwrap() - 32.277).abs() < 0.01,
        "{v}"
    );
    assert_eq!(eq["stable"], true);
    assert_eq!(eq["eigenvalues"].as_array().unwrap().len(), 3);

    let o = drift(&["equilibria", "--vehicle", "rc10"]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(stdout(&o).contains("74.87"), "{}", stdout(&o));

    let o = drift(&["equilibria", "--radius", "-1"]);
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr(&o).contains("radius"));
}

#[test]
fn equilibria_writes_the_feedforward_table() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("table.json");
    let o = drift(&[
        "equilibria",
        "--table",
        s(&path),
        "--grips",
        "0.06:0.14:0.04",
        "--curvatures",
        "0.05,0.1,0.2",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let table: drift_model::EquilibriumTable =
        serde_json::from_str(&std::fs::read_to_string(&path).unwrap()).unwrap();
    assert_eq!(table.grip_model(), drift_model::TableGrip::ConstantMu);
    let ff = table.lookup(0.1216, 0.1);
    assert!((ff.wheel_speed - 32.2).abs() < 0.3, "{ff:?}");
    let v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&path).unwrap()).unwrap();
    assert_eq!(v["grips"], serde_json::json!([0.06, 0.1, 0.14]));

    let o = drift(&["equilibria", "--table", s(&path), "--grips", "0.1:x"]);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
}

#[test]
fn sweep_writes_one_row_per_variant_deterministically() {
    let dir = tempfile::tempdir().unwrap();
    let run = |threads: &str, out: &Path| {
        let o = drift(&[
            "sweep",
            &fixed_circle(),
            "--grid",
            "seed=1,2",
            "--duration",
            "5",
            "--threads",
            threads,
            "--out",
            s(out),
        ]);
        assert!(o.status.success(), "{}", stderr(&o));
        assert!(stdout(&o).contains("succeeded"), "{}", stdout(&o));
        assert!(stdout(&o).contains("p90"), "{}", stdout(&o));
        std::fs::read_to_string(out.join("summary.csv")).unwrap()
    };
    let one = run("1", &dir.path().join("a"));
    let lines: Vec<&str> = one.lines().collect();
    assert_eq!(lines.len(), 3, "{one}");
    assert!(
        lines[0].starts_with("variant,seed,success,beta_settling_time,"),
        "{}",
        lines[0]
    );
    assert!(
        lines[1].starts_with("0,1,") && lines[2].starts_with("1,2,"),
        "{one}"
    );
    assert_eq!(one, run("2", &dir.path().join("b")));
}

#[test]
fn sweep_rejects_bad_keys_with_the_loaders_message() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("sweep");
    for (grid, needle) in [
        ("initial.vxx=1.0", "vxx"),
        ("task.radius=-1", "`task.radius` = -1"),
        ("controller.overrides.sideslip.beta_reff=1", "beta_reff"),
    ] {
        let o = drift(&[
            "sweep",
            &fixed_circle(),
            "--grid",
            grid,
            "--duration",
            "5",
            "--out",
            s(&out),
        ]);
        let err = stderr(&o);
        assert_eq!(o.status.code(), Some(2), "{grid}: {err}");
        assert!(
            err.contains("fixed_circle.toml") && err.contains(needle),
            "{err}"
        );
        assert!(!out.exists());
    }
    let o = drift(&["sweep", &fixed_circle(), "--grid", "noequals"]);
    assert_eq!(o.status.code(), Some(2));
}

/// A one-group suite of 2 s runs on the fixed circle (2 radii × 2 seeds) with `limit`.
fn tiny_suite(dir: &Path, limit: &str) -> PathBuf {
    let path = dir.join("tiny.toml");
    let text = format!(
        r#"
name = "tiny"
seeds = 2
[[group]]
name = "circle"
scenario = "{}"
set = {{ duration = 2.0 }}
axes = [{{ name = "R", keys = ["task.radius", "initial.y"], values = [[10.0, -11.0], [12.0, -13.0]] }}]
limits = [{limit}]
"#,
        fixed_circle()
    );
    std::fs::write(&path, text).unwrap();
    path
}

#[test]
fn bench_exits_0_when_every_run_passes_and_1_listing_the_failures() {
    let dir = tempfile::tempdir().unwrap();
    let pass = tiny_suite(
        dir.path(),
        r#"{ metric = "sideslip_abs_max", max = 2.0, unit = "rad" }"#,
    );
    let out = dir.path().join("pass");
    let o = drift(&["bench", s(&pass), "--out", s(&out)]);
    assert_eq!(o.status.code(), Some(0), "{}{}", stdout(&o), stderr(&o));
    let text = stdout(&o);
    assert!(
        text.contains("tiny: 2 cases, 4 runs; passed 4/4 runs"),
        "{text}"
    );
    assert!(!text.contains("FAILED"), "{text}");
    for f in ["cases.csv", "runs.csv", "summary.json", "overview.svg"] {
        assert!(std::fs::metadata(out.join(f)).unwrap().len() > 0, "{f}");
    }

    let fail = tiny_suite(
        dir.path(),
        r#"{ name = "radius", metric = "radius_error.max", max = 1e-9, unit = "%" },
           { metric = "steady.no_such_metric", max = 1.0 }"#,
    );
    let out = dir.path().join("fail");
    let o = drift(&["bench", s(&fail), "--out", s(&out)]);
    assert_eq!(o.status.code(), Some(1), "{}{}", stdout(&o), stderr(&o));
    let text = stdout(&o);
    assert!(
        text.contains("FAILED: 2 of 2 cases (4 of 4 runs)"),
        "{text}"
    );
    assert!(
        text.contains("circle [12.0, -13.0] seeds 1 2: radius "),
        "{text}"
    );
    assert!(
        text.contains("missing: no `no_such_metric` in `steady`"),
        "{text}"
    );
    assert!(
        out.join("summary.json").exists(),
        "the summary is written on failure too"
    );
    let o = drift(&["bench", s(&fail), "--out", s(&out), "--no-fail"]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    assert!(stdout(&o).contains("FAILED") && stdout(&o).contains("--no-fail"));
}

#[test]
fn bench_writes_the_same_files_on_one_thread_and_two() {
    let dir = tempfile::tempdir().unwrap();
    let suite = tiny_suite(dir.path(), r#"{ metric = "radius_error.max", max = 0.2 }"#);
    let files = |threads: &str| {
        let out = dir.path().join(threads);
        let o = drift(&["bench", s(&suite), "--threads", threads, "--out", s(&out)]);
        assert!(o.status.code().is_some_and(|c| c <= 1), "{}", stderr(&o));
        ["cases.csv", "runs.csv", "summary.json", "overview.svg"]
            .map(|f| std::fs::read(out.join(f)).unwrap())
    };
    assert_eq!(files("1"), files("2"));
}

#[test]
fn bench_rejects_bad_suites_with_exit_2_naming_the_file_line_and_key() {
    let dir = tempfile::tempdir().unwrap();
    let good = r#"{ metric = "sideslip_abs_max", max = 2.0 }"#;
    let out = dir.path().join("out");
    for (from, to, needle) in [
        (
            "seeds = 2",
            "seeds = 2\nseedz = 1",
            "tiny.toml:4: unknown field `seedz`",
        ),
        ("\"task.radius\"", "\"task.radiuss\"", "radiuss"),
        (
            "sideslip_abs_max",
            "sideslip_abs_max[",
            "`sideslip_abs_max[`",
        ),
    ] {
        let path = tiny_suite(dir.path(), good);
        let text = std::fs::read_to_string(&path)
            .unwrap()
            .replacen(from, to, 1);
        std::fs::write(&path, text).unwrap();
        let o = drift(&["bench", s(&path), "--out", s(&out)]);
        let err = stderr(&o);
        assert_eq!(o.status.code(), Some(2), "{to}: {err}");
        assert!(
            err.contains(needle) && err.contains("tiny.toml"),
            "{to}: {err}"
        );
        assert!(!out.exists());
    }
    let path = tiny_suite(dir.path(), good);
    let o = drift(&["bench", s(&path), "--group", "nope", "--out", s(&out)]);
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr(&o).contains("no group `nope`") && stderr(&o).contains("circle"));
    let o = drift(&["bench", s(&dir.path().join("missing.toml"))]);
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr(&o).contains("missing.toml"));
}

/// `drift bench --help` points to the suite format and says what the exit codes are; its
/// examples run in `examples`.
#[test]
fn bench_help_names_the_format_and_the_exit_codes() {
    let o = drift(&["bench", "--help"]);
    assert!(o.status.success());
    let help = stdout(&o);
    for needle in ["suites/README.md", "Exit code", "--no-fail", "metrics.json"] {
        assert!(help.contains(needle), "{needle} in\n{help}");
    }
}

#[test]
fn every_subcommand_has_help_with_an_example() {
    for cmd in ["run", "check", "equilibria", "sweep", "bench"] {
        let o = drift(&[cmd, "--help"]);
        assert!(o.status.success(), "{cmd}: {}", stderr(&o));
        assert!(stdout(&o).contains("Example"), "{cmd}:\n{}", stdout(&o));
    }
    let o = drift(&["--help"]);
    assert!(o.status.success());
    for cmd in ["run", "check", "equilibria", "sweep", "bench"] {
        assert!(stdout(&o).contains(cmd));
    }
}

#[test]
fn identify_writes_a_block_a_scenario_accepts_and_refuses_a_bad_log_writing_nothing() {
    let dir = tempfile::tempdir().unwrap();
    let run_dir = dir.path().join("excite");
    let excite = scenarios_dir().join("rc10_excite.toml");
    let o = drift(&["run", s(&excite), "--out", s(&run_dir), "--duration", "60"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let block = dir.path().join("car.toml");
    let log = run_dir.join("log.mcap");
    let plot = dir.path().join("predicted.svg");
    let o = drift(&[
        "identify",
        s(&log),
        "--vehicle",
        "rc10",
        "--out",
        s(&block),
        "--plot",
        s(&plot),
    ]);
    assert!(o.status.success(), "{}{}", stdout(&o), stderr(&o));
    let out = stdout(&o);
    assert!(
        out.contains("95 % interval") && out.contains("windows") && out.contains("wrote "),
        "{out}"
    );
    assert!(out.contains("motion capture: 0 of "), "{out}");
    // The spread over two placements of the windows, beside the intervals and in the block.
    assert!(
        out.contains("placement spread: over the windows fitted at 2 placements"),
        "{out}"
    );
    let written = std::fs::read_to_string(&block).unwrap();
    assert!(
        written.contains("# spread over 2 window placements: b "),
        "{written}"
    );
    // Four windows, each its logged and predicted trajectory.
    let svg = std::fs::read_to_string(&plot).unwrap();
    for caption in ["worst: ", "90th percentile: ", "median: ", "best: "] {
        assert!(svg.contains(caption), "{caption} missing from the plot");
    }
    let legends = (svg.split('>')).filter(|text| text.trim_start().starts_with("predicted"));
    assert_eq!(legends.count(), 4, "one legend entry per panel");
    // The block takes the place of an rc10 scenario's [vehicle] and [ground] as it is.
    let rc10 = std::fs::read_to_string(scenarios_dir().join("rc10_fixed_circle.toml")).unwrap();
    let (vehicle, ground) = (
        "[vehicle]\npreset = \"rc10\"\n",
        "[ground]\ntire = { kind = \"rc_floor\" }\n",
    );
    assert!(rc10.contains(vehicle) && rc10.contains(ground));
    let identified = format!(
        "{}\n{}",
        rc10.replace(vehicle, "").replace(ground, ""),
        std::fs::read_to_string(&block).unwrap()
    );
    let scenario = dir.path().join("identified.toml");
    std::fs::write(&scenario, identified).unwrap();
    let o = drift(&["check", s(&scenario)]);
    assert!(o.status.success(), "{}{}", stdout(&o), stderr(&o));

    // A file that is not a log: exit 2 naming it, no block written.
    let bad = dir.path().join("bad.mcap");
    std::fs::write(&bad, "not a log").unwrap();
    let refused = dir.path().join("refused.toml");
    let unplotted = dir.path().join("refused.svg");
    let o = drift(&[
        "identify",
        s(&log),
        s(&bad),
        "--out",
        s(&refused),
        "--plot",
        s(&unplotted),
    ]);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(stderr(&o).contains("bad.mcap"), "{}", stderr(&o));
    assert!(!refused.exists() && !unplotted.exists());
    // A log too short to identify: the same.
    let o = drift(&[
        "run",
        s(&excite),
        "--out",
        s(&dir.path().join("short")),
        "--duration",
        "3",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let short = dir.path().join("short").join("log.mcap");
    let o = drift(&["identify", s(&short), "--out", s(&refused)]);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(
        stderr(&o).contains("too short") && stderr(&o).contains("log.mcap"),
        "{}",
        stderr(&o)
    );
    assert!(!refused.exists());
}

/// A reader that stops reading (`drift … | head -1`) ends the command quietly: no panic, exit 0.
#[test]
fn a_closed_stdout_ends_the_command_without_a_panic() {
    let mut child = Command::new(env!("CARGO_BIN_EXE_drift"))
        .args(["equilibria", "--radius", "10"])
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    drop(child.stdout.take()); // the reader goes before the first line is written
    let o = child.wait_with_output().unwrap();
    assert!(!stderr(&o).contains("panicked"), "{}", stderr(&o));
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
}
