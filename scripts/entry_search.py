"""Search for an open-loop drift entry under the actuators' limits (run by hand).

The question it answers: from the benchmark's start (0.1 m outside a counter-clockwise circle
about the origin, heading +x at a few tenths of a m/s), is there a steering and wheel-speed
profile that the car's actuators can apply (the steering's rate and range, the wheels'
acceleration limit) and that brings the car into the circle's drift within a few seconds? If
there is, what does it look like? The model is the simulator's own (`drift_rc.Vehicle.step_batch`,
RK4); the actuators' dead time and lag are left out (they shift an open-loop profile in time,
they do not forbid it).

The profiles are piecewise linear over `--knots` knots; the applied input follows them through
the rate and acceleration limits. The method is the cross-entropy method (sample about a mean,
keep the best tenth, refit). The cost integrates the squared radius error over R plus a tenth
of the squared sideslip error [rad²], weighted 1 over the horizon's second half and 0.1 over
its first, plus a large cost per second of |beta| > 2 rad, plus the distance of the end state
from the drift (beta, yaw rate, speed). It prints the best profile's trajectory every quarter
second, and from when it stays settled (|beta - beta_ref| <= 0.05 rad and radius error
<= 2.5 %) to the horizon's end.

    pip install ./crates/drift-py
    python scripts/entry_search.py --vehicle rc10 --radius 1 --beta 1.2 --seed 1

docs/tuning.md ("Session 11: why the small cars' entry fails with the wheels' ramp") records
what it found.
"""

import argparse
import math

import numpy as np

from drift_rc import Tire, Vehicle, VehicleParams, drift_equilibria

SPIN = 2.0  # [rad], the suite's spin-out sideslip
# The presets' realistic actuators (crates/drift-model/src/actuator.rs): steering rate [rad/s],
# steering range [rad], wheel acceleration [rad/s²], and the car's tire.
CARS = {
    "rc10": (VehicleParams.rc10, 3.2, 0.42, 100.0, Tire.rc_floor),
    "rc5": (VehicleParams.rc5, 3.2, 0.45, 100.0, Tire.asphalt),
    "fullsize": (VehicleParams.fullsize, 1.0, 0.55, 80.0, Tire.snow),
}


def wrap(a):
    return (a + np.pi) % (2.0 * np.pi) - np.pi


def main():
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--vehicle", choices=sorted(CARS), default="rc10")
    p.add_argument("--radius", type=float, default=1.0, help="the circle's radius [m]")
    p.add_argument("--beta", type=float, default=1.2, help="the drift's |sideslip| [rad]")
    p.add_argument("--start-speed", type=float, default=0.3, help="[m/s]")
    p.add_argument("--horizon", type=float, default=6.0, help="[s]")
    p.add_argument("--knots", type=int, default=13, help="knots of each profile")
    p.add_argument("--samples", type=int, default=1024, help="profiles per iteration")
    p.add_argument("--iterations", type=int, default=60)
    p.add_argument("--seed", type=int, default=0)
    a = p.parse_args()

    params, rate, reach, accel, tire = CARS[a.vehicle]
    params, tire, r = params(), tire(), a.radius
    car = Vehicle(params)
    eq = next(
        e
        for e in drift_equilibria(r, -a.beta, tire=tire, vehicle=a.vehicle)
        if abs(e["steering"]) <= reach
    )
    speed, steering, wheel = eq["speed"], eq["steering"], eq["wheel_speed"]
    dt = 0.01
    steps = int(round(a.horizon / dt))
    wheel_radius = params.wheel_radius_rear
    x0 = np.array([-0.1, -r - 0.1, 0.0, a.start_speed, 0.0, 0.0])
    knots, times = np.linspace(0.0, a.horizon, a.knots), np.arange(steps) * dt

    def rollout(q, keep=False):
        n = q.shape[0]
        delta_cmd = np.array([np.interp(times, knots, k[: a.knots]) for k in q])
        omega_cmd = np.array([np.interp(times, knots, k[a.knots :]) for k in q])
        x = np.tile(x0, (n, 1))
        delta = np.zeros(n)
        omega = np.full(n, a.start_speed / wheel_radius)
        cost, rows = np.zeros(n), []
        for i in range(steps):
            delta += np.clip(np.clip(delta_cmd[:, i], -reach, reach) - delta, -rate * dt, rate * dt)
            omega += np.clip(np.maximum(omega_cmd[:, i], 0.0) - omega, -accel * dt, accel * dt)
            x = car.step_batch(x, np.column_stack([delta, omega]), tire=tire, dt=dt)
            e = (np.hypot(x[:, 0], x[:, 1]) - r) / r
            beta = wrap(np.arctan2(x[:, 4], x[:, 3]) - x[:, 2])
            late = 1.0 if i >= steps // 2 else 0.1
            cost += (late * (e**2 + 0.1 * (beta + a.beta) ** 2) + 1000.0 * (np.abs(beta) > SPIN)) * dt
            if keep:
                rows.append((x[0].copy(), delta[0], omega[0], e[0], beta[0]))
        v = np.hypot(x[:, 3], x[:, 4])
        cost += (
            2.0 * (beta + a.beta) ** 2
            + 1.0 * ((x[:, 5] - speed / r) / (speed / r)) ** 2
            + 1.0 * ((v - speed) / speed) ** 2
        )
        cost[~np.isfinite(cost)] = np.inf
        return cost, rows

    mean = np.concatenate([np.full(a.knots, steering), np.full(a.knots, wheel)])
    spread = np.concatenate([np.full(a.knots, 0.5 * reach), np.full(a.knots, 0.5 * wheel)])
    floor = np.concatenate([np.full(a.knots, 0.01 * reach), np.full(a.knots, 0.01 * wheel)])
    rng = np.random.default_rng(a.seed)
    best_cost, best = np.inf, mean
    for _ in range(a.iterations):
        q = mean + spread * rng.standard_normal((a.samples, 2 * a.knots))
        cost, _ = rollout(q)
        elite = q[np.argsort(cost)[: a.samples // 10]]
        if cost.min() < best_cost:
            best_cost, best = cost.min(), q[np.argmin(cost)].copy()
        mean = 0.3 * mean + 0.7 * elite.mean(axis=0)
        spread = 0.3 * spread + 0.7 * elite.std(axis=0) + floor

    cost, rows = rollout(best[None, :], keep=True)
    settled = np.array([abs(b + a.beta) <= 0.05 and abs(e) <= 0.025 for _, _, _, e, b in rows])
    unsettled = np.flatnonzero(~settled)
    since = (unsettled[-1] + 1) * dt if unsettled.size else 0.0
    print(f"drift: V {speed:.3f} m/s, steering {steering:.4f} rad, wheel {wheel:.3f} rad/s")
    print(f"best cost {cost[0]:.4f}; settled from {since:.2f} s" if since < a.horizon else
          f"best cost {cost[0]:.4f}; not settled by {a.horizon} s")
    for i in range(0, steps, int(0.25 / dt)):
        x, delta, omega, e, beta = rows[i]
        print(
            f"t {(i + 1) * dt:4.2f} s  V {math.hypot(x[3], x[4]):4.2f} m/s  beta {beta:5.2f}  "
            f"r {x[5]:5.2f} rad/s  e {100 * e:6.1f} %  delta {delta:6.3f}  omega {omega:6.1f}"
        )


if __name__ == "__main__":
    main()
