"""FrameWindow: a window of a video's frames, indexed as the video itself and pickled by path."""
from __future__ import annotations

import pickle

import numpy as np
import pytest

from fullfield.drivers.errors import FormatError
from fullfield.drivers.formats.photron import open_video, save_video
from fullfield.drivers.records import FrameWindow


def test_a_window_reads_what_the_video_reads_there_and_pickles_by_path(tmp_path):
    frames = np.random.default_rng(0).integers(0, 4096, (30, 8, 12)).astype(np.uint16)
    with open_video(save_video(tmp_path / "v.cihx", frames, fps=1000.0, bits=12)) as video:
        window = FrameWindow(video.frames, 5, 25)
        assert window.shape == (20, 8, 12) and len(window) == 20
        assert np.array_equal(window[0], frames[5]) and np.array_equal(window[-1], frames[24])
        assert np.array_equal(window[3:9], frames[8:14]) and np.array_equal(window[::7], frames[5:25:7])
        assert np.array_equal(window[2, 1:3], frames[7, 1:3]) and np.array_equal(window[:4, :, 2], frames[5:9, :, 2])
        again = pickle.loads(pickle.dumps(window))
        assert np.array_equal(np.asarray(again), frames[5:25])
        assert len(pickle.dumps(window)) < 2000                      # the path, not the pixels
        with pytest.raises(IndexError):
            window[20]
    with pytest.raises(FormatError, match="not inside"):
        FrameWindow(frames, 10, 40)
