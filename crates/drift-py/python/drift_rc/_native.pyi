"""Type stubs of the Rust extension module `drift_rc._native` (see `crates/drift-py/src`).

Units are SI. A state is [x, y, yaw, vx, vy, yaw_rate] (world-frame velocities); an input row is
[steering, wheel_speed].
"""

import os
from collections.abc import Sequence
from pathlib import Path
from typing import Any, ClassVar, Literal, TypedDict, final, overload

import numpy as np
import numpy.typing as npt

__all__ = [
    "Controller",
    "DriftError",
    "EnvBatch",
    "ParameterError",
    "ScenarioError",
    "SuitePlan",
    "SuiteReport",
    "Tire",
    "Vehicle",
    "VehicleParams",
    "__version__",
    "builtin_scenario",
    "drift_equilibria",
    "identify",
    "run_suite_case",
    "simulate",
    "trace_columns",
]

__version__: str

_F64Array = npt.NDArray[np.float64]
_State = Sequence[float] | npt.NDArray[np.floating[Any]]
_TireLike = Tire | Literal["snow", "ice", "rc_floor"]
_VehicleLike = VehicleParams | Literal["fullsize", "rc10"] | dict[str, float]

class DriftError(Exception):
    """Base class of every error raised by drift_rc's Rust code."""

class ParameterError(DriftError):
    """A parameter is non-finite or out of range; `field` names it and `value` holds it."""

    field: str | None
    value: float | None

class ScenarioError(DriftError):
    """A scenario failed to load; `path` and `line` (or None) say where."""

    path: str
    line: int | None

@final
class VehicleParams:
    """Physical parameters of the bicycle model, SI units (a frozen value)."""

    def __new__(
        cls,
        *,
        mass: float,
        yaw_inertia: float,
        lf: float,
        lr: float,
        wheel_radius_front: float,
        wheel_radius_rear: float,
        cg_height: float,
        gravity: float,
        slip_speed_floor: float = 0.1,
    ) -> VehicleParams: ...
    @staticmethod
    def fullsize() -> VehicleParams: ...
    @staticmethod
    def rc10() -> VehicleParams: ...
    @staticmethod
    def rc5() -> VehicleParams: ...
    @staticmethod
    def from_dict(params: dict[str, float]) -> VehicleParams: ...
    def to_dict(self) -> dict[str, float]: ...
    @property
    def mass(self) -> float: ...
    @property
    def yaw_inertia(self) -> float: ...
    @property
    def lf(self) -> float: ...
    @property
    def lr(self) -> float: ...
    @property
    def wheel_radius_front(self) -> float: ...
    @property
    def wheel_radius_rear(self) -> float: ...
    @property
    def cg_height(self) -> float: ...
    @property
    def gravity(self) -> float: ...
    @property
    def slip_speed_floor(self) -> float: ...
    @property
    def wheelbase(self) -> float: ...
    def __eq__(self, other: object, /) -> bool: ...

@final
class Tire:
    """A tire-ground friction model (a frozen value): the Pacejka magic formula or constant mu."""

    @staticmethod
    def snow() -> Tire: ...
    @staticmethod
    def ice() -> Tire: ...
    @staticmethod
    def rc_floor() -> Tire: ...
    @staticmethod
    def asphalt() -> Tire: ...
    @staticmethod
    def pacejka(b: float, c: float, d: float) -> Tire: ...
    @staticmethod
    def constant(mu: float) -> Tire: ...
    @staticmethod
    def from_dict(tire: dict[str, Any]) -> Tire: ...
    def to_dict(self) -> dict[str, Any]: ...
    @property
    def peak(self) -> float: ...
    def coefficient(self, slip: float) -> float: ...
    def __eq__(self, other: object, /) -> bool: ...

@final
class Vehicle:
    """The bicycle model of one car."""

    def __new__(cls, params: _VehicleLike | None = None) -> Vehicle: ...
    @property
    def params(self) -> VehicleParams: ...
    def check_tire(self, tire: _TireLike) -> None: ...
    def derivative(
        self, state: _State, steering: float, wheel_speed: float, *, tire: _TireLike
    ) -> _F64Array: ...
    def step(
        self,
        state: _State,
        steering: float,
        wheel_speed: float,
        *,
        tire: _TireLike,
        dt: float,
        substeps: int = 1,
    ) -> _F64Array: ...
    def derivative_batch(
        self, states: npt.ArrayLike, inputs: npt.ArrayLike, *, tire: _TireLike
    ) -> _F64Array: ...
    def step_batch(
        self,
        states: npt.ArrayLike,
        inputs: npt.ArrayLike,
        *,
        tire: _TireLike,
        dt: float,
        substeps: int = 1,
    ) -> _F64Array: ...
    def drift_equilibria(
        self, radius: float, sideslip: float, *, tire: _TireLike
    ) -> list[dict[str, Any]]: ...

