"""Frequency-response functions from impact tests: windows, H1/H2, coherence, FRF kinds.

The force comes from the DAQ (e.g. 51 200 Hz); the responses may come from the same DAQ
(accelerometers) or from the camera at its own frame rate (DIC displacements). Both are
cut to the same time window -- the same start relative to the shared trigger and the same
duration -- so that their spectra have the same frequency resolution ``1/duration``; the
lines up to the band limit are then common to both (the paper, Sec. 3: "the difference in
the sampling frequency was resolved in the frequency domain"). A start time that falls
between samples is handled exactly by a phase shift of the spectrum.

Windows. The force gets a rectangular window around the pulse with short cosine tapers
(the noise of the force channel before and after the hit is removed). Both force and
responses may get the same exponential window ``exp(-sigma (t - t_start))``; because the
same window multiplies input and output, the windowed FRF is exactly that of the
structure with every pole shifted by ``-sigma`` (residues unchanged). The decay ``sigma``
is recorded in :attr:`FrfEstimate.window_decay`; add it back to the real part of the
identified poles (:func:`correct_window_damping`) to report the structure's damping.

Array axes: signals ``(channel, sample)``, several hits ``(hit, channel, sample)``;
FRFs ``(location, frequency)``. Frequencies in Hz.
"""
from __future__ import annotations

from dataclasses import dataclass
from fractions import Fraction
from typing import Sequence

import numpy as np

from fullfield.analysis.errors import AnalysisError, ArgumentError
from fullfield.analysis.modal.lines import FrfKind, kind_power


__all__ = [
    "FrfEstimate",
    "common_duration",
    "common_window",
    "convert",
    "correct_window_damping",
    "exponential_window",
    "force_window",
    "h1",
    "h2",
]


@dataclass(frozen=True)
class FrfEstimate:
    """An FRF estimate on a set of frequency lines.

    Attributes
    ----------
    freq : ndarray, shape (n_freq,)
        Frequency lines, Hz (multiples of ``1 / duration``).
    frf : ndarray, shape (n_channels, n_freq), complex
        The FRF of each response channel to the force, in the response's unit per N.
    coherence : ndarray, shape (n_channels, n_freq), or None
        Ordinary coherence over the hits; None for a single hit (it would be 1 everywhere).
    kind : {"receptance", "mobility", "accelerance"}
        What the FRF relates to the force (displacement, velocity, acceleration).
    window_decay : float
        Decay rate ``sigma`` (1/s) of the exponential window applied to force and response;
        every pole of ``frf`` is shifted by ``-sigma`` from the structure's. 0 if none.
    duration : float
        Length of the analysed time window, s.
    start : float
        Start of the analysed time window relative to the trigger, s (negative: pretrigger).
    estimator : {"H1", "H2"}
        Which estimator gave ``frf``.
    n_hits : int
        Number of hits averaged.
    """

    freq: np.ndarray
    frf: np.ndarray
    coherence: np.ndarray | None
    kind: FrfKind
    window_decay: float
    duration: float
    start: float
    estimator: str
    n_hits: int

    def to(self, kind: FrfKind) -> "FrfEstimate":
        """The same estimate converted to another FRF kind (see :func:`convert`).

        Parameters
        ----------
        kind : {"receptance", "mobility", "accelerance"}
            FRF kind of the copy; lines where a division by ``i omega`` is undefined (0 Hz)
            become NaN.

        Returns
        -------
        FrfEstimate
            A new estimate with ``frf`` converted and ``kind`` = `kind`; the other fields
            (coherence included) are this one's.
        """
        return FrfEstimate(self.freq, convert(self.frf, self.freq, self.kind, kind), self.coherence,
                           kind, self.window_decay, self.duration, self.start, self.estimator,
                           self.n_hits)


def convert(frf: np.ndarray, freq: np.ndarray, from_kind: FrfKind, to_kind: FrfKind) -> np.ndarray:
    """Convert FRFs between receptance, mobility and accelerance.

    Multiplying by ``i omega`` goes receptance -> mobility -> accelerance. Going the other way
    divides by ``i omega``, which is undefined at 0 Hz: such lines become NaN (the identification
    functions ignore the 0 Hz line).

    Parameters
    ----------
    frf : ndarray, shape (..., n_freq), complex
        FRFs, frequency last.
    freq : ndarray, shape (n_freq,)
        Frequency lines, Hz.
    from_kind, to_kind : {"receptance", "mobility", "accelerance"}
        FRF kind of ``frf`` (displacement, velocity or acceleration per force) and the kind
        wanted.

    Returns
    -------
    ndarray, shape (..., n_freq), complex
    """
    p = kind_power(to_kind, "target") - kind_power(from_kind, "source")
    freq = np.asarray(freq, dtype=float)
    frf = np.asarray(frf)
    if frf.shape[-1] != freq.shape[0]:
        raise ArgumentError(f"FRF has {frf.shape[-1]} lines but freq has {freq.shape[0]}; "
                            "pass the frequency vector of this FRF")
    if p == 0:
        return frf.astype(complex, copy=True)
    iw = 2j * np.pi * freq
    with np.errstate(divide="ignore", invalid="ignore"):
        factor = iw ** p
        if p < 0:
            factor = np.where(freq == 0, np.nan, factor)
    return frf * factor


