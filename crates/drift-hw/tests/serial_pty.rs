//! The serial transport against a fake VESC on a real pseudo-terminal: handshake, setpoints,
//! telemetry, raw mode, corruption, the command timeout, hang-up detection, round-trip latency;
//! the loop watchdog; and the reply encoders against the golden GET_VALUES frame.

use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::{Arc, Mutex, MutexGuard};
use std::thread::JoinHandle;
use std::time::Duration;

use drift_hw::clock::MonotonicClock;
use drift_hw::fake_vesc::{CommandKind, FakeVesc, FakeVescConfig, MotorCommand, PtyVesc};
use drift_hw::onboard::watchdog::Watchdog;
use drift_hw::serial::{DEFAULT_BAUD, VescSerial, is_disconnect};
use drift_hw::vesc::{Command, Decoder, Dialect, ImuData, Reply, Values, ValuesLayout, encode};

use crate::shared_data;

/// The timing tests should not compete with each other or with the real-time end-to-end rigs
/// on a 2-core machine: one of them at a time.
static PTY_LOCK: Mutex<()> = Mutex::new(());

pub(crate) fn pty_lock() -> MutexGuard<'static, ()> {
    PTY_LOCK
        .lock()
        .unwrap_or_else(std::sync::PoisonError::into_inner)
}

/// A [`PtyVesc`] polled every 100 µs by a thread, on the shared monotonic clock.
struct Served {
    pty: Arc<Mutex<Option<PtyVesc>>>,
    stop: Arc<AtomicBool>,
    thread: Option<JoinHandle<()>>,
    clock: MonotonicClock,
    device: String,
}

impl Served {
    fn start(config: FakeVescConfig) -> Self {
        let pty = PtyVesc::new(FakeVesc::new(config).unwrap()).unwrap();
        let device = pty.device().to_owned();
        let pty = Arc::new(Mutex::new(Some(pty)));
        let stop = Arc::new(AtomicBool::new(false));
        let clock = MonotonicClock::start();
        let thread = {
            let (pty, stop) = (Arc::clone(&pty), Arc::clone(&stop));
            std::thread::spawn(move || {
                while !stop.load(Ordering::Relaxed) {
                    if let Some(p) = pty.lock().unwrap().as_mut() {
                        p.poll(clock.now()).unwrap();
                    }
                    std::thread::sleep(Duration::from_micros(100));
                }
            })
        };
        Self {
            pty,
            stop,
            thread: Some(thread),
            clock,
            device,
        }
    }

    fn with<R>(&self, f: impl FnOnce(&mut PtyVesc) -> R) -> R {
        f(self.pty.lock().unwrap().as_mut().unwrap())
    }

    fn t(&self) -> f64 {
        self.clock.now()
    }

    /// Drops the fake: the master side closes and the client's line hangs up.
    fn close(&self) {
        drop(self.pty.lock().unwrap().take());
    }

    fn open_client(&self) -> VescSerial {
        VescSerial::open(&self.device, DEFAULT_BAUD).unwrap()
    }
}

impl Drop for Served {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::Relaxed);
        if let Some(thread) = self.thread.take() {
            thread.join().unwrap();
        }
    }
}

/// Polls `client` every 100 µs until `done` holds for the replies so far (or 1 s passes).
fn poll_until(client: &mut VescSerial, done: impl Fn(&[Reply]) -> bool) -> Vec<Reply> {
    let clock = MonotonicClock::start();
    let mut replies = Vec::new();
    while !done(&replies) && clock.now() < 1.0 {
        client.poll_into(&mut replies).unwrap();
        std::thread::sleep(Duration::from_micros(100));
    }
    replies
}

/// Waits until the fake has received `n` commands of `kind` (or 1 s passes).
fn wait_for(served: &Served, kind: CommandKind, n: u64) {
    let clock = MonotonicClock::start();
    while served.with(|p| p.fake().count(kind)) < n && clock.now() < 1.0 {
        std::thread::sleep(Duration::from_micros(100));
    }
}

