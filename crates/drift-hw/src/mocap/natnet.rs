//! OptiTrack NatNet datagrams (protocols.md §2.1–2.4): NAT_FRAMEOFDATA rigid bodies for
//! NatNet 3.x and 4.x, NAT_SERVERINFO, and the small requests a client sends.
//!
//! All NatNet data is little-endian. A packet starts with `u16 message ID, u16 nDataBytes`;
//! a frame does not say which bitstream version produced it, so the caller passes the version
//! (from configuration or [`ServerInfo::natnet_version`]). Parsers are pure functions over the
//! datagram and return an error naming what is wrong rather than panicking.
//!
//! The NatNet 4.0 ambiguity (OptiTrack's C++ sample reads the precision timestamps only from
//! 4.1 on, its Python sample from 4.0 on) is settled by byte count: after the three hi-res
//! timestamps of a 4.0 frame, 10 bytes left mean precision timestamps and `params`, 2 bytes
//! mean `params` only. Both samples agree on 3.x (2 bytes) and on 4.1 and later (10 bytes),
//! and those are required exactly.

use std::fmt;
use std::str::FromStr;

use serde::{Deserialize, Serialize};

use super::{Pose2, Quaternion, UpAxis};
use crate::error::{Error, Result};
use crate::wire::Reader;

/// `NAT_CONNECT`: a client asks the server for its info (and, in unicast, for frames).
pub const NAT_CONNECT: u16 = 0;
/// `NAT_SERVERINFO`: the reply to [`NAT_CONNECT`] ([`ServerInfo`]).
pub const NAT_SERVERINFO: u16 = 1;
/// `NAT_REQUEST`: a text command.
pub const NAT_REQUEST: u16 = 2;
/// `NAT_RESPONSE`: the reply to a text command.
pub const NAT_RESPONSE: u16 = 3;
/// `NAT_REQUEST_MODELDEF`: ask for the data descriptions (rigid-body names).
pub const NAT_REQUEST_MODELDEF: u16 = 4;
/// `NAT_MODELDEF`: the data descriptions.
pub const NAT_MODELDEF: u16 = 5;
/// `NAT_FRAMEOFDATA`: one mocap frame ([`Frame`]).
pub const NAT_FRAMEOFDATA: u16 = 7;
/// `NAT_KEEPALIVE`: sent by unicast clients about once a second so the server keeps them.
pub const NAT_KEEPALIVE: u16 = 10;

/// Size of one rigid-body record in NatNet ≥ 3.0 \[bytes\].
pub const RIGID_BODY_LEN: usize = 38;
/// Size of the packet header (`u16` message ID, `u16` byte count) \[bytes\].
pub const HEADER_LEN: usize = 4;

/// A NatNet bitstream version, `major.minor` (for example 4.1). In configuration files it is
/// the string `"4.1"`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Serialize, Deserialize)]
#[serde(try_from = "String", into = "String")]
pub struct NatNetVersion {
    /// Major version.
    pub major: u8,
    /// Minor version.
    pub minor: u8,
}

impl NatNetVersion {
    /// `major.minor`.
    #[must_use]
    pub const fn new(major: u8, minor: u8) -> Self {
        Self { major, minor }
    }

    /// Whether every list count is followed by the list's byte size (NatNet ≥ 4.1).
    #[must_use]
    pub fn has_list_sizes(self) -> bool {
        self >= Self::new(4, 1)
    }

    fn check_supported(self) -> Result<()> {
        if self.major < 3 {
            Err(Error::UnsupportedNatNet {
                major: self.major,
                minor: self.minor,
            })
        } else {
            Ok(())
        }
    }
}

impl fmt::Display for NatNetVersion {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}.{}", self.major, self.minor)
    }
}

impl FromStr for NatNetVersion {
    type Err = String;

