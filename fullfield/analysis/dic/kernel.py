"""The per-frame-chunk inverse-compositional Gauss-Newton kernel of DIC (numba).

One launch tracks every point through a chunk of frames (parallel over blocks of neighbouring
points, sequential over frames, so each point's previous results predict its next starting
guess). The criterion is the zero-normalised SSD between the reference subset ``f`` and the
current subset ``g`` shifted by ``p``; with translation only, every pixel shares the same
fractional offset, so ``g`` is a separable pass of ``K`` tap weights per axis over a
coefficient patch.

Inverse-compositional step (reference gradients and Hessian computed once per subset)::

    dp = (1 / dg) * sum(A' g) - b,      p <- p - dp

where ``A' = df H^-1 grad f`` with its subset mean removed (which makes the mean of ``g``
drop out), ``b = sum(A' fhat)``, ``fhat = (f - mean f) / df``, ``df``, ``dg`` the
subsets' root sums of squared deviations.

One-directional (1-D) points move along a unit vector ``u`` only: their unknown is the
scalar ``s`` (``p = s u``). Storing ``A'_y = u_y A'_s`` and ``A'_x = u_x A'_s`` and ``b = u b_s``
makes the same step formula move ``p`` by ``u ds``: the kernel tracks both kinds of point
unchanged, and a 1-D point stays on its line. (Points 1-D along an image axis are tracked by
`analysis.dic.axis_kernel` instead, with no prefiltered frames; `track_chunk` skips them.)
``A'_s = J / sum(J^2)`` with ``J`` the exact derivative of the normalised subset along ``u``:
the zero-mean ``(u . grad f) / df`` less its projection on ``fhat``, the change of the
subset's contrast as its content moves. With a speckle that change is nil; with an edge
inside the subset it is not, and the 2-D points' step (which leaves it out) would converge
only linearly there. A step smaller than ``tol`` ends the iteration: Gauss-Newton converges
quadratically near the solution, so the error left after it is far below ``tol``. The ZNCC
reported is ``sum(fhat g) / dg`` at the last interpolated position.

With the plain SSD (``criterion`` SSD) the step is ``dp = sum(A g) - sum(A f)``, ``A = H^-1
grad f`` (1-D: ``u J / sum(J^2)``, ``J = u . grad f``): the same sweep, with ``A`` stored
zero-mean and its mean times ``sum(g)`` added back (`_point_subset`). Its subset keeps its
brightness, so there is no contrast change to follow and the step is exact on edges as it
stands; the ZNCC is reported all the same.
"""
from __future__ import annotations

import math

import numba
import numpy as np

from fullfield.analysis.dic.threads import worth_threads

__all__ = ["AUTO", "ELSEWHERE", "FASTMATH", "FIXED", "HISTORY", "LEFT_IMAGE", "LOW_CORRELATION", "NON_FINITE",
           "NOT_CONVERGED", "NO_TEXTURE", "NO_TEXTURE_ALONG", "OK", "ONE_DIRECTION", "SSD", "TWO_D", "ZNSSD",
           "copy_frames", "image_axes", "prediction_weights", "reference_subsets", "same_as_reference", "track_chunk"]


# Per (point, frame) status codes; names and meanings in analysis.dic.STATUS.
OK = 0
NO_TEXTURE = 1
ONE_DIRECTION = 2
NOT_CONVERGED = 3
LOW_CORRELATION = 4
LEFT_IMAGE = 5
NON_FINITE = 6
NO_TEXTURE_ALONG = 7

#: `track_chunk`'s ``inactive`` code of a point another kernel tracks (left untouched).
ELSEWHERE = 255

# The criterion the Gauss-Newton steps minimise: the zero-normalised SSD (blind to a change of
# the subset's brightness and contrast) or the plain SSD (no offset and gain to estimate: less
# noise on few-feature subsets, but a change of light reads as motion).
ZNSSD = 0
SSD = 1


@numba.njit(cache=True, inline="always")
def _image_axis(uy, ux):
    """0 for a direction along y, 1 along x, else -1: the points `analysis.dic.axis_kernel` tracks."""
    if uy == 1.0 and ux == 0.0:
        return 0
    if uy == 0.0 and ux == 1.0:
        return 1
    return -1


@numba.njit(cache=True)
def image_axes(direction):
    """Per point: 0 if its unit vector is y, 1 if x, else -1 (2-D points' NaN rows, oblique vectors).

    Parameters
    ----------
    direction : float64 (n, 2)
        `reference_subsets`' directions.

    Returns
    -------
    int64 (n,)
    """
    out = np.empty(direction.shape[0], dtype=np.int64)
    for i in range(direction.shape[0]):
        out[i] = _image_axis(direction[i, 0], direction[i, 1])
    return out

# How `reference_subsets` chooses each point's unknowns: both components (2-D), the
# component along a given unit vector (1-D), or per point (2-D where the texture fixes both
# directions, else 1-D along the image axis it fixes).
TWO_D = 0
FIXED = 1
AUTO = 2


#: Number of past results the predictor fits.
HISTORY = 5


