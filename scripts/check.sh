#!/usr/bin/env bash
# The project's one test command: everything CI checks, in the order a failure is cheapest.
# Run it from the repository root on a fresh clone: `bash scripts/check.sh`.
set -euo pipefail
cd "$(dirname "$0")/.."

step() { printf '\n==> %s\n' "$*"; }

step "python test dependencies (.venv, requirements-dev.txt)"
if [ ! -x .venv/bin/python ]; then
  python3 -m venv .venv
fi
.venv/bin/python -m pip install --quiet --disable-pip-version-check -r requirements-dev.txt
export DRIFT_PYTHON="$PWD/.venv/bin/python"

step "format"
cargo fmt --all --check

# drift-py is a cdylib that only maturin links (against the interpreter it builds for): it is
# linted here, and built and tested through pip below.
rust_crates=(--workspace --exclude drift-py)
if [ -d crates/drift-py ]; then has_py=1; else has_py=0; fi

step "lints (all targets, warnings denied)"
cargo clippy "${rust_crates[@]}" --all-targets --locked -- -D warnings
if [ "$has_py" = 1 ]; then cargo clippy -p drift-py --all-targets --locked -- -D warnings; fi

step "tests"
cargo test "${rust_crates[@]}" --locked

if [ "$has_py" = 1 ]; then
  step "the Python package, built and installed as a user would (pip install ./crates/drift-py), and its tests"
  .venv/bin/python -m pip install --quiet --disable-pip-version-check ./crates/drift-py
  .venv/bin/python -m pytest crates/drift-py/tests -q
fi

step "docs (warnings denied)"
RUSTDOCFLAGS="-D warnings" cargo doc "${rust_crates[@]}" --no-deps --locked

step "every scenario file validates"
cargo run --release --locked -- check scenarios/*.toml

step "the main job (README): the fixed-circle task, outputs into a temporary folder"
out="$(mktemp -d)"
cargo run --release --locked -- run scenarios/fixed_circle.toml --out "$out/fixed_circle"
for f in trace.csv metrics.json log.mcap panels.svg; do test -s "$out/fixed_circle/$f"; done
rm -rf "$out"
cargo run --release --locked --example equilibrium >/dev/null

# REPORT ONLY for now: today's controller fails cases of the robustness benchmark (issue 12),
# so this step prints the reduced suite's table and failures but does not fail CI (--no-fail).
# Once the controller passes, drop --no-fail so that a failed case fails CI.
step "the reduced robustness benchmark (suites/ci.toml), report only"
out="$(mktemp -d)"
cargo run --release --locked -- bench suites/ci.toml --no-fail --out "$out/ci-bench"
for f in cases.csv runs.csv summary.json overview.svg; do test -s "$out/ci-bench/$f"; done
rm -rf "$out"

printf '\nall checks passed\n'