@final
class Controller:
    """The hierarchical drift controller. The default preset steers within the car's
    `steering_range` (min, max) [rad] (default: the preset car's actuator range when `vehicle`
    is a preset name or None), unless `config` sets `sideslip.steering_min`/`steering_max`."""

    def __new__(
        cls,
        config: dict[str, Any] | str | None = None,
        *,
        preset: Literal["default", "reference", "paper"] = "default",
        vehicle: _VehicleLike | None = None,
        task: dict[str, Any] | str | None = None,
        steering_range: tuple[float, float] | None = None,
    ) -> Controller: ...
    @property
    def config(self) -> dict[str, Any]: ...
    @property
    def period(self) -> float: ...
    @property
    def telemetry(self) -> dict[str, Any] | None: ...
    def observe_pose(self, t: float, x: float, y: float, yaw: float) -> None: ...
    def observe_yaw_rate(self, t: float, yaw_rate: float) -> None: ...
    @overload
    def step(
        self,
        t: float,
        *,
        telemetry: Literal[False] = False,
    ) -> tuple[float, float]: ...
    @overload
    def step(
        self,
        t: float,
        *,
        telemetry: Literal[True],
    ) -> tuple[float, float, dict[str, Any]]: ...
    @overload
    def step_with_state(
        self,
        t: float,
        state: _State,
        *,
        telemetry: Literal[False] = False,
    ) -> tuple[float, float]: ...
    @overload
    def step_with_state(
        self,
        t: float,
        state: _State,
        *,
        telemetry: Literal[True],
    ) -> tuple[float, float, dict[str, Any]]: ...

def drift_equilibria(
    radius: float,
    sideslip: float,
    *,
    tire: _TireLike,
    vehicle: _VehicleLike | None = None,
) -> list[dict[str, Any]]: ...
class _Simulation(TypedDict):
    """What `simulate` returns."""

    name: str
    seed: int
    duration: float
    trace: dict[str, _F64Array]
    """One float64 array per `trace.csv` column (`trace_columns()`), one value per control step."""
    telemetry: dict[str, _F64Array | npt.NDArray[np.bool_]]
    """One array per field of the controller's telemetry (as `Controller.telemetry`, nested
    fields joined with `_`: `steering_pid_p`), one value per control step; float64, bool for
    `state_valid` and `mu_excited`."""
    metrics: dict[str, Any]
    events: list[float]

def simulate(
    scenario: str | os.PathLike[str],
    *,
    seed: int | None = None,
    duration: float | None = None,
) -> _Simulation: ...
def trace_columns() -> list[str]: ...

class _Estimate(TypedDict):
    """One fitted parameter of `identify` (B, C, D [-]; I_z [kg m^2])."""

    value: float
    prior: float
    log_sd: float
    """Standard deviation of ln(value) from the spread of the windows' scores [-]."""
    fisher_log_sd: float
    """The same from the Gauss-Newton Hessian alone [-] (smaller; the excitation test's)."""
    interval: tuple[float, float]
    """95 % interval, exp(ln value +- 1.96 log_sd)."""
    excited: bool
    sd_ratio: float
    at_bound: bool
    placement_spread: float
    """The largest less the smallest ln(value) over the window placements fitted [-]."""
    placement_dependent: bool
    """The placement spread is wider than the interval's half-width (1.96 log_sd)."""

class _Placement(TypedDict):
    """The fit with the windows at one placement."""

    shift: float
    """How far its windows lie from the first placement's, in windows [-]."""
    values: dict[Literal["b", "c", "d", "yaw_inertia"], float] | None
    """Its estimates, or None if it could not be fitted."""
    windows: int | None
    error: str | None
    """Why it could not be fitted, or None."""

class _Windows(TypedDict):
    start: _F64Array
    """Each window's start [s]."""
    position_rms: _F64Array
    """Its RMS position error [m]."""
    yaw_rms: _F64Array
    """Its RMS yaw error [rad]."""

