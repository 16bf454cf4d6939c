//! The onboard program's I/O around [`Core`]: the serial link, the mocap and heartbeat
//! threads, the log thread, the watchdog thread, signals, and the 100 Hz schedule.
//!
//! Each tick: drain the mocap and heartbeat queues, read the VESC's replies, [`Core::tick`],
//! then one write with the two actuator commands and the GET_VALUES and GET_IMU_DATA requests
//! whose replies the next tick reads (stamped with the time of their request: the VESC answers
//! within a millisecond, so the IMU sample is that old, not a period). The watchdog thread shares a copy of the serial
//! descriptor: if the loop misses its tick by more than `watchdog` (a stall in the estimator,
//! the log, the OS), it sends the neutral command itself every period until the loop is back.
//!
//! Exit: SIGINT or SIGTERM (or `--duration`) stops the car, sends `stop_frames` neutral frames
//! one period apart and brakes on until the wheels are still or `stop_wait` has passed
//! (`Stopping`), finishes the log and returns success; a failed serial link stops the car,
//! finishes the log and returns an error (a non-zero exit).

use std::collections::BTreeMap;
use std::path::PathBuf;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::time::Duration;

use drift_io::record::RecorderOptions;

use super::config::OnboardConfig;
use super::core::Core;
use super::error::RunError;
use super::failsafe::{Mode, StopReason, Transition};
use super::heartbeat::HeartbeatReceiver;
use super::log::{Event, LogSummary, LogThread, Step};
use super::notice::NotArmingThrottle;
use super::rejected::RejectionReport;
use super::watchdog::Watchdog;
use crate::clock::MonotonicClock;
use crate::mocap::udp::MocapReceiver;
use crate::serial::VescSerial;
use crate::vesc::{Command, ImuData, Reply};

/// How a run ended.
#[derive(Debug, Clone, PartialEq)]
pub struct Outcome {
    /// The log's path.
    pub log: PathBuf,
    /// What the log thread wrote.
    pub summary: LogSummary,
    /// Ticks run \[count\].
    pub ticks: u64,
    /// Ticks that started more than 20 % of a period late \[count\].
    pub late_ticks: u64,
    /// Longest time between two ticks \[s\].
    pub max_period: f64,
    /// Times the watchdog thread sent the stop on its own \[count\].
    pub watchdog_stops: u64,
}

/// Options of one run besides the configuration.
#[derive(Debug, Clone, Default)]
pub struct RunOptions {
    /// The log file; default `<log.dir>/drift-<unix seconds>.mcap`.
    pub log: Option<PathBuf>,
    /// Stop after this long \[s\] (as if interrupted); default: run until a signal.
    pub duration: Option<f64>,
}

/// The run's metadata: the configuration and what the VESC said about itself.
fn metadata(config: &OnboardConfig, firmware: &str) -> BTreeMap<String, String> {
    BTreeMap::from([
        (
            "config_path".to_owned(),
            config.path().display().to_string(),
        ),
        ("config".to_owned(), config.text().to_owned()),
        ("vesc_firmware".to_owned(), firmware.to_owned()),
        (
            "program".to_owned(),
            format!("drift-onboard {}", env!("CARGO_PKG_VERSION")),
        ),
    ])
}

/// The stop sequence (reliability.md §2.1): `stop_frames` neutral frames one period apart,
/// then braking on while the wheels turn faster than `stopped_wheel_speed`, for at most
/// `stop_wait`. Every frame asks for GET_VALUES, whose replies feed the core.
struct Stopping<'a> {
    clock: MonotonicClock,
    /// The loop's tick for the watchdog (the sequence keeps it fresh).
    last_tick: &'a AtomicU64,
    /// One frame per period \[s\].
    period: f64,
}

/// How the stop sequence ended.
struct StopEnd {
    /// The sequence's length \[s\].
    took: f64,
    /// The last wheel speed the VESC reported during it [rad/s], if it reported any.
    wheel_speed: Option<f64>,
    /// Motor speed of that report \[ERPM\].
    speed_erpm: i32,
    /// Whether the wheels came to rest.
    still: bool,
}

impl std::fmt::Display for StopEnd {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match (self.wheel_speed, self.still) {
            (Some(w), true) => write!(
                f,
                "drift-onboard: the wheels are still ({w:.2} rad/s, {} ERPM) {:.3} s after the \
                 stop",
                self.speed_erpm, self.took
            ),
            (Some(w), false) => write!(
                f,
                "drift-onboard: the wheels still turn at {w:.2} rad/s ({} ERPM) {:.3} s after \
                 the stop ([vesc] stop_wait); the VESC's timeout brake (timeout_msec, \
                 timeout_brake_current) holds them from here",
                self.speed_erpm, self.took
            ),
            (None, _) => write!(
                f,
                "drift-onboard: no wheel speed from the VESC in the {:.3} s after the stop; the \
                 VESC's timeout brake (timeout_msec, timeout_brake_current) holds the wheels \
                 from here",
                self.took
            ),
        }
    }
}

