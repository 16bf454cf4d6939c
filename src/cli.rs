//! The `drift` command line: run scenarios, check them, print drift equilibria, sweep, bench.
//!
//! A binary's module: it reports errors with `anyhow`, the libraries it calls return typed
//! ones.

use std::path::{Path, PathBuf};
use std::process::ExitCode;

/// Prints a line to stdout like `println!`, but a stdout that closed (the reader of a pipe
/// gone, as with `| head`) is an error for the caller to return, not a panic.
macro_rules! say {
    ($($arg:tt)*) => {{
        use std::io::Write as _;
        writeln!(std::io::stdout().lock(), $($arg)*)
    }};
}

use anyhow::Context as _;
use clap::{Parser, Subcommand, ValueEnum};
use drift::model::{
    Equilibrium, EquilibriumTable, TableGrip, TireModel, TireParams, Vehicle, VehicleParams,
};
use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};
use serde::Serialize;

use drift::io::scenario::{self, Scenario};
use drift::sim::bench;
use drift::sim::sweep::{self, GridAxis, RandomRange, SweepSpec};
use drift::sim::{metrics, output, runner};

/// Exit code for invalid input (a scenario that does not load).
const INVALID_INPUT: u8 = 2;

/// Simulate the hierarchical drift controller on the paper's benchmark tasks.
#[derive(Debug, Parser)]
#[command(name = "drift", version, about, long_about = None)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Debug, Subcommand)]
enum Command {
    /// Run one scenario: print its metrics and write trace.csv, metrics.json, log.mcap and plots.
    ///
    /// Example: drift run scenarios/fixed_circle.toml --out runs/fixed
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
    /// Example: drift check scenarios/*.toml
    Check {
        /// The scenario files.
        #[arg(required = true)]
        files: Vec<PathBuf>,
    },
    /// Print every drift equilibrium (open-loop stability, eigenvalues) of a circle, or write
    /// the feedforward table over grip × curvature as JSON.
    ///
    /// The equilibria are counter-clockwise drifts (β < 0); the clockwise ones mirror them.
    #[command(after_help = "Examples:\n  \
        drift equilibria --vehicle fullsize --tire snow --radius 10\n  \
        drift equilibria --vehicle rc10 --beta -1.3 --json\n  \
        drift equilibria --mu 0.3 --table table.json --grips 0.03:0.40:0.01")]
    Equilibria(EquilibriaArgs),
    /// Run variations of a scenario in parallel and summarise them (summary.csv, success
    /// rates, percentiles).
    ///
    /// Keys are dotted paths into the scenario file (`initial.vx`, `task.radius`, `seed`,
    /// `controller.overrides.curvature.pid.kp`, `ground.changes.0.at`…); values are TOML
    /// scalars. Grid, random draws and seeds combine as a product. A variant succeeds when β
    /// settles and the largest radius error from the last `from_times` entry is within
    /// `--success-radius-error`.
    #[command(after_help = "Examples:\n  \
        drift sweep scenarios/fixed_circle.toml --grid initial.vx=0.5,1,2 --seeds 4\n  \
        drift sweep scenarios/fixed_circle.toml --random 32 --vary task.radius=8..12 \\\n      \
        --vary controller.overrides.curvature.pid.kp=2.5..10 --seed 7 --threads 2\n      \
        the curvature loop's kp from half to twice the default's 5 (the gains are in the\n      \
        drift's own units, docs/tuning.md)")]
    Sweep(SweepArgs),
    /// Run a benchmark suite: every case over its noise seeds, in parallel, scored against the
    /// suite's limits; print a table and the failed cases, write the summary.
    ///
    /// A suite (TOML, format in suites/README.md) has groups: a base scenario, axes of dotted
    /// scenario keys whose Cartesian product gives the cases (one key, several keys that change
    /// together, or named variants), seeds per case, and limits on metrics of metrics.json
    /// (`radius_error_from[from=30].max`, `events[0].radius_recovery_time`…). A run passes when
    /// every limit holds; a metric that is null (β never settled) or missing fails. Writes
    /// cases.csv (worst value per case and limit), runs.csv, summary.json (every run's
    /// metrics) and overview.svg. Exit code 0 when every run passes, 1 when any fails (or a
    /// run cannot be made), 2 for an invalid suite; --no-fail reports failures and exits 0.
    /// The same suite gives the same files whatever --threads.
    #[command(after_help = "Examples:\n  \
        drift bench suites/ci.toml --no-fail\n      \
        the reduced suite CI runs, report only (seconds), into runs/ci-bench/\n  \
        drift bench\n      \
        the full robustness suite, suites/robustness.toml, into runs/robustness-bench/\n  \
        drift bench --group rc10_fixed_circle --threads 2 --out runs/rc10")]
    Bench(BenchArgs),
    /// Identify the car's tire (B, C, D) and yaw inertia I_z from its logs, the mass and
    /// geometry given: multi-step prediction error over windows of the log, fitted by
    /// Levenberg–Marquardt about the preset's values.
    ///
    /// Reads the `/trace` of MCAP logs written by `drift run` or the car (the excitation
    /// manoeuvre, scenarios/rc10_excite.toml, is made for it). Prints the estimates with 95 %
    /// intervals, which parameters the data did not excite, and each window's prediction
    /// error; writes a `[vehicle]` / `[ground]` block that a scenario accepts as it is. The
    /// inputs are the logged applied actuation, or the commands through the preset's
    /// actuators (--actuators). Gaps up to --max-gap are spanned and counted. Exit code 2 for
    /// a log that cannot be identified (too short, no excitation, gaps that leave too few
    /// windows, not a drift log), naming the file; then nothing is written.
    #[command(after_help = "Examples:\n  \
        drift identify runs/rc10_excite/log.mcap --vehicle rc10 --out runs/rc10_excite/car.toml\n      \
        the log of `drift run scenarios/rc10_excite.toml --out runs/rc10_excite` (3 minutes\n      \
        of the excitation manoeuvre, realistic sensors and actuators)")]
    Identify(IdentifyArgs),
}

/// What stands between the logged commands and the model, for logs without the applied input.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
enum ActuatorArg {
    /// The preset's actuators (dead time, rate-limited lag, range).
    Realistic,
    /// The command as it is.
    Ideal,
}

#[derive(Debug, clap::Args)]
struct IdentifyArgs {
    /// The logs (MCAP, from `drift run` or the car).
    #[arg(required = true, value_name = "LOG.mcap")]
    logs: Vec<PathBuf>,
    /// The car: its mass and geometry are held, its I_z is the prior.
    #[arg(long, value_enum, default_value = "rc10")]
    vehicle: VehicleArg,
    /// The prior tire [default: snow for fullsize, rc-floor for rc10, asphalt for rc5].
    #[arg(long, value_enum)]
    tire: Option<TireArg>,
    /// The actuators that turn logged commands into the model's input, where a log has no
    /// applied input.
    #[arg(long, value_enum, default_value = "realistic")]
    actuators: ActuatorArg,
    /// Prediction window [s].
    #[arg(long, default_value_t = drift::identify::IdentifyParams::default().window)]
    window: f64,
    /// The longest gap between a log's rows that a window spans [s] (rows lost on the way;
    /// the prediction steps across it); a longer one cuts the windows.
    #[arg(long, default_value_t = drift::identify::IdentifyParams::default().max_gap)]
    max_gap: f64,
    /// Start the windows this many rows later (at the log's start and after each gap that
    /// cuts them): the same log cut at another placement, to see how much the fit depends
    /// on where its windows fall.
    #[arg(long, value_name = "ROWS", default_value_t = drift::identify::IdentifyParams::default().window_offset)]
    window_offset: usize,
    /// Fit the windows at N placements (shifted by 1/N of a window each) and report how far
    /// the estimates spread over them; the first placement's fit is the one reported.
    #[arg(long, value_name = "N", default_value_t = drift::identify::IdentifyParams::default().placements,
          value_parser = placement_count)]
    placements: usize,
    /// Write the `[vehicle]` / `[ground]` TOML block here (else it is printed).
    #[arg(long, value_name = "OUT.toml")]
    out: Option<PathBuf>,
    /// RK4 substeps per logged interval of the prediction (more for a log of a continuous car
    /// than the simulator's 0.01 s step resolves).
    #[arg(long, default_value_t = drift::identify::IdentifyParams::default().substeps,
          value_parser = clap::value_parser!(u32).range(1..=1000))]
    substeps: u32,
    /// Print every window's prediction error.
    #[arg(long)]
    windows: bool,
    /// Draw the predicted against the logged trajectory of four windows (the worst, the 90th
    /// percentile, the median and the best by position error) into this SVG.
    #[arg(long, value_name = "FILE.svg")]
    plot: Option<PathBuf>,
}

