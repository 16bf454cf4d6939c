//! NatNet frames: `natnet41_frame.bin`, hand-built 3.1 / 4.0 / 4.1 frames, truncation, and
//! arbitrary bytes.

use drift_hw::Error;
use drift_hw::mocap::natnet::{self, NatNetVersion, PrecisionTimestamp, parse_frame};
use drift_hw::mocap::{Quaternion, UpAxis};
use proptest::prelude::*;
use std::f64::consts::{FRAC_1_SQRT_2, FRAC_PI_2, FRAC_PI_4};

use crate::shared_data;

/// A rigid body to put in a built frame: id, position, quaternion (x, y, z, w), error, params.
type Body = (i32, [f32; 3], [f32; 4], f32, i16);

/// sin(π/8) as the golden file has it (one ulp above the nearest f32 to 0.3826834).
const SIN_PI_8: f32 = f32::from_bits(0x3ec3_ef15);

/// The two rigid bodies of `natnet41_frame.bin`.
const GOLDEN_BODIES: [Body; 2] = [
    (
        1,
        [1.0, 0.25, -2.5],
        [0.0, 0.0, SIN_PI_8, 0.923_879_5],
        0.0005,
        1,
    ),
    (
        7,
        [-0.5, 0.1, 0.75],
        [0.0, 0.707_106_77, 0.0, 0.707_106_77],
        0.0012,
        0,
    ),
];

/// What else goes into a built frame.
#[derive(Clone, Copy)]
struct Extras {
    /// Fill every list other than rigid bodies with content to be skipped.
    clutter: bool,
    /// Write the 4.1 precision timestamps (for 4.0: the Python sample's reading).
    precision: bool,
    frame_params: i16,
}

/// Writes a list: count, then (≥ 4.1) the byte size, then the items.
fn list(out: &mut Vec<u8>, sized: bool, count: i32, items: &[u8]) {
    out.extend(count.to_le_bytes());
    if sized {
        out.extend(i32::try_from(items.len()).unwrap().to_le_bytes());
    }
    out.extend(items);
}

fn body_bytes(b: &Body) -> Vec<u8> {
    let mut v = b.0.to_le_bytes().to_vec();
    for x in b.1.iter().chain(&b.2).chain([&b.3]) {
        v.extend(x.to_le_bytes());
    }
    v.extend(b.4.to_le_bytes());
    v
}

/// Builds a NAT_FRAMEOFDATA packet the way Motive lays it out for `version` (≥ 3.0).
fn build(version: NatNetVersion, bodies: &[Body], x: Extras) -> Vec<u8> {
    let sized = version.has_list_sizes();
    let f32s = |vals: &[f32]| {
        vals.iter()
            .flat_map(|v| v.to_le_bytes())
            .collect::<Vec<u8>>()
    };
    let mut d = 1234i32.to_le_bytes().to_vec();
    // Marker sets: one named set with 3 markers.
    if x.clutter {
        let mut set = b"car\0".to_vec();
        set.extend(3i32.to_le_bytes());
        set.extend(f32s(&[0.1; 9]));
        list(&mut d, sized, 1, &set);
    } else {
        list(&mut d, sized, 0, &[]);
    }
    // Legacy markers: 2.
    if x.clutter {
        list(&mut d, sized, 2, &f32s(&[0.2; 6]));
    } else {
        list(&mut d, sized, 0, &[]);
    }
    let rb: Vec<u8> = bodies.iter().flat_map(body_bytes).collect();
    list(&mut d, sized, i32::try_from(bodies.len()).unwrap(), &rb);
    // Skeletons: one with one rigid body.
    if x.clutter {
        let mut s = 9i32.to_le_bytes().to_vec();
        s.extend(1i32.to_le_bytes());
        s.extend(body_bytes(&(42, [9.0; 3], [0.0, 0.0, 0.0, 1.0], 0.0, 1)));
        list(&mut d, sized, 1, &s);
    } else {
        list(&mut d, sized, 0, &[]);
    }
    // Assets (≥ 4.1): one asset with one rigid body and one marker.
    if sized {
        if x.clutter {
            let mut a = 5i32.to_le_bytes().to_vec();
            a.extend(1i32.to_le_bytes());
            a.extend(3i32.to_le_bytes());
            a.extend(f32s(&[0.0; 8]));
            a.extend(0i16.to_le_bytes());
            a.extend(1i32.to_le_bytes());
            a.extend(4i32.to_le_bytes());
            a.extend(f32s(&[0.0; 4]));
            a.extend(0i16.to_le_bytes());
            a.extend(f32s(&[0.0]));
            list(&mut d, sized, 1, &a);
        } else {
            list(&mut d, sized, 0, &[]);
        }
    }
    // Labeled markers: 3 × (id, 3 f32, size, i16 params, residual).
    if x.clutter {
        let mut m = Vec::new();
        for i in 0..3i32 {
            m.extend(i.to_le_bytes());
            m.extend(f32s(&[0.3; 4]));
            m.extend(0i16.to_le_bytes());
            m.extend(f32s(&[0.0]));
        }
        list(&mut d, sized, 3, &m);
    } else {
        list(&mut d, sized, 0, &[]);
    }
    // Force plates and devices: one each with 2 channels of 3 samples.
    for _ in 0..2 {
        if x.clutter {
            let mut p = 11i32.to_le_bytes().to_vec();
            p.extend(2i32.to_le_bytes());
            for _ in 0..2 {
                p.extend(3i32.to_le_bytes());
                p.extend(f32s(&[1.0; 3]));
            }
            list(&mut d, sized, 1, &p);
        } else {
            list(&mut d, sized, 0, &[]);
        }
    }
    // Suffix.
    d.extend(0u32.to_le_bytes());
    d.extend(0u32.to_le_bytes());
    d.extend(12.345_678f64.to_le_bytes());
    for t in [1000u64, 2000, 3000] {
        d.extend(t.to_le_bytes());
    }
    if x.precision {
        d.extend(0u32.to_le_bytes());
        d.extend(0u32.to_le_bytes());
    }
    d.extend(x.frame_params.to_le_bytes());
    let mut p = natnet::NAT_FRAMEOFDATA.to_le_bytes().to_vec();
    p.extend(u16::try_from(d.len()).unwrap().to_le_bytes());
    p.extend(d);
    p
}

