"""Experimental modal analysis, hybrid method of the paper (Sec. 2.2, Eqs. 2-4): the public API.

FRFs from impact tests (:func:`h1`, :func:`h2`: windows, several hits, multi-rate channels on
common lines; module `frf`); where a hit starts in the force (:func:`force_onset`, module
`onset`); the band the record resolves (:func:`usable_band`: up to where the hammer's force
has fallen 20 dB, below the camera's Nyquist frequency with a margin; module `band`).

Poles from the accelerometers' FRFs by LSCF (:func:`lscf`) with automatic selection
(:func:`select_poles`); full-field shapes from the camera's FRFs by LSFD with those poles held
fixed (:func:`lsfd`), then real normal modes (:func:`modal_shapes`). Optionally the selected
poles are refined on the accelerometers' FRFs by nonlinear least squares (:func:`refine_poles`),
which removes most of LSCF's damping bias on noisy data.

Typical use::

    start, duration = common_window([(51200, n_samples, ti), (fps, n_frames, tf)])
    acc = h1(force, acc_signals, 51200, trigger_index=ti, start=start, duration=duration,
             exp_decay=sigma, kind="accelerance")
    cam = h1(force, cam_disp, 51200, response_rate=fps, trigger_index=ti,
             response_trigger_index=tf, start=start, duration=duration,
             exp_decay=sigma, kind="receptance")      # same lines as acc
    stab = lscf(acc.frf, acc.freq, kind="accelerance", window_decay=acc.window_decay)
    poles = select_poles(stab)              # poles.frequencies (Hz), poles.damping
    poles = refine_poles(poles, acc.frf, acc.freq, kind="accelerance")  # optional: less damping bias
    fit = lsfd(cam.frf, cam.freq, poles, kind="receptance")
    shapes = modal_shapes(fit, driving_point=k)   # (n_modes, n_points)
"""
from fullfield.analysis.modal.band import UsableBand, force_autospectrum, usable_band
from fullfield.analysis.modal.frf import (FrfEstimate, common_duration, common_window, convert, correct_window_damping,
                                exponential_window, force_window, h1, h2)
from fullfield.analysis.modal.lines import FrfKind
from fullfield.analysis.modal.lscf import StabilityData, lscf, pole_frequency_damping
from fullfield.analysis.modal.lsfd import LsfdResult, ModeShapes, lsfd, modal_shapes, model_frf
from fullfield.analysis.modal.onset import force_onset
from fullfield.analysis.modal.pole_refinement import refine_poles
from fullfield.analysis.modal.pole_selection import Poles, select_poles

__all__ = [
    "FrfEstimate",
    "FrfKind",
    "LsfdResult",
    "ModeShapes",
    "Poles",
    "StabilityData",
    "UsableBand",
    "common_duration",
    "common_window",
    "convert",
    "correct_window_damping",
    "exponential_window",
    "force_autospectrum",
    "force_onset",
    "force_window",
    "h1",
    "h2",
    "lscf",
    "lsfd",
    "modal_shapes",
    "model_frf",
    "pole_frequency_damping",
    "refine_poles",
    "select_poles",
    "usable_band",
]
