#!/usr/bin/env bash
# The project's one test command: everything CI checks, in the order a failure is cheapest.
# Run it from the repository root on a fresh clone: `bash scripts/check.sh`.
# Quiet: cargo's progress is left out (--quiet), the tests print one line per test binary
# that ran tests and the failures' output (scripts/summarise_tests.awk); the last line says
# whether every check passed, or at which step one failed.
set -euo pipefail
cd "$(dirname "$0")/.."

current="start"
step() {
  current="$*"
  printf '\n==> %s\n' "$*"
}
trap 'code=$?; if [ "$code" != 0 ]; then printf "\nFAILED (exit %s) at: %s\n" "$code" "$current" >&2; fi' EXIT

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
cargo clippy --quiet "${rust_crates[@]}" --all-targets --locked -- -D warnings
if [ "$has_py" = 1 ]; then cargo clippy --quiet -p drift-py --all-targets --locked -- -D warnings; fi

step "tests"
log="$(mktemp)"
status=0
cargo test "${rust_crates[@]}" --locked --no-fail-fast >"$log" 2>&1 || status=$?
summary="$(awk -f scripts/summarise_tests.awk "$log")"
printf '%s\n' "$summary"
if [ "$status" != 0 ] && ! grep -q ' \.\.\. FAILED$' "$log"; then
  # No test failed, so the build did: its errors are at the end of the log.
  tail -n 80 "$log"
fi
rm -f "$log"
[ "$status" = 0 ]
rust_tests="$(printf '%s\n' "$summary" | tail -n 1)"

if [ "$has_py" = 1 ]; then
  step "the Python package, built and installed as a user would (pip install ./crates/drift-py), and its tests"
  .venv/bin/python -m pip install --quiet --disable-pip-version-check ./crates/drift-py
  log="$(mktemp)"
  status=0
  .venv/bin/python -m pytest crates/drift-py/tests -q >"$log" 2>&1 || status=$?
  cat "$log"
  python_tests="$(tail -n 1 "$log")"
  rm -f "$log"
  [ "$status" = 0 ]

  step "the source distribution builds, and a wheel builds from it alone"
  out="$(mktemp -d)"
  .venv/bin/maturin sdist --manifest-path crates/drift-py/Cargo.toml --out "$out" >/dev/null
  .venv/bin/python -m pip wheel --quiet --disable-pip-version-check --no-deps --wheel-dir "$out" "$out"/drift_rc-*.tar.gz
  test -s "$(ls "$out"/drift_rc-*.whl)"
  rm -rf "$out"
fi

step "docs (warnings denied)"
RUSTDOCFLAGS="-D warnings" cargo doc --quiet "${rust_crates[@]}" --no-deps --locked

step "every scenario file validates"
cargo run --quiet --release --locked -- check scenarios/*.toml

step "the main job (README): the fixed-circle task, outputs into a temporary folder"
out="$(mktemp -d)"
cargo run --quiet --release --locked -- run scenarios/fixed_circle.toml --out "$out/fixed_circle"
for f in trace.csv trace.schema.json metrics.json log.mcap panels.svg; do test -s "$out/fixed_circle/$f"; done
rm -rf "$out"
cargo run --quiet --release --locked --example equilibrium >/dev/null

# REPORT ONLY for now: today's controller fails cases of the robustness benchmark (issue 12),
# so this step prints the reduced suite's table and failures but does not fail CI (--no-fail).
# Once the controller passes, drop --no-fail so that a failed case fails CI.
step "the reduced robustness benchmark (suites/ci.toml), report only"
out="$(mktemp -d)"
cargo run --quiet --release --locked -- bench suites/ci.toml --no-fail --out "$out/ci-bench"
for f in cases.csv runs.csv summary.json overview.svg; do test -s "$out/ci-bench/$f"; done
rm -rf "$out"

printf '\nall checks passed: %s; python tests: %s\n' "$rust_tests" "${python_tests:-none (no crates/drift-py)}"
