//! Motion-capture reception over UDP sockets: a [`MocapReceiver`] thread for OptiTrack NatNet
//! (multicast or unicast, version learned from NAT_SERVERINFO or configured) and Vicon
//! Tracker's object stream, and a small [`NatNetServer`] for the simulated car and tests.
//!
//! The receiver timestamps each datagram on arrival with the caller's
//! [`MonotonicClock`], parses it with the sans-IO codecs of
//! [`natnet`] and [`vicon`], drops duplicate and out-of-order frames, and hands a
//! [`MocapSample`] to a bounded channel without ever blocking (a full queue drops the sample
//! and counts it). Every discarded datagram is counted ([`MocapCounts`]).
//!
//! # Transports (protocols.md §2.1)
//!
//! - **NatNet multicast**: the data socket binds `0.0.0.0:data_port` with `SO_REUSEADDR` and
//!   joins `multicast_group` on `interface`. No registration is needed; with `version =
//!   "auto"` a command socket sends NAT_CONNECT to `server:command_port` until the
//!   NAT_SERVERINFO reply gives the bitstream version (frames before it are counted and
//!   dropped).
//! - **NatNet unicast**: one socket on `interface` (any free port) sends NAT_CONNECT to the
//!   server's command port and then NAT_KEEPALIVE every `keepalive_period`. Motive streams
//!   frames to the source endpoint of the NAT_CONNECT, so the same socket receives the
//!   frames and the command replies (filtered by message ID). If no frame arrives for two
//!   periods, NAT_CONNECT is sent again (the server restarted or forgot the client).
//!   Datagrams from another host than `server` are counted and ignored.
//! - **Vicon**: one socket on `bind:port` receives the object stream.
//!
//! # Frame order
//!
//! Frame numbers are compared modulo 2³² (so a wrap is a step forward). A frame equal to the
//! last accepted one is a duplicate; one up to [`REORDER_WINDOW`] frames older is out of
//! order; both are dropped. A frame more than [`REORDER_WINDOW`] frames older, or
//! [`RESTART_AFTER`] older frames in a row, means the server restarted its count: the frame
//! is accepted and the restart counted.

use std::fmt;
use std::io;
use std::net::{Ipv4Addr, SocketAddr, SocketAddrV4, UdpSocket};
use std::str::FromStr;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::mpsc::{Receiver, SyncSender, TrySendError, sync_channel};
use std::sync::{Arc, Mutex, PoisonError};
use std::thread::JoinHandle;
use std::time::Duration;

use serde::{Deserialize, Serialize};
use socket2::{Domain, Protocol, Socket, Type};

use super::natnet::{self, Frame, NatNetVersion, ServerInfo};
use super::{Pose2, UpAxis, vicon};
use crate::clock::MonotonicClock;
use crate::error::{Error, Result, positive};

/// How long a receiver thread blocks in one `recv` before it checks its stop flag and its
/// timers: the bound on how long stopping takes.
pub const READ_TIMEOUT: Duration = Duration::from_millis(20);
/// A frame at most this many frames older than the last accepted one is out of order; an
/// older one means the server restarted its frame count.
pub const REORDER_WINDOW: u32 = 64;
/// This many out-of-order frames in a row (with no newer frame between them) also mean a
/// restart.
pub const RESTART_AFTER: u32 = 8;
/// The largest UDP datagram \[bytes\].
const MAX_DATAGRAM: usize = 65_536;

/// NatNet's default multicast group.
pub const NATNET_MULTICAST_GROUP: Ipv4Addr = Ipv4Addr::new(239, 255, 42, 99);
/// NatNet's default command port.
pub const NATNET_COMMAND_PORT: u16 = 1510;
/// NatNet's default data port.
pub const NATNET_DATA_PORT: u16 = 1511;

/// Which mocap system to receive and how. In TOML: `system = "natnet"` or `system = "vicon"`
/// and the fields of [`NatNetConfig`] or [`ViconConfig`].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "system", rename_all = "snake_case")]
pub enum MocapConfig {
    /// OptiTrack Motive over NatNet.
    #[serde(rename = "natnet")]
    NatNet(NatNetConfig),
    /// Vicon Tracker's UDP object stream.
    Vicon(ViconConfig),
}

impl Default for MocapConfig {
    fn default() -> Self {
        Self::NatNet(NatNetConfig::default())
    }
}

impl MocapConfig {
    /// Checks the configuration.
    ///
    /// # Errors
    /// As [`NatNetConfig::validate`] and [`ViconConfig::validate`].
    pub fn validate(&self) -> Result<()> {
        match self {
            Self::NatNet(c) => c.validate(),
            Self::Vicon(c) => c.validate(),
        }
    }
}

/// How NatNet frames reach the client.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum NatNetMode {
    /// The server sends every frame to a multicast group (Motive's default).
    #[default]
    Multicast,
    /// The server sends frames to each client that sent NAT_CONNECT and keeps sending
    /// NAT_KEEPALIVE.
    Unicast,
}

/// The NatNet bitstream version to parse frames with. In configuration files, `"auto"` or
/// `"MAJOR.MINOR"` (for example `"4.1"`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(try_from = "String", into = "String")]
pub enum VersionSetting {
    /// Learn it from the NAT_SERVERINFO reply to NAT_CONNECT.
    #[default]
    Auto,
    /// This version (3.0 or later).
    Fixed(NatNetVersion),
}

impl fmt::Display for VersionSetting {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::Auto => f.write_str("auto"),
            Self::Fixed(v) => v.fmt(f),
        }
    }
}

impl FromStr for VersionSetting {
    type Err = String;

    fn from_str(s: &str) -> std::result::Result<Self, String> {
        if s == "auto" {
            Ok(Self::Auto)
        } else {
            s.parse()
                .map(Self::Fixed)
                .map_err(|e| format!("{e} (or `auto`)"))
        }
    }
}

impl TryFrom<String> for VersionSetting {
    type Error = String;

    fn try_from(s: String) -> std::result::Result<Self, String> {
        s.parse()
    }
}

impl From<VersionSetting> for String {
    fn from(v: VersionSetting) -> Self {
        v.to_string()
    }
}

