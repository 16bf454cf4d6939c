"""Search for an open-loop passage between the two drifts of a figure-eight (run by hand).

The search starts from the left circle's drift equilibrium, a quarter turn before the crossing.
The circle is counter-clockwise about (0, R) and the crossing is at the origin, heading +x. The
search looks for steering and wheel-speed profiles that drive the car onto the right circle
(clockwise about (0, -R)) and into its mirrored drift. The profiles are piecewise linear over
`--knots` knots. The model is the simulator's own (`drift_rc.Vehicle.step_batch`, RK4).

The method is the cross-entropy method: sample profiles about a mean, keep the best tenth, and
refit the mean and spread to them. The cost is the squared distance to the figure-eight
integrated over time, plus a large cost per second of |beta| > 1.6 rad, plus the distance of the
end state from the mirrored drift (beta, yaw rate, speed, the point a quarter turn past the
crossing). It prints the best profile's lateral error and its trajectory every half second.

    pip install ./crates/drift-py
    python scripts/passage_search.py --beta 0.85 --horizon 10 --seed 1

docs/tuning.md ("Paths: the passage between drifts") records what it found.
"""

import argparse
import math

import numpy as np

from drift_rc import Tire, Vehicle, VehicleParams, drift_equilibria

STEERING_LIMIT = math.pi / 8  # [rad], the controller's
SPIN = 1.6  # [rad], the metrics' spin-out sideslip


def wrap(a):
    return (a + np.pi) % (2.0 * np.pi) - np.pi


def main():
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--radius", type=float, default=10.0, help="each circle's radius [m]")
    p.add_argument("--beta", type=float, default=0.85, help="the drifts' |sideslip| [rad]")
    p.add_argument("--horizon", type=float, default=10.0, help="the passage's duration [s]")
    p.add_argument("--knots", type=int, default=14, help="knots of each profile")
    p.add_argument("--samples", type=int, default=1024, help="profiles per iteration")
    p.add_argument("--iterations", type=int, default=80)
    p.add_argument("--seed", type=int, default=0)
    a = p.parse_args()

    car, tire, r = Vehicle(VehicleParams.fullsize()), Tire.snow(), a.radius
    # The drift the controller holds on a counter-clockwise circle (the branch with the
    # steering within the limit).
    eq = next(
        e
        for e in drift_equilibria(r, -a.beta, tire=tire, vehicle="fullsize")
        if abs(e["steering"]) <= STEERING_LIMIT
    )
    speed, steering, wheel = eq["speed"], eq["steering"], eq["wheel_speed"]
    dt = 0.02
    steps = int(round(a.horizon / dt))
    course = -math.pi / 2
    x0 = np.array(
        [-r, r, course + a.beta, speed * math.cos(course), speed * math.sin(course), speed / r]
    )
    knots, times = np.linspace(0.0, a.horizon, a.knots), np.arange(steps) * dt

    def rollout(params):
        n = params.shape[0]
        delta = np.array([np.interp(times, knots, q[: a.knots]) for q in params])
        omega = np.array([np.interp(times, knots, q[a.knots :]) for q in params])
        delta = np.clip(delta, -STEERING_LIMIT, STEERING_LIMIT)
        omega = np.clip(omega, 0.0, 3.0 * wheel)
        x = np.tile(x0, (n, 1))
        cost, worst, path = np.zeros(n), np.zeros(n), []
        for i in range(steps):
            x = car.step_batch(x, np.column_stack([delta[:, i], omega[:, i]]), tire=tire, dt=dt)
            left = np.abs(np.hypot(x[:, 0], x[:, 1] - r) - r)
            right = np.abs(np.hypot(x[:, 0], x[:, 1] + r) - r)
            e = np.where(x[:, 0] < 0.0, left, right)
            beta = wrap(np.arctan2(x[:, 4], x[:, 3]) - x[:, 2])
            cost += (e**2 + 1000.0 * (np.abs(beta) > SPIN)) * dt
            worst = np.maximum(worst, e)
            path.append(x.copy())
        v = np.hypot(x[:, 3], x[:, 4])
        cost += (
            5.0 * (beta - a.beta) ** 2
            + 2.0 * (x[:, 5] + speed / r) ** 2
            + 0.1 * ((x[:, 0] - r) ** 2 + (x[:, 1] + r) ** 2)
            + 0.5 * ((v - speed) / speed) ** 2
        )
        cost[~np.isfinite(cost)] = np.inf
        return cost, worst, np.array(path)

    mean = np.concatenate([np.linspace(steering, -steering, a.knots), np.full(a.knots, wheel)])
    spread = np.concatenate([np.full(a.knots, 0.15), np.full(a.knots, 0.3 * wheel)])
    floor = np.concatenate([np.full(a.knots, 0.005), np.full(a.knots, 0.01 * wheel)])
    rng = np.random.default_rng(a.seed)
    best_cost, best = np.inf, mean
    for _ in range(a.iterations):
        params = mean + spread * rng.standard_normal((a.samples, 2 * a.knots))
        cost, _, _ = rollout(params)
        elite = params[np.argsort(cost)[: a.samples // 10]]
        if cost.min() < best_cost:
            best_cost, best = cost.min(), params[np.argmin(cost)].copy()
        mean = 0.3 * mean + 0.7 * elite.mean(axis=0)
        spread = 0.3 * spread + 0.7 * elite.std(axis=0) + floor

    cost, worst, path = rollout(best[None, :])
    print(f"drift: V {speed:.3f} m/s, steering {steering:.4f} rad, wheel {wheel:.3f} rad/s")
    print(f"best cost {cost[0]:.3f}, largest lateral error {worst[0]:.3f} m")
    for i in range(0, steps, int(0.5 / dt)):
        x = path[i, 0]
        beta = wrap(math.atan2(x[4], x[3]) - x[2])
        e = abs(math.hypot(x[0], x[1] - r if x[0] < 0 else x[1] + r) - r)
        print(
            f"t {i * dt:4.1f} s  x {x[0]:6.2f}  y {x[1]:6.2f}  e {e:4.2f} m  "
            f"V {math.hypot(x[3], x[4]):4.2f} m/s  beta {beta:5.2f}  r {x[5]:5.2f} rad/s  "
            f"delta {np.clip(np.interp(i * dt, knots, best[: a.knots]), -STEERING_LIMIT, STEERING_LIMIT):6.3f}  "
            f"omega {np.clip(np.interp(i * dt, knots, best[a.knots :]), 0.0, 3.0 * wheel):5.1f}"
        )


if __name__ == "__main__":
    main()
