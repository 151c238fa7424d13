"""LSFD with fixed poles, real-mode conversion, and the hybrid route (poles from the accelerometers)."""
from __future__ import annotations

import numpy as np
import pytest

from fullfield.analysis.modal import LsfdResult, lscf, lsfd, modal_shapes, model_frf, select_poles
from fullfield.analysis.errors import AnalysisError, ArgumentError
from fullfield.analysis.modal import ModeShapes
from tests.analysis.ema_synth import beam_shapes, synth


def mac(a, b):
    return (np.sum(a * b, axis=1) ** 2) / (np.sum(a * a, axis=1) * np.sum(b * b, axis=1))


@pytest.fixture(scope="module")
def clean():
    return synth(np.random.default_rng(21), n_cam=120, acc_noise=0.0, cam_noise=0.0)


@pytest.fixture(scope="module")
def noisy():
    return synth(np.random.default_rng(22), n_cam=300, acc_noise=0.01, cam_noise=0.03)


def test_exact_data_and_poles_give_exact_constants_and_residuals(clean):
    fit = lsfd(clean.cam_clean, clean.freq, clean.lambdas, kind="receptance")
    assert isinstance(fit, LsfdResult)
    k = clean.drive_cam
    want = clean.phi_cam * clean.phi_cam[:, k:k + 1] / (2j * clean.lambdas.imag[:, None])
    assert fit.modal_constants.shape == (6, 120)
    assert np.allclose(fit.modal_constants, want, rtol=1e-7, atol=1e-9 * np.abs(want).max())
    # The rigid-body modes are exactly the lower residual -L / w^2.
    x = np.linspace(0, 0.5, 120)
    x[k] = 0.1
    _, rig = beam_shapes(x, 0.5, 2.9)
    _, rig_k = beam_shapes(np.array([0.1]), 0.5, 2.9)
    assert np.allclose(fit.lower, (rig * rig_k).sum(axis=0), rtol=1e-7)
    assert np.allclose(fit.upper, 0, atol=1e-9 * np.abs(fit.lower).max())
    assert np.allclose(fit.reconstruct(), clean.cam_clean[:, 1:], rtol=1e-8, atol=1e-14)
    acc = fit.reconstruct(kind="accelerance")
    assert np.allclose(acc, -(2 * np.pi * clean.freq[1:]) ** 2 * clean.cam_clean[:, 1:], rtol=1e-7)


def test_upper_residual_stands_for_the_out_of_band_mode(clean):
    with_res = lsfd(clean.cam_clean, clean.freq, clean.lambdas[:5], kind="receptance")
    without = lsfd(clean.cam_clean, clean.freq, clean.lambdas[:5], kind="receptance", residuals=False)
    truth = clean.phi_cam[:5]
    assert mac(modal_shapes(with_res).shapes, truth).min() > 0.99995
    assert mac(modal_shapes(without).shapes, truth).min() < mac(modal_shapes(with_res).shapes, truth).min()
    assert np.all(without.residual_rms > with_res.residual_rms)


def test_mass_normalised_shapes_match_the_truth(clean):
    fit = lsfd(clean.cam_clean, clean.freq, clean.lambdas, kind="receptance")
    ms = modal_shapes(fit, driving_point=clean.drive_cam)
    assert isinstance(ms, ModeShapes) and ms.scaling == "mass-normalised" and ms.driving_point == clean.drive_cam
    # Sign: positive at the driving point (phi_j phi_k is what the FRF holds).
    truth = clean.phi_cam * np.sign(clean.phi_cam[:, clean.drive_cam])[:, None]
    assert np.allclose(ms.shapes, truth, rtol=0, atol=1e-7 * np.abs(truth).max())
    assert np.allclose(ms.collinearity, 1, atol=1e-9)
    # With the out-of-band mode left to the upper residual, the shapes are still close.
    fit = lsfd(clean.cam_clean, clean.freq, clean.lambdas[:5], kind="receptance")
    ms = modal_shapes(fit, driving_point=clean.drive_cam)
    assert np.allclose(ms.shapes, truth[:5], rtol=0, atol=1e-2 * np.abs(truth).max())
    um = modal_shapes(fit)
    assert um.scaling == "unit-max" and np.allclose(np.abs(um.shapes).max(axis=1), 1)


def test_accelerance_of_the_accelerometers_gives_their_shapes(clean):
    fit = lsfd(clean.acc_clean, clean.freq, clean.lambdas, kind="accelerance")
    ms = modal_shapes(fit, driving_point=0)  # the first accelerometer is at the hammer
    truth = clean.phi_acc * np.sign(clean.phi_acc[:, 0])[:, None]
    assert np.allclose(ms.shapes, truth, rtol=0, atol=1e-6 * np.abs(truth).max())


def test_roving_hammer_gives_the_shape_over_hit_locations_by_reciprocity(clean):
    # One accelerometer at 0.3 m, hits at 9 points: H(acc, hit j) = H(hit j, acc).
    hits = np.linspace(0.02, 0.48, 9)
    hits[3] = 0.3  # one hit at the accelerometer: the driving point
    phi_h, rig_h = beam_shapes(hits, 0.5, 2.9)
    phi_a, rig_a = beam_shapes(np.array([0.3]), 0.5, 2.9)
    lam = clean.lambdas
    a = phi_h * phi_a / (2j * lam.imag[:, None])
    f = clean.freq[1:]
    frf = model_frf(f, lam, a, lower=(rig_h * rig_a).sum(axis=0), kind="accelerance")
    ms = modal_shapes(lsfd(frf, f, lam, kind="accelerance"), driving_point=3)
    truth = phi_h * np.sign(phi_h[:, 3])[:, None]
    assert np.allclose(ms.shapes, truth, rtol=0, atol=1e-6 * np.abs(truth).max())


