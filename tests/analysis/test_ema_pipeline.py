"""End to end: time signals -> H1 (DAQ and camera rates, exponential window) -> hybrid EMA."""
from __future__ import annotations

import numpy as np
import pytest

from fullfield.analysis.modal import lscf, lsfd, modal_shapes, refine_poles, select_poles
from fullfield.analysis.modal.frf import h1
from tests.analysis.test_frf import FN, FPS, FS, LAM, PHI, ZETA, _record


@pytest.fixture(scope="module")
def signals():
    return _record(np.random.default_rng(31))


def test_hybrid_identification_from_time_signals_recovers_poles_and_constants(signals):
    force, acc, disp, ti, tf = signals
    sigma = 8.0
    a = h1(force[0], acc[0], FS, trigger_index=ti, exp_decay=sigma, kind="accelerance")
    c = h1(force[0], disp[0], FS, response_rate=FPS, trigger_index=ti, response_trigger_index=tf,
           exp_decay=sigma, kind="receptance")
    assert np.array_equal(a.freq, c.freq)
    stab = lscf(a.frf, a.freq, 40, kind="accelerance", window_decay=a.window_decay)
    poles = select_poles(stab)
    assert len(poles) == 5
    # The window's damping (sigma / omega, 1 % at 120 Hz, 5 times the true damping) is removed.
    assert np.allclose(poles.frequencies, FN[:5], rtol=1e-6)
    assert np.allclose(poles.damping, ZETA[:5], rtol=1e-3)
    fit = lsfd(c.frf, c.freq, poles, kind="receptance")
    want = PHI[:5, 2:5] / (2j * LAM[:5].imag[:, None])
    # The simulation's linear-interpolated force scales the data by sinc^2(f / fs) (0.3 % at
    # 1.6 kHz): the constants can be no closer than that.
    assert np.allclose(fit.modal_constants, want, rtol=0, atol=5e-3 * np.abs(want).max())
    shapes = modal_shapes(fit).shapes
    truth = PHI[:5, 2:5] / np.abs(PHI[:5, 2:5]).max(axis=1, keepdims=True)
    # Mode by mode: the 1.6 kHz mode also carries the error of standing in for the 2.24 kHz
    # mode by a constant upper residual (about 2 %).
    assert np.allclose(shapes[:4], truth[:4], atol=5e-3)
    assert np.allclose(shapes[4], truth[4], atol=3e-2)
    # The accelerometers' own constants, with the window's effect on accelerance undone.
    fa = lsfd(a.frf, a.freq, poles, kind="accelerance")
    wa = PHI[:5, 0:2] / (2j * LAM[:5].imag[:, None])
    assert np.allclose(fa.modal_constants, wa, rtol=0, atol=1e-2 * np.abs(wa).max())
    raw = lsfd(a.frf, a.freq, poles, kind="accelerance", window_decay=0.0)
    assert not np.allclose(raw.modal_constants, wa, rtol=0, atol=1e-2 * np.abs(wa).max())
    # Local refinement keeps the poles (each on its own band, the rest as a local background).
    local = refine_poles(poles, a.frf, a.freq, kind="accelerance")
    assert np.allclose(local.damping, ZETA[:5], rtol=5e-3)
    # Global refinement fits only the selected modes and two residuals: with the out-of-band
    # mode and the sinc^2 distortion unmodelled it moves the damping a little, never far.
    glob = refine_poles(poles, a.frf, a.freq, kind="accelerance", method="global")
    assert np.allclose(glob.damping, ZETA[:5], rtol=0.03)
