//! `drift-onboard`: the car's 100 Hz control loop (see [`drift_hw::onboard`]) and the
//! operator's deadman.

use std::net::SocketAddr;
use std::path::PathBuf;
use std::process::ExitCode;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Duration;

use clap::{Args, Parser, Subcommand};

use drift_hw::onboard::config::OnboardConfig;
use drift_hw::onboard::heartbeat::{self, HeartbeatSender};
use drift_hw::onboard::run::{RunOptions, run};

/// The exit code of a file that does not load.
const EXIT_INVALID: u8 = 2;

#[derive(Debug, Parser)]
#[command(
    name = "drift-onboard",
    version,
    about = "Drift a real car: the 100 Hz drift controller between motion capture and the VESC, with failsafes and an MCAP log.",
    long_about = "Drift a real car: the 100 Hz drift controller between motion capture and the VESC, \
with failsafes and an MCAP log.\n\n\
With an `[excite]` table in the configuration the car drives the excitation manoeuvre instead \
(scripted steering and wheel-speed steps, turned back at the declared floor's edge), under the \
same failsafes and into the same log, for `drift identify LOG.mcap`.\n\n\
The car only drives while an operator holds the deadman (`drift-onboard operator`), after a \
second of healthy inputs. Ctrl-C stops the car, sends the neutral frames and finishes the log.",
    after_help = "Examples:\n  \
drift-onboard --config config/car.toml                 # drive (needs `operator` running)\n  \
drift-onboard --config excite.toml --log excite.mcap   # car.toml with [excite]: record for `drift identify`\n  \
drift-onboard operator --to 192.168.1.20:51500         # the deadman, from the operator's laptop\n  \
drift-onboard check config/car.toml                    # validate a configuration\n  \
drift-onboard recover logs/drift-1765900000.mcap.partial  # the log of a run that died\n\n\
Without a car, `drift-sitl` plays one (see its --help).",
    args_conflicts_with_subcommands = true,
    subcommand_negates_reqs = true
)]
struct Cli {
    #[command(flatten)]
    drive: DriveArgs,
    #[command(subcommand)]
    command: Option<Commands>,
}

#[derive(Debug, Args)]
struct DriveArgs {
    /// The car's configuration (see config/car.toml).
    #[arg(long, value_name = "CAR.TOML", required = true)]
    config: Option<PathBuf>,
    /// Log file [default: <log.dir>/drift-<unix seconds>.mcap].
    #[arg(long, value_name = "FILE")]
    log: Option<PathBuf>,
    /// Stop after this many seconds, as if interrupted [s].
    #[arg(long, value_name = "SECONDS")]
    duration: Option<f64>,
}

#[derive(Debug, Subcommand)]
enum Commands {
    /// Check configuration files (exit 2 naming the file, line, key and value if one is bad).
    ///
    /// Example: drift-onboard check config/car.toml config/sitl_car.toml
    ///          drift-onboard check --print config/car.toml   # every key, defaults filled in
    Check {
        /// Print each file as the program reads it, every default filled in (TOML on stdout).
        #[arg(long)]
        print: bool,
        /// The files.
        #[arg(required = true, value_name = "CAR.TOML")]
        files: Vec<PathBuf>,
    },
    /// Recover the log of a run that died (SIGKILL, power): copy every message of
    /// LOG.mcap.partial up to its last flush into a complete LOG.mcap that any MCAP reader opens.
    ///
    /// Example: drift-onboard recover logs/drift-1765900000.mcap.partial
    Recover {
        /// The unfinished log.
        #[arg(value_name = "LOG.mcap.partial")]
        partial: PathBuf,
        /// Where to write [default: the name without `.partial`; it must not exist].
        #[arg(long, value_name = "FILE")]
        out: Option<PathBuf>,
    },
    /// Hold the deadman: send enabling heartbeats to the car until Ctrl-C.
    ///
    /// The car drives one second after this starts (if everything else is healthy) and stops
    /// within 0.2 s of it ending, whatever the reason (Ctrl-C, a closed terminal, lost Wi-Fi).
    /// After any stop, restart it to arm again.
    ///
    /// Example: drift-onboard operator --to 192.168.1.20:51500
    Operator {
        /// The car's `[operator] listen` address.
        #[arg(long, value_name = "HOST:PORT")]
        to: SocketAddr,
    },
}

