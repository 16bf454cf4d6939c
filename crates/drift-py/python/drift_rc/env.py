"""Gymnasium environments on the Rust simulator (needs gymnasium: `pip install "drift-rc[gym]"`).

Importing this module registers, each with a vector entry point:

- `drift_rc/FixedCircle-v0`: the paper's fixed 10 m circle on snow (`scenarios/fixed_circle_ideal.toml`);
- `drift_rc/MovingCenter-v0`: a centre on a 15 m orbit (`scenarios/moving_center_ideal.toml`);
- `drift_rc/LossOfGrip-v0`: snow to ice at 200 s (`scenarios/varying_interaction_ideal.toml`);
- `drift_rc/FigureEight-v0`: two 10 m circles on snow, a path task (`scenarios/figure_eight.toml`;
  the drift controller itself does not yet hold the passage between the circles, issue 13).

`gymnasium.make(id, mode="residual", ...)` and `gymnasium.make_vec(id, num_envs=N,
vectorization_mode="vector_entry_point")` take the keywords of `DriftEnv`. Any scenario file
(or its TOML text) works too, with a circle or a path task:
`DriftEnv("scenarios/rc10_fixed_circle.toml")`.

One step is one control period of the scenario (10 ms in the shipped ones). The physics is the
simulator's (`drift_sim::env` in Rust): the command goes through the scenario's actuators into
RK4 steps of the bicycle model on the ground's tire under the car; the agent sees the true state
(the scenario's sensors are not used).

- **Action** (float64, shape (2,), in [-1, 1], clipped). `mode="direct"`: steering
  `a[0] * steering_limit` [rad] and wheel speed from `wheel_speed_limits[0]` (a[1] = -1) to
  `wheel_speed_limits[1]` (a[1] = 1) [rad/s]. `mode="residual"`: the drift controller (on the
  true state) commands and `a * residual_scale` is added. Either way the command is clipped to
  the limits. Defaults: the controller's steering range (the car's: 0.55 rad for the full-size
  car), 0 to twice the wheel speed of the task's drift equilibrium, and a quarter of the
  steering limit and an eighth of the wheel-speed range for the residual.
- **Observation** (float64, shape (9,)): forward and left body velocity u, v [m/s], yaw rate r
  [rad/s], sideslip beta [rad], the outward error eps [-], the sine and cosine of the bearing
  of the turn's centre from the heading [-], and the applied steering over `steering_limit` and
  wheel speed over `wheel_speed_limits[1]` [-]. On a circle eps = (d - R)/R (d the distance
  from the task's centre, which may move). On a path eps = -s e / R0: the lateral error e
  (> 0 left of the path) toward the outside of the turn (s = +1 where the path turns left, -1
  where it turns right) over the path's nominal radius R0, and the bearing is that of the
  path's normal toward the turn. The space bounds u and v by +-100 m/s and r by +-100 rad/s
  (far beyond what the tires give), beta by +-pi, eps by -1 (a path's by
  -`max_distance_ratio`) and `max_distance_ratio`, the rest by [-1, 1] (the wheel speed by
  [0, 1]).
- **Reward** in [0, 1]: `max(0, 1 - wrap(beta - beta_ref)^2 - eps^2)`, beta_ref the scenario
  controller's (-3 pi/8 counter-clockwise, mirrored clockwise; on a path scaled by the path's
  sideslip profile).
- **Termination**: a spin-out (|beta| > `spin_out_sideslip`, 1.75 rad, above `spin_out_speed`,
  1 m/s), leaving the area (d > `max_distance_ratio` R, 3 R; on a path |e| >
  (`max_distance_ratio` - 1) R0) or a non-finite state (then the observation is zeros).
  **Truncation** after `max_steps` (default: the scenario's duration).
- **Reset**: the scenario's initial state with its position and heading perturbed by
  `initial_noise` * N(0, 1) [m, rad] (0.1) and its velocities by a tenth of that, from the car's
  own PCG generator: `reset(seed=s)` reseeds it, `reset()` continues it (a first `reset()`
  draws a seed from `np_random`). `options` are not used.
"""

