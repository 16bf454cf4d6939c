//! VESC framing and commands: protocols.md §1.12 byte-exact, `getvalues_reply.bin`, CRC
//! vectors, and property tests of the streaming decoder.

use drift_hw::vesc::packet::MAX_FRAME_LEN;
use drift_hw::vesc::{
    Command, Decoder, Dialect, ImuData, Reply, Values, ValuesLayout, ValuesStatus, crc16, encode,
};
use proptest::prelude::*;

use crate::{hex, shared_data};

/// protocols.md §1.12: (command, payload, full frame).
fn examples() -> Vec<(Command, &'static str, &'static str)> {
    vec![
        (Command::FwVersion, "00", "02 01 00 00 00 03"),
        (Command::GetValues, "04", "02 01 04 40 84 03"),
        (Command::Alive, "1E", "02 01 1E F3 FF 03"),
        (
            Command::SetRpm { speed_erpm: 10000 },
            "08 00 00 27 10",
            "02 05 08 00 00 27 10 8F 6D 03",
        ),
        (
            Command::SetRpm { speed_erpm: -4614 },
            "08 FF FF ED FA",
            "02 05 08 FF FF ED FA AE 56 03",
        ),
        (
            Command::SetServoPos { position: 0.5304 },
            "0C 02 12",
            "02 03 0C 02 12 21 70 03",
        ),
        (
            Command::SetServoPos { position: 0.5 },
            "0C 01 F4",
            "02 03 0C 01 F4 E9 CB 03",
        ),
        (
            Command::SetCurrent { current: 5.0 },
            "06 00 00 13 88",
            "02 05 06 00 00 13 88 8B 25 03",
        ),
        (
            Command::SetCurrentBrake { current: 10.0 },
            "07 00 00 27 10",
            "02 05 07 00 00 27 10 EA 94 03",
        ),
        (
            Command::SetDuty { duty: 0.10 },
            "05 00 00 27 10",
            "02 05 05 00 00 27 10 AE 17 03",
        ),
        (
            Command::GetImuData { mask: 0xFFFF },
            "41 FF FF",
            "02 03 41 FF FF 37 92 03",
        ),
    ]
}

#[test]
fn example_packets_encode_byte_exact() {
    let d = Dialect::default();
    for (command, payload, frame) in examples() {
        assert_eq!(
            command.encode_payload(&d).unwrap(),
            hex(payload),
            "{command:?}"
        );
        assert_eq!(command.encode_frame(&d).unwrap(), hex(frame), "{command:?}");
        assert_eq!(encode(&hex(payload)).unwrap(), hex(frame), "{command:?}");
    }
}

#[test]
fn example_packets_decode_to_their_payloads() {
    let mut stream = Vec::new();
    let mut expected = Vec::new();
    for (_, payload, frame) in examples() {
        stream.extend(hex(frame));
        expected.push(hex(payload));
    }
    let mut d = Decoder::new();
    assert_eq!(d.push(&stream), expected);
    assert_eq!(d.buffered(), 0);
    assert_eq!(d.stats().frames, 11);
    assert_eq!(d.stats().skipped_bytes, 0);
}

#[test]
fn crc_vectors() {
    assert_eq!(crc16(b"123456789"), 0x31C3);
    // For a one-byte payload b the CRC is the table entry b.
    assert_eq!(crc16(&[0x04]), 0x4084);
    assert_eq!(crc16(&[0x1E]), 0xF3FF);
    assert_eq!(crc16(&[0x00]), 0x0000);
    assert_eq!(crc16(&hex("08 00 00 27 10")), 0x8F6D);
    let golden = shared_data("getvalues_reply.bin");
    assert_eq!(crc16(&golden[2..76]), 0xE83D);
}

