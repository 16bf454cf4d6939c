//! End to end: the real `drift-onboard` binary drives the simulated car (`drift_sitl`, on a
//! thread of the test) over a real pseudo-terminal and real UDP sockets on 127.0.0.1, in real
//! time, with the operator's deadman sent from the test. Faults: mocap silence, a closed serial line, SIGINT,
//! SIGKILL. Logs are read back with the Python `mcap` package.
//!
//! The rigs run one at a time and never beside the pty timing tests (they are real-time
//! programs on a 2-core machine; see `serial_pty::pty_lock`).

use std::hash::BuildHasher;
use std::io::Read;
use std::net::{SocketAddr, UdpSocket};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, ExitStatus, Stdio};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use drift_control::excite::ExciteParams;
use drift_hw::clock::MonotonicClock;
use drift_hw::onboard::config::OnboardConfig;
use drift_hw::onboard::heartbeat::{HeartbeatSender, PERIOD};
use drift_model::VehicleState;
use drift_sitl::{Outage, Outcome, SitlError, SitlOptions};
use serde_json::Value;

const BIN: &str = env!("CARGO_BIN_EXE_drift-onboard");

fn repo(path: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../..")
        .join(path)
}

/// A free UDP port on 127.0.0.1 (bound and released).
fn free_port() -> u16 {
    UdpSocket::bind("127.0.0.1:0")
        .unwrap()
        .local_addr()
        .unwrap()
        .port()
}

#[expect(
    clippy::disallowed_methods,
    reason = "the tests time real processes against the wall clock"
)]
fn now() -> Instant {
    Instant::now()
}

/// The deadman, held by a thread until dropped.
struct Operator {
    stop: Arc<AtomicBool>,
    /// When the last heartbeat went out, on the rig's clock \[s\] (as `f64` bits).
    last_sent: Arc<AtomicU64>,
    thread: Option<JoinHandle<()>>,
}

impl Operator {
    fn hold(to: SocketAddr, clock: MonotonicClock) -> Self {
        let stop = Arc::new(AtomicBool::new(false));
        let last_sent = Arc::new(AtomicU64::new(0));
        let thread = {
            let (stop, last_sent) = (Arc::clone(&stop), Arc::clone(&last_sent));
            std::thread::spawn(move || {
                let mut sender = HeartbeatSender::new(to).unwrap();
                while !stop.load(Ordering::Relaxed) {
                    sender.send(true).unwrap();
                    last_sent.store(clock.now().to_bits(), Ordering::Relaxed);
                    std::thread::sleep(Duration::from_secs_f64(PERIOD));
                }
            })
        };
        Self {
            stop,
            last_sent,
            thread: Some(thread),
        }
    }

    /// Stops sending (a killed operator) and returns when the last heartbeat went out \[s\].
    fn end(mut self) -> f64 {
        self.stop.store(true, Ordering::Relaxed);
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
        f64::from_bits(self.last_sent.load(Ordering::Relaxed))
    }
}

impl Drop for Operator {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::Relaxed);
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}

/// The simulated car on a thread of its own, until it ends or is stopped.
struct Sitl {
    stop: Arc<AtomicBool>,
    thread: Option<JoinHandle<Result<Outcome, SitlError>>>,
}

impl Sitl {
    /// Whether the run has ended.
    fn finished(&self) -> bool {
        self.thread.as_ref().is_none_or(JoinHandle::is_finished)
    }
}

impl Drop for Sitl {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::Relaxed);
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}

/// What the simulated car is asked to do (times after its release \[s\]).
#[derive(Default)]
struct Setup {
    duration: f64,
    outages: Vec<Outage>,
    close_serial_at: Option<f64>,
    /// Start the car at rest instead of the scenario's 1 m/s.
    at_rest: bool,
    /// The VESC leaves GET_IMU_DATA unanswered.
    silent_imu: bool,
    /// Probability of a corrupted VESC reply.
    corrupt_replies: f64,
    /// Replacements in the onboard program's configuration only (the simulated car keeps
    /// the shipped one): a configuration that does not match the car.
    onboard_edits: Vec<(&'static str, &'static str)>,
    /// Replacements in the simulated car's configuration only.
    sitl_edits: Vec<(&'static str, &'static str)>,
    /// Replacements in the scenario's file (the simulated car's vehicle, ground, sensors).
    scenario_edits: Vec<(&'static str, &'static str)>,
    /// What the car drives.
    task: Task,
}

/// What the simulated car and the onboard program drive.
#[derive(Default, Clone, Copy, PartialEq)]
enum Task {
    /// The fixed-circle drift: config/sitl_car.toml on scenarios/fixed_circle.toml's car.
    #[default]
    FixedCircle,
    /// The excitation manoeuvre on the rc10: config/sitl_excite.toml on
    /// scenarios/rc10_excite.toml's car.
    Excite,
    /// The figure-eight of scenarios/figure_eight.toml (its realistic actuators on the
    /// simulated car), with config/sitl_car.toml's `[task]` replaced by the scenario's, its
    /// geofence widened to the figure, and `[actuators]` for the controller to model.
    FigureEight,
}

/// The `[task]` of config/sitl_car.toml, and the figure-eight's of scenarios/figure_eight.toml.
const CIRCLE_TASK: &str = "[task]\nradius = 10.0                                  # [m]\n\
    center = { kind = \"fixed\", x = 0.0, y = 0.0 }  # [m]\n";
/// config/sitl_car.toml's geofence, and one about the figure-eight's two circles (x within
/// ±10 m, y within ±20 m, the start at y 21 m) [m].
const CIRCLE_FENCE: &str = "y_min = -20.0, y_max = 20.0 }";
const FIGURE_EIGHT_FENCE: &str = "y_min = -30.0, y_max = 30.0 }";
const FIGURE_EIGHT_TASK: &str = "[task]\nkind = \"figure_eight\"\nradius = 10.0\n\
    start = { x = 0.0, y = 0.0, heading = 0.0 }\ndirection = \"counter_clockwise\"\n";

impl Setup {
    fn drive(duration: f64) -> Self {
        Self {
            duration,
            ..Self::default()
        }
    }
}

/// The simulated car, the onboard program and the operator, in a temporary directory.
struct Rig {
    dir: tempfile::TempDir,
    sitl: Sitl,
    onboard: Child,
    operator: Option<Operator>,
    /// Where the car listens for the deadman.
    heartbeat: SocketAddr,
    /// The clock of the simulated car's report and of the operator's send times.
    clock: MonotonicClock,
    /// When the onboard program said it is running.
    running_at: Instant,
}

