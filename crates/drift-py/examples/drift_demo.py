"""Simulate the paper's fixed-circle task and plot it, then drive the same car from Python.

    pip install "./crates/drift-py[gym]" matplotlib
    python crates/drift-py/examples/drift_demo.py [scenarios/fixed_circle.toml] [-o drift_demo.png]

Panels: the path with the task circle; sideslip beta against beta_ref; the relative radius error
(log scale); the steering and wheel-speed commands. A second figure row shows the same task run
from Python: the Rust `Controller` on the true state of the Gymnasium `DriftEnv`, step by step.
"""

import argparse
import math
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

import drift_rc  # noqa: E402
from drift_rc.env import DriftEnv  # noqa: E402

REPO = Path(__file__).resolve().parents[3]


def python_loop(seconds: float) -> dict[str, np.ndarray]:
    env = DriftEnv(max_steps=round(seconds / 0.01))
    env.reset(seed=1)
    (_, w_lo), (d_hi, w_hi) = env.command_low, env.command_high
    ctl = drift_rc.Controller()
    rows = []
    for k in range(env.max_steps):
        x, y = env.state[:2]
        steering, wheel_speed = ctl.step_with_state(k * env.dt, env.state)
        # The command as the env's normalised action in [-1, 1].
        action = [steering / d_hi, 2.0 * (wheel_speed - w_lo) / (w_hi - w_lo) - 1.0]
        obs, _, terminated, truncated, _ = env.step(action)
        rows.append([k * env.dt, x, y, obs[3], obs[4], steering, wheel_speed])
        if terminated or truncated:
            break
    a = np.array(rows)
    return {"t": a[:, 0], "x": a[:, 1], "y": a[:, 2], "beta": a[:, 3], "err": a[:, 4],
            "delta": a[:, 5], "omega": a[:, 6]}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("scenario", nargs="?", default=str(REPO / "scenarios/fixed_circle.toml"))
    parser.add_argument("-o", "--output", default="drift_demo.png")
    parser.add_argument("--python-seconds", type=float, default=60.0)
    args = parser.parse_args()

    run = drift_rc.simulate(args.scenario)
    tr, m = run["trace"], run["metrics"]
    print(f"{run['name']}: beta settled at {m['beta_settling_time']} s, "
          f"RMS radius error {100 * m['radius_error']['rms']:.3f} %")
    py = python_loop(args.python_seconds)

    fig, axes = plt.subplots(2, 4, figsize=(18, 8), constrained_layout=True)
    for row, (label, d) in enumerate([
        ("simulate()", {"t": tr["t"], "x": tr["x"], "y": tr["y"], "beta": tr["beta"],
                        "err": np.hypot(tr["x"] - tr["center_x"], tr["y"] - tr["center_y"])
                        / tr["radius_ref"] - 1.0,
                        "delta": tr["delta"], "omega": tr["omega"]}),
        ("Controller + DriftEnv", py),
    ]):
        ax = axes[row]
        radius = float(tr["radius_ref"][0])
        circle = np.linspace(0, 2 * math.pi, 200)
        ax[0].plot(radius * np.cos(circle), radius * np.sin(circle), "k--", lw=0.8, label="task")
        ax[0].plot(d["x"], d["y"], lw=0.8, label="path")
        ax[0].set_aspect("equal")
        ax[0].set(title=f"{label}: path", xlabel="x [m]", ylabel="y [m]")
        ax[0].legend(loc="upper right")
        ax[1].plot(d["t"], d["beta"], lw=0.8, label="beta")
        ax[1].axhline(float(tr["beta_ref"][-1]), color="k", ls="--", lw=0.8, label="beta_ref")
        ax[1].set(title="sideslip", xlabel="t [s]", ylabel="beta [rad]")
        ax[1].legend()
        ax[2].semilogy(d["t"], np.abs(d["err"]) + 1e-9, lw=0.8)
        ax[2].set(title="|d - R| / R", xlabel="t [s]", ylabel="[-]")
        ax[3].plot(d["t"], d["delta"], lw=0.8, label="steering [rad]")
        ax3 = ax[3].twinx()
        ax3.plot(d["t"], d["omega"], lw=0.8, color="tab:orange", label="wheel speed [rad/s]")
        ax[3].set(title="commands", xlabel="t [s]", ylabel="delta [rad]")
        ax3.set_ylabel("omega [rad/s]")
    fig.savefig(args.output, dpi=110)
    print(f"wrote {args.output}")


if __name__ == "__main__":
    main()
