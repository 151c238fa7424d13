"""mypy over analysis/ and drivers/ finds no error (settings: ``[tool.mypy]`` in pyproject.toml)."""
from __future__ import annotations

import subprocess
import sys

import pytest

from tests.conftest import REPO

pytestmark = pytest.mark.slow

#: Lines of mypy's report shown when it finds errors.
SHOWN_LINES = 60


def test_mypy_finds_no_error():
    # The interpreter running the tests (the venv's), from the repository root so that mypy
    # reads pyproject.toml: its `files` and strictness, and its cache in .mypy_cache.
    result = subprocess.run([sys.executable, "-m", "mypy"], cwd=REPO, capture_output=True, text=True,
                            timeout=900)
    code = result.returncode
    report = (result.stdout + result.stderr).strip().splitlines()
    shown = "\n".join(report[:SHOWN_LINES])
    more = f"\n... {len(report) - SHOWN_LINES} more lines" if len(report) > SHOWN_LINES else ""
    assert code == 0, f"mypy exited with {code}:\n{shown}{more}"