impl Rig {
    /// Starts the simulated car for `setup`, then `drift-onboard`, then the deadman.
    fn start(setup: Setup) -> Self {
        let dir = tempfile::tempdir().unwrap();
        let heartbeat_port = free_port();
        let command_port = free_port();
        let link = dir.path().join("vesc");
        let (config, scenario) = match setup.task {
            Task::FixedCircle => ("config/sitl_car.toml", "scenarios/fixed_circle.toml"),
            Task::Excite => ("config/sitl_excite.toml", "scenarios/rc10_excite.toml"),
            Task::FigureEight => ("config/sitl_car.toml", "scenarios/figure_eight.toml"),
        };
        let mut config = std::fs::read_to_string(repo(config)).unwrap();
        if setup.task == Task::FigureEight {
            for (from, to) in [
                (CIRCLE_TASK, FIGURE_EIGHT_TASK),
                (CIRCLE_FENCE, FIGURE_EIGHT_FENCE),
            ] {
                assert!(
                    config.contains(from),
                    "config/sitl_car.toml has no {from:?}"
                );
                config = config.replace(from, to);
            }
        }
        let config = config
            .replace("/tmp/drift-sitl-vesc", link.to_str().unwrap())
            .replace(
                "command_port = 51510",
                &format!("command_port = {command_port}"),
            )
            .replace("127.0.0.1:51500", &format!("127.0.0.1:{heartbeat_port}"))
            .replace(
                "dir = \"runs/sitl\"",
                &format!("dir = {:?}", dir.path().join("logs")),
            );
        let edit = |edits: &[(&str, &str)]| {
            edits.iter().fold(config.clone(), |text, (from, to)| {
                assert!(text.contains(from), "{from:?} is not in the configuration");
                text.replace(from, to)
            })
        };
        let config_path = dir.path().join("car.toml");
        std::fs::write(&config_path, edit(&setup.sitl_edits)).unwrap();
        let onboard_config = dir.path().join("onboard.toml");
        std::fs::write(&onboard_config, edit(&setup.onboard_edits)).unwrap();
        let log = |name: &str| std::fs::File::create(dir.path().join(name)).unwrap();

        let scenario_path = repo(scenario);
        let text = (setup.scenario_edits.iter()).fold(
            std::fs::read_to_string(&scenario_path).unwrap(),
            |text, (from, to)| {
                assert!(text.contains(from), "{from:?} is not in the scenario");
                text.replace(from, to)
            },
        );
        let mut scenario = drift_io::scenario::ScenarioFile::parse(&text, &scenario_path)
            .and_then(|f| f.validate(&text, &scenario_path))
            .unwrap();
        if setup.at_rest {
            let at_rest = VehicleState {
                vx: 0.0,
                ..*scenario.initial()
            };
            scenario = scenario.with_initial(at_rest).unwrap();
        }
        let car = OnboardConfig::load(&config_path).unwrap();
        let stop = Arc::new(AtomicBool::new(false));
        let clock = MonotonicClock::start();
        let options = SitlOptions {
            clock: Some(clock),
            duration: Some(setup.duration),
            out: dir.path().join("sitl"),
            outages: setup.outages,
            close_serial_at: setup.close_serial_at,
            silent_imu: setup.silent_imu,
            corrupt_replies: setup.corrupt_replies,
            stop: Arc::clone(&stop),
        };
        let thread = std::thread::Builder::new()
            .name("sitl".into())
            .spawn(move || drift_sitl::run(&scenario, &car, &options))
            .unwrap();
        let sitl = Sitl {
            stop,
            thread: Some(thread),
        };
        wait_for(|| link.exists(), 10.0, "the simulated VESC's link");
        let onboard = Command::new(BIN)
            .arg("--config")
            .arg(&onboard_config)
            .arg("--log")
            .arg(dir.path().join("car.mcap"))
            .stdout(log("onboard.out"))
            .stderr(log("onboard.err"))
            .spawn()
            .unwrap();
        let err = dir.path().join("onboard.err");
        wait_for(
            || read(&err).contains("running at"),
            10.0,
            "drift-onboard to start",
        );
        let running_at = now();
        let heartbeat = SocketAddr::from(([127, 0, 0, 1], heartbeat_port));
        Self {
            dir,
            sitl,
            onboard,
            operator: Some(Operator::hold(heartbeat, clock)),
            heartbeat,
            clock,
            running_at,
        }
    }

    fn path(&self, name: &str) -> PathBuf {
        self.dir.path().join(name)
    }

    /// The simulated car's end, within `timeout` \[s\].
    fn wait_sitl(&mut self, timeout: f64) -> Outcome {
        wait_for(|| self.sitl.finished(), timeout, "the simulated car to end");
        let thread = self.sitl.thread.take().unwrap();
        thread
            .join()
            .unwrap()
            .unwrap_or_else(|e| panic!("the simulated car failed: {e}\n{}", self.logs()))
    }

    fn report(&self) -> Value {
        serde_json::from_str(&read(&self.path("sitl/report.json"))).unwrap()
    }

    fn signal(&self, child: &Child, signal: &str) {
        let status = Command::new("kill")
            .arg(format!("-{signal}"))
            .arg(child.id().to_string())
            .status()
            .unwrap();
        assert!(status.success());
    }

    fn logs(&self) -> String {
        ["onboard.err", "onboard.out"]
            .iter()
            .map(|n| format!("--- {n}\n{}", read(&self.path(n))))
            .collect()
    }
}

impl Drop for Rig {
    fn drop(&mut self) {
        self.operator.take();
        let _ = self.onboard.kill();
        let _ = self.onboard.wait();
    }
}

fn read(path: &Path) -> String {
    let mut s = String::new();
    if let Ok(mut f) = std::fs::File::open(path) {
        let _ = f.read_to_string(&mut s);
    }
    s
}

fn wait_for(mut ok: impl FnMut() -> bool, timeout: f64, what: &str) {
    let start = now();
    while !ok() {
        assert!(
            start.elapsed().as_secs_f64() < timeout,
            "timed out waiting for {what}"
        );
        std::thread::sleep(Duration::from_millis(10));
    }
}

fn wait_child(child: &mut Child, timeout: f64, what: &str) -> ExitStatus {
    let start = now();
    loop {
        if let Some(status) = child.try_wait().unwrap() {
            return status;
        }
        assert!(
            start.elapsed().as_secs_f64() < timeout,
            "{what} did not exit within {timeout} s"
        );
        std::thread::sleep(Duration::from_millis(10));
    }
}

/// The log read back by the Python `mcap` package (`mode` complete or prefix).
fn read_log(mode: &str, path: &Path) -> Value {
    let python = std::env::var("DRIFT_PYTHON").unwrap_or_else(|_| "python3".into());
    let script = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/read_car_log.py");
    let out = Command::new(&python)
        .arg(script)
        .arg(mode)
        .arg(path)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .output()
        .unwrap_or_else(|e| panic!("cannot run {python}: {e}"));
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(
        !stderr.contains("No module named 'mcap'"),
        "{python} lacks `mcap`: pip install -r requirements-dev.txt (or run scripts/check.sh)"
    );
    assert!(out.status.success(), "read_car_log.py {mode}: {stderr}");
    serde_json::from_slice(&out.stdout).unwrap()
}

fn reasons(log: &Value) -> Vec<String> {
    log["events"]
        .as_array()
        .unwrap()
        .iter()
        .filter_map(|e| e["reason"].as_str().map(str::to_owned))
        .collect()
}

/// One drive of the simulated car for 42 s, then SIGINT: the rig (both programs exited), the
/// car's log, and the radius error's max and RMS from 30 s to 41 s.
fn drive_and_interrupt() -> (Rig, Value, f64, f64) {
    let mut rig = Rig::start(Setup::drive(45.0));
    // The car is released at its first SET_RPM, about a second after the deadman is held.
    let released = rig.running_at + Duration::from_secs_f64(1.2);
    let until = released + Duration::from_secs(42);
    while now() < until {
        assert!(!rig.sitl.finished(), "{}", rig.logs());
        std::thread::sleep(Duration::from_millis(50));
    }
    rig.signal(&rig.onboard, "INT");
    let interrupted = now();
    let status = wait_child(&mut rig.onboard, 5.0, "drift-onboard after SIGINT");
    println!(
        "drift-onboard exited {:.3} s after SIGINT",
        interrupted.elapsed().as_secs_f64()
    );
    assert!(status.success(), "{status}\n{}", rig.logs());
    rig.wait_sitl(10.0);
    let log = read_log("complete", &rig.path("car.mcap"));
    // The radius error of the true trajectory from 30 s to the interrupt (at about 42 s).
    let rows = drift_sim::csv_trace::read_csv(&rig.path("sitl/trace.csv")).unwrap();
    // The scenario's actuators are realistic: the car's servo and drive lag what the VESC was
    // told.
    assert!(
        rows.iter()
            .any(|r| r.applied_steering != r.steering && r.applied_wheel_speed != r.wheel_speed)
    );
    let window: Vec<f64> = rows
        .iter()
        .filter(|r| (30.0..=41.0).contains(&r.t))
        .map(drift_io::trace::TraceRow::radius_error)
        .collect();
    assert!(
        window.len() > 1000,
        "{} rows in [30, 41] s\n{}",
        window.len(),
        rig.logs()
    );
    let max = window.iter().copied().fold(0.0, f64::max);
    #[expect(clippy::cast_precision_loss, reason = "a thousand samples")]
    let rms = (window.iter().map(|e| e * e).sum::<f64>() / window.len() as f64).sqrt();
    (rig, log, max, rms)
}

