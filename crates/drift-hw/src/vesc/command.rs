//! VESC commands and replies (protocols.md §1.4–1.8): payload encodings, with the firmware's
//! scales, and the decoders of the FW_VERSION, GET_VALUES and GET_IMU_DATA replies.
//!
//! Payloads start with the command ID; [`packet`](super::packet) frames them. All multi-byte
//! integers are big-endian. The firmware's "float16/float32" are scaled integers; only the IMU
//! reply carries real (IEEE-like) floats.

use crate::error::{Error, Result};
use crate::units;
use crate::wire::Reader;

/// Command IDs of the current firmware numbering (FW ≥ 3.7, `COMM_PACKET_ID` in `datatypes.h`).
pub mod id {
    /// `COMM_FW_VERSION`.
    pub const FW_VERSION: u8 = 0;
    /// `COMM_GET_VALUES`.
    pub const GET_VALUES: u8 = 4;
    /// `COMM_SET_DUTY`.
    pub const SET_DUTY: u8 = 5;
    /// `COMM_SET_CURRENT`.
    pub const SET_CURRENT: u8 = 6;
    /// `COMM_SET_CURRENT_BRAKE`.
    pub const SET_CURRENT_BRAKE: u8 = 7;
    /// `COMM_SET_RPM`.
    pub const SET_RPM: u8 = 8;
    /// `COMM_SET_SERVO_POS` (11 before FW 3.7).
    pub const SET_SERVO_POS: u8 = 12;
    /// `COMM_ALIVE` (29 before FW 3.7).
    pub const ALIVE: u8 = 30;
    /// `COMM_GET_IMU_DATA`.
    pub const GET_IMU_DATA: u8 = 65;
    /// `COMM_SET_SERVO_POS` on FW ≤ 3.6.
    pub const LEGACY_SET_SERVO_POS: u8 = 11;
    /// `COMM_ALIVE` on FW ≤ 3.6.
    pub const LEGACY_ALIVE: u8 = 29;
}

/// Length of a GET_VALUES payload in the FW 2.x layout, ID included \[bytes\].
pub const VALUES_LEN_FW2: usize = 56;
/// Length of the part of a FW ≥ 3 GET_VALUES payload present in every 3.x and later firmware,
/// ID included (up to and including the fault code) \[bytes\].
pub const VALUES_LEN_FW3_BASE: usize = 54;
/// Length of a current-firmware (≥ 5.03) GET_VALUES payload, ID included \[bytes\].
pub const VALUES_LEN_CURRENT: usize = 74;

/// The GET_VALUES field layout of a firmware generation (protocols.md §1.7).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ValuesLayout {
    /// FW 2.x: seven temperatures (MOS1–6, PCB), no motor temperature, no d/q currents.
    /// 56-byte payload.
    Fw2,
    /// FW 3.0 and later: 54 bytes always, then the optional tail (PID position, controller
    /// ID, MOS1–3 temperatures, vd/vq, status), each field taken only if its bytes are present.
    Fw3,
}

/// What a firmware version changes in the protocol: command IDs and the GET_VALUES layout.
///
/// Learn it from the FW_VERSION reply ([`Dialect::for_firmware`]); [`Dialect::default`] is the
/// current firmware.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Dialect {
    /// Firmware major version.
    pub major: u8,
    /// Firmware minor version (3.07 is major 3, minor 7).
    pub minor: u8,
}

impl Default for Dialect {
    /// Current firmware (the numbering and layout of FW ≥ 5.03).
    fn default() -> Self {
        Self { major: 6, minor: 0 }
    }
}

impl Dialect {
    /// The dialect of firmware `major.minor`.
    ///
    /// FW ≤ 3.6 numbers every command from 10 on one lower (SET_SERVO_POS 11, ALIVE 29); the
    /// dialect adapts to that. FW 2.x has its own GET_VALUES layout.
    ///
    /// # Errors
    /// [`Error::UnsupportedFirmware`] for FW 1.x and older, whose layouts are not documented.
    pub fn for_firmware(major: u8, minor: u8) -> Result<Self> {
        if major < 2 {
            return Err(Error::UnsupportedFirmware {
                major,
                minor,
                reason: "firmware before 2.0 has an undocumented GET_VALUES layout",
            });
        }
        Ok(Self { major, minor })
    }

    /// The dialect of the firmware that sent `version`.
    ///
    /// # Errors
    /// As [`for_firmware`](Self::for_firmware).
    pub fn for_version(version: &FwVersion) -> Result<Self> {
        Self::for_firmware(version.major, version.minor)
    }

    /// Whether this firmware uses the numbering before FW 3.7 (`COMM_SET_HANDBRAKE` absent).
    #[must_use]
    pub fn legacy_ids(&self) -> bool {
        (self.major, self.minor) < (3, 7)
    }

    /// The GET_VALUES layout of this firmware.
    #[must_use]
    pub fn values_layout(&self) -> ValuesLayout {
        if self.major < 3 {
            ValuesLayout::Fw2
        } else {
            ValuesLayout::Fw3
        }
    }

    /// The ID this firmware gives `command`.
    ///
    /// # Errors
    /// [`Error::UnsupportedFirmware`] for GET_IMU_DATA on FW ≤ 3.6 (its ID is only known in
    /// the current numbering).
    pub fn command_id(&self, command: &Command) -> Result<u8> {
        let legacy = self.legacy_ids();
        Ok(match command {
            Command::FwVersion => id::FW_VERSION,
            Command::GetValues => id::GET_VALUES,
            Command::SetDuty { .. } => id::SET_DUTY,
            Command::SetCurrent { .. } => id::SET_CURRENT,
            Command::SetCurrentBrake { .. } => id::SET_CURRENT_BRAKE,
            Command::SetRpm { .. } => id::SET_RPM,
            Command::SetServoPos { .. } if legacy => id::LEGACY_SET_SERVO_POS,
            Command::SetServoPos { .. } => id::SET_SERVO_POS,
            Command::Alive if legacy => id::LEGACY_ALIVE,
            Command::Alive => id::ALIVE,
            Command::GetImuData { .. } if legacy => {
                return Err(Error::UnsupportedFirmware {
                    major: self.major,
                    minor: self.minor,
                    reason: "GET_IMU_DATA needs the command numbering of FW 3.7 or later",
                });
            }
            Command::GetImuData { .. } => id::GET_IMU_DATA,
        })
    }
}

