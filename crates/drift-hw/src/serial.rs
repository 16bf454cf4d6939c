//! The VESC serial transport (unix): [`VescSerial`] opens the device, sends [`Command`]s and
//! polls replies without blocking, over the sans-IO codec of [`vesc`](crate::vesc).
//!
//! # Timing
//!
//! - [`VescSerial::poll`] never waits: it reads whatever the kernel has buffered (a zero
//!   timeout `ppoll` before each `read`) and returns. It costs one or two system calls when
//!   nothing is there, so a 100 Hz loop calls it once a period.
//! - [`VescWriter::send`] waits at most [`WRITE_TIMEOUT`] for room in the output queue; a
//!   command never waits for a reply (setters have none).
//! - [`VescSerial::query_firmware`] is the only blocking call: the handshake before the loop.
//!
//! # Errors and disconnects
//!
//! Every I/O failure is an [`Error::Io`] carrying the [`std::io::ErrorKind`]; none is retried
//! silently and none is hidden behind an empty read. What Linux does when the line goes away
//! (measured on pseudo-terminals, `tests/serial_pty.rs`; a USB CDC-ACM unplug hangs the tty up
//! the same way, `tty_vhangup`, but that was not measured here):
//!
//! - `poll(2)` on the hung-up descriptor reports `POLLIN | POLLERR | POLLHUP` at once, and a
//!   plain `read(2)` returns 0 bytes, again and again: end of file, which a naive loop takes
//!   for "no data" and spins on. Unread bytes are discarded. `write(2)` fails with `EIO`. The
//!   `/dev/pts/N` node disappears, so reopening the path fails with `NotFound`.
//! - The `serialport` crate polls before each read and write and turns `POLLHUP` into
//!   [`BrokenPipe`](std::io::ErrorKind::BrokenPipe): that is what [`VescSerial::poll`] and
//!   [`VescWriter::send`] return, on the first call after the hang-up (measured: 4 µs).
//! - A readable descriptor whose `read` returns 0 bytes anyway:
//!   [`UnexpectedEof`](std::io::ErrorKind::UnexpectedEof); `EIO` and other OS errors:
//!   [`Other`](std::io::ErrorKind::Other).
//! - The output queue stays full for [`WRITE_TIMEOUT`] (the device stopped reading):
//!   [`TimedOut`](std::io::ErrorKind::TimedOut) from a send.
//! - The firmware did not answer the handshake in time: `TimedOut` from
//!   [`query_firmware`](VescSerial::query_firmware).
//!
//! A hung-up line stays hung up: every later call fails at once (no spinning, no blocking), and
//! the caller reopens the device by path when it reappears. [`is_disconnect`] tells a hang-up
//! from the rest.
//!
//! Corrupted bytes are not errors: the [`Decoder`] resynchronises, and [`SerialStats`] counts
//! the bytes it skipped and the payloads that framed correctly but did not decode.

use std::io::{ErrorKind, Read, Write};
use std::time::Duration;

use serialport::{ClearBuffer, SerialPort, TTYPort};

use crate::clock::MonotonicClock;
use crate::error::{Error, Result};
use crate::vesc::{Command, Decoder, DecoderStats, Dialect, FwVersion, Reply, encode_into};

/// The firmware's UART baud rate (`APPCONF_UART_BAUDRATE`) \[baud\]; USB CDC-ACM ignores it.
pub const DEFAULT_BAUD: u32 = 115_200;

/// How long a send waits for room in the output queue before failing with `TimedOut`.
pub const WRITE_TIMEOUT: Duration = Duration::from_millis(2);

/// A partial frame with no new byte for this long is abandoned ([`Decoder::flush`]) \[s\].
/// A byte lasts 87 µs at 115200 baud and USB packets of one reply arrive together, so a gap
/// this long inside a frame means the rest was lost.
pub const IDLE_FLUSH: f64 = 0.010;

/// How often [`VescSerial::query_firmware`] repeats its request \[s\].
pub const HANDSHAKE_RETRY: f64 = 0.1;

/// Bytes read per `read` call \[bytes\]; more are read in the same poll if the kernel has them.
const READ_CHUNK: usize = 1024;

/// Whether `error` means that the line is gone (hung up, end of file, `EIO`): reopen the device.
#[must_use]
pub fn is_disconnect(error: &Error) -> bool {
    matches!(
        error,
        Error::Io {
            kind: ErrorKind::BrokenPipe
                | ErrorKind::UnexpectedEof
                | ErrorKind::NotConnected
                | ErrorKind::Other,
            ..
        }
    )
}