/// The vehicle presets.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
enum VehicleArg {
    /// The full-size car of the paper's simulations.
    Fullsize,
    /// The 1/10 car.
    Rc10,
    /// The 1/5-scale car (its drifts of R 2.5 m and more are open-loop unstable).
    Rc5,
}

/// The tire presets.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
enum TireArg {
    /// B 5, C 2, D 0.3.
    Snow,
    /// B 4, C 2, D 0.15.
    Ice,
    /// B 6, C 2, D 0.4 (the rc10 car's floor).
    RcFloor,
    /// B 10, C 1.9, D 0.8 (rubber on dry asphalt, the rc5 car's).
    Asphalt,
}

/// What the table's grip axis means.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
enum GripModelArg {
    /// A constant friction coefficient μ (the controller's feedforward model).
    ConstantMu,
    /// The magic formula's D, with the tire's B and C.
    PacejkaD,
}

#[derive(Debug, clap::Args)]
struct EquilibriaArgs {
    /// The vehicle.
    #[arg(long, value_enum, default_value = "fullsize")]
    vehicle: VehicleArg,
    /// The tire [default: snow for fullsize, rc-floor for rc10, asphalt for rc5].
    #[arg(long, value_enum, conflicts_with = "mu")]
    tire: Option<TireArg>,
    /// A constant friction coefficient μ [-] instead of a magic-formula tire.
    #[arg(long)]
    mu: Option<f64>,
    /// Circle radius [m] [default: 10 for fullsize, 1 for rc10, 2.5 for rc5].
    #[arg(long, allow_hyphen_values = true)]
    radius: Option<f64>,
    /// Sideslip β [rad], negative [default: −3π/8 for fullsize, −1.2 for rc10, −1.1 for rc5].
    #[arg(long, allow_hyphen_values = true)]
    beta: Option<f64>,
    /// Print JSON instead of a table.
    #[arg(long)]
    json: bool,
    /// Write the feedforward table (JSON) to this file instead of printing equilibria.
    #[arg(long, value_name = "OUT.json")]
    table: Option<PathBuf>,
    /// The table's grip axis: `start:stop:step` (inclusive) or a comma list [-].
    #[arg(long, default_value = "0.03:0.40:0.01", requires = "table")]
    grips: String,
    /// The table's curvatures, a comma list [1/m] [default: 25 log-spaced from κ0/4 to 4κ0,
    /// κ0 = 1/radius].
    #[arg(long, requires = "table")]
    curvatures: Option<String>,
    /// What the table's grip axis means [default: constant-mu, or pacejka-d with --tire].
    #[arg(long, value_enum, requires = "table")]
    grip_model: Option<GripModelArg>,
}

