//! Fuzz target `vesc_reply`: the invariants are in `drift_hw::fuzzing::vesc_reply`, shared with the corpus
//! replay test (`crates/drift-hw/tests/fuzz_corpus.rs`).
#![no_main]

libfuzzer_sys::fuzz_target!(|data: &[u8]| drift_hw::fuzzing::vesc_reply(data));
