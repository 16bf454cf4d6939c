"""simulate(): the Rust runner from Python, against the Rust goldens."""

import json
import math
import os

import numpy as np
import pytest

import drift_rc
from drift_rc import ParameterError, ScenarioError, simulate

HEADER = (
    "t,x,y,psi,vx,vy,yaw_rate,beta,delta,omega,kappa_est,kappa_ref,"
    "center_x,center_y,radius_ref,beta_ref,fit_center_x,fit_center_y,mu_est,"
    "applied_steering,applied_wheel_speed,lateral_error,path_progress,pose_time,poses"
)


def assert_close(got, want, path="metrics"):
    """The goldens' comparison (tests/scenarios.rs): rel 1e-6 + abs 1e-9; JSON null is NaN."""
    if want is None and isinstance(got, float) and math.isnan(got):
        return
    if isinstance(want, bool) or want is None or isinstance(want, str):
        assert got == want, path
    elif isinstance(want, (int, float)):
        assert isinstance(got, (int, float)), path
        assert abs(got - want) <= 1e-9 + 1e-6 * abs(want), f"{path}: {got} vs golden {want}"
    elif isinstance(want, dict):
        assert isinstance(got, dict) and set(got) == set(want), path
        for key in want:
            assert_close(got[key], want[key], f"{path}.{key}")
    elif isinstance(want, list):
        assert len(got) == len(want), path
        for i, (g, w) in enumerate(zip(got, want)):
            assert_close(g, w, f"{path}[{i}]")
    else:
        raise AssertionError(f"{path}: unexpected golden value {want!r}")


@pytest.fixture(scope="module")
def fixed_circle():
    # A path relative to the repository root, as a user would type it there.
    root = os.path.dirname(os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__)))))
    cwd = os.getcwd()
    os.chdir(root)
    try:
        return simulate("scenarios/fixed_circle.toml")
    finally:
        os.chdir(cwd)


def test_trace_columns_are_trace_csv():
    assert drift_rc.trace_columns() == HEADER.split(",")


def test_simulate_matches_the_rust_golden(fixed_circle, repo_root):
    golden = json.loads((repo_root / "tests/golden/fixed_circle.json").read_text())
    r = fixed_circle
    assert r["name"] == "fixed_circle" and r["seed"] == 1 and r["duration"] == 150.0
    assert list(r["trace"]) == HEADER.split(",")
    assert r["metrics"]["beta_settling_time"] == pytest.approx(
        golden["metrics"]["beta_settling_time"], rel=1e-6
    )
    assert_close(r["metrics"], golden["metrics"])
    tr = r["trace"]
    final = {k: float(tr[k][-1]) for k in ("t", "x", "y", "psi", "vx", "vy", "yaw_rate")}
    assert_close(final, golden["final_state"], "final_state")
    assert_close(
        {"delta": float(tr["delta"][-1]), "omega": float(tr["omega"][-1])},
        golden["final_command"],
        "final_command",
    )


def test_trace_arrays(fixed_circle):
    tr = fixed_circle["trace"]
    n = fixed_circle["metrics"]["rows"]
    for name, column in tr.items():
        assert isinstance(column, np.ndarray), name
        assert column.dtype == np.float64 and column.shape == (n,), name
    assert np.all(np.diff(tr["t"]) > 0)
    assert fixed_circle["events"] == []


def flat_keys(d, prefix=""):
    """The keys of a nested dict, nested ones joined with `_` (`steering_pid_p`)."""
    keys = []
    for k, v in d.items():
        name = f"{prefix}_{k}" if prefix else k
        keys.extend(flat_keys(v, name) if isinstance(v, dict) else [name])
    return keys


def test_telemetry_arrays(fixed_circle):
    tel = fixed_circle["telemetry"]
    tr = fixed_circle["trace"]
    n = fixed_circle["metrics"]["rows"]
    # One array per field of the controller's telemetry dict, in its order.
    _, _, one = drift_rc.Controller().step_with_state(0.0, [0, 0, 0, 1, 0, 0], telemetry=True)
    assert list(tel) == flat_keys(one)
    assert {"steering_pid_p", "wheel_speed_pid_output", "kappa_cmd", "mu_excited"} <= set(tel)
    for name, column in tel.items():
        assert isinstance(column, np.ndarray) and column.shape == (n,), name
        want = bool if isinstance(flat_value(one, name), bool) else np.float64
        assert column.dtype == want, name
    # The same steps as the trace: its commands and references.
    np.testing.assert_array_equal(tel["t"], tr["t"])
    np.testing.assert_array_equal(tel["steering"], tr["delta"])
    np.testing.assert_array_equal(tel["wheel_speed"], tr["omega"])
    np.testing.assert_array_equal(tel["kappa_ref"], tr["kappa_ref"])
    np.testing.assert_array_equal(tel["mu_est"], tr["mu_est"])
    assert tel["state_valid"][-1] and np.all(np.isfinite(tel["steering_pid_output"]))