#[derive(Debug, clap::Args)]
struct SweepArgs {
    /// The scenario file (TOML).
    scenario: PathBuf,
    /// Where to write summary.csv [default: runs/<scenario name>-sweep/].
    #[arg(long, value_name = "DIR")]
    out: Option<PathBuf>,
    /// A grid axis `key=v1,v2,...` (repeatable; the Cartesian product).
    #[arg(long, value_name = "KEY=V1,V2,...")]
    grid: Vec<String>,
    /// Number of random draws of the --vary ranges.
    #[arg(long, value_name = "N", requires = "vary")]
    random: Option<usize>,
    /// A random range `key=lo..hi`, drawn uniformly (repeatable; integer bounds draw integers).
    #[arg(
        long,
        value_name = "KEY=LO..HI",
        requires = "random",
        allow_hyphen_values = true
    )]
    vary: Vec<String>,
    /// Seed of the random draws.
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Run each variant with N noise seeds, from the scenario's seed on.
    #[arg(long, value_name = "N")]
    seeds: Option<usize>,
    /// Override every variant's duration [s].
    #[arg(long)]
    duration: Option<f64>,
    /// Worker threads [default: one per core].
    #[arg(long)]
    threads: Option<usize>,
    /// Largest radius error from the last from-time for a success [-] (0.01 = 1 %).
    #[arg(long, default_value_t = sweep::DEFAULT_SUCCESS_RADIUS_ERROR)]
    success_radius_error: f64,
}

#[derive(Debug, clap::Args)]
struct BenchArgs {
    /// The suite file (TOML).
    #[arg(default_value = "suites/robustness.toml")]
    suite: PathBuf,
    /// Where to write the summary [default: runs/<suite name>-bench/].
    #[arg(long, value_name = "DIR")]
    out: Option<PathBuf>,
    /// Run only this group (repeatable).
    #[arg(long, value_name = "NAME")]
    group: Vec<String>,
    /// Worker threads [default: one per core].
    #[arg(long)]
    threads: Option<usize>,
    /// Report only: list the failed cases but exit 0.
    #[arg(long)]
    no_fail: bool,
}

/// Parses the command line, runs the command and returns the process's exit code: 0 on
/// success, 2 for invalid input (a scenario or an argument), 1 for other failures.
#[must_use]
pub(crate) fn main() -> ExitCode {
    let cli = Cli::parse();
    match run(cli) {
        Ok(code) => code,
        // Whoever read stdout has stopped reading: nothing is left to tell them.
        Err(error) if closed_stdout(&error) => ExitCode::SUCCESS,
        Err(error) => {
            eprintln!("error: {error:#}");
            ExitCode::FAILURE
        }
    }
}

/// Writes `text` to stdout as `print!` does, a closed stdout an error (see [`say`]).
fn emit(text: &str) -> std::io::Result<()> {
    use std::io::Write as _;
    std::io::stdout().lock().write_all(text.as_bytes())
}

