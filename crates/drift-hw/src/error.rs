//! The crate's error type.

/// Everything that can go wrong in `drift-hw`'s codecs and configuration.
///
/// Decoding errors name what is wrong and where, so that a bad datagram or reply can be logged
/// and dropped; none of the parsers panics on any input.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum Error {
    /// A configuration value is non-finite or outside its range.
    #[error("invalid parameter `{name}` = {value}: {reason}")]
    InvalidParameter {
        /// The field's name as spelled in configuration files (for example `pole_pairs`).
        name: &'static str,
        /// The offending value.
        value: f64,
        /// What the value must satisfy.
        reason: &'static str,
    },
    /// A command argument that cannot be encoded (non-finite, or outside the wire range).
    #[error("cannot encode `{name}` = {value}: {reason}")]
    InvalidCommand {
        /// The argument's name (for example `servo_position`).
        name: &'static str,
        /// The offending value.
        value: f64,
        /// What the value must satisfy.
        reason: &'static str,
    },
    /// A VESC payload of a length the framing cannot carry (1..=512 bytes).
    #[error("VESC payload of {len} bytes: the framing carries 1..=512")]
    PayloadLength {
        /// The payload's length \[bytes\].
        len: usize,
    },
    /// The input ended inside a field.
    #[error("truncated {what}: {needed} bytes needed at offset {offset}, {available} available")]
    Truncated {
        /// The field or block being read (for example `rigid body`).
        what: &'static str,
        /// Where the field starts in the input \[bytes\].
        offset: usize,
        /// The field's size \[bytes\].
        needed: usize,
        /// The bytes left at `offset` \[bytes\].
        available: usize,
    },
    /// A field whose value is impossible (a negative count, a size that disagrees with its
    /// contents, a non-finite measurement).
    #[error("malformed {what} at offset {offset}: {reason}")]
    Malformed {
        /// The field or block (for example `rigid body list size`).
        what: &'static str,
        /// Where the field starts in the input \[bytes\].
        offset: usize,
        /// What is wrong with it.
        reason: String,
    },
    /// A VESC reply whose command ID is not the one asked for.
    #[error("VESC reply with command ID {found}, expected {expected}")]
    UnexpectedReply {
        /// The ID the decoder was asked to decode.
        expected: u8,
        /// The ID the payload starts with.
        found: u8,
    },
    /// An empty VESC payload (a reply without its command ID).
    #[error("empty VESC payload")]
    EmptyPayload,
    /// A VESC firmware this crate refuses to talk to, or a feature it lacks.
    #[error("VESC firmware {major}.{minor:02} is not supported: {reason}")]
    UnsupportedFirmware {
        /// Firmware major version.
        major: u8,
        /// Firmware minor version.
        minor: u8,
        /// Why.
        reason: &'static str,
    },
    /// A NatNet bitstream version this crate does not parse.
    #[error("NatNet {major}.{minor} is not supported (3.0 and later are)")]
    UnsupportedNatNet {
        /// NatNet major version.
        major: u8,
        /// NatNet minor version.
        minor: u8,
    },
    /// A NatNet packet of another message type than the one being parsed.
    #[error("NatNet message ID {found}, expected {expected}")]
    UnexpectedMessage {
        /// The message ID the parser reads.
        expected: u16,
        /// The packet's message ID.
        found: u16,
    },
    /// An operating-system I/O error of a transport (serial port, socket). The
    /// [`std::io::Error`] is kept as its kind and message, so that `Error` stays `Clone` and
    /// `PartialEq`.
    #[error("{op}: {message} ({kind:?})")]
    Io {
        /// What was being done (for example `serial read`).
        op: &'static str,
        /// The error's kind ([`std::io::ErrorKind::BrokenPipe`] for a hung-up line, and so on).
        kind: std::io::ErrorKind,
        /// The OS's description.
        message: String,
    },
}

impl Error {
    /// An [`Error::Io`] from an [`std::io::Error`] raised while doing `op`.
    #[must_use]
    pub fn io(op: &'static str, error: &std::io::Error) -> Self {
        Self::Io {
            op,
            kind: error.kind(),
            message: error.to_string(),
        }
    }
}

/// `Result` with this crate's [`Error`].
pub type Result<T> = std::result::Result<T, Error>;

/// Checks that `value` is finite and strictly positive.
pub(crate) fn positive(name: &'static str, value: f64) -> Result<f64> {
    if value.is_finite() && value > 0.0 {
        Ok(value)
    } else {
        Err(Error::InvalidParameter {
            name,
            value,
            reason: "must be finite and > 0",
        })
    }
}

/// Checks that `value` is finite and not negative.
pub(crate) fn non_negative(name: &'static str, value: f64) -> Result<f64> {
    if value.is_finite() && value >= 0.0 {
        Ok(value)
    } else {
        Err(Error::InvalidParameter {
            name,
            value,
            reason: "must be finite and >= 0",
        })
    }
}

/// Checks that `value` is finite and within `[0, 1]`.
pub(crate) fn unit_interval(name: &'static str, value: f64) -> Result<f64> {
    if (0.0..=1.0).contains(&value) {
        Ok(value)
    } else {
        Err(Error::InvalidParameter {
            name,
            value,
            reason: "must be within [0, 1]",
        })
    }
}