fn values(replies: &[Reply]) -> Option<&Values> {
    replies.iter().find_map(|r| match r {
        Reply::Values(v) => Some(v),
        _ => None,
    })
}

fn imu(replies: &[Reply]) -> Option<&ImuData> {
    replies.iter().find_map(|r| match r {
        Reply::Imu(v) => Some(v),
        _ => None,
    })
}

#[test]
fn golden_getvalues_reply_re_encodes_byte_exact() {
    let frame = shared_data("getvalues_reply.bin");
    let payload = Decoder::new().push(&frame).remove(0);
    let v = Values::decode(&payload, ValuesLayout::Fw3).unwrap();
    assert_eq!(v.encode_payload(ValuesLayout::Fw3).unwrap(), payload);
    assert_eq!(encode(&payload).unwrap(), frame);
}

#[test]
fn handshake_learns_the_dialect() {
    let _lock = pty_lock();
    let served = Served::start(FakeVescConfig::default());
    let mut client = served.open_client();
    let dialect = client.query_firmware(Duration::from_millis(500)).unwrap();
    assert_eq!(dialect, Dialect { major: 6, minor: 5 });
    assert_eq!(
        client.firmware().unwrap().hardware_name.as_deref(),
        Some("60")
    );

    // FW 3.6 numbers SET_SERVO_POS 11: the client adapts after the handshake.
    let old = Served::start(FakeVescConfig {
        major: 3,
        minor: 6,
        ..FakeVescConfig::default()
    });
    let mut client = old.open_client();
    let dialect = client.query_firmware(Duration::from_millis(500)).unwrap();
    assert!(dialect.legacy_ids());
    client
        .send(&Command::SetServoPos { position: 0.25 })
        .unwrap();
    wait_for(&old, CommandKind::SetServoPos, 1);
    assert_eq!(old.with(|p| p.fake().servo()), Some(0.25));
    assert_eq!(old.with(|p| p.fake().undecodable()), 0);
    // GET_IMU_DATA has no known ID there: refused before anything is written.
    assert!(client.send(&Command::GetImuData { mask: 0xFFFF }).is_err());
}

#[test]
fn handshake_times_out_without_an_answer() {
    let _lock = pty_lock();
    // A pty nobody serves (never polled): the requests go out, nothing comes back.
    let pty = PtyVesc::new(FakeVesc::new(FakeVescConfig::default()).unwrap()).unwrap();
    let mut client = VescSerial::open(pty.device(), DEFAULT_BAUD).unwrap();
    let clock = MonotonicClock::start();
    let err = client
        .query_firmware(Duration::from_millis(50))
        .unwrap_err();
    let waited = clock.now();
    assert!(
        matches!(
            err,
            drift_hw::Error::Io {
                kind: std::io::ErrorKind::TimedOut,
                ..
            }
        ),
        "{err}"
    );
    assert!((0.05..0.2).contains(&waited), "{waited} s");
    drop(pty);
}

#[test]
fn setpoints_arrive_exactly() {
    let _lock = pty_lock();
    let served = Served::start(FakeVescConfig::default());
    let mut client = served.open_client();
    let t0 = served.t();
    client
        .send_all(&[
            Command::SetRpm { speed_erpm: -12345 },
            Command::SetServoPos { position: 0.5304 },
        ])
        .unwrap();
    wait_for(&served, CommandKind::SetServoPos, 1);
    client
        .send(&Command::SetCurrentBrake { current: 7.5 })
        .unwrap();
    wait_for(&served, CommandKind::SetCurrentBrake, 1);
    served.with(|p| {
        let fake = p.fake();
        let rpm = fake.last(CommandKind::SetRpm).unwrap();
        assert_eq!(rpm.command, Command::SetRpm { speed_erpm: -12345 });
        assert!(rpm.t >= t0);
        assert_eq!(
            fake.last(CommandKind::SetServoPos).unwrap().command,
            Command::SetServoPos { position: 0.53 }
        );
        assert_eq!(fake.servo(), Some(0.53));
        assert_eq!(fake.motor(served.t()), MotorCommand::Brake(7.5));
        assert_eq!(fake.count(CommandKind::SetRpm), 1);
        assert_eq!(fake.decoder_stats().skipped_bytes, 0);
    });
    // The watchdog's writer, from another thread.
    let mut watchdog = client.try_clone_writer().unwrap();
    std::thread::spawn(move || watchdog.send(&Command::SetCurrent { current: 0.0 }))
        .join()
        .unwrap()
        .unwrap();
    wait_for(&served, CommandKind::SetCurrent, 1);
    assert_eq!(
        served.with(|p| p.fake().motor(served.t())),
        MotorCommand::Current(0.0)
    );
}

