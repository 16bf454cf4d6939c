"""A Gymnasium-style drifting environment on the Rust vehicle model (gymnasium not required).

The agent commands [steering, wheel_speed] every `dt` seconds; the car is the bicycle model with
Pacejka tires, integrated by RK4 in Rust (`Vehicle.step`). The task is the paper's: hold a
counter-clockwise drift at sideslip `beta_ref` on a circle of `radius` about the origin.

Observation (float64, shape (8,)): the state [x, y, yaw, vx, vy, yaw_rate], then the sideslip
beta [rad] and the relative radius error (d - R)/R [-].

Reward per step: -((beta - beta_ref)^2 + ((d - R)/R)^2). The episode *terminates* when the car is
more than `max_distance_ratio * R` from the centre or the state stops being finite, and is
*truncated* after `max_steps` steps.

If gymnasium is installed, `observation_space` and `action_space` are `gymnasium.spaces.Box`;
otherwise they are None and the bounds are in `action_low` / `action_high`.
"""

from __future__ import annotations

import math
from typing import Any, Literal

import numpy as np
import numpy.typing as npt

from ._native import Tire, Vehicle, VehicleParams

__all__ = ["DriftEnv"]


def _wrap(angle: float) -> float:
    return (angle + math.pi) % (2.0 * math.pi) - math.pi


class DriftEnv:
    """Drift on a circle; `reset(seed=None) -> (obs, info)`,
    `step(action) -> (obs, reward, terminated, truncated, info)`."""

    metadata: dict[str, Any] = {"render_modes": []}

    def __init__(
        self,
        *,
        vehicle: VehicleParams | Literal["fullsize", "rc10"] = "fullsize",
        tire: Tire | Literal["snow", "ice", "rc_floor"] = "snow",
        radius: float = 10.0,
        beta_ref: float = -3.0 * math.pi / 8.0,
        dt: float = 0.01,
        substeps: int = 1,
        max_steps: int = 3000,
        max_distance_ratio: float = 3.0,
        steering_limit: float = math.pi / 8.0,
        wheel_speed_limits: tuple[float, float] = (0.0, 60.0),
        initial_state: npt.ArrayLike | None = None,
        initial_noise: float = 0.1,
    ) -> None:
        self.vehicle = Vehicle(vehicle)
        self.tire: Tire | Literal["snow", "ice", "rc_floor"] = tire
        self.vehicle.check_tire(tire)
        self.radius = float(radius)
        self.beta_ref = float(beta_ref)
        self.dt = float(dt)
        self.substeps = int(substeps)
        self.max_steps = int(max_steps)
        self.max_distance_ratio = float(max_distance_ratio)
        self.action_low = np.array([-steering_limit, wheel_speed_limits[0]], dtype=np.float64)
        self.action_high = np.array([steering_limit, wheel_speed_limits[1]], dtype=np.float64)
        if initial_state is None:
            # The paper's start: (-1, -R - 1) heading +x at 1 m/s.
            initial_state = [-1.0, -self.radius - 1.0, 0.0, 1.0, 0.0, 0.0]
        self.initial_state = np.asarray(initial_state, dtype=np.float64).reshape(6)
        self.initial_noise = float(initial_noise)
        self.observation_space: Any = None
        self.action_space: Any = None
        try:
            from gymnasium import spaces  # type: ignore[import-not-found]
        except ImportError:
            pass
        else:
            self.observation_space = spaces.Box(-np.inf, np.inf, shape=(8,), dtype=np.float64)
            self.action_space = spaces.Box(self.action_low, self.action_high, dtype=np.float64)
        self._rng = np.random.default_rng()
        self._state = self.initial_state.copy()
        self._steps = 0

    @property
    def state(self) -> npt.NDArray[np.float64]:
        """The current state [x, y, yaw, vx, vy, yaw_rate] (a copy)."""
        return self._state.copy()

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[npt.NDArray[np.float64], dict[str, Any]]:
        """Starts an episode at the initial state, its position and heading perturbed by
        `initial_noise` (m, rad; scaled 0.1 for the velocities) from a generator seeded by
        `seed`. `options={"state": [...]}` starts from an exact state instead."""
        if seed is not None:
            self._rng = np.random.default_rng(seed)
        if options and "state" in options:
            self._state = np.asarray(options["state"], dtype=np.float64).reshape(6).copy()
        else:
            scale = np.array([1.0, 1.0, 1.0, 0.1, 0.1, 0.1]) * self.initial_noise
            self._state = self.initial_state + scale * self._rng.standard_normal(6)
        self._steps = 0
        return self._observation(), self._info()

    def step(
        self, action: npt.ArrayLike
    ) -> tuple[npt.NDArray[np.float64], float, bool, bool, dict[str, Any]]:
        """Holds `action` = [steering, wheel_speed] (clipped to the limits) for `dt`."""
        a = np.clip(np.asarray(action, dtype=np.float64).reshape(2), self.action_low, self.action_high)
        self._state = self.vehicle.step(
            self._state, float(a[0]), float(a[1]), tire=self.tire, dt=self.dt, substeps=self.substeps
        )
        self._steps += 1
        obs = self._observation()
        beta, radius_error = obs[6], obs[7]
        finite = bool(np.all(np.isfinite(self._state)))
        reward = -((beta - self.beta_ref) ** 2 + radius_error**2) if finite else -1e3
        terminated = not finite or (1.0 + radius_error) > self.max_distance_ratio
        truncated = not terminated and self._steps >= self.max_steps
        info = self._info()
        info["action"] = a
        return obs, float(reward), bool(terminated), bool(truncated), info

    def _observation(self) -> npt.NDArray[np.float64]:
        x, y, yaw, vx, vy, _ = self._state
        beta = _wrap(math.atan2(vy, vx) - yaw) if (vx or vy) else 0.0
        radius_error = (math.hypot(x, y) - self.radius) / self.radius
        return np.concatenate([self._state, [beta, radius_error]])

    def _info(self) -> dict[str, Any]:
        return {"t": self._steps * self.dt, "steps": self._steps}