impl Stopping<'_> {
    fn run(
        &self,
        serial: &mut VescSerial,
        core: &mut Core,
        config: &OnboardConfig,
    ) -> Result<StopEnd, crate::Error> {
        let [brake, servo] = core.neutral().commands();
        let frame = [brake, servo, Command::GetValues];
        let start = self.clock.now();
        let mut replies = Vec::with_capacity(4);
        let mut reported: Option<(f64, i32)> = None;
        let mut frames = 0;
        let mut asked = start;
        let mut next = start;
        loop {
            sleep_until(&self.clock, next);
            let t = self.clock.now();
            self.last_tick.store(t.to_bits(), Ordering::Relaxed);
            replies.clear();
            serial.poll_into(&mut replies)?;
            for reply in &replies {
                if let Reply::Values(values) = reply {
                    core.on_values(asked, values);
                    let report = core.vesc_report();
                    reported = Some((report.wheel_speed, report.speed_erpm));
                }
            }
            let still = reported.is_some_and(|(w, _)| w.abs() <= config.vesc().stopped_wheel_speed);
            let waited = t - start
                >= f64::from(config.vesc().stop_frames) * self.period + config.vesc().stop_wait;
            if frames >= config.vesc().stop_frames && (still || waited) {
                return Ok(StopEnd {
                    took: t - start,
                    wheel_speed: reported.map(|(w, _)| w),
                    speed_erpm: reported.map_or(0, |(_, e)| e),
                    still,
                });
            }
            serial.send_all(&frame)?;
            asked = self.clock.now();
            frames += 1;
            next += self.period;
        }
    }
}

/// Prints why the car stopped (one line on stderr) if `transition` at `t` \[s\] stopped it.
fn announce_stop(core: &Core, transition: Option<Transition>, t: f64) {
    if transition.is_some_and(|tr| tr.to == Mode::Stopped)
        && let Some(notice) = core.stop_notice(t)
    {
        eprintln!("{notice}");
    }
}

/// Sleeps until `t` \[s\] on `clock`.
fn sleep_until(clock: &MonotonicClock, t: f64) {
    let wait = t - clock.now();
    if wait > 0.0 {
        std::thread::sleep(Duration::from_secs_f64(wait));
    }
}

