"""The band an impact test's record resolves: up to where the hammer stops exciting, below Nyquist.

A hammer pulse of duration ``T`` puts its force into the band below about ``1 / T``: a
half-sine's spectrum falls smoothly to its first zero at ``1.5 / T`` and stays more than
20 dB below its low-frequency level beyond. Above that, the FRFs are the responses' noise
divided by a vanishing force. The responses, for their part, are sampled: the camera at its
frame rate (often a few kHz), the DAQ much faster. :func:`usable_band` takes the lower of
the two limits:

- **the force** -- the autospectrum ``|F(f)|^2`` of the force channel over the analysed
  window, with the same force window and exponential window as the FRF estimate
  (`analysis.modal.h1`), falls 20 dB (``drop_db``) below its *low-frequency level*: the median
  of the autospectrum over the lines of the lowest 10 % (``reference_fraction``) of the band,
  the 0 Hz line left out (a median, so that one line, an offset at 0 Hz or a notch of a double
  hit, does not move it; at least three lines). "The band" is the one this rule ends up with:
  from the widest band the sample rates allow, each band found narrows the reference span and
  the rule is applied again, until the band stays within a line (a fixed point: a soft tip's
  narrow spectrum is not measured against the median of its sidelobes). The band ends at the
  first line where the autospectrum is below the threshold *and stays below it* for
  ``hold_fraction`` (5 %) of the band: a narrow notch (the comb of a double hit:
  ``|1 + r e^{-i w d}|`` has its minima ``1 - r``, a few Hz wide) does not end it, a falling
  pulse spectrum does. The crossing is interpolated between the two lines (in dB);
- **Nyquist with a margin** -- ``nyquist_margin`` (0.8) times the Nyquist frequency of the
  slowest channel (the camera's ``fps / 2``, or the DAQ's ``sample_rate / 2`` when it is the
  slower): near Nyquist the camera's exposure, the anti-alias filters and aliased modes above
  it make the lines unreliable.

The low end is 0 Hz: the stages above the FRFs choose their own lower limits
(``ema.min_frequency_hz``, the LSFD's start below the lowest pole).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from fullfield.analysis.errors import AnalysisError, ArgumentError
from fullfield.analysis.modal.frf import exponential_window, force_window as pulse_window

__all__ = ["UsableBand", "force_autospectrum", "usable_band"]


@dataclass(frozen=True)
class UsableBand:
    """The band of lines an impact test resolves, and why it ends where it does.

    Attributes
    ----------
    low_hz : float
        Lower end of the band, Hz (0).
    high_hz : float
        Upper end of the band, Hz: the lower of `force_drop_hz` and `nyquist_limit_hz`.
    reason : str
        Why the band ends there, in words: ``"force 20 dB down at 3150 Hz"`` or
        ``"0.8 x camera Nyquist (3200 Hz); the force is 6.1 dB down there"``.
    limited_by : {"force", "nyquist"}
        Which limit set `high_hz`.
    force_drop_hz : float
        Where the force's autospectrum has fallen `drop_db` below its low-frequency level, Hz;
        NaN where it does not below `nyquist_limit_hz` (the force excites beyond the band).
    nyquist_limit_hz : float
        ``nyquist_margin`` times the slowest channel's Nyquist frequency, Hz.
    reference_level : float
        The force's low-frequency level: the median autospectrum over the reference lines,
        N^2 s^2.
    drop_at_high_db : float
        How far the force's autospectrum at `high_hz` lies below `reference_level`, dB (> 0:
        below).
    """

    low_hz: float
    high_hz: float
    reason: str
    limited_by: str
    force_drop_hz: float
    nyquist_limit_hz: float
    reference_level: float
    drop_at_high_db: float


def force_autospectrum(force: np.ndarray, sample_rate: float, *, trigger_index: int = 0,
                       start: float | None = None, duration: float | None = None,
                       force_window: str | None = "auto",
                       exp_decay: float | None = None) -> tuple[np.ndarray, np.ndarray]:
    """The autospectrum ``|F(f)|^2`` of a force record over an analysis window, as the FRFs window it.

    Parameters
    ----------
    force : ndarray, shape (n_samples,)
        Hammer force, N.
    sample_rate : float
        Hz.
    trigger_index : int
        Sample of the trigger.
    start : float, optional
        Start of the window from the trigger, s; default: the record's first sample.
    duration : float, optional
        Length of the window, s; default: to the record's end.
    force_window : "auto" or None
        ``"auto"``: the tapered window around the pulse (`analysis.modal.force_window`), as
        `analysis.modal.h1` applies it; None: the force as recorded.
    exp_decay : float, optional
        Decay rate (1/s) of an exponential window from the window's start.

    Returns
    -------
    freq : ndarray, shape (n_lines,)
        Frequency lines, Hz, from 0 to the Nyquist frequency (multiples of ``1 / duration``).
    autospectrum : ndarray, shape (n_lines,)
        ``|F(f)|^2``, N^2 s^2 (the force's spectrum scaled by ``1 / sample_rate``).
    """
    force = np.asarray(force, dtype=float)
    if force.ndim != 1 or force.size < 8:
        raise ArgumentError(f"force_autospectrum needs one force record of >= 8 samples, got shape {force.shape}")
    if not np.all(np.isfinite(force)):
        raise ArgumentError("the force record contains NaN/inf")
    if not sample_rate > 0:
        raise ArgumentError(f"sample_rate must be positive, got {sample_rate}")
    if force_window not in ("auto", None):
        raise ArgumentError(f"force_window must be 'auto' or None, got {force_window!r}")
    i0 = 0 if start is None else int(trigger_index) + int(np.round(start * sample_rate))
    n = force.size - i0 if duration is None else int(round(duration * sample_rate))
    if i0 < 0 or n < 8 or i0 + n > force.size:
        raise ArgumentError(f"the window (start {start} s, duration {duration} s from trigger sample "
                            f"{trigger_index}) does not lie inside the force record of {force.size} samples")
    seg = force[i0:i0 + n]
    if force_window == "auto":
        seg = seg * pulse_window(seg, sample_rate)
    if exp_decay:
        seg = seg * exponential_window(n, sample_rate, float(exp_decay))
    spectrum = np.fft.rfft(seg) / sample_rate
    return np.arange(spectrum.size) * sample_rate / n, np.abs(spectrum) ** 2


def usable_band(force: np.ndarray, sample_rate: float, *, response_rate: float | None = None,
                trigger_index: int = 0, start: float | None = None, duration: float | None = None,
                force_window: str | None = "auto", exp_decay: float | None = None, drop_db: float = 20.0,
                nyquist_margin: float = 0.8, reference_fraction: float = 0.1,
                hold_fraction: float = 0.05) -> UsableBand:
    """The band of an impact test: up to where the force has fallen `drop_db`, below Nyquist.

    See the module's description for the rule.

    Parameters
    ----------
    force : ndarray, shape (n_samples,)
        Hammer force, N, at `sample_rate`.
    sample_rate : float
        The force's (the DAQ's) sample rate, Hz.
    response_rate : float, optional
        The responses' sample rate (the camera's frame rate), Hz; default `sample_rate`.
    trigger_index : int
        Force sample of the trigger.
    start, duration : float, optional
        The analysed window, s from the trigger (as the FRFs use it; `analysis.modal.common_window`);
        default: the whole record.
    force_window : "auto" or None
        The force window of the FRF estimate (`force_autospectrum`).
    exp_decay : float, optional
        Decay rate (1/s) of the FRF estimate's exponential window.
    drop_db : float
        How far below its low-frequency level the force's autospectrum ends the band, dB (> 0).
    nyquist_margin : float
        Fraction of the slowest channel's Nyquist frequency the band stays below, in (0, 1].
    reference_fraction : float
        The low-frequency level is the median autospectrum over the lines in
        ``(0, reference_fraction * high]`` (at least three lines), `high` the band's end found,
        in (0, 1).
    hold_fraction : float
        The autospectrum must stay below the threshold for this fraction of the band for a
        crossing to end it, in [0, 1).

    Returns
    -------
    UsableBand
        ``low_hz`` (0), ``high_hz``, the ``reason`` in words, and the figures behind it.

    Raises
    ------
    ArgumentError
        On a rate, margin or fraction out of its range, or a window outside the record.
    AnalysisError
        On a force record without a pulse (zero everywhere at low frequency), or a window too
        short to hold the reference lines.
    """
    if not drop_db > 0:
        raise ArgumentError(f"drop_db must be > 0 dB, got {drop_db}")
    if not 0 < nyquist_margin <= 1:
        raise ArgumentError(f"nyquist_margin must lie in (0, 1], got {nyquist_margin}")
    if not 0 < reference_fraction < 1:
        raise ArgumentError(f"reference_fraction must lie in (0, 1), got {reference_fraction}")
    if not 0 <= hold_fraction < 1:
        raise ArgumentError(f"hold_fraction must lie in [0, 1), got {hold_fraction}")
    rrate = float(sample_rate if response_rate is None else response_rate)
    if not rrate > 0:
        raise ArgumentError(f"response_rate must be positive, got {response_rate}")
    freq, gff = force_autospectrum(force, sample_rate, trigger_index=trigger_index, start=start,
                                   duration=duration, force_window=force_window, exp_decay=exp_decay)
    slowest = "camera" if rrate < sample_rate else "DAQ"
    limit = nyquist_margin * 0.5 * min(float(sample_rate), rrate)
    df = float(freq[1])
    if limit < 4 * df:
        raise AnalysisError(f"the analysed window ({1 / df:.3g} s) is too short to resolve the force's spectrum "
                            f"below {limit:.0f} Hz")
    lines = np.flatnonzero((freq > 0) & (freq <= limit))
    # The reference lines are the lowest 10 % of the band the rule ends up with: from the widest
    # band on, each band found narrows the reference span, which raises the level and ends the
    # band earlier, until it stays (a fixed point, within a few rounds).
    high, drop, level = float(limit), np.nan, np.nan
    for _ in range(50):
        reference = (freq > 0) & (freq <= max(reference_fraction * high, 3.5 * df))
        level = float(np.median(gff[reference]))
        if not level > 0:
            raise AnalysisError("the force's spectrum is zero at low frequencies: no hammer pulse in the window")
        hold = max(1, int(np.ceil(hold_fraction * high / df)))
        drop = _first_fall(freq, gff, lines, level * 10.0 ** (-drop_db / 10.0), hold)
        found = float(drop) if np.isfinite(drop) and drop < limit else float(limit)
        if abs(found - high) < df:
            high = found
            break
        high = found
    db = 10.0 * np.log10(level / max(float(np.interp(high, freq, gff)), 1e-300))
    if high < limit:
        return UsableBand(0.0, high, f"force {drop_db:g} dB down at {high:.0f} Hz", "force", high,
                          float(limit), level, float(db))
    reason = (f"{nyquist_margin:g} x {slowest} Nyquist ({limit:.0f} Hz); the force is {db:.1f} dB down there")
    return UsableBand(0.0, float(limit), reason, "nyquist", np.nan, float(limit), level, float(db))


def _first_fall(freq: np.ndarray, gff: np.ndarray, lines: np.ndarray, threshold: float, hold: int) -> float:
    """Where `gff` first falls below `threshold` on `lines` and stays below for `hold` lines (or to the end).

    NaN where it never does.
    """
    below = gff[lines] < threshold
    starts = np.flatnonzero(below & ~np.r_[False, below[:-1]])  # where each run below the threshold starts
    ends = np.flatnonzero(below & ~np.r_[below[1:], False])     # ... and where it ends
    for k, last in zip(starts, ends):
        # A run long enough, or one that lasts to the Nyquist limit: the force has fallen.
        if last - k + 1 >= hold or last == below.size - 1:
            return _crossing(freq, gff, int(lines[k]), threshold)
    return float("nan")


def _crossing(freq: np.ndarray, gff: np.ndarray, k: int, threshold: float) -> float:
    """Frequency where the autospectrum crosses `threshold` between lines ``k - 1`` and ``k`` (in dB)."""
    a, b = 10 * np.log10(max(gff[k - 1], 1e-300)), 10 * np.log10(max(gff[k], 1e-300))
    t = 10 * np.log10(threshold)
    if not a > t or a == b:
        return float(freq[k])
    return float(freq[k - 1] + (freq[k] - freq[k - 1]) * (a - t) / (a - b))