def prediction_weights(history: int) -> np.ndarray:
    """Row n: weights on the last n results (newest first) extrapolating one frame ahead.

    Least-squares polynomial of degree min(n - 1, 2) through the samples at t = -1 .. -n,
    evaluated at t = 0 (n = 3 gives 3, -3, 1; n = 2 gives 2, -1; n = 1 repeats).

    Parameters
    ----------
    history : int
        The most results a prediction uses.

    Returns
    -------
    ndarray (history + 1, history), float64
        Row n's first n entries weight the n newest results (row 0 is zero: nothing to go on).
    """
    w = np.zeros((history + 1, history))
    for n in range(1, history + 1):
        t = -np.arange(1, n + 1, dtype=np.float64)
        vander = t[:, None] ** np.arange(min(n - 1, 2) + 1)[None, :]
        w[n, :n] = np.linalg.pinv(vander)[0]
    return w


_PREDICT = prediction_weights(HISTORY)

#: numba fast-math flags without the no-NaN/no-inf assumptions: NaN in a frame must be
#: detected, not optimised away.
FASTMATH = {"nsz", "arcp", "contract", "afn", "reassoc"}


@numba.njit(cache=True, fastmath=FASTMATH, inline="always")
def _hpass4(coef, fi, ra, ca, P, SW, SP, w, tmp):
    w0, w1, w2, w3 = w[0], w[1], w[2], w[3]
    for r in range(P):
        # slice first: indices from 0 are provably non-negative, so no wrap-around checks
        # keep the loop from vectorising
        row = coef[fi, ra + r, ca:ca + SP + 3]
        out = tmp[r]
        for c in range(SP):
            out[c] = w0 * row[c] + w1 * row[c + 1] + w2 * row[c + 2] + w3 * row[c + 3]
        # the padded columns were computed in the same vector sweep; zero them so that they
        # add nothing to the subset's sums
        for c in range(SW, SP):
            out[c] = 0.0


@numba.njit(cache=True, fastmath=FASTMATH, inline="always")
def _hpass6(coef, fi, ra, ca, P, SW, SP, w, tmp):
    w0, w1, w2, w3, w4, w5 = w[0], w[1], w[2], w[3], w[4], w[5]
    for r in range(P):
        row = coef[fi, ra + r, ca:ca + SP + 5]
        out = tmp[r]
        for c in range(SP):
            out[c] = (w0 * row[c] + w1 * row[c + 1] + w2 * row[c + 2] + w3 * row[c + 3]
                      + w4 * row[c + 4] + w5 * row[c + 5])
        for c in range(SW, SP):
            out[c] = 0.0


@numba.njit(cache=True, fastmath=FASTMATH, inline="always")
def _vpass4(tmp, SH, SP, w, ay, ax, fhat, i):
    w0, w1, w2, w3 = w[0], w[1], w[2], w[3]
    # float64 sums of the rows' float32 sums (numba widens float32 + float into float64;
    # numpy's stubs follow NEP 50 and type the sum as float32)
    sg: float | np.floating = 0.0
    sgg: float | np.floating = 0.0
    sy: float | np.floating = 0.0
    sx: float | np.floating = 0.0
    sf: float | np.floating = 0.0
    for r in range(SH):
        t0, t1, t2, t3 = tmp[r], tmp[r + 1], tmp[r + 2], tmp[r + 3]
        ayr, axr, fr = ay[i, r], ax[i, r], fhat[i, r]
        a0 = np.float32(0.0)
        a1 = np.float32(0.0)
        a2 = np.float32(0.0)
        a3 = np.float32(0.0)
        a4 = np.float32(0.0)
        for c in range(SP):
            g = w0 * t0[c] + w1 * t1[c] + w2 * t2[c] + w3 * t3[c]
            a0 += g
            a1 += g * g
            a2 += ayr[c] * g
            a3 += axr[c] * g
            a4 += fr[c] * g
        sg += a0
        sgg += a1
        sy += a2
        sx += a3
        sf += a4
    return sg, sgg, sy, sx, sf


@numba.njit(cache=True, fastmath=FASTMATH, inline="always")
def _vpass6(tmp, SH, SP, w, ay, ax, fhat, i):
    w0, w1, w2, w3, w4, w5 = w[0], w[1], w[2], w[3], w[4], w[5]
    # float64 sums of the rows' float32 sums (numba widens float32 + float into float64;
    # numpy's stubs follow NEP 50 and type the sum as float32)
    sg: float | np.floating = 0.0
    sgg: float | np.floating = 0.0
    sy: float | np.floating = 0.0
    sx: float | np.floating = 0.0
    sf: float | np.floating = 0.0
    for r in range(SH):
        t0, t1, t2, t3, t4, t5 = tmp[r], tmp[r + 1], tmp[r + 2], tmp[r + 3], tmp[r + 4], tmp[r + 5]
        ayr, axr, fr = ay[i, r], ax[i, r], fhat[i, r]
        a0 = np.float32(0.0)
        a1 = np.float32(0.0)
        a2 = np.float32(0.0)
        a3 = np.float32(0.0)
        a4 = np.float32(0.0)
        for c in range(SP):
            g = w0 * t0[c] + w1 * t1[c] + w2 * t2[c] + w3 * t3[c] + w4 * t4[c] + w5 * t5[c]
            a0 += g
            a1 += g * g
            a2 += ayr[c] * g
            a3 += axr[c] * g
            a4 += fr[c] * g
        sg += a0
        sgg += a1
        sy += a2
        sx += a3
        sf += a4
    return sg, sgg, sy, sx, sf