from __future__ import annotations

import os
from typing import Any, Literal

import numpy as np
import numpy.typing as npt

try:
    import gymnasium as gym
    from gymnasium import spaces
    from gymnasium.vector import AutoresetMode, VectorEnv
    from gymnasium.vector.utils import batch_space
except ImportError as e:  # pragma: no cover - the tests install gymnasium
    raise ImportError(
        'drift_rc.env needs gymnasium: pip install "drift-rc[gym]" (or gymnasium>=1.0)'
    ) from e

from ._native import EnvBatch, builtin_scenario

__all__ = ["DriftEnv", "DriftVectorEnv", "ENV_IDS"]

_F64Array = npt.NDArray[np.float64]
_Scenario = str | os.PathLike[str] | None
_Mode = Literal["direct", "residual"]

#: The registered ids and their scenarios (`builtin_scenario` names).
ENV_IDS = {
    "drift_rc/FixedCircle-v0": "fixed_circle",
    "drift_rc/MovingCenter-v0": "moving_center",
    "drift_rc/LossOfGrip-v0": "loss_of_grip",
    "drift_rc/FigureEight-v0": "figure_eight",
}

_ACTION = spaces.Box(-1.0, 1.0, shape=(2,), dtype=np.float64)


def _observation_space(batch: EnvBatch) -> spaces.Box:
    low, high = batch.observation_bounds
    return spaces.Box(np.array(low), np.array(high), dtype=np.float64)


def _scenario(scenario: _Scenario) -> str | os.PathLike[str]:
    return builtin_scenario("fixed_circle") if scenario is None else scenario


def _entropy_seeds(n: int) -> list[int | None]:
    return [int(s) for s in np.random.default_rng().integers(2**63, size=n)]


class DriftEnv(gym.Env[_F64Array, _F64Array]):
    """One car drifting on a scenario's task, a circle or a path (see the module docs).

    `scenario`: a path or TOML text (default the fixed circle); `mode`: "direct" or
    "residual"; `render_mode`: None or "rgb_array" (a 128 x 128 top-down image); the other
    keywords (`max_steps`, `max_distance_ratio`, `spin_out_sideslip`, `spin_out_speed`,
    `initial_noise`, `steering_limit`, `wheel_speed_limits`, `residual_scale`) as documented
    there. Bad values raise `ParameterError` naming the field, bad scenarios `ScenarioError`.
    """

    metadata: dict[str, Any] = {"render_modes": ["rgb_array"], "render_fps": 100}

    def __init__(
        self,
        scenario: _Scenario = None,
        *,
        mode: _Mode = "direct",
        render_mode: Literal["rgb_array"] | None = None,
        **params: Any,
    ) -> None:
        if render_mode not in (None, "rgb_array"):
            raise ValueError(f'render_mode must be None or "rgb_array", got {render_mode!r}')
        self._batch = EnvBatch(_scenario(scenario), 1, mode=mode, **params)
        self.render_mode = render_mode
        self.metadata = {**self.metadata, "render_fps": round(1.0 / self._batch.period)}
        self.observation_space = _observation_space(self._batch)
        self.action_space = _ACTION
        self._obs = np.zeros((1, EnvBatch.observation_size))
        self._reward = np.zeros(1)
        self._terminated = np.zeros(1, dtype=bool)
        self._truncated = np.zeros(1, dtype=bool)
        self._seeded = False

    @property
    def state(self) -> _F64Array:
        """The state [x, y, yaw, vx, vy, yaw_rate] (world frame; a copy)."""
        return self._batch.states()[0]

    @property
    def dt(self) -> float:
        """Time of one step [s]."""
        return self._batch.period

    @property
    def max_steps(self) -> int:
        """Steps of an episode before truncation."""
        return self._batch.max_steps

    @property
    def command_low(self) -> tuple[float, float]:
        """The smallest commands (steering [rad], wheel speed [rad/s])."""
        low = self._batch.command_low
        return (low[0], low[1])

    @property
    def command_high(self) -> tuple[float, float]:
        """The largest commands (steering [rad], wheel speed [rad/s])."""
        high = self._batch.command_high
        return (high[0], high[1])

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[_F64Array, dict[str, Any]]:
        super().reset(seed=seed)
        if seed is None and not self._seeded:
            seed = int(self.np_random.integers(2**63))
        self._seeded = True
        self._batch.reset(self._obs, [seed])
        return self._obs[0].copy(), self._info()

    def step(self, action: npt.ArrayLike) -> tuple[_F64Array, float, bool, bool, dict[str, Any]]:
        actions = np.asarray(action, dtype=np.float64).reshape(1, 2)
        self._batch.step(actions, self._obs, self._reward, self._terminated, self._truncated)
        return (
            self._obs[0].copy(),
            float(self._reward[0]),
            bool(self._terminated[0]),
            bool(self._truncated[0]),
            self._info(),
        )

    def _info(self) -> dict[str, Any]:
        steps = self._batch.steps()[0]
        return {"t": steps * self._batch.period, "steps": steps}

    def render(self) -> npt.NDArray[np.uint8] | None:  # type: ignore[override]
        """A 128 x 128 RGB image, north up, of the square 4 R wide about the task's centre:
        the circle the task has the car drift on in grey (on a path the osculating one at the
        car's projection), the car in red with a dark line along its heading."""
        if self.render_mode != "rgb_array":
            return None
        return _top_down(self.state, self._batch.circles()[0])