    fn from_str(s: &str) -> std::result::Result<Self, String> {
        let (major, minor) = s
            .split_once('.')
            .ok_or_else(|| format!("NatNet version `{s}` is not MAJOR.MINOR"))?;
        let parse = |p: &str| {
            p.parse::<u8>()
                .map_err(|e| format!("NatNet version `{s}`: {e}"))
        };
        Ok(Self::new(parse(major)?, parse(minor)?))
    }
}

impl TryFrom<String> for NatNetVersion {
    type Error = String;

    fn try_from(s: String) -> std::result::Result<Self, String> {
        s.parse()
    }
}

impl From<NatNetVersion> for String {
    fn from(v: NatNetVersion) -> Self {
        v.to_string()
    }
}

/// One rigid body of a frame, in the stream's axes.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RigidBody {
    /// Motive's streaming ID.
    pub id: i32,
    /// Position (x, y, z) in the stream's axes \[m\].
    pub position: [f64; 3],
    /// Orientation in the stream's axes.
    pub orientation: Quaternion,
    /// Mean marker error \[m\].
    pub mean_error: f64,
    /// The rigid body was tracked in this frame (`params` bit 0). When false, the pose is the
    /// last known one or garbage: do not use it.
    pub tracking_valid: bool,
    /// The raw `params` bits.
    pub params: u16,
}

impl RigidBody {
    /// The world-frame pose, or `None` when the body was not tracked, its orientation is not a
    /// unit quaternion ([`Quaternion::is_unit`]: a zero, scaled or NaN one) or a value is not
    /// finite.
    #[must_use]
    pub fn pose(&self, up: UpAxis) -> Option<Pose2> {
        if !self.tracking_valid || !self.orientation.is_unit() {
            return None;
        }
        let pose = up.pose(self.position, &self.orientation);
        (pose.x.is_finite() && pose.y.is_finite() && pose.yaw.is_finite()).then_some(pose)
    }
}

/// The PTP-style precision timestamp of NatNet ≥ 4.1 frames.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct PrecisionTimestamp {
    /// Whole seconds \[s\].
    pub seconds: u32,
    /// Fractional seconds, in the server's units.
    pub fraction: u32,
}

/// A NAT_FRAMEOFDATA frame, reduced to what a rigid-body client needs. Rigid bodies that belong
/// to skeletons and assets, markers, force plates and devices are skipped.
#[derive(Debug, Clone, PartialEq)]
pub struct Frame {
    /// Motive's frame number.
    pub frame_number: i32,
    /// The frame's rigid bodies, in stream order.
    pub rigid_bodies: Vec<RigidBody>,
    /// SMPTE timecode.
    pub timecode: u32,
    /// SMPTE timecode sub-frame.
    pub timecode_sub: u32,
    /// Software timestamp, since Motive started \[s\].
    pub timestamp: f64,
    /// Camera mid-exposure time, host high-resolution clock \[ticks\].
    pub camera_mid_exposure_ticks: u64,
    /// Time the camera data was received, host high-resolution clock \[ticks\].
    pub camera_data_received_ticks: u64,
    /// Transmit time, host high-resolution clock \[ticks\].
    pub transmit_ticks: u64,
    /// Precision timestamp, if the frame carries one (NatNet ≥ 4.1; settled by byte count).
    pub precision_timestamp: Option<PrecisionTimestamp>,
    /// Frame `params` bits (bit 0 recording, bit 1 tracked models changed, bit 2 edit mode,
    /// bit 3 bitstream version changed).
    pub params: u16,
}

impl Frame {
    /// Motive is recording.
    #[must_use]
    pub fn is_recording(&self) -> bool {
        self.params & 0x01 != 0
    }

    /// The list of tracked models changed: re-request the model definitions.
    #[must_use]
    pub fn tracked_models_changed(&self) -> bool {
        self.params & 0x02 != 0
    }

    /// The rigid body with streaming ID `id`, if the frame has it.
    #[must_use]
    pub fn rigid_body(&self, id: i32) -> Option<&RigidBody> {
        self.rigid_bodies.iter().find(|b| b.id == id)
    }
}