def correct_window_damping(lambdas: np.ndarray, window_decay: float) -> np.ndarray:
    """Remove the damping an exponential window added to identified poles.

    Parameters
    ----------
    lambdas : ndarray, shape (n_modes,), complex, rad/s
        Poles identified on FRFs computed with the window.
    window_decay : float
        The window's decay rate ``sigma``, 1/s (:attr:`FrfEstimate.window_decay`).

    Returns
    -------
    ndarray, shape (n_modes,), complex, rad/s
        ``lambdas + sigma``: the structure's poles.
    """
    return np.asarray(lambdas, dtype=complex) + float(window_decay)


def force_window(force: np.ndarray, sample_rate: float, *, threshold: float = 0.01,
                 margin: float = 1.0) -> np.ndarray:
    """A rectangular window around the hammer pulse, with cosine tapers.

    The pulse is the run of samples around the peak of ``|force - median(force)|`` where that
    exceeds ``threshold`` times the peak. The window is 1 over the pulse, widened on each side by
    ``margin`` times the pulse length (at least 2 samples) with a half-cosine taper to 0.

    Parameters
    ----------
    force : ndarray, shape (n_samples,)
        Force signal, N.
    sample_rate : float
        Hz (used only to check it is positive; the window is in samples).
    threshold : float
        Fraction of the peak that delimits the pulse.
    margin : float
        Taper length as a multiple of the pulse length.

    Returns
    -------
    ndarray, shape (n_samples,)
        Window values in [0, 1].
    """
    force = np.asarray(force, dtype=float)
    if force.ndim != 1 or force.size < 4:
        raise ArgumentError(f"force_window needs one force signal of >= 4 samples, got shape {force.shape}")
    if not sample_rate > 0:
        raise ArgumentError(f"sample_rate must be positive, got {sample_rate}")
    # Measured from the median, so that a small offset of the force channel does not count as pulse.
    mag = np.abs(force - np.median(force))
    peak_i = int(np.argmax(mag))
    peak = mag[peak_i]
    if peak == 0:
        raise AnalysisError("the force signal is zero everywhere: no hammer pulse to window")
    below = mag < threshold * peak
    left = np.flatnonzero(below[:peak_i])
    right = np.flatnonzero(below[peak_i:])
    i0 = left[-1] + 1 if left.size else 0
    i1 = peak_i + right[0] - 1 if right.size else force.size - 1
    taper = max(2, int(np.ceil(margin * (i1 - i0 + 1))))
    n = np.arange(force.size)
    w = np.zeros(force.size)
    w[i0:i1 + 1] = 1.0
    # Half-cosine ramps outside the pulse: no step in the force where it is still non-zero.
    lo = (n >= i0 - taper) & (n < i0)
    w[lo] = 0.5 * (1 + np.cos(np.pi * (i0 - n[lo]) / taper))
    hi = (n > i1) & (n <= i1 + taper)
    w[hi] = 0.5 * (1 + np.cos(np.pi * (n[hi] - i1) / taper))
    return w


def exponential_window(n_samples: int, sample_rate: float, decay: float,
                       t0: float = 0.0) -> np.ndarray:
    """Exponential window ``exp(-decay * (t0 + n / sample_rate))``.

    Parameters
    ----------
    n_samples : int
        Window length, samples.
    sample_rate : float
        Hz.
    decay : float
        Decay rate ``sigma``, 1/s (a pole's real part shifts by ``-sigma``).
    t0 : float
        Time of the first sample from the window's origin, s.

    Returns
    -------
    ndarray, shape (n_samples,)
    """
    if decay < 0:
        raise ArgumentError(f"exponential window decay must be >= 0 1/s, got {decay}")
    t = t0 + np.arange(n_samples) / sample_rate
    return np.exp(-decay * t)


