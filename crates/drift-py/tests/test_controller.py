"""Controller: construction from presets, dicts and TOML; stepping; telemetry."""

import math

import numpy as np
import pytest

from drift_rc import Controller, ParameterError, Tire, Vehicle, VehicleParams


def test_presets_and_config():
    for preset in ("default", "reference", "paper"):
        c = Controller(preset=preset)
        assert c.period == 0.01
        assert isinstance(c.config, dict)
    assert Controller(preset="reference").config["sideslip"]["beta_ref"] == pytest.approx(
        -3 * math.pi / 8
    )
    with pytest.raises(ParameterError, match="preset"):
        Controller(preset="fast")


def test_config_from_dict_and_toml_agree():
    a = Controller({"outer": {"min_speed": 0.1}, "curvature": {"every": 5}})
    b = Controller('outer.min_speed = 0.1\n[curvature]\nevery = 5\n')
    assert a.config == b.config
    assert a.config["outer"]["min_speed"] == 0.1
    # Keys not given keep the preset's values.
    assert a.config["sideslip"] == Controller().config["sideslip"]
    assert a.config["outer"]["law"] == Controller().config["outer"]["law"]
    c = Controller({"outer": {"min_speed": 0.1}}, preset="reference")
    assert c.config["curvature"]["every"] == Controller(preset="reference").config["curvature"]["every"]


def test_the_task_is_the_tasks_not_the_configs():
    """The radius and direction are set in `task`; as config keys they are rejected."""
    for key, value in (("radius", 5.0), ("direction", "clockwise")):
        for config in ({"outer": {key: value}}, f"outer.{key} = {value!r}\n".replace("'", '"')):
            with pytest.raises(ParameterError, match=f"`outer.{key}`.*`task`") as info:
                Controller(config)
            assert info.value.field == key
    # On a 5 m circle about (1, 2), moving counter-clockwise along it: κ_ref = 1/5.
    on_circle = [6.0, 2.0, 0.0, 0.0, 3.0, 0.0]
    fixed = '{ kind = "fixed", x = 1.0, y = 2.0 }'
    for task in (
        {"radius": 5.0, "center": {"kind": "fixed", "x": 1.0, "y": 2.0}},
        f"radius = 5.0\ncenter = {fixed}\n",
    ):
        _, _, tel = Controller(task=task).step_with_state(0.0, on_circle, telemetry=True)
        assert tel["kappa_ref"] == pytest.approx(0.2) and tel["distance"] == pytest.approx(5.0)
    clockwise = {"radius": 5.0, "direction": "clockwise", "center": {"kind": "fixed", "x": 1.0, "y": 2.0}}
    mirrored = [6.0, 2.0, 0.0, 0.0, -3.0, 0.0]
    _, _, tel = Controller(task=clockwise).step_with_state(0.0, mirrored, telemetry=True)
    assert tel["kappa_ref"] == pytest.approx(-0.2)
    # The default task: R 10 m about the origin.
    _, _, tel = Controller().step_with_state(0.0, [10.0, 0.0, 0.0, 0.0, 3.0, 0.0], telemetry=True)
    assert tel["kappa_ref"] == pytest.approx(0.1)


def test_bad_tasks():
    with pytest.raises(ParameterError, match="`radius`") as info:
        Controller(task={"radius": -1.0, "center": {"kind": "fixed", "x": 0.0, "y": 0.0}})
    assert info.value.field == "radius" and info.value.value == -1.0
    with pytest.raises(ParameterError, match="radiuss"):
        Controller(task={"radiuss": 1.0, "center": {"kind": "fixed", "x": 0.0, "y": 0.0}})
    with pytest.raises(ParameterError, match="task"):
        Controller(task="radius = ")
    with pytest.raises(TypeError, match="task"):
        Controller(task=42)
    with pytest.raises(ParameterError, match="`task.closed` does not apply"):
        Controller(task={"radius": 10.0, "center": {"kind": "fixed", "x": 0.0, "y": 0.0}, "closed": True})


def test_a_figure_eight_task_builds():
    eight = {"kind": "figure_eight", "radius": 10.0, "start": {"x": 0.0, "y": 0.0}}
    Controller(task=eight)
    with pytest.raises(ParameterError, match="`task.start` is missing"):
        Controller(task={"kind": "figure_eight", "radius": 10.0})


def test_bad_config_values():
    with pytest.raises(ParameterError, match="`period`") as info:
        Controller({"period": -0.01})
    assert info.value.field == "period" and info.value.value == -0.01
    with pytest.raises(ParameterError, match="perod"):
        Controller({"perod": 0.01})
    with pytest.raises(ParameterError):
        Controller("period = ")
    with pytest.raises(TypeError):
        Controller(42)


def test_step_before_the_first_pose_is_safe():
    c = Controller()
    assert c.telemetry is None
    assert c.step(0.0) == (0.0, 0.0)
    assert c.telemetry["state_valid"] is False


def test_step_with_observations_and_telemetry():
    c = Controller()
    c.observe_pose(0.0, -1.0, -11.0, 0.0)
    c.observe_yaw_rate(0.0, 0.0)
    steering, wheel_speed = c.step(0.0)
    assert math.isfinite(steering) and math.isfinite(wheel_speed)
    s2, w2, tel = c.step(0.01, telemetry=True)
    assert tel["state_valid"] is True and tel["t"] == 0.01
    assert tel["steering"] == s2 and tel["wheel_speed"] == w2
    assert set(tel["steering_pid"]) == {"p", "i", "d", "output"}
    assert math.isnan(tel["kappa_est"])  # the circle fit needs a full window
    assert c.telemetry == tel or math.isnan(c.telemetry["kappa_est"])


def test_closed_loop_with_the_true_state_drifts():
    """The controller on the true state of the Python-stepped model converges to the drift."""
    car = Vehicle("fullsize")
    snow = Tire.snow()
    c = Controller()
    state = np.array([-1.0, -11.0, 0.0, 1.0, 0.0, 0.0])
    for k in range(3000):  # 30 s
        steering, wheel_speed = c.step_with_state(k * 0.01, state)
        state = car.step(state, steering, wheel_speed, tire=snow, dt=0.01)
    beta = math.atan2(state[4], state[3]) - state[2]
    beta = (beta + math.pi) % (2 * math.pi) - math.pi
    assert beta == pytest.approx(-3 * math.pi / 8, abs=0.05)
    assert math.hypot(state[0], state[1]) == pytest.approx(10.0, rel=0.02)


def test_vehicle_choice():
    Controller(vehicle="fullsize")
    with pytest.raises(ParameterError, match="vehicle"):
        Controller(vehicle="truck")


def test_the_default_preset_steers_within_the_cars_range():
    """As a scenario's controller: the preset car's actuator range, a given range, or the
    preset's own pi/8 where no car's range is known or `config` sets a limit."""

    def limits(**kwargs):
        s = Controller(**kwargs).config["sideslip"]
        return s["steering_min"], s["steering_max"]

    assert limits() == (-0.55, 0.55)
    assert limits(vehicle="rc10") == (-0.42, 0.42)
    assert limits(vehicle="fullsize", steering_range=(-0.3, 0.5)) == (-0.3, 0.5)
    pi_8 = math.pi / 8
    assert limits(vehicle=VehicleParams.fullsize()) == (-pi_8, pi_8)
    assert limits(config={"sideslip": {"steering_max": 0.2}}) == (-pi_8, 0.2)
    assert limits(preset="reference") == (-pi_8, pi_8)
