"""Compiled kernels of the shape sensitivities: a banded solve of many right-hand sides, and the
contraction of its solutions with every element's force vector.

Nelson's shape derivatives need ``(K - lambda M) a_j = c_j`` for every measured location j
(about a thousand right-hand sides on a banded matrix of a few thousand DOFs), then, for every
element e, the dot product of ``a_j`` with the element's 4-DOF vector. LAPACK's ``dgbtrs``
solves the right-hand sides one column at a time, and numpy's contraction makes four strided
passes with temporaries; both are memory-bound. Here the right-hand sides are the rows'
contiguous inner axis, so every elimination step is one vectorised sweep over all of them, and
the contraction writes each element's row once.
"""
from __future__ import annotations

import numba
import numpy as np

__all__ = ["contract_elements", "solve_factored"]


@numba.njit(cache=True, fastmath=False)
def solve_factored(lu: np.ndarray, piv: np.ndarray, kl: int, ku: int, b: np.ndarray) -> None:
    """Solve ``A X = B`` in place with the band LU factors of LAPACK's ``dgbtrf``.

    Parameters
    ----------
    lu : ndarray, shape (2 kl + ku + 1, n)
        ``dgbtrf``'s factors: U in rows ``0 .. kl + ku`` (diagonal in row ``kl + ku``), the
        multipliers of L below it.
    piv : ndarray, shape (n,), int
        ``dgbtrf``'s row interchanges, 0-based (as scipy returns them).
    kl, ku : int
        Sub- and super-diagonals of A.
    b : ndarray, shape (n, n_rhs), C-ordered
        The right-hand sides, one per column; overwritten with the solutions.
    """
    n, n_rhs = b.shape
    kv = kl + ku
    for j in range(n - 1):
        p = piv[j]
        if p != j:
            for c in range(n_rhs):
                t = b[p, c]
                b[p, c] = b[j, c]
                b[j, c] = t
        for i in range(1, min(kl, n - 1 - j) + 1):
            m = lu[kv + i, j]
            if m != 0.0:
                for c in range(n_rhs):
                    b[j + i, c] -= m * b[j, c]
    for i in range(n - 1, -1, -1):
        for jj in range(i + 1, min(n, i + kv + 1)):
            u = lu[kv + i - jj, jj]
            if u != 0.0:
                for c in range(n_rhs):
                    b[i, c] -= u * b[jj, c]
        d = 1.0 / lu[kv, i]
        for c in range(n_rhs):
            b[i, c] *= d


@numba.njit(cache=True, fastmath=False)
def contract_elements(x: np.ndarray, n_pos: int, wvec: np.ndarray, w_at: np.ndarray, bz: np.ndarray,
                      g: np.ndarray, bphi: np.ndarray, half_q: np.ndarray, out_t: np.ndarray) -> None:
    """``out_t[e, j] = -sum_k x[2e + k, j] wvec[e, k] + w_at[j] (bz[e] - half_q[e]) + g[j] bphi[e]``.

    Parameters
    ----------
    x : ndarray, shape (n_dof, n_rhs), C-ordered
        Nelson's particular solutions, one location per column (the first `n_pos` columns).
    n_pos : int
        Locations.
    wvec : ndarray, shape (n_e, 4)
        Each element's ``(dk_e - lambda dm_e) phi_e``, on its DOFs ``2e .. 2e + 3``.
    w_at, g : ndarray, shape (n_pos,)
        The mode's deflection at each location, and the mass-orthogonality correction.
    bz, bphi, half_q : ndarray, shape (n_e,)
        The element vectors contracted with the held-DOF solution and with the mode, and half
        the element's mass energy (the normalisation's derivative).
    out_t : ndarray, shape (n_e, n_pos)
        Written with the result.
    """
    n_e = wvec.shape[0]
    for e in range(n_e):
        row = out_t[e]
        a = bz[e] - half_q[e]
        b = bphi[e]
        for j in range(n_pos):
            row[j] = w_at[j] * a + g[j] * b
        for k in range(4):
            wk = wvec[e, k]
            xr = x[2 * e + k]
            for j in range(n_pos):
                row[j] -= xr[j] * wk
