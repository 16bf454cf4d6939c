//! Vicon Tracker UDP object stream: the example of protocols.md §2.6.

use drift_hw::mocap::UpAxis;
use drift_hw::mocap::vicon::{self, parse};
use proptest::prelude::*;

use crate::hex;

/// The example's RotZ, 1.5708 (the bytes a7 e8 48 2e ff 21 f9 3f).
const ROT_Z: f64 = f64::from_bits(0x3ff9_21ff_2e48_e8a7);

/// The 80-byte example: frame 987654, one object "racecar" at (1234.5, −250, 80.25) mm,
/// rotation (0.01, −0.02, 1.5708) rad. The bytes elided in protocols.md are the doubles'
/// little-endian encodings.
fn example() -> Vec<u8> {
    let mut p = hex("06 12 0f 00 01 00 48 00");
    let mut name = [0u8; 24];
    name[..7].copy_from_slice(b"racecar");
    p.extend(name);
    p.extend(hex(
        "00 00 00 00 00 4a 93 40  00 00 00 00 00 40 6f c0  00 00 00 00 00 10 54 40
         7b 14 ae 47 e1 7a 84 3f  7b 14 ae 47 e1 7a 94 bf  a7 e8 48 2e ff 21 f9 3f",
    ));
    p
}

#[test]
fn doc_example() {
    let packet = example();
    assert_eq!(packet.len(), 80);
    let p = parse(&packet).unwrap();
    assert_eq!(p.frame_number, 987_654);
    assert_eq!(p.objects.len(), 1);
    let o = p.object("racecar").unwrap();
    assert_eq!(o.position_mm, [1234.5, -250.0, 80.25]);
    assert_eq!(o.rotation, [0.01, -0.02, ROT_Z]);
    let pose = o.pose(UpAxis::ZUp).unwrap();
    assert!((pose.x - 1.2345).abs() < 1e-12 && (pose.y + 0.25).abs() < 1e-12);
    // Roll and pitch of 0.01/−0.02 rad barely move the heading off RotZ.
    assert!((pose.yaw - ROT_Z).abs() < 1e-3, "{}", pose.yaw);
}

#[test]
fn unknown_items_are_skipped_and_bad_objects_refused() {
    let obj = example()[5..].to_vec();
    let mut p = hex("01 00 00 00 03");
    p.extend(hex("07 04 00 de ad be ef")); // an unknown 4-byte item
    p.extend(&obj);
    let mut second = obj.clone();
    second[3..10].copy_from_slice(b"target\0");
    p.extend(second);
    p.extend([0; 16]); // padding
    let packet = parse(&p).unwrap();
    assert_eq!(packet.objects.len(), 2);
    assert_eq!(packet.objects[1].name, "target");
    // An object item of the wrong size.
    let mut bad = example();
    bad[6] = 0x40;
    assert!(parse(&bad).is_err());
    // Truncations.
    let good = example();
    for n in 0..good.len() {
        assert!(parse(&good[..n]).is_err(), "cut at {n}");
    }
    assert_eq!(vicon::DEFAULT_PORT, 51001);
}

proptest! {
    #[test]
    fn arbitrary_bytes_never_panic(bytes in prop::collection::vec(any::<u8>(), 0..300)) {
        let _ = parse(&bytes);
    }
}
