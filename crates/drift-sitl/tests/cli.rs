//! The `drift-sitl` binary's front door: its help and its exit code on a file that does not
//! load (the runs themselves are `drift-hw`'s end-to-end tests).

use std::process::Command;

const BIN: &str = env!("CARGO_BIN_EXE_drift-sitl");

fn repo(path: &str) -> std::path::PathBuf {
    std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../..")
        .join(path)
}

#[test]
fn help_shows_the_example() {
    let out = Command::new(BIN).arg("--help").output().expect("runs");
    assert!(out.status.success());
    let help = String::from_utf8_lossy(&out.stdout);
    assert!(
        help.contains("drift-sitl scenarios/fixed_circle.toml --config config/sitl_car.toml"),
        "{help}"
    );
}

#[test]
fn a_bad_scenario_exits_2_naming_the_file() {
    let dir = tempfile::tempdir().expect("tempdir");
    let bad = dir.path().join("bad.toml");
    std::fs::write(&bad, "duration = -1\n").expect("write");
    let out = Command::new(BIN)
        .arg(&bad)
        .arg("--config")
        .arg(repo("config/sitl_car.toml"))
        .arg("--out")
        .arg(dir.path().join("out"))
        .output()
        .expect("runs");
    assert_eq!(out.status.code(), Some(2));
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(stderr.contains("bad.toml"), "{stderr}");
    assert!(!dir.path().join("out").exists());
}
