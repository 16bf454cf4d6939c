//! What an oracle reaches where the controller falls short: the commands from a time on,
//! searched directly (run by hand; docs/tuning.md, session 16).
//!
//! The oracle knows the scenario's future (when the grip drops and to which tire) and sees the
//! true state without noise. It chooses the steering and wheel-speed commands from `--from` on
//! directly, as piecewise-linear profiles, and runs them through the scenario's own model,
//! ground and actuators (`--ideal`: the commands applied at once), the steering within the
//! controller's own limits. The search is the
//! cross-entropy method from the commands a closed-loop run gave, so it is local: what it finds
//! is reachable with these actuators, something better that it misses may still be.
//!
//! ```text
//! # the closed loop first: its state 2 s before `--from` starts the search (or its first row),
//! # its commands from then on are the first guess, and its last β_ref is the drift to reach
//! cargo run --release -- run scenarios/varying_interaction.toml --duration 230 --out runs/drop
//! # the peak radius error through the loss of grip at 200 s (`--from`: the first change of
//! # `ground.changes`)
//! cargo run --release --example oracle_search -- scenarios/varying_interaction.toml runs/drop/trace.csv
//! cargo run --release --example oracle_search -- scenarios/varying_interaction.toml runs/drop/trace.csv --ideal
//! # an entry from the scenario's start: on the circle and in the drift from 5 s to 8 s
//! cargo run --release -- run scenarios/rc10_fixed_circle.toml --duration 10 --out runs/rc10
//! cargo run --release --example oracle_search -- scenarios/rc10_fixed_circle.toml runs/rc10/trace.csv \
//!     --from 0 --horizon 8 --peak-from 5 --knot 0.1
//! ```
//!
//! Options: `--ideal`; `--from T` (the search's start [s]: the first ground change, or 0);
//! `--horizon S` (its length, 16 s); `--peak-from S` (where the peak starts to count, 0 s after
//! `--from`); `--knot S` (the profiles' knot spacing, 0.3 s); `--seed N` (1); `--iterations N`
//! (300); `--spread-steering R` and `--spread-wheel W` (the first spreads about the guess, 0.05 rad
//! and 2 rad/s). Prints the best profile's score every 50 iterations, then its run every 0.5 s.
//!
//! The cost is the peak of |d − R|/R from `--peak-from`, plus the mean radius error and a tenth
//! of the mean sideslip error (against the trace's last β_ref) over the horizon's last 3 s (the
//! car must end in the drift, or the peak would only come later), plus 100 for a run whose |β|
//! passes 1.6 rad.

use std::path::Path;

use drift::control::reference::Reference;
use drift::io::scenario::{self, Scenario};
use drift::io::trace::TraceRow;
use drift::model::{Actuation, ActuatorModel, Actuators, Rk4, wrap_angle};
use drift::sim::csv_trace;
use rand::SeedableRng;
use rand_distr::{Distribution, StandardNormal};
use rayon::prelude::*;

/// Samples per iteration, and how many of the best refit the distribution.
const SAMPLES: usize = 384;
const ELITE: usize = 24;
/// How much of the previous mean and spread an iteration keeps [-].
const MEMORY: f64 = 0.3;
/// The trace's state this long before `--from` starts each run \[s\].
const LEAD: f64 = 2.0;
/// The sideslip of a spin-out, as the metrics count one \[rad\].
const SPIN: f64 = 1.6;

/// The command of a trace's row.
fn command_of(row: &TraceRow) -> Actuation {
    Actuation {
        steering: row.steering,
        wheel_speed: row.wheel_speed,
    }
}

/// Everything a run of one profile needs.
struct Problem {
    scenario: Scenario,
    actuators: ActuatorModel,
    /// The circle's centre \[m\] and radius \[m\].
    center: [f64; 2],
    radius: f64,
    /// The start (the trace's row `LEAD` before `from`, or its first) and the trace's
    /// commands until `from`.
    start: TraceRow,
    lead: Vec<Actuation>,
    /// The search's start \[s\], its horizon \[s\], where the peak starts to count (after
    /// `from`) \[s\] and the knot spacing \[s\].
    from: f64,
    horizon: f64,
    peak_from: f64,
    knot: f64,
    /// Knots per profile, `horizon / knot` rounded up, plus one.
    knots: usize,
    /// The controller's steering limits (min, max) \[rad\]: the profiles' too.
    steering_range: (f64, f64),
    /// The drift to end in: the trace's last β_ref \[rad\].
    beta_end: f64,
    /// The first guess: the closed loop's commands at the knots.
    guess: Vec<Actuation>,
}

/// What a run of one profile scored.
#[derive(Debug, Clone, Copy)]
struct Score {
    cost: f64,
    /// The peak radius error from `peak_from` [-].
    peak: f64,
    /// The mean radius error [-] and sideslip error \[rad\] over the last 3 s.
    late: f64,
    late_beta: f64,
    spun: bool,
}

