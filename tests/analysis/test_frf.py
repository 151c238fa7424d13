"""FRF estimation against a time-domain simulation of a structure with known modes."""
from __future__ import annotations

import numpy as np
import pytest
from scipy import signal

from fullfield.analysis.errors import AnalysisError, ArgumentError
from fullfield.analysis.modal.frf import (FrfEstimate, common_duration, common_window, convert, correct_window_damping, exponential_window,
                          force_window, h1, h2)

FS = 51200.0
FPS = 6400.0  # the camera: every 8th DAQ sample instant
PRE = 0.05    # s of pretrigger in the DAQ record
FN = np.array([120.0, 331.0, 648.0, 1072.0, 1601.0, 2237.0])
ZETA = np.array([0.0015, 0.003, 0.005, 0.008, 0.01, 0.01])
LAM = -ZETA * 2 * np.pi * FN + 1j * 2 * np.pi * FN * np.sqrt(1 - ZETA ** 2)
# Modal constants phi_j phi_k at 2 accelerometers and 3 camera points (arbitrary but fixed).
PHI = np.array([[0.9, -0.5, 0.3, 0.2, -0.7],
                [0.4, 0.8, -0.6, 0.1, 0.5],
                [-0.7, 0.2, 0.9, -0.4, 0.3],
                [0.5, -0.9, 0.1, 0.6, -0.2],
                [0.3, 0.6, -0.8, -0.5, 0.4],
                [0.6, 0.1, 0.4, -0.9, -0.3]])  # (mode, location)


def _record(rng, n_hits=1, noise=0.0, duration=1.0):
    """Force (n_hits, n) and responses: acceleration at loc 0-1, displacement at loc 2-4."""
    n = int(round((PRE + duration) * FS))
    t = np.arange(n) / FS - PRE  # trigger at t = 0, sample PRE * FS
    forces, acc, disp = [], [], []
    for k in range(n_hits):
        width = 3e-4 * (1 + 0.1 * k)
        t_hit = 2e-4 * k  # hits a little after the trigger
        f = np.where((t >= t_hit) & (t <= t_hit + width), 100.0 * np.sin(np.pi * (t - t_hit) / width), 0.0)
        # Modal state space: q'' + 2 zeta w q' + w^2 q = f per mode, response sum phi q (or q'').
        a_blocks, b_rows = [], []
        for w, z in zip(2 * np.pi * FN, ZETA):
            a_blocks.append(np.array([[0, 1], [-w * w, -2 * z * w]]))
            b_rows.append([[0], [1]])
        a = np.block([[a_blocks[i] if i == j else np.zeros((2, 2)) for j in range(6)] for i in range(6)])
        b = np.vstack(b_rows)
        c_disp = np.zeros((5, 12))
        c_disp[:, 0::2] = PHI.T
        # acceleration = sum phi (f - 2 zeta w q' - w^2 q)
        c_acc = np.zeros((5, 12))
        d_acc = np.zeros((5, 1))
        for i, (w, z) in enumerate(zip(2 * np.pi * FN, ZETA)):
            c_acc[:, 2 * i] = -w * w * PHI[i]
            c_acc[:, 2 * i + 1] = -2 * z * w * PHI[i]
            d_acc[:, 0] += PHI[i]
        c = np.vstack([c_acc[:2], c_disp[2:]])
        d = np.vstack([d_acc[:2], np.zeros((3, 1))])
        _, y, _ = signal.lsim((a, b, c, d), f, t - t[0])
        y = y.T
        acc.append(y[:2] + noise * rng.standard_normal((2, n)) * np.std(y[:2], axis=1, keepdims=True))
        disp.append(y[2:, ::8])
        forces.append(f)
    return np.array(forces), np.array(acc), np.array(disp), int(round(PRE * FS)), int(round(PRE * FPS))


def _truth(freq, decay, kind, locs):
    """The FRF of the simulated structure seen through an exponential window of decay ``decay``.

    The window multiplies each impulse response's modal terms ``R e^{lambda t}`` by
    ``e^{-decay t}``: the poles shift, the time-domain residues ``R`` (of the measured quantity)
    stay, and the accelerometers' direct term (the force times sum phi phi) is unchanged.
    """
    s = 2j * np.pi * freq
    a = PHI[:, locs] / (2j * LAM.imag[:, None])  # receptance modal constants
    power = {"receptance": 0, "accelerance": 2}[kind]
    r = a * (LAM ** power)[:, None]
    lam_w = LAM - decay
    h = (r.T @ (1 / (s[None] - lam_w[:, None]))) + (np.conj(r).T @ (1 / (s[None] - np.conj(lam_w)[:, None])))
    if kind == "accelerance":
        h = h + PHI[:, locs].sum(axis=0)[:, None]
    # lsim drives the model with the linear interpolation of the force samples: its spectrum is
    # the sampled spectrum times sinc^2(f / fs).
    return h * np.sinc(freq / FS) ** 2


