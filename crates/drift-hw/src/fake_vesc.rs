//! A fake VESC: [`FakeVesc`], a sans-IO model of the firmware's command handling (replies,
//! the latest setpoints, the command timeout), and [`PtyVesc`], which serves it on a
//! pseudo-terminal so that the real serial transport can be tested end to end.
//!
//! The fake answers COMM_FW_VERSION, COMM_GET_VALUES (the layout of its firmware version) and
//! COMM_GET_IMU_DATA (the mask asked for) from a settable [`Telemetry`], and models
//! protocols.md §1.9: every motor command and COMM_ALIVE reset the command timeout,
//! COMM_SET_SERVO_POS and the requests do not; once `timeout` has passed without a reset the
//! motor gets the timeout brake current ([`MotorCommand::Timeout`]) until the next motor
//! command, and GET_VALUES reports the timeout in its status byte while it lasts. The servo
//! keeps its last position. The firmware checks the timeout every 10 ms; the fake checks it
//! exactly at the time it is given.
//!
//! Times are seconds on the caller's clock (a simulator's time or a
//! [`MonotonicClock`](crate::clock::MonotonicClock)); the fake boots at t = 0, which counts as
//! a timeout reset.

use std::fs::File;
use std::io::{ErrorKind, Read, Write};
use std::os::fd::OwnedFd;
use std::path::{Path, PathBuf};

use rand::{Rng as _, SeedableRng as _};
use rand_pcg::Pcg64Mcg;
use rustix::fs::{self, OFlags};
use rustix::pty::{self, OpenptFlags};
use rustix::termios;

use crate::error::{Error, Result, non_negative};
use crate::vesc::{
    Command, Decoder, DecoderStats, Dialect, FwVersion, ImuData, Values, ValuesStatus, encode_into,
};

/// What the motor is doing, as the firmware's last motor command (or its timeout) left it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum MotorCommand {
    /// No motor command since boot: the motor is not driven.
    Released,
    /// COMM_SET_DUTY \[1\].
    Duty(f64),
    /// COMM_SET_CURRENT \[A\].
    Current(f64),
    /// COMM_SET_CURRENT_BRAKE \[A\].
    Brake(f64),
    /// COMM_SET_RPM \[ERPM\].
    Rpm(i32),
    /// The command timeout expired: the firmware applied the timeout brake current (0 A, the
    /// default, lets the motor coast). Lasts until the next motor command; COMM_ALIVE alone
    /// does not end it.
    Timeout {
        /// The brake current applied \[A\].
        brake_current: f64,
    },
}

/// The commands the fake tells apart, for counters and the latest arrivals.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum CommandKind {
    /// COMM_FW_VERSION.
    FwVersion,
    /// COMM_GET_VALUES.
    GetValues,
    /// COMM_SET_DUTY.
    SetDuty,
    /// COMM_SET_CURRENT.
    SetCurrent,
    /// COMM_SET_CURRENT_BRAKE.
    SetCurrentBrake,
    /// COMM_SET_RPM.
    SetRpm,
    /// COMM_SET_SERVO_POS.
    SetServoPos,
    /// COMM_ALIVE.
    Alive,
    /// COMM_GET_IMU_DATA.
    GetImuData,
}

impl CommandKind {
    /// Every kind, in the order of the `COMM_PACKET_ID` numbering.
    pub const ALL: [Self; 9] = [
        Self::FwVersion,
        Self::GetValues,
        Self::SetDuty,
        Self::SetCurrent,
        Self::SetCurrentBrake,
        Self::SetRpm,
        Self::SetServoPos,
        Self::Alive,
        Self::GetImuData,
    ];

    /// The kind of `command`.
    #[must_use]
    pub fn of(command: &Command) -> Self {
        match command {
            Command::FwVersion => Self::FwVersion,
            Command::GetValues => Self::GetValues,
            Command::SetDuty { .. } => Self::SetDuty,
            Command::SetCurrent { .. } => Self::SetCurrent,
            Command::SetCurrentBrake { .. } => Self::SetCurrentBrake,
            Command::SetRpm { .. } => Self::SetRpm,
            Command::SetServoPos { .. } => Self::SetServoPos,
            Command::Alive => Self::Alive,
            Command::GetImuData { .. } => Self::GetImuData,
        }
    }

