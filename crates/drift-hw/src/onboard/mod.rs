//! The onboard program: configuration, failsafes, the 100 Hz loop (work in progress).

pub mod cli;
