//! Mocap encoders (round trips against the parsers, the golden frame re-encoded) and UDP
//! reception over real sockets on 127.0.0.1 with ephemeral ports: the NatNet unicast
//! handshake with `version = "auto"`, keep-alives, frame order, tracking loss, garbage,
//! multicast on loopback, Vicon, stopping, and the delivery latency.

use std::f64::consts::FRAC_PI_4;
use std::net::{Ipv4Addr, SocketAddrV4, UdpSocket};
use std::sync::mpsc::Receiver;
use std::time::Duration;

use drift_hw::Error;
use drift_hw::clock::MonotonicClock;
use drift_hw::mocap::natnet::{
    self, Frame, NatNetVersion, PrecisionTimestamp, RigidBody, ServerInfo, encode_frame,
    encode_server_info, parse_frame, parse_server_info,
};
use drift_hw::mocap::udp::{
    MocapConfig, MocapCounts, MocapReceiver, MocapSample, NATNET_MULTICAST_GROUP, NatNetConfig,
    NatNetMode, NatNetServer, NatNetServerConfig, VersionSetting, ViconConfig,
};
use drift_hw::mocap::vicon::{self, Object, Packet};
use drift_hw::mocap::{Quaternion, UpAxis};
use proptest::prelude::*;

use crate::shared_data;

const V41: NatNetVersion = NatNetVersion::new(4, 1);

// ---------------------------------------------------------------------------------------------
// Encoders

/// The golden 4.1 frame has only rigid bodies (every other list is empty), so parsing and
/// re-encoding it gives the same bytes.
#[test]
fn golden_natnet41_frame_reencodes_byte_for_byte() {
    let golden = shared_data("natnet41_frame.bin");
    let frame = parse_frame(&golden, V41).unwrap();
    assert_eq!(encode_frame(&frame, V41).unwrap(), golden);
}

fn body(id: i32, position: [f32; 3], q: [f32; 4], error: f32, params: u16) -> RigidBody {
    RigidBody {
        id,
        position: position.map(f64::from),
        orientation: Quaternion {
            x: f64::from(q[0]),
            y: f64::from(q[1]),
            z: f64::from(q[2]),
            w: f64::from(q[3]),
        },
        mean_error: f64::from(error),
        tracking_valid: params & 1 != 0,
        params,
    }
}

fn arb_body() -> impl Strategy<Value = RigidBody> {
    (
        any::<i32>(),
        prop::array::uniform3(-1e4f32..1e4),
        prop::array::uniform4(-1f32..1.0),
        0f32..0.1,
        any::<u16>(),
    )
        .prop_map(|(id, p, q, e, params)| body(id, p, q, e, params))
}

fn arb_version() -> impl Strategy<Value = NatNetVersion> {
    prop::sample::select(vec![
        NatNetVersion::new(3, 0),
        NatNetVersion::new(3, 1),
        NatNetVersion::new(4, 0),
        NatNetVersion::new(4, 1),
        NatNetVersion::new(4, 2),
        NatNetVersion::new(5, 0),
    ])
}

