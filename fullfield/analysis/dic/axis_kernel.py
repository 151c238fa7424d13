"""1-D tracking along an image axis against the interpolated reference (numba).

A point tracked along y (or x) only needs the current frame at whole pixels: its subset is
placed at the integer part ``k`` of the displacement, and the reference is interpolated at the
fractional offset ``t = k - v`` along the axis, from coefficients prefiltered once along that
axis (`analysis.dic.interpolation.prefilter_axis`). No frame is prefiltered, which is most of
the cost of a frame when the points are few (edges chosen by `texture_points`).

The criterion is the same zero-normalised SSD as the 2-D kernel's, between the current subset
``g`` (fixed for a given ``k``) and the reference subset ``f(t)``. Its exact Gauss-Newton step
in ``v`` (``t = k - v``), with ``D = d fhat / dt`` the derivative of the normalised reference
subset (orthogonal to ``fhat``), is::

    dv = -(D . ghat) / (D . D)
       = -(df / dg) * (S_dg - S_fd S_fg / S_ff) / (S_dd - S_fd^2 / S_ff)

where ``S_ab`` are the sums of products of the zero-mean subsets (``d`` the interpolant's
derivative along the axis at the same samples, ``df``, ``dg`` the root sums of squared
deviations). It converges quadratically on speckle and on edges alike. With the plain SSD
(``criterion`` SSD) the step is ``dv = (F_fd - F_dg) / F_dd``, ``F_ab`` the same sums of
products without the means removed (both subsets less the same constant, the reference
subset's mean, which the SSD does not see). ``k`` follows ``v``
when it strays more than 0.75 px (a hysteresis, so that an iteration near a half pixel does
not flip between two placements).

Every sum is a tap-weighted combination of fixed ones: the interpolated subset is
``f = sum_j w_j(t) R_{o+j}`` and ``d = sum_j w'_j(t) R_{o+j}``, with ``R_a`` the reference
coefficients shifted by ``a`` px along the axis (``o`` = 0 or 1 from the offset's integer
part). So the sums of ``f``, ``f f``, ``f d``, ``d d`` are quadratic forms of the weights in the
Gram matrix ``R_a . R_b`` and the run sums ``sum R_a`` (both computed once per point, from the
reference), and those with ``g`` need ``R_a . g`` once per frame and placement: an iteration
costs a few hundred flops whatever the subset's size.
"""
from __future__ import annotations

import math

import numba
import numpy as np

from fullfield.analysis.dic.kernel import (FASTMATH, HISTORY, LEFT_IMAGE, LOW_CORRELATION, NON_FINITE, NOT_CONVERGED, OK, SSD,
                                 prediction_weights, same_as_reference)
from fullfield.analysis.dic.threads import worth_threads

__all__ = ["RUNS", "TAPS", "reference_runs", "track_chunk_axis"]

_PREDICT = prediction_weights(HISTORY)

#: Taps the sums always take: interpolants of fewer taps get zero weights on the last ones.
TAPS = 8
#: Shifted copies ``R_a`` of the reference subset a point keeps: the taps of offsets in [-1, 1) px.
RUNS = TAPS + 1


@numba.njit(cache=True, inline="always")
def _taps(wt, dt, t, w, dw):
    """Tap weights and their derivatives at the fractional offset t.

    `wt`, `dt` (D, TAPS): the polynomials' coefficients by power, each a row of all the taps
    (zero for taps the interpolant lacks): Horner's rule on whole rows of TAPS, which the
    compiler vectorises (per tap, a chain of D dependent steps each, measured slower).
    """
    D = wt.shape[0]
    for j in range(TAPS):
        w[j] = wt[D - 1, j]
        dw[j] = dt[D - 1, j]
    for m in range(D - 2, -1, -1):
        wm = wt[m]
        dm = dt[m]
        for j in range(TAPS):
            w[j] = w[j] * t + wm[j]
            dw[j] = dw[j] * t + dm[j]


