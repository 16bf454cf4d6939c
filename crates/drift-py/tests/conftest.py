"""Shared fixtures. The tests import the *installed* drift_rc (pip install ./crates/drift-py)."""

from pathlib import Path

import pytest

REPO_ROOT = Path(__file__).resolve().parents[3]


@pytest.fixture
def repo_root() -> Path:
    """The workspace root (holds scenarios/ and tests/golden/)."""
    return REPO_ROOT