/// Runs the car until a signal, `options.duration`, or a serial failure.
///
/// # Errors
/// Setup failures (serial port, firmware handshake, sockets, log file) before the loop starts,
/// with the car never commanded; a serial failure during the run (after the stop and the log's
/// finish); a log that could not be finished.
#[expect(
    clippy::too_many_lines,
    reason = "one schedule, read top to bottom; its parts are the modules it calls"
)]
pub fn run(config: &OnboardConfig, options: &RunOptions) -> Result<Outcome, RunError> {
    let clock = MonotonicClock::start();
    let shutdown = Arc::new(AtomicBool::new(false));
    for signal in [signal_hook::consts::SIGINT, signal_hook::consts::SIGTERM] {
        signal_hook::flag::register(signal, Arc::clone(&shutdown)).map_err(RunError::Signals)?;
    }
    let port = config.vesc().port.to_string_lossy().into_owned();
    let mut serial =
        VescSerial::open(&port, config.vesc().baud).map_err(|source| RunError::OpenVesc {
            port: port.clone(),
            source,
        })?;
    let dialect = serial
        .query_firmware(Duration::from_secs(1))
        .map_err(|source| RunError::Firmware {
            port: port.clone(),
            source,
        })?;
    let firmware = format!("{}.{:02}", dialect.major, dialect.minor);
    let log_path = match &options.log {
        Some(path) => path.clone(),
        None => {
            std::fs::create_dir_all(&config.log().dir).map_err(|source| RunError::LogDir {
                path: config.log().dir.clone(),
                source,
            })?;
            config
                .log()
                .dir
                .join(format!("drift-{}.mcap", crate::clock::unix_seconds()))
        }
    };
    let recorder = RecorderOptions {
        chunk_size: config.log().chunk_size,
        ..RecorderOptions::for_vehicle(config.vehicle().params())
    };
    let mut log = LogThread::spawn(
        &log_path,
        recorder,
        config.log().flush_period,
        config.log().queue,
        metadata(config, &firmware),
    )
    .map_err(|source| RunError::CreateLog {
        path: log_path.clone(),
        source,
    })?;
    // The log thread (compression, disk) keeps the normal scheduler; the loop and the threads
    // started from here on (mocap, heartbeat, watchdog) inherit the real-time one.
    super::realtime::try_set_fifo(config.realtime().priority, "the control loop");
    let (mocap, poses) = MocapReceiver::start(config.mocap(), clock).map_err(RunError::Mocap)?;
    let heartbeats =
        HeartbeatReceiver::spawn(config.operator().listen, clock).map_err(|source| {
            RunError::Operator {
                addr: config.operator().listen,
                source,
            }
        })?;

    let mut core = Core::new(config).map_err(RunError::Config)?;
    let period = config.controller().config().period;
    let last_tick = Arc::new(AtomicU64::new(clock.now().to_bits()));
    let watchdog = Watchdog::spawn(
        serial
            .try_clone_writer()
            .map_err(|source| RunError::OpenVesc {
                port: port.clone(),
                source,
            })?,
        core.neutral().commands(),
        Arc::clone(&last_tick),
        clock,
        config.failsafe().watchdog,
        period,
    )
    .map_err(RunError::Watchdog)?;

    let requests = [
        Command::GetValues,
        Command::GetImuData {
            mask: ImuData::GYRO,
        },
    ];
    let mut replies = Vec::with_capacity(8);
    let mut ticks = 0u64;
    let mut late_ticks = 0u64;
    let mut serial_error = None;
    // When this tick's requests went out: the VESC answers within a millisecond, sampling its
    // IMU as it does, and the next tick reads the replies; they are stamped with this time.
    let mut asked = clock.now();
    let mut previous = asked;
    let mut max_period = 0.0_f64;
    let mut not_arming = NotArmingThrottle::default();
    let mut rejected = RejectionReport::new(config.mocap());
    eprintln!(
        "drift-onboard: running at {:.0} Hz; VESC firmware {firmware}; log {}",
        1.0 / period,
        log_path.display()
    );
    let mut next = clock.now();
    let end = options.duration.map(|d| next + d);
    loop {
        sleep_until(&clock, next);
        let t = clock.now();
        if t - next > 0.2 * period {
            late_ticks += 1;
        }
        last_tick.store(t.to_bits(), Ordering::Relaxed);
        if shutdown.load(Ordering::Relaxed) || end.is_some_and(|e| t >= e) {
            break;
        }
        for sample in poses.try_iter() {
            core.on_pose(sample.received_at, sample.pose);
        }
        for arrival in heartbeats.drain() {
            core.on_heartbeat(arrival);
        }
        replies.clear();
        if let Err(e) = serial.poll_into(&mut replies) {
            serial_error = Some(e);
            break;
        }
        for reply in &replies {
            match reply {
                Reply::Values(values) => core.on_values(asked, values),
                Reply::Imu(imu) => core.on_imu(asked, imu),
                Reply::FwVersion(_) | Reply::Other { .. } => {}
            }
        }
        let mut tick = core.tick(t);
        let [a, b] = tick.actuators.commands();
        if let Err(e) = serial.send_all(&[a, b, requests[0], requests[1]]) {
            serial_error = Some(e);
            break;
        }
        asked = clock.now();
        tick.telemetry.log_dropped = log.dropped();
        tick.telemetry.mocap = mocap.counts();
        tick.telemetry.serial = serial.stats();
        tick.telemetry.heartbeats_malformed = heartbeats.malformed();
        for line in rejected.lines(t, &tick.telemetry, || mocap.sightings()) {
            eprintln!("{line}");
        }
        tick.telemetry.loop_period = t - previous;
        max_period = max_period.max(t - previous);
        tick.telemetry.loop_compute = asked - t;
        previous = t;
        announce_stop(&core, tick.transition, t);
        if let Some(notice) = not_arming.admit(core.not_arming_notice(t)) {
            eprintln!("{notice}");
        }
        let event = tick.transition.map(|transition| Event { t, transition });
        log.step(
            Step {
                row: tick.row,
                telemetry: tick.telemetry,
            },
            event,
        );
        ticks += 1;
        next += period;
        if clock.now() > next + period {
            next = clock.now(); // fell more than a period behind: restart the schedule
        }
    }

    let t = clock.now();
    let reason = if serial_error.is_some() {
        StopReason::SerialLost
    } else {
        StopReason::Shutdown
    };
    let transition = core.stop(reason);
    announce_stop(&core, transition, t);
    let mut tick = core.tick(t);
    tick.telemetry.log_dropped = log.dropped();
    tick.telemetry.mocap = mocap.counts();
    tick.telemetry.serial = serial.stats();
    tick.telemetry.heartbeats_malformed = heartbeats.malformed();
    log.step(
        Step {
            row: tick.row,
            telemetry: tick.telemetry,
        },
        transition.map(|transition| Event { t, transition }),
    );
    if serial_error.is_none() {
        let stopping = Stopping {
            clock,
            last_tick: &last_tick,
            period,
        };
        match stopping.run(&mut serial, &mut core, config) {
            Ok(end) => eprintln!("{end}"),
            Err(e) => serial_error = Some(e),
        }
    }
    let watchdog_stops = watchdog.finish();
    drop(mocap);
    drop(heartbeats);
    let summary = log.finish().map_err(|source| RunError::FinishLog {
        path: log_path.clone(),
        source,
    })?;
    if let Some(source) = serial_error {
        return Err(RunError::Serial {
            port,
            log: log_path,
            source,
        });
    }
    Ok(Outcome {
        log: log_path,
        summary,
        ticks,
        late_ticks,
        max_period,
        watchdog_stops,
    })
}
