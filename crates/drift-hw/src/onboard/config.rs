//! The car's configuration file (`car.toml`): what `drift-onboard --config` reads.
//!
//! The vehicle, task and controller tables are the scenario files' (scenarios/README.md), so a
//! controller tuned in simulation moves to the car by copying its tables. The rest is the car's
//! own: the drive train and servo calibration (`[car]`, [`CarConfig`]), the VESC link, the
//! motion-capture stream, the operator's deadman, the failsafes and the log. Every table has
//! defaults except `[vehicle]`, `[task]`, `[vesc]` and `[mocap]`; see `config/car.toml` for an
//! annotated example.
//!
//! An `[excite]` table (the scenario's, [`ExciteParams`], with the same keys and messages)
//! makes the car drive the excitation manoeuvre for `drift identify` instead of the drift
//! controller; its levels come from the file's top-level `seed`, as a scenario's do. The
//! `[task]` is then only drawn in the log, and the `[controller]` table still sets the loop's
//! period and the state estimator. The script's steering levels must lie within what the servo
//! reaches ([`CarConfig::steering_range`]).
//!
//! The `[actuators]` table is the scenario's too ([`ActuatorChoice`]): on the car it says what
//! the controller models of the car's own servo and speed loop (their dead time and lag, over
//! which it predicts the state it acts on), not what drives the car. Without it the controller
//! models none (`kind = "ideal"`).
//!
//! Errors name the file, the line, the key and its value ([`ConfigError`]), like the
//! simulator's: the config is parsed, then validated once, and the controller (with its
//! feedforward table) is built here, so that a file that loads is a file the car can run.

use std::net::SocketAddr;
use std::path::{Path, PathBuf};

use drift_control::DriftController;
use drift_control::excite::{Excitation, ExciteParams};
use drift_io::scenario::{
    ActuatorChoice, ControllerChoice, SharedTables, Task, VehicleChoice, validate_excite,
};
use drift_model::Vehicle;
use serde::{Deserialize, Serialize};

use super::failsafe::FailsafeConfig;
use crate::CarConfig;
use crate::mocap::udp::MocapConfig;

/// A configuration file that failed to load: file, line, and a message naming key and value.
pub use drift_io::scenario::ScenarioError as ConfigError;

/// The `[vesc]` table: the serial link and the stop command.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct VescLink {
    /// The serial device (for example `/dev/ttyACM0`, or the simulated car's link).
    pub port: PathBuf,
    /// Baud rate \[bit/s\]; USB CDC ignores it. Default 115 200.
    #[serde(default = "default_baud")]
    pub baud: u32,
    /// Brake current of the stop command \[A\], ≥ 0. Default 4.
    #[serde(default = "default_brake_current")]
    pub brake_current: f64,
    /// Neutral frames (brake and servo centre, one per tick) sent before the program exits
    /// \[count\]. Default 20.
    #[serde(default = "default_stop_frames")]
    pub stop_frames: u32,
    /// After the neutral frames, how long the program keeps braking and asking for the wheel
    /// speed while the wheels still turn (reliability.md §2.1) \[s\]. Default 0.5.
    #[serde(default = "default_stop_wait")]
    pub stop_wait: f64,
    /// Wheel speed at or below which the wheels count as stopped \[rad/s\]. Default 1.
    #[serde(default = "default_stopped_wheel_speed")]
    pub stopped_wheel_speed: f64,
    /// Whether the VESC's IMU yaw rate feeds the Kalman filter. Then the IMU is an input like
    /// the VESC's telemetry: without a reply for `vesc_stop_after` the car does not arm, or
    /// stops (`imu_lost`). Default true.
    #[serde(default = "yes")]
    pub imu: bool,
}

fn default_baud() -> u32 {
    115_200
}

fn default_brake_current() -> f64 {
    4.0
}

fn default_stop_frames() -> u32 {
    20
}

fn default_stop_wait() -> f64 {
    0.5
}

fn default_stopped_wheel_speed() -> f64 {
    1.0
}

fn yes() -> bool {
    true
}

/// The `[operator]` table: where the deadman's heartbeats arrive
/// ([`super::heartbeat`]).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct OperatorConfig {
    /// UDP address the heartbeats are received on. Default `0.0.0.0:51500`.
    pub listen: SocketAddr,
}

impl Default for OperatorConfig {
    fn default() -> Self {
        Self {
            listen: SocketAddr::from(([0, 0, 0, 0], 51_500)),
        }
    }
}