/// A request to the VESC. Setters produce no reply; the `Get…`/`FwVersion` requests do.
///
/// Arguments are in the firmware's units (ERPM, amperes, the servo's 0…1 range);
/// [`CarConfig`](crate::CarConfig) converts from the controller's SI values.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Command {
    /// `COMM_FW_VERSION`: ask for the firmware version ([`FwVersion`]).
    FwVersion,
    /// `COMM_GET_VALUES`: ask for telemetry ([`Values`]).
    GetValues,
    /// `COMM_SET_DUTY`: duty-cycle control, int32 × 100 000. Resets the command timeout.
    SetDuty {
        /// Duty cycle, −1…1 \[1\].
        duty: f64,
    },
    /// `COMM_SET_CURRENT`: motor current control, int32 × 1000. Resets the command timeout.
    /// `SetCurrent { current: 0.0 }` lets the motor coast.
    SetCurrent {
        /// Motor current \[A\].
        current: f64,
    },
    /// `COMM_SET_CURRENT_BRAKE`: braking current, int32 × 1000. Resets the command timeout.
    SetCurrentBrake {
        /// Brake current \[A\].
        current: f64,
    },
    /// `COMM_SET_RPM`: speed control, int32 ERPM unscaled. Resets the command timeout. Below
    /// the firmware's minimum ERPM (900 by default), and at 0, this is a duty-0 brake.
    SetRpm {
        /// Electrical speed \[ERPM\].
        speed_erpm: i32,
    },
    /// `COMM_SET_SERVO_POS`: servo output, int16 × 1000. Does **not** reset the command
    /// timeout; works only with the app's `servo_out_enable`.
    SetServoPos {
        /// Servo position, 0…1 (pulse 1000…2000 µs) \[1\].
        position: f64,
    },
    /// `COMM_ALIVE`: resets the command timeout. Tie it to the control loop's liveness.
    Alive,
    /// `COMM_GET_IMU_DATA`: ask for the IMU fields whose bits are set in `mask`
    /// ([`ImuData`]).
    GetImuData {
        /// Field mask ([`ImuData::ALL`] for everything, [`ImuData::GYRO`] for the rates).
        mask: u16,
    },
}

/// `value × scale`, rounded to the nearest integer, if it is finite and fits an i32.
fn scaled_i32(name: &'static str, value: f64, scale: f64) -> Result<i32> {
    let x = (value * scale).round();
    if x.is_finite() && x >= f64::from(i32::MIN) && x <= f64::from(i32::MAX) {
        // In range and integral: the cast is exact.
        #[expect(clippy::cast_possible_truncation, reason = "range checked just above")]
        Ok(x as i32)
    } else {
        Err(Error::InvalidCommand {
            name,
            value,
            reason: "must be finite and its scaled value must fit an i32",
        })
    }
}

impl Command {
    /// Appends this command's payload (ID first) to `out`.
    ///
    /// Scaled arguments are rounded to the nearest wire unit (0.5304 → 530).
    ///
    /// # Errors
    /// [`Error::InvalidCommand`] for a non-finite or out-of-range argument (a servo position
    /// outside 0…1, a duty outside −1…1); [`Error::UnsupportedFirmware`] as
    /// [`Dialect::command_id`].
    pub fn encode_payload_into(&self, dialect: &Dialect, out: &mut Vec<u8>) -> Result<()> {
        let command_id = dialect.command_id(self)?;
        let mut args = [0u8; 4];
        let args: &[u8] = match *self {
            Command::FwVersion | Command::GetValues | Command::Alive => &[],
            Command::SetDuty { duty } => {
                if !(-1.0..=1.0).contains(&duty) {
                    return Err(Error::InvalidCommand {
                        name: "duty",
                        value: duty,
                        reason: "must be within [-1, 1]",
                    });
                }
                args = scaled_i32("duty", duty, 100_000.0)?.to_be_bytes();
                &args
            }
            Command::SetCurrent { current } => {
                args = scaled_i32("current", current, 1000.0)?.to_be_bytes();
                &args
            }
            Command::SetCurrentBrake { current } => {
                args = scaled_i32("current", current, 1000.0)?.to_be_bytes();
                &args
            }
            Command::SetRpm { speed_erpm } => {
                args = speed_erpm.to_be_bytes();
                &args
            }
            Command::SetServoPos { position } => {
                if !(0.0..=1.0).contains(&position) {
                    return Err(Error::InvalidCommand {
                        name: "servo_position",
                        value: position,
                        reason: "must be within [0, 1]",
                    });
                }
                // 0…1000 fits an i16.
                let raw = i16::try_from(scaled_i32("servo_position", position, 1000.0)?)
                    .unwrap_or(i16::MAX);
                args[..2].copy_from_slice(&raw.to_be_bytes());
                &args[..2]
            }
            Command::GetImuData { mask } => {
                args[..2].copy_from_slice(&mask.to_be_bytes());
                &args[..2]
            }
        };
        out.push(command_id);
        out.extend_from_slice(args);
        Ok(())
    }

    /// This command's payload (ID first).
    ///
    /// # Errors
    /// As [`encode_payload_into`](Self::encode_payload_into).
    pub fn encode_payload(&self, dialect: &Dialect) -> Result<Vec<u8>> {
        let mut out = Vec::with_capacity(5);
        self.encode_payload_into(dialect, &mut out)?;
        Ok(out)
    }

    /// This command as a complete frame, ready for the serial port.
    ///
    /// # Errors
    /// As [`encode_payload_into`](Self::encode_payload_into).
    pub fn encode_frame(&self, dialect: &Dialect) -> Result<Vec<u8>> {
        super::packet::encode(&self.encode_payload(dialect)?)
    }
}

impl Command {
    /// Decodes a command payload (ID first) as firmware `dialect` reads it: the inverse of
    /// [`encode_payload_into`](Self::encode_payload_into), for a fake VESC or a bus sniffer.
    ///
    /// Scaled arguments come back in their units (`SetCurrent` int32 5000 → 5.0 A). Bytes after
    /// the arguments are ignored, as the firmware ignores them. Values outside the encoder's
    /// range (a servo position of 1.2, a duty of 3) are returned as sent; the firmware clamps
    /// them where it uses them.
    ///
    /// # Errors
    /// [`Error::EmptyPayload`]; [`Error::Truncated`] for missing arguments;
    /// [`Error::Malformed`] for a command ID this crate does not model in `dialect`'s numbering.
    pub fn decode(payload: &[u8], dialect: &Dialect) -> Result<Self> {
        let legacy = dialect.legacy_ids();
        let mut r = Reader::new(payload);
        let command_id = r.u8("command ID").map_err(|_| Error::EmptyPayload)?;
        Ok(match command_id {
            id::FW_VERSION => Command::FwVersion,
            id::GET_VALUES => Command::GetValues,
            id::SET_DUTY => Command::SetDuty {
                duty: scaled32(&mut r, "duty", 100_000.0)?,
            },
            id::SET_CURRENT => Command::SetCurrent {
                current: scaled32(&mut r, "current", 1000.0)?,
            },
            id::SET_CURRENT_BRAKE => Command::SetCurrentBrake {
                current: scaled32(&mut r, "current", 1000.0)?,
            },
            id::SET_RPM => Command::SetRpm {
                speed_erpm: r.i32_be("speed_erpm")?,
            },
            id::LEGACY_SET_SERVO_POS if legacy => Command::SetServoPos {
                position: scaled16(&mut r, "servo_position", 1000.0)?,
            },
            id::SET_SERVO_POS if !legacy => Command::SetServoPos {
                position: scaled16(&mut r, "servo_position", 1000.0)?,
            },
            id::LEGACY_ALIVE if legacy => Command::Alive,
            id::ALIVE if !legacy => Command::Alive,
            id::GET_IMU_DATA if !legacy => Command::GetImuData {
                mask: r.u16_be("IMU mask")?,
            },
            other => {
                return Err(Error::Malformed {
                    what: "command ID",
                    offset: 0,
                    reason: format!(
                        "{other} is not a command of this crate in the numbering of FW {}.{:02}",
                        dialect.major, dialect.minor
                    ),
                });
            }
        })
    }
}

