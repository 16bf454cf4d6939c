//! The `drift-onboard` command line (work in progress).

/// Runs `drift-onboard`.
#[must_use]
pub fn main() -> std::process::ExitCode {
    std::process::ExitCode::FAILURE
}
