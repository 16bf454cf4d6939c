//! The onboard loop's logic, without I/O: measurements in with their arrival times, one
//! [`Core::tick`] per control period, VESC commands and the log's record out.
//!
//! One state estimator runs all the time: its Kalman filter takes every pose and yaw rate and
//! feeds the failsafes (position, speed, sideslip, yaw rate) whether or not the car drives, and
//! the controller while it does. The drift controller exists only while the failsafes allow
//! driving: every arm starts a fresh copy of the configured controller, so integrators and the
//! L1 and grip-drop state never carry over from an earlier drive, and the task's clock (a
//! moving centre) starts at the arm. At the arm the estimator's curvature and friction windows
//! restart too (what they held was the car standing, pushed or braking, not the drive), while
//! the filter keeps its converged estimate.
//!
//! With an `[excite]` table the excitation script ([`Excitation`]) drives instead of the
//! controller, on the same estimate and under the same failsafes: every arm starts a fresh
//! copy with its clock at the arm, so each drive plays the script from its beginning. Its rows
//! are those of the simulator's excite run: the estimate and the commands, no controller
//! signals.
//!
//! Stop means brake current and the servo centred, every tick, for as long as the car is not
//! driving: the servo holds its last position without commands (protocols.md §1.9), so the
//! centre is commanded explicitly.

use drift_control::excite::Excitation;
use drift_control::reference::Reference;
use drift_control::{
    DriftController, Observation, Output, PoseObservation, StateEstimator, Telemetry,
    YawRateObservation,
};
use drift_io::trace::TraceRow;
use drift_model::{Actuation, VehicleState};
use serde::Serialize;

use super::config::OnboardConfig;
use super::failsafe::{Failsafe, Inputs, Mode, Motion, StopReason, Transition};
use super::heartbeat::{Arrival, Sessions};
use super::notice::{NoticeKind, StopNotice};
use crate::CarConfig;
use crate::error::Result;
use crate::mocap::Pose2;
use crate::mocap::udp::MocapCounts;
use crate::serial::SerialStats;
use crate::vesc::{Command, ImuData, Values};

/// The last valid pose and its arrival time.
#[derive(Debug, Clone, Copy, PartialEq)]
struct PoseAt {
    at: f64,
    pose: Pose2,
}

/// What the VESC last reported.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize)]
pub struct VescReport {
    /// Motor speed \[ERPM\].
    pub speed_erpm: i32,
    /// Wheel speed from it [rad/s].
    pub wheel_speed: f64,
    /// Input (battery) voltage \[V\].
    pub voltage_in: f64,
    /// Motor current \[A\].
    pub current_motor: f64,
    /// Fault code (0: none).
    pub fault_code: u8,
}

/// Counters of rejected inputs.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize)]
pub struct Rejections {
    /// Poses missing, tracking-invalid or non-finite \[count\].
    pub invalid_poses: u64,
    /// Poses further than `max_pose_jump` from the previous one \[count\].
    pub jumped_poses: u64,
    /// Heartbeats older than the last one of their session, or of an earlier operator session
    /// (reordered or replayed) \[count\].
    pub stale_heartbeats: u64,
}

/// The commands of one tick, in the VESC's units.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum Actuators {
    /// Drive: speed control and a steering position.
    Drive {
        /// Motor speed \[ERPM\].
        speed_erpm: i32,
        /// Servo position \[1\].
        servo: f64,
    },
    /// Neutral: brake current and the servo centred.
    Neutral {
        /// Brake current \[A\].
        brake_current: f64,
        /// Servo position \[1\].
        servo: f64,
    },
}

impl Actuators {
    /// The two VESC commands.
    #[must_use]
    pub fn commands(&self) -> [Command; 2] {
        match *self {
            Self::Drive { speed_erpm, servo } => [
                Command::SetRpm { speed_erpm },
                Command::SetServoPos { position: servo },
            ],
            Self::Neutral {
                brake_current,
                servo,
            } => [
                Command::SetCurrentBrake {
                    current: brake_current,
                },
                Command::SetServoPos { position: servo },
            ],
        }
    }