const V31: NatNetVersion = NatNetVersion::new(3, 1);
const V40: NatNetVersion = NatNetVersion::new(4, 0);
const V41: NatNetVersion = NatNetVersion::new(4, 1);

fn plain(precision: bool) -> Extras {
    Extras {
        clutter: false,
        precision,
        frame_params: 0,
    }
}

fn assert_golden_bodies(frame: &natnet::Frame) {
    assert_eq!(frame.frame_number, 1234);
    assert_eq!(frame.rigid_bodies.len(), 2);
    let a = frame.rigid_body(1).unwrap();
    assert_eq!(a.position, [1.0, 0.25, -2.5]);
    let q = a.orientation;
    assert!(q.x == 0.0 && q.y == 0.0);
    assert!((q.z - 0.382_68).abs() < 1e-5 && (q.w - 0.923_88).abs() < 1e-5);
    assert!((a.mean_error - 0.0005).abs() < 1e-9);
    assert!(a.tracking_valid);
    let b = frame.rigid_body(7).unwrap();
    assert_eq!(
        b.position,
        [-0.5, f64::from(0.1f32), 0.75],
        "{:?}",
        b.position
    );
    assert!(
        (b.orientation.y - FRAC_1_SQRT_2).abs() < 1e-6
            && (b.orientation.w - FRAC_1_SQRT_2).abs() < 1e-6
    );
    assert!((b.mean_error - 0.0012).abs() < 1e-9);
    assert!(!b.tracking_valid);
    assert!((frame.timestamp - 12.345_678).abs() < 1e-12);
    assert_eq!(
        (
            frame.camera_mid_exposure_ticks,
            frame.camera_data_received_ticks,
            frame.transmit_ticks
        ),
        (1000, 2000, 3000)
    );
}