/// The `[timing]` table: the delays from capture to arrival that the Kalman filter corrects.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct Timing {
    /// Capture-to-arrival delay of a mocap pose \[s\] (Motive reports its system latency).
    /// Default 0.01.
    pub mocap_latency: f64,
    /// Age of the VESC's IMU sample at the moment its GET_IMU_DATA request is sent (replies
    /// are stamped with their request's time; the VESC answers within a millisecond) \[s\].
    /// Default 0.
    pub imu_latency: f64,
}

impl Default for Timing {
    fn default() -> Self {
        Self {
            mocap_latency: 0.01,
            imu_latency: 0.0,
        }
    }
}

/// The `[realtime]` table: the scheduling of the loop's threads.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct Realtime {
    /// SCHED_FIFO priority (1–99) of the control loop and the threads it starts (mocap,
    /// heartbeat, watchdog; not the log's), 0 for the normal scheduler. Default 40. Needs root
    /// or `CAP_SYS_NICE` (or an `rtprio` limit); without them the program warns and runs on the
    /// normal scheduler, where a loaded machine can stall the loop past the watchdog.
    pub priority: u8,
}

impl Default for Realtime {
    fn default() -> Self {
        Self { priority: 40 }
    }
}

/// The `[log]` table: the run's MCAP log.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct LogConfig {
    /// Directory of the logs; each run writes `drift-<unix seconds>.mcap` there
    /// (`….mcap.partial` until it finishes; `drift-onboard recover` completes one left by a
    /// crash). Default `logs`.
    pub dir: PathBuf,
    /// Longest time between two flushes (each closes the MCAP chunk) \[s\]. Default 0.5, so
    /// that a killed process loses at most the last second even when it dies just before a
    /// flush that is late.
    pub flush_period: f64,
    /// Largest MCAP chunk \[bytes\]. Default 256 KiB.
    pub chunk_size: u64,
    /// Messages the loop may queue for the log thread before it drops them \[count\].
    /// Default 1024 (10 s at 100 Hz).
    pub queue: usize,
}

impl Default for LogConfig {
    fn default() -> Self {
        Self {
            dir: PathBuf::from("logs"),
            flush_period: 0.5,
            chunk_size: 256 * 1024,
            queue: 1024,
        }
    }
}

/// The file as written.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct OnboardFile {
    /// Seed of the excitation script's levels (`[excite]`), as a scenario's `seed`. Default 0.
    #[serde(default)]
    pub seed: u64,
    /// The vehicle (a preset or parameters), as in a scenario.
    pub vehicle: VehicleChoice,
    /// The task: radius, direction and centre, as in a scenario (with `[excite]`, only drawn
    /// in the log).
    pub task: Task,
    /// The controller preset and overrides, as in a scenario.
    #[serde(default)]
    pub controller: ControllerChoice,
    /// The car's servo and speed loop as the controller models them, as in a scenario.
    #[serde(default)]
    pub actuators: ActuatorChoice,
    /// Drive train and steering calibration.
    #[serde(default)]
    pub car: CarConfig,
    /// The VESC link.
    pub vesc: VescLink,
    /// The motion-capture stream.
    pub mocap: MocapConfig,
    /// The operator's deadman.
    #[serde(default)]
    pub operator: OperatorConfig,
    /// The failsafes' thresholds.
    #[serde(default)]
    pub failsafe: FailsafeConfig,
    /// Sensor delays.
    #[serde(default)]
    pub timing: Timing,
    /// Thread scheduling.
    #[serde(default)]
    pub realtime: Realtime,
    /// The log.
    #[serde(default)]
    pub log: LogConfig,
    /// The excitation manoeuvre, as in a scenario: when given, the car drives this open-loop
    /// script (through the same estimator, failsafes and log) instead of the controller.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub excite: Option<ExciteParams>,
}

/// A validated configuration: what the onboard loop runs.
///
/// Its values are private behind read accessors, because they depend on each other and on
/// the file: the controller is built on the vehicle and the task, the failsafes are checked
/// against the controller's period, and the file's text (recorded in the log's metadata and
/// printed by [`resolved_toml`](Self::resolved_toml)) is what every value came from. The car
/// runs the file as it was checked; another configuration is another file, loaded again.
#[derive(Debug, Clone)]
pub struct OnboardConfig {
    path: PathBuf,
    text: String,
    vehicle: Vehicle,
    controller: DriftController,
    excite: Option<Excitation>,
    car: CarConfig,
    vesc: VescLink,
    mocap: MocapConfig,
    operator: OperatorConfig,
    failsafe: FailsafeConfig,
    timing: Timing,
    realtime: Realtime,
    log: LogConfig,
}

