//! The closed-loop runner: fixed physics steps, the controller at its period, seeded sensors.
//!
//! Time advances in physics steps of `physics_step`. Every `steps_per_control` steps the
//! controller runs: first every sensor observation that has *arrived* by then (capture time +
//! latency) is handed to the state estimator's Kalman filter with its capture timestamp, then
//! the controller steps on the estimate and its command holds until the next control step.
//! With ideal sensors the true state goes through the same estimator (its curvature and
//! friction estimators run on it). In every physics step the scenario's actuators
//! ([`drift_model::Actuators`]) turn the held command into the applied input, which RK4 holds
//! over the step; ideal actuators apply the command as it is. They start at rest
//! ([`Scenario::resting_actuation`]).
//! Sensors sample at their own rates; a sample that falls inside a physics step is taken from a
//! cubic Hermite interpolation of the state across that step (exact to O(h⁴), like RK4).
//!
//! With an `[excite]` table the open-loop excitation script ([`Excitation`]) sets the command
//! instead of the controller, on the same estimate, and the rows' state columns hold what the
//! car logs: the estimate (the truth with ideal sensors), no telemetry.
//!
//! A realistic mocap loses each frame with probability `sensors.mocap.drop_fraction`: the
//! frame is captured (its noise drawn) but never delivered, so the filter gets no pose update
//! for it. The losses come from their own PCG stream of the seed ([`FrameLosses`]), so with a
//! fraction of 0 nothing is drawn from it and every other draw is as it was.
//!
//! Nothing reads a clock and all noise comes from PCG generators seeded by the scenario, so
//! the same scenario gives the same bits on every run.

use std::collections::VecDeque;

use drift_control::excite::Excitation;
use drift_control::{
    DriftController, Observation, PoseObservation, StateEstimator, Telemetry, YawRateObservation,
};
use drift_model::{Actuation, Actuators, Rk4, TireModel, Vehicle, VehicleState, wrap_angle};
use rand::{Rng as _, SeedableRng};
use rand_distr::{Distribution, StandardNormal};
use rand_pcg::Pcg64Mcg;

use crate::error::Result;
use drift_io::scenario::{Scenario, Sensors};
use drift_io::trace::TraceRow;

/// Everything a run produced.
#[derive(Debug, Clone, Default)]
pub struct Run {
    /// One row per control step.
    pub rows: Vec<TraceRow>,
    /// The controller's telemetry at each control step.
    pub telemetry: Vec<Telemetry>,
    /// Times at which the ground's tire changed \[s\].
    pub events: Vec<f64>,
}

/// A sensor: its sample clock, latency and queue of observations in flight.
#[derive(Debug)]
struct Channel {
    period: f64,
    latency: f64,
    next: u64,
    in_flight: VecDeque<(f64, Observation)>,
}

impl Channel {
    fn new(rate: f64, latency: f64) -> Self {
        Self {
            period: 1.0 / rate,
            latency,
            next: 0,
            in_flight: VecDeque::new(),
        }
    }

    /// Capture times before `t1` \[s\] not yet sampled. The runner asks for consecutive
    /// physics steps from t = 0, so these are exactly the capture times inside the step.
    fn due(&mut self, t1: f64) -> impl Iterator<Item = f64> + use<> {
        #[expect(
            clippy::cast_precision_loss,
            reason = "sample counts stay far below 2^52"
        )]
        let time = |n: u64| n as f64 * self.period;
        let first = self.next;
        let mut n = first;
        while time(n) < t1 {
            n += 1;
        }
        self.next = n;
        let period = self.period;
        #[expect(
            clippy::cast_precision_loss,
            reason = "sample counts stay far below 2^52"
        )]
        (first..n).map(move |k| k as f64 * period)
    }
}

/// Runs a validated scenario.
///
/// # Errors
/// Only if the controller cannot be built, which validation has already excluded.
pub fn run(scenario: &Scenario) -> Result<Run> {
    run_with_model(scenario, *scenario.vehicle())
}