/// The message ID of a NatNet packet.
///
/// # Errors
/// [`Error::Truncated`] for a packet shorter than its 4-byte header.
pub fn message_id(packet: &[u8]) -> Result<u16> {
    Reader::new(packet).u16_le("NatNet message ID")
}

/// Checks the header and returns a reader over the packet's data bytes only.
fn body(packet: &[u8], expected: u16) -> Result<Reader<'_>> {
    let mut r = Reader::new(packet);
    let found = r.u16_le("NatNet message ID")?;
    if found != expected {
        return Err(Error::UnexpectedMessage { expected, found });
    }
    let len = usize::from(r.u16_le("NatNet byte count")?);
    r.bytes(len, "NatNet packet data").map(Reader::new)
}

/// A 4-byte request with no data: [`NAT_CONNECT`], [`NAT_KEEPALIVE`],
/// [`NAT_REQUEST_FRAMEOFDATA`](NAT_FRAMEOFDATA) and the like.
#[must_use]
pub fn request(message_id: u16) -> [u8; 4] {
    let id = message_id.to_le_bytes();
    [id[0], id[1], 0, 0]
}

/// A list count, followed in NatNet ≥ 4.1 by the list's byte size. Returns the count and,
/// when sized, the offset where the list ends.
fn list_header(
    r: &mut Reader<'_>,
    sized: bool,
    what: &'static str,
    min_item: usize,
) -> Result<(usize, Option<usize>)> {
    let count = r.count_le(what, min_item)?;
    if !sized {
        return Ok((count, None));
    }
    let offset = r.position();
    let size = r.count_le(what, 1)?;
    if size < count.saturating_mul(min_item) {
        return Err(Error::Malformed {
            what,
            offset,
            reason: format!("list size {size} is too small for {count} items"),
        });
    }
    Ok((count, Some(r.position() + size)))
}

/// Skips a whole list by its byte size (NatNet ≥ 4.1).
fn skip_sized(r: &mut Reader<'_>, end: usize, what: &'static str) -> Result<()> {
    r.skip(end.saturating_sub(r.position()), what)
}

/// Checks that a sized list was consumed exactly.
fn check_end(r: &Reader<'_>, end: Option<usize>, what: &'static str) -> Result<()> {
    match end {
        Some(end) if end != r.position() => Err(Error::Malformed {
            what,
            offset: r.position(),
            reason: format!("list size says it ends at offset {end}"),
        }),
        _ => Ok(()),
    }
}

fn rigid_body(r: &mut Reader<'_>) -> Result<RigidBody> {
    const W: &str = "rigid body";
    let id = r.i32_le(W)?;
    let mut position = [0.0; 3];
    for p in &mut position {
        *p = f64::from(r.f32_le(W)?);
    }
    let [x, y, z, w] = [r.f32_le(W)?, r.f32_le(W)?, r.f32_le(W)?, r.f32_le(W)?].map(f64::from);
    let mean_error = f64::from(r.f32_le(W)?);
    let params = r.i16_le(W)?.cast_unsigned();
    Ok(RigidBody {
        id,
        position,
        orientation: Quaternion { x, y, z, w },
        mean_error,
        tracking_valid: params & 0x01 != 0,
        params,
    })
}

/// Skips a force-plate or device list (unsized, before 4.1).
fn skip_channels(r: &mut Reader<'_>, what: &'static str) -> Result<()> {
    let count = r.count_le(what, 8)?;
    for _ in 0..count {
        r.skip(4, what)?; // id
        let channels = r.count_le(what, 4)?;
        for _ in 0..channels {
            let frames = r.count_le(what, 4)?;
            r.skip(4 * frames, what)?;
        }
    }
    Ok(())
}

/// Parses a NAT_FRAMEOFDATA packet (header included) of bitstream `version`.
///
/// # Errors
/// [`Error::UnsupportedNatNet`] before 3.0; [`Error::UnexpectedMessage`] for another message;
/// [`Error::Truncated`] or [`Error::Malformed`] naming the block that does not fit (a
/// negative count, a list size that disagrees with its contents, a suffix of a length the
/// version does not allow).
pub fn parse_frame(packet: &[u8], version: NatNetVersion) -> Result<Frame> {
    version.check_supported()?;
    let mut r = body(packet, NAT_FRAMEOFDATA)?;
    // The offsets in errors are relative to the data bytes; shift them to the packet.
    parse_frame_body(&mut r, version).map_err(|e| shift(e, HEADER_LEN))
}

