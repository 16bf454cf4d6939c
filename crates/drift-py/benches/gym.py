"""Environment steps per second: the Rust vector env against gymnasium's SyncVectorEnv.

    pip install "./crates/drift-py[gym]"
    python crates/drift-py/benches/gym.py [--n 1024] [--seconds 3]

Every side steps N cars of drift_rc/FixedCircle-v0 under random actions in [-1, 1] (drawn
before the clock starts), observations, rewards, flags and autoresets included (episodes of
3000 steps). Printed: steps per second (N x vector steps / wall time), best of 3 runs.
`RAYON_NUM_THREADS=1` runs the vector env on one core.
"""

import argparse
import time

import gymnasium as gym
import numpy as np

import drift_rc.env  # noqa: F401  (registers the environments)

ENV_ID = "drift_rc/FixedCircle-v0"


def rate(envs: gym.vector.VectorEnv, n: int, seconds: float) -> float:
    """Steps per second of `envs`, best of 3 runs of about `seconds` each."""
    actions = np.random.default_rng(0).uniform(-1.0, 1.0, size=(16, n, 2))
    envs.reset(seed=0)
    best = 0.0
    for _ in range(3):
        steps, start = 0, time.perf_counter()
        while (elapsed := time.perf_counter() - start) < seconds:
            for a in actions:
                envs.step(a)
            steps += len(actions)
        best = max(best, steps * n / elapsed)
    return best


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--n", type=int, default=1024)
    parser.add_argument("--seconds", type=float, default=3.0)
    args = parser.parse_args()
    n, seconds = args.n, args.seconds
    kw = {"max_steps": 3000}
    rows = []
    for mode in ("direct", "residual"):
        for copy in (False, True):
            envs = gym.make_vec(
                ENV_ID, num_envs=n, vectorization_mode="vector_entry_point", mode=mode,
                copy=copy, **kw,
            )
            rows.append((f"vector env, {mode}, copy={copy}", rate(envs, n, seconds)))
        sync = gym.make_vec(ENV_ID, num_envs=n, vectorization_mode="sync", mode=mode, **kw)
        rows.append((f"SyncVectorEnv over DriftEnv, {mode}", rate(sync, n, seconds)))
    print(f"N = {n}")
    for name, r in rows:
        print(f"{name:40s} {r / 1e6:8.3f} M steps/s")
    for mode, i in (("direct", 0), ("residual", 3)):
        print(f"{mode}: vector (copy=True) / SyncVectorEnv = {rows[i + 1][1] / rows[i + 2][1]:.0f}x")


if __name__ == "__main__":
    main()
