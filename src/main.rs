//! `drift`, the simulator's command line: `cargo run --release -- run SCENARIO` from the
//! repository root, or `drift run SCENARIO` after `cargo install --path .`.

mod cli;

fn main() -> std::process::ExitCode {
    cli::main()
}
