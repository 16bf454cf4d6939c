"""Car-steps per second: the Rust vector env against the same single-track model as batched
PyTorch on the CPU (the way xcar-rlgpu's simulator is written), by hand (torch is a
multi-gigabyte install, kept out of CI and of the package's extras):

    python -m venv /tmp/torchvenv && /tmp/torchvenv/bin/pip install torch gymnasium numpy
    /tmp/torchvenv/bin/pip install "./crates/drift-py[gym]"
    /tmp/torchvenv/bin/python crates/drift-py/benches/torch_model.py [--n 1024] [--seconds 3]

The PyTorch side is `Vehicle`'s model written out in tensors over N cars: the bicycle model with
Pacejka tires and load transfer, RK4 with the inputs held over the step, float64. Before timing,
one of its steps is checked against `Vehicle.step_batch` on random states (largest relative
difference printed; it must be below 1e-9). Both sides are given the same steps: N cars of
drift_rc/FixedCircle-v0 (full-size car, snow, 10 ms), random inputs drawn before the clock
starts; the env's steps also compute observations, rewards and autoresets, the tensor model's
do not. The tensor model runs on one thread and on every core (PyTorch's intra-op threads),
with `--compile` also through `torch.compile` (needs a C++ compiler). Printed: best of 3 runs
of about `--seconds` each.
"""

from __future__ import annotations

import argparse
import os
import time
from collections.abc import Callable

import gymnasium as gym
import numpy as np
import torch

import drift_rc
import drift_rc.env  # noqa: F401  (registers the environments)

ENV_ID = "drift_rc/FixedCircle-v0"


class TensorCar:
    """The full-size car on snow as batched tensors: `step(x, u)` is one RK4 step of `dt` [s]
    of states x (N, 6) = [x, y, yaw, vx, vy, yaw_rate] under inputs u (N, 2) = [steering,
    wheel_speed], as `drift_rc.Vehicle.step` computes it."""

    def __init__(self, params: drift_rc.VehicleParams, tire: drift_rc.Tire, dt: float) -> None:
        self.p = params.to_dict()
        t = tire.to_dict()
        self.b, self.c, self.d = t["b"], t["c"], t["d"]
        self.dt = dt

    def ratio(self, slip: torch.Tensor) -> torch.Tensor:
        """μ/s of the Pacejka curve D sin(C atan(B s)) / s (its limit B C D at s = 0)."""
        b, c, d = self.b, self.c, self.d
        safe = torch.where(slip > 1e-12, slip, torch.full_like(slip, 1e-12))
        return d * torch.sin(c * torch.atan(b * safe)) / safe

    def rates(self, x: torch.Tensor, u: torch.Tensor) -> torch.Tensor:
        p = self.p
        yaw, vx, vy, r = x[:, 2], x[:, 3], x[:, 4], x[:, 5]
        sin_d, cos_d = torch.sin(u[:, 0]), torch.cos(u[:, 0])
        sin_y, cos_y = torch.sin(yaw), torch.cos(yaw)
        fwd = vx * cos_y + vy * sin_y
        left = -vx * sin_y + vy * cos_y

        def axle(cvx: torch.Tensor, cvy: torch.Tensor, radius: float) -> tuple[torch.Tensor, torch.Tensor]:
            speed = u[:, 1] * radius
            inv = 1.0 / torch.clamp(speed.abs(), min=p["slip_speed_floor"])
            sx, sy = (cvx - speed) * inv, cvy * inv
            k = self.ratio(torch.sqrt(sx * sx + sy * sy))
            return -sx * k, -sy * k

        fmx, fmy = axle(
            fwd * cos_d + (left + r * p["lf"]) * sin_d,
            (left + r * p["lf"]) * cos_d - fwd * sin_d,
            p["wheel_radius_front"],
        )
        rmx, rmy = axle(fwd, left - r * p["lr"], p["wheel_radius_rear"])
        front_long = fmx * cos_d - fmy * sin_d
        w_den = p["mass"] * p["gravity"] / (p["lf"] + p["lr"] + (front_long - rmx) * p["cg_height"])
        fn = (p["lr"] - rmx * p["cg_height"]) * w_den
        rn = (p["lf"] + front_long * p["cg_height"]) * w_den
        ffx, ffy, rfx, rfy = fmx * fn, fmy * fn, rmx * rn, rmy * rn
        fx = ffx * cos_d - ffy * sin_d + rfx
        fy = ffx * sin_d + ffy * cos_d + rfy
        mz = (ffy * cos_d + ffx * sin_d) * p["lf"] - rfy * p["lr"]
        return torch.stack(
            [
                vx,
                vy,
                r,
                (fx * cos_y - fy * sin_y) / p["mass"],
                (fx * sin_y + fy * cos_y) / p["mass"],
                mz / p["yaw_inertia"],
            ],
            dim=1,
        )

    def step(self, x: torch.Tensor, u: torch.Tensor) -> torch.Tensor:
        h = self.dt
        k1 = self.rates(x, u)
        k2 = self.rates(x + 0.5 * h * k1, u)
        k3 = self.rates(x + 0.5 * h * k2, u)
        k4 = self.rates(x + h * k3, u)
        return x + (k1 + 2.0 * k2 + 2.0 * k3 + k4) * (h / 6.0)