/// Reception of OptiTrack NatNet frames.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct NatNetConfig {
    /// The Motive host's address: where NAT_CONNECT and NAT_KEEPALIVE go (unicast, and
    /// multicast with `version = "auto"`). Default 127.0.0.1.
    pub server: Ipv4Addr,
    /// The local interface's address: the sockets bind to it and the multicast group is
    /// joined on it (0.0.0.0: the OS chooses). Default 0.0.0.0.
    pub interface: Ipv4Addr,
    /// Multicast or unicast (as set in Motive's streaming pane). Default multicast.
    pub mode: NatNetMode,
    /// The multicast group. Default 239.255.42.99.
    pub multicast_group: Ipv4Addr,
    /// The data port bound in multicast (0: any free port, see
    /// [`MocapReceiver::local_addr`]). Unused in unicast. Default 1511.
    pub data_port: u16,
    /// The server's command port. Default 1510.
    pub command_port: u16,
    /// The bitstream version: `"auto"` (from NAT_SERVERINFO) or `"MAJOR.MINOR"`. Default auto.
    pub version: VersionSetting,
    /// The streaming ID of the car's rigid body. Default 1.
    pub rigid_body_id: i32,
    /// The stream's up axis (Motive's default is Y up). Default `y_up`.
    pub up_axis: UpAxis,
    /// Period of NAT_KEEPALIVE in unicast and of NAT_CONNECT retries \[s\]. Default 1.
    pub keepalive_period: f64,
    /// Samples the channel holds before new ones are dropped. Default 32.
    pub queue_capacity: usize,
}

impl Default for NatNetConfig {
    fn default() -> Self {
        Self {
            server: Ipv4Addr::LOCALHOST,
            interface: Ipv4Addr::UNSPECIFIED,
            mode: NatNetMode::Multicast,
            multicast_group: NATNET_MULTICAST_GROUP,
            data_port: NATNET_DATA_PORT,
            command_port: NATNET_COMMAND_PORT,
            version: VersionSetting::Auto,
            rigid_body_id: 1,
            up_axis: UpAxis::YUp,
            keepalive_period: 1.0,
            queue_capacity: 32,
        }
    }
}

impl NatNetConfig {
    /// Whether the receiver talks to the server's command port.
    fn commands(&self) -> bool {
        self.mode == NatNetMode::Unicast || self.version == VersionSetting::Auto
    }

    /// Checks the configuration.
    ///
    /// # Errors
    /// [`Error::InvalidParameter`] naming the field: `multicast_group` not a multicast address
    /// (the value is its first octet), `server` 0.0.0.0 or `command_port` 0 when commands are
    /// sent, a non-positive `keepalive_period`, `queue_capacity` 0;
    /// [`Error::UnsupportedNatNet`] for a fixed version before 3.0.
    pub fn validate(&self) -> Result<()> {
        if self.mode == NatNetMode::Multicast && !self.multicast_group.is_multicast() {
            return Err(Error::InvalidParameter {
                name: "multicast_group",
                value: f64::from(self.multicast_group.octets()[0]),
                reason: "must be an IPv4 multicast group (first octet 224 to 239)",
            });
        }
        if self.commands() {
            if self.server.is_unspecified() || self.server.is_multicast() {
                return Err(Error::InvalidParameter {
                    name: "server",
                    value: f64::from(self.server.octets()[0]),
                    reason: "must be the server's unicast address (not 0.0.0.0) in unicast or \
                             with version = \"auto\"",
                });
            }
            if self.command_port == 0 {
                return Err(Error::InvalidParameter {
                    name: "command_port",
                    value: 0.0,
                    reason: "must be the server's command port (1 to 65535)",
                });
            }
        }
        if let VersionSetting::Fixed(v) = self.version
            && v.major < 3
        {
            return Err(Error::UnsupportedNatNet {
                major: v.major,
                minor: v.minor,
            });
        }
        positive("keepalive_period", self.keepalive_period)?;
        queue_capacity(self.queue_capacity)
    }
}

/// Reception of Vicon Tracker's UDP object stream.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ViconConfig {
    /// The local address to bind (0.0.0.0: every interface). Default 0.0.0.0.
    pub bind: Ipv4Addr,
    /// The port Tracker streams to (0: any free port, see [`MocapReceiver::local_addr`]).
    /// Default 51001.
    pub port: u16,
    /// The car's object name in Tracker (1 to 24 bytes). Default `racecar`.
    pub object: String,
    /// The stream's up axis (Tracker's is Z up). Default `z_up`.
    pub up_axis: UpAxis,
    /// Samples the channel holds before new ones are dropped. Default 32.
    pub queue_capacity: usize,
}

impl Default for ViconConfig {
    fn default() -> Self {
        Self {
            bind: Ipv4Addr::UNSPECIFIED,
            port: vicon::DEFAULT_PORT,
            object: "racecar".to_owned(),
            up_axis: UpAxis::ZUp,
            queue_capacity: 32,
        }
    }
}

impl ViconConfig {
    /// Checks the configuration.
    ///
    /// # Errors
    /// [`Error::InvalidParameter`] for an `object` name that is empty or longer than 24 bytes
    /// (the value is its length) and for `queue_capacity` 0.
    pub fn validate(&self) -> Result<()> {
        let len = self.object.len();
        if len == 0 || len > 24 || self.object.contains('\0') {
            return Err(Error::InvalidParameter {
                name: "object",
                value: len as f64,
                reason: "the name must be 1 to 24 bytes (UTF-8) without NUL",
            });
        }
        queue_capacity(self.queue_capacity)
    }
}

fn queue_capacity(n: usize) -> Result<()> {
    if n == 0 {
        Err(Error::InvalidParameter {
            name: "queue_capacity",
            value: 0.0,
            reason: "must be at least 1",
        })
    } else {
        Ok(())
    }
}

/// One mocap frame as the receiver delivers it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MocapSample {
    /// When the datagram arrived, on the receiver's clock \[s\].
    pub received_at: f64,
    /// The mocap system's frame number (NatNet's `i32`, Vicon's `u32`).
    pub frame_number: i64,
    /// The mocap system's own timestamp (NatNet's software timestamp since Motive started;
    /// `None` for Vicon, or when not finite) \[s\].
    pub timestamp: Option<f64>,
    /// The car's world-frame pose; `None` when its rigid body is missing from the frame, not
    /// tracked, or not finite.
    pub pose: Option<Pose2>,
}