@numba.njit(cache=True, fastmath=FASTMATH, inline="always")
def _hpass8(coef, fi, ra, ca, P, SW, SP, w, tmp):
    w0, w1, w2, w3, w4, w5, w6, w7 = w[0], w[1], w[2], w[3], w[4], w[5], w[6], w[7]
    for r in range(P):
        row = coef[fi, ra + r, ca:ca + SP + 7]
        out = tmp[r]
        for c in range(SP):
            out[c] = (w0 * row[c] + w1 * row[c + 1] + w2 * row[c + 2] + w3 * row[c + 3]
                      + w4 * row[c + 4] + w5 * row[c + 5] + w6 * row[c + 6] + w7 * row[c + 7])
        for c in range(SW, SP):
            out[c] = 0.0


@numba.njit(cache=True, fastmath=FASTMATH, inline="always")
def _vpass8(tmp, SH, SP, w, ay, ax, fhat, i):
    w0, w1, w2, w3, w4, w5, w6, w7 = w[0], w[1], w[2], w[3], w[4], w[5], w[6], w[7]
    # float64 sums of the rows' float32 sums (numba widens float32 + float into float64;
    # numpy's stubs follow NEP 50 and type the sum as float32)
    sg: float | np.floating = 0.0
    sgg: float | np.floating = 0.0
    sy: float | np.floating = 0.0
    sx: float | np.floating = 0.0
    sf: float | np.floating = 0.0
    for r in range(SH):
        t0, t1, t2, t3 = tmp[r], tmp[r + 1], tmp[r + 2], tmp[r + 3]
        t4, t5, t6, t7 = tmp[r + 4], tmp[r + 5], tmp[r + 6], tmp[r + 7]
        ayr, axr, fr = ay[i, r], ax[i, r], fhat[i, r]
        a0 = np.float32(0.0)
        a1 = np.float32(0.0)
        a2 = np.float32(0.0)
        a3 = np.float32(0.0)
        a4 = np.float32(0.0)
        for c in range(SP):
            g = (w0 * t0[c] + w1 * t1[c] + w2 * t2[c] + w3 * t3[c]
                 + w4 * t4[c] + w5 * t5[c] + w6 * t6[c] + w7 * t7[c])
            a0 += g
            a1 += g * g
            a2 += ayr[c] * g
            a3 += axr[c] * g
            a4 += fr[c] * g
        sg += a0
        sgg += a1
        sy += a2
        sx += a3
        sf += a4
    return sg, sgg, sy, sx, sf


@numba.njit(cache=True, inline="always")
def same_as_reference(raw, fi, r0, c0, ref, q0, s0, SH, SW) -> bool:
    """Whether a subset of a chunk frame equals one of the reference, pixel for pixel.

    Parameters
    ----------
    raw : float32 (m, H, W)
        The chunk's frames.
    fi : int
        The chunk frame.
    r0, c0 : int
        The current subset's first row and column.
    ref : float32 (H, W)
        The reference frame.
    q0, s0 : int
        The reference subset's first row and column.
    SH, SW : int
        Subset rows and columns.

    Returns
    -------
    bool
        Every pixel of the two subsets is the same.
    """
    for r in range(SH):
        for c in range(SW):
            if raw[fi, r0 + r, c0 + c] != ref[q0 + r, s0 + c]:
                return False
    return True


@numba.njit(cache=True, inline="always")
def _poly_weights(wpoly, t, acc, out):
    """Tap weights at the fractional offset t: out[j] = sum_m wpoly[j, m] t^m.

    Horner's steps run over all taps at once (the taps are independent chains, so this
    vectorises instead of waiting on one chain per tap); ``acc`` is float64 scratch (K,).
    """
    K, D = wpoly.shape
    for j in range(K):
        acc[j] = wpoly[j, D - 1]
    for m in range(D - 2, -1, -1):
        for j in range(K):
            acc[j] = acc[j] * t + wpoly[j, m]
    for j in range(K):
        out[j] = acc[j]