def common_duration(available: float, rates: Sequence[float]) -> float:
    """Longest duration <= ``available`` that is a whole number of samples at every rate.

    Parameters
    ----------
    available : float
        Longest usable duration, s.
    rates : sequence of float
        Sample rates, Hz.

    Returns
    -------
    float
        Duration, s.
    """
    # Durations that are whole numbers of samples at every rate are multiples of
    # 1 / gcd(rates) (for rational rates).
    fr = [Fraction(float(r)).limit_denominator(10**6) for r in rates]
    num = fr[0].numerator
    den = fr[0].denominator
    for f in fr[1:]:
        num = np.gcd(num, f.numerator)
        den = np.lcm(den, f.denominator)
    step = den / num  # 1 / gcd of the rates, s
    n = np.floor(available / step + 1e-9)
    if n < 1:
        raise AnalysisError(f"no common window of <= {available:.6g} s holds a whole number of samples "
                            f"at rates {list(rates)} Hz (step {step:.6g} s); record longer")
    return float(n * step)


def common_window(records: Sequence[tuple[float, int, int]]) -> tuple[float, float]:
    """The longest analysis window that several records of one test share.

    Use it to give :func:`h1` the same ``start`` and ``duration`` for the DAQ's and the
    camera's channels, so that their FRFs land on the same lines.

    Parameters
    ----------
    records : sequence of (sample_rate, n_samples, trigger_index)
        Each record's rate (Hz), length (samples or frames) and trigger sample (or frame).

    Returns
    -------
    start : float
        Window start relative to the trigger, s (<= 0: the pretrigger all records hold, on the
        first record's sample grid).
    duration : float
        Longest duration from ``start`` that every record holds and that is a whole number of
        samples at every rate, s.
    """
    if not records:
        raise ArgumentError("common_window needs at least one record")
    for rate, n, trig in records:
        if not rate > 0 or not 0 <= trig < n:
            raise ArgumentError(f"record (rate {rate} Hz, {n} samples, trigger {trig}) is inconsistent")
    rate0 = float(records[0][0])
    pre = min(trig / rate for rate, _, trig in records)
    start = -float(np.floor(pre * rate0 + 1e-9)) / rate0
    avail = min((n - trig - int(np.round(start * rate))) / rate for rate, n, trig in records)
    return start, common_duration(avail, [r for r, _, _ in records])


def _as_hits(force, response, trigger, name_trigger):
    force = np.asarray(force, dtype=float)
    response = np.asarray(response, dtype=float)
    if force.ndim == 1:
        force = force[None]
        if response.ndim == 1:
            response = response[None]
        if response.ndim != 2:
            raise ArgumentError(f"for one hit, response must be (n_channels, n_samples); got {response.shape}")
        response = response[None]
    elif force.ndim == 2:
        if response.ndim != 3 or response.shape[0] != force.shape[0]:
            raise ArgumentError(f"for {force.shape[0]} hits, response must be (n_hits, n_channels, n_samples); "
                                f"got {response.shape}")
    else:
        raise ArgumentError(f"force must be (n_samples,) or (n_hits, n_samples); got {force.shape}")
    if not np.all(np.isfinite(force)):
        bad = np.flatnonzero(~np.all(np.isfinite(force), axis=-1))
        raise ArgumentError(f"force of hits {bad[:10].tolist()} contains NaN/inf; clean or drop those hits")
    if not np.all(np.isfinite(response)):
        bad = np.flatnonzero(~np.all(np.isfinite(response), axis=(0, 2)))
        raise ArgumentError(f"response channels {bad[:10].tolist()} contain NaN/inf (e.g. points DIC lost); "
                            "drop or repair those channels")
    return force, response, _per_hit(trigger, force.shape[0], name_trigger)


def _per_hit(trigger, n_hits: int, name: str) -> np.ndarray:
    trig = np.atleast_1d(np.asarray(trigger))
    if trig.ndim != 1 or trig.size not in (1, n_hits) or not np.issubdtype(trig.dtype, np.integer):
        raise ArgumentError(f"{name} must be one int or one int per hit ({n_hits}); got {trigger!r}")
    if np.any(trig < 0):
        raise ArgumentError(f"{name} must be >= 0; got {trigger!r}")
    return np.broadcast_to(trig.astype(int), (n_hits,))