/// Whether `error` is a write to a stdout whose reader has gone.
fn closed_stdout(error: &anyhow::Error) -> bool {
    error
        .downcast_ref::<std::io::Error>()
        .is_some_and(|e| e.kind() == std::io::ErrorKind::BrokenPipe)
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
                let Ok(edited) = s.with_duration(duration) else {
                    eprintln!("error: --duration {duration}: must be finite and > 0");
                    return Ok(ExitCode::from(INVALID_INPUT));
                };
                s = edited;
            }
            let dir = out.unwrap_or_else(|| Path::new("runs").join(&s.name));
            let result = runner::run(&s).context("running the scenario")?;
            let m = metrics::compute(&result.rows, s.metrics(), &result.events);
            let counts = output::write_all(&s, &result, &m, &dir)
                .with_context(|| format!("writing the outputs to {}", dir.display()))?;
            say!("{} ({:.0} s simulated)\n", s.name, s.duration())?;
            say!("{}", metrics::print_table(&m))?;
            let messages: u64 = counts.values().sum();
            say!(
                "wrote {}: trace.csv, trace.schema.json, metrics.json, log.mcap ({messages} messages), \
                 plots (*.svg)",
                dir.display()
            )?;
            Ok(ExitCode::SUCCESS)
        }
        Command::Equilibria(args) => equilibria(&args),
        Command::Sweep(args) => run_sweep(&args),
        Command::Bench(args) => run_bench(&args),
        Command::Identify(args) => run_identify(&args),
        Command::Check { files } => {
            let mut ok = true;
            for file in &files {
                if load_or_report(file).is_some() {
                    say!("{}: ok", file.display())?;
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

/// Parses `start:stop:step` (inclusive) or a comma list of numbers.
fn parse_axis(flag: &str, text: &str) -> Result<Vec<f64>, String> {
    let number = |s: &str| {
        s.trim()
            .parse::<f64>()
            .ok()
            .filter(|v| v.is_finite())
            .ok_or_else(|| format!("{flag} {text}: `{}` is not a finite number", s.trim()))
    };
    let parts: Vec<&str> = text.split(':').collect();
    let values = match parts.as_slice() {
        [start, stop, step] => {
            let (start, stop, step) = (number(start)?, number(stop)?, number(step)?);
            if !(step > 0.0 && stop >= start) {
                return Err(format!("{flag} {text}: needs step > 0 and stop >= start"));
            }
            let n = ((stop - start) / step + 1e-9).floor();
            if n > 10_000.0 {
                return Err(format!("{flag} {text}: more than 10000 points"));
            }
            #[expect(
                clippy::cast_possible_truncation,
                clippy::cast_sign_loss,
                reason = "checked in 0..=10000"
            )]
            let n = n as u32;
            // Rounded to 12 decimals so that 0.03 + 37·0.01 is 0.4, not 0.39999999999999997.
            (0..=n)
                .map(|k| ((start + f64::from(k) * step) * 1e12).round() / 1e12)
                .collect()
        }
        [_] => text.split(',').map(number).collect::<Result<Vec<_>, _>>()?,
        _ => return Err(format!("{flag} {text}: expected start:stop:step or a,b,c")),
    };
    if values.is_empty() {
        return Err(format!("{flag} {text}: no values"));
    }
    Ok(values)
}

/// One equilibrium with its derived quantities, for `--json`.
#[derive(Debug, Serialize)]
struct EquilibriumJson<'a> {
    #[serde(flatten)]
    equilibrium: &'a Equilibrium,
    yaw_rate: f64,
    stable: bool,
}

/// The `--json` output of `equilibria`.
#[derive(Debug, Serialize)]
struct EquilibriaJson<'a> {
    vehicle: &'static str,
    tire: TireModel,
    radius: f64,
    sideslip: f64,
    equilibria: Vec<EquilibriumJson<'a>>,
}

fn invalid(message: &str) -> ExitCode {
    eprintln!("error: {message}");
    ExitCode::from(INVALID_INPUT)
}

fn equilibria(args: &EquilibriaArgs) -> anyhow::Result<ExitCode> {
    let (params, vehicle_name, default_tire, default_radius, default_beta) = match args.vehicle {
        VehicleArg::Fullsize => (
            VehicleParams::fullsize(),
            "fullsize",
            TireArg::Snow,
            10.0,
            -3.0 * std::f64::consts::PI / 8.0,
        ),
        VehicleArg::Rc10 => (VehicleParams::rc10(), "rc10", TireArg::RcFloor, 1.0, -1.2),
        VehicleArg::Rc5 => (VehicleParams::rc5(), "rc5", TireArg::Asphalt, 2.5, -1.1),
    };
    let vehicle = Vehicle::new(params).context("building the vehicle")?;
    let tire_params = |t: TireArg| match t {
        TireArg::Snow => TireParams::SNOW,
        TireArg::Ice => TireParams::ICE,
        TireArg::RcFloor => TireParams::RC_FLOOR,
        TireArg::Asphalt => TireParams::ASPHALT,
    };
    let tire_arg = args.tire.unwrap_or(default_tire);
    let tire: TireModel = match args.mu {
        Some(mu) => TireModel::Constant { mu },
        None => tire_params(tire_arg).into(),
    };
    let radius = args.radius.unwrap_or(default_radius);
    let beta = args.beta.unwrap_or(default_beta);
    let model_error = |e: drift::model::Error| match e {
        drift::model::Error::InvalidParameter { .. } | drift::model::Error::InvalidTable(_) => {
            Ok(invalid(&e.to_string()))
        }
        other => Err(anyhow::Error::new(other)),
    };

    if let Some(out) = &args.table {
        let grips = match parse_axis("--grips", &args.grips) {
            Ok(g) => g,
            Err(m) => return Ok(invalid(&m)),
        };
        let kappa0 = 1.0 / radius;
        let curvatures = match &args.curvatures {
            Some(text) => match parse_axis("--curvatures", text) {
                Ok(c) => c,
                Err(m) => return Ok(invalid(&m)),
            },
            None => (0..25)
                .map(|i| kappa0 * 4f64.powf(2.0 * f64::from(i) / 24.0 - 1.0))
                .collect(),
        };
        let grip_model =
            match args
                .grip_model
                .unwrap_or(if args.tire.is_some() && args.mu.is_none() {
                    GripModelArg::PacejkaD
                } else {
                    GripModelArg::ConstantMu
                }) {
                GripModelArg::ConstantMu => TableGrip::ConstantMu,
                GripModelArg::PacejkaD => {
                    let p = tire_params(tire_arg);
                    TableGrip::PacejkaD { b: p.b, c: p.c }
                }
            };
        let (n_grips, n_curv) = (grips.len(), curvatures.len());
        let table = match EquilibriumTable::generate(&vehicle, beta, grip_model, grips, curvatures)
        {
            Ok(t) => t,
            Err(e) => return model_error(e),
        };
        let json = serde_json::to_string_pretty(&table).context("serialising the table")?;
        if let Some(dir) = out.parent().filter(|p| !p.as_os_str().is_empty()) {
            std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
        }
        std::fs::write(out, json + "\n").with_context(|| format!("writing {}", out.display()))?;
        say!(
            "wrote {} ({vehicle_name}, β {beta:.4} rad, {n_grips} grips × {n_curv} curvatures)",
            out.display()
        )?;
        return Ok(ExitCode::SUCCESS);
    }

    let found = match vehicle.drift_equilibria(radius, beta, &tire) {
        Ok(f) => f,
        Err(e) => return model_error(e),
    };
    if args.json {
        let doc = EquilibriaJson {
            vehicle: vehicle_name,
            tire,
            radius,
            sideslip: beta,
            equilibria: found
                .iter()
                .map(|e| EquilibriumJson {
                    equilibrium: e,
                    yaw_rate: e.yaw_rate(),
                    stable: e.is_stable(),
                })
                .collect(),
        };
        say!(
            "{}",
            serde_json::to_string_pretty(&doc).context("serialising")?
        )?;
        return Ok(ExitCode::SUCCESS);
    }
    emit(&format_equilibria(
        vehicle_name,
        &tire,
        radius,
        beta,
        &found,
    ))?;
    Ok(ExitCode::SUCCESS)
}

