"""Shared fixtures: the real Photron recordings and seeded generators.

The recordings are kept in the repository (``tests/data/photron/``, copied with their README:
origin and licence), so that a clone with nothing beside it tests itself.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

REPO = Path(__file__).resolve().parents[1]
PHOTRON_DATA = REPO / "tests" / "data" / "photron"


@pytest.fixture
def photron_dir() -> Path:
    """Folder of the real Photron recordings (read-only)."""
    if not PHOTRON_DATA.is_dir():
        pytest.fail(f"real Photron recordings not found at {PHOTRON_DATA} (they belong to the repository)")
    return PHOTRON_DATA


@pytest.fixture
def rng() -> np.random.Generator:
    """A seeded generator: every test's randomness is repeatable."""
    return np.random.default_rng(20261213)


def analyze_fails(args: list[str], capsys) -> str:
    """Run ``analyze`` with `args`, check that it refused them in one line (exit 2), return the line."""
    from analysis.pipeline.cli import main as analyze_main

    assert analyze_main(args) == 2
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0, err
    return err