    fn index(self) -> usize {
        self as usize
    }

    /// Whether the firmware resets its command timeout on this command.
    #[must_use]
    pub fn resets_timeout(self) -> bool {
        matches!(
            self,
            Self::SetDuty | Self::SetCurrent | Self::SetCurrentBrake | Self::SetRpm | Self::Alive
        )
    }
}

/// A command as it arrived.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Received {
    /// The decoded command, in its units.
    pub command: Command,
    /// Arrival time \[s\].
    pub t: f64,
}

/// The fake's fixed settings.
#[derive(Debug, Clone, PartialEq)]
pub struct FakeVescConfig {
    /// Firmware major version (its dialect decides the numbering and the GET_VALUES layout).
    pub major: u8,
    /// Firmware minor version.
    pub minor: u8,
    /// Hardware name in the FW_VERSION reply (FW ≥ 3; FW 2.x sends only the version).
    pub hardware_name: String,
    /// Command timeout (`timeout_msec`) \[s\]; 0 disables it, as in the firmware.
    pub timeout: f64,
    /// Current applied when the timeout expires (`timeout_brake_current`) \[A\].
    pub timeout_brake_current: f64,
    /// Controller (CAN) ID sent in GET_VALUES and GET_IMU_DATA.
    pub controller_id: u8,
    /// Whether GET_IMU_DATA is answered (false: a board whose IMU is silent).
    pub imu: bool,
}

impl Default for FakeVescConfig {
    /// FW 6.05 on hardware "60", the firmware defaults: 1 s timeout, 0 A brake.
    fn default() -> Self {
        Self {
            major: 6,
            minor: 5,
            hardware_name: "60".to_owned(),
            timeout: 1.0,
            timeout_brake_current: 0.0,
            controller_id: 0,
            imu: true,
        }
    }
}

/// The measurements the fake reports; a simulator sets them each step.
#[derive(Debug, Clone, PartialEq)]
pub struct Telemetry {
    /// Electrical speed \[ERPM\].
    pub speed_erpm: i32,
    /// Input (battery) voltage \[V\].
    pub voltage_in: f64,
    /// Motor current \[A\].
    pub current_motor: f64,
    /// Input current \[A\].
    pub current_in: f64,
    /// Duty cycle, −1…1 \[1\].
    pub duty: f64,
    /// Tachometer, 6 counts per electrical revolution \[counts\].
    pub tachometer: i32,
    /// Absolute tachometer \[counts\].
    pub tachometer_abs: i32,
    /// Fault code (`mc_fault_code`, 0 = none).
    pub fault_code: u8,
    /// MOSFET temperature \[°C\].
    pub temp_fet_degc: f64,
    /// Motor temperature \[°C\].
    pub temp_motor_degc: f64,
    /// The board's angular rate about its z axis \[rad/s\]; sent as gyro z in \[deg/s\].
    pub yaw_rate: f64,
    /// The board's acceleration x, y, z \[g\].
    pub accel_g: [f64; 3],
}

impl Default for Telemetry {
    /// At rest on a charged 4S battery at room temperature, level.
    fn default() -> Self {
        Self {
            speed_erpm: 0,
            voltage_in: 16.8,
            current_motor: 0.0,
            current_in: 0.0,
            duty: 0.0,
            tachometer: 0,
            tachometer_abs: 0,
            fault_code: 0,
            temp_fet_degc: 25.0,
            temp_motor_degc: 25.0,
            yaw_rate: 0.0,
            accel_g: [0.0, 0.0, 1.0],
        }
    }
}

