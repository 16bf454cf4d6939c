//! The simulated car: a scenario's vehicle and ground, in real time, behind the car's own
//! wires. The VESC is a pseudo-terminal ([`PtyVesc`]) linked at the car config's `vesc.port`;
//! the motion capture is a NatNet server ([`NatNetServer`]) at the config's `mocap.server` and
//! command port, streaming the scenario's noisy, delayed poses at its mocap rate. The unchanged
//! `drift-onboard --config` drives it.
//!
//! The car waits on its start pose (physics frozen, poses streamed) until the first SET_RPM,
//! so that the onboard program can arm; every time in the report and the trace counts from that
//! release. Physics steps 1 ms (RK4) against the wall clock. The VESC's state is the
//! command: SET_RPM sets the wheel speed, a brake current locks the wheels, no command (or the
//! firmware's timeout at 0 A) lets them roll freely; the servo position maps back to steering
//! through `[car]`. The scenario's `[actuators]` ([`drift_model::Actuators`], as in the
//! simulator, here at the 1 ms step) turn that command into what the wheels and the steering
//! do, in every mode (a brake's or free rolling's wheel speed is the target the wheel-speed
//! lag follows); ideal actuators apply it at once. They start at rest
//! ([`Scenario::resting_actuation`]). Each trace row holds the state at the end of a physics
//! step, with that step's command and applied input.
//!
//! Faults for tests: mocap outages (frames not sent), closing the serial line at a given
//! time, a silent IMU (GET_IMU_DATA unanswered) and corrupted VESC replies. At the end (the scenario's duration after release, [`SitlOptions::duration`], or
//! [`SitlOptions::stop`]) it writes the true trajectory (`trace.csv`), its metrics
//! (`metrics.json`) and a report of what reached the pty and the socket (`report.json`).
//!
//! The car's program does not build this crate: it is the simulator's physics and metrics
//! (`drift-sim`) behind the car's wires (`drift-hw`), run as the `drift-sitl` binary or, in
//! tests, on a thread of its own.

mod noise;
pub use noise::filter_mismatches;

use std::collections::VecDeque;
use std::net::SocketAddrV4;
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Duration;

use drift_control::reference::Reference;
use drift_hw::CarConfig;
use drift_hw::clock::MonotonicClock;
use drift_hw::fake_vesc::{CommandKind, FakeVesc, FakeVescConfig, MotorCommand, PtyVesc};
use drift_hw::mocap::natnet::{Frame, NatNetVersion, RigidBody};
use drift_hw::mocap::udp::{MocapConfig, NatNetServer, NatNetServerConfig, VersionSetting};
use drift_hw::mocap::{Pose2, UpAxis};
use drift_hw::onboard::config::OnboardConfig;
use drift_io::scenario::{Scenario, Sensors};
use drift_io::trace::TraceRow;
use drift_model::{Actuation, Actuators, Rk4, VehicleState, wrap_angle};
use drift_sim::metrics::Metrics;
use drift_sim::runner::FrameLosses;
use rand::SeedableRng;
use rand_distr::{Distribution, StandardNormal};
use rand_pcg::Pcg64Mcg;
use serde::Serialize;

/// The physics step \[s\].
const STEP: f64 = 0.001;
/// Trace rows per second of simulated time \[Hz\].
const TRACE_RATE: u32 = 100;
/// Height of the car's rigid body above the ground \[m\].
const BODY_HEIGHT: f64 = 0.1;

/// A window without mocap frames \[s\] (relative to the release).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Outage {
    /// Start \[s\].
    pub start: f64,
    /// Length \[s\].
    pub duration: f64,
}

impl std::str::FromStr for Outage {
    type Err = String;

    /// `START:DURATION` in seconds, for example `20:0.15`.
    fn from_str(s: &str) -> Result<Self, String> {
        let (a, b) = s
            .split_once(':')
            .ok_or_else(|| format!("`{s}`: expected START:DURATION in seconds"))?;
        let parse = |v: &str| {
            v.trim()
                .parse::<f64>()
                .ok()
                .filter(|x| x.is_finite() && *x >= 0.0)
                .ok_or_else(|| format!("`{v}` in `{s}`: expected a finite time >= 0 [s]"))
        };
        Ok(Self {
            start: parse(a)?,
            duration: parse(b)?,
        })
    }
}

