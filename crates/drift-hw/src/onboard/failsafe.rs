//! The safety state machine: a pure function of (time, input ages, the estimate, the operator's
//! deadman), tested with an injected clock (reliability.md §2.1).
//!
//! ```text
//!             arm edge + ≥ rearm_healthy s healthy
//!  Disarmed ─────────────────────────────────────▶ Driving ◀──── fresh pose ────┐
//!     ▲                                              │  └── pose older than ──▶ Degraded
//!     │                                  any trip    ▼      mocap_degraded_after    │
//!     └────────── (never: a stop latches) ──────  Stopped ◀────── any trip ─────────┘
//!                                                    │ arm edge + ≥ rearm_healthy s healthy
//!                                                    └──────────────────────────▶ Driving
//! ```
//!
//! Timeouts are deadlines for the stop command on the wire: a check trips at the first tick at
//! which its input would be older than the timeout by the next tick, allowing that tick to be
//! a whole period late (age > timeout − 2 periods), so the neutral frame goes out no later
//! than the timeout after the last input even on a loaded machine. Measured on the simulated
//! car with both cores busy (issue 14 item 10): the deadman stops 190–197 ms after the last
//! heartbeat with the old allowance of 20 % of a period, 3 ms from the promise; see the README
//! for the numbers with this one.
//! A stop latches: only an explicit arm (a rising edge of the deadman's enable flag, seen while
//! stopped or disarmed) after at least `rearm_healthy` seconds of continuous health drives
//! again; [`StopReason::Shutdown`] is final.

use serde::{Deserialize, Serialize};

use crate::error::{Error, Result, non_negative, positive};

/// An axis-aligned box of the world frame the car must stay inside \[m\].
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Geofence {
    /// Lowest x \[m\].
    pub x_min: f64,
    /// Highest x \[m\].
    pub x_max: f64,
    /// Lowest y \[m\].
    pub y_min: f64,
    /// Highest y \[m\].
    pub y_max: f64,
}

impl Geofence {
    /// Whether (`x`, `y`) \[m\] lies at least `margin` \[m\] inside the box.
    #[must_use]
    pub fn contains(&self, x: f64, y: f64, margin: f64) -> bool {
        x - margin >= self.x_min
            && x + margin <= self.x_max
            && y - margin >= self.y_min
            && y + margin <= self.y_max
    }
}

/// The failsafes' thresholds: the `[failsafe]` table of the car's configuration. Defaults are
/// reliability.md §2.1's proposals.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct FailsafeConfig {
    /// Pose age beyond which the loop runs on prediction alone (Degraded) \[s\]. Default 0.02.
    pub mocap_degraded_after: f64,
    /// Pose age that stops the car \[s\]. Default 0.1.
    pub mocap_stop_after: f64,
    /// Age of the VESC's last telemetry reply that stops the car \[s\]. Default 0.1.
    pub vesc_stop_after: f64,
    /// Age of the operator's last enabling heartbeat that stops the car \[s\]. Default 0.2.
    pub deadman_timeout: f64,
    /// Largest |sideslip| of the drift envelope \[rad\]. Default 2.0 (115°): the rc10's start-up
    /// overshoots β_ref −1.2 to −1.67 in simulation, and a spin passes through ±π.
    pub spin_sideslip_max: f64,
    /// Speed below which the sideslip is not checked (it is meaningless at rest) \[m/s\].
    /// Default 0.5.
    pub spin_min_speed: f64,
    /// Largest |yaw rate| of the drift envelope \[rad/s\]. Default 8.
    pub spin_yaw_rate_max: f64,
    /// How long the estimate may stay outside the envelope before the car stops \[s\].
    /// Default 0.25.
    pub spin_persistence: f64,
    /// The box the car must stay inside; none by default.
    pub geofence: Option<Geofence>,
    /// Deceleration assumed when braking, for the geofence's margin v²/(2a) \[m/s²\].
    /// Default 2.
    pub braking_deceleration: f64,
    /// Longest gap between two loop ticks before the loop counts as stalled \[s\]. Default 0.05.
    pub watchdog: f64,
    /// Continuous health needed before an arm drives \[s\]. Default 1.
    pub rearm_healthy: f64,
    /// Largest jump of the mocap position between consecutive frames; a longer jump is a bad
    /// frame, treated as missing \[m\]. Default 0.3.
    pub max_pose_jump: f64,
}

