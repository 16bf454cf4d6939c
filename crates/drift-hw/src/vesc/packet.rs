//! VESC packet framing (protocols.md §1.2–1.3), sans-IO.
//!
//! ```text
//! short (payload 1..=255):   0x02 | len u8      | payload | crc_hi | crc_lo | 0x03
//! long  (payload 256..=512): 0x03 | len u16 BE  | payload | crc_hi | crc_lo | 0x03
//! ```
//! The CRC is CRC-16/XMODEM over the payload only, sent big-endian. The [`Decoder`] follows the
//! firmware's receiver (`comm/packet.c`): on any bad frame (zero length, a long frame shorter
//! than 255 bytes, a length above 512, a wrong stop byte, a wrong CRC) it slides forward one byte
//! and tries again, so one corrupted frame loses only itself.

use crate::error::{Error, Result};

/// Largest payload the stock firmware accepts (`PACKET_MAX_PL_LEN`) \[bytes\].
pub const MAX_PAYLOAD_LEN: usize = 512;
/// Start byte of a frame with a one-byte length.
pub const START_SHORT: u8 = 0x02;
/// Start byte of a frame with a two-byte length.
pub const START_LONG: u8 = 0x03;
/// Stop byte of every frame.
pub const STOP: u8 = 0x03;
/// Largest frame: long header, maximal payload, CRC and stop byte \[bytes\].
pub const MAX_FRAME_LEN: usize = 3 + MAX_PAYLOAD_LEN + 3;

/// The CRC-16/XMODEM table (poly 0x1021), built at compile time.
const CRC_TABLE: [u16; 256] = {
    let mut table = [0u16; 256];
    let mut i = 0;
    while i < 256 {
        let mut crc = (i as u16) << 8;
        let mut bit = 0;
        while bit < 8 {
            crc = if crc & 0x8000 != 0 {
                (crc << 1) ^ 0x1021
            } else {
                crc << 1
            };
            bit += 1;
        }
        table[i] = crc;
        i += 1;
    }
    table
};

/// CRC-16/XMODEM (poly 0x1021, init 0, no reflection, no final xor), the firmware's
/// `crc16()`. The check value of `b"123456789"` is 0x31C3.
#[must_use]
pub fn crc16(data: &[u8]) -> u16 {
    data.iter().fold(0u16, |crc, &b| {
        CRC_TABLE[usize::from((crc >> 8) as u8 ^ b)] ^ (crc << 8)
    })
}

/// Frames `payload` (command ID first) and appends the frame to `out`.
///
/// # Errors
/// [`Error::PayloadLength`] if the payload is empty or longer than [`MAX_PAYLOAD_LEN`].
pub fn encode_into(payload: &[u8], out: &mut Vec<u8>) -> Result<()> {
    let len = payload.len();
    if len == 0 || len > MAX_PAYLOAD_LEN {
        return Err(Error::PayloadLength { len });
    }
    out.reserve(len + 6);
    if let Ok(short) = u8::try_from(len) {
        out.extend_from_slice(&[START_SHORT, short]);
    } else {
        // len ≤ 512 was checked above.
        let long = u16::try_from(len).unwrap_or(u16::MAX);
        out.push(START_LONG);
        out.extend_from_slice(&long.to_be_bytes());
    }
    out.extend_from_slice(payload);
    out.extend_from_slice(&crc16(payload).to_be_bytes());
    out.push(STOP);
    Ok(())
}

/// Frames `payload` (command ID first) into a new buffer.
///
/// # Errors
/// [`Error::PayloadLength`] if the payload is empty or longer than [`MAX_PAYLOAD_LEN`].
pub fn encode(payload: &[u8]) -> Result<Vec<u8>> {
    let mut out = Vec::with_capacity(payload.len() + 6);
    encode_into(payload, &mut out)?;
    Ok(out)
}

/// What the decoder found at the head of its buffer.
enum Head {
    /// A valid frame: the payload is `buf[start..start + len]`, the frame `buf[..total]`.
    Frame {
        start: usize,
        len: usize,
        total: usize,
    },
    /// Possibly the start of a frame whose remaining bytes have not arrived yet.
    Incomplete,
    /// Not a frame: drop one byte and look again.
    Bad,
}