impl OnboardConfig {
    /// The file's path.
    #[must_use]
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// The file's text (recorded in the log's metadata).
    #[must_use]
    pub fn text(&self) -> &str {
        &self.text
    }

    /// The vehicle model.
    #[must_use]
    pub fn vehicle(&self) -> &Vehicle {
        &self.vehicle
    }

    /// The controller, built and ready with the task as its reference (cloned afresh at every
    /// arm).
    #[must_use]
    pub fn controller(&self) -> &DriftController {
        &self.controller
    }

    /// The excitation script of `[excite]` (cloned afresh at every arm, its clock starting
    /// there), which then drives instead of the controller; `None` without the table.
    #[must_use]
    pub fn excite(&self) -> Option<&Excitation> {
        self.excite.as_ref()
    }

    /// Drive train and steering calibration.
    #[must_use]
    pub fn car(&self) -> &CarConfig {
        &self.car
    }

    /// The VESC link.
    #[must_use]
    pub fn vesc(&self) -> &VescLink {
        &self.vesc
    }

    /// The motion-capture stream.
    #[must_use]
    pub fn mocap(&self) -> &MocapConfig {
        &self.mocap
    }

    /// The operator's deadman.
    #[must_use]
    pub fn operator(&self) -> &OperatorConfig {
        &self.operator
    }

    /// The failsafes' thresholds (validated against the controller's period).
    #[must_use]
    pub fn failsafe(&self) -> &FailsafeConfig {
        &self.failsafe
    }

    /// Sensor delays.
    #[must_use]
    pub fn timing(&self) -> &Timing {
        &self.timing
    }

    /// Thread scheduling.
    #[must_use]
    pub fn realtime(&self) -> &Realtime {
        &self.realtime
    }

    /// The log.
    #[must_use]
    pub fn log(&self) -> &LogConfig {
        &self.log
    }

    /// The file as the program reads it, every default filled in, as TOML (what
    /// `drift-onboard check --print` prints). The `[vehicle]`, `[task]` and `[controller]`
    /// tables are the scenario format's, printed as written with their own defaults.
    ///
    /// # Errors
    /// A [`ConfigError`] if the text no longer parses or cannot be written as TOML.
    pub fn resolved_toml(&self) -> Result<String, ConfigError> {
        let fail = |message: String| ConfigError {
            path: self.path.clone(),
            line: None,
            message,
        };
        let file: OnboardFile = toml::from_str(&self.text).map_err(|e| fail(e.to_string()))?;
        toml::to_string(&file).map_err(|e| fail(e.to_string()))
    }

    /// Reads and validates the file at `path`.
    ///
    /// # Errors
    /// A [`ConfigError`] naming the file (unreadable), or the line, key and value.
    pub fn load(path: &Path) -> Result<Self, ConfigError> {
        let text = std::fs::read_to_string(path).map_err(|e| ConfigError {
            path: path.to_owned(),
            line: None,
            message: e.to_string(),
        })?;
        Self::from_toml_str(&text, path)
    }

    /// Parses and validates `text`; `path` names the file in errors.
    ///
    /// # Errors
    /// A [`ConfigError`] with the line of the syntax error or of the offending key, naming the
    /// key and its value.
    pub fn from_toml_str(text: &str, path: &Path) -> Result<Self, ConfigError> {
        let file: OnboardFile =
            toml::from_str(text).map_err(|e| ConfigError::from_toml(path, text, &e))?;
        let fail = |key: &str, message: String| ConfigError::at_key(path, text, key, message);
        let hw_error = |table: &'static str| {
            move |e: crate::Error| match e {
                crate::Error::InvalidParameter {
                    name,
                    value,
                    reason,
                } => {
                    let key = format!("{table}.{name}");
                    fail(&key, format!("`{key}` = {value}: {reason}"))
                }
                other => fail(table, format!("`{table}`: {other}")),
            }
        };

