//! The one line on stderr that says why the car stopped: what tripped, when, against which
//! limit, and the last good values (pose, estimate, VESC), beside the log's `/events` record;
//! and the same line for what keeps a car from arming while the operator holds the deadman.
//!
//! ```text
//! drift-onboard: stopped at 6.174 s: deadman: no enabling heartbeat for 0.190 s (limit 0.200 s);
//!   last pose (1.234, -9.876) m, yaw 0.120 rad, 0.004 s old; estimate 4.10 m/s, sideslip
//!   -0.620 rad, yaw rate 0.410 rad/s; VESC 8123 ERPM, 16.8 V, 0.003 s old
//! ```
//! (one line; wrapped here).

use std::fmt;

use super::core::VescReport;
use super::failsafe::{FailsafeConfig, Motion, StopReason};
use crate::mocap::Pose2;

/// What a notice reports.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum NoticeKind {
    /// The car stopped.
    Stopped,
    /// The operator holds the deadman but a check keeps the car from arming.
    NotArming,
}

/// Everything the stop line says, captured at the stop.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StopNotice {
    /// A stop, or a refused arm.
    pub kind: NoticeKind,
    /// When \[s\] on the loop's clock.
    pub t: f64,
    /// What tripped.
    pub reason: StopReason,
    /// The thresholds the reason is checked against.
    pub limits: FailsafeConfig,
    /// Time since the previous tick \[s\], if there was one.
    pub loop_gap: Option<f64>,
    /// The last valid pose and its age \[s\], if any.
    pub pose: Option<(Pose2, f64)>,
    /// Age of the last enabling heartbeat \[s\]; `None` if released (or never held).
    pub deadman_age: Option<f64>,
    /// The estimated motion, if the filter has one.
    pub motion: Option<Motion>,
    /// The VESC's last report and its age \[s\], if any.
    pub vesc: Option<(VescReport, f64)>,
    /// Age of the last IMU yaw rate \[s\], if any.
    pub imu_age: Option<f64>,
}

/// `age` as "0.123 s", or "ever" when nothing arrived.
struct Age(Option<f64>);

impl fmt::Display for Age {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self.0 {
            Some(age) => write!(f, "{age:.3} s"),
            None => f.write_str("ever"),
        }
    }
}

impl StopNotice {
    /// What tripped, in words, with its limit.
    fn what(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let c = &self.limits;
        match self.reason {
            StopReason::MocapLost => write!(
                f,
                "no valid pose for {} (limit {:.3} s)",
                Age(self.pose.map(|(_, age)| age)),
                c.mocap_stop_after
            ),
            StopReason::VescLost => write!(
                f,
                "no VESC telemetry (GET_VALUES reply) for {} (limit {:.3} s)",
                Age(self.vesc.map(|(_, age)| age)),
                c.vesc_stop_after
            ),
            StopReason::ImuLost => write!(
                f,
                "no IMU reply (GET_IMU_DATA) for {} (limit {:.3} s) with [vesc] imu = true; \
                 enable the IMU on the VESC, or set imu = false to drive on the mocap alone",
                Age(self.imu_age),
                c.vesc_stop_after
            ),
            StopReason::SerialLost => f.write_str("the serial link to the VESC failed"),
            StopReason::Deadman => match self.deadman_age {
                Some(age) => write!(
                    f,
                    "no enabling heartbeat for {age:.3} s (limit {:.3} s)",
                    c.deadman_timeout
                ),
                None => f.write_str("the operator released the deadman"),
            },
            StopReason::SpinOut => write!(
                f,
                "outside the drift envelope for {:.3} s (|sideslip| <= {:.3} rad above {:.2} m/s, \
                 |yaw rate| <= {:.3} rad/s)",
                c.spin_persistence, c.spin_sideslip_max, c.spin_min_speed, c.spin_yaw_rate_max
            ),
            StopReason::Geofence => {
                let margin = self
                    .motion
                    .map_or(0.0, |m| m.speed * m.speed / (2.0 * c.braking_deceleration));
                write!(
                    f,
                    "the geofence is nearer than the braking distance {margin:.2} m \
                     (v^2 / 2a, a = {:.2} m/s^2)",
                    c.braking_deceleration
                )
            }
            StopReason::Watchdog => write!(
                f,
                "the loop stalled: {} between ticks (limit {:.3} s)",
                Age(self.loop_gap),
                c.watchdog
            ),
            StopReason::NonFinite => {
                f.write_str("the controller commanded a non-finite wheel speed or steering")
            }
            StopReason::Shutdown => f.write_str("SIGINT, SIGTERM or the end of --duration"),
        }
    }
}

