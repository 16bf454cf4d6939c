//! `drift-sitl`: the simulated car for `drift-onboard` (see [`drift_sitl`]).

use std::path::PathBuf;
use std::process::ExitCode;
use std::sync::Arc;
use std::sync::atomic::AtomicBool;

use anyhow::Context as _;
use clap::Parser;
use drift_hw::onboard::config::OnboardConfig;
use drift_sitl::{Outage, SitlOptions};

/// The exit code of a file that does not load.
const EXIT_INVALID: u8 = 2;

#[derive(Debug, Parser)]
#[command(
    name = "drift-sitl",
    version,
    about = "Play the car for drift-onboard: a scenario's vehicle in real time behind a pseudo-terminal VESC and a NatNet server.",
    long_about = "Play the car for drift-onboard: a scenario's vehicle in real time behind a \
pseudo-terminal VESC (linked at the car config's `vesc.port`) and a NatNet server (at \
`mocap.server`:`command_port`).\n\n\
Start it first, then `drift-onboard --config` with the same file, then `drift-onboard \
operator`. The car waits on its start pose until the first drive command; it writes \
trace.csv (the true state), metrics.json and report.json to --out when the simulated time \
is over or on Ctrl-C.",
    after_help = "Example:\n  \
drift-sitl scenarios/fixed_circle.toml --config config/sitl_car.toml --out runs/sitl --duration 40"
)]
struct Cli {
    /// The scenario (its vehicle, ground, start, sensor noise and task).
    #[arg(value_name = "SCENARIO.TOML")]
    scenario: PathBuf,
    /// The car configuration the onboard program uses.
    #[arg(long, value_name = "CAR.TOML")]
    config: PathBuf,
    /// Output directory.
    #[arg(long, value_name = "DIR")]
    out: PathBuf,
    /// Simulated time after the first drive command [s] (default: the scenario's).
    #[arg(long, value_name = "SECONDS")]
    duration: Option<f64>,
    /// Send no mocap frames from START for DURATION seconds after the first drive command
    /// (repeatable), for example 20:0.15.
    #[arg(long = "mocap-outage", value_name = "START:DURATION")]
    outages: Vec<Outage>,
    /// Close the serial line this many seconds after the first drive command.
    #[arg(long, value_name = "SECONDS")]
    close_serial_at: Option<f64>,
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    let scenario = match drift_io::scenario::load(&cli.scenario) {
        Ok(s) => s,
        Err(e) => {
            eprintln!("error: {e}");
            return ExitCode::from(EXIT_INVALID);
        }
    };
    let config = match OnboardConfig::load(&cli.config) {
        Ok(c) => c,
        Err(e) => {
            eprintln!("error: {e}");
            return ExitCode::from(EXIT_INVALID);
        }
    };
    for line in drift_sitl::filter_mismatches(&scenario, &config) {
        eprintln!("note: {line}");
    }
    match simulate(&scenario, &config, cli) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e:#}");
            ExitCode::FAILURE
        }
    }
}

fn simulate(
    scenario: &drift_io::scenario::Scenario,
    config: &OnboardConfig,
    cli: Cli,
) -> anyhow::Result<()> {
    let stop = Arc::new(AtomicBool::new(false));
    for signal in [signal_hook::consts::SIGINT, signal_hook::consts::SIGTERM] {
        signal_hook::flag::register(signal, Arc::clone(&stop))
            .context("installing the signal handlers")?;
    }
    let options = SitlOptions {
        duration: cli.duration,
        out: cli.out,
        outages: cli.outages,
        close_serial_at: cli.close_serial_at,
        silent_imu: false,
        corrupt_replies: 0.0,
        clock: None,
        stop,
    };
    let outcome = drift_sitl::run(scenario, config, &options)?;
    println!("{}", drift_sim::metrics::print_table(&outcome.metrics));
    Ok(())
}