/// What a receiver has seen and dropped since it started, for logging.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize)]
pub struct MocapCounts {
    /// Datagrams received, of any kind.
    pub datagrams: u64,
    /// Samples handed to the channel.
    pub samples: u64,
    /// Samples dropped because the channel was full.
    pub queue_full: u64,
    /// Samples delivered with `pose: None` (body missing, not tracked or not finite): the
    /// sum of the next three.
    pub no_pose: u64,
    /// Samples whose frame does not carry the configured rigid body (or Vicon object).
    pub body_missing: u64,
    /// Samples whose body is marked not tracked.
    pub untracked: u64,
    /// Samples whose body's orientation is no rotation (zero, scaled, NaN) or whose pose is
    /// not finite.
    pub not_rotation: u64,
    /// Frames dropped as duplicates of the last accepted one.
    pub duplicates: u64,
    /// Frames dropped as older than the last accepted one.
    pub out_of_order: u64,
    /// Frame-number restarts accepted (the server restarted its count).
    pub restarts: u64,
    /// NatNet frames dropped because the bitstream version is not known yet.
    pub awaiting_version: u64,
    /// NAT_SERVERINFO replies received.
    pub server_infos: u64,
    /// NatNet packets of other message types (ignored).
    pub other_messages: u64,
    /// Datagrams from another host than the configured server (unicast; ignored).
    pub foreign: u64,
    /// Datagrams dropped as truncated ([`Error::Truncated`]).
    pub parse_truncated: u64,
    /// Datagrams dropped as malformed ([`Error::Malformed`]).
    pub parse_malformed: u64,
    /// NAT_SERVERINFO replies with a NatNet version before 3.0 ([`Error::UnsupportedNatNet`]).
    pub parse_unsupported: u64,
    /// Datagrams dropped for any other parse error.
    pub parse_other: u64,
    /// Socket receive errors other than the read timeout.
    pub recv_errors: u64,
    /// Commands (NAT_CONNECT, NAT_KEEPALIVE) that could not be sent.
    pub send_errors: u64,
    /// NAT_CONNECT packets sent.
    pub connects_sent: u64,
    /// NAT_KEEPALIVE packets sent.
    pub keepalives_sent: u64,
}

/// The atomic twin of [`MocapCounts`], written by the receiver thread.
#[derive(Debug, Default)]
struct Counters {
    datagrams: AtomicU64,
    samples: AtomicU64,
    queue_full: AtomicU64,
    no_pose: AtomicU64,
    body_missing: AtomicU64,
    untracked: AtomicU64,
    not_rotation: AtomicU64,
    duplicates: AtomicU64,
    out_of_order: AtomicU64,
    restarts: AtomicU64,
    awaiting_version: AtomicU64,
    server_infos: AtomicU64,
    other_messages: AtomicU64,
    foreign: AtomicU64,
    parse_truncated: AtomicU64,
    parse_malformed: AtomicU64,
    parse_unsupported: AtomicU64,
    parse_other: AtomicU64,
    recv_errors: AtomicU64,
    send_errors: AtomicU64,
    connects_sent: AtomicU64,
    keepalives_sent: AtomicU64,
}

fn bump(counter: &AtomicU64) {
    counter.fetch_add(1, Ordering::Relaxed);
}

impl Counters {
    fn snapshot(&self) -> MocapCounts {
        let get = |c: &AtomicU64| c.load(Ordering::Relaxed);
        MocapCounts {
            datagrams: get(&self.datagrams),
            samples: get(&self.samples),
            queue_full: get(&self.queue_full),
            no_pose: get(&self.no_pose),
            body_missing: get(&self.body_missing),
            untracked: get(&self.untracked),
            not_rotation: get(&self.not_rotation),
            duplicates: get(&self.duplicates),
            out_of_order: get(&self.out_of_order),
            restarts: get(&self.restarts),
            awaiting_version: get(&self.awaiting_version),
            server_infos: get(&self.server_infos),
            other_messages: get(&self.other_messages),
            foreign: get(&self.foreign),
            parse_truncated: get(&self.parse_truncated),
            parse_malformed: get(&self.parse_malformed),
            parse_unsupported: get(&self.parse_unsupported),
            parse_other: get(&self.parse_other),
            recv_errors: get(&self.recv_errors),
            send_errors: get(&self.send_errors),
            connects_sent: get(&self.connects_sent),
            keepalives_sent: get(&self.keepalives_sent),
        }
    }

    fn parse_error(&self, e: &Error) {
        bump(match e {
            Error::Truncated { .. } => &self.parse_truncated,
            Error::Malformed { .. } => &self.parse_malformed,
            Error::UnsupportedNatNet { .. } => &self.parse_unsupported,
            _ => &self.parse_other,
        });
    }
}

/// What the last datagrams showed, to say in words why a configuration matches nothing.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Sightings {
    /// Where the last datagram came from.
    pub source: Option<SocketAddr>,
    /// The rigid-body IDs of the last NatNet frame that parsed.
    pub bodies: Vec<i32>,
    /// The up axis the configured body's last position and orientation suggest
    /// ([`UpAxis::suggested_by`]), if they tell.
    pub suggested_up: Option<UpAxis>,
}

/// Why a sample has no pose.
enum NoPose {
    Missing,
    Untracked,
    NotRotation,
}

impl Counters {
    /// Counts a sample's missing pose by its cause.
    fn no_pose(&self, why: NoPose) {
        bump(&self.no_pose);
        bump(match why {
            NoPose::Missing => &self.body_missing,
            NoPose::Untracked => &self.untracked,
            NoPose::NotRotation => &self.not_rotation,
        });
    }
}

/// The state the receiver thread shares with its handle.
#[derive(Debug, Default)]
struct Shared {
    stop: AtomicBool,
    counters: Counters,
    sightings: Mutex<Sightings>,
    server_info: Mutex<Option<ServerInfo>>,
    version: Mutex<Option<NatNetVersion>>,
}

fn locked<T: Clone>(m: &Mutex<T>) -> T {
    m.lock().unwrap_or_else(PoisonError::into_inner).clone()
}

fn store<T>(m: &Mutex<T>, value: T) {
    *m.lock().unwrap_or_else(PoisonError::into_inner) = value;
}

/// The order of a frame number against the last accepted one.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Order {
    /// Newer (or the first): accept.
    New,
    /// The server restarted its count: accept.
    Restart,
    /// The same as the last accepted one: drop.
    Duplicate,
    /// Older than the last accepted one: drop.
    Stale,
}

/// Frame-number bookkeeping (see the module docs).
#[derive(Debug, Default)]
struct Sequencer {
    last: Option<u32>,
    stale_run: u32,
}