/// Runs a validated scenario with the controller and its estimators built on `model`, a model
/// of the car other than the simulated one (an identified one, `drift identify`); the physics
/// stay the scenario's vehicle. `run` is this with the scenario's own vehicle.
///
/// # Errors
/// If the controller cannot be built on `model`.
pub fn run_with_model(scenario: &Scenario, model: Vehicle) -> Result<Run> {
    let vehicle = *scenario.vehicle();
    // The task asked about the logged state, for the trace (a path's own projection of it).
    let mut task = scenario.reference().clone();
    let mut controller = DriftController::new(scenario.controller().clone(), model, task.clone())?;
    let mut estimator = StateEstimator::new(controller.estimator(), model)?;
    let rk4 = Rk4::new(scenario.physics_step(), scenario.physics_substeps())?;
    let mut actuators = Actuators::new(scenario.actuators(), rk4.dt, scenario.resting_actuation())?;
    let period = scenario.controller().period;
    #[expect(
        clippy::cast_possible_truncation,
        clippy::cast_sign_loss,
        reason = "duration/period is positive and small"
    )]
    let control_steps = (scenario.duration() / period).round() as usize;
    let mut rng = Pcg64Mcg::seed_from_u64(scenario.seed);
    let mut sensors = SensorSuite::new(scenario.sensors(), scenario.seed);
    let mut excitation = scenario
        .excite()
        .map(|p| Excitation::new(*p, vehicle.params().wheel_radius_rear, scenario.seed))
        .transpose()?;

    let mut run = Run {
        rows: Vec::with_capacity(control_steps),
        telemetry: Vec::with_capacity(control_steps),
        events: scenario.ground().changes.iter().map(|c| c.at).collect(),
    };
    let mut state = *scenario.initial();
    let mut step_index: u64 = 0;
    #[expect(
        clippy::cast_precision_loss,
        reason = "step counts stay far below 2^52"
    )]
    let time_of = |k: u64| k as f64 * rk4.dt;
    for k in 0..control_steps {
        #[expect(
            clippy::cast_precision_loss,
            reason = "step counts stay far below 2^52"
        )]
        let t = k as f64 * period;
        let truth = match &mut sensors {
            None => Some(&state),
            Some(suite) => {
                suite.deliver(t, &mut estimator);
                None
            }
        };
        let (command, row) = match &mut excitation {
            None => {
                let output = controller.step_through(&mut estimator, t, truth);
                run.telemetry.push(output.telemetry);
                (output.command, None)
            }
            Some(script) => {
                let (command, estimated) = script.step_through(&mut estimator, t, t, truth);
                run.telemetry.push(Telemetry::default());
                // The row's state is what the car would log: the estimate (the truth with
                // ideal sensors), the initial state before the first pose.
                (command, Some(estimated.unwrap_or(*scenario.initial())))
            }
        };
        // The row's applied actuation is the mean of the actuators' output over the control
        // period (over each physics step it is exact; a control period of several physics
        // steps averages them), what a model holding it over the period sees.
        let logged = row.as_ref().unwrap_or(&state);
        let telemetry = (excitation.is_none())
            .then(|| run.telemetry.last())
            .flatten();
        let mut row = TraceRow::new(t, logged, &command, None, telemetry, &task.at(t, logged))
            .with_poses_of(estimator.filter());
        let (mut steering, mut wheel_speed) = (0.0, 0.0);
        for _ in 0..scenario.steps_per_control() {
            let applied = actuators.step(&command);
            steering += applied.steering;
            wheel_speed += applied.wheel_speed;
            let t0 = time_of(step_index);
            let tire = scenario.ground().tire_at(t0, state.x, state.y);
            let next = vehicle.step(&state, &applied, &tire, &rk4);
            if let Some(suite) = &mut sensors {
                let segment = Segment {
                    vehicle: &vehicle,
                    tire: &tire,
                    input: &applied,
                    t0,
                    t1: time_of(step_index + 1),
                    start: &state,
                    end: &next,
                };
                suite.sample(&segment, &mut rng);
            }
            state = next;
            step_index += 1;
        }
        let steps = f64::from(scenario.steps_per_control());
        row.applied_steering = steering / steps;
        row.applied_wheel_speed = wheel_speed / steps;
        run.rows.push(row);
    }
    Ok(run)
}

/// One physics step, for interpolating sensor samples inside it.
struct Segment<'a> {
    vehicle: &'a Vehicle,
    tire: &'a TireModel,
    input: &'a Actuation,
    t0: f64,
    t1: f64,
    start: &'a VehicleState,
    end: &'a VehicleState,
}

impl Segment<'_> {
    /// The state at `t` ∈ [t0, t1] by cubic Hermite interpolation with the model's derivatives
    /// at both ends.
    fn at(&self, t: f64) -> VehicleState {
        let h = self.t1 - self.t0;
        let s = ((t - self.t0) / h).clamp(0.0, 1.0);
        let (a, b) = (self.start.to_array(), self.end.to_array());
        let da = self
            .vehicle
            .derivative(self.start, self.input, self.tire)
            .to_array();
        let db = self
            .vehicle
            .derivative(self.end, self.input, self.tire)
            .to_array();
        let (s2, s3) = (s * s, s * s * s);
        let (h00, h10, h01, h11) = (
            2.0 * s3 - 3.0 * s2 + 1.0,
            s3 - 2.0 * s2 + s,
            -2.0 * s3 + 3.0 * s2,
            s3 - s2,
        );
        VehicleState::from_array(std::array::from_fn(|i| {
            h00 * a[i] + h10 * h * da[i] + h01 * b[i] + h11 * h * db[i]
        }))
    }
}