@numba.njit(cache=True, fastmath=FASTMATH, inline="always")
def _solve(raw, coef, ref, fi, pr, pc, K, wpoly, tol, max_iter, zncc_min, ay, ax, fhat, SW, b, a_mean, criterion,
           i, tmp, wy, wx, wacc, p0, p1):
    """Gauss-Newton from (p0, p1) for point i in chunk frame fi -> (status, p0, p1, zncc, steps).

    The subset is ``SH = fhat.shape[1]`` rows by ``SW`` columns (padded to ``SP``).
    """
    SH = fhat.shape[1]
    SP = fhat.shape[2]
    RH = SH // 2
    RW = SW // 2
    H = coef.shape[1]
    W = coef.shape[2]
    left = K // 2 - 1
    P = SH + K - 1
    st = NOT_CONVERGED
    zn = np.nan
    it = 0
    while it < max_iter:
        it += 1
        iy = math.floor(p0)
        ix = math.floor(p1)
        ty = p0 - iy
        tx = p1 - ix
        r0 = pr - RH + int(iy)
        c0 = pc - RW + int(ix)
        # the patch: P rows, and the padded row's SP + K - 1 columns
        if r0 - left < 0 or r0 - left + P > H or c0 - left < 0 or c0 - left + SP + K - 1 > W:
            st = LEFT_IMAGE
            break
        # at an integer position the interpolant is the pixels themselves: a subset
        # identical to the reference there is exactly that motion (no rounding residue)
        if ty == 0.0 and tx == 0.0 and same_as_reference(raw, fi, r0, c0, ref, pr - RH, pc - RW, SH, SW):
            zn = 1.0
            st = OK
            break
        _poly_weights(wpoly, ty, wacc, wy)
        _poly_weights(wpoly, tx, wacc, wx)
        # horizontal pass over the (SH+K-1) x (SW+K-1) coefficient patch, then the
        # vertical pass fused with the sums the step needs (taps unrolled per kernel
        # size, so that each loop over a row is one vectorised sweep)
        if K == 4:
            _hpass4(coef, fi, r0 - left, c0 - left, P, SW, SP, wx, tmp)
            sg, sgg, sy, sx, sf = _vpass4(tmp, SH, SP, wy, ay, ax, fhat, i)
        elif K == 6:
            _hpass6(coef, fi, r0 - left, c0 - left, P, SW, SP, wx, tmp)
            sg, sgg, sy, sx, sf = _vpass6(tmp, SH, SP, wy, ay, ax, fhat, i)
        else:
            _hpass8(coef, fi, r0 - left, c0 - left, P, SW, SP, wx, tmp)
            sg, sgg, sy, sx, sf = _vpass8(tmp, SH, SP, wy, ay, ax, fhat, i)
        var = sgg - sg * sg / (SH * SW)
        if not (var > 0.0 and math.isfinite(var) and math.isfinite(sy) and math.isfinite(sx)):
            st = NON_FINITE if not (math.isfinite(sgg) and math.isfinite(sy)) else LOW_CORRELATION
            break
        dg = math.sqrt(var)
        zn = sf / dg
        if criterion == SSD:
            # sum(A g) - sum(A f): the zero-mean images' sums plus their means times sum(g)
            dpy = sy + a_mean[i, 0] * sg - b[i, 0]
            dpx = sx + a_mean[i, 1] * sg - b[i, 1]
        else:
            dpy = sy / dg - b[i, 0]
            dpx = sx / dg - b[i, 1]
        p0 -= dpy
        p1 -= dpx
        if dpy * dpy + dpx * dpx < tol * tol:
            st = OK
            break
    if st == OK and not (zn >= zncc_min):
        st = LOW_CORRELATION
    return st, p0, p1, zn, it