/// Checks that a reply payload starts with `expected` and returns a reader past the ID.
fn reply_reader(payload: &[u8], expected: u8) -> Result<Reader<'_>> {
    let mut r = Reader::new(payload);
    let found = r.u8("command ID").map_err(|_| Error::EmptyPayload)?;
    if found == expected {
        Ok(r)
    } else {
        Err(Error::UnexpectedReply { expected, found })
    }
}

/// The COMM_FW_VERSION reply: `[0][major][minor][HW name NUL-terminated][UUID 12 B]…`.
///
/// FW 2.18 sends only the first three bytes; everything after them is optional here.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct FwVersion {
    /// Firmware major version.
    pub major: u8,
    /// Firmware minor version (3.07 is minor 7, 6.05 minor 5).
    pub minor: u8,
    /// Hardware name (for example "60"), if sent.
    pub hardware_name: Option<String>,
    /// The MCU's unique ID, if sent.
    pub uuid: Option<[u8; 12]>,
}

impl FwVersion {
    /// Decodes a FW_VERSION reply payload (ID first).
    ///
    /// # Errors
    /// [`Error::UnexpectedReply`] for another ID, [`Error::Truncated`] without major and minor.
    pub fn decode(payload: &[u8]) -> Result<Self> {
        let mut r = reply_reader(payload, id::FW_VERSION)?;
        let major = r.u8("firmware major version")?;
        let minor = r.u8("firmware minor version")?;
        let hardware_name = r.c_string("hardware name").ok();
        let uuid = hardware_name
            .as_ref()
            .and_then(|_| r.array::<12>("UUID").ok());
        Ok(Self {
            major,
            minor,
            hardware_name,
            uuid,
        })
    }
}

/// The status byte of GET_VALUES (FW ≥ 5.03).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct ValuesStatus {
    /// The command timeout has expired: the motor is braking with the timeout brake current.
    pub timeout_active: bool,
    /// The kill switch is active.
    pub kill_switch_active: bool,
}

/// The COMM_GET_VALUES reply, each field scaled to its unit (protocols.md §1.7).
///
/// Fields that a firmware generation does not send are `None`. The energy counters are
/// read-and-reset averages or running totals kept by the firmware.
#[derive(Debug, Clone, PartialEq)]
pub struct Values {
    /// MOSFET temperature (filtered) \[°C\]; FW 2.x: the hottest of MOS1–6.
    pub temp_fet_degc: f64,
    /// Motor temperature \[°C\] (FW ≥ 3).
    pub temp_motor_degc: Option<f64>,
    /// Average motor current since the last read \[A\].
    pub current_motor: f64,
    /// Average input (battery) current since the last read \[A\].
    pub current_in: f64,
    /// Average d-axis current \[A\] (FW ≥ 3).
    pub current_d: Option<f64>,
    /// Average q-axis current \[A\] (FW ≥ 3).
    pub current_q: Option<f64>,
    /// Duty cycle now, −1…1 \[1\].
    pub duty: f64,
    /// Electrical speed \[ERPM\].
    pub speed_erpm: i32,
    /// Input voltage \[V\].
    pub voltage_in: f64,
    /// Charge drawn \[A·h\].
    pub charge_drawn_ah: f64,
    /// Charge regenerated \[A·h\].
    pub charge_regen_ah: f64,
    /// Energy drawn \[W·h\].
    pub energy_drawn_wh: f64,
    /// Energy regenerated \[W·h\].
    pub energy_regen_wh: f64,
    /// Tachometer, 6 counts per electrical revolution (signed) \[counts\].
    pub tachometer: i32,
    /// Absolute tachometer \[counts\].
    pub tachometer_abs: i32,
    /// Fault code (`mc_fault_code`; 0 = none, see [`fault_name`]).
    pub fault_code: u8,
    /// PID position \[deg\] (FW ≥ 3.34).
    pub position_deg: Option<f64>,
    /// Controller (CAN) ID (FW ≥ 3.34).
    pub controller_id: Option<u8>,
    /// PCB temperature \[°C\] (FW 2.x only).
    pub temp_pcb_degc: Option<f64>,
    /// MOSFET temperatures MOS1, MOS2, MOS3 \[°C\] (FW ≥ 3.48).
    pub temp_mos_degc: Option<[f64; 3]>,
    /// Average d-axis voltage \[V\] (FW ≥ 3.48).
    pub voltage_d: Option<f64>,
    /// Average q-axis voltage \[V\] (FW ≥ 3.48).
    pub voltage_q: Option<f64>,
    /// Status byte (FW ≥ 5.03).
    pub status: Option<ValuesStatus>,
}

/// The name of a documented `mc_fault_code`, or `None` for a code this crate does not name.
#[must_use]
pub fn fault_name(code: u8) -> Option<&'static str> {
    Some(match code {
        0 => "NONE",
        1 => "OVER_VOLTAGE",
        2 => "UNDER_VOLTAGE",
        3 => "DRV",
        4 => "ABS_OVER_CURRENT",
        5 => "OVER_TEMP_FET",
        6 => "OVER_TEMP_MOTOR",
        33 => "ABS_OVERSPEED",
        _ => return None,
    })
}

fn scaled16(r: &mut Reader<'_>, what: &'static str, scale: f64) -> Result<f64> {
    Ok(f64::from(r.i16_be(what)?) / scale)
}

fn scaled32(r: &mut Reader<'_>, what: &'static str, scale: f64) -> Result<f64> {
    Ok(f64::from(r.i32_be(what)?) / scale)
}