/// `natnet41_frame.bin`: the 198-byte 4.1 frame of protocols.md §2.5 (ids 1 valid, 7 not).
#[test]
fn golden_natnet41_frame() {
    let packet = shared_data("natnet41_frame.bin");
    assert_eq!(packet.len(), 198);
    let frame = parse_frame(&packet, V41).unwrap();
    assert_golden_bodies(&frame);
    assert_eq!(frame.timecode, 0);
    assert_eq!(
        frame.precision_timestamp,
        Some(PrecisionTimestamp {
            seconds: 0,
            fraction: 0
        })
    );
    assert_eq!(frame.params, 0);
    assert!(!frame.tracked_models_changed() && !frame.is_recording());
    // The builder reproduces it byte for byte.
    assert_eq!(build(V41, &GOLDEN_BODIES, plain(true)), packet);

    // World-frame poses. Y-up (Motive's default): body 1's quaternion turns about the
    // horizontal z axis (a pitch), so its heading stays 0; body 7 is not tracked.
    let a = frame.rigid_body(1).unwrap();
    let p = a.pose(UpAxis::YUp).unwrap();
    assert!((p.x - 1.0).abs() < 1e-12 && (p.y - 2.5).abs() < 1e-12 && p.yaw.abs() < 1e-6);
    // Z-up: the same quaternion is a 45° yaw.
    let p = a.pose(UpAxis::ZUp).unwrap();
    assert!((p.y - 0.25).abs() < 1e-12 && (p.yaw - FRAC_PI_4).abs() < 1e-6);
    let b = frame.rigid_body(7).unwrap();
    assert_eq!(b.pose(UpAxis::YUp), None);
    // Were it tracked: 90° about the Y (up) axis.
    let tracked = natnet::RigidBody {
        tracking_valid: true,
        ..*b
    };
    let p = tracked.pose(UpAxis::YUp).unwrap();
    assert!((p.x + 0.5).abs() < 1e-12 && (p.y + 0.75).abs() < 1e-12);
    assert!((p.yaw - FRAC_PI_2).abs() < 1e-6);
}

/// The 4.1 example frame of protocols.md §2.5 (156 bytes, one body, frame params 0x02,
/// non-zero precision stamps).
#[test]
fn doc_example_41_frame() {
    let mut packet = build(
        V41,
        &GOLDEN_BODIES[..1],
        Extras {
            clutter: false,
            precision: true,
            frame_params: 0x02,
        },
    );
    let n = packet.len();
    packet[n - 10..n - 2].copy_from_slice(&[0x44, 0x33, 0x22, 0x11, 0x88, 0x77, 0x66, 0x55]);
    assert_eq!(n, 160);
    assert_eq!(&packet[..4], &[0x07, 0x00, 0x9c, 0x00]);
    let frame = parse_frame(&packet, V41).unwrap();
    assert_eq!(frame.rigid_bodies.len(), 1);
    assert!(frame.tracked_models_changed());
    assert_eq!(
        frame.precision_timestamp,
        Some(PrecisionTimestamp {
            seconds: 0x1122_3344,
            fraction: 0x5566_7788
        })
    );
}

#[test]
fn hand_built_31_frame_with_every_block() {
    let extras = Extras {
        clutter: true,
        precision: false,
        frame_params: 0x01,
    };
    let packet = build(V31, &GOLDEN_BODIES, extras);
    let frame = parse_frame(&packet, V31).unwrap();
    assert_golden_bodies(&frame);
    assert_eq!(frame.precision_timestamp, None);
    assert!(frame.is_recording());
    // Skeleton bodies are not the frame's rigid bodies.
    assert!(frame.rigid_body(42).is_none());
    // The same without clutter: 154 bytes, the size protocols.md's 3.1 cross-check used.
    let bare = build(V31, &GOLDEN_BODIES, plain(false));
    assert_eq!(bare.len(), 154);
    assert_golden_bodies(&parse_frame(&bare, V31).unwrap());
}

/// NatNet 4.0: with and without the precision stamps (the C++ and Python samples disagree);
/// the byte count decides.
#[test]
fn natnet_40_both_readings() {
    for clutter in [false, true] {
        for precision in [false, true] {
            let x = Extras {
                clutter,
                precision,
                frame_params: 0x02,
            };
            let frame = parse_frame(&build(V40, &GOLDEN_BODIES, x), V40).unwrap();
            assert_golden_bodies(&frame);
            assert_eq!(frame.precision_timestamp.is_some(), precision);
            assert!(frame.tracked_models_changed());
        }
    }
}

#[test]
fn hand_built_41_frame_with_every_block() {
    let x = Extras {
        clutter: true,
        precision: true,
        frame_params: 0,
    };
    assert_golden_bodies(&parse_frame(&build(V41, &GOLDEN_BODIES, x), V41).unwrap());
}

/// Every truncation is an error naming the block, with the header's byte count kept (the
/// datagram was cut) or fixed up (the server wrote a short frame).
#[test]
fn truncated_frames_are_errors() {
    let golden = shared_data("natnet41_frame.bin");
    let frames = [
        (V41, golden),
        (
            V31,
            build(
                V31,
                &GOLDEN_BODIES,
                Extras {
                    clutter: true,
                    precision: false,
                    frame_params: 0,
                },
            ),
        ),
        (V40, build(V40, &GOLDEN_BODIES, plain(true))),
    ];
    for (version, packet) in frames {
        for n in 0..packet.len() {
            let cut = &packet[..n];
            assert!(parse_frame(cut, version).is_err(), "{version} cut at {n}");
            if n >= 4 {
                let mut fixed = cut.to_vec();
                fixed[2..4].copy_from_slice(&u16::try_from(n - 4).unwrap().to_le_bytes());
                let result = parse_frame(&fixed, version);
                if version == V40 && n == packet.len() - 8 {
                    // A 4.0 frame cut inside its precision stamps leaves 2 bytes after the
                    // hi-res stamps: by byte count, a 4.0 frame without them.
                    assert!(result.is_ok());
                    continue;
                }
                let err = result.unwrap_err();
                assert!(
                    matches!(err, Error::Truncated { .. } | Error::Malformed { .. }),
                    "{version} cut at {n}: {err}"
                );
            }
        }
    }
}

