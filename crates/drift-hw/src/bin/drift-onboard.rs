//! `drift-onboard`: the car's 100 Hz control loop (see `drift_hw::onboard`).

fn main() -> std::process::ExitCode {
    drift_hw::onboard::cli::main()
}