def _spectra(x: np.ndarray, rate: float, trig: int, start: float, n: int, decay: float,
             n_lines: int, name: str) -> np.ndarray:
    """Spectra of x[..., window] referenced to time ``start`` after the trigger, first n_lines."""
    i0 = trig + int(np.round(start * rate))
    if i0 < 0 or i0 + n > x.shape[-1]:
        raise ArgumentError(f"{name}: the window [{start:.6g}, {start + n / rate:.6g}] s around the trigger "
                            f"(sample {trig}) needs samples {i0}..{i0 + n - 1} but the record has "
                            f"{x.shape[-1]}; shorten the duration or the pretrigger")
    t0 = (i0 - trig) / rate - start  # offset of the first sample from the window origin, |t0| <= 1/(2 rate)
    seg = x[..., i0:i0 + n]
    if decay > 0:
        seg = seg * exponential_window(n, rate, decay, t0)
    spec = np.fft.rfft(seg, axis=-1)[..., :n_lines] / rate
    f = np.arange(n_lines) / (n / rate)
    # The sum started at start + t0, not at start: a pure delay, exact in the frequency domain.
    return spec * np.exp(-2j * np.pi * f * t0)


def _estimate(force, response, sample_rate, *, response_rate, trigger_index, response_trigger_index,
              start, duration, band, force_window_spec, exp_decay, kind, estimator) -> FrfEstimate:
    kind_power(kind, "response")
    if not sample_rate > 0:
        raise ArgumentError(f"sample_rate must be positive, got {sample_rate}")
    rrate = float(sample_rate if response_rate is None else response_rate)
    if not rrate > 0:
        raise ArgumentError(f"response_rate must be positive, got {response_rate}")
    force, response, ftrig = _as_hits(force, response, trigger_index, "trigger_index")
    if response_trigger_index is None:
        if response_rate is not None and rrate != sample_rate:
            raise ArgumentError("responses at another rate need their own response_trigger_index "
                                "(e.g. the video's trigger_frame) to align the time bases")
        response_trigger_index = trigger_index
    rtrig = _per_hit(response_trigger_index, force.shape[0], "response_trigger_index")
    n_hits = force.shape[0]
    pre = min(min(ftrig) / sample_rate, min(rtrig) / rrate)
    if start is None:
        start = -float(np.floor(pre * sample_rate)) / sample_rate
    start = float(start)
    # Samples each record holds from its (rounded) first sample of the window on.
    avail = min(min(force.shape[-1] - ftrig - int(np.round(start * sample_rate))) / sample_rate,
                min(response.shape[-1] - rtrig - int(np.round(start * rrate))) / rrate)
    if duration is None:
        duration = common_duration(avail, [sample_rate, rrate])
    duration = float(duration)
    nf = duration * sample_rate
    nr = duration * rrate
    if abs(nf - round(nf)) > 1e-6 * nf or abs(nr - round(nr)) > 1e-6 * nr:
        raise ArgumentError(f"duration {duration} s is not a whole number of samples at {sample_rate} Hz "
                            f"and {rrate} Hz, so the spectra would not share lines; use e.g. "
                            f"{common_duration(duration, [sample_rate, rrate])} s")
    nf, nr = int(round(nf)), int(round(nr))
    lo, hi = float(band[0]), float(band[1])
    nyq = 0.5 * min(sample_rate, rrate)
    if not 0 <= lo < hi:
        raise ArgumentError(f"band {band} Hz must satisfy 0 <= low < high")
    if hi > nyq:
        raise ArgumentError(f"band upper limit {hi} Hz is above the Nyquist frequency {nyq} Hz of the slowest "
                            "channel; lower the band or sample faster")
    df = 1.0 / duration
    n_lines = int(np.floor(hi / df + 1e-9)) + 1
    first = int(np.ceil(lo / df - 1e-9))
    decay = 0.0 if exp_decay is None else float(exp_decay)
    gff = np.zeros(n_lines)
    gfx = np.zeros((response.shape[1], n_lines), complex)
    gxx = np.zeros((response.shape[1], n_lines))
    for k in range(n_hits):
        f = force[k]
        if force_window_spec is not None:
            i0 = ftrig[k] + int(np.round(start * sample_rate))
            seg = f[max(i0, 0):max(i0, 0) + nf]
            if force_window_spec == "auto":
                w = force_window(seg, sample_rate)
            else:
                t_a, t_b = force_window_spec
                t = (np.arange(seg.size) + max(i0, 0) - ftrig[k]) / sample_rate
                w = ((t >= t_a) & (t <= t_b)).astype(float)
            f = f.copy()
            f[max(i0, 0):max(i0, 0) + nf] = seg * w
        F = _spectra(f, sample_rate, int(ftrig[k]), start, nf, decay, n_lines, "force")
        X = _spectra(response[k], rrate, int(rtrig[k]), start, nr, decay, n_lines, "response")
        gff += np.abs(F) ** 2
        gfx += np.conj(F) * X
        gxx += np.abs(X) ** 2
    sl = slice(first, n_lines)
    gff, gfx, gxx = gff[sl], gfx[:, sl], gxx[:, sl]
    if np.any(gff <= 0):
        raise AnalysisError("the force spectrum is zero on some lines of the band: the hit did not excite "
                            "the band; check the force channel or lower the band")
    if estimator == "H1":
        frf = gfx / gff
    else:
        with np.errstate(divide="ignore", invalid="ignore"):
            frf = gxx / np.conj(gfx)
        if not np.all(np.isfinite(frf)):
            raise AnalysisError("H2 undefined where the cross-spectrum is zero (a channel without signal)")
    coherence = None
    if n_hits > 1:
        with np.errstate(divide="ignore", invalid="ignore"):
            coherence = np.where(gxx > 0, np.abs(gfx) ** 2 / (gff * gxx), 0.0)
    freq = np.arange(first, n_lines) * df
    return FrfEstimate(freq, frf, coherence, kind, decay, duration, start, estimator, n_hits)