proptest! {
    /// parse(encode(frame)) == frame for every version, with the precision timestamp as the
    /// version carries it.
    #[test]
    fn natnet_frames_round_trip(
        version in arb_version(),
        bodies in prop::collection::vec(arb_body(), 0..20),
        frame_number in any::<i32>(),
        timestamp in any::<f64>().prop_filter("finite", |t| t.is_finite()),
        ticks in any::<[u64; 3]>(),
        timecode in any::<(u32, u32)>(),
        precision in prop::option::of(any::<(u32, u32)>()),
        params in any::<u16>(),
    ) {
        let precision = precision.map(|(seconds, fraction)| PrecisionTimestamp { seconds, fraction });
        let frame = Frame {
            frame_number,
            rigid_bodies: bodies,
            timecode: timecode.0,
            timecode_sub: timecode.1,
            timestamp,
            camera_mid_exposure_ticks: ticks[0],
            camera_data_received_ticks: ticks[1],
            transmit_ticks: ticks[2],
            precision_timestamp: precision,
            params,
        };
        let packet = encode_frame(&frame, version).unwrap();
        let parsed = parse_frame(&packet, version).unwrap();
        let expected_precision = match (version.major, version.minor) {
            (3, _) => None,
            (4, 0) => precision,
            _ => Some(precision.unwrap_or(PrecisionTimestamp { seconds: 0, fraction: 0 })),
        };
        prop_assert_eq!(parsed, Frame { precision_timestamp: expected_precision, ..frame });
    }

    #[test]
    fn server_info_round_trips(
        name in "[ -~]{0,255}",
        application_version in any::<[u8; 4]>(),
        natnet in (0u8..10, 0u8..10),
        connection in prop::option::of((any::<u64>(), any::<u16>(), any::<bool>(), any::<[u8; 4]>())),
    ) {
        let info = ServerInfo {
            application: name,
            application_version,
            natnet_version: NatNetVersion::new(natnet.0, natnet.1),
            high_res_clock_frequency: connection.map(|c| c.0),
            data_port: connection.map(|c| c.1),
            multicast: connection.map(|c| c.2),
            multicast_group: connection.map(|c| c.3),
        };
        let packet = encode_server_info(&info).unwrap();
        prop_assert_eq!(packet.len(), if connection.is_some() { 283 } else { 268 });
        prop_assert_eq!(parse_server_info(&packet).unwrap(), info);
    }

    #[test]
    fn vicon_packets_round_trip(
        frame_number in any::<u32>(),
        objects in prop::collection::vec(
            ("[a-zA-Z0-9_]{1,24}", any::<[f64; 3]>(), any::<[f64; 3]>()),
            0..10,
        ),
    ) {
        let packet = Packet {
            frame_number,
            objects: objects
                .into_iter()
                .map(|(name, position_mm, rotation)| Object { name, position_mm, rotation })
                .collect(),
        };
        let bytes = vicon::encode(&packet).unwrap();
        prop_assert_eq!(bytes.len(), 5 + 75 * packet.objects.len());
        // NaN != NaN: compare the bits.
        let parsed = vicon::parse(&bytes).unwrap();
        prop_assert_eq!(vicon::encode(&parsed).unwrap(), bytes);
        prop_assert_eq!(parsed.objects.len(), packet.objects.len());
    }
}

#[test]
fn encoders_refuse_what_the_wire_cannot_carry() {
    let mut frame = parse_frame(&shared_data("natnet41_frame.bin"), V41).unwrap();
    assert!(matches!(
        encode_frame(&frame, NatNetVersion::new(2, 9)),
        Err(Error::UnsupportedNatNet { major: 2, minor: 9 })
    ));
    frame.rigid_bodies = vec![frame.rigid_bodies[0]; 1800];
    assert!(matches!(
        encode_frame(&frame, V41),
        Err(Error::InvalidCommand {
            name: "rigid_bodies",
            ..
        })
    ));
    let info = ServerInfo {
        application: "x".repeat(256),
        application_version: [0; 4],
        natnet_version: V41,
        high_res_clock_frequency: None,
        data_port: None,
        multicast: None,
        multicast_group: None,
    };
    assert!(encode_server_info(&info).is_err());
    let object = Object {
        name: "a_name_longer_than_24_bytes".to_owned(),
        position_mm: [0.0; 3],
        rotation: [0.0; 3],
    };
    let packet = Packet {
        frame_number: 1,
        objects: vec![object],
    };
    assert!(matches!(
        vicon::encode(&packet),
        Err(Error::InvalidCommand {
            name: "object name",
            ..
        })
    ));
}

// ---------------------------------------------------------------------------------------------
// UDP

/// How long a test waits for something that should happen within milliseconds \[s\].
const PATIENCE: f64 = 3.0;