    /// The steering \[rad\] and wheel speed [rad/s] these commands mean (0 for the brake).
    #[must_use]
    pub fn actuation(&self, car: &CarConfig) -> Actuation {
        match *self {
            Self::Drive { speed_erpm, servo } => Actuation {
                steering: car.servo_to_steering(servo),
                wheel_speed: car.erpm_to_wheel_speed(f64::from(speed_erpm)),
            },
            Self::Neutral { servo, .. } => Actuation {
                steering: car.servo_to_steering(servo),
                wheel_speed: 0.0,
            },
        }
    }

    /// Whether this is the neutral (stop) command.
    #[must_use]
    pub fn is_neutral(&self) -> bool {
        matches!(self, Self::Neutral { .. })
    }
}

/// Everything the log records about one tick besides the trace row.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct CarTelemetry {
    /// The failsafes' mode.
    pub mode: Mode,
    /// Why the car is stopped, if it is.
    pub stop_reason: Option<StopReason>,
    /// Age of the last valid pose \[s\]; `None` before the first.
    pub pose_age: Option<f64>,
    /// Age of the last VESC telemetry \[s\]; `None` before the first.
    pub vesc_age: Option<f64>,
    /// Age of the last enabling heartbeat \[s\]; `None` while the deadman is released.
    pub deadman_age: Option<f64>,
    /// The commands sent.
    pub actuators: Actuators,
    /// What the VESC last reported.
    pub vesc: VescReport,
    /// Rejected inputs so far.
    pub rejections: Rejections,
    /// The mocap receiver's counters so far (set by the loop, which owns the receiver).
    pub mocap: MocapCounts,
    /// The serial link's counters so far (set by the loop).
    pub serial: SerialStats,
    /// Datagrams on the heartbeat port that were no heartbeat (set by the loop) \[count\].
    pub heartbeats_malformed: u64,
    /// Log steps dropped so far (set by the loop, which owns the log) \[count\].
    pub log_dropped: u64,
    /// Time since the previous tick (set by the loop) \[s\].
    pub loop_period: f64,
    /// Time this tick took from its wake-up to its commands on the wire (set by the loop)
    /// \[s\].
    pub loop_compute: f64,
    /// The controller's signals (its estimates NaN and commands 0 while it is not driving,
    /// and always while the excitation script drives).
    pub controller: Telemetry,
}

/// One tick's result.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Tick {
    /// The commands to send.
    pub actuators: Actuators,
    /// The mode change of this tick, if any.
    pub transition: Option<Transition>,
    /// The trace row (the estimate in place of the simulator's true state).
    pub row: TraceRow,
    /// The log's record.
    pub telemetry: CarTelemetry,
}

/// What drives the car while the failsafes allow it.
#[derive(Debug, Clone)]
#[expect(
    clippy::large_enum_variant,
    reason = "one driver, inside the core as the controller was; boxing would allocate at arm"
)]
enum Driver {
    /// The drift controller, toward the task.
    Controller(DriftController),
    /// The excitation script, on its clock from `start` \[s\] (the arm).
    Excite {
        /// The script.
        script: Excitation,
        /// The arm's time \[s\].
        start: f64,
    },
}

impl Driver {
    /// One step at `t` \[s\] through `estimator`: its estimate in, the command applied to
    /// it (the filter's input until the next step) and out.
    fn step(&mut self, estimator: &mut StateEstimator, t: f64) -> Output {
        match self {
            Self::Controller(c) => c.step_through(estimator, t, None),
            Self::Excite { script, start } => {
                let (command, _) = script.step_through(estimator, t - *start, t, None);
                Output {
                    command,
                    applied: command,
                    telemetry: idle_telemetry(t),
                }
            }
        }
    }
}