/// The firmware's command handling, sans-IO: feed it the host's bytes with
/// [`push`](Self::push), write back what it returns.
///
/// ```
/// use drift_hw::fake_vesc::{FakeVesc, FakeVescConfig, MotorCommand};
/// use drift_hw::vesc::{Command, Decoder, Dialect, Reply};
///
/// let mut vesc = FakeVesc::new(FakeVescConfig::default())?;
/// let d = Dialect::default();
/// let mut bytes = Command::SetRpm { speed_erpm: 5000 }.encode_frame(&d)?;
/// bytes.extend(Command::FwVersion.encode_frame(&d)?);
/// let reply = vesc.push(&bytes, 0.5);
/// let payloads = Decoder::new().push(&reply);
/// assert!(matches!(Reply::decode(&payloads[0], &d)?, Reply::FwVersion(v) if v.minor == 5));
/// assert_eq!(vesc.motor(1.0), MotorCommand::Rpm(5000));
/// // One second without a motor command or ALIVE: the timeout brake (0 A).
/// assert_eq!(vesc.motor(1.6), MotorCommand::Timeout { brake_current: 0.0 });
/// # Ok::<(), drift_hw::Error>(())
/// ```
#[derive(Debug, Clone)]
pub struct FakeVesc {
    config: FakeVescConfig,
    dialect: Dialect,
    decoder: Decoder,
    telemetry: Telemetry,
    motor: MotorCommand,
    last_reset: f64,
    servo: Option<f64>,
    last: [Option<Received>; 9],
    counts: [u64; 9],
    undecodable: u64,
    encode_errors: u64,
    payload: Vec<u8>,
}

impl FakeVesc {
    /// A fake that has just booted (t = 0), with [`Telemetry::default`].
    ///
    /// # Errors
    /// [`Error::UnsupportedFirmware`] for FW 1.x; [`Error::InvalidParameter`] for a negative
    /// or non-finite timeout or a non-finite brake current.
    pub fn new(config: FakeVescConfig) -> Result<Self> {
        let dialect = Dialect::for_firmware(config.major, config.minor)?;
        non_negative("timeout", config.timeout)?;
        if !config.timeout_brake_current.is_finite() {
            return Err(Error::InvalidParameter {
                name: "timeout_brake_current",
                value: config.timeout_brake_current,
                reason: "must be finite",
            });
        }
        Ok(Self {
            config,
            dialect,
            decoder: Decoder::new(),
            telemetry: Telemetry::default(),
            motor: MotorCommand::Released,
            last_reset: 0.0,
            servo: None,
            last: [None; 9],
            counts: [0; 9],
            undecodable: 0,
            encode_errors: 0,
            payload: Vec::with_capacity(96),
        })
    }

    /// Consumes bytes from the host, received at `t` \[s\], and returns the reply frames to
    /// send back (empty for setters).
    pub fn push(&mut self, data: &[u8], t: f64) -> Vec<u8> {
        let mut out = Vec::new();
        self.push_into(data, t, &mut out);
        out
    }

    /// [`push`](Self::push) appending the replies to `out`.
    pub fn push_into(&mut self, data: &[u8], t: f64, out: &mut Vec<u8>) {
        let mut decoder = std::mem::take(&mut self.decoder);
        decoder.push_with(data, |payload| self.handle(payload, t, out));
        self.decoder = decoder;
    }

    /// The line went idle: gives up on a partial frame (as the firmware's receive timeout
    /// does) and handles the complete frames behind it, appending replies to `out`.
    pub fn flush_into(&mut self, t: f64, out: &mut Vec<u8>) {
        let mut decoder = std::mem::take(&mut self.decoder);
        decoder.flush_with(|payload| self.handle(payload, t, out));
        self.decoder = decoder;
    }