impl Problem {
    /// The profile's command at `t` \[s\] after `from`: steering knots, then wheel-speed knots.
    fn command(&self, profile: &[f64], t: f64) -> Actuation {
        let (steering, wheel_speed) = profile.split_at(self.knots);
        let at = |k: &[f64]| {
            let u = t / self.knot;
            #[expect(clippy::cast_possible_truncation, clippy::cast_sign_loss)]
            let i = (u.floor() as usize).min(k.len() - 1);
            let next = k[(i + 1).min(k.len() - 1)];
            #[expect(clippy::cast_precision_loss)]
            let f = (u - i as f64).clamp(0.0, 1.0);
            k[i] + f * (next - k[i])
        };
        let (min, max) = self.steering_range;
        Actuation {
            steering: at(steering).clamp(min, max),
            wheel_speed: at(wheel_speed).max(0.0),
        }
    }

    /// Runs `profile` from the start, `print`ing the run every 0.5 s.
    fn run(&self, profile: &[f64], print: bool) -> Score {
        let dt = self.scenario.physics_step();
        let rk4 = Rk4::new(dt, self.scenario.physics_substeps()).expect("the scenario's step");
        let s = &self.start;
        let initial = Actuation {
            steering: s.applied_steering,
            wheel_speed: s.applied_wheel_speed,
        };
        let mut actuators = Actuators::new(&self.actuators, dt, initial).expect("valid actuators");
        let mut state = s.state();
        let vehicle = self.scenario.vehicle();
        let ground = self.scenario.ground();
        let mut t = s.t;
        for command in &self.lead {
            let applied = actuators.step(command);
            state = vehicle.step(&state, &applied, &ground.tire_at(t, state.x, state.y), &rk4);
            t += dt;
        }
        let (mut peak, mut late, mut late_beta, mut n_late, mut spun) =
            (0.0_f64, 0.0, 0.0, 0.0, false);
        let mut elapsed = 0.0;
        while elapsed < self.horizon && !spun {
            let command = self.command(profile, elapsed);
            let applied = actuators.step(&command);
            let tire = ground.tire_at(self.from + elapsed, state.x, state.y);
            state = vehicle.step(&state, &applied, &tire, &rk4);
            elapsed += dt;
            let distance = (state.x - self.center[0]).hypot(state.y - self.center[1]);
            let error = (distance - self.radius).abs() / self.radius;
            let beta = state.sideslip();
            spun = beta.abs() > SPIN || !error.is_finite();
            if elapsed >= self.peak_from {
                peak = peak.max(error);
            }
            if elapsed > self.horizon - 3.0 {
                late += error;
                late_beta += wrap_angle(beta - self.beta_end).abs();
                n_late += 1.0;
            }
            // Every 0.5 s, on the step's grid.
            if print && ((elapsed / 0.5).round() * 0.5 - elapsed).abs() < 0.5 * dt {
                println!(
                    "{elapsed:5.1} s  error {:6.2} %  V {:5.2} m/s  β {beta:6.3} rad  r {:5.2} rad/s  \
                     command δ {:6.3} rad ω {:5.1} rad/s  applied δ {:6.3} ω {:5.1}",
                    100.0 * (distance - self.radius) / self.radius,
                    state.speed(),
                    state.yaw_rate,
                    command.steering,
                    command.wheel_speed,
                    applied.steering,
                    applied.wheel_speed,
                );
            }
        }
        late /= f64::max(n_late, 1.0);
        late_beta /= f64::max(n_late, 1.0);
        Score {
            cost: peak + late + 0.1 * late_beta + if spun { 100.0 } else { 0.0 },
            peak,
            late,
            late_beta,
            spun,
        }
    }
}

fn value<T: std::str::FromStr>(args: &[String], name: &str, default: T) -> T {
    args.iter()
        .position(|a| a == name)
        .map(|i| {
            args.get(i + 1)
                .and_then(|v| v.parse().ok())
                .unwrap_or_else(|| fail(&format!("{name} needs a value")))
        })
        .unwrap_or(default)
}

fn fail(message: &str) -> ! {
    eprintln!("oracle_search: {message}");
    eprintln!(
        "usage: oracle_search SCENARIO TRACE.csv [--ideal] [--from T] [--horizon S] \
         [--peak-from S] [--knot S] [--seed N] [--iterations N] [--spread-steering R] \
         [--spread-wheel W]"
    );
    std::process::exit(2)
}

