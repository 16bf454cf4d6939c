//! The operator's deadman: a UDP heartbeat that enables driving while it keeps arriving.
//!
//! `drift-onboard operator --to CAR:51500` sends one [`Heartbeat`] every 50 ms for as long as it
//! runs, with `enable` set; Ctrl-C (or the terminal closing, or the Wi-Fi dropping) ends the
//! stream and the car stops within the deadman timeout (0.2 s). Starting it again is the arm
//! edge. A datagram is 16 bytes:
//!
//! ```text
//! 0..4   magic "DRFT"     4  version (2)     5  flags (bit 0: enable)     6..8  zero
//! 8..12  session, u32 little-endian: drawn at random by every operator process
//! 12..16 sequence number, u32 little-endian: 0, 1, 2, … within the session
//! ```
//!
//! The session tells a restarted operator (a new session, accepted at once) from a reordered
//! or replayed heartbeat of an earlier one (an old session, or an old number of this one:
//! ignored); see `Core::on_heartbeat`.

use std::collections::VecDeque;
use std::net::{SocketAddr, UdpSocket};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::mpsc::{Receiver, SyncSender, TrySendError, sync_channel};
use std::thread::JoinHandle;
use std::time::Duration;

use crate::clock::MonotonicClock;
use crate::error::{Error, Result};

/// The datagram's first four bytes.
pub const MAGIC: [u8; 4] = *b"DRFT";
/// The wire format's version.
pub const VERSION: u8 = 2;
/// A heartbeat's length \[bytes\].
pub const LEN: usize = 16;
/// The operator's send period \[s\]: four heartbeats per deadman timeout.
pub const PERIOD: f64 = 0.05;

/// One heartbeat.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Heartbeat {
    /// Whether the operator allows driving.
    pub enable: bool,
    /// The sending operator process's identity, random per process.
    pub session: u32,
    /// Sequence number within the session.
    pub sequence: u32,
}

impl Heartbeat {
    /// The datagram.
    #[must_use]
    pub fn encode(&self) -> [u8; LEN] {
        let mut out = [0; LEN];
        out[..4].copy_from_slice(&MAGIC);
        out[4] = VERSION;
        out[5] = u8::from(self.enable);
        out[8..12].copy_from_slice(&self.session.to_le_bytes());
        out[12..].copy_from_slice(&self.sequence.to_le_bytes());
        out
    }

    /// Parses a datagram.
    ///
    /// # Errors
    /// [`Error::Malformed`] for a wrong length, magic or version.
    pub fn decode(datagram: &[u8]) -> Result<Self> {
        let malformed = |offset, reason: String| Error::Malformed {
            what: "heartbeat",
            offset,
            reason,
        };
        let bytes: &[u8; LEN] = datagram
            .try_into()
            .map_err(|_| malformed(0, format!("{} bytes, expected {LEN}", datagram.len())))?;
        if bytes[..4] != MAGIC {
            return Err(malformed(0, "magic is not \"DRFT\"".into()));
        }
        if bytes[4] != VERSION {
            return Err(malformed(
                4,
                format!("version {}, expected {VERSION}", bytes[4]),
            ));
        }
        let word = |at: usize| {
            let mut w = [0; 4];
            w.copy_from_slice(&bytes[at..at + 4]);
            u32::from_le_bytes(w)
        };
        Ok(Self {
            enable: bytes[5] & 1 != 0,
            session: word(8),
            sequence: word(12),
        })
    }
}

/// Which heartbeats count: those of the newest operator session, each with a higher number
/// than the last. A heartbeat of an unknown session starts a new one at once (a restarted
/// operator) and retires the old; heartbeats of a retired session (reordered or replayed)
/// never count again.
#[derive(Debug, Clone, Default)]
pub struct Sessions {
    /// The current session and its last sequence number.
    current: Option<(u32, u32)>,
    /// Earlier sessions, newest last, at most [`Self::RETIRED`].
    retired: VecDeque<u32>,
}

impl Sessions {
    /// How many earlier sessions are remembered (operator restarts in one run of the car).
    pub const RETIRED: usize = 64;

    /// Whether `heartbeat` counts; it becomes the latest if so.
    pub fn admit(&mut self, heartbeat: &Heartbeat) -> bool {
        let (session, sequence) = (heartbeat.session, heartbeat.sequence);
        match self.current {
            Some((current, last)) if current == session && sequence <= last => return false,
            Some((current, _)) if current == session => {}
            Some((current, _)) => {
                if self.retired.contains(&session) {
                    return false;
                }
                if self.retired.len() == Self::RETIRED {
                    self.retired.pop_front();
                }
                self.retired.push_back(current);
            }
            None => {}
        }
        self.current = Some((session, sequence));
        true
    }
}