impl fmt::Display for StopNotice {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let kind = match self.kind {
            NoticeKind::Stopped => "stopped",
            NoticeKind::NotArming => "not arming",
        };
        write!(
            f,
            "drift-onboard: {kind} at {:.3} s: {}: ",
            self.t, self.reason
        )?;
        self.what(f)?;
        match self.pose {
            Some((p, age)) => write!(
                f,
                "; last pose ({:.3}, {:.3}) m, yaw {:.3} rad, {age:.3} s old",
                p.x, p.y, p.yaw
            )?,
            None => f.write_str("; no pose ever")?,
        }
        if let Some(m) = self.motion {
            write!(
                f,
                "; estimate {:.2} m/s, sideslip {:.3} rad, yaw rate {:.3} rad/s",
                m.speed, m.sideslip, m.yaw_rate
            )?;
        }
        match self.vesc {
            Some((v, age)) => write!(
                f,
                "; VESC {} ERPM, {:.1} V, fault {}, {age:.3} s old",
                v.speed_erpm, v.voltage_in, v.fault_code
            ),
            None => f.write_str("; no VESC telemetry ever"),
        }
    }
}

/// When to print a [`NoticeKind::NotArming`] notice: once its reason has held for
/// [`Self::HOLD`] (a pose that is about to arrive is no news), then every [`Self::REPEAT`]
/// while it lasts, and at once for a new reason once that has held.
#[derive(Debug, Clone, Copy, Default)]
pub struct NotArmingThrottle {
    /// The reason and since when \[s\].
    since: Option<(StopReason, f64)>,
    /// When it was last printed \[s\].
    printed: Option<f64>,
}

impl NotArmingThrottle {
    /// How long a reason holds before it is printed \[s\].
    pub const HOLD: f64 = 0.5;
    /// How often a lasting reason is printed again \[s\].
    pub const REPEAT: f64 = 5.0;

    /// This tick's notice (`None`: nothing keeps the car from arming); returns it when it is
    /// to be printed.
    pub fn admit(&mut self, notice: Option<StopNotice>) -> Option<StopNotice> {
        let Some(notice) = notice else {
            *self = Self::default();
            return None;
        };
        let t = notice.t;
        if self.since.is_none_or(|(reason, _)| reason != notice.reason) {
            self.since = Some((notice.reason, t));
            self.printed = None;
        }
        let held = self.since.is_some_and(|(_, since)| t - since >= Self::HOLD);
        let due = self.printed.is_none_or(|p| t - p >= Self::REPEAT);
        (held && due).then(|| {
            self.printed = Some(t);
            notice
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_the_reason_its_limit_and_the_last_values() {
        let notice = StopNotice {
            kind: NoticeKind::Stopped,
            t: 6.1744,
            reason: StopReason::MocapLost,
            limits: FailsafeConfig::default(),
            loop_gap: Some(0.01),
            pose: Some((
                Pose2 {
                    x: 1.2344,
                    y: -9.876,
                    yaw: 0.12,
                },
                0.0916,
            )),
            deadman_age: Some(0.04),
            motion: Some(Motion {
                speed: 4.1,
                ..Motion::default()
            }),
            vesc: Some((
                VescReport {
                    speed_erpm: 8123,
                    voltage_in: 16.8,
                    ..VescReport::default()
                },
                0.003,
            )),
            imu_age: None,
        };
        assert_eq!(
            notice.to_string(),
            "drift-onboard: stopped at 6.174 s: mocap_lost: no valid pose for 0.092 s (limit \
             0.100 s); last pose (1.234, -9.876) m, yaw 0.120 rad, 0.092 s old; estimate 4.10 \
             m/s, sideslip 0.000 rad, yaw rate 0.000 rad/s; VESC 8123 ERPM, 16.8 V, fault 0, \
             0.003 s old"
        );
        let imu = StopNotice {
            kind: NoticeKind::NotArming,
            reason: StopReason::ImuLost,
            ..notice
        };
        assert!(imu.to_string().starts_with(
            "drift-onboard: not arming at 6.174 s: imu_lost: no IMU reply (GET_IMU_DATA) for \
             ever (limit 0.100 s)"
        ));
        // Throttled: after half a second, then every 5 s; a new reason after its half second.
        let mut throttle = NotArmingThrottle::default();
        let printed: Vec<f64> = (0..1200)
            .filter_map(|k| {
                let t = f64::from(k) * 0.01;
                let reason = if t < 11.0 {
                    StopReason::ImuLost
                } else {
                    StopReason::MocapLost
                };
                throttle.admit(Some(StopNotice { t, reason, ..imu }))
            })
            .map(|n| n.t)
            .collect();
        let expected = [0.5, 5.5, 10.5, 11.5];
        assert_eq!(printed.len(), expected.len(), "{printed:?}");
        assert!(
            printed
                .iter()
                .zip(expected)
                .all(|(a, b)| (a - b).abs() < 1e-9),
            "{printed:?}"
        );
        assert!(throttle.admit(None).is_none());
        let released = StopNotice {
            reason: StopReason::Deadman,
            deadman_age: None,
            ..notice
        };
        assert!(
            released
                .to_string()
                .contains("deadman: the operator released the deadman;")
        );
    }
}
