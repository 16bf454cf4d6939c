//! Invariant checks shared by the fuzz targets and the corpus replay test.
//!
//! Each function takes one fuzz input (arbitrary bytes), runs a decoder of this crate over it
//! and panics only when an invariant of that decoder is broken; a decoder error on bad input
//! is not a failure. The cargo-fuzz targets in `fuzz/fuzz_targets/` are one call each, and
//! `tests/fuzz_corpus.rs` replays every committed corpus file through the same function, so
//! the checks live here once (reliability.md §2.3 and row 4).
//!
//! | function | decoder | input |
//! |---|---|---|
//! | [`vesc_decoder`] | [`vesc::Decoder`] | chunk-split header, then the serial byte stream |
//! | [`vesc_reply`] | [`Reply::decode`] for every firmware generation | one payload (ID first) |
//! | [`natnet_frame`] | [`natnet::parse_frame`] for every version, [`natnet::parse_server_info`], [`natnet::message_id`] | one datagram |
//! | [`vicon_packet`] | [`vicon::parse`] | one datagram |
//! | [`car_config`] | [`OnboardConfig::from_toml_str`]; `toml` into [`CarConfig`], then [`CarConfig::validate`] | UTF-8 TOML text |

use std::path::Path;

use crate::CarConfig;
use crate::mocap::natnet::{self, NatNetVersion};
use crate::mocap::{Pose2, UpAxis, vicon};
use crate::onboard::config::OnboardConfig;
use crate::vesc::packet::{MAX_FRAME_LEN, MAX_PAYLOAD_LEN};
use crate::vesc::{self, Dialect, Reply, Values};

/// Firmware generations whose replies [`vesc_reply`] decodes: FW 2.x (own GET_VALUES layout),
/// 3.6 (the numbering before 3.7), 3.7 (current numbering, 3.x layout) and the current
/// firmware.
const DIALECTS: [Dialect; 4] = [
    Dialect {
        major: 2,
        minor: 18,
    },
    Dialect { major: 3, minor: 6 },
    Dialect { major: 3, minor: 7 },
    Dialect { major: 6, minor: 0 },
];

/// NatNet bitstream versions [`natnet_frame`] parses with: every branch of the parser (3.x
/// unsized, 4.0 with its two suffix readings, 4.1 and later sized), and 2.9, which must be
/// refused.
const NATNET_VERSIONS: [NatNetVersion; 6] = [
    NatNetVersion::new(2, 9),
    NatNetVersion::new(3, 0),
    NatNetVersion::new(3, 1),
    NatNetVersion::new(4, 0),
    NatNetVersion::new(4, 1),
    NatNetVersion::new(4, 2),
];

/// Longest chunk-length list of a [`vesc_decoder`] input \[bytes\].
const MAX_SPLITS: usize = 15;

/// Splits a [`vesc_decoder`] input into its chunk lengths and its byte stream.
///
/// The first byte `k` (taken modulo 16) is the number of chunk-length bytes that follow; each
/// gives a chunk of `1 + byte` bytes, cycled over the stream. With `k = 0` the stream is fed
/// whole. A corpus file for a raw serial capture is `0x00` followed by the capture.
#[must_use]
pub fn vesc_decoder_split(data: &[u8]) -> (Vec<usize>, &[u8]) {
    let Some((&k, rest)) = data.split_first() else {
        return (Vec::new(), data);
    };
    let k = usize::from(k) % (MAX_SPLITS + 1);
    let (lengths, stream) = rest.split_at(k.min(rest.len()));
    (
        lengths.iter().map(|&b| usize::from(b) + 1).collect(),
        stream,
    )
}