/// Which mocap frames are lost: each independently with probability `fraction`, drawn from
/// a PCG stream of the scenario's seed apart from the noise's, one draw per frame (none at
/// a fraction of 0).
#[derive(Debug)]
pub struct FrameLosses {
    fraction: f64,
    rng: Pcg64Mcg,
}

/// Mixed into the scenario's seed for the stream of the frame losses [-].
const LOSS_STREAM: u64 = 0x1055_f4a3_e5d7;

impl FrameLosses {
    /// The losses of a run with `seed` and drop fraction `fraction` [-] in [0, 1).
    #[must_use]
    pub fn new(seed: u64, fraction: f64) -> Self {
        Self {
            fraction,
            rng: Pcg64Mcg::seed_from_u64(seed ^ LOSS_STREAM),
        }
    }

    /// Whether the next frame is lost.
    pub fn next_lost(&mut self) -> bool {
        self.fraction > 0.0 && self.rng.random::<f64>() < self.fraction
    }
}

/// The realistic sensors: motion capture and an IMU, with their noise.
struct SensorSuite {
    mocap: Channel,
    imu: Channel,
    losses: FrameLosses,
    /// Standard deviations [m], [rad], [rad/s]: each sample is σ · N(0, 1).
    position_noise: f64,
    yaw_noise: f64,
    gyro_noise: f64,
    gyro_bias: f64,
}

impl SensorSuite {
    fn new(sensors: &Sensors, seed: u64) -> Option<Self> {
        match *sensors {
            Sensors::Ideal => None,
            Sensors::Realistic { mocap, imu } => Some(Self {
                mocap: Channel::new(mocap.rate, mocap.latency),
                imu: Channel::new(imu.rate, imu.latency),
                losses: FrameLosses::new(seed, mocap.drop_fraction),
                position_noise: mocap.position_noise,
                yaw_noise: mocap.yaw_noise,
                gyro_noise: imu.noise,
                gyro_bias: imu.bias,
            }),
        }
    }

    /// Captures every sample due inside `segment`.
    fn sample(&mut self, segment: &Segment<'_>, rng: &mut Pcg64Mcg) {
        for t in self.mocap.due(segment.t1) {
            let s = segment.at(t);
            let obs = Observation::Pose(PoseObservation {
                t,
                x: s.x + self.position_noise * gaussian(rng),
                y: s.y + self.position_noise * gaussian(rng),
                yaw: wrap_angle(s.yaw + self.yaw_noise * gaussian(rng)),
            });
            if !self.losses.next_lost() {
                self.mocap
                    .in_flight
                    .push_back((t + self.mocap.latency, obs));
            }
        }
        for t in self.imu.due(segment.t1) {
            let s = segment.at(t);
            let obs = Observation::YawRate(YawRateObservation {
                t,
                yaw_rate: s.yaw_rate + self.gyro_bias + self.gyro_noise * gaussian(rng),
            });
            self.imu.in_flight.push_back((t + self.imu.latency, obs));
        }
    }

    /// Hands the estimator every observation that has arrived by `t`, in arrival order.
    fn deliver(&mut self, t: f64, estimator: &mut StateEstimator) {
        const EPS: f64 = 1e-9;
        loop {
            let m = self
                .mocap
                .in_flight
                .front()
                .map(|o| o.0)
                .filter(|a| *a <= t + EPS);
            let i = self
                .imu
                .in_flight
                .front()
                .map(|o| o.0)
                .filter(|a| *a <= t + EPS);
            let channel = match (m, i) {
                (Some(a), Some(b)) if b < a => &mut self.imu,
                (Some(_), _) => &mut self.mocap,
                (None, Some(_)) => &mut self.imu,
                (None, None) => break,
            };
            if let Some((_, obs)) = channel.in_flight.pop_front() {
                estimator.observe(&obs);
            }
        }
    }
}

/// A standard normal sample.
fn gaussian(rng: &mut Pcg64Mcg) -> f64 {
    StandardNormal.sample(rng)
}

#[cfg(test)]
mod tests {
    use super::*;
    use drift_io::scenario::ScenarioFile;
    use drift_model::ActuatorModel;
    use std::path::Path;