fn shift(e: Error, by: usize) -> Error {
    match e {
        Error::Truncated {
            what,
            offset,
            needed,
            available,
        } => Error::Truncated {
            what,
            offset: offset + by,
            needed,
            available,
        },
        Error::Malformed {
            what,
            offset,
            reason,
        } => Error::Malformed {
            what,
            offset: offset + by,
            reason,
        },
        other => other,
    }
}

fn parse_frame_body(r: &mut Reader<'_>, version: NatNetVersion) -> Result<Frame> {
    let sized = version.has_list_sizes();
    let frame_number = r.i32_le("frame number")?;

    // Marker sets: name, i32 count, count × 3 f32.
    let (count, end) = list_header(r, sized, "marker sets", 5)?;
    if let Some(end) = end {
        skip_sized(r, end, "marker sets")?;
    } else {
        for _ in 0..count {
            r.c_string("marker set name")?;
            let markers = r.count_le("marker set", 12)?;
            r.skip(12 * markers, "marker set")?;
        }
    }

    // Legacy unlabeled markers: count × 3 f32.
    let (count, end) = list_header(r, sized, "legacy markers", 12)?;
    match end {
        Some(end) => skip_sized(r, end, "legacy markers")?,
        None => r.skip(12 * count, "legacy markers")?,
    }

    // Rigid bodies.
    let (count, end) = list_header(r, sized, "rigid bodies", RIGID_BODY_LEN)?;
    let mut rigid_bodies = Vec::with_capacity(count);
    for _ in 0..count {
        rigid_bodies.push(rigid_body(r)?);
    }
    check_end(r, end, "rigid bodies")?;

    // Skeletons: i32 id, i32 nRB, nRB rigid-body records.
    let (count, end) = list_header(r, sized, "skeletons", 8)?;
    if let Some(end) = end {
        skip_sized(r, end, "skeletons")?;
    } else {
        for _ in 0..count {
            r.skip(4, "skeleton")?;
            let bodies = r.count_le("skeleton", RIGID_BODY_LEN)?;
            r.skip(RIGID_BODY_LEN * bodies, "skeleton")?;
        }
    }

    // Assets (≥ 4.1 only, always sized).
    if sized {
        let (_, end) = list_header(r, sized, "assets", 8)?;
        if let Some(end) = end {
            skip_sized(r, end, "assets")?;
        }
    }

    // Labeled markers (≥ 3.0): i32 id, 3 f32, f32 size, i16 params, f32 residual.
    let (count, end) = list_header(r, sized, "labeled markers", 26)?;
    match end {
        Some(end) => skip_sized(r, end, "labeled markers")?,
        None => r.skip(26 * count, "labeled markers")?,
    }

    // Force plates and devices.
    for what in ["force plates", "devices"] {
        if sized {
            let (_, end) = list_header(r, sized, what, 8)?;
            if let Some(end) = end {
                skip_sized(r, end, what)?;
            }
        } else {
            skip_channels(r, what)?;
        }
    }

    // Suffix.
    let timecode = r.u32_le("timecode")?;
    let timecode_sub = r.u32_le("timecode")?;
    let timestamp = r.f64_le("timestamp")?;
    let camera_mid_exposure_ticks = r.u64_le("hi-res timestamps")?;
    let camera_data_received_ticks = r.u64_le("hi-res timestamps")?;
    let transmit_ticks = r.u64_le("hi-res timestamps")?;
    let remaining = r.remaining();
    let expected = match version {
        v if v < NatNetVersion::new(4, 0) => "2 (params; NatNet 3.x)",
        v if v == NatNetVersion::new(4, 0) => "10 (precision timestamps and params) or 2 (params)",
        _ => "10 (precision timestamps and params; NatNet 4.1 and later)",
    };
    let with_precision = match (remaining, version.major, version.minor) {
        (2, 3, _) | (2, 4, 0) => false,
        (10, 4, 0) => true,
        (10, major, _) if major >= 4 => true,
        _ => {
            return Err(Error::Malformed {
                what: "frame suffix",
                offset: r.position(),
                reason: format!(
                    "{remaining} bytes after the hi-res timestamps, expected {expected}"
                ),
            });
        }
    };
    let precision_timestamp = if with_precision {
        Some(PrecisionTimestamp {
            seconds: r.u32_le("precision timestamp")?,
            fraction: r.u32_le("precision timestamp")?,
        })
    } else {
        None
    };
    let params = r.i16_le("frame params")?.cast_unsigned();
    Ok(Frame {
        frame_number,
        rigid_bodies,
        timecode,
        timecode_sub,
        timestamp,
        camera_mid_exposure_ticks,
        camera_data_received_ticks,
        transmit_ticks,
        precision_timestamp,
        params,
    })
}