#[test]
fn errors_name_the_problem() {
    let mut packet = build(V31, &GOLDEN_BODIES, plain(false));
    // Rigid-body count (offset 4 + 4 + 4 + 4) made negative.
    packet[16..20].copy_from_slice(&(-1i32).to_le_bytes());
    let err = parse_frame(&packet, V31).unwrap_err();
    assert!(
        matches!(
            err,
            Error::Malformed {
                what: "rigid bodies",
                offset: 16,
                ..
            }
        ),
        "{err}"
    );
    // A 4.1 rigid-body list size that disagrees with its count.
    let mut packet = shared_data("natnet41_frame.bin");
    packet[28..32].copy_from_slice(&40i32.to_le_bytes());
    let err = parse_frame(&packet, V41).unwrap_err();
    assert!(
        matches!(
            err,
            Error::Malformed {
                what: "rigid bodies",
                ..
            }
        ),
        "{err}"
    );
    // A suffix that is neither 2 nor 10 bytes.
    let mut packet = build(V31, &GOLDEN_BODIES, plain(false));
    packet.extend([0, 0]);
    let n = u16::try_from(packet.len() - 4).unwrap();
    packet[2..4].copy_from_slice(&n.to_le_bytes());
    let err = parse_frame(&packet, V31).unwrap_err();
    assert!(
        matches!(
            err,
            Error::Malformed {
                what: "frame suffix",
                ..
            }
        ),
        "{err}"
    );
}

#[test]
fn quaternion_helpers_agree() {
    let q = Quaternion::from_euler_xyz(0.0, 0.0, 0.5);
    assert!((q.z - 0.25f64.sin()).abs() < 1e-15 && (q.w - 0.25f64.cos()).abs() < 1e-15);
}

proptest! {
    #[test]
    fn arbitrary_bytes_never_panic(
        bytes in prop::collection::vec(any::<u8>(), 0..400),
        major in 0u8..6,
        minor in 0u8..3,
    ) {
        let _ = parse_frame(&bytes, NatNetVersion::new(major, minor));
        let _ = natnet::parse_server_info(&bytes);
        // The same bytes behind a valid frame header.
        let mut packet = vec![7, 0];
        packet.extend(u16::try_from(bytes.len()).unwrap().to_le_bytes());
        packet.extend(&bytes);
        let _ = parse_frame(&packet, NatNetVersion::new(major, minor));
    }

    #[test]
    fn corrupted_frames_never_panic(
        flips in prop::collection::vec((any::<prop::sample::Index>(), any::<u8>()), 1..6),
        clutter in any::<bool>(),
        which in 0usize..3,
    ) {
        let version = [V31, V40, V41][which];
        let x = Extras { clutter, precision: which == 2, frame_params: 0 };
        let mut packet = build(version, &GOLDEN_BODIES, x);
        for (i, b) in flips {
            let n = packet.len();
            packet[i.index(n)] = b;
        }
        let _ = parse_frame(&packet, version);
    }
}

/// The suffix length each version allows: 3.x exactly `params`, 4.1 exactly precision stamps
/// and `params`, 4.0 either.
#[test]
fn suffix_length_by_version() {
    let with = build(V41, &GOLDEN_BODIES, plain(true));
    let without = build(V41, &GOLDEN_BODIES, plain(false));
    assert!(parse_frame(&with, V41).is_ok());
    assert!(matches!(
        parse_frame(&without, V41),
        Err(Error::Malformed {
            what: "frame suffix",
            ..
        })
    ));
    let with = build(V31, &GOLDEN_BODIES, plain(true));
    assert!(matches!(
        parse_frame(&with, V31),
        Err(Error::Malformed {
            what: "frame suffix",
            ..
        })
    ));
    // A 4.1 frame read as 3.1 (the version misconfigured) is refused, not misread.
    assert!(parse_frame(&shared_data("natnet41_frame.bin"), V31).is_err());
}