impl Default for FailsafeConfig {
    fn default() -> Self {
        Self {
            mocap_degraded_after: 0.02,
            mocap_stop_after: 0.1,
            vesc_stop_after: 0.1,
            deadman_timeout: 0.2,
            spin_sideslip_max: 2.0,
            spin_min_speed: 0.5,
            spin_yaw_rate_max: 8.0,
            spin_persistence: 0.25,
            geofence: None,
            braking_deceleration: 2.0,
            watchdog: 0.05,
            rearm_healthy: 1.0,
            max_pose_jump: 0.3,
        }
    }
}

impl FailsafeConfig {
    /// Checks every threshold: positive and finite, the degraded age below the stop age, and
    /// each timeout longer than the loop `period` \[s\].
    ///
    /// # Errors
    /// [`Error::InvalidParameter`] naming the first offending field.
    pub fn validate(&self, period: f64) -> Result<()> {
        for (name, value) in [
            ("mocap_degraded_after", self.mocap_degraded_after),
            ("mocap_stop_after", self.mocap_stop_after),
            ("vesc_stop_after", self.vesc_stop_after),
            ("deadman_timeout", self.deadman_timeout),
            ("watchdog", self.watchdog),
        ] {
            if !(value.is_finite() && value > period) {
                return Err(Error::InvalidParameter {
                    name,
                    value,
                    reason: "must be finite and longer than the loop's period",
                });
            }
        }
        for (name, value) in [
            ("spin_sideslip_max", self.spin_sideslip_max),
            ("spin_yaw_rate_max", self.spin_yaw_rate_max),
            ("braking_deceleration", self.braking_deceleration),
            ("max_pose_jump", self.max_pose_jump),
        ] {
            positive(name, value)?;
        }
        for (name, value) in [
            ("spin_persistence", self.spin_persistence),
            ("spin_min_speed", self.spin_min_speed),
            ("rearm_healthy", self.rearm_healthy),
        ] {
            non_negative(name, value)?;
        }
        if self.mocap_degraded_after >= self.mocap_stop_after {
            return Err(Error::InvalidParameter {
                name: "mocap_degraded_after",
                value: self.mocap_degraded_after,
                reason: "must be shorter than mocap_stop_after",
            });
        }
        if let Some(fence) = self.geofence {
            let finite = [fence.x_min, fence.x_max, fence.y_min, fence.y_max]
                .iter()
                .all(|v| v.is_finite());
            if !finite || fence.x_min >= fence.x_max || fence.y_min >= fence.y_max {
                return Err(Error::InvalidParameter {
                    name: "geofence",
                    value: fence.x_max - fence.x_min,
                    reason: "bounds must be finite with x_min < x_max and y_min < y_max",
                });
            }
        }
        Ok(())
    }
}

/// What the safety state machine allows.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Mode {
    /// Never armed since the start: neutral commands.
    #[default]
    Disarmed,
    /// The controller drives on fresh poses.
    Driving,
    /// The controller drives on the Kalman filter's prediction: the pose is late.
    Degraded,
    /// A failsafe tripped (or the program is shutting down): neutral commands until re-armed.
    Stopped,
}

impl Mode {
    /// Whether the controller's commands go to the car.
    #[must_use]
    pub fn drives(self) -> bool {
        matches!(self, Self::Driving | Self::Degraded)
    }
}

/// Why the car stopped.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum StopReason {
    /// No valid pose for `mocap_stop_after`.
    MocapLost,
    /// No VESC telemetry for `vesc_stop_after`.
    VescLost,
    /// No IMU reply for `vesc_stop_after` while `[vesc] imu` is on.
    ImuLost,
    /// The serial port failed.
    SerialLost,
    /// The operator released the deadman, or its heartbeat stopped.
    Deadman,
    /// The estimate left the drift envelope for `spin_persistence`.
    SpinOut,
    /// The car would leave the geofence before it could brake.
    Geofence,
    /// The loop stalled for longer than `watchdog`.
    Watchdog,
    /// The controller produced a non-finite command.
    NonFinite,
    /// SIGINT/SIGTERM or the end of the run: final.
    Shutdown,
}

impl std::fmt::Display for StopReason {
    /// The name the log's `/events` use (`mocap_lost`, `deadman`, …).
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match serde_json::to_value(self) {
            Ok(serde_json::Value::String(name)) => f.write_str(&name),
            _ => write!(f, "{self:?}"),
        }
    }
}