def random_states(n: int, rng: np.random.Generator) -> np.ndarray:
    return np.column_stack(
        [
            rng.uniform(-10, 10, (n, 2)),
            rng.uniform(-3, 3, n),
            rng.uniform(-8, 8, (n, 2)),
            rng.uniform(-1.5, 1.5, n),
        ]
    )


def best_rate(step: Callable[[int], None], n: int, seconds: float) -> float:
    """Car-steps per second of `step(k)` (one step of n cars), best of 3 runs."""
    best = 0.0
    for _ in range(3):
        steps, start = 0, time.perf_counter()
        while (elapsed := time.perf_counter() - start) < seconds:
            step(steps)
            steps += 1
        best = max(best, steps * n / elapsed)
    return best


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--n", type=int, default=1024)
    parser.add_argument("--seconds", type=float, default=3.0)
    parser.add_argument("--compile", action="store_true", help="also time torch.compile's step")
    args = parser.parse_args()
    n, dt = args.n, 0.01
    print(f"N = {n}, torch {torch.__version__}, load average {os.getloadavg()[0]:.2f}")

    params, snow = drift_rc.VehicleParams.fullsize(), drift_rc.Tire.snow()
    car = TensorCar(params, snow, dt)
    rng = np.random.default_rng(0)
    states = random_states(n, rng)
    inputs = np.column_stack([rng.uniform(-0.5, 0.5, n), rng.uniform(-5, 60, n)])
    want = drift_rc.Vehicle(params).step_batch(states, inputs, tire=snow, dt=dt)
    got = car.step(torch.from_numpy(states), torch.from_numpy(inputs)).numpy()
    error = float(np.max(np.abs(got - want) / np.maximum(np.abs(want), 1e-3)))
    print(f"tensor step against Vehicle.step_batch: largest relative difference {error:.1e}")
    assert error < 1e-9, "the tensor model is not the Rust model"

    envs = gym.make_vec(ENV_ID, num_envs=n, vectorization_mode="vector_entry_point", copy=False)
    envs.reset(seed=0)
    actions = rng.uniform(-1.0, 1.0, size=(16, n, 2))
    rust = best_rate(lambda k: envs.step(actions[k % 16]), n, args.seconds)

    # The tensor model steps 16 fixed batches of states and inputs in turn (a car that is
    # stepped on and on under random inputs spins to speeds no env episode reaches).
    xs = [torch.from_numpy(random_states(n, rng)) for _ in range(16)]
    us = [torch.from_numpy(np.column_stack([rng.uniform(-0.5, 0.5, n), rng.uniform(0, 60, n)])) for _ in range(16)]

    def tensor_step(step: Callable[[torch.Tensor, torch.Tensor], torch.Tensor]) -> Callable[[int], None]:
        def run(k: int) -> None:
            with torch.no_grad():
                step(xs[k % 16], us[k % 16])

        return run

    rates = {}
    for threads in sorted({1, os.cpu_count() or 1}):
        torch.set_num_threads(threads)
        rates[f"PyTorch eager, {threads} thread(s)"] = best_rate(tensor_step(car.step), n, args.seconds)
        if args.compile:
            compiled = torch.compile(car.step)
            compiled(xs[0], us[0])  # compile before the clock
            rates[f"torch.compile, {threads} thread(s)"] = best_rate(tensor_step(compiled), n, args.seconds)
    print(f"{'vector env (Rust), direct':28s} {rust / 1e6:7.3f} M car-steps/s")
    for name, rate in rates.items():
        print(f"{name:28s} {rate / 1e6:7.3f} M car-steps/s   vector env / this = {rust / rate:.0f}x")


if __name__ == "__main__":
    main()
