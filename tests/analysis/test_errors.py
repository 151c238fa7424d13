"""Argument errors are also ValueErrors; an analysis that fails on its data is not."""
from __future__ import annotations

import numpy as np
import pytest

from fullfield.analysis import dic, fe, modal, updating
from fullfield.analysis.errors import AnalysisError, ArgumentError
from fullfield.drivers.errors import FullfieldError


@pytest.mark.parametrize("call, words", [
    (lambda: dic.track(np.zeros((2, 64, 64)), np.array([[32, 32]]), subset=30), "odd"),
    (lambda: fe.Beam(length=-1.0, n_elements=10, E=200e9, height=0.01, width=0.02, density=7800.0),
     "length must be a positive"),
    (lambda: modal.lsfd(np.ones((2, 50), complex), np.linspace(1.0, 50.0, 50), []), "no poles given"),
    (lambda: updating.mac(np.ones((2, 10)), np.ones((2, 8))), "locations"),
])
def test_an_argument_error_is_caught_as_a_value_error(call, words):
    try:
        call()
    except ValueError as exc:  # what users of numerical libraries write
        assert isinstance(exc, ArgumentError) and isinstance(exc, FullfieldError)
        assert not isinstance(exc, AnalysisError)
        assert words in str(exc)
    else:
        pytest.fail("no error raised")


def test_a_data_failure_is_an_analysis_error_not_a_value_error():
    x = np.linspace(0.0, 1.0, 40)
    numerical = np.stack([np.sin(np.pi * k * x) for k in (1, 2, 3)])
    measured = np.stack([numerical[0], np.cos(7.3 * x) * np.exp(-3 * x)])   # the second like nothing
    with pytest.raises(AnalysisError, match="measured mode 1 pairs with no numerical mode") as info:
        updating.pair_modes(measured, numerical, threshold=0.9)
    assert isinstance(info.value, FullfieldError)
    assert not isinstance(info.value, ValueError)