@numba.njit(cache=True, parallel=True, fastmath=FASTMATH)
def track_chunk(raw, coef, ref, order, out_col, pts, fhat, ay, ax, SW, b, a_mean, criterion, inactive, tainted,
                wpoly, K, tol, max_iter, zncc_min, hist, nhist, disp, zncc, iters, status, block):
    """Track all points through the frames ``order`` of a chunk (see the module docstring).

    Parameters
    ----------
    raw, coef : float32 (m, H, W)
        The chunk's frames and their interpolation coefficients.
    ref : float32 (H, W)
        The reference frame (for the exact zero-motion check at integer positions).
    order, out_col : int64 (q,)
        Chunk indices in tracking order, and the frame index each one writes to.
    pts : int64 (n, 2)
        Subset centres (row, col) px.
    fhat, ay, ax : float32 (n, SH, SP)
        Normalised reference subsets (SH rows by SW columns) and the zero-mean steepest-descent
        images (dy, dx), their rows zero-padded to SP >= SW columns (a multiple of the SIMD
        width).
    SW : int
        Subset width, px (columns; the height SH is ``fhat.shape[1]``).
    b, a_mean : float64 (n, 2)
        `reference_subsets`' constants of each point's step.
    criterion : int
        ZNSSD or SSD (as `reference_subsets` was given).
    inactive : uint8 (n,)
        Non-zero: the point is refused (that status code is written, with NaN); ELSEWHERE:
        another kernel tracks it (nothing is written).
    tainted : uint8 (n, m)
        Non-zero: a non-finite pixel of chunk frame ``j`` lies within point ``i``'s reach
        (status NON_FINITE, NaN, and that frame is skipped).
    wpoly : float64 (K, D)
        Tap weights as polynomials of the fractional offset (from
        ``interpolation.weight_polynomials``).
    K : int
        Taps of the interpolant (4, 6 or 8; ``wpoly.shape[0]``).
    tol : float
        A Gauss-Newton step shorter than this, px, ends the iteration (status OK).
    max_iter : int
        Steps per point and frame before NOT_CONVERGED (a retry from the last good result may
        take as many again; ``iters`` saturates at 255).
    zncc_min : float
        A converged subset whose ZNCC is below this gets LOW_CORRELATION.
    hist : float64 (n, HISTORY, 2)
        The last (up to HISTORY) good displacements, newest first; updated in place.
    nhist : int64 (n,)
        How many entries of ``hist`` each point holds; updated in place.
    disp : float64 (n, F, 2)
        Output displacements ``(dy, dx)`` px, written at the columns ``out_col``.
    zncc : float32 (n, F)
        Output ZNCC, written at the columns ``out_col``.
    iters, status : uint8 (n, F)
        Output Gauss-Newton steps and status codes, written at the columns ``out_col``.
    block : int
        Points per parallel task (neighbours in ``pts`` order share cache).
    """
    n = pts.shape[0]
    q = order.shape[0]
    SH = fhat.shape[1]
    # rows are padded to SP columns (a multiple of the vector width), zero in the padding, so
    # the inner loops have no scalar remainder
    SP = fhat.shape[2]
    P = SH + K - 1
    # blocks of neighbouring points, frame by frame within a block: their patches of one frame
    # overlap, so the coefficients are read from L1 for all but the first point
    n_blocks = (n + block - 1) // block
    for blk in numba.prange(n_blocks):
        tmp = np.empty((P, SP), dtype=np.float32)
        wy = np.empty(K, dtype=np.float32)
        wx = np.empty(K, dtype=np.float32)
        wacc = np.empty(K)
        for jj in range(q):
            fi = order[jj]
            col = out_col[jj]
            for i in range(blk * block, min(blk * block + block, n)):
                if inactive[i] == ELSEWHERE:
                    continue
                pr = pts[i, 0]
                pc = pts[i, 1]
                if inactive[i] != 0 or tainted[i, fi] != 0:
                    disp[i, col, 0] = np.nan
                    disp[i, col, 1] = np.nan
                    zncc[i, col] = np.nan
                    iters[i, col] = 0
                    status[i, col] = inactive[i] if inactive[i] != 0 else NON_FINITE
                    continue
                # predictor: a quadratic fitted by least squares to the last good results
                # (up to 5; on 5 its noise gain is 2.1 and its error on a sinusoid of 50
                # frames' period 0.6 % of the amplitude), extrapolated one frame
                nh = nhist[i]
                p0 = 0.0
                p1 = 0.0
                for j in range(nh):
                    p0 += _PREDICT[nh, j] * hist[i, j, 0]
                    p1 += _PREDICT[nh, j] * hist[i, j, 1]
                st, q0, q1, zn, it = _solve(raw, coef, ref, fi, pr, pc, K, wpoly, tol, max_iter,
                                            zncc_min, ay, ax, fhat, SW, b, a_mean, criterion, i, tmp, wy, wx,
                                            wacc, p0, p1)
                if st != OK and nh >= 2:
                    # the extrapolation can overshoot a sudden jump: fall back to the last good
                    st2, s0, s1, zn2, it2 = _solve(raw, coef, ref, fi, pr, pc, K, wpoly, tol,
                                                   max_iter, zncc_min, ay, ax, fhat, SW, b, a_mean, criterion, i,
                                                   tmp, wy, wx, wacc, hist[i, 0, 0], hist[i, 0, 1])
                    it += it2
                    if st2 == OK:
                        st, q0, q1, zn = st2, s0, s1, zn2
                p0 = q0
                p1 = q1
                zncc[i, col] = zn
                iters[i, col] = min(it, 255)
                status[i, col] = st
                if st == OK:
                    disp[i, col, 0] = p0
                    disp[i, col, 1] = p1
                    for j in range(HISTORY - 1, 0, -1):
                        hist[i, j, 0] = hist[i, j - 1, 0]
                        hist[i, j, 1] = hist[i, j - 1, 1]
                    hist[i, 0, 0] = p0
                    hist[i, 0, 1] = p1
                    nhist[i] = min(nh + 1, HISTORY)
                else:
                    disp[i, col, 0] = np.nan
                    disp[i, col, 1] = np.nan
                    # a gap breaks the frame spacing of the extrapolation: restart from the
                    # last good result
                    nhist[i] = min(nh, 1)


def copy_frames(src, out) -> bool:
    """``out[:] = src`` as float32, in one pass; True when every value is finite.

    Parameters
    ----------
    src : real array (m, H, W)
        Frames of any integer or float dtype and layout.
    out : float32 (m, H, W)
        Written with the frames.

    Returns
    -------
    bool
        Every value of `src` is finite.
    """
    bad = np.zeros(len(src), dtype=np.uint8)
    # about 0.2 ns per pixel on one thread
    if worth_threads(2e-10 * src.size):
        _copy_parallel(src, out, bad)
    else:
        _copy_serial(src, out, bad)
    return not bad.any()


@numba.njit(cache=True, parallel=True)
def _copy_parallel(src, out, bad):
    for f in numba.prange(src.shape[0]):
        bad[f] = _copy_frame(src, out, f)