/// `getvalues_reply.bin`: the synthetic current-firmware reply of protocols.md §1.12.
#[test]
fn golden_getvalues_reply() {
    let frame = shared_data("getvalues_reply.bin");
    assert_eq!(frame.len(), 79);
    let payloads = Decoder::new().push(&frame);
    assert_eq!(payloads.len(), 1);
    let payload = &payloads[0];
    assert_eq!(payload.len(), 74);
    assert_eq!(encode(payload).unwrap(), frame, "re-encodes byte-exact");

    let Reply::Values(v) = Reply::decode(payload, &Dialect::default()).unwrap() else {
        panic!("not a GET_VALUES reply");
    };
    let close = |a: f64, b: f64| (a - b).abs() < 1e-9;
    assert!(close(v.temp_fet_degc, 35.2));
    assert!(close(v.temp_motor_degc.unwrap(), 41.7));
    assert!(close(v.current_motor, 12.34));
    assert!(close(v.current_in, 3.21));
    assert!(close(v.current_d.unwrap(), -0.50));
    assert!(close(v.current_q.unwrap(), 12.00));
    assert!(close(v.duty, 0.253));
    assert_eq!(v.speed_erpm, 12345);
    assert!(close(v.voltage_in, 16.4));
    assert!(close(v.charge_drawn_ah, 0.1234));
    assert!(close(v.charge_regen_ah, 0.0011));
    assert!(close(v.energy_drawn_wh, 2.0));
    assert!(close(v.energy_regen_wh, 0.01));
    assert_eq!(v.tachometer, 123_456);
    assert_eq!(v.tachometer_abs, 234_567);
    assert_eq!(v.fault_code, 0);
    assert!(close(v.position_deg.unwrap(), 123.456_789));
    assert_eq!(v.controller_id, Some(7));
    let mos = v.temp_mos_degc.unwrap();
    assert!(close(mos[0], 35.0) && close(mos[1], 35.5) && close(mos[2], 36.0));
    assert!(close(v.voltage_d.unwrap(), -0.123));
    assert!(close(v.voltage_q.unwrap(), 4.567));
    assert_eq!(
        v.status,
        Some(ValuesStatus {
            timeout_active: false,
            kill_switch_active: false
        })
    );
    assert_eq!(v.temp_pcb_degc, None);
}

/// Older FW 3.x/5.x replies are prefixes of the current one: each tail field appears only
/// when all its bytes are there.
#[test]
fn getvalues_short_tails() {
    let frame = shared_data("getvalues_reply.bin");
    let full = &frame[2..76];
    let decode = |len: usize| Values::decode(&full[..len], ValuesLayout::Fw3);
    for len in 0..54 {
        assert!(decode(len).is_err(), "{len} bytes");
    }
    let base = decode(54).unwrap();
    assert_eq!(base.speed_erpm, 12345);
    assert_eq!((base.position_deg, base.controller_id), (None, None));
    // 3.34 .. 3.47: 59 bytes.
    let v = decode(59).unwrap();
    assert!(v.position_deg.is_some() && v.controller_id == Some(7) && v.temp_mos_degc.is_none());
    // A partial field is ignored.
    assert_eq!(decode(62).unwrap().temp_mos_degc, None);
    // 3.48 .. 5.02: 73 bytes, no status.
    let v = decode(73).unwrap();
    assert!(v.voltage_q.is_some() && v.status.is_none());
    // Bytes after the last known field are ignored.
    let mut longer = full.to_vec();
    longer.extend([0xAA; 9]);
    assert_eq!(
        Values::decode(&longer, ValuesLayout::Fw3).unwrap(),
        decode(74).unwrap()
    );
    // A reply of another command is refused.
    assert!(Values::decode(&[5, 0, 0], ValuesLayout::Fw3).is_err());
}

#[test]
fn imu_reply_all_fields() {
    let mut p = vec![65, 0xFF, 0xFF];
    for i in 0..16u8 {
        p.extend((f32::from(i) * 0.5 - 1.0).to_bits().to_be_bytes());
    }
    p.push(3);
    let Reply::Imu(imu) = Reply::decode(&p, &Dialect::default()).unwrap() else {
        panic!("not an IMU reply");
    };
    assert_eq!(imu.mask, ImuData::ALL);
    assert_eq!(imu.attitude, [Some(-1.0), Some(-0.5), Some(0.0)]);
    assert_eq!(imu.gyro_dps, [Some(2.0), Some(2.5), Some(3.0)]);
    assert_eq!(imu.quaternion[0], Some(5.0));
    assert_eq!(imu.controller_id, Some(3));
    assert!((imu.yaw_rate().unwrap() - 3f64.to_radians()).abs() < 1e-12);
}

/// Frames whose payloads contain the protocol's own start and stop bytes still decode.
#[test]
fn payloads_with_framing_bytes() {
    let payloads = [vec![2, 2, 3, 3], vec![3; 300], vec![2; 255], vec![0x03]];
    let mut stream = Vec::new();
    for p in &payloads {
        stream.extend(encode(p).unwrap());
    }
    assert_eq!(Decoder::new().push(&stream), payloads);
}

fn payload() -> impl Strategy<Value = Vec<u8>> {
    prop_oneof![
        8 => prop::collection::vec(any::<u8>(), 1..=16),
        1 => prop::collection::vec(any::<u8>(), 1..=512),
    ]
}