impl Values {
    /// Decodes a GET_VALUES reply payload (ID first) in `layout`.
    ///
    /// FW ≥ 3: the first [`VALUES_LEN_FW3_BASE`] bytes are required; each tail field is taken
    /// only if all its bytes are present (as VESC Tool does), and bytes after the last known
    /// field are ignored. FW 2.x: the [`VALUES_LEN_FW2`] bytes are required.
    ///
    /// # Errors
    /// [`Error::UnexpectedReply`] for another ID, [`Error::Truncated`] for a payload shorter
    /// than the required part.
    pub fn decode(payload: &[u8], layout: ValuesLayout) -> Result<Self> {
        let mut r = reply_reader(payload, id::GET_VALUES)?;
        match layout {
            ValuesLayout::Fw3 => Self::decode_fw3(&mut r),
            ValuesLayout::Fw2 => Self::decode_fw2(&mut r),
        }
    }

    fn decode_fw3(r: &mut Reader<'_>) -> Result<Self> {
        let temp_fet_degc = scaled16(r, "temp_fet", 10.0)?;
        let temp_motor_degc = Some(scaled16(r, "temp_motor", 10.0)?);
        let current_motor = scaled32(r, "current_motor", 100.0)?;
        let current_in = scaled32(r, "current_in", 100.0)?;
        let current_d = Some(scaled32(r, "current_d", 100.0)?);
        let current_q = Some(scaled32(r, "current_q", 100.0)?);
        let duty = scaled16(r, "duty", 1000.0)?;
        let speed_erpm = r.i32_be("speed_erpm")?;
        let voltage_in = scaled16(r, "voltage_in", 10.0)?;
        let charge_drawn_ah = scaled32(r, "charge_drawn", 1e4)?;
        let charge_regen_ah = scaled32(r, "charge_regen", 1e4)?;
        let energy_drawn_wh = scaled32(r, "energy_drawn", 1e4)?;
        let energy_regen_wh = scaled32(r, "energy_regen", 1e4)?;
        let tachometer = r.i32_be("tachometer")?;
        let tachometer_abs = r.i32_be("tachometer_abs")?;
        let fault_code = r.u8("fault_code")?;
        // The optional tail: each field only if its bytes are all there.
        let position_deg = (r.remaining() >= 4)
            .then(|| scaled32(r, "position", 1e6))
            .transpose()?;
        let controller_id = (r.remaining() >= 1)
            .then(|| r.u8("controller_id"))
            .transpose()?;
        let temp_mos_degc = if r.remaining() >= 6 {
            Some([
                scaled16(r, "temp_mos1", 10.0)?,
                scaled16(r, "temp_mos2", 10.0)?,
                scaled16(r, "temp_mos3", 10.0)?,
            ])
        } else {
            None
        };
        let (voltage_d, voltage_q) = if r.remaining() >= 8 {
            (
                Some(scaled32(r, "voltage_d", 1000.0)?),
                Some(scaled32(r, "voltage_q", 1000.0)?),
            )
        } else {
            (None, None)
        };
        let status = (r.remaining() >= 1)
            .then(|| r.u8("status"))
            .transpose()?
            .map(|s| ValuesStatus {
                timeout_active: s & 0x01 != 0,
                kill_switch_active: s & 0x02 != 0,
            });
        Ok(Self {
            temp_fet_degc,
            temp_motor_degc,
            current_motor,
            current_in,
            current_d,
            current_q,
            duty,
            speed_erpm,
            voltage_in,
            charge_drawn_ah,
            charge_regen_ah,
            energy_drawn_wh,
            energy_regen_wh,
            tachometer,
            tachometer_abs,
            fault_code,
            position_deg,
            controller_id,
            temp_pcb_degc: None,
            temp_mos_degc,
            voltage_d,
            voltage_q,
            status,
        })
    }

    fn decode_fw2(r: &mut Reader<'_>) -> Result<Self> {
        let mut temp_fet_degc = f64::NEG_INFINITY;
        for _ in 0..6 {
            temp_fet_degc = temp_fet_degc.max(scaled16(r, "temp_mos", 10.0)?);
        }
        let temp_pcb_degc = Some(scaled16(r, "temp_pcb", 10.0)?);
        let current_motor = scaled32(r, "current_motor", 100.0)?;
        let current_in = scaled32(r, "current_in", 100.0)?;
        let duty = scaled16(r, "duty", 1000.0)?;
        let speed_erpm = r.i32_be("speed_erpm")?;
        let voltage_in = scaled16(r, "voltage_in", 10.0)?;
        let charge_drawn_ah = scaled32(r, "charge_drawn", 1e4)?;
        let charge_regen_ah = scaled32(r, "charge_regen", 1e4)?;
        let energy_drawn_wh = scaled32(r, "energy_drawn", 1e4)?;
        let energy_regen_wh = scaled32(r, "energy_regen", 1e4)?;
        let tachometer = r.i32_be("tachometer")?;
        let tachometer_abs = r.i32_be("tachometer_abs")?;
        let fault_code = r.u8("fault_code")?;
        Ok(Self {
            temp_fet_degc,
            temp_motor_degc: None,
            current_motor,
            current_in,
            current_d: None,
            current_q: None,
            duty,
            speed_erpm,
            voltage_in,
            charge_drawn_ah,
            charge_regen_ah,
            energy_drawn_wh,
            energy_regen_wh,
            tachometer,
            tachometer_abs,
            fault_code,
            position_deg: None,
            controller_id: None,
            temp_pcb_degc,
            temp_mos_degc: None,
            voltage_d: None,
            voltage_q: None,
            status: None,
        })
    }
}

/// The COMM_GET_IMU_DATA reply: `[65][mask u16]`, one float per set mask bit, then the
/// controller ID (protocols.md §1.8). Fields whose bit was not set are `None`.
///
/// Axes are the VESC board's; the car config says how the board is mounted
/// ([`CarConfig::yaw_rate`](crate::CarConfig::yaw_rate)).
#[derive(Debug, Clone, PartialEq, Default)]
pub struct ImuData {
    /// The mask the reply carries.
    pub mask: u16,
    /// Roll, pitch, yaw of the firmware's AHRS \[rad\] (bits 0–2).
    pub attitude: [Option<f64>; 3],
    /// Acceleration x, y, z \[g\] (bits 3–5).
    pub accel_g: [Option<f64>; 3],
    /// Angular rate x, y, z \[deg/s\] (bits 6–8).
    pub gyro_dps: [Option<f64>; 3],
    /// Magnetic field x, y, z \[µT\] (bits 9–11).
    pub mag_ut: [Option<f64>; 3],
    /// Attitude quaternion w, x, y, z \[1\] (bits 12–15).
    pub quaternion: [Option<f64>; 4],
    /// Controller (CAN) ID, if sent.
    pub controller_id: Option<u8>,
}