fn problem(args: &[String]) -> Problem {
    let (Some(scenario_path), Some(trace_path)) = (args.first(), args.get(1)) else {
        fail("needs a scenario and the trace of its run")
    };
    let scenario =
        scenario::load(Path::new(scenario_path)).unwrap_or_else(|e| fail(&e.to_string()));
    let Reference::Circle(circle) = scenario.reference() else {
        fail(&format!("{scenario_path}: the search needs a circle task"))
    };
    let center = circle.at(0.0).center;
    if circle.center.moves() {
        fail(&format!("{scenario_path}: the search needs a fixed centre"));
    }
    let change = scenario.ground().changes.first().map_or(0.0, |c| c.at);
    let from = value(args, "--from", change);
    let rows = csv_trace::read_csv(Path::new(trace_path)).unwrap_or_else(|e| fail(&e.to_string()));
    let start = rows
        .iter()
        .position(|r| r.t >= from - LEAD - 1e-9)
        .unwrap_or_else(|| fail(&format!("{trace_path}: no row from {} s", from - LEAD)));
    let first = rows
        .iter()
        .position(|r| r.t >= from - 1e-9)
        .unwrap_or_else(|| fail(&format!("{trace_path}: no row from --from {from} s")));
    let lead = rows[start..first].iter().map(command_of).collect();
    let ideal = args.iter().any(|a| a == "--ideal");
    let actuators = if ideal {
        ActuatorModel::Ideal
    } else {
        *scenario.actuators()
    };
    let beta_end = rows.last().map_or(0.0, |r| r.beta_ref);
    let sideslip = &scenario.controller().sideslip;
    let steering_range = (sideslip.steering_min, sideslip.steering_max);
    let (horizon, knot): (f64, f64) = (value(args, "--horizon", 16.0), value(args, "--knot", 0.3));
    if !(knot > 0.0 && horizon > 3.0) {
        fail("--knot must be > 0 and --horizon > 3 s");
    }
    // Whole knots: the horizon and spacing are short user inputs.
    #[expect(clippy::cast_possible_truncation, clippy::cast_sign_loss)]
    let knots = (horizon / knot).ceil() as usize + 1;
    let (rest, last) = (&rows[first..], rows[rows.len() - 1]);
    #[expect(clippy::cast_precision_loss)]
    let guess = (0..knots)
        .map(|k| {
            let t = from + k as f64 * knot;
            command_of(rest.iter().find(|r| r.t >= t - 1e-9).unwrap_or(&last))
        })
        .collect();
    Problem {
        actuators,
        center,
        radius: circle.radius,
        start: rows[start],
        lead,
        from,
        horizon,
        peak_from: value(args, "--peak-from", 0.0),
        knot,
        knots,
        steering_range,
        beta_end,
        guess,
        scenario,
    }
}

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let p = problem(&args);
    let seed = value(&args, "--seed", 1_u64);
    let iterations = value(&args, "--iterations", 300_usize);
    let knots = p.knots;
    let mut mean: Vec<f64> = (p.guess.iter().map(|a| a.steering))
        .chain(p.guess.iter().map(|a| a.wheel_speed))
        .collect();
    // The first spreads about the guess [rad], [rad/s].
    let steering_spread = value(&args, "--spread-steering", 0.05);
    let wheel_spread = value(&args, "--spread-wheel", 2.0);
    let mut spread: Vec<f64> = (0..knots)
        .map(|_| steering_spread)
        .chain((0..knots).map(|_| wheel_spread))
        .collect();
    let first = p.run(&mean, false);
    println!(
        "the closed loop's commands, open loop: peak {:.2} %, last 3 s {:.2} % and {:.3} rad{}",
        100.0 * first.peak,
        100.0 * first.late,
        first.late_beta,
        if first.spun { ", spun" } else { "" }
    );
    let mut rng = rand_pcg::Pcg64::seed_from_u64(seed);
    let mut best = (first, mean.clone());
    for iteration in 1..=iterations {
        let samples: Vec<Vec<f64>> = (0..SAMPLES)
            .map(|_| {
                (mean.iter().zip(&spread))
                    .map(|(m, s)| m + s * Distribution::<f64>::sample(&StandardNormal, &mut rng))
                    .collect::<Vec<f64>>()
            })
            .collect();
        let mut scored: Vec<(Score, usize)> = samples
            .par_iter()
            .enumerate()
            .map(|(i, q)| (p.run(q, false), i))
            .collect();
        scored.sort_by(|a, b| a.0.cost.total_cmp(&b.0.cost));
        if scored[0].0.cost < best.0.cost {
            best = (scored[0].0, samples[scored[0].1].clone());
        }
        for (j, (m, s)) in mean.iter_mut().zip(spread.iter_mut()).enumerate() {
            let elite = scored[..ELITE].iter().map(|(_, i)| samples[*i][j]);
            #[expect(clippy::cast_precision_loss)]
            let n = ELITE as f64;
            let em = elite.clone().sum::<f64>() / n;
            let es = (elite.map(|v| (v - em).powi(2)).sum::<f64>() / n).sqrt();
            *m = (1.0 - MEMORY) * em + MEMORY * *m;
            *s = (1.0 - MEMORY) * es + MEMORY * *s;
        }
        if iteration % 50 == 0 || iteration == iterations {
            let b = best.0;
            println!(
                "iteration {iteration}: peak {:.2} %, last 3 s {:.2} % and {:.3} rad{}",
                100.0 * b.peak,
                100.0 * b.late,
                b.late_beta,
                if b.spun { ", spun" } else { "" }
            );
        }
    }
    p.run(&best.1, true);
}