/// The onboard loop's state.
#[derive(Debug, Clone)]
pub struct Core {
    template: DriftController,
    /// The excitation script that drives instead of the controller, if configured.
    excite: Option<Excitation>,
    driver: Option<Driver>,
    /// The task asked about the estimate, for the log's row (a path tracks its own progress).
    task: Reference,
    estimator: StateEstimator,
    failsafe: Failsafe,
    car: CarConfig,
    brake_current: f64,
    mocap_latency: f64,
    imu_latency: f64,
    use_imu: bool,
    last_pose: Option<PoseAt>,
    last_vesc: Option<f64>,
    last_imu: Option<f64>,
    vesc: VescReport,
    last_enable: Option<f64>,
    sessions: Sessions,
    /// The previous tick \[s\].
    previous_tick: Option<f64>,
    /// Time between the last two ticks \[s\].
    loop_gap: Option<f64>,
    /// The estimated motion at the last tick.
    motion: Option<Motion>,
    armed_at: f64,
    rejections: Rejections,
}

/// Age at `t` of something that arrived at `at` \[s\], if it did.
fn age(t: f64, at: Option<f64>) -> Option<f64> {
    at.map(|a| (t - a).max(0.0))
}

impl Core {
    /// A disarmed loop for `config`.
    ///
    /// # Errors
    /// [`crate::Error::InvalidParameter`] if the failsafe thresholds do not fit the
    /// controller's period (a validated config always fits).
    pub fn new(config: &OnboardConfig) -> Result<Self> {
        let period = config.controller().config().period;
        let estimator = StateEstimator::new(config.controller().estimator(), *config.vehicle())
            .map_err(|_| crate::Error::InvalidParameter {
                name: "kalman",
                value: f64::NAN,
                reason: "rejected by the state estimator",
            })?;
        Ok(Self {
            template: config.controller().clone(),
            excite: config.excite().cloned(),
            driver: None,
            task: config.controller().reference().clone(),
            estimator,
            failsafe: Failsafe::new(*config.failsafe(), period)?,
            car: *config.car(),
            brake_current: config.vesc().brake_current,
            mocap_latency: config.timing().mocap_latency,
            imu_latency: config.timing().imu_latency,
            use_imu: config.vesc().imu,
            last_pose: None,
            last_vesc: None,
            last_imu: None,
            vesc: VescReport::default(),
            last_enable: None,
            sessions: Sessions::default(),
            previous_tick: None,
            loop_gap: None,
            motion: None,
            armed_at: 0.0,
            rejections: Rejections::default(),
        })
    }

    /// The failsafes' mode.
    #[must_use]
    pub fn mode(&self) -> Mode {
        self.failsafe.mode()
    }

    /// A mocap sample that arrived at `at` \[s\]; `None` when the body was missing or not
    /// tracked. Non-finite poses and jumps beyond `max_pose_jump` are rejected and counted.
    pub fn on_pose(&mut self, at: f64, pose: Option<Pose2>) {
        let Some(pose) = pose.filter(|p| p.x.is_finite() && p.y.is_finite() && p.yaw.is_finite())
        else {
            self.rejections.invalid_poses += 1;
            return;
        };
        if let Some(last) = self.last_pose
            && (pose.x - last.pose.x).hypot(pose.y - last.pose.y)
                > self.failsafe.config().max_pose_jump
        {
            self.rejections.jumped_poses += 1;
            return;
        }
        self.last_pose = Some(PoseAt { at, pose });
        self.estimator.observe(&Observation::Pose(PoseObservation {
            t: at - self.mocap_latency,
            x: pose.x,
            y: pose.y,
            yaw: pose.yaw,
        }));
    }