/// Feeds `stream` in chunks of the given sizes (cycled), then flushes.
fn decode_chunked(stream: &[u8], chunks: &[usize]) -> (Vec<Vec<u8>>, Decoder) {
    let mut d = Decoder::new();
    let mut out = Vec::new();
    let mut rest = stream;
    let mut sizes = chunks.iter().cycle();
    while !rest.is_empty() {
        let n = (*sizes.next().unwrap()).clamp(1, rest.len());
        let (now, later) = rest.split_at(n);
        out.extend(d.push(now));
        assert!(d.buffered() <= MAX_FRAME_LEN);
        rest = later;
    }
    out.extend(d.flush());
    (out, d)
}

proptest! {
    #[test]
    fn frames_with_garbage_between_decode_exactly(
        items in prop::collection::vec(
            (prop::collection::vec(any::<u8>(), 0..40), payload()), 1..8),
        tail in prop::collection::vec(any::<u8>(), 0..40),
        chunks in prop::collection::vec(1usize..64, 1..5),
    ) {
        let mut stream = Vec::new();
        for (garbage, p) in &items {
            stream.extend(garbage);
            stream.extend(encode(p).unwrap());
        }
        stream.extend(&tail);
        let expected: Vec<Vec<u8>> = items.iter().map(|(_, p)| p.clone()).collect();
        let (got, d) = decode_chunked(&stream, &chunks);
        prop_assert_eq!(got, expected);
        prop_assert_eq!(d.buffered(), 0);
    }

    #[test]
    fn a_corrupted_frame_loses_only_itself(
        payloads in prop::collection::vec(payload(), 2..8),
        victim in any::<prop::sample::Index>(),
        at in any::<prop::sample::Index>(),
        flip in 1u8..=255,
        chunks in prop::collection::vec(1usize..64, 1..5),
    ) {
        let k = victim.index(payloads.len());
        let mut stream = Vec::new();
        for (i, p) in payloads.iter().enumerate() {
            let mut frame = encode(p).unwrap();
            if i == k {
                let j = at.index(frame.len());
                frame[j] ^= flip;
            }
            stream.extend(frame);
        }
        let mut expected = payloads.clone();
        expected.remove(k);
        let (got, _) = decode_chunked(&stream, &chunks);
        prop_assert_eq!(got, expected);
    }

    #[test]
    fn arbitrary_bytes_never_panic_and_yield_only_real_frames(
        bytes in prop::collection::vec(any::<u8>(), 0..2000),
        chunks in prop::collection::vec(1usize..600, 1..5),
    ) {
        let (got, d) = decode_chunked(&bytes, &chunks);
        prop_assert_eq!(d.buffered(), 0);
        for p in got {
            let frame = encode(&p).unwrap();
            prop_assert!(bytes.windows(frame.len()).any(|w| w == frame.as_slice()));
            // Any payload decodes or errors, never panics, in every dialect.
            for dialect in [Dialect::default(), Dialect::for_firmware(2, 18).unwrap()] {
                let _ = Reply::decode(&p, &dialect);
            }
        }
    }

    #[test]
    fn arbitrary_payloads_never_panic(p in prop::collection::vec(any::<u8>(), 0..100)) {
        for dialect in [Dialect::default(), Dialect::for_firmware(3, 6).unwrap(), Dialect::for_firmware(2, 18).unwrap()] {
            let _ = Reply::decode(&p, &dialect);
        }
        let _ = drift_hw::vesc::FwVersion::decode(&p);
        let _ = ImuData::decode(&p);
        let _ = Values::decode(&p, ValuesLayout::Fw2);
        let _ = Values::decode(&p, ValuesLayout::Fw3);
    }

    #[test]
    fn setters_round_trip_through_the_frame(
        erpm in any::<i32>(),
        current in -2000.0f64..2000.0,
        servo in 0.0f64..=1.0,
    ) {
        let d = Dialect::default();
        let mut stream = Vec::new();
        for c in [
            Command::SetRpm { speed_erpm: erpm },
            Command::SetCurrent { current },
            Command::SetServoPos { position: servo },
        ] {
            stream.extend(c.encode_frame(&d).unwrap());
        }
        let got = Decoder::new().push(&stream);
        prop_assert_eq!(got.len(), 3);
        prop_assert_eq!(i32::from_be_bytes(got[0][1..5].try_into().unwrap()), erpm);
        let amps = f64::from(i32::from_be_bytes(got[1][1..5].try_into().unwrap())) / 1000.0;
        prop_assert!((amps - current).abs() <= 0.0005 + 1e-9);
        let pos = f64::from(i16::from_be_bytes(got[2][1..3].try_into().unwrap())) / 1000.0;
        prop_assert!((pos - servo).abs() <= 0.0005 + 1e-9);
    }
}
