//! The `drift-sim` command line (see [`drift_sim::cli`]).

fn main() -> std::process::ExitCode {
    drift_sim::cli::main()
}