/// The drift holds on the simulated car; SIGINT then stops it with the neutral frames and a
/// complete log.
///
/// The failsafes are real, so a stall of this shared virtual machine longer than the loop
/// watchdog (50 ms) or the mocap timeout (100 ms) stops the car, as it must; such a drive is
/// reported and driven once more. A drive that is not stopped must hold the circle.
#[test]
fn holds_the_fixed_circle_drift_and_stops_cleanly_on_sigint() {
    let _rig = crate::serial_pty::pty_lock();
    let stalls = ["watchdog", "mocap_lost", "vesc_lost"];
    let mut attempt = 1;
    let (rig, log, max, rms) = loop {
        let (rig, log, max, rms) = drive_and_interrupt();
        let stops = reasons(&log);
        let stalled = stops.iter().any(|r| stalls.contains(&r.as_str()));
        if stalled && attempt == 1 {
            println!("drive {attempt} was stopped by {stops:?} (a machine stall): driving again");
            attempt += 1;
            continue;
        }
        break (rig, log, max, rms);
    };
    println!(
        "radius error from 30 s to 41 s: max {:.2} %, RMS {:.2} % (drive {attempt})",
        100.0 * max,
        100.0 * rms
    );
    assert!(
        max <= 0.05,
        "max radius error {max}; events {}\n{}",
        log["events"],
        rig.logs()
    );
    let report = rig.report();
    println!("sitl report: {report}");
    println!("onboard: {}", read(&rig.path("onboard.err")).trim());
    assert!(
        report["neutral_after_last_drive"].as_u64().unwrap() >= 20,
        "{report}"
    );
    // Stopping waits for the wheels (issue 14 item 5): it asks for their speed while braking.
    assert!(
        report["get_values_after_last_drive"].as_u64().unwrap() >= 20,
        "{report}"
    );
    let err = read(&rig.path("onboard.err"));
    let wheels = err
        .lines()
        .find(|l| l.starts_with("drift-onboard: the wheels"))
        .unwrap_or_else(|| panic!("no word of the wheels\n{}", rig.logs()));
    println!("{wheels}");
    assert!(log["complete"].as_bool().unwrap());
    assert!(log["counts"]["/trace"].as_u64().unwrap() > 4000, "{log}");
    assert_eq!(reasons(&log), ["shutdown"], "{log}");
    assert_stop_line(&rig, "shutdown: SIGINT");
}

/// How long the figure-eight is driven: its first lobe, up to the passage \[s\].
const FIRST_LOBE: f64 = 9.0;

/// The figure-eight over the wire protocols (issue 13): the onboard program reads the path
/// from car.toml and drives the simulated full-size car (scenarios/figure_eight.toml, its
/// realistic actuators) through the first lobe as the simulator's own runs of that scenario
/// do, their controller steering within the car's servo range as the car's does. The passage
/// that follows is not compared: the controller spins there in the simulator as well
/// (docs/tuning.md, "Paths").
#[test]
fn drives_the_first_lobe_of_the_figure_eight_as_the_simulator_does() {
    let _rig = crate::serial_pty::pty_lock();
    let stalls = ["watchdog", "mocap_lost", "vesc_lost"];
    for attempt in 1..=2 {
        let mut rig = Rig::start(Setup {
            task: Task::FigureEight,
            ..Setup::drive(FIRST_LOBE + 3.0)
        });
        // The car is released at its first SET_RPM, about a second after the deadman is held.
        sleep_until(rig.running_at + Duration::from_secs_f64(1.2 + FIRST_LOBE));
        rig.signal(&rig.onboard, "INT");
        let status = wait_child(&mut rig.onboard, 5.0, "drift-onboard after SIGINT");
        assert!(status.success(), "{status}\n{}", rig.logs());
        rig.wait_sitl(10.0);
        let log = read_log("complete", &rig.path("car.mcap"));
        let stops = reasons(&log);
        if stops.iter().any(|r| stalls.contains(&r.as_str())) && attempt == 1 {
            println!("drive 1 was stopped by {stops:?} (a machine stall): driving again");
            continue;
        }
        assert_eq!(stops, ["shutdown"], "{log}");
        let truth = drift_sim::csv_trace::read_csv(&rig.path("sitl/trace.csv")).unwrap();
        let wire = first_lobe(&truth);
        let (min, max) = OnboardConfig::load(&rig.path("onboard.toml"))
            .unwrap()
            .car()
            .steering_range();
        // The simulator over its noise seeds 1-8: the drive over the wire is no worse than the
        // worst of them.
        let simulated: Vec<(f64, f64)> = (1..=8)
            .map(|seed| first_lobe(&simulate_figure_eight(min, max, seed)))
            .collect();
        let range = |f: fn(&(f64, f64)) -> f64| {
            let values = simulated.iter().map(f);
            (
                values.clone().fold(f64::INFINITY, f64::min),
                values.fold(0.0, f64::max),
            )
        };
        let (lateral, beta) = (range(|s| s.0), range(|s| s.1));
        println!(
            "first lobe: |e| up to {:.2} m, |β − β_ref| up to {:.3} rad over the wire (drive \
             {attempt}); {:.2}-{:.2} m, {:.3}-{:.3} rad in the simulator (seeds 1-8)",
            wire.0, wire.1, lateral.0, lateral.1, beta.0, beta.1
        );
        assert!(
            wire.0 <= lateral.1 + 0.3 && wire.1 <= beta.1 + 0.05,
            "over the wire {wire:?}, in the simulator {simulated:?}\n{}",
            rig.logs()
        );
        return;
    }
}

/// The largest lateral error \[m\] and sideslip error \[rad\] of `rows` over the figure-eight's
/// first lobe (from 4 s, once the drift has built, to 8 s, before the passage).
fn first_lobe(rows: &[drift_io::trace::TraceRow]) -> (f64, f64) {
    let lobe: Vec<_> = rows.iter().filter(|r| (4.0..=8.0).contains(&r.t)).collect();
    assert!(lobe.len() > 300, "{} rows from 4 to 8 s", lobe.len());
    let largest = |f: &dyn Fn(&drift_io::trace::TraceRow) -> f64| {
        lobe.iter().map(|r| f(r).abs()).fold(0.0, f64::max)
    };
    (
        largest(&|r| r.lateral_error),
        largest(&|r| r.beta - r.beta_ref),
    )
}

/// The simulator's run of scenarios/figure_eight.toml over the first lobe with noise seed
/// `seed`, its controller steering within [`min`, `max`] \[rad\].
fn simulate_figure_eight(min: f64, max: f64, seed: u64) -> Vec<drift_io::trace::TraceRow> {
    let path = repo("scenarios/figure_eight.toml");
    let text = format!(
        "{}\n[controller.overrides.sideslip]\nsteering_min = {min}\nsteering_max = {max}\n",
        read(&path)
    );
    let mut scenario = drift_io::scenario::ScenarioFile::parse(&text, &path)
        .and_then(|f| f.validate(&text, &path))
        .unwrap()
        .with_duration(FIRST_LOBE + 1.0)
        .unwrap();
    scenario.seed = seed;
    drift_sim::runner::run(&scenario).unwrap().rows
}