/// Polls `server` until `done` holds (or the patience runs out, returning false).
fn pump(
    server: &mut NatNetServer,
    clock: MonotonicClock,
    mut done: impl FnMut(&NatNetServer) -> bool,
) -> bool {
    let until = clock.now() + PATIENCE;
    while clock.now() < until {
        server.poll();
        if done(server) {
            return true;
        }
        std::thread::sleep(Duration::from_millis(1));
    }
    false
}

/// Waits until `cond` holds on the receiver.
fn wait_for(clock: MonotonicClock, mut cond: impl FnMut() -> bool) -> bool {
    let until = clock.now() + PATIENCE;
    while clock.now() < until {
        if cond() {
            return true;
        }
        std::thread::sleep(Duration::from_millis(1));
    }
    false
}

/// A unicast server on 127.0.0.1 (any free port).
fn unicast_server(clock: MonotonicClock) -> NatNetServer {
    let config = NatNetServerConfig {
        command_addr: SocketAddrV4::new(Ipv4Addr::LOCALHOST, 0),
        ..NatNetServerConfig::default()
    };
    NatNetServer::bind(config, clock).unwrap()
}

/// A unicast receiver of body 1 from `server`, version auto, room for 64 samples.
fn unicast_config(server: &NatNetServer, up_axis: UpAxis, keepalive_period: f64) -> MocapConfig {
    MocapConfig::NatNet(NatNetConfig {
        server: Ipv4Addr::LOCALHOST,
        interface: Ipv4Addr::LOCALHOST,
        mode: NatNetMode::Unicast,
        command_port: server.local_addr().port(),
        version: VersionSetting::Auto,
        rigid_body_id: 1,
        up_axis,
        keepalive_period,
        queue_capacity: 64,
        ..NatNetConfig::default()
    })
}

/// A frame with body 1 at `position` turned by `q`, tracked or not, and body 9 elsewhere.
fn frame(number: i32, position: [f32; 3], q: [f32; 4], tracked: bool) -> Frame {
    Frame {
        frame_number: number,
        rigid_bodies: vec![
            body(9, [5.0, 5.0, 5.0], [0.0, 0.0, 0.0, 1.0], 0.0, 1),
            body(1, position, q, 0.0002, u16::from(tracked)),
        ],
        timecode: 0,
        timecode_sub: 0,
        timestamp: f64::from(number) / 120.0,
        camera_mid_exposure_ticks: 0,
        camera_data_received_ticks: 0,
        transmit_ticks: 0,
        precision_timestamp: None,
        params: 0,
    }
}

/// A yaw of `angle` about the stream's `axis`.
fn turn(axis: usize, angle: f64) -> [f32; 4] {
    let (s, c) = (angle / 2.0).sin_cos();
    let mut q = [0.0, 0.0, 0.0, c as f32];
    q[axis] = s as f32;
    q
}

/// Receives `n` samples (or fewer, if the patience runs out).
fn take(rx: &Receiver<MocapSample>, n: usize) -> Vec<MocapSample> {
    let mut out = Vec::new();
    while out.len() < n {
        match rx.recv_timeout(Duration::from_secs_f64(PATIENCE)) {
            Ok(s) => out.push(s),
            Err(_) => break,
        }
    }
    out
}

/// Connects `config`'s receiver to `server` and waits until it has the version.
fn connect(
    server: &mut NatNetServer,
    config: impl FnOnce(&NatNetServer) -> MocapConfig,
    clock: MonotonicClock,
) -> (MocapReceiver, Receiver<MocapSample>) {
    let before = server.clients().len();
    let (receiver, rx) = MocapReceiver::start(&config(server), clock).unwrap();
    assert!(
        pump(server, clock, |s| s.clients().len() > before),
        "no NAT_CONNECT"
    );
    assert!(
        wait_for(clock, || receiver.natnet_version().is_some()),
        "no NAT_SERVERINFO: {:?}",
        receiver.counts()
    );
    (receiver, rx)
}