    fn handle(&mut self, payload: &[u8], t: f64, out: &mut Vec<u8>) {
        let Ok(command) = Command::decode(payload, &self.dialect) else {
            self.undecodable += 1;
            return;
        };
        self.apply_timeout(t);
        let kind = CommandKind::of(&command);
        if let Some(count) = self.counts.get_mut(kind.index()) {
            *count += 1;
        }
        if let Some(last) = self.last.get_mut(kind.index()) {
            *last = Some(Received { command, t });
        }
        if kind.resets_timeout() {
            self.last_reset = t;
        }
        match command {
            Command::SetDuty { duty } => self.motor = MotorCommand::Duty(duty),
            Command::SetCurrent { current } => self.motor = MotorCommand::Current(current),
            Command::SetCurrentBrake { current } => self.motor = MotorCommand::Brake(current),
            Command::SetRpm { speed_erpm } => self.motor = MotorCommand::Rpm(speed_erpm),
            // pwm_servo_set_servo_out clips to [0, 1].
            Command::SetServoPos { position } => self.servo = Some(position.clamp(0.0, 1.0)),
            Command::Alive => {}
            Command::FwVersion => self.reply(out, |s, p| s.firmware().encode_payload_into(p)),
            Command::GetValues => self.reply(out, |s, p| {
                s.values(t)
                    .encode_payload_into(s.dialect.values_layout(), p)
            }),
            Command::GetImuData { mask } => {
                if self.config.imu {
                    self.reply(out, |s, p| s.imu(mask).encode_payload_into(p));
                }
            }
        }
    }

    /// Encodes a reply payload with `encode` and appends its frame to `out`.
    fn reply(&mut self, out: &mut Vec<u8>, encode: impl FnOnce(&Self, &mut Vec<u8>) -> Result<()>) {
        let mut payload = std::mem::take(&mut self.payload);
        payload.clear();
        if encode(self, &mut payload)
            .and_then(|()| encode_into(&payload, out))
            .is_err()
        {
            self.encode_errors += 1;
        }
        self.payload = payload;
    }

    /// Latches the timeout brake if the timeout has expired by `t`.
    fn apply_timeout(&mut self, t: f64) {
        if self.expired(t) && !matches!(self.motor, MotorCommand::Timeout { .. }) {
            self.motor = MotorCommand::Timeout {
                brake_current: self.config.timeout_brake_current,
            };
        }
    }

    /// Whether the command timeout has expired at `t` \[s\] (GET_VALUES status bit 0).
    #[must_use]
    pub fn timeout_active(&self, t: f64) -> bool {
        self.expired(t)
    }

    fn expired(&self, t: f64) -> bool {
        self.config.timeout > 0.0 && t - self.last_reset > self.config.timeout
    }

    /// What the motor is doing at `t` \[s\]: the last motor command, or the timeout brake if
    /// the timeout has expired since.
    #[must_use]
    pub fn motor(&self, t: f64) -> MotorCommand {
        if self.expired(t) {
            MotorCommand::Timeout {
                brake_current: self.config.timeout_brake_current,
            }
        } else {
            self.motor
        }
    }

    /// The servo output, clipped to 0…1 as the firmware does \[1\]; `None` before the first
    /// COMM_SET_SERVO_POS.
    #[must_use]
    pub fn servo(&self) -> Option<f64> {
        self.servo
    }

    /// The latest command of `kind` and its arrival time.
    #[must_use]
    pub fn last(&self, kind: CommandKind) -> Option<Received> {
        self.last.get(kind.index()).copied().flatten()
    }

    /// How many commands of `kind` arrived.
    #[must_use]
    pub fn count(&self, kind: CommandKind) -> u64 {
        self.counts.get(kind.index()).copied().unwrap_or(0)
    }

    /// The frame decoder's counters: valid frames, and bytes skipped over bad frames.
    #[must_use]
    pub fn decoder_stats(&self) -> DecoderStats {
        self.decoder.stats()
    }

    /// Valid frames whose payload is not a command the fake knows.
    #[must_use]
    pub fn undecodable(&self) -> u64 {
        self.undecodable
    }

    /// Replies not sent because the telemetry could not be encoded (a non-finite or
    /// out-of-range value).
    #[must_use]
    pub fn encode_errors(&self) -> u64 {
        self.encode_errors
    }

