//! `cargo run --release -- run SCENARIO` from the repository root: the `drift-sim` command line
//! (see [`drift::sim::cli`]).

fn main() -> std::process::ExitCode {
    drift::sim::cli::main()
}