/// Loads a car configuration, printing its error.
fn load(path: &std::path::Path) -> Result<OnboardConfig, ExitCode> {
    OnboardConfig::load(path).map_err(|e| {
        eprintln!("error: {e}");
        ExitCode::from(EXIT_INVALID)
    })
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    match cli.command {
        None => {
            let Some(path) = cli.drive.config else {
                return ExitCode::from(EXIT_INVALID);
            };
            let config = match load(&path) {
                Ok(c) => c,
                Err(code) => return code,
            };
            let options = RunOptions {
                log: cli.drive.log,
                duration: cli.drive.duration,
            };
            match run(&config, &options) {
                Ok(outcome) => {
                    eprintln!(
                        "stopped; log {} ({} ticks, {} late, longest gap {:.1} ms, {} log drops, \
                         {} watchdog stops)",
                        outcome.log.display(),
                        outcome.ticks,
                        outcome.late_ticks,
                        1e3 * outcome.max_period,
                        outcome.summary.dropped,
                        outcome.watchdog_stops
                    );
                    ExitCode::SUCCESS
                }
                Err(e) => {
                    eprintln!("error: {e}");
                    ExitCode::FAILURE
                }
            }
        }
        Some(Commands::Check { print, files }) => {
            let mut code = ExitCode::SUCCESS;
            for file in files {
                match load(&file) {
                    Ok(config) if print => match config.resolved_toml() {
                        Ok(text) => println!("# {}, resolved\n{text}", file.display()),
                        Err(e) => {
                            eprintln!("error: {e}");
                            code = ExitCode::FAILURE;
                        }
                    },
                    Ok(_) => println!("ok: {}", file.display()),
                    Err(c) => code = c,
                }
            }
            code
        }
        Some(Commands::Operator { to }) => operator(to),
        Some(Commands::Recover { partial, out }) => recover(&partial, out),
    }
}

/// `recover`: the partial log into a complete one beside it.
fn recover(partial: &std::path::Path, out: Option<PathBuf>) -> ExitCode {
    let out = out.unwrap_or_else(|| {
        let name = partial.file_name().unwrap_or_default().to_string_lossy();
        let stem = name
            .strip_suffix(".partial")
            .map_or_else(|| format!("{name}.recovered.mcap"), str::to_owned);
        partial.with_file_name(stem)
    });
    if out.exists() {
        eprintln!(
            "error: {} exists; pass --out to write elsewhere",
            out.display()
        );
        return ExitCode::FAILURE;
    }
    match drift_io::record::recover(partial, &out) {
        Ok(r) => {
            let messages: u64 = r.counts.values().sum();
            println!(
                "recovered {messages} messages up to log time {:.3} s into {}",
                r.last_time,
                out.display()
            );
            if let Some(why) = r.stopped_by {
                println!("reading stopped at the unfinished end: {why}");
            }
            ExitCode::SUCCESS
        }
        Err(e) => {
            eprintln!("error: {e}");
            ExitCode::FAILURE
        }
    }
}

/// The deadman: heartbeats every [`heartbeat::PERIOD`] until Ctrl-C, then one disabling
/// heartbeat.
fn operator(to: SocketAddr) -> ExitCode {
    let stop = Arc::new(AtomicBool::new(false));
    for signal in [signal_hook::consts::SIGINT, signal_hook::consts::SIGTERM] {
        if let Err(e) = signal_hook::flag::register(signal, Arc::clone(&stop)) {
            eprintln!("error: installing the signal handlers: {e}");
            return ExitCode::FAILURE;
        }
    }
    let mut sender = match HeartbeatSender::new(to) {
        Ok(s) => s,
        Err(e) => {
            eprintln!("error: {e}");
            return ExitCode::FAILURE;
        }
    };
    eprintln!("holding the deadman for {to}; Ctrl-C releases it");
    while !stop.load(Ordering::Relaxed) {
        if let Err(e) = sender.send(true) {
            eprintln!("warning: {e}");
        }
        std::thread::sleep(Duration::from_secs_f64(heartbeat::PERIOD));
    }
    let _ = sender.send(false);
    eprintln!("deadman released");
    ExitCode::SUCCESS
}
