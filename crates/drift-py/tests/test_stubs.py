"""The type stubs match the extension module (mypy's stubtest), when mypy is installed."""

import subprocess
import sys

import pytest


def test_stubtest_passes(tmp_path):
    pytest.importorskip("mypy")
    done = subprocess.run(
        [sys.executable, "-m", "mypy.stubtest", "drift_rc._native"],
        capture_output=True,
        text=True,
        cwd=tmp_path,
        check=False,
    )
    assert done.returncode == 0, done.stdout + done.stderr
