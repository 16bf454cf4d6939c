//! Integration tests of drift-hw's codecs: byte vectors from protocols.md and the shared golden
//! files, and property tests of the decoders (one binary, C11).
#![allow(clippy::unwrap_used, reason = "tests fail loudly on unexpected errors")]

mod failsafe_envelope;
mod fuzz_corpus;
mod mocap_udp;
mod natnet;
mod onboard_e2e;
mod serial_pty;
mod units;
mod vesc_codec;
mod vicon;

/// A golden file of the shared data directory (`shared/` sits beside the project root).
pub fn shared_data(name: &str) -> Vec<u8> {
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../../../shared/data")
        .join(name);
    std::fs::read(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()))
}

/// Parses space-separated hex bytes.
pub fn hex(s: &str) -> Vec<u8> {
    s.split_whitespace()
        .map(|b| u8::from_str_radix(b, 16).unwrap())
        .collect()
}