    /// A GET_VALUES reply to a request sent at `at` \[s\].
    pub fn on_values(&mut self, at: f64, values: &Values) {
        self.last_vesc = Some(at);
        self.vesc = VescReport {
            speed_erpm: values.speed_erpm,
            wheel_speed: self.car.erpm_to_wheel_speed(f64::from(values.speed_erpm)),
            voltage_in: values.voltage_in,
            current_motor: values.current_motor,
            fault_code: values.fault_code,
        };
    }

    /// What the VESC last reported.
    #[must_use]
    pub fn vesc_report(&self) -> VescReport {
        self.vesc
    }

    /// A GET_IMU_DATA reply to a request sent at `at` \[s\].
    pub fn on_imu(&mut self, at: f64, imu: &ImuData) {
        if !self.use_imu {
            return;
        }
        let Some(yaw_rate) = self.car.yaw_rate(imu).filter(|r| r.is_finite()) else {
            return;
        };
        self.last_imu = Some(at);
        self.estimator
            .observe(&Observation::YawRate(YawRateObservation {
                t: at - self.imu_latency,
                yaw_rate,
            }));
    }

    /// An operator heartbeat. A new operator session counts at once; reordered or replayed
    /// heartbeats ([`Sessions`]) are ignored and counted.
    pub fn on_heartbeat(&mut self, arrival: Arrival) {
        if !self.sessions.admit(&arrival.heartbeat) {
            self.rejections.stale_heartbeats += 1;
            return;
        }
        self.last_enable = arrival.heartbeat.enable.then_some(arrival.at);
    }

    /// Stops the car now (serial failure, shutdown). Returns the transition, if any.
    pub fn stop(&mut self, reason: StopReason) -> Option<Transition> {
        self.driver = None;
        self.failsafe.stop(reason)
    }

    /// Why the car is stopped at `t` \[s\] and the last good values, while it is stopped.
    #[must_use]
    pub fn stop_notice(&self, t: f64) -> Option<StopNotice> {
        Some(self.notice(NoticeKind::Stopped, self.failsafe.reason()?, t))
    }

    /// What keeps the car from arming at `t` \[s\] while the operator holds the deadman, if
    /// anything does.
    #[must_use]
    pub fn not_arming_notice(&self, t: f64) -> Option<StopNotice> {
        let reason = self.failsafe.unhealthy()?;
        let held = reason != StopReason::Deadman && self.last_enable.is_some();
        let waiting =
            !self.failsafe.mode().drives() && self.failsafe.reason() != Some(StopReason::Shutdown);
        (held && waiting).then(|| self.notice(NoticeKind::NotArming, reason, t))
    }

    fn notice(&self, kind: NoticeKind, reason: StopReason, t: f64) -> StopNotice {
        StopNotice {
            kind,
            t,
            reason,
            limits: *self.failsafe.config(),
            loop_gap: self.loop_gap,
            pose: self.last_pose.map(|p| (p.pose, (t - p.at).max(0.0))),
            deadman_age: age(t, self.last_enable),
            motion: self.motion,
            vesc: self.last_vesc.map(|at| (self.vesc, (t - at).max(0.0))),
            imu_age: age(t, self.last_imu),
        }
    }

    /// The Kalman filter's state at `t` \[s\], once it has a pose and while it is finite.
    fn estimate(&self, t: f64) -> Option<VehicleState> {
        let filter = self.estimator.filter();
        filter
            .is_initialised()
            .then(|| filter.estimate_at(t).vehicle_state())
            .filter(|s| s.x.is_finite() && s.y.is_finite() && s.speed().is_finite())
    }

    /// The neutral command: the configured brake current, the servo centred.
    #[must_use]
    pub fn neutral(&self) -> Actuators {
        Actuators::Neutral {
            brake_current: self.brake_current,
            servo: self.car.steering_to_servo(0.0),
        }
    }

