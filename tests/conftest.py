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


def analyze_fails(args: list[str], capsys, status: int = 2) -> str:
    """Run ``analyze`` with `args`, check that it stopped in one line with `status`, return the line.

    2: bad input (refused before any work); 3: a stage found no trustworthy result.
    """
    from fullfield.analysis.pipeline.cli import main as analyze_main

    assert analyze_main(args) == status
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0, err
    return err


#: analyze options for the end-to-end tests: a coarse mesh (the chain, not its accuracy). The cap leaves
#: room for the stopping rule to end the update (7-12 iterations on the short lab): an update that hits
#: its cap is not trusted (analysis.pipeline.route_status), and a run with no trusted route exits 3.
FAST_ANALYSIS = ["--set", "updating.n_elements=150", "--set", "updating.max_iterations=40", "--quiet"]


@pytest.fixture(scope="session")
def short_session(tmp_path_factory) -> Path:
    """A 0.2 s test on the default virtual lab, recorded once for every end-to-end test (read-only)."""
    import yaml

    from fullfield.acquire import config as lab_config
    from fullfield.acquire.run import run_test

    folder = tmp_path_factory.mktemp("lab")
    data = lab_config.merge(lab_config.load_yaml(lab_config.default_text()),
                            {"camera": {"duration": 0.2}, "daq": {"duration": 0.2}})
    config = lab_config.parse(data, yaml.safe_dump(data, sort_keys=False), "<short lab>")
    run_test(config, folder / "session.h5")
    return folder / "session.h5"