impl ImuData {
    /// Mask of every field.
    pub const ALL: u16 = 0xFFFF;
    /// Mask of the three angular rates (bits 6–8).
    pub const GYRO: u16 = 0b111 << 6;

    /// Decodes a GET_IMU_DATA reply payload (ID first).
    ///
    /// Floats are `float32_auto` (IEEE-754 binary32, big-endian, subnormals read as 0).
    ///
    /// # Errors
    /// [`Error::UnexpectedReply`] for another ID, [`Error::Truncated`] when a masked field is
    /// missing, [`Error::Malformed`] for a non-finite value.
    pub fn decode(payload: &[u8]) -> Result<Self> {
        let mut r = reply_reader(payload, id::GET_IMU_DATA)?;
        let mask = r.u16_be("IMU mask")?;
        let mut values = [None; 16];
        for (bit, value) in values.iter_mut().enumerate() {
            if mask & (1 << bit) != 0 {
                let offset = r.position();
                let x = f32::from_bits(r.u32_be("IMU value")?);
                if !x.is_finite() {
                    return Err(Error::Malformed {
                        what: "IMU value",
                        offset,
                        reason: format!("non-finite value of mask bit {bit}"),
                    });
                }
                *value = Some(if x.is_subnormal() { 0.0 } else { f64::from(x) });
            }
        }
        let controller_id = r.u8("controller_id").ok();
        let v = |i: usize| values.get(i).copied().flatten();
        Ok(Self {
            mask,
            attitude: [v(0), v(1), v(2)],
            accel_g: [v(3), v(4), v(5)],
            gyro_dps: [v(6), v(7), v(8)],
            mag_ut: [v(9), v(10), v(11)],
            quaternion: [v(12), v(13), v(14), v(15)],
            controller_id,
        })
    }

    /// The board's z angular rate \[rad/s\], if the reply carries it (bit 8).
    #[must_use]
    pub fn yaw_rate(&self) -> Option<f64> {
        self.gyro_dps[2].map(units::deg_to_rad)
    }
}

/// `value × scale`, rounded to the nearest integer, if it is finite and fits an i16.
fn scaled_i16(name: &'static str, value: f64, scale: f64) -> Result<i16> {
    i16::try_from(scaled_i32(name, value, scale)?).map_err(|_| Error::InvalidCommand {
        name,
        value,
        reason: "must be finite and its scaled value must fit an i16",
    })
}

fn put16(out: &mut Vec<u8>, name: &'static str, value: f64, scale: f64) -> Result<()> {
    out.extend_from_slice(&scaled_i16(name, value, scale)?.to_be_bytes());
    Ok(())
}

fn put32(out: &mut Vec<u8>, name: &'static str, value: f64, scale: f64) -> Result<()> {
    out.extend_from_slice(&scaled_i32(name, value, scale)?.to_be_bytes());
    Ok(())
}

impl FwVersion {
    /// Appends this reply's payload (ID first) to `out`: `[0][major][minor]`, then, if
    /// [`hardware_name`](Self::hardware_name) is set, the name NUL-terminated and, if
    /// [`uuid`](Self::uuid) is also set, the UUID followed by the rest of the current
    /// firmware's reply zeroed (8 flag bytes, an empty FW name, hw_crc 0), which decoders
    /// must skip. The inverse of [`decode`](Self::decode).
    ///
    /// # Errors
    /// [`Error::Malformed`] for a hardware name containing a NUL byte.
    pub fn encode_payload_into(&self, out: &mut Vec<u8>) -> Result<()> {
        out.extend_from_slice(&[id::FW_VERSION, self.major, self.minor]);
        if let Some(name) = &self.hardware_name {
            if let Some(offset) = name.bytes().position(|b| b == 0) {
                return Err(Error::Malformed {
                    what: "hardware name",
                    offset,
                    reason: "contains a NUL byte".to_owned(),
                });
            }
            out.extend_from_slice(name.as_bytes());
            out.push(0);
            if let Some(uuid) = &self.uuid {
                out.extend_from_slice(uuid);
                // pairing_done, FW_TEST_VERSION, HW_TYPE, custom config count, phase filters,
                // QML hw, QML app, NRF flags; the FW name (empty); hw_crc.
                out.extend_from_slice(&[0; 8]);
                out.push(0);
                out.extend_from_slice(&[0; 4]);
            }
        }
        Ok(())
    }

    /// This reply's payload (ID first).
    ///
    /// # Errors
    /// As [`encode_payload_into`](Self::encode_payload_into).
    pub fn encode_payload(&self) -> Result<Vec<u8>> {
        let mut out = Vec::with_capacity(40);
        self.encode_payload_into(&mut out)?;
        Ok(out)
    }
}

