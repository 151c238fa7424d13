"""FRF kinds and the frequency lines a fit may use: what every FRF consumer checks first.

Shared by the FRF estimators, LSCF, LSFD and the pole refinement, so that each refuses a
wrong kind or a misshapen FRF array with the same message.
"""
from __future__ import annotations

from typing import Literal

import numpy as np

from fullfield.analysis.errors import ArgumentError

__all__ = ["FrfKind", "KIND_POWER", "fit_lines", "kind_power"]

FrfKind = Literal["receptance", "mobility", "accelerance"]
#: Power of (i omega) that turns a receptance into each kind.
KIND_POWER = {"receptance": 0, "mobility": 1, "accelerance": 2}


def kind_power(kind: str, what: str) -> int:
    """The power of ``i omega`` that turns a receptance into an FRF of `kind`.

    Parameters
    ----------
    kind : {"receptance", "mobility", "accelerance"}
        The FRF kind to check.
    what : str
        What the FRF is (``"response"``, ``"target"``...), named in the error.

    Returns
    -------
    int
        0, 1 or 2.

    Raises
    ------
    ArgumentError
        When `kind` is not one of the three.
    """
    if kind not in KIND_POWER:
        raise ArgumentError(f"{what} FRF kind {kind!r} is unknown; use one of {sorted(KIND_POWER)}")
    return KIND_POWER[kind]


def fit_lines(frf: np.ndarray, freq: np.ndarray, band: tuple[float, float] | None
              ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Checked FRFs and the lines a fit may use (above 0 Hz, inside `band`).

    Parameters
    ----------
    frf : ndarray, shape (n_loc, n_freq) or (n_freq,)
    freq : ndarray, shape (n_freq,), Hz
    band : (float, float) or None, Hz

    Returns
    -------
    h : ndarray, shape (n_loc, n_freq)
    freq : ndarray, shape (n_freq,), float
    keep : ndarray, shape (n_freq,), bool
        The lines to fit.
    """
    freq = np.asarray(freq, dtype=float)
    h = np.asarray(frf)
    if h.ndim == 1:
        h = h[None]
    if h.ndim != 2 or h.shape[1] != freq.size:
        raise ArgumentError(f"frf must be (n_loc, n_freq={freq.size}); got {np.shape(frf)}")
    keep = freq > 0
    if band is not None:
        keep &= (freq >= band[0]) & (freq <= band[1])
    return h, freq, keep