/// A heartbeat and its arrival time \[s\] on the receiver's clock.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Arrival {
    /// Arrival time \[s\].
    pub at: f64,
    /// The heartbeat.
    pub heartbeat: Heartbeat,
}

/// Receives heartbeats on a thread and queues them for the loop.
#[derive(Debug)]
pub struct HeartbeatReceiver {
    rx: Receiver<Arrival>,
    stop: Arc<AtomicBool>,
    malformed: Arc<AtomicU64>,
    local: SocketAddr,
    thread: Option<JoinHandle<()>>,
}

impl HeartbeatReceiver {
    /// Binds `listen` and starts the receiving thread; arrivals are stamped by `clock`.
    ///
    /// # Errors
    /// [`Error::Io`] if the socket cannot be bound or configured.
    pub fn spawn(listen: SocketAddr, clock: MonotonicClock) -> Result<Self> {
        let socket = UdpSocket::bind(listen).map_err(|e| Error::io("bind heartbeat socket", &e))?;
        socket
            .set_read_timeout(Some(Duration::from_millis(20)))
            .map_err(|e| Error::io("set heartbeat read timeout", &e))?;
        let local = socket
            .local_addr()
            .map_err(|e| Error::io("heartbeat socket address", &e))?;
        let (tx, rx) = sync_channel(64);
        let stop = Arc::new(AtomicBool::new(false));
        let malformed = Arc::new(AtomicU64::new(0));
        let thread = {
            let stop = Arc::clone(&stop);
            let malformed = Arc::clone(&malformed);
            std::thread::Builder::new()
                .name("heartbeat".into())
                .spawn(move || receive(&socket, &clock, &tx, &stop, &malformed))
                .map_err(|e| Error::io("spawn heartbeat thread", &e))?
        };
        Ok(Self {
            rx,
            stop,
            malformed,
            local,
            thread: Some(thread),
        })
    }

    /// The bound address (the port when `listen` asked for port 0).
    #[must_use]
    pub fn local_addr(&self) -> SocketAddr {
        self.local
    }

    /// Every heartbeat that arrived since the last call, oldest first.
    pub fn drain(&self) -> impl Iterator<Item = Arrival> + '_ {
        self.rx.try_iter()
    }

    /// Datagrams that were not heartbeats \[count\].
    #[must_use]
    pub fn malformed(&self) -> u64 {
        self.malformed.load(Ordering::Relaxed)
    }
}

impl Drop for HeartbeatReceiver {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::Relaxed);
        if let Some(thread) = self.thread.take() {
            let _ = thread.join();
        }
    }
}

fn receive(
    socket: &UdpSocket,
    clock: &MonotonicClock,
    tx: &SyncSender<Arrival>,
    stop: &AtomicBool,
    malformed: &AtomicU64,
) {
    let mut buf = [0; 64];
    while !stop.load(Ordering::Relaxed) {
        let Ok(n) = socket.recv(&mut buf) else {
            continue; // the read timeout, or a transient error: check the stop flag again
        };
        let at = clock.now();
        match Heartbeat::decode(buf.get(..n).unwrap_or_default()) {
            Ok(heartbeat) => match tx.try_send(Arrival { at, heartbeat }) {
                Ok(()) | Err(TrySendError::Full(_)) => {}
                Err(TrySendError::Disconnected(_)) => return,
            },
            Err(_) => {
                malformed.fetch_add(1, Ordering::Relaxed);
            }
        }
    }
}

/// Sends heartbeats to a car.
#[derive(Debug)]
pub struct HeartbeatSender {
    socket: UdpSocket,
    to: SocketAddr,
    session: u32,
    sequence: u32,
}

/// A session identity drawn at random: the standard library's randomly keyed hasher (seeded
/// from the OS's entropy per process and per call).
fn random_session() -> u32 {
    use std::hash::BuildHasher;
    let bits = std::collections::hash_map::RandomState::new().hash_one(0_u8);
    // Fold the 64 random bits into 32.
    #[expect(clippy::cast_possible_truncation, reason = "the low half, on purpose")]
    let folded = (bits ^ (bits >> 32)) as u32;
    folded
}