def test_window_decay_is_undone_for_accelerance_constants(clean):
    sigma = 7.0
    lam = clean.lambdas
    a = clean.phi_acc * clean.phi_acc[:1] / (2j * lam.imag[:, None])
    f = clean.freq[1:]
    # Windowed impulse response keeps the time-domain residues lambda^2 A of the acceleration.
    s = 2j * np.pi * f
    r = a * (lam ** 2)[:, None]
    lw = lam - sigma
    frf = (r.T @ (1 / (s[None] - lw[:, None]))) + (np.conj(r).T @ (1 / (s[None] - np.conj(lw)[:, None])))
    frf = frf + (clean.phi_acc * clean.phi_acc[:1]).sum(axis=0)[:, None]  # the direct term
    fit = lsfd(frf, f, lw, kind="accelerance", window_decay=sigma)
    assert np.allclose(fit.modal_constants, a, rtol=2e-3, atol=2e-3 * np.abs(a).max())
    raw = lsfd(frf, f, lw, kind="accelerance")
    assert not np.allclose(raw.modal_constants, a, rtol=2e-3, atol=2e-3 * np.abs(a).max())


def test_hybrid_route_on_noisy_camera_receptance_with_rigid_body_content(noisy):
    poles = select_poles(lscf(noisy.acc, noisy.freq, 60, kind="accelerance"))
    assert len(poles) == 5
    fit = lsfd(noisy.cam, noisy.freq, poles, kind="receptance")
    ms = modal_shapes(fit, driving_point=noisy.drive_cam)
    truth = noisy.phi_cam[:5]
    assert mac(ms.shapes, truth).min() > 0.998
    # Where the driving point is far from a node, the mass normalisation is right too.
    signed = truth * np.sign(truth[:, noisy.drive_cam])[:, None]
    err = np.abs(ms.shapes - signed).max(axis=1) / np.abs(signed).max(axis=1)
    assert err[:4].max() < 0.05


def test_plain_lscf_on_camera_receptance_is_worse_than_the_hybrid_route(noisy):
    # The camera's noisy receptances with rigid-body content: LSCF alone misses or mis-estimates
    # modes that the accelerometers give cleanly.
    hyb = select_poles(lscf(noisy.acc, noisy.freq, 60, kind="accelerance"))
    assert len(hyb) == 5
    hyb_err = np.abs(hyb.damping / noisy.zeta[:5] - 1).max()
    try:
        cam = select_poles(lscf(noisy.cam[::15], noisy.freq, 60, kind="receptance"))
    except AnalysisError:
        cam = None  # nothing stable at all
    # Fails only if the camera alone finds the five modes at least as well as the hybrid route.
    worse = cam is None or len(cam) != 5 or np.abs(cam.damping / noisy.zeta[:5] - 1).max() > hyb_err
    assert worse


def test_lsfd_refuses_bad_input(clean):
    with pytest.raises(ArgumentError, match="positive imaginary"):
        lsfd(clean.cam, clean.freq, np.conj(clean.lambdas))
    with pytest.raises(ArgumentError, match="n_loc, n_freq"):
        lsfd(clean.cam[:, :-1], clean.freq, clean.lambdas)
    bad = clean.cam.copy()
    bad[7, 50] = np.inf
    with pytest.raises(ArgumentError, match=r"locations \[7\]"):
        lsfd(bad, clean.freq, clean.lambdas)
    with pytest.raises(AnalysisError, match="singular"):
        lsfd(clean.cam, clean.freq, np.r_[clean.lambdas[:2], clean.lambdas[1]])
    fit = lsfd(clean.cam_clean, clean.freq, clean.lambdas[:5])
    # A location where phi_j phi_k < 0 for mode 5 cannot be the driving point.
    wrong = int(np.argmin(clean.phi_cam[4] * np.sign(clean.phi_cam[4, clean.drive_cam])))
    with pytest.raises(AnalysisError, match="driving point"):
        modal_shapes(fit, driving_point=wrong)
    with pytest.raises(ArgumentError, match="scaling"):
        modal_shapes(fit, scaling="unit-norm")


def test_shape_std_from_the_fit_matches_the_scatter_over_noise_realisations():
    # The predicted standard deviation of each shape value (least-squares covariance of the
    # constants, scaled like the shapes) against the spread of 100 independent noise draws.
    clean = synth(np.random.default_rng(0), n_cam=40, cam_noise=0.0)
    noise = 0.05 * np.sqrt(np.mean(np.abs(clean.cam_clean[:, 1:]) ** 2))
    lam = clean.lambdas[:5]
    draws, predicted = [], []
    for seed in range(100):
        rng = np.random.default_rng(100 + seed)
        cam = clean.cam_clean + noise * (rng.standard_normal(clean.cam_clean.shape)
                                         + 1j * rng.standard_normal(clean.cam_clean.shape)) / np.sqrt(2)
        shapes = modal_shapes(lsfd(cam, clean.freq, lam, kind="receptance", band=(60.0, 1900.0)))
        draws.append(shapes.shapes)
        predicted.append(shapes.std)
    draws = np.array(draws)
    spread = np.std(draws, axis=0)
    ratio = np.median(np.array(predicted), axis=0) / spread
    # 100 draws estimate a std to about +-7 %. The unit-max scaling's own noise (left out of
    # the prediction) grows with the value; where the shape is small it does not count.
    small = np.abs(np.mean(draws, axis=0)) < 0.5
    assert 0.85 < np.median(ratio[small]) < 1.15
    assert np.all((ratio[small] > 0.6) & (ratio[small] < 1.5))