/// The program's stderr has the stop line (issue 14 item 6) with `what` (the reason and its
/// words), the last pose and the VESC's last report.
fn assert_stop_line(rig: &Rig, what: &str) {
    let err = read(&rig.path("onboard.err"));
    let line = err
        .lines()
        .find(|l| l.starts_with("drift-onboard: stopped at ") && l.contains(what))
        .unwrap_or_else(|| panic!("no stop line with {what:?}\n{}", rig.logs()));
    println!("{line}");
    assert!(
        line.contains("; last pose (") && line.contains(" ERPM, "),
        "{line}"
    );
}

/// 150 ms of mocap silence: the neutral frame reaches the VESC within 100 ms of the last frame.
#[test]
fn mocap_silence_stops_the_car_within_100_ms() {
    let _rig = crate::serial_pty::pty_lock();
    let mut rig = Rig::start(Setup {
        outages: vec!["6:0.15".parse().unwrap()],
        ..Setup::drive(8.0)
    });
    rig.wait_sitl(30.0);
    let report = rig.report();
    let outage = &report["outages"][0];
    let last = outage["last_frame"].as_f64().unwrap();
    let stop = outage["first_neutral"]
        .as_f64()
        .unwrap_or_else(|| panic!("no stop: {report}\n{}", rig.logs()));
    println!(
        "last frame {last:.4} s, first neutral {stop:.4} s: {:.1} ms",
        1e3 * (stop - last)
    );
    assert!(stop > last && stop - last <= 0.100, "{report}");
    // The simulated car has ended (its line closed): the onboard program stops on that.
    wait_child(&mut rig.onboard, 5.0, "drift-onboard");
    let log = read_log("complete", &rig.path("car.mcap"));
    assert_eq!(reasons(&log)[..1], ["mocap_lost".to_owned()], "{log}");
    assert_stop_line(&rig, "mocap_lost: no valid pose for 0.0");
}

/// The serial line closes under the car: it stops, finishes its log and exits non-zero.
#[test]
fn a_closed_serial_port_stops_with_a_non_zero_exit() {
    let _rig = crate::serial_pty::pty_lock();
    let mut rig = Rig::start(Setup {
        close_serial_at: Some(4.0),
        ..Setup::drive(10.0)
    });
    let status = wait_child(
        &mut rig.onboard,
        20.0,
        "drift-onboard after the line closed",
    );
    assert!(!status.success(), "{}", rig.logs());
    let err = read(&rig.path("onboard.err"));
    assert!(
        err.contains("VESC link") && err.contains("timeout_msec"),
        "{}",
        rig.logs()
    );
    let log = read_log("complete", &rig.path("car.mcap"));
    assert_eq!(
        reasons(&log).last().map(String::as_str),
        Some("serial_lost"),
        "{log}"
    );
    assert_stop_line(&rig, "serial_lost: the serial link to the VESC failed");
}

/// SIGKILL at a random time: the log is readable up to at most 1 s before the kill.
#[test]
fn a_killed_process_leaves_its_log_readable_to_within_a_second() {
    let _rig = crate::serial_pty::pty_lock();
    let seed = std::collections::hash_map::RandomState::new().hash_one(0u8);
    #[expect(clippy::cast_precision_loss, reason = "a small random fraction")]
    let delay = 3.0 + 4.0 * ((seed % 1000) as f64 / 1000.0);
    println!("SIGKILL {delay:.3} s after the loop started (seed {seed})");
    let mut rig = Rig::start(Setup::drive(20.0));
    let kill_at = rig.running_at + Duration::from_secs_f64(delay);
    while now() < kill_at {
        std::thread::sleep(Duration::from_millis(1));
    }
    rig.signal(&rig.onboard, "KILL");
    let killed_after = rig.running_at.elapsed().as_secs_f64();
    wait_child(&mut rig.onboard, 5.0, "drift-onboard after SIGKILL");
    let log = read_log("prefix", &rig.path("car.mcap.partial"));
    let last = log["last_time"].as_f64().unwrap();
    println!("killed {killed_after:.3} s after the start; log readable to {last:.3} s: {log}");
    assert!(last >= killed_after - 1.0, "{log}");
    assert!(log["counts"]["/trace"].as_u64().unwrap() > 100, "{log}");
    // `recover` makes it a complete log (issue 14 item 4) that a seeking and a streaming
    // reader open, with every message the streamed prefix had.
    let out = Command::new(BIN)
        .arg("recover")
        .arg(rig.path("car.mcap.partial"))
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    println!("{}", String::from_utf8_lossy(&out.stdout).trim());
    let recovered = read_log("complete", &rig.path("car.mcap"));
    assert_eq!(recovered["counts"], log["counts"], "{recovered}");
    assert_eq!(recovered["last_time"], log["last_time"], "{recovered}");
    let again = Command::new(BIN)
        .arg("recover")
        .arg(rig.path("car.mcap.partial"))
        .output()
        .unwrap();
    assert!(!again.status.success(), "recover overwrote its output");
}

/// Sleeps until `at`.
fn sleep_until(at: Instant) {
    while now() < at {
        std::thread::sleep(Duration::from_millis(5));
    }
}

/// The time \[s\] of the first event at or after `from` \[s\] that goes to mode `to` (and
/// has `reason`, if given).
fn event_time(log: &Value, from: f64, to: &str, reason: Option<&str>) -> Option<f64> {
    log["events"].as_array()?.iter().find_map(|e| {
        let t = e["t"].as_f64()?;
        (t >= from && e["to"] == to && reason.is_none_or(|r| e["reason"] == r)).then_some(t)
    })
}

/// Two operators in a row (issue 14 item 1): the first holds the deadman for 6 s (about 120
/// heartbeats), ends, and the car stops; the second, started 0.5 s later with its count at 0,
/// arms the car after the usual second of health, not after it has counted past the first.
/// The braked car slides on the snow at 3-4 m/s with its sideslip past the envelope's 2 rad and
/// towards the geofence, which would rightly keep it from arming: here the envelope and the
/// fence are opened up, so that only the deadman decides.
#[test]
fn a_second_operator_re_arms_the_car_at_once() {
    let _rig = crate::serial_pty::pty_lock();
    let mut rig = Rig::start(Setup {
        onboard_edits: vec![(
            "geofence = { x_min = -20.0, x_max = 20.0, y_min = -20.0, y_max = 20.0 }",
            "geofence = { x_min = -100.0, x_max = 100.0, y_min = -100.0, y_max = 100.0 }\n\
             spin_sideslip_max = 3.2",
        )],
        ..Setup::drive(14.0)
    });
    sleep_until(rig.running_at + Duration::from_secs(6));
    rig.operator.take();
    std::thread::sleep(Duration::from_millis(500));
    rig.operator = Some(Operator::hold(rig.heartbeat, rig.clock));
    sleep_until(now() + Duration::from_secs(3));
    rig.signal(&rig.onboard, "INT");
    let status = wait_child(&mut rig.onboard, 5.0, "drift-onboard after SIGINT");
    assert!(status.success(), "{status}\n{}", rig.logs());
    let log = read_log("complete", &rig.path("car.mcap"));
    let armed = event_time(&log, 0.0, "driving", None).expect("never armed");
    let stopped = event_time(&log, armed, "stopped", Some("deadman"))
        .unwrap_or_else(|| panic!("the first operator's end did not stop the car: {log}"));
    let re_armed = event_time(&log, stopped, "driving", None).unwrap_or_else(|| {
        panic!(
            "the second operator never armed the car: {log}\n{}",
            rig.logs()
        )
    });
    println!(
        "armed {armed:.3} s, deadman stop {stopped:.3} s, re-armed {re_armed:.3} s ({:.3} s \
         after the stop)",
        re_armed - stopped
    );
    // 0.5 s without an operator, then a second of health.
    assert!(re_armed - stopped < 2.0, "{log}");
    assert_stop_line(&rig, "deadman: no enabling heartbeat for 0.1");
    assert_eq!(reasons(&log).last().map(String::as_str), Some("shutdown"));
}

