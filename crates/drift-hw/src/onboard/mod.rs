//! The onboard program: the car's configuration, the failsafes, the 100 Hz loop that runs the
//! drift controller on motion capture and the VESC, and its log. Its command line is the
//! `drift-onboard` binary's; the simulated car is the `drift-sitl` crate.

pub mod config;
pub mod core;
pub mod error;
pub mod failsafe;
pub mod heartbeat;
pub mod log;
pub mod notice;
pub mod realtime;
pub mod rejected;
pub mod run;
pub mod watchdog;