/// The human-readable equilibria table.
fn format_equilibria(
    vehicle: &str,
    tire: &TireModel,
    radius: f64,
    beta: f64,
    found: &[Equilibrium],
) -> String {
    use std::fmt::Write as _;
    let tire = match tire {
        TireModel::Pacejka(p) => format!("Pacejka B {} C {} D {}", p.b, p.c, p.d),
        TireModel::Constant { mu } => format!("constant μ {mu}"),
    };
    let mut out = String::new();
    let _ = writeln!(
        out,
        "{vehicle} car, {tire}, R {radius} m, β {beta:.4} rad ({:.1}°), counter-clockwise",
        beta.to_degrees()
    );
    let _ = writeln!(
        out,
        "{} equilibri{}\n",
        found.len(),
        if found.len() == 1 { "um" } else { "a" }
    );
    if found.is_empty() {
        return out;
    }
    let _ = writeln!(
        out,
        "{:>3}  {:>9}  {:>9}  {:>9}  {:>8}  {:>10}  {:>8}  {:>9}  eigenvalues [1/s]",
        "#", "V [m/s]", "r [rad/s]", "δ [rad]", "δ [°]", "ω [rad/s]", "stable", "residual"
    );
    for (i, e) in found.iter().enumerate() {
        let eig: Vec<String> = e
            .eigenvalues
            .iter()
            .map(|l| {
                if l.im.abs() < 1e-12 {
                    format!("{:.4}", l.re)
                } else {
                    format!("{:.4}{:+.4}i", l.re, l.im)
                }
            })
            .collect();
        let _ = writeln!(
            out,
            "{:>3}  {:>9.4}  {:>9.4}  {:>9.4}  {:>8.3}  {:>10.3}  {:>8}  {:>9.1e}  {}",
            i + 1,
            e.speed,
            e.yaw_rate(),
            e.steering,
            e.steering.to_degrees(),
            e.wheel_speed,
            if e.is_stable() { "yes" } else { "no" },
            e.residual,
            eig.join(", ")
        );
    }
    out
}

fn run_sweep(args: &SweepArgs) -> anyhow::Result<ExitCode> {
    let spec = match sweep_spec(args) {
        Ok(s) => s,
        Err(e) => return Ok(invalid(&e.to_string())),
    };
    if let Some(d) = args.duration
        && !(d.is_finite() && d > 0.0)
    {
        return Ok(invalid(&format!("--duration {d}: must be finite and > 0")));
    }
    if args.threads == Some(0) {
        return Ok(invalid("--threads must be >= 1"));
    }
    let base = match sweep::Base::load(&args.scenario, args.duration) {
        Ok(b) => b,
        Err(e) => return Ok(invalid(&e.to_string())),
    };
    let variants = match sweep::plan(&spec, base.document()) {
        Ok(v) => v,
        Err(e) => return Ok(invalid(&e.to_string())),
    };
    let pool = sweep::pool(args.threads)?;
    let scenarios = match pool.install(|| base.variants(&variants)) {
        Ok(x) => x,
        Err(e) if e.is_invalid_input() => return Ok(invalid(&e.to_string())),
        Err(e) => return Err(e.into()),
    };
    let base = base.scenario();
    let path = args.out.as_ref().map_or_else(
        || sweep::default_summary_path(&base.name),
        |d| d.join("summary.csv"),
    );
    let bar =
        ProgressBar::with_draw_target(Some(scenarios.len() as u64), ProgressDrawTarget::stderr());
    if let Ok(style) =
        ProgressStyle::with_template("{bar:40} {pos}/{len} variants  {elapsed} (eta {eta})")
    {
        bar.set_style(style);
    }
    let outcomes = sweep::run_all(&scenarios, &pool, &|| bar.inc(1))?;
    // The bar's own clock: the simulation itself never reads one.
    let elapsed = bar.elapsed().as_secs_f64();
    bar.finish_and_clear();
    let summary = sweep::summarise(&variants, &outcomes, args.success_radius_error);
    sweep::write_csv(&summary, &path).with_context(|| format!("writing {}", path.display()))?;
    say!(
        "{}: {} variants, {:.0} s simulated each, {elapsed:.1} s wall\n",
        base.name,
        scenarios.len(),
        base.duration()
    )?;
    emit(&sweep::format_report(&summary))?;
    say!("\nwrote {}", path.display())?;
    Ok(ExitCode::SUCCESS)
}

