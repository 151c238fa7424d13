"""The partial-fraction basis of a modal model, shared by LSCF, LSFD and the pole refinement.

An FRF with fixed poles is linear in its residues: the basis columns depend only on the poles
and the frequency lines, so one design matrix serves every location (METHOD.md Sec. 2).
"""
from __future__ import annotations

import numpy as np

from fullfield.analysis.errors import ArgumentError

__all__ = ["partial_fraction_basis", "pole_lambdas"]


def pole_lambdas(poles) -> np.ndarray:
    """The poles as a flat complex array, checked: one per mode, finite, positive imaginary part.

    Parameters
    ----------
    poles : Poles or array_like of complex
        Selected poles (anything with a ``lambdas`` attribute) or the poles themselves, rad/s.

    Returns
    -------
    ndarray, shape (n_modes,), complex
        ``-zeta w + i w sqrt(1 - zeta^2)``, rad/s.

    Raises
    ------
    ArgumentError
        On no poles, a non-finite pole, or a pole given with its conjugate.
    """
    lam = np.asarray(getattr(poles, "lambdas", poles), dtype=complex).ravel()
    if lam.size == 0:
        raise ArgumentError("no poles given: LSFD needs at least one pole (select poles first)")
    if not np.all(np.isfinite(lam)):
        raise ArgumentError("a pole is NaN/inf; pass finite poles (rad/s)")
    if np.any(lam.imag <= 0):
        raise ArgumentError("poles must be given once, with positive imaginary part (rad/s): "
                            f"got {lam[lam.imag <= 0]}")
    return lam


def partial_fraction_basis(freq: np.ndarray, lam: np.ndarray, power: int, lower: bool, upper: bool
                           ) -> np.ndarray:
    """Complex design matrix (n_freq, 2 n_modes + n_res) for real unknowns.

    Modal columns are ``R / (i w - lambda) + conj(R) / (i w - conj(lambda))`` for (Re R, Im R):
    ``R`` is the residue of the measured quantity (``lambda^p A`` for receptance constants A),
    the form an exponential window leaves unchanged. The residual columns are the receptance
    terms ``-1 / w^2`` and ``1`` times ``(i w)^p``.

    Parameters
    ----------
    freq : ndarray, shape (n_freq,)
        Frequency lines, Hz (above 0 when `lower` is set).
    lam : ndarray, shape (n_modes,), complex
        Poles, rad/s, positive imaginary parts.
    power : int
        Power of ``i w`` of the FRF kind (0 receptance, 1 mobility, 2 accelerance).
    lower, upper : bool
        Add the lower (mass-like, ``-1 / w^2``) and the upper (stiffness-like, constant)
        residual column.

    Returns
    -------
    ndarray, shape (n_freq, 2 n_modes + lower + upper), complex
        Columns ``(Re R_1, Im R_1, ..., Re R_n, Im R_n, lower, upper)``.
    """
    iw = 2j * np.pi * freq
    p = 1.0 / (iw[:, None] - lam[None, :])
    q = 1.0 / (iw[:, None] - np.conj(lam)[None, :])
    cols = [p + q, 1j * (p - q)]
    # Interleave (Re A_r, Im A_r) per mode.
    modal = np.stack(cols, axis=-1).reshape(freq.size, 2 * lam.size)
    columns = []
    if lower:
        columns.append(-1.0 / (2 * np.pi * freq) ** 2)
    if upper:
        columns.append(np.ones(freq.size))
    extra = np.asarray(columns, dtype=complex).T.reshape(freq.size, len(columns))
    if power:
        extra = extra * (iw ** power)[:, None]
    return np.concatenate([modal, extra], axis=1)