fn serial_error(op: &'static str, error: &serialport::Error) -> Error {
    let kind = match error.kind() {
        serialport::ErrorKind::Io(kind) => kind,
        serialport::ErrorKind::NoDevice => ErrorKind::NotFound,
        serialport::ErrorKind::InvalidInput => ErrorKind::InvalidInput,
        serialport::ErrorKind::Unknown => ErrorKind::Other,
    };
    Error::Io {
        op,
        kind,
        message: error.description.clone(),
    }
}

/// Counters of a [`VescSerial`], for telemetry. Monotonic since the port was opened.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, serde::Serialize)]
pub struct SerialStats {
    /// Bytes read from the device \[bytes\].
    pub bytes_read: u64,
    /// The decoder's counters: valid frames, and bytes skipped while resynchronising after a
    /// bad CRC, length or stop byte.
    pub decoder: DecoderStats,
    /// Reads in which the decoder skipped bytes. A corrupted frame usually shows in one read;
    /// one whose length byte was hit keeps the decoder waiting for the bytes it announced, and
    /// the skipping can spread over the next reads.
    pub reads_with_bad_bytes: u64,
    /// Frames with a valid CRC whose payload did not decode as a reply.
    pub undecodable: u64,
    /// Partial frames abandoned after [`IDLE_FLUSH`] without a new byte.
    pub idle_flushes: u64,
}

/// The sending half of a VESC serial port: encodes [`Command`]s in its [`Dialect`] into a
/// reused buffer and writes them. Cloned with [`try_clone`](Self::try_clone) (a duplicated file
/// descriptor) so that a watchdog thread can send the stop frames on its own.
#[derive(Debug)]
pub struct VescWriter {
    port: TTYPort,
    dialect: Dialect,
    payload: Vec<u8>,
    frame: Vec<u8>,
}

impl VescWriter {
    fn new(port: TTYPort, dialect: Dialect) -> Self {
        Self {
            port,
            dialect,
            payload: Vec::with_capacity(16),
            frame: Vec::with_capacity(64),
        }
    }

    /// Sends one command. Does not allocate once the buffers have grown to the largest batch.
    ///
    /// # Errors
    /// The encoder's errors ([`Error::InvalidCommand`] for an out-of-range argument,
    /// [`Error::UnsupportedFirmware`]): nothing is written. [`Error::Io`] from the write (see
    /// the [module docs](self)).
    pub fn send(&mut self, command: &Command) -> Result<()> {
        self.send_all(std::slice::from_ref(command))
    }

    /// Sends several commands in one write (for example the setpoints and the telemetry
    /// requests of one control period).
    ///
    /// # Errors
    /// As [`send`](Self::send); an argument error in any command writes none of them.
    pub fn send_all(&mut self, commands: &[Command]) -> Result<()> {
        self.frame.clear();
        for command in commands {
            self.payload.clear();
            command.encode_payload_into(&self.dialect, &mut self.payload)?;
            encode_into(&self.payload, &mut self.frame)?;
        }
        self.port
            .write_all(&self.frame)
            .map_err(|e| Error::io("serial write", &e))
    }

    /// The dialect commands are encoded in.
    #[must_use]
    pub fn dialect(&self) -> Dialect {
        self.dialect
    }

    /// Encodes later commands for `dialect`.
    pub fn set_dialect(&mut self, dialect: Dialect) {
        self.dialect = dialect;
    }

    /// A second writer on the same device (a duplicated descriptor), with this one's dialect.
    ///
    /// # Errors
    /// [`Error::Io`] if the descriptor cannot be duplicated.
    pub fn try_clone(&self) -> Result<Self> {
        let port = self
            .port
            .try_clone_native()
            .map_err(|e| serial_error("serial clone", &e))?;
        Ok(Self::new(port, self.dialect))
    }
}