fn sweep_spec(args: &SweepArgs) -> sweep::Result<SweepSpec> {
    Ok(SweepSpec {
        grid: args
            .grid
            .iter()
            .map(|g| GridAxis::parse(g))
            .collect::<Result<_, _>>()?,
        random: args.random.unwrap_or(0),
        vary: args
            .vary
            .iter()
            .map(|v| RandomRange::parse(v))
            .collect::<Result<_, _>>()?,
        draw_seed: args.seed,
        seeds: args.seeds,
    })
}

fn run_bench(args: &BenchArgs) -> anyhow::Result<ExitCode> {
    if args.threads == Some(0) {
        return Ok(invalid("--threads must be >= 1"));
    }
    let input = |e: bench::BenchError| {
        if e.is_invalid_input() {
            Ok(invalid(&e.to_string()))
        } else {
            Err(anyhow::Error::new(e))
        }
    };
    let suite = match bench::load(&args.suite, &args.group) {
        Ok(s) => s,
        Err(e) => return input(e),
    };
    let pool = sweep::pool(args.threads)?;
    let plan = match bench::prepare(&suite, &pool) {
        Ok(p) => p,
        Err(e) => return input(e),
    };
    let bar = ProgressBar::with_draw_target(
        Some(plan.scenarios().len() as u64),
        ProgressDrawTarget::stderr(),
    );
    if let Ok(style) =
        ProgressStyle::with_template("{bar:40} {pos}/{len} runs  {elapsed} (eta {eta})")
    {
        bar.set_style(style);
    }
    let report = bench::run(&suite, &plan, &pool, &|| bar.inc(1))?;
    // The bar's own clock: the simulation itself never reads one.
    let elapsed = bar.elapsed().as_secs_f64();
    bar.finish_and_clear();
    let dir = args
        .out
        .clone()
        .unwrap_or_else(|| Path::new("runs").join(format!("{}-bench", suite.name)));
    bench::report::write_all(&report, &dir)
        .with_context(|| format!("writing the summary to {}", dir.display()))?;
    emit(&bench::report::format_table(&report))?;
    let failures = bench::report::format_failures(&report);
    if !failures.is_empty() {
        emit(&format!("\n{failures}"))?;
    }
    say!(
        "\n{} runs in {elapsed:.1} s wall; wrote {}: {}",
        plan.scenarios().len(),
        dir.display(),
        bench::report::FILES.join(", ")
    )?;
    Ok(if report.passed() {
        ExitCode::SUCCESS
    } else if args.no_fail {
        say!("--no-fail: failures reported, exit code 0")?;
        ExitCode::SUCCESS
    } else {
        ExitCode::FAILURE
    })
}

fn run_identify(args: &IdentifyArgs) -> anyhow::Result<ExitCode> {
    use drift::identify::{Identification, IdentifyParams, Log, Prior, identify};
    use drift::model::{ActuatorModel, ActuatorParams};
    let (vehicle, actuators, default_tire) = match args.vehicle {
        VehicleArg::Fullsize => (
            VehicleParams::fullsize(),
            ActuatorParams::fullsize(),
            TireArg::Snow,
        ),
        VehicleArg::Rc10 => (
            VehicleParams::rc10(),
            ActuatorParams::rc10(),
            TireArg::RcFloor,
        ),
        VehicleArg::Rc5 => (
            VehicleParams::rc5(),
            ActuatorParams::rc5(),
            TireArg::Asphalt,
        ),
    };
    let prior = Prior {
        vehicle,
        tire: tire_preset(args.tire.unwrap_or(default_tire)),
        actuators: match args.actuators {
            ActuatorArg::Realistic => ActuatorModel::Realistic(actuators),
            ActuatorArg::Ideal => ActuatorModel::Ideal,
        },
    };
    let mut rows = Vec::with_capacity(args.logs.len());
    for path in &args.logs {
        match drift::io::record::read_trace(path) {
            Ok(r) => rows.push(r),
            Err(e) => return Ok(invalid(&e.to_string())),
        }
    }
    let names: Vec<String> = args.logs.iter().map(|p| p.display().to_string()).collect();
    let logs: Vec<Log<'_>> = names
        .iter()
        .zip(&rows)
        .map(|(name, rows)| Log { name, rows })
        .collect();
    let params = IdentifyParams {
        window: args.window,
        max_gap: args.max_gap,
        substeps: args.substeps,
        window_offset: args.window_offset,
        placements: args.placements,
        ..IdentifyParams::default()
    };
    let fit: Identification = match identify(&logs, &prior, &params) {
        Ok(fit) => fit,
        Err(e) => return Ok(invalid(&e.to_string())),
    };
    say!("{}", format_identification(&fit, args.windows))?;
    let block = identified_toml(&fit);
    match &args.out {
        Some(out) => {
            write_whole(out, &block)?;
            say!("wrote {}", out.display())?;
        }
        None => say!("{block}")?,
    }
    if let Some(plot) = &args.plot {
        plot_predictions(plot, &fit)?;
        say!("wrote {}", plot.display())?;
    }
    Ok(ExitCode::SUCCESS)
}