impl Sequencer {
    fn check(&mut self, n: u32) -> Order {
        let Some(last) = self.last else {
            self.last = Some(n);
            return Order::New;
        };
        let ahead = n.wrapping_sub(last);
        let order = if ahead == 0 {
            Order::Duplicate
        } else if ahead.cast_signed() > 0 {
            Order::New
        } else {
            self.stale_run += 1;
            let behind = last.wrapping_sub(n);
            if behind > REORDER_WINDOW || self.stale_run >= RESTART_AFTER {
                Order::Restart
            } else {
                Order::Stale
            }
        };
        if matches!(order, Order::New | Order::Restart) {
            self.last = Some(n);
            self.stale_run = 0;
        }
        order
    }
}

/// Sequencing and delivery of samples, shared by both systems.
struct Delivery {
    tx: SyncSender<MocapSample>,
    sequencer: Sequencer,
    shared: Arc<Shared>,
    /// The channel's receiver was dropped: nobody listens any more.
    disconnected: bool,
}

impl Delivery {
    /// Sequences frame `number` (compared modulo 2³²) and delivers the sample built by `make`
    /// (with the cause of its missing pose, if it has none).
    fn deliver(&mut self, number: u32, make: impl FnOnce() -> (MocapSample, Option<NoPose>)) {
        let c = &self.shared.counters;
        match self.sequencer.check(number) {
            Order::Duplicate => return bump(&c.duplicates),
            Order::Stale => return bump(&c.out_of_order),
            Order::Restart => bump(&c.restarts),
            Order::New => {}
        }
        let (sample, no_pose) = make();
        if let Some(why) = no_pose {
            c.no_pose(why);
        }
        match self.tx.try_send(sample) {
            Ok(()) => bump(&c.samples),
            Err(TrySendError::Full(_)) => bump(&c.queue_full),
            Err(TrySendError::Disconnected(_)) => self.disconnected = true,
        }
    }
}

fn finite(v: f64) -> Option<f64> {
    v.is_finite().then_some(v)
}

/// The NatNet client's state, fed datagrams and the time.
struct NatNetSession {
    config: NatNetConfig,
    delivery: Delivery,
    version: Option<NatNetVersion>,
    server: SocketAddr,
    last_frame_at: Option<f64>,
    next_command_at: f64,
}

impl NatNetSession {
    fn handle(&mut self, datagram: &[u8], from: SocketAddr, received_at: f64) {
        let c = &self.delivery.shared.counters;
        bump(&c.datagrams);
        self.delivery
            .shared
            .sightings
            .lock()
            .unwrap_or_else(PoisonError::into_inner)
            .source = Some(from);
        if self.config.mode == NatNetMode::Unicast && from.ip() != self.server.ip() {
            return bump(&c.foreign);
        }
        let id = match natnet::message_id(datagram) {
            Ok(id) => id,
            Err(e) => return c.parse_error(&e),
        };
        match id {
            natnet::NAT_FRAMEOFDATA => {
                let Some(version) = self.version else {
                    return bump(&c.awaiting_version);
                };
                match natnet::parse_frame(datagram, version) {
                    Ok(frame) => {
                        self.last_frame_at = Some(received_at);
                        let (id, up) = (self.config.rigid_body_id, self.config.up_axis);
                        let body = frame.rigid_body(id);
                        {
                            let mut seen = self
                                .delivery
                                .shared
                                .sightings
                                .lock()
                                .unwrap_or_else(PoisonError::into_inner);
                            seen.bodies.clear();
                            seen.bodies.extend(frame.rigid_bodies.iter().map(|b| b.id));
                            seen.suggested_up = body
                                .filter(|b| b.orientation.is_unit())
                                .and_then(|b| UpAxis::suggested_by(b.position, &b.orientation));
                        }
                        self.delivery
                            .deliver(frame.frame_number.cast_unsigned(), || {
                                let (pose, no_pose) = match body {
                                    None => (None, Some(NoPose::Missing)),
                                    Some(b) if !b.tracking_valid => (None, Some(NoPose::Untracked)),
                                    Some(b) => match b.pose(up) {
                                        Some(pose) => (Some(pose), None),
                                        None => (None, Some(NoPose::NotRotation)),
                                    },
                                };
                                let sample = MocapSample {
                                    received_at,
                                    frame_number: i64::from(frame.frame_number),
                                    timestamp: finite(frame.timestamp),
                                    pose,
                                };
                                (sample, no_pose)
                            });
                    }
                    Err(e) => c.parse_error(&e),
                }
            }
            natnet::NAT_SERVERINFO => match natnet::parse_server_info(datagram) {
                Ok(info) => {
                    bump(&c.server_infos);
                    if self.config.version == VersionSetting::Auto {
                        let v = info.natnet_version;
                        if v.major < 3 {
                            c.parse_error(&Error::UnsupportedNatNet {
                                major: v.major,
                                minor: v.minor,
                            });
                        } else {
                            self.version = Some(v);
                            store(&self.delivery.shared.version, Some(v));
                        }
                    }
                    store(&self.delivery.shared.server_info, Some(info));
                }
                Err(e) => c.parse_error(&e),
            },
            _ => bump(&c.other_messages),
        }
    }

    /// The command due at `now`, if any: NAT_CONNECT while the version is unknown (and in
    /// unicast while frames are not flowing), else NAT_KEEPALIVE in unicast.
    fn command_due(&mut self, now: f64) -> Option<u16> {
        if !self.config.commands() || now < self.next_command_at {
            return None;
        }
        let period = self.config.keepalive_period;
        self.next_command_at = now + period;
        let unicast = self.config.mode == NatNetMode::Unicast;
        let frames_stale = self.last_frame_at.is_none_or(|t| now - t > 2.0 * period);
        if self.version.is_none() || (unicast && frames_stale) {
            Some(natnet::NAT_CONNECT)
        } else if unicast {
            Some(natnet::NAT_KEEPALIVE)
        } else {
            None // multicast, version known: nothing to say
        }
    }

    /// Sends the command due at `now` from `socket`.
    fn housekeeping(&mut self, socket: &UdpSocket, now: f64) {
        let Some(message) = self.command_due(now) else {
            return;
        };
        let c = &self.delivery.shared.counters;
        match socket.send_to(&natnet::request(message), self.server) {
            Ok(_) if message == natnet::NAT_CONNECT => bump(&c.connects_sent),
            Ok(_) => bump(&c.keepalives_sent),
            Err(_) => bump(&c.send_errors),
        }
    }
}

/// The Vicon client's state.
struct ViconSession {
    config: ViconConfig,
    delivery: Delivery,
}