#[test]
fn telemetry_replies_carry_the_fakes_state() {
    let _lock = pty_lock();
    let served = Served::start(FakeVescConfig {
        controller_id: 9,
        ..FakeVescConfig::default()
    });
    served.with(|p| {
        let m = p.fake_mut().telemetry_mut();
        m.speed_erpm = -4321;
        m.voltage_in = 15.3;
        m.current_motor = 12.34;
        m.current_in = 3.21;
        m.duty = 0.253;
        m.tachometer = 98_765;
        m.tachometer_abs = 123_456;
        m.fault_code = 2;
        m.yaw_rate = 1.5;
    });
    let mut client = served.open_client();
    client
        .send_all(&[
            Command::GetValues,
            Command::GetImuData { mask: ImuData::ALL },
        ])
        .unwrap();
    let replies = poll_until(&mut client, |r| values(r).is_some() && imu(r).is_some());
    let v = values(&replies).unwrap();
    assert_eq!(v.speed_erpm, -4321);
    assert!((v.voltage_in - 15.3).abs() < 1e-9);
    assert!((v.current_motor - 12.34).abs() < 1e-9);
    assert!((v.current_in - 3.21).abs() < 1e-9);
    assert!((v.duty - 0.253).abs() < 1e-9);
    assert_eq!((v.tachometer, v.tachometer_abs), (98_765, 123_456));
    assert_eq!(v.fault_code, 2);
    assert_eq!(v.controller_id, Some(9));
    assert_eq!(v.status.map(|s| s.timeout_active), Some(false));
    let i = imu(&replies).unwrap();
    assert_eq!(i.mask, ImuData::ALL);
    assert!((i.yaw_rate().unwrap() - 1.5).abs() < 1e-6);
    assert_eq!(i.accel_g[2], Some(1.0));
    assert_eq!(i.quaternion[0], Some(1.0));
    assert_eq!(i.controller_id, Some(9));

    // Only the gyro.
    client
        .send(&Command::GetImuData {
            mask: ImuData::GYRO,
        })
        .unwrap();
    let replies = poll_until(&mut client, |r| imu(r).is_some());
    let i = imu(&replies).unwrap();
    assert_eq!((i.mask, i.accel_g), (ImuData::GYRO, [None; 3]));
    assert!((i.yaw_rate().unwrap() - 1.5).abs() < 1e-6);
    assert_eq!(client.stats().undecodable, 0);
}