_DOC_PARAMS = """
    Parameters
    ----------
    force : ndarray, shape (n_samples,) or (n_hits, n_samples)
        Hammer force, N, sampled at ``sample_rate``.
    response : ndarray, shape (n_channels, n_samples) or (n_hits, n_channels, n_frames)
        Responses (acceleration m/s^2, velocity m/s or displacement m), sampled at
        ``response_rate`` (default ``sample_rate``).
    sample_rate : float
        Force sample rate, Hz.
    response_rate : float, optional
        Response sample rate (e.g. the camera's frame rate), Hz.
    trigger_index : int or sequence of int
        Force sample of the trigger (one per hit or one for all).
    response_trigger_index : int or sequence of int, optional
        Response sample (video frame) of the trigger; required when the rates differ.
    start : float, optional
        Start of the analysed window relative to the trigger, s. Default: all the pretrigger
        both records share.
    duration : float, optional
        Window length, s; a whole number of samples at both rates. Default: the longest such
        window both records hold. The line spacing is ``1 / duration``.
    band : (float, float)
        Kept frequency lines, Hz (inclusive).
    force_window : "auto", (t_a, t_b) or None
        "auto": a tapered window around the pulse (:func:`force_window`); a pair: a rectangular
        window from ``t_a`` to ``t_b`` s after the trigger; None: no force window.
    exp_decay : float, optional
        Decay rate (1/s) of an exponential window on force and response, from the window start.
        Recorded as ``window_decay``; correct identified poles with :func:`correct_window_damping`.
    kind : {"accelerance", "mobility", "receptance"}
        What the response measures (acceleration, velocity, displacement).

    Returns
    -------
    FrfEstimate
        ``freq`` (n_freq,) Hz, ``frf`` (n_channels, n_freq) complex, ``coherence``
        (n_channels, n_freq) or None for one hit.
    """


def h1(force, response, sample_rate: float, *, response_rate: float | None = None,
       trigger_index: int | Sequence[int] = 0, response_trigger_index: int | Sequence[int] | None = None,
       start: float | None = None, duration: float | None = None, band: tuple[float, float] = (0.0, 2000.0),
       force_window: str | tuple[float, float] | None = "auto", exp_decay: float | None = None,
       kind: FrfKind = "accelerance") -> FrfEstimate:
    """H1 estimate ``G_fx / G_ff`` averaged over hits (noise on the response averages out).
    """
    return _estimate(force, response, sample_rate, response_rate=response_rate, trigger_index=trigger_index,
                     response_trigger_index=response_trigger_index, start=start, duration=duration, band=band,
                     force_window_spec=force_window, exp_decay=exp_decay, kind=kind, estimator="H1")


def h2(force, response, sample_rate: float, *, response_rate: float | None = None,
       trigger_index: int | Sequence[int] = 0, response_trigger_index: int | Sequence[int] | None = None,
       start: float | None = None, duration: float | None = None, band: tuple[float, float] = (0.0, 2000.0),
       force_window: str | tuple[float, float] | None = "auto", exp_decay: float | None = None,
       kind: FrfKind = "accelerance") -> FrfEstimate:
    """H2 estimate ``G_xx / G_xf`` averaged over hits (noise on the force averages out).
    """
    return _estimate(force, response, sample_rate, response_rate=response_rate, trigger_index=trigger_index,
                     response_trigger_index=response_trigger_index, start=start, duration=duration, band=band,
                     force_window_spec=force_window, exp_decay=exp_decay, kind=kind, estimator="H2")


h1.__doc__ = (h1.__doc__ or "") + _DOC_PARAMS  # None under python -OO
h2.__doc__ = (h2.__doc__ or "") + _DOC_PARAMS