/// Draws the windows of `fit` at the best, median, 90th-percentile and worst position error.
fn plot_predictions(path: &Path, fit: &drift::identify::Identification) -> anyhow::Result<()> {
    use drift::sim::plot::{PredictionPanel, write_predictions};
    let mut ranked: Vec<&drift::identify::WindowResidual> = fit.windows.iter().collect();
    ranked.sort_by(|a, b| b.position_rms.total_cmp(&a.position_rms));
    let last = ranked.len().saturating_sub(1);
    let picks = [
        ("worst", 0),
        ("90th percentile", last / 10),
        ("median", last / 2),
        ("best", last),
    ];
    let captions: Vec<String> = (picks.iter())
        .filter_map(|(name, i)| {
            let w = ranked.get(*i)?;
            Some(format!(
                "{name}: {} at {:.1} s, position RMS {:.1} mm",
                w.log,
                w.start,
                1000.0 * w.position_rms
            ))
        })
        .collect();
    let panels: Vec<PredictionPanel<'_>> = (picks.iter().zip(&captions))
        .filter_map(|((_, i), caption)| {
            let w = ranked.get(*i)?;
            Some(PredictionPanel {
                caption,
                logged: &w.logged,
                predicted: &w.predicted,
            })
        })
        .collect();
    write_predictions(
        path,
        "drift identify: predicted against logged, at the estimate",
        &panels,
    )?;
    Ok(())
}

/// `--placements`: a count of 1 to 16.
fn placement_count(s: &str) -> Result<usize, String> {
    match s.parse::<usize>() {
        Ok(n) if (1..=16).contains(&n) => Ok(n),
        _ => Err(format!("`{s}` is not a count of 1 to 16")),
    }
}

/// The magic-formula coefficients of a tire preset.
fn tire_preset(t: TireArg) -> TireParams {
    match t {
        TireArg::Snow => TireParams::SNOW,
        TireArg::Ice => TireParams::ICE,
        TireArg::RcFloor => TireParams::RC_FLOOR,
        TireArg::Asphalt => TireParams::ASPHALT,
    }
}

/// `drift identify` warns that its confidence fell when more than one in this many motion-capture
/// frames was lost [count].
const LOST_FRAMES_NOTICE: usize = 100;

