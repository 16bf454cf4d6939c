//! Fuzz target `car_config`: the invariants are in `drift_hw::fuzzing::car_config`, shared with the corpus
//! replay test (`crates/drift-hw/tests/fuzz_corpus.rs`).
#![no_main]

libfuzzer_sys::fuzz_target!(|data: &[u8]| drift_hw::fuzzing::car_config(data));