    /// One control tick at `t` \[s\].
    pub fn tick(&mut self, t: f64) -> Tick {
        let estimate = self.estimate(t);
        let inputs = Inputs {
            t,
            last_pose: self.last_pose.map(|p| p.at),
            last_vesc: self.last_vesc,
            last_enable: self.last_enable,
            imu_required: self.use_imu,
            last_imu: self.last_imu,
            motion: estimate.map(|s| Motion {
                x: s.x,
                y: s.y,
                speed: s.speed(),
                sideslip: s.sideslip(),
                yaw_rate: s.yaw_rate,
            }),
        };
        self.motion = inputs.motion.or(self.motion);
        self.loop_gap = self.previous_tick.map(|p| t - p);
        self.previous_tick = Some(t);
        let mut transition = self.failsafe.update(&inputs);
        if self.failsafe.mode().drives() && self.driver.is_none() {
            self.start_driver(t);
        }
        let mut output = match (&mut self.driver, self.failsafe.mode().drives()) {
            (Some(d), true) => Some(d.step(&mut self.estimator, t)),
            _ => None,
        };
        let mut actuators = self.neutral();
        if let Some(out) = &output {
            let (w, d) = (out.command.wheel_speed, out.command.steering);
            if w.is_finite() && d.is_finite() {
                actuators = Actuators::Drive {
                    speed_erpm: self.car.erpm_command(w),
                    servo: self.car.steering_to_servo(d),
                };
            } else {
                transition = self.stop(StopReason::NonFinite).or(transition);
                output = None;
            }
        }
        if !self.failsafe.mode().drives() {
            self.driver = None;
        }

        let telemetry = output.map_or_else(|| idle_telemetry(t), |o| o.telemetry);
        // The estimate where the simulator's row has the truth, and no applied actuation (the
        // car's actuators are the real ones); the task at the task's time.
        let state = estimate.unwrap_or_default();
        let row = TraceRow::new(
            t,
            &state,
            &actuators.actuation(&self.car),
            None,
            Some(&telemetry),
            &self.task.at(t - self.armed_at, &state),
        )
        .with_poses_of(self.estimator.filter());
        Tick {
            actuators,
            transition,
            row,
            telemetry: CarTelemetry {
                mode: self.failsafe.mode(),
                stop_reason: self.failsafe.reason(),
                pose_age: age(t, inputs.last_pose),
                vesc_age: age(t, inputs.last_vesc),
                deadman_age: age(t, inputs.last_enable),
                actuators,
                vesc: self.vesc,
                rejections: self.rejections,
                mocap: MocapCounts::default(),
                serial: SerialStats::default(),
                heartbeats_malformed: 0,
                log_dropped: 0,
                loop_period: 0.0,
                loop_compute: 0.0,
                controller: telemetry,
            },
        }
    }

    /// A fresh controller (or excitation script) at arm time `t` \[s\], its task (or
    /// script) starting at `t`, and the estimator's curvature and friction windows restarted
    /// (its filter runs on).
    fn start_driver(&mut self, t: f64) {
        self.task = self.template.reference().clone();
        self.driver = Some(match &self.excite {
            Some(script) => Driver::Excite {
                script: script.clone(),
                start: t,
            },
            None => {
                let mut controller = self.template.clone();
                controller.start_task(t);
                Driver::Controller(controller)
            }
        });
        self.estimator.restart();
        self.armed_at = t;
    }
}