#[test]
fn raw_mode_passes_control_characters_both_ways() {
    let _lock = pty_lock();
    let dir = tempfile::tempdir().unwrap();
    let link = dir.path().join("vesc");
    let pty = PtyVesc::with_link(FakeVesc::new(FakeVescConfig::default()).unwrap(), &link).unwrap();
    assert_eq!(
        std::fs::read_link(&link).unwrap().to_str(),
        Some(pty.device())
    );
    let mut pty = pty;
    // The client opens the stable name, not the /dev/pts path.
    let mut client = VescSerial::open(link.to_str().unwrap(), DEFAULT_BAUD).unwrap();
    let clock = MonotonicClock::start();

    // LF, CR, XON, XOFF, ^C (and STOP = 0x03) inside the arguments.
    let rpm = i32::from_be_bytes([0x0A, 0x0D, 0x11, 0x13]);
    let current = f64::from(i32::from_be_bytes([0x03, 0x0A, 0x0D, 0x03])) / 1000.0;
    let commands = [
        Command::SetRpm { speed_erpm: rpm },
        Command::SetCurrentBrake { current },
        Command::GetValues,
    ];
    let mut sent = Vec::new();
    for c in &commands {
        sent.extend(c.encode_frame(&client.dialect()).unwrap());
    }
    for b in [0x0A, 0x0D, 0x11, 0x13, 0x03] {
        assert!(sent.contains(&b), "{b:#04x} in the command frames");
    }
    {
        let m = pty.fake_mut().telemetry_mut();
        m.speed_erpm = i32::from_be_bytes([0x11, 0x13, 0x0D, 0x0A]);
        m.tachometer = i32::from_be_bytes([0x03, 0x0A, 0x0D, 0x11]);
        m.fault_code = 0x13;
    }
    client.send_all(&commands).unwrap();
    let mut replies = Vec::new();
    while values(&replies).is_none() && clock.now() < 1.0 {
        pty.poll(clock.now()).unwrap();
        client.poll_into(&mut replies).unwrap();
        std::thread::sleep(Duration::from_micros(100));
    }
    let fake = pty.fake();
    assert_eq!(
        fake.last(CommandKind::SetRpm).unwrap().command,
        Command::SetRpm { speed_erpm: rpm }
    );
    assert_eq!(
        fake.last(CommandKind::SetCurrentBrake).unwrap().command,
        Command::SetCurrentBrake { current }
    );
    let v = values(&replies).unwrap();
    assert_eq!(v.speed_erpm, i32::from_be_bytes([0x11, 0x13, 0x0D, 0x0A]));
    assert_eq!(v.tachometer, i32::from_be_bytes([0x03, 0x0A, 0x0D, 0x11]));
    assert_eq!(v.fault_code, 0x13);
    // Byte for byte: no translation, no flow control, no echo back to the client.
    assert_eq!(pty.stats().bytes_in, sent.len() as u64);
    assert_eq!(client.stats().bytes_read, pty.stats().bytes_out);
    assert_eq!(replies.len(), 1, "{replies:?}");
    assert_eq!(client.stats().decoder.skipped_bytes, 0);
    drop(pty);
    assert!(!link.exists() && !link.is_symlink());
}

#[test]
fn corrupted_replies_are_counted_and_the_rest_get_through() {
    let _lock = pty_lock();
    let mut pty = PtyVesc::new(FakeVesc::new(FakeVescConfig::default()).unwrap()).unwrap();
    pty.corrupt_replies(0.01, 7).unwrap();
    let mut client = VescSerial::open(pty.device(), DEFAULT_BAUD).unwrap();
    let clock = MonotonicClock::start();
    let requests = 2000;
    let mut received = 0;
    let mut replies = Vec::new();
    for _ in 0..requests {
        client
            .send_all(&[Command::GetValues, Command::GetImuData { mask: 0xFFFF }])
            .unwrap();
        std::thread::sleep(Duration::from_micros(200));
        pty.poll(clock.now()).unwrap();
        std::thread::sleep(Duration::from_micros(200));
        replies.clear();
        client.poll_into(&mut replies).unwrap();
        received += replies.len();
    }
    // Drain what is still in flight, then let the idle flush give up on a partial frame.
    for _ in 0..30 {
        std::thread::sleep(Duration::from_millis(1));
        replies.clear();
        client.poll_into(&mut replies).unwrap();
        received += replies.len();
    }
    let sent = 2 * requests;
    let corrupted = usize::try_from(pty.stats().frames_corrupted).unwrap();
    let stats = client.stats();
    println!("corruption: {corrupted} of {sent} replies corrupted, {received} decoded, {stats:?}");
    assert!((10..=80).contains(&corrupted), "{corrupted}");
    // CRC-16 catches every single-bit error: exactly the corrupted frames are lost.
    assert_eq!(received + corrupted, sent);
    assert_eq!(stats.decoder.frames, received as u64);
    assert!(stats.decoder.skipped_bytes >= corrupted as u64);
    assert!(stats.reads_with_bad_bytes >= 1);
    assert_eq!(stats.undecodable, 0);
}