/// Feeds `stream` to a new decoder in chunks of `lengths` (cycled; whole if empty), checks the
/// buffer bound after every push, flushes, and returns the payloads and the decoder's stats.
fn decode_in_chunks(stream: &[u8], lengths: &[usize]) -> (Vec<Vec<u8>>, vesc::DecoderStats) {
    let mut decoder = vesc::Decoder::new();
    let mut payloads = Vec::new();
    let mut rest = stream;
    let mut i = 0;
    while !rest.is_empty() {
        let n = lengths
            .get(i % lengths.len().max(1))
            .copied()
            .unwrap_or(rest.len());
        let (chunk, later) = rest.split_at(n.clamp(1, rest.len()));
        payloads.extend(decoder.push(chunk));
        assert!(
            decoder.buffered() <= MAX_FRAME_LEN,
            "decoder buffers {} bytes, more than MAX_FRAME_LEN = {MAX_FRAME_LEN}",
            decoder.buffered()
        );
        rest = later;
        i += 1;
    }
    payloads.extend(decoder.flush());
    assert_eq!(decoder.buffered(), 0, "bytes left after flush");
    (payloads, decoder.stats())
}

/// The VESC frame decoder ([`vesc::Decoder`]) on an arbitrary byte stream in arbitrary chunks
/// (layout in [`vesc_decoder_split`]).
///
/// Invariants: no panic; at most [`MAX_FRAME_LEN`] bytes buffered after any push and none
/// after [`flush`](vesc::Decoder::flush); the same payloads, in the same order, whether the
/// stream arrives in the input's chunks, whole or one byte at a time; the frame counter
/// counts the payloads; every payload is 1 to [`MAX_PAYLOAD_LEN`] bytes and re-encodes
/// ([`vesc::encode`]) to a frame that a new decoder turns back into exactly that payload;
/// every input byte is accounted for (in a frame or skipped; a 255-byte payload may come from
/// a long frame one byte longer than its re-encoding).
///
/// # Panics
/// When an invariant is broken.
pub fn vesc_decoder(data: &[u8]) {
    let (lengths, stream) = vesc_decoder_split(data);
    let (payloads, stats) = decode_in_chunks(stream, &lengths);
    let (whole, _) = decode_in_chunks(stream, &[]);
    assert_eq!(payloads, whole, "chunking {lengths:?} changed the payloads");
    let (bytewise, _) = decode_in_chunks(stream, &[1]);
    assert_eq!(
        payloads, bytewise,
        "byte-by-byte feeding changed the payloads"
    );
    assert_eq!(
        usize::try_from(stats.frames).ok(),
        Some(payloads.len()),
        "frame counter"
    );

    let mut framed = 0;
    let mut len_255 = 0;
    for payload in &payloads {
        assert!(
            (1..=MAX_PAYLOAD_LEN).contains(&payload.len()),
            "payload of {} bytes",
            payload.len()
        );
        let frame = match vesc::encode(payload) {
            Ok(frame) => frame,
            Err(e) => panic!("an emitted payload does not re-encode: {e}"),
        };
        let mut fresh = vesc::Decoder::new();
        let mut again = fresh.push(&frame);
        assert_eq!(fresh.buffered(), 0, "a re-encoded frame left bytes behind");
        again.extend(fresh.flush());
        assert_eq!(
            again.as_slice(),
            std::slice::from_ref(payload),
            "a re-encoded frame decodes differently"
        );
        framed += frame.len();
        len_255 += usize::from(payload.len() == 255);
    }
    let skipped = usize::try_from(stats.skipped_bytes).unwrap_or(usize::MAX);
    let accounted = framed.saturating_add(skipped);
    assert!(
        accounted <= stream.len() && stream.len() <= accounted.saturating_add(len_255),
        "{} bytes in, {framed} in frames and {skipped} skipped",
        stream.len()
    );
}

