//! The `drift-sim` command line: run scenarios, check them, print drift equilibria, sweep.

use std::path::{Path, PathBuf};
use std::process::ExitCode;

use anyhow::Context as _;
use clap::{Parser, Subcommand};

use drift_sim::scenario::{self, Scenario};
use drift_sim::{metrics, output, runner};

/// Exit code for invalid input (a scenario that does not load).
const INVALID_INPUT: u8 = 2;

/// Simulate the hierarchical drift controller on the paper's benchmark tasks.
#[derive(Debug, Parser)]
#[command(version, about, long_about = None)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Debug, Subcommand)]
enum Command {
    /// Run one scenario: print its metrics and write trace.csv, metrics.json, log.mcap and plots.
    ///
    /// Example: drift-sim run scenarios/fixed_circle.toml --out runs/fixed
    Run {
        /// The scenario file (TOML; see scenarios/README.md).
        scenario: PathBuf,
        /// Output folder [default: runs/<scenario name>/]; replaced if it exists.
        #[arg(long)]
        out: Option<PathBuf>,
        /// Override the scenario's seed.
        #[arg(long)]
        seed: Option<u64>,
        /// Override the scenario's duration [s].
        #[arg(long)]
        duration: Option<f64>,
    },
    /// Validate scenario files without running them; exit code 2 if any is invalid.
    ///
    /// Example: drift-sim check scenarios/*.toml
    Check {
        /// The scenario files.
        #[arg(required = true)]
        files: Vec<PathBuf>,
    },
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    match run(cli) {
        Ok(code) => code,
        Err(error) => {
            eprintln!("error: {error:#}");
            ExitCode::FAILURE
        }
    }
}

fn run(cli: Cli) -> anyhow::Result<ExitCode> {
    match cli.command {
        Command::Run {
            scenario,
            out,
            seed,
            duration,
        } => {
            let Some(mut s) = load_or_report(&scenario) else {
                return Ok(ExitCode::from(INVALID_INPUT));
            };
            if let Some(seed) = seed {
                s.seed = seed;
            }
            if let Some(duration) = duration {
                if !(duration.is_finite() && duration > 0.0) {
                    eprintln!("error: --duration {duration}: must be finite and > 0");
                    return Ok(ExitCode::from(INVALID_INPUT));
                }
                s.duration = duration;
            }
            let dir = out.unwrap_or_else(|| Path::new("runs").join(&s.name));
            let result = runner::run(&s).context("running the scenario")?;
            let m = metrics::compute(&result.rows, &s.metrics, &result.events);
            output::write_all(&s, &result, &m, &dir)
                .with_context(|| format!("writing the outputs to {}", dir.display()))?;
            println!("{} ({:.0} s simulated)\n", s.name, s.duration);
            println!("{}", metrics::print_table(&m));
            println!("wrote {}", dir.display());
            Ok(ExitCode::SUCCESS)
        }
        Command::Check { files } => {
            let mut ok = true;
            for file in &files {
                if load_or_report(file).is_some() {
                    println!("{}: ok", file.display());
                } else {
                    ok = false;
                }
            }
            Ok(if ok {
                ExitCode::SUCCESS
            } else {
                ExitCode::from(INVALID_INPUT)
            })
        }
    }
}

/// Loads a scenario, printing the error (file, line, key, value) if it does not load.
fn load_or_report(path: &Path) -> Option<Scenario> {
    match scenario::load(path) {
        Ok(s) => Some(s),
        Err(e) => {
            eprintln!("error: {e}");
            None
        }
    }
}