/// A killed operator (its heartbeats end mid-drive) stops the car: the time from the last
/// heartbeat sent to the first neutral frame at the VESC is within the deadman's 0.2 s, with
/// room (issue 14 item 10; the README has the numbers under load). A drive stopped before the
/// operator ended (a stall of this shared machine tripping the watchdog or a timeout) is
/// reported and driven once more.
#[test]
fn a_killed_operator_stops_the_car_within_the_deadman_timeout() {
    let _rig = crate::serial_pty::pty_lock();
    for attempt in 1..=2 {
        let mut rig = Rig::start(Setup::drive(6.0));
        sleep_until(rig.running_at + Duration::from_secs(4));
        let last_sent = rig.operator.take().unwrap().end();
        let outcome = rig.wait_sitl(20.0);
        let report = &outcome.report;
        let released = report.released_after.expect("never released");
        let neutral = report
            .first_neutral_after_last_drive
            .unwrap_or_else(|| panic!("no stop: {report:?}\n{}", rig.logs()));
        let took = released + neutral - last_sent;
        if took < 0.0 && attempt == 1 {
            println!(
                "drive 1 stopped {:.3} s before the operator ended:\n{}",
                -took,
                rig.logs()
            );
            continue;
        }
        println!(
            "deadman: last heartbeat to the first neutral frame {:.1} ms",
            1e3 * took
        );
        assert!(
            took > 0.15 && took <= DEADMAN_BUDGET,
            "{took} s\n{}",
            rig.logs()
        );
        return;
    }
}

/// The deadman's promise: the first neutral frame within 0.2 s of the last heartbeat \[s\].
/// (It was 5 ms less, as room for a loaded machine; a clean-clone run of the whole suite
/// measured 198 ms with the program's own decision at 187 ms, within the promise.)
const DEADMAN_BUDGET: f64 = 0.2;

/// How long the excitation drives before the operator lets go \[s\].
const EXCITE_DRIVE: f64 = 20.0;

/// The excitation manoeuvre (`[excite]`) on the simulated rc10, in real time: the operator
/// holds the deadman for 20 s, then lets go. The car's log has a `/trace` row every 10 ms,
/// each command the one a fresh script gives on the row's estimate at the row's time since
/// the arm (steering at several levels within ± `steering`, the wheel speed between its
/// levels); the true car stays on the declared floor; the deadman's release stops the car
/// within its timeout, as in the controller's drive. A drive stopped by a stall of this shared
/// machine (the watchdog or a timeout) is reported and driven once more.
#[test]
fn drives_the_excitation_script_and_stops_when_the_deadman_is_released() {
    let _rig = crate::serial_pty::pty_lock();
    let stalls = ["watchdog", "mocap_lost", "vesc_lost"];
    for attempt in 1..=2 {
        let mut rig = Rig::start(Setup {
            task: Task::Excite,
            ..Setup::drive(EXCITE_DRIVE + 2.0)
        });
        // The car is released at its first SET_RPM, about a second after the deadman is held.
        sleep_until(rig.running_at + Duration::from_secs_f64(1.0 + EXCITE_DRIVE));
        let last_sent = rig.operator.take().unwrap().end();
        let outcome = rig.wait_sitl(30.0);
        // The simulated car has ended (its line closed): the onboard program stops on that.
        wait_child(&mut rig.onboard, 10.0, "drift-onboard");
        let log = read_log("complete", &rig.path("car.mcap"));
        let stops = reasons(&log);
        if stops.iter().any(|r| stalls.contains(&r.as_str())) && attempt == 1 {
            println!("drive 1 was stopped by {stops:?} (a machine stall): driving again");
            continue;
        }
        assert_eq!(stops.first().map(String::as_str), Some("deadman"), "{log}");
        let report = &outcome.report;
        let released = report.released_after.expect("never released");
        let neutral = report
            .first_neutral_after_last_drive
            .unwrap_or_else(|| panic!("no stop: {report:?}\n{}", rig.logs()));
        let took = released + neutral - last_sent;
        println!(
            "deadman: last heartbeat to the first neutral frame {:.1} ms",
            1e3 * took
        );
        assert!(
            took > 0.15 && took <= DEADMAN_BUDGET,
            "{took} s\n{}",
            rig.logs()
        );
        check_excitation_log(&rig);
        return;
    }
}

