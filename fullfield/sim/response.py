"""Exact modal response of a linear structure to half-sine force pulses.

Each mode r obeys ``q'' + 2 zeta w q' + w**2 q = f_r(t)``, with ``f_r`` the
modal force (the mode shape at the hit times the hammer's force). The hammer's
force is a sum of half-sine pulses, ``F(t) = peak * sin(pi (t - t0) / width)``
for ``t0 <= t <= t0 + width`` and zero elsewhere. The convolution of a half
sine with the impulse response of a damped mode has a closed form, so the
response is evaluated exactly at any time: there is no time-stepping error.
A mode of zero frequency (a free rigid-body mode) gets the exact
double-integral of the pulse instead (a polynomial in t after the pulse).

Pure functions on arrays; SI units, frequencies in Hz at the interface.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from fullfield.drivers.errors import ArgumentError

__all__ = ["Pulse", "hammer_force", "modal_response"]


@dataclass(frozen=True)
class Pulse:
    """One half-sine force pulse of the hammer.

    Parameters
    ----------
    start : float
        Time the pulse begins, s.
    peak : float
        Peak force, N (positive along the structure's +y).
    width : float
        Duration of the pulse, s (tip dependent: 0.1-1 ms for steel to rubber tips).
    """

    start: float
    peak: float
    width: float

    def __post_init__(self) -> None:
        if not self.width > 0:
            raise ArgumentError(f"pulse width must be positive, got {self.width} s")


def hammer_force(pulses: tuple[Pulse, ...] | list[Pulse], t: np.ndarray) -> np.ndarray:
    """The hammer's force at times `t`.

    Parameters
    ----------
    pulses : sequence of Pulse
        The hits (one, or two for a double hit).
    t : numpy.ndarray, shape (n_t,)
        Times, s.

    Returns
    -------
    numpy.ndarray, shape (n_t,)
        Force, N.
    """
    t = np.asarray(t, dtype=float)
    force = np.zeros_like(t)
    for p in pulses:
        s = t - p.start
        inside = (s >= 0.0) & (s <= p.width)
        force[inside] += p.peak * np.sin(np.pi * s[inside] / p.width)
    return force


def modal_response(
    frequencies: np.ndarray,
    damping: np.ndarray,
    modal_gain: np.ndarray,
    pulses: tuple[Pulse, ...] | list[Pulse],
    t: np.ndarray,
    derivative: int = 0,
) -> np.ndarray:
    """Modal coordinates (or their time derivatives) excited by the pulses.

    Parameters
    ----------
    frequencies : numpy.ndarray, shape (n_modes,)
        Undamped natural frequencies, Hz; 0 for a free rigid-body mode.
    damping : numpy.ndarray, shape (n_modes,)
        Modal damping ratios, each in [0, 1).
    modal_gain : numpy.ndarray, shape (n_modes,)
        Mass-normalised mode shape at the hammer's position (1/sqrt(kg)),
        so that the modal force is ``modal_gain * F(t)``.
    pulses : sequence of Pulse
        The hammer's hits.
    t : numpy.ndarray, shape (n_t,)
        Times, s.
    derivative : {0, 1, 2}
        0 for the modal displacement q, 1 for q', 2 for q''.

    Returns
    -------
    numpy.ndarray, shape (n_modes, n_t)
        q (sqrt(kg) m), q' or q'' at each time.
    """
    if derivative not in (0, 1, 2):
        raise ArgumentError(f"derivative must be 0, 1 or 2, got {derivative}")
    f = np.atleast_1d(np.asarray(frequencies, dtype=float))
    z = np.atleast_1d(np.asarray(damping, dtype=float))
    g = np.atleast_1d(np.asarray(modal_gain, dtype=float))
    if not (f.shape == z.shape == g.shape) or f.ndim != 1:
        raise ArgumentError(
            f"frequencies, damping and modal_gain must be (n_modes,), got {f.shape}, {z.shape}, {g.shape}"
        )
    if np.any(f < 0) or np.any(z < 0) or np.any(z >= 1):
        raise ArgumentError("frequencies must be >= 0 and damping ratios in [0, 1)")
    t = np.asarray(t, dtype=float)
    out = np.zeros((f.size, t.size))
    for p in pulses:
        s = t[None, :] - p.start
        elastic = f > 0
        if np.any(elastic):
            out[elastic] += p.peak * _damped(2 * np.pi * f[elastic], z[elastic], p.width, s, derivative)
        if np.any(~elastic):
            out[~elastic] += p.peak * _rigid(p.width, s, derivative)
    return out * g[:, None]


def _damped(w: np.ndarray, zeta: np.ndarray, width: float, s: np.ndarray, derivative: int) -> np.ndarray:
    """Response of unit-gain damped modes to ``sin(W s)`` on [0, width], W = pi / width.

    With the impulse response h(s) = Im(exp(lam s)) / wd, lam = -zeta w + i wd,
    q(s) = Im(exp(lam s) I(min(s, width))) / wd where
    I(u) = int_0^u sin(W tau) exp(-lam tau) dtau
         = [exp(-lam u)(-lam sin(W u) - W cos(W u)) + W] / (lam**2 + W**2).
    Differentiating under these closed forms gives q' and q''.
    """
    big_w = np.pi / width
    wd = w * np.sqrt(1.0 - zeta**2)
    lam = (-zeta * w + 1j * wd)[:, None]
    wd = wd[:, None]
    denom = lam**2 + big_w**2
    during = (s >= 0) & (s <= width)
    after = s > width
    res = np.zeros(np.broadcast_shapes(lam.shape, s.shape))
    # During the pulse: s in [0, width].
    sd = np.where(during, s, 0.0)
    sin_, cos_ = np.sin(big_w * sd), np.cos(big_w * sd)
    e = np.exp(lam * sd)
    if derivative == 0:
        num = -lam * sin_ - big_w * cos_ + big_w * e
    elif derivative == 1:
        num = -lam * big_w * cos_ + big_w**2 * sin_ + big_w * lam * e
    else:
        num = lam * big_w**2 * sin_ + big_w**3 * cos_ + big_w * lam**2 * e
    val = np.imag(num / denom) / wd
    res = np.where(during, val, res)
    # After the pulse: exp(lam s) I(width), I(width) = W (exp(-lam width) + 1) / denom.
    sa = np.where(after, s, width)
    # exp(lam (s - width)) + exp(lam s): written so that nothing overflows.
    e_after = np.exp(lam * (sa - width)) + np.exp(lam * sa)
    val = np.imag(lam**derivative * big_w * e_after / denom) / wd
    return np.where(after, val, res)


def _rigid(width: float, s: np.ndarray, derivative: int) -> np.ndarray:
    """Response of a free unit-gain mode (q'' = sin(W s) on [0, width]).

    q = s / W - sin(W s) / W**2 during the pulse; after it q grows linearly
    from q(width) = width / W with the velocity 2 / W.
    """
    big_w = np.pi / width
    during = (s >= 0) & (s <= width)
    after = s > width
    if derivative == 0:
        d = s / big_w - np.sin(big_w * s) / big_w**2
        a = width / big_w + 2.0 / big_w * (s - width)
    elif derivative == 1:
        d = (1.0 - np.cos(big_w * s)) / big_w
        a = np.full_like(s, 2.0 / big_w)
    else:
        d = np.sin(big_w * s)
        a = np.zeros_like(s)
    return np.where(during, d, np.where(after, a, 0.0))