/// What can go wrong running the simulated car.
#[derive(Debug, thiserror::Error)]
pub enum SitlError {
    /// The car config's motion capture is not NatNet.
    #[error("the simulated car streams NatNet: set `mocap.system = \"natnet\"` in the car config")]
    NotNatNet,
    /// The simulated VESC or its link at the car config's `vesc.port` cannot be created.
    #[error("linking the simulated VESC at {}: {source}", path.display())]
    Vesc {
        /// The link's path.
        path: PathBuf,
        /// The cause.
        source: drift_hw::Error,
    },
    /// The NatNet server cannot be bound.
    #[error("binding the NatNet server at {addr}: {source}")]
    NatNet {
        /// The command address.
        addr: SocketAddrV4,
        /// The cause.
        source: drift_hw::Error,
    },
    /// The physics step is invalid (a model parameter).
    #[error(transparent)]
    Model(#[from] drift_model::Error),
    /// An output cannot be written.
    #[error("{}: {source}", path.display())]
    Io {
        /// The file or folder.
        path: PathBuf,
        /// The cause.
        source: std::io::Error,
    },
    /// The trace cannot be written.
    #[error(transparent)]
    Trace(#[from] drift_sim::Error),
}

/// What to simulate and where to write.
#[derive(Debug, Clone)]
pub struct SitlOptions {
    /// Simulated time after the release \[s\]; default the scenario's duration.
    pub duration: Option<f64>,
    /// Directory of `trace.csv`, `metrics.json` and `report.json`.
    pub out: PathBuf,
    /// Windows without mocap frames.
    pub outages: Vec<Outage>,
    /// Close the serial line this long after the release \[s\].
    pub close_serial_at: Option<f64>,
    /// Leave GET_IMU_DATA unanswered (a VESC whose IMU is silent).
    pub silent_imu: bool,
    /// Probability that a reply of the VESC has a byte flipped on the line [-].
    pub corrupt_replies: f64,
    /// The clock the run's wall times count on (default: one started with the run), so that
    /// a test can time events of its own against the report.
    pub clock: Option<MonotonicClock>,
    /// Set to end the run early (the binary sets it on SIGINT and SIGTERM).
    pub stop: Arc<AtomicBool>,
}

/// What a run produced.
#[derive(Debug, Clone, PartialEq)]
pub struct Outcome {
    /// What reached the simulated car.
    pub report: Report,
    /// The true trajectory's metrics.
    pub metrics: Metrics,
}

/// What happened around one outage (wall times since the release \[s\]).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct OutageReport {
    /// The outage.
    pub outage: Outage,
    /// When the last frame before it was sent, if any.
    pub last_frame: Option<f64>,
    /// When the first neutral (brake) frame after that arrived, if any.
    pub first_neutral: Option<f64>,
}

/// What reached the simulated car.
#[derive(Debug, Clone, PartialEq, Default, Serialize)]
pub struct Report {
    /// Wall time from the clock's start to the release (first SET_RPM), if it came \[s\].
    pub released_after: Option<f64>,
    /// Simulated time after the release \[s\].
    pub simulated: f64,
    /// Mocap frames sent \[count\].
    pub frames_sent: u64,
    /// SET_RPM frames received \[count\].
    pub set_rpm: u64,
    /// SET_CURRENT_BRAKE frames received \[count\].
    pub set_current_brake: u64,
    /// SET_SERVO_POS frames received \[count\].
    pub set_servo_pos: u64,
    /// GET_VALUES requests received \[count\].
    pub get_values: u64,
    /// Neutral frames received after the last SET_RPM \[count\].
    pub neutral_after_last_drive: u64,
    /// GET_VALUES requests received after the last SET_RPM \[count\].
    pub get_values_after_last_drive: u64,
    /// When the last SET_RPM arrived (since the release) \[s\].
    pub last_drive: Option<f64>,
    /// When the first neutral (brake) frame after the last SET_RPM arrived (since the
    /// release) \[s\].
    pub first_neutral_after_last_drive: Option<f64>,
    /// The outages.
    pub outages: Vec<OutageReport>,
    /// When the serial line was closed (since the release) \[s\].
    pub serial_closed: Option<f64>,
    /// Physics steps that ran more than 5 ms behind the wall clock \[count\].
    pub late_steps: u64,
}

/// The wheel speed [rad/s] the VESC's state gives the model.
fn wheel_speed(motor: MotorCommand, car: &CarConfig, state: &VehicleState, radius: f64) -> f64 {
    match motor {
        MotorCommand::Rpm(erpm) => car.erpm_to_wheel_speed(f64::from(erpm)),
        MotorCommand::Brake(a) | MotorCommand::Timeout { brake_current: a } if a > 0.0 => 0.0,
        // Free rolling: the wheel turns with the ground.
        _ => state.body_velocity().forward / radius,
    }
}

/// The NatNet server's address and version, and the body's ID and axes, from the car config.
fn natnet_setup(
    mocap: &MocapConfig,
) -> Result<(SocketAddrV4, NatNetVersion, i32, UpAxis), SitlError> {
    let MocapConfig::NatNet(c) = mocap else {
        return Err(SitlError::NotNatNet);
    };
    let version = match c.version {
        VersionSetting::Auto => NatNetVersion::new(4, 1),
        VersionSetting::Fixed(v) => v,
    };
    Ok((
        SocketAddrV4::new(c.server, c.command_port),
        version,
        c.rigid_body_id,
        c.up_axis,
    ))
}

/// Runs the simulated car for `scenario` behind the wires of `config`.
///
/// # Errors
/// [`SitlError`]: the pty, its link, or the NatNet socket cannot be created, or the outputs
/// cannot be written.
#[expect(
    clippy::too_many_lines,
    reason = "one real-time schedule, read top to bottom"
)]
pub fn run(
    scenario: &Scenario,
    config: &OnboardConfig,
    options: &SitlOptions,
) -> Result<Outcome, SitlError> {
    let clock = options.clock.unwrap_or_else(MonotonicClock::start);
    let shutdown = &options.stop;
    drift_hw::onboard::realtime::try_set_fifo(config.realtime().priority, "the simulated car");
    let car = *config.car();
    let vesc_error = |source| SitlError::Vesc {
        path: config.vesc().port.clone(),
        source,
    };
    let fake = FakeVesc::new(FakeVescConfig {
        timeout: 0.2,
        timeout_brake_current: config.vesc().brake_current,
        imu: !options.silent_imu,
        ..FakeVescConfig::default()
    })
    .map_err(vesc_error)?;
    let mut link = PtyVesc::with_link(fake, &config.vesc().port).map_err(vesc_error)?;
    if options.corrupt_replies > 0.0 {
        link.corrupt_replies(options.corrupt_replies, scenario.seed)
            .map_err(vesc_error)?;
    }
    let mut pty = Some(link);
    let (command_addr, version, body_id, up) = natnet_setup(config.mocap())?;
    let mut server = NatNetServer::bind(
        NatNetServerConfig {
            command_addr,
            version,
            ..NatNetServerConfig::default()
        },
        clock,
    )
    .map_err(|source| SitlError::NatNet {
        addr: command_addr,
        source,
    })?;
    if !command_addr.ip().is_loopback() {
        eprintln!("note: the simulated car streams from {command_addr}, not a loopback address");
    }

    let vehicle = *scenario.vehicle();
    let radius = vehicle.params().wheel_radius_rear;
    let rk4 = Rk4::new(STEP, 1)?;
    let mut actuators = Actuators::new(scenario.actuators(), STEP, scenario.resting_actuation())?;
    let duration = options.duration.unwrap_or(scenario.duration());
    let (mocap_rate, mocap_latency, position_noise, yaw_noise, drop_fraction, imu_noise, imu_bias) =
        match *scenario.sensors() {
            Sensors::Realistic { mocap, imu } => (
                mocap.rate,
                mocap.latency,
                mocap.position_noise,
                mocap.yaw_noise,
                mocap.drop_fraction,
                imu.noise,
                imu.bias,
            ),
            Sensors::Ideal => (120.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0),
        };
    let mut losses = FrameLosses::new(scenario.seed, drop_fraction);
    let mut rng = Pcg64Mcg::seed_from_u64(scenario.seed);
    let mut normal = move || -> f64 { StandardNormal.sample(&mut rng) };

    let mut state = *scenario.initial();
    let mut report = Report::default();
    let mut outages: Vec<OutageReport> = options
        .outages
        .iter()
        .map(|&outage| OutageReport {
            outage,
            last_frame: None,
            first_neutral: None,
        })
        .collect();
    let mut rows = Vec::new();
    let mut task = scenario.reference().clone();
    let mut in_flight: VecDeque<(f64, Frame)> = VecDeque::new();
    let mut released: Option<f64> = None;
    let mut steps: u64 = 0;
    let mut frames: u64 = 0;
    let mut next = clock.now();
    while !shutdown.load(Ordering::Relaxed) {
        let wait = next - clock.now();
        if wait > 0.0 {
            std::thread::sleep(Duration::from_secs_f64(wait));
        } else if wait < -0.005 {
            report.late_steps += 1;
        }
        next += STEP;
        let wall = clock.now();
        let since = |r: Option<f64>| r.map_or(0.0, |r| wall - r);

        // The VESC: commands in, telemetry out.
        let mut actuation = Actuation::default();
        if let Some(link) = &mut pty {
            let erpm = car.wheel_speed_to_erpm(state.body_velocity().forward / radius);
            let imu_rate = state.yaw_rate + imu_noise * normal() + imu_bias;
            let telemetry = link.fake_mut().telemetry_mut();
            telemetry.speed_erpm =
                erpm.round().clamp(f64::from(i32::MIN), f64::from(i32::MAX)) as i32;
            telemetry.yaw_rate = if car.invert_imu_yaw_rate {
                -imu_rate
            } else {
                imu_rate
            };
            // A client that went away is not the car's problem: keep simulating.
            let _ = link.poll(wall);
            let fake = link.fake();
            let (rpm, brake) = (
                fake.count(CommandKind::SetRpm),
                fake.count(CommandKind::SetCurrentBrake),
            );
            // The report's counts are the previous step's: what is new arrived in this poll.
            if rpm > report.set_rpm {
                released.get_or_insert(wall);
                report.last_drive = Some(since(released));
                report.neutral_after_last_drive = 0;
                report.get_values_after_last_drive = 0;
                report.first_neutral_after_last_drive = None;
            }
            let get_values = fake.count(CommandKind::GetValues);
            if released.is_some() {
                report.get_values_after_last_drive += get_values - report.get_values;
            }
            if brake > report.set_current_brake && released.is_some() {
                report.neutral_after_last_drive += brake - report.set_current_brake;
                let t = since(released);
                report.first_neutral_after_last_drive.get_or_insert(t);
                for o in &mut outages {
                    if t >= o.outage.start && o.first_neutral.is_none() {
                        o.first_neutral = Some(t);
                    }
                }
            }
            actuation = Actuation {
                steering: fake.servo().map_or(0.0, |s| car.servo_to_steering(s)),
                wheel_speed: wheel_speed(fake.motor(wall), &car, &state, radius),
            };
            report.set_rpm = rpm;
            report.set_current_brake = brake;
            report.set_servo_pos = fake.count(CommandKind::SetServoPos);
            report.get_values = get_values;
        }
        let sim = since(released);
        if let (Some(at), Some(_)) = (options.close_serial_at, released)
            && sim >= at
            && pty.is_some()
        {
            pty = None;
            report.serial_closed = Some(sim);
        }

        // Physics, once released.
        if released.is_some() {
            #[expect(
                clippy::cast_precision_loss,
                reason = "step counts stay far below 2^52"
            )]
            let t0 = steps as f64 * STEP;
            let tire = scenario.ground().tire_at(t0, state.x, state.y);
            let applied = actuators.step(&actuation);
            state = vehicle.step(&state, &applied, &tire, &rk4);
            steps += 1;
            if steps.is_multiple_of(u64::from(1000 / TRACE_RATE)) {
                #[expect(
                    clippy::cast_precision_loss,
                    reason = "step counts stay far below 2^52"
                )]
                let t = steps as f64 * STEP;
                rows.push(true_row(
                    t, &state, &actuation, &applied, scenario, &mut task,
                ));
            }
        }

        // Motion capture: capture at the rate, lose `sensors.mocap.drop_fraction` of the frames
        // (the simulator's losses), send after the latency, skip the outages.
        server.poll();
        #[expect(
            clippy::cast_precision_loss,
            reason = "frame counts stay far below 2^52"
        )]
        let due = frames as f64 / mocap_rate;
        if wall >= due {
            frames += 1;
            let pose = Pose2 {
                x: state.x + position_noise * normal(),
                y: state.y + position_noise * normal(),
                yaw: wrap_angle(state.yaw + yaw_noise * normal()),
            };
            let (position, orientation) = up.stream(pose, BODY_HEIGHT);
            let frame = Frame {
                frame_number: i32::try_from(frames % (1 << 31)).unwrap_or_default(),
                rigid_bodies: vec![RigidBody {
                    id: body_id,
                    position,
                    orientation,
                    mean_error: 0.0002,
                    tracking_valid: true,
                    params: 1,
                }],
                timecode: 0,
                timecode_sub: 0,
                timestamp: wall,
                camera_mid_exposure_ticks: 0,
                camera_data_received_ticks: 0,
                transmit_ticks: 0,
                precision_timestamp: None,
                params: 0,
            };
            if !losses.next_lost() {
                in_flight.push_back((wall + mocap_latency, frame));
            }
        }
        while in_flight.front().is_some_and(|(at, _)| *at <= wall) {
            let Some((_, frame)) = in_flight.pop_front() else {
                break;
            };
            let t = since(released);
            let silent = released.is_some()
                && outages
                    .iter()
                    .any(|o| t >= o.outage.start && t < o.outage.start + o.outage.duration);
            if !silent && server.send_frame(&frame).is_ok() {
                report.frames_sent += 1;
                for o in &mut outages {
                    if t < o.outage.start {
                        o.last_frame = Some(t);
                    }
                }
            }
        }
        if released.is_some() && sim >= duration {
            break;
        }
    }
    report.released_after = released;
    report.simulated = {
        #[expect(
            clippy::cast_precision_loss,
            reason = "step counts stay far below 2^52"
        )]
        let t = steps as f64 * STEP;
        t
    };
    report.outages = outages;
    drop(pty);
    let metrics = write_outputs(&options.out, scenario, &rows, &report)?;
    Ok(Outcome { report, metrics })
}

