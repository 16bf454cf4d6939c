//! Replays the committed cargo-fuzz corpora (`fuzz/corpus/<target>/`) through the same
//! invariant checks as the fuzz targets ([`drift_hw::fuzzing`]), so every input a fuzzer ever
//! kept, crashes found and fixed included, is re-checked by a stable `cargo test`.

use std::path::{Path, PathBuf};

use drift_hw::fuzzing;

/// The files of `fuzz/corpus/<target>/`, sorted; fails if the directory is missing or empty.
fn corpus(target: &str) -> Vec<PathBuf> {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../../fuzz/corpus")
        .join(target);
    let mut files: Vec<PathBuf> = std::fs::read_dir(&dir)
        .unwrap_or_else(|e| panic!("corpus {}: {e}", dir.display()))
        .map(|entry| entry.unwrap().path())
        .filter(|path| path.is_file())
        .collect();
    files.sort();
    assert!(!files.is_empty(), "corpus {} is empty", dir.display());
    files
}

/// Runs `check` on every corpus file of `target`, naming the file that breaks an invariant.
fn replay(target: &str, check: fn(&[u8])) {
    for path in corpus(target) {
        let data = std::fs::read(&path).unwrap();
        if std::panic::catch_unwind(|| check(&data)).is_err() {
            panic!("fuzz corpus file {} breaks an invariant", path.display());
        }
    }
}

#[test]
fn fuzz_corpus_vesc_decoder() {
    replay("vesc_decoder", fuzzing::vesc_decoder);
}

#[test]
fn fuzz_corpus_vesc_reply() {
    replay("vesc_reply", fuzzing::vesc_reply);
}

#[test]
fn fuzz_corpus_natnet_frame() {
    replay("natnet_frame", fuzzing::natnet_frame);
}

#[test]
fn fuzz_corpus_vicon_packet() {
    replay("vicon_packet", fuzzing::vicon_packet);
}

#[test]
fn fuzz_corpus_car_config() {
    replay("car_config", fuzzing::car_config);
}
