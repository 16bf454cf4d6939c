"""identify(): drift identify's fit on a trace of NumPy arrays."""

from pathlib import Path

import numpy as np
import pytest

import drift_rc
from drift_rc import DriftError, ParameterError, identify, simulate

RC10_FLOOR = {"b": 6.0, "c": 2.0, "d": 0.4, "yaw_inertia": drift_rc.VehicleParams.rc10().yaw_inertia}


@pytest.fixture(scope="module")
def excitation():
    """A minute of the rc10 excitation manoeuvre (realistic sensors and actuators), seed 1."""
    scenario = Path(__file__).resolve().parents[3] / "scenarios" / "rc10_excite.toml"
    return simulate(scenario, duration=60.0)["trace"]


def test_a_minute_of_excitation_identifies_the_floor_tire(excitation):
    fit = identify(excitation, vehicle="rc10", tire="rc_floor", actuators="rc10")
    for name, truth in RC10_FLOOR.items():
        e = fit["estimates"][name]
        assert e["excited"], (name, e)
        assert abs(e["value"] / truth - 1.0) < 0.10, (name, e["value"], truth)
        lo, hi = e["interval"]
        assert lo < e["value"] < hi
        assert e["log_sd"] >= e["fisher_log_sd"] > 0.0
    assert fit["tire"] == drift_rc.Tire.pacejka(
        fit["estimates"]["b"]["value"], fit["estimates"]["c"]["value"], fit["estimates"]["d"]["value"]
    )
    assert fit["vehicle"].yaw_inertia == fit["estimates"]["yaw_inertia"]["value"]
    assert fit["vehicle"].mass == drift_rc.VehicleParams.rc10().mass
    assert (fit["rows"], fit["missing_rows"], fit["long_gaps"]) == (6000, 0, 0)
    n = len(fit["windows"]["start"])
    assert n >= 50
    assert fit["windows"]["position_rms"].shape == (n,)
    # The same trace gives the same bits.
    again = identify(excitation, vehicle="rc10", tire="rc_floor", actuators="rc10")
    assert again["estimates"] == fit["estimates"]


def test_without_the_applied_input_the_commands_go_through_the_actuators(excitation):
    commanded = {k: v for k, v in excitation.items() if not k.startswith("applied_")}
    fit = identify(commanded, vehicle="rc10", actuators="rc10")
    assert abs(fit["estimates"]["b"]["value"] / 6.0 - 1.0) < 0.10
    # Through ideal actuators the model gets the raw commands: another fit.
    ideal = identify(commanded, vehicle="rc10")
    assert ideal["estimates"]["b"]["value"] != fit["estimates"]["b"]["value"]


def test_lost_rows_are_spanned_and_counted(excitation):
    keep = np.ones(len(excitation["t"]), dtype=bool)
    keep[1::10] = False
    gappy = {k: v[keep] for k, v in excitation.items()}
    fit = identify(gappy, vehicle="rc10", actuators="rc10")
    assert fit["missing_rows"] == 600
    assert abs(fit["estimates"]["b"]["value"] / 6.0 - 1.0) < 0.10


def test_bad_traces_and_settings_raise_naming_what(excitation):
    without_x = {k: v for k, v in excitation.items() if k != "x"}
    with pytest.raises(ParameterError, match="missing field `x`") as info:
        identify(without_x)
    assert info.value.field == "trace"
    short = {k: v[:500] for k, v in excitation.items()}
    with pytest.raises(DriftError, match="too short"):
        identify(short)
    ragged = dict(excitation, y=excitation["y"][:-1])
    with pytest.raises(ValueError, match="`y` has 5999 values"):
        identify(ragged)
    with pytest.raises(ParameterError, match="window") as info:
        identify(excitation, window=-1.0)
    assert (info.value.field, info.value.value) == ("window", -1.0)
    with pytest.raises(ParameterError, match="Pacejka") as info:
        identify(excitation, tire=drift_rc.Tire.constant(0.5))
    assert info.value.field == "tire"
    with pytest.raises(ParameterError) as info:
        identify(excitation, actuators="servo")
    assert info.value.field == "actuators"
    with pytest.raises(ParameterError) as info:
        identify(excitation, vehicle="truck")
    assert info.value.field == "vehicle"


def test_the_fit_reports_how_much_it_depends_on_where_the_windows_fall(excitation):
    fit = identify(excitation, vehicle="rc10", actuators="rc10", placements=3)
    placements = fit["placements"]
    assert [p["shift"] for p in placements] == pytest.approx([0.0, 1 / 3, 2 / 3])
    assert placements[0]["values"] == {n: e["value"] for n, e in fit["estimates"].items()}
    for name, e in fit["estimates"].items():
        logs = [np.log(p["values"][name]) for p in placements]
        assert e["placement_spread"] == pytest.approx(max(logs) - min(logs), rel=1e-12)
        assert e["placement_spread"] > 0.0
        assert e["placement_dependent"] == (e["placement_spread"] > 1.96 * e["log_sd"])
    assert all(p["error"] is None and p["windows"] >= 50 for p in placements)
    # One placement fits once; an offset moves the windows, and so the estimate.
    once = identify(excitation, vehicle="rc10", actuators="rc10", placements=1)
    assert len(once["placements"]) == 1
    assert all(e["placement_spread"] == 0.0 for e in once["estimates"].values())
    assert once["estimates"]["b"]["value"] == fit["estimates"]["b"]["value"]
    moved = identify(excitation, vehicle="rc10", actuators="rc10", placements=1, window_offset=37)
    assert moved["estimates"]["b"]["value"] != once["estimates"]["b"]["value"]
    with pytest.raises(ParameterError) as info:
        identify(excitation, placements=0)
    assert info.value.field == "placements"