def _top_down(state: _F64Array, circle: _F64Array, size: int = 128) -> npt.NDArray[np.uint8]:
    cx, cy, radius = circle
    metres_per_pixel = 4.0 * radius / size
    centres = (np.arange(size) + 0.5 - size / 2) * metres_per_pixel
    east, north = np.meshgrid(centres, centres[::-1])  # row 0 at the top (north)
    image = np.full((size, size, 3), 255, dtype=np.uint8)
    ring = np.abs(np.hypot(east, north) - radius) < metres_per_pixel
    image[ring] = (160, 160, 160)
    x, y, yaw = state[0] - cx, state[1] - cy, state[2]
    car = np.hypot(east - x, north - y) < 3 * metres_per_pixel
    image[car] = (220, 30, 30)
    along = np.linspace(0.0, 6 * metres_per_pixel, 12)
    cols = np.floor((x + along * np.cos(yaw)) / metres_per_pixel + size / 2).astype(int)
    rows = np.floor(size / 2 - (y + along * np.sin(yaw)) / metres_per_pixel).astype(int)
    inside = (rows >= 0) & (rows < size) & (cols >= 0) & (cols < size)
    image[rows[inside], cols[inside]] = (40, 40, 40)
    return image


class DriftVectorEnv(VectorEnv[_F64Array, _F64Array, _F64Array]):
    """`num_envs` cars of `DriftEnv` stepped in one call in Rust without the GIL, on every core.

    Bit for bit N `DriftEnv`s: `reset(seed=s)` seeds car i with s + i (a list gives one seed
    per car), and a car whose episode ended is reset, continuing its generator as
    `DriftEnv.reset()` does, by Gymnasium's `autoreset_mode`:
    - `AutoresetMode.NEXT_STEP` (default): in its next step, whose action is ignored, its
      reward 0 and its flags False; infos are empty.
    - `AutoresetMode.SAME_STEP` (what stable-baselines3 and most PPO code expect): in the step
      that ended the episode, which returns the new episode's first observation; the last one
      is in `infos["final_obs"]` (an object array with a row for each car that ended, None for
      the others; mask `infos["_final_obs"]`), as `SyncVectorEnv` in that mode gives it.
    The results are written into arrays allocated once; `copy=False` returns those arrays
    themselves (overwritten by the next step). The keywords are `DriftEnv`'s (`render_mode`
    excepted).
    """

    metadata: dict[str, Any] = {"autoreset_mode": AutoresetMode.NEXT_STEP, "render_modes": []}

    def __init__(
        self,
        num_envs: int,
        scenario: _Scenario = None,
        *,
        mode: _Mode = "direct",
        copy: bool = True,
        autoreset_mode: AutoresetMode | str = AutoresetMode.NEXT_STEP,
        **params: Any,
    ) -> None:
        autoreset_mode = AutoresetMode(autoreset_mode)
        if autoreset_mode not in (AutoresetMode.NEXT_STEP, AutoresetMode.SAME_STEP):
            raise ValueError(f"autoreset_mode = {autoreset_mode}: expected NEXT_STEP or SAME_STEP")
        self.metadata = {**self.metadata, "autoreset_mode": autoreset_mode}
        self._same_step = autoreset_mode == AutoresetMode.SAME_STEP
        autoreset = "same_step" if self._same_step else "next_step"
        self._batch = EnvBatch(_scenario(scenario), num_envs, mode=mode, autoreset=autoreset, **params)
        self.num_envs = num_envs
        self.copy = copy
        self.single_observation_space = _observation_space(self._batch)
        self.single_action_space = _ACTION
        self.observation_space = batch_space(self.single_observation_space, num_envs)
        self.action_space = batch_space(_ACTION, num_envs)
        self._obs = np.zeros((num_envs, EnvBatch.observation_size))
        self._rewards = np.zeros(num_envs)
        self._terminated = np.zeros(num_envs, dtype=bool)
        self._truncated = np.zeros(num_envs, dtype=bool)
        self._final_obs = np.zeros((num_envs, EnvBatch.observation_size)) if self._same_step else None
        self._seeded = False

    def reset(
        self, *, seed: int | list[int | None] | None = None, options: dict[str, Any] | None = None
    ) -> tuple[_F64Array, dict[str, Any]]:
        if isinstance(seed, int):
            seeds: list[int | None] = [seed + i for i in range(self.num_envs)]
        elif seed is None:
            seeds = [None] * self.num_envs if self._seeded else _entropy_seeds(self.num_envs)
        else:
            seeds = list(seed)
        super().reset(seed=seed if isinstance(seed, int) else None)
        self._seeded = True
        self._batch.reset(self._obs, seeds)
        return self._out(self._obs), {}

    def step(
        self, actions: npt.ArrayLike
    ) -> tuple[_F64Array, _F64Array, npt.NDArray[np.bool_], npt.NDArray[np.bool_], dict[str, Any]]:
        self._batch.step(
            actions, self._obs, self._rewards, self._terminated, self._truncated, self._final_obs
        )
        return (
            self._out(self._obs),
            self._out(self._rewards),
            self._out(self._terminated),
            self._out(self._truncated),
            self._infos(),
        )

    def _infos(self) -> dict[str, Any]:
        """The same-step mode's final observations, in `SyncVectorEnv`'s layout."""
        if self._final_obs is None:
            return {}
        ended = self._terminated | self._truncated
        if not ended.any():
            return {}
        final_obs = np.full(self.num_envs, None, dtype=object)
        for i in np.flatnonzero(ended):
            final_obs[i] = self._final_obs[i].copy()
        return {"final_obs": final_obs, "_final_obs": ended, "final_info": {}, "_final_info": ended.copy()}

    def _out(self, array: npt.NDArray[Any]) -> npt.NDArray[Any]:
        return array.copy() if self.copy else array


for _id, _name in ENV_IDS.items():
    if _id not in gym.registry:
        gym.register(
            id=_id,
            entry_point="drift_rc.env:DriftEnv",
            vector_entry_point="drift_rc.env:DriftVectorEnv",
            kwargs={"scenario": builtin_scenario(_name)},
        )