/// The NAT_SERVERINFO reply to [`NAT_CONNECT`].
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ServerInfo {
    /// Server application name (for example "Motive").
    pub application: String,
    /// Server application version.
    pub application_version: [u8; 4],
    /// The NatNet bitstream version the server streams.
    pub natnet_version: NatNetVersion,
    /// Frequency of the high-resolution clock of the frames' hi-res timestamps \[Hz\]
    /// (NatNet ≥ 3).
    pub high_res_clock_frequency: Option<u64>,
    /// Data port (NatNet ≥ 3).
    pub data_port: Option<u16>,
    /// The server streams multicast (NatNet ≥ 3).
    pub multicast: Option<bool>,
    /// Multicast group (NatNet ≥ 3).
    pub multicast_group: Option<[u8; 4]>,
}

/// Parses a NAT_SERVERINFO packet (header included).
///
/// # Errors
/// [`Error::UnexpectedMessage`] for another message, [`Error::Truncated`] without the name and
/// the two versions.
pub fn parse_server_info(packet: &[u8]) -> Result<ServerInfo> {
    let mut r = body(packet, NAT_SERVERINFO)?;
    let name = r.bytes(256, "server name")?;
    let application =
        String::from_utf8_lossy(name.split(|&b| b == 0).next().unwrap_or_default()).into_owned();
    let application_version = r.array("server version")?;
    let [major, minor, ..] = r.array::<4>("NatNet version")?;
    let (mut high_res_clock_frequency, mut data_port, mut multicast, mut multicast_group) =
        (None, None, None, None);
    if r.remaining() >= 15 {
        high_res_clock_frequency = Some(r.u64_le("clock frequency")?);
        data_port = Some(r.u16_le("data port")?);
        multicast = Some(r.u8("multicast flag")? != 0);
        multicast_group = Some(r.array("multicast group")?);
    }
    Ok(ServerInfo {
        application,
        application_version,
        natnet_version: NatNetVersion::new(major, minor),
        high_res_clock_frequency,
        data_port,
        multicast,
        multicast_group,
    })
}

/// Prefixes `data` with the packet header of `message_id`.
fn packet(message_id: u16, data: &[u8], what: &'static str) -> Result<Vec<u8>> {
    let len = u16::try_from(data.len()).map_err(|_| Error::InvalidCommand {
        name: what,
        value: data.len() as f64,
        reason: "a NatNet packet carries at most 65535 data bytes",
    })?;
    let mut p = Vec::with_capacity(HEADER_LEN + data.len());
    p.extend(message_id.to_le_bytes());
    p.extend(len.to_le_bytes());
    p.extend(data);
    Ok(p)
}

/// An empty list: count 0 and, in NatNet ≥ 4.1, byte size 0.
fn empty_list(d: &mut Vec<u8>, sized: bool) {
    d.extend(0i32.to_le_bytes());
    if sized {
        d.extend(0i32.to_le_bytes());
    }
}