/// Counters of a [`Decoder`], for telemetry.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, serde::Serialize)]
pub struct DecoderStats {
    /// Valid frames decoded.
    pub frames: u64,
    /// Bytes discarded while resynchronising \[bytes\].
    pub skipped_bytes: u64,
}

/// A streaming frame decoder: feed it bytes as they arrive with [`push`](Self::push), take the
/// payloads of the complete, valid frames.
///
/// Its buffer never holds more than [`MAX_FRAME_LEN`] bytes. Bytes that cannot start a valid
/// frame are skipped one at a time. A start byte followed by a plausible length makes the
/// decoder wait for the whole frame; if the line then goes quiet, the transport calls
/// [`flush`](Self::flush) (the firmware does the same on its receive timeout), which gives up
/// on the incomplete frame and rescans the bytes behind its start.
#[derive(Debug, Clone, Default)]
pub struct Decoder {
    buf: Vec<u8>,
    stats: DecoderStats,
}

impl Decoder {
    /// An empty decoder.
    #[must_use]
    pub fn new() -> Self {
        Self {
            buf: Vec::with_capacity(MAX_FRAME_LEN),
            stats: DecoderStats::default(),
        }
    }

    /// Feeds `data` and returns the payloads of the frames it completes, in order.
    pub fn push(&mut self, data: &[u8]) -> Vec<Vec<u8>> {
        let mut out = Vec::new();
        self.push_with(data, |payload| out.push(payload.to_vec()));
        out
    }

    /// Feeds `data` and calls `sink` with the payload of every frame it completes, in order,
    /// without allocating.
    pub fn push_with(&mut self, mut data: &[u8], mut sink: impl FnMut(&[u8])) {
        while !data.is_empty() {
            let mut room = MAX_FRAME_LEN.saturating_sub(self.buf.len());
            if room == 0 {
                // Unreachable: a full buffer always holds a complete or a bad head, which
                // `drain` consumes. Kept so that a logic error can never loop forever.
                self.buf.remove(0);
                self.stats.skipped_bytes += 1;
                room = 1;
            }
            let (now, later) = data.split_at(room.min(data.len()));
            self.buf.extend_from_slice(now);
            data = later;
            self.drain(&mut sink, false);
        }
    }

    /// The line went idle: abandons the incomplete frame at the head of the buffer (if any),
    /// rescans the bytes behind its start, and returns the payloads of the complete frames
    /// found there. Afterwards the buffer is empty.
    pub fn flush(&mut self) -> Vec<Vec<u8>> {
        let mut out = Vec::new();
        self.flush_with(|payload| out.push(payload.to_vec()));
        out
    }

    /// [`flush`](Self::flush) with a sink instead of a returned vector.
    pub fn flush_with(&mut self, mut sink: impl FnMut(&[u8])) {
        self.drain(&mut sink, true);
    }

    /// Discards everything buffered (for example after reopening the port).
    pub fn reset(&mut self) {
        self.buf.clear();
    }

    /// Bytes waiting for the rest of their frame \[bytes\].
    #[must_use]
    pub fn buffered(&self) -> usize {
        self.buf.len()
    }

    /// Frames decoded and bytes skipped so far.
    #[must_use]
    pub fn stats(&self) -> DecoderStats {
        self.stats
    }

    /// Decodes every frame at the head of the buffer. With `flush`, an incomplete head is
    /// treated as a bad one (one byte dropped, the scan continues), so the buffer ends empty.
    fn drain(&mut self, sink: &mut impl FnMut(&[u8]), flush: bool) {
        let mut start = 0;
        while start < self.buf.len() {
            let rest = self.buf.get(start..).unwrap_or_default();
            match Self::head(rest) {
                Head::Frame {
                    start: p,
                    len,
                    total,
                } => {
                    if let Some(payload) = rest.get(p..p + len) {
                        sink(payload);
                    }
                    self.stats.frames += 1;
                    start += total;
                }
                Head::Bad => {
                    self.stats.skipped_bytes += 1;
                    start += 1;
                }
                Head::Incomplete if flush => {
                    self.stats.skipped_bytes += 1;
                    start += 1;
                }
                Head::Incomplete => break,
            }
        }
        self.buf.drain(..start.min(self.buf.len()));
    }