@numba.njit(cache=True)
def _copy_serial(src, out, bad):
    for f in range(src.shape[0]):
        bad[f] = _copy_frame(src, out, f)


@numba.njit(cache=True)
def _copy_frame(src, out, f):
    """Frame f of `copy_frames`; 1 when it holds a non-finite value."""
    ok = True
    for r in range(src.shape[1]):
        for c in range(src.shape[2]):
            v = np.float32(src[f, r, c])
            out[f, r, c] = v
            ok &= math.isfinite(v)
    return 0 if ok else 1


def reference_subsets(ref, gy, gx, g_origin, pts, SH, SW, SP, min_contrast, max_cond, mode, udir, max_leak,
                      auto_cond, criterion):
    """Per point: what the inverse-compositional steps need, computed once from the reference.

    Parameters
    ----------
    ref : float64 (H, W)
        Reference intensities.
    gy, gx : float64 (h, w)
        Their interpolant's gradient (per px) in a window of the image that holds every
        subset (`analysis.dic.interpolation.reference_gradient`).
    g_origin : (int, int)
        The window's first row and column in the image.
    pts : int64 (n, 2)
        Subset centres (row, col).
    SH, SW, SP : int
        Subset height (rows) and width (columns), and the padded row length (SP >= SW).
    min_contrast, max_cond : float
        Texture thresholds (see ``analysis.dic.track``).
    mode : int
        TWO_D, FIXED (every point 1-D along its row of `udir`) or AUTO (2-D where the
        Hessian's condition is within `auto_cond`; else 1-D along the image axis with the
        larger Hessian diagonal if its leakage is within `max_leak`, else 2-D while the
        condition is within `max_cond`, else ONE_DIRECTION).
    udir : float64 (n, 2)
        Unit vectors ``(uy, ux)`` of the FIXED mode (ignored otherwise).
    max_leak : float
        AUTO's limit on a 1-D point's leakage (see `leakage` below).
    auto_cond : float
        AUTO's condition above which a point is tracked 1-D where it can be.
    criterion : int
        ZNSSD or SSD: the criterion whose steps the images make (the texture's figures and
        the points' refusals do not depend on it).

    Returns
    -------
    fhat, ay, ax : float32 (n, SH, SP)
        Normalised subset and zero-mean steepest-descent images (zero for refused points and
        for the points 1-D along an image axis, `image_axes`: `analysis.dic.axis_kernel`
        tracks those from the reference's own runs).
    b : float64 (n, 2)
        ZNSSD: ``sum(A' fhat)``; SSD: ``sum(A f)`` (zero where the images are).
    a_mean : float64 (n, 2)
        SSD: the steepest-descent images' means (removed from `ay`, `ax`); ZNSSD: zero.
    inactive : uint8 (n,)
        0, or the refusal code (NON_FINITE, NO_TEXTURE, ONE_DIRECTION or NO_TEXTURE_ALONG, in
        that priority).
    cond, contrast, texture, noise_gain : float64 (n,)
        Quality figures (see ``analysis.dic.DicQuality``); a 1-D point's `texture` and
        `noise_gain` are along its direction.
    direction : float64 (n, 2)
        The unit vector of each 1-D point; NaN for 2-D points.
    leakage : float64 (n,)
        A 1-D point's ``|u' H v| / (u' H u)``, ``v`` perpendicular to ``u``: the share of a
        motion across ``u`` that the 1-D solution takes for motion along it; NaN for 2-D points.
    """
    n = len(pts)
    fhat = np.zeros((n, SH, SP), dtype=np.float32)
    ay = np.zeros((n, SH, SP), dtype=np.float32)
    ax = np.zeros((n, SH, SP), dtype=np.float32)
    b = np.zeros((n, 2))
    a_mean = np.zeros((n, 2))
    inactive = np.zeros(n, dtype=np.uint8)
    cond = np.empty(n)
    contrast = np.empty(n)
    texture = np.empty(n)
    noise_gain = np.empty(n)
    direction = np.full((n, 2), np.nan)
    leakage = np.full(n, np.nan)
    outputs = (fhat, ay, ax, b, a_mean, inactive, cond, contrast, texture, noise_gain, direction, leakage)
    args = (ref, gy, gx, np.asarray(g_origin, dtype=np.int64), pts, SH, SW, min_contrast, max_cond, mode, udir,
            max_leak, auto_cond, criterion) + outputs
    # about 20 ns per subset pixel on one thread
    if worth_threads(2e-8 * n * SH * SW):
        _subsets_parallel(*args)
    else:
        _subsets_serial(*args)
    return outputs


@numba.njit(cache=True, parallel=True)
def _subsets_parallel(ref, gy, gx, g_origin, pts, SH, SW, min_contrast, max_cond, mode, udir, max_leak, auto_cond,
                      criterion, fhat, ay, ax, b, a_mean, inactive, cond, contrast, texture, noise_gain, direction,
                      leakage):
    for i in numba.prange(pts.shape[0]):
        _point_subset(i, ref, gy, gx, g_origin, pts, SH, SW, min_contrast, max_cond, mode, udir, max_leak, auto_cond,
                      criterion, fhat, ay, ax, b, a_mean, inactive, cond, contrast, texture, noise_gain, direction,
                      leakage)