class _Identification(TypedDict):
    """What `identify` returns."""

    vehicle: VehicleParams
    tire: Tire
    estimates: dict[Literal["b", "c", "d", "yaw_inertia"], _Estimate]
    placements: list[_Placement]
    """The reported placement first (its values are `estimates`)."""
    position_rms: float
    yaw_rms: float
    iterations: int
    objective: float
    """The residuals' negative log-likelihood, each channel's noise profiled out, plus the
    priors' penalties [-]: lower is a better fit of the same windows."""
    rows: int
    missing_rows: int
    long_gaps: int
    frames_expected: int | None
    """Motion-capture frames the trace's span should hold (None without `pose_time`)."""
    frames_lost: int | None
    """Frames that never reached the filter."""
    rows_predicted: int | None
    """Rows predicted across a lost frame: left out of the residuals."""
    windows: _Windows

def identify(
    trace: dict[str, _F64Array],
    *,
    vehicle: _VehicleLike | None = None,
    tire: _TireLike | None = None,
    actuators: Literal["ideal", "fullsize", "rc10", "rc5"] = "ideal",
    window: float = 1.0,
    max_gap: float = 0.1,
    placements: int = 2,
    window_offset: int = 0,
) -> _Identification: ...

def builtin_scenario(
    name: Literal["fixed_circle", "moving_center", "loss_of_grip", "figure_eight"],
) -> str: ...
@final
class EnvBatch:
    """N episodes of a scenario's task, a circle or a path (`drift_rc.env` documents the rules),
    stepped in one call without the GIL; `reset` and `step` write into the caller's arrays."""

    observation_size: ClassVar[int]
    def __new__(
        cls,
        scenario: str | os.PathLike[str],
        num_envs: int,
        *,
        mode: Literal["direct", "residual"] = "direct",
        max_steps: int | None = None,
        max_distance_ratio: float = 3.0,
        spin_out_sideslip: float = 1.75,
        spin_out_speed: float = 1.0,
        initial_noise: float = 0.1,
        steering_limit: float | None = None,
        wheel_speed_limits: tuple[float, float] | None = None,
        residual_scale: tuple[float, float] | None = None,
        autoreset: bool | Literal["next_step", "same_step"] | None = None,
    ) -> EnvBatch: ...
    @property
    def num_envs(self) -> int: ...
    @property
    def command_low(self) -> list[float]: ...
    @property
    def command_high(self) -> list[float]: ...
    @property
    def residual_scale(self) -> list[float]: ...
    @property
    def max_steps(self) -> int: ...
    @property
    def observation_bounds(self) -> tuple[list[float], list[float]]: ...
    @property
    def period(self) -> float: ...
    def reset(self, obs: _F64Array, seeds: Sequence[int | None] | None = None) -> None: ...
    def step(
        self,
        actions: npt.ArrayLike,
        obs: _F64Array,
        rewards: _F64Array,
        terminated: npt.NDArray[np.bool_],
        truncated: npt.NDArray[np.bool_],
        final_obs: _F64Array | None = None,
    ) -> None: ...
    def states(self) -> _F64Array: ...
    def circles(self) -> _F64Array: ...
    def steps(self) -> list[int]: ...
@final
class SuitePlan:
    """A suite file (`drift bench`'s), loaded and planned: every run (case x seed) validated."""

    def __new__(cls, path: str | os.PathLike[str], groups: Sequence[str] | None = None) -> SuitePlan: ...
    @property
    def name(self) -> str: ...
    def __len__(self) -> int: ...
    def run_texts(self) -> list[str]:
        """Every run's scenario as TOML text, in run order, for `run_suite_case` anywhere."""
    def run_labels(self) -> list[str]:
        """Every run's `suite/group/case i/seed s`."""
    def run(self) -> SuiteReport:
        """Every run in this process on every core, scored (as `drift bench`)."""
    def score(self, metrics: Sequence[str]) -> SuiteReport:
        """Scores the JSON texts `run_suite_case` returned for each of `run_texts`, in order."""

@final
class SuiteReport:
    """A scored suite: the table, failures and files of `drift bench`."""

    @property
    def passed(self) -> bool: ...
    def table(self) -> str: ...
    def failures(self) -> str: ...
    def to_json(self) -> str: ...
    def write(self, out: str | os.PathLike[str]) -> list[Path]: ...

def run_suite_case(text: str, label: str = "<run>") -> str:
    """The metrics (JSON text of `metrics.json`'s object) of one run's scenario text."""