def reference_runs(ref, coef_y, coef_x, origins, pts, sel, axis_of, SH, SW, K):
    """Per point: the shifted reference subsets ``R_a`` along its axis, their sums and Gram matrix, its mean.

    ``R_a`` (a = 0 .. RUNS - 1) is the subset of coefficients along the point's axis starting
    ``K//2`` px before the subset (a = 0) and shifted by ``a`` px, less the subset's mean;
    stored in one strip: ``strip[a * n_across + q]``, ``q = along * n_across + across`` (for y
    the subset's rows of columns, for x its columns of rows), so each ``R_a`` is a contiguous
    run of ``SH * SW`` values. Positions beyond the image repeat its edge (the kernel refuses
    an offset whose taps would need them).

    Parameters
    ----------
    ref : float32 (H, W)
        The reference frame.
    coef_y, coef_x : float32 (H, w), (h, W)
        The reference's coefficients along y, of some of its columns, and along x, of some of
        its rows (`analysis.dic.interpolation.prefilter_axis` with ``across``; a placeholder
        where unused).
    origins : (int, int)
        The first column of `coef_y` and the first row of `coef_x` in the image.
    pts : int64 (n, 2)
    sel : int64 (s,)
        The points tracked along an axis.
    axis_of : int64 (n,)
        0 (y) or 1 (x) for the points of `sel`.
    SH, SW, K : int
        Subset rows and columns, the interpolant's taps.

    Returns
    -------
    strips : float32 (s, max((SH + TAPS) * SW, (SW + TAPS) * SH) + 8)
        The runs of each point of `sel`.
    run_sums : float64 (s, RUNS)
        ``sum(R_a)``.
    gram : float64 (s, RUNS, RUNS)
        ``R_a . R_b``.
    means : float32 (n,)
        The reference subset's mean of each point of `sel` (0 for the others).
    """
    s = len(sel)
    # + 8: the dot products of `_place` sweep a multiple of 8 values past each run's start
    length = max((SH + TAPS) * SW, (SW + TAPS) * SH) + 8
    strips = np.zeros((s, length), dtype=np.float32)
    run_sums = np.zeros((s, RUNS))
    gram = np.zeros((s, RUNS, RUNS))
    means = np.zeros(len(pts), dtype=np.float32)
    args = (ref, coef_y, coef_x, np.asarray(origins, dtype=np.int64), pts, sel, axis_of, SH, SW, K, strips, run_sums,
            gram, means)
    # about 1 ns per pixel and run on one thread (0.6 on 31 px subsets)
    if worth_threads(1e-9 * s * SH * SW * RUNS):
        _runs_parallel(*args)
    else:
        _runs_serial(*args)
    return strips, run_sums, gram, means


@numba.njit(cache=True, parallel=True)
def _runs_parallel(ref, coef_y, coef_x, origins, pts, sel, axis_of, SH, SW, K, strips, run_sums, gram, means):
    for ii in numba.prange(sel.shape[0]):
        _point_runs(ii, ref, coef_y, coef_x, origins, pts, sel, axis_of, SH, SW, K, strips, run_sums, gram, means)


@numba.njit(cache=True)
def _runs_serial(ref, coef_y, coef_x, origins, pts, sel, axis_of, SH, SW, K, strips, run_sums, gram, means):
    for ii in range(sel.shape[0]):
        _point_runs(ii, ref, coef_y, coef_x, origins, pts, sel, axis_of, SH, SW, K, strips, run_sums, gram, means)