@pytest.fixture(scope="module")
def one_hit():
    return _record(np.random.default_rng(1))


def test_h1_accelerance_matches_the_modal_model_with_window_shifted_poles(one_hit):
    force, acc, _, ti, _ = one_hit
    decay = 8.0
    est = h1(force[0], acc[0], FS, trigger_index=ti, exp_decay=decay, kind="accelerance", band=(0, 2000))
    assert isinstance(est, FrfEstimate)
    assert est.frf.shape == (2, est.freq.size) and est.coherence is None
    assert est.duration == pytest.approx(1.0 + PRE) and est.start == pytest.approx(-PRE)
    assert np.allclose(np.diff(est.freq), 1 / est.duration) and est.freq[-1] <= 2000
    assert est.window_decay == decay
    want = _truth(est.freq, decay, "accelerance", [0, 1])
    err = np.abs(est.frf - want) / np.abs(want).max(axis=1, keepdims=True)
    assert err[:, 1:].max() < 1e-3


def test_without_window_the_estimate_leaks(one_hit):
    force, acc, _, ti, _ = one_hit
    est = h1(force[0], acc[0], FS, trigger_index=ti, kind="accelerance")
    want = _truth(est.freq, 0.0, "accelerance", [0, 1])
    err = np.abs(est.frf - want) / np.abs(want).max(axis=1, keepdims=True)
    assert err[:, 1:].max() > 1e-2  # the lightly damped first mode has not decayed in 1 s


def test_camera_at_its_frame_rate_lands_on_the_daq_lines(one_hit):
    force, _, disp, ti, tf = one_hit
    decay = 8.0
    acc_est = h1(force[0], np.zeros((1, force.shape[1])), FS, trigger_index=ti, exp_decay=decay)
    cam = h1(force[0], disp[0], FS, response_rate=FPS, trigger_index=ti, response_trigger_index=tf,
             exp_decay=decay, kind="receptance")
    assert np.array_equal(cam.freq, acc_est.freq)
    want = _truth(cam.freq, decay, "receptance", [2, 3, 4])
    err = np.abs(cam.frf - want) / np.abs(want).max(axis=1, keepdims=True)
    assert err[:, 1:].max() < 1e-3
    as_acc = cam.to("accelerance")
    assert as_acc.kind == "accelerance" and np.allclose(as_acc.frf, -(2 * np.pi * cam.freq) ** 2 * cam.frf)


def test_a_start_between_samples_is_corrected_by_phase(one_hit):
    force, _, disp, ti, tf = one_hit
    decay = 8.0
    # -0.0301 s is 1541.12 DAQ samples and 192.64 frames: both rounded, both phase-corrected.
    cam = h1(force[0], disp[0], FS, response_rate=FPS, trigger_index=ti, response_trigger_index=tf,
             start=-0.0301, duration=1.0, exp_decay=decay, kind="receptance")
    want = _truth(cam.freq, decay, "receptance", [2, 3, 4])
    err = np.abs(cam.frf - want) / np.abs(want).max(axis=1, keepdims=True)
    assert err[:, 1:].max() < 1e-3


def test_averaging_hits_gives_coherence_and_h1_below_h2_with_response_noise():
    force, acc, _, ti, _ = _record(np.random.default_rng(2), n_hits=4, noise=0.05)
    e1 = h1(force, acc, FS, trigger_index=ti, exp_decay=8.0)
    e2 = h2(force, acc, FS, trigger_index=ti, exp_decay=8.0)
    assert e1.n_hits == 4 and e1.coherence.shape == e1.frf.shape
    assert np.all((e1.coherence >= 0) & (e1.coherence <= 1 + 1e-12))
    # Noise on the response biases H2 up and lowers coherence; H1 = coherence * H2 exactly.
    assert np.allclose(np.abs(e1.frf), e1.coherence * np.abs(e2.frf), rtol=1e-9)
    want = _truth(e1.freq, 8.0, "accelerance", [0, 1])
    peak = np.argmin(np.abs(e1.freq - FN[0]))
    assert abs(e1.frf[0, peak] / want[0, peak] - 1) < 0.02
    assert e1.coherence[:, peak].min() > 0.99