    /// The reported measurements.
    #[must_use]
    pub fn telemetry(&self) -> &Telemetry {
        &self.telemetry
    }

    /// The reported measurements, to change.
    pub fn telemetry_mut(&mut self) -> &mut Telemetry {
        &mut self.telemetry
    }

    /// The fake's settings.
    #[must_use]
    pub fn config(&self) -> &FakeVescConfig {
        &self.config
    }

    /// The dialect the fake speaks (from its firmware version).
    #[must_use]
    pub fn dialect(&self) -> Dialect {
        self.dialect
    }

    /// The FW_VERSION reply: FW 2.x sends only the version, later firmware the hardware name,
    /// a UUID and the rest.
    fn firmware(&self) -> FwVersion {
        let full = self.config.major >= 3;
        FwVersion {
            major: self.config.major,
            minor: self.config.minor,
            hardware_name: full.then(|| self.config.hardware_name.clone()),
            uuid: full.then_some([0x5A; 12]),
        }
    }

    /// The GET_VALUES reply at `t`, every field of the current firmware set.
    fn values(&self, t: f64) -> Values {
        let m = &self.telemetry;
        Values {
            temp_fet_degc: m.temp_fet_degc,
            temp_motor_degc: Some(m.temp_motor_degc),
            current_motor: m.current_motor,
            current_in: m.current_in,
            current_d: Some(0.0),
            current_q: Some(m.current_motor),
            duty: m.duty,
            speed_erpm: m.speed_erpm,
            voltage_in: m.voltage_in,
            charge_drawn_ah: 0.0,
            charge_regen_ah: 0.0,
            energy_drawn_wh: 0.0,
            energy_regen_wh: 0.0,
            tachometer: m.tachometer,
            tachometer_abs: m.tachometer_abs,
            fault_code: m.fault_code,
            position_deg: Some(0.0),
            controller_id: Some(self.config.controller_id),
            temp_pcb_degc: Some(m.temp_fet_degc),
            temp_mos_degc: Some([m.temp_fet_degc; 3]),
            voltage_d: Some(0.0),
            voltage_q: Some(m.duty * m.voltage_in),
            status: Some(ValuesStatus {
                timeout_active: self.expired(t),
                kill_switch_active: false,
            }),
        }
    }

    /// The GET_IMU_DATA reply with the fields of `mask`: level attitude, the set acceleration,
    /// the yaw rate as gyro z.
    fn imu(&self, mask: u16) -> ImuData {
        let m = &self.telemetry;
        let bit = |i: u32, x: f64| (mask & (1 << i) != 0).then_some(x);
        ImuData {
            mask,
            attitude: [bit(0, 0.0), bit(1, 0.0), bit(2, 0.0)],
            accel_g: [
                bit(3, m.accel_g[0]),
                bit(4, m.accel_g[1]),
                bit(5, m.accel_g[2]),
            ],
            gyro_dps: [bit(6, 0.0), bit(7, 0.0), bit(8, m.yaw_rate.to_degrees())],
            mag_ut: [bit(9, 0.0), bit(10, 0.0), bit(11, 0.0)],
            quaternion: [bit(12, 1.0), bit(13, 0.0), bit(14, 0.0), bit(15, 0.0)],
            controller_id: Some(self.config.controller_id),
        }
    }
}

/// Counters of a [`PtyVesc`]'s line.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct PtyStats {
    /// Bytes read from the host \[bytes\].
    pub bytes_in: u64,
    /// Reply bytes written \[bytes\].
    pub bytes_out: u64,
    /// Reply frames with a bit flipped by [`PtyVesc::corrupt_replies`].
    pub frames_corrupted: u64,
    /// Reply bytes dropped because the host was not reading (full queue) \[bytes\].
    pub bytes_dropped: u64,
}