impl Values {
    /// Appends this reply's payload (ID first) in `layout` to `out`: the inverse of
    /// [`decode`](Self::decode), as the firmware's `COMM_GET_VALUES` writes it.
    ///
    /// Scaled fields are rounded to the nearest wire unit (the firmware truncates toward zero;
    /// on values that came from the wire both give the same integer).
    ///
    /// [`ValuesLayout::Fw3`]: fields that layout needs and that are `None` (motor temperature,
    /// d/q currents) are written as 0; the optional tail is written in order up to the first
    /// absent field (position, controller ID, MOS1–3, vd and vq, status), so a value with
    /// every field set gives the current firmware's 74 bytes. [`ValuesLayout::Fw2`]: MOS1–6
    /// are all [`temp_fet_degc`](Self::temp_fet_degc), the PCB temperature is
    /// [`temp_pcb_degc`](Self::temp_pcb_degc) or else the FET temperature; 56 bytes.
    ///
    /// # Errors
    /// [`Error::InvalidCommand`] naming a field that is non-finite or whose scaled value does
    /// not fit its wire integer (a temperature above 3276.7 °C, say).
    pub fn encode_payload_into(&self, layout: ValuesLayout, out: &mut Vec<u8>) -> Result<()> {
        out.push(id::GET_VALUES);
        match layout {
            ValuesLayout::Fw3 => {
                put16(out, "temp_fet", self.temp_fet_degc, 10.0)?;
                put16(out, "temp_motor", self.temp_motor_degc.unwrap_or(0.0), 10.0)?;
                put32(out, "current_motor", self.current_motor, 100.0)?;
                put32(out, "current_in", self.current_in, 100.0)?;
                put32(out, "current_d", self.current_d.unwrap_or(0.0), 100.0)?;
                put32(out, "current_q", self.current_q.unwrap_or(0.0), 100.0)?;
            }
            ValuesLayout::Fw2 => {
                for _ in 0..6 {
                    put16(out, "temp_mos", self.temp_fet_degc, 10.0)?;
                }
                let pcb = self.temp_pcb_degc.unwrap_or(self.temp_fet_degc);
                put16(out, "temp_pcb", pcb, 10.0)?;
                put32(out, "current_motor", self.current_motor, 100.0)?;
                put32(out, "current_in", self.current_in, 100.0)?;
            }
        }
        put16(out, "duty", self.duty, 1000.0)?;
        out.extend_from_slice(&self.speed_erpm.to_be_bytes());
        put16(out, "voltage_in", self.voltage_in, 10.0)?;
        put32(out, "charge_drawn", self.charge_drawn_ah, 1e4)?;
        put32(out, "charge_regen", self.charge_regen_ah, 1e4)?;
        put32(out, "energy_drawn", self.energy_drawn_wh, 1e4)?;
        put32(out, "energy_regen", self.energy_regen_wh, 1e4)?;
        out.extend_from_slice(&self.tachometer.to_be_bytes());
        out.extend_from_slice(&self.tachometer_abs.to_be_bytes());
        out.push(self.fault_code);
        if layout == ValuesLayout::Fw2 {
            return Ok(());
        }
        let Some(position) = self.position_deg else {
            return Ok(());
        };
        put32(out, "position", position, 1e6)?;
        let Some(controller_id) = self.controller_id else {
            return Ok(());
        };
        out.push(controller_id);
        let Some(mos) = self.temp_mos_degc else {
            return Ok(());
        };
        for t in mos {
            put16(out, "temp_mos", t, 10.0)?;
        }
        let (Some(vd), Some(vq)) = (self.voltage_d, self.voltage_q) else {
            return Ok(());
        };
        put32(out, "voltage_d", vd, 1000.0)?;
        put32(out, "voltage_q", vq, 1000.0)?;
        if let Some(status) = self.status {
            out.push(u8::from(status.timeout_active) | u8::from(status.kill_switch_active) << 1);
        }
        Ok(())
    }

    /// This reply's payload (ID first) in `layout`.
    ///
    /// # Errors
    /// As [`encode_payload_into`](Self::encode_payload_into).
    pub fn encode_payload(&self, layout: ValuesLayout) -> Result<Vec<u8>> {
        let mut out = Vec::with_capacity(VALUES_LEN_CURRENT);
        self.encode_payload_into(layout, &mut out)?;
        Ok(out)
    }
}

impl ImuData {
    /// Appends this reply's payload (ID first) to `out`: `[65][mask]`, one `float32_auto` for
    /// each set bit of [`mask`](Self::mask) in bit order, then the controller ID if set. The
    /// inverse of [`decode`](Self::decode).
    ///
    /// # Errors
    /// [`Error::InvalidCommand`] for a field whose mask bit is set and that is `None`, or that
    /// is not finite as an f32.
    pub fn encode_payload_into(&self, out: &mut Vec<u8>) -> Result<()> {
        out.push(id::GET_IMU_DATA);
        out.extend_from_slice(&self.mask.to_be_bytes());
        let fields = self
            .attitude
            .iter()
            .chain(&self.accel_g)
            .chain(&self.gyro_dps)
            .chain(&self.mag_ut)
            .chain(&self.quaternion);
        for (bit, field) in fields.enumerate() {
            if self.mask & (1 << bit) == 0 {
                continue;
            }
            let value = field.unwrap_or(f64::NAN);
            // Rounding to the wire's f32 is the intent.
            #[allow(
                clippy::cast_possible_truncation,
                reason = "f64 to the wire's binary32, rounded to nearest"
            )]
            let x = value as f32;
            if !x.is_finite() {
                return Err(Error::InvalidCommand {
                    name: "IMU value",
                    value,
                    reason: "a field whose mask bit is set must be present and finite as an f32",
                });
            }
            out.extend_from_slice(&x.to_bits().to_be_bytes());
        }
        if let Some(controller_id) = self.controller_id {
            out.push(controller_id);
        }
        Ok(())
    }

    /// This reply's payload (ID first).
    ///
    /// # Errors
    /// As [`encode_payload_into`](Self::encode_payload_into).
    pub fn encode_payload(&self) -> Result<Vec<u8>> {
        let mut out = Vec::with_capacity(3 + 16 * 4 + 1);
        self.encode_payload_into(&mut out)?;
        Ok(out)
    }
}

/// A decoded reply.
#[derive(Debug, Clone, PartialEq)]
pub enum Reply {
    /// COMM_FW_VERSION.
    FwVersion(FwVersion),
    /// COMM_GET_VALUES.
    Values(Values),
    /// COMM_GET_IMU_DATA.
    Imu(ImuData),
    /// A payload with another command ID (for example a COMM_PRINT message).
    Other {
        /// Its command ID.
        id: u8,
    },
}

