"""The paper's numerical experiment (Sec. 3): location weighting decides what updating finds.

999 Euler-Bernoulli elements, E = 180 GPa with elements 500-520 at 36 GPa, 5 modes; dataset B
at 1000 points with Table 1's camera noise, dataset A at 6 random points with its accelerometer
noise; every element's E updated from a uniform 180 GPa (beam 500 x 15 x 10 mm, see
analysis.updating.paper).
"""
from __future__ import annotations

import numpy as np
import pytest

from fullfield.analysis.updating import paper
from fullfield.analysis.updating import update

pytestmark = pytest.mark.slow

ZONE_CENTRE = 510


@pytest.fixture(scope="module")
def dataset_b():
    return paper.dataset_b(np.random.default_rng(1))


@pytest.fixture(scope="module")
def square_result(dataset_b):
    return update(paper.initial_beam(), dataset_b, parameters="E", weighting="square")


def test_square_weighting_finds_the_soft_zone(square_result):
    z = paper.zone_errors(square_result.parameters["E"])
    assert abs(z["centre"] - ZONE_CENTRE) <= 5
    assert z["inside"] <= 0.55                      # the paper: about 55 %
    assert z["outside"] <= 0.06                     # a few per cent
    assert "tolerance" in square_result.stop_reason
    # Physically sensible everywhere: within the range of the true moduli, give or take.
    assert 0.5 * 36e9 < square_result.parameters["E"].min()
    assert square_result.parameters["E"].max() < 1.2 * 180e9


def test_unitary_weighting_gives_meaningless_moduli(dataset_b):
    result = update(paper.initial_beam(), dataset_b, parameters="E", weighting="unitary",
                    max_iterations=10, stop="iterations")
    e = result.parameters["E"]
    z = paper.zone_errors(e)
    # Far outside any steel: moduli beyond 2.5 x the true maximum, or collapsed far below
    # the soft zone's, and tens of per cent wrong outside the zone.
    assert e.max() > 2.5 * 180e9 or e.min() < 0.1 * 36e9
    assert z["outside"] > 0.2


def test_six_random_points_fail_to_find_the_zone():
    rng = np.random.default_rng(7)
    found, zone_mean = [], []
    for _ in range(3):
        data = paper.dataset_a(rng)
        result = update(paper.initial_beam(), data, parameters="E", weighting="unitary")
        e = result.parameters["E"]
        z = paper.zone_errors(e)
        found.append(abs(z["centre"] - ZONE_CENTRE) <= 5 and z["inside"] <= 0.55)
        zone_mean.append(e[paper.SOFT_ZONE].mean())
    assert not any(found)
    # What is found depends heavily on where the six sensors happen to be.
    assert (max(zone_mean) - min(zone_mean)) / paper.E_SOFT > 0.5


def test_total_variation_prior_beats_the_paper_inside_the_zone(dataset_b, square_result):
    # Beyond the paper: an edge-preserving prior on the moduli along the beam (total
    # variation) instead of a penalty on the step alone; it does not fade with the
    # iterations, so the iteration converges instead of drifting into the noise.
    result = update(paper.initial_beam(), dataset_b, parameters="E", weighting="square",
                    regularisation="tv", max_iterations=60, tolerance=2e-5)
    z = paper.zone_errors(result.parameters["E"])
    paper_z = paper.zone_errors(square_result.parameters["E"])
    assert abs(z["centre"] - ZONE_CENTRE) <= 5
    assert z["inside"] <= 0.30
    assert z["inside"] < paper_z["inside"]
    assert z["outside"] <= 0.06