/// The estimates, the parameters not excited and (with `windows`) every window's error.
fn format_identification(fit: &drift::identify::Identification, windows: bool) -> String {
    use std::fmt::Write as _;
    let mut s = String::new();
    let _ = writeln!(
        s,
        "parameter          estimate     95 % interval              prior   sd/prior sd   \
         placement spread"
    );
    let _ = writeln!(
        s,
        "(intervals from the spread of the windows; blind to a bias every window shares)"
    );
    for e in &fit.estimates {
        let _ = writeln!(
            s,
            "{:<12} {:>14.6}   [{:>10.6}, {:>10.6}]   {:>10.6}   {:>6.3}   {:>8.2} %{}{}{}",
            e.name,
            e.value,
            e.interval.0,
            e.interval.1,
            e.prior,
            e.sd_ratio,
            100.0 * e.placement_spread,
            if e.placement_dependent() {
                "  wider than its interval"
            } else {
                ""
            },
            if e.excited { "" } else { "  not excited" },
            if e.at_bound {
                "  (at its bound C = 2)"
            } else {
                ""
            },
        );
    }
    let _ = write!(s, "{}", placement_notice(fit));
    let missed: Vec<&str> = (fit.estimates.iter())
        .filter(|e| !e.excited)
        .map(|e| e.name)
        .collect();
    if missed.is_empty() {
        let _ = writeln!(s, "every parameter was excited");
    } else {
        let _ = writeln!(s, "not excited (the prior decides): {}", missed.join(", "));
    }
    #[expect(clippy::cast_precision_loss, reason = "row counts are far below 2^52")]
    let missing = 100.0 * fit.missing_rows as f64 / (fit.rows + fit.missing_rows) as f64;
    let _ = writeln!(
        s,
        "{} rows, {} missing in gaps ({missing:.1} %), {} gaps too long to span",
        fit.rows, fit.missing_rows, fit.long_gaps
    );
    match fit.frames {
        Some(f) if f.lost * LOST_FRAMES_NOTICE > f.expected => {
            #[expect(
                clippy::cast_precision_loss,
                reason = "frame counts are far below 2^52"
            )]
            let lost = 100.0 * f.lost as f64 / f.expected as f64;
            let _ = writeln!(
                s,
                "motion capture: {} of {} frames lost ({lost:.1} %): confidence is lower than \
                 the intervals say (they do not see the lost frames); {} rows predicted across \
                 a lost frame are left out of the residuals",
                f.lost, f.expected, f.predicted_rows
            );
        }
        Some(f) => {
            let _ = writeln!(
                s,
                "motion capture: {} of {} frames lost, {} rows predicted across one (left out)",
                f.lost, f.expected, f.predicted_rows
            );
        }
        None => {
            let _ = writeln!(
                s,
                "motion capture: no pose times logged (frame losses unknown)"
            );
        }
    }
    let n = fit.windows.len();
    let worst = (fit.windows.iter()).max_by(|a, b| a.position_rms.total_cmp(&b.position_rms));
    let _ = writeln!(
        s,
        "{n} windows, residual RMS {:.5} m in position, {:.5} rad in yaw, {} iterations",
        fit.position_rms, fit.yaw_rms, fit.iterations
    );
    if let Some(w) = worst {
        let _ = writeln!(
            s,
            "worst window: {} at {:.2} s, position RMS {:.4} m, yaw RMS {:.4} rad",
            w.log, w.start, w.position_rms, w.yaw_rms
        );
    }
    for name in &fit.replayed {
        let _ = writeln!(
            s,
            "{name}: no applied input logged, commands replayed through the actuators"
        );
    }
    if windows {
        let _ = writeln!(
            s,
            "log                    start [s]   position RMS [m]   yaw RMS [rad]"
        );
        for w in &fit.windows {
            let _ = writeln!(
                s,
                "{:<20} {:>11.2} {:>18.5} {:>15.5}",
                w.log, w.start, w.position_rms, w.yaw_rms
            );
        }
    }
    s
}

/// What the fits at the other window placements say: the shifts fitted, any that failed, and
/// whether an estimate depends on the placement more than its interval says.
fn placement_notice(fit: &drift::identify::Identification) -> String {
    use std::fmt::Write as _;
    let mut s = String::new();
    let shifts: Vec<String> = (fit.placements.iter())
        .map(|p| format!("{}", p.shift))
        .collect();
    let _ = writeln!(
        s,
        "placement spread: over the windows fitted at {} placements (shifted by {} of a window)",
        fit.placements.len(),
        shifts.join(", ")
    );
    for p in &fit.placements {
        if let Err(e) = &p.fit {
            let _ = writeln!(
                s,
                "windows shifted by {} of a window: not fitted: {e}",
                p.shift
            );
        }
    }
    let dependent: Vec<String> = (fit.estimates.iter())
        .filter(|e| e.placement_dependent())
        .map(|e| {
            format!(
                "{} spreads {:.2} % against its interval's ±{:.2} %",
                e.name,
                100.0 * e.placement_spread,
                100.0 * (e.interval.1 / e.value).ln()
            )
        })
        .collect();
    if !dependent.is_empty() {
        let _ = writeln!(
            s,
            "window placement: confidence is lower than the intervals say: the estimates depend \
             on where the windows fall ({})",
            dependent.join("; ")
        );
    }
    s
}

/// The `[vehicle]` and `[ground]` tables of the identified car, as a scenario takes them.
fn identified_toml(fit: &drift::identify::Identification) -> String {
    let v = &fit.vehicle;
    let t = &fit.tire;
    let spread: Vec<String> = (fit.estimates.iter())
        .map(|e| {
            format!(
                "{} {:.2} %{}",
                e.name,
                100.0 * e.placement_spread,
                if e.placement_dependent() {
                    " (wider than its interval)"
                } else {
                    ""
                }
            )
        })
        .collect();
    format!(
        "# identified by `drift identify` (mass and geometry as given)\n\
         # spread over {} window placements: {}\n\
         [vehicle.params]\n\
         mass = {}\nyaw_inertia = {}\nlf = {}\nlr = {}\n\
         wheel_radius_front = {}\nwheel_radius_rear = {}\ncg_height = {}\n\
         gravity = {}\nslip_speed_floor = {}\n\n\
         [ground]\n\
         tire = {{ kind = \"pacejka\", b = {}, c = {}, d = {} }}\n",
        fit.placements.len(),
        spread.join(", "),
        v.mass,
        v.yaw_inertia,
        v.lf,
        v.lr,
        v.wheel_radius_front,
        v.wheel_radius_rear,
        v.cg_height,
        v.gravity,
        v.slip_speed_floor,
        t.b,
        t.c,
        t.d
    )
}

/// Writes `text` to `path` whole or not at all: through a temporary file beside it.
fn write_whole(path: &Path, text: &str) -> anyhow::Result<()> {
    let partial = path.with_extension("toml.partial");
    std::fs::write(&partial, text)
        .and_then(|()| std::fs::rename(&partial, path))
        .with_context(|| format!("writing {}", path.display()))
        .inspect_err(|_| {
            let _ = std::fs::remove_file(&partial);
        })
}