impl ViconSession {
    fn handle(&mut self, datagram: &[u8], received_at: f64) {
        let c = &self.delivery.shared.counters;
        bump(&c.datagrams);
        match vicon::parse(datagram) {
            Ok(packet) => {
                let (name, up) = (&self.config.object, self.config.up_axis);
                self.delivery.deliver(packet.frame_number, || {
                    let (pose, no_pose) = match packet.object(name) {
                        None => (None, Some(NoPose::Missing)),
                        Some(o) => match o.pose(up) {
                            Some(pose) => (Some(pose), None),
                            None => (None, Some(NoPose::NotRotation)),
                        },
                    };
                    let sample = MocapSample {
                        received_at,
                        frame_number: i64::from(packet.frame_number),
                        timestamp: None,
                        pose,
                    };
                    (sample, no_pose)
                });
            }
            Err(e) => c.parse_error(&e),
        }
    }
}

/// Receives one datagram into `buf` (`None` on the read timeout, or an error counted).
fn receive<'b>(
    socket: &UdpSocket,
    buf: &'b mut [u8],
    counters: &Counters,
) -> Option<(&'b [u8], SocketAddr)> {
    match socket.recv_from(buf) {
        Ok((n, from)) => buf.get(..n).map(|d| (d, from)),
        Err(e)
            if matches!(
                e.kind(),
                io::ErrorKind::WouldBlock | io::ErrorKind::TimedOut
            ) =>
        {
            None
        }
        Err(_) => {
            // Counted; a persistent error must not spin the thread.
            bump(&counters.recv_errors);
            std::thread::sleep(READ_TIMEOUT);
            None
        }
    }
}

/// The receiver thread's body for NatNet. In multicast, frames arrive on the data socket
/// (`blocking`, with the read timeout) and the non-blocking command socket, if any, is
/// `polled` after each; in unicast, the command socket receives everything, blocking.
fn run_natnet(
    mut s: NatNetSession,
    blocking: UdpSocket,
    polled: Option<UdpSocket>,
    clock: MonotonicClock,
) {
    let mut buf = vec![0u8; MAX_DATAGRAM];
    let shared = Arc::clone(&s.delivery.shared);
    // The socket commands leave by.
    let sender = polled.as_ref().unwrap_or(&blocking);
    while !shared.stop.load(Ordering::Relaxed) && !s.delivery.disconnected {
        s.housekeeping(sender, clock.now());
        if let Some((d, from)) = receive(&blocking, &mut buf, &shared.counters) {
            s.handle(d, from, clock.now());
        }
        if let Some(polled) = &polled {
            while let Some((d, from)) = receive(polled, &mut buf, &shared.counters) {
                s.handle(d, from, clock.now());
            }
        }
    }
}

/// The receiver thread's body for Vicon.
fn run_vicon(mut s: ViconSession, socket: UdpSocket, clock: MonotonicClock) {
    let mut buf = vec![0u8; MAX_DATAGRAM];
    let shared = Arc::clone(&s.delivery.shared);
    while !shared.stop.load(Ordering::Relaxed) && !s.delivery.disconnected {
        if let Some((d, _)) = receive(&socket, &mut buf, &shared.counters) {
            s.handle(d, clock.now());
        }
    }
}

fn io_error(op: &'static str) -> impl FnOnce(io::Error) -> Error {
    move |e| Error::io(op, &e)
}

/// A UDP socket bound to `addr`, optionally with `SO_REUSEADDR` (set before binding).
fn bind_udp(addr: SocketAddrV4, reuse: bool) -> Result<Socket> {
    let socket = Socket::new(Domain::IPV4, Type::DGRAM, Some(Protocol::UDP))
        .map_err(io_error("create UDP socket"))?;
    if reuse {
        socket
            .set_reuse_address(true)
            .map_err(io_error("set SO_REUSEADDR"))?;
    }
    socket
        .bind(&SocketAddr::V4(addr).into())
        .map_err(io_error("bind UDP socket"))?;
    Ok(socket)
}

/// A receiver thread of mocap samples. Dropping it stops the thread (within about
/// [`READ_TIMEOUT`]) and joins it.
#[derive(Debug)]
pub struct MocapReceiver {
    shared: Arc<Shared>,
    local_addr: SocketAddr,
    thread: Option<JoinHandle<()>>,
}

impl MocapReceiver {
    /// Opens the sockets of `config`, starts the thread and returns it with the channel of
    /// samples. `clock` stamps each datagram's arrival; pass the clock the rest of the program
    /// uses.
    ///
    /// # Errors
    /// The configuration's validation errors; [`Error::Io`] when a socket cannot be created,
    /// bound, joined to the multicast group or configured, or the thread cannot start.
    pub fn start(
        config: &MocapConfig,
        clock: MonotonicClock,
    ) -> Result<(Self, Receiver<MocapSample>)> {
        config.validate()?;
        let shared = Arc::new(Shared::default());
        let capacity = match config {
            MocapConfig::NatNet(c) => c.queue_capacity,
            MocapConfig::Vicon(c) => c.queue_capacity,
        };
        let (tx, rx) = sync_channel(capacity);
        let delivery = Delivery {
            tx,
            sequencer: Sequencer::default(),
            shared: Arc::clone(&shared),
            disconnected: false,
        };
        let (local_addr, thread) = match config {
            MocapConfig::NatNet(c) => Self::start_natnet(c, delivery, clock)?,
            MocapConfig::Vicon(c) => {
                // Shared with other listeners only on a given port: two port-0 sockets with
                // SO_REUSEADDR could be given the same port.
                let socket: UdpSocket =
                    bind_udp(SocketAddrV4::new(c.bind, c.port), c.port != 0)?.into();
                socket
                    .set_read_timeout(Some(READ_TIMEOUT))
                    .map_err(io_error("set read timeout"))?;
                let local_addr = socket.local_addr().map_err(io_error("local address"))?;
                let session = ViconSession {
                    config: c.clone(),
                    delivery,
                };
                let thread = std::thread::Builder::new()
                    .name("mocap-vicon".to_owned())
                    .spawn(move || run_vicon(session, socket, clock))
                    .map_err(io_error("start the mocap thread"))?;
                (local_addr, thread)
            }
        };
        Ok((
            Self {
                shared,
                local_addr,
                thread: Some(thread),
            },
            rx,
        ))
    }