/// What the car's estimator says about its motion, for the envelope and the geofence.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Motion {
    /// Position x \[m\].
    pub x: f64,
    /// Position y \[m\].
    pub y: f64,
    /// Speed \[m/s\].
    pub speed: f64,
    /// Sideslip β \[rad\].
    pub sideslip: f64,
    /// Yaw rate \[rad/s\].
    pub yaw_rate: f64,
}

/// One tick's inputs.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Inputs {
    /// Now \[s\].
    pub t: f64,
    /// Arrival of the last valid pose \[s\], if any.
    pub last_pose: Option<f64>,
    /// Arrival of the last VESC telemetry reply \[s\], if any.
    pub last_vesc: Option<f64>,
    /// Arrival of the last enabling heartbeat \[s\], if any (a disabling one clears it).
    pub last_enable: Option<f64>,
    /// Whether the IMU is an input (`[vesc] imu`): then its silence stops the car, and keeps
    /// it from arming, as the VESC's would.
    pub imu_required: bool,
    /// Arrival of the last IMU reply \[s\], if any.
    pub last_imu: Option<f64>,
    /// The estimated motion, if the estimator has one.
    pub motion: Option<Motion>,
}

/// A change of mode, for the log.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct Transition {
    /// The mode before.
    pub from: Mode,
    /// The mode after.
    pub to: Mode,
    /// Why, when the new mode is [`Mode::Stopped`].
    pub reason: Option<StopReason>,
}

/// The safety state machine.
#[derive(Debug, Clone)]
pub struct Failsafe {
    config: FailsafeConfig,
    period: f64,
    mode: Mode,
    reason: Option<StopReason>,
    /// What made the last tick unhealthy, if anything (outside the envelope: `SpinOut`).
    unhealthy: Option<StopReason>,
    /// Start of the current run of healthy ticks \[s\].
    healthy_since: Option<f64>,
    /// Start of the current excursion outside the envelope \[s\].
    outside_since: Option<f64>,
    /// Whether the deadman was enabled at the previous tick.
    was_enabled: bool,
    /// A rising edge of the deadman was seen since the last stop.
    arm_requested: bool,
    /// The previous tick \[s\].
    last_tick: Option<f64>,
}

impl Failsafe {
    /// A disarmed state machine for a loop of `period` \[s\].
    ///
    /// # Errors
    /// [`Error::InvalidParameter`] if `config` is out of range or `period` is not positive.
    pub fn new(config: FailsafeConfig, period: f64) -> Result<Self> {
        if !(period.is_finite() && period > 0.0) {
            return Err(Error::InvalidParameter {
                name: "period",
                value: period,
                reason: "must be finite and > 0",
            });
        }
        config.validate(period)?;
        Ok(Self {
            config,
            period,
            mode: Mode::Disarmed,
            reason: None,
            unhealthy: None,
            healthy_since: None,
            outside_since: None,
            was_enabled: false,
            arm_requested: false,
            last_tick: None,
        })
    }

    /// The thresholds.
    #[must_use]
    pub fn config(&self) -> &FailsafeConfig {
        &self.config
    }

    /// The current mode.
    #[must_use]
    pub fn mode(&self) -> Mode {
        self.mode
    }

    /// Why the car is stopped, if it is.
    #[must_use]
    pub fn reason(&self) -> Option<StopReason> {
        self.reason
    }

    /// What keeps a disarmed or stopped car from arming at the last tick: the check that
    /// failed (the envelope's as [`StopReason::SpinOut`]), or `None` if every check passed.
    #[must_use]
    pub fn unhealthy(&self) -> Option<StopReason> {
        self.unhealthy
    }

    /// Whether a stop of `timeout` \[s\] trips for an input of `age` \[s\] (see the module docs).
    fn late(&self, age: f64, timeout: f64) -> bool {
        age > timeout - 2.0 * self.period
    }

    /// Age of an input that arrived at `at` \[s\], infinite if it never did.
    fn age(t: f64, at: Option<f64>) -> f64 {
        at.map_or(f64::INFINITY, |a| (t - a).max(0.0))
    }

    /// The first stop this tick's inputs call for, ignoring the envelope's persistence.
    fn trip(&self, inputs: &Inputs) -> Option<StopReason> {
        let c = &self.config;
        let t = inputs.t;
        if self.late(Self::age(t, inputs.last_enable), c.deadman_timeout) {
            return Some(StopReason::Deadman);
        }
        if self.late(Self::age(t, inputs.last_pose), c.mocap_stop_after) {
            return Some(StopReason::MocapLost);
        }
        if self.late(Self::age(t, inputs.last_vesc), c.vesc_stop_after) {
            return Some(StopReason::VescLost);
        }
        if inputs.imu_required && self.late(Self::age(t, inputs.last_imu), c.vesc_stop_after) {
            return Some(StopReason::ImuLost);
        }
        if let (Some(fence), Some(m)) = (c.geofence, inputs.motion) {
            let margin = m.speed * m.speed / (2.0 * c.braking_deceleration);
            if !fence.contains(m.x, m.y, margin) {
                return Some(StopReason::Geofence);
            }
        }
        None
    }

