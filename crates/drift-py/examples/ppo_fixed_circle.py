"""Trains stable-baselines3 PPO on the Rust vector env until it holds the drift on the fixed
circle, and plots its learning curve. Run by hand: torch is a multi-gigabyte install, kept out
of CI and of the package's extras.

    python -m venv /tmp/torchvenv
    /tmp/torchvenv/bin/pip install torch stable-baselines3 matplotlib "./crates/drift-py[gym]"
    /tmp/torchvenv/bin/python crates/drift-py/examples/ppo_fixed_circle.py --out runs/ppo

`--mode residual` (default): the action adds to the drift controller's command (a quarter of
the steering limit and an eighth of the wheel-speed range at |a| = 1), so the policy learns a
correction. `--mode direct` learns from scratch (the README of crates/drift-py has what each
reaches).

Each episode starts at 1 m/s on `drift_rc/FixedCircle-v0` (the full-size car on snow) and
lasts `--episode` seconds; the reward per step is in [0, 1] (1: on the circle at the reference
sideslip). `--radius` changes the circle (default the paper's 10 m). The vector env runs in Gymnasium's same-step autoreset mode, which
stable-baselines3's `VecEnv` contract expects; `Sb3VecEnv` below is the small adapter.

Writes into `--out`: `curve.csv` (time steps, wall time, mean episode reward per step),
`curve.png`, and `policy.zip`; prints the evaluation of the trained policy against the
controller alone (zero residual) on a longer episode.
"""

from __future__ import annotations

import argparse
import csv
import re
import time
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
import torch
from stable_baselines3 import PPO
from stable_baselines3.common.callbacks import BaseCallback
from stable_baselines3.common.vec_env import VecEnv, VecMonitor

import drift_rc
import drift_rc.env  # noqa: F401  (registers the environments)

ENV_ID = "drift_rc/FixedCircle-v0"


def circle(radius: float) -> str:
    """The registered fixed-circle scenario on a circle of `radius` [m], starting 1 m outside."""
    text = drift_rc.builtin_scenario("fixed_circle")
    text = re.sub(r"(?m)^radius = [0-9.]+", f"radius = {radius!r}", text)
    return re.sub(r"(?m)^y = -?[0-9.]+", f"y = {-(radius + 1.0)!r}", text)


class Sb3VecEnv(VecEnv):
    """stable-baselines3's `VecEnv` over a Gymnasium vector env in the same-step autoreset
    mode: `infos[i]["terminal_observation"]` is the last observation of a car whose episode
    ended (and `TimeLimit.truncated` whether it was cut short by the time limit)."""

    def __init__(self, envs: gym.vector.VectorEnv) -> None:
        assert envs.metadata["autoreset_mode"] == gym.vector.AutoresetMode.SAME_STEP
        self.envs = envs
        super().__init__(envs.num_envs, envs.single_observation_space, envs.single_action_space)
        self._actions: np.ndarray | None = None

    def reset(self) -> np.ndarray:
        seeds = [s for s in self._seeds] if any(s is not None for s in self._seeds) else None
        obs, _ = self.envs.reset(seed=seeds)
        self._reset_seeds()
        return obs.astype(np.float32)

    def step_async(self, actions: np.ndarray) -> None:
        self._actions = actions

    def step_wait(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, list[dict[str, Any]]]:
        obs, rewards, terminated, truncated, info = self.envs.step(self._actions)
        dones = terminated | truncated
        infos: list[dict[str, Any]] = [{} for _ in range(self.num_envs)]
        for i in np.flatnonzero(dones):
            infos[i]["terminal_observation"] = info["final_obs"][i].astype(np.float32)
            infos[i]["TimeLimit.truncated"] = bool(truncated[i] and not terminated[i])
        return obs.astype(np.float32), rewards.astype(np.float32), dones, infos

    def close(self) -> None:
        self.envs.close()

    def get_attr(self, attr_name: str, indices: Any = None) -> list[Any]:
        return [getattr(self.envs, attr_name)] * len(self._indices(indices))

    def set_attr(self, attr_name: str, value: Any, indices: Any = None) -> None:
        raise NotImplementedError("the cars of a Rust vector env share their attributes")

    def env_method(self, method_name: str, *args: Any, indices: Any = None, **kwargs: Any) -> list[Any]:
        raise NotImplementedError("the cars of a Rust vector env have no methods of their own")

    def env_is_wrapped(self, wrapper_class: type, indices: Any = None) -> list[bool]:
        return [False] * len(self._indices(indices))

    def _indices(self, indices: Any) -> list[int]:
        if indices is None:
            return list(range(self.num_envs))
        return [indices] if isinstance(indices, int) else list(indices)


class Curve(BaseCallback):
    """Mean reward per step of the episodes that ended in each rollout, with the wall time."""

    def __init__(self) -> None:
        super().__init__()
        self.rows: list[tuple[int, float, float]] = []
        self.start = time.perf_counter()
        self.returns: list[float] = []

    def _on_step(self) -> bool:
        for info in self.locals["infos"]:
            if "episode" in info:
                self.returns.append(info["episode"]["r"] / info["episode"]["l"])
        return True

    def _on_rollout_end(self) -> None:
        if self.returns:
            mean = float(np.mean(self.returns))
            self.rows.append((self.num_timesteps, time.perf_counter() - self.start, mean))
            print(f"{self.num_timesteps:>9} steps  {self.rows[-1][1]:6.0f} s  reward/step {mean:.3f}")
            self.returns = []


