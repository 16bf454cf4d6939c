//! The car's hardware edge: the VESC serial protocol (framing with CRC-16/XMODEM, commands,
//! telemetry replies for every firmware generation), motion-capture datagrams (OptiTrack NatNet
//! 3.x/4.x frames, Vicon Tracker's UDP object stream), the conversions between the hardware's
//! units and the controller's SI values; the transports over them ([`serial`], [`mocap::udp`]);
//! and the onboard program ([`onboard`]: `drift-onboard`, its failsafes, log and the simulated
//! car that speaks the same wires, with [`fake_vesc`]).
//!
//! # Conventions
//!
//! - The codecs ([`vesc`], [`mocap::natnet`], [`mocap::vicon`], [`units`]) are pure functions
//!   over bytes or state machines fed bytes: no port, socket, thread or clock. The transports
//!   and the onboard loop wrap them; [`onboard::core`] and [`onboard::failsafe`] are the loop's
//!   logic without I/O, driven by explicit time. The one clock is [`clock::MonotonicClock`].
//! - Non-SI quantities exist only in this crate and carry a unit suffix (`speed_erpm`,
//!   `position_mm`, `gyro_dps`); [`units`] converts them, in one place.
//! - The world frame is drift-model's: x and y horizontal, z up, yaw counter-clockwise from +x
//!   ([`mocap::Pose2`]). Steering is positive to the left; the wheel speed is in rad/s.
//! - Decoders never panic: bad input gives an [`Error`] naming what is wrong and where, and the
//!   VESC [`Decoder`](vesc::Decoder) resynchronises one byte after any bad frame.
//!
//! # Example
//!
//! ```
//! use drift_hw::vesc::{Command, Decoder, Dialect, Reply};
//! use drift_hw::CarConfig;
//!
//! let car = CarConfig::default();
//! let dialect = Dialect::default();
//! // 20 rad/s at the wheels (1 m/s on 0.05 m wheels) is 4614 ERPM with the default drive train.
//! let rpm = Command::SetRpm { speed_erpm: car.erpm_command(20.0) };
//! assert_eq!(rpm.encode_frame(&dialect)?, [0x02, 0x05, 0x08, 0x00, 0x00, 0x12, 0x06, 0x07, 0xFA, 0x03]);
//!
//! // A FW_VERSION reply arriving in two reads.
//! let reply = drift_hw::vesc::encode(&[0x00, 6, 5])?;
//! let mut decoder = Decoder::new();
//! assert!(decoder.push(&reply[..3]).is_empty());
//! let payloads = decoder.push(&reply[3..]);
//! match Reply::decode(&payloads[0], &dialect)? {
//!     Reply::FwVersion(v) => assert_eq!((v.major, v.minor), (6, 5)),
//!     other => panic!("{other:?}"),
//! }
//! # Ok::<(), drift_hw::Error>(())
//! ```

pub mod clock;
mod error;
pub mod fake_vesc;
pub mod fuzzing;
pub mod mocap;
pub mod onboard;
pub mod serial;
pub mod units;
pub mod vesc;
mod wire;

pub use error::{Error, Result};
pub use units::CarConfig;
