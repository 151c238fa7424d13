"""Correlating measured and numerical mode shapes: MAC, modal scale factor, mode pairing.

Shapes are arrays ``(mode, location)``, real or complex, at the same locations in the same
order for the two sets compared.
"""
from __future__ import annotations

import numpy as np
from scipy.optimize import linear_sum_assignment

from fullfield.analysis.errors import AnalysisError, ArgumentError

__all__ = ["auto_mac", "mac", "msf", "pair_modes"]


def _shapes(a, name: str) -> np.ndarray:
    arr = np.asarray(a)
    if arr.ndim == 1:
        arr = arr[None, :]
    if arr.ndim != 2 or arr.shape[1] == 0:
        raise ArgumentError(f"{name}: mode shapes must be an array (mode, location), got shape "
                            f"{np.shape(a)}")
    if not np.all(np.isfinite(arr)):
        raise ArgumentError(f"{name}: mode shapes contain NaN or infinity; drop or repair those "
                            "locations first")
    norms = np.sum(np.abs(arr) ** 2, axis=1)
    if np.any(norms == 0):
        raise AnalysisError(f"{name}: mode {int(np.argmin(norms))} is zero at every location")
    return arr


def _same_locations(a: np.ndarray, b: np.ndarray, where: str) -> None:
    if a.shape[1] != b.shape[1]:
        raise ArgumentError(f"{where}: the two sets of shapes have {a.shape[1]} and {b.shape[1]} "
                            "locations; evaluate them at the same locations")


def mac(a, b) -> np.ndarray:
    """Modal Assurance Criterion between every shape of ``a`` and every shape of ``b``.

    ``MAC_ij = |a_i^H b_j|^2 / ((a_i^H a_i) (b_j^H b_j))``, in [0, 1]; 1 for shapes equal up to
    a (complex) factor.

    Parameters
    ----------
    a : array_like, shape (n_a, n_locations)
    b : array_like, shape (n_b, n_locations)

    Returns
    -------
    ndarray, shape (n_a, n_b)
    """
    a, b = _shapes(a, "mac"), _shapes(b, "mac")
    _same_locations(a, b, "mac")
    cross = np.abs(np.conj(a) @ b.T) ** 2
    na = np.sum(np.abs(a) ** 2, axis=1)
    nb = np.sum(np.abs(b) ** 2, axis=1)
    return np.clip(cross / np.outer(na, nb), 0.0, 1.0)


def auto_mac(a) -> np.ndarray:
    """MAC of a set of shapes with itself; far from diagonal when the locations alias modes.

    Parameters
    ----------
    a : array_like, shape (n, n_locations)

    Returns
    -------
    ndarray, shape (n, n)
    """
    return mac(a, a)


def msf(measured, numerical) -> np.ndarray:
    """Modal scale factor that scales each measured shape onto its numerical partner.

    ``MSF_i = (phi_meas_i^H phi_num_i) / (phi_meas_i^H phi_meas_i)`` (for real shapes the
    METHOD.md form ``phi_num^T phi_meas / phi_meas^T phi_meas``), so that ``MSF_i * measured[i]``
    is the least-squares closest multiple of ``measured[i]`` to ``numerical[i]``. It also fixes the 180-degree sign
    ambiguity (a negative MSF flips the measured shape).

    Parameters
    ----------
    measured, numerical : array_like, shape (n, n_locations)
        Paired shapes, row ``i`` of one with row ``i`` of the other.

    Returns
    -------
    ndarray, shape (n,)
        ``msf * measured ~ numerical``; complex if either input is.
    """
    m, n = _shapes(measured, "msf"), _shapes(numerical, "msf")
    _same_locations(m, n, "msf")
    if m.shape[0] != n.shape[0]:
        raise ArgumentError(f"msf: {m.shape[0]} measured and {n.shape[0]} numerical shapes; "
                            "pass paired shapes (use pair_modes first)")
    # Least squares for a scalar s in s m ~ n: s = (m^H n) / (m^H m).
    return np.sum(np.conj(m) * n, axis=1) / np.sum(np.abs(m) ** 2, axis=1)


def pair_modes(measured, numerical, threshold: float = 0.8, labels=None
               ) -> tuple[np.ndarray, np.ndarray]:
    """Pair measured with numerical modes by MAC, one to one.

    The assignment maximises the total MAC of the pairs (Hungarian algorithm), so a
    numerical mode is never used twice; every pair must reach ``threshold``.

    Parameters
    ----------
    measured : array_like, shape (n_measured, n_locations)
    numerical : array_like, shape (n_numerical, n_locations)
        At the same locations; usually more numerical modes than measured.
    threshold : float
        Smallest MAC accepted for a pair, in (0, 1].
    labels : sequence of str, optional
        Names of the measured modes for the error message (default ``"measured mode i"``).

    Returns
    -------
    measured_index, numerical_index : ndarray of int, shape (n_measured,)
        ``measured[measured_index[k]]`` pairs with ``numerical[numerical_index[k]]``;
        ``measured_index`` is ``arange(n_measured)``.

    Raises
    ------
    ArgumentError
        On a threshold outside (0, 1], or shapes that are not (mode, location) arrays of finite
        values at the same locations.
    AnalysisError
        Naming the measured mode that pairs with no numerical mode at the threshold, with its
        best MAC and the numerical mode that gave it.
    """
    if not (0.0 < threshold <= 1.0):
        raise ArgumentError(f"pair_modes: threshold must lie in (0, 1], got {threshold!r}")
    m = mac(measured, numerical)
    n_meas, n_num = m.shape
    names = list(labels) if labels is not None else [f"measured mode {i}" for i in range(n_meas)]
    if n_num < n_meas:
        raise AnalysisError(f"pair_modes: {n_meas} measured modes but only {n_num} numerical; "
                            f"{names[n_num]} and later pair with nothing: compute more FE modes")
    rows, cols = linear_sum_assignment(-m)
    for r, c in zip(rows, cols):
        if m[r, c] < threshold:
            best = int(np.argmax(m[r]))
            raise AnalysisError(
                f"pair_modes: {names[r]} pairs with no numerical mode (best MAC {m[r, best]:.3f} "
                f"with numerical mode {best}, assigned {c} at {m[r, c]:.3f}, threshold "
                f"{threshold}); check the locations, add numerical modes or lower the threshold")
    return rows.astype(int), cols.astype(int)