/// Checks that every floating-point field of a GET_VALUES reply is finite.
fn assert_values_finite(v: &Values) {
    let mut all = vec![
        v.temp_fet_degc,
        v.current_motor,
        v.current_in,
        v.duty,
        v.voltage_in,
        v.charge_drawn_ah,
        v.charge_regen_ah,
        v.energy_drawn_wh,
        v.energy_regen_wh,
    ];
    all.extend(
        [
            v.temp_motor_degc,
            v.current_d,
            v.current_q,
            v.position_deg,
            v.temp_pcb_degc,
            v.voltage_d,
            v.voltage_q,
        ]
        .into_iter()
        .flatten(),
    );
    all.extend(v.temp_mos_degc.into_iter().flatten());
    assert!(
        all.iter().all(|x| x.is_finite()),
        "non-finite GET_VALUES field: {v:?}"
    );
}

/// [`Reply::decode`] on an arbitrary payload, for every firmware generation (FW 2.x, 3.6 with
/// the numbering before 3.7, 3.7, current).
///
/// Invariants: no panic; an empty payload is an error; a decoded reply carries the payload's
/// command ID, and all its values are finite (the IMU's angular rate, and the car's yaw rate
/// from it, included); the same payload decodes the same way twice.
///
/// # Panics
/// When an invariant is broken.
pub fn vesc_reply(data: &[u8]) {
    for dialect in &DIALECTS {
        let reply = Reply::decode(data, dialect);
        let Some(&id) = data.first() else {
            assert!(reply.is_err(), "an empty payload decoded: {reply:?}");
            continue;
        };
        let Ok(reply) = reply else { continue };
        match &reply {
            Reply::FwVersion(_) => assert_eq!(id, vesc::command::id::FW_VERSION),
            Reply::Values(v) => {
                assert_eq!(id, vesc::command::id::GET_VALUES);
                assert_values_finite(v);
            }
            Reply::Imu(imu) => {
                assert_eq!(id, vesc::command::id::GET_IMU_DATA);
                assert!(
                    !dialect.legacy_ids(),
                    "IMU decoded with the legacy numbering"
                );
                let values = imu
                    .attitude
                    .iter()
                    .chain(&imu.accel_g)
                    .chain(&imu.gyro_dps)
                    .chain(&imu.mag_ut)
                    .chain(&imu.quaternion)
                    .flatten();
                assert!(
                    values.clone().all(|x| x.is_finite()),
                    "non-finite IMU value: {imu:?}"
                );
                for car in [
                    CarConfig::default(),
                    CarConfig {
                        invert_imu_yaw_rate: true,
                        ..CarConfig::default()
                    },
                ] {
                    if let Some(r) = car.yaw_rate(imu) {
                        assert!(r.is_finite(), "non-finite yaw rate {r} from {imu:?}");
                    }
                }
            }
            Reply::Other { id: other } => assert_eq!(*other, id),
        }
        let again = Reply::decode(data, dialect);
        assert_eq!(
            format!("{again:?}"),
            format!("{:?}", Ok::<_, ()>(reply)),
            "decoding is not deterministic"
        );
    }
}

/// Checks that a pose is finite and its yaw within [−π, π].
fn assert_pose(pose: Option<Pose2>, what: &dyn std::fmt::Debug) {
    if let Some(p) = pose {
        assert!(
            p.x.is_finite() && p.y.is_finite() && p.yaw.is_finite(),
            "non-finite pose {p:?} of {what:?}"
        );
        assert!(
            p.yaw.abs() <= std::f64::consts::PI,
            "yaw {} out of [−π, π] for {what:?}",
            p.yaw
        );
    }
}