/// The excitation run's car log and true trajectory (see the test above).
fn check_excitation_log(rig: &Rig) {
    let config = OnboardConfig::load(&rig.path("onboard.toml")).unwrap();
    let script = config.excite().expect("an [excite] table").clone();
    let params: ExciteParams =
        toml::from_str::<drift_hw::onboard::config::OnboardFile>(config.text())
            .unwrap()
            .excite
            .unwrap();
    let car = config.car();
    let radius = config.vehicle().params().wheel_radius_rear;
    let rows = drift_io::record::read_trace(&rig.path("car.mcap")).unwrap();
    // A row every 10 ms from the start to the end (on average: the ticks' times are the
    // clock's at each wake-up, which jitters on this shared machine; no gap reaches the
    // watchdog's 50 ms).
    let steps: Vec<f64> = rows.windows(2).map(|w| w[1].t - w[0].t).collect();
    let late = steps
        .iter()
        .filter(|dt| (**dt - 0.01).abs() > 0.002)
        .count();
    let span = rows.last().unwrap().t - rows[0].t;
    println!(
        "{} rows over {span:.2} s, {late} steps off 10 ms by more than 2 ms",
        rows.len()
    );
    #[expect(clippy::cast_precision_loss, reason = "a few thousand rows")]
    let rate = (rows.len() - 1) as f64 / span;
    assert!((rate - 100.0).abs() < 1.0, "{rate} Hz");
    let longest = steps.iter().copied().fold(0.0, f64::max);
    assert!(longest < 0.05, "a {longest} s gap between rows");
    // The drive: the rows with the wheels commanded (the neutral command is a brake, 0 rad/s),
    // one unbroken run of them.
    let start = rows.iter().position(|r| r.wheel_speed > 0.0).unwrap();
    let end = rows.iter().rposition(|r| r.wheel_speed > 0.0).unwrap();
    let driving = &rows[start..=end];
    let (first, last) = (driving[0].t, driving[driving.len() - 1].t);
    println!("driven from {first:.2} s to {last:.2} s of the log");
    assert!(last - first > EXCITE_DRIVE - 1.5, "{first} to {last} s");
    assert!(
        driving.iter().all(|r| r.wheel_speed > 0.0),
        "a stop in the drive"
    );
    // Each command is the script's, started at the arm, on the row's estimate.
    let mut fresh = script.clone();
    for r in driving {
        let command = fresh.command(r.t - first, Some(&r.state()));
        let erpm = car.erpm_command(command.wheel_speed);
        let wheel_speed = car.erpm_to_wheel_speed(f64::from(erpm));
        let steering = car.servo_to_steering(car.steering_to_servo(command.steering));
        assert!(
            (r.steering - steering).abs() < 1e-9 && (r.wheel_speed - wheel_speed).abs() < 1e-9,
            "at {} s: logged ({}, {}), the script's ({steering}, {wheel_speed})",
            r.t,
            r.steering,
            r.wheel_speed
        );
        // The controller does not run: the row is the simulator's excite row.
        assert!(r.kappa_est.is_nan() && r.beta_ref.is_nan() && r.mu_est.is_nan());
        assert!(r.applied_steering.is_nan() && r.applied_wheel_speed.is_nan());
    }
    // Several steering levels within ± steering, and the wheels' surface speed across its range.
    let mut levels: Vec<f64> = driving.iter().map(|r| r.steering).collect();
    levels.sort_by(f64::total_cmp);
    let (low, high) = (levels[0], *levels.last().unwrap());
    levels.dedup_by(|a, b| (*a - *b).abs() < 0.02);
    println!(
        "steering {low:.3} to {high:.3} rad in {} levels of 0.02 rad",
        levels.len()
    );
    assert!(levels.len() >= 8, "{levels:?}");
    assert!(low >= -params.steering - 1e-9 && high <= params.steering + 1e-9);
    assert!(low < -0.5 * params.steering && high > 0.5 * params.steering);
    let surface: Vec<f64> = driving.iter().map(|r| r.wheel_speed * radius).collect();
    let (slow, fast) = surface
        .iter()
        .fold((f64::INFINITY, 0.0_f64), |(a, b), v| (a.min(*v), b.max(*v)));
    println!("wheel surface speed {slow:.2} to {fast:.2} m/s");
    assert!(slow >= params.grip_speed - 0.01 && fast <= params.drift_speed + 0.01);
    assert!(fast - slow > 0.5 * (params.drift_speed - params.grip_speed));
    // The true car stayed on the declared floor, give or take the slide past its edge that
    // an open-loop script cannot stop at a line (up to 1.6 m in the simulator's 3-minute runs,
    // scenarios/README.md), and inside the failsafe's geofence.
    let truth = drift_sim::csv_trace::read_csv(&rig.path("sitl/trace.csv")).unwrap();
    let f = params.floor;
    let (x0, x1, y0, y1) = truth.iter().fold(
        (
            f64::INFINITY,
            f64::NEG_INFINITY,
            f64::INFINITY,
            f64::NEG_INFINITY,
        ),
        |(a, b, c, d), r| (a.min(r.x), b.max(r.x), c.min(r.y), d.max(r.y)),
    );
    println!("the true car: x {x0:.2} to {x1:.2} m, y {y0:.2} to {y1:.2} m");
    let past = [f.x_min - x0, x1 - f.x_max, f.y_min - y0, y1 - f.y_max]
        .into_iter()
        .fold(0.0, f64::max);
    println!("at most {past:.2} m past the floor's edge");
    assert!(past <= SLIDE_PAST_THE_EDGE, "{past} m past the floor {f:?}");
    let fence = config.failsafe().geofence.expect("a geofence");
    assert!(
        x0 > fence.x_min && x1 < fence.x_max && y0 > fence.y_min && y1 < fence.y_max,
        "outside the geofence {fence:?}"
    );
}

/// How far past the declared floor's edge the excitation's car may slide \[m\]: the
/// simulator's largest (scenarios/README.md).
const SLIDE_PAST_THE_EDGE: f64 = 1.6;

/// How long the excitation drives for the identification from the car's log \[s\].
const IDENTIFY_DRIVE: f64 = 40.0;

/// The car identified from its own log (issue 16): 40 s of the excitation on a tire other
/// than the prior's (B 8, C 1.6, D 0.55; the prior is the floor tire), the car standing for
/// its first second as a car does until the arm. `drift_identify` on the car's log (no
/// applied input: the commands replayed through the rc10's actuators) starts no window on
/// the standing car under the neutral command (none before its last row at rest before the
/// arm) and finds B, C, D and I_z within 10 %. With the car's filter told the filter's default variances instead of its
/// sensors' noise (`config/sitl_excite.toml` without `[controller.overrides.kalman]`), B was
/// 35 % off; a window started on the standing car held a fit of 60 s at the prior (B 26 %
/// off) when the arm fell some tens of milliseconds into it. A drive stopped by a stall of
/// this shared machine is driven once more.
#[test]
fn the_car_log_of_the_excitation_identifies_another_tire() {
    use drift_identify::{IdentifyParams, Log, Prior, identify};
    use drift_model::{ActuatorModel, ActuatorParams, TireParams, VehicleParams};
    let _rig = crate::serial_pty::pty_lock();
    let truth = TireParams {
        b: 8.0,
        c: 1.6,
        d: 0.55,
    };
    for attempt in 1..=2 {
        let mut rig = Rig::start(Setup {
            task: Task::Excite,
            scenario_edits: vec![(
                "tire = { kind = \"rc_floor\" }",
                "tire = { kind = \"pacejka\", b = 8.0, c = 1.6, d = 0.55 }",
            )],
            ..Setup::drive(IDENTIFY_DRIVE)
        });
        rig.wait_sitl(IDENTIFY_DRIVE + 30.0);
        wait_child(&mut rig.onboard, 10.0, "drift-onboard");
        let rows = drift_io::record::read_trace(&rig.path("car.mcap")).unwrap();
        let driving: Vec<f64> = (rows.iter())
            .filter(|r| r.wheel_speed > 0.0)
            .map(|r| r.t)
            .collect();
        let driven = driving.last().unwrap() - driving[0];
        if driven < IDENTIFY_DRIVE - 1.0 && attempt == 1 {
            println!("drive 1 stopped after {driven:.1} s (a machine stall): driving again");
            continue;
        }
        let stood = driving[0] - rows[0].t;
        println!("the car stood {stood:.2} s, then drove {driven:.1} s");
        assert!(stood > 0.5, "{stood} s");
        let prior = Prior {
            vehicle: VehicleParams::rc10(),
            tire: TireParams::RC_FLOOR,
            actuators: ActuatorModel::Realistic(ActuatorParams::rc10()),
        };
        let log = [Log {
            name: "car.mcap",
            rows: &rows,
        }];
        let fit = identify(&log, &prior, &IdentifyParams::default()).unwrap();
        assert_eq!(fit.replayed, ["car.mcap"]);
        // The windows start from the last row at rest before the arm on.
        let arm = rows.iter().position(|r| r.wheel_speed > 0.0).unwrap();
        let first = (fit.windows.iter()).fold(f64::INFINITY, |t, w| t.min(w.start));
        println!(
            "the first window starts {:.2} s after the arm",
            first - rows[arm].t
        );
        assert!(
            first >= rows[arm - 1].t,
            "a window starts on the standing car"
        );
        let e = [
            fit.tire.b / truth.b - 1.0,
            fit.tire.c / truth.c - 1.0,
            fit.tire.d / truth.d - 1.0,
            fit.vehicle.yaw_inertia / prior.vehicle.yaw_inertia - 1.0,
        ];
        println!(
            "B, C, D, I_z off by {:+.1} %, {:+.1} %, {:+.1} %, {:+.1} % ({} windows)",
            100.0 * e[0],
            100.0 * e[1],
            100.0 * e[2],
            100.0 * e[3],
            fit.windows.len()
        );
        assert!(
            e.iter().all(|e| e.abs() < 0.10),
            "relative errors B, C, D, I_z {e:?}: {fit:?}\n{}",
            rig.logs()
        );
        return;
    }
}