impl HeartbeatSender {
    /// A sender to `to` from an ephemeral local port, in a new random session.
    ///
    /// # Errors
    /// [`Error::Io`] if no socket can be bound.
    pub fn new(to: SocketAddr) -> Result<Self> {
        let local: SocketAddr = if to.is_ipv4() {
            SocketAddr::from(([0, 0, 0, 0], 0))
        } else {
            SocketAddr::from(([0u16; 8], 0))
        };
        let socket = UdpSocket::bind(local).map_err(|e| Error::io("bind operator socket", &e))?;
        Ok(Self {
            socket,
            to,
            session: random_session(),
            sequence: 0,
        })
    }

    /// This sender's session.
    #[must_use]
    pub fn session(&self) -> u32 {
        self.session
    }

    /// Sends one heartbeat.
    ///
    /// # Errors
    /// [`Error::Io`] if the datagram cannot be sent.
    pub fn send(&mut self, enable: bool) -> Result<()> {
        let heartbeat = Heartbeat {
            enable,
            session: self.session,
            sequence: self.sequence,
        };
        self.sequence = self.sequence.wrapping_add(1);
        self.socket
            .send_to(&heartbeat.encode(), self.to)
            .map_err(|e| Error::io("send heartbeat", &e))?;
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn round_trip_and_rejections() {
        let hb = Heartbeat {
            enable: true,
            session: 0x0102_0304,
            sequence: 0xDEAD_BEEF,
        };
        let bytes = hb.encode();
        assert_eq!(&bytes[..6], b"DRFT\x02\x01");
        assert_eq!(&bytes[8..], [4, 3, 2, 1, 0xEF, 0xBE, 0xAD, 0xDE]);
        assert_eq!(Heartbeat::decode(&bytes).unwrap(), hb);
        assert!(Heartbeat::decode(&bytes[..15]).is_err());
        let mut bad = bytes;
        bad[0] = b'X';
        assert!(Heartbeat::decode(&bad).is_err());
        bad = bytes;
        bad[4] = 1;
        assert!(
            Heartbeat::decode(&bad)
                .unwrap_err()
                .to_string()
                .contains("version 1")
        );
    }

    #[test]
    fn a_new_session_counts_at_once_and_old_ones_never_again() {
        let beat = |session, sequence| Heartbeat {
            enable: true,
            session,
            sequence,
        };
        let mut s = Sessions::default();
        assert!(s.admit(&beat(7, 5000)));
        assert!(!s.admit(&beat(7, 4999)), "reordered");
        assert!(!s.admit(&beat(7, 5000)), "duplicated");
        assert!(s.admit(&beat(7, 5001)));
        assert!(s.admit(&beat(9, 0)), "a restarted operator counts at once");
        assert!(!s.admit(&beat(7, 5002)), "the old session, replayed");
        assert!(s.admit(&beat(9, 1)));
        // The retired list is bounded: the oldest is forgotten first.
        for session in 100..100 + u32::try_from(Sessions::RETIRED).unwrap() {
            assert!(s.admit(&beat(session, 0)));
        }
        assert!(!s.admit(&beat(9, 2)));
        assert!(s.admit(&beat(7, 6000)), "forgotten after RETIRED restarts");
    }

    #[test]
    fn heartbeats_cross_a_real_socket() {
        let clock = MonotonicClock::start();
        let receiver =
            HeartbeatReceiver::spawn(SocketAddr::from(([127, 0, 0, 1], 0)), clock).unwrap();
        let mut sender = HeartbeatSender::new(receiver.local_addr()).unwrap();
        let session = sender.session();
        assert_ne!(
            HeartbeatSender::new(receiver.local_addr())
                .unwrap()
                .session(),
            session,
            "two senders drew the same session (1 in 2^32)"
        );
        sender.send(true).unwrap();
        sender.send(false).unwrap();
        let socket = UdpSocket::bind("127.0.0.1:0").unwrap();
        socket.send_to(b"junk", receiver.local_addr()).unwrap();
        let mut got = Vec::new();
        for _ in 0..100 {
            got.extend(receiver.drain());
            if got.len() == 2 && receiver.malformed() == 1 {
                break;
            }
            std::thread::sleep(Duration::from_millis(5));
        }
        let beats: Vec<_> = got.iter().map(|a| a.heartbeat).collect();
        assert_eq!(
            beats,
            [
                Heartbeat {
                    enable: true,
                    session,
                    sequence: 0
                },
                Heartbeat {
                    enable: false,
                    session,
                    sequence: 1
                }
            ]
        );
        assert_eq!(receiver.malformed(), 1);
        assert!(got[0].at <= got[1].at);
    }
}