fn close(a: f64, b: f64) -> bool {
    (a - b).abs() < 1e-6
}

/// Unicast with `version = "auto"`: two clients (Z-up and Y-up readings of the same stream)
/// connect, learn 4.1 from NAT_SERVERINFO and get every frame with the right pose.
#[test]
fn natnet_unicast_handshake_and_poses() {
    let clock = MonotonicClock::start();
    let mut server = unicast_server(clock);
    // A keep-alive period far longer than the test, so that a slow machine cannot make the
    // receivers re-send NAT_CONNECT (after two periods without frames) before the frames come.
    let (z_up, z_rx) = connect(&mut server, |s| unicast_config(s, UpAxis::ZUp, 30.0), clock);
    let (y_up, y_rx) = connect(&mut server, |s| unicast_config(s, UpAxis::YUp, 30.0), clock);
    assert_eq!(server.clients().len(), 2);
    assert_eq!(z_up.natnet_version(), Some(V41));
    let info = z_up.server_info().unwrap();
    assert_eq!(info.application, "drift-sitl");
    assert_eq!(info.multicast, Some(false));
    assert_eq!(info.data_port, Some(server.local_addr().port()));

    // Z-up: a turn about z is a yaw; Y-up: a turn about y is, and world y = −z. Odd frames
    // turn about z, even ones about y.
    for n in 1..=20 {
        let angle = -3.0 + 0.3 * f64::from(n);
        let p = [0.1 * n as f32, 2.0, -1.5];
        assert_eq!(
            server
                .send_frame(&frame(2 * n - 1, p, turn(2, angle), true))
                .unwrap(),
            2
        );
        assert_eq!(
            server
                .send_frame(&frame(2 * n, p, turn(1, angle), true))
                .unwrap(),
            2
        );
    }
    let z = take(&z_rx, 40);
    let y = take(&y_rx, 40);
    assert_eq!((z.len(), y.len()), (40, 40), "{:?}", z_up.counts());
    for (i, (zs, ys)) in z.iter().zip(&y).enumerate() {
        let n = i32::try_from(i / 2).unwrap() + 1;
        let angle = -3.0 + 0.3 * f64::from(n);
        let x = f64::from(0.1 * n as f32);
        let number = i64::try_from(i).unwrap() + 1;
        assert_eq!((zs.frame_number, ys.frame_number), (number, number));
        assert!(close(zs.timestamp.unwrap(), number as f64 / 120.0));
        let (zp, yp) = (zs.pose.unwrap(), ys.pose.unwrap());
        assert!(close(zp.x, x) && close(zp.y, 2.0), "{zp:?}");
        assert!(close(yp.x, x) && close(yp.y, 1.5), "{yp:?}");
        if i % 2 == 0 {
            assert!((zp.yaw - angle).abs() < 1e-6, "{zp:?}");
        } else {
            assert!((yp.yaw - angle).abs() < 1e-6, "{yp:?}");
        }
        assert!(zs.received_at <= clock.now());
    }
    // The receiver counts a sample just after it hands it over: wait for the last count.
    wait_for(clock, || z_up.counts().samples == 40);
    let counts = z_up.counts();
    assert_eq!((counts.samples, counts.server_infos), (40, 1));
    assert_eq!(counts.connects_sent, 1);
    assert_eq!(
        counts.duplicates + counts.out_of_order + counts.queue_full,
        0
    );
    drop(y_up);
}