#[test]
fn the_command_timeout_over_the_line() {
    let _lock = pty_lock();
    let served = Served::start(FakeVescConfig {
        timeout: 0.1,
        timeout_brake_current: 2.0,
        ..FakeVescConfig::default()
    });
    let mut client = served.open_client();
    let status = |client: &mut VescSerial| {
        client.send(&Command::GetValues).unwrap();
        let replies = poll_until(client, |r| values(r).is_some());
        values(&replies).unwrap().status.unwrap().timeout_active
    };
    client.send(&Command::SetRpm { speed_erpm: 5000 }).unwrap();
    wait_for(&served, CommandKind::SetRpm, 1);
    assert!(!status(&mut client));
    // Servo commands every 10 ms do not keep the motor command alive.
    for k in 0..15 {
        let position = 0.5 + 0.01 * f64::from(k);
        client.send(&Command::SetServoPos { position }).unwrap();
        std::thread::sleep(Duration::from_millis(10));
    }
    let braking = MotorCommand::Timeout { brake_current: 2.0 };
    assert_eq!(served.with(|p| p.fake().motor(served.t())), braking);
    assert!(status(&mut client));
    assert!((served.with(|p| p.fake().servo()).unwrap() - 0.64).abs() < 1e-9);
    // ALIVE ends the timeout but not the brake; the next motor command does.
    client.send(&Command::Alive).unwrap();
    wait_for(&served, CommandKind::Alive, 1);
    assert!(!status(&mut client));
    assert_eq!(served.with(|p| p.fake().motor(served.t())), braking);
    client.send(&Command::SetRpm { speed_erpm: 6000 }).unwrap();
    wait_for(&served, CommandKind::SetRpm, 2);
    assert_eq!(
        served.with(|p| p.fake().motor(served.t())),
        MotorCommand::Rpm(6000)
    );
}

#[test]
fn closing_the_fake_fails_the_next_poll_and_send_without_spinning() {
    let _lock = pty_lock();
    let served = Served::start(FakeVescConfig::default());
    let mut client = served.open_client();
    client.query_firmware(Duration::from_millis(500)).unwrap();
    let mut writer = client.try_clone_writer().unwrap();
    client.send(&Command::GetValues).unwrap();
    assert!(values(&poll_until(&mut client, |r| values(r).is_some())).is_some());

    // A request in flight, then the VESC goes away.
    client.send(&Command::GetValues).unwrap();
    served.close();
    let clock = MonotonicClock::start();
    let err = client.poll().unwrap_err();
    let detect = clock.now();
    println!(
        "poll after hang-up: {err} (detected in {:.0} µs)",
        detect * 1e6
    );
    assert!(is_disconnect(&err), "{err}");
    assert!(detect < 0.010, "{detect} s");
    let err = client
        .send(&Command::SetCurrent { current: 0.0 })
        .unwrap_err();
    println!("send after hang-up: {err}");
    assert!(is_disconnect(&err), "{err}");
    let err = writer
        .send(&Command::SetCurrent { current: 0.0 })
        .unwrap_err();
    assert!(is_disconnect(&err), "{err}");

    // A 100 Hz loop keeps getting the error at once: no blocking, no spinning inside poll.
    let clock = MonotonicClock::start();
    let mut inside = 0.0;
    let mut errors = 0;
    for _ in 0..20 {
        let start = clock.now();
        if client.poll().is_err() && client.send(&Command::Alive).is_err() {
            errors += 1;
        }
        inside += clock.now() - start;
        std::thread::sleep(Duration::from_millis(10));
    }
    println!(
        "20 periods after hang-up: {errors} errors, {:.0} µs inside poll + send in all",
        inside * 1e6
    );
    assert_eq!(errors, 20);
    assert!(inside < 0.01, "{inside} s");
    // The pts node is gone with the master: a reconnect loop sees NotFound until it is back.
    let err = VescSerial::open(&served.device, DEFAULT_BAUD).unwrap_err();
    assert!(
        matches!(
            err,
            drift_hw::Error::Io {
                kind: std::io::ErrorKind::NotFound,
                ..
            }
        ),
        "{err}"
    );
}