    fn start_natnet(
        c: &NatNetConfig,
        delivery: Delivery,
        clock: MonotonicClock,
    ) -> Result<(SocketAddr, JoinHandle<()>)> {
        let command = || -> Result<UdpSocket> {
            Ok(bind_udp(SocketAddrV4::new(c.interface, 0), false)?.into())
        };
        // The socket that blocks (with the timeout) and, in multicast with commands, the
        // command socket polled beside it.
        let (blocking, polled) = match c.mode {
            NatNetMode::Unicast => (command()?, None),
            NatNetMode::Multicast => {
                // Bind the wildcard address: on Linux a socket bound to an interface address
                // does not receive datagrams sent to the group.
                let any = SocketAddrV4::new(Ipv4Addr::UNSPECIFIED, c.data_port);
                let data = bind_udp(any, true)?;
                data.join_multicast_v4(&c.multicast_group, &c.interface)
                    .map_err(io_error("join the NatNet multicast group"))?;
                let polled = if c.commands() {
                    let socket = command()?;
                    socket
                        .set_nonblocking(true)
                        .map_err(io_error("set non-blocking"))?;
                    Some(socket)
                } else {
                    None
                };
                (UdpSocket::from(data), polled)
            }
        };
        blocking
            .set_read_timeout(Some(READ_TIMEOUT))
            .map_err(io_error("set read timeout"))?;
        let local_addr = blocking.local_addr().map_err(io_error("local address"))?;
        let version = match c.version {
            VersionSetting::Auto => None,
            VersionSetting::Fixed(v) => Some(v),
        };
        store(&delivery.shared.version, version);
        let session = NatNetSession {
            config: c.clone(),
            delivery,
            version,
            server: SocketAddr::V4(SocketAddrV4::new(c.server, c.command_port)),
            last_frame_at: None,
            next_command_at: 0.0,
        };
        let thread = std::thread::Builder::new()
            .name("mocap-natnet".to_owned())
            .spawn(move || run_natnet(session, blocking, polled, clock))
            .map_err(io_error("start the mocap thread"))?;
        Ok((local_addr, thread))
    }

    /// The counters so far.
    #[must_use]
    pub fn counts(&self) -> MocapCounts {
        self.shared.counters.snapshot()
    }

    /// What the last datagrams showed (source, bodies, the suggested up axis).
    #[must_use]
    pub fn sightings(&self) -> Sightings {
        locked(&self.shared.sightings)
    }

    /// The last NAT_SERVERINFO received (NatNet with commands only).
    #[must_use]
    pub fn server_info(&self) -> Option<ServerInfo> {
        locked(&self.shared.server_info)
    }

    /// The NatNet bitstream version frames are parsed with (`None` until the server's info
    /// arrived, with `version = "auto"`; always `None` for Vicon).
    #[must_use]
    pub fn natnet_version(&self) -> Option<NatNetVersion> {
        locked(&self.shared.version)
    }

    /// The address frames arrive at: the data socket in NatNet multicast and for Vicon, the
    /// command socket in NatNet unicast (with the port the OS chose for port 0).
    #[must_use]
    pub fn local_addr(&self) -> SocketAddr {
        self.local_addr
    }

    /// Whether the thread is still running (it ends when stopped or when the channel's
    /// receiver is dropped).
    #[must_use]
    pub fn is_running(&self) -> bool {
        self.thread.as_ref().is_some_and(|t| !t.is_finished())
    }

    /// Stops the thread and waits for it (as dropping does).
    pub fn stop(mut self) {
        self.shutdown();
    }

    fn shutdown(&mut self) {
        self.shared.stop.store(true, Ordering::Relaxed);
        if let Some(thread) = self.thread.take() {
            // The thread's body does not panic; a join error has nothing left to clean up.
            let _ = thread.join();
        }
    }
}

impl Drop for MocapReceiver {
    fn drop(&mut self) {
        self.shutdown();
    }
}

/// Where and how a [`NatNetServer`] serves.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct NatNetServerConfig {
    /// The command socket's address (port 0: any free port, see
    /// [`NatNetServer::local_addr`]). Default 127.0.0.1:1510.
    pub command_addr: SocketAddrV4,
    /// The bitstream version frames are encoded with and NAT_SERVERINFO advertises.
    /// Default 4.1.
    pub version: NatNetVersion,
    /// The application name NAT_SERVERINFO advertises. Default `drift-sitl` (the simulated car
    /// serves it).
    pub application: String,
    /// The application version NAT_SERVERINFO advertises. Default 0.1.0.0.
    pub application_version: [u8; 4],
    /// Where frames go in multicast (group and port); `None` for unicast, where they go to
    /// every client that sent NAT_CONNECT. Default `None`.
    pub multicast: Option<SocketAddrV4>,
    /// The interface multicast frames leave by. Default 127.0.0.1.
    pub interface: Ipv4Addr,
    /// A unicast client silent (no NAT_CONNECT or NAT_KEEPALIVE) for longer than this is
    /// dropped \[s\]. Default 5.
    pub client_timeout: f64,
    /// The high-resolution clock frequency NAT_SERVERINFO advertises \[Hz\]. Default 10⁹.
    pub high_res_clock_frequency: u64,
}

impl Default for NatNetServerConfig {
    fn default() -> Self {
        Self {
            command_addr: SocketAddrV4::new(Ipv4Addr::LOCALHOST, NATNET_COMMAND_PORT),
            version: NatNetVersion::new(4, 1),
            application: "drift-sitl".to_owned(),
            application_version: [0, 1, 0, 0],
            multicast: None,
            interface: Ipv4Addr::LOCALHOST,
            client_timeout: 5.0,
            high_res_clock_frequency: 1_000_000_000,
        }
    }
}

/// A unicast client of a [`NatNetServer`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct NatNetClient {
    /// Where its NAT_CONNECT came from, and where its frames go.
    pub addr: SocketAddr,
    /// When it was last heard from, on the server's clock \[s\].
    pub last_heard: f64,
    /// NAT_KEEPALIVE packets received from it.
    pub keepalives: u64,
}

/// What a [`NatNetServer`] has received and sent.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct ServerCounts {
    /// NAT_CONNECT packets answered.
    pub connects: u64,
    /// NAT_KEEPALIVE packets received (from known clients or not).
    pub keepalives: u64,
    /// Other datagrams on the command socket (ignored).
    pub other: u64,
    /// Clients dropped for silence.
    pub expired: u64,
    /// Frames sent (one per destination).
    pub frames_sent: u64,
    /// Datagrams that could not be sent or received.
    pub io_errors: u64,
}