/// The receiver sends NAT_KEEPALIVE at its period, so the server keeps it past its timeout.
#[test]
fn natnet_unicast_keepalives_keep_the_client() {
    let clock = MonotonicClock::start();
    let config = NatNetServerConfig {
        command_addr: SocketAddrV4::new(Ipv4Addr::LOCALHOST, 0),
        client_timeout: 0.3,
        ..NatNetServerConfig::default()
    };
    let mut server = NatNetServer::bind(config, clock).unwrap();
    let (receiver, rx) = connect(&mut server, |s| unicast_config(s, UpAxis::ZUp, 0.05), clock);
    // Frames flow, so the client sends keep-alives (not new NAT_CONNECTs) every 50 ms; the
    // server would drop it after 0.3 s of silence.
    let until = clock.now() + 0.6;
    let mut number = 0;
    while clock.now() < until {
        server.poll();
        number += 1;
        server
            .send_frame(&frame(number, [0.0; 3], [0.0, 0.0, 0.0, 1.0], true))
            .unwrap();
        std::thread::sleep(Duration::from_millis(5));
    }
    assert!(
        server.clients()[0].keepalives >= 5,
        "{:?}",
        server.clients()
    );
    assert_eq!(server.clients().len(), 1, "{:?}", server.counts());
    assert_eq!(server.counts().expired, 0);
    assert!(server.counts().keepalives >= 5, "{:?}", server.counts());
    assert!(receiver.counts().keepalives_sent >= 5);
    assert!(!take(&rx, 1).is_empty());
    // A silent client is dropped: stop the receiver, wait past the timeout.
    receiver.stop();
    assert!(pump(&mut server, clock, |s| s.clients().is_empty()));
    assert_eq!(server.counts().expired, 1);
}

/// Duplicates, late frames, a restart, tracking loss, a missing body, NaN, garbage.
#[test]
fn natnet_order_tracking_and_garbage() {
    let clock = MonotonicClock::start();
    let mut server = unicast_server(clock);
    // A long keep-alive period: nothing but the handshake is sent during the test.
    let (receiver, rx) = connect(&mut server, |s| unicast_config(s, UpAxis::ZUp, 10.0), clock);
    let q = [0.0, 0.0, 0.0, 1.0];
    let send = |server: &mut NatNetServer, f: Frame| assert_eq!(server.send_frame(&f).unwrap(), 1);
    for n in [100, 101, 101, 99, 102] {
        send(&mut server, frame(n, [1.0, 2.0, 3.0], q, true));
    }
    // Garbage of every kind between the frames: none stops the stream.
    let good = natnet::encode_frame(&frame(103, [1.0; 3], q, true), V41).unwrap();
    let garbage: Vec<Vec<u8>> = vec![
        vec![],
        vec![7],
        good[..good.len() - 1].to_vec(),
        {
            let mut g = good.clone();
            g[20..24].copy_from_slice(&(-5i32).to_le_bytes()); // negative list size
            g
        },
        vec![0xff; 600], // message ID 0xffff: another message
        natnet::request(natnet::NAT_KEEPALIVE).to_vec(),
    ];
    for g in &garbage {
        server.send_packet(g);
    }
    send(&mut server, frame(103, [1.0, 2.0, 3.0], q, false)); // not tracked
    let mut missing = frame(104, [1.0; 3], q, true);
    missing.rigid_bodies.remove(1);
    send(&mut server, missing);
    send(&mut server, frame(105, [f32::NAN, 0.0, 0.0], q, true)); // tracked but NaN
    send(&mut server, frame(3, [4.0, 5.0, 6.0], q, true)); // restart (far back)
    let samples = take(&rx, 7);
    let numbers: Vec<i64> = samples.iter().map(|s| s.frame_number).collect();
    assert_eq!(numbers, [100, 101, 102, 103, 104, 105, 3]);
    let poses: Vec<bool> = samples.iter().map(|s| s.pose.is_some()).collect();
    assert_eq!(poses, [true, true, true, false, false, false, true]);
    let p = samples[6].pose.unwrap();
    assert!(close(p.x, 4.0) && close(p.y, 5.0) && close(p.yaw, 0.0));
    let expected = MocapCounts {
        datagrams: 1 + 5 + 6 + 4,
        samples: 7,
        no_pose: 3,
        untracked: 1,
        body_missing: 1,
        not_rotation: 1,
        duplicates: 1,
        out_of_order: 1,
        restarts: 1,
        server_infos: 1,
        other_messages: 2,
        parse_truncated: 3,
        parse_malformed: 1,
        connects_sent: 1,
        ..MocapCounts::default()
    };
    // The receiver counts a sample just after it hands it over: wait for the last count.
    wait_for(clock, || receiver.counts() == expected);
    let c = receiver.counts();
    assert_eq!(c, expected, "{c:#?}");
}