        // The scenario's tables, with the scenario's messages; the default controller steers
        // within what the servo reaches.
        file.car.validate().map_err(hw_error("car"))?;
        let actuators = file
            .actuators
            .model(file.vehicle.preset)
            .map_err(|(key, message)| fail(key, message))?;
        let shared = SharedTables::validate(
            &file.vehicle,
            &file.task,
            &file.controller,
            Some(file.car.steering_range()),
            &actuators,
            text,
            path,
        )?;
        let vehicle = *shared.vehicle();
        let controller = shared.into_controller();
        let excite = file
            .excite
            .map(|params| {
                validate_excite(&params, Some(file.car.steering_range()), text, path)?;
                Excitation::new(params, vehicle.params().wheel_radius_rear, file.seed)
                    .map_err(|e| fail("excite", format!("`excite`: {e}")))
            })
            .transpose()?;
        let period = controller.config().period;
        file.mocap.validate().map_err(hw_error("mocap"))?;
        file.failsafe
            .validate(period)
            .map_err(hw_error("failsafe"))?;

        let v = &file.vesc;
        if !(v.brake_current.is_finite() && v.brake_current >= 0.0) {
            return Err(fail(
                "vesc.brake_current",
                format!(
                    "`vesc.brake_current` = {}: must be finite and >= 0",
                    v.brake_current
                ),
            ));
        }
        for (key, value) in [
            ("stop_wait", v.stop_wait),
            ("stopped_wheel_speed", v.stopped_wheel_speed),
        ] {
            if !(value.is_finite() && value >= 0.0) {
                return Err(fail(
                    key,
                    format!("`{key}` = {value}: must be finite and >= 0"),
                ));
            }
        }
        if v.baud == 0 {
            return Err(fail("vesc.baud", "`vesc.baud` = 0: must be > 0".into()));
        }
        if v.stop_frames == 0 {
            return Err(fail(
                "vesc.stop_frames",
                "`vesc.stop_frames` = 0: must be >= 1".into(),
            ));
        }
        for (key, value) in [
            ("timing.mocap_latency", file.timing.mocap_latency),
            ("timing.imu_latency", file.timing.imu_latency),
        ] {
            if !(value.is_finite() && (0.0..1.0).contains(&value)) {
                return Err(fail(key, format!("`{key}` = {value}: must be in [0, 1) s")));
            }
        }
        let log = &file.log;
        if !(log.flush_period.is_finite() && log.flush_period > 0.0) {
            return Err(fail(
                "log.flush_period",
                format!(
                    "`log.flush_period` = {}: must be finite and > 0",
                    log.flush_period
                ),
            ));
        }
        if file.realtime.priority > 99 {
            return Err(fail(
                "realtime.priority",
                format!(
                    "`realtime.priority` = {}: must be 0 (normal) or 1-99",
                    file.realtime.priority
                ),
            ));
        }
        if log.chunk_size == 0 || log.queue == 0 {
            let (key, value) = if log.queue == 0 {
                ("log.queue", 0)
            } else {
                ("log.chunk_size", 0)
            };
            return Err(fail(key, format!("`{key}` = {value}: must be > 0")));
        }