    /// Classifies the bytes at the head of `buf`, as `try_decode_packet` does.
    fn head(buf: &[u8]) -> Head {
        let (header, len) = match buf {
            [] => return Head::Incomplete,
            [START_SHORT] => return Head::Incomplete,
            [START_SHORT, len, ..] => (2, usize::from(*len)),
            [START_LONG] | [START_LONG, _] => return Head::Incomplete,
            [START_LONG, hi, lo, ..] => (3, usize::from(u16::from_be_bytes([*hi, *lo]))),
            _ => return Head::Bad,
        };
        if len == 0 || len > MAX_PAYLOAD_LEN || (header == 3 && len < 255) {
            return Head::Bad;
        }
        let total = header + len + 3;
        let Some(frame) = buf.get(..total) else {
            return Head::Incomplete;
        };
        let payload = frame.get(header..header + len).unwrap_or_default();
        let crc = frame
            .get(header + len..header + len + 2)
            .map_or(0, |c| u16::from_be_bytes([c[0], c[1]]));
        if frame.last() == Some(&STOP) && crc == crc16(payload) {
            Head::Frame {
                start: header,
                len,
                total,
            }
        } else {
            Head::Bad
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn crc_check_value_and_table_entries() {
        assert_eq!(crc16(b"123456789"), 0x31C3);
        assert_eq!(crc16(&[]), 0);
        assert_eq!(crc16(&[4]), 0x4084);
        assert_eq!(crc16(&[30]), 0xF3FF);
    }

    #[test]
    fn long_frames_use_two_length_bytes() {
        let payload = vec![7u8; 300];
        let frame = encode(&payload).unwrap();
        assert_eq!(&frame[..3], &[START_LONG, 0x01, 0x2C]);
        assert_eq!(frame.len(), 306);
        assert_eq!(Decoder::new().push(&frame), vec![payload]);
    }

    #[test]
    fn boundary_lengths() {
        assert!(matches!(encode(&[]), Err(Error::PayloadLength { len: 0 })));
        assert!(encode(&[1; 513]).is_err());
        for len in [1, 255, 256, 512] {
            let payload = vec![0x55; len];
            let frame = encode(&payload).unwrap();
            assert_eq!(frame[0], if len <= 255 { 2 } else { 3 });
            assert_eq!(Decoder::new().push(&frame), vec![payload], "len {len}");
        }
    }

    #[test]
    fn long_header_with_short_length_is_rejected() {
        // A long frame carrying 10 bytes is refused by the firmware ("a shorter packet should
        // use less length bytes"), whatever its CRC.
        let payload = [1u8; 10];
        let mut frame = vec![START_LONG, 0, 10];
        frame.extend_from_slice(&payload);
        frame.extend_from_slice(&crc16(&payload).to_be_bytes());
        frame.push(STOP);
        let mut d = Decoder::new();
        assert!(d.push(&frame).is_empty());
        assert!(d.flush().is_empty());
    }

    #[test]
    fn byte_by_byte_and_bad_crc() {
        let good = encode(&[4]).unwrap();
        let mut bad = encode(&[8, 0, 0, 0x27, 0x10]).unwrap();
        bad[4] ^= 0x40;
        let mut d = Decoder::new();
        let mut got = Vec::new();
        for b in bad.iter().chain(&good) {
            got.extend(d.push(std::slice::from_ref(b)));
        }
        assert_eq!(got, vec![vec![4]]);
        assert_eq!(d.buffered(), 0);
        assert_eq!(d.stats().frames, 1);
    }

    #[test]
    fn the_buffer_stays_bounded() {
        let mut d = Decoder::new();
        // A long header announcing 512 bytes, then a flood of zeros.
        d.push(&[START_LONG, 0x02, 0x00]);
        for _ in 0..10 {
            d.push(&[0u8; 1000]);
            assert!(d.buffered() <= MAX_FRAME_LEN);
        }
    }

    #[test]
    fn flush_recovers_a_frame_behind_a_false_start() {
        let good = encode(&[0x1E]).unwrap();
        let mut stream = vec![START_SHORT, 200];
        stream.extend_from_slice(&good);
        let mut d = Decoder::new();
        assert!(d.push(&stream).is_empty());
        assert_eq!(d.flush(), vec![vec![0x1E]]);
        assert_eq!(d.buffered(), 0);
    }
}