/// Orientations that are no rotation (a zero, a scaled and a NaN quaternion), one frame in
/// two, give no pose; the same rotation with its sign flipped is the same pose.
#[test]
fn natnet_rejects_quaternions_that_are_not_rotations() {
    let clock = MonotonicClock::start();
    let mut server = unicast_server(clock);
    let (receiver, rx) = connect(&mut server, |s| unicast_config(s, UpAxis::ZUp, 10.0), clock);
    let q = turn(2, 1.571);
    let flipped = q.map(|c| -c);
    let bad: [[f32; 4]; 3] = [[0.0; 4], q.map(|c| 2.0 * c), [f32::NAN, q[1], q[2], q[3]]];
    let mut sent = Vec::new();
    for (i, b) in bad.iter().enumerate() {
        let n = i32::try_from(2 * i).unwrap();
        sent.push((n, q));
        sent.push((n + 1, *b));
    }
    sent.push((6, flipped));
    for (n, o) in &sent {
        assert_eq!(
            server
                .send_frame(&frame(*n, [1.0, 2.0, 0.0], *o, true))
                .unwrap(),
            1
        );
    }
    let samples = take(&rx, sent.len());
    let poses: Vec<Option<f64>> = samples.iter().map(|s| s.pose.map(|p| p.yaw)).collect();
    assert_eq!(poses.len(), 7, "{poses:?}");
    for (i, yaw) in poses.iter().enumerate() {
        if i % 2 == 0 {
            let yaw = yaw.unwrap_or_else(|| panic!("frame {i} lost its pose: {poses:?}"));
            assert!((yaw - 1.571).abs() < 1e-6, "{poses:?}");
        } else {
            assert!(yaw.is_none(), "frame {i} is not a rotation: {poses:?}");
        }
    }
    assert_eq!(receiver.counts().no_pose, 3);
    assert_eq!(receiver.counts().not_rotation, 3);
}

/// A frame from a host that is not the server is ignored (unicast).
#[test]
fn natnet_unicast_ignores_other_hosts() {
    let clock = MonotonicClock::start();
    let mut server = unicast_server(clock);
    let (receiver, rx) = connect(&mut server, |s| unicast_config(s, UpAxis::ZUp, 1.0), clock);
    let stranger = UdpSocket::bind("127.0.0.2:0").unwrap();
    let packet =
        natnet::encode_frame(&frame(1, [0.0; 3], [0.0, 0.0, 0.0, 1.0], true), V41).unwrap();
    stranger.send_to(&packet, receiver.local_addr()).unwrap();
    assert!(wait_for(clock, || receiver.counts().foreign == 1));
    assert!(rx.try_recv().is_err());
}

/// Dropping the receiver stops its thread within about one read timeout.
#[test]
fn receiver_stops_promptly() {
    let clock = MonotonicClock::start();
    let mut server = unicast_server(clock);
    let (receiver, _rx) = connect(&mut server, |s| unicast_config(s, UpAxis::ZUp, 1.0), clock);
    assert!(receiver.is_running());
    let t0 = clock.now();
    drop(receiver);
    let took = clock.now() - t0;
    println!("receiver stopped in {:.1} ms", took * 1e3);
    assert!(took < 0.2, "{took} s");
    // And one whose channel is dropped ends by itself at the next frame.
    let (receiver, rx) = connect(&mut server, |s| unicast_config(s, UpAxis::ZUp, 1.0), clock);
    drop(rx);
    server
        .send_frame(&frame(1, [0.0; 3], [0.0, 0.0, 0.0, 1.0], true))
        .unwrap();
    assert!(wait_for(clock, || !receiver.is_running()));
}

