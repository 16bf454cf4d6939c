//! The onboard program: the car's configuration, the failsafes, the 100 Hz loop that runs the
//! drift controller on motion capture and the VESC, its log, and the simulated car.

pub mod cli;
pub mod config;
pub mod core;
pub mod failsafe;
pub mod heartbeat;
pub mod log;
pub mod realtime;
pub mod run;
pub mod sitl;
pub mod watchdog;