/// Encodes a NAT_FRAMEOFDATA packet (header included) of bitstream `version`, as Motive lays
/// it out: the frame's rigid bodies, every other list empty, and the suffix.
///
/// Values are written as the wire's `f32` (positions \[m\], quaternion, mean error \[m\]), so a
/// frame whose values are `f32`-exact parses back equal. A rigid body's `params` is written
/// with bit 0 set from [`RigidBody::tracking_valid`] (the flag wins over the raw bits).
/// Non-finite values are written as they are, so that tests and simulators can stream them.
/// The precision timestamp is written for NatNet ≥ 4.1 (zeros when `None`), for 4.0 only when
/// `Some` (the Python sample's reading; without it, the C++ sample's), and never for 3.x.
///
/// # Errors
/// [`Error::UnsupportedNatNet`] before 3.0; [`Error::InvalidCommand`] when the frame does not
/// fit one packet (65535 data bytes, about 1700 rigid bodies).
pub fn encode_frame(frame: &Frame, version: NatNetVersion) -> Result<Vec<u8>> {
    version.check_supported()?;
    let sized = version.has_list_sizes();
    let too_many = || Error::InvalidCommand {
        name: "rigid_bodies",
        value: frame.rigid_bodies.len() as f64,
        reason: "a NatNet packet carries at most 65535 data bytes",
    };
    let body_bytes = frame
        .rigid_bodies
        .len()
        .checked_mul(RIGID_BODY_LEN)
        .filter(|&n| n <= usize::from(u16::MAX))
        .ok_or_else(too_many)?;
    let count = i32::try_from(frame.rigid_bodies.len()).map_err(|_| too_many())?;
    let mut d = Vec::with_capacity(128 + body_bytes);
    d.extend(frame.frame_number.to_le_bytes());
    empty_list(&mut d, sized); // marker sets
    empty_list(&mut d, sized); // legacy markers
    d.extend(count.to_le_bytes());
    if sized {
        // Fits: body_bytes ≤ 65535.
        d.extend(
            i32::try_from(body_bytes)
                .map_err(|_| too_many())?
                .to_le_bytes(),
        );
    }
    for b in &frame.rigid_bodies {
        d.extend(b.id.to_le_bytes());
        let q = &b.orientation;
        for v in [
            b.position[0],
            b.position[1],
            b.position[2],
            q.x,
            q.y,
            q.z,
            q.w,
            b.mean_error,
        ] {
            d.extend((v as f32).to_le_bytes());
        }
        let params = (b.params & !0x01) | u16::from(b.tracking_valid);
        d.extend(params.to_le_bytes());
    }
    empty_list(&mut d, sized); // skeletons
    if sized {
        empty_list(&mut d, sized); // assets
    }
    empty_list(&mut d, sized); // labeled markers
    empty_list(&mut d, sized); // force plates
    empty_list(&mut d, sized); // devices
    d.extend(frame.timecode.to_le_bytes());
    d.extend(frame.timecode_sub.to_le_bytes());
    d.extend(frame.timestamp.to_le_bytes());
    d.extend(frame.camera_mid_exposure_ticks.to_le_bytes());
    d.extend(frame.camera_data_received_ticks.to_le_bytes());
    d.extend(frame.transmit_ticks.to_le_bytes());
    let precision = match (version.major, version.minor) {
        (3, _) => None,
        (4, 0) => frame.precision_timestamp,
        _ => Some(frame.precision_timestamp.unwrap_or(PrecisionTimestamp {
            seconds: 0,
            fraction: 0,
        })),
    };
    if let Some(p) = precision {
        d.extend(p.seconds.to_le_bytes());
        d.extend(p.fraction.to_le_bytes());
    }
    d.extend(frame.params.to_le_bytes());
    packet(NAT_FRAMEOFDATA, &d, "rigid_bodies")
}

/// Length of the server name field of NAT_SERVERINFO \[bytes\].
const SERVER_NAME_LEN: usize = 256;