def evaluate(
    scenario: str, mode: str, policy: PPO | None, seconds: float, seeds: range
) -> tuple[float, float, int, float, float]:
    """Over episodes of `seconds` [s] from `seeds`: the mean reward per step, the same over their
    last half, the number that ended early (spin-out or leaving the area), and over the last half
    of those that did not, the RMS radius error eps [-] and RMS sideslip error [rad]. The trained
    policy acts deterministically; with `policy` None the action is zero (in residual mode: the
    drift controller alone)."""
    steps = int(round(seconds / 0.01))
    envs = gym.make_vec(
        ENV_ID,
        num_envs=len(seeds),
        vectorization_mode="vector_entry_point",
        scenario=scenario,
        mode=mode,
        max_steps=steps,
    )
    obs, _ = envs.reset(seed=list(seeds))
    rewards, ended, errors = [], np.zeros(len(seeds), dtype=bool), []
    for k in range(steps):
        if policy is None:
            action = np.zeros((len(seeds), 2))
        else:
            action, _ = policy.predict(obs.astype(np.float32), deterministic=True)
        obs, r, terminated, truncated, _ = envs.step(action)
        rewards.append(np.where(ended, 0.0, r))
        ended |= terminated
        if k >= steps // 2:
            # obs[3] is beta, obs[4] eps; the counter-clockwise drift's beta_ref is -3 pi/8.
            errors.append(np.column_stack([obs[:, 4], obs[:, 3] + 3 * np.pi / 8]))
    held = ~ended
    rms = np.sqrt(np.mean(np.square(np.stack(errors)[:, held]), axis=(0, 1))) if held.any() else [np.nan] * 2
    half = float(np.mean(rewards[steps // 2 :]))
    return float(np.mean(rewards)), half, int(ended.sum()), float(rms[0]), float(rms[1])


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--mode", choices=["residual", "direct"], default="residual")
    parser.add_argument("--radius", type=float, default=10.0, help="the circle's radius [m]")
    parser.add_argument("--steps", type=int, default=1_000_000, help="time steps to train")
    parser.add_argument("--cars", type=int, default=64, help="cars of the vector env")
    parser.add_argument("--episode", type=float, default=10.0, help="episode length [s]")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--out", type=Path, default=Path("runs/ppo"))
    args = parser.parse_args()
    args.out.mkdir(parents=True, exist_ok=True)
    scenario = circle(args.radius)
    torch.set_num_threads(1)  # its intra-op threads only contend on small batches

    envs = gym.make_vec(
        ENV_ID,
        num_envs=args.cars,
        vectorization_mode="vector_entry_point",
        scenario=scenario,
        mode=args.mode,
        max_steps=int(round(args.episode / 0.01)),
        autoreset_mode=gym.vector.AutoresetMode.SAME_STEP,
    )
    venv = VecMonitor(Sb3VecEnv(envs))
    venv.seed(args.seed)
    model = PPO(
        "MlpPolicy",
        venv,
        n_steps=256,
        batch_size=2048,
        n_epochs=5,
        learning_rate=3e-4,
        gamma=0.99,
        gae_lambda=0.95,
        ent_coef=0.0,
        policy_kwargs={"log_std_init": -1.0},
        seed=args.seed,
        verbose=0,
    )
    curve = Curve()
    model.learn(total_timesteps=args.steps, callback=curve)
    wall = time.perf_counter() - curve.start
    model.save(args.out / "policy.zip")

    with open(args.out / "curve.csv", "w", newline="") as f:
        writer = csv.writer(f)
        writer.writerow(["timesteps", "wall_s", "reward_per_step"])
        writer.writerows(curve.rows)
    seeds = range(1000, 1016)
    print(f"trained {args.steps} steps in {wall:.0f} s")
    print(f"30 s episodes, seeds {seeds.start}-{seeds.stop - 1}: reward/step (whole, last 15 s), ended early,")
    print("RMS radius error and sideslip error over the last 15 s of the others")
    results = {
        "trained policy": evaluate(scenario, args.mode, model, 30.0, seeds),
        "controller alone": evaluate(scenario, "residual", None, 30.0, seeds),
    }
    for name, (whole, last, ended, eps, beta) in results.items():
        print(f"  {name:18s} {whole:.3f}  {last:.3f}  {ended:2d}/{len(seeds)}  {100 * eps:.2f} %  {beta:.3f} rad")
    # The curve's measure (whole training episodes) for the controller alone.
    alone = evaluate(scenario, "residual", None, args.episode, seeds)[0]

    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6, 3.5), layout="constrained")
    steps, _, reward = zip(*curve.rows, strict=True) if curve.rows else ((), (), ())
    ax.plot(steps, reward, label=f"PPO, {args.mode}")
    ax.axhline(alone, color="gray", linestyle="--", label="the drift controller alone")
    ax.set_xlabel("time steps")
    ax.set_ylabel("reward per step [-]")
    ax.set_title(f"PPO, R {args.radius:g} m, {args.cars} cars, {wall:.0f} s wall", fontsize=10)
    ax.legend(loc="lower right")
    ax.grid(alpha=0.3)
    fig.savefig(args.out / "curve.png", dpi=120)
    print(f"wrote {args.out / 'curve.csv'}, {args.out / 'curve.png'}, {args.out / 'policy.zip'}")


if __name__ == "__main__":
    main()