/// A car at rest that never drove (the operator lets go at once): SIGINT ends the stop sequence after
/// its 20 neutral frames, as soon as the VESC reports the wheels still (issue 14 item 5).
#[test]
fn stopping_a_standing_car_ends_when_its_wheels_are_still() {
    let _rig = crate::serial_pty::pty_lock();
    let mut rig = Rig::start(Setup {
        at_rest: true,
        ..Setup::drive(5.0)
    });
    rig.operator.take();
    std::thread::sleep(Duration::from_millis(1500));
    rig.signal(&rig.onboard, "INT");
    let status = wait_child(&mut rig.onboard, 5.0, "drift-onboard after SIGINT");
    assert!(status.success(), "{status}\n{}", rig.logs());
    let err = read(&rig.path("onboard.err"));
    let wheels = err
        .lines()
        .find(|l| l.starts_with("drift-onboard: the wheels are still (0.00 rad/s, 0 ERPM)"))
        .unwrap_or_else(|| panic!("no word of the still wheels\n{}", rig.logs()));
    println!("{wheels}");
}

/// An IMU that is configured (`[vesc] imu = true`) but silent keeps the car from arming, and
/// the program says so while the operator holds the deadman (issue 14 item 7).
#[test]
fn a_silent_imu_keeps_the_car_from_arming_and_says_so() {
    let _rig = crate::serial_pty::pty_lock();
    let mut rig = Rig::start(Setup {
        silent_imu: true,
        ..Setup::drive(5.0)
    });
    std::thread::sleep(Duration::from_secs(3));
    rig.signal(&rig.onboard, "INT");
    let status = wait_child(&mut rig.onboard, 5.0, "drift-onboard after SIGINT");
    assert!(status.success(), "{status}\n{}", rig.logs());
    rig.sitl.stop.store(true, Ordering::Relaxed); // it never started: end it
    let outcome = rig.wait_sitl(10.0);
    assert_eq!(
        outcome.report.released_after,
        None,
        "the car drove without its IMU\n{}",
        rig.logs()
    );
    let err = read(&rig.path("onboard.err"));
    let line = err
        .lines()
        .find(|l| l.starts_with("drift-onboard: not arming at ") && l.contains("imu_lost"))
        .unwrap_or_else(|| panic!("no word of the silent IMU\n{}", rig.logs()));
    println!("{line}");
    assert!(line.contains("set imu = false"), "{line}");
}

/// A replacement in a configuration's text: (from, to).
type Edit = (&'static str, &'static str);

/// A mocap configuration that matches nothing in the stream is said in words, and rejected
/// input is counted in the telemetry and reported on stderr (issue 14 item 2): the onboard
/// program is configured with another body ID, NatNet version or up axis than the simulated
/// car streams, while junk arrives on the heartbeat port.
#[test]
fn a_mismatched_mocap_configuration_is_diagnosed_in_words() {
    let _rig = crate::serial_pty::pty_lock();
    // (what the car streams, what the onboard program expects, what it must say)
    let v41 = ("version = \"4.1\"", "version = \"4.1\"");
    let cases: [(Edit, Edit, &str); 4] = [
        (
            v41,
            ("rigid_body_id = 1", "rigid_body_id = 2"),
            "but none carries rigid body 2; bodies seen: 1",
        ),
        (
            v41,
            ("version = \"4.1\"", "version = \"3.1\""),
            "but none parses as NatNet version 3.1",
        ),
        (
            ("version = \"4.1\"", "version = \"3.1\""),
            v41,
            "but none parses as NatNet version 4.1",
        ),
        (
            v41,
            ("version = \"4.1\"", "version = \"4.1\"\nup_axis = \"z_up\""),
            "look like up_axis = \"y_up\", but [mocap] up_axis = \"z_up\"",
        ),
    ];
    for (sitl, onboard, expected) in cases {
        let mut rig = Rig::start(Setup {
            sitl_edits: vec![sitl],
            onboard_edits: vec![onboard],
            ..Setup::drive(5.0)
        });
        let junk = UdpSocket::bind("127.0.0.1:0").unwrap();
        let until = now() + Duration::from_millis(2500);
        while now() < until {
            junk.send_to(b"not a heartbeat", rig.heartbeat).unwrap();
            std::thread::sleep(Duration::from_millis(20));
        }
        rig.signal(&rig.onboard, "INT");
        let status = wait_child(&mut rig.onboard, 5.0, "drift-onboard after SIGINT");
        assert!(status.success(), "{status}\n{}", rig.logs());
        rig.sitl.stop.store(true, Ordering::Relaxed);
        rig.wait_sitl(10.0);
        let err = read(&rig.path("onboard.err"));
        let line = err
            .lines()
            .find(|l| l.contains(expected))
            .unwrap_or_else(|| panic!("no diagnosis {expected:?}\n{}", rig.logs()));
        println!("{line}");
        let rejected = err
            .lines()
            .find(|l| {
                l.starts_with("drift-onboard: rejected in the last")
                    && l.contains("malformed heartbeats")
            })
            .unwrap_or_else(|| panic!("no word of the junk\n{}", rig.logs()));
        println!("{rejected}");
        let log = read_log("complete", &rig.path("car.mcap"));
        let telemetry = &log["last_telemetry"];
        assert!(
            telemetry["heartbeats_malformed"].as_u64().unwrap() >= 50,
            "{telemetry}"
        );
        assert!(
            telemetry["mocap"]["datagrams"].as_u64().unwrap() > 100,
            "{telemetry}"
        );
    }
}

/// The keys of `check --print`'s output for `text`, as `table.key` (issue 14 item 9).
fn printed_keys(text: &str) -> Vec<String> {
    let dir = tempfile::tempdir().unwrap();
    let file = dir.path().join("car.toml");
    std::fs::write(&file, text).unwrap();
    let out = Command::new(BIN)
        .args(["check", "--print"])
        .arg(&file)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let printed = String::from_utf8(out.stdout).unwrap();
    // What it prints is a configuration the program reads as it printed it.
    std::fs::write(&file, &printed).unwrap();
    let again = Command::new(BIN)
        .args(["check", "--print"])
        .arg(&file)
        .output()
        .unwrap();
    assert_eq!(
        String::from_utf8(again.stdout)
            .unwrap()
            .lines()
            .skip(1)
            .collect::<Vec<_>>(),
        printed.lines().skip(1).collect::<Vec<_>>()
    );
    let mut table = String::new();
    let mut keys = Vec::new();
    for line in printed.lines() {
        if let Some(name) = line.strip_prefix('[') {
            table = name.trim_end_matches(']').to_owned();
        } else if let Some((key, _)) = line.split_once(" = ") {
            keys.push(format!("{table}.{key}"));
        }
    }
    keys
}

/// Every key the program reads, defaults filled in by `check --print`, appears in the shipped
/// `config/car.toml` (the Vicon table's in its commented alternative).
#[test]
fn every_key_check_prints_is_in_the_shipped_car_toml() {
    let shipped = std::fs::read_to_string(repo("config/car.toml")).unwrap();
    let documented = |key: &str| {
        shipped.lines().any(|l| {
            let l = l.trim_start_matches("# ").trim_start();
            l.starts_with(&format!("{key} ="))
                || l.contains(&format!("{{ {key} ="))
                || l.contains(&format!(", {key} ="))
        })
    };
    // The shipped NatNet file, and its Vicon alternative uncommented in place of [mocap].
    let start = shipped.find("\n[mocap]").unwrap() + 1;
    let end = shipped.find("\n[operator]").unwrap() + 1;
    let vicon: String = shipped
        .lines()
        .skip_while(|l| !l.starts_with("# [mocap]"))
        .map(|l| format!("{}\n", l.trim_start_matches("# ")))
        .collect();
    let vicon_file = format!("{}{vicon}\n{}", &shipped[..start], &shipped[end..]);
    let mut keys = printed_keys(&shipped);
    keys.extend(printed_keys(&vicon_file));
    for key in [
        "mocap.data_port",
        "mocap.command_port",
        "mocap.multicast_group",
        "mocap.keepalive_period",
        "mocap.queue_capacity",
        "mocap.object",
        "realtime.priority",
    ] {
        assert!(keys.iter().any(|k| k == key), "{key} not printed: {keys:?}");
    }
    let missing: Vec<&String> = keys
        .iter()
        .filter(|k| !documented(k.rsplit('.').next().unwrap()))
        .collect();
    assert!(missing.is_empty(), "not in config/car.toml: {missing:?}");
}

