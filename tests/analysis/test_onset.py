"""The hit's onset in a force and in a video, on signals with a known onset."""
from __future__ import annotations

import numpy as np
import pytest

from fullfield.analysis.dic import motion_onset
from fullfield.analysis.errors import AnalysisError, ArgumentError
from fullfield.analysis.modal import force_onset


def test_force_onset_is_the_start_of_the_rise_to_a_sample():
    rng = np.random.default_rng(1)
    force = rng.normal(0.0, 0.02, 4096)
    pulse = 300.0 * np.sin(np.pi * np.arange(12) / 12)        # a 12-sample half sine from sample 1000
    force[1000:1012] += pulse
    assert abs(force_onset(force) - 1000) <= 1
    assert abs(force_onset(-force) - 1000) <= 1                  # a compression-positive sensor alike
    with pytest.raises(AnalysisError, match="no hit in the force"):
        force_onset(rng.normal(0.0, 0.02, 4096))
    early = force.copy()
    early[10:22] += pulse
    with pytest.raises(AnalysisError, match="rises within its first 64 samples"):
        force_onset(early)
    with pytest.raises(ArgumentError, match="1-D force"):
        force_onset(force[:50])


def test_motion_onset_is_the_first_frame_that_moves_never_one_before():
    rng = np.random.default_rng(2)
    speckle = rng.uniform(0, 4000, size=(40, 200))
    frames = np.empty((120, 40, 200))
    for k in range(120):
        shift = 0.0 if k < 70 else 0.05 * (k - 69)               # moving from frame 70 on
        cols = np.arange(200) - shift
        frames[k] = np.array([np.interp(cols, np.arange(200), row) for row in speckle])
    frames += rng.normal(0.0, 5.0, frames.shape)
    onset = motion_onset(frames)
    assert 70 <= onset <= 72
    with pytest.raises(AnalysisError, match="no motion beyond the camera's noise"):
        motion_onset(speckle[None] + rng.normal(0.0, 5.0, (120, 40, 200)))
    with pytest.raises(ArgumentError, match="at least 5 still frames"):
        motion_onset(frames[:10])