def flat_value(d, name):
    for k, v in d.items():
        if k == name:
            return v
        if isinstance(v, dict) and name.startswith(k + "_"):
            return flat_value(v, name[len(k) + 1 :])
    raise KeyError(name)


def test_simulate_is_deterministic(repo_root):
    path = repo_root / "scenarios/fixed_circle.toml"
    a = simulate(path, duration=20.0)
    b = simulate(str(path), duration=20.0)
    assert a["trace"].keys() == b["trace"].keys()
    for name in a["trace"]:
        np.testing.assert_array_equal(a["trace"][name], b["trace"][name], err_msg=name)
    assert a["telemetry"].keys() == b["telemetry"].keys()
    for name in a["telemetry"]:
        np.testing.assert_array_equal(a["telemetry"][name], b["telemetry"][name], err_msg=name)
    assert json.dumps(a["metrics"]) == json.dumps(b["metrics"])


def test_actuators_pass_through(repo_root):
    # The scenario runs with the car's realistic actuators; with ideal ones (its table's kind
    # set to "ideal") the command is applied as it is.
    text = (repo_root / "scenarios/fixed_circle.toml").read_text()
    table = '[actuators]\nkind = "realistic"\n'
    assert table in text
    ideal = simulate(text.replace(table, '[actuators]\nkind = "ideal"\n'), duration=40.0)
    tr = ideal["trace"]
    np.testing.assert_array_equal(tr["applied_steering"], tr["delta"])
    np.testing.assert_array_equal(tr["applied_wheel_speed"], tr["omega"])
    s = ideal["metrics"]["smoothness"]
    assert s["from"] == 30.0
    assert s["steering"]["applied"] == s["steering"]["commanded"]
    # Realistic ones lag: nothing is applied in the full-size steering's 0.12 s dead time.
    real = simulate(text, duration=5.0)
    steering = real["trace"]["applied_steering"]
    assert np.all(steering[:12] == 0.0) and np.any(real["trace"]["delta"][:12] != 0.0)
    rate = real["metrics"]["smoothness"]
    assert rate["from"] == 30.0 and rate["steering"]["applied"]["rate_rms"] is None
    with pytest.raises(ScenarioError, match="actuators.steering.rate_limit"):
        simulate(text.replace(table, table + "steering = { rate_limit = -1.0 }\n"))


def test_overrides_and_toml_text(repo_root):
    text = (repo_root / "scenarios/fixed_circle.toml").read_text()
    short = simulate(text, duration=5.0)
    assert short["name"] == "<string>" and short["duration"] == 5.0
    assert short["trace"]["t"].shape == (500,)
    other = simulate(text, duration=5.0, seed=2)
    assert other["seed"] == 2
    assert not np.array_equal(short["trace"]["x"], other["trace"]["x"])  # other noise
    with pytest.raises(ParameterError, match="duration"):
        simulate(text, duration=-1.0)
    with pytest.raises(TypeError):
        simulate(text, 5.0)  # keyword-only


def test_scenario_errors(tmp_path, repo_root):
    with pytest.raises(ScenarioError, match="no_such_file") as info:
        simulate(tmp_path / "no_such_file.toml")
    assert info.value.line is None
    text = (repo_root / "scenarios/fixed_circle.toml").read_text()
    bad = text.replace("radius = 10.0", "radius = -10.0")
    with pytest.raises(ScenarioError, match="radius") as info:
        simulate(bad)
    assert info.value.path == "<string>" and isinstance(info.value.line, int)
    typo = tmp_path / "typo.toml"
    typo.write_text(text.replace("physics_step", "physics_stepp"))
    with pytest.raises(ScenarioError, match="physics_stepp") as info:
        simulate(typo)
    assert info.value.path == str(typo)


def test_scenario_errors_name_the_full_key_path_and_line(repo_root):
    """The loader's messages, as `drift check` prints them (tests/cli.rs checks the same)."""
    text = (repo_root / "scenarios/fixed_circle.toml").read_text()
    for old, new, message in (
        ("vx = 1.0", "vx = nan", "`initial.vx` = NaN: must be finite"),
        ("imu = { rate = 200.0,", "imu = { rate = -5.0,", "`sensors.imu.rate` = -5: must be finite and > 0"),
        ('radius = 10.0', 'radius = "ten"', '`task.radius`: invalid type: string "ten", expected f64'),
    ):
        bad = text.replace(old, new, 1)
        line = next(i for i, l in enumerate(bad.splitlines(), 1) if new in l)
        with pytest.raises(ScenarioError) as info:
            simulate(bad)
        assert str(info.value) == f"<string>:{line}: {message}"
        assert info.value.line == line