/// A VESC on a serial device: non-blocking [`poll`](Self::poll) of replies, [`send`](Self::send)
/// of commands, the firmware handshake.
///
/// ```no_run
/// use std::time::Duration;
/// use drift_hw::serial::{DEFAULT_BAUD, VescSerial};
/// use drift_hw::vesc::{Command, Reply};
///
/// let mut vesc = VescSerial::open("/dev/ttyACM0", DEFAULT_BAUD)?;
/// let dialect = vesc.query_firmware(Duration::from_millis(500))?;
/// let mut watchdog = vesc.try_clone_writer()?; // for another thread
/// vesc.send_all(&[Command::SetRpm { speed_erpm: 4614 }, Command::GetValues])?;
/// for reply in vesc.poll()? {
///     if let Reply::Values(v) = reply {
///         println!("{} ERPM", v.speed_erpm);
///     }
/// }
/// watchdog.send(&Command::SetCurrentBrake { current: 5.0 })?;
/// # let _ = dialect;
/// # Ok::<(), drift_hw::Error>(())
/// ```
#[derive(Debug)]
pub struct VescSerial {
    reader: TTYPort,
    writer: VescWriter,
    decoder: Decoder,
    firmware: Option<FwVersion>,
    clock: MonotonicClock,
    last_byte_at: f64,
    stats: SerialStats,
    chunk: Box<[u8; READ_CHUNK]>,
}

impl VescSerial {
    /// Opens `path` (for example `/dev/ttyACM0`) at `baud` (\[baud\], [`DEFAULT_BAUD`] for a
    /// UART; USB ignores it), 8N1, no flow control, raw mode, exclusive (`TIOCEXCL`), and
    /// discards bytes already waiting. Commands use [`Dialect::default`] until
    /// [`query_firmware`](Self::query_firmware).
    ///
    /// # Errors
    /// [`Error::Io`]: `NotFound` for a missing device, `PermissionDenied`, `Other` if the port
    /// refuses the settings or is already open exclusively.
    pub fn open(path: &str, baud: u32) -> Result<Self> {
        let reader = serialport::new(path, baud)
            .timeout(Duration::ZERO)
            .open_native()
            .map_err(|e| serial_error("serial open", &e))?;
        reader
            .clear(ClearBuffer::Input)
            .map_err(|e| serial_error("serial open", &e))?;
        let mut write_port = reader
            .try_clone_native()
            .map_err(|e| serial_error("serial open", &e))?;
        write_port
            .set_timeout(WRITE_TIMEOUT)
            .map_err(|e| serial_error("serial open", &e))?;
        Ok(Self {
            reader,
            writer: VescWriter::new(write_port, Dialect::default()),
            decoder: Decoder::new(),
            firmware: None,
            clock: MonotonicClock::start(),
            last_byte_at: 0.0,
            stats: SerialStats::default(),
            chunk: Box::new([0; READ_CHUNK]),
        })
    }

    /// Sends one command ([`VescWriter::send`]).
    ///
    /// # Errors
    /// As [`VescWriter::send`].
    pub fn send(&mut self, command: &Command) -> Result<()> {
        self.writer.send(command)
    }

    /// Sends several commands in one write ([`VescWriter::send_all`]).
    ///
    /// # Errors
    /// As [`VescWriter::send_all`].
    pub fn send_all(&mut self, commands: &[Command]) -> Result<()> {
        self.writer.send_all(commands)
    }

    /// A writer for another thread (a duplicated descriptor) encoding in the current dialect;
    /// clone it after [`query_firmware`](Self::query_firmware), or give it the dialect with
    /// [`VescWriter::set_dialect`].
    ///
    /// # Errors
    /// [`Error::Io`] if the descriptor cannot be duplicated.
    pub fn try_clone_writer(&self) -> Result<VescWriter> {
        self.writer.try_clone()
    }

    /// Reads every byte available now, without waiting, and returns the replies they complete,
    /// in order. Frames that fail their CRC, length or stop byte are skipped (the decoder
    /// resynchronises) and counted; payloads that frame but do not decode are counted in
    /// [`SerialStats::undecodable`] and dropped.
    ///
    /// # Errors
    /// [`Error::Io`] if the line is gone or the read fails (see the [module docs](self)); the
    /// replies completed before the error are lost with it.
    pub fn poll(&mut self) -> Result<Vec<Reply>> {
        let mut replies = Vec::new();
        self.poll_into(&mut replies)?;
        Ok(replies)
    }