/// A full queue drops new samples and counts them; the receiver never blocks.
#[test]
fn full_queue_drops_and_counts() {
    let clock = MonotonicClock::start();
    let mut server = unicast_server(clock);
    let mut config = unicast_config(&server, UpAxis::ZUp, 1.0);
    if let MocapConfig::NatNet(c) = &mut config {
        c.queue_capacity = 4;
    }
    let (receiver, rx) = connect(&mut server, |_| config, clock);
    for n in 1..=10 {
        server
            .send_frame(&frame(n, [0.0; 3], [0.0, 0.0, 0.0, 1.0], true))
            .unwrap();
    }
    assert!(
        wait_for(clock, || receiver.counts().queue_full == 6),
        "{:?}",
        receiver.counts()
    );
    let numbers: Vec<i64> = rx.try_iter().map(|s| s.frame_number).collect();
    assert_eq!(numbers, [1, 2, 3, 4]);
}

/// Multicast on loopback: the group is joined on 127.0.0.1 and the server sends with
/// IP_MULTICAST_IF = 127.0.0.1 and IP_MULTICAST_LOOP. Two receivers: a fixed version (no
/// commands at all) and `auto` (NAT_CONNECT for the version only).
#[test]
fn natnet_multicast_on_loopback() {
    let clock = MonotonicClock::start();
    let base = NatNetConfig {
        server: Ipv4Addr::LOCALHOST,
        interface: Ipv4Addr::LOCALHOST,
        mode: NatNetMode::Multicast,
        multicast_group: NATNET_MULTICAST_GROUP,
        data_port: 0,
        up_axis: UpAxis::ZUp,
        ..NatNetConfig::default()
    };
    let fixed = MocapConfig::NatNet(NatNetConfig {
        version: VersionSetting::Fixed(V41),
        ..base.clone()
    });
    let (fixed_rx, fixed_samples) = MocapReceiver::start(&fixed, clock).unwrap();
    let port = fixed_rx.local_addr().port();
    let config = NatNetServerConfig {
        command_addr: SocketAddrV4::new(Ipv4Addr::LOCALHOST, 0),
        multicast: Some(SocketAddrV4::new(NATNET_MULTICAST_GROUP, port)),
        interface: Ipv4Addr::LOCALHOST,
        ..NatNetServerConfig::default()
    };
    let mut server = NatNetServer::bind(config, clock).unwrap();
    // The `auto` receiver shares the data port (SO_REUSEADDR).
    let auto = MocapConfig::NatNet(NatNetConfig {
        data_port: port,
        command_port: server.local_addr().port(),
        version: VersionSetting::Auto,
        ..base
    });
    let (auto_rx, auto_samples) = MocapReceiver::start(&auto, clock).unwrap();
    assert!(pump(&mut server, clock, |s| s.counts().connects >= 1));
    assert!(wait_for(clock, || auto_rx.natnet_version() == Some(V41)));
    assert!(server.clients().is_empty(), "multicast registers nobody");
    assert_eq!(auto_rx.server_info().unwrap().multicast, Some(true));
    for n in 1..=5 {
        let f = frame(n, [1.0, 2.0, 0.0], turn(2, FRAC_PI_4), true);
        assert_eq!(server.send_frame(&f).unwrap(), 1);
    }
    for samples in [&fixed_samples, &auto_samples] {
        let got = take(samples, 5);
        let numbers: Vec<i64> = got.iter().map(|s| s.frame_number).collect();
        assert_eq!(numbers, [1, 2, 3, 4, 5]);
        let p = got[0].pose.unwrap();
        assert!(close(p.x, 1.0) && close(p.y, 2.0) && (p.yaw - FRAC_PI_4).abs() < 1e-6);
    }
    assert_eq!(fixed_rx.counts().connects_sent, 0);
}