/// The NatNet parsers on an arbitrary datagram: [`natnet::message_id`],
/// [`natnet::parse_server_info`] and [`natnet::parse_frame`] for NatNet 2.9 (refused), 3.0,
/// 3.1, 4.0, 4.1 and 4.2.
///
/// Invariants: no panic; the message ID is the first two bytes (little-endian) and an error
/// only for a shorter packet; a parsed frame or server info has the right message ID; a
/// version before 3.0 is refused; a frame holds at most one rigid body per 38 data bytes
/// (allocation is bounded by the datagram); every pose ([`natnet::RigidBody::pose`], both up
/// axes) is finite, and there is none for an untracked body; bytes after the header's byte
/// count do not change a parsed frame or server info; a parsed frame encodes ([`natnet::encode_frame`]) and parses
/// back to itself, and so does a server info whose name [`natnet::encode_server_info`] accepts.
///
/// # Panics
/// When an invariant is broken.
pub fn natnet_frame(data: &[u8]) {
    let id = natnet::message_id(data).ok();
    match data {
        [lo, hi, ..] => assert_eq!(id, Some(u16::from_le_bytes([*lo, *hi])), "message ID"),
        _ => assert!(id.is_none(), "message ID of a {}-byte packet", data.len()),
    }
    let mut padded = data.to_vec();
    padded.extend_from_slice(&[0xA5; 11]);

    if let Ok(info) = natnet::parse_server_info(data) {
        assert_eq!(id, Some(natnet::NAT_SERVERINFO));
        assert_eq!(
            natnet::parse_server_info(&padded).ok().as_ref(),
            Some(&info),
            "trailing bytes changed the server info"
        );
        // Names the encoder refuses (a NUL after lossy decoding, 256 bytes or more) are skipped.
        if let Ok(encoded) = natnet::encode_server_info(&info) {
            assert_eq!(
                natnet::parse_server_info(&encoded).ok().as_ref(),
                Some(&info),
                "server info round trip changed it"
            );
        }
    }

    for version in NATNET_VERSIONS {
        let frame = natnet::parse_frame(data, version);
        let Ok(frame) = frame else { continue };
        assert!(version.major >= 3, "NatNet {version} accepted");
        assert_eq!(id, Some(natnet::NAT_FRAMEOFDATA));
        assert!(
            frame.rigid_bodies.len() * natnet::RIGID_BODY_LEN <= data.len(),
            "{} rigid bodies from {} bytes",
            frame.rigid_bodies.len(),
            data.len()
        );
        for body in &frame.rigid_bodies {
            for up in [UpAxis::YUp, UpAxis::ZUp] {
                let pose = body.pose(up);
                if !body.tracking_valid {
                    assert!(pose.is_none(), "pose of an untracked body {body:?}");
                }
                assert_pose(pose, body);
            }
        }
        assert_eq!(
            format!("{:?}", Ok::<_, ()>(&frame)),
            format!("{:?}", natnet::parse_frame(&padded, version).as_ref()),
            "trailing bytes changed the NatNet {version} frame"
        );
        let encoded = match natnet::encode_frame(&frame, version) {
            Ok(encoded) => encoded,
            Err(e) => panic!("a parsed NatNet {version} frame does not encode: {e}"),
        };
        assert_eq!(
            format!("{:?}", natnet::parse_frame(&encoded, version).as_ref()),
            format!("{:?}", Ok::<_, ()>(&frame)),
            "NatNet {version} round trip parse(encode(frame)) changed the frame"
        );
    }
}

/// [`vicon::parse`] on an arbitrary datagram.
///
/// Invariants: no panic; no more objects than the item count (byte 4) and than 75-byte items
/// fit after the 5-byte header; names without NUL; every pose ([`vicon::Object::pose`], both
/// up axes) finite; bytes after the last item do not change the result; a packet that
/// [`vicon::encode`] accepts parses back to itself.
///
/// # Panics
/// When an invariant is broken.
pub fn vicon_packet(data: &[u8]) {
    let Ok(packet) = vicon::parse(data) else {
        return;
    };
    let items = data.get(4).copied().map_or(0, usize::from);
    assert!(packet.objects.len() <= items, "more objects than items");
    assert!(
        packet.objects.len() * (3 + vicon::OBJECT_DATA_LEN) <= data.len().saturating_sub(5),
        "{} objects from {} bytes",
        packet.objects.len(),
        data.len()
    );
    for object in &packet.objects {
        assert!(!object.name.contains('\0'), "NUL in name {:?}", object.name);
        for up in [UpAxis::YUp, UpAxis::ZUp] {
            assert_pose(object.pose(up), object);
        }
    }
    // Names the encoder refuses (empty, or longer than 24 bytes after lossy decoding) are
    // skipped.
    if let Ok(encoded) = vicon::encode(&packet) {
        assert_eq!(
            format!("{:?}", vicon::parse(&encoded).as_ref()),
            format!("{:?}", Ok::<_, ()>(&packet)),
            "round trip parse(encode(packet)) changed the packet"
        );
    }
    let mut padded = data.to_vec();
    padded.extend_from_slice(&[0x5A; 7]);
    assert_eq!(
        format!("{:?}", Ok::<_, ()>(&packet)),
        format!("{:?}", vicon::parse(&padded).as_ref()),
        "trailing bytes changed the packet"
    );
}

