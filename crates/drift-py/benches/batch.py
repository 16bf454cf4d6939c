"""Benchmarks of the drift_rc package against what a user would write in plain Python.

Run from anywhere with the package installed (`pip install ./crates/drift-py`):

    python crates/drift-py/benches/batch.py            # N = 1000
    python crates/drift-py/benches/batch.py --n 10000

Prints, for N states: one batched call (`Vehicle.step_batch`, `Vehicle.derivative_batch`)
against a Python loop over the single-state call on the rows of the same numpy arrays
(`vehicle.step(states[i], inputs[i, 0], inputs[i, 1], tire=..., dt=...)`), best of several
repeats; and the median cost of one `Controller.step` called from Python.

The batch calls use every core (`RAYON_NUM_THREADS` caps the worker pool); on a shared machine
the load average printed first says how much of them the run had.
"""

from __future__ import annotations

import argparse
import os
import statistics
import time
from collections.abc import Callable
from typing import Any

import numpy as np

from drift_rc import Controller, Tire, Vehicle


def best_of(fn: Callable[[], Any], repeats: int) -> float:
    best = float("inf")
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t0)
    return best


def problem(n: int) -> tuple[Vehicle, Tire, np.ndarray, np.ndarray]:
    car = Vehicle("fullsize")
    snow = Tire.snow()
    rng = np.random.default_rng(1)
    states = np.column_stack(
        [
            rng.uniform(-10, 10, (n, 2)),
            rng.uniform(-3, 3, n),
            rng.uniform(-5, 5, (n, 2)),
            rng.uniform(-1, 1, n),
        ]
    )
    inputs = np.column_stack([rng.uniform(-0.3, 0.3, n), rng.uniform(10, 40, n)])
    return car, snow, states, inputs


def compare(n: int, repeats: int) -> dict[str, float]:
    car, snow, states, inputs = problem(n)
    dt = 0.01

    def step_batch() -> Any:
        return car.step_batch(states, inputs, tire=snow, dt=dt)

    def step_loop() -> Any:
        # What a user writes: one call per row, results collected into an array.
        out = np.empty((n, 6))
        for i in range(n):
            out[i] = car.step(states[i], inputs[i, 0], inputs[i, 1], tire=snow, dt=dt)
        return out

    def step_loop_list() -> Any:
        # The same loop over plain Python lists (no numpy indexing per row).
        s, u = states.tolist(), inputs.tolist()
        return [car.step(s[i], u[i][0], u[i][1], tire=snow, dt=dt) for i in range(n)]

    def derivative_batch() -> Any:
        return car.derivative_batch(states, inputs, tire=snow)

    def derivative_loop() -> Any:
        out = np.empty((n, 6))
        for i in range(n):
            out[i] = car.derivative(states[i], inputs[i, 0], inputs[i, 1], tire=snow)
        return out

    # Same computation, same numbers.
    assert np.array_equal(step_batch(), step_loop())
    assert np.array_equal(derivative_batch(), derivative_loop())

    results = {}
    for name, fn in [
        ("step_batch", step_batch),
        ("step loop (numpy rows)", step_loop),
        ("step loop (lists)", step_loop_list),
        ("derivative_batch", derivative_batch),
        ("derivative loop (numpy rows)", derivative_loop),
    ]:
        fn()
        results[name] = best_of(fn, repeats)
    return results


def controller_step_median(samples: int = 20000) -> tuple[float, float]:
    c = Controller()
    car = Vehicle("fullsize")
    snow = Tire.snow()
    state = np.array([-1.0, -11.0, 0.0, 1.0, 0.0, 0.0])
    for k in range(1500):  # into a drift: the estimators and loops do steady-state work
        steering, wheel_speed = c.step_with_state(k * 0.01, state)
        state = car.step(state, steering, wheel_speed, tire=snow, dt=0.01)
    clock = time.perf_counter_ns
    overhead = statistics.median(-(clock() - clock()) for _ in range(1000))
    step, with_state = [], []
    for k in range(samples):
        t = 15.0 + k * 0.01
        if k % 10 == 0:
            c.observe_pose(t, state[0], state[1], state[2])
        t0 = clock()
        c.step(t)
        step.append(clock() - t0)
    for k in range(samples):
        t0 = clock()
        c.step_with_state(215.0 + k * 0.01, state)
        with_state.append(clock() - t0)
    return (statistics.median(step) - overhead) / 1e3, (statistics.median(with_state) - overhead) / 1e3


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--n", type=int, default=1000, help="states per batch (default 1000)")
    parser.add_argument("--repeats", type=int, default=20, help="best of this many (default 20)")
    args = parser.parse_args()
    n = args.n
    r = compare(n, args.repeats)
    load = os.getloadavg()[0]
    print(f"{n} states, best of {args.repeats} ({os.cpu_count()} CPUs, load average {load:.1f}):")
    for name, t in r.items():
        print(f"  {name:30s} {t * 1e6:10.1f} us  {t / n * 1e9:8.0f} ns/state")
    print(f"  step_batch speed-up over the numpy-row loop:       {r['step loop (numpy rows)'] / r['step_batch']:6.1f}x")
    print(f"  step_batch speed-up over the list loop:            {r['step loop (lists)'] / r['step_batch']:6.1f}x")
    print(
        f"  derivative_batch speed-up over the numpy-row loop: "
        f"{r['derivative loop (numpy rows)'] / r['derivative_batch']:6.1f}x"
    )
    step, with_state = controller_step_median()
    print(f"Controller.step median {step:.2f} us, step_with_state median {with_state:.2f} us (target <= 2 us)")


if __name__ == "__main__":
    main()