def test_noise_free_h1_equals_h2(one_hit):
    force, acc, _, ti, _ = one_hit
    e1 = h1(force[0], acc[0], FS, trigger_index=ti, exp_decay=8.0)
    e2 = h2(force[0], acc[0], FS, trigger_index=ti, exp_decay=8.0)
    assert np.allclose(e1.frf, e2.frf, rtol=1e-9)


def test_force_window_keeps_the_pulse_and_removes_the_rest():
    t = np.arange(5000) / FS
    f = np.where((t > 0.01) & (t < 0.0103), np.sin(np.pi * (t - 0.01) / 3e-4), 0.0)
    rng = np.random.default_rng(3)
    noisy = f + 1e-3 * rng.standard_normal(t.size)
    w = force_window(noisy, FS)
    assert np.all(w[f > 0.02] == 1.0)
    assert np.all(w[(t < 0.0095) | (t > 0.011)] == 0.0)
    assert np.all((w >= 0) & (w <= 1))


def test_exponential_window_and_its_correction():
    w = exponential_window(1000, 1000.0, 5.0)
    assert w[0] == 1.0 and w[-1] == pytest.approx(np.exp(-5.0 * 0.999))
    lam = np.array([-1.0 + 100j])
    assert correct_window_damping(lam - 5.0, 5.0)[0] == lam[0]


def test_convert_between_kinds_round_trips():
    freq = np.linspace(0, 100, 11)
    h = np.exp(1j * freq)[None] * np.array([[1.0], [2.0]])
    acc = convert(h, freq, "receptance", "accelerance")
    assert np.allclose(acc, -(2 * np.pi * freq) ** 2 * h)
    mob = convert(acc, freq, "accelerance", "mobility")
    assert np.isnan(mob[0, 0]) and np.allclose(mob[:, 1:], (2j * np.pi * freq * h)[:, 1:])
    back = convert(mob, freq, "mobility", "receptance")
    assert np.allclose(back[:, 1:], h[:, 1:])
    with pytest.raises(ArgumentError, match="unknown"):
        convert(h, freq, "receptance", "compliance")


def test_common_duration():
    assert common_duration(1.0, [51200, 7000]) == pytest.approx(1.0)
    d = common_duration(0.999, [51200, 7000])  # multiples of 1/200 s
    assert d == pytest.approx(0.995)
    assert (d * 51200) % 1 == pytest.approx(0) and (d * 7000) % 1 == pytest.approx(0)


def test_bad_inputs_get_clear_errors(one_hit):
    force, acc, disp, ti, tf = one_hit
    with pytest.raises(ArgumentError, match="Nyquist"):
        h1(force[0], disp[0], FS, response_rate=3000.0, response_trigger_index=tf, trigger_index=ti)
    with pytest.raises(ArgumentError, match="whole number"):
        h1(force[0], disp[0], FS, response_rate=FPS, trigger_index=ti, response_trigger_index=tf,
           duration=0.99999)
    with pytest.raises(ArgumentError, match="response_trigger_index"):
        h1(force[0], disp[0], FS, response_rate=FPS, trigger_index=ti)
    bad = acc[0].copy()
    bad[1, 100] = np.nan
    with pytest.raises(ArgumentError, match=r"response channels \[1\] contain NaN"):
        h1(force[0], bad, FS, trigger_index=ti)
    with pytest.raises(ArgumentError, match="needs samples"):
        h1(force[0], acc[0], FS, trigger_index=ti, duration=2.0)
    with pytest.raises(AnalysisError, match="zero everywhere"):
        h1(np.zeros_like(force[0]), acc[0], FS, trigger_index=ti)


def test_common_window_of_daq_and_camera(one_hit):
    force, _, disp, ti, tf = one_hit
    # The camera record starts later (less pretrigger) and ends earlier than the DAQ's.
    cam = disp[0][:, 100:-40]
    start, duration = common_window([(FS, force.shape[1], ti), (FPS, cam.shape[1], tf - 100)])
    assert start == pytest.approx(-(tf - 100) / FPS)
    # The window starts at the camera's first frame and ends at its last one.
    assert duration == pytest.approx(cam.shape[1] / FPS)
    a = h1(force[0], np.zeros((1, force.shape[1])), FS, trigger_index=ti, start=start, duration=duration)
    c = h1(force[0], cam, FS, response_rate=FPS, trigger_index=ti, response_trigger_index=tf - 100,
           start=start, duration=duration, exp_decay=8.0, kind="receptance")
    assert np.array_equal(a.freq, c.freq)
    with pytest.raises(ArgumentError, match="inconsistent"):
        common_window([(FS, 10, 20)])