/// A trace row of the true state under the command `a` and the applied input `applied` (no
/// estimator signals; the task's β_ref for the settling metric).
fn true_row(
    t: f64,
    s: &VehicleState,
    a: &Actuation,
    applied: &Actuation,
    scenario: &Scenario,
    task: &mut Reference,
) -> TraceRow {
    let guidance = task.at(t, s);
    TraceRow {
        beta_ref: scenario.controller().sideslip.beta_ref
            * guidance.direction().sign()
            * guidance.sideslip_scale(),
        ..TraceRow::new(t, s, a, Some(applied), None, &guidance)
    }
}

/// Writes `trace.csv`, `metrics.json` and `report.json` into `dir`; returns the metrics.
fn write_outputs(
    dir: &Path,
    scenario: &Scenario,
    rows: &[TraceRow],
    report: &Report,
) -> Result<Metrics, SitlError> {
    let io = |path: &Path| {
        let path = path.to_path_buf();
        move |source| SitlError::Io { path, source }
    };
    std::fs::create_dir_all(dir).map_err(io(dir))?;
    drift_sim::csv_trace::write_csv(rows, &dir.join("trace.csv"))?;
    let events: Vec<f64> = scenario.ground().changes.iter().map(|c| c.at).collect();
    let metrics = drift_sim::metrics::compute(rows, scenario.metrics(), &events);
    let write_json = |name: &str, json: Result<Vec<u8>, serde_json::Error>| {
        let path = dir.join(name);
        let bytes = json.map_err(std::io::Error::from).map_err(io(&path))?;
        std::fs::write(&path, bytes).map_err(io(&path))
    };
    write_json("metrics.json", serde_json::to_vec_pretty(&metrics))?;
    write_json("report.json", serde_json::to_vec_pretty(report))?;
    Ok(metrics)
}