/// A new pseudo-terminal: the master (non-blocking), the slave (raw mode: no echo, no
/// CR/LF translation) and the slave's path, both ends close-on-exec.
fn open_pty() -> rustix::io::Result<(OwnedFd, OwnedFd, String)> {
    let master = pty::openpt(OpenptFlags::RDWR | OpenptFlags::NOCTTY | OpenptFlags::CLOEXEC)?;
    pty::grantpt(&master)?;
    pty::unlockpt(&master)?;
    let device = pty::ptsname(&master, Vec::new())?
        .into_string()
        .map_err(|_| rustix::io::Errno::INVAL)?;
    fs::fcntl_setfl(&master, fs::fcntl_getfl(&master)? | OFlags::NONBLOCK)?;
    let slave = fs::open(
        device.as_str(),
        OFlags::RDWR | OFlags::NOCTTY | OFlags::CLOEXEC | OFlags::NONBLOCK,
        fs::Mode::empty(),
    )?;
    let mut mode = termios::tcgetattr(&slave)?;
    mode.make_raw();
    termios::tcsetattr(&slave, termios::OptionalActions::Now, &mode)?;
    Ok((master, slave, device))
}

/// A [`FakeVesc`] served on a pseudo-terminal: the client opens [`device`](Self::device) (or
/// the symlink of [`with_link`](Self::with_link)) as it would open `/dev/ttyACM0`, and the
/// caller runs [`poll`](Self::poll) in its loop. Dropping it closes the master side, which
/// hangs up the client's line: its next read or write fails.
///
/// Both ends are opened close-on-exec, so that a child process spawned meanwhile does not
/// inherit them (and keep the line up after the drop).
#[derive(Debug)]
pub struct PtyVesc {
    /// The master side, non-blocking.
    master: File,
    /// Kept open so that the line survives a client closing and reopening it.
    _slave: OwnedFd,
    device: String,
    link: Option<PathBuf>,
    fake: FakeVesc,
    chunk: Vec<u8>,
    out: Vec<u8>,
    corruption: Option<(f64, Pcg64Mcg)>,
    last_byte_at: f64,
    stats: PtyStats,
}

impl PtyVesc {
    /// Serves `fake` on a new pseudo-terminal pair (raw mode, no echo, no CR/LF translation).
    ///
    /// # Errors
    /// [`Error::Io`] if the pair cannot be created.
    pub fn new(fake: FakeVesc) -> Result<Self> {
        let (master, slave, device) =
            open_pty().map_err(|e| Error::io("pty pair", &std::io::Error::from(e)))?;
        Ok(Self {
            master: File::from(master),
            _slave: slave,
            device,
            link: None,
            fake,
            chunk: vec![0; 4096],
            out: Vec::with_capacity(4096),
            corruption: None,
            last_byte_at: 0.0,
            stats: PtyStats::default(),
        })
    }

    /// As [`new`](Self::new), plus a symlink `link` → the slave device (a stable name for a
    /// simulated car), replacing an existing symlink there and removed on drop.
    ///
    /// # Errors
    /// As [`new`](Self::new); [`Error::Io`] if `link` exists and is not a symlink, or cannot
    /// be created.
    pub fn with_link(fake: FakeVesc, link: &Path) -> Result<Self> {
        let mut pty = Self::new(fake)?;
        if link.is_symlink() {
            std::fs::remove_file(link).map_err(|e| Error::io("pty link", &e))?;
        }
        std::os::unix::fs::symlink(&pty.device, link).map_err(|e| Error::io("pty link", &e))?;
        pty.link = Some(link.to_path_buf());
        Ok(pty)
    }

    /// The slave device's path (for example `/dev/pts/7`) for the client to open.
    #[must_use]
    pub fn device(&self) -> &str {
        &self.device
    }

    /// The symlink made by [`with_link`](Self::with_link).
    #[must_use]
    pub fn link(&self) -> Option<&Path> {
        self.link.as_deref()
    }