/// The controller's telemetry while it does not run: no estimates, no commands.
fn idle_telemetry(t: f64) -> Telemetry {
    let nan = f64::NAN;
    Telemetry {
        t,
        x: nan,
        y: nan,
        yaw: nan,
        vx: nan,
        vy: nan,
        yaw_rate: nan,
        speed: nan,
        beta: nan,
        beta_ref: nan,
        kappa_est: nan,
        fit_center_x: nan,
        fit_center_y: nan,
        kappa_ref: nan,
        kappa_cmd: nan,
        phi: nan,
        distance: nan,
        mu_est: nan,
        ..Telemetry::default()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::fake_vesc::{FakeVesc, FakeVescConfig};
    use crate::onboard::heartbeat::Heartbeat;
    use crate::vesc::{Decoder, Dialect, Reply};

    const PERIOD: f64 = 0.01;

    fn core() -> Core {
        let text = include_str!("../../../../config/sitl_car.toml");
        let config = OnboardConfig::from_toml_str(text, std::path::Path::new("sitl_car.toml"))
            .unwrap_or_else(|e| panic!("{e}"));
        Core::new(&config).unwrap()
    }

    /// The GET_VALUES and GET_IMU_DATA replies of the fake VESC, fed to `core` at `t`.
    fn vesc(core: &mut Core, t: f64) {
        let mut fake = FakeVesc::new(FakeVescConfig::default()).unwrap();
        let d = Dialect::default();
        for request in [
            Command::GetValues,
            Command::GetImuData {
                mask: ImuData::GYRO,
            },
        ] {
            let reply = fake.push(&request.encode_frame(&d).unwrap(), 0.0);
            let payloads = Decoder::new().push(&reply);
            match Reply::decode(&payloads[0], &d).unwrap() {
                Reply::Values(v) => core.on_values(t, &v),
                Reply::Imu(imu) => core.on_imu(t, &imu),
                other => panic!("{other:?}"),
            }
        }
    }

    /// Feeds `core` fresh inputs at `t`: a pose (unless `pose` is false), telemetry, and a
    /// heartbeat of operator session 1 with sequence `seq`.
    fn feed(core: &mut Core, t: f64, pose: bool, seq: u32) -> Tick {
        feed_as(core, t, pose, 1, seq)
    }

    /// [`feed`] with a heartbeat of operator session `session`.
    fn feed_as(core: &mut Core, t: f64, pose: bool, session: u32, seq: u32) -> Tick {
        if pose {
            core.on_pose(
                t,
                Some(Pose2 {
                    x: 0.0,
                    y: -1.0,
                    yaw: 0.0,
                }),
            );
        }
        vesc(core, t);
        core.on_heartbeat(Arrival {
            at: t,
            heartbeat: Heartbeat {
                enable: true,
                session,
                sequence: seq,
            },
        });
        core.tick(t)
    }

    #[test]
    fn neutral_until_armed_then_drives() {
        let mut c = core();
        let first = feed(&mut c, 0.0, true, 0);
        assert!(matches!(
            first.actuators,
            Actuators::Neutral { brake_current, servo }
                if (brake_current - 4.0).abs() < 1e-12 && (servo - 0.5304).abs() < 1e-12
        ));
        let armed = (1..200).find_map(|k| {
            let t = f64::from(k) * PERIOD;
            let tick = feed(&mut c, t, true, k);
            (!tick.actuators.is_neutral()).then_some((t, tick))
        });
        let (t, tick) = armed.expect("never armed");
        assert!((1.0..1.1).contains(&t), "armed at {t} s");
        assert_eq!(c.mode(), Mode::Driving);
        assert!(tick.telemetry.controller.state_valid);
    }

    #[test]
    fn the_controller_starts_on_the_filter_that_ran_before_the_arm() {
        // Rolling at 0.3 m/s along +x before the arm: the one filter has tracked that all along,
        // so the controller's first estimate has the speed (a filter started at the arm from the
        // last pose would start at rest).
        let mut c = core();
        let mut k = 0;
        let tick = loop {
            let t = f64::from(k) * PERIOD;
            let pose = Pose2 {
                x: 0.3 * t,
                y: -1.0,
                yaw: 0.0,
            };
            c.on_pose(t, Some(pose));
            vesc(&mut c, t);
            c.on_heartbeat(Arrival {
                at: t,
                heartbeat: Heartbeat {
                    enable: true,
                    session: 1,
                    sequence: k,
                },
            });
            let tick = c.tick(t);
            if !tick.actuators.is_neutral() {
                break tick;
            }
            k += 1;
            assert!(k < 200, "never armed");
        };
        let vx = tick.telemetry.controller.vx;
        assert!((vx - 0.3).abs() < 0.01, "vx {vx}");
        assert_eq!(c.estimator.filter().telemetry().poses, u64::from(k) + 1);
    }

    #[test]
    fn jumps_and_invalid_poses_are_rejected_and_do_not_refresh_the_pose() {
        let mut c = core();
        c.on_pose(
            0.0,
            Some(Pose2 {
                x: 0.0,
                y: -1.0,
                yaw: 0.0,
            }),
        );
        c.on_pose(
            0.01,
            Some(Pose2 {
                x: 0.5,
                y: -1.0,
                yaw: 0.0,
            }),
        );
        c.on_pose(0.02, None);
        c.on_pose(
            0.03,
            Some(Pose2 {
                x: f64::NAN,
                y: -1.0,
                yaw: 0.0,
            }),
        );
        let tick = c.tick(0.04);
        assert_eq!(tick.telemetry.rejections.jumped_poses, 1);
        assert_eq!(tick.telemetry.rejections.invalid_poses, 2);
        assert!((tick.telemetry.pose_age.unwrap() - 0.04).abs() < 1e-12);
    }

    #[test]
    fn a_pose_gap_while_driving_stops_with_the_neutral_command() {
        let mut c = core();
        let mut k = 0;
        while c.mode() != Mode::Driving {
            feed(&mut c, f64::from(k) * PERIOD, true, k);
            k += 1;
            assert!(k < 200);
        }
        for _ in 0..15 {
            let tick = feed(&mut c, f64::from(k) * PERIOD, false, k);
            k += 1;
            if tick.actuators.is_neutral() {
                assert_eq!(c.failsafe.reason(), Some(StopReason::MocapLost));
                return;
            }
        }
        panic!("still driving 150 ms after the last pose");
    }

    #[test]
    fn a_second_operator_arms_at_once_whatever_the_first_one_counted_to() {
        // Issue 14 item 1: the first operator ran 60 s (sequence 1200); the second starts at 0.
        let mut c = core();
        let mut k = 0;
        while c.mode() != Mode::Driving {
            feed(&mut c, f64::from(k) * PERIOD, true, 1200 + k);
            k += 1;
            assert!(k < 200);
        }
        // The first operator ends: the deadman stops the car.
        let mut t = f64::from(k) * PERIOD;
        while c.mode() == Mode::Driving {
            c.on_pose(
                t,
                Some(Pose2 {
                    x: 0.0,
                    y: -1.0,
                    yaw: 0.0,
                }),
            );
            vesc(&mut c, t);
            c.tick(t);
            t += PERIOD;
        }
        assert_eq!(c.failsafe.reason(), Some(StopReason::Deadman));
        let stopped_at = t;
        for seq in 0..200 {
            c.on_pose(
                t,
                Some(Pose2 {
                    x: 0.0,
                    y: -1.0,
                    yaw: 0.0,
                }),
            );
            vesc(&mut c, t);
            c.on_heartbeat(Arrival {
                at: t,
                heartbeat: Heartbeat {
                    enable: true,
                    session: 2,
                    sequence: seq,
                },
            });
            c.tick(t);
            if c.mode() == Mode::Driving {
                break;
            }
            t += PERIOD;
        }
        assert_eq!(c.mode(), Mode::Driving, "the second operator never armed");
        assert!(
            t - stopped_at < 1.1,
            "armed {} s after the stop",
            t - stopped_at
        );
        assert_eq!(c.rejections.stale_heartbeats, 0);
        // A replayed heartbeat of the first operator does not count.
        c.on_heartbeat(Arrival {
            at: t,
            heartbeat: Heartbeat {
                enable: false,
                session: 1,
                sequence: 5000,
            },
        });
        assert_eq!(c.rejections.stale_heartbeats, 1);
        assert!(c.last_enable.is_some());
    }

    /// The simulated car's configuration with an `[excite]` table, and its script.
    fn excite_core() -> (Core, Excitation) {
        let text = format!(
            "{}\n[excite]\nfloor = {{ x_min = -5.0, x_max = 5.0, y_min = -5.0, y_max = 5.0 }}\n\
             margin = 2.0\nsteering = 0.35\ngrip_speed = 1.0\ndrift_speed = 5.0\nhold = 0.5\n\
             max_speed = 2.0\n",
            include_str!("../../../../config/sitl_car.toml")
        );
        let config = OnboardConfig::from_toml_str(&text, std::path::Path::new("sitl_car.toml"))
            .unwrap_or_else(|e| panic!("{e}"));
        (
            Core::new(&config).unwrap(),
            config.excite().unwrap().clone(),
        )
    }

    /// Feeds `core` with operator `session` from tick `k` until it has driven `ticks` ticks:
    /// each drive command must be a fresh `script`'s on the row's estimate, on the script's
    /// clock from the arm. Returns the arm's time and the steering commands \[rad\].
    fn drive_script(
        core: &mut Core,
        script: &Excitation,
        k: &mut u32,
        session: u32,
        ticks: usize,
    ) -> (f64, Vec<f64>) {
        let mut fresh = script.clone();
        let (mut armed, mut steering) = (None, Vec::new());
        while steering.len() < ticks {
            let t = f64::from(*k) * PERIOD;
            let tick = feed_as(core, t, true, session, *k);
            *k += 1;
            assert!(*k < 10_000, "never armed");
            let Actuators::Drive { speed_erpm, servo } = tick.actuators else {
                assert!(armed.is_none(), "stopped at {t} s");
                continue;
            };
            let start = *armed.get_or_insert(t);
            let r = &tick.row;
            let expected = fresh.command(t - start, Some(&r.state()));
            assert_eq!(
                speed_erpm,
                core.car.erpm_command(expected.wheel_speed),
                "{t} s"
            );
            assert_eq!(
                servo,
                core.car.steering_to_servo(expected.steering),
                "{t} s"
            );
            // The controller does not run: its columns are the simulator's excite rows'.
            assert!(r.kappa_est.is_nan() && r.beta_ref.is_nan() && r.mu_est.is_nan());
            steering.push(r.steering);
        }
        (armed.unwrap_or_default(), steering)
    }

    #[test]
    fn the_excitation_drives_from_its_beginning_at_every_arm() {
        let (mut c, script) = excite_core();
        let mut k = 0;
        let (first, steering) = drive_script(&mut c, &script, &mut k, 1, 300);
        let mut levels = steering.clone();
        levels.sort_by(f64::total_cmp);
        levels.dedup_by(|a, b| (*a - *b).abs() < 1e-3);
        assert!(levels.len() > 5, "{levels:?}");
        assert!(steering.iter().all(|d| d.abs() <= 0.35 + 1e-9));
        // The deadman released: the neutral command within its timeout.
        let released = f64::from(k) * PERIOD;
        while c.mode().drives() {
            let t = f64::from(k) * PERIOD;
            c.on_pose(
                t,
                Some(Pose2 {
                    x: 0.0,
                    y: -1.0,
                    yaw: 0.0,
                }),
            );
            vesc(&mut c, t);
            c.tick(t);
            k += 1;
            assert!(
                t - released < 0.21,
                "still driving {} s after release",
                t - released
            );
        }
        assert_eq!(c.failsafe.reason(), Some(StopReason::Deadman));
        // A second operator arms again: the script starts over on its own clock.
        let (second, again) = drive_script(&mut c, &script, &mut k, 2, 300);
        assert!(second > first + 3.0, "armed at {first} s and {second} s");
        assert_eq!(again.len(), 300);
    }
}
