"""Drift control of cars after Yang, Lu, Yang and Mo, "A Hierarchical Control Framework for
Drift Maneuvering of Autonomous Vehicles", from the Rust workspace `drift`.

Everything is SI (metres, seconds, radians, kilograms). States are the paper's
X = [x, y, yaw, vx, vy, yaw_rate] with world-frame velocities; inputs are [steering, wheel_speed].
A counter-clockwise drift has yaw_rate > 0 and sideslip beta < 0.

- `VehicleParams`, `Tire`, `Vehicle`: the bicycle model with Pacejka tires (single and batched
  derivatives and RK4 steps on NumPy arrays).
- `drift_equilibria`: steady circular drifts and their stability.
- `Controller`: the hierarchical drift controller (Kalman filter, estimators, loops).
- `simulate`: the closed-loop simulator on a scenario file; the trace as NumPy arrays.
- `identify`: the tire (B, C, D) and yaw inertia fitted to a trace of NumPy arrays, the fit of
  `drift identify`.
- `DriftError` and its subclasses `ParameterError` (a value out of range; `.field`, `.value`)
  and `ScenarioError` (a scenario that fails to load; `.path`, `.line`).
- `EnvBatch`: N episodes of a scenario's task (a circle or a path) stepped in one call (the core of
  `drift_rc.env`); `builtin_scenario`: the TOML text of the registered environments' scenarios.
- `drift_rc.bench`: the robustness benchmark of `drift bench` (`run_suite`), in this process, on
  a process pool or on Ray (`SuitePlan`, `SuiteReport`, `run_suite_case` underneath).
- `drift_rc.env` (needs gymnasium): the `DriftEnv` Gymnasium environment, its Rust vector env
  `DriftVectorEnv`, and the registered ids `drift_rc/FixedCircle-v0`, `drift_rc/MovingCenter-v0`
  and `drift_rc/LossOfGrip-v0`.
"""

from ._native import (
    Controller,
    DriftError,
    EnvBatch,
    ParameterError,
    ScenarioError,
    Tire,
    Vehicle,
    VehicleParams,
    __version__,
    builtin_scenario,
    drift_equilibria,
    identify,
    simulate,
    trace_columns,
)

__all__ = [
    "Controller",
    "DriftError",
    "EnvBatch",
    "ParameterError",
    "ScenarioError",
    "Tire",
    "Vehicle",
    "VehicleParams",
    "__version__",
    "builtin_scenario",
    "drift_equilibria",
    "identify",
    "simulate",
    "trace_columns",
]