    /// From now on corrupts each reply frame with `probability` (0…1): one random bit of one
    /// random byte of the frame is flipped (start, length, payload, CRC or stop byte alike),
    /// from a generator seeded with `seed`; 0 turns it off.
    ///
    /// # Errors
    /// [`Error::InvalidParameter`] for a probability outside 0…1.
    pub fn corrupt_replies(&mut self, probability: f64, seed: u64) -> Result<()> {
        let p = crate::error::unit_interval("probability", probability)?;
        self.corruption = (p > 0.0).then(|| (p, Pcg64Mcg::seed_from_u64(seed)));
        Ok(())
    }

    /// Reads what the host sent, without waiting, runs the fake at `t` \[s\] and writes its
    /// replies. A reply the host's full queue cannot take is dropped and counted (a real VESC
    /// does not wait either). Returns the reply bytes written.
    ///
    /// # Errors
    /// [`Error::Io`] if reading the master fails.
    pub fn poll(&mut self, t: f64) -> Result<usize> {
        self.out.clear();
        let mut read_any = false;
        loop {
            match self.master.read(&mut self.chunk) {
                Ok(0) => break,
                Ok(n) => {
                    read_any = true;
                    self.stats.bytes_in += n as u64;
                    let data = self.chunk.get(..n).unwrap_or_default();
                    self.fake.push_into(data, t, &mut self.out);
                    if n < self.chunk.len() {
                        break;
                    }
                }
                Err(e)
                    if matches!(
                        e.kind(),
                        ErrorKind::TimedOut | ErrorKind::WouldBlock | ErrorKind::Interrupted
                    ) =>
                {
                    break;
                }
                Err(e) => return Err(Error::io("pty read", &e)),
            }
        }
        if read_any {
            self.last_byte_at = t;
        } else if self.fake.decoder.buffered() > 0
            && t - self.last_byte_at >= crate::serial::IDLE_FLUSH
        {
            self.fake.flush_into(t, &mut self.out);
        }
        if let Some((p, rng)) = &mut self.corruption {
            let mut rest = self.out.as_mut_slice();
            while !rest.is_empty() {
                let len = frame_len(rest);
                let (frame, later) = rest.split_at_mut(len);
                if rng.random::<f64>() < *p {
                    if let Some(byte) = frame.get_mut(rng.random_range(0..len)) {
                        *byte ^= 1 << rng.random_range(0..8u32);
                    }
                    self.stats.frames_corrupted += 1;
                }
                rest = later;
            }
        }
        let mut written = 0;
        while written < self.out.len() {
            match self
                .master
                .write(self.out.get(written..).unwrap_or_default())
            {
                Ok(0) => break,
                Ok(n) => written += n,
                Err(e) if e.kind() == ErrorKind::Interrupted => {}
                Err(_) => break,
            }
        }
        self.stats.bytes_out += written as u64;
        self.stats.bytes_dropped += (self.out.len() - written) as u64;
        Ok(written)
    }

    /// The fake behind the line.
    #[must_use]
    pub fn fake(&self) -> &FakeVesc {
        &self.fake
    }

    /// The fake behind the line, to change its telemetry.
    pub fn fake_mut(&mut self) -> &mut FakeVesc {
        &mut self.fake
    }

    /// The line's counters.
    #[must_use]
    pub fn stats(&self) -> PtyStats {
        self.stats
    }
}

/// The length of the frame the fake wrote at the head of `out` (all of `out` if it is not one).
fn frame_len(out: &[u8]) -> usize {
    let len = match out {
        [0x02, len, ..] => 2 + usize::from(*len) + 3,
        [0x03, hi, lo, ..] => 3 + usize::from(u16::from_be_bytes([*hi, *lo])) + 3,
        _ => out.len(),
    };
    len.clamp(1, out.len().max(1))
}