    const RC10: &str = include_str!("../../../scenarios/rc10_fixed_circle.toml");

    /// The scenario `text` (named `name` in errors) for `duration` \[s\].
    fn scenario(text: &str, name: &str, duration: f64) -> Scenario {
        let path = Path::new(name);
        ScenarioFile::parse(text, path)
            .and_then(|f| f.validate(text, path))
            .unwrap()
            .with_duration(duration)
            .unwrap()
    }

    /// The rc10 task for `duration` \[s\], with `actuators` as its `[actuators]` table.
    fn rc10(duration: f64, actuators: &str) -> Scenario {
        let own = "[actuators]\nkind = \"ideal\"\n";
        assert!(
            RC10.contains(own),
            "the rc10 scenario's actuators are not {own:?}"
        );
        scenario(&RC10.replace(own, actuators), "rc10.toml", duration)
    }

    const EXCITE: &str = include_str!("../../../scenarios/rc10_excite.toml");

    /// The rc10 excitation for `duration` \[s\] with `drop_fraction` of its mocap frames lost.
    fn excite(duration: f64, drop_fraction: f64) -> Scenario {
        let declared = "yaw_noise = 0.00349 }";
        assert!(EXCITE.contains(declared));
        let text = EXCITE.replace(
            declared,
            &format!("yaw_noise = 0.00349, drop_fraction = {drop_fraction:?} }}"),
        );
        scenario(&text, "rc10_excite.toml", duration)
    }

    /// Every pose observation in flight, as bits.
    fn poses(suite: &SensorSuite) -> Vec<[u64; 5]> {
        (suite.mocap.in_flight.iter())
            .filter_map(|(arrival, obs)| match obs {
                Observation::Pose(p) => Some([*arrival, p.t, p.x, p.y, p.yaw].map(f64::to_bits)),
                Observation::YawRate(_) => None,
            })
            .collect()
    }

    #[test]
    fn lost_frames_are_the_declared_fraction_and_the_rest_arrive_unchanged() {
        let scenario = excite(1.0, 0.1);
        let sensors = *scenario.sensors();
        let Sensors::Realistic { mocap, imu } = sensors else {
            panic!("realistic expected");
        };
        let lossless = Sensors::Realistic {
            mocap: drift_io::scenario::Mocap {
                drop_fraction: 0.0,
                ..mocap
            },
            imu,
        };
        let vehicle = *scenario.vehicle();
        let start = VehicleState {
            vx: 1.0,
            yaw_rate: 0.5,
            ..*scenario.initial()
        };
        let tire = scenario.ground().tire_at(0.0, 0.0, 0.0);
        let input = Actuation {
            steering: 0.1,
            wheel_speed: 20.0,
        };
        let end = vehicle.step(&start, &input, &tire, &Rk4::new(0.01, 1).unwrap());
        // 1000 s of frames at 120 Hz through both suites, on the same segments.
        let mut suites = [sensors, lossless].map(|s| SensorSuite::new(&s, scenario.seed).unwrap());
        for suite in &mut suites {
            let mut rng = Pcg64Mcg::seed_from_u64(scenario.seed);
            for k in 0..100_000u32 {
                let segment = Segment {
                    vehicle: &vehicle,
                    tire: &tire,
                    input: &input,
                    t0: f64::from(k) * 0.01,
                    t1: f64::from(k + 1) * 0.01,
                    start: &start,
                    end: &end,
                };
                suite.sample(&segment, &mut rng);
            }
        }
        let [lossy, all] = suites.map(|s| poses(&s));
        assert_eq!(all.len(), 120_000);
        // The frames that arrive are the lossless run's, bit for bit, in order: a loss takes
        // its frame away and changes no other.
        let mut rest = all.iter();
        assert!(lossy.iter().all(|p| rest.any(|q| q == p)));
        let lost = 1.0 - lossy.len() as f64 / all.len() as f64;
        // 120 000 draws: the standard deviation of the fraction is 0.0009.
        assert!((lost - 0.1).abs() < 0.003, "lost {lost}");
    }

