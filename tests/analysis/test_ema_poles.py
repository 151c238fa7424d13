"""LSCF poles, stability data, automatic selection and refinement, on FRFs of known modes."""
from __future__ import annotations

import numpy as np
import pytest

from fullfield.analysis.modal import Poles, StabilityData, lscf, pole_frequency_damping, refine_poles, select_poles
from fullfield.analysis.errors import AnalysisError, ArgumentError
from tests.analysis.ema_synth import synth


@pytest.fixture(scope="module")
def clean():
    return synth(np.random.default_rng(11), n_cam=5, acc_noise=0.0, cam_noise=0.0)


@pytest.fixture(scope="module")
def noisy():
    return synth(np.random.default_rng(12), n_cam=5, acc_noise=0.01)


def test_pole_frequency_damping_inverts_the_pole_form():
    wn, zeta = 2 * np.pi * np.array([10.0, 500.0]), np.array([0.01, 0.2])
    lam = -zeta * wn + 1j * wn * np.sqrt(1 - zeta ** 2)
    f, z = pole_frequency_damping(lam)
    assert np.allclose(f, [10.0, 500.0]) and np.allclose(z, zeta)


def test_lscf_on_exact_frfs_gives_the_exact_poles(clean):
    st = lscf(clean.acc, clean.freq, 30, kind="accelerance")
    assert isinstance(st, StabilityData)
    top = st.at_order(30)
    for fn, zeta in zip(clean.fn[:5], clean.zeta[:5]):
        k = top[np.argmin(np.abs(st.frequency[top] - fn))]
        assert st.frequency[k] == pytest.approx(fn, rel=1e-8)
        assert st.damping[k] == pytest.approx(zeta, rel=1e-6)


def test_stability_data_layout(noisy):
    st = lscf(noisy.acc, noisy.freq, 40, kind="accelerance")
    n = st.order.size
    for name in ("lambdas", "frequency", "damping", "physical", "stable_freq", "stable_damping", "stable_shape"):
        assert getattr(st, name).shape == (n,)
    assert st.residues.shape == (n, 3)
    assert np.array_equal(st.orders, np.arange(2, 41, 2))
    assert np.all(st.lambdas.imag > 0)
    # Flags are cumulative, and the lowest order has nothing to be stable against.
    assert np.all(st.stable_freq[st.stable_damping]) and np.all(st.stable_damping[st.stable_shape])
    assert not np.any(st.stable_freq[st.order == 2])
    assert st.band == (1.0, 2000.0)


def test_automatic_selection_finds_every_in_band_mode_without_guesses(noisy):
    st = lscf(noisy.acc, noisy.freq, 60, kind="accelerance")
    poles = select_poles(st)
    assert isinstance(poles, Poles) and len(poles) == 5  # not the 2237 Hz mode, not noise poles
    assert np.abs(poles.frequencies / noisy.fn[:5] - 1).max() < 5e-4
    assert np.abs(poles.damping / noisy.zeta[:5] - 1).max() < 0.05
    assert np.all(poles.support >= 10)


def test_refinement_removes_the_damping_bias_of_lscf_at_higher_noise():
    t = synth(np.random.default_rng(13), n_cam=5, acc_noise=0.03)
    poles = select_poles(lscf(t.acc, t.freq, 60, kind="accelerance"))
    assert len(poles) == 5
    lscf_err = np.abs(poles.damping / t.zeta[:5] - 1)
    assert lscf_err[0] > 0.1  # the 0.15 % mode: LSCF's linearised fit is biased by noise
    # The data are exactly the global model (5 modes + residuals, the 6th mode aside) plus noise.
    glob = refine_poles(poles, t.acc, t.freq, kind="accelerance", method="global")
    assert np.abs(glob.damping / t.zeta[:5] - 1).max() < 0.02
    assert np.abs(glob.frequencies / t.fn[:5] - 1).max() < 2e-4
    local = refine_poles(poles, t.acc, t.freq, kind="accelerance")
    assert np.abs(local.damping / t.zeta[:5] - 1).max() < 0.05
    assert np.abs(local.frequencies / t.fn[:5] - 1).max() < 5e-4
    with pytest.raises(ArgumentError, match="unknown"):
        refine_poles(poles, t.acc, t.freq, method="newton")


def test_approximate_frequencies_override_the_automatic_choice(noisy):
    st = lscf(noisy.acc, noisy.freq, 60, kind="accelerance")
    poles = select_poles(st, approx_frequencies=[650.0, 330.0])
    assert np.allclose(poles.frequencies, noisy.fn[[1, 2]], rtol=5e-4)
    with pytest.raises(AnalysisError, match="no stable pole within"):
        select_poles(st, approx_frequencies=[900.0])
    with pytest.raises(AnalysisError, match="one approximate frequency per mode"):
        select_poles(st, approx_frequencies=[330.0, 332.0])


def test_window_decay_is_removed_from_reported_damping(clean):
    sigma = 6.0
    # FRFs of the windowed structure: every pole shifted by -sigma (receptance residues kept).
    from fullfield.analysis.modal import model_frf
    a = clean.phi_acc * clean.phi_acc[:1] / (2j * clean.lambdas.imag[:, None])
    f = clean.freq[1:]
    h = model_frf(f, clean.lambdas - sigma, a, kind="receptance")
    st = lscf(h, f, 30, kind="receptance", window_decay=sigma)
    poles = select_poles(st)
    assert np.allclose(poles.damping, clean.zeta[:5], rtol=1e-5)
    assert np.allclose(poles.lambdas, clean.lambdas[:5] - sigma, rtol=1e-7)
    assert np.allclose(poles.physical_lambdas, clean.lambdas[:5], rtol=1e-7)


def test_bad_input_is_refused(noisy):
    with pytest.raises(ArgumentError, match="too few"):
        lscf(noisy.acc[:, :20], noisy.freq[:20], 60)
    bad = noisy.acc.copy()
    bad[0, 100] = np.nan
    with pytest.raises(ArgumentError, match="NaN"):
        lscf(bad, noisy.freq)
    with pytest.raises(ArgumentError, match="unknown"):
        lscf(noisy.acc, noisy.freq, kind="compliance")
    rng = np.random.default_rng(0)
    pure_noise = rng.standard_normal((3, 2001)) + 1j * rng.standard_normal((3, 2001))
    with pytest.raises(AnalysisError, match="no pole is stable"):
        select_poles(lscf(pure_noise, noisy.freq, 30))


def test_the_refined_damping_uncertainty_matches_its_scatter_over_noise_realisations():
    # Monte Carlo: the same modes under 24 noise realisations; the spread of the refined damping
    # is what the fit's covariance predicts (within the factor a window's correlated noise allows).
    refined = []
    predicted = []
    for seed in range(24):
        t = synth(np.random.default_rng(100 + seed), n_cam=5, acc_noise=0.03)
        poles = select_poles(lscf(t.acc, t.freq, 60, kind="accelerance"))
        local = refine_poles(poles, t.acc, t.freq, kind="accelerance")
        refined.append(local.damping)
        predicted.append(local.damping_std)
        assert local.lambda_std is not None and np.all(np.isfinite(local.damping_std))
    scatter = np.std(np.asarray(refined), axis=0, ddof=1)
    ratio = np.median(np.asarray(predicted), axis=0) / scatter
    assert np.all((ratio > 0.5) & (ratio < 2.0)), ratio
    assert np.all(np.isnan(poles.damping_std)) and np.all(np.isnan(poles.frequency_std))  # LSCF's: not known
