"""drift_rc.env.DriftEnv: the Gymnasium-style API without gymnasium."""

import math

import numpy as np
import pytest

from drift_rc import Controller, ParameterError
from drift_rc.env import DriftEnv


def test_reset_and_step_shapes():
    env = DriftEnv()
    obs, info = env.reset(seed=3)
    assert obs.shape == (8,) and obs.dtype == np.float64
    assert info["steps"] == 0
    obs, reward, terminated, truncated, info = env.step([0.1, 20.0])
    assert obs.shape == (8,) and isinstance(reward, float)
    assert terminated is False and truncated is False
    assert info["steps"] == 1 and info["t"] == pytest.approx(0.01)


def test_reset_is_seeded():
    env = DriftEnv()
    a, _ = env.reset(seed=7)
    b, _ = env.reset(seed=7)
    c, _ = env.reset(seed=8)
    assert np.array_equal(a, b) and not np.array_equal(a, c)
    exact, _ = env.reset(options={"state": [1, 2, 3, 4, 5, 6]})
    assert np.array_equal(exact[:6], [1, 2, 3, 4, 5, 6])


def test_actions_are_clipped():
    env = DriftEnv()
    env.reset(seed=0)
    *_, info = env.step([10.0, -5.0])
    assert np.array_equal(info["action"], [math.pi / 8, 0.0])


def test_truncation_and_termination():
    env = DriftEnv(max_steps=5)
    env.reset(seed=0)
    flags = [env.step([0.0, 10.0])[3] for _ in range(5)]
    assert flags == [False] * 4 + [True]
    far = DriftEnv(max_distance_ratio=1.5)
    far.reset(options={"state": [20.0, 0.0, 0.0, 0.0, 0.0, 0.0]})
    _, _, terminated, truncated, _ = far.step([0.0, 0.0])
    assert terminated and not truncated


def test_the_controller_solves_the_task():
    env = DriftEnv(max_steps=4000)
    obs, _ = env.reset(seed=1)
    ctl = Controller()
    rewards = []
    for k in range(4000):
        action = ctl.step_with_state(k * env.dt, env.state)
        obs, reward, terminated, truncated, _ = env.step(action)
        rewards.append(reward)
        assert not terminated
    assert truncated
    assert np.mean(rewards[-500:]) > -1e-3  # beta and radius on target at the end
    assert obs[6] == pytest.approx(-3 * math.pi / 8, abs=0.03)


def test_bad_tire_is_rejected():
    with pytest.raises(ParameterError):
        DriftEnv(tire="gravel")