    #[test]
    fn a_lost_frame_takes_only_its_update_away() {
        let bits = |r: &TraceRow| [r.x, r.y, r.yaw, r.vx, r.vy, r.yaw_rate].map(f64::to_bits);
        let lossy = run(&excite(3.0, 0.1)).unwrap().rows;
        let lossless = run(&excite(3.0, 0.0)).unwrap().rows;
        // Same seed, same bits.
        let again = run(&excite(3.0, 0.1)).unwrap().rows;
        assert!(lossy.iter().zip(&again).all(|(a, b)| bits(a) == bits(b)));
        // The first lost frame, replayed from the losses' own stream, and when it would have
        // arrived.
        let Sensors::Realistic { mocap, .. } = *excite(3.0, 0.1).sensors() else {
            panic!("realistic expected");
        };
        let mut losses = FrameLosses::new(1, 0.1);
        let first = (0..).find(|_| losses.next_lost()).unwrap();
        let arrival = f64::from(first) / mocap.rate + mocap.latency;
        assert!(arrival < 1.0, "the first loss at {arrival} s");
        // Every row before it is the lossless run's; the first after it is not.
        let split = lossy.iter().position(|r| r.t >= arrival - 1e-9).unwrap();
        assert!(split > 0);
        assert!((0..split).all(|i| bits(&lossy[i]) == bits(&lossless[i])));
        assert_ne!(bits(&lossy[split]), bits(&lossless[split]));
    }

    #[test]
    fn ideal_actuators_apply_the_command_and_change_nothing() {
        let absent = run(&rc10(5.0, "")).unwrap();
        let ideal = run(&rc10(5.0, "[actuators]\nkind = \"ideal\"\n")).unwrap();
        let bits = |r: &TraceRow| {
            [r.x, r.y, r.yaw, r.steering, r.wheel_speed, r.kappa_est].map(f64::to_bits)
        };
        for (a, b) in absent.rows.iter().zip(&ideal.rows) {
            assert_eq!(bits(a), bits(b));
            assert_eq!(a.applied_steering.to_bits(), a.steering.to_bits());
            assert_eq!(a.applied_wheel_speed.to_bits(), a.wheel_speed.to_bits());
        }
    }

    #[test]
    fn realistic_actuators_delay_limit_and_smooth_the_steering() {
        let scenario = rc10(10.0, "[actuators]\nkind = \"realistic\"\n");
        let ActuatorModel::Realistic(params) = scenario.actuators() else {
            panic!("realistic expected");
        };
        let rows = run(&scenario).unwrap().rows;
        let period = scenario.controller().period;

        // The rows' applied input is the first physics step's of the actuators under the
        // rows' commands.
        let mut replay = Actuators::new(
            scenario.actuators(),
            scenario.physics_step(),
            scenario.resting_actuation(),
        )
        .unwrap();
        for r in &rows {
            let command = Actuation {
                steering: r.steering,
                wheel_speed: r.wheel_speed,
            };
            let applied = replay.step(&command);
            for _ in 1..scenario.steps_per_control() {
                replay.step(&command);
            }
            assert_eq!(applied.steering.to_bits(), r.applied_steering.to_bits());
            assert_eq!(
                applied.wheel_speed.to_bits(),
                r.applied_wheel_speed.to_bits()
            );
        }

        // Nothing moves before the dead time (3 control steps of the rc10's servo) although
        // the controller steers at once.
        let dead_steps = (params.steering.dead_time / period).round() as usize;
        assert_eq!(dead_steps, 3);
        assert!(rows[..dead_steps].iter().all(|r| r.applied_steering == 0.0));
        assert!(rows[..dead_steps].iter().any(|r| r.steering.abs() > 0.1));
        // The applied steering never moves faster than the rate limit.
        for w in rows.windows(2) {
            let rate = (w[1].applied_steering - w[0].applied_steering) / period;
            assert!(
                rate.abs() <= params.steering.rate_limit * (1.0 + 1e-9),
                "{rate}"
            );
        }
        // It lags the command: the command shifted by L steps fits it best at L ≥ the dead
        // time (here the dead time plus about τ/period, and the ramps of the rate limit).
        let misfit = |lag: usize| {
            let n = rows.len() - lag;
            rows[lag..]
                .iter()
                .zip(&rows[..n])
                .map(|(a, c)| (a.applied_steering - c.steering).abs())
                .sum::<f64>()
                / n as f64
        };
        let best = (0..50)
            .min_by(|a, b| misfit(*a).total_cmp(&misfit(*b)))
            .unwrap();
        assert!((dead_steps..=30).contains(&best), "best lag {best} steps");
        assert!(
            misfit(best) < 0.5 * misfit(0),
            "{} vs {}",
            misfit(best),
            misfit(0)
        );
        // And it is smoother than the command.
        let m = crate::metrics::compute(
            &rows,
            &crate::metrics::MetricsParams {
                smoothness_from: 0.0,
                ..Default::default()
            },
            &[],
        );
        let s = m.smoothness.steering;
        assert!(s.applied.rate_rms < s.commanded.rate_rms, "{s:?}");
        assert!(s.applied.variation_per_second < s.commanded.variation_per_second);
    }
}