#[test]
fn round_trip_latency_at_100_hz() {
    let _lock = pty_lock();
    let served = Served::start(FakeVescConfig::default());
    let mut client = served.open_client();
    client.query_firmware(Duration::from_millis(500)).unwrap();
    let clock = MonotonicClock::start();
    let mut latencies = Vec::new();
    let mut replies = Vec::new();
    for k in 0..100 {
        let tick = 0.01 * f64::from(k);
        while clock.now() < tick {
            std::thread::sleep(Duration::from_micros(50));
        }
        let sent = clock.now();
        client
            .send_all(&[
                Command::SetRpm { speed_erpm: 4614 },
                Command::SetServoPos { position: 0.5 },
                Command::GetValues,
                Command::GetImuData {
                    mask: ImuData::GYRO,
                },
            ])
            .unwrap();
        replies.clear();
        while !(values(&replies).is_some() && imu(&replies).is_some()) && clock.now() < tick + 0.01
        {
            client.poll_into(&mut replies).unwrap();
            std::thread::sleep(Duration::from_micros(20));
        }
        if values(&replies).is_some() && imu(&replies).is_some() {
            latencies.push(clock.now() - sent);
        }
    }
    latencies.sort_by(f64::total_cmp);
    let at = |q: f64| latencies[((latencies.len() - 1) as f64 * q) as usize] * 1e3;
    println!(
        "round trip (SET_RPM + SET_SERVO_POS + GET_VALUES + GET_IMU_DATA → both replies) over a \
         pty, fake polled every 100 µs: {} of 100 within the period; p50 {:.3} ms, p90 {:.3} ms, \
         max {:.3} ms",
        latencies.len(),
        at(0.5),
        at(0.9),
        at(1.0)
    );
    assert!(latencies.len() >= 95, "{} of 100", latencies.len());
    assert!(at(0.5) < 5.0);
    assert_eq!(served.with(|p| p.fake().count(CommandKind::SetRpm)), 100);
}

/// The loop stalls (its tick stops advancing): the watchdog thread sends the brake through its
/// own copy of the descriptor within the 50 ms limit plus one watchdog period; a live loop
/// never sees it.
#[test]
fn the_watchdog_brakes_while_the_loop_is_stalled() {
    let _lock = pty_lock();
    let served = Served::start(FakeVescConfig::default());
    let client = served.open_client();
    let clock = served.clock;
    let last_tick = Arc::new(AtomicU64::new(clock.now().to_bits()));
    let neutral = [
        Command::SetCurrentBrake { current: 4.0 },
        Command::SetServoPos { position: 0.5 },
    ];
    let watchdog = Watchdog::spawn(
        client.try_clone_writer().unwrap(),
        neutral,
        Arc::clone(&last_tick),
        clock,
        0.05,
        0.01,
    )
    .unwrap();
    for _ in 0..30 {
        last_tick.store(clock.now().to_bits(), Ordering::Relaxed);
        std::thread::sleep(Duration::from_millis(10));
    }
    let brakes = || served.with(|p| p.fake().count(CommandKind::SetCurrentBrake));
    assert_eq!(brakes(), 0, "a live loop was braked");
    let stalled_at = f64::from_bits(last_tick.load(Ordering::Relaxed));
    while brakes() == 0 {
        assert!(
            clock.now() - stalled_at < 1.0,
            "no brake within 1 s of the stall"
        );
        std::thread::sleep(Duration::from_millis(1));
    }
    let first = served.with(|p| p.fake().last(CommandKind::SetCurrentBrake).unwrap().t);
    let after = first - stalled_at;
    println!("watchdog brake {:.1} ms after the last tick", 1e3 * after);
    assert!(after > 0.05 && after <= 0.05 + 0.01 + 0.01, "{after}");
    assert!(watchdog.finish() >= 1);
}
