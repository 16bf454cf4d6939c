"""drift_rc.bench: a suite run here, through a process pool and on a local Ray gives the same
report, bit for bit."""

from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import pytest

import drift_rc
from drift_rc.bench import SuitePlan, run_suite, run_suite_case

BASE = """\
seed = 3
duration = 2.0
[vehicle]
preset = "fullsize"
[initial]
x = -1.0
y = -11.0
vx = 1.0
[ground]
tire = { kind = "snow" }
[sensors]
kind = "realistic"
[task]
radius = 10.0
center = { kind = "fixed", x = 0.0, y = 0.0 }
"""

SUITE = """\
name = "tiny"
seeds = 2
limits = [{ metric = "sideslip_abs_max", max = 2.0, name = "spin" }]

[[group]]
name = "radii"
scenario = "base.toml"
axes = [{ key = "task.radius", values = [9.0, 11.0] }]

[[group]]
name = "rc10"
seeds = 1
limits = [{ metric = "radius_error.max", max = 1e-9 }]
[group.scenario]
duration = 1.5
vehicle = { preset = "rc10" }
initial = { x = -0.1, y = -1.1, vx = 0.3 }
ground = { tire = { kind = "rc_floor" } }
task = { radius = 1.0, center = { kind = "fixed", x = 0.0, y = 0.0 } }
"""


@pytest.fixture
def suite(tmp_path: Path) -> Path:
    (tmp_path / "base.toml").write_text(BASE)
    path = tmp_path / "suite.toml"
    path.write_text(SUITE)
    return path


def outputs(report: drift_rc.bench.SuiteReport, out: Path) -> dict[str, bytes]:
    report.write(out)
    return {name: (out / name).read_bytes() for name in ["cases.csv", "runs.csv", "summary.json", "overview.svg"]}


def test_a_suite_runs_here_with_the_table_of_drift_bench(suite: Path) -> None:
    plan = SuitePlan(suite)
    assert (plan.name, len(plan)) == ("tiny", 2 * 2 + 1)
    report = run_suite(suite)
    table = report.table()
    assert "radii" in table and "rc10" in table
    # The rc10 group's impossible bound fails, and says so.
    assert not report.passed
    assert "rc10" in report.failures()
    assert plan.run_labels()[1] == "tiny/radii/case 0/seed 4"


def test_a_process_pool_gives_the_same_bits(suite: Path, tmp_path: Path) -> None:
    here = run_suite(suite)
    with ProcessPoolExecutor(max_workers=2) as pool:
        there = run_suite(suite, executor=pool)
    assert there.to_json() == here.to_json()
    assert outputs(there, tmp_path / "a") == outputs(here, tmp_path / "b")


def test_a_local_ray_gives_the_same_bits(suite: Path, tmp_path: Path) -> None:
    ray = pytest.importorskip("ray")  # in requirements-dev.txt: CI runs this test
    ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False)
    try:
        there = run_suite(suite, executor="ray", out=tmp_path / "ray")
    finally:
        ray.shutdown()
    here = run_suite(suite)
    assert there.table() == here.table()
    assert there.to_json() == here.to_json()
    assert outputs(there, tmp_path / "ray") == outputs(here, tmp_path / "here")


def test_the_reduced_ci_suite_plans_as_drift_bench_does(repo_root: Path) -> None:
    plan = SuitePlan(repo_root / "suites" / "ci.toml", groups=["rc10_fixed_circle"])
    texts = plan.run_texts()
    assert len(texts) == len(plan) > 0
    # Each text is a scenario of its own: it loads as `simulate` would load a file.
    assert all("[vehicle]" in t and "seed = " in t for t in texts)


def test_bad_suites_runs_and_executors_are_named(suite: Path, tmp_path: Path) -> None:
    missing = tmp_path / "nope.toml"
    with pytest.raises(drift_rc.ScenarioError, match="nope.toml") as e:
        SuitePlan(missing)
    assert e.value.path == str(missing)
    with pytest.raises(drift_rc.ParameterError, match="no group `wide`") as p:
        SuitePlan(suite, groups=["wide"])
    assert p.value.field == "groups"
    (tmp_path / "base.toml").write_text(BASE.replace("radius = 10.0", "radius = -10.0"))
    with pytest.raises(drift_rc.ScenarioError, match="task.radius") as e:
        SuitePlan(suite)
    assert e.value.path.endswith("base.toml") and e.value.line == 14
    with pytest.raises(drift_rc.ScenarioError, match="run 7"):
        run_suite_case("duration = -1.0", "run 7")
    with pytest.raises(ValueError, match='executor = "spark"'):
        run_suite(tmp_path / "suite.toml", executor="spark")
    plan = SuitePlan(suite, groups=["rc10"])
    with pytest.raises(drift_rc.DriftError, match="1 runs got 0 metrics"):
        plan.score([])
    with pytest.raises(drift_rc.DriftError, match="run 0's metrics not JSON"):
        plan.score(["{"])