    /// Whether the motion is outside the drift envelope, or unknown.
    fn outside_envelope(&self, motion: Option<Motion>) -> bool {
        let c = &self.config;
        motion.is_none_or(|m| {
            let sideslip_ok = m.speed < c.spin_min_speed || m.sideslip.abs() <= c.spin_sideslip_max;
            !(sideslip_ok && m.yaw_rate.abs() <= c.spin_yaw_rate_max)
        })
    }

    /// Advances to `inputs.t` and returns the transition, if the mode changed.
    pub fn update(&mut self, inputs: &Inputs) -> Option<Transition> {
        let t = inputs.t;
        let stalled = self
            .last_tick
            .is_some_and(|last| t - last > self.config.watchdog);
        self.last_tick = Some(t);

        let enabled = !self.late(
            Self::age(t, inputs.last_enable),
            self.config.deadman_timeout,
        );
        if enabled && !self.was_enabled {
            self.arm_requested = true;
        }
        self.was_enabled = enabled;

        let trip = if stalled {
            Some(StopReason::Watchdog)
        } else {
            self.trip(inputs)
        };
        let outside = self.outside_envelope(inputs.motion);
        self.unhealthy = trip.or(outside.then_some(StopReason::SpinOut));
        let healthy = self.unhealthy.is_none();
        if healthy {
            self.healthy_since.get_or_insert(t);
        } else {
            self.healthy_since = None;
        }

        let from = self.mode;
        match self.mode {
            Mode::Driving | Mode::Degraded => {
                if outside {
                    self.outside_since.get_or_insert(t);
                } else {
                    self.outside_since = None;
                }
                let spun = self
                    .outside_since
                    .is_some_and(|since| t - since >= self.config.spin_persistence);
                if let Some(reason) = trip.or(spun.then_some(StopReason::SpinOut)) {
                    self.stop(reason);
                } else {
                    let pose_age = Self::age(t, inputs.last_pose);
                    self.mode = if pose_age > self.config.mocap_degraded_after {
                        Mode::Degraded
                    } else {
                        Mode::Driving
                    };
                }
            }
            Mode::Disarmed | Mode::Stopped => {
                let final_stop = self.reason == Some(StopReason::Shutdown);
                let rested = self
                    .healthy_since
                    .is_some_and(|since| t - since >= self.config.rearm_healthy);
                if !final_stop && self.arm_requested && rested {
                    self.mode = Mode::Driving;
                    self.reason = None;
                    self.arm_requested = false;
                    self.outside_since = None;
                }
            }
        }
        (self.mode != from).then_some(Transition {
            from,
            to: self.mode,
            reason: self.reason,
        })
    }