        Ok(Self {
            path: path.to_owned(),
            text: text.to_owned(),
            vehicle,
            controller,
            excite,
            car: file.car,
            vesc: file.vesc,
            mocap: file.mocap,
            operator: file.operator,
            failsafe: file.failsafe,
            timing: file.timing,
            realtime: file.realtime,
            log: file.log,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use drift_model::{ActuatorModel, ActuatorParams};

    const SITL: &str = include_str!("../../../../config/sitl_car.toml");
    const CAR: &str = include_str!("../../../../config/car.toml");
    const SITL_EXCITE: &str = include_str!("../../../../config/sitl_excite.toml");
    /// `config/sitl_car.toml`'s actuators table.
    const SITL_ACTUATORS: &str = "[actuators]\nkind = \"realistic\"\n";

    fn load(text: &str) -> Result<OnboardConfig, ConfigError> {
        OnboardConfig::from_toml_str(text, Path::new("car.toml"))
    }

    /// An `[excite]` table within the simulated car's servo reach (-0.387 to +0.437 rad).
    const EXCITE: &str = "\n[excite]\n\
        floor = { x_min = -5.0, x_max = 5.0, y_min = -5.0, y_max = 5.0 }\n\
        margin = 2.0\nsteering = 0.35\ngrip_speed = 1.0\ndrift_speed = 5.0\nhold = 1.5\n\
        max_speed = 2.0\n";

    #[test]
    fn an_excite_table_drives_the_script_and_is_printed_with_the_seed() {
        assert!(load(SITL).unwrap().excite().is_none());
        let text = format!("seed = 3\n{SITL}{EXCITE}");
        let c = load(&text).unwrap_or_else(|e| panic!("{e}"));
        let mut script = c.excite().unwrap().clone();
        let expected = Excitation::new(
            toml::from_str::<OnboardFile>(&text)
                .unwrap()
                .excite
                .unwrap(),
            c.vehicle().params().wheel_radius_rear,
            3,
        )
        .unwrap()
        .command(2.0, Some(&drift_model::VehicleState::default()));
        let rest = drift_model::VehicleState::default();
        assert_eq!(script.command(2.0, Some(&rest)), expected);
        let printed = c.resolved_toml().unwrap();
        assert!(printed.starts_with("seed = 3\n"), "{printed}");
        assert!(
            printed.contains("[excite]") && printed.contains("steering = 0.35"),
            "{printed}"
        );
        // What it prints loads as the same configuration.
        let again = load(&printed).unwrap();
        let mut reloaded = again.excite().unwrap().clone();
        assert_eq!(reloaded.command(2.0, Some(&rest)), expected);
        assert!(
            !load(SITL)
                .unwrap()
                .resolved_toml()
                .unwrap()
                .contains("[excite]")
        );
    }

    #[test]
    fn the_shipped_configs_load() {
        for text in [SITL, CAR, SITL_EXCITE] {
            let c = load(text).unwrap_or_else(|e| panic!("{e}"));
            assert_eq!(c.controller().config().period, 0.01);
            assert_eq!(c.excite().is_some(), text == SITL_EXCITE);
        }
    }

    /// The controller models the actuators of the `[actuators]` table (the preset's figures
    /// with any replaced), and none without it.
    #[test]
    fn the_controller_models_the_actuators_table() {
        let modelled = |text: &str| load(text).unwrap().controller().config().actuators;
        assert!(SITL.contains(SITL_ACTUATORS));
        let fullsize = ActuatorModel::Realistic(ActuatorParams::fullsize());
        assert_eq!(modelled(SITL), fullsize);
        assert_eq!(
            modelled(&SITL.replace(SITL_ACTUATORS, "")),
            ActuatorModel::Ideal
        );
        let mut rc10 = ActuatorParams::rc10();
        assert_eq!(modelled(CAR), ActuatorModel::Realistic(rc10));
        let slower = CAR.replace(
            "kind = \"realistic\"",
            "kind = \"realistic\"\nsteering = { dead_time = 0.08 }",
        );
        rc10.steering.dead_time = 0.08;
        assert_eq!(modelled(&slower), ActuatorModel::Realistic(rc10));
    }

    /// The commented `[excite]` block of `config/car.toml`, uncommented, loads: within the
    /// example servo's reach (-0.263 to +0.313 rad) and inside its geofence.
    #[test]
    fn the_commented_excite_block_of_car_toml_loads() {
        let start = CAR.find("# [excite]\n").unwrap();
        let end = start + CAR[start..].find("\n\n").unwrap();
        let block: String = CAR[start..end]
            .lines()
            .map(|l| format!("{}\n", l.trim_start_matches("# ")))
            .collect();
        let text = format!("{}{block}{}", &CAR[..start], &CAR[end..]);
        let c = load(&text).unwrap_or_else(|e| panic!("{e}"));
        assert!(c.excite().is_some());
        let file: OnboardFile = toml::from_str(&text).unwrap();
        let (excite, fence) = (file.excite.unwrap(), file.failsafe.geofence.unwrap());
        let (min, max) = c.car().steering_range();
        assert!(-excite.steering >= min && excite.steering <= max);
        assert!(excite.floor.x_min > fence.x_min && excite.floor.x_max < fence.x_max);
        assert!(excite.floor.y_min > fence.y_min && excite.floor.y_max < fence.y_max);
    }

    /// `drift-onboard check` and `drift check` say the same of the tables they share.
    #[test]
    fn the_shared_tables_give_the_scenarios_messages() {
        let scenario = include_str!("../../../../scenarios/fixed_circle.toml");
        let scenario_error = |text: &str| {
            let path = Path::new("car.toml");
            drift_io::scenario::ScenarioFile::parse(text, path)
                .and_then(|f| f.validate(text, path))
                .map(|_| ())
                .unwrap_err()
        };
        let pid = "\n[controller.overrides.curvature.pid]\nderivative_filter = -1.0\n";
        let edits: [&dyn Fn(&str) -> String; 4] = [
            &|t| t.replacen("radius = 10.0", "radius = \"ten\"", 1),
            &|t| t.replacen("radius = 10.0", "radius = -1.0", 1),
            &|t| format!("{t}{pid}"),
            &|t| format!("{t}\n[controller.overrides.sideslip.pid]\nkpp = 1.0\n"),
        ];
        for edit in edits {
            let car = load(&edit(SITL)).map(|_| ()).unwrap_err();
            let sim = scenario_error(&edit(scenario));
            assert_eq!(car.message, sim.message);
            assert!(car.line.is_some() && sim.line.is_some(), "{car} / {sim}");
        }
    }

    #[test]
    fn errors_name_the_file_line_key_and_value() {
        let cases = [
            (
                SITL.replace("[vesc]\n", "[vesc]\nbrake_curent = 4.0\n"),
                "brake_curent",
                Some("brake_curent = 4.0"),
            ),
            (
                SITL.replace("[vesc]\n", "[vesc]\nbrake_current = -1.0\n"),
                "`vesc.brake_current` = -1",
                Some("brake_current = -1.0"),
            ),
            (
                SITL.replace("[failsafe]\n", "[failsafe]\nmocap_stop_after = 0.005\n"),
                "mocap_stop_after",
                Some("mocap_stop_after = 0.005"),
            ),
            (
                SITL.replace("[car]\n", "[car]\npole_pairs = 0\n"),
                "pole_pairs",
                Some("pole_pairs = 0"),
            ),
            (
                SITL.replace("radius = 10.0", "radius = -10.0"),
                "`task.radius` = -10",
                Some("radius = -10.0"),
            ),
            (
                // The task is the `[task]` table's alone.
                SITL.replace(
                    "[car]\n",
                    "[controller.overrides.outer]\nradius = 5.0\n[car]\n",
                ),
                "`controller.overrides.outer.radius` cannot apply",
                Some("radius = 5.0"),
            ),
            (
                SITL.replace("[log]\n", "[realtime]\npriority = 120\n[log]\n"),
                "`realtime.priority` = 120",
                Some("priority = 120"),
            ),
            // The excitation's own checks, with the scenario's messages.
            (
                format!("{SITL}{EXCITE}").replace("margin = 2.0", "margin = 6.0"),
                "`excite.margin` = 6: must be below half the floor's smaller side",
                Some("margin = 6.0"),
            ),
            (
                format!("{SITL}{EXCITE}").replace("hold = 1.5", "hold = 1.5\nstearing = 0.2"),
                "stearing",
                Some("stearing = 0.2"),
            ),
            (
                format!("{SITL}{EXCITE}").replace("hold = 1.5\n", ""),
                "hold",
                None,
            ),
            // The actuators' table, with the scenario's messages.
            (
                SITL.replace(
                    SITL_ACTUATORS,
                    "[actuators]\nkind = \"ideal\"\nsteering = { dead_time = 0.1 }\n",
                ),
                "`actuators.steering` does not apply to ideal actuators",
                None,
            ),
            (
                SITL.replace(
                    SITL_ACTUATORS,
                    "[actuators]\nkind = \"realistic\"\nsteering = { dead_time = -0.1 }\n",
                ),
                "actuators.steering.dead_time",
                None,
            ),
            // Steering beyond the servo's reach, on either side.
            (
                format!("{SITL}{EXCITE}").replace("steering = 0.35", "steering = 0.4"),
                "`excite.steering` = 0.4: beyond the car's steering range [-0.387, 0.437] rad",
                Some("steering = 0.4"),
            ),
            (
                format!("{SITL}{EXCITE}").replace("servo_max = 1.0", "servo_max = 0.9"),
                "`excite.steering` = 0.35: beyond the car's steering range [-0.305, 0.437] rad",
                Some("steering = 0.35"),
            ),
        ];
        for (text, needle, line_text) in cases {
            let e = load(&text).map(|_| ()).unwrap_err();
            let message = e.to_string();
            assert!(message.starts_with("car.toml:"), "{message}");
            assert!(message.contains(needle), "{needle}: {message}");
            if let Some(line_text) = line_text {
                let line = text.lines().position(|l| l.starts_with(line_text)).unwrap() + 1;
                assert_eq!(e.line, Some(line), "{message}");
            }
        }
    }
}