impl Reply {
    /// Decodes any reply payload (ID first) of firmware `dialect`.
    ///
    /// # Errors
    /// [`Error::EmptyPayload`], or the errors of the reply's decoder.
    pub fn decode(payload: &[u8], dialect: &Dialect) -> Result<Self> {
        match payload.first() {
            None => Err(Error::EmptyPayload),
            Some(&id::FW_VERSION) => FwVersion::decode(payload).map(Reply::FwVersion),
            Some(&id::GET_VALUES) => {
                Values::decode(payload, dialect.values_layout()).map(Reply::Values)
            }
            Some(&id::GET_IMU_DATA) if !dialect.legacy_ids() => {
                ImuData::decode(payload).map(Reply::Imu)
            }
            Some(&id) => Ok(Reply::Other { id }),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn legacy_firmware_shifts_ids() {
        let old = Dialect::for_firmware(2, 18).unwrap();
        assert!(old.legacy_ids());
        assert_eq!(old.values_layout(), ValuesLayout::Fw2);
        assert_eq!(Command::Alive.encode_payload(&old).unwrap(), [29]);
        assert_eq!(
            Command::SetServoPos { position: 0.5 }
                .encode_payload(&old)
                .unwrap(),
            [11, 0x01, 0xF4]
        );
        assert!(matches!(
            Command::GetImuData { mask: 0xFFFF }.encode_payload(&old),
            Err(Error::UnsupportedFirmware { .. })
        ));
        let v36 = Dialect::for_firmware(3, 6).unwrap();
        assert!(v36.legacy_ids());
        assert_eq!(v36.values_layout(), ValuesLayout::Fw3);
        let v37 = Dialect::for_firmware(3, 7).unwrap();
        assert!(!v37.legacy_ids());
        assert_eq!(Command::Alive.encode_payload(&v37).unwrap(), [30]);
        assert!(Dialect::for_firmware(1, 99).is_err());
    }

    #[test]
    fn bad_arguments_are_refused() {
        let d = Dialect::default();
        for position in [-0.01, 1.01, f64::NAN] {
            assert!(
                Command::SetServoPos { position }
                    .encode_payload(&d)
                    .is_err()
            );
        }
        assert!(
            Command::SetCurrent {
                current: f64::INFINITY
            }
            .encode_payload(&d)
            .is_err()
        );
        assert!(
            Command::SetCurrentBrake { current: 3e6 }
                .encode_payload(&d)
                .is_err()
        );
        assert!(Command::SetDuty { duty: 1.5 }.encode_payload(&d).is_err());
    }

    #[test]
    fn fw_version_with_and_without_the_optional_part() {
        assert_eq!(
            FwVersion::decode(&[0, 2, 18]).unwrap(),
            FwVersion {
                major: 2,
                minor: 18,
                hardware_name: None,
                uuid: None
            }
        );
        let mut p = vec![0, 6, 5, b'6', b'0', 0];
        p.extend(1..=12);
        p.extend([0, 0, 0]);
        let v = FwVersion::decode(&p).unwrap();
        assert_eq!((v.major, v.minor), (6, 5));
        assert_eq!(v.hardware_name.as_deref(), Some("60"));
        assert_eq!(v.uuid, Some([1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12]));
        assert!(matches!(
            FwVersion::decode(&[0, 6]),
            Err(Error::Truncated { .. })
        ));
        assert!(matches!(
            FwVersion::decode(&[4, 6, 5]),
            Err(Error::UnexpectedReply {
                expected: 0,
                found: 4
            })
        ));
        assert_eq!(FwVersion::decode(&[]), Err(Error::EmptyPayload));
    }

    #[test]
    fn imu_reply_with_gyro_only() {
        let mut p = vec![65];
        p.extend(ImuData::GYRO.to_be_bytes());
        for x in [1.5f32, -2.0, 90.0] {
            p.extend(x.to_bits().to_be_bytes());
        }
        p.push(7);
        let imu = ImuData::decode(&p).unwrap();
        assert_eq!(imu.gyro_dps, [Some(1.5), Some(-2.0), Some(90.0)]);
        assert_eq!(imu.attitude, [None; 3]);
        assert_eq!(imu.controller_id, Some(7));
        assert!((imu.yaw_rate().unwrap() - std::f64::consts::FRAC_PI_2).abs() < 1e-12);
        // A masked value missing.
        assert!(matches!(
            ImuData::decode(&p[..10]),
            Err(Error::Truncated { .. })
        ));
        // Non-finite values are refused; subnormals read as zero.
        let mut nan = p.clone();
        nan[3..7].copy_from_slice(&f32::NAN.to_bits().to_be_bytes());
        assert!(matches!(
            ImuData::decode(&nan),
            Err(Error::Malformed { .. })
        ));
        let mut sub = p.clone();
        sub[3..7].copy_from_slice(&1u32.to_be_bytes());
        assert_eq!(ImuData::decode(&sub).unwrap().gyro_dps[0], Some(0.0));
    }

    #[test]
    fn fw2_values_layout() {
        let mut p = vec![4];
        for t in [300i16, 310, 320, 330, 340, 350, 250] {
            p.extend(t.to_be_bytes());
        }
        p.extend(1234i32.to_be_bytes()); // current motor 12.34 A
        p.extend(321i32.to_be_bytes()); // current in 3.21 A
        p.extend((-253i16).to_be_bytes()); // duty −0.253
        p.extend((-12345i32).to_be_bytes());
        p.extend(164i16.to_be_bytes());
        for e in [1234i32, 11, 20000, 100] {
            p.extend(e.to_be_bytes());
        }
        p.extend(123_456i32.to_be_bytes());
        p.extend(234_567i32.to_be_bytes());
        p.push(2);
        assert_eq!(p.len(), VALUES_LEN_FW2);
        let v = Values::decode(&p, ValuesLayout::Fw2).unwrap();
        assert!((v.temp_fet_degc - 35.0).abs() < 1e-12);
        assert_eq!(v.temp_pcb_degc, Some(25.0));
        assert_eq!(v.temp_motor_degc, None);
        assert!((v.duty + 0.253).abs() < 1e-12);
        assert_eq!(v.speed_erpm, -12345);
        assert!((v.voltage_in - 16.4).abs() < 1e-12);
        assert_eq!((v.tachometer, v.tachometer_abs), (123_456, 234_567));
        assert_eq!(fault_name(v.fault_code), Some("UNDER_VOLTAGE"));
        assert!(Values::decode(&p[..55], ValuesLayout::Fw2).is_err());
    }

    fn dialects() -> [Dialect; 4] {
        [(2, 18), (3, 6), (3, 7), (6, 5)].map(|(major, minor)| Dialect { major, minor })
    }

    /// Commands whose arguments lie on the wire's grid, so that a round trip is exact.
    fn command() -> impl Strategy<Value = Command> {
        prop_oneof![
            Just(Command::FwVersion),
            Just(Command::GetValues),
            Just(Command::Alive),
            (-100_000i32..=100_000).prop_map(|k| Command::SetDuty {
                duty: f64::from(k) / 100_000.0
            }),
            any::<i32>().prop_map(|k| Command::SetCurrent {
                current: f64::from(k) / 1000.0
            }),
            any::<i32>().prop_map(|k| Command::SetCurrentBrake {
                current: f64::from(k) / 1000.0
            }),
            any::<i32>().prop_map(|speed_erpm| Command::SetRpm { speed_erpm }),
            (0i32..=1000).prop_map(|k| Command::SetServoPos {
                position: f64::from(k) / 1000.0
            }),
            any::<u16>().prop_map(|mask| Command::GetImuData { mask }),
        ]
    }

    use proptest::prelude::*;

    proptest! {
        #[test]
        fn command_decode_inverts_encode(c in command()) {
            for d in dialects() {
                match c.encode_payload(&d) {
                    Ok(payload) => prop_assert_eq!(Command::decode(&payload, &d), Ok(c)),
                    // Only GET_IMU_DATA is refused, and only by the old numbering.
                    Err(_) => {
                        let imu = matches!(c, Command::GetImuData { .. });
                        prop_assert!(d.legacy_ids() && imu, "{c:?} refused by {d:?}");
                    }
                }
            }
        }

        #[test]
        fn command_decode_of_any_bytes(bytes in proptest::collection::vec(any::<u8>(), 0..8)) {
            for d in dialects() {
                if let Ok(c) = Command::decode(&bytes, &d) {
                    // What decodes re-encodes to the bytes it was read from (when in range).
                    if let Ok(again) = c.encode_payload(&d) {
                        prop_assert_eq!(&bytes[..again.len()], &again[..]);
                    }
                }
            }
        }

        #[test]
        fn values_round_trip(
            ints in proptest::collection::vec(-30_000i32..30_000, 22),
            erpm in any::<i32>(),
            tacho in any::<(i32, i32)>(),
            bytes in any::<(u8, u8, u8)>(),
        ) {
            let f = |i: usize, scale: f64| f64::from(ints[i]) / scale;
            let v = Values {
                temp_fet_degc: f(0, 10.0),
                temp_motor_degc: Some(f(1, 10.0)),
                current_motor: f(2, 100.0),
                current_in: f(3, 100.0),
                current_d: Some(f(4, 100.0)),
                current_q: Some(f(5, 100.0)),
                duty: f(6, 1000.0),
                speed_erpm: erpm,
                voltage_in: f(7, 10.0),
                charge_drawn_ah: f(8, 1e4),
                charge_regen_ah: f(9, 1e4),
                energy_drawn_wh: f(10, 1e4),
                energy_regen_wh: f(11, 1e4),
                tachometer: tacho.0,
                tachometer_abs: tacho.1,
                fault_code: bytes.0,
                position_deg: Some(f(12, 1e6)),
                controller_id: Some(bytes.1),
                temp_pcb_degc: None,
                temp_mos_degc: Some([f(13, 10.0), f(14, 10.0), f(15, 10.0)]),
                voltage_d: Some(f(16, 1000.0)),
                voltage_q: Some(f(17, 1000.0)),
                status: Some(ValuesStatus {
                    timeout_active: bytes.2 & 1 != 0,
                    kill_switch_active: bytes.2 & 2 != 0,
                }),
            };
            let p = v.encode_payload(ValuesLayout::Fw3).unwrap();
            prop_assert_eq!(p.len(), VALUES_LEN_CURRENT);
            prop_assert_eq!(Values::decode(&p, ValuesLayout::Fw3).unwrap(), v.clone());
            // Every shorter tail decodes to the same fields up to where it stops.
            for (len, cut) in [(54, 0), (58, 1), (59, 2), (65, 3), (73, 4)] {
                let mut short = v.clone();
                if cut < 1 { short.position_deg = None; }
                if cut < 2 { short.controller_id = None; }
                if cut < 3 { short.temp_mos_degc = None; }
                if cut < 4 { (short.voltage_d, short.voltage_q) = (None, None); }
                short.status = None;
                let p = short.encode_payload(ValuesLayout::Fw3).unwrap();
                prop_assert_eq!(p.len(), len);
                prop_assert_eq!(Values::decode(&p, ValuesLayout::Fw3).unwrap(), short);
            }
            // FW 2.x keeps the fields that layout has.
            let fw2 = Values {
                temp_motor_degc: None,
                current_d: None,
                current_q: None,
                position_deg: None,
                controller_id: None,
                temp_pcb_degc: Some(f(18, 10.0)),
                temp_mos_degc: None,
                voltage_d: None,
                voltage_q: None,
                status: None,
                ..v
            };
            let p = fw2.encode_payload(ValuesLayout::Fw2).unwrap();
            prop_assert_eq!(p.len(), VALUES_LEN_FW2);
            prop_assert_eq!(Values::decode(&p, ValuesLayout::Fw2).unwrap(), fw2);
        }

        #[test]
        fn imu_round_trip(mask in any::<u16>(), xs in proptest::collection::vec(-1e6f32..1e6, 16), id in proptest::option::of(any::<u8>())) {
            let x = |i: usize| (mask & (1 << i) != 0).then(|| f64::from(xs[i]));
            let imu = ImuData {
                mask,
                attitude: [x(0), x(1), x(2)],
                accel_g: [x(3), x(4), x(5)],
                gyro_dps: [x(6), x(7), x(8)],
                mag_ut: [x(9), x(10), x(11)],
                quaternion: [x(12), x(13), x(14), x(15)],
                controller_id: id,
            };
            let p = imu.encode_payload().unwrap();
            prop_assert_eq!(p.len(), 3 + 4 * mask.count_ones() as usize + usize::from(id.is_some()));
            // Subnormals read back as 0; the strategy's range has none but 0 itself.
            prop_assert_eq!(ImuData::decode(&p).unwrap(), imu);
        }
    }

    #[test]
    fn encoders_refuse_what_the_wire_cannot_carry() {
        let mut p = vec![4];
        p.extend([0u8; 73]);
        let mut v = Values::decode(&p, ValuesLayout::Fw3).unwrap();
        v.temp_fet_degc = 4000.0;
        assert!(matches!(
            v.encode_payload(ValuesLayout::Fw3),
            Err(Error::InvalidCommand {
                name: "temp_fet",
                ..
            })
        ));
        v.temp_fet_degc = f64::NAN;
        assert!(v.encode_payload(ValuesLayout::Fw2).is_err());
        let imu = ImuData {
            mask: ImuData::GYRO,
            ..ImuData::default()
        };
        assert!(imu.encode_payload().is_err());
        let imu = ImuData {
            mask: 1,
            attitude: [Some(1e39), None, None],
            ..ImuData::default()
        };
        assert!(imu.encode_payload().is_err());
        let bad_name = FwVersion {
            major: 6,
            minor: 5,
            hardware_name: Some("6\0x".to_owned()),
            uuid: None,
        };
        assert!(bad_name.encode_payload().is_err());
        assert!(matches!(
            Command::decode(&[11, 0, 0], &Dialect::default()),
            Err(Error::Malformed {
                what: "command ID",
                ..
            })
        ));
        assert_eq!(
            Command::decode(&[], &Dialect::default()),
            Err(Error::EmptyPayload)
        );
        assert!(matches!(
            Command::decode(&[8, 0, 0], &Dialect::default()),
            Err(Error::Truncated { .. })
        ));
    }

    #[test]
    fn fw_version_round_trip() {
        for v in [
            FwVersion {
                major: 2,
                minor: 18,
                hardware_name: None,
                uuid: None,
            },
            FwVersion {
                major: 6,
                minor: 5,
                hardware_name: Some("60".to_owned()),
                uuid: None,
            },
            FwVersion {
                major: 6,
                minor: 5,
                hardware_name: Some("60_MK6".to_owned()),
                uuid: Some([9; 12]),
            },
        ] {
            assert_eq!(FwVersion::decode(&v.encode_payload().unwrap()).unwrap(), v);
        }
    }
}