@numba.njit(cache=True)
def _subsets_serial(ref, gy, gx, g_origin, pts, SH, SW, min_contrast, max_cond, mode, udir, max_leak, auto_cond,
                    criterion, fhat, ay, ax, b, a_mean, inactive, cond, contrast, texture, noise_gain, direction, leakage):
    for i in range(pts.shape[0]):
        _point_subset(i, ref, gy, gx, g_origin, pts, SH, SW, min_contrast, max_cond, mode, udir, max_leak, auto_cond,
                      criterion, fhat, ay, ax, b, a_mean, inactive, cond, contrast, texture, noise_gain, direction,
                      leakage)


@numba.njit(cache=True)
def _point_subset(i, ref, gy, gx, g_origin, pts, SH, SW, min_contrast, max_cond, mode, udir, max_leak, auto_cond,
                  criterion, fhat, ay, ax, b, a_mean, inactive, cond, contrast, texture, noise_gain, direction, leakage):
    """`reference_subsets` for point i, into row i of its outputs."""
    RH = SH // 2
    RW = SW // 2
    N = SH * SW
    r0 = pts[i, 0] - RH
    c0 = pts[i, 1] - RW
    # the subset's first pixel in the gradient's window
    gr = r0 - g_origin[0]
    gc = c0 - g_origin[1]
    s = 0.0
    finite = True
    for r in range(SH):
        for c in range(SW):
            v = ref[r0 + r, c0 + c]
            # the gradients come through the global prefilter: a NaN anywhere on the
            # subset's rows or columns reaches them too
            if not (math.isfinite(v) and math.isfinite(gy[gr + r, gc + c])
                    and math.isfinite(gx[gr + r, gc + c])):
                finite = False
            s += v
    mean = s / N
    ss = 0.0
    hyy = 0.0
    hyx = 0.0
    hxx = 0.0
    # the gradients' sums, and with the subset's deviations: their shares that the ZNSSD's
    # offset and gain take (see `_noise_hessian`)
    sy = 0.0
    sx = 0.0
    syd = 0.0
    sxd = 0.0
    for r in range(SH):
        for c in range(SW):
            d = ref[r0 + r, c0 + c] - mean
            ss += d * d
            a = gy[gr + r, gc + c]
            e = gx[gr + r, gc + c]
            hyy += a * a
            hyx += a * e
            hxx += e * e
            sy += a
            sx += e
            syd += a * d
            sxd += e * d
    df = math.sqrt(ss) if finite else np.nan
    lmin, lmax = _eigenvalues(hyy, hyx, hxx)
    cond[i] = lmax / lmin if lmin > 0.0 else np.inf
    if abs(mean) > 0.0:
        contrast[i] = df / math.sqrt(N) / abs(mean)
    else:
        contrast[i] = np.inf if df > 0.0 else 0.0
    texture[i] = math.sqrt(lmin) / df if df > 0.0 else 0.0
    nyy, nyx, nxx = _noise_hessian(criterion, N, ss, hyy, hyx, hxx, sy, sx, syd, sxd)
    nmin = _eigenvalues(nyy, nyx, nxx)[0]
    noise_gain[i] = 1.0 / math.sqrt(nmin) if nmin > 0.0 else np.inf
    uy = 0.0
    ux = 0.0
    one_d = mode == FIXED
    if one_d:
        uy = udir[i, 0]
        ux = udir[i, 1]
    elif mode == AUTO and not (cond[i] <= auto_cond):
        if hyy >= hxx:
            uy = 1.0
        else:
            ux = 1.0
        # along the axis when little of the motion across it leaks in; else 2-D while the
        # texture still fixes both directions (max_cond), else refused below
        h_axis = hyy if hyy >= hxx else hxx
        one_d = abs(hyx) <= max_leak * h_axis or not (cond[i] <= max_cond)
        if not one_d:
            uy = 0.0
            ux = 0.0
    h1 = uy * uy * hyy + 2.0 * uy * ux * hyx + ux * ux * hxx
    n1 = uy * uy * nyy + 2.0 * uy * ux * nyx + ux * ux * nxx
    if one_d:
        direction[i, 0] = uy
        direction[i, 1] = ux
        # u' H v with v = (ux, -uy), perpendicular to u
        leakage[i] = abs(uy * ux * (hyy - hxx) + (ux * ux - uy * uy) * hyx) / h1 if h1 > 0.0 else np.inf
        texture[i] = math.sqrt(h1) / df if df > 0.0 else 0.0
        noise_gain[i] = 1.0 / math.sqrt(n1) if n1 > 0.0 else np.inf
    if not finite:
        inactive[i] = NON_FINITE
    elif not (contrast[i] >= min_contrast and df > 0.0):
        inactive[i] = NO_TEXTURE
    elif mode == TWO_D and not (cond[i] <= max_cond):
        inactive[i] = ONE_DIRECTION
    elif mode == AUTO and one_d and not (leakage[i] <= max_leak):
        inactive[i] = ONE_DIRECTION
    elif mode == FIXED and not (h1 * max_cond >= lmax and h1 > 0.0):
        # the texture fixes u more than max_cond times worse than its best direction
        inactive[i] = NO_TEXTURE_ALONG
    if inactive[i] != 0:
        return
    if one_d and _image_axis(uy, ux) >= 0:
        # the axis kernel tracks it from the reference's own runs: no images (left zero)
        return
    # The step's images (see the module's docstring), their means from the sums above.
    # 2-D: A = c H^-1 grad f per pixel, c = df for the ZNSSD (1 for the SSD), less its mean.
    # 1-D along u: A_s = J / sum(J^2). For the ZNSSD, J (the derivative of the normalised
    # subset) is the zero-mean u . grad f less its projection on fhat (the subset's contrast
    # changes as an edge moves inside it; neglected, the iteration converges only linearly on
    # edges): A_s = (df / n1) (u . grad f - su / N - (tu / ss) d), sum(J^2) = n1 / ss, with su, tu
    # the sums u . sum(grad f), u . sum(d grad f) and n1 the noise Hessian along u; for the SSD,
    # A_s = u . grad f / h1, less its mean. Stored as u A_s.
    # The ZNSSD's b = sum(A fhat) then vanishes to rounding; the SSD's is sum(A f), its images'
    # means added back in the kernel's step.
    ssd = criterion == SSD
    det = hyy * hxx - hyx * hyx     # not used for 1-D points, whose H may be singular
    scale = 1.0 if ssd else df
    su = uy * sy + ux * sx
    c_g = 0.0
    c_d = 0.0
    c_0 = 0.0
    if one_d and ssd:
        c_g = 1.0 / h1
        c_0 = su / (N * h1)
    elif one_d:
        c_g = df / n1
        c_d = -(uy * syd + ux * sxd) / (df * n1)
        c_0 = df * su / (N * n1)
    my = 0.0
    mx = 0.0
    if one_d and ssd:
        my = uy * c_0
        mx = ux * c_0
    elif not one_d:
        my = scale * (hxx * sy - hyx * sx) / (det * N)
        mx = scale * (hyy * sx - hyx * sy) / (det * N)
    by = 0.0
    bx = 0.0
    sf = 0.0
    for r in range(SH):
        for c in range(SW):
            a = gy[gr + r, gc + c]
            e = gx[gr + r, gc + c]
            d = ref[r0 + r, c0 + c] - mean
            if one_d:
                a_s = c_g * (uy * a + ux * e) + c_d * d - c_0
                vy = np.float32(uy * a_s)
                vx = np.float32(ux * a_s)
            else:
                vy = np.float32(scale * (hxx * a - hyx * e) / det - my)
                vx = np.float32(scale * (hyy * e - hyx * a) / det - mx)
            fh = np.float32(d / df)
            ay[i, r, c] = vy
            ax[i, r, c] = vx
            fhat[i, r, c] = fh
            # b from the float32 values the steps use, so that rounding cancels at the solution
            # (their products in float64: numba's float() of a float32 stays float32)
            f = np.float64(np.float32(ref[r0 + r, c0 + c])) if ssd else np.float64(fh)
            by += np.float64(vy) * f
            bx += np.float64(vx) * f
            sf += f
    if ssd:
        b[i, 0] = by + my * sf
        b[i, 1] = bx + mx * sf
        a_mean[i, 0] = my
        a_mean[i, 1] = mx
    else:
        b[i, 0] = by
        b[i, 1] = bx