    /// [`poll`](Self::poll) appending to `replies` (a reused vector) and returning how many it
    /// appended.
    ///
    /// # Errors
    /// As [`poll`](Self::poll); `replies` then holds what this call completed before the error.
    pub fn poll_into(&mut self, replies: &mut Vec<Reply>) -> Result<usize> {
        let before = replies.len();
        let dialect = self.writer.dialect;
        let mut read_any = false;
        loop {
            match self.reader.read(&mut self.chunk[..]) {
                Ok(0) => {
                    return Err(Error::Io {
                        op: "serial read",
                        kind: ErrorKind::UnexpectedEof,
                        message: "end of file: the device hung up".to_owned(),
                    });
                }
                Ok(n) => {
                    read_any = true;
                    self.stats.bytes_read += n as u64;
                    let data = self.chunk.get(..n).unwrap_or_default();
                    let skipped = self.decoder.stats().skipped_bytes;
                    let undecodable = &mut self.stats.undecodable;
                    self.decoder.push_with(data, |payload| {
                        match Reply::decode(payload, &dialect) {
                            Ok(reply) => replies.push(reply),
                            Err(_) => *undecodable += 1,
                        }
                    });
                    if self.decoder.stats().skipped_bytes > skipped {
                        self.stats.reads_with_bad_bytes += 1;
                    }
                    if n < READ_CHUNK {
                        break;
                    }
                }
                // Nothing (more) to read now.
                Err(e) if matches!(e.kind(), ErrorKind::TimedOut | ErrorKind::WouldBlock) => {
                    break;
                }
                Err(e) if e.kind() == ErrorKind::Interrupted => break,
                Err(e) => return Err(Error::io("serial read", &e)),
            }
        }
        let now = self.clock.now();
        if read_any {
            self.last_byte_at = now;
        } else if self.decoder.buffered() > 0 && now - self.last_byte_at >= IDLE_FLUSH {
            let undecodable = &mut self.stats.undecodable;
            self.decoder
                .flush_with(|payload| match Reply::decode(payload, &dialect) {
                    Ok(reply) => replies.push(reply),
                    Err(_) => *undecodable += 1,
                });
            self.stats.idle_flushes += 1;
        }
        self.stats.decoder = self.decoder.stats();
        Ok(replies.len() - before)
    }

    /// The firmware handshake: sends COMM_FW_VERSION (again every [`HANDSHAKE_RETRY`]) until
    /// the reply arrives or `timeout` has passed, then encodes and decodes in that firmware's
    /// dialect ([`Dialect::for_version`]: FW ≤ 3.6 gets the old command numbering and FW 2.x
    /// its GET_VALUES layout). Other replies arriving meanwhile are dropped. Blocks the caller
    /// for up to `timeout`, polling every millisecond.
    ///
    /// # Errors
    /// [`Error::Io`] with kind `TimedOut` if no FW_VERSION reply came, or from the line;
    /// [`Error::UnsupportedFirmware`] for FW 1.x.
    pub fn query_firmware(&mut self, timeout: Duration) -> Result<Dialect> {
        let clock = MonotonicClock::start();
        let timeout = timeout.as_secs_f64();
        let mut next_request = 0.0;
        let mut replies = Vec::new();
        loop {
            let now = clock.now();
            if now >= next_request {
                self.send(&Command::FwVersion)?;
                next_request = now + HANDSHAKE_RETRY;
            }
            replies.clear();
            self.poll_into(&mut replies)?;
            if let Some(version) = replies.iter().find_map(|r| match r {
                Reply::FwVersion(v) => Some(v),
                _ => None,
            }) {
                let dialect = Dialect::for_version(version)?;
                self.writer.set_dialect(dialect);
                self.firmware = Some(version.clone());
                return Ok(dialect);
            }
            if clock.now() >= timeout {
                return Err(Error::Io {
                    op: "firmware handshake",
                    kind: ErrorKind::TimedOut,
                    message: format!("no COMM_FW_VERSION reply within {timeout} s"),
                });
            }
            std::thread::sleep(Duration::from_millis(1));
        }
    }

    /// The firmware version learned by [`query_firmware`](Self::query_firmware).
    #[must_use]
    pub fn firmware(&self) -> Option<&FwVersion> {
        self.firmware.as_ref()
    }

    /// The dialect commands are encoded and replies decoded in.
    #[must_use]
    pub fn dialect(&self) -> Dialect {
        self.writer.dialect
    }

    /// Uses `dialect` from now on (instead of the handshake's).
    pub fn set_dialect(&mut self, dialect: Dialect) {
        self.writer.set_dialect(dialect);
    }

    /// Counters since the port was opened.
    #[must_use]
    pub fn stats(&self) -> SerialStats {
        self.stats
    }
}