    /// Stops the car for `reason` now (a serial error, a non-finite command, a shutdown).
    /// Returns the transition, if the mode changed.
    pub fn stop(&mut self, reason: StopReason) -> Option<Transition> {
        let from = self.mode;
        let changed = from != Mode::Stopped || self.reason != Some(reason);
        if self.reason != Some(StopReason::Shutdown) {
            self.reason = Some(reason);
        }
        self.mode = Mode::Stopped;
        self.arm_requested = false;
        self.healthy_since = None;
        changed.then_some(Transition {
            from,
            to: Mode::Stopped,
            reason: self.reason,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const PERIOD: f64 = 0.01;

    fn calm() -> Motion {
        Motion {
            x: 0.0,
            y: -1.0,
            speed: 1.0,
            sideslip: -1.2,
            yaw_rate: 1.2,
        }
    }

    /// A loop that gets every input fresh at every tick until told otherwise.
    struct Bench {
        fs: Failsafe,
        inputs: Inputs,
        k: u32,
    }

    impl Bench {
        fn new(config: FailsafeConfig) -> Self {
            Self {
                fs: Failsafe::new(config, PERIOD).unwrap(),
                inputs: Inputs::default(),
                k: 0,
            }
        }

        fn t(&self) -> f64 {
            f64::from(self.k) * PERIOD
        }

        /// One tick with fresh pose, VESC and deadman unless `stale` says otherwise.
        fn tick(&mut self, fresh: [bool; 3], motion: Option<Motion>) -> Option<Transition> {
            let t = self.t();
            if fresh[0] {
                self.inputs.last_pose = Some(t);
            }
            if fresh[1] {
                self.inputs.last_vesc = Some(t);
            }
            if fresh[2] {
                self.inputs.last_enable = Some(t);
            }
            self.inputs.t = t;
            self.inputs.motion = motion;
            self.k += 1;
            self.fs.update(&self.inputs)
        }

        fn run(&mut self, seconds: f64, fresh: [bool; 3], motion: Option<Motion>) {
            let end = self.t() + seconds;
            while self.t() < end - 1e-9 {
                self.tick(fresh, motion);
            }
        }

        fn arm(&mut self) {
            self.run(1.05, [true; 3], Some(calm()));
            assert_eq!(self.fs.mode(), Mode::Driving);
        }
    }

    #[test]
    fn arms_only_after_a_second_of_health() {
        let mut b = Bench::new(FailsafeConfig::default());
        b.run(0.95, [true; 3], Some(calm()));
        assert_eq!(b.fs.mode(), Mode::Disarmed);
        b.run(0.1, [true; 3], Some(calm()));
        assert_eq!(b.fs.mode(), Mode::Driving);
    }

    #[test]
    fn mocap_silence_degrades_then_stops_by_its_deadline() {
        let mut b = Bench::new(FailsafeConfig::default());
        b.arm();
        let last_frame = b.t();
        b.tick([true; 3], Some(calm()));
        let mut degraded_at = None;
        let mut stopped_at = None;
        for _ in 0..20 {
            let t = b.t();
            if let Some(tr) = b.tick([false, true, true], Some(calm())) {
                match tr.to {
                    Mode::Degraded => degraded_at = Some(t),
                    Mode::Stopped => {
                        assert_eq!(tr.reason, Some(StopReason::MocapLost));
                        stopped_at = Some(t);
                    }
                    other => panic!("{other:?}"),
                }
            }
        }
        let degraded = degraded_at.unwrap() - last_frame;
        let stopped = stopped_at.unwrap() - last_frame;
        assert!(degraded > 0.02 && degraded <= 0.03 + 1e-9, "{degraded}");
        // A whole period of room: the stop goes out a period before the deadline at the
        // latest, so a tick a period late still meets it.
        assert!(stopped > 0.08 - 1e-9 && stopped <= 0.09 + 1e-9, "{stopped}");
    }

    #[test]
    fn a_late_pose_that_returns_recovers_from_degraded() {
        let mut b = Bench::new(FailsafeConfig::default());
        b.arm();
        b.run(0.05, [false, true, true], Some(calm()));
        assert_eq!(b.fs.mode(), Mode::Degraded);
        b.tick([true; 3], Some(calm()));
        assert_eq!(b.fs.mode(), Mode::Driving);
    }

    #[test]
    fn each_timeout_stops_with_its_reason() {
        for (fresh, reason, deadline) in [
            ([true, false, true], StopReason::VescLost, 0.1),
            ([true, true, false], StopReason::Deadman, 0.2),
        ] {
            let mut b = Bench::new(FailsafeConfig::default());
            b.arm();
            let last = b.t() - PERIOD;
            let mut at = None;
            for _ in 0..40 {
                let t = b.t();
                if let Some(tr) = b.tick(fresh, Some(calm())) {
                    assert_eq!(tr.reason, Some(reason));
                    at.get_or_insert(t);
                }
            }
            let age = at.unwrap() - last;
            assert!(
                age <= deadline - PERIOD + 1e-9 && age > deadline - 2.0 * PERIOD - 1e-9,
                "{reason:?} {age}"
            );
        }
    }

    #[test]
    fn a_stop_latches_until_an_arm_edge_and_a_healthy_second() {
        let mut b = Bench::new(FailsafeConfig::default());
        b.arm();
        b.run(0.2, [false, true, true], Some(calm()));
        assert_eq!(b.fs.mode(), Mode::Stopped);
        // Everything healthy again but the deadman held throughout: no edge, no drive.
        b.run(3.0, [true; 3], Some(calm()));
        assert_eq!(b.fs.mode(), Mode::Stopped);
        // Release and press again: drives after a healthy second, not before.
        b.run(0.5, [true, true, false], Some(calm()));
        b.run(0.9, [true; 3], Some(calm()));
        assert_eq!(b.fs.mode(), Mode::Stopped);
        b.run(0.2, [true; 3], Some(calm()));
        assert_eq!(b.fs.mode(), Mode::Driving);
        assert_eq!(b.fs.reason(), None);
    }

    #[test]
    fn spin_out_needs_persistence_and_nominal_drift_never_trips() {
        let mut b = Bench::new(FailsafeConfig::default());
        b.arm();
        let spin = Motion {
            sideslip: -2.5,
            ..calm()
        };
        // A 0.2 s excursion is tolerated...
        b.run(0.2, [true; 3], Some(spin));
        b.run(1.0, [true; 3], Some(calm()));
        assert_eq!(b.fs.mode(), Mode::Driving);
        // ...a 0.25 s one is not.
        let start = b.t();
        let mut at = None;
        for _ in 0..40 {
            let t = b.t();
            if b.tick([true; 3], Some(spin)).is_some() {
                at.get_or_insert(t);
            }
        }
        assert_eq!(b.fs.reason(), Some(StopReason::SpinOut));
        let after = at.unwrap() - start;
        assert!((0.25 - 1e-9..0.26 + 1e-9).contains(&after), "{after}");
    }

    #[test]
    fn the_geofence_keeps_a_braking_margin() {
        let config = FailsafeConfig {
            geofence: Some(Geofence {
                x_min: -2.0,
                x_max: 2.0,
                y_min: -2.0,
                y_max: 2.0,
            }),
            ..FailsafeConfig::default()
        };
        let mut b = Bench::new(config);
        b.arm();
        // 2 m/s needs 1 m at 2 m/s²: 1.05 m from the edge trips nothing, 0.95 m trips.
        let near = |x| Motion {
            x,
            speed: 2.0,
            ..calm()
        };
        b.tick([true; 3], Some(near(0.95)));
        assert_eq!(b.fs.mode(), Mode::Driving);
        let tr = b.tick([true; 3], Some(near(1.05))).unwrap();
        assert_eq!(tr.reason, Some(StopReason::Geofence));
    }

    #[test]
    fn a_stalled_loop_trips_the_watchdog() {
        let mut b = Bench::new(FailsafeConfig::default());
        b.arm();
        b.k += 6; // 60 ms without a tick
        let tr = b.tick([true; 3], Some(calm())).unwrap();
        assert_eq!(tr.reason, Some(StopReason::Watchdog));
    }

    #[test]
    fn shutdown_is_final() {
        let mut b = Bench::new(FailsafeConfig::default());
        b.arm();
        b.fs.stop(StopReason::Shutdown);
        b.fs.stop(StopReason::SerialLost);
        assert_eq!(b.fs.reason(), Some(StopReason::Shutdown));
        b.run(0.5, [true, true, false], Some(calm()));
        b.run(2.0, [true; 3], Some(calm()));
        assert_eq!(b.fs.mode(), Mode::Stopped);
    }

    #[test]
    fn never_arms_without_a_pose_or_the_vesc() {
        for fresh in [[false, true, true], [true, false, true]] {
            let mut b = Bench::new(FailsafeConfig::default());
            b.run(3.0, fresh, Some(calm()));
            assert_eq!(b.fs.mode(), Mode::Disarmed);
        }
    }

    #[test]
    fn a_required_imu_that_is_silent_keeps_the_car_from_arming_and_stops_it() {
        let mut b = Bench::new(FailsafeConfig::default());
        b.inputs.imu_required = true;
        b.run(3.0, [true; 3], Some(calm()));
        assert_eq!(b.fs.mode(), Mode::Disarmed);
        assert_eq!(b.fs.unhealthy(), Some(StopReason::ImuLost));
        // The IMU answers: the car arms; it falls silent: the car stops.
        for _ in 0..110 {
            b.inputs.last_imu = Some(b.t());
            b.tick([true; 3], Some(calm()));
        }
        assert_eq!(b.fs.mode(), Mode::Driving);
        b.run(0.1, [true; 3], Some(calm()));
        assert_eq!(b.fs.mode(), Mode::Stopped);
        assert_eq!(b.fs.reason(), Some(StopReason::ImuLost));
    }

    #[test]
    fn invalid_thresholds_are_named() {
        let config = FailsafeConfig {
            mocap_stop_after: 0.005,
            ..FailsafeConfig::default()
        };
        let err = Failsafe::new(config, PERIOD).unwrap_err();
        assert!(err.to_string().contains("mocap_stop_after"), "{err}");
    }
}