@numba.njit(cache=True, inline="always")
def _eigenvalues(yy, yx, xx):
    """The smallest (clipped at 0) and largest eigenvalues of the symmetric 2 x 2 ``[[yy, yx], [yx, xx]]``."""
    disc = math.sqrt(max((yy - xx) ** 2 / 4.0 + yx * yx, 0.0))
    return max((yy + xx) / 2.0 - disc, 0.0), (yy + xx) / 2.0 + disc


@numba.njit(cache=True, inline="always")
def _noise_hessian(criterion, N, ss, hyy, hyx, hxx, sy, sx, syd, sxd):
    """The Hessian whose inverse times the pixel noise's variance is the displacement's (2 x 2: yy, yx, xx).

    The plain SSD's is ``H = sum(g g')`` (``g`` the intensity gradient). The ZNSSD's
    unknowns also hold the subset's offset and gain, estimated from the same pixels: to first
    order its displacement sees only the part of ``g`` orthogonal to the constant and to the
    subset's deviations ``d``, ``H - s s' / N - t t' / sum(d^2)`` with ``s = sum(g)``,
    ``t = sum(g d)``. On speckle both are about the same; a single edge's gradient (a bump of
    one sign) loses much of itself to the offset (measured 1.2-1.4 x the SSD's noise).
    """
    if criterion == SSD or not ss > 0.0:
        return hyy, hyx, hxx
    return (hyy - sy * sy / N - syd * syd / ss, hyx - sy * sx / N - syd * sxd / ss,
            hxx - sx * sx / N - sxd * sxd / ss)