/// Vicon: the object by name, a missing object gives `pose: None`, order and garbage.
#[test]
fn vicon_stream() {
    let clock = MonotonicClock::start();
    let config = MocapConfig::Vicon(ViconConfig {
        bind: Ipv4Addr::LOCALHOST,
        port: 0,
        object: "racecar".to_owned(),
        ..ViconConfig::default()
    });
    let (receiver, rx) = MocapReceiver::start(&config, clock).unwrap();
    let tracker = UdpSocket::bind("127.0.0.1:0").unwrap();
    let object = |name: &str, x: f64| Object {
        name: name.to_owned(),
        position_mm: [x, -250.0, 80.0],
        rotation: [0.0, 0.0, 1.2],
    };
    let send = |frame_number: u32, objects: Vec<Object>| {
        let bytes = vicon::encode(&Packet {
            frame_number,
            objects,
        })
        .unwrap();
        tracker.send_to(&bytes, receiver.local_addr()).unwrap();
    };
    send(100, vec![object("target", 0.0), object("racecar", 1234.5)]);
    send(100, vec![object("racecar", 1234.5)]); // duplicate
    send(101, vec![object("target", 0.0)]); // no car
    tracker.send_to(&[1, 2, 3], receiver.local_addr()).unwrap(); // garbage
    send(u32::MAX, vec![object("racecar", 1.0)]); // far back from 101: a restart
    send(0, vec![object("racecar", 2.0)]); // wrapped: newer
    let samples = take(&rx, 4);
    let numbers: Vec<i64> = samples.iter().map(|s| s.frame_number).collect();
    assert_eq!(numbers, [100, 101, i64::from(u32::MAX), 0]);
    let p = samples[0].pose.unwrap();
    assert!(
        close(p.x, 1.2345) && close(p.y, -0.25) && close(p.yaw, 1.2),
        "{p:?}"
    );
    assert!(samples[0].timestamp.is_none());
    assert!(samples[1].pose.is_none());
    let c = receiver.counts();
    assert_eq!(
        (c.datagrams, c.duplicates, c.parse_truncated, c.restarts),
        (6, 1, 1, 1)
    );
    assert_eq!(receiver.natnet_version(), None);
}

/// Delivery latency: server send to sample in the channel, on one clock (printed).
#[test]
fn delivery_latency() {
    let clock = MonotonicClock::start();
    let mut server = unicast_server(clock);
    let (_receiver, rx) = connect(&mut server, |s| unicast_config(s, UpAxis::ZUp, 1.0), clock);
    let mut latencies = Vec::new();
    for n in 1..=200 {
        let sent_at = clock.now();
        server
            .send_frame(&frame(n, [0.0; 3], [0.0, 0.0, 0.0, 1.0], true))
            .unwrap();
        let s = rx.recv_timeout(Duration::from_secs(1)).unwrap();
        let delivered_at = clock.now();
        latencies.push(((s.received_at - sent_at), (delivered_at - sent_at)));
        std::thread::sleep(Duration::from_micros(500));
    }
    let mut arrival: Vec<f64> = latencies.iter().map(|l| l.0 * 1e6).collect();
    let mut delivery: Vec<f64> = latencies.iter().map(|l| l.1 * 1e6).collect();
    arrival.sort_by(f64::total_cmp);
    delivery.sort_by(f64::total_cmp);
    let pct = |v: &[f64], p: usize| v[(v.len() - 1) * p / 100];
    println!(
        "NatNet unicast over loopback, 200 frames: send→arrival stamp median {:.0} µs, p99 {:.0} µs; \
         send→sample received median {:.0} µs, p99 {:.0} µs, max {:.0} µs",
        pct(&arrival, 50),
        pct(&arrival, 99),
        pct(&delivery, 50),
        pct(&delivery, 99),
        pct(&delivery, 100)
    );
    assert!(arrival.iter().all(|&l| l >= 0.0));
    // Generous: a loaded 2-core CI machine, debug-ish build.
    assert!(pct(&delivery, 50) < 5_000.0);
}