/// A small NatNet server: what the simulated car streams its pose with, and what the tests
/// talk to. Sans threads: call [`poll`](Self::poll) from the simulation loop (it never
/// blocks) and [`send_frame`](Self::send_frame) at the mocap rate.
#[derive(Debug)]
pub struct NatNetServer {
    config: NatNetServerConfig,
    clock: MonotonicClock,
    command: UdpSocket,
    local_addr: SocketAddr,
    multicast: Option<(UdpSocket, SocketAddr)>,
    info: ServerInfo,
    info_packet: Vec<u8>,
    clients: Vec<NatNetClient>,
    counts: ServerCounts,
}

impl NatNetServer {
    /// Binds the command socket (and, for multicast, a sending socket on the interface).
    ///
    /// # Errors
    /// [`Error::InvalidParameter`] for a non-positive `client_timeout` or a `multicast` address
    /// that is not a group; [`Error::UnsupportedNatNet`] before 3.0; [`Error::InvalidCommand`]
    /// for an application name that NAT_SERVERINFO cannot carry; [`Error::Io`] for the
    /// sockets.
    pub fn bind(config: NatNetServerConfig, clock: MonotonicClock) -> Result<Self> {
        positive("client_timeout", config.client_timeout)?;
        if config.version.major < 3 {
            return Err(Error::UnsupportedNatNet {
                major: config.version.major,
                minor: config.version.minor,
            });
        }
        let command: UdpSocket = bind_udp(config.command_addr, false)?.into();
        command
            .set_nonblocking(true)
            .map_err(io_error("set non-blocking"))?;
        let local_addr = command.local_addr().map_err(io_error("local address"))?;
        let command_port = local_addr.port();
        let multicast = match config.multicast {
            None => None,
            Some(group) => {
                if !group.ip().is_multicast() {
                    return Err(Error::InvalidParameter {
                        name: "multicast",
                        value: f64::from(group.ip().octets()[0]),
                        reason: "must be an IPv4 multicast group (first octet 224 to 239)",
                    });
                }
                let socket = bind_udp(SocketAddrV4::new(config.interface, 0), false)?;
                socket
                    .set_multicast_if_v4(&config.interface)
                    .map_err(io_error("set IP_MULTICAST_IF"))?;
                socket
                    .set_multicast_loop_v4(true)
                    .map_err(io_error("set IP_MULTICAST_LOOP"))?;
                socket
                    .set_nonblocking(true)
                    .map_err(io_error("set non-blocking"))?;
                Some((UdpSocket::from(socket), SocketAddr::V4(group)))
            }
        };
        let info = ServerInfo {
            application: config.application.clone(),
            application_version: config.application_version,
            natnet_version: config.version,
            high_res_clock_frequency: Some(config.high_res_clock_frequency),
            data_port: Some(config.multicast.map_or(command_port, |g| g.port())),
            multicast: Some(config.multicast.is_some()),
            multicast_group: Some(config.multicast.map_or([0; 4], |g| g.ip().octets())),
        };
        let info_packet = natnet::encode_server_info(&info)?;
        Ok(Self {
            config,
            clock,
            command,
            local_addr,
            multicast,
            info,
            info_packet,
            clients: Vec::new(),
            counts: ServerCounts::default(),
        })
    }

    /// The command socket's address (with the port the OS chose for port 0).
    #[must_use]
    pub fn local_addr(&self) -> SocketAddr {
        self.local_addr
    }

    /// What NAT_SERVERINFO advertises.
    #[must_use]
    pub fn server_info(&self) -> &ServerInfo {
        &self.info
    }

    /// The unicast clients.
    #[must_use]
    pub fn clients(&self) -> &[NatNetClient] {
        &self.clients
    }

    /// The counters so far.
    #[must_use]
    pub fn counts(&self) -> ServerCounts {
        self.counts
    }

    /// Handles every datagram waiting on the command socket without blocking: answers
    /// NAT_CONNECT with NAT_SERVERINFO and (in unicast) registers the sender, refreshes a
    /// client on NAT_KEEPALIVE, then drops clients silent for longer than `client_timeout`.
    /// Returns the number of datagrams handled.
    pub fn poll(&mut self) -> usize {
        let mut buf = [0u8; 1024];
        let mut handled = 0;
        loop {
            let (n, from) = match self.command.recv_from(&mut buf) {
                Ok(received) => received,
                Err(e) if e.kind() == io::ErrorKind::WouldBlock => break,
                Err(_) => {
                    // A reset from an ICMP error (Windows) or the like: nothing to read.
                    self.counts.io_errors += 1;
                    break;
                }
            };
            handled += 1;
            let now = self.clock.now();
            match buf.get(..n).map(natnet::message_id) {
                Some(Ok(natnet::NAT_CONNECT)) => {
                    self.counts.connects += 1;
                    if self.command.send_to(&self.info_packet, from).is_err() {
                        self.counts.io_errors += 1;
                    }
                    if self.multicast.is_none() {
                        match self.clients.iter_mut().find(|c| c.addr == from) {
                            Some(c) => c.last_heard = now,
                            None => self.clients.push(NatNetClient {
                                addr: from,
                                last_heard: now,
                                keepalives: 0,
                            }),
                        }
                    }
                }
                Some(Ok(natnet::NAT_KEEPALIVE)) => {
                    self.counts.keepalives += 1;
                    if let Some(c) = self.clients.iter_mut().find(|c| c.addr == from) {
                        c.last_heard = now;
                        c.keepalives += 1;
                    }
                }
                _ => self.counts.other += 1,
            }
        }
        let now = self.clock.now();
        let timeout = self.config.client_timeout;
        let before = self.clients.len();
        self.clients.retain(|c| now - c.last_heard <= timeout);
        self.counts.expired += (before - self.clients.len()) as u64;
        handled
    }

    /// Encodes `frame` with the server's version and sends it to every destination (the
    /// multicast group, or every unicast client). Returns the number of datagrams sent.
    ///
    /// # Errors
    /// As [`natnet::encode_frame`]. Send failures are counted, not returned.
    pub fn send_frame(&mut self, frame: &Frame) -> Result<usize> {
        let packet = natnet::encode_frame(frame, self.config.version)?;
        let sent = self.send_packet(&packet);
        self.counts.frames_sent += sent as u64;
        Ok(sent)
    }