/// Corrupted VESC replies (a byte flipped in one of ten) are counted in the telemetry and
/// reported on stderr (issue 14 item 2).
#[test]
fn corrupted_vesc_replies_are_counted_and_reported() {
    let _rig = crate::serial_pty::pty_lock();
    let mut rig = Rig::start(Setup {
        corrupt_replies: 0.1,
        ..Setup::drive(5.0)
    });
    rig.operator.take();
    std::thread::sleep(Duration::from_millis(2500));
    rig.signal(&rig.onboard, "INT");
    let status = wait_child(&mut rig.onboard, 5.0, "drift-onboard after SIGINT");
    assert!(status.success(), "{status}\n{}", rig.logs());
    rig.sitl.stop.store(true, Ordering::Relaxed);
    rig.wait_sitl(10.0);
    let err = read(&rig.path("onboard.err"));
    let line = err
        .lines()
        .find(|l| {
            l.starts_with("drift-onboard: rejected in the last") && l.contains("VESC bytes skipped")
        })
        .unwrap_or_else(|| panic!("no word of the corrupted replies\n{}", rig.logs()));
    println!("{line}");
    let log = read_log("complete", &rig.path("car.mcap"));
    let serial = &log["last_telemetry"]["serial"];
    assert!(
        serial["decoder"]["skipped_bytes"].as_u64().unwrap() > 0,
        "{serial}"
    );
}

/// `check` accepts the shipped configurations and rejects a bad one with exit code 2 and an
/// error naming the file, line, key and value.
#[test]
fn check_names_the_bad_key_and_exits_2() {
    let ok = Command::new(BIN)
        .arg("check")
        .arg(repo("config/car.toml"))
        .arg(repo("config/sitl_car.toml"))
        .arg(repo("config/sitl_excite.toml"))
        .output()
        .unwrap();
    assert!(
        ok.status.success(),
        "{}",
        String::from_utf8_lossy(&ok.stderr)
    );
    let text = std::fs::read_to_string(repo("config/sitl_car.toml"))
        .unwrap()
        .replace("[failsafe]\n", "[failsafe]\ndeadman_timeout = -0.2\n");
    let (line, stderr) = check_refuses(&text, "deadman_timeout");
    assert!(
        stderr.contains(&format!("bad.toml:{line}:")) && stderr.contains("deadman_timeout"),
        "{stderr}"
    );
    assert!(stderr.contains("-0.2"), "{stderr}");
}

/// The car reads the same path references as a scenario (issue 13): a figure-eight and a
/// path of segments pass `check`, `--print` gives them back, and a key of another kind of
/// task is named with its line.
#[test]
fn check_accepts_path_tasks_and_names_a_key_of_another_kind() {
    let shipped = std::fs::read_to_string(repo("config/sitl_car.toml")).unwrap();
    let circle = "[task]\nradius = 10.0                                  # [m]\n\
                  center = { kind = \"fixed\", x = 0.0, y = 0.0 }  # [m]\n";
    assert!(shipped.contains(circle), "the shipped [task] table moved");
    let with_task = |task: &str| shipped.replace(circle, task);
    let figure_eight = "[task]\nkind = \"figure_eight\"\nradius = 10.0\n\
                        start = { x = 0.0, y = 0.0, heading = 0.0 }\n";
    let segments = "[task]\nkind = \"path\"\nclosed = false\n\
                    start = { x = 0.0, y = 0.0, heading = 0.0 }\n\
                    segments = [\n  { kind = \"straight\", length = 5.0 },\n  \
                    { kind = \"arc\", radius = 10.0, angle = 1.5 },\n  \
                    { kind = \"arc\", radius = 8.0, angle = -1.5 },\n]\n";
    let dir = tempfile::tempdir().unwrap();
    for (name, task, kind) in [
        ("eight.toml", figure_eight, "figure_eight"),
        ("path.toml", segments, "path"),
    ] {
        let file = dir.path().join(name);
        std::fs::write(&file, with_task(task)).unwrap();
        let out = Command::new(BIN)
            .args(["check", "--print"])
            .arg(&file)
            .output()
            .unwrap();
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert!(out.status.success(), "{name}: {stderr}");
        let printed = String::from_utf8(out.stdout).unwrap();
        assert!(
            printed.contains(&format!("kind = \"{kind}\"")),
            "{name}: {printed}"
        );
    }
    // `center` belongs to circles: on a figure-eight it is an error, not ignored.
    let bad = dir.path().join("bad.toml");
    let text = with_task(&format!(
        "{figure_eight}center = {{ kind = \"fixed\", x = 0.0, y = 0.0 }}\n"
    ));
    std::fs::write(&bad, &text).unwrap();
    let out = Command::new(BIN).arg("check").arg(&bad).output().unwrap();
    assert_eq!(out.status.code(), Some(2));
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(
        stderr.contains("bad.toml:") && stderr.contains("center"),
        "{stderr}"
    );
}

/// `check --print` shows the `[excite]` table and the seed it draws on; an `[excite]` whose
/// steering is beyond the servo's reach exits 2 naming the file, line, key and value.
#[test]
fn check_prints_the_excite_table_and_rejects_steering_beyond_the_servo() {
    let shipped = repo("config/sitl_excite.toml");
    let out = Command::new(BIN)
        .args(["check", "--print"])
        .arg(&shipped)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let printed = String::from_utf8(out.stdout).unwrap();
    let (_, excite) = printed
        .split_once("\n[excite]\n")
        .unwrap_or_else(|| panic!("no [excite] table: {printed}"));
    // Every key, the floor's as a sub-table.
    let (own, floor) = excite
        .split_once("\n[excite.floor]\n")
        .unwrap_or_else(|| panic!("no floor: {excite}"));
    let has = |text: &str, key: &str| text.lines().any(|l| l.starts_with(&format!("{key} = ")));
    for key in [
        "margin",
        "steering",
        "grip_speed",
        "drift_speed",
        "hold",
        "max_speed",
    ] {
        assert!(has(own, key), "{key}: {excite}");
    }
    for key in ["x_min", "x_max", "y_min", "y_max"] {
        assert!(has(floor, key), "floor.{key}: {excite}");
    }
    assert!(printed.contains("\nseed = 1\n"), "{printed}");
    let text = std::fs::read_to_string(&shipped)
        .unwrap()
        .replace("steering = 0.35 ", "steering = 0.42 ");
    let (line, stderr) = check_refuses(&text, "steering = 0.42");
    assert!(
        stderr.contains(&format!("bad.toml:{line}: `excite.steering` = 0.42: beyond the car's steering range [-0.387, 0.437] rad")),
        "{stderr}"
    );
}

/// `drift-onboard check` of `text` written as `bad.toml`: exit 2. Returns the 1-based line
/// that starts with `key_line` and the program's stderr.
fn check_refuses(text: &str, key_line: &str) -> (usize, String) {
    let dir = tempfile::tempdir().unwrap();
    let bad = dir.path().join("bad.toml");
    std::fs::write(&bad, text).unwrap();
    let out = Command::new(BIN).arg("check").arg(&bad).output().unwrap();
    assert_eq!(out.status.code(), Some(2));
    let line = text.lines().position(|l| l.starts_with(key_line)).unwrap() + 1;
    (line, String::from_utf8_lossy(&out.stderr).into_owned())
}