/// Encodes a NAT_SERVERINFO packet (header included): the 256-byte NUL-padded name, the two
/// versions and, when any of them is `Some`, the NatNet ≥ 3 connection fields (clock
/// frequency, data port, multicast flag and group; a missing one is written as zero). With
/// them the packet is 283 bytes, without 268.
///
/// # Errors
/// [`Error::InvalidCommand`] for an application name of 256 bytes or more (it must leave room
/// for its NUL) or containing a NUL.
pub fn encode_server_info(info: &ServerInfo) -> Result<Vec<u8>> {
    let name = info.application.as_bytes();
    if name.len() >= SERVER_NAME_LEN || name.contains(&0) {
        return Err(Error::InvalidCommand {
            name: "application",
            value: name.len() as f64,
            reason: "the server name takes at most 255 bytes (UTF-8) and no NUL",
        });
    }
    let mut d = vec![0u8; SERVER_NAME_LEN];
    d[..name.len()].copy_from_slice(name);
    d.extend(info.application_version);
    d.extend([info.natnet_version.major, info.natnet_version.minor, 0, 0]);
    if info.high_res_clock_frequency.is_some()
        || info.data_port.is_some()
        || info.multicast.is_some()
        || info.multicast_group.is_some()
    {
        d.extend(info.high_res_clock_frequency.unwrap_or(0).to_le_bytes());
        d.extend(info.data_port.unwrap_or(0).to_le_bytes());
        d.push(u8::from(info.multicast.unwrap_or(false)));
        d.extend(info.multicast_group.unwrap_or([0; 4]));
    }
    packet(NAT_SERVERINFO, &d, "application")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn version_strings() {
        let v: NatNetVersion = "4.1".parse().unwrap();
        assert_eq!(v, NatNetVersion::new(4, 1));
        assert_eq!(v.to_string(), "4.1");
        assert!(v.has_list_sizes() && !NatNetVersion::new(4, 0).has_list_sizes());
        assert!(NatNetVersion::new(5, 0).has_list_sizes());
        assert!("4".parse::<NatNetVersion>().is_err());
        assert!("4.x".parse::<NatNetVersion>().is_err());
    }

    #[test]
    fn requests_and_message_ids() {
        assert_eq!(request(NAT_KEEPALIVE), [10, 0, 0, 0]);
        assert_eq!(message_id(&request(NAT_CONNECT)).unwrap(), NAT_CONNECT);
        assert!(message_id(&[7]).is_err());
        assert!(matches!(
            parse_frame(&request(NAT_KEEPALIVE), NatNetVersion::new(4, 1)),
            Err(Error::UnexpectedMessage {
                expected: 7,
                found: 10
            })
        ));
        assert!(matches!(
            parse_frame(&[7, 0, 0, 0], NatNetVersion::new(2, 9)),
            Err(Error::UnsupportedNatNet { major: 2, minor: 9 })
        ));
    }

    #[test]
    fn server_info() {
        let mut p = vec![1, 0, 0x17, 0x01]; // 279 data bytes
        let mut name = [0u8; 256];
        name[..6].copy_from_slice(b"Motive");
        p.extend(name);
        p.extend([3, 1, 0, 0, 4, 1, 0, 0]);
        p.extend(1_000_000_000u64.to_le_bytes());
        p.extend(1511u16.to_le_bytes());
        p.push(1);
        p.extend([239, 255, 42, 99]);
        assert_eq!(p.len(), 283);
        let info = parse_server_info(&p).unwrap();
        assert_eq!(info.application, "Motive");
        assert_eq!(info.natnet_version, NatNetVersion::new(4, 1));
        assert_eq!(info.high_res_clock_frequency, Some(1_000_000_000));
        assert_eq!(info.data_port, Some(1511));
        assert_eq!(info.multicast, Some(true));
        assert_eq!(info.multicast_group, Some([239, 255, 42, 99]));
        assert!(matches!(
            parse_server_info(&p[..200]),
            Err(Error::Truncated { .. })
        ));
    }
}