/// The onboard config loader ([`OnboardConfig::from_toml_str`]) on arbitrary text, and the
/// `[car]` table alone (TOML into [`CarConfig`], then [`CarConfig::validate`]). Inputs that
/// are not UTF-8 are skipped.
///
/// Invariants: no panic; an error names the file and, when it has a line, a line of the text
/// (1-based, at most one past the last); an Ok config keeps the text and validates again (its
/// car, mocap and failsafe sections, the failsafes against the controller's period); a car
/// config that validates (the loaded one, or the text as a bare `[car]` table) converts every
/// wheel speed (NaN and ±∞ included) to an ERPM command within ±`max_erpm` and every steering
/// angle to a servo position within `[servo_min, servo_max]`, and serialises back to TOML that
/// parses to the same config.
///
/// # Panics
/// When an invariant is broken.
pub fn car_config(data: &[u8]) {
    let Ok(text) = std::str::from_utf8(data) else {
        return;
    };
    let path = Path::new("fuzz/car.toml");
    match OnboardConfig::from_toml_str(text, path) {
        Ok(config) => {
            assert_eq!(config.text(), text, "the loaded config lost its text");
            let period = config.controller().config().period;
            for (section, check) in [
                ("car", config.car().validate()),
                ("mocap", config.mocap().validate()),
                ("failsafe", config.failsafe().validate(period)),
            ] {
                if let Err(e) = check {
                    panic!("a loaded config's [{section}] does not validate: {e}");
                }
            }
            assert_car_config(config.car());
        }
        Err(e) => {
            assert_eq!(e.path, path, "the error names another file");
            if let Some(line) = e.line {
                let lines = text.lines().count();
                assert!(
                    (1..=lines + 1).contains(&line),
                    "error at line {line} of a {lines}-line text: {}",
                    e.message
                );
            }
        }
    }
    if let Ok(car) = toml::from_str::<CarConfig>(text)
        && car.validate().is_ok()
    {
        assert_car_config(&car);
    }
}

/// The checks of [`car_config`] on a car config that validates.
fn assert_car_config(config: &CarConfig) {
    let probes = [
        0.0,
        1.0,
        -1.0,
        1e300,
        -1e300,
        f64::NAN,
        f64::INFINITY,
        f64::NEG_INFINITY,
    ];
    for x in probes {
        let erpm = f64::from(config.erpm_command(x));
        assert!(
            erpm.abs() <= config.max_erpm,
            "ERPM {erpm} for {x} rad/s beyond max_erpm of {config:?}"
        );
        let servo = config.steering_to_servo(x);
        assert!(
            (config.servo_min..=config.servo_max).contains(&servo),
            "servo {servo} for {x} rad out of range of {config:?}"
        );
    }
    let text = match toml::to_string(config) {
        Ok(text) => text,
        Err(e) => panic!("a valid config does not serialise: {e}"),
    };
    match toml::from_str::<CarConfig>(&text) {
        Ok(back) => assert_eq!(&back, config, "TOML round trip changed the config"),
        Err(e) => panic!("a serialised config does not parse: {e}\n{text}"),
    }
}