    /// Sends any datagram to every destination, as [`send_frame`](Self::send_frame) does
    /// (for tests: duplicates, garbage). Returns the number of datagrams sent.
    pub fn send_packet(&mut self, packet: &[u8]) -> usize {
        let mut sent = 0;
        if let Some((socket, group)) = &self.multicast {
            match socket.send_to(packet, group) {
                Ok(_) => sent += 1,
                Err(_) => self.counts.io_errors += 1,
            }
        } else {
            for c in &self.clients {
                match self.command.send_to(packet, c.addr) {
                    Ok(_) => sent += 1,
                    Err(_) => self.counts.io_errors += 1,
                }
            }
        }
        sent
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn run(numbers: &[u32]) -> (Vec<Order>, Sequencer) {
        let mut s = Sequencer::default();
        let orders = numbers.iter().map(|&n| s.check(n)).collect();
        (orders, s)
    }

    #[test]
    fn duplicates_and_late_frames_are_dropped() {
        use Order::{Duplicate, New, Stale};
        let (orders, _) = run(&[10, 11, 11, 9, 12, 14, 13, 15]);
        assert_eq!(orders, [New, New, Duplicate, Stale, New, New, Stale, New]);
    }

    #[test]
    fn frame_numbers_wrap() {
        let (orders, s) = run(&[u32::MAX - 1, u32::MAX, 0, 1]);
        assert!(orders.iter().all(|&o| o == Order::New));
        assert_eq!(s.last, Some(1));
        // NatNet's i32 wraps the same way once cast.
        let (orders, _) = run(&[i32::MAX.cast_unsigned(), i32::MIN.cast_unsigned()]);
        assert_eq!(orders, [Order::New, Order::New]);
    }

    #[test]
    fn restarts_are_accepted() {
        // Far back: at once.
        let (orders, _) = run(&[5000, 5001, 3, 4]);
        assert_eq!(orders, [Order::New, Order::New, Order::Restart, Order::New]);
        // Just back (a count restarted near its start): after RESTART_AFTER frames in a row.
        let mut numbers = vec![40];
        numbers.extend(0..RESTART_AFTER + 1);
        let (orders, s) = run(&numbers);
        let n = usize::try_from(RESTART_AFTER).unwrap();
        assert!(
            orders[1..n].iter().all(|&o| o == Order::Stale),
            "{orders:?}"
        );
        assert_eq!(orders[n], Order::Restart);
        assert_eq!(orders[n + 1], Order::New);
        assert_eq!(s.last, Some(RESTART_AFTER));
        // A newer frame in between resets the run.
        let (orders, _) = run(&[40, 30, 31, 41, 32, 33, 34, 35, 36, 37, 38]);
        assert!(!orders.contains(&Order::Restart), "{orders:?}");
    }

    #[test]
    fn config_defaults_and_validation() {
        let c: MocapConfig = toml::from_str("system = \"natnet\"").unwrap();
        assert_eq!(c, MocapConfig::default());
        let MocapConfig::NatNet(n) = &c else {
            panic!("{c:?}")
        };
        assert_eq!(n.multicast_group, NATNET_MULTICAST_GROUP);
        assert_eq!((n.command_port, n.data_port), (1510, 1511));
        assert!(c.validate().is_ok());

        let c: MocapConfig = toml::from_str(
            "system = \"natnet\"\nmode = \"unicast\"\nserver = \"10.0.0.5\"\nversion = \"4.1\"\n\
             rigid_body_id = 3\nup_axis = \"z_up\"",
        )
        .unwrap();
        let MocapConfig::NatNet(n) = &c else {
            panic!("{c:?}")
        };
        assert_eq!(n.version, VersionSetting::Fixed(NatNetVersion::new(4, 1)));
        assert_eq!(
            (n.mode, n.rigid_body_id, n.up_axis),
            (NatNetMode::Unicast, 3, UpAxis::ZUp)
        );
        // Round trip through TOML.
        let again: MocapConfig = toml::from_str(&toml::to_string(&c).unwrap()).unwrap();
        assert_eq!(again, c);

        assert!(toml::from_str::<MocapConfig>("system = \"natnet\"\nrigid_body = 1").is_err());
        assert!(toml::from_str::<MocapConfig>("system = \"natnet\"\nversion = \"4\"").is_err());
        let c: MocapConfig = toml::from_str("system = \"vicon\"\nobject = \"car\"").unwrap();
        let MocapConfig::Vicon(v) = &c else {
            panic!("{c:?}")
        };
        assert_eq!((v.port, v.up_axis), (51001, UpAxis::ZUp));
        assert!(c.validate().is_ok());

        let err = |c: &NatNetConfig| match c.validate() {
            Err(Error::InvalidParameter { name, .. }) => name,
            other => panic!("{other:?}"),
        };
        let bad = NatNetConfig {
            multicast_group: Ipv4Addr::new(10, 0, 0, 1),
            ..NatNetConfig::default()
        };
        assert_eq!(err(&bad), "multicast_group");
        let bad = NatNetConfig {
            server: Ipv4Addr::UNSPECIFIED,
            mode: NatNetMode::Unicast,
            ..NatNetConfig::default()
        };
        assert_eq!(err(&bad), "server");
        // Multicast with a fixed version sends no commands: no server needed.
        let ok = NatNetConfig {
            version: VersionSetting::Fixed(NatNetVersion::new(3, 1)),
            ..bad.clone()
        };
        assert!(
            NatNetConfig {
                mode: NatNetMode::Multicast,
                ..ok
            }
            .validate()
            .is_ok()
        );
        let bad = NatNetConfig {
            command_port: 0,
            ..NatNetConfig::default()
        };
        assert_eq!(err(&bad), "command_port");
        let bad = NatNetConfig {
            keepalive_period: f64::NAN,
            ..NatNetConfig::default()
        };
        assert_eq!(err(&bad), "keepalive_period");
        let bad = NatNetConfig {
            queue_capacity: 0,
            ..NatNetConfig::default()
        };
        assert_eq!(err(&bad), "queue_capacity");
        let bad = NatNetConfig {
            version: VersionSetting::Fixed(NatNetVersion::new(2, 9)),
            ..NatNetConfig::default()
        };
        assert!(matches!(
            bad.validate(),
            Err(Error::UnsupportedNatNet { major: 2, minor: 9 })
        ));
        let long = ViconConfig {
            object: "x".repeat(25),
            ..ViconConfig::default()
        };
        assert!(matches!(
            long.validate(),
            Err(Error::InvalidParameter { name: "object", value, .. }) if value == 25.0
        ));
    }

    #[test]
    fn version_setting_strings() {
        assert_eq!("auto".parse::<VersionSetting>(), Ok(VersionSetting::Auto));
        let v: VersionSetting = "3.1".parse().unwrap();
        assert_eq!(v.to_string(), "3.1");
        assert!("latest".parse::<VersionSetting>().is_err());
    }
}
