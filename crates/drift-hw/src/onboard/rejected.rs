//! Rejected input in words, on stderr: at most once a second, what was rejected in that second
//! by class (the totals are in every `/telemetry` record), and, while the mocap stream yields
//! no pose, why the configuration matches nothing ("frames arrive from 10.0.0.5:1511 but none
//! carries rigid body 1; bodies seen: 3, 4").

use std::fmt::Write as _;

use super::core::CarTelemetry;
use crate::mocap::udp::{MocapConfig, Sightings, VersionSetting};

/// Every class of rejected input in `t`, with its words: (count, what).
fn classes(t: &CarTelemetry) -> [(u64, &'static str); 19] {
    let (m, s, r) = (&t.mocap, &t.serial, &t.rejections);
    [
        (m.parse_truncated, "truncated mocap datagrams"),
        (m.parse_malformed, "malformed mocap datagrams"),
        (
            m.parse_unsupported,
            "NAT_SERVERINFO replies of a NatNet version before 3.0",
        ),
        (m.parse_other, "unparsable mocap datagrams"),
        (m.other_messages, "NatNet messages of other types"),
        (
            m.awaiting_version,
            "NatNet frames before the server said its version",
        ),
        (
            m.foreign,
            "mocap datagrams from another host than the server",
        ),
        (m.duplicates, "duplicate mocap frames"),
        (m.out_of_order, "out-of-order mocap frames"),
        (m.body_missing, "mocap frames without the car's body"),
        (m.untracked, "mocap frames with the car's body untracked"),
        (
            m.not_rotation,
            "mocap frames whose orientation is no rotation",
        ),
        (m.queue_full, "mocap samples dropped on a full queue"),
        (
            s.decoder.skipped_bytes,
            "VESC bytes skipped (bad CRC, length or stop byte)",
        ),
        (s.undecodable, "VESC frames that decode as no reply"),
        (s.idle_flushes, "VESC partial frames abandoned"),
        (t.heartbeats_malformed, "malformed heartbeats"),
        (r.stale_heartbeats, "reordered or replayed heartbeats"),
        (r.jumped_poses, "poses that jumped beyond max_pose_jump"),
    ]
}

/// The stderr reports of rejected input and of a mocap configuration that matches nothing.
#[derive(Debug, Clone)]
pub struct RejectionReport {
    mocap: MocapConfig,
    /// The counts at the last report, and its time \[s\].
    last: Option<(CarTelemetry, f64)>,
    /// The last diagnosis printed and when \[s\].
    diagnosed: Option<(String, f64)>,
}

impl RejectionReport {
    /// How often the counts are compared \[s\].
    pub const PERIOD: f64 = 1.0;
    /// How often an unchanged diagnosis is repeated \[s\].
    pub const REPEAT: f64 = 5.0;

    /// Reports for a receiver of `mocap`.
    #[must_use]
    pub fn new(mocap: &MocapConfig) -> Self {
        Self {
            mocap: mocap.clone(),
            last: None,
            diagnosed: None,
        }
    }

    /// The lines to print at `t` \[s\] for the counts in `telemetry`; `sightings` is asked for
    /// only when a report is due (once a second).
    pub fn lines(
        &mut self,
        t: f64,
        telemetry: &CarTelemetry,
        sightings: impl FnOnce() -> Sightings,
    ) -> Vec<String> {
        let Some((before, at)) = self.last else {
            self.last = Some((*telemetry, t));
            return Vec::new();
        };
        if t - at < Self::PERIOD {
            return Vec::new();
        }
        self.last = Some((*telemetry, t));
        let mut lines = Vec::new();
        let mut rejected = String::new();
        for ((now, what), (then, _)) in classes(telemetry).iter().zip(classes(&before)) {
            let n = now.saturating_sub(then);
            if n > 0 {
                let sep = if rejected.is_empty() { "" } else { ", " };
                let _ = write!(rejected, "{sep}{n} {what}");
            }
        }
        if !rejected.is_empty() {
            lines.push(format!(
                "drift-onboard: rejected in the last {:.1} s: {rejected} (totals in the log's \
                 /telemetry)",
                t - at
            ));
        }
        // Samples with a pose so far: delivered or dropped on a full queue, less those without.
        let poses = |t: &CarTelemetry| {
            (t.mocap.samples + t.mocap.queue_full).saturating_sub(t.mocap.no_pose)
        };
        let sightings = sightings();
        let posed = poses(telemetry) > poses(&before);
        let diagnosis = self.diagnose(telemetry, &before, posed, &sightings);
        match diagnosis {
            Some(d) => {
                let repeat = self
                    .diagnosed
                    .as_ref()
                    .is_none_or(|(last, when)| *last != d || t - when >= Self::REPEAT);
                if repeat {
                    lines.push(format!("drift-onboard: {d}"));
                    self.diagnosed = Some((d, t));
                }
            }
            None => self.diagnosed = None,
        }
        lines
    }

    /// Why the configuration matches nothing in the stream, in words, if the counts since
    /// `before` tell (`posed`: a pose arrived since then).
    fn diagnose(
        &self,
        now: &CarTelemetry,
        before: &CarTelemetry,
        posed: bool,
        seen: &Sightings,
    ) -> Option<String> {
        let delta = |f: fn(&CarTelemetry) -> u64| f(now).saturating_sub(f(before));
        let from = seen
            .source
            .map_or_else(|| "the network".to_owned(), |s| s.to_string());
        let (up, what) = match &self.mocap {
            MocapConfig::NatNet(c) => (c.up_axis, format!("rigid body {}", c.rigid_body_id)),
            MocapConfig::Vicon(c) => (c.up_axis, format!("object {:?}", c.object)),
        };
        if let Some(suggested) = seen.suggested_up.filter(|s| *s != up) {
            return Some(format!(
                "{what}'s position and orientation look like up_axis = \"{suggested}\", \
                 but [mocap] up_axis = \"{up}\": its poses are wrong; set the stream's up axis"
            ));
        }
        if posed {
            return None;
        }
        if delta(|t| t.mocap.body_missing) > 0 {
            let bodies = if seen.bodies.is_empty() {
                "none".to_owned()
            } else {
                let ids: Vec<String> = seen.bodies.iter().map(i32::to_string).collect();
                ids.join(", ")
            };
            return Some(format!(
                "mocap frames arrive from {from} but none carries {what}; bodies seen: {bodies} \
                 (set [mocap] rigid_body_id to the car's streaming ID)"
            ));
        }
        let MocapConfig::NatNet(c) = &self.mocap else {
            return None;
        };
        let unparsed = delta(|t| t.mocap.parse_truncated) + delta(|t| t.mocap.parse_malformed);
        if unparsed > 0 {
            let version = match c.version {
                VersionSetting::Auto => "the version the server announced".to_owned(),
                VersionSetting::Fixed(v) => format!("version {v}"),
            };
            return Some(format!(
                "mocap datagrams arrive from {from} but none parses as NatNet {version} \
                 ({} truncated, {} malformed): set [mocap] version to the version Motive \
                 streams, or \"auto\"",
                delta(|t| t.mocap.parse_truncated),
                delta(|t| t.mocap.parse_malformed),
            ));
        }
        if delta(|t| t.mocap.awaiting_version) > 0 {
            return Some(format!(
                "NatNet frames arrive from {from} but the server at {}:{} has not said its \
                 version (no NAT_SERVERINFO reply to NAT_CONNECT): check server and \
                 command_port, or set [mocap] version",
                c.server, c.command_port
            ));
        }
        None
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::onboard::config::OnboardConfig;
    use crate::onboard::core::Core;

    fn setup() -> (OnboardConfig, CarTelemetry) {
        let text = include_str!("../../../../config/sitl_car.toml");
        let config = OnboardConfig::from_toml_str(text, std::path::Path::new("sitl_car.toml"))
            .unwrap_or_else(|e| panic!("{e}"));
        let telemetry = Core::new(&config).unwrap().tick(0.0).telemetry;
        (config, telemetry)
    }

    #[test]
    fn once_a_second_the_new_rejections_and_the_missing_body() {
        let (config, mut t) = setup();
        let mut report = RejectionReport::new(config.mocap());
        let seen = || Sightings {
            bodies: vec![3, 4],
            ..Sightings::default()
        };
        assert!(report.lines(0.0, &t, seen).is_empty());
        // Frames without the body, some of them dropped on a full queue (no_pose counts
        // those too, so it exceeds the delivered samples).
        t.mocap.samples = 100;
        t.mocap.queue_full = 20;
        t.mocap.no_pose = 120;
        t.mocap.body_missing = 120;
        assert!(report.lines(0.5, &t, seen).is_empty(), "not a second yet");
        let lines = report.lines(1.0, &t, seen);
        assert_eq!(lines.len(), 2, "{lines:?}");
        assert_eq!(
            lines[0],
            "drift-onboard: rejected in the last 1.0 s: 120 mocap frames without the car's body, \
             20 mocap samples dropped on a full queue (totals in the log's /telemetry)"
        );
        assert!(
            lines[1].contains("none carries rigid body 1; bodies seen: 3, 4"),
            "{lines:?}"
        );
        // Nothing new in the next second: nothing to say.
        assert!(report.lines(2.0, &t, seen).is_empty());
    }
}