impl Drop for PtyVesc {
    fn drop(&mut self) {
        if let Some(link) = &self.link {
            // Best effort: the link only names a device that no longer exists.
            let _ = std::fs::remove_file(link);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn frame(c: Command) -> Vec<u8> {
        c.encode_frame(&Dialect::default()).unwrap()
    }

    #[test]
    fn the_timeout_follows_the_firmware() {
        let mut v = FakeVesc::new(FakeVescConfig {
            timeout: 0.2,
            timeout_brake_current: 3.0,
            ..FakeVescConfig::default()
        })
        .unwrap();
        assert_eq!(v.motor(0.1), MotorCommand::Released);
        // Boot counts as a reset.
        assert!(v.timeout_active(0.21));
        assert!(
            v.push(&frame(Command::SetCurrent { current: 2.5 }), 1.0)
                .is_empty()
        );
        assert_eq!(v.motor(1.2), MotorCommand::Current(2.5));
        // Servo commands and requests do not reset the timeout.
        v.push(&frame(Command::SetServoPos { position: 0.7 }), 1.15);
        v.push(&frame(Command::GetValues), 1.19);
        assert_eq!(v.motor(1.2), MotorCommand::Current(2.5));
        let brake = MotorCommand::Timeout { brake_current: 3.0 };
        assert_eq!(v.motor(1.2001), brake);
        // ALIVE resets the timer, but the timeout brake stays until a motor command.
        v.push(&frame(Command::Alive), 1.3);
        assert!(!v.timeout_active(1.3));
        assert_eq!(v.motor(1.35), brake);
        assert_eq!(v.servo(), Some(0.7));
        v.push(&frame(Command::SetRpm { speed_erpm: 3000 }), 1.4);
        assert_eq!(v.motor(1.5), MotorCommand::Rpm(3000));
        // ALIVE keeps a motor command going.
        for k in 1..10 {
            v.push(&frame(Command::Alive), 1.4 + 0.1 * f64::from(k));
        }
        assert_eq!(v.motor(2.45), MotorCommand::Rpm(3000));
        assert_eq!(v.count(CommandKind::Alive), 10);
        assert_eq!(v.last(CommandKind::SetRpm).unwrap().t, 1.4);
        // 0 disables the timeout.
        let v = FakeVesc::new(FakeVescConfig {
            timeout: 0.0,
            ..FakeVescConfig::default()
        })
        .unwrap();
        assert_eq!(v.motor(100.0), MotorCommand::Released);
    }

    #[test]
    fn old_firmware_numbering_and_layout() {
        let mut v = FakeVesc::new(FakeVescConfig {
            major: 2,
            minor: 18,
            ..FakeVescConfig::default()
        })
        .unwrap();
        let old = v.dialect();
        v.push(&Command::Alive.encode_frame(&old).unwrap(), 0.1);
        assert_eq!(v.count(CommandKind::Alive), 1);
        // The current ALIVE ID means something else to FW 2.18.
        v.push(&frame(Command::Alive), 0.2);
        assert_eq!((v.count(CommandKind::Alive), v.undecodable()), (1, 1));
        let reply = v.push(&frame(Command::FwVersion), 0.3);
        assert_eq!(reply, crate::vesc::encode(&[0, 2, 18]).unwrap());
        let reply = v.push(&frame(Command::GetValues), 0.3);
        let payload = &Decoder::new().push(&reply)[0];
        assert_eq!(payload.len(), crate::vesc::command::VALUES_LEN_FW2);
    }

    #[test]
    fn bad_settings_are_refused() {
        for config in [
            FakeVescConfig {
                major: 1,
                ..FakeVescConfig::default()
            },
            FakeVescConfig {
                timeout: -1.0,
                ..FakeVescConfig::default()
            },
            FakeVescConfig {
                timeout_brake_current: f64::NAN,
                ..FakeVescConfig::default()
            },
        ] {
            assert!(FakeVesc::new(config).is_err());
        }
    }

    #[test]
    fn unencodable_telemetry_is_counted_not_sent() {
        let mut v = FakeVesc::new(FakeVescConfig::default()).unwrap();
        v.telemetry_mut().voltage_in = f64::NAN;
        assert!(v.push(&frame(Command::GetValues), 0.0).is_empty());
        assert_eq!(v.encode_errors(), 1);
    }
}