@numba.njit(cache=True, fastmath=FASTMATH)
def _point_runs(ii, ref, coef_y, coef_x, origins, pts, sel, axis_of, SH, SW, K, strips, run_sums, gram, means):
    """`reference_runs` for the point ``sel[ii]``, into row ii of its outputs."""
    N = SH * SW
    left = K // 2 - 1
    i = sel[ii]
    total = 0.0
    for r in range(SH):
        for c in range(SW):
            total += ref[pts[i, 0] - SH // 2 + r, pts[i, 1] - SW // 2 + c]
    mean = np.float32(total / N)
    means[i] = mean
    axis = axis_of[i]
    coef = coef_y if axis == 0 else coef_x
    # along its axis a coefficient array spans the image; across it, it starts at origins[axis]
    H, W = coef.shape
    n_along = SH if axis == 0 else SW
    n_across = SW if axis == 0 else SH
    start = (pts[i, 0] - SH // 2 if axis == 0 else pts[i, 1] - SW // 2) - left - 1
    across0 = (pts[i, 1] - SW // 2 if axis == 0 else pts[i, 0] - SH // 2) - origins[axis]
    for a in range(n_along + TAPS):
        for b in range(n_across):
            if axis == 0:
                v = coef[min(max(start + a, 0), H - 1), across0 + b]
            else:
                v = coef[across0 + b, min(max(start + a, 0), W - 1)]
            strips[ii, a * n_across + b] = v - mean
    r0 = strips[ii, 0:N]
    for a in range(RUNS):
        ra = strips[ii, a * n_across:a * n_across + N]
        total = 0.0
        for q in range(N):
            total += ra[q]
        run_sums[ii, a] = total
        # the first row in full (np.float64: numba's float() of a float32 stays float32, and
        # its products then lose 1e-8 of the sum)
        total = 0.0
        for q in range(N):
            total += np.float64(r0[q]) * np.float64(ra[q])
        gram[ii, 0, a] = total
        gram[ii, a, 0] = total
    # then down the diagonals: R_(a+1) . R_(b+1) is R_a . R_b less the products of their first
    # line across the axis plus those of the line after their end (2 lines, not N values)
    for a in range(RUNS - 1):
        for b in range(a, RUNS - 1):
            head_a = strips[ii, a * n_across:a * n_across + n_across]
            head_b = strips[ii, b * n_across:b * n_across + n_across]
            tail_a = strips[ii, a * n_across + N:a * n_across + N + n_across]
            tail_b = strips[ii, b * n_across + N:b * n_across + N + n_across]
            change = 0.0
            for q in range(n_across):
                change += np.float64(tail_a[q]) * np.float64(tail_b[q]) - np.float64(head_a[q]) * np.float64(head_b[q])
            total = gram[ii, a, b] + change
            gram[ii, a + 1, b + 1] = total
            gram[ii, b + 1, a + 1] = total


@numba.njit(cache=True, fastmath=FASTMATH, inline="always")
def _place(raw, fi, axis, pr, pc, k, SH, SW, mean, strip, n_across, gbuf, corr):
    """Put the current subset placed k px along `axis` (less `mean`) into gbuf in the runs' layout.

    gbuf holds ``SH * SW`` values and zero padding up to a multiple of 8. Fills
    ``corr[a] = R_a . g`` and returns ``(sum g, sum g^2)``.
    """
    RH = SH // 2
    RW = SW // 2
    N = SH * SW
    # a plain copy, row by row (no reductions inside: the sums below take one sweep)
    for r in range(SH):
        if axis == 0:
            row = raw[fi, pr + k - RH + r, pc - RW:pc - RW + SW]
            out = gbuf[r * SW:r * SW + SW]
            for c in range(SW):
                out[c] = row[c] - mean
        else:
            row = raw[fi, pr - RH + r, pc + k - RW:pc + k - RW + SW]
            for c in range(SW):
                gbuf[c * SH + r] = row[c] - mean
    # the sums and the nine dot products in one sweep (gbuf read once; its zero padding to NP,
    # a multiple of the vector width, leaves no scalar remainder)
    NP = gbuf.shape[0]
    for q in range(N, NP):
        gbuf[q] = 0.0
    r0 = strip[0:NP]
    r1 = strip[n_across:n_across + NP]
    r2 = strip[2 * n_across:2 * n_across + NP]
    r3 = strip[3 * n_across:3 * n_across + NP]
    r4 = strip[4 * n_across:4 * n_across + NP]
    r5 = strip[5 * n_across:5 * n_across + NP]
    r6 = strip[6 * n_across:6 * n_across + NP]
    r7 = strip[7 * n_across:7 * n_across + NP]
    r8 = strip[8 * n_across:8 * n_across + NP]
    sg = np.float32(0.0)
    sgg = np.float32(0.0)
    c0 = np.float32(0.0)
    c1 = np.float32(0.0)
    c2 = np.float32(0.0)
    c3 = np.float32(0.0)
    c4 = np.float32(0.0)
    c5 = np.float32(0.0)
    c6 = np.float32(0.0)
    c7 = np.float32(0.0)
    c8 = np.float32(0.0)
    for q in range(NP):
        g = gbuf[q]
        sg += g
        sgg += g * g
        c0 += r0[q] * g
        c1 += r1[q] * g
        c2 += r2[q] * g
        c3 += r3[q] * g
        c4 += r4[q] * g
        c5 += r5[q] * g
        c6 += r6[q] * g
        c7 += r7[q] * g
        c8 += r8[q] * g
    corr[0] = c0
    corr[1] = c1
    corr[2] = c2
    corr[3] = c3
    corr[4] = c4
    corr[5] = c5
    corr[6] = c6
    corr[7] = c7
    corr[8] = c8
    return float(sg), float(sgg)


@numba.njit(cache=True, fastmath=FASTMATH, inline="always")
def _solve_axis(raw, fi, strip, run_sums, gram, ref, axis, pr, pc, SH, SW, K, wt, dt, tol, max_iter, zncc_min,
                criterion, mean, w, dw, gbuf, corr, v):
    """Gauss-Newton along `axis` from v for one point in chunk frame fi -> (status, v, zncc, steps).

    `wt`, `dt` (D, TAPS): the tap polynomials by power (see `_taps`).
    """
    RH = SH // 2
    RW = SW // 2
    left = K // 2 - 1
    n_along = raw.shape[1] if axis == 0 else raw.shape[2]
    n_across = SW if axis == 0 else SH
    centre = pr if axis == 0 else pc
    half = RH if axis == 0 else RW
    N = SH * SW
    st = NOT_CONVERGED
    zn = np.nan
    it = 0
    k = 0
    sg = 0.0
    sgg = 0.0
    placed = False
    while it < max_iter:
        it += 1
        if not placed or abs(v - k) > 0.75:
            k = int(math.floor(v + 0.5))
            if centre + k - half < 0 or centre + k + half >= n_along:
                st = LEFT_IMAGE
                break
            sg, sgg = _place(raw, fi, axis, pr, pc, k, SH, SW, mean, strip, n_across, gbuf, corr)
            # at a whole-pixel motion the interpolant is the reference's pixels: a current
            # subset identical to them is exactly that motion (no rounding residue)
            if not placed and v == k and same_as_reference(raw, fi, pr - RH + (k if axis == 0 else 0),
                                                           pc - RW + (k if axis == 1 else 0), ref, pr - RH,
                                                           pc - RW, SH, SW):
                zn = 1.0
                st = OK
                break
            placed = True
        t = k - v
        ti = int(math.floor(t))
        # the taps must lie in the image (the runs repeat its edge beyond)
        if centre - half + ti - left < 0 or centre + half + ti - left + K - 1 >= n_along:
            st = LEFT_IMAGE
            break
        _taps(wt, dt, t - ti, w, dw)
        o = ti + 1
        # the runs of taps o .. o + TAPS - 1 as views indexed from 0: the compiler then knows
        # no index is negative (no wrap-around test) and vectorises the loops
        rs = run_sums[o:o + TAPS]
        cr = corr[o:o + TAPS]
        gm_o = gram[o:o + TAPS, o:o + TAPS]
        sf = 0.0
        sd = 0.0
        sff = 0.0
        sfd = 0.0
        sdd = 0.0
        sfg = 0.0
        sdg = 0.0
        for j in range(TAPS):
            wj = w[j]
            dj = dw[j]
            sf += wj * rs[j]
            sd += dj * rs[j]
            sfg += wj * cr[j]
            sdg += dj * cr[j]
            row = gm_o[j]
            gw = 0.0
            gd = 0.0
            for l in range(TAPS):
                gw += row[l] * w[l]
                gd += row[l] * dw[l]
            sff += wj * gw
            sfd += wj * gd
            sdd += dj * gd
        gm = sg / N
        vf = sff - sf * sf / N
        vg = sgg - sg * gm
        cfd = sfd - sf * sd / N
        if not (vf > 0.0 and vg > 0.0 and math.isfinite(vf) and math.isfinite(vg) and math.isfinite(sdg)):
            st = NON_FINITE if not (math.isfinite(sgg) and math.isfinite(sdg)) else LOW_CORRELATION
            break
        den = sdd if criterion == SSD else (sdd - sd * sd / N) - cfd * cfd / vf
        if not den > 0.0:
            st = LOW_CORRELATION
            break
        cfg = sfg - sf * gm
        cdg = sdg - sd * gm
        df = math.sqrt(vf)
        dg = math.sqrt(vg)
        zn = cfg / (df * dg)
        if criterion == SSD:
            dv = (sfd - sdg) / den
        else:
            dv = -(df / dg) * (cdg - cfd * cfg / vf) / den
        v += dv
        if abs(dv) < tol:
            st = OK
            break
    if st == OK and not (zn >= zncc_min):
        st = LOW_CORRELATION
    return st, v, zn, it


@numba.njit(cache=True, parallel=True, fastmath=FASTMATH)
def track_chunk_axis(raw, strips, run_sums, gram, ref, means, order, out_col, pts, sel, axis_of, SH, SW, tainted, wpoly,
                     dpoly, tol, max_iter, zncc_min, criterion, hist, nhist, disp, zncc, iters, status, block):
    """Track the points `sel`, each along its image axis, through the frames ``order`` of a chunk.

    Parameters
    ----------
    raw : (m, H, W) float32 or integer
        The chunk's frames: as they are (a subset that holds a non-finite pixel is
        ``NON_FINITE`` in that frame), or, beside 2-D points, with such pixels replaced
        (`tainted` then marks the points within their reach).
    strips, run_sums, gram : float32 (s, L), float64 (s, RUNS), float64 (s, RUNS, RUNS)
        The reference's shifted subsets around each point of `sel` (`reference_runs`).
    ref : float32 (H, W)
        The reference frame (for the exact check at whole-pixel motion).
    means : float32 (n,)
        Each point's reference subset mean, taken off the current subset as off the runs (the
        float32 sums then hold the subset's contrast, not its brightness).
    order, out_col : int64 (q,)
        Chunk indices in tracking order, and the frame index each one writes to.
    pts : int64 (n, 2)
        Subset centres (row, col) px of all points.
    sel : int64 (s,)
        The points tracked here, ascending (neighbours in a block share cache).
    axis_of : int64 (n,)
        0: along y, 1: along x (read for the points of `sel`).
    SH, SW : int
        Subset rows and columns.
    tainted : uint8 (n, m)
        Non-zero: the point is ``NON_FINITE`` in that chunk frame (not tracked).
    wpoly, dpoly : float64 (K, D)
        Tap weights and their derivatives as polynomials of the fractional offset.
    tol, max_iter, zncc_min, criterion
        As for `analysis.dic.kernel.track_chunk`.
    hist, nhist, disp, zncc, iters, status
        As for `analysis.dic.kernel.track_chunk` (written for the points of `sel` only); the
        component across a point's axis is 0 in `disp` (its value is along the axis only).
    block : int
        Points of `sel` per parallel task.
    """
    s = sel.shape[0]
    q = order.shape[0]
    K, D = wpoly.shape
    # the tap polynomials by power, each power's coefficients over all TAPS (see `_taps`)
    wt = np.zeros((D, TAPS))
    dt = np.zeros((D, TAPS))
    for j in range(K):
        for m in range(D):
            wt[m, j] = wpoly[j, m]
            dt[m, j] = dpoly[j, m]
    n_blocks = (s + block - 1) // block
    for blk in numba.prange(n_blocks):
        w = np.zeros(TAPS)
        dw = np.zeros(TAPS)
        gbuf = np.zeros(-(-SH * SW // 8) * 8, dtype=np.float32)
        corr = np.empty(RUNS)
        for jj in range(q):
            fi = order[jj]
            col = out_col[jj]
            for ii in range(blk * block, min(blk * block + block, s)):
                i = sel[ii]
                axis = axis_of[i]
                pr = pts[i, 0]
                pc = pts[i, 1]
                if tainted[i, fi] != 0:
                    disp[i, col, 0] = np.nan
                    disp[i, col, 1] = np.nan
                    zncc[i, col] = np.nan
                    iters[i, col] = 0
                    status[i, col] = NON_FINITE
                    continue
                mean = means[i]
                strip = strips[ii]
                nh = nhist[i]
                v = 0.0
                for j in range(nh):
                    v += _PREDICT[nh, j] * hist[i, j, axis]
                st, vv, zn, it = _solve_axis(raw, fi, strip, run_sums[ii], gram[ii], ref, axis, pr, pc, SH, SW, K,
                                             wt, dt, tol, max_iter, zncc_min, criterion, mean, w, dw, gbuf, corr, v)
                if st != OK and nh >= 2:
                    # the extrapolation can overshoot a sudden jump: fall back to the last good
                    st2, v2, zn2, it2 = _solve_axis(raw, fi, strip, run_sums[ii], gram[ii], ref, axis, pr, pc, SH,
                                                    SW, K, wt, dt, tol, max_iter, zncc_min, criterion, mean, w,
                                                    dw, gbuf, corr, hist[i, 0, axis])
                    it += it2
                    if st2 == OK:
                        st, vv, zn = st2, v2, zn2
                zncc[i, col] = zn
                iters[i, col] = min(it, 255)
                status[i, col] = st
                if st == OK:
                    disp[i, col, axis] = vv
                    disp[i, col, 1 - axis] = 0.0
                    for j in range(HISTORY - 1, 0, -1):
                        hist[i, j, 0] = hist[i, j - 1, 0]
                        hist[i, j, 1] = hist[i, j - 1, 1]
                    hist[i, 0, axis] = vv
                    hist[i, 0, 1 - axis] = 0.0
                    nhist[i] = min(nh + 1, HISTORY)
                else:
                    disp[i, col, 0] = np.nan
                    disp[i, col, 1] = np.nan
                    nhist[i] = min(nh, 1)
